"""Real-versus-generated classifier behind the Quality metric (SPEC 5).

Quality = 1 - the held-out accuracy of a recurrent binary classifier trained to tell real
motions from a method's generated ones (0.5 = indistinguishable). One classifier is trained
per method.

Data. ``n`` generated motions taken from several training checkpoints of the method
(training keeps ``checkpoints/periodic/*.ckpt`` for this; sampling them is done by the
caller) plus the same number ``n`` of real ones; unequal numbers are an error. Pass the
generated motions as a list with one tensor per checkpoint: `concatenate_generated`
stacks them and the metadata records how many came from each. Sizes (conf/evaluators/*.yaml's
`quality:`; the CPU ones are also `QualityClassifierConfig`'s defaults): 25,000 + 25,000 at paper
scale, 2,000 + 2,000 at CPU scale.

Held-out split. By default a stratified, seeded ``held_out_fraction`` of each class. With
``groups`` (one id per motion, real ones first), whole groups are held out instead, seeded,
until the fraction is reached: overlapping test windows put in one group never fall on both
sides of the split, so the held-out accuracy cannot come from recognising a neighbour of a
training motion. `stochmotion.evaluators.windows` makes such groups. With ``folds`` = k > 1 the
groups (or single motions) are dealt, seeded, into k folds and k classifiers are trained, each
with one fold held out: every motion is held out once, and the held-out accuracy is over all of
them (one split's accuracy rests on a fifth of the groups and moves by several points from seed
to seed). The first fold's classifier is the one returned and saved.

Input. Quaternion sequences (N, T, J, 4) go through the data's
`stochmotion.evaluators.inputs.EvaluatorInput` (``inputs``), the same conversion as the action
classifier's: positions of the informative joints, constant joints held, root aligned
(N, T, J', 3); a quaternion sequence without ``inputs`` is an error, so no constant joint is
ever read. Any other (N, T, ...) tensor is used as it is. Per frame the V values, plus their
frame-to-frame change (zero at the first frame): (N, T, D) with D = 2V (120 on Human3.6M).
Features are standardised with the mean and std of the training split (kept in the model as
buffers).

Network (`QualityClassifier`): a GRU over the frames; its last layer's final hidden state
-> a linear layer -> one logit, positive for "real" (label 1; generated is 0).

Outputs, when ``output_dir`` is given: ``model.pt`` (weights and constructor arguments,
``torch.load(weights_only=True)``), ``metadata.json`` (held-out accuracy and Quality, per
class accuracies, training curve, seed, config, the joints read, the held-out split, counts
per checkpoint, wall time) and
``curve.csv``, written into a temporary folder and renamed into place.

    python -m stochmotion.evaluators quality --dataset h36m --source ../shared/data/h3.6m.zip \\
        --generated runs/mm/samples_step10000.pt runs/mm/samples_step20000.pt --out runs/mm/quality
"""

from __future__ import annotations

import dataclasses
import json
import logging
import os
import time
from collections.abc import Sequence
from dataclasses import dataclass
from datetime import datetime, timezone
from pathlib import Path

import numpy as np
import torch
from torch import nn

from stochmotion.data.datamodule import MotionDataModule
from stochmotion.evaluators.common import (
    CURVE_FILE,
    METADATA_FILE,
    MODEL_FILE,
    curve_csv,
    fit_classifier,
    one_thread,
    random_indices,
    read_saved_classifier,
    seeded,
    window_clips,
)
from stochmotion.evaluators.inputs import EvaluatorInput
from stochmotion.evaluators.splits import (
    _describe_split,
    fold_splits,
    grouped_split,
    stratified_split,
)
from stochmotion.files import write_directory_atomically

log = logging.getLogger(__name__)

FORMAT_VERSION = 2  # 2: positions of the informative joints (`EvaluatorInput`); 1 read quaternions
REAL, GENERATED = 1, 0


@dataclass(frozen=True)
class QualityClassifierConfig:
    """Network and optimisation of the real-vs-generated classifier, and its data size."""

    n_per_class: int = 2000  # real motions = generated motions (used by the command line)
    hidden_size: int = 128
    n_layers: int = 1
    epochs: int = 10
    batch_size: int = 64
    lr: float = 1e-3
    weight_decay: float = 0.0

    def __post_init__(self) -> None:
        if min(self.n_per_class, self.hidden_size, self.n_layers, self.epochs, self.batch_size) < 1:
            raise ValueError(f"invalid quality classifier config: {self}")


