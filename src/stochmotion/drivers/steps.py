"""Running the drivers' steps: each command printed (`+ ...`), then run from the repository root,
timed, its exit status kept; independent commands `jobs` at a time, the cores shared out."""

from __future__ import annotations

import os
import shlex
import subprocess
import time
from collections.abc import Sequence
from concurrent.futures import ThreadPoolExecutor
from dataclasses import dataclass

from stochmotion.project import project_root


def thread_env(jobs: int) -> dict[str, str]:
    """The environment of parallel jobs: the cores shared out, unless the caller set threads."""
    env = dict(os.environ)
    if jobs > 1 and "OMP_NUM_THREADS" not in env:
        env["OMP_NUM_THREADS"] = str(max(1, (os.cpu_count() or 1) // jobs))
    return env


@dataclass
class StepResult:
    command: list[str]
    returncode: int
    wall_s: float
    started: float


def run(command: Sequence[str], env: dict | None = None, dry_run: bool = False) -> StepResult:
    """Run one command from the repository root, printing it first."""
    print("+ " + shlex.join(command), flush=True)
    started = time.time()
    if dry_run:
        return StepResult(list(command), 0, 0.0, started)
    returncode = subprocess.run(command, cwd=project_root(), env=env).returncode
    return StepResult(list(command), returncode, time.time() - started, started)


def run_all(commands: Sequence[Sequence[str]], jobs: int = 1, dry_run: bool = False) -> list[StepResult]:
    """Independent commands, `jobs` at a time (each with its share of the cores)."""
    env = thread_env(jobs)
    with ThreadPoolExecutor(max_workers=max(1, jobs)) as pool:
        return list(pool.map(lambda command: run(command, env, dry_run), commands))
