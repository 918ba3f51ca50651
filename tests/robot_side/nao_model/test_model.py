"""The mesh-free Nao model: mass, joint table, frames, geometry, HipYawPitch coupling."""

from __future__ import annotations

import numpy as np
import pybullet as p
import pytest

from robot_side.endpoints.table import create_endpoint
from robot_side.nao_model.body import (
    BODY_JOINT_NAMES,
    BODY_JOINTS,
    JOINT_INDEX,
    TOTAL_MASS_KG,
)
from robot_side.nao_model import params
from robot_side.nao_model.urdf import nao_urdf, write_urdf
from sim_bridge.sim_endpoint import SimNaoEndpoint

MODEL_JOINTS = [n for n in BODY_JOINT_NAMES if n not in params.HAND_JOINTS]


@pytest.fixture(scope="module")
def loaded(tmp_path_factory):
    """The generated URDF loaded alone in a fresh DIRECT client."""
    client = p.connect(p.DIRECT)
    try:
        path = write_urdf(tmp_path_factory.mktemp("urdf"))
        body = p.loadURDF(str(path), flags=p.URDF_USE_INERTIA_FROM_FILE, physicsClientId=client)
        yield client, body
    finally:
        p.disconnect(client)


def test_table_mass_is_the_nao_v5s():
    assert params.total_mass_kg() == pytest.approx(TOTAL_MASS_KG, rel=0.01)


def test_loaded_mass_is_the_nao_v5s(loaded):
    client, body = loaded
    total = sum(p.getDynamicsInfo(body, i, physicsClientId=client)[0] for i in range(-1, p.getNumJoints(body, physicsClientId=client)))
    assert total == pytest.approx(5.305, rel=0.01)


def test_urdf_needs_no_external_file():
    text = nao_urdf()
    assert "<mesh" not in text and "package://" not in text and "filename" not in text


def test_joint_table_matches_nao_body(loaded):
    client, body = loaded
    specs = {j.name: j for j in BODY_JOINTS}
    revolute = {}
    for j in range(p.getNumJoints(body, physicsClientId=client)):
        info = p.getJointInfo(body, j, physicsClientId=client)
        if info[2] == p.JOINT_REVOLUTE:
            revolute[info[1].decode()] = info
    assert len(BODY_JOINT_NAMES) == 26
    assert sorted(revolute) == sorted(MODEL_JOINTS)
    for name, info in revolute.items():
        spec = specs[name]
        assert info[8] == pytest.approx(spec.lower_rad) and info[9] == pytest.approx(spec.upper_rad), name
        assert info[10] == pytest.approx(spec.max_effort_nm), name
        assert info[11] == pytest.approx(spec.max_velocity_radps), name


def _in_link_frame(client, body, link, local_pos, local_orn):
    """A pose given in PyBullet's local inertial frame of ``link``, expressed in its URDF frame."""
    state = p.getLinkState(body, link, computeForwardKinematics=1, physicsClientId=client)
    world = p.multiplyTransforms(state[0], state[1], local_pos, local_orn)
    inv = p.invertTransform(state[4], state[5])
    return p.multiplyTransforms(inv[0], inv[1], world[0], world[1])


def _links(client, body):
    return {p.getJointInfo(body, j, physicsClientId=client)[12].decode(): j
            for j in range(p.getNumJoints(body, physicsClientId=client))}


def test_hip_yaw_pitch_axes_are_the_naos(loaded):
    client, body = loaded
    links = _links(client, body)
    # Loaded at zero posture with the torso unrotated: the axes in the child frame are the
    # axes in the torso frame. PyBullet reports them in the child's inertial frame.
    for child, expected in (("LPelvis", [0, 0.707106, -0.707106]), ("RPelvis", [0, 0.707106, 0.707106])):
        axis_local = p.getJointInfo(body, links[child], physicsClientId=client)[13]
        state = p.getLinkState(body, links[child], computeForwardKinematics=1, physicsClientId=client)
        com_rot = np.array(p.getMatrixFromQuaternion(state[1])).reshape(3, 3)
        frame_rot = np.array(p.getMatrixFromQuaternion(state[5])).reshape(3, 3)
        axis = frame_rot.T @ com_rot @ np.array(axis_local)
        assert np.allclose(axis, expected, atol=1e-5), child