class QualityClassifier(nn.Module):
    """GRU over frames -> one logit, positive for real. (N, T, ...) -> (N,).

    `inputs` (`EvaluatorInput.to_dict()`, or None) converts quaternion sequences (N, T, J, 4).
    """

    # Buffers (register_buffer): the training features' statistics.
    feature_mean: torch.Tensor
    feature_std: torch.Tensor

    def __init__(self, n_features: int, hidden_size: int = 128, n_layers: int = 1, inputs: dict | None = None):
        super().__init__()
        self.n_features, self.hidden_size, self.n_layers = n_features, hidden_size, n_layers
        self.inputs = None if inputs is None else EvaluatorInput.from_dict(inputs)
        self.register_buffer("feature_mean", torch.zeros(n_features))
        self.register_buffer("feature_std", torch.ones(n_features))
        self.gru = nn.GRU(n_features, hidden_size, n_layers, batch_first=True)
        self.head = nn.Linear(hidden_size, 1)
        self.metadata: dict = {}

    def forward(self, motions: torch.Tensor) -> torch.Tensor:
        x = motion_features(motions, self.inputs)  # (N, T, D)
        assert x.shape[-1] == self.n_features, (
            f"expected {self.n_features} features per frame, got {tuple(motions.shape)}"
        )
        _, hidden = self.gru((x - self.feature_mean) / self.feature_std)  # (n_layers, N, H)
        return self.head(hidden[-1]).squeeze(-1)  # (N,)

    @torch.no_grad()
    def predict_proba(self, motions: torch.Tensor, batch_size: int = 1024) -> torch.Tensor:
        """P(real | motion): (N, T, ...) -> (N,)."""
        self.eval()
        parameter = next(self.parameters())
        return torch.cat([self(chunk.to(parameter)).sigmoid().cpu() for chunk in motions.split(batch_size)])

    def constructor_arguments(self) -> dict:
        return {
            "n_features": self.n_features,
            "hidden_size": self.hidden_size,
            "n_layers": self.n_layers,
            "inputs": None if self.inputs is None else self.inputs.to_dict(),
        }

    def save_weights(self, path: Path) -> None:
        """model.pt: constructor arguments and weights (plain containers, loadable weights-only)."""
        torch.save({"arguments": self.constructor_arguments(), "state_dict": self.state_dict()}, path)

    @classmethod
    def load(cls, directory: str | os.PathLike, map_location: str | torch.device = "cpu") -> QualityClassifier:
        """Load a folder written by `train_quality_classifier`, in eval mode."""
        saved, metadata = read_saved_classifier(directory, map_location)
        classifier = cls(**saved["arguments"])
        classifier.load_state_dict(saved["state_dict"])
        classifier.metadata = metadata
        return classifier.eval()


# --------------------------------------------------------------------------- data


def is_quaternion_sequence(motions: torch.Tensor) -> bool:
    return motions.ndim == 4 and motions.shape[-1] == 4


def motion_features(motions: torch.Tensor, inputs: EvaluatorInput | None = None) -> torch.Tensor:
    """(N, T, ...) motions -> (N, T, D) float32 classifier input; see the module docstring."""
    if motions.ndim < 3:
        raise ValueError(f"expected motions (N, T, ...) with per-frame values, got {tuple(motions.shape)}")
    if is_quaternion_sequence(motions):
        if inputs is None:
            raise ValueError(
                "quaternion motions (N, T, J, 4) need the data's EvaluatorInput (inputs=...), which reads "
                "the informative joints only"
            )
        motions = inputs(motions)  # (N, T, J', 3)
    values = motions.flatten(2).float()  # (N, T, V)
    # Frame-to-frame changes as features of their own: freezing or jitter is then one
    # feature away instead of something the GRU must learn to difference.
    change = torch.cat((torch.zeros_like(values[:, :1]), values.diff(dim=1)), dim=1)
    return torch.cat((values, change), dim=-1)  # (N, T, 2V)


def concatenate_generated(
    generated: torch.Tensor | Sequence[torch.Tensor], names: Sequence[str] | None = None
) -> tuple[torch.Tensor, torch.Tensor, list[str]]:
    """Stack the motions generated at several checkpoints.

    Args:
        generated: one tensor (N_k, T, ...) per checkpoint, or a single tensor.
        names: a name per checkpoint (default "checkpoint_0", ...).
    Returns:
        (motions (sum N_k, T, ...), origin (sum N_k,) index of each motion's checkpoint, names).
    """
    parts = [generated] if isinstance(generated, torch.Tensor) else list(generated)
    if not parts:
        raise ValueError("no generated motions given")
    names = list(names) if names is not None else [f"checkpoint_{k}" for k in range(len(parts))]
    if len(names) != len(parts):
        raise ValueError(f"{len(names)} checkpoint names for {len(parts)} generated tensors")
    shapes = {tuple(p.shape[1:]) for p in parts}
    if len(shapes) != 1:
        raise ValueError(f"generated motions of different shapes (after N): {sorted(shapes)}")
    origin = torch.cat([torch.full((len(p),), k, dtype=torch.long) for k, p in enumerate(parts)])
    return torch.cat(parts), origin, names


