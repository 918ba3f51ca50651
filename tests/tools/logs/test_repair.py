"""A demo recording cut mid-message, as a daemon killed while writing leaves it: `mrmc log repair`
writes a copy Rerun's own reader (and viewer) opens, and every reader of the cut file names the
truncation and the ticks it kept."""

import subprocess
import sys
import warnings

import pytest

from tools.ops.demo import run_demo
from tools.logs.reader import mid_message_cut, read_scalar_tables


@pytest.fixture(scope="module")
def cut_demo(tmp_path_factory):
    out = tmp_path_factory.mktemp("demo")
    run_demo(seconds=3.0, out_dir=out)
    data = (out / "demo.rrd").read_bytes()
    cut = out / "cut.rrd"
    cut.write_bytes(data[:mid_message_cut(data, int(0.7 * len(data)))])
    return out, cut


def _mrmc(*args, cwd):
    return subprocess.Popen([sys.executable, "-m", "tools.cli", *map(str, args)], cwd=cwd, text=True,
                            stdout=subprocess.PIPE, stderr=subprocess.PIPE)


def _ticks(path):
    return len(read_scalar_tables(path, entities={"robot/flags"}).series["robot/flags"]["tick"])


def test_log_repair_writes_a_copy_rerun_reads_with_every_tick_mrmcs_reader_kept(cut_demo):
    from rerun.chunk import RrdReader

    out, cut = cut_demo
    fixed = out / "fixed.rrd"
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        with pytest.raises(RuntimeError):  # Rerun's reader refuses the cut file as a whole
            list(RrdReader(cut).stream())
    proc = _mrmc("log", "repair", cut, fixed, cwd=out)
    stdout, stderr = proc.communicate(timeout=120)
    assert proc.returncode == 0, stderr
    kept = _ticks(cut)
    assert 0 < kept < _ticks(out / "demo.rrd")
    assert "cut.rrd: truncated (" in stdout and f"{kept} ticks kept, by rerun rrd merge" in stdout
    assert len(list(RrdReader(fixed).stream())) > 0  # no footer warning, no refusal
    assert _ticks(fixed) == kept and not read_scalar_tables(fixed, entities=set()).recovery.damaged


def test_every_reader_names_the_truncation_and_the_ticks_it_kept(cut_demo):
    out, cut = cut_demo
    procs = {
        "body check": _mrmc("body", "check", cut, cwd=out),
        "review": _mrmc("review", cut, "--out", out / "review", cwd=out),
        "export": _mrmc("export", cut, "--format", "parquet", "-o", out / "tables", cwd=out),
    }
    for name, proc in procs.items():
        stdout, stderr = proc.communicate(timeout=240)
        assert proc.returncode == 0, (name, stderr)
        line = next((x for x in stderr.splitlines() if "truncated recording" in x), None)
        assert line is not None, (name, stderr)
        assert line.startswith(f"mrmc {name}: {cut}: truncated recording (file truncated"), line
        assert " kept " in line and " ticks" in line and "mrmc log repair" in line, line


def test_repair_refuses_to_overwrite_its_input(cut_demo):
    out, cut = cut_demo
    proc = _mrmc("log", "repair", cut, cut, cwd=out)
    _, stderr = proc.communicate(timeout=60)
    assert proc.returncode == 2 and stderr.strip() == f"mrmc log repair: {cut}: is the input: write the repaired " \
                                                      "copy elsewhere"
