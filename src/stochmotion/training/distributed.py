"""Training in several processes: which one is rank 0, and one run directory for all of them.

Three ways of starting N processes are supported (docs/training.md, "Several processes"):

- Lightning's own launcher (`trainer=ddp trainer.devices=N`): the command starts as rank 0, and
  when training begins Lightning starts ranks 1..N-1 by running the same command line again, with
  `hydra.run.dir` set to rank 0's (environment: LOCAL_RANK, NODE_RANK, WORLD_SIZE);
- torchrun: every process starts at once, with RANK and WORLD_SIZE in its environment;
- srun (and `hydra/launcher=slurm` with several tasks per node): every process starts at once,
  with SLURM_PROCID and SLURM_NTASKS.

`launch()` reads which from the environment, before Lightning or torch.distributed start. When
every process starts at once, their Hydra time stamps can differ by a second, so
`agree_on_start` lets rank 0 decide (whether the run directory may be used, and which it is) and
tells the others through a TCP store: torchrun's own store, or, under SLURM, one that rank 0
hosts at MASTER_PORT + 1 (Lightning's process group takes MASTER_PORT).
"""

from __future__ import annotations

import json
import os
import time
from dataclasses import dataclass
from datetime import timedelta

from omegaconf import OmegaConf

# Strategies that start their processes themselves and cannot hand the trained model back to
# the command that started them; `ddp` does the same work with every rank a full process.
SPAWNING_STRATEGIES = ("ddp_spawn", "ddp_fork", "ddp_notebook")
START_KEY = "stochmotion/start"
DEFAULT_TIMEOUT_S = 300.0  # conf/train.yaml's distributed.timeout_s
_stores: list = []  # rank 0's store stays up until the process ends, for ranks that start late


@dataclass(frozen=True)
class Launch:
    """How this process was started: launcher is single, lightning, torchrun or slurm."""

    launcher: str = "single"
    rank: int = 0  # the global rank; under Lightning's launcher 0 or not is all that is known
    world_size: int = 1

    @property
    def external(self) -> bool:
        """Whether all processes were started at once, by torchrun or srun, outside Lightning."""
        return self.launcher in ("torchrun", "slurm")

    @property
    def is_rank_zero(self) -> bool:
        return self.rank == 0


def launch(environ: dict | None = None) -> Launch:
    """This process's launcher and rank, from its environment (see the module docstring)."""
    env = os.environ if environ is None else environ
    if "TORCHELASTIC_RUN_ID" in env and "RANK" in env:
        return Launch("torchrun", int(env["RANK"]), int(env.get("WORLD_SIZE", 1)))
    slurm_tasks = int(env.get("SLURM_NTASKS", 1) or 1)
    if slurm_tasks > 1 and "SLURM_PROCID" in env and env.get("SLURM_JOB_NAME") not in ("bash", "interactive"):
        return Launch("slurm", int(env["SLURM_PROCID"]), slurm_tasks)
    if "LOCAL_RANK" not in env and int(env.get("NODE_RANK", 0) or 0) > 0:
        return Launch("lightning", 1, 0)  # Lightning's launcher on another node, before it starts ranks
    if "LOCAL_RANK" in env and "WORLD_SIZE" in env:  # a process of Lightning's launcher
        # The global rank needs the processes per node, which the environment does not hold;
        # whether it is 0 is known, and is all that is used.
        node, local = int(env.get("NODE_RANK", 0)), int(env["LOCAL_RANK"])
        return Launch("lightning", 0 if node == local == 0 else max(local, 1), int(env["WORLD_SIZE"]))
    return Launch()


def _store(current: Launch, timeout_s: float):
    """The TCP store the processes meet at, and the key this start-up uses in it."""
    from torch.distributed import TCPStore

    timeout = timedelta(seconds=timeout_s)
    if current.launcher == "torchrun":
        # torchrun's agent hosts a store at MASTER_ADDR:MASTER_PORT; a restart gets a new key.
        key = f"{START_KEY}/{os.environ.get('TORCHELASTIC_RUN_ID')}/{os.environ.get('TORCHELASTIC_RESTART_COUNT', 0)}"
        return TCPStore(
            os.environ["MASTER_ADDR"], int(os.environ["MASTER_PORT"]), is_master=False, timeout=timeout
        ), key
    from lightning.fabric.plugins.environments import SLURMEnvironment

    environment = SLURMEnvironment()
    host, port = environment.main_address, environment.main_port + 1
    store = TCPStore(host, port, is_master=current.is_rank_zero, timeout=timeout, wait_for_workers=False)
    if current.is_rank_zero:
        _stores.append(store)
    return store, f"{START_KEY}/{os.environ.get('SLURM_JOB_ID')}/{os.environ.get('SLURM_STEP_ID', 0)}"


class StartupError(RuntimeError):
    """The ranks of an external launch could not meet at start-up."""


def agree_on_start(current: Launch, decision: dict | None, timeout_s: float) -> dict:
    """Rank 0's `decision` (a JSON-able dict) on every rank of an external launch.

    Rank 0 passes its decision and waits until every rank has read it; the others pass None
    and wait for it. Either raises StartupError after `timeout_s` seconds, naming what it
    waited for.
    """
    try:
        store, key = _store(current, timeout_s)
    except Exception as error:  # the store raises its own kinds (DistNetworkError, RuntimeError)
        hosting = current.is_rank_zero and current.launcher == "slurm"
        raise StartupError(
            f"rank {current.rank}: could not {'open' if hosting else 'reach'} the start-up store "
            f"({type(error).__name__}: {str(error).splitlines()[0]})"
            + ("" if hosting else f" within {timeout_s:.0f} s; did rank 0 fail to start?")
        ) from error
    if current.is_rank_zero:
        assert decision is not None, "rank 0 passes its decision"
        store.set(key, json.dumps(decision))
        # Wait until every rank has read it: rank 0 may be about to exit (a refused directory),
        # and under SLURM its store goes with it.
        deadline = time.monotonic() + timeout_s
        while (read := store.add(f"{key}/read", 0)) < current.world_size - 1:
            if time.monotonic() > deadline:
                raise StartupError(
                    f"rank 0: {current.world_size - 1 - read} of the other {current.world_size - 1} ranks did not "
                    f"start within {timeout_s:.0f} s (distributed.timeout_s)"
                )
            time.sleep(0.05)
        return decision
    try:
        decision = json.loads(store.get(key))
    except Exception as error:
        raise StartupError(
            f"rank {current.rank}: no word from rank 0 about the run directory within {timeout_s:.0f} s "
            f"({type(error).__name__}: {str(error).splitlines()[0]}); did rank 0 fail to start?"
        ) from error
    store.add(f"{key}/read", 1)
    return decision


def timeout_s(cfg) -> float:
    """`distributed.timeout_s` of a config; the default for a run saved before the option existed."""
    return float(OmegaConf.select(cfg, "distributed.timeout_s", default=DEFAULT_TIMEOUT_S))


def processes_per_node(devices, accelerator: str) -> int:
    """How many processes Lightning starts on a node for `trainer.devices` (an int, list or "auto")."""
    if isinstance(devices, (list, tuple)) or OmegaConf.is_list(devices):
        return len(devices)
    if str(devices).lstrip("-").isdigit() and int(devices) > 0:
        return int(devices)
    if accelerator == "cpu":
        return 1
    import torch

    return max(torch.cuda.device_count(), 1)  # -1 or "auto" on a GPU node: all of them
