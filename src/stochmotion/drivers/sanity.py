"""Sanity rows of the Quality metric on a dataset: real motion about 0.5, zero velocity far lower (SPEC 5).

    python -m stochmotion.drivers.sanity --data h36m --source ../shared/data/h3.6m.zip
    python -m stochmotion.drivers.sanity --data cmu --source ../shared/data/cmu_mocap.zip

Runs `evaluate.py baseline=real_motion` and `baseline=zero_velocity` (Inception Score off, every
other setting at the evaluation defaults: quality_n 2000) into RUNS/<data>/<baseline>/, where
`stochmotion.reports` finds them for Table 1's reference rows, then evaluates real motion again
with the Quality seeds of `--spread-seeds` (into a temporary folder) to show how far one
classifier's held-out accuracy moves. Writes OUT/<data>.json: the commands, each Quality, the
checks (real motion, seed 0 as in Table 1, within `TOLERANCE` of 0.5; zero velocity below real
motion by more than that), whether every seed was within it, wall times, the git commit and the
machine. Exits 1 when a check fails.
"""

from __future__ import annotations

import argparse
import json
import shlex
import subprocess
import sys
import tempfile
import time
from pathlib import Path

from stochmotion.drivers.commands import baseline_command, python
from stochmotion.files import shown, shown_in, write_text_atomically
from stochmotion.project import git_state, machine, project_root

TOLERANCE = 0.05  # how far from 0.5 real motion's Quality may be


def evaluate(baseline: str, data: str, out: Path, overrides: list[str]) -> tuple[list[str], dict, float]:
    """(command, metrics.json, wall seconds) of one `evaluate.py` run."""
    command = baseline_command(baseline, data, out, None, ["inception=false", "overwrite=true", *overrides])
    started = time.perf_counter()
    done = subprocess.run(command, cwd=project_root(("evaluate.py",)), capture_output=True, text=True)
    if done.returncode != 0:
        raise RuntimeError(f"{shlex.join(command)} exited {done.returncode}: {done.stderr[-2000:]}")
    return command, json.loads((out / "metrics.json").read_text()), time.perf_counter() - started


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(prog="python -m stochmotion.drivers.sanity", description=__doc__.splitlines()[0])
    parser.add_argument("--data", required=True, choices=("h36m", "cmu", "synthetic"))
    parser.add_argument("--source", default=None, help="the release's zip, folder or URL (real data)")
    parser.add_argument("--runs", default="runs/quality_sanity", help="where the two evaluations go")
    parser.add_argument("--out", default="reports/quality_sanity", help="where <data>.json goes")
    parser.add_argument(
        "--spread-seeds",
        type=int,
        nargs="*",
        default=[1, 2, 3, 4],
        help="further Quality seeds for real motion (default 1 2 3 4)",
    )
    parser.add_argument("overrides", nargs="*", help="more evaluate.py overrides, e.g. quality_n=500")
    args = parser.parse_args(argv)
    overrides = ([f"data.source={args.source}"] if args.source else []) + args.overrides
    runs = Path(args.runs) / args.data
    record: dict = {
        "data": args.data,
        "invocation": shown_in(
            shlex.join(python("-m", "stochmotion.drivers.sanity", *(sys.argv[1:] if argv is None else argv)))
        ),
        "git": git_state(),
        "machine": machine(),
        "evaluations": {},
    }
    started = time.perf_counter()
    for baseline in ("real_motion", "zero_velocity"):
        command, metrics, wall = evaluate(baseline, args.data, (runs / baseline).absolute(), overrides)
        record["evaluations"][baseline] = {
            "command": shown_in(shlex.join(command)),
            "quality": metrics["quality"],
            "note": shown_in(metrics["notes"]["quality"]),
            "metrics": shown(runs / baseline / "metrics.json"),
            "wall_s": round(wall, 1),
        }
    spread = {0: record["evaluations"]["real_motion"]["quality"]}
    with tempfile.TemporaryDirectory() as scratch:
        for seed in args.spread_seeds:
            _, metrics, _ = evaluate(
                "real_motion", args.data, Path(scratch) / f"seed{seed}", [*overrides, f"quality_seed={seed}"]
            )
            spread[seed] = metrics["quality"]
    real, zero = spread[0], record["evaluations"]["zero_velocity"]["quality"]
    values = list(spread.values())
    record["real_motion_quality_by_seed"] = {str(seed): value for seed, value in spread.items()}
    record["real_motion_quality_spread"] = {"mean": sum(values) / len(values), "min": min(values), "max": max(values)}
    record["checks"] = {
        f"real_motion within {TOLERANCE} of 0.5": abs(real - 0.5) <= TOLERANCE,
        f"zero_velocity below real_motion by more than {TOLERANCE}": zero < real - TOLERANCE,
    }
    record["every_seed_within_tolerance"] = all(abs(v - 0.5) <= TOLERANCE for v in values)
    record["wall_s"] = round(time.perf_counter() - started, 1)
    path = write_text_atomically(Path(args.out) / f"{args.data}.json", json.dumps(record, indent=1) + "\n")
    print(f"real motion Quality {real:.3f} (seeds {', '.join(f'{v:.3f}' for v in values)}), zero velocity {zero:.3f}")
    print(f"record: {shown(path)}")
    return 0 if all(record["checks"].values()) else 1


if __name__ == "__main__":
    sys.exit(main())
