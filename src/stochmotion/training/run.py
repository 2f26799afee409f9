"""`train(cfg) -> (metrics, objects)`: one training run from a composed config (SPEC 3, 6).

A run directory (`cfg.run_dir`, Hydra's output dir under `train.py`) holds:

    config.yaml                 the resolved config (with its `seed`)
    checkpoints/last.ckpt       the latest end-of-validation state, for `resume=`
    checkpoints/best.ckpt       the lowest val/elbo so far
    checkpoints/periodic/*.ckpt every N training steps (real-vs-generated Quality, SPEC 5)
    csv/metrics.csv             train/val losses, KL, kl_weight, P_tf, curriculum c, grad norm
    metrics.json                final validation losses, kl_train_final, checkpoints, weight norms
    failure.json                instead of metrics.json when the run raised: the error and traceback

`run_status(run_dir)` says which of finished, failed or incomplete (killed,
interrupted or still running) a run directory is.

`resume=RUN_DIR` loads RUN_DIR/config.yaml (plus any value overrides on the
same command line, e.g. a larger trainer.max_epochs, saved back into it) and
continues from checkpoints/last.ckpt in place. Lightning restores the weights,
the optimiser and the loop counters, and so P_tf, the KL weight and the
curriculum, which are functions of them; `stochmotion.training.callbacks.RNGState`
re-seeds the random streams from (seed, epoch) and the data sampler draws
from (seed, epoch), so a run killed at any step and resumed from last.ckpt
(written at every epoch end) ends exactly as an uninterrupted run. The CSV log
is appended to, after dropping the rows of the steps that will be run again.

A new run refuses a directory that already holds a run (`overwrite=true`
replaces it); `RunGuard` makes the same check before Hydra writes anything
into it and ends a sweep with a non-zero status when one of its jobs failed.

With several processes (`trainer=ddp`, docs/training.md) global rank 0 alone
writes config.yaml, train.log, metrics.json, the checkpoints and the logs;
the run directory and the guard's verdict are rank 0's, told to every rank at
start-up (`stochmotion.training.distributed`); failure.json is written once, by the
first rank that fails.
"""

import csv
import io
import json
import logging
import os
import shutil
import sys
import traceback
from collections.abc import Sequence
from datetime import datetime, timedelta, timezone
from pathlib import Path
from typing import TYPE_CHECKING, Any, NoReturn, cast

import hydra
import lightning as L
import torch
from hydra.core.hydra_config import HydraConfig
from hydra.experimental.callback import Callback as HydraCallback
from hydra.types import RunMode
from lightning.pytorch.callbacks import ModelCheckpoint
from lightning.pytorch.loggers import WandbLogger
from lightning.pytorch.utilities import rank_zero_only
from omegaconf import DictConfig, OmegaConf, open_dict, read_write

from stochmotion import resolvers  # noqa: F401  (conf/'s resolvers; Hydra's plugin scan registers them too)
from stochmotion.files import write_text_atomically
from stochmotion.training import distributed
from stochmotion.training.callbacks import AtomicCheckpointIO

if TYPE_CHECKING:
    from stochmotion.data.datamodule import MotionDataModule
    from stochmotion.model import Backbone

log = logging.getLogger(__name__)

CONFIG_FILE = "config.yaml"
METRICS_FILE = "metrics.json"
FAILURE_FILE = "failure.json"
LAST_CHECKPOINT = Path("checkpoints") / "last.ckpt"
LOG_FILE = Path("csv") / "metrics.csv"
# What a training run writes into its directory (and `overwrite=true` removes), beside
# Hydra's .hydra/ and train.log; eval/ holds results of the model it replaces.
RUN_ENTRIES = (CONFIG_FILE, METRICS_FILE, FAILURE_FILE, "checkpoints", "csv", "tensorboard", "wandb", "eval", "resumed")


# `_target_`s of modules that moved into sub-packages: a run saved before the move resumes.
MOVED_TARGETS = {
    "stochmotion.callbacks.": "stochmotion.training.callbacks.",
    "stochmotion.loggers.": "stochmotion.training.loggers.",
    "stochmotion.training_curves.": "stochmotion.evaluation.curves.",
}


