"""`mrmc fit`: sessions -> selection -> demonstrations -> a saved policy with provenance."""

import dataclasses
import json
import time

import numpy as np
import pytest

from robot_side.mc import load_policy, read_policy_meta
from robot_side.mc.demonstrations import DemonstrationDatabase
from robot_side.walk.controller import load_controller
from robot_side.walk.cycle import WalkCycle
from tools import cli
from tools.fit.correction_policy import FitError, fit_policy, parse_session_range
from tools.logs.selection import select
from tools.logs.walk_log import WalkSessionLog, write_walk_rrd

T = 20


def _session(n=800, *, space="joint", seed=0, source="s"):
    """Sways out of the band; the teacher answers each with a correction proportional to AccX/AccY."""
    rng = np.random.default_rng(seed)
    smoothed = rng.normal(0.0, 0.3, (n, 7))
    smoothed[:, 0] = 4.0 * np.sin(np.arange(n) / 11.0)
    smoothed[:, 1] = 3.0 * np.cos(np.arange(n) / 5.0)
    received = np.full((n, 4), np.nan)
    intervening = np.zeros(n, dtype=bool)
    for start in range(40, n - 40, 90):
        smoothed[start:start + 6, 6] = 5.0  # AngleY out of band, back after 6 ticks
        ticks = np.arange(start, start + 25)
        intervening[ticks] = True
        received[ticks] = 0.01 * smoothed[ticks][:, [0, 1, 0, 1]]
    return WalkSessionLog(source=source, tick=np.arange(n), time_s=np.arange(n) * 0.02, phase=np.arange(n) % T,
                          sensors_raw=smoothed, sensors_smoothed=smoothed, received=received,
                          intervening=intervening, applied=np.nan_to_num(received), space=space,
                          period_ms=np.full(n, 20.0), model_mean=np.zeros((n, 7)), model_std=np.ones((n, 7)))


@pytest.fixture(scope="module")
def joint_rrd(tmp_path_factory):
    return write_walk_rrd(_session(), tmp_path_factory.mktemp("fit") / "joint.rrd")


def test_nf_fit_from_a_session_file_with_provenance(joint_rrd, tmp_path, capsys):
    out = tmp_path / "nf.npz"
    assert cli.main(["fit", str(joint_rrd), "--method", "nf", "-o", str(out), "--json"]) == 0
    result = json.loads(capsys.readouterr().out)
    policy = load_policy(out)
    meta = read_policy_meta(out)
    assert policy.kind == "normal_fit_per_bin" and result["kind"] == policy.kind
    # The fit saw exactly the selected ticks (recomputed here from the same session).
    lg = _session()
    sel = select(lg)
    prov = meta["provenance"]
    assert prov["method"] == "nf" and prov["sessions"][0]["source"] == str(joint_rrd)
    assert prov["sessions"][0]["selection"]["final"] == sel.report["final"] == prov["n_demonstrations"]
    assert 0 < sel.report["final"] < sel.report["candidates"]  # the rule removed some
    assert prov["parameters"]["cycle_length"] == T and prov["parameters"]["k_sigma"] == 3.0
    counts = lg.acc_counts()[sel.mask]
    roll = lg.received[sel.mask, 0]
    b = int(np.bincount(counts[:, 0] + 128).argmax()) - 128  # the most populated AccX bin
    assert policy.means[0, b + 128] == pytest.approx(roll[counts[:, 0] == b].mean())
    # The daemon can run it (mrmc robot --policy).
    cycle = WalkCycle(np.zeros((T, 26)), np.zeros((T, 7)), np.ones((T, 7)))
    assert load_controller(cycle, out).policy is not None


def test_no_select_and_manual_ranges(joint_rrd, tmp_path, capsys):
    out = tmp_path / "all.npz"
    assert cli.main(["fit", str(joint_rrd), "--method", "nf", "-o", str(out), "--no-select", "--json"]) == 0
    everything = json.loads(capsys.readouterr().out)
    assert everything["n_demonstrations"] == everything["sessions"][0]["candidates"]
    assert cli.main(["fit", str(joint_rrd), "--method", "nf", "-o", str(out), "--include", "0@0:100",
                     "--exclude", "0:4", "--json"]) == 0
    ranged = json.loads(capsys.readouterr().out)["sessions"][0]
    assert ranged["manually_included"] > 0 and ranged["manually_excluded"] > 0
    assert parse_session_range("2@1:3") == (2, (1.0, 3.0)) and parse_session_range("1:3") == (None, (1.0, 3.0))
    with pytest.raises(FitError, match="session 3"):
        fit_policy([_session()], "nf", include=[(3, (0.0, 1.0))])


