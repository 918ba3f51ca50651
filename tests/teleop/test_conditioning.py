import math

import pytest

from robot_side.link.wire import MAX_CORRECTION_ABS, CorrectionSpace
from teleop.conditioning import (
    SIGNAL_NAMES,
    Conditioner,
    DeadmanConfig,
    SignalConfig,
    SignalSource,
    apply_deadzone,
    buttons_mask,
)
from teleop.devices.protocol import DeviceReading
from teleop.filters import LowPass

JOINT = SIGNAL_NAMES[CorrectionSpace.JOINT]


def conditioner(first: SignalConfig, deadman: DeadmanConfig = DeadmanConfig()) -> Conditioner:
    rest = [SignalConfig(n, SignalSource("zero")) for n in JOINT[1:]]
    return Conditioner(CorrectionSpace.JOINT, (first, *rest), deadman)


def reading(axes=(0.0,), buttons=(True,), t_ns=0, connected=True, **kw) -> DeviceReading:
    return DeviceReading(t_ns, connected, tuple(axes), tuple(buttons), **kw)


def test_deadzone_zeroes_inside_and_is_continuous_outside():
    assert apply_deadzone(0.05, 0.1) == 0.0
    assert apply_deadzone(-0.1, 0.1) == 0.0
    assert apply_deadzone(0.5, 0.1) == pytest.approx(0.4)
    assert apply_deadzone(-0.5, 0.1) == pytest.approx(-0.4)
    assert apply_deadzone(0.1000001, 0.1) == pytest.approx(0.0, abs=1e-6)


def test_scale_offset_invert_clamp_in_order():
    c = conditioner(SignalConfig("C_roll_left", SignalSource.parse("axis:0"), scale=0.1, offset=0.01,
                                 deadzone=0.1, invert=True, clamp=0.05))
    # 0.6 -> deadzone 0.5 -> invert -0.5 -> *0.1 = -0.05 -> +0.01 = -0.04
    assert c(reading((0.6,))).values[0] == pytest.approx(-0.04)
    # -1.0 -> -0.9 -> 0.9 -> 0.09 + 0.01 = 0.10 -> clamped to 0.05
    assert c(reading((-1.0,))).values[0] == pytest.approx(0.05)
    assert c(reading((0.05,))).values[0] == pytest.approx(0.01)  # inside the deadzone: offset only
    assert c(reading((0.6,))).raw[0] == pytest.approx(0.6)


def test_output_never_exceeds_wire_limit():
    c = conditioner(SignalConfig("C_roll_left", SignalSource.parse("axis:0"), scale=100.0))
    assert c(reading((1.0,))).values[0] == MAX_CORRECTION_ABS
    assert c(reading((-1.0,))).values[0] == -MAX_CORRECTION_ABS


def test_lowpass_step_response_reaches_63_percent_at_tau():
    fc = 5.0
    lp = LowPass(fc)
    tau_s = 1.0 / (2 * math.pi * fc)
    lp.update(0.0, 0)
    dt_ns = 1_000_000
    y = 0.0
    n_tau = int(round(tau_s * 1e9 / dt_ns))
    for k in range(1, n_tau + 1):
        y = lp.update(1.0, k * dt_ns)
    assert y == pytest.approx(1 - math.exp(-1), abs=0.01)
    for k in range(n_tau + 1, 10 * n_tau):
        y = lp.update(1.0, k * dt_ns)
    assert y == pytest.approx(1.0, abs=1e-3)


def test_lowpass_in_the_chain_and_reset_on_disconnect():
    c = conditioner(SignalConfig("C_roll_left", SignalSource.parse("axis:0"), lowpass_hz=2.0))
    assert c(reading((0.0,), t_ns=0)).values[0] == 0.0
    v = c(reading((1.0,), t_ns=10_000_000)).values[0]
    assert 0.0 < v < 0.2  # filtered, not the step
    gone = c(reading((), (), t_ns=20_000_000, connected=False))
    assert gone.values == (0.0, 0.0, 0.0, 0.0) and not gone.deadman
    # After a reconnect the filter starts from the first new sample, not from stale state.
    assert c(reading((0.7,), t_ns=30_000_000)).values[0] == pytest.approx(0.7)


def test_deadman_required_not_required_and_disconnected():
    sig = SignalConfig("C_roll_left", SignalSource.parse("axis:0"))
    req = conditioner(sig, DeadmanConfig(required=True, button=1))
    assert not req(reading((0.2,), (True, False))).deadman
    assert req(reading((0.2,), (False, True))).deadman
    assert not req(reading((0.2,), (True,))).deadman  # button missing -> not held
    free = conditioner(sig, DeadmanConfig(required=False))
    assert free(reading((0.2,), ())).deadman
    assert not free(reading((), (), connected=False)).deadman


def test_sources_button_pair_hat_orientation():
    assert SignalSource.parse("buttons:2,3").read(reading((), (False, False, True, False))) == 1.0
    assert SignalSource.parse("buttons:2,3").read(reading((), (False, False, True, True))) == 0.0
    assert SignalSource.parse("buttons:2,3").read(reading((), (False, False, False, True))) == -1.0
    assert SignalSource.parse("hat:0.y").read(reading((), (), hats=((1, -1),))) == -1.0
    assert SignalSource.parse("hat:0.x").read(reading((), (), hats=((1, -1),))) == 1.0
    r = reading((), (), orientation_rad={"nunchuk": {"roll": 0.3, "pitch": -0.2}})
    assert SignalSource.parse("orientation:nunchuk.pitch").read(r) == -0.2
    assert SignalSource.parse("orientation:wiimote.roll").read(r) == 0.0  # absent -> 0
    assert not SignalSource.parse("orientation:wiimote.roll").available(r)
    with pytest.raises(ValueError, match="allowed forms"):
        SignalSource.parse("orientation:wiimote.yaw")
    for text in ("axis:3", "orientation:wiimote.roll", "buttons:4,5", "hat:1.x", "zero"):
        assert str(SignalSource.parse(text)) == text


def test_buttons_mask_and_signal_order_enforced():
    assert buttons_mask((True, False, True)) == 0b101
    with pytest.raises(ValueError):
        Conditioner(CorrectionSpace.TASK, tuple(SignalConfig(n, SignalSource("zero")) for n in JOINT))
