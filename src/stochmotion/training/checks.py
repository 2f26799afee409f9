"""Whether a trainer config can run here as asked: asked before a sweep (`RunGuard`) and before a fit (`train`)."""

from hydra.core.hydra_config import HydraConfig
from hydra.types import RunMode
from omegaconf import DictConfig

from stochmotion.training import distributed


def is_multirun() -> bool:
    """Whether this is a job of a Hydra sweep (`python train.py -m ...`)."""
    return HydraConfig.initialized() and HydraConfig.get().mode == RunMode.MULTIRUN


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
