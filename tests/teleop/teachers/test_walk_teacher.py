"""The scripted walk teacher: delay, saturation, lapses, tremor; truth wire; live device."""

from __future__ import annotations

import time
from dataclasses import replace

import numpy as np
import pytest
import zenoh

from robot_side.endpoints.protocol import GroundTruth
from robot_side.link.transport import Keys, loopback_endpoint, make_config
from robot_side.link.truth_wire import (
    SIZE,
    TruthWireError,
    decode_truth,
    encode_truth,
    truth_key,
)
from teleop.devices import check_device, create_device
from teleop.teachers.walk_teacher import (
    TiltObservation,
    WalkTeacher,
    WalkTeacherConfig,
    teacher_config_from_mapping,
)

TICK = 0.02
# A teacher without randomness or smoothing, so each behaviour can be checked alone.
CLEAN = WalkTeacherConfig(tremor_rad=0.0, lapse_rate_hz=0.0, hand_time_constant_s=0.0, start_delay_s=0.0,
                          reaction_delay_s=0.25, min_intervention_s=0.0)


def _run(cfg: WalkTeacherConfig, roll, pitch, seconds: float):
    """Feed roll(t), pitch(t) at 50 Hz; return times and outputs."""
    teacher = WalkTeacher(cfg)
    ts, outs = [], []
    for k in range(int(round(seconds / TICK))):
        t = k * TICK
        outs.append(teacher.step(t, TiltObservation(t, roll(t), pitch(t))))
        ts.append(t)
    return np.array(ts), outs, teacher


def test_reaction_delay_and_gamma_scaling():
    step_t = 2.0
    ts, outs, _ = _run(CLEAN, lambda t: 0.1 if t >= step_t else 0.0, lambda t: CLEAN.normal_pitch_rad, 4.0)
    deadman = np.array([o.deadman for o in outs])
    first = ts[np.argmax(deadman)]
    assert deadman.any()
    # It reacts to what it saw 250 ms ago: not before, and within one tick after.
    assert step_t + 0.25 - 1e-9 <= first <= step_t + 0.25 + TICK + 1e-9
    assert not deadman[ts < step_t + 0.25 - 1e-9].any()
    c = outs[-1].corrections
    # roll 0.1 rad * roll_gain 5 = 0.5 rad of controller tilt, * gamma 0.1 = 0.05 rad on both hips.
    assert c[0] == pytest.approx(0.05) and c[2] == pytest.approx(0.05)
    assert c[1] == pytest.approx(0.0) and c[3] == pytest.approx(0.0)


def test_no_deadman_inside_the_normal_sway():
    ts, outs, teacher = _run(CLEAN, lambda t: 0.02 * np.sin(2 * np.pi * t), lambda t: CLEAN.normal_pitch_rad + 0.03, 5.0)
    assert not any(o.deadman for o in outs)
    assert all(np.all(o.corrections == 0) for o in outs)
    assert teacher.intervention_count == 0


def test_saturation_clamps_the_controller_tilt():
    cfg = replace(CLEAN, saturation_tilt_rad=0.8)
    _, outs, _ = _run(cfg, lambda t: 0.5, lambda t: cfg.normal_pitch_rad - 0.5, 2.0)
    last = outs[-1]
    assert last.deadman
    # roll: 5 * 0.5 = 2.5 rad wanted -> 0.8 rad; pitch: -2 * -0.5 = +1.0 -> 0.8.
    assert np.allclose(last.tilt_rad, [0.8, 0.8, 0.8, 0.8])
    assert np.allclose(last.corrections, 0.08)
    assert cfg.full_scale == pytest.approx(0.08)


def test_pitch_sign_answers_a_backward_lean_with_positive_hip_pitch():
    _, outs, _ = _run(CLEAN, lambda t: 0.0, lambda t: CLEAN.normal_pitch_rad - 0.2, 1.0)
    c = outs[-1].corrections
    assert outs[-1].deadman and c[1] > 0 and c[3] > 0


def test_task_space_channels_and_signs():
    cfg = replace(CLEAN, space="task")
    _, outs, _ = _run(cfg, lambda t: 0.1, lambda t: cfg.normal_pitch_rad - 0.1, 1.0)
    c = outs[-1].corrections
    # [x_l, y_l, x_r, y_r]: backward lean -> feet forward (x > 0 with task_pitch_gain < 0), roll > 0 -> +y.
    assert c[0] == pytest.approx(c[2]) and c[1] == pytest.approx(c[3])
    assert c[0] == pytest.approx(cfg.task_scale_m_per_rad * cfg.task_pitch_gain * -0.1)
    assert c[1] == pytest.approx(cfg.task_scale_m_per_rad * cfg.task_roll_gain * 0.1)
    assert c[0] > 0 and c[1] > 0


