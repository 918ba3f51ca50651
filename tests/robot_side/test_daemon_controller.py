"""The daemon's tick is the walk controller's step: a teacher's correction streamed into the
intake and a correction policy of the same constant answer give the same joint commands, on the
same ticks (the every-n-th tick of [correction] every_n_ticks and of the policy's gate)."""

from __future__ import annotations

import dataclasses
import time

import numpy as np

from robot_side.link import wire
from robot_side.config import EndpointConfig, load_config
from robot_side.daemon import RobotDaemon
from robot_side.mc import save_policy
from robot_side.mc.generalisers import LinearCoupling
from robot_side.link.transport import loopback_endpoint
from robot_side.link.vocabulary import JOINT_SIGNAL_NAMES
from robot_side.walk.controller import DEFAULT_EVERY_N_TICKS, MCWalkController
from tools.ops.scripted_session import free_tcp_port

# Exact in float32 (the wire carries float32 values), so the teacher's correction arrives as the policy's.
C = (0.03125, -0.015625, 0.0078125, 0.0234375)
TICKS = 60


def _config(**correction):
    base = load_config()
    return dataclasses.replace(
        base, endpoint=EndpointConfig(url="standin"),
        zenoh=dataclasses.replace(base.zenoh, listen=(loopback_endpoint(free_tcp_port()),)),
        walk=dataclasses.replace(base.walk, cycle="standing"),
        correction=dataclasses.replace(base.correction, **correction))


def _run(daemon: RobotDaemon, *, teach: bool) -> list[np.ndarray]:
    """Tick by hand (no pacer); with ``teach`` one fresh sample with the deadman held before each tick."""
    sent: list[np.ndarray] = []
    endpoint = daemon.endpoint
    real = endpoint.command_joints
    endpoint.command_joints = lambda q: (sent.append(np.array(q, dtype=float)), real(q))[1]
    for k in range(TICKS):
        if teach:
            daemon.intake.feed(wire.encode_correction(wire.CorrectionSample(
                k + 1, time.monotonic_ns(), 9, C, 0, True, wire.CorrectionSpace.JOINT)))
        daemon.tick()
    return sent


def test_a_streamed_teacher_and_a_policy_give_the_same_commands(tmp_path):
    policy = LinearCoupling(state_names=("AngleX",), action_names=JOINT_SIGNAL_NAMES, gain=np.zeros((4, 1)),
                            offset=np.array(C))
    path = save_policy(policy, tmp_path / "constant.npz", {"method": "constant"})
    n = DEFAULT_EVERY_N_TICKS  # the policy's gate for a joint-space policy (thesis: N = 26)
    with RobotDaemon(_config(every_n_ticks=n)) as teacher_run:
        assert isinstance(teacher_run.controller, MCWalkController)
        by_teacher = _run(teacher_run, teach=True)
        taught = teacher_run.summary()
    with RobotDaemon(_config(every_n_ticks=n), policy_path=path) as policy_run:
        by_policy = _run(policy_run, teach=False)
        autonomous = policy_run.summary()
    assert len(by_teacher) == len(by_policy) == TICKS
    for k, (a, b) in enumerate(zip(by_teacher, by_policy)):
        np.testing.assert_array_equal(a, b, err_msg=f"tick {k}")
    assert taught.corrected_ticks == autonomous.autonomous_ticks == len(range(0, TICKS, n)) == 3
    assert taught.autonomous_ticks == 0 and autonomous.corrected_ticks == 0
    assert taught.intervening_ticks == TICKS


def test_the_correction_interval_counts_the_daemons_ticks():
    with RobotDaemon(_config(every_n_ticks=4)) as daemon:
        sent = _run(daemon, teach=True)
        summary = daemon.summary()
    assert summary.corrected_ticks == summary.nonzero_corrected_ticks == len(range(0, TICKS, 4))
    assert len(sent) == TICKS
