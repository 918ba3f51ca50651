import numpy as np

from robot_side.walk.cycle import MODEL_SENSOR_NAMES, WalkCycle
from robot_side.walk.playback import OpenLoopPlayback


def _cycle(t_len: int = 5) -> WalkCycle:
    commands = np.arange(t_len * 26, dtype=float).reshape(t_len, 26) * 1e-3
    s = np.zeros((t_len, len(MODEL_SENSOR_NAMES)))
    return WalkCycle(commands, s, s + 1.0)


def test_playback_plays_the_cycle_in_a_loop():
    cycle = _cycle(5)
    player = OpenLoopPlayback(cycle)
    seen = []
    for _ in range(12):
        seen.append((player.phase, player.command()))
        player.advance()
    assert [p for p, _ in seen] == [0, 1, 2, 3, 4, 0, 1, 2, 3, 4, 0, 1]
    for phase, command in seen:
        np.testing.assert_array_equal(command, cycle.commands_rad[phase])
    assert player.length == 5


def test_command_is_a_copy_the_caller_may_add_a_correction_to():
    cycle = _cycle(3)
    player = OpenLoopPlayback(cycle, phase=4)
    assert player.phase == 1
    out = player.command()
    out += 1.0
    np.testing.assert_array_equal(player.command(), cycle.commands_rad[1])
    player.reset()
    assert player.phase == 0


def test_blend_in_moves_smoothly_from_the_start_posture_to_the_target():
    from robot_side.walk.playback import blend_in

    start, target = np.zeros(26), np.ones(26)
    path = np.array([blend_in(start, target, k, 10)[0] for k in range(12)])
    assert 0.0 < path[0] < 0.05
    assert np.all(np.diff(path[:10]) > 0)
    np.testing.assert_allclose(path[9:], 1.0)
