"""Action classifier for the conditional Inception Score: an HCN-style co-occurrence CNN (SPEC 5).

Input: 3D joint positions of a clip of ``n_frames`` frames (default 60, the predicted
horizon at 25 Hz), made from local quaternions by `stochmotion.evaluator_inputs.EvaluatorInput`,
the one function the training clips and the evaluated samples both go through: constant joints
held at their constant rotation, root rotation removed, forward kinematics with the root at the
origin, metres, on the informative joints only (neither constant nor on their parent: 20 joints
on Human3.6M, the synthetic data and CMU). `ActionClassifier` takes quaternions (N, T, J, 4) on
the whole skeleton and converts them itself, or positions already converted (N, T, J', 3).

Network (`HCN`), after Li et al. 2018, "Co-occurrence Feature Learning from Skeleton Data
for Action Recognition and Detection with Hierarchical Aggregation": two streams, one on
the positions and one on their temporal difference (velocity in m/s), each

    conv1 1x1 over the coordinates of every joint and frame (point-level features)
    conv2 3x1 over time, per joint
    transpose: joints become the channels, so that conv3 / conv4 (3x3, max-pooled) see
               every joint at once and learn co-occurrence features
    conv3, conv4

then the streams are concatenated on channels -> conv5, conv6 (3x3, max-pooled) -> fc7 ->
fc8 (logits over the classes). Widths are configurable (`ActionClassifierConfig.channels`):
HCN's own (64, 32, 32, 64, 128, 256; fc7 256) at paper scale, half of that at CPU scale
(`SCALES`). Unlike HCN, each stream starts with a BatchNorm over the three coordinates:
without it training sat at chance for several epochs.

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

    python -m stochmotion.action_classifier --dataset h36m --source ../shared/data/h3.6m.zip

On real data the command line uses windows of exactly ``n_frames`` frames (no observed part,
so short sequences give more held-out windows); the synthetic sequences keep the data
module's observed part, followed by the mode's continuation.

`fit_classifier`, `seeded` and `write_directory_atomically` are shared with
`stochmotion.quality_classifier`.
"""

from __future__ import annotations

import argparse
import csv
import dataclasses
import hashlib
import io
import json
import logging
import os
import shutil
import sys
import tempfile
import time
from collections.abc import Callable, Iterator, Sequence
from contextlib import contextmanager
from dataclasses import dataclass
from datetime import datetime, timezone
from pathlib import Path

import numpy as np
import torch
import torch.nn.functional as F
from torch import nn
from tqdm.auto import tqdm

from stochmotion.data.datamodule import MotionDataModule, WindowDataset
from stochmotion.data.synthetic import MODES
from stochmotion.evaluator_inputs import EvaluatorInput, evaluator_input

log = logging.getLogger(__name__)

# 2: inputs of the informative joints, made by `EvaluatorInput` (1 read the root and H36M's
# 17-joint layout); a new version gives a new cache key, so no classifier of 1 is reused.
FORMAT_VERSION = 2
FPS = 25
LABEL_SOURCES = ("action", "mode")
MODEL_FILE, METADATA_FILE, CURVE_FILE = "model.pt", "metadata.json", "curve.csv"
CURVE_COLUMNS = ("epoch", "train_loss", "train_accuracy", "val_loss", "val_accuracy", "seconds")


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
            raise ValueError(
                f"n_train_windows={self.n_train_windows}; expected a positive number or None"
            )

    def to_dict(self) -> dict:
        return {**dataclasses.asdict(self), "channels": list(self.channels)}


SCALES: dict[str, ActionClassifierConfig] = {
    # A few minutes on a 2-core CPU.
    "cpu": ActionClassifierConfig(),
    # HCN's widths, many more windows and epochs (a GPU: --device cuda).
    "paper": ActionClassifierConfig(
        channels=(64, 32, 32, 64, 128, 256),
        hidden=256,
        dropout=0.5,
        epochs=30,
        lr=1e-3,
        n_train_windows=50_000,
        n_val_windows=5000,
    ),
}


# --------------------------------------------------------------------------- network


