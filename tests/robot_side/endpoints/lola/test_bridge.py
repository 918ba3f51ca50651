"""LoLA: the message checks, the bridge's interpolation, and a hostile LoLA on a real socket."""

from __future__ import annotations

import socket
import threading
import time

import msgpack
import numpy as np
import pytest

from robot_side.endpoints.lola import shared_memory as L
from robot_side.endpoints.protocol import EndpointError
from robot_side.endpoints.lola.bridge import Interpolator
from robot_side.endpoints.lola.endpoint import LolaEndpoint, parse_lola_url
from robot_side.endpoints.lola.messages import (
    LOLA_JOINT_NAMES,
    SENSOR_LENGTHS,
    LolaWireError,
    decode_sensor_map,
    encode_sensor_map,
)
from robot_side.nao_model.body import JOINT_INDEX


def sensor_values(**changes) -> dict:
    """A plausible standing V6 sensor map; each joint's position is its LoLA index / 100 rad."""
    values = {key: [0.0] * n for key, n in SENSOR_LENGTHS.items()}
    values["Position"] = [i / 100.0 for i in range(len(LOLA_JOINT_NAMES))]
    values["Stiffness"] = [1.0] * len(LOLA_JOINT_NAMES)
    values["Accelerometer"] = [0.0, 0.0, -9.81]
    values["Battery"] = [0.9, 0.0, -0.8, 30.0]
    values["FSR"] = [0.6] * 8
    values["Temperature"] = [35.0] * len(LOLA_JOINT_NAMES)
    values.update(changes)
    return values


def test_a_sensor_map_round_trips_and_joints_land_on_their_names():
    smap = decode_sensor_map(encode_sensor_map(sensor_values()))
    body = smap.body("Position")
    for i, name in enumerate(LOLA_JOINT_NAMES):
        assert body[JOINT_INDEX[name]] == pytest.approx(i / 100.0, abs=1e-6), name
    # One motor for both hips: RHipYawPitch reads LHipYawPitch.
    assert body[JOINT_INDEX["RHipYawPitch"]] == body[JOINT_INDEX["LHipYawPitch"]]


@pytest.mark.parametrize("data, reason", [
    (encode_sensor_map(sensor_values())[:300], "truncated"),
    (msgpack.packb([1.0, 2.0]), "must be a msgpack map"),
    (msgpack.packb({k: v for k, v in sensor_values().items() if k != "Position"}), "'Position' is missing"),
    (encode_sensor_map(sensor_values(Position=[0.0] * 24)), "24 values, expected 25"),
    (msgpack.packb({**sensor_values(), "Gyroscope": [0.0, float("nan"), 0.0]}), "not finite"),
    (msgpack.packb({**sensor_values(), "FSR": ["a"] * 8}), "str is not a number"),
    (msgpack.packb({**sensor_values(), "Angles": [True, 0.0]}), "bool is not a number"),
    (msgpack.packb({**sensor_values(), "Stiffness": [3.0] * 25}), "outside 0..1"),
    (msgpack.packb({**sensor_values(), "Touch": [0] * 1000}), "not msgpack: .*exceeds"),
    (msgpack.packb({**sensor_values(), "Touch": [0.0] * 100000}), "901451 bytes"),
    (encode_sensor_map(sensor_values()) + b"\x01", "bytes after the map"),
    (b"\xc1\xc1\xc1", "not msgpack"),
])
def test_hostile_sensor_maps_are_refused_with_a_reason(data, reason):
    with pytest.raises(LolaWireError, match=reason.replace("(", r"\(")):
        decode_sensor_map(data)


def test_urls():
    assert parse_lola_url("lola") == "/tmp/robocup"
    assert parse_lola_url("lola:///run/lola.sock") == "/run/lola.sock"
    for bad in ("lola://relative", "lola://", "lolax"):
        with pytest.raises(ValueError, match="lola:///PATH"):
            parse_lola_url(bad)


def test_an_option_out_of_range_names_the_file_the_key_and_the_range(tmp_path):
    from robot_side.config import ConfigError, load_config

    cfg = tmp_path / "lola.toml"
    cfg.write_text('[endpoint]\nurl = "lola"\n[endpoint.options]\ntarget_timeout_ms = 12.0\n')
    with pytest.raises(ConfigError) as exc:
        load_config(cfg)
    assert str(exc.value) == (f"{cfg}: [endpoint.options] target_timeout_ms = 12.0: allowed range is 24.0 .. 1000.0 "
                              "(ms)")
    with pytest.raises(ValueError, match=r"^stiffness = 1.5: allowed range is 0.0 \.\. 1.0"):
        LolaEndpoint(stiffness=1.5)
    assert LolaEndpoint(stiffness=0, period_s=0.012).options.stiffness == 0.0


