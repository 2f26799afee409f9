"""`RunGuard`, the Hydra callback (conf/train.yaml) that guards run and sweep directories.

A new run refuses a directory that already holds a run (`overwrite=true` replaces it);
`RunGuard` makes that check before Hydra writes anything into it, and ends a sweep with a
non-zero status when one of its jobs failed (docs/reliability.md).

With several processes started at once (torchrun, srun; docs/training.md) the run directory
and the guard's verdict are rank 0's, told to every rank at start-up
(`stochmotion.training.distributed`).
"""

import os
import sys
from pathlib import Path
from typing import Any, NoReturn

from hydra.core.hydra_config import HydraConfig
from hydra.experimental.callback import Callback as HydraCallback
from omegaconf import DictConfig, OmegaConf, read_write

from stochmotion.training import distributed
from stochmotion.training.checks import trainer_problem
from stochmotion.training.rundir import RunExistsError, existing_run_entries, refuse_existing_run, run_status

# The run directory that RunGuard checked in this process for the run in progress, before Hydra
# wrote into it; `train` does not check it again.
_checked: set[Path] = set()


def checked(run_dir: str | os.PathLike) -> bool:
    """Whether RunGuard has checked `run_dir` for the run in progress in this process."""
    return Path(run_dir).resolve() in _checked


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
        checking = current.is_rank_zero and not config.get("resume")
        if checking:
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
        if checking:
            _checked.add(Path(run_dir).resolve())

    def on_run_end(self, config: DictConfig, **kwargs: Any) -> None:
        _checked.clear()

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
