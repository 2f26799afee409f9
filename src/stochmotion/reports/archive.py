"""The record of every evaluated run that a report is made from, small enough to commit.

    python -m stochmotion.reports.archive --runs runs/cpu_small --out reports/cpu_small/runs

A run directory holds checkpoints and samples (hundreds of MB, and samples.npz holds poses of the
dataset) and does not outlive the machine it trained on; the tables need only its small files.
For every finished, evaluated training run (of the `--setting`s given, if any) and every evaluated
baseline below RUNS, this copies
into OUT, at the same relative path, the files that `stochmotion.reports.discovery` reads and
that a reader may want to check: `config.yaml`, Hydra's `.hydra/hydra.yaml` and
`.hydra/overrides.yaml` (the setting and the command), the training's `metrics.json`, its log
`csv/metrics.csv`, the training curves `curves.csv` and the evaluation's `eval/metrics.json`
(a baseline's `metrics.json`). Nothing made of poses is copied: no checkpoint, no samples.

`python -m stochmotion.reports --runs OUT RUNS` then makes the tables from the archive and the
live runs together, so that runs trained on different machines or days, each archived as it
finished, stand in one table; the reproduction driver archives before it reports. A run already
in the archive is replaced by a newer evaluation of the same run, never by a different run: a
run directory whose config names another method, dataset or seed than the archived one is an
error naming both.

The position protocol's runs (SPEC 4.4) are archived by `archive_positions`: every folder below
RUNS holding a `position_protocol.json` record (`python -m stochmotion.evaluation.positions`),
with that record and, for a training run, the same small training files.
"""

from __future__ import annotations

import argparse
import shutil
import sys
from collections.abc import Sequence
from pathlib import Path

from omegaconf import OmegaConf

from stochmotion.files import shown
from stochmotion.reports.discovery import Result, collect
from stochmotion.training.rundir import POSITIONS_FILE

TRAINING_FILES = (
    "config.yaml",
    ".hydra/hydra.yaml",
    ".hydra/overrides.yaml",
    "metrics.json",
    "csv/metrics.csv",
    "curves.csv",
    "eval/metrics.json",
)
BASELINE_FILES = ("metrics.json", ".hydra/hydra.yaml", ".hydra/overrides.yaml")


def identity(run: Path) -> tuple | None:
    """(method, dataset, seed) from a training run's config.yaml; None when it has none."""
    path = run / "config.yaml"
    if not path.is_file():
        return None
    cfg = OmegaConf.to_container(OmegaConf.load(path))
    assert isinstance(cfg, dict), path
    return cfg.get("method"), (cfg.get("data") or {}).get("dataset"), cfg.get("seed")


def _check_same_run(target: Path, run: Path) -> None:
    """An archived run is replaced by a newer evaluation of itself only, never by another run."""
    if target.exists() and identity(target) not in (None, identity(run)):
        raise ValueError(
            f"{shown(target)} archives another run than {shown(run)} "
            f"({identity(target)} against {identity(run)}); archive into another folder"
        )


def _copy(folder: Path, target: Path, names: tuple[str, ...]) -> list[Path]:
    """The files `names` of `folder` that exist, copied to the same paths below `target`."""
    copied = []
    for name in names:
        if (folder / name).is_file():
            (target / name).parent.mkdir(parents=True, exist_ok=True)
            shutil.copy2(folder / name, target / name)
            copied.append(target / name)
    return copied


def archive_result(result: Result, runs: Path, out: Path) -> list[Path]:
    """Copy one result's small files below `out`, at its path relative to `runs`."""
    target = out / result.path.relative_to(runs)
    if not result.baseline:
        _check_same_run(target, result.path)
    return _copy(result.path, target, BASELINE_FILES if result.baseline else TRAINING_FILES)


def archive(runs: Path, out: Path, settings: Sequence[str] | None = None) -> list[Path]:
    """Archive every evaluated result below `runs` into `out`; the files written. With `settings`,
    only the training runs of those settings (experiments), and every baseline: a report of one
    setting archives its own runs, not those of the others that share RUNS."""
    runs, out = runs.resolve(), out.resolve()
    out.mkdir(parents=True, exist_ok=True)  # an archive, if empty, that the tables can read
    written = []
    for result in collect(runs):
        if result.status != "ok" or out in result.path.parents or result.path == out:
            continue
        if settings is not None and not result.baseline and result.setting not in settings:
            continue
        written += archive_result(result, runs, out)
    return written


def archive_positions(runs: Path, out: Path) -> list[Path]:
    """Archive every position-protocol record below `runs` into `out`, with its run's small files."""
    runs, out = runs.resolve(), out.resolve()
    out.mkdir(parents=True, exist_ok=True)
    written = []
    for record in sorted(runs.rglob(POSITIONS_FILE)):
        folder = record.parent
        if out in folder.parents or folder == out:
            continue
        target = out / folder.relative_to(runs)
        _check_same_run(target, folder)
        written += _copy(folder, target, (POSITIONS_FILE, *TRAINING_FILES))
    return written


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(prog="python -m stochmotion.reports.archive", description=__doc__.splitlines()[0])
    parser.add_argument("--runs", required=True, help="the runs folder (a reproduction's or a sweep's)")
    parser.add_argument("--out", required=True, help="the archive, e.g. reports/cpu_small/runs")
    parser.add_argument(
        "--setting", action="append", help="archive only this setting's training runs and the baselines (repeatable)"
    )
    args = parser.parse_args(argv)
    runs = Path(args.runs)
    if not runs.is_dir():
        print(f"error: runs folder {runs} does not exist", file=sys.stderr)
        return 1
    try:
        written = archive(runs, Path(args.out), args.setting)
    except ValueError as error:
        print(f"error: {error}", file=sys.stderr)
        return 1
    print(f"archived {len(written)} files into {args.out}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
