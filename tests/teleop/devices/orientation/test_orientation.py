import math
import statistics
import time

import pytest
from evdev import AbsInfo, ecodes

from teleop.devices import DeviceError, create_device
from teleop.devices.orientation.configuration_orientation import (
    NUNCHUK,
    WIIMOTE,
    OrientationConfig,
)
from teleop.devices.orientation.evdev_source import (
    EV_ABS,
    EV_KEY,
    EvdevController,
    accel_vector_g,
    apply_events,
    find_device,
    normalized_axis,
)
from teleop.devices.orientation.gravity import (
    accel_from_roll_pitch,
    roll_pitch_from_accel,
)
from teleop.devices.orientation.orientation import OrientationDevice
from teleop.devices.orientation.synthetic import (
    SyntheticAccelerometer,
    SyntheticOrientationDevice,
)


@pytest.mark.parametrize(
    "vector, roll, pitch",
    [
        ((0.0, 0.0, 1.0), 0.0, 0.0),
        ((0.0, 1.0, 0.0), math.pi / 2, 0.0),  # rolled 90 deg: gravity along +y
        ((0.0, -1.0, 0.0), -math.pi / 2, 0.0),
        ((-1.0, 0.0, 0.0), 0.0, math.pi / 2),  # pitched 90 deg nose down: gravity along -x
        ((0.0, 0.5, math.sqrt(3) / 2), math.pi / 6, 0.0),
        ((-0.5, 0.0, math.sqrt(3) / 2), 0.0, math.pi / 6),
        ((0.0, 0.0, 9.81), 0.0, 0.0),  # the unit does not matter
    ],
)
def test_gravity_to_roll_pitch_known_angles(vector, roll, pitch):
    r, p = roll_pitch_from_accel(*vector)
    assert r == pytest.approx(roll, abs=1e-9)
    assert p == pytest.approx(pitch, abs=1e-9)


def test_round_trip_over_a_grid():
    for roll_deg in range(-80, 81, 20):
        for pitch_deg in range(-80, 81, 20):
            roll, pitch = math.radians(roll_deg), math.radians(pitch_deg)
            r, p = roll_pitch_from_accel(*accel_from_roll_pitch(roll, pitch, g=3.7))
            assert (r, p) == pytest.approx((roll, pitch), abs=1e-9)


