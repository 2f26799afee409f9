"""Benchmarks of the platform, written as JSON (`make bench`).

    python bench/run.py --out reports/bench.json [--only data] [--repeats 3]

Each figure is the median of several repetitions, with min and max, measured
in this one run on this machine; the JSON records the machine, the git commit
and the command of each section (`sections`; with --merge, sections not run now keep
theirs), and `machine` is the train section's. Sections:

- data: preparation of the full Human3.6M archive from a cold cache
  (target <= 60 s) and reload of the prepared cache (target <= 2 s).
- train: training iterations per second at cpu_small (GRUs of 128), H = 256 and the paper
  configuration (GRUs of 1024), batch 64, 16 -> 60 frames, on one batch, for (a) eager fp32
  (`_eager` keys), (b) the exact fast path, `model.compile` (unsuffixed keys), (c) bf16
  mixed precision, compiled (`_bf16`) and eager (`_bf16_eager`); the fp32 and bf16 2048^2
  matmul throughput measured next to every repetition; the model's analytic matmul FLOPs per
  iteration and the utilisation of each variant against its dtype's peak (target >= 0.75 for
  path (b) at the paper configuration); speedup_<config> = (b) / (a) (target >= 3 at
  cpu_small), bf16_speedup_<config> = (c) / (a); the first steps' times (the compile, from an
  empty inductor cache, and again for a twin whose graphs are cached); the training loss of
  50 steps of eager and compiled twins on the same batches and draws (exact_path_loss_rel_diff,
  target <= 1e-4); the full Lightning training step against a plain PyTorch loop of the same
  model, batch and optimiser at `cpu_small` (overhead ratio, target <= 1.10).
- runs: the wall time of a whole `python train.py experiment=cpu_small` run on Human3.6M with
  model.compile=false and =true: cpu_small_run_speedup, the compiled run compiling from an
  empty cache; cpu_small_run_speedup_warm, a second compiled run loading the first's graphs
  from the cache.
- precision: for each of `--precision-seeds` (default 0-4), three 500-step cpu_small runs on
  Human3.6M from that seed: bf16-mixed, its fp32 twin (both on the fast path) and the fp32
  eager twin. bf16_val_elbo_rel_diff: the bf16 run's val/elbo against its fp32 twin's, per
  seed (target <= 3 % for every seed); fp32_paths_val_elbo_rel_diff: the same for the two
  exact fp32 paths, which take the same draws and differ only by floating-point
  reassociation (how far 500 steps of training amplify rounding alone). The runs are kept in
  `--work-dir` and reused by a later invocation at the same commit, so an interrupted section resumes.
- approaches: bench/approaches.py, the fast path's profile and the alternatives measured.
- sampling: K = 50 futures for N conditions in one batched call against a
  loop drawing one future at a time (speed-up, target >= 10), and through the exact fast path
  (sampling_compiled_speedup); and the exp-map to
  quaternion conversion against roma's on a dataset-sized batch.
- eval: wall time of `python evaluate.py run_dir=RUN` on a `cpu_small`
  Human3.6M run (target <= 600 s), every metric on: once with a cold
  action-classifier cache (the classifier is trained first) and then warm.
  `--cpu-small-run DIR` reuses a finished run; otherwise one is trained.
"""

from __future__ import annotations

import argparse
import json
import os
import sys
import tempfile
import time
from pathlib import Path
from typing import Any

sys.path.insert(0, str(Path(__file__).resolve().parent))  # bench/ is no package: its modules import one another by name
from approaches import bench_approaches  # noqa: E402
from common import ROOT, git_commit, machine  # noqa: E402
from real_data import bench_data, bench_eval, bench_precision, bench_runs  # noqa: E402
from speed import CONFIGS, bench_sampling, bench_train  # noqa: E402

from stochmotion.files import write_text_atomically  # noqa: E402

SECTIONS = {
    "train": bench_train,
    "approaches": bench_approaches,
    "sampling": bench_sampling,
    "runs": bench_runs,
    "precision": bench_precision,
    "data": bench_data,
    "eval": bench_eval,
}


