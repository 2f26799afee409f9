"""`train(cfg) -> (metrics, objects)`: one training run from a composed config (SPEC 3, 6).

What the run directory holds, and `run_status`: `stochmotion.training.rundir`; `resume=RUN_DIR`:
`stochmotion.training.resume`; the check before Hydra writes into the directory, and a sweep's
verdict: `stochmotion.training.guard`.

With several processes (`trainer=ddp`, docs/training.md) global rank 0 alone
writes config.yaml, train.log, metrics.json, the checkpoints and the logs;
failure.json is written once, by the first rank that fails.
"""

import json
import logging
import os
from datetime import timedelta
from pathlib import Path
from typing import TYPE_CHECKING, Any

import hydra
import lightning as L
import torch
from hydra.core.hydra_config import HydraConfig
from lightning.pytorch.callbacks import ModelCheckpoint
from lightning.pytorch.loggers import WandbLogger
from lightning.pytorch.strategies import DDPStrategy
from lightning.pytorch.utilities import rank_zero_only
from omegaconf import DictConfig, OmegaConf, open_dict

from stochmotion import resolvers  # noqa: F401  (conf/'s resolvers; Hydra's plugin scan registers them too)
from stochmotion.files import write_text_atomically
from stochmotion.training import distributed, guard
from stochmotion.training.callbacks import AtomicCheckpointIO
from stochmotion.training.checks import trainer_problem
from stochmotion.training.resume import method_name, prepare_resume
from stochmotion.training.rundir import CONFIG_FILE, METRICS_FILE, record_failure, refuse_existing_run

if TYPE_CHECKING:  # for the annotations: the classes are the config's `_target_`s
    from stochmotion.data.datamodule import MotionDataModule
    from stochmotion.model import Backbone

log = logging.getLogger(__name__)


def _instantiate_all(group: DictConfig | None) -> list:
    """A config group of named `_target_` entries (callbacks, loggers) -> list of objects."""
    return [hydra.utils.instantiate(c) for c in (group or {}).values() if c and "_target_" in c]


@rank_zero_only
def _write_json(path: Path, payload: dict) -> None:
    write_text_atomically(path, json.dumps(payload, indent=2, sort_keys=True) + "\n")


@rank_zero_only
def _write_config(path: Path, cfg: DictConfig) -> None:
    write_text_atomically(path, OmegaConf.to_yaml(cfg, resolve=True))


def _record_failure(run_dir: Path, error: BaseException) -> None:
    """failure.json (`rundir.record_failure`) with this job's overrides and, with several processes, its rank."""
    overrides = list(HydraConfig.get().overrides.task) if HydraConfig.initialized() else []
    rank = None
    if distributed.launch().world_size > 1:
        # The global rank, once Lightning has set up the processes: an attribute that Lightning
        # sets on the function at run time, which its type does not declare.
        rank = rank_zero_only.rank  # type: ignore[attr-defined]
    record_failure(run_dir, error, overrides, rank)


def _strategy(cfg: DictConfig):
    """`cfg.trainer.strategy`; "ddp" as Lightning's DDPStrategy with the configured collective timeout."""
    strategy = cfg.trainer.get("strategy", "auto")
    if strategy != "ddp":
        return strategy
    return DDPStrategy(timeout=timedelta(seconds=distributed.timeout_s(cfg)))


