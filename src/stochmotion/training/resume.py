"""A saved run read back: its config (to resume it, or to evaluate it) and what `resume=` needs.

`resume=RUN_DIR` loads RUN_DIR/config.yaml (plus any value overrides on the
same command line, e.g. a larger trainer.max_epochs, saved back into it) and
continues from checkpoints/last.ckpt in place. Lightning restores the weights,
the optimiser and the loop counters, and so P_tf, the KL weight and the
curriculum, which are functions of them; `stochmotion.training.callbacks.RNGState`
re-seeds the random streams from (seed, epoch) and the data sampler draws
from (seed, epoch), so a run killed at any step and resumed from last.ckpt
(written at every epoch end) ends exactly as an uninterrupted run. The CSV log
is appended to, after dropping the rows of the steps that will be run again.

A config saved before some of our modules moved names their old paths in its `_target_`s;
`MOVED_TARGETS` re-roots them, so that such a run still resumes and evaluates.
"""

import csv
import io
import logging
import os
from collections.abc import Sequence
from pathlib import Path
from typing import Any, cast

import torch
from hydra.core.hydra_config import HydraConfig
from lightning.pytorch.utilities import rank_zero_only
from omegaconf import DictConfig, OmegaConf

from stochmotion.files import write_text_atomically
from stochmotion.training import distributed
from stochmotion.training.rundir import CONFIG_FILE, FAILURE_FILE, LAST_CHECKPOINT, LOG_FILE, run_status

log = logging.getLogger(__name__)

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


def method_name(cfg: DictConfig) -> str:
    """`cfg.method`, else the chosen conditioning config's name (e.g. "mixmatch"), else its class."""
    if cfg.get("method"):
        return str(cfg.method)
    if HydraConfig.initialized():
        choice = HydraConfig.get().runtime.choices.get("conditioning")
        if choice:
            return str(choice)
    return str(cfg.conditioning.get("_target_", "method")).rsplit(".", 1)[-1].lower()


def prepare_resume(run_dir: Path) -> tuple[DictConfig, Path, list[str]]:
    """(config, checkpoint, overrides) to continue the run in `run_dir` from its last.ckpt.

    The config is the saved one with this command's value overrides; a failed attempt's
    failure.json is removed and the CSV log loses the rows of the steps that are run again.
    """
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
    return cfg, checkpoint, overrides


def _resume_overrides() -> list[str]:
    """This command's overrides other than resume= and hydra.* (under train.py; none otherwise)."""
    if not HydraConfig.initialized():
        return []
    task = HydraConfig.get().overrides.task
    return [o for o in task if o.split("=", 1)[0].lstrip("+") != "resume" and not o.startswith("hydra.")]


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
