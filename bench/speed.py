"""The speed sections measured in this process on random batches, and what they are built from.

- train (bench_train): iterations/s of eager fp32, the exact fast path and bf16 at cpu_small,
  H = 256 and the paper configuration; matmul peaks, analytic FLOPs and utilisation; the first
  steps' (compile) times; eager against compiled twins' losses (exact_path_loss_rel_diff); the
  Lightning step against a plain loop (lightning_seconds).
- sampling (bench_sampling): batched against looped and compiled sampling, and the exp-map to
  quaternion conversion against roma's.

build_model, random_batch and plain_step_function are also used by bench/approaches.py and
bench/gpu_check.py.
"""

from __future__ import annotations

import math
import tempfile
import time
from pathlib import Path
from typing import Any

import torch
from common import ratio_summary, summary, with_target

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