def real_motions(datamodule: MotionDataModule, n: int, n_frames: int, seed: int, split: str = "train") -> torch.Tensor:
    """`n` random real clips (the last `n_frames` frames of windows of a data module's split): (n, T, J, 4)."""
    datamodule.setup()
    dataset = datamodule.train_set if split == "train" else datamodule.val_set
    assert dataset is not None, "setup() makes the splits"
    if len(dataset) < n:
        raise ValueError(f"the {split} split has {len(dataset)} windows; {n} real motions were asked for")
    return window_clips(dataset, random_indices(len(dataset), n, seed), n_frames)[0]


# --------------------------------------------------------------------------- training


def _fit(
    x: torch.Tensor,
    y: torch.Tensor,
    train: torch.Tensor,
    held: torch.Tensor,
    config: QualityClassifierConfig,
    epochs: int,
    seed: int,
    inputs: EvaluatorInput | None,
    device,
    progress: bool,
) -> tuple[QualityClassifier, list[dict]]:
    """One classifier trained on x[train], its curve measured on x[held], on one CPU thread
    whatever the caller's setting, so that a Quality is the same in every process on one kind
    of CPU (a layer's sums split over threads round differently)."""
    with seeded(seed), one_thread():
        flat = motion_features(x[train]).flatten(0, 1)  # (N_train T, D)
        classifier = QualityClassifier(
            flat.shape[-1], config.hidden_size, config.n_layers, None if inputs is None else inputs.to_dict()
        )
        # Constant features (e.g. an aligned root) must not divide by zero.
        classifier.feature_mean.copy_(flat.mean(0))
        classifier.feature_std.copy_(flat.std(0).clamp_min(1e-6))
        classifier.to(device)
        curve = fit_classifier(
            classifier,
            (x[train], y[train]),
            (x[held], y[held]),
            epochs=epochs,
            batch_size=config.batch_size,
            lr=config.lr,
            weight_decay=config.weight_decay,
            seed=seed,
            progress=progress,
            description="quality classifier",
        )
    return classifier.cpu().eval(), curve


