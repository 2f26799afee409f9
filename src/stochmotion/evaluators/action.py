"""Action classifier for the conditional Inception Score: an HCN-style co-occurrence CNN (SPEC 5).

Input: 3D joint positions of a clip of ``n_frames`` frames (default 60, the predicted
horizon at 25 Hz), made from local quaternions by `stochmotion.evaluators.inputs.EvaluatorInput`,
the one function the training clips and the evaluated samples both go through: constant joints
held at their constant rotation, root rotation removed, forward kinematics with the root at the
origin, metres, on the informative joints only (neither constant nor on their parent: 20 joints
on Human3.6M, the synthetic data and CMU). `ActionClassifier` takes quaternions (N, T, J, 4) on
the whole skeleton and converts them itself, or positions already converted (N, T, J', 3).

Network: `stochmotion.evaluators.hcn.HCN`, widths configurable (`ActionClassifierConfig.channels`):
HCN's own at paper scale, half of that at CPU scale (conf/evaluators/{paper,cpu}.yaml's `action:`;
the CPU sizes are also `ActionClassifierConfig`'s defaults).

Training (`load_or_train`): real training windows of a `MotionDataModule` (the last
``n_frames`` frames of each window, i.e. its future when ``n_frames == n_predicted``),
a seeded random subset of ``n_train_windows``; held-out accuracy on ``n_val_windows``
evenly spread validation windows (the same for every seed). Labels are the action
(``label_source="action"``) or, on the synthetic data, the true continuation mode
(``"mode"``). The classifier is cached under
``<cache_dir>/evaluators/action-<dataset>-<key>/`` with ``model.pt`` (weights and
constructor arguments, loadable with ``torch.load(weights_only=True)``), ``metadata.json``
(held-out accuracy, training curve, seed, config, data identity, the joints read, window
counts, wall time) and ``curve.csv``; the key hashes the format version, the data identity
(the release's source sha256 and preparation cache key, or the synthetic options), the
split settings, the config, the label source and the seed. The folder is written into a temporary sibling and renamed.

    python -m stochmotion.evaluators action --dataset h36m --source ../shared/data/h3.6m.zip

On real data the command line uses windows of exactly ``n_frames`` frames (no observed part,
so short sequences give more held-out windows); the synthetic sequences keep the data
module's observed part, followed by the mode's continuation.

The data, the fit loop, seeding and the folder writes are `stochmotion.evaluators.common`'s;
the command line is `stochmotion.evaluators.cli`'s.
"""

from __future__ import annotations

import dataclasses
import hashlib
import json
import logging
import os
import time
from collections.abc import Sequence
from dataclasses import dataclass
from datetime import datetime, timezone
from pathlib import Path

import torch
from torch import nn

from stochmotion.data.datamodule import MotionDataModule, spread_indices
from stochmotion.data.synthetic import MODES
from stochmotion.evaluators.common import (
    CURVE_FILE,
    METADATA_FILE,
    MODEL_FILE,
    curve_csv,
    data_identity,
    fit_classifier,
    one_thread,
    random_indices,
    read_saved_classifier,
    seeded,
    window_clips,
)
from stochmotion.evaluators.hcn import HCN
from stochmotion.evaluators.inputs import EvaluatorInput, evaluator_input
from stochmotion.files import write_directory_atomically

log = logging.getLogger(__name__)

# 2: inputs of the informative joints, made by `EvaluatorInput` (1 read the root and H36M's
# 17-joint layout); a new version gives a new cache key, so no classifier of 1 is reused.
FORMAT_VERSION = 2


LABEL_SOURCES = ("action", "mode")


@dataclass(frozen=True)
class ActionClassifierConfig:
    """Network widths, optimisation and data sizes of one action classifier."""

    n_frames: int = 60  # clip length T: the predicted horizon (2.4 s at 25 Hz)
    # conv1..conv6 widths (HCN: 64, 32, 32, 64, 128, 256)
    channels: tuple[int, ...] = (32, 16, 16, 32, 64, 128)
    hidden: int = 128  # fc7 (HCN: 256)
    dropout: float = 0.3
    epochs: int = 8
    batch_size: int = 64
    lr: float = 2e-3
    weight_decay: float = 1e-4
    n_train_windows: int | None = 8000  # None: every training window
    n_val_windows: int = 1000

    def __post_init__(self) -> None:
        object.__setattr__(self, "channels", tuple(int(c) for c in self.channels))
        if len(self.channels) != 6:
            raise ValueError(f"channels={self.channels}: expected 6 widths (conv1..conv6)")
        if self.n_frames < 2 or self.epochs < 1 or self.batch_size < 1 or self.n_val_windows < 1:
            raise ValueError(f"invalid action classifier config: {self}")
        if self.n_train_windows is not None and self.n_train_windows < 1:
            raise ValueError(f"n_train_windows={self.n_train_windows}; expected a positive number or None")

    def to_dict(self) -> dict:
        return {**dataclasses.asdict(self), "channels": list(self.channels)}