def test_frames_and_sole_geometry(loaded):
    client, body = loaded
    links = _links(client, body)
    for frame in ("l_sole", "r_sole", params.IMU_LINK, *params.CAMERA_LINKS):
        assert frame in links, frame
    for foot, sole in zip(params.FOOT_LINKS, params.SOLE_LINKS):
        ankle = p.getLinkState(body, links[foot], computeForwardKinematics=1, physicsClientId=client)
        sole_state = p.getLinkState(body, links[sole], computeForwardKinematics=1, physicsClientId=client)
        offset = np.array(sole_state[4]) - np.array(ankle[4])
        assert np.allclose(offset, [0, 0, -0.04511], atol=1e-6), foot
        boxes = [s for s in p.getCollisionShapeData(body, links[foot], physicsClientId=client) if s[2] == p.GEOM_BOX]
        assert len(boxes) == 1
        dims = np.array(boxes[0][3])
        assert np.allclose(dims, [0.16, 0.08, params.SOLE_THICKNESS_M], atol=1e-6)
        pos, orn = _in_link_frame(client, body, links[foot], boxes[0][5], boxes[0][6])
        assert np.allclose(p.getEulerFromQuaternion(orn), 0.0, atol=1e-6)
        # The bottom face of the sole box is the sole plane, 45.11 mm below the ankle.
        assert pos[2] - dims[2] / 2 == pytest.approx(-0.04511, abs=1e-6)


def test_endpoint_spawns_standing_on_flat_soles():
    with SimNaoEndpoint() as ep:
        assert ep.total_mass_kg() == pytest.approx(5.305, rel=0.01)
        for pos, quat in ep.sole_poses().values():
            assert abs(pos[2]) < 0.003
            assert np.allclose(p.getEulerFromQuaternion(quat)[:2], 0.0, atol=0.02)
        truth = ep.ground_truth()
        assert not truth.fallen
        assert 0.28 < truth.base_position_m[2] < 0.34


def test_hip_yaw_pitch_is_one_motor():
    with SimNaoEndpoint() as ep:
        q = ep.initial_joint_positions_rad.copy()
        q[JOINT_INDEX["LHipYawPitch"]] = -0.2
        q[JOINT_INDEX["RHipYawPitch"]] = 0.3
        for _ in range(25):
            ep.command_joints(q)
            ep.step_tick()
        cmd = ep.last_command_rad()
        assert cmd[JOINT_INDEX["RHipYawPitch"]] == cmd[JOINT_INDEX["LHipYawPitch"]] == pytest.approx(-0.2)
        true_q = ep.true_joint_positions_rad()
        assert true_q[JOINT_INDEX["LHipYawPitch"]] == pytest.approx(-0.2, abs=0.03)
        assert true_q[JOINT_INDEX["RHipYawPitch"]] == pytest.approx(-0.2, abs=0.03)


def test_hands_report_their_command_and_commands_are_clamped():
    with SimNaoEndpoint() as ep:
        q = ep.initial_joint_positions_rad.copy()
        q[JOINT_INDEX["LHand"]] = 0.8
        q[JOINT_INDEX["HeadYaw"]] = 10.0  # far past the limit
        ep.command_joints(q)
        ep.step_tick()
        frame = ep.read_sensors()
        assert frame.joint_positions_rad.shape == (26,)
        assert frame.joint_positions_rad[JOINT_INDEX["LHand"]] == pytest.approx(0.8)
        assert ep.last_command_rad()[JOINT_INDEX["HeadYaw"]] == pytest.approx(BODY_JOINTS[0].upper_rad)


def test_joint_lags_its_command_like_a_servo():
    # Not PyBullet's unlimited default: a 0.5 rad step takes several ticks.
    with SimNaoEndpoint() as ep:
        q = ep.initial_joint_positions_rad.copy()
        arm = JOINT_INDEX["LShoulderPitch"]
        start = q[arm]
        q[arm] -= 0.5
        ep.command_joints(q)
        ep.step_tick()
        after_one = abs(ep.true_joint_positions_rad()[arm] - start)
        for _ in range(10):
            ep.command_joints(q)
            ep.step_tick()
        after_eleven = abs(ep.true_joint_positions_rad()[arm] - start)
        assert after_one < 0.25
        assert after_eleven == pytest.approx(0.5, abs=0.03)