def _replace_prefix(node: Any, old: str, new: str) -> Any:
    """Every string value under `node` that starts with `old` re-rooted at `new`."""
    if isinstance(node, dict):
        return {k: _replace_prefix(v, old, new) for k, v in node.items()}
    if isinstance(node, list):
        return [_replace_prefix(v, old, new) for v in node]
    if isinstance(node, str) and node.startswith(old):
        return new + node[len(old) :]
    return node


def load_run_config(run_dir: str | os.PathLike, overrides: Sequence[str] = ()) -> DictConfig:
    """The saved, resolved config of a run, re-rooted if the run dir moved, with value overrides.

    overrides: `key=value` strings (e.g. "trainer.max_epochs=20"); config groups
    (e.g. "conditioning=yan") cannot change in a resumed run.
    """
    run_dir = Path(run_dir).resolve()
    path = run_dir / CONFIG_FILE
    if not path.is_file():
        raise FileNotFoundError(f"resume: {path} not found; is {run_dir} a training run directory?")
    saved = cast(dict, OmegaConf.to_container(OmegaConf.load(path)))
    saved = _replace_prefix(saved, str(saved["run_dir"]), str(run_dir))
    for old, new in MOVED_TARGETS.items():
        saved = _replace_prefix(saved, old, new)
    cfg = OmegaConf.create(saved)
    for override in overrides:
        key = override.split("=", 1)[0].lstrip("+")
        if isinstance(OmegaConf.select(cfg, key), DictConfig):
            raise ValueError(f"resume: {override!r} selects a config group; only values can change")
    return cast(DictConfig, OmegaConf.merge(cfg, OmegaConf.from_dotlist([o.lstrip("+") for o in overrides])))


def _resume_overrides() -> list[str]:
    """This command's overrides other than resume= and hydra.* (under train.py; none otherwise)."""
    if not HydraConfig.initialized():
        return []
    task = HydraConfig.get().overrides.task
    return [o for o in task if o.split("=", 1)[0].lstrip("+") != "resume" and not o.startswith("hydra.")]


def method_name(cfg: DictConfig) -> str:
    """`cfg.method`, else the chosen conditioning config's name (e.g. "mixmatch"), else its class."""
    if cfg.get("method"):
        return str(cfg.method)
    if HydraConfig.initialized():
        choice = HydraConfig.get().runtime.choices.get("conditioning")
        if choice:
            return str(choice)
    return str(cfg.conditioning.get("_target_", "method")).rsplit(".", 1)[-1].lower()


def _instantiate_all(group: DictConfig | None) -> list:
    """A config group of named `_target_` entries (callbacks, loggers) -> list of objects."""
    return [hydra.utils.instantiate(c) for c in (group or {}).values() if c and "_target_" in c]


@rank_zero_only
def _write_json(path: Path, payload: dict) -> None:
    write_text_atomically(path, json.dumps(payload, indent=2, sort_keys=True) + "\n")


@rank_zero_only
def _write_config(path: Path, cfg: DictConfig) -> None:
    write_text_atomically(path, OmegaConf.to_yaml(cfg, resolve=True))


# ------------------------------------------------------------------ run directories


def existing_run_entries(run_dir: Path) -> list[str]:
    """The entries of `RUN_ENTRIES` present in `run_dir`: non-empty if it already holds a run."""
    return [name for name in RUN_ENTRIES if (run_dir / name).exists()]


class RunExistsError(FileExistsError):
    """The directory a new run would write to already holds one."""


def refuse_existing_run(run_dir: Path, overwrite: bool) -> None:
    """RunExistsError if `run_dir` holds a run, unless `overwrite`, which removes that run first."""
    existing = existing_run_entries(run_dir)
    if not existing:
        return
    if not overwrite:
        raise RunExistsError(
            f"{run_dir} already holds a run ({', '.join(existing)}); continue it with "
            f"resume={run_dir}, replace it with overwrite=true, or choose another hydra.run.dir"
        )
    log.warning("overwrite=true: removing the run in %s (%s)", run_dir, ", ".join(existing))
    for name in existing:
        path = run_dir / name
        shutil.rmtree(path) if path.is_dir() else path.unlink()


