"""Nothing overwritten (issue point 5): run directories, sweep directories, evaluation
outputs and reports are never silently replaced; overwrite=true (or --force) replaces.
"""

from __future__ import annotations

import shutil
from pathlib import Path

import pytest
from harness import (
    TINY,
    compose_train,
    in_process,
    read_json,
    run,
    run_all,
    tail,
    tiny_run,
    train_args,
    tree,
)

from stochmotion.training.run import train
from stochmotion.training.rundir import RunExistsError

REPORT = "euler_error.md"
EDITED = "# edited by hand, must survive\n"


@pytest.fixture(scope="module")
def existing(tmp_path_factory) -> tuple[Path, dict, dict]:
    """A finished run, a sweep folder holding it, evaluation results and a report, each
    snapshot; then every command that must refuse to replace them, run once."""
    root = tmp_path_factory.mktemp("existing")
    run_dir = tiny_run(root / "run")
    shutil.copytree(run_dir, root / "sweep" / "0_mixmatch")
    evaluated = root / "evaluated"
    shutil.copytree(run_dir, evaluated)
    (evaluated / "eval").mkdir()
    (evaluated / "eval" / "metrics.json").write_text('{"hand-made": true}\n')
    (root / "reports").mkdir()
    (root / "reports" / REPORT).write_text(EDITED)
    before = {name: tree(root / name) for name in ("run", "sweep", "evaluated", "reports")}
    commands = {
        "train": ("train.py", *train_args(run_dir)),
        "sweep": ("train.py", "-m", *TINY, "seed=0,1", f"hydra.sweep.dir={root / 'sweep'}"),
        "evaluate": ("evaluate.py", f"run_dir={evaluated}", "inception=false", "quality=false"),
        "reports": ("stochmotion.reports", "--runs", evaluated, "--out", root / "reports"),
    }
    return root, before, run_all(commands, cwd=root)


def test_train_py_refuses_a_directory_holding_a_run_before_writing_anything(existing):
    root, before, results = existing
    result = results["train"]
    assert result.returncode == 1, tail(result)
    assert f"error: {root / 'run'} already holds a run (config.yaml, metrics.json, checkpoints, csv)" in result.stderr
    assert "resume=" in result.stderr and "overwrite=true" in result.stderr and "Traceback" not in result.stderr
    assert tree(root / "run") == before["run"]  # not even Hydra's .hydra/ or train.log


def test_a_sweep_into_a_folder_holding_runs_is_refused(existing):
    root, before, results = existing
    result = results["sweep"]
    assert result.returncode == 1, tail(result)
    assert f"error: {root / 'sweep'} already holds the runs of a sweep (0_mixmatch)" in result.stderr
    assert tree(root / "sweep") == before["sweep"]


def test_evaluate_py_refuses_to_replace_results(existing):
    root, before, results = existing
    result = results["evaluate"]
    assert result.returncode == 1 and "metrics.json already exists" in result.stderr, tail(result)
    assert "overwrite=true" in result.stderr
    after = {
        name: content for name, content in tree(root / "evaluated").items() if not name.startswith("eval/logs/")
    }  # Hydra's log of this command
    assert after == before["evaluated"]


def test_train_refuses_then_overwrite_true_replaces_the_whole_run(existing, tmp_path):
    root, _, _ = existing
    run_dir = tmp_path / "run"
    shutil.copytree(root / "evaluated", run_dir)
    stale = run_dir / "checkpoints" / "periodic" / "step9999999.ckpt"
    stale.write_bytes(b"a checkpoint of the run being replaced")
    before = tree(run_dir)
    with pytest.raises(RunExistsError, match="already holds a run"), in_process():
        train(compose_train(run_dir))
    assert tree(run_dir) == before
    with in_process():
        metrics, _ = train(compose_train(run_dir, "overwrite=true", "seed=1"))
    assert read_json(run_dir / "metrics.json") == metrics and metrics["seed"] == 1
    assert not stale.exists() and not (run_dir / "eval").exists()  # nothing of the old run is left


def test_reports_refuse_to_replace_a_report_without_force(existing):
    root, before, results = existing
    assert results["reports"].returncode != 0
    assert tree(root / "reports") == before["reports"]
    forced = run("stochmotion.reports", "--runs", root / "evaluated", "--out", root / "reports", "--force", cwd=root)
    assert forced.returncode == 0, tail(forced)
    assert (root / "reports" / REPORT).read_text() != EDITED
