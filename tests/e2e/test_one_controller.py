"""One controller at a time and the emergency stop, with live `mrmc teleop`, `mrmc stop` and
`mrmc estop` processes over Zenoh on loopback, the daemon in this process, the .rrd read back."""

from __future__ import annotations

import dataclasses
import json
import signal
import subprocess
import sys
import threading
import time
from pathlib import Path

import numpy as np

from robot_side.config import EndpointConfig, load_config
from robot_side.daemon import RobotDaemon
from robot_side.safety.limits import safe_posture
from robot_side.link.transport import loopback_endpoint
from tools.logs.reader import RrdLog
from tools.review.summary import format_summary, summarize
from tools.ops.scripted_session import free_tcp_port
from tools.logs.walk_log import read_walk_log

REPO = Path(__file__).resolve().parents[2]
A, B = 0xA0A0, 0xB0B0
PERIOD_MS = 20.0


def _profile(tmp_path: Path, name: str, roll: float) -> Path:
    """A constant correction (C_roll_left = roll), deadman not required: it asks for the lease at once."""
    lines = [f'description = "constant {roll}"', 'device = "any"', 'space = "joint"',
             "[deadman]", "required = false", "[stop]", "button = 1"]
    for sig in ("C_roll_left", "C_pitch_left", "C_roll_right", "C_pitch_right"):
        lines += [f"[signals.{sig}]", 'source = "zero"', f"offset = {roll if sig == 'C_roll_left' else 0.0}"]
    path = tmp_path / f"{name}.toml"
    path.write_text("\n".join(lines) + "\n")
    return path


def _mrmc(*args: str) -> subprocess.Popen:
    return subprocess.Popen([sys.executable, "-m", "tools.cli", *args], cwd=REPO, stdout=subprocess.PIPE,
                            stderr=subprocess.PIPE, text=True)


def _teleop(port: int, profile: Path, sender: int) -> subprocess.Popen:
    return _mrmc("teleop", "--device", "scripted", "--script", "idle", "--profile", str(profile),
                 "--connect", loopback_endpoint(port), "--sender-id", str(sender), "--json")


def _until(cond, timeout_s: float, what: str) -> None:
    deadline = time.monotonic() + timeout_s
    while not cond():
        assert time.monotonic() < deadline, f"timed out waiting for {what}"
        time.sleep(0.005)


def _config(port: int, **safety):
    base = load_config()
    return dataclasses.replace(
        base, endpoint=EndpointConfig(url="standin"),
        zenoh=dataclasses.replace(base.zenoh, listen=(loopback_endpoint(port),)),
        safety=dataclasses.replace(base.safety, **safety) if safety else base.safety)


def _run_with(daemon: RobotDaemon, script) -> tuple:
    stop = threading.Event()
    out: dict = {}

    def body():
        try:
            script(out)
        except BaseException as exc:  # noqa: BLE001 - re-raised in the test thread
            out["error"] = exc
        finally:
            stop.set()

    t = threading.Thread(target=body)
    t.start()
    summary = daemon.run(seconds=120.0, stop_event=stop)
    t.join()
    if "error" in out:
        raise out["error"]
    return summary, out


def _finish(proc: subprocess.Popen) -> dict:
    proc.send_signal(signal.SIGINT)
    stdout, _ = proc.communicate(timeout=20)
    return json.loads(stdout.strip().splitlines()[-1])


