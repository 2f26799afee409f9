"""The OmegaConf resolvers that conf/ uses, registered wherever its configs are composed.

`register()` runs when Hydra starts (train.py, evaluate.py, a sweep, or `hydra.compose` in a
notebook or a test): Hydra imports every module of the `hydra_plugins` namespace package
when it builds its config search path, and src/hydra_plugins/stochmotion_resolvers does
nothing but call it. Importing this module registers them too.

    stochmotion_run_dir(resume, fresh, stamp)      conf/hydra/default.yaml: hydra.run.dir of train.py
    stochmotion_eval_dir(run_dir, fresh, stamp)    conf/evaluate.yaml: hydra.run.dir of evaluate.py
    stochmotion_on_rank_zero(value, otherwise)     value on global rank 0 only (Hydra's .hydra/)
    stochmotion_log_file(path)                     train.log on rank 0, the null device elsewhere
    stochmotion_cache_dir()                        conf/paths/default.yaml: $STOCHMOTION_CACHE or .cache/stochmotion
    stochmotion_schemes(outputs...)                sweeps/*.yaml: the schemes of those tables and figures
"""

from __future__ import annotations

import os
from collections.abc import Callable
from pathlib import Path
from typing import Any

from omegaconf import OmegaConf

from stochmotion.methods import schemes_resolver
from stochmotion.project import default_cache_dir
from stochmotion.training.distributed import launch


def run_dir(resume: str | None, fresh: str, stamp: str) -> str:
    """train.py's Hydra output dir: `fresh` for a new run; inside the resumed run otherwise."""
    return fresh if resume is None else str(Path(resume) / "resumed" / stamp)


def eval_dir(run_dir: str | None, fresh: str, stamp: str) -> str:
    """evaluate.py's Hydra output dir: `fresh` for a baseline; RUN/eval/logs/<time> for a run."""
    return fresh if run_dir is None else str(Path(run_dir) / "eval" / "logs" / stamp)


def on_rank_zero(value, otherwise=None):
    """`value` on global rank 0, `otherwise` on the other ranks (`stochmotion.training.distributed`)."""
    return value if launch().is_rank_zero else otherwise


def log_file(path: str) -> str:
    """Hydra's log file on rank 0; the null device elsewhere, so that train.log is rank 0's alone."""
    return on_rank_zero(path, os.devnull)


RESOLVERS: dict[str, Callable[..., Any]] = {
    "stochmotion_run_dir": run_dir,
    "stochmotion_eval_dir": eval_dir,
    "stochmotion_on_rank_zero": on_rank_zero,
    "stochmotion_log_file": log_file,
    "stochmotion_cache_dir": default_cache_dir,
    "stochmotion_schemes": schemes_resolver,
}


def register() -> None:
    for name, resolver in RESOLVERS.items():
        OmegaConf.register_new_resolver(name, resolver, replace=True)


register()
