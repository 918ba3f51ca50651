"""The Nao in 3D in a real .rrd: every URDF joint's transform per tick from the measured joints,
the base pose, the support foot and the correction arrows; the feet composed from the recorded
transforms match the project's FK and PyBullet's within 1 mm."""

import dataclasses
import time

import numpy as np
import pybullet as p
import pytest

from robot_side.recording.body_log import CORRECTION_ARROW_GAIN, CORRECTION_PATH, SUPPORT_FOOT_PATH, support_foot
from robot_side.config import LogConfig, ZenohConfig, load_config
from robot_side.recording.logger import TickFrame, TickLogger
from robot_side.nao_model.body import BODY_JOINT_NAMES, JOINT_INDEX, THIGH_LENGTH_M, TIBIA_LENGTH_M
from robot_side.nao_model.kinematics import link_poses, rotation_rpy
from robot_side.nao_model.params import SOLE_LINKS
from robot_side.nao_model.urdf import write_urdf
from robot_side.link.transport import loopback_endpoint
from tests.conftest import free_tcp_port
from tools.review.body_check import check, compose, read_body
from tools.logs.reader import RrdLog, read_chunks


def _session(tmp_path, endpoint_url, seconds=1.0):
    from robot_side.config import EndpointConfig
    from robot_side.daemon import run_daemon

    cfg = load_config()
    # What is checked is the recording: a loaded machine's overruns must not end the run early.
    cfg = dataclasses.replace(cfg, safety=dataclasses.replace(cfg.safety, max_overruns_in_row=1000))
    cfg = dataclasses.replace(cfg, endpoint=EndpointConfig(url=endpoint_url), zenoh=ZenohConfig(
        cfg.zenoh.prefix, cfg.zenoh.robot, (loopback_endpoint(free_tcp_port()),), ()))
    path = tmp_path / f"{endpoint_url}.rrd"
    summary = run_daemon(cfg, seconds=seconds, record_path=path)
    return path, summary


@pytest.fixture(scope="module")
def sim_session(tmp_path_factory):
    return _session(tmp_path_factory.mktemp("body"), "sim", seconds=2.0)


def test_every_joint_every_tick_and_the_feet_match_the_projects_fk(sim_session):
    path, summary = sim_session
    result = check(path)
    assert result["ticks"] == summary.ticks == 100
    assert result["ticks_with_every_joint"] == 100 and not result["joints_missing_somewhere"]
    assert result["revolute_joints"] == 24 and result["fixed_joints_static"] == 5
    assert result["ticks_with_base_pose"] == 100
    # The arrows carry the viewer's own Arrow types (nullable items are not drawn) and draw the
    # applied correction of every tick.
    assert result["arrow_type_errors"] == [] and result["ticks_with_arrows"] == 100
    assert result["arrow_error_mm_max"] <= 0.01 and result["arrows_ok"]
    assert result["foot_error_mm_max"] < 1.0 and result["ok"] and not result["truncated"]


def test_the_check_notices_a_wrong_joint(sim_session):
    # Not a check that cannot fail: the recorded feet against FK of slightly different joints.
    path, _ = sim_session
    record = read_body(path)
    measured = RrdLog.load(path).series("robot/joints/measured")
    q = measured.values[50].copy()
    q[JOINT_INDEX["LKneePitch"]] += 0.02
    err_mm = 1e3 * np.linalg.norm(compose(record, int(measured.index[50]), "l_sole")[:3, 3]
                                  - link_poses(q)["l_sole"][:3, 3])
    assert err_mm > 1.0


def test_recorded_feet_match_pybullets_forward_kinematics(sim_session, tmp_path):
    path, _ = sim_session
    record = read_body(path)
    measured = RrdLog.load(path).series("robot/joints/measured")
    client = p.connect(p.DIRECT)
    try:
        body = p.loadURDF(str(write_urdf(tmp_path)), useFixedBase=True, physicsClientId=client)
        info = [p.getJointInfo(body, i, physicsClientId=client) for i in range(p.getNumJoints(body, physicsClientId=client))]
        joint_of = {j[1].decode(): j[0] for j in info}
        link_of = {j[12].decode(): j[0] for j in info}
        base_pos, _ = p.getBasePositionAndOrientation(body, physicsClientId=client)
        for row in (0, 37, 99):
            q = measured.values[row]
            for name, value in zip(BODY_JOINT_NAMES, q):
                if name in joint_of:
                    p.resetJointState(body, joint_of[name], float(value), physicsClientId=client)
            for sole in SOLE_LINKS:
                # The fixed base sits at the torso's URDF frame (world origin) in PyBullet's link state.
                world = np.array(p.getLinkState(body, link_of[sole], computeForwardKinematics=True,
                                                physicsClientId=client)[4])
                recorded = compose(record, int(measured.index[row]), sole)[:3, 3]
                assert np.linalg.norm(recorded - world) < 1e-3
        assert base_pos is not None
    finally:
        p.disconnect(client)


