"""Fig. 5.6 similarity, the correction database at both levels, and fig. 5.7 substitution."""

import math

import numpy as np
import pytest

from robot_side.link.field_geometry import N_SLOTS
from robot_side.tasks.dribble.correction import (
    LEVEL_ACTION,
    LEVEL_DIRECTION,
    DribbleCorrections,
)
from robot_side.tasks.dribble.model import DRIBBLE, SHOOT
from robot_side.tasks.dribble.reuse import DribbleMC
from robot_side.tasks.dribble.similarity import (
    K,
    dribble_similarity,
    goal_slot,
    similarity,
    slot_difference_m,
)
from robot_side.tasks.dribble.state import DribbleState


def vec(d, goal=(7,)):
    d = np.full(N_SLOTS, float(d)) if np.isscalar(d) else np.asarray(d, dtype=float)
    g = np.zeros(N_SLOTS)
    g[list(goal)] = 1.0
    return np.concatenate([d, g])


def state(d, goal=(7,), goal_dist=300.0, angle=0.0):
    v = vec(d, goal)
    return DribbleState(v[:N_SLOTS], v[N_SLOTS:] > 0.5, goal_dist, angle)


def test_identical_state_is_one():
    rng = np.random.default_rng(0)
    s = vec(rng.uniform(0, 300, N_SLOTS), goal=(4, 5, 6))
    assert similarity(s, s) == 1.0
    assert similarity(vec(100.0, goal=()), vec(100.0, goal=())) == 1.0


def test_monotone_in_distance():
    base = vec(200.0)
    sims = [similarity(base, vec(200.0 + off)) for off in (0, 5, 10, 20, 40, 80)]
    assert all(a > b for a, b in zip(sims, sims[1:]))
    # diff in metres: a uniform 10 cm offset gives exp(-5 * 0.1^2).
    assert sims[2] == pytest.approx(math.exp(-K * 0.01))


def test_tau_boundary_is_about_14_5_cm():
    assert similarity(vec(200.0), vec(214.0)) > 0.9
    assert similarity(vec(200.0), vec(215.0)) < 0.9


def test_goal_slots_are_overlapped():
    # The same free-space shape shifted by two slots along with the goal: identical once aligned.
    rng = np.random.default_rng(1)
    d = rng.uniform(50, 300, N_SLOTS)
    shifted = np.roll(d, 2)
    a = vec(d, goal=(5,))
    b = vec(shifted, goal=(7,))
    assert similarity(a, b) == 1.0
    # Without goal slots the comparison is slot by slot, so the shift counts.
    assert similarity(vec(d, goal=()), vec(shifted, goal=())) < 1.0


def test_overlap_counts_goal_slot_pair_twice():
    a = np.full(N_SLOTS, 100.0)
    b = np.full(N_SLOTS, 100.0)
    a[7] = 200.0  # only the goal slot differs: 1 m counted in both walks
    # pairs: right walk 8 (7..14), left walk 8 (7..0) -> num 16; diff = 2 * 1.0 / 16
    assert slot_difference_m(vec(a), vec(b)) == pytest.approx(2.0 / 16)


def test_goal_slot_is_the_middle_of_the_run():
    f = np.zeros(N_SLOTS, dtype=bool)
    f[[4, 5, 6]] = True
    assert goal_slot(f) == 5
    assert goal_slot(np.zeros(N_SLOTS, dtype=bool)) is None


def test_vectorised_signature():
    s = vec(100.0)
    out = dribble_similarity(s, np.stack([vec(100.0), vec(150.0)]))
    assert out.shape == (2,) and out[0] == 1.0 and out[1] < 1.0


def test_database_stores_both_levels(tmp_path):
    with DribbleCorrections.open(tmp_path / "d.demo", session="t") as c:
        c.record_action(state(300.0), SHOOT)
        c.record_action(state(100.0), DRIBBLE)            # direction left to the model
        c.record_action(state(120.0), DRIBBLE, 11)        # direction given
        c.record_direction(state(80.0), 3)
        assert c.counts() == {"action": 3, "direction": 1}
        with pytest.raises(ValueError):
            c.record_action(state(1.0), SHOOT, 4)
        with pytest.raises(ValueError):
            c.record_direction(state(1.0), 15)
    with DribbleCorrections.open(tmp_path / "d.demo", readonly=True) as c:
        a = c.db.query(resolution=LEVEL_ACTION)
        assert a.actions.tolist() == [[0.0, -1.0], [1.0, -1.0], [1.0, 11.0]]
        d = c.db.query(resolution=LEVEL_DIRECTION)
        assert d.actions.tolist() == [[3.0]] and d.states.shape == (1, 30)
        assert c.db.meta["domain"] == "dribble"


def blocked(d=300.0):
    x = np.full(N_SLOTS, d)
    x[7] = 60.0  # the goal slot blocked: the model dribbles
    return x


def test_substitution_only_above_tau(tmp_path):
    with DribbleCorrections.open(tmp_path / "d.demo") as c:
        mc = DribbleMC(corrections=c)
        s = state(blocked())
        assert mc.decide(s).action == DRIBBLE and mc.decide(s).action_source == "model"
        c.record_action(s, SHOOT)
        near = state(blocked() + 10.0 * (np.arange(N_SLOTS) != 7))  # mean diff < 14.5 cm
        far = state(blocked() - 60.0 * (np.arange(N_SLOTS) != 7))
        dn, df = mc.decide(near), mc.decide(far)
        assert dn.action == SHOOT and dn.action_source == "correction" and dn.action_similarity > 0.9
        assert df.action == DRIBBLE and df.action_source == "model" and df.action_similarity < 0.9
        # The Model alone ignores the database.
        assert DribbleMC().decide(near).action == DRIBBLE


def test_dribble_left_to_model_goes_to_the_direction_level(tmp_path):
    with DribbleCorrections.open(tmp_path / "d.demo") as c:
        mc = DribbleMC(corrections=c)
        s = state(300.0)  # the model shoots here
        assert mc.decide(s).action == SHOOT
        c.record_action(s, DRIBBLE)
        d = mc.decide(s)
        assert (d.action, d.direction, d.direction_source) == (DRIBBLE, d.model_direction, "model")
        c.record_direction(s, 12)
        d = mc.decide(s)
        assert (d.action, d.direction, d.direction_source) == (DRIBBLE, 12, "correction")
        c.record_action(state(300.0, goal=(6,)), DRIBBLE, 4)   # aligned on the goal slot: same state
        d = mc.decide(state(300.0, goal=(6,)))
        # Equally similar (1.0) first-level demonstrations: the newest, with its direction, wins.
        assert (d.direction, d.direction_source, d.direction_from_action_level) == (4, "correction", True)


def test_newest_of_equally_similar_corrections_wins(tmp_path):
    with DribbleCorrections.open(tmp_path / "d.demo") as c:
        mc = DribbleMC(corrections=c)
        s = state(blocked())
        c.record_action(s, SHOOT)
        assert mc.decide(s).action == SHOOT
        c.record_action(s, DRIBBLE, 2)   # the teacher corrected the reused Shoot
        d = mc.decide(s)
        assert (d.action, d.direction) == (DRIBBLE, 2)