#: what an evaluation records of the classifier it read (`ActionClassifier.identity`)
IDENTITY_KEYS = ("directory", "key", "seed", "held_out_accuracy", "held_out_accuracy_per_class", "train_accuracy")


class ActionClassifier(nn.Module):
    """An `HCN` with what it was trained on: classes, input conversion and metadata.

    `forward` / `predict_proba` take quaternions (N, T, J, 4) on the whole skeleton, converted
    by `inputs` (an `EvaluatorInput`, as the training clips were), or that conversion's output
    (N, T, n_joints, 3). `inputs` is given as `EvaluatorInput.to_dict()` (plain containers).
    """

    def __init__(
        self,
        config: ActionClassifierConfig,
        classes: Sequence[str],
        n_joints: int,
        inputs: dict | None = None,
        metadata: dict | None = None,
    ):
        super().__init__()
        self.inputs = None if inputs is None else EvaluatorInput.from_dict(inputs)
        if self.inputs is not None and len(self.inputs.joints) != n_joints:
            raise ValueError(f"{len(self.inputs.joints)} input joints for a classifier of {n_joints} joints")
        self.config, self.classes = config, tuple(classes)
        self.n_joints = n_joints
        self.metadata = dict(metadata or {})
        self.network = HCN(n_joints, config.n_frames, len(self.classes), config)

    def _positions(self, motions: torch.Tensor) -> torch.Tensor:
        """(N, T, J, 4) quaternions, converted by `inputs`, or (N, T, n_joints, 3) positions -> float32 positions."""
        if motions.shape[-1] == 4:
            if self.inputs is None:
                raise ValueError("this classifier has no input conversion: give it positions (N, T, J, 3)")
            motions = self.inputs(motions)
        return motions.float()

    def forward(self, motions: torch.Tensor) -> torch.Tensor:
        """(N, T, J, 4) quaternions or (N, T, n_joints, 3) converted positions -> (N, C) logits."""
        return self.network(self._positions(motions))

    def features(self, motions: torch.Tensor) -> torch.Tensor:
        """Motions as in `forward` -> (N, config.hidden): the penultimate layer (`HCN.features`), e.g. for a FID.

        Call in eval mode for deterministic features (dropout off, BatchNorm's running statistics).
        """
        return self.network.features(self._positions(motions))

    @torch.no_grad()
    def predict_proba(self, motions: torch.Tensor, batch_size: int = 1024) -> torch.Tensor:
        """Class probabilities p(y | x) for the Inception Score: motions as in `forward` -> (N, C)."""
        was_training = self.training
        self.eval()
        try:
            parameter = next(self.parameters())
            chunks = [self(chunk.to(parameter.device)).softmax(dim=-1).cpu() for chunk in motions.split(batch_size)]
        finally:
            self.train(was_training)
        return torch.cat(chunks) if chunks else motions.new_zeros(0, len(self.classes))

    @torch.no_grad()
    def accuracy(self, motions: torch.Tensor, labels: torch.Tensor) -> float:
        return float((self.predict_proba(motions).argmax(-1) == labels.cpu()).float().mean())

    def identity(self) -> dict:
        """Which classifier this is, as an evaluation records it: the cache key, seed and accuracies,
        and the weights' sha256 (a classifier trained again elsewhere has the same key, not
        always the same weights: one thread makes them the same on one kind of CPU only)."""
        found = {key: self.metadata.get(key) for key in IDENTITY_KEYS}
        weights = Path(self.metadata.get("directory") or "") / MODEL_FILE
        found["weights_sha256"] = hashlib.sha256(weights.read_bytes()).hexdigest() if weights.is_file() else None
        return found

    def constructor_arguments(self) -> dict:
        return {
            "config": self.config.to_dict(),
            "classes": list(self.classes),
            "n_joints": self.n_joints,
            "inputs": None if self.inputs is None else self.inputs.to_dict(),
        }

    def save_weights(self, path: Path) -> None:
        """model.pt: constructor arguments and weights (plain containers, loadable weights-only)."""
        torch.save(
            {"arguments": self.constructor_arguments(), "state_dict": self.network.state_dict()},
            path,
        )

    @classmethod
    def load(cls, directory: str | os.PathLike, map_location: str | torch.device = "cpu") -> ActionClassifier:
        """Load a classifier folder written by `load_or_train`, in eval mode."""
        saved, metadata = read_saved_classifier(directory, map_location)
        arguments = dict(saved["arguments"])
        arguments["config"] = ActionClassifierConfig(**arguments["config"])
        classifier = cls(**arguments, metadata=metadata)
        classifier.network.load_state_dict(saved["state_dict"])
        return classifier.eval()


