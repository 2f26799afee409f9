"""Train one model: `python train.py conditioning=mixmatch` (see docs/training.md).

The work is done by `stochmotion.training.run.train`; this file only composes the
config (conf/train.yaml) with Hydra and reports failures: a bad input or a
numerical fault (`stochmotion.errors`) is one `error: ...` line and exit status 1 (the
traceback is in RUN_DIR/failure.json), anything else keeps its traceback; in a sweep (`-m`) a
failed job is logged and the sweep goes on, and ends with status 1 naming the failed jobs
(docs/reliability.md).
"""

import logging
import sys

import hydra
from omegaconf import DictConfig

from stochmotion.errors import user_error
from stochmotion.training.checks import is_multirun
from stochmotion.training.run import train
from stochmotion.training.rundir import RunExistsError

log = logging.getLogger("train")


@hydra.main(version_base="1.3", config_path="conf", config_name="train")
def main(cfg: DictConfig) -> float | None:
    try:
        metrics, _ = train(cfg)
    except Exception as error:
        if is_multirun():
            if isinstance(error, RunExistsError):
                raise  # another run's directory: nothing of this job to record; Hydra reports it
            # Hydra's sweepers stop at a failed job; train() wrote its failure.json, let the others run.
            log.error("%s failed, the sweep goes on: %s: %s", cfg.run_dir, type(error).__name__, error)
            return float("nan")  # no objective value for an optimising sweeper
        reported = user_error(error)
        if reported is None:
            raise  # a defect: its traceback follows
        print(f"error: {reported}", file=sys.stderr)
        sys.exit(1)
    return metrics.get("val/elbo")  # the value a Hydra sweeper minimises


if __name__ == "__main__":
    main()
