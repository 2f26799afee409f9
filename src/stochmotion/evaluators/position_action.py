"""The action classifier of the Human3.6M position protocol, whose features give its FID (SPEC 4.4, 5).

The FID of DLow / GSPS / BeLFusion / HumanMAC's protocol is the Fréchet distance
(`stochmotion.metrics.FrechetDistance`) between a classifier's penultimate-layer features of the
test windows' true futures and of the samples. BeLFusion's features come from its own
classifier with 48 inputs a frame; ours come from this classifier, trained here, so **our FID
values are comparable with each other (same cache key) but not with BeLFusion's or any other
paper's**: the number depends on the feature extractor, its training and its seed.

Input: the protocol's positions (N, 100, 16, 3), metres, root-relative, the root dropped
(`stochmotion.data.positions.protocol_positions`), i.e. a window's 100 predicted frames at 50 Hz,
the body's orientation in the room kept (integrated along its sequence, for a true future, or
continued from the last observed frame, for a sample). The network is `stochmotion.evaluators.hcn.HCN`
(n_joints=16, n_frames=100) inside an `stochmotion.evaluators.action.ActionClassifier` without an
input conversion (it reads positions only); its velocity stream scales frame differences by the
HCN's 25 frames a second, i.e. half the m/s at 50 Hz, which the stream's leading BatchNorm absorbs.
The features (`position_features`) are its fc7 activations, (N, config.hidden).

Classes: the 15 Human3.6M actions, the stem of a sequence key before its last "_"
("S1/walking_1" -> "walking", `action_of`), those of the release's training sequences, sorted.

Training clips (`training_clips`): windows of 100 frames of the training subjects' sequences
(S1, S5, S6, S7, S8), starts every `clip_stride` frames, cut from the positions of the whole
sequence, so the orientation in the room is integrated exactly as the test windows' is; a seeded
subset of `n_train_clips` of them (`random_indices`). Held-out accuracy (`held_out_clips`): the
true futures of every protocol test window (S9, S11, `protocol_windows`, frames 25..124 of
`window_positions`), reported per epoch and at the end; the classifier is the one after a fixed
number of epochs. The default sizes (`PositionClassifierConfig`) were picked among four
candidates with this held-out accuracy in sight (0.38-0.50, the defaults 0.45 on our copy), so it
is not an unbiased estimate of the classifier's accuracy; the FID compares every row through the
same classifier, so no method's row was selected by it.

Cache: ``<cache_dir>/evaluators/position-action-<key>/`` with ``model.pt`` (loadable with
`ActionClassifier.load`, weights-only), ``metadata.json`` (held-out accuracy, overall and per
class, the training curve, classes, config, seed, data identity, clip counts, wall time) and
``curve.csv``, written into a temporary sibling and renamed. The key hashes `FORMAT_VERSION`, the
release's source sha256, the config and the seed.

    python -m stochmotion.evaluators position-action --source ../shared/data/h3.6m.zip

The fit loop, seeding, subsets and folder writes are `stochmotion.evaluators.common`'s and
`stochmotion.evaluators.action`'s; the command line is `stochmotion.evaluators.cli`'s.
"""

from __future__ import annotations

import dataclasses
import hashlib
import json
import logging
import os
import time
from collections import Counter
from dataclasses import dataclass
from pathlib import Path

import numpy as np
import torch
from tqdm.auto import tqdm

from stochmotion.data import positions
from stochmotion.data.prepare import PreparedRelease
from stochmotion.evaluators.action import (
    ActionClassifier,
    ActionClassifierConfig,
    save_classifier,
    train_action_classifier,
    trained_metadata,
)
from stochmotion.evaluators.common import METADATA_FILE, MODEL_FILE, random_indices

log = logging.getLogger(__name__)

FORMAT_VERSION = 1  # a new version gives a new cache key, so no classifier of an older one is reused

N_FRAMES = positions.N_PREDICTED  # 100: the futures' length, 2 s at 50 Hz
N_JOINTS = positions.N_VALUES // 3  # 16: the root dropped

FID_NOTE = (
    "FID features are this classifier's fc7 activations; values are comparable only between FIDs "
    "computed with the same classifier (cache key), not with BeLFusion's or other papers' FID"
)