def run_status(run_dir: str | os.PathLike) -> dict:
    """Whether a run directory holds a finished, failed or incomplete run, and why it failed.

    Returns {"status": "finished" | "failed" | "incomplete", "error": "Type: message"
    or None, "job": its name or None, "overrides": [...], "last_checkpoint": the
    checkpoint `resume=` would continue from, or None}. "incomplete" is a run
    that was killed or interrupted (or is still running): no metrics.json and no
    failure.json.
    """
    run_dir = Path(run_dir)
    last = run_dir / LAST_CHECKPOINT
    status: dict[str, Any] = {
        "status": "incomplete",
        "error": None,
        "job": None,
        "overrides": [],
        "last_checkpoint": str(last) if last.is_file() else None,
    }
    for name, outcome in ((FAILURE_FILE, "failed"), (METRICS_FILE, "finished")):
        path = run_dir / name
        if not path.is_file():
            continue
        try:
            content = json.loads(path.read_text())
        except (OSError, ValueError) as error:
            return {**status, "status": "failed", "error": f"{path}: unreadable ({type(error).__name__}: {error})"}
        if outcome == "failed":
            status.update({k: content.get(k) for k in ("error", "job")}, overrides=content.get("overrides") or [])
        return {**status, "status": outcome}
    return status


def is_multirun() -> bool:
    """Whether this is a job of a Hydra sweep (`python train.py -m ...`)."""
    return HydraConfig.initialized() and HydraConfig.get().mode == RunMode.MULTIRUN


def record_failure(run_dir: Path, error: BaseException) -> None:
    """RUN_DIR/failure.json: which job failed, with what overrides, the error and its traceback.

    Written by whichever rank fails first, once: a rank that fails because another one
    did (its peer's connection closed) finds the file there and leaves it.
    """
    job, overrides = run_dir.name, []
    if HydraConfig.initialized():
        overrides = list(HydraConfig.get().overrides.task)
    payload = {
        "job": job,
        "overrides": overrides,
        "error": f"{type(error).__name__}: {error}",
        "traceback": "".join(traceback.format_exception(error)),
        "time": datetime.now(timezone.utc).isoformat(timespec="seconds"),
    }
    if distributed.launch().world_size > 1:
        # The global rank, once Lightning has set up the processes: an attribute that Lightning
        # sets on the function at run time, which its type does not declare.
        payload["rank"] = rank_zero_only.rank  # type: ignore[attr-defined]
    staged = write_text_atomically(run_dir / f".{FAILURE_FILE}.{os.getpid()}", json.dumps(payload, indent=2) + "\n")
    try:
        os.link(staged, run_dir / FAILURE_FILE)  # fails if another rank's is there
    except FileExistsError:
        log.info("%s already records an earlier failure; this one: %s", run_dir / FAILURE_FILE, payload["error"])
    finally:
        staged.unlink(missing_ok=True)


def _checkpoint_step(checkpoint: Path) -> int:
    """The global step of a training checkpoint; ValueError for a truncated or foreign file."""
    try:
        state = torch.load(checkpoint, map_location="cpu", weights_only=True, mmap=True)
    except Exception as error:  # torch raises many kinds for a bad file
        first_line = (str(error).strip().splitlines() or [""])[0]
        raise ValueError(
            f"resume: {checkpoint} is not a readable checkpoint, truncated or not a torch file "
            f"({type(error).__name__}: {first_line})"
        ) from error
    needed = ("state_dict", "optimizer_states", "loops", "global_step")
    missing = [k for k in needed if k not in state] if isinstance(state, dict) else list(needed)
    if missing:
        raise ValueError(
            f"resume: {checkpoint} is not a training checkpoint written by train.py (no {', '.join(missing)})"
        )
    return int(state["global_step"])


@rank_zero_only
def _trim_log(path: Path, global_step: int) -> None:
    """Drop the CSV rows of steps >= `global_step` (run again after resuming) and a torn last line."""
    if not path.is_file():
        return
    lines = path.read_text().splitlines(keepends=True)
    if lines and not lines[-1].endswith("\n"):
        lines.pop()  # cut short by a kill
    header = next(csv.reader(lines[:1]), [])
    if "step" not in header:
        return
    column = header.index("step")

    def before(line: str) -> bool:
        row = next(csv.reader(io.StringIO(line)), [])
        try:
            return int(float(row[column])) < global_step
        except (IndexError, ValueError):
            return False

    kept = lines[:1] + [line for line in lines[1:] if before(line)]
    if len(kept) < len(lines):
        log.info("%s: dropped %d rows of steps >= %d, which are run again", path, len(lines) - len(kept), global_step)
        write_text_atomically(path, "".join(kept))


