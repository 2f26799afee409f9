"""What every section of bench/run.py shares: the machine and git commit a figure was measured
on, timing and the summaries of repetitions (median, min, max), the targets figures are held
to, and running a command of the checkout (train.py, evaluate.py)."""

from __future__ import annotations

import os
import platform
import statistics
import subprocess
import time
from collections.abc import Callable
from pathlib import Path

import torch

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


def run_command(command: list[str], env: dict[str, str] | None = None) -> None:
    result = subprocess.run(command, cwd=ROOT, capture_output=True, text=True, env=env)
    if result.returncode != 0:
        raise RuntimeError(f"{' '.join(command)} failed:\n{result.stderr[-3000:]}")
