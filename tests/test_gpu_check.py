"""bench/gpu_check.sh, the GPU machine's check, run dry on the CPU so that it cannot rot before a GPU
is lent: from a fresh copy of the working tree, it prints the card, torch's and CUDA's versions and
one line per variant."""

from __future__ import annotations

import os
import shutil
import subprocess
import sys
from pathlib import Path

import pytest
from conftest import copy_checkout

VARIANTS = ("eager", "tf32", "compiled", "compiled_cudagraphs", "bf16_eager", "bf16")


def gpu_check(checkout: Path, python: str, *args: str) -> subprocess.CompletedProcess:
    env = {**os.environ, "PY": python, "OMP_NUM_THREADS": "1"}
    return subprocess.run(
        ["bash", "bench/gpu_check.sh", *args], cwd=checkout, env=env, capture_output=True, text=True, timeout=600
    )


@pytest.mark.slow
def test_a_dry_run_from_a_fresh_copy_prints_the_versions_and_a_line_per_variant(tmp_path):
    checkout = copy_checkout(tmp_path / "checkout")
    record = checkout / "reports" / "gpu_check.json"
    before = record.read_bytes() if record.is_file() else None
    done = gpu_check(checkout, sys.executable, "--dry-run")
    assert done.returncode == 0, done.stderr[-3000:]
    lines = done.stdout.splitlines()
    import torch

    assert lines[0] == f"torch {torch.__version__} cuda {torch.version.cuda} no GPU", lines[0]
    measured = {line.split()[0]: line for line in lines if line.startswith("cpu_small_")}
    assert sorted(measured) == sorted(f"cpu_small_{name}" for name in VARIANTS)
    for name in ("eager", "tf32", "bf16_eager"):  # run: a rate, not an error
        assert "'iterations_per_second'" in measured[f"cpu_small_{name}"], measured[f"cpu_small_{name}"]
    assert "'skipped'" in measured["cpu_small_compiled"] and lines[-1] == "dry run: nothing written"
    assert (record.read_bytes() if record.is_file() else None) == before  # a dry run writes no record


def test_a_python_without_the_packages_and_no_wheelhouse_is_told_what_to_do(tmp_path):
    bare = shutil.which("python3", path="/usr/local/bin:/usr/bin") or "python3"
    if subprocess.run([bare, "-c", "import hydra"], capture_output=True).returncode == 0:
        pytest.skip(f"{bare} has hydra installed")
    checkout = copy_checkout(tmp_path / "checkout")
    done = gpu_check(checkout, bare, "--dry-run")
    assert done.returncode == 1 and "there is no ./wheelhouse to install them from (make gpu-wheelhouse)" in done.stderr