def train_quality_classifier(
    real: torch.Tensor,
    generated: torch.Tensor | Sequence[torch.Tensor],
    seed: int = 0,
    epochs: int | None = None,
    held_out_fraction: float = 0.2,
    config: QualityClassifierConfig = QualityClassifierConfig(),
    checkpoint_names: Sequence[str] | None = None,
    output_dir: str | os.PathLike | None = None,
    overwrite: bool = False,
    device: str | torch.device = "cpu",
    progress: bool = True,
    inputs: EvaluatorInput | None = None,
    groups: torch.Tensor | Sequence[int] | None = None,
    folds: int = 1,
) -> tuple[QualityClassifier, dict]:
    """Train the real-vs-generated classifier; returns it and its metadata (see the module docstring).

    Args:
        real: (N, T, ...) real motions.
        generated: (N, T, ...) generated motions, or a list of (N_k, T, ...) with sum N_k = N,
            one per training checkpoint.
        epochs: overrides `config.epochs`.
        checkpoint_names: a name per generated tensor, recorded in the metadata.
        output_dir: where to write model.pt, metadata.json and curve.csv (None: nowhere);
            an existing folder is an error unless `overwrite`.
        inputs: converts quaternion motions (N, T, J, 4); needed for them, kept in the classifier.
        groups: (2N,) a group id per motion, the real ones first, then the generated ones in
            order: whole groups are held out (None: a stratified split of single motions).
        folds: k > 1 holds out each of k seeded folds of the groups once (`held_out_fraction`
            is then 1 / k); 1 holds out one split.
    Returns:
        (classifier, metadata) with metadata["held_out_accuracy"] and metadata["quality"].
    """
    started = time.perf_counter()
    generated, origin, names = concatenate_generated(generated, checkpoint_names)
    if len(real) != len(generated):
        raise ValueError(
            f"the classes must be balanced: {len(real)} real and {len(generated)} generated motions; "
            "give the same number of each"
        )
    if real.shape[1:] != generated.shape[1:]:
        raise ValueError(f"real motions {tuple(real.shape)} and generated {tuple(generated.shape)} differ in shape")
    if not 0.0 < held_out_fraction < 1.0:
        raise ValueError(f"held_out_fraction={held_out_fraction}; expected a fraction strictly between 0 and 1")
    if output_dir is not None and Path(output_dir).exists() and not overwrite:
        raise FileExistsError(f"{output_dir} already exists; choose another output folder or pass overwrite=True")
    epochs = config.epochs if epochs is None else epochs
    if epochs < 1:
        raise ValueError(f"epochs={epochs}; expected at least 1")

    x = torch.cat((real, generated)).float()  # (2N, T, ...)
    if is_quaternion_sequence(x):
        if inputs is None:
            raise ValueError("quaternion motions need inputs=EvaluatorInput(skeleton, constants) of the data")
        x = inputs(x)  # (2N, T, J', 3), once rather than every epoch
    y = torch.cat((torch.full((len(real),), REAL), torch.full((len(generated),), GENERATED)))
    groups = torch.arange(len(y)) if groups is None and folds > 1 else groups
    if groups is not None:
        groups = torch.as_tensor(groups, dtype=torch.long)
    if folds > 1:
        assert groups is not None  # every motion its own group unless given
        splits = fold_splits(y, groups, folds, seed)
    elif groups is None:
        splits = [stratified_split(y, held_out_fraction, seed)]
    else:
        splits = [grouped_split(y, groups, held_out_fraction, seed)]
    if any(len(train) == 0 or len(held) == 0 for train, held in splits):
        raise ValueError(f"{len(x)} motions are too few for a held-out fraction of {held_out_fraction}")
    predicted = torch.full_like(y, -1)  # the held-out prediction of every motion held out
    per_fold = []
    for fold, (train, held) in enumerate(splits):
        fitted, fold_curve = _fit(x, y, train, held, config, epochs, seed, inputs, device, progress)
        predicted[held] = (fitted.predict_proba(x[held]) > 0.5).long()
        per_fold.append(
            {
                "n_held_out": len(held),
                "held_out_accuracy": fold_curve[-1]["val_accuracy"],
                "train_accuracy": fold_curve[-1]["train_accuracy"],
            }
        )
        if fold == 0:
            classifier, curve, train_idx = fitted, fold_curve, train
    held_idx = torch.nonzero(predicted >= 0).squeeze(1)
    predicted, held_y = predicted[held_idx], y[held_idx]
    accuracy = int((predicted == held_y).sum()) / len(held_y)
    generated_origin = origin[held_idx[held_y == GENERATED] - len(real)]
    metadata = {
        "kind": "quality_classifier",
        "format_version": FORMAT_VERSION,
        "created": datetime.now(timezone.utc).isoformat(timespec="seconds"),
        "held_out_accuracy": accuracy,
        "quality": 1.0 - accuracy,
        "held_out_accuracy_real": float((predicted[held_y == REAL] == REAL).float().mean()),
        "held_out_accuracy_generated": float((predicted[held_y == GENERATED] == GENERATED).float().mean()),
        "train_accuracy": float(np.mean([f["train_accuracy"] for f in per_fold])),
        "curve": curve,  # the first fold's
        "folds": per_fold,
        "seed": int(seed),
        "epochs": epochs,
        "held_out_fraction": held_out_fraction if folds == 1 else 1 / folds,
        "config": dataclasses.asdict(config),
        "input": {
            "shape": list(real.shape[1:]),
            "features_per_frame": classifier.n_features,
            **(inputs.describe() if inputs is not None else {"representation": "as given"}),
        },
        "held_out_split": _describe_split(groups, splits),
        "n_real": len(real),
        "n_generated": len(generated),
        "n_train": len(train_idx),  # the first fold's
        "n_held_out": len(held_idx),
        "generated_per_checkpoint": [
            {
                "name": name,
                "count": int((origin == k).sum()),
                "held_out": int((generated_origin == k).sum()),
            }
            for k, name in enumerate(names)
        ],
        "wall_time_s": time.perf_counter() - started,
        "torch_version": torch.__version__,
    }
    classifier.metadata = metadata
    if output_dir is not None:
        write_directory_atomically(
            Path(output_dir),
            {
                MODEL_FILE: classifier.save_weights,
                METADATA_FILE: json.dumps(metadata, indent=1),
                CURVE_FILE: curve_csv(curve),
            },
            replace=overwrite,
        )
        metadata["directory"] = str(output_dir)
    return classifier, metadata