def test_options_are_validated():
    with pytest.raises(TypeError):
        SimNaoEndpoint(no_such_option=1)
    with pytest.raises(ValueError):
        SimNaoEndpoint(physics_hz=120)
    with pytest.raises(ValueError):
        SimNaoEndpoint(uncertainty="extreme")
    with pytest.raises(ValueError):
        SimNaoEndpoint(accelerometer_scale="furlongs")
    ep = create_endpoint("sim", {"uncertainty": "none", "seed": 3})
    assert isinstance(ep, SimNaoEndpoint) and ep.seed == 3


@pytest.mark.parametrize("compliance", [0.0, 0.08])
def test_loaded_joint_sags_like_a_p_servo(compliance):
    # The arm held straight forward: gravity loads ShoulderPitch towards positive (down).
    with SimNaoEndpoint(compliance_rad_at_max_effort=compliance) as ep:
        ep.hold_torso((0.0, 0.0, 0.8), (0.0, 0.0, 0.0))
        q = ep.initial_joint_positions_rad.copy()
        arm = JOINT_INDEX["LShoulderPitch"]
        q[arm] = 0.0
        for _ in range(60):
            ep.command_joints(q)
            ep.step_tick()
        sag = ep.true_joint_positions_rad()[arm]
        if compliance == 0.0:
            assert abs(sag) < 0.005
        else:
            assert 0.01 < sag < 0.08


def _snapshot_args(argv):
    import argparse

    from sim_bridge import snapshot_cli

    parser = argparse.ArgumentParser()
    snapshot_cli.add_arguments(parser)
    return snapshot_cli, parser.parse_args(argv)


def test_snapshot_renders_the_robot_on_the_floor(tmp_path):
    import matplotlib.image

    from robot_side.walk.cycle import MODEL_SENSOR_NAMES, WalkCycle

    stand = SimNaoEndpoint().initial_joint_positions_rad
    cycle_file = WalkCycle(np.tile(stand, (52, 1)), np.zeros((52, len(MODEL_SENSOR_NAMES))),
                           np.ones((52, len(MODEL_SENSOR_NAMES)))).save(tmp_path / "c.npz")
    out = tmp_path / "nao.png"
    cli, args = _snapshot_args([str(out), "--controller", "openloop", "--cycle", str(cycle_file),
                                "--at-seconds", "0.2", "--width", "160", "--height", "120"])
    assert cli.main(args) == 0
    image = matplotlib.image.imread(str(out))
    assert image.shape[:2] == (120, 160)
    # The white and grey robot stands out against the green floor, below the horizon.
    below_horizon = image[40:100, 60:100, :3]
    neutral = (below_horizon.min(axis=2) > 0.5) & (np.ptp(below_horizon, axis=2) < 0.15)
    assert neutral.mean() > 0.1
    floor_only = image[100:120, :30, :3]
    assert floor_only[..., 1].mean() > floor_only[..., 0].mean() + 0.1  # green carpet


def test_snapshot_openloop_without_a_cycle_fails_clearly(tmp_path):
    cli, args = _snapshot_args([str(tmp_path / "x.png"), "--controller", "openloop",
                                "--cycle", str(tmp_path / "missing.npz")])
    assert cli.main(args) == 2
    assert not (tmp_path / "x.png").exists()


def test_a_leaning_posture_still_spawns_flat_footed():
    q = SimNaoEndpoint().initial_joint_positions_rad.copy()
    for side in "LR":
        q[JOINT_INDEX[f"{side}HipPitch"]] = -0.6  # torso pitched forward 0.15 rad over the feet
    with SimNaoEndpoint(initial_joint_positions_rad=q) as ep:
        for pos, quat in ep.sole_poses().values():
            assert abs(pos[2]) < 0.003
            assert np.allclose(p.getEulerFromQuaternion(quat)[:2], 0.0, atol=0.02)
        assert ep.ground_truth().base_rpy_rad[1] == pytest.approx(0.15, abs=0.03)
        assert ep.read_sensors().torso_angle_rad[1] == pytest.approx(0.15, abs=0.03)
