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
import math
import os
import platform
import shutil
import statistics
import subprocess
import sys
import tempfile
import time
import warnings
from collections.abc import Callable
from pathlib import Path
from typing import Any

import torch

from stochmotion.files import write_text_atomically
from stochmotion.project import versions

ROOT = Path(__file__).resolve().parents[1]
TARGETS = {"prep_seconds": 60.0, "reload_seconds": 2.0, "eval_seconds_cpu_small": 600.0}
LOWER_BOUNDS = {"utilisation_paper": 0.75, "sampling_speedup": 10.0, "speedup_cpu_small": 3.0}
CPU_FLAGS = ("avx2", "avx512f", "avx512_bf16", "amx_tile", "amx_bf16")  # what fp32 and bf16 matmuls can use
UPPER_RATIOS = {"lightning_overhead_cpu_small": 1.10}


def machine() -> dict:
    model = platform.processor() or platform.machine()
    cpuinfo = Path("/proc/cpuinfo")
    if cpuinfo.exists():
        names = [
            line.split(":", 1)[1].strip() for line in cpuinfo.read_text().splitlines() if line.startswith("model name")
        ]
        model = names[0] if names else model
    flags = set()
    if cpuinfo.exists():
        lines = [line for line in cpuinfo.read_text().splitlines() if line.startswith("flags")]
        flags = set(lines[0].split(":", 1)[1].split()) if lines else set()
    return {
        "cpu": model,
        "cpu_flags": {flag: flag in flags for flag in CPU_FLAGS},
        "cores": os.cpu_count(),
        "torch": torch.__version__,
        "torch_threads": torch.get_num_threads(),
        "python": platform.python_version(),
        "platform": platform.platform(),
        "versions": versions(),
        # What else ran: the 1-minute load average when the section started (2.0 on 2 cores: both busy).
        "load_average_1min": os.getloadavg()[0] if hasattr(os, "getloadavg") else None,
    }


def git_commit() -> str:
    try:
        commit = subprocess.run(
            ["git", "rev-parse", "HEAD"], cwd=ROOT, capture_output=True, text=True, check=True
        ).stdout.strip()
        # The benchmark's own output is not a change to what it measures.
        status = ["git", "status", "--porcelain", "--untracked-files=no", "--", ".", ":(exclude)reports/bench.json"]
        dirty = subprocess.run(status, cwd=ROOT, capture_output=True, text=True).stdout.strip()
        return commit + ("-dirty" if dirty else "")
    except (OSError, subprocess.CalledProcessError):
        return "unknown"


def timed(function: Callable[[], object], repeats: int, setup: Callable[[], object] | None = None) -> dict:
    """Median, min and max wall time of `function` over `repeats` runs (`setup` untimed before each)."""
    times = []
    for _ in range(repeats):
        if setup is not None:
            setup()
        start = time.perf_counter()
        function()
        times.append(time.perf_counter() - start)
    return {"median": statistics.median(times), "min": min(times), "max": max(times), "repeats": repeats}


def with_target(name: str, figure: dict) -> dict:
    """Attach the target of `name`; `missed_by` is the factor by which the median misses it."""
    if name in TARGETS or name in UPPER_RATIOS:
        target = TARGETS.get(name, UPPER_RATIOS.get(name))
        figure.update(target=target, meets_target=figure["median"] <= target)
        if not figure["meets_target"]:
            figure["missed_by"] = figure["median"] / target
    elif name in LOWER_BOUNDS:
        target = LOWER_BOUNDS[name]
        figure.update(target=target, meets_target=figure["median"] >= target)
        if not figure["meets_target"]:
            figure["missed_by"] = target / figure["median"]
    return figure


def summary(values: list[float]) -> dict:
    return {"median": statistics.median(values), "min": min(values), "max": max(values), "repeats": len(values)}


def ratio_summary(numerators: list[float], denominators: list[float]) -> dict:
    """Per-repetition ratios of figures measured side by side."""
    return summary([a / b for a, b in zip(numerators, denominators)])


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


def run_command(command: list[str], env: dict[str, str] | None = None) -> None:
    result = subprocess.run(command, cwd=ROOT, capture_output=True, text=True, env=env)
    if result.returncode != 0:
        raise RuntimeError(f"{' '.join(command)} failed:\n{result.stderr[-3000:]}")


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


# ------------------------------------------------------------------------ training


