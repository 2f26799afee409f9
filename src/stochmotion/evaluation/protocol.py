"""Evaluation: sample a method on a dataset's test conditions, compute SPEC 5's metrics, save everything (SPEC 4, 6).

Two entries, one schema:

    python evaluate.py run_dir=RUN                         # a trained run -> RUN/eval/
    python evaluate.py baseline=zero_velocity data=h36m    # an untrained baseline -> the Hydra run dir

Both write ``metrics.json`` and ``samples.npz``. The samples hold every array the
sample-based metrics are computed from, in float32, and the metrics are computed
from exactly those arrays, so any number can be recomputed from the file:

- N conditions (``n_conditions``): on real data evenly spread over a sweep of
  the test sequences every ``stride`` frames (SPEC 4.3); on the synthetic data
  the first N test sequences. ``obs_quat`` (N, t, J, 4), ``gt_quat``
  (N, T, J, 4), ``pred_quat`` (N, K, T, J, 4) and the matching ``*_pos``
  (metres, forward kinematics on the dataset's full skeleton, root at the
  origin), ``window_id`` (N,) and ``action`` (N,).
- The standard Euler windows (SPEC 4.1 / 4.2, real data only): ``euler_action``
  (W,), ``euler_window_id`` (W,), ``euler_gt_expmap`` (W, 25, D),
  ``euler_pred_expmap`` (W, K_euler, 25, D) un-normalised in the release's D
  columns, and ``euler_reference`` (W, T_ref, D), the ground-truth frames whose
  std selects the evaluated columns.

Metrics that do not apply to a method are null with the reason in ``notes``.

The pieces, one job each: `predictors` (what is sampled: a trained network or a baseline,
loaded from a run), `conditions` (the test conditions), `scoring` (the metrics and the arrays
they are computed from), `learned` (the Inception Score's and Quality's classifiers); this
module is the entry and writes the files.
"""

from __future__ import annotations

import json
import logging
from collections.abc import Sequence
from pathlib import Path
from typing import Any

import numpy as np
from hydra.core.hydra_config import HydraConfig
from hydra.utils import instantiate
from omegaconf import DictConfig, OmegaConf

from stochmotion import resolvers  # noqa: F401  (conf/'s resolvers; Hydra's plugin scan registers them too)
from stochmotion.data.positions import DATASET as POSITIONS_DATASET
from stochmotion.evaluation.learned import action_classifier, quality_hook
from stochmotion.evaluation.predictors import BaselinePredictor, Predictor, TrainedPredictor, load_model, load_run
from stochmotion.evaluation.scoring import EvaluationOptions, evaluate_method, training_kl
from stochmotion.files import atomic_path, write_text_atomically
from stochmotion.methods import strip_report
from stochmotion.scales import with_eval_options

log = logging.getLogger(__name__)


def evaluate(cfg: DictConfig, command_line: Sequence[str] = (), conf: Path | None = None) -> dict:
    """Entry of evaluate.py: a training run (`run_dir=`) or an untrained baseline (`baseline=`).

    The options of `cfg` that `command_line` (its overrides) does not set come from the `eval:`
    block of the run's config.yaml, or of the experiment `scale=` names (`stochmotion.scales`);
    `conf`: the folder of evaluate.yaml (default: the checkout's conf/).
    """
    cfg = with_eval_options(cfg, command_line, conf)
    options = EvaluationOptions(**{key: cfg[key] for key in EvaluationOptions.__dataclass_fields__ if key in cfg})
    predictor: Predictor
    if cfg.get("run_dir"):
        run_dir = Path(cfg.run_dir).resolve()
        output_dir = run_dir / "eval"
        refuse_overwrite(output_dir, cfg.get("overwrite", False))
        choice = "explicit" if cfg.get("checkpoint") else str(cfg.get("checkpoint_choice", "last"))
        trained, datamodule, run_metrics, checkpoints = load_run(
            run_dir, cfg.get("checkpoint"), cfg.get("data_source"), choice
        )
        # Quality's generated motions come from every checkpoint; the evaluated one is loaded once.
        generators: list[tuple[str, Predictor]] = [
            (
                path.stem,
                trained if path == trained.checkpoint else TrainedPredictor(load_model(path).network, trained.name),
            )
            for path in checkpoints
        ]
        network = trained.network
        extras: dict[str, Any] = {
            "kl_train_log": run_metrics.get("kl_train_final"),
            "training_kl": lambda: training_kl(network, datamodule, options.tr_kl_windows, options.tr_kl_seed),
        }
        provenance = {"run_dir": str(run_dir), "checkpoint": str(trained.checkpoint), "checkpoint_choice": choice}
        predictor = trained
    elif cfg.get("baseline") is not None:
        output_dir = Path(HydraConfig.get().runtime.output_dir) if HydraConfig.initialized() else Path.cwd()
        refuse_overwrite(output_dir, cfg.get("overwrite", False))
        datamodule = instantiate(cfg.data, _convert_="all")
        predictor = BaselinePredictor(instantiate(strip_report(cfg.baseline)))
        generators, extras, provenance = [(predictor.name, predictor)], {}, {}
    else:
        raise ValueError("evaluate.py needs a method: run_dir=RUN (a training run) or baseline=zero_velocity")
    if datamodule.dataset == POSITIONS_DATASET:
        raise ValueError(
            f"data.dataset={POSITIONS_DATASET} is the position protocol's (SPEC 4.4), which evaluate.py does "
            "not score: python -m stochmotion.evaluation.positions --run RUN_DIR (or --baseline zero_velocity)"
        )
    if options.inception:
        sizes = OmegaConf.select(cfg, "evaluators.action")
        classifier = action_classifier(datamodule, cfg.paths.cache_dir, sizes)
        extras["inception"] = classifier.predict_proba
        provenance["inception_classifier"] = classifier.identity()  # IS of two classifiers do not compare
    if options.quality:
        extras["quality"] = quality_hook(generators, output_dir / "quality", cfg, datamodule)
    metrics, samples = evaluate_method(predictor, datamodule, options, extras)
    metrics.update(provenance, config=OmegaConf.to_container(cfg, resolve=True))
    write_outputs(output_dir, metrics, samples)
    return metrics


def refuse_overwrite(output_dir: Path, overwrite: bool) -> None:
    existing = [output_dir / name for name in ("metrics.json", "samples.npz") if (output_dir / name).exists()]
    if existing and not overwrite:
        raise FileExistsError(f"{existing[0]} already exists; choose another output directory or pass overwrite=true")


def write_outputs(output_dir: Path, metrics: dict, samples: dict) -> None:
    """samples.npz then metrics.json, each written atomically."""
    output_dir.mkdir(parents=True, exist_ok=True)
    with atomic_path(output_dir / "samples.npz", suffix=".npz") as temporary:
        np.savez(temporary, **samples)
    write_json(output_dir / "metrics.json", metrics)
    log.info("wrote %s and %s", output_dir / "metrics.json", output_dir / "samples.npz")


def write_json(path: Path, payload: dict) -> Path:
    """Write JSON atomically; values json cannot encode (e.g. paths) are written as strings."""
    return write_text_atomically(path, json.dumps(payload, indent=1, default=str))