def test_attention_lapses_release_the_deadman():
    cfg = replace(CLEAN, lapse_rate_hz=0.5, lapse_mean_s=1.0, seed=3)
    _, outs, teacher = _run(cfg, lambda t: 0.1, lambda t: cfg.normal_pitch_rad, 120.0)
    lapsed = np.array([o.lapsed for o in outs])
    deadman = np.array([o.deadman for o in outs])
    assert teacher.lapse_count >= 20
    assert not deadman[lapsed].any()
    assert deadman[~lapsed][20:].mean() > 0.9
    # Expected share of time lapsed: rate * mean / (1 + rate * mean) = 1/3.
    assert 0.2 < lapsed.mean() < 0.47


def test_tremor_is_band_limited_around_8_hz():
    cfg = replace(CLEAN, tremor_rad=0.05, seed=5)
    _, outs, _ = _run(cfg, lambda t: 0.1, lambda t: cfg.normal_pitch_rad, 60.0)
    roll_tilt = np.array([o.tilt_rad[0] for o in outs[100:]])
    noise = roll_tilt - 0.5
    assert 0.035 < noise.std() < 0.065
    spectrum = np.abs(np.fft.rfft(noise)) ** 2
    freqs = np.fft.rfftfreq(len(noise), TICK)
    peak = freqs[np.argmax(spectrum[1:]) + 1]
    assert 5.0 < peak < 11.0
    # Little power below 2 Hz (a slow drift would be a different error).
    assert spectrum[freqs < 2.0].sum() < 0.1 * spectrum.sum()


def test_hand_lag_makes_the_correction_smooth():
    cfg = replace(CLEAN, hand_time_constant_s=0.1)
    ts, outs, _ = _run(cfg, lambda t: 0.1 if t >= 1.0 else 0.0, lambda t: cfg.normal_pitch_rad, 3.0)
    c = np.array([o.corrections[0] for o in outs])
    on = ts >= 1.25
    # Rises over several ticks, no jump to the final value.
    assert 0 < c[on][0] < 0.5 * 0.05
    assert c[-1] == pytest.approx(0.05, rel=1e-3)


def test_config_errors_name_the_key():
    with pytest.raises(ValueError, match="reaction_delay_s"):
        WalkTeacherConfig(reaction_delay_s=-1)
    with pytest.raises(ValueError, match="space"):
        WalkTeacherConfig(space="cartesian")
    with pytest.raises(ValueError, match="teacher.toml.*bogus"):
        teacher_config_from_mapping({"bogus": 1}, file="teacher.toml")
    assert teacher_config_from_mapping({"reaction_delay_s": 0.3}).reaction_delay_s == 0.3


def _truth(roll: float, pitch: float, fallen: bool = False) -> GroundTruth:
    return GroundTruth(base_position_m=np.array([0.1, 0.0, 0.31]), base_rpy_rad=np.array([roll, pitch, 0.0]),
                       com_position_m=np.array([0.11, 0.0, 0.27]), fallen=fallen, distance_walked_m=0.1)


def test_truth_wire_round_trip_and_rejects():
    data = encode_truth(12, 34, _truth(0.1, -0.2, fallen=True))
    assert len(data) == SIZE
    msg = decode_truth(data)
    assert msg.tick == 12 and msg.t_send_mono_ns == 34 and msg.fallen
    assert np.allclose(msg.base_rpy_rad, [0.1, -0.2, 0.0], atol=1e-6)
    with pytest.raises(TruthWireError):
        decode_truth(data[:-1])
    with pytest.raises(TruthWireError):
        decode_truth(b"XXXX" + data[4:])
    assert truth_key(Keys().state).endswith("/state/truth")


def test_live_device_reacts_to_ground_truth_over_zenoh(tcp_port):
    keys = Keys(prefix="lbtest", robot="nao")
    cfg = replace(CLEAN, start_delay_s=0.0)
    robot = zenoh.open(make_config(listen=[loopback_endpoint(tcp_port)]))
    try:
        pub = robot.declare_publisher(truth_key(keys.state))
        device = create_device("walk_teacher", config=cfg, keys=keys, connect=[loopback_endpoint(tcp_port)])
        with device:
            readings = []
            t_end = time.monotonic() + 4.0
            k = 0
            while time.monotonic() < t_end:
                pub.put(encode_truth(k, time.monotonic_ns(), _truth(0.1, cfg.normal_pitch_rad - 0.1)))
                k += 1
                for _ in range(20):
                    readings.append(device.poll())
                    time.sleep(0.001)
                if device.truth_received > 20 and readings[-1].buttons[0]:
                    break
            counters = device.counters()
        assert counters["truth_received"] > 0
        held = [r for r in readings if r.buttons and r.buttons[0]]
        assert held, f"the device never intervened: {counters}"
        axes = np.array(held[-1].axes)
        # roll > 0 -> +roll tilt; backward lean -> +pitch tilt; axes are tilt / saturation, in [-1, 1].
        assert axes[0] == pytest.approx(0.5, abs=1e-6) and axes[1] == pytest.approx(0.2, abs=1e-6)
    finally:
        robot.close()