@dataclass(frozen=True)
class PositionClassifierConfig:
    """Network widths, optimisation and training data of the position protocol's action classifier.

    The defaults fit a 2-core CPU: a quarter of HCN's widths, 30000 clips (of about 60000 on
    the real data, starts every 5 frames), 4 epochs: about three minutes on the real data.
    """

    channels: tuple[int, ...] = (16, 8, 8, 16, 32, 64)  # conv1..conv6 (HCN: 64, 32, 32, 64, 128, 256)
    hidden: int = 64  # fc7, the feature dimension D (HCN: 256)
    dropout: float = 0.3
    epochs: int = 4
    batch_size: int = 64
    lr: float = 2e-3
    weight_decay: float = 1e-4
    n_train_clips: int | None = 30000  # a seeded subset of the training clips; None: every one
    clip_stride: int = 5  # frames between training clips' starts (0.1 s at 50 Hz)

    def __post_init__(self) -> None:
        object.__setattr__(self, "channels", tuple(int(c) for c in self.channels))
        if self.clip_stride < 1:
            raise ValueError(f"clip_stride={self.clip_stride}; expected 1 frame or more")
        if self.n_train_clips is not None and self.n_train_clips < 1:
            raise ValueError(f"n_train_clips={self.n_train_clips}; expected a positive number or None (every clip)")
        self.network_config()  # checks the widths and the optimisation sizes

    def network_config(self, n_held_out: int = 1) -> ActionClassifierConfig:
        """The `ActionClassifierConfig` of the network (100 frames); `n_held_out` is the number of held-out clips."""
        return ActionClassifierConfig(
            n_frames=N_FRAMES,
            channels=self.channels,
            hidden=self.hidden,
            dropout=self.dropout,
            epochs=self.epochs,
            batch_size=self.batch_size,
            lr=self.lr,
            weight_decay=self.weight_decay,
            n_train_windows=self.n_train_clips,
            n_val_windows=n_held_out,
        )

    def to_dict(self) -> dict:
        return {**dataclasses.asdict(self), "channels": list(self.channels)}


# ------------------------------------------------------------------------------------- clips
def action_of(key: str) -> str:
    """A sequence key's action: the file stem before its last "_" ("S1/walking_1" -> "walking")."""
    return key.rsplit("/", 1)[-1].rsplit("_", 1)[0]


def _check_release(release: PreparedRelease) -> None:
    if release.name != positions.RELEASE or release.settings != positions.SETTINGS:
        raise ValueError(
            f"{release.directory}: expected the Human3.6M release prepared with the position protocol's "
            f"settings (stochmotion.data.positions.SETTINGS), got {release.name} with {release.settings}"
        )


def position_classes(release: PreparedRelease) -> tuple[str, ...]:
    """The actions of the release's training sequences, sorted: the classifier's classes."""
    _check_release(release)
    classes = tuple(sorted({action_of(info.key) for info in release.sequences("train")}))
    if len(classes) < 2:
        raise ValueError(f"{release.directory}: {len(classes)} training action(s); a classifier needs two or more")
    return classes


@dataclass
class PositionClips:
    """Clips of 100 frames with their labels and where they come from."""

    positions: torch.Tensor  # (N, 100, 16, 3) float32, metres
    labels: torch.Tensor  # (N,) int64 indices into the classes
    keys: list[str]  # the clips' sequence keys
    starts: torch.Tensor  # (N,) int64 first frame of each clip in its sequence (50 Hz)

    def per_class(self, classes: tuple[str, ...]) -> dict[str, int]:
        counts = Counter(self.labels.tolist())
        return {name: counts.get(i, 0) for i, name in enumerate(classes)}


def _label(key: str, index: dict[str, int]) -> int:
    action = action_of(key)
    if action not in index:
        raise ValueError(f"{key}: action {action!r} is not one of the training actions {sorted(index)}")
    return index[action]


def training_clips(
    release: PreparedRelease,
    classes: tuple[str, ...],
    config: PositionClassifierConfig,
    seed: int,
    progress: bool = False,
) -> tuple[PositionClips, int]:
    """The training clips (see the module docstring) and how many were available before the subset."""
    _check_release(release)
    index = {name: i for i, name in enumerate(classes)}
    infos = sorted(release.sequences("train"), key=lambda info: info.key)
    candidates: list[tuple[int, int]] = []  # (sequence, start) of every clip
    for s, info in enumerate(infos):
        candidates += [
            (s, start) for start in range(0, len(release.frames(info.key)) - N_FRAMES + 1, config.clip_stride)
        ]
    if not candidates:
        raise ValueError(f"{release.directory}: no training sequence holds {N_FRAMES} frames")
    chosen = [candidates[i] for i in random_indices(len(candidates), config.n_train_clips, seed).tolist()]
    needed = sorted({s for s, _ in chosen})
    bar = tqdm(needed, desc="training positions", unit="sequence", disable=not progress)
    sequences = {s: positions.protocol_positions(release.frames(infos[s].key)).float() for s in bar}
    clips = PositionClips(
        positions=torch.stack([sequences[s][start : start + N_FRAMES] for s, start in chosen]),
        labels=torch.tensor([_label(infos[s].key, index) for s, _ in chosen], dtype=torch.long),
        keys=[infos[s].key for s, _ in chosen],
        starts=torch.tensor([start for _, start in chosen], dtype=torch.long),
    )
    return clips, len(candidates)


def held_out_clips(release: PreparedRelease, classes: tuple[str, ...]) -> PositionClips:
    """The true futures of every protocol test window (`protocol_windows`), labelled by action."""
    _check_release(release)
    index = {name: i for i, name in enumerate(classes)}
    windows = positions.protocol_windows(release)
    if not windows:
        raise ValueError(f"{release.directory}: the position protocol finds no test windows")
    futures = positions.window_positions(release, windows)[:, positions.N_OBSERVED :]  # (W, 100, 16, 3)
    return PositionClips(
        positions=torch.from_numpy(np.ascontiguousarray(futures)),
        labels=torch.tensor([_label(window.key, index) for window in windows], dtype=torch.long),
        keys=[window.key for window in windows],
        starts=torch.tensor([window.future_start for window in windows], dtype=torch.long),
    )


