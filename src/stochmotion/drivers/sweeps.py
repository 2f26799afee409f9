"""The sweeps of sweeps/ (Hydra multirun definitions) and the driver that turns one into tables.

    python -m stochmotion.drivers.sweeps table1 --scale cpu_small --jobs 2
    python -m stochmotion.drivers.sweeps table23 --scale paper --launcher slurm --seeds 0,1,2 \\
        -- hydra.launcher.partition=gpu
    python -m stochmotion.drivers.sweeps fig56 --scale cpu_small --dry-run    # print the commands only

A sweep file (`sweeps/<name>.yaml`) is a `# @package _global_` config that train.py loads as
`+sweeps=<name>` once `hydra.searchpath` includes the repository root: its
`hydra.sweeper.params` are the axes (data x conditioning x seed) and its `sweep:` block names
the tables and figures it is for and whether the driver measures the Quality of every periodic
checkpoint. The conditioning axis and the baselines come from conf/ (stochmotion.methods). The
scale is the experiment (`experiment=cpu_small` or `experiment=paper`), whose `scale:` and `eval:`
blocks give every command's options (stochmotion.scales).

The driver runs, in order, each step being a plain command it prints first:

1. `python train.py -m ... +sweeps=<name> experiment=<scale> seed=<seeds>` with the basic
   launcher (`--jobs 1`), the joblib one (`--jobs N`, conf/hydra/launcher/local_parallel.yaml)
   or SLURM (`--launcher slurm`, conf/hydra/launcher/slurm.yaml), into
   `RUNS/<name>/<time>/<data>_<conditioning>_seed<seed>/`;
2. `python evaluate.py run_dir=RUN` for every finished run not evaluated yet, and
   `python evaluate.py baseline=...` for the sweep's baselines, `--jobs` at a time;
3. with `quality_curves`, `python -m stochmotion.evaluation.curves --quality RUN` per run;
4. `python -m stochmotion.reports --runs RUNS --out OUT --force` (the driver's own output
   folder, regenerated from all the scale's sweeps).

A job that fails does not stop the others (its run directory keeps `failure.json`, and the
tables mark its cells); the driver exits non-zero when any step failed.
"""

from __future__ import annotations

import argparse
import shlex
import sys
import time
from collections.abc import Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import cast

from omegaconf import DictConfig, OmegaConf

from stochmotion import methods as registry
from stochmotion import (
    resolvers,  # noqa: F401  (the sweep files' `stochmotion_schemes` resolver)
    scales,
)
from stochmotion.drivers.commands import (
    baseline_command,
    curves_command,
    evaluate_command,
    multirun_command,
    reports_command,
)
from stochmotion.drivers.steps import run, run_all, thread_env
from stochmotion.project import project_root
from stochmotion.reports.discovery import training_run_dirs, training_status
from stochmotion.scales import Scale


@dataclass(frozen=True)
class Sweep:
    """A sweep file's axes and driver options."""

    name: str
    path: Path
    datasets: tuple[str, ...]
    methods: tuple[str, ...]
    seeds: str
    baselines: tuple[str, ...] = ()  # conf/baseline's methods of its tables, evaluated, not trained
    quality_curves: bool = False
    tables: tuple[str, ...] = field(default_factory=tuple)
    figures: tuple[str, ...] = field(default_factory=tuple)


def sweeps_dir() -> Path:
    return project_root(("sweeps",)) / "sweeps"


def available_sweeps() -> list[str]:
    return sorted(p.stem for p in sweeps_dir().glob("*.yaml"))


def load_sweep(name: str) -> Sweep:
    """sweeps/<name>.yaml read as YAML (its Hydra defaults list is not needed here).

    Its axes are resolved as Hydra resolves them (the conditioning axis through the
    `stochmotion_schemes` resolver, from conf/); its baselines are those of its tables.
    """
    path = sweeps_dir() / f"{name}.yaml"
    if not path.is_file():
        raise ValueError(f"no sweep {name!r}: expected {path}; available: {', '.join(available_sweeps())}")
    conf = OmegaConf.load(path)
    if not isinstance(conf, DictConfig):
        raise ValueError(f"{path}: a sweep file is a mapping (sweep:, hydra.sweeper.params:), not a list")
    info = cast(dict, OmegaConf.to_container(conf.get("sweep") or OmegaConf.create(), resolve=True))
    node = OmegaConf.select(conf, "hydra.sweeper.params")
    params = cast(dict, OmegaConf.to_container(node, resolve=True)) if node is not None else {}
    missing = [key for key in ("data", "conditioning") if key not in params]
    if missing:
        raise ValueError(f"{path}: hydra.sweeper.params lacks {missing}")
    split = lambda value: tuple(str(value).split(","))  # noqa: E731
    tables, figures = tuple(info.get("tables") or ()), tuple(info.get("figures") or ())
    return Sweep(
        name=name,
        path=path,
        datasets=split(params["data"]),
        methods=split(params["conditioning"]),
        seeds=str(params.get("seed", "0")),
        baselines=registry.baselines(tables),
        quality_curves=bool(info.get("quality_curves", False)),
        tables=tables,
        figures=figures,
    )