def test_synthetic_device_filters_noise_and_tracks_the_angle():
    noisy = 0.05
    dev = SyntheticOrientationDevice(OrientationConfig(cutoff_hz=5.0), noise_g=noisy,
                                     schedules={"wiimote": (0.4, -0.2), "nunchuk": (-0.3, 0.25)})
    rolls = []
    with dev:
        t_end = time.monotonic() + 0.8
        while time.monotonic() < t_end:
            r = dev.poll()
            rolls.append(r.orientation_rad["wiimote"]["roll"])
            time.sleep(0.001)
        assert r.connected
        assert r.orientation_rad["nunchuk"]["roll"] == pytest.approx(-0.3, abs=0.03)
        assert r.orientation_rad["nunchuk"]["pitch"] == pytest.approx(0.25, abs=0.03)
    settled = rolls[len(rolls) // 2:]
    assert statistics.fmean(settled) == pytest.approx(0.4, abs=0.02)
    # Unfiltered, the roll from 0.05 g noise per axis scatters by ~0.05 rad.
    raw = SyntheticAccelerometer("x", (0.4, -0.2), noise_g=noisy, seed=3)
    raw_rolls = [roll_pitch_from_accel(*raw.vector(0.0))[0] for _ in range(len(settled))]
    assert statistics.pstdev(settled) < 0.4 * statistics.pstdev(raw_rolls)


def test_half_a_pair_is_disconnected_without_deadman():
    dev = SyntheticOrientationDevice(noise_g=0.0)
    with dev:
        dev.accelerometers[0].buttons[0] = True  # B held on the Wiimote
        assert dev.poll().buttons[0]
        dev.accelerometers[1].connected = False  # Nunchuk unplugged
        r = dev.poll()
        assert not r.connected and not any(r.buttons) and r.orientation_rad == {}
        dev.accelerometers[1].connected = True
        assert dev.poll().connected


def test_event_conversion_is_pure_and_uses_resolution():
    absinfo = {
        ecodes.ABS_X: AbsInfo(0, -32768, 32767, 0, 0, 8192),  # hid-playstation style: units per g
        ecodes.ABS_Y: AbsInfo(0, -32768, 32767, 0, 0, 8192),
        ecodes.ABS_Z: AbsInfo(8192, -32768, 32767, 0, 0, 8192),
    }
    state = {c: i.value for c, i in absinfo.items()}
    events = [(EV_ABS, ecodes.ABS_X, -4096), (EV_ABS, ecodes.ABS_Z, 7094), (0, 0, 0),
              (EV_KEY, ecodes.BTN_B, 1), (EV_KEY, ecodes.BTN_A, 1), (EV_KEY, ecodes.BTN_A, 0)]
    state2, keys = apply_events(state, frozenset(), events)
    assert state[ecodes.ABS_X] == 0  # the input is not modified
    assert keys == {ecodes.BTN_B}
    ax, ay, az = accel_vector_g(state2, (ecodes.ABS_X, ecodes.ABS_Y, ecodes.ABS_Z), absinfo)
    assert (ax, ay, az) == pytest.approx((-0.5, 0.0, 7094 / 8192))
    roll, pitch = roll_pitch_from_accel(ax, ay, az)
    assert pitch == pytest.approx(math.radians(30), abs=0.01)
    # No resolution (hid-wiimote): the default scale applies, and a sign flip is honoured.
    wi = {c: AbsInfo(0, -500, 500, 0, 0, 0) for c in (ecodes.ABS_RX, ecodes.ABS_RY, ecodes.ABS_RZ)}
    v = accel_vector_g({ecodes.ABS_RX: 0, ecodes.ABS_RY: 50, ecodes.ABS_RZ: 100},
                       (ecodes.ABS_RX, ecodes.ABS_RY, ecodes.ABS_RZ), wi,
                       signs=(1.0, -1.0, 1.0), default_units_per_g=100.0)
    assert v == pytest.approx((0.0, -0.5, 1.0))
    assert normalized_axis(128, AbsInfo(0, 0, 255, 0, 0, 0)) == pytest.approx(0.0039, abs=1e-3)
    assert normalized_axis(-10, AbsInfo(0, 0, 255, 0, 0, 0)) == -1.0


def test_no_motion_sensor_is_a_clear_error():
    with pytest.raises(DeviceError) as info:
        find_device(WIIMOTE.accel_devices, what="orientation controller 'wiimote'")
    assert "Nintendo Wii Remote Accelerometer" in str(info.value)
    with pytest.raises(DeviceError, match="Nintendo Wii Remote Nunchuk"):
        OrientationDevice(OrientationConfig(controllers=(NUNCHUK,))).__enter__()
    with pytest.raises(DeviceError, match="Nintendo Wii Remote"):
        with create_device("wiimote"):
            pass
    # A controller that is gone reads as None (it is looked for again later), never raises.
    assert EvdevController(WIIMOTE).read() is None


def test_axis_map_brings_the_wiimote_frame_into_ours():
    # Wiimote frame (wiibrew): X left, Y forward, Z up. Nose pitched down 30 deg: gravity's
    # reaction has a negative forward component (sensor Y), which is our x.
    codes = (ecodes.ABS_RX, ecodes.ABS_RY, ecodes.ABS_RZ)
    info = {c: AbsInfo(0, -500, 500, 0, 0, 0) for c in codes}
    sensor = {ecodes.ABS_RX: 0, ecodes.ABS_RY: -50, ecodes.ABS_RZ: 87}
    v = accel_vector_g(sensor, codes, info, axis_map=WIIMOTE.axis_map, signs=WIIMOTE.axis_signs)
    assert v == pytest.approx((-0.5, 0.0, 0.87))
    assert roll_pitch_from_accel(*v)[1] == pytest.approx(math.radians(30), abs=0.01)


def test_controller_spec_validation():
    from teleop.devices.orientation.configuration_orientation import ControllerSpec

    with pytest.raises(ValueError, match="permutation"):
        ControllerSpec("x", ("*",), axis_map=(0, 0, 2))
    with pytest.raises(ValueError, match="duplicate"):
        OrientationConfig(controllers=(WIIMOTE, WIIMOTE))
    with pytest.raises(ValueError, match="cutoff_hz"):
        OrientationConfig(cutoff_hz=0.0)