def test_base_pose_is_ground_truth_and_the_support_foot_alternates_while_walking(sim_session):
    path, _ = sim_session
    record = read_body(path)
    # The torso starts standing ~0.3 m above the floor and walks forward along x.
    z = np.array([record.base[k][2, 3] for k in sorted(record.base)])
    assert 0.2 < z.min() and z.max() < 0.4
    support = RrdLog.load(path).series(SUPPORT_FOOT_PATH).values[:, 0]
    assert set(np.unique(support)) <= {-1.0, 0.0, 1.0}
    assert (support == 1.0).any() and (support == -1.0).any()


def _frame(q, correction, *, sensors_raw=None, fsr_kg=None, tick=0):
    return TickFrame(
        tick=tick, t_mono_ns=time.monotonic_ns(), period_ms=20.0, period_error_ms=0.0, tick_work_ms=0.5,
        logging_ms=0.5, walk_phase=0, sensors_raw=np.zeros(7) if sensors_raw is None else sensors_raw,
        sensors_smoothed=np.zeros(7), sensor_mean=np.zeros(7), sensor_std=np.ones(7), model_action=q, command=q,
        measured_joints=q, received_values=correction, scaled_values=correction, applied_correction=correction,
        joint_deltas=np.zeros(26), received=True, fresh=True, deadman=True, intervening=True, applied=True,
        fallen=False, counters=(1, 0, 0, 0, 0), sample_age_ms=1.0, fsr_kg=fsr_kg)


def _crouch():
    q = np.zeros(26)
    for side in "LR":
        q[JOINT_INDEX[f"{side}HipPitch"]], q[JOINT_INDEX[f"{side}KneePitch"]] = -0.45, 0.9
        q[JOINT_INDEX[f"{side}AnklePitch"]] = -0.45
    q[JOINT_INDEX["LElbowRoll"]], q[JOINT_INDEX["RElbowRoll"]] = -0.5, 0.5
    return q


def test_without_ground_truth_the_torso_angles_tilt_the_body_and_the_lower_sole_is_on_the_floor(tmp_path):
    # A real Nao has no ground truth: the base is AngleX/AngleY (yaw 0) over the lower sole.
    path = tmp_path / "real.rrd"
    q = _crouch()
    q[JOINT_INDEX["LHipRoll"]], q[JOINT_INDEX["LAnkleRoll"]] = 0.1, -0.1
    raw = np.zeros(7)
    raw[5], raw[6] = 0.08, -0.05  # AngleX (roll), AngleY (pitch)
    with TickLogger(LogConfig(), record_path=path) as logger:
        logger.log_frame(_frame(q, np.zeros(4), sensors_raw=raw))
    record = read_body(path)
    base = record.base[0]
    assert np.allclose(base[:3, :3], rotation_rpy((0.08, -0.05, 0.0)), atol=1e-6)
    soles_z = [float((base @ compose(record, 0, sole))[2, 3]) for sole in SOLE_LINKS]
    assert abs(min(soles_z)) < 1e-4 and max(soles_z) > 0.001  # rolled: one sole lifts


def test_support_foot_from_the_fsrs():
    assert support_foot(np.array([1, 1, 1, 1, 0, 0, 0, 0.1])) == 1
    assert support_foot(np.array([0, 0, 0, 0.1, 0.5, 0.5, 0.5, 0.5])) == -1
    assert support_foot(np.zeros(8)) == 0
    assert support_foot(None) == 0


@pytest.mark.parametrize("space", ["joint", "task"])
def test_correction_arrows_start_where_the_correction_acts(tmp_path, space):
    path = tmp_path / f"{space}.rrd"
    q = _crouch()
    correction = np.array([0.1, -0.05, 0.0, 0.02])
    with TickLogger(LogConfig(), record_path=path, correction_space=space) as logger:
        logger.log_frame(_frame(q, correction, fsr_kg=np.array([0.5] * 4 + [0.0] * 4)))
    chunks, _ = read_chunks(path, entities={CORRECTION_PATH})
    batch = next(b for c, b in chunks if c.entity_path.lstrip("/") == CORRECTION_PATH and not c.is_static)
    origins = np.array(batch.column(batch.schema.get_field_index("Arrows3D:origins")).to_pylist()[0])
    vectors = np.array(batch.column(batch.schema.get_field_index("Arrows3D:vectors")).to_pylist()[0])
    poses = link_poses(q)
    # At the ankles, outside the body's shell.
    assert np.allclose(origins, [poses["l_ankle"][:3, 3], poses["r_ankle"][:3, 3]], atol=1e-6)
    if space == "joint":
        # Roll moves the ankle sideways, pitch back/forth (straight-leg lever).
        lever = (THIGH_LENGTH_M + TIBIA_LENGTH_M) * CORRECTION_ARROW_GAIN[space]
        assert np.allclose(vectors, [[0.05 * lever, 0.1 * lever, 0], [-0.02 * lever, 0.0, 0]], atol=1e-6)
    else:
        # The arrow is the (x, y) foot offset.
        assert np.allclose(vectors, np.array([[0.1, -0.05, 0], [0.0, 0.02, 0]]) * CORRECTION_ARROW_GAIN[space], atol=1e-6)