def build_model(hidden_size: int, compiled: bool = False, decode_chunk: int | None = None):
    from stochmotion.model import Backbone
    from stochmotion.network import DECODE_CHUNK

    conditioning = {"_target_": "stochmotion.mixmatch.MixAndMatch", "alpha": 0.5}
    return Backbone(
        conditioning=conditioning,
        skeleton="h36m",
        n_predicted=60,
        hidden_size=hidden_size,
        compile=compiled,
        decode_chunk=decode_chunk or DECODE_CHUNK,
        kl_annealing={"steepness": 0.01, "midpoint": 100},
        curriculum={"start_step": 0, "end_step": 100},
    )


def random_batch(batch: int, t: int = 16, horizon: int = 60, joints: int = 32, seed: int = 0) -> dict:
    from stochmotion.geometry import quat_normalize

    generator = torch.Generator().manual_seed(seed)
    window = quat_normalize(torch.randn(batch, t + horizon, joints, 4, generator=generator))
    return {"observed": window[:, :t], "future": window[:, t:], "action": torch.zeros(batch, dtype=torch.long)}


def analytic_flops(hidden: int, batch: int = 64, t: int = 16, horizon: int = 60, pose: int = 128) -> float:
    """Matmul FLOPs of one training iteration (forward x 3 for forward + backward) of Mix-and-Match."""
    gru = lambda steps, inputs: steps * 2 * batch * 3 * hidden * (inputs + hidden)  # noqa: E731
    n = math.ceil(0.5 * hidden)
    linear = lambda i, o: 2 * batch * i * o  # noqa: E731
    latent = hidden - n
    conditioning = (
        linear(hidden, hidden)
        + linear(hidden, 2 * latent)  # VAE encoder
        + linear(latent, hidden)  # g, the latent map (position placement)
        + 3 * linear(hidden, hidden)  # ResBlock2, L -> L
        + linear(hidden, hidden)
    )  # VAE decoder
    forward = gru(t, pose) + gru(horizon, pose) + conditioning + gru(horizon, pose) + horizon * linear(hidden, pose)
    return 3.0 * forward


def matmul_flops_per_second(
    size: int = 2048, repeats: int = 5, dtype: torch.dtype = torch.float32, shape: tuple[int, int, int] | None = None
) -> list[float]:
    """FLOP/s of a size^2 by size^2 product (or (m x k) by (k x n) for shape = (m, k, n)), per repetition."""
    m, k, n = shape or (size, size, size)
    a, b = torch.randn(m, k, dtype=dtype), torch.randn(k, n, dtype=dtype)
    a @ b  # warm-up
    out = []
    for _ in range(repeats):
        start = time.perf_counter()
        a @ b
        out.append(2 * m * k * n / (time.perf_counter() - start))
    return out


def plain_step_function(
    model, clip: float = 5.0, p_tf: float | None = None, bf16: bool = False, device_type: str = "cpu"
):
    """One iteration of the training step's arithmetic, without Lightning.

    p_tf: the teacher-forcing probability (default the schedule's first, 1); bf16: the
    forward pass and losses under CPU autocast to bfloat16, as trainer.precision=bf16-mixed.
    Returns step(batch) -> the loss (a detached tensor).
    """
    optimizer = torch.optim.Adam(model.parameters(), lr=1e-3)
    state = {"step": 0}
    p_tf = model.teacher_forcing(0) if p_tf is None else p_tf

    def step(batch: dict) -> torch.Tensor:
        model.conditioning.set_variation(model.curriculum(state["step"]))
        with torch.autocast(device_type, dtype=torch.bfloat16, enabled=bf16):
            predicted, kl = model(batch["observed"], batch["future"], p_tf)
            terms = model.network.losses(predicted, batch["future"], kl)
            loss = model.network.reconstruction(terms) + model.kl_annealing(state["step"]) * terms["kl"]
        optimizer.zero_grad(set_to_none=True)
        loss.backward()
        torch.nn.utils.clip_grad_norm_(model.parameters(), clip)
        optimizer.step()
        state["step"] += 1
        return loss.detach()

    return step


def iterations_per_second(step, batch: dict, iterations: int) -> float:
    step(batch)  # warm-up
    start = time.perf_counter()
    for _ in range(iterations):
        step(batch)
    return iterations / (time.perf_counter() - start)


class _FixedBatches(torch.utils.data.Dataset):
    def __init__(self, batch: dict, n: int):
        self.batch, self.n = batch, n

    def __len__(self) -> int:
        return self.n

    def __getitem__(self, index: int) -> dict:
        return self.batch