class HCN(nn.Module):
    """Two-stream co-occurrence CNN; see the module docstring. (N, T, J, 3) -> (N, C) logits."""

    def __init__(
        self, n_joints: int, n_frames: int, n_classes: int, config: ActionClassifierConfig
    ):
        super().__init__()
        c1, c2, c3, c4, c5, c6 = config.channels
        self.n_joints, self.n_frames = n_joints, n_frames
        self.position_stream = self._stream(n_joints, c1, c2, c3, c4, config.dropout)
        self.motion_stream = self._stream(n_joints, c1, c2, c3, c4, config.dropout)
        self.fused = nn.Sequential(
            nn.Conv2d(2 * c4, c5, 3, padding=1), nn.ReLU(), nn.Dropout(config.dropout), _pool(),
            nn.Conv2d(c5, c6, 3, padding=1), nn.ReLU(), nn.Dropout(config.dropout), _pool(),
            nn.Flatten(),
        )  # fmt: skip
        with torch.no_grad():
            n_features = self.fused(
                torch.zeros(1, 2 * c4, *self._cooccurrence_size(n_frames, c2))
            ).shape[1]
        self.head = nn.Sequential(
            nn.Linear(n_features, config.hidden), nn.ReLU(), nn.Dropout(config.dropout),
            nn.Linear(config.hidden, n_classes),
        )  # fmt: skip

    @staticmethod
    def _stream(n_joints: int, c1: int, c2: int, c3: int, c4: int, dropout: float) -> nn.ModuleDict:
        return nn.ModuleDict({
            "point": nn.Sequential(
                nn.BatchNorm2d(3), nn.Conv2d(3, c1, 1), nn.ReLU(), nn.Conv2d(c1, c2, (3, 1), padding=(1, 0))
            ),
            "cooccurrence": nn.Sequential(
                nn.Conv2d(n_joints, c3, 3, padding=1), nn.ReLU(), _pool(),
                nn.Conv2d(c3, c4, 3, padding=1), nn.ReLU(), nn.Dropout(dropout), _pool(),
            ),
        })  # fmt: skip

    @staticmethod
    def _cooccurrence_size(n_frames: int, c2: int) -> tuple[int, int]:
        """(T', c2') after conv3 / conv4 and their two poolings."""
        return (-(-n_frames // 4), -(-c2 // 4))

    @staticmethod
    def _run_stream(stream: nn.ModuleDict, x: torch.Tensor) -> torch.Tensor:
        x = stream["point"](x)  # (N, c2, T, J)
        x = x.permute(0, 3, 2, 1)  # (N, J, T, c2): joints as channels, for co-occurrence
        return stream["cooccurrence"](x)  # (N, c4, T/4, c2/4)

    def forward(self, positions: torch.Tensor) -> torch.Tensor:
        N, T, J, _ = positions.shape
        assert (T, J) == (self.n_frames, self.n_joints) and positions.shape[-1] == 3, (
            f"HCN: expected (N, {self.n_frames}, {self.n_joints}, 3), got {tuple(positions.shape)}"
        )
        x = positions.permute(0, 3, 1, 2)  # (N, 3, T, J)
        velocity = (x[:, :, 1:] - x[:, :, :-1]) * FPS  # (N, 3, T-1, J), m/s
        velocity = torch.cat((velocity[:, :, :1], velocity), dim=2)  # (N, 3, T, J)
        points = self._run_stream(self.position_stream, x)  # (N, c4, T/4, c2/4)
        motion = self._run_stream(self.motion_stream, velocity)  # (N, c4, T/4, c2/4)
        features = torch.cat((points, motion), dim=1)  # (N, 2 c4, T/4, c2/4)
        return self.head(self.fused(features))  # (N, C)


def _pool() -> nn.MaxPool2d:
    return nn.MaxPool2d(2, ceil_mode=True)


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

    def forward(self, motions: torch.Tensor) -> torch.Tensor:
        """(N, T, J, 4) quaternions or (N, T, n_joints, 3) converted positions -> (N, C) logits."""
        if motions.shape[-1] == 4:
            if self.inputs is None:
                raise ValueError("this classifier has no input conversion: give it positions (N, T, J, 3)")
            motions = self.inputs(motions)
        return self.network(motions.float())

    @torch.no_grad()
    def predict_proba(self, motions: torch.Tensor, batch_size: int = 1024) -> torch.Tensor:
        """Class probabilities p(y | x) for the Inception Score: motions as in `forward` -> (N, C)."""
        was_training = self.training
        self.eval()
        try:
            parameter = next(self.parameters())
            chunks = [
                self(chunk.to(parameter.device)).softmax(dim=-1).cpu()
                for chunk in motions.split(batch_size)
            ]
        finally:
            self.train(was_training)
        return torch.cat(chunks) if chunks else motions.new_zeros(0, len(self.classes))

    @torch.no_grad()
    def accuracy(self, motions: torch.Tensor, labels: torch.Tensor) -> float:
        return float((self.predict_proba(motions).argmax(-1) == labels.cpu()).float().mean())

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
    def load(
        cls, directory: str | os.PathLike, map_location: str | torch.device = "cpu"
    ) -> ActionClassifier:
        """Load a classifier folder written by `load_or_train`, in eval mode."""
        saved, metadata = read_saved_classifier(directory, map_location)
        arguments = dict(saved["arguments"])
        arguments["config"] = ActionClassifierConfig(**arguments["config"])
        classifier = cls(**arguments, metadata=metadata)
        classifier.network.load_state_dict(saved["state_dict"])
        return classifier.eval()


def read_saved_classifier(directory: str | os.PathLike, map_location: str | torch.device = "cpu") -> tuple[dict, dict]:
    """(model.pt's {"arguments", "state_dict"}, metadata.json) of a saved classifier folder."""
    directory = Path(directory)
    saved = torch.load(directory / MODEL_FILE, map_location=map_location, weights_only=True)
    return saved, json.loads((directory / METADATA_FILE).read_text())


# --------------------------------------------------------------------------- data


def random_indices(n_available: int, n: int | None, seed: int) -> torch.Tensor:
    """`n` distinct indices of 0..n_available-1 drawn from `seed`, sorted; all of them if n is None or larger."""
    if n is None or n >= n_available:
        return torch.arange(n_available)
    return (
        torch.randperm(n_available, generator=torch.Generator().manual_seed(seed))[:n].sort().values
    )


def spread_indices(n_available: int, n: int) -> torch.Tensor:
    """`n` evenly spread indices of 0..n_available-1 (all if n >= n_available); independent of any seed."""
    return torch.from_numpy(
        np.unique(np.linspace(0, n_available - 1, min(n, n_available)).round().astype(np.int64))
    )


def window_clips(
    dataset: WindowDataset, indices: torch.Tensor, n_frames: int
) -> tuple[torch.Tensor, dict]:
    """The last `n_frames` frames of the given windows: (N, n_frames, J, 4) and their labels.

    Returns (clips, labels) with labels {"action": (N,), "mode": (N,)} int64 tensors.
    """
    if n_frames > dataset.length:
        raise ValueError(
            f"clips of {n_frames} frames do not fit in windows of {dataset.length} frames"
        )
    clips, actions, modes = [], [], []
    for index in indices.tolist():
        sequence, start = dataset.locate(index)
        seq = dataset.sequences[sequence]
        stop = start + dataset.length
        clips.append(seq.quat[stop - n_frames : stop])
        actions.append(seq.action)
        modes.append(seq.mode)
    labels = {
        "action": torch.tensor(actions, dtype=torch.long),
        "mode": torch.tensor(modes, dtype=torch.long),
    }
    return torch.stack(clips), labels


# The data module's settings that change which windows (and labels) it yields.
_WINDOW_SETTINGS = (
    "dataset", "n_observed", "n_predicted", "odd_frame_augmentation", "val_fraction", "val_subjects"
)  # fmt: skip


def data_identity(datamodule: MotionDataModule) -> dict:
    """What determines the windows a data module yields: dataset, split settings, source hash."""
    identity = {key: datamodule.hparams[key] for key in _WINDOW_SETTINGS}
    if datamodule.dataset == "synthetic":
        identity["synthetic"] = dict(datamodule.synthetic_options)
    else:
        manifest = datamodule.load_release().manifest
        identity["source_sha256"] = manifest["source_sha256"]
        identity["release_cache_key"] = manifest["cache_key"]
    return identity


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
            raise ValueError(
                f"label_source='mode' needs the synthetic dataset (it has no modes: {datamodule.dataset})"
            )
        return tuple(mode.name for mode in MODES)
    if datamodule.dataset == "synthetic":
        raise ValueError(
            "the synthetic data has a single action; use label_source='mode' to classify its modes"
        )
    datamodule.setup()
    if len(datamodule.actions) < 2:
        raise ValueError(
            f"{datamodule.dataset} has {len(datamodule.actions)} action(s); a classifier needs two or more"
        )
    return datamodule.actions


# --------------------------------------------------------------------------- training


@contextmanager
def seeded(seed: int) -> Iterator[None]:
    """Seed torch's CPU generator for the block and restore it afterwards (weights, dropout)."""
    with torch.random.fork_rng(devices=[]):
        torch.manual_seed(seed)
        yield


def _loss_and_hits(logits: torch.Tensor, labels: torch.Tensor) -> tuple[torch.Tensor, torch.Tensor]:
    """Mean loss and number of correct predictions: (B,) logits are binary, (B, C) multi-class."""
    if logits.ndim == 1:
        loss = F.binary_cross_entropy_with_logits(logits, labels.float())
        return loss, ((logits > 0).long() == labels).sum()
    return F.cross_entropy(logits, labels), (logits.argmax(-1) == labels).sum()


@torch.no_grad()
def evaluate_classifier(
    network: nn.Module, x: torch.Tensor, y: torch.Tensor, batch_size: int
) -> tuple[float, float]:
    """(mean loss, accuracy) of `network` on (x, y), in eval mode."""
    network.eval()
    device = next(network.parameters()).device
    total, hits = 0.0, 0
    for xb, yb in zip(x.split(batch_size), y.split(batch_size)):
        loss, correct = _loss_and_hits(network(xb.to(device)), yb.to(device))
        total, hits = total + float(loss) * len(yb), hits + int(correct)
    return total / max(len(y), 1), hits / max(len(y), 1)


def fit_classifier(
    network: nn.Module,
    train: tuple[torch.Tensor, torch.Tensor],
    val: tuple[torch.Tensor, torch.Tensor],
    *,
    epochs: int,
    batch_size: int,
    lr: float,
    weight_decay: float,
    seed: int,
    progress: bool = True,
    description: str = "classifier",
) -> list[dict]:
    """Adam on shuffled mini-batches for `epochs` epochs; returns the per-epoch curve.

    Labels are class indices (multi-class logits (B, C)) or 0/1 (a binary logit (B,)).
    Each row of the curve has the `CURVE_COLUMNS`; val is evaluated after every epoch.
    Call inside `seeded(seed)` for reproducible dropout; the shuffling uses `seed` itself.
    """
    (train_x, train_y), (val_x, val_y) = train, val
    device = next(network.parameters()).device
    generator = torch.Generator().manual_seed(seed)
    optimiser = torch.optim.Adam(network.parameters(), lr=lr, weight_decay=weight_decay)
    curve, start = [], time.perf_counter()
    bar = tqdm(range(1, epochs + 1), desc=description, unit="epoch", disable=not progress)
    for epoch in bar:
        network.train()
        total, hits = 0.0, 0
        for batch in torch.randperm(len(train_y), generator=generator).split(batch_size):
            x, y = train_x[batch].to(device), train_y[batch].to(device)
            loss, correct = _loss_and_hits(network(x), y)
            optimiser.zero_grad(set_to_none=True)
            loss.backward()
            optimiser.step()
            total, hits = total + loss.item() * len(batch), hits + int(correct)
        val_loss, val_accuracy = evaluate_classifier(network, val_x, val_y, 4 * batch_size)
        row = {
            "epoch": epoch,
            "train_loss": total / len(train_y),
            "train_accuracy": hits / len(train_y),
            "val_loss": val_loss,
            "val_accuracy": val_accuracy,
            "seconds": time.perf_counter() - start,
        }
        curve.append(row)
        bar.set_postfix(
            loss=f"{row['train_loss']:.3f}",
            acc=f"{row['train_accuracy']:.3f}",
            val_acc=f"{val_accuracy:.3f}",
        )
        log.info(
            "%s epoch %d: %s",
            description,
            epoch,
            ", ".join(f"{k}={v:.4g}" for k, v in row.items() if k != "epoch"),
        )
    network.eval()
    return curve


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
        if (
            x.ndim != 4
            or x.shape[1:] != (config.n_frames,) + train_x.shape[2:]
            or x.shape[-1] != 3
            or len(x) != len(y)
        ):
            raise ValueError(
                f"{name}: expected positions (N, {config.n_frames}, J, 3) with N labels, "
                f"got {tuple(x.shape)} and {tuple(y.shape)}"
            )
        if len(y) == 0 or int(y.min()) < 0 or int(y.max()) >= len(classes):
            raise ValueError(f"{name}: labels must lie in 0..{len(classes) - 1} and not be empty")
    with seeded(seed):
        classifier = ActionClassifier(
            config, classes, train_x.shape[2], None if inputs is None else inputs.to_dict()
        ).to(device)
        curve = fit_classifier(
            classifier.network, (train_x, train_y), (val_x, val_y),
            epochs=config.epochs, batch_size=config.batch_size, lr=config.lr,
            weight_decay=config.weight_decay, seed=seed, progress=progress, description="action classifier",
        )  # fmt: skip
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
    splits = {
        "train": (datamodule.train_set, random_indices(len(datamodule.train_set), config.n_train_windows, seed)),
        "val": (datamodule.val_set, spread_indices(len(datamodule.val_set), config.n_val_windows)),
    }  # fmt: skip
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
        data["train"], data["val"], classes, config, seed, inputs=inputs, device=device, progress=progress,
    )  # fmt: skip
    classifier.metadata = {
        "kind": "action_classifier",
        "format_version": FORMAT_VERSION,
        "key": key,
        "created": datetime.now(timezone.utc).isoformat(timespec="seconds"),
        "held_out_accuracy": curve[-1]["val_accuracy"],
        "held_out_accuracy_per_class": per_class_accuracy(classifier, *data["val"]),
        "train_accuracy": curve[-1]["train_accuracy"],
        "curve": curve,
        "seed": int(seed),
        "label_source": label_source,
        "classes": list(classes),
        "joints": list(inputs.joints),
        "input": inputs.describe(),
        "config": config.to_dict(),
        "data": identity,
        "windows": counts,
        "wall_time_s": time.perf_counter() - started,
        "torch_version": torch.__version__,
    }
    write_directory_atomically(
        directory,
        {
            MODEL_FILE: classifier.save_weights,
            METADATA_FILE: json.dumps(classifier.metadata, indent=1),
            CURVE_FILE: curve_csv(curve),
        },
        replace=retrain,
    )
    classifier.metadata["directory"] = str(directory)
    return classifier


# --------------------------------------------------------------------------- files


def curve_csv(curve: list[dict]) -> str:
    """The training curve as CSV text with the `CURVE_COLUMNS`."""
    buffer = io.StringIO()
    writer = csv.DictWriter(buffer, fieldnames=CURVE_COLUMNS, lineterminator="\n")
    writer.writeheader()
    writer.writerows({k: row[k] for k in CURVE_COLUMNS} for row in curve)
    return buffer.getvalue()


def write_directory_atomically(
    directory: Path, files: dict[str, str | Callable[[Path], None]], replace: bool = False
) -> None:
    """Write `files` ({name: text, or a function writing that path}) into a temporary sibling, then rename it.

    A reader sees the folder complete or not at all. An existing folder is kept
    (a concurrent twin with the same key) unless `replace`; with `replace` it is
    swapped out after the new one is complete.
    """
    directory = Path(directory)
    directory.parent.mkdir(parents=True, exist_ok=True)
    staging = Path(tempfile.mkdtemp(prefix=f".{directory.name}.", dir=directory.parent))
    old = None
    try:
        for name, content in files.items():
            if callable(content):
                content(staging / name)
            else:
                (staging / name).write_text(content)
        if replace and directory.exists():
            old = Path(tempfile.mkdtemp(prefix=f".{directory.name}.old.", dir=directory.parent))
            os.replace(directory, old / directory.name)
        try:
            os.replace(staging, directory)
        except OSError:
            if not directory.is_dir():  # not a concurrent twin: a real failure
                raise
    finally:
        shutil.rmtree(staging, ignore_errors=True)
        if old is not None:
            shutil.rmtree(old, ignore_errors=True)


# --------------------------------------------------------------------------- command line


def default_cache_dir() -> str:
    return os.environ.get("STOCHMOTION_CACHE", ".cache/stochmotion")


def _positive(text: str) -> int:
    value = int(text)
    if value < 1:
        raise argparse.ArgumentTypeError(f"expected a positive integer, got {text}")
    return value


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(
        prog="python -m stochmotion.action_classifier",
        description="Train (or load from the cache) the action classifier of a dataset, for the Inception Score.",
    )
    parser.add_argument("--dataset", required=True, choices=("h36m", "cmu", "synthetic"))
    parser.add_argument(
        "--source", default=None, help="zip archive, unpacked folder or URL of the release"
    )
    parser.add_argument(
        "--cache-dir",
        default=default_cache_dir(),
        help="default: $STOCHMOTION_CACHE or .cache/stochmotion",
    )
    parser.add_argument(
        "--scale", default="cpu", choices=sorted(SCALES), help="sizes and widths (default cpu)"
    )
    parser.add_argument("--epochs", type=_positive, default=None)
    parser.add_argument("--seed", type=int, default=0)
    parser.add_argument(
        "--train-windows",
        type=_positive,
        default=None,
        help="training clips (default: the scale's)",
    )
    parser.add_argument(
        "--val-windows", type=_positive, default=None, help="held-out clips (default: the scale's)"
    )
    parser.add_argument(
        "--frames",
        type=_positive,
        default=None,
        help="clip length (default 60, the predicted horizon)",
    )
    parser.add_argument(
        "--labels",
        default=None,
        choices=LABEL_SOURCES,
        help="default: mode on synthetic, else action",
    )
    parser.add_argument(
        "--val-fraction",
        type=float,
        default=0.1,
        help="held-out tail of every training sequence (default 0.1)",
    )
    parser.add_argument(
        "--val-subjects",
        type=int,
        nargs="*",
        default=None,
        help="Human3.6M: held-out subjects, e.g. 11",
    )
    parser.add_argument("--device", default="cpu")
    parser.add_argument(
        "--threads",
        type=_positive,
        default=None,
        help="torch CPU threads (1 is fastest on a busy machine)",
    )
    parser.add_argument(
        "--retrain", action="store_true", help="train again and replace the cached classifier"
    )
    args = parser.parse_args(argv)
    logging.basicConfig(level=logging.WARNING, format="%(message)s")
    if args.threads:
        torch.set_num_threads(args.threads)

    from stochmotion.data.readers import DataFormatError
    from stochmotion.data.sources import DataSourceError

    overrides = {
        name: value
        for name, value in (("epochs", args.epochs), ("n_train_windows", args.train_windows),
                            ("n_val_windows", args.val_windows), ("n_frames", args.frames))
        if value is not None
    }  # fmt: skip
    try:
        config = dataclasses.replace(SCALES[args.scale], **overrides)
        # Real clips need no observed part before them (more windows); the synthetic
        # sequences are generated with the data module's observed part, then a mode.
        observed = {} if args.dataset == "synthetic" else {"n_observed": 0}
        datamodule = MotionDataModule(
            dataset=args.dataset, source=args.source, cache_dir=args.cache_dir,
            n_predicted=config.n_frames, val_fraction=args.val_fraction,
            val_subjects=args.val_subjects or None, **observed,
        )  # fmt: skip
        labels = args.labels or ("mode" if args.dataset == "synthetic" else "action")
        classifier = load_or_train(
            datamodule, args.cache_dir, config, args.seed, labels, args.retrain, args.device
        )
    except (ValueError, FileNotFoundError, DataFormatError, DataSourceError) as error:
        print(f"error: {error}", file=sys.stderr)
        return 1
    metadata = classifier.metadata
    print(f"held-out accuracy: {metadata['held_out_accuracy']:.4f} "
          f"({metadata['windows']['val']['windows']} clips, {len(metadata['classes'])} classes, seed {metadata['seed']})")  # fmt: skip
    print(f"classifier: {metadata['directory']}")
    print(f"metadata: {Path(metadata['directory']) / METADATA_FILE}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
