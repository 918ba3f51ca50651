"""What the floor only looks like (the carpet's flat sheet, the metre stripes) leaves the walk as it is."""

from __future__ import annotations

import hashlib

import pybullet as p

from robot_side.walk.cycle import default_cycle_path, load_cycle
from sim_bridge.episodes import engine_stand_pose_rad
from sim_bridge.sim_endpoint import SimNaoEndpoint


def _walk_digest(ticks: int = 150, **options) -> tuple[str, int]:
    """A digest of every frame the robot senses and of its true pose over ``ticks`` of the walk
    on the carpet world, and the number of bodies in the world."""
    cycle = load_cycle(default_cycle_path())
    digest = hashlib.sha256()
    with SimNaoEndpoint(seed=4, uncertainty="servo", initial_joint_positions_rad=engine_stand_pose_rad(),
                        **options) as ep:
        bodies = p.getNumBodies(physicsClientId=ep.client_id)
        for tick in range(ticks):
            frame = ep.read_sensors()
            for values in (frame.accelerometer_mps2, frame.gyroscope_radps, frame.joint_positions_rad, frame.fsr_kg):
                digest.update(values.tobytes())
            ep.command_joints(cycle.command(tick))
            ep.step_tick()
            pos, quat = ep.torso_pose()
            digest.update(pos.tobytes() + repr(quat).encode())
    return digest.hexdigest(), bodies


def test_stripes_are_built_only_where_asked_and_change_nothing_the_robot_feels():
    plain, bodies_plain = _walk_digest()
    striped, bodies_striped = _walk_digest(stripes=True)
    assert bodies_striped > bodies_plain  # the stripes are bodies of their own
    assert striped == plain


def test_the_carpets_flat_look_changes_nothing_the_robot_feels(monkeypatch):
    flat_look, _ = _walk_digest()
    # PyBullet's own look of the carpet: no visual shape given, the renderer meshes the heightfield.
    monkeypatch.setattr(p, "createVisualShape", lambda *a, **k: -1)
    own_look, _ = _walk_digest()
    assert own_look == flat_look
