"""The learned metrics of an evaluation (SPEC 5): the action classifier of the Inception Score and Quality's
real-vs-generated classifier, as the hooks `evaluate_method` calls (`stochmotion.evaluators`)."""

from __future__ import annotations

from collections.abc import Mapping
from pathlib import Path
from typing import cast

import numpy as np
import torch
from omegaconf import DictConfig, OmegaConf

from stochmotion.data.datamodule import MotionDataModule
from stochmotion.evaluation.conditions import Conditions
from stochmotion.evaluation.predictors import Predictor, sample_in_chunks
from stochmotion.evaluators import quality  # called through the module, where tests replace its trainer
from stochmotion.evaluators.action import ActionClassifierConfig, load_or_train
from stochmotion.evaluators.inputs import evaluator_input
from stochmotion.evaluators.windows import quality_split


def action_classifier(datamodule: MotionDataModule, cache_dir: str, sizes: Mapping | None = None):
    """The cached (or freshly trained) action classifier of the dataset, for the Inception Score.

    sizes: `ActionClassifierConfig`'s fields (conf/evaluators/<name>.yaml's `action:`; None: its defaults).
    """
    datamodule.setup("fit")
    label_source = "mode" if datamodule.dataset == "synthetic" else "action"
    config = ActionClassifierConfig(**plain(sizes))
    return load_or_train(datamodule, cache_dir, config, seed=0, label_source=label_source)


def plain(sizes: Mapping | None) -> dict:
    """A config node (or None) as a plain dict of a classifier config's fields."""
    return cast(dict, OmegaConf.to_container(sizes) if isinstance(sizes, DictConfig) else dict(sizes or {}))


def quality_hook(
    generators: list[tuple[str, Predictor]], output_dir: Path, cfg: DictConfig, datamodule: MotionDataModule
):
    """Quality = 1 - held-out accuracy of a real-vs-generated classifier (SPEC 5).

    Windows from `quality_windows.quality_split` over the test sequences: `quality_n` real
    futures from one block of every block pair, as many conditions from the other block, none
    sharing a frame with a real-class window. The conditions are dealt out in turn to the
    generators (a run's periodic checkpoints and its evaluated one, or the baseline itself),
    one future each. Whole sequences are held out, each once in one of `quality_folds` folds (at
    most one fold a sequence); both classes are read through the data's `EvaluatorInput`, as the
    action classifier reads them.
    """
    inputs = evaluator_input(datamodule)
    config = quality.QualityClassifierConfig(**plain(OmegaConf.select(cfg, "evaluators.quality")))

    def compute(conditions: Conditions):
        t, horizon = conditions.obs_quat.shape[1], conditions.gt_quat.shape[1]
        lengths = {key: len(sequence) for key, sequence in conditions.sequences.items()}
        seed = int(cfg.get("quality_seed", 0))
        split = quality_split(
            lengths, t, horizon, int(cfg.get("quality_n", 2000)), cfg.get("quality_block_frames"), seed=seed
        )
        n = len(split.real)
        parts = [np.arange(k, n, len(generators)) for k in range(len(generators))]
        observed = split.conditions(conditions.sequences)  # (n, t, J, 4)
        generated = [
            sample_in_chunks(predictor, observed[part], 1, horizon, 256, f"quality {name}")[:, 0]
            for (name, predictor), part in zip(generators, parts)
        ]
        groups = split.groups()
        groups = torch.cat((groups[:n], groups[n:][torch.from_numpy(np.concatenate(parts))]))
        _, metadata = quality.train_quality_classifier(
            split.real_futures(conditions.sequences),
            generated,
            seed=seed,
            config=config,
            checkpoint_names=[name for name, _ in generators],
            output_dir=output_dir,
            overwrite=bool(cfg.get("overwrite", False)),
            inputs=inputs,
            groups=groups,
            folds=min(int(cfg.get("quality_folds", 1)), split.n_groups),
        )
        note = (
            f"1 - held-out accuracy of a real-vs-generated GRU classifier on {n} real test futures + {n} "
            f"generated ones from {len(generators)} generator(s), for conditions in test windows sharing no frame "
            f"with the real ones (held out by sequence: {metadata['held_out_split']}); "
            f"classifier and curve in {output_dir}"
        )
        return float(metadata["quality"]), {"quality": note}

    return compute