def test_two_teleops_one_lease_and_takeover_after_sigkill(tmp_path):
    port = free_tcp_port()
    rrd = tmp_path / "two.rrd"
    pa, pb = _profile(tmp_path, "a", 0.05), _profile(tmp_path, "b", -0.05)
    with RobotDaemon(_config(port), record_path=rrd) as daemon:
        lease = daemon.intake.lease

        def script(out):
            ta = _teleop(port, pa, A)
            try:
                _until(lambda: lease.holder == A, 30, "teleop A to take the lease")
                tb = _teleop(port, pb, B)
                _until(lambda: daemon.intake.lease.refused > 500, 30, "teleop B's samples")
                time.sleep(1.0)
                out["a_held_at_kill"] = lease.holder == A
                out["t_kill_ns"] = time.monotonic_ns()
                ta.kill()  # SIGKILL: no release sample, the stream just stops
                ta.wait()
                _until(lambda: lease.holder == B, 5,
                       f"teleop B to take over (B alive: {tb.poll() is None}; intake {daemon.intake.counters()})")
                time.sleep(0.5)
                out["b"] = _finish(tb)
            finally:
                if ta.poll() is None:
                    ta.kill()

        summary, out = _run_with(daemon, script)
    log = RrdLog.load(rrd)
    holder = log.series("robot/lease").values[:, 0]
    tick_ns = log.series("robot/lease", index="time").index
    applied = log.series("robot/correction/applied").values[:, 0]
    samples = log.series("teacher/samples", index="teacher_time")
    sender, admitted = samples.values[:, 5], samples.values[:, 6]
    # While A holds the lease, not one tick applies B's correction (of the opposite sign), and the
    # reverse; a tick applies only its holder's correction.
    a_ticks = holder == float(A)
    b_ticks = holder == float(B)
    assert a_ticks.sum() > 20 and b_ticks.sum() > 10
    assert np.allclose(applied[a_ticks & (applied != 0)], 0.05, atol=1e-6)
    assert np.allclose(applied[b_ticks & (applied != 0)], -0.05, atol=1e-6)
    # Every B sample drained on a tick that A held (from the tick before) was refused.
    sample_tick = log.series("teacher/samples", index="tick").index
    a_held = np.zeros(len(holder), dtype=bool)
    a_held[1:] = a_ticks[1:] & a_ticks[:-1]
    b_while_a = (sender == float(B)) & a_held[sample_tick]
    assert b_while_a.sum() > 300 and not admitted[b_while_a].any()
    # After SIGKILL A never holds it again: B takes over (B's own exit at the end frees it: -1).
    last_a = int(np.flatnonzero(a_ticks).max())
    first_b = last_a + 1 + int(np.argmax(b_ticks[last_a + 1:]))
    assert b_ticks[first_b] and set(holder[last_a + 1:].tolist()) <= {float(B), -1.0}
    # A's stream as the lease saw it: its last admitted sample, its last before SIGKILL. (On a
    # starved machine a teleop may stall past the staleness timeout before that: the lease then
    # changes hands earlier too, and the invariants above still hold.)
    a_last_ns = samples.index[(sender == float(A)) & (admitted == 1.0)].max()
    print(f"A held the lease until SIGKILL: {out['a_held_at_kill']}; lease changes {len(summary.lease['events'])}; "
          f"B samples refused while A held it: {b_while_a.sum()}")
    # Takeover: on the first tick that polls B's first sample received after A's stream went stale
    # (the lease's staleness is the intake's: 100 ms less two periods, see RobotDaemon).
    stale_ns = daemon.intake.lease.staleness_timeout_ns
    b_times = samples.index[sender == float(B)]
    t_b = b_times[b_times > a_last_ns + stale_ns].min()
    # (arrival times are estimates from the sender's clock: the tick that drained it may be the next)
    assert int(np.argmax(tick_ns >= t_b)) <= first_b <= int(np.argmax(tick_ns >= t_b)) + 1
    takeover_ms = (tick_ns[first_b] - a_last_ns) / 1e6
    print(f"takeover {takeover_ms:.1f} ms after A's last sample (lease staleness {stale_ns / 1e6:.0f} ms, "
          f"B's next sample {(t_b - a_last_ns - stale_ns) / 1e6:.1f} ms later, one tick {PERIOD_MS} ms)")
    assert takeover_ms <= daemon.config.intake.staleness_timeout_ms + PERIOD_MS or t_b - a_last_ns > 110e6
    # B saw the robot held by another teacher, then held it.
    b = out["b"]
    assert b["held_by_other_ticks"] > 300 and b["robot_status"] == "holder"
    taken = [e for e in summary.lease["events"] if e["cause"] == "taken"]
    assert summary.lease["grants"] >= 2 and taken[-1]["holder"] == B
    assert summary.rejected_by_reason.get("not_lease_holder", 0) > 500
    # mrmc review splits the interventions by teacher.
    review = summarize(read_walk_log(rrd))
    teachers = {t["teacher_id"]: t for t in review["teachers"]}
    assert set(teachers) == {A, B}
    assert teachers[A]["intervening_ticks"] == int((a_ticks & (applied != 0)).sum()) > 20
    assert teachers[B]["intervening_ticks"] == int((b_ticks & (applied != 0)).sum()) > 10
    assert sum(t["intervening_ticks"] for t in teachers.values()) == review["intervening_ticks"]
    assert f"teacher {A:08x}" in format_summary(review)