def lightning_seconds(model, batch: dict, iterations: int, log_dir: Path) -> float:
    """Wall time of `iterations` steps of Trainer.fit (CSV logger, clipping, as in training), warm-up excluded."""
    import lightning as L

    from stochmotion.training.loggers import ResumableCSVLogger

    loader = torch.utils.data.DataLoader(_FixedBatches(batch, iterations + 1), batch_size=None)
    timer = {}

    class Clock(L.Callback):
        def on_train_batch_start(self, trainer, module, batch, batch_idx):
            if batch_idx == 1:
                timer["start"] = time.perf_counter()

        def on_train_end(self, trainer, module):
            timer["end"] = time.perf_counter()

    trainer = L.Trainer(
        max_steps=iterations + 1,
        accelerator="cpu",
        devices=1,
        gradient_clip_val=5.0,
        log_every_n_steps=10,
        logger=ResumableCSVLogger(save_dir=str(log_dir), name="csv", version=""),
        enable_checkpointing=False,
        enable_progress_bar=False,
        enable_model_summary=False,
        limit_val_batches=0,
        callbacks=[Clock()],
    )
    trainer.fit(model, train_dataloaders=loader)
    return timer["end"] - timer["start"]


# (a) eager fp32, (b) the exact fast path (model.compile), (c) bf16 mixed precision, with and without compile.
VARIANTS = {"eager": (False, False), "compiled": (True, False), "bf16_eager": (False, True), "bf16": (True, True)}
CONFIGS = (("cpu_small", 128), ("h256", 256), ("paper", 1024))


def first_step_seconds(step, batch: dict) -> float:
    start = time.perf_counter()
    step(batch)
    return time.perf_counter() - start


def bench_train(args) -> dict:
    """Iterations/s of every configuration and variant on one batch, side by side in each repetition."""
    batch = random_batch(64)
    result: dict[str, Any] = {}
    peaks: dict[str, list[float]] = {"fp32": [], "bf16": []}
    iterations = {"cpu_small": args.small_iterations, "h256": args.small_iterations, "paper": args.paper_iterations}
    for name, hidden in CONFIGS:
        if name not in args.configs:
            continue
        steps, compile_seconds = {}, {}
        for variant, (compiled, bf16) in VARIANTS.items():
            torch.manual_seed(0)
            steps[variant] = plain_step_function(build_model(hidden, compiled), bf16=bf16)
            first = first_step_seconds(steps[variant], batch)  # compiles its graphs when compiled
            if compiled:
                compile_seconds[f"{variant}_first_step"] = first
        torch.manual_seed(0)  # a twin of the compiled model: its graphs come from the cache the first filled
        compile_seconds["compiled_first_step_cached"] = first_step_seconds(
            plain_step_function(build_model(hidden, True)), batch
        )
        rates: dict[str, list[float]] = {variant: [] for variant in VARIANTS}
        peak: dict[str, list[float]] = {"fp32": [], "bf16": []}
        for _ in range(args.repeats):  # the hardware's limit measured next to each repetition
            peak["fp32"].append(matmul_flops_per_second(repeats=1)[0])
            peak["bf16"].append(matmul_flops_per_second(repeats=1, dtype=torch.bfloat16)[0])
            for variant in VARIANTS:
                rates[variant].append(iterations_per_second(steps[variant], batch, iterations[name]))
        flops = analytic_flops(hidden)
        result[f"flops_per_iteration_{name}"] = flops
        for variant, (_, bf16) in VARIANTS.items():
            suffix = "" if variant == "compiled" else f"_{variant}"
            dtype_peak = peak["bf16" if bf16 else "fp32"]
            result[f"iterations_per_second_{name}{suffix}"] = summary(rates[variant])
            result[f"utilisation_{name}{suffix}"] = with_target(
                f"utilisation_{name}{suffix}", ratio_summary([r * flops for r in rates[variant]], dtype_peak)
            )
        # the exact fast path's utilisation against the fp32 peak, bf16's against the bf16 peak
        result[f"speedup_{name}"] = with_target(f"speedup_{name}", ratio_summary(rates["compiled"], rates["eager"]))
        result[f"bf16_speedup_{name}"] = ratio_summary(rates["bf16"], rates["eager"])
        result[f"bf16_speedup_{name}_over_compiled"] = ratio_summary(rates["bf16"], rates["compiled"])
        result[f"compile_seconds_{name}"] = {variant: seconds for variant, seconds in compile_seconds.items()}
        for dtype in peak:
            peaks[dtype] += peak[dtype]
    result["matmul_flops_per_second"] = summary(peaks["fp32"]) if peaks["fp32"] else None
    result["matmul_flops_per_second_bf16"] = summary(peaks["bf16"]) if peaks["bf16"] else None
    result["exact_path_loss_rel_diff"] = exact_path_loss_rel_diff(args.exact_steps)
    lightning, plain = [], []
    with tempfile.TemporaryDirectory() as scratch:
        for repeat in range(args.repeats):
            torch.manual_seed(repeat)
            plain.append(
                args.small_iterations
                / iterations_per_second(plain_step_function(build_model(128)), batch, args.small_iterations)
            )
            torch.manual_seed(repeat)
            lightning.append(
                lightning_seconds(build_model(128), batch, args.small_iterations, Path(scratch) / str(repeat))
            )
    result["lightning_seconds_cpu_small"] = summary(lightning)
    result["plain_seconds_cpu_small"] = summary(plain)
    result["lightning_overhead_cpu_small"] = with_target(
        "lightning_overhead_cpu_small", ratio_summary(lightning, plain)
    )
    return result


