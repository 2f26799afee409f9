"""The sections that need the Human3.6M archive (`--data-dir`; each is skipped without it).

- data (bench_data): preparation of the archive from a cold cache and reload of the prepared one.
- eval (bench_eval): `python evaluate.py` on a cpu_small run, cold and warm classifier cache.
- runs (bench_runs): whole `python train.py experiment=cpu_small` runs, eager against the exact
  fast path (train_run).
- precision (bench_precision): 500-step bf16, fp32 and fp32 eager twins over several seeds,
  kept in `--work-dir` and reused at the same commit (kept_run).
"""

from __future__ import annotations

import json
import os
import shutil
import sys
import tempfile
import time
import warnings
from pathlib import Path

from common import git_commit, run_command, summary, timed, with_target

# ------------------------------------------------------------------------ data and evaluation


def bench_data(args) -> dict:
    from stochmotion.data.prepare import load_release

    archive = Path(args.data_dir) / "h3.6m.zip"
    if not archive.is_file():
        return {"skipped": f"{archive} not found"}
    scratch = Path(tempfile.mkdtemp(prefix="bench-cache-"))
    cold = scratch / "cold"

    def clear() -> None:
        shutil.rmtree(cold, ignore_errors=True)

    def load(cache: Path) -> None:
        with warnings.catch_warnings():
            warnings.simplefilter("ignore")
            load_release("h36m", archive, cache)

    try:
        prep = timed(lambda: load(cold), args.repeats, setup=clear)
        load(scratch / "warm")
        reload = timed(lambda: load(scratch / "warm"), max(args.repeats, 5))
    finally:
        shutil.rmtree(scratch, ignore_errors=True)
    return {"prep_seconds": with_target("prep_seconds", prep), "reload_seconds": with_target("reload_seconds", reload)}


def bench_eval(args) -> dict:
    archive = Path(args.data_dir) / "h3.6m.zip"
    if not archive.is_file():
        return {"eval_skipped": f"{archive} not found"}
    scratch = Path(tempfile.mkdtemp(prefix="bench-eval-"))
    cache = scratch / "cache"
    run = Path(args.cpu_small_run) if args.cpu_small_run else scratch / "cpu_small"
    if not args.cpu_small_run:
        print("[bench] training a cpu_small run first (about 10 minutes)", flush=True)
        run_command(
            [
                sys.executable,
                "train.py",
                "experiment=cpu_small",
                f"data.source={archive}",
                f"data.cache_dir={cache}",
                f"hydra.run.dir={run}",
                "trainer.enable_progress_bar=false",
            ]
        )
    command = [
        sys.executable,
        "evaluate.py",
        f"run_dir={run}",
        f"data_source={archive}",
        f"paths.cache_dir={cache}",
        "overwrite=true",
    ]
    try:
        cold = timed(lambda: run_command(command), 1)
        warm = timed(lambda: run_command(command), args.eval_repeats)
    finally:
        shutil.rmtree(scratch, ignore_errors=True)
    return {
        "eval_seconds_cpu_small": with_target("eval_seconds_cpu_small", warm),
        "eval_seconds_cpu_small_cold_classifier": cold,
        "eval_run": str(run),
    }


# ------------------------------------------------------------------------ whole runs


def train_run(archive: Path, run: Path, overrides: list[str], inductor_cache: Path) -> tuple[float, dict]:
    """Wall time and metrics.json of one `python train.py experiment=cpu_small` run on Human3.6M,
    compiling into (or loading from) `inductor_cache`."""
    command = [
        sys.executable,
        "train.py",
        "experiment=cpu_small",
        f"data.source={archive}",
        f"hydra.run.dir={run}",
        "trainer.enable_progress_bar=false",
        "trainer.max_time=null",
        *overrides,
    ]
    print("[bench] " + " ".join(command), flush=True)
    start = time.perf_counter()
    run_command(command, env={**os.environ, "TORCHINDUCTOR_CACHE_DIR": str(inductor_cache)})
    return time.perf_counter() - start, json.loads((run / "metrics.json").read_text())