def write_figures(out: Path, figures: dict, provenance: dict, merge: bool) -> dict:
    """Write this invocation's figures over the file's (read again now: another invocation may have
    written a section since) or alone; returns what was written."""
    result = json.loads(out.read_text()) if merge and out.is_file() else {}
    sections = result.setdefault("sections", {})
    for record in sections.values():  # files from before sections recorded their machine: the file's
        record.setdefault("machine", result.get("machine"))
    result.update(figures)
    sections.update(provenance)
    last = max(sections.values(), key=lambda record: record["finished"])
    # `machine` names the train section's machine, the one the speed targets are measured on.
    result.update(command=last["command"], git_commit=last["git_commit"])
    result["machine"] = sections.get("train", last)["machine"]
    out.parent.mkdir(parents=True, exist_ok=True)
    write_text_atomically(out, json.dumps(result, indent=1))
    return result


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--out", default="reports/bench.json")
    parser.add_argument("--only", nargs="*", choices=list(SECTIONS), default=list(SECTIONS))
    parser.add_argument("--repeats", type=int, default=3)
    parser.add_argument(
        "--merge",
        action="store_true",
        help="keep the figures of sections not run now (each section records its own command)",
    )
    parser.add_argument("--paper-iterations", type=int, default=3, help="timed iterations at the paper configuration")
    parser.add_argument("--small-iterations", type=int, default=30, help="timed iterations at cpu_small and H = 256")
    parser.add_argument(
        "--configs", nargs="*", default=[name for name, _ in CONFIGS], choices=[name for name, _ in CONFIGS]
    )
    parser.add_argument("--exact-steps", type=int, default=50, help="training steps of the eager-compiled comparison")
    parser.add_argument("--sampling-conditions", type=int, default=10, help="N of the sampling benchmark")
    parser.add_argument("--eval-repeats", type=int, default=2, help="repetitions of the (minutes-long) evaluation")
    parser.add_argument("--cpu-small-run", default=None, help="a finished cpu_small run to evaluate")
    parser.add_argument(
        "--precision-seeds", type=int, nargs="*", default=[0, 1, 2, 3, 4], help="seeds of the precision section"
    )
    parser.add_argument(
        "--work-dir", default=str(ROOT / ".cache" / "bench"), help="runs kept between invocations (precision)"
    )
    parser.add_argument("--data-dir", default=os.environ.get("STOCHMOTION_DATA", str(ROOT / ".." / "shared" / "data")))
    args = parser.parse_args()

    out = Path(args.out)
    command = " ".join([Path(sys.executable).name, *sys.argv])
    # Compile times as on a fresh machine: an empty inductor cache (first steps fill it).
    os.environ["TORCHINDUCTOR_CACHE_DIR"] = tempfile.mkdtemp(prefix="bench-inductor-")
    figures: dict[str, Any] = {}  # this invocation's
    provenance: dict[str, dict] = {}
    result: dict[str, Any] = {}
    commit = git_commit()
    for name in args.only:
        print(f"[bench] {name} ...", flush=True)
        here = machine()  # each section's own load average
        started = time.perf_counter()
        figures.update(SECTIONS[name](args))
        provenance[name] = {
            "command": command,
            "git_commit": commit,
            "seconds": time.perf_counter() - started,
            "finished": time.strftime("%Y-%m-%dT%H:%M:%S%z"),
            "machine": here,
        }
        result = write_figures(out, figures, provenance, args.merge)  # a later failure loses only its own section
    print(f"{'figure':24s} {'median':>10s} {'min':>10s} {'max':>10s} {'target':>8s}")
    for key, value in result.items():
        if isinstance(value, dict) and "median" in value:
            target = f"{value['target']:.2f}" if "target" in value else "-"
            print(f"{key:24s} {value['median']:10.3f} {value['min']:10.3f} {value['max']:10.3f} {target:>8s}")
    print(f"wrote {out}")


if __name__ == "__main__":
    main()