class RunGuard(HydraCallback):
    """Hydra callback (conf/train.yaml) guarding run and sweep directories.

    Before a run, and before a sweep, it refuses a directory that already holds
    runs (unless `overwrite=true`), before Hydra writes its .hydra/ record into
    it; after a sweep it names every job without a finished metrics.json (failed,
    or killed) and ends the command with status 1. Hydra turns exceptions raised
    in callbacks into warnings; SystemExit is not an Exception and still stops it.
    """

    def on_run_start(self, config: DictConfig, **kwargs: Any) -> None:
        current = distributed.launch()
        if current.launcher == "lightning" and not current.is_rank_zero:
            # Started by rank 0 with rank 0's hydra.run.dir, after rank 0's guard; on another node
            # the user gives it, since that node's time stamp would differ.
            if not any(
                o.startswith("hydra.run.dir=") for o in OmegaConf.select(config, "hydra.overrides.hydra", default=[])
            ):
                _exit_with(
                    "Lightning's launcher on a node other than 0 (NODE_RANK > 0) needs hydra.run.dir=..., "
                    "the same on every node; or start the ranks with torchrun or srun (docs/training.md)"
                )
            return
        HydraConfig.instance().set_config(config)  # for ${hydra:...} in hydra.run.dir
        run_dir, error = str(Path(config.hydra.run.dir).absolute()), None
        if current.is_rank_zero and not config.get("resume"):
            try:
                refuse_existing_run(Path(run_dir), bool(config.get("overwrite")))
            except RunExistsError as refused:
                error = str(refused)
        if current.external and current.world_size > 1:
            # Every rank started at once, each with its own time stamp: rank 0's verdict and directory hold.
            decision = {"run_dir": run_dir, "error": error} if current.is_rank_zero else None
            try:
                decision = distributed.agree_on_start(current, decision, distributed.timeout_s(config))
            except distributed.StartupError as lost:  # Hydra would turn an exception here into a warning
                _exit_with(str(lost))
            if decision["error"] and not current.is_rank_zero:
                raise SystemExit(1)  # rank 0 says why
            with read_write(config.hydra):
                config.hydra.run.dir = decision["run_dir"]
        if error:
            _exit_with(error)

    def on_multirun_start(self, config: DictConfig, **kwargs: Any) -> None:
        current = distributed.launch()
        if current.external and current.world_size > 1:
            _exit_with(
                f"a sweep (-m) started by {current.launcher} would run the whole sweep in each of its "
                f"{current.world_size} processes; start the sweep once, with hydra/launcher=slurm and "
                "several tasks per node, or start one torchrun or srun per run"
            )
        # submitit's SLURM launcher starts every rank of a job as a SLURM task (conf/hydra/launcher/slurm.yaml).
        submitit = "submitit" in str(OmegaConf.select(config, "hydra.launcher._target_", default=""))
        problem = trainer_problem(config, multirun=True, ranks_started_outside=submitit)
        if problem:
            _exit_with(problem)
        sweep = Path(config.hydra.sweep.dir).absolute()
        holding = [job.name for job in _jobs(sweep) if existing_run_entries(job)]
        if holding and not config.get("overwrite"):
            _exit_with(
                f"{sweep} already holds the runs of a sweep "
                f"({', '.join(holding[:5])}{' ...' if len(holding) > 5 else ''}); "
                "choose another hydra.sweep.dir, or pass overwrite=true to replace the jobs that collide"
            )

    def on_multirun_end(self, config: DictConfig, **kwargs: Any) -> None:
        sweep = Path(config.hydra.sweep.dir).absolute()
        problems = []
        for job in _jobs(sweep):
            status = run_status(job)
            if status["status"] == "failed":
                problems.append(f"  {job.name}: {status['error']}")
            elif status["status"] == "incomplete":
                problems.append(f"  {job.name}: no result (killed?); see {job / 'train.log'}")
        if problems:
            _exit_with(f"{len(problems)} job(s) of the sweep in {sweep} did not finish:\n" + "\n".join(problems))


def _jobs(sweep: Path) -> list[Path]:
    """The job directories of a sweep: its subfolders with Hydra's record or a run in them."""
    if not sweep.is_dir():
        return []
    return [
        job
        for job in sorted(sweep.iterdir())
        if job.is_dir() and ((job / ".hydra").is_dir() or existing_run_entries(job))
    ]