def bench_runs(args) -> dict:
    """Whole cpu_small runs, eager against the exact fast path: first from an empty inductor cache
    (the run pays its compile, as the first run of its sizes on a machine does), then again with
    the graphs that run left in the cache (as every later run of the same sizes)."""
    archive = Path(args.data_dir) / "h3.6m.zip"
    if not archive.is_file():
        return {"runs_skipped": f"{archive} not found"}
    scratch = Path(tempfile.mkdtemp(prefix="bench-runs-"))
    cache = scratch / "inductor"  # empty: a cold compile, as on a fresh machine
    try:
        eager_s, eager = train_run(archive, scratch / "eager", ["model.compile=false"], cache)
        compiled_s, compiled = train_run(archive, scratch / "compiled", ["model.compile=true"], cache)
        warm_s, warm = train_run(archive, scratch / "compiled_warm", ["model.compile=true"], cache)
    finally:
        shutil.rmtree(scratch, ignore_errors=True)
    return {
        "cpu_small_run_seconds_eager": eager_s,
        "cpu_small_run_seconds_compiled": compiled_s,
        "cpu_small_run_seconds_compiled_warm": warm_s,
        "cpu_small_run_steps": [eager["global_step"], compiled["global_step"], warm["global_step"]],
        "cpu_small_run_speedup": eager_s / compiled_s,
        "cpu_small_run_speedup_warm": eager_s / warm_s,
        "cpu_small_run_val_elbo": {
            "eager": eager["val/elbo"],
            "compiled": compiled["val/elbo"],
            "compiled_warm": warm["val/elbo"],
        },
    }


PRECISION_RUNS = {  # name: overrides of a 500-step cpu_small run (10 epochs of 50 iterations)
    "fp32": ["trainer.max_epochs=10"],
    "fp32_eager": ["trainer.max_epochs=10", "model.compile=false"],
    "bf16": ["trainer.max_epochs=10", "trainer.precision=bf16-mixed"],
}
BF16_TARGET = 0.03


def kept_run(archive: Path, run: Path, overrides: list[str], commit: str, inductor_cache: Path) -> dict:
    """metrics.json of a run in `run` finished by this commit's code, or of a new one.

    A run left unfinished is started again; a tree with uncommitted changes reuses nothing.
    """
    metrics, stamp = run / "metrics.json", run / "bench_commit"
    if metrics.is_file() and stamp.is_file() and stamp.read_text() == commit and not commit.endswith("-dirty"):
        print(f"[bench] reusing {run}", flush=True)
        return json.loads(metrics.read_text())
    shutil.rmtree(run, ignore_errors=True)
    finished = train_run(archive, run, overrides, inductor_cache)[1]
    stamp.write_text(commit)
    return finished


def paired_rel_diffs(runs: dict, seeds: list[int], name: str, twin: str) -> dict:
    diffs = [abs(runs[s][name] - runs[s][twin]) / abs(runs[s][twin]) for s in seeds]
    return {**summary(diffs), "per_seed": dict(zip(map(str, seeds), diffs))}


def on_every_seed(figure: dict, target: float) -> dict:
    """Attach an upper `target` that every seed's figure must meet (`missed_by`: the worst's factor)."""
    figure.update(target=target, meets_target=figure["max"] <= target)
    if not figure["meets_target"]:
        figure["missed_by"] = figure["max"] / target
    return figure


def bench_precision(args) -> dict:
    """bf16-mixed against fp32, and the fp32 fast path against fp32 eager, over several seeds."""
    archive = Path(args.data_dir) / "h3.6m.zip"
    if not archive.is_file():
        return {"precision_skipped": f"{archive} not found"}
    work = Path(args.work_dir) / "precision"
    cache = work / "inductor"  # kept: compile times are not measured here
    seeds, commit = args.precision_seeds, git_commit()
    runs: dict[int, dict] = {}
    for seed in seeds:
        runs[seed] = {}
        for name, overrides in PRECISION_RUNS.items():
            run = work / f"seed{seed}" / name
            metrics = kept_run(archive, run, [*overrides, f"seed={seed}"], commit, cache)
            if metrics["global_step"] != 500:
                raise RuntimeError(f"{run} stopped at step {metrics['global_step']}, not 500")
            runs[seed][name] = metrics["val/elbo"]
    return {
        "bf16_val_elbo_rel_diff": on_every_seed(paired_rel_diffs(runs, seeds, "bf16", "fp32"), BF16_TARGET),
        "fp32_paths_val_elbo_rel_diff": paired_rel_diffs(runs, seeds, "fp32_eager", "fp32"),
        "precision_val_elbo": {"steps": 500, "seeds": {str(s): runs[s] for s in seeds}},
    }