def test_live_device_start_delay_runs_from_its_first_sight_of_the_robot(tcp_port):
    # The teacher process is up 1.5 s before the robot's first ground truth (a slow daemon
    # start); with start_delay_s = 1 it still lets the robot walk 1 s before correcting.
    keys = Keys(prefix="lbtest", robot="late")
    cfg = replace(CLEAN, start_delay_s=1.0, reaction_delay_s=0.0)
    robot = zenoh.open(make_config(listen=[loopback_endpoint(tcp_port)]))
    try:
        pub = robot.declare_publisher(truth_key(keys.state))
        device = create_device("walk_teacher", config=cfg, keys=keys, connect=[loopback_endpoint(tcp_port)])
        with device:
            t_open = time.monotonic()
            while time.monotonic() < t_open + 1.5:
                assert not device.poll().buttons[0]
                time.sleep(0.002)
            first_held = t_first = None
            t_end = time.monotonic() + 4.0
            k = 0
            while time.monotonic() < t_end and first_held is None:
                pub.put(encode_truth(k, time.monotonic_ns(), _truth(0.1, cfg.normal_pitch_rad)))
                k += 1
                for _ in range(20):
                    if device.poll().buttons[0] and first_held is None:
                        first_held = time.monotonic()
                    time.sleep(0.001)
                if t_first is None and device.truth_received >= 1:
                    t_first = time.monotonic()
        assert first_held is not None and t_first is not None, device.counters()
        # Not before 1 s after the first ground truth arrived (a little slack for the loop).
        assert first_held - t_first >= 0.9, first_held - t_first
    finally:
        robot.close()


def test_device_without_ground_truth_never_intervenes(tcp_port):
    device = create_device("walk_teacher", connect=[loopback_endpoint(tcp_port)])
    readings = check_device(device, polls=30)
    assert not any(r.buttons[0] for r in readings)


def test_walk_teacher_through_the_real_teleop_publisher(tcp_port):
    """Ground truth in over Zenoh -> device -> profile -> 1 kHz publisher -> correction samples out."""
    import threading

    from robot_side.link.wire import CorrectionSpace, decode_correction
    from teleop.profiles import load_profile
    from teleop.publisher import main as publish

    keys = Keys(prefix="lbpub", robot=f"r{tcp_port}")
    cfg = replace(CLEAN, start_delay_s=0.0)
    received: list[bytes] = []
    with zenoh.open(make_config(listen=[loopback_endpoint(tcp_port)])) as robot:
        sub = robot.declare_subscriber(keys.correction, lambda s: received.append(s.payload.to_bytes()))
        truth_pub = robot.declare_publisher(truth_key(keys.state))
        stop = threading.Event()

        def broadcast_truth():  # what the daemon hook publishes, 50 Hz
            k = 0
            while not stop.is_set():
                truth_pub.put(encode_truth(k, time.monotonic_ns(), _truth(-0.1, cfg.normal_pitch_rad)))
                k += 1
                time.sleep(0.02)

        thread = threading.Thread(target=broadcast_truth, daemon=True)
        thread.start()
        device = create_device("walk_teacher", config=cfg, keys=keys, connect=[loopback_endpoint(tcp_port)])
        try:
            stats = publish(make_config(connect=[loopback_endpoint(tcp_port)]), keys, device=device,
                            profile=load_profile("walk_teacher_joint"), rate_hz=1000.0, seconds=1.5)
        finally:
            stop.set()
            thread.join()
        time.sleep(0.2)
        sub.undeclare()
    samples = [decode_correction(b) for b in received]
    assert stats.device_counters["truth_received"] > 10, stats
    held = [s for s in samples if s.deadman]
    assert held, "no sample with the deadman held"
    assert all(s.space is CorrectionSpace.JOINT for s in samples)
    # roll -0.1 rad -> tilt -0.5 -> gamma 0.1 -> -0.05 rad on both hip rolls; pitch on the normal lean -> 0.
    assert np.allclose(held[-1].values, [-0.05, 0.0, -0.05, 0.0], atol=1e-6)
    assert not samples[-1].deadman  # the publisher's release sample
