"""What is only seen (the robot's visual shapes, the carpet's flat sheet, the metre stripes) leaves the walk as it is."""

from __future__ import annotations

import hashlib

import pybullet as p

from robot_side.walk.cycle import default_cycle_path, load_cycle
from sim_bridge.episodes import engine_stand_pose_rad
from sim_bridge.sim_endpoint import SimNaoEndpoint


def _walk_digest(ticks: int = 150, **options) -> tuple[str, int, int]:
    """A digest of every frame the robot senses and of its true pose over ``ticks`` of the walk
    on the carpet world, the number of bodies in the world and the robot's visual shapes."""
    cycle = load_cycle(default_cycle_path())
    digest = hashlib.sha256()
    with SimNaoEndpoint(seed=4, uncertainty="servo", initial_joint_positions_rad=engine_stand_pose_rad(),
                        **options) as ep:
        bodies = p.getNumBodies(physicsClientId=ep.client_id)
        visuals = len(p.getVisualShapeData(ep.robot_id, physicsClientId=ep.client_id))
        for tick in range(ticks):
            frame = ep.read_sensors()
            for values in (frame.accelerometer_mps2, frame.gyroscope_radps, frame.joint_positions_rad, frame.fsr_kg):
                digest.update(values.tobytes())
            ep.command_joints(cycle.command(tick))
            ep.step_tick()
            pos, quat = ep.torso_pose()
            digest.update(pos.tobytes() + repr(quat).encode())
    return digest.hexdigest(), bodies, visuals


def test_looks_are_built_only_where_asked_and_change_nothing_the_robot_feels():
    plain, bodies_plain, visuals_plain = _walk_digest()
    seen, bodies_seen, visuals_seen = _walk_digest(looks=True)
    assert bodies_seen > bodies_plain  # the stripes are bodies of their own
    # The robot's own look (its coloured shapes) is loaded only where asked; without it PyBullet
    # shows the collision shapes alone.
    assert visuals_seen > visuals_plain
    assert seen == plain


def test_the_carpets_flat_look_changes_nothing_the_robot_feels(monkeypatch):
    flat_look, _, _ = _walk_digest()
    # PyBullet's own look of the carpet: no visual shape given, the renderer meshes the heightfield.
    monkeypatch.setattr(p, "createVisualShape", lambda *a, **k: -1)
    own_look, _, _ = _walk_digest()
    assert own_look == flat_look


def test_an_episode_on_a_carpet_seen_before_is_the_same_episode():
    # The carpet's heights are kept per process: the second episode on it reuses them.
    from sim_bridge.walk_floor import carpet_heights

    carpet_heights.cache_clear()
    first, _, _ = _walk_digest(ticks=60)
    assert carpet_heights.cache_info().hits == 0
    again, _, _ = _walk_digest(ticks=60)
    assert carpet_heights.cache_info().hits == 1
    assert again == first