def _exit_with(message: str) -> NoReturn:
    print(f"error: {message}", file=sys.stderr)
    raise SystemExit(1)


def trainer_problem(
    cfg: DictConfig, multirun: bool | None = None, ranks_started_outside: bool | None = None
) -> str | None:
    """Why `cfg.trainer` cannot run here as asked, or None.

    Spawning strategies train in processes that cannot hand the trained model back to the
    command that started them; Lightning's sampler replacement would split the windows that the
    datamodule already shards over the ranks (`MotionDataModule`); Lightning's launcher starts
    the other ranks by running the command line again, which in a sweep (-m) would start a
    sweep per rank.

    multirun: whether this is (part of) a sweep, default as Hydra says; ranks_started_outside:
    whether something other than Lightning starts the ranks (torchrun, srun, submitit's SLURM
    launcher), default as this process's environment says.
    """
    trainer = cfg.get("trainer") or {}
    strategy = str(trainer.get("strategy", "auto"))
    if strategy in distributed.SPAWNING_STRATEGIES:
        return (
            f"trainer.strategy={strategy} is not supported: the spawned processes keep the trained model; "
            "use trainer.strategy=ddp (Lightning's launcher, torchrun or srun; docs/training.md)"
        )
    processes = distributed.processes_per_node(trainer.get("devices", 1), str(trainer.get("accelerator", "cpu")))
    several = processes * int(trainer.get("num_nodes", 1) or 1) > 1
    if several and strategy.startswith("ddp") and trainer.get("use_distributed_sampler", True):
        return (
            "trainer.use_distributed_sampler=true would split each rank's share of the windows again: "
            "the datamodule shards them itself; keep it false (conf/trainer/ddp.yaml)"
        )
    multirun = is_multirun() if multirun is None else multirun
    outside = distributed.launch().external if ranks_started_outside is None else ranks_started_outside
    if several and multirun and not outside:
        return (
            "trainer=ddp in a sweep (-m): Lightning's launcher would start a whole sweep per rank; use "
            "hydra/launcher=slurm with several tasks per node, or torchrun / srun per run (docs/training.md)"
        )
    return None


def _strategy(cfg: DictConfig):
    """`cfg.trainer.strategy`; "ddp" as Lightning's DDPStrategy with the configured collective timeout."""
    strategy = cfg.trainer.get("strategy", "auto")
    if strategy != "ddp":
        return strategy
    from lightning.pytorch.strategies import DDPStrategy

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
    checkpoint, overrides = None, []
    if cfg.get("resume"):
        run_dir = Path(cfg.resume).resolve()
        checkpoint = run_dir / LAST_CHECKPOINT
        if not checkpoint.is_file():
            raise FileNotFoundError(
                f"resume: {checkpoint} not found; "
                + (
                    "the run stopped before its first epoch ended: start it again with overwrite=true"
                    if (run_dir / CONFIG_FILE).is_file()
                    else f"{run_dir} is not a training run directory (it has no {CONFIG_FILE})"
                )
            )
        overrides = _resume_overrides()
        cfg = load_run_config(run_dir, overrides)
        step = _checkpoint_step(checkpoint)
        log.info("Resuming %s from %s (step %d) with %s", run_dir, checkpoint, step, overrides or "its config")
        previous = run_status(run_dir)
        if previous["status"] == "failed" and distributed.launch().is_rank_zero:
            log.warning("The previous attempt failed (%s); this one replaces its %s", previous["error"], FAILURE_FILE)
            (run_dir / FAILURE_FILE).unlink(missing_ok=True)
        _trim_log(run_dir / LOG_FILE, step)
    elif distributed.launch().is_rank_zero:  # the other ranks follow rank 0's verdict (RunGuard)
        refuse_existing_run(Path(cfg.run_dir), bool(cfg.get("overwrite")))
    run_dir = Path(cfg.run_dir)
    run_dir.mkdir(parents=True, exist_ok=True)
    try:
        problem = trainer_problem(cfg)
        if problem:
            raise ValueError(problem)
        return _fit(cfg, run_dir, checkpoint, overrides)
    except Exception as error:
        record_failure(run_dir, error)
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
