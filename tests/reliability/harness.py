"""Helpers of the fault-injection tests: tiny runs of train.py and evaluate.py on CPU.

Every run is smoke-scale and smaller (8 steps per epoch, GRUs of 16), in
deterministic mode, on one CPU thread: on 2 shared cores, several torch threads
per process make a step a hundred times slower, and one thread in every run
keeps the floating-point reductions identical between the runs compared.
"""

from __future__ import annotations

import json
import os
import subprocess
from concurrent.futures import ThreadPoolExecutor
from contextlib import contextmanager
from pathlib import Path

import torch
from hydra import compose, initialize_config_dir
from scripts import ScriptProcess, run_script, start_script

ROOT = Path(__file__).resolve().parents[2]
HERE = Path(__file__).resolve().parent
STEPS_PER_EPOCH = 8  # windows_per_epoch / batch_size
TINY = (  # the tests' tiny experiment (conf/experiment/tiny.yaml), 8 steps an epoch, deterministic
    "experiment=tiny",
    f"data.windows_per_epoch={16 * STEPS_PER_EPOCH}",  # batches of 16
    "data.val_windows=32",
    "trainer.max_epochs=3",
    "trainer.max_time=null",
    "trainer.deterministic=true",
    "callbacks.periodic_checkpoint.every_n_train_steps=1",
)
ENV = {
    **os.environ,
    "WANDB_MODE": "disabled",
    "OMP_NUM_THREADS": "1",
    "PYTHONPATH": os.pathsep.join(filter(None, [str(HERE), os.environ.get("PYTHONPATH")])),
    # The commands run in temporary folders; the reports read the methods from the checkout's conf/.
    "STOCHMOTION_ROOT": str(ROOT),
}


def command(script: str, *overrides: str) -> list[str]:
    """`ROOT/SCRIPT ...`, or `-m MODULE ...` for a dotted name: what follows `python`."""
    entry = [str(ROOT / script)] if script.endswith(".py") else ["-m", script]
    return [*entry, *map(str, overrides)]


def run(script: str, *overrides: str, cwd: Path, timeout: float = 180) -> subprocess.CompletedProcess:
    """`python SCRIPT OVERRIDES...` (or `python -m MODULE ARGS...`) to completion, output captured."""
    return run_script(command(script, *overrides), cwd=cwd, env=ENV, timeout=timeout)


def run_all(commands: dict[str, tuple], cwd: Path, workers: int = 3) -> dict[str, subprocess.CompletedProcess]:
    """Several `run(*command)` at once, by name."""
    with ThreadPoolExecutor(workers) as pool:
        futures = {name: pool.submit(run, *command, cwd=cwd) for name, command in commands.items()}
        return {name: future.result() for name, future in futures.items()}


def start(script: str, *overrides: str, cwd: Path, log: Path) -> ScriptProcess:
    """`python SCRIPT OVERRIDES...` in the background, its output going to the file `log`."""
    return start_script(command(script, *overrides), cwd=cwd, env=ENV, log=log)


def train_args(run_dir: Path, *overrides: str) -> list[str]:
    """Overrides of a tiny train.py run writing to `run_dir`."""
    return [*TINY, f"hydra.run.dir={run_dir}", f"paths.cache_dir={run_dir.parent / 'cache'}", *overrides]


def compose_train(run_dir: Path, *overrides: str):
    """The composed config of a tiny run, for `stochmotion.training.run.train` in this process."""
    with initialize_config_dir(config_dir=str(ROOT / "conf"), version_base="1.3"):
        return compose(
            "train", overrides=[*TINY, f"run_dir={run_dir}", f"paths.cache_dir={run_dir.parent / 'cache'}", *overrides]
        )


@contextmanager
def in_process():
    """For a run inside the test process: torch on one thread, as in the subprocesses (see
    the module docstring), and its global settings, which deterministic mode changes, restored."""
    threads, deterministic = torch.get_num_threads(), torch.are_deterministic_algorithms_enabled()
    torch.set_num_threads(1)
    try:
        yield
    finally:
        torch.set_num_threads(threads)
        torch.use_deterministic_algorithms(deterministic)


def tiny_run(run_dir: Path, *overrides: str) -> Path:
    """A finished one-epoch run in `run_dir`, trained in this process (under a second)."""
    from stochmotion.training.run import train

    with in_process():
        train(compose_train(run_dir, "trainer.max_epochs=1", *overrides))
    return run_dir


def tree(root: Path) -> dict[str, bytes]:
    """Every file under `root` with its content, to check that nothing changed."""
    return {str(path.relative_to(root)): path.read_bytes() for path in sorted(root.rglob("*")) if path.is_file()}


def read_json(path: Path) -> dict:
    return json.loads(path.read_text())


def tail(result: subprocess.CompletedProcess | Path, n: int = 3000) -> str:
    """The end of a finished command's stderr (or of a `start` log file), for assertion messages."""
    return (result.read_text() if isinstance(result, Path) else result.stderr)[-n:]
