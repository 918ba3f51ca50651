"""The pre-registration file is read, its commit named, and a changed or uncommitted file flagged."""

from __future__ import annotations

import argparse
import shutil
import subprocess
from pathlib import Path

import pytest

from sim_bridge.walk_uncertainty import SERVO_UNCERTAINTY
from tools.experiments import walk as experiment_walk
from tools.experiments.preregistration import FIG417_SERVO, PreregistrationError, load_preregistration


def _git(cwd: Path, *args: str) -> str:
    return subprocess.run(["git", *args], cwd=cwd, check=True, capture_output=True, text=True).stdout.strip()


def _repo_with(tmp_path: Path) -> Path:
    repo = tmp_path / "repo"
    repo.mkdir()
    _git(repo, "init", "-q")
    _git(repo, "config", "user.email", "t@example.org")
    _git(repo, "config", "user.name", "t")
    path = repo / "fig417.toml"
    shutil.copy(FIG417_SERVO, path)
    _git(repo, "add", "fig417.toml")
    _git(repo, "commit", "-q", "-m", "register")
    return path


def test_the_registered_file_reads_with_its_design_and_world():
    design = load_preregistration(FIG417_SERVO)
    assert len(design.robot_seeds) >= 3 and design.runs_per_case >= 20
    assert design.cases == tuple("abcdef") and design.primary_test == "e>d"
    # The registered world is the code's servo level, written out in full.
    assert design.world == SERVO_UNCERTAINTY.__class__(**{**SERVO_UNCERTAINTY.to_dict(), "robot_seed": 0})


def test_a_committed_file_is_pre_registered_and_a_changed_one_exploratory(tmp_path):
    path = _repo_with(tmp_path)
    design = load_preregistration(path)
    assert design.provenance.status == "pre-registered"
    assert design.provenance.commit == _git(path.parent, "rev-parse", "HEAD")
    path.write_text(path.read_text().replace("runs_per_case = 20", "runs_per_case = 21"))
    changed = load_preregistration(path)
    assert changed.runs_per_case == 21
    assert changed.provenance.changed_since_commit and changed.provenance.status == "exploratory"


def test_an_uncommitted_file_is_exploratory(tmp_path):
    path = tmp_path / "loose.toml"
    shutil.copy(FIG417_SERVO, path)
    assert load_preregistration(path).provenance.status == "exploratory"


def test_a_missing_world_number_names_the_file_and_key(tmp_path):
    path = tmp_path / "bad.toml"
    path.write_text(FIG417_SERVO.read_text().replace("heating_time_constant_s", "# heating_time_constant_s"))
    with pytest.raises(PreregistrationError, match=r"bad\.toml: world\.heating_time_constant_s: missing"):
        load_preregistration(path)


def test_a_field_added_after_the_file_takes_the_value_that_reproduces_the_registered_world(tmp_path):
    # roll_compliance_factor came after fig417_servo.toml: left out, it is neutral (1); written, it is read.
    assert "roll_compliance_factor" not in FIG417_SERVO.read_text()
    assert load_preregistration(FIG417_SERVO).world.roll_compliance_factor == 1.0
    path = tmp_path / "later.toml"
    path.write_text(FIG417_SERVO.read_text().replace("[world]\n", "[world]\nroll_compliance_factor = 3.0\n", 1))
    assert load_preregistration(path).world.roll_compliance_factor == 3.0


def test_the_experiment_takes_its_design_from_the_file_and_refuses_other_design_options(tmp_path):
    path = _repo_with(tmp_path)
    parser = argparse.ArgumentParser()
    experiment_walk.add_arguments(parser)
    cfg = experiment_walk._config_from_args(parser.parse_args(["--preregistration", str(path), "--out", "x"]))
    design = load_preregistration(path)
    assert cfg.runs == design.runs_per_case and cfg.robot_seeds == design.robot_seeds
    assert cfg.world == design.world and cfg.max_seconds == design.max_seconds
    assert cfg.preregistration["status"] == "pre-registered"
    assert cfg.preregistration["commit"] == design.provenance.commit
    refused = experiment_walk._config_from_args(parser.parse_args(["--preregistration", str(path), "--runs", "3"]))
    assert isinstance(refused, str) and "--runs" in refused


def test_the_pipeline_file_registers_stance_sag_and_the_pipeline_changes():
    from sim_bridge.walk_uncertainty import STANCE_SAG_UNCERTAINTY

    design = load_preregistration(FIG417_SERVO.with_name("fig417_stance_sag_pipeline.toml"))
    assert design.world == STANCE_SAG_UNCERTAINTY.__class__(**{**STANCE_SAG_UNCERTAINTY.to_dict(), "robot_seed": 0})
    assert (design.hold, design.pairing) == (False, "reaction_delay")
    assert len(design.robot_seeds) >= 3 and design.runs_per_case >= 20
    # Its evaluation seeds are none of the validation seeds.
    cfg = experiment_walk.config_from_preregistration(str(FIG417_SERVO.with_name("fig417_stance_sag_pipeline.toml")),
                                                      out="x", workers=1, cluster=None)
    from dataclasses import replace

    assert not set(experiment_walk.evaluation_seeds(cfg)) & set(experiment_walk.evaluation_seeds(
        replace(cfg, validation=True)))
    # A file registered before the options existed keeps the old pipeline.
    old = load_preregistration(FIG417_SERVO)
    assert (old.hold, old.pairing) == (True, "same_tick")


def test_an_unknown_pairing_names_the_key(tmp_path):
    path = tmp_path / "bad.toml"
    path.write_text(FIG417_SERVO.read_text().replace("every_n_ticks = 26", 'every_n_ticks = 26\npairing = "later"'))
    with pytest.raises(PreregistrationError, match="policy.pairing"):
        load_preregistration(path)


def test_a_registration_only_moved_keeps_the_commit_that_wrote_it(tmp_path):
    import subprocess

    from tools.experiments.preregistration import file_provenance

    def git(*args):
        subprocess.run(["git", "-c", "user.name=t", "-c", "user.email=t@t", *args], cwd=tmp_path, check=True,
                       capture_output=True)

    git("init", "-q")
    (tmp_path / "old").mkdir()
    (tmp_path / "old" / "plan.toml").write_text("[evaluation]\nruns_per_case = 20\n")
    git("add", ".")
    git("commit", "-qm", "register")
    written = subprocess.run(["git", "rev-parse", "HEAD"], cwd=tmp_path, capture_output=True, text=True).stdout.strip()
    (tmp_path / "new").mkdir()
    git("mv", "old/plan.toml", "new/plan.toml")
    git("commit", "-qm", "move")
    moved = file_provenance(tmp_path / "new" / "plan.toml")
    assert moved.commit == written and not moved.changed_since_commit
    (tmp_path / "new" / "plan.toml").write_text("[evaluation]\nruns_per_case = 21\n")
    assert file_provenance(tmp_path / "new" / "plan.toml").changed_since_commit