def test_mrmc_stop_holds_the_safe_posture_and_nothing_applies_after(tmp_path):
    port = free_tcp_port()
    rrd = tmp_path / "stop.rrd"
    with RobotDaemon(_config(port), record_path=rrd) as daemon:
        def script(out):
            ta = _teleop(port, _profile(tmp_path, "a", 0.05), A)
            try:
                _until(lambda: daemon.intake.lease.holder == A, 30, "teleop A to take the lease")
                time.sleep(0.5)
                stopper = _mrmc("stop", "--connect", loopback_endpoint(port), "--sender-id", str(0x5709), "--json")
                out["stop_stdout"], _ = stopper.communicate(timeout=30)
                out["stop_rc"] = stopper.returncode
                time.sleep(0.5)  # the holder keeps streaming: nothing of it may apply now
                out["a"] = _finish(ta)
            finally:
                if ta.poll() is None:
                    ta.kill()

        summary, out = _run_with(daemon, script)
    assert out["stop_rc"] == 0, out
    result = json.loads(out["stop_stdout"])
    assert result["confirmed"] and result["stopped_by"] == 0x5709
    stop = summary.stop
    assert stop["stopped"] and stop["cause"] == "stop_command" and stop["stopped_by"] == 0x5709
    k = stop["stop_tick"]
    log = RrdLog.load(rrd)
    stopped = log.series("robot/stop").values
    applied = log.series("robot/correction/applied").values
    model = log.series("robot/action/model").values
    assert not stopped[:k, 1].any() and stopped[k:, 0].all() and stopped[k:, 1].all()
    assert np.abs(applied[:k, 0]).max() > 0.04          # the holder was correcting before
    assert np.all(applied[k:] == 0.0) and len(applied) - k > 20
    assert np.allclose(model[k:], safe_posture())       # the crouch from the first tick after receipt
    a = out["a"]
    assert a["robot_stopped"] and any("EMERGENCY STOPPED" in w for w in a["link_warnings"])


def test_killing_the_estop_endpoint_stops_the_robot_within_heartbeat_plus_a_tick(tmp_path):
    port = free_tcp_port()
    heartbeat_ms = 200.0
    with RobotDaemon(_config(port, estop_heartbeat_ms=heartbeat_ms)) as daemon:
        def script(out):
            _until(lambda: daemon.last_stop is not None, 10, "the first tick")
            out["waited"] = daemon.last_stop.waiting
            estop = _mrmc("estop", "--connect", loopback_endpoint(port), "--period-ms", "50", "--sender-id", "4242")
            try:
                _until(lambda: not daemon.last_stop.waiting, 30, "the E-stop endpoint's first check-in")
                time.sleep(1.0)
                out["running_ok"] = not daemon.last_stop.holding
                out["t_kill_ns"] = time.monotonic_ns()
                estop.kill()
                estop.wait()
                _until(lambda: daemon.last_stop.stopped, 5, "the heartbeat stop")
                time.sleep(0.2)
            finally:
                if estop.poll() is None:
                    estop.kill()

        summary, out = _run_with(daemon, script)
    assert out["waited"] and out["running_ok"]
    stop = summary.stop
    assert stop["cause"] == "estop_heartbeat_lost" and stop["stopped_by"] == 4242
    delay_ms = (stop["stop_mono_ns"] - out["t_kill_ns"]) / 1e6
    print(f"heartbeat stop {delay_ms:.1f} ms after SIGKILL (heartbeat {heartbeat_ms} ms + one tick {PERIOD_MS} ms)")
    assert 0 < delay_ms <= heartbeat_ms + PERIOD_MS


def test_teleop_shows_why_the_robot_rejects_its_samples(tmp_path):
    """A joint-space teacher at a task-space robot: the state broadcast says `space` for that
    sender, and `mrmc teleop` reports it (while running and in its summary)."""
    port = free_tcp_port()
    base = _config(port)
    config = dataclasses.replace(base, correction=dataclasses.replace(base.correction, space="task"))
    with RobotDaemon(config) as daemon:
        def script(out):
            ta = _teleop(port, _profile(tmp_path, "a", 0.05), A)
            try:
                _until(lambda: daemon.intake.counters().rejected.get("space", 0) > 200, 30, "rejected samples")
                time.sleep(0.5)
                out["a"] = _finish(ta)
            finally:
                if ta.poll() is None:
                    ta.kill()

        summary, out = _run_with(daemon, script)
    a = out["a"]
    assert summary.corrected_ticks == 0 and a["robot_status"] == "space"
    assert a["robot_rejections"]["space"] > 10
    assert any("rejects this teacher's samples: space" in w for w in a["link_warnings"])
