import re

import numpy as np
import pytest

from robot_side.common.validation import ConfigError
from robot_side.walk.cycle import MODEL_SENSOR_NAMES, default_cycle_path, load_cycle
from sim_bridge.walk_capture import CaptureConfig, capture_cycle


def test_capture_is_deterministic_and_round_trips(tmp_path):
    config = CaptureConfig(walks=1, seed=11, seconds=5.0, skip_cycles=1, uncertainty="default")
    a = capture_cycle(config, command_line="test")
    b = capture_cycle(config, command_line="test")
    assert a.length == 52
    np.testing.assert_array_equal(a.commands_rad, b.commands_rad)
    np.testing.assert_array_equal(a.sensor_mean, b.sensor_mean)
    path = a.save(tmp_path / "c.npz")
    back = load_cycle(path)
    np.testing.assert_array_equal(back.commands_rad, a.commands_rad)
    np.testing.assert_array_equal(back.sensor_mean, a.sensor_mean)
    np.testing.assert_array_equal(back.sensor_std, a.sensor_std)
    assert back.provenance == a.provenance
    assert back.provenance["seeds_used"] == [11] and back.provenance["cycles_used"] == 2
    # Upright: the accelerometer's z axis reads about -g and its std is positive (noise on).
    z = MODEL_SENSOR_NAMES.index("AccelerometerZ")
    assert -11.0 < back.sensor_mean[:, z].mean() < -8.5
    assert np.all(back.sensor_std[:, z] > 0)


def test_shipped_cycle_records_how_it_was_made():
    cycle = load_cycle(default_cycle_path())
    assert 48 <= cycle.length <= 56
    prov = cycle.provenance
    assert prov["made_by"] == "mrmc walk capture"
    assert prov["command"].startswith("mrmc walk capture")
    for key in ("engine_params", "seed", "walks_used", "cycles_used", "seeds_used"):
        assert key in prov
    assert prov["walks_used"] == len(prov["seeds_used"]) >= 1


def test_shipped_cycle_is_reproducible_from_its_provenance():
    import json

    from sim_bridge.walk_uncertainty import resolve_uncertainty
    from sim_bridge.walk_engine.engine import EngineParams

    shipped = load_cycle(default_cycle_path())
    prov = shipped.provenance
    params = EngineParams().with_feedback(True)
    # A changed engine or uncertainty default means the shipped file must be captured again
    # with the command in its provenance.
    assert prov["engine_params"] == json.loads(json.dumps(params.as_dict())), prov["command"]
    # The shipped cycle was captured in the push world, then named "default"; since the servo world
    # became the default, that world is the level "pushes" (its servo sources all off).
    level = "pushes" if prov["uncertainty"] == "default" else prov["uncertainty"]
    world = resolve_uncertainty(level).to_dict()
    assert prov["uncertainty_config"] == {k: world[k] for k in prov["uncertainty_config"]}, prov["command"]
    assert not resolve_uncertainty(level).has_servo_model
    config = CaptureConfig(walks=prov["walks_requested"], seed=prov["seed"], seconds=prov["seconds_per_walk"],
                           skip_cycles=prov["skip_cycles"], uncertainty=level)
    again = capture_cycle(config, params, command_line=prov["command"])
    _assert_same_capture(again, shipped, cycles=prov["cycles_used"])
    renamed = {"uncertainty", "uncertainty_config", "command"}
    assert {k: v for k, v in again.provenance.items() if k not in renamed} == {
        k: v for k, v in prov.items() if k not in renamed}


# PyBullet's arithmetic is not the same on every CPU (the shipped file was captured on another
# machine than this AMD EPYC, where the walks drift apart within seconds): where the capture
# is not bit-identical, the played-back commands must agree within this, and each phase's
# sensor mean within this many standard errors of the shipped mean (a two-sample difference,
# Bonferroni over the 52 x 7 cells at 1 %: 4.19 * sqrt(2)). Measured on the EPYC: commands
# 0.0038 rad, means 5.3 standard errors. The per-phase standard deviations are not compared
# across CPUs: 66 cycles from 6 walks are too few independent samples to pin a spread.
CROSS_CPU_COMMAND_TOLERANCE_RAD = 0.01
CROSS_CPU_MEAN_STANDARD_ERRORS = 5.93


def _assert_same_capture(again, shipped, *, cycles):
    if (np.array_equal(again.commands_rad, shipped.commands_rad)
            and np.array_equal(again.sensor_mean, shipped.sensor_mean)):
        np.testing.assert_array_equal(again.sensor_std, shipped.sensor_std)
        return
    np.testing.assert_allclose(again.commands_rad, shipped.commands_rad, rtol=0,
                               atol=CROSS_CPU_COMMAND_TOLERANCE_RAD)
    standard_error = np.maximum(shipped.sensor_std / np.sqrt(cycles), 1e-9)
    z = np.abs(again.sensor_mean - shipped.sensor_mean) / standard_error
    assert z.max() <= CROSS_CPU_MEAN_STANDARD_ERRORS, (float(z.max()), np.unravel_index(z.argmax(), z.shape))


def test_a_capture_outside_its_ranges_names_the_key():
    for key, bad, allowed in (("walks", 0, "1 .. inf"), ("seconds", 0.0, "0.0 (excluded) .. inf"),
                              ("skip_cycles", -1, "0 .. inf")):
        with pytest.raises(ConfigError, match=rf"^CaptureConfig: {key} = {bad}: allowed range is {re.escape(allowed)}"):
            CaptureConfig(**{key: bad})
