"""Failing sweeps (issue point 4): in `python train.py -m ...` a job that raises leaves a
failure.json, the other jobs finish, the sweep ends with status 1 naming the failed job,
and `make tables` (stochmotion.reports) names it and its error instead of a value.
"""

from __future__ import annotations

from pathlib import Path

import pytest
from harness import TINY, read_json, run, tail

from stochmotion.training.rundir import run_status

JOBS = {"0_mixmatch": "finished", "1_mixmatch": "failed", "2_mixmatch": "finished"}


@pytest.fixture(scope="module")
def sweep(tmp_path_factory) -> tuple[Path, object]:
    """Three one-epoch jobs; the second one's learning rate makes Adam raise when training starts."""
    root = tmp_path_factory.mktemp("sweep")
    result = run(
        "train.py",
        "-m",
        *TINY,
        "trainer.max_epochs=1",
        "model.lr=1e-3,-1,2e-3",
        f"hydra.sweep.dir={root / 'multirun'}",
        f"paths.cache_dir={root / 'cache'}",
        cwd=root,
    )
    return root / "multirun", result


def test_a_failing_job_leaves_failure_json_and_the_others_finish(sweep):
    multirun, result = sweep
    assert result.returncode == 1, tail(result)
    assert (
        "1 job(s) of the sweep" in result.stderr
        and "1_mixmatch: ValueError: Invalid learning rate: -1" in result.stderr
    )
    assert sorted(p.name for p in multirun.iterdir() if p.is_dir()) == sorted(JOBS)
    assert {job: run_status(multirun / job)["status"] for job in JOBS} == JOBS
    for job, status in JOBS.items():
        assert (multirun / job / "metrics.json").is_file() == (status == "finished")
        assert (multirun / job / "failure.json").is_file() == (status == "failed")
    failure = read_json(multirun / "1_mixmatch" / "failure.json")
    assert failure["job"] == "1_mixmatch" and "model.lr=-1" in failure["overrides"]
    assert failure["error"] == "ValueError: Invalid learning rate: -1"
    assert "configure_optimizers" in failure["traceback"]
    assert run_status(multirun / "1_mixmatch")["error"] == failure["error"]


@pytest.fixture(scope="module")
def report(sweep) -> str:
    multirun, _ = sweep
    out = multirun.parent / "reports"
    result = run("stochmotion.reports", "--runs", multirun, "--out", out, cwd=multirun.parent)
    assert result.returncode == 0, tail(result)
    return (out / "euler_error.md").read_text()


def test_the_report_names_the_failed_job_and_its_error(report):
    assert "1_mixmatch" in report and "Invalid learning rate" in report