def cache_key(identity: dict, config: ActionClassifierConfig, seed: int, label_source: str) -> str:
    description = {
        "version": FORMAT_VERSION,
        "data": identity,
        "config": config.to_dict(),
        "seed": int(seed),
        "labels": label_source,
    }
    return hashlib.sha256(json.dumps(description, sort_keys=True).encode()).hexdigest()[:16]


def class_names(datamodule: MotionDataModule, label_source: str) -> tuple[str, ...]:
    if label_source not in LABEL_SOURCES:
        raise ValueError(f"label_source={label_source!r}; expected one of {LABEL_SOURCES}")
    if label_source == "mode":
        if datamodule.dataset != "synthetic":
            raise ValueError(f"label_source='mode' needs the synthetic dataset (it has no modes: {datamodule.dataset})")
        return tuple(mode.name for mode in MODES)
    if datamodule.dataset == "synthetic":
        raise ValueError("the synthetic data has a single action; use label_source='mode' to classify its modes")
    datamodule.setup()
    if len(datamodule.actions) < 2:
        raise ValueError(
            f"{datamodule.dataset} has {len(datamodule.actions)} action(s); a classifier needs two or more"
        )
    return datamodule.actions


def train_action_classifier(
    train: tuple[torch.Tensor, torch.Tensor],
    val: tuple[torch.Tensor, torch.Tensor],
    classes: Sequence[str],
    config: ActionClassifierConfig = ActionClassifierConfig(),
    seed: int = 0,
    inputs: EvaluatorInput | None = None,
    device: str | torch.device = "cpu",
    progress: bool = True,
) -> tuple[ActionClassifier, list[dict]]:
    """Fit an `ActionClassifier` on (positions (N, T, J, 3), labels (N,)) pairs; returns it and its curve.

    `inputs`: the conversion that made the positions, kept so the classifier converts
    quaternions the same way later (None: it takes positions only).
    """
    (train_x, train_y), (val_x, val_y) = train, val
    for name, x, y in (("train", train_x, train_y), ("val", val_x, val_y)):
        if x.ndim != 4 or x.shape[1:] != (config.n_frames,) + train_x.shape[2:] or x.shape[-1] != 3 or len(x) != len(y):
            raise ValueError(
                f"{name}: expected positions (N, {config.n_frames}, J, 3) with N labels, "
                f"got {tuple(x.shape)} and {tuple(y.shape)}"
            )
        if len(y) == 0 or int(y.min()) < 0 or int(y.max()) >= len(classes):
            raise ValueError(f"{name}: labels must lie in 0..{len(classes) - 1} and not be empty")
    # one thread: the cached classifiers (IS, FID) are shared by every row they score
    with seeded(seed), one_thread():
        classifier = ActionClassifier(
            config, classes, train_x.shape[2], None if inputs is None else inputs.to_dict()
        ).to(device)
        curve = fit_classifier(
            classifier.network,
            (train_x, train_y),
            (val_x, val_y),
            epochs=config.epochs,
            batch_size=config.batch_size,
            lr=config.lr,
            weight_decay=config.weight_decay,
            seed=seed,
            progress=progress,
            description="action classifier",
        )
    return classifier.cpu().eval(), curve


def training_clips(
    datamodule: MotionDataModule,
    config: ActionClassifierConfig,
    seed: int,
    label_source: str,
    classes: Sequence[str],
) -> tuple[dict, dict]:
    """Classifier inputs and labels of the training and held-out clips, and how many of each class.

    Returns ({"train": (positions (N, T, J', 3), labels (N,)), "val": ...}, counts), the positions
    made from the clips' quaternions by the data module's `EvaluatorInput`.
    """
    inputs = evaluator_input(datamodule)
    train_set, val_set = datamodule.train_set, datamodule.val_set
    assert train_set is not None and val_set is not None, "evaluator_input sets the data module up"
    splits = {
        "train": (train_set, random_indices(len(train_set), config.n_train_windows, seed)),
        "val": (val_set, torch.from_numpy(spread_indices(len(val_set), config.n_val_windows))),
    }
    data, counts = {}, {}
    for split, (dataset, indices) in splits.items():
        quat, labels = window_clips(dataset, indices, config.n_frames)
        labels = labels[label_source]
        data[split] = (inputs(quat), labels)
        counts[split] = {
            "windows": len(indices),
            "windows_available": len(dataset),
            "per_class": {c: int((labels == i).sum()) for i, c in enumerate(classes)},
        }
    log.info(
        "action classifier: %d training and %d held-out clips",
        len(data["train"][1]),
        len(data["val"][1]),
    )
    return data, counts


