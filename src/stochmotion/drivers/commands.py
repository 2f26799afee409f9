"""Every command line the drivers run: train.py (a sweep's multirun, one run, a resumed run),
evaluate.py (a run, a baseline), the position protocol's evaluation (a run, a baseline), the
Fig. 5-6 curves and the reports.

A scale (stochmotion.scales) gives each command its options: `scale.train` (and `curves_train`
for runs with curves) to train.py, the `eval:` block (`scale.evaluate`) to evaluate.py,
`scale.curves` to the curves. Each command starts with this interpreter and runs from the
repository root (`stochmotion.drivers.steps.run`).
"""

from __future__ import annotations

import sys
from collections.abc import Sequence
from pathlib import Path
from typing import TYPE_CHECKING

from stochmotion.project import project_root
from stochmotion.scales import Scale, quoted
from stochmotion.training.rundir import POSITIONS_FILE

if TYPE_CHECKING:  # for the annotation only: the sweep driver imports this module
    from stochmotion.drivers.sweeps import Sweep

TRAINING_CURVES = "callbacks=[default,training_curves]"  # the callback that records Fig. 5-6 during training


def python(*args: str) -> list[str]:
    return [sys.executable, *args]


def launcher_overrides(launcher: str, jobs: int) -> list[str]:
    if launcher == "slurm":
        return ["hydra/launcher=slurm"]
    if launcher != "local":
        raise ValueError(f"launcher={launcher!r}; expected local or slurm")
    return ["hydra/launcher=local_parallel", f"hydra.launcher.n_jobs={jobs}"] if jobs > 1 else []


def multirun_command(
    sweep: Sweep,
    scale: Scale,
    seeds: str,
    sweep_dir: Path,
    launcher: str = "local",
    jobs: int = 1,
    overrides: Sequence[str] = (),
) -> list[str]:
    """The Hydra multirun of a sweep at a scale."""
    extra = list(scale.train) + (list(scale.curves_train) if sweep.quality_curves else [])
    return python(
        "train.py",
        "-m",
        f"hydra.searchpath=[{quoted('file://' + str(project_root()))}]",
        f"+sweeps={sweep.name}",
        f"experiment={scale.experiment}",
        f"seed={seeds}",
        f"hydra.sweep.dir={quoted(sweep_dir)}",
        *launcher_overrides(launcher, jobs),
        *extra,
        *overrides,
    )


def train_command(
    experiment: str,
    dataset: str,
    method: str,
    seed: int,
    run_dir: Path,
    scale: Scale,
    curves: bool = False,
    overrides: Sequence[str] = (),
) -> list[str]:
    """One training run of a method, into `run_dir`; with `curves`, the Fig. 5-6 callback on."""
    return python(
        "train.py",
        f"experiment={experiment}",
        f"data={dataset}",
        f"conditioning={method}",
        f"seed={seed}",
        f"hydra.run.dir={quoted(run_dir)}",
        *([TRAINING_CURVES, *scale.curves_train] if curves else []),
        *scale.train,
        *overrides,
    )


def resume_command(run_dir: Path) -> list[str]:
    """An interrupted run continued from its last.ckpt, with the run's own config."""
    return python("train.py", f"resume={quoted(run_dir)}")


def evaluate_command(run_dir: Path, scale: Scale, overrides: Sequence[str] = ()) -> list[str]:
    return python("evaluate.py", f"run_dir={quoted(run_dir)}", *scale.evaluate, *overrides)


def baseline_command(
    baseline: str, dataset: str, out_dir: Path, scale: Scale | None, overrides: Sequence[str] = ()
) -> list[str]:
    """A baseline evaluated into `out_dir`, with the scale's evaluation options (None: evaluate.py's defaults)."""
    return python(
        "evaluate.py",
        f"baseline={baseline}",
        f"data={dataset}",
        f"hydra.run.dir={quoted(out_dir)}",
        *(scale.evaluate if scale else ()),
        *overrides,
    )


def positions_command(run_dir: Path) -> list[str]:
    """A run of the position protocol evaluated into RUN/position_protocol.json (SPEC 4.4)."""
    return python(
        "-m", "stochmotion.evaluation.positions", "--run", str(run_dir), "--out", str(run_dir / POSITIONS_FILE)
    )


def positions_baseline_command(baseline: str, out_dir: Path, source: str | None = None) -> list[str]:
    """A baseline on the position protocol's 48-vectors, into OUT/position_protocol.json."""
    where = ["--source", source] if source else []
    return python(
        "-m", "stochmotion.evaluation.positions", "--baseline", baseline, *where, "--out", str(out_dir / POSITIONS_FILE)
    )


def curves_command(run_dirs: Sequence[Path], scale: Scale) -> list[str]:
    """The Quality of every periodic checkpoint of the runs (Fig. 6), beside their training curves."""
    return python("-m", "stochmotion.evaluation.curves", "--quality", *scale.curves, *map(str, run_dirs))


def reports_command(runs: Sequence[Path], out: Path, options: Sequence[str] = ()) -> list[str]:
    """The tables and figures of the results below `runs`, replacing those in `out`."""
    return python("-m", "stochmotion.reports", "--runs", *map(str, runs), "--out", str(out), "--force", *options)


def positions_reports_command(records: Path, out: Path) -> list[str]:
    """The position protocol's table and figure from the records below `records`, into `out`."""
    return python("-m", "stochmotion.reports.positions", "--records", str(records), "--out", str(out))
