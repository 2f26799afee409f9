"""Run directories laid out by hand, for the tests of `make tables` (stochmotion.reports).

`fake_run` writes one run as train.py and evaluate.py leave it; `lay_out_runs` lays out a set of
them with every state a cell can have (the `runs` fixture of tests/test_reports.py and
tests/test_reports_literature.py). tests/test_claims.py and tests/test_summary.py import
`fake_run` through tests/test_reports.py.
"""

from __future__ import annotations

import json
from pathlib import Path

import yaml

EULER = {"80": 0.394, "160": 0.678, "320": 0.986, "400": 1.152, "560": 1.351, "1000": 1.3155}


def eval_metrics(method: str, dataset: str, **values) -> dict:
    metrics = {
        "method": method,
        "dataset": dataset,
        "k": 50,
        "n_conditions": 50,
        "diversity": 1.0,
        "quality": 0.4,
        "inception_score": {"mean": 2.0, "std": 0.1},
        "elbo": 100.0,
        "kl_test": 3.0,
        "kl_train": 2.5,
        "euler_error": {"walking": EULER},
        "notes": {},
    }
    metrics.update(values)
    return metrics


def fake_run(
    root: Path,
    name: str,
    method: str,
    dataset: str,
    seed: int,
    setting: str = "cpu_small",
    state: str = "evaluated",
    **values,
) -> Path:
    """A training run directory as train.py and evaluate.py leave it (without checkpoints)."""
    run = root / name
    (run / ".hydra").mkdir(parents=True)
    config = {
        "method": method,
        "seed": seed,
        "data": {"dataset": dataset},
        "conditioning": {"_target_": "x.Y"},
        "model": {},
    }
    (run / "config.yaml").write_text(yaml.safe_dump(config))
    (run / ".hydra" / "hydra.yaml").write_text(
        yaml.safe_dump({"hydra": {"runtime": {"choices": {"experiment": setting}}}})
    )
    if state == "failed":
        failure = {
            "job": name,
            "overrides": [f"conditioning={method}"],
            "error": "RuntimeError: boom",
            "traceback": "...",
        }
        (run / "failure.json").write_text(json.dumps(failure))
        return run
    if state == "incomplete":
        return run
    (run / "metrics.json").write_text(json.dumps({"val/elbo": 1.0, "seed": seed}))
    if state == "evaluated":
        (run / "eval").mkdir()
        (run / "eval" / "metrics.json").write_text(json.dumps(eval_metrics(method, dataset, **values)))
    return run


def lay_out_runs(tmp_path: Path) -> Path:
    """tmp_path/runs: a run in every state a cell can have, a job failed before its config, a baseline."""
    root = tmp_path / "runs"
    for seed, diversity in enumerate((1.0, 2.0, 3.0)):
        fake_run(root, f"h36m_mixmatch_seed{seed}", "mixmatch", "h36m", seed, diversity=diversity)
    fake_run(
        root,
        "cmu_mixmatch_seed0",
        "mixmatch",
        "cmu",
        0,
        quality=None,
        notes={"quality": "not computed (quality=false)"},
    )
    fake_run(root, "cmu_yan_seed0", "yan", "cmu", 0, state="failed")
    fake_run(root, "h36m_walker_seed0", "walker", "h36m", 0, state="trained")
    fake_run(root, "h36m_barsoum_seed0", "barsoum", "h36m", 0, state="incomplete")
    fake_run(root, "h36m_yan_seed0", "yan", "h36m", 0)
    fake_run(root, "h36m_none_seed0", "none", "h36m", 0, euler_error={"walking": {k: v / 2 for k, v in EULER.items()}})
    # A job that failed before writing its config: only failure.json names it.
    (root / "early").mkdir()
    (root / "early" / "failure.json").write_text(
        json.dumps(
            {
                "job": "early",
                "overrides": ["data=cmu", "conditioning=walker", "seed=0", "experiment=cpu_small"],
                "error": "ValueError: bad",
            }
        )
    )
    baseline = root / "h36m_zero_velocity"
    baseline.mkdir()
    (baseline / "metrics.json").write_text(json.dumps(eval_metrics("zero_velocity", "h36m", diversity=0.0)))
    return root


def markdown_cells(markdown: str, label: str) -> dict[str, str]:
    """{column header: cell text} of the first table row whose method cell starts with `label`."""
    lines = markdown.splitlines()
    header = next(line for line in lines if line.startswith("| method |")).strip("| ").split(" | ")
    row = next(line for line in lines if line.startswith(f"| {label} "))
    return dict(zip(header, row.strip("| ").split(" | ")))