def test_the_interpolation_lies_between_two_commands_and_never_beyond():
    interp = Interpolator()
    a, b = np.zeros(26), np.ones(26)
    t0 = 1_000_000_000
    interp.update(L.Targets(t0, 1, a, a))
    interp.update(L.Targets(t0 + 20_000_000, 2, b, b))
    for dt_ms, expected in ((0, 0.0), (5, 0.25), (10, 0.5), (20, 1.0), (35, 1.0), (500, 1.0)):
        q, k = interp.at(t0 + 20_000_000 + dt_ms * 1_000_000)
        assert q[0] == pytest.approx(expected) and k[0] == pytest.approx(expected), dt_ms
    # The same command read again changes nothing.
    interp.update(L.Targets(t0 + 20_000_000, 2, b, b))
    assert interp.previous.count == 1


def test_the_link_round_trips_targets_and_sensors():
    link = L.LolaLink.create()
    try:
        other = L.LolaLink.attach(link.path, unlink=False)
        assert other.read_targets() is None and other.read_sensors() is None
        q = np.linspace(-1, 1, 26)
        link.write_targets(q, np.full(26, 0.5), armed=False)
        t = other.read_targets()
        assert np.array_equal(t.position_rad, q) and not t.armed and t.count == 1
        values = {k: np.asarray(v, dtype=float) for k, v in sensor_values().items()}
        other.write_sensors(123, 7, values)
        s = link.read_sensors()
        assert s.t_ns == 123 and s.frame == 7 and np.array_equal(s.values["Accelerometer"], [0.0, 0.0, -9.81])
        # A writer stopped mid-write (odd sequence) never hangs a reader: it gets "not now".
        link.header[1] += 1
        assert other.read_targets() is None
        link.header[1] += 1
        assert other.read_targets().count == 1
        other.set_state(L.RESTING, L.CAUSE_STALLED, "no target for 120 ms")
        assert link.state == L.RESTING and link.cause == L.CAUSE_STALLED and link.message == "no target for 120 ms"
    finally:
        link.remove()


class FakeLola:
    """A LoLA socket that serves good maps, then whatever bytes the test gives, and records the answers."""

    def __init__(self, path: str, frames: list[bytes], *, good_first: int = 40) -> None:
        self.path = path
        self.script = [encode_sensor_map(sensor_values())] * good_first + frames
        self.answers: list[dict] = []
        self.listener = socket.socket(socket.AF_UNIX, socket.SOCK_STREAM)
        self.listener.bind(path)
        self.listener.listen(1)
        self.thread = threading.Thread(target=self._serve, daemon=True)
        self.done = threading.Event()
        self.thread.start()

    def _serve(self) -> None:
        conn, _ = self.listener.accept()
        reader = msgpack.Unpacker(raw=False)
        i = 0
        next_t = time.monotonic()
        try:
            while not self.done.is_set():
                conn.sendall(self.script[i] if i < len(self.script) else encode_sensor_map(sensor_values()))
                i += 1
                next_t += 0.012
                # Collect answers until the next frame is due (LoLA's 12 ms, whatever the client does).
                while (remaining := next_t - time.monotonic()) > 0:
                    conn.settimeout(remaining)
                    try:
                        data = conn.recv(65536)
                    except TimeoutError:
                        break
                    if not data:
                        return
                    reader.feed(data)
                    self.answers.extend(reader)
        except OSError:
            pass
        finally:
            conn.close()

    def close(self) -> None:
        self.done.set()
        self.thread.join(timeout=5)
        self.listener.close()


@pytest.mark.parametrize("bad, reason", [
    (encode_sensor_map(sensor_values(Position=[0.0] * 24)), "24 values, expected 25"),
    (encode_sensor_map(sensor_values())[:200], "truncated sensor map"),
    (msgpack.packb({**sensor_values(), "Position": [1e9] + [0.0] * 24, "Accelerometer": ["x", 0, 0]}),
     "not a number"),
])
def test_a_hostile_lola_is_a_clear_error_and_never_a_wrong_joint(lola_socket_path, bad, reason):
    fake = FakeLola(str(lola_socket_path), [bad, bad, bad])
    ep = LolaEndpoint(url=f"lola://{lola_socket_path}", stiffness_ramp_s=0.1)
    seen: list[np.ndarray] = []
    try:
        with ep:
            with pytest.raises(EndpointError, match=reason.replace("(", r"\(")) as info:
                for _ in range(300):
                    frame = ep.read_sensors()
                    seen.append(frame.joint_positions_rad)
                    ep.command_joints(frame.joint_positions_rad)
                    time.sleep(0.02)
            assert "LoLA" in str(info.value)
    finally:
        fake.close()
    expected = decode_sensor_map(encode_sensor_map(sensor_values())).body("Position")
    # Every frame the daemon saw was a good one, joint for joint.
    assert seen and all(np.allclose(q, expected, atol=1e-6) for q in seen)
    # The bridge kept answering with real actuator maps (no crash), and went on to rest the robot.
    assert len(fake.answers) > 40
    assert all(len(a["Position"]) == 25 and len(a["Stiffness"]) == 25 for a in fake.answers)
    assert fake.answers[-1]["Stiffness"][0] < 1.0
    assert ep.bridge_counters["malformed"] >= 1
