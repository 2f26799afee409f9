"""Callbacks the distributed tests add to train.py through Hydra `_target_`s, e.g.

    torchrun ... train.py +callbacks.probe._target_=probe.Probe +callbacks.probe.out=DIR

(importable as `probe` with the PYTHONPATH the tests set). `Probe` records what each rank
sees, one file per rank; `RankFault` breaks one rank. Neither changes what a run computes:
the probe draws nothing from the random streams.
"""

import hashlib
import json
import os
import signal
from pathlib import Path

import torch
from lightning.pytorch.callbacks import Callback


class Probe(Callback):
    """OUT/rank<r>.jsonl: per training step, the rank's batch, index set and random state."""

    def __init__(self, out: str):
        self.out = Path(out)

    def _write(self, trainer, record: dict) -> None:
        self.out.mkdir(parents=True, exist_ok=True)
        with open(self.out / f"rank{trainer.global_rank}.jsonl", "a") as stream:
            stream.write(json.dumps({"rank": trainer.global_rank, "world": trainer.world_size, **record}) + "\n")

    def on_train_epoch_start(self, trainer, pl_module) -> None:
        sampler = trainer.train_dataloader.sampler  # what Lightning made of the datamodule's
        self._write(
            trainer,
            {
                "epoch": trainer.current_epoch,
                "positions": list(iter(sampler)),
                "n_windows": len(trainer.datamodule.train_set),
                "seed": trainer.datamodule.seed,
            },
        )

    def on_train_batch_start(self, trainer, pl_module, batch, batch_idx: int) -> None:
        self._state = hashlib.sha1(torch.get_rng_state().numpy().tobytes()).hexdigest()  # after RNGState's seeding

    def on_train_batch_end(self, trainer, pl_module, outputs, batch, batch_idx: int) -> None:
        indices = getattr(pl_module.conditioning, "last_indices", None)
        self._write(
            trainer,
            {
                "step": trainer.global_step - 1,
                "batch_size": len(batch["observed"]),
                "starts": batch["start"].tolist(),
                "indices": None if indices is None else indices.tolist(),
                "rng": self._state,
                "compiled": sorted(pl_module.network.__dict__.get("_compiled", {})),  # the methods model.compile ran
            },
        )


class RankFault(Callback):
    """At global step `at_step`, on global rank `rank` only: raise (kind=raise) or be killed (kind=kill)."""

    def __init__(self, rank: int, at_step: int, kind: str = "raise"):
        self.rank, self.at_step, self.kind = rank, at_step, kind

    def on_train_batch_start(self, trainer, pl_module, batch, batch_idx: int) -> None:
        if trainer.global_rank != self.rank or trainer.global_step != self.at_step:
            return
        if self.kind == "kill":
            os.kill(os.getpid(), signal.SIGKILL)
        raise RuntimeError(f"injected fault on rank {self.rank} at step {self.at_step}")
