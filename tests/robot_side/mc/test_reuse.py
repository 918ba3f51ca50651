"""Reuse strategies and gates of the M+C core (thesis 3.4, figs. 4.15/4.16)."""

import numpy as np
import pytest

from robot_side.mc import (
    AdditiveReuse,
    AnomalyGate,
    EveryNthTick,
    ReuseContext,
    SubstitutionReuse,
)


def test_additive_adds_and_no_opinion_keeps_the_model():
    r = AdditiveReuse()
    out = r.reuse(ReuseContext(), np.array([1.0, 2.0]), np.array([0.5, -1.0]))
    assert out.applied and out.gate_open
    np.testing.assert_allclose(out.action, [1.5, 1.0])
    none = r.reuse(ReuseContext(), np.array([1.0, 2.0]), None)
    assert not none.applied
    np.testing.assert_allclose(none.action, [1.0, 2.0])
    # f_reuse(z, a_model, a_corr) -> a
    np.testing.assert_allclose(r(ReuseContext(), np.zeros(2), np.ones(2)), [1.0, 1.0])


def test_additive_uses_the_domain_combine():
    r = AdditiveReuse(lambda a, c: a * 10 + c)
    assert r(ReuseContext(), 2.0, 1.0) == 21.0


def test_substitution_threshold():
    r = SubstitutionReuse(threshold=0.9)
    assert r.reuse(ReuseContext(similarity=0.95), "model", "corr").action == "corr"
    assert r.reuse(ReuseContext(similarity=0.9), "model", "corr").action == "model"  # strictly above
    assert r.reuse(ReuseContext(similarity=None), "model", "corr").action == "model"
    assert r.reuse(ReuseContext(similarity=0.99), "model", None).action == "model"
    assert SubstitutionReuse().reuse(ReuseContext(), "model", "corr").action == "corr"


def test_every_nth_tick_opens_on_multiples_only():
    g = EveryNthTick(AdditiveReuse(), 26)
    applied = [t for t in range(60) if g.reuse(ReuseContext(tick=t), np.zeros(1), np.ones(1)).applied]
    assert applied == [0, 26, 52]
    closed = g.reuse(ReuseContext(tick=3), np.zeros(1), np.ones(1))
    assert not closed.gate_open and closed.action[0] == 0.0
    with pytest.raises(ValueError):
        EveryNthTick(AdditiveReuse(), 0)


def test_anomaly_gate_per_phase_band():
    mu = np.array([[0.0, 0.0], [10.0, 0.0]])
    sigma = np.array([[1.0, 1.0], [1.0, 2.0]])
    g = AnomalyGate(AdditiveReuse(), mu, sigma, k=3.0)
    inside = g.reuse(ReuseContext(phase=0, sensors=np.array([2.9, -2.9])), np.zeros(1), np.ones(1))
    assert not inside.gate_open and not inside.applied and inside.action[0] == 0.0
    outside = g.reuse(ReuseContext(phase=0, sensors=np.array([3.1, 0.0])), np.zeros(1), np.ones(1))
    assert outside.gate_open and outside.applied and outside.action[0] == 1.0
    # Phase 1 has its own band: 10 +- 3 in sensor 0, 0 +- 6 in sensor 1.
    assert not g.is_open(ReuseContext(phase=1, sensors=np.array([12.0, 5.0])))
    assert g.is_open(ReuseContext(phase=1, sensors=np.array([12.0, 6.5])))
    assert g.is_open(ReuseContext(phase=3, sensors=np.array([12.0, 6.5])))  # phase taken mod T
    # No evidence, no anomaly.
    assert not g.is_open(ReuseContext(phase=0, sensors=None))
    assert not g.is_open(ReuseContext(phase=None, sensors=np.array([100.0, 100.0])))


def test_anomaly_gate_watches_only_the_named_sensors():
    g = AnomalyGate(AdditiveReuse(), np.zeros(3), np.ones(3), k=3.0, watch=[0])
    assert not g.is_open(ReuseContext(sensors=np.array([0.0, 50.0, 50.0])))
    assert g.is_open(ReuseContext(sensors=np.array([-4.0, 0.0, 0.0])))
    with pytest.raises(ValueError):
        AnomalyGate(AdditiveReuse(), np.zeros(3), np.ones(3), watch=[3])
    with pytest.raises(ValueError):
        AnomalyGate(AdditiveReuse(), np.zeros(3), -np.ones(3))


def test_gates_compose():
    g = EveryNthTick(AnomalyGate(AdditiveReuse(), np.zeros(1), np.ones(1)), 2)
    far = np.array([10.0])
    assert g.reuse(ReuseContext(tick=2, sensors=far), np.zeros(1), np.ones(1)).applied
    assert not g.reuse(ReuseContext(tick=3, sensors=far), np.zeros(1), np.ones(1)).applied
    assert not g.reuse(ReuseContext(tick=2, sensors=np.zeros(1)), np.zeros(1), np.ones(1)).applied


def test_every_nth_tick_hold_keeps_the_last_correction_until_the_next_nth():
    g = EveryNthTick(AdditiveReuse(), 3, hold=True)
    corr = {0: np.array([1.0]), 3: np.array([2.0]), 6: None}
    out = [g.reuse(ReuseContext(tick=t), np.zeros(1), corr.get(t)) for t in range(8)]
    assert [float(r.action[0]) for r in out] == [1.0, 1.0, 1.0, 2.0, 2.0, 2.0, 0.0, 0.0]
    assert [r.gate_open for r in out] == [True, False, False, True, False, False, True, False]
    assert out[4].applied and out[4].correction[0] == 2.0 and not out[7].applied


def test_every_reuse_says_whether_its_gate_is_open():
    """The controller asks ``is_open`` before it asks a policy: ungated reuse is always open,
    the gates open on their own test."""
    from robot_side.mc.reuse import AdditiveReuse, AnomalyGate, EveryNthTick, Reuse, ReuseContext, SubstitutionReuse

    plain = AdditiveReuse()
    assert plain.is_open(ReuseContext(tick=5)) and SubstitutionReuse(0.9).is_open(ReuseContext())
    every = EveryNthTick(plain, 4)
    assert [every.is_open(ReuseContext(tick=t)) for t in range(6)] == [True, False, False, False, True, False]
    gate = AnomalyGate(plain, np.zeros(2), np.ones(2), 3.0)
    assert not gate.is_open(ReuseContext(sensors=np.array([0.0, 2.9])))
    assert gate.is_open(ReuseContext(sensors=np.array([0.0, 3.1])))
    assert all(isinstance(r, Reuse) for r in (plain, every, gate, SubstitutionReuse()))
