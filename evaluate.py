"""Evaluate a method and write metrics.json into the Hydra run directory.

The options a command line does not give come from the `eval:` block of the run's config.yaml
(its experiment's, conf/experiment/*.yaml), or of the experiment `scale=` names, before
conf/evaluate.yaml's (`stochmotion.scales`). A bad input is one `error: ...` line and exit
status 1 (`stochmotion.errors`); anything else keeps its traceback.

    python evaluate.py run_dir=RUN
    python evaluate.py baseline=zero_velocity data=h36m data.source=../shared/data/h3.6m.zip
"""

import sys
from pathlib import Path

import hydra
from hydra.core.hydra_config import HydraConfig
from omegaconf import DictConfig

from stochmotion.errors import user_error
from stochmotion.evaluation.protocol import evaluate

CONF = Path(__file__).resolve().parent / "conf"  # evaluate.yaml's folder, wherever the command runs


@hydra.main(version_base="1.3", config_path="conf", config_name="evaluate")
def main(cfg: DictConfig) -> None:
    try:
        evaluate(cfg, HydraConfig.get().overrides.task, CONF)
    except Exception as error:
        reported = user_error(error)
        if reported is None:
            raise  # a defect (`stochmotion.errors`): its traceback follows
        print(f"error: {reported}", file=sys.stderr)
        sys.exit(1)


if __name__ == "__main__":
    main()
