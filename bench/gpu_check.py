"""Training speed on a GPU at the paper configuration and cpu_small, the variants of `make bench`.

    bash bench/gpu_check.sh            # on a machine with CUDA; about 5 minutes
    python bench/gpu_check.py --dry-run    # the code path on the CPU: one iteration per eager variant

Trains Mix-and-Match (GRUs of 1024 and of 128, batch 64, 16 -> 60 frames) for a bounded
number of iterations per variant and prints iterations per second: eager fp32, eager with
TF32 matmuls, the exact fast path (`model.compile`: decoder steps, losses and forward
kinematics through torch.compile), the same with CUDA graphs (torch.compile's
"reduce-overhead" mode), and bf16 autocast (`trainer.precision=bf16-mixed`) eager and
compiled. A variant that fails is reported with its error. Results go to
reports/gpu_check.json with the card's name, torch and CUDA versions and the git commit.
"""

from __future__ import annotations

import argparse
import json
import sys
import time
from pathlib import Path
from typing import Any

import torch

sys.path.insert(0, str(Path(__file__).resolve().parent))
from common import git_commit, machine  # noqa: E402
from speed import build_model, plain_step_function, random_batch  # noqa: E402

# name: (compile mode or None for eager, TF32 matmuls, bf16 autocast)
VARIANTS = {
    "eager": (None, False, False),
    "tf32": (None, True, False),
    "compiled": ("default", False, False),
    "compiled_cudagraphs": ("reduce-overhead", False, False),
    "bf16_eager": (None, False, True),
    "bf16": ("default", False, True),
}
SIZES = {"paper": 1024, "cpu_small": 128}


def synchronize(device: torch.device) -> None:
    if device.type == "cuda":
        torch.cuda.synchronize()


def run_variant(name: str, hidden: int, device: torch.device, iterations: int, warmup: int) -> dict:
    mode, tf32, bf16 = VARIANTS[name]
    torch.backends.cuda.matmul.allow_tf32 = tf32
    torch.backends.cudnn.allow_tf32 = tf32
    torch.manual_seed(0)
    model = build_model(hidden, compiled=mode is not None).to(device)
    if mode not in (None, "default"):
        model.network.compile_mode = mode
    batch = {k: v.to(device) for k, v in random_batch(64).items()}
    step = plain_step_function(model, bf16=bf16, device_type=device.type)
    started = time.perf_counter()
    for _ in range(warmup):  # the first compiles
        step(batch)
    synchronize(device)
    warm = time.perf_counter()
    for _ in range(iterations):
        step(batch)
    synchronize(device)
    done = time.perf_counter()
    return {
        "iterations_per_second": iterations / (done - warm),
        "warmup_seconds": warm - started,
        "iterations": iterations,
    }


def measure(name: str, hidden: int, device: torch.device, iterations: int, warmup: int) -> dict:
    """`run_variant`, or the error of a variant that the card or build does not support (not fatal)."""
    try:
        return run_variant(name, hidden, device, iterations, warmup)
    except Exception as error:
        return {"error": f"{type(error).__name__}: {str(error)[:500]}"}


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--device", default="cuda")
    parser.add_argument("--iterations", type=int, default=30)
    parser.add_argument("--warmup", type=int, default=3)
    parser.add_argument("--variants", nargs="*", default=list(VARIANTS), choices=list(VARIANTS))
    parser.add_argument("--sizes", nargs="*", default=list(SIZES), choices=list(SIZES))
    parser.add_argument("--out", default=None, help="default reports/gpu_check.json (a dry run writes nothing)")
    parser.add_argument(
        "--dry-run",
        action="store_true",
        help="on the CPU at cpu_small, one iteration per variant; the compiled ones are listed, not run",
    )
    args = parser.parse_args(argv)
    if args.dry_run:
        args.device, args.iterations, args.warmup, args.sizes = "cpu", 1, 0, ["cpu_small"]
    device = torch.device(args.device)
    if device.type == "cuda" and not torch.cuda.is_available():
        print(
            "error: no CUDA device; run this on a GPU machine (or --dry-run for the code path on the CPU)",
            file=sys.stderr,
        )
        return 1
    result: dict[str, Any] = {
        "command": " ".join([Path(sys.executable).name, *sys.argv]),
        "machine": machine(),
        "git_commit": git_commit(),
        "device": torch.cuda.get_device_name(device) if device.type == "cuda" else "cpu",
        "cuda": torch.version.cuda,
        "variants": {},
    }
    for size in args.sizes:
        for name in args.variants:
            key = f"{size}_{name}"
            if args.dry_run and VARIANTS[name][0] is not None:
                result["variants"][key] = {"skipped": "dry run: a compiled variant compiles for minutes on a CPU"}
            else:
                result["variants"][key] = measure(name, SIZES[size], device, args.iterations, args.warmup)
            print(f"{key:30s} {result['variants'][key]}", flush=True)
        eager = result["variants"].get(f"{size}_eager", {}).get("iterations_per_second")
        for name in args.variants:
            rate = result["variants"][f"{size}_{name}"].get("iterations_per_second")
            if eager and rate:
                result["variants"][f"{size}_{name}"]["speedup_over_eager"] = rate / eager
    if args.dry_run and args.out is None:
        print("dry run: nothing written")
        return 0
    out = Path(args.out or "reports/gpu_check.json")
    out.parent.mkdir(parents=True, exist_ok=True)
    out.write_text(json.dumps(result, indent=1))
    print(f"wrote {out}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