def test_lwr_needs_task_space_and_linear_needs_no_data(joint_rrd, tmp_path, capsys):
    assert cli.main(["fit", str(joint_rrd), "--method", "lwr", "-o", str(tmp_path / "x.npz")]) == 2
    assert not (tmp_path / "x.npz").exists()
    task = write_walk_rrd(_session(space="task", seed=1), tmp_path / "task.rrd")
    assert cli.main(["fit", str(task), str(task), "--method", "lwr", "-o", str(tmp_path / "lwr.npz"),
                     "--bandwidth", "2.5", "--json"]) == 0
    result = json.loads(capsys.readouterr().out)
    lwr = load_policy(tmp_path / "lwr.npz")
    assert lwr.kind == "locally_weighted_regression" and len(result["sessions"]) == 2
    assert lwr.bandwidth == 2.5 and lwr.provenance["parameters"]["bandwidth"] == 2.5
    assert result["n_demonstrations"] == 2 * result["sessions"][0]["final"]
    assert cli.main(["fit", str(joint_rrd), "--method", "linear", "-o", str(tmp_path / "lin.npz")]) == 0
    assert load_policy(tmp_path / "lin.npz").kind == "linear_coupling"


def test_nothing_to_fit_is_refused_with_the_reason_and_only_helpful_options():
    untaught = dataclasses.replace(_session(), received=np.full((800, 4), np.nan), intervening=np.zeros(800, dtype=bool))
    for method in ("nf", "linear"):  # linear too: a policy "from" a session that taught nothing is refused
        with pytest.raises(FitError, match="0 corrections in the session s") as info:
            fit_policy([untaught], method)
        assert "--no-select" not in str(info.value) and "--window-ticks" not in str(info.value)
    with pytest.raises(FitError, match="no demonstrations left: .* corrections in the session s") as info:
        fit_policy([_session()], "nf", use_selection=False, exclude=[(None, (0.0, 1000.0))])
    assert "fewer --exclude ranges" in str(info.value) and "--no-select" not in str(info.value)


def test_database_appends_each_session_once(joint_rrd, tmp_path, capsys):
    db_dir = tmp_path / "db"
    args = ["fit", str(joint_rrd), "--method", "nf", "-o", str(tmp_path / "p.npz"), "--database", str(db_dir), "--json"]
    assert cli.main(args) == 0
    first = json.loads(capsys.readouterr().out)
    assert cli.main(args) == 0
    second = json.loads(capsys.readouterr().out)
    n = first["n_demonstrations"]
    assert first["database"]["appended"] == n > 0 and first["database"]["total"] == n
    assert second["database"]["appended"] == 0 and second["database"]["skipped_sessions"] == [str(joint_rrd)]
    with DemonstrationDatabase.load(db_dir / "walk_joint.demos") as db:
        demos = db.query(kind="correct")
        assert len(demos) == n and demos.states.shape == (n, 8)
        lg = _session()
        sel = select(lg)
        assert np.allclose(demos.actions, lg.received[sel.mask])
        assert np.array_equal(demos.tick, lg.tick[sel.mask])


def test_fit_time_scales_to_a_ten_minute_session(tmp_path, capsys):
    """3,000 ticks (1 minute) read, selected, fitted and saved well inside a tenth of the 10 s budget."""
    rrd = write_walk_rrd(_session(n=3000, space="task", seed=3), tmp_path / "minute.rrd")
    t0 = time.perf_counter()
    assert cli.main(["fit", str(rrd), "--method", "lwr", "-o", str(tmp_path / "m.npz"), "--json"]) == 0
    elapsed = time.perf_counter() - t0
    assert json.loads(capsys.readouterr().out)["n_demonstrations"] > 100
    # Linear in ticks: 10x this is the 10-minute session (measured: ~2 s for 30,000 ticks); 2x slack for load.
    assert elapsed < 2.0


def test_cycle_length_from_wrapping_phases_or_the_default_cycle(caplog):
    from robot_side.walk.cycle import default_cycle_path, load_cycle
    from tools.fit.correction_policy import cycle_length_of

    assert cycle_length_of([_session(n=100)], None) == T  # the phase wrapped: whole cycles ran
    short = _session(n=100).slice(slice(0, 15))  # fell in the first cycle: T is not visible
    default_t = load_cycle(default_cycle_path()).length
    assert cycle_length_of([short], None) == max(default_t, 15)
    assert "pass --cycle" in caplog.text
    cycle = WalkCycle(np.zeros((33, 26)), np.zeros((33, 7)), np.ones((33, 7)))
    assert cycle_length_of([short], cycle) == 33
