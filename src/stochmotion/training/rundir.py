"""What a training run directory holds, and whether it holds a finished, failed or incomplete run.

A run directory (`cfg.run_dir`, Hydra's output dir under `train.py`) holds:

    config.yaml                 the resolved config (with its `seed`)
    checkpoints/last.ckpt       the latest end-of-validation state, for `resume=`
    checkpoints/best.ckpt       the lowest val/elbo so far
    checkpoints/periodic/*.ckpt every N training steps (real-vs-generated Quality, SPEC 5)
    csv/metrics.csv             train/val losses, KL, kl_weight, P_tf, curriculum c, grad norm
    metrics.json                final validation losses, kl_train_final, checkpoints, weight norms
    failure.json                instead of metrics.json when the run raised: the error and traceback

Standard library only (with `stochmotion.files`, which is too), so that the reports and scripts
that read run directories do not load torch, Lightning or Hydra.
"""

from __future__ import annotations

import json
import logging
import os
import shutil
import traceback
from collections.abc import Sequence
from datetime import datetime, timezone
from pathlib import Path
from typing import Any

from stochmotion.files import write_text_atomically

log = logging.getLogger(__name__)

CONFIG_FILE = "config.yaml"
METRICS_FILE = "metrics.json"
FAILURE_FILE = "failure.json"
LAST_CHECKPOINT = Path("checkpoints") / "last.ckpt"
LOG_FILE = Path("csv") / "metrics.csv"
CURVES_FILE = "curves.csv"  # Fig. 5-6 of the periodic checkpoints (`stochmotion.evaluation.curves`)
POSITIONS_FILE = "position_protocol.json"  # the position protocol's record (`stochmotion.evaluation.positions`)
# What a training run writes into its directory (and `overwrite=true` removes), beside
# Hydra's .hydra/ and train.log; eval/ holds results of the model it replaces.
RUN_ENTRIES = (CONFIG_FILE, METRICS_FILE, FAILURE_FILE, "checkpoints", "csv", "tensorboard", "wandb", "eval", "resumed")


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


def record_failure(run_dir: Path, error: BaseException, overrides: Sequence[str] = (), rank: int | None = None) -> None:
    """RUN_DIR/failure.json: which job failed, with what overrides, the error and its traceback.

    rank: the global rank of the failing process, with several of them. Written by whichever
    rank fails first, once: a rank that fails because another one did (its peer's connection
    closed) finds the file there and leaves it.
    """
    payload: dict[str, Any] = {
        "job": run_dir.name,
        "overrides": list(overrides),
        "error": f"{type(error).__name__}: {error}",
        "traceback": "".join(traceback.format_exception(error)),
        "time": datetime.now(timezone.utc).isoformat(timespec="seconds"),
    }
    if rank is not None:
        payload["rank"] = rank
    staged = write_text_atomically(run_dir / f".{FAILURE_FILE}.{os.getpid()}", json.dumps(payload, indent=2) + "\n")
    try:
        os.link(staged, run_dir / FAILURE_FILE)  # fails if another rank's is there
    except FileExistsError:
        log.info("%s already records an earlier failure; this one: %s", run_dir / FAILURE_FILE, payload["error"])
    finally:
        staged.unlink(missing_ok=True)