def exact_path_loss_rel_diff(steps: int, hidden: int = 128) -> dict:
    """Train eager and compiled twins `steps` steps on the same batches and draws; the last losses' relative difference.

    Teacher forcing at p = 0.5 so that its coins are drawn at every step, Mix-and-Match's index
    sets every batch; the random state is reset to the same seed before each twin.
    """
    batches = [random_batch(64, seed=seed) for seed in range(steps)]
    losses = {}
    for compiled in (False, True):
        torch.manual_seed(0)
        step = plain_step_function(build_model(hidden, compiled), p_tf=0.5)
        torch.manual_seed(1)
        losses[compiled] = [float(step(batch)) for batch in batches]
    eager, fast = losses[False], losses[True]
    return {
        "steps": steps,
        "hidden_size": hidden,
        "eager_loss": eager[-1],
        "compiled_loss": fast[-1],
        "rel_diff": abs(fast[-1] - eager[-1]) / abs(eager[-1]),
        "max_rel_diff_over_steps": max(abs(a - b) / abs(b) for a, b in zip(fast, eager)),
        "target": 1e-4,
        "meets_target": abs(fast[-1] - eager[-1]) / abs(eager[-1]) <= 1e-4,
    }


# ------------------------------------------------------------------------ sampling


def bench_sampling(args) -> dict:
    import roma

    from stochmotion.geometry import expmap_to_quat

    torch.manual_seed(0)
    model = build_model(128).eval()
    torch.manual_seed(0)
    fast = build_model(128, compiled=True).eval()
    observed = random_batch(args.sampling_conditions)["observed"]  # (N, t, J, 4)
    first = time.perf_counter()
    fast.sample(observed, 50)  # compiles the sampling graphs
    compile_seconds = time.perf_counter() - first
    batched, compiled, looped = [], [], []
    for _ in range(args.repeats):
        start = time.perf_counter()
        model.sample(observed, 50)  # all N x K futures in one call
        batched.append(time.perf_counter() - start)
        start = time.perf_counter()
        fast.sample(observed, 50)  # the same, through the exact fast path
        compiled.append(time.perf_counter() - start)
        start = time.perf_counter()
        for condition in observed.split(1):  # one future at a time
            torch.stack([model.sample(condition, 1).quaternions[:, 0] for _ in range(50)], dim=1)
        looped.append(time.perf_counter() - start)
    rotvecs = torch.randn(4000 * 76 * 32, 3, dtype=torch.float64)  # the synthetic default's size
    expmap_to_quat(rotvecs), roma.rotvec_to_unitquat(rotvecs)  # warm-up: first-touch allocation
    ours, theirs = [], []
    for _ in range(args.repeats):
        start = time.perf_counter()
        expmap_to_quat(rotvecs)
        ours.append(time.perf_counter() - start)
        start = time.perf_counter()
        roma.rotvec_to_unitquat(rotvecs)
        theirs.append(time.perf_counter() - start)
    return {
        "sampling_seconds_batched": summary(batched),
        "sampling_seconds_loop": summary(looped),
        "sampling_speedup": with_target("sampling_speedup", ratio_summary(looped, batched)),
        "sampling_seconds_compiled": summary(compiled),
        "sampling_compiled_speedup": ratio_summary(batched, compiled),
        "sampling_compile_seconds": compile_seconds,
        "expmap_to_quat_speedup_over_roma": ratio_summary(theirs, ours),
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


def bench_approaches_section(args) -> dict:
    from approaches import bench_approaches  # bench/approaches.py

    return bench_approaches(args)


SECTIONS = {
    "train": bench_train,
    "approaches": bench_approaches_section,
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
