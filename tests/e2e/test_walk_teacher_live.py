"""The scripted walk teacher, live: ground truth from the daemon over Zenoh, corrections back at 1 kHz."""

import dataclasses
import subprocess
import sys

import numpy as np

from robot_side.config import EndpointConfig, ZenohConfig, load_config
from robot_side.daemon import run_daemon
from robot_side.recording.logger import FLAG_SERIES
from robot_side.link.transport import loopback_endpoint
from tools.logs.reader import RrdLog


def test_walk_teacher_process_corrects_the_simulated_nao_from_its_ground_truth(tmp_path, tcp_port):
    config = load_config()
    config = dataclasses.replace(
        config,
        endpoint=EndpointConfig("sim", {"seed": 3, "uncertainty": "default"}),
        zenoh=ZenohConfig(config.zenoh.prefix, config.zenoh.robot, (loopback_endpoint(tcp_port),), ()),
    )
    teacher = subprocess.Popen(
        [sys.executable, "-m", "tools.cli", "teleop", "--device", "walk_teacher", "--connect",
         loopback_endpoint(tcp_port), "--seconds", "20", "--view", "none", "--wait-robot-s", "60"],
        stdout=subprocess.DEVNULL, stderr=subprocess.PIPE, text=True,
    )
    try:
        summary = run_daemon(config, seconds=12, record_path=tmp_path / "live.rrd")
    finally:
        teacher.terminate()
        _, err = teacher.communicate(timeout=10)
    assert summary.ticks == 600
    # The teacher only acts when it sees the robot tilt: it must have seen and corrected.
    assert summary.intervening_ticks > 0, err[-2000:]
    log = RrdLog.load(tmp_path / "live.rrd")
    flags = log.series("robot/flags")
    intervening = flags.values[:, FLAG_SERIES.index("intervening")] > 0.5
    applied = log.series("robot/correction/applied")
    assert np.any(np.abs(applied.values[np.isin(applied.index, flags.index[intervening])]) > 1e-6)
