"""Finding results below a runs folder: training runs (evaluated or not), failed jobs, baselines.

Used by the reports (`stochmotion.reports.cli`) and the drivers (`stochmotion.drivers`). A
training run is a folder with a training config.yaml (or a failed job's failure.json); any
other metrics.json is a standalone evaluation (a baseline). Hydra's records (.hydra/), an
evaluation's logs and attempts the reproduction moved aside (`<dir>.attempt-<time>`) are not
results of their own.
"""

from __future__ import annotations

import json
from collections.abc import Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import cast

from omegaconf import OmegaConf

from stochmotion.files import shown
from stochmotion.training.rundir import run_status


def training_status(run_dir: Path) -> dict:
    """{"status": finished | failed | incomplete, "error": ...} of a training run directory.

    `stochmotion.training.rundir.run_status`: failure.json and metrics.json decide (the newer wins
    when both exist, e.g. a failed run resumed to the end).
    """
    return run_status(run_dir)


@dataclass
class Result:
    """One result below RUNS: a training run (evaluated or not) or an evaluated baseline."""

    path: Path  # the run directory, or a baseline's output directory
    method: str | None
    dataset: str | None
    seed: int | None = None
    setting: str = ""  # the training experiment; "" for a baseline, which is valid in every setting
    status: str = "ok"  # ok | not evaluated | incomplete | failed | unreadable
    error: str | None = None
    metrics: dict | None = None  # the evaluation's metrics.json
    mtime: float = 0.0
    baseline: bool = False

    @property
    def eval_dir(self) -> Path:
        return self.path if self.baseline else self.path / "eval"

    @property
    def samples(self) -> Path | None:
        path = self.eval_dir / "samples.npz"
        return path if self.status == "ok" and path.is_file() else None

    @property
    def curves(self) -> Path | None:
        path = self.path / "curves.csv"
        return path if not self.baseline and path.is_file() else None

    def describe(self) -> str:
        what = f"{self.status}" + (f": {self.error}" if self.error else "")
        return f"`{shown(self.path)}` ({what})"


def _overrides(values: Sequence[str]) -> dict[str, str]:
    return dict(o.lstrip("+").split("=", 1) for o in values if "=" in o)


def _experiment(run_dir: Path, fallback: str | None = None) -> str:
    """The run's experiment (its setting) from Hydra's record, e.g. "cpu_small"."""
    try:
        choices = OmegaConf.load(run_dir / ".hydra" / "hydra.yaml").hydra.runtime.choices
        return str(choices.get("experiment") or fallback or "default")
    except Exception:  # absent or unreadable: the setting is then unknown, not an error
        return fallback or "default"


def training_result(run_dir: Path) -> Result:
    """A training run's Result: identity from config.yaml (or failure.json), then its status."""
    status = training_status(run_dir)
    result = Result(run_dir, None, None, status=status["status"], error=status.get("error"))
    try:
        if (run_dir / "config.yaml").is_file():
            cfg = cast(dict, OmegaConf.to_container(OmegaConf.load(run_dir / "config.yaml")))
            target = str(cfg.get("conditioning", {}).get("_target_", "")).rsplit(".", 1)[-1].lower()
            result.method = cfg.get("method") or target or None
            result.dataset = cfg.get("data", {}).get("dataset")
            result.seed = cfg.get("seed")
            result.setting = _experiment(run_dir)
        else:  # a job that failed before writing its config
            failure = json.loads((run_dir / "failure.json").read_text())
            overrides = _overrides(failure.get("overrides") or [])
            result.method = overrides.get("conditioning") or overrides.get("method")
            result.dataset, seed = overrides.get("data"), overrides.get("seed")
            # Not an integer: unknown (Result.seed is an int, compared and sorted as one in the tables).
            result.seed = int(seed) if seed is not None and seed.isdigit() else None
            result.setting = _experiment(run_dir, overrides.get("experiment"))
    except (OSError, ValueError, AttributeError, TypeError) as error:
        result.status, result.error = "unreadable", f"config: {type(error).__name__}: {error}"
        return result
    result.mtime = max(
        (p.stat().st_mtime for p in (run_dir / "metrics.json", run_dir / "failure.json") if p.is_file()), default=0.0
    )
    if result.status != "finished":
        return result
    metrics_path = run_dir / "eval" / "metrics.json"
    if not metrics_path.is_file():
        result.status = "not evaluated"
        result.error = f"trained, but no eval/metrics.json: python evaluate.py run_dir={shown(run_dir)}"
        return result
    try:
        result.metrics = json.loads(metrics_path.read_text())
        result.status, result.mtime = "ok", metrics_path.stat().st_mtime
    except (OSError, ValueError) as error:
        result.status, result.error = "unreadable", f"{metrics_path}: {type(error).__name__}: {error}"
    return result


def baseline_result(metrics_path: Path) -> Result:
    """An evaluated baseline's (or any standalone evaluation's) Result from its metrics.json."""
    try:
        metrics = json.loads(metrics_path.read_text())
        result = Result(
            metrics_path.parent,
            metrics["method"],
            metrics["dataset"],
            metrics=metrics,
            mtime=metrics_path.stat().st_mtime,
            baseline=True,
        )
        if not isinstance(metrics.get("euler_error", {}) or {}, dict):
            raise TypeError("euler_error is not a mapping")
        return result
    except (OSError, ValueError, KeyError, TypeError) as error:
        return Result(
            metrics_path.parent,
            None,
            None,
            status="unreadable",
            baseline=True,
            error=f"{metrics_path}: {type(error).__name__}: {error}",
        )


def _is_training_config(path: Path) -> bool:
    try:
        cfg = OmegaConf.load(path)
        return "conditioning" in cfg and "data" in cfg
    except Exception:  # an unreadable config.yaml is not taken for a training run
        return False


ATTEMPT = ".attempt-"  # a run the reproduction moved aside (`<dir>.attempt-<time>`) and started again


def _hidden(path: Path, root: Path) -> bool:
    """Inside Hydra's records (.hydra/), an evaluation's logs or an attempt moved aside: not a result of its own."""
    parts = path.relative_to(root).parts
    return any(part in (".hydra", "logs") or ATTEMPT in part for part in parts)


def training_run_dirs(runs: Path) -> set[Path]:
    """Training run directories below `runs`: a training config.yaml, or a failed job's failure.json."""
    dirs = {p.parent for p in runs.rglob("config.yaml") if not _hidden(p, runs) and _is_training_config(p)}
    return dirs | {p.parent for p in runs.rglob("failure.json") if not _hidden(p, runs)}


def collect(runs: Path) -> list[Result]:
    """Every result below `runs` (training runs first, then standalone evaluations)."""
    run_dirs = training_run_dirs(runs)
    results = [training_result(d) for d in sorted(run_dirs)]
    for path in sorted(runs.rglob("metrics.json")):
        inside_run = path.parent in run_dirs or (path.parent.name == "eval" and path.parent.parent in run_dirs)
        if not inside_run and not _hidden(path, runs):
            results.append(baseline_result(path))
    return results