def final_metrics(cfg: DictConfig, trainer: L.Trainer, model: "Backbone") -> dict:
    """metrics.json: the last validation losses, the training KL of the last epoch, checkpoints.

    Called on every rank: the validation losses are already means over the ranks (they are
    logged with sync_dist); the training KL is averaged over them here.
    """
    logged = {k: float(v) for k, v in trainer.callback_metrics.items()}
    metrics: dict[str, Any] = {k: v for k, v in logged.items() if k.startswith("val/")}
    kl = logged.get("train/kl_epoch", logged.get("train/kl_step"))
    if kl is not None and trainer.world_size > 1:
        kl = float(trainer.strategy.reduce(torch.tensor(kl, device=trainer.strategy.root_device), reduce_op="mean"))
    metrics["kl_train_final"] = kl
    metrics.update(
        seed=cfg.seed,
        global_step=trainer.global_step,
        epoch=trainer.current_epoch,
        noise_weight_norms=model.noise_weight_norms(),
    )
    best = trainer.checkpoint_callback
    if isinstance(best, ModelCheckpoint):
        metrics.update(
            best_checkpoint=best.best_model_path or None,
            best_score=float(best.best_model_score) if best.best_model_score is not None else None,
            last_checkpoint=best.last_model_path or None,
        )
    return metrics


def train(cfg: DictConfig) -> tuple[dict, dict]:
    """Fit `cfg.model` with `cfg.conditioning` on `cfg.data`; see the module docstring.

    Returns (metrics, objects): the metrics.json content and a dict of cfg,
    datamodule, model, trainer, callbacks and loggers.
    """
    checkpoint: Path | None = None
    overrides: list[str] = []
    if cfg.get("resume"):
        cfg, checkpoint, overrides = prepare_resume(Path(cfg.resume).resolve())
    elif distributed.launch().is_rank_zero and not guard.checked(cfg.run_dir):
        # Under train.py RunGuard checked it before Hydra wrote into it; the other ranks follow rank 0.
        refuse_existing_run(Path(cfg.run_dir), bool(cfg.get("overwrite")))
    run_dir = Path(cfg.run_dir)
    run_dir.mkdir(parents=True, exist_ok=True)
    try:
        # Also for a job of a sweep whose start RunGuard checked: that check sees the sweep's
        # common config, not the values swept (-m trainer=cpu,ddp), nor the job's own launcher.
        problem = trainer_problem(cfg)
        if problem:
            raise ValueError(problem)
        return _fit(cfg, run_dir, checkpoint, overrides)
    except Exception as error:
        _record_failure(run_dir, error)
        raise


def _fit(cfg: DictConfig, run_dir: Path, checkpoint: Path | None, overrides: list[str]) -> tuple[dict, dict]:
    os.environ.setdefault("WANDB_MODE", "offline")  # never reach the network unless asked to
    L.seed_everything(cfg.seed, workers=True)
    if checkpoint is None:
        with open_dict(cfg):
            cfg.method = method_name(cfg)
    if checkpoint is None or overrides:
        _write_config(run_dir / CONFIG_FILE, cfg)

    # Plain containers, so that checkpoints (which keep the hyper-parameters) load weights-only.
    datamodule: MotionDataModule = hydra.utils.instantiate(cfg.data, _convert_="all")
    datamodule.setup("fit")  # the model holds the rotations that are constant in its training data
    assert datamodule.constants is not None, "setup() finds the constant rotations"
    model: Backbone = hydra.utils.instantiate(
        cfg.model, conditioning=cfg.conditioning, constants=datamodule.constants.to_dict(), _recursive_=False
    )
    callbacks = _instantiate_all(cfg.get("callbacks"))
    loggers = _instantiate_all(cfg.get("logger"))
    trainer: L.Trainer = hydra.utils.instantiate(
        cfg.trainer, callbacks=callbacks, logger=loggers, plugins=[AtomicCheckpointIO()], strategy=_strategy(cfg)
    )
    objects = {"cfg": cfg, "datamodule": datamodule, "model": model, "trainer": trainer}
    objects.update(callbacks=callbacks, loggers=loggers)
    try:
        trainer.fit(model, datamodule=datamodule, ckpt_path=checkpoint)
        metrics = final_metrics(cfg, trainer, model)
        _write_json(run_dir / METRICS_FILE, metrics)
        log.info("Run directory: %s", run_dir)
    finally:
        if any(isinstance(lg, WandbLogger) for lg in loggers):
            import wandb  # imported only when used

            wandb.finish()  # even on failure, so the next job of a multirun gets its own run
    return metrics, objects