def per_class_accuracy(
    classifier: ActionClassifier, positions: torch.Tensor, labels: torch.Tensor
) -> dict[str, float | None]:
    """{class: accuracy on its clips}, None for a class without clips."""
    predicted = classifier.predict_proba(positions).argmax(-1)
    return {
        name: float((predicted[labels == i] == i).float().mean()) if (labels == i).any() else None
        for i, name in enumerate(classifier.classes)
    }


def load_or_train(
    datamodule: MotionDataModule,
    cache_dir: str | os.PathLike,
    config: ActionClassifierConfig = ActionClassifierConfig(),
    seed: int = 0,
    label_source: str = "action",
    retrain: bool = False,
    device: str | torch.device = "cpu",
    progress: bool = True,
) -> ActionClassifier:
    """The cached classifier for (data, config, seed, labels), trained and cached first if absent.

    See the module docstring for the data, the cache folder and its files;
    `classifier.metadata["directory"]` is where it lives. `retrain` replaces a cached one.
    """
    classes = class_names(datamodule, label_source)
    identity = data_identity(datamodule)
    key = cache_key(identity, config, seed, label_source)
    directory = Path(cache_dir) / "evaluators" / f"action-{datamodule.dataset}-{key}"
    if not retrain and (directory / MODEL_FILE).is_file() and (directory / METADATA_FILE).is_file():
        log.info("loading the cached action classifier from %s", directory)
        classifier = ActionClassifier.load(directory)
        classifier.metadata["directory"] = str(directory)
        return classifier

    started = time.perf_counter()
    data, counts = training_clips(datamodule, config, seed, label_source, classes)
    inputs = evaluator_input(datamodule)
    classifier, curve = train_action_classifier(
        data["train"],
        data["val"],
        classes,
        config,
        seed,
        inputs=inputs,
        device=device,
        progress=progress,
    )
    classifier.metadata = trained_metadata(
        "action_classifier",
        FORMAT_VERSION,
        key,
        classifier,
        curve,
        data["val"],
        seed,
        classes,
        started,
        label_source=label_source,
        joints=list(inputs.joints),
        input=inputs.describe(),
        config=config.to_dict(),
        data=identity,
        windows=counts,
    )
    return save_classifier(classifier, directory, curve, retrain)


def trained_metadata(
    kind: str,
    format_version: int,
    key: str,
    classifier: ActionClassifier,
    curve: list[dict],
    scored: tuple[torch.Tensor, torch.Tensor],
    seed: int,
    classes: Sequence[str],
    started: float,
    **details,
) -> dict:
    """A freshly trained classifier's metadata.json: what every classifier records (its kind and
    cache key, the final accuracies, per class on the `scored` (clips, labels), the curve, the seed, the classes,
    the wall time since `started` and torch's version), with the `details` of its kind."""
    return {
        "kind": kind,
        "format_version": format_version,
        "key": key,
        "created": datetime.now(timezone.utc).isoformat(timespec="seconds"),
        "held_out_accuracy": curve[-1]["val_accuracy"],
        "held_out_accuracy_per_class": per_class_accuracy(classifier, *scored),
        "train_accuracy": curve[-1]["train_accuracy"],
        "curve": curve,
        "seed": int(seed),
        "classes": list(classes),
        **details,
        "wall_time_s": time.perf_counter() - started,
        "torch_version": torch.__version__,
    }


def save_classifier(
    classifier: ActionClassifier, directory: Path, curve: list[dict], replace: bool
) -> ActionClassifier:
    """Write a trained classifier's folder at once (model.pt, metadata.json from
    `classifier.metadata`, curve.csv), then record the folder in its metadata."""
    write_directory_atomically(
        directory,
        {
            MODEL_FILE: classifier.save_weights,
            METADATA_FILE: json.dumps(classifier.metadata, indent=1),
            CURVE_FILE: curve_csv(curve),
        },
        replace=replace,
    )
    classifier.metadata["directory"] = str(directory)
    return classifier