# ------------------------------------------------------------------------- training and cache
def cache_key(release: PreparedRelease, config: PositionClassifierConfig, seed: int) -> str:
    """16 hex digits hashing `FORMAT_VERSION`, the release's source sha256, the config and the seed."""
    description = {
        "version": FORMAT_VERSION,
        "source_sha256": release.manifest["source_sha256"],
        "config": config.to_dict(),
        "seed": int(seed),
    }
    return hashlib.sha256(json.dumps(description, sort_keys=True).encode()).hexdigest()[:16]


def classifier_directory(
    release: PreparedRelease, cache_dir: str | os.PathLike, config: PositionClassifierConfig, seed: int
) -> Path:
    """Where the classifier of (release, config, seed) is cached."""
    return Path(cache_dir) / "evaluators" / f"position-action-{cache_key(release, config, seed)}"


def load_or_train_position_classifier(
    release: PreparedRelease,
    cache_dir: str | os.PathLike,
    config: PositionClassifierConfig = PositionClassifierConfig(),
    seed: int = 0,
    retrain: bool = False,
    device: str | torch.device = "cpu",
    progress: bool = True,
) -> ActionClassifier:
    """The cached position-protocol classifier for (release, config, seed), trained and cached first if absent.

    `release`: Human3.6M prepared with `stochmotion.data.positions.SETTINGS` (e.g. the
    ``h36m_positions`` data module's `load_release()`). Returns the classifier in eval mode, on
    the CPU; `classifier.metadata` is its metadata.json plus "directory". `retrain` replaces a
    cached one. See the module docstring for the data and the folder.
    """
    classes = position_classes(release)
    key = cache_key(release, config, seed)
    directory = classifier_directory(release, cache_dir, config, seed)
    if not retrain and (directory / MODEL_FILE).is_file() and (directory / METADATA_FILE).is_file():
        log.info("loading the cached position action classifier from %s", directory)
        classifier = ActionClassifier.load(directory)
        classifier.metadata["directory"] = str(directory)
        return classifier

    started = time.perf_counter()
    train, n_available = training_clips(release, classes, config, seed, progress)
    held_out = held_out_clips(release, classes)
    log.info(
        "position action classifier: %d training clips, %d held-out futures", len(train.labels), len(held_out.labels)
    )
    classifier, curve = train_action_classifier(
        (train.positions, train.labels),
        (held_out.positions, held_out.labels),
        classes,
        config.network_config(len(held_out.labels)),
        seed,
        device=device,
        progress=progress,
    )
    classifier.metadata = trained_metadata(
        "position_action_classifier",
        FORMAT_VERSION,
        key,
        classifier,
        curve,
        (held_out.positions, held_out.labels),
        seed,
        classes,
        started,
        held_out=(
            "the true futures of every position-protocol test window (S9, S11); the default sizes "
            "were chosen among four with it in sight, no epoch is selected by it"
        ),
        config=config.to_dict(),
        input=f"protocol positions (N, {N_FRAMES}, {N_JOINTS}, 3), metres, root-relative, root dropped, 50 Hz",
        features=f"fc7 activations (N, {config.hidden})",
        fid_note=FID_NOTE,
        data={
            "release": release.name,
            "source_sha256": release.manifest["source_sha256"],
            "release_cache_key": release.manifest["cache_key"],
        },
        clips={
            "train": {
                "clips": len(train.labels),
                "clips_available": n_available,
                "stride": config.clip_stride,
                "per_class": train.per_class(classes),
            },
            "held_out": {"clips": len(held_out.labels), "per_class": held_out.per_class(classes)},
        },
    )
    return save_classifier(classifier, directory, curve, retrain)


# ---------------------------------------------------------------------------------- features
@torch.no_grad()
def position_features(
    classifier: ActionClassifier, motions: torch.Tensor | np.ndarray, batch_size: int = 512
) -> torch.Tensor:
    """Protocol positions (N, 100, 16, 3), metres -> (N, D) float32 features on the CPU, D = config.hidden.

    The classifier's fc7 activations in eval mode (deterministic), `batch_size` clips at a time;
    its training mode is restored afterwards. Give them to `stochmotion.metrics.FrechetDistance(D)`.
    """
    motions = torch.as_tensor(motions)
    expected = (classifier.config.n_frames, classifier.n_joints, 3)
    if motions.ndim != 4 or tuple(motions.shape[1:]) != expected:
        raise ValueError(
            f"expected protocol positions (N, {', '.join(map(str, expected))}), got {tuple(motions.shape)}"
        )
    was_training = classifier.training
    classifier.eval()
    try:
        device = next(classifier.parameters()).device
        chunks = [classifier.features(chunk.to(device)).cpu() for chunk in motions.split(batch_size)]
    finally:
        classifier.train(was_training)
    return torch.cat(chunks) if chunks else torch.zeros(0, classifier.config.hidden)