# ------------------------------------------------------------------------------ runs


def run_state(run_dir: Path) -> str:
    """finished | failed | incomplete, from stochmotion.training.rundir.run_status when it exists."""
    return training_status(run_dir)["status"]


def training_runs(folder: Path) -> list[Path]:
    """Training run directories (holding a training config.yaml or a failure.json) below `folder`."""
    return sorted(training_run_dirs(folder)) if folder.is_dir() else []


# ------------------------------------------------------------------------------ driver


def drive(
    sweep: Sweep,
    scale: Scale,
    runs: Path,
    out: Path,
    seeds: str | None = None,
    launcher: str = "local",
    jobs: int = 1,
    overrides: Sequence[str] = (),
    dry_run: bool = False,
) -> int:
    """Train, evaluate and report one sweep; returns 0 when every step succeeded."""
    stamp = time.strftime("%Y-%m-%d_%H-%M-%S")
    sweep_dir = (runs / sweep.name / stamp).resolve()
    seeds = seeds or scale.seeds
    print(
        f"# {sweep.name} ({sweep.path.name}): data {','.join(sweep.datasets)} x conditioning "
        f"{','.join(sweep.methods)} x seed {seeds}; baselines: {','.join(sweep.baselines) or 'none'}",
        flush=True,
    )
    results = [
        run(multirun_command(sweep, scale, seeds, sweep_dir, launcher, jobs, overrides), thread_env(jobs), dry_run)
    ]
    if results[0].returncode != 0:
        print(
            f"warning: some training jobs failed (exit {results[0].returncode}); continuing with the others",
            file=sys.stderr,
        )
    data_overrides = [o for o in overrides if o.startswith(("data.source=", "paths."))]
    evaluations = [
        baseline_command(b, d, sweep_dir / f"{d}_{b}", scale, data_overrides)
        for b in sweep.baselines
        for d in sweep.datasets
    ]
    finished = [] if dry_run else [r for r in training_runs(sweep_dir) if run_state(r) == "finished"]
    evaluations += [evaluate_command(r, scale) for r in finished if not (r / "eval" / "metrics.json").is_file()]
    results += run_all(evaluations, jobs, dry_run)
    if sweep.quality_curves and (finished or dry_run):
        results.append(run(curves_command(finished or [sweep_dir / "RUN"], scale), dry_run=dry_run))
    results.append(run(reports_command([runs], out), dry_run=dry_run))
    failed = [r for r in results if r.returncode != 0]
    for result in failed:
        print(f"failed (exit {result.returncode}): {shlex.join(result.command)}", file=sys.stderr)
    return 1 if failed else 0


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(
        prog="python -m stochmotion.drivers.sweeps",
        description=__doc__.split("\n\n")[0],
        epilog="Arguments after -- are passed to train.py (e.g. data.source=...).",
    )
    parser.add_argument("sweep", help=f"one of: {', '.join(available_sweeps())}")
    parser.add_argument(
        "--scale", default="cpu_small", choices=scales.available(), help="an experiment with a `scale:` block"
    )
    parser.add_argument("--seeds", help="seed axis, e.g. 0,1,2 (default: the scale's `scale.seeds`)")
    parser.add_argument("--launcher", default="local", choices=("local", "slurm"))
    parser.add_argument("--jobs", type=int, default=1, help="local jobs at once (joblib launcher when > 1)")
    parser.add_argument("--runs", help="folder of this scale's sweeps (default runs/sweeps/SCALE)")
    parser.add_argument("--out", help="folder of the tables and figures (default reports/sweeps/SCALE)")
    parser.add_argument("--dry-run", action="store_true", help="print the commands without running them")
    args, overrides = parser.parse_known_args(argv)
    overrides = [o for o in overrides if o != "--"]
    try:
        sweep = load_sweep(args.sweep)
    except ValueError as error:
        print(f"error: {error}", file=sys.stderr)
        return 2
    runs = Path(args.runs or f"runs/sweeps/{args.scale}").resolve()
    out = Path(args.out or f"reports/sweeps/{args.scale}").resolve()
    scale = scales.load(args.scale)
    return drive(sweep, scale, runs, out, args.seeds, args.launcher, args.jobs, overrides, args.dry_run)


if __name__ == "__main__":
    sys.exit(main())
