"""One LightningDataModule for Human3.6M, CMU Mocap and the synthetic default (SPEC 2, 3.1).

Every dataset is reduced to the same thing: lists of sequences of per-joint unit
quaternions (F, J, 4), sign-continuous along time, at 25 Hz (``downsample``; the
position protocol, ``h36m_positions``, at the release's 50 Hz). Training draws
random windows of ``n_observed + n_predicted`` frames (fresh every epoch);
validation uses a fixed, evenly spread set of windows.

Validation split. The synthetic data has its own validation sequences. On the
real releases the validation windows come either from whole subjects
(``val_subjects``, Human3.6M only, e.g. ``[11]``) or, by default, from the last
``val_fraction`` of every training sequence, which never overlaps the frames
training windows are drawn from. The test subject (S5) and the CMU test files
are never used by this module's training or validation loaders.

Position protocol (SPEC 4.4, `stochmotion.data.positions`). ``h36m_positions``
reads the Human3.6M release with the protocol's splits and preparation
(``downsample``, ``train_subjects``, ``test_subjects``, ``excluded_sequences``,
``duplicates``: `PrepareSettings`; conf/data/h36m_positions.yaml), and its test
windows come from `test_windows()` and `test_dataloader()`. ``root_rotation`` says what the
quaternion of joint 0 holds (`stochmotion.data.root_rotation`): the release's per-frame root
increment (``increments``, every dataset) or, on the position protocol's data only, each frame's
root orientation relative to its window's last observed frame (``relative``, its default in
conf/data/h36m_positions.yaml), in training, validation and test windows alike.

Odd-frame augmentation (``odd_frame_augmentation``) adds the odd-frame copy of
every training sequence (frames 1, 3, 5, ... of the 50 Hz release).

Several ranks (DDP). ``batch_size`` and ``windows_per_epoch`` are global: with N
ranks, rank r trains on positions r, r + N, r + 2N, ... of the epoch's one
seeded draw (``batch_size / N`` windows per step, as many steps per epoch as one
process takes) and validates windows r, r + N, ... of the validation set. The
module shards itself, so Lightning's sampler replacement stays off
(``trainer.use_distributed_sampler=false``, conf/trainer/ddp.yaml).
"""

from __future__ import annotations

import logging
from dataclasses import dataclass
from typing import Any

import lightning as L
import numpy as np
import torch
from torch.utils.data import DataLoader, Dataset, Sampler

from stochmotion.data import positions, synthetic
from stochmotion.data.constants import ConstantRotations, constant_columns, constant_rotations
from stochmotion.data.prepare import PreparedRelease, PrepareSettings, load_release
from stochmotion.data.root_rotation import absolute_root, check_root_rotation, relative_to
from stochmotion.data.synthetic import SyntheticMotion
from stochmotion.geometry import quat_sign_continuity, release_to_quat
from stochmotion.project import default_cache_dir
from stochmotion.skeleton import Skeleton, skeleton_for

log = logging.getLogger(__name__)

DATASETS = ("synthetic", "h36m", "cmu", positions.DATASET)
# The release each real dataset reads.
RELEASE_OF = {"h36m": "h36m", "cmu": "cmu", positions.DATASET: positions.RELEASE}


def release_rows_to_quat(frames: np.ndarray) -> torch.Tensor:
    """(..., F, 3 + 3J) release rows -> (..., F, J, 4) float32 unit quaternions, sign-continuous in time."""
    quat = release_to_quat(torch.from_numpy(np.ascontiguousarray(frames, dtype=np.float64)))
    return quat_sign_continuity(quat, dim=-3).float()


def spread_indices(n_available: int, n: int) -> np.ndarray:
    """`n` evenly spread indices of 0..n_available-1 (all of them if n >= n_available), sorted.

    The one way held-out windows are picked without a seed: validation, the test conditions
    of evaluation and of the training curves, the evaluators' held-out clips.
    """
    return np.unique(np.linspace(0, n_available - 1, min(n, n_available)).round().astype(np.int64))


@dataclass
class MotionSequence:
    """One sequence of the model's representation with where it came from."""

    key: str
    action: int  # index into the data module's `actions`
    quat: torch.Tensor  # (F, J, 4)
    mode: int = -1  # synthetic data only: the true continuation mode


class WindowDataset(Dataset):
    """Windows of `length` frames: item i is the i-th valid start over all sequences, in order."""

    def __init__(self, sequences: list[MotionSequence], n_observed: int, n_predicted: int, relative_root: bool = False):
        """`relative_root`: the sequences' joint 0 is the root's orientation, and each window's is
        made relative to its last observed frame's (`stochmotion.data.root_rotation`)."""
        self.n_observed, self.length = n_observed, n_observed + n_predicted
        self.relative_root = relative_root
        self.sequences = [s for s in sequences if len(s.quat) >= self.length]
        if not self.sequences:
            raise ValueError(f"no sequence is long enough for windows of {self.length} frames")
        starts = np.array([len(s.quat) - self.length + 1 for s in self.sequences])
        self._cumulative = np.concatenate([[0], np.cumsum(starts)])

    def __len__(self) -> int:
        return int(self._cumulative[-1])

    def locate(self, index: int) -> tuple[int, int]:
        """(sequence index, start frame) of window `index`."""
        sequence = int(np.searchsorted(self._cumulative, index, side="right") - 1)
        return sequence, int(index - self._cumulative[sequence])

    def __getitem__(self, index: int) -> dict[str, torch.Tensor]:
        sequence, start = self.locate(index)
        seq = self.sequences[sequence]
        window = seq.quat[start : start + self.length]  # (t + T, J, 4)
        if self.relative_root:
            window = relative_to(window, self.n_observed - 1)
        return {
            "observed": window[: self.n_observed],  # (t, J, 4)
            "future": window[self.n_observed :],  # (T, J, 4)
            "action": torch.tensor(seq.action),
            "mode": torch.tensor(seq.mode),
            "sequence": torch.tensor(sequence),
            "start": torch.tensor(start),
        }


class RandomWindowSampler(Sampler[int]):
    """`num_samples` window indices drawn uniformly with replacement, new ones every epoch.

    Deterministic given (seed, epoch); Lightning calls `set_epoch` before each epoch.
    With `num_replicas` ranks, rank `rank` takes positions rank, rank + N, ... of the
    one draw, num_samples // N of them on every rank (so every rank takes as many steps).
    """

    def __init__(self, n_windows: int, num_samples: int, seed: int, rank: int = 0, num_replicas: int = 1):
        if not 0 <= rank < num_replicas:
            raise ValueError(f"rank {rank} of {num_replicas}")
        self.n_windows, self.num_samples, self.seed, self.epoch = n_windows, num_samples, seed, 0
        self.rank, self.num_replicas = rank, num_replicas

    def set_epoch(self, epoch: int) -> None:
        self.epoch = epoch

    def __len__(self) -> int:
        return self.num_samples // self.num_replicas

    def __iter__(self):
        generator = torch.Generator().manual_seed(self.seed * 100_003 + self.epoch)
        draw = torch.randint(self.n_windows, (self.num_samples,), generator=generator)
        yield from draw[self.rank : len(self) * self.num_replicas : self.num_replicas].tolist()


class MotionDataModule(L.LightningDataModule):
    """Training and validation windows of one dataset; see the module docstring.

    After `setup()`: `skeleton`, `n_joints`, `actions`, `release` (the prepared
    real release, or None on synthetic data), `synthetic_test` (the synthetic
    test set, or None on real data) and `constants` (the rotations that are
    constant in the training data, `stochmotion.data.constants`: from the
    release's manifest, or measured the same way on the synthetic training rows).
    """

    def __init__(
        self,
        dataset: str = "synthetic",
        source: str | None = None,
        cache_dir: str | None = None,
        n_observed: int = 16,
        n_predicted: int = 60,
        batch_size: int = 64,
        windows_per_epoch: int = 3200,
        val_windows: int = 640,
        odd_frame_augmentation: bool = False,
        val_fraction: float = 0.1,
        val_subjects: list[int] | None = None,
        num_workers: int = 0,
        seed: int = 0,
        sha256: str | None = None,
        synthetic: dict | None = None,
        downsample: int = 2,
        train_subjects: list[int] | None = None,
        test_subjects: list[int] | None = None,
        excluded_sequences: list[str] | None = None,
        duplicates: str = "drop_train",
        root_rotation: str = "increments",
    ):
        super().__init__()
        if dataset not in DATASETS:
            raise ValueError(f"data.dataset={dataset!r}; expected one of {DATASETS}")
        if dataset != "synthetic" and not source:
            raise ValueError(
                f"data.source is not set for {dataset}: give the release's zip, its unpacked folder or a URL, "
                f"e.g. data.source=/path/to/{'cmu_mocap.zip' if dataset == 'cmu' else 'h3.6m.zip'}"
            )
        if val_subjects and RELEASE_OF.get(dataset) != "h36m":
            raise ValueError("data.val_subjects applies to Human3.6M only; use data.val_fraction")
        check_root_rotation(root_rotation, dataset, positions.DATASET)
        if not 0.0 < val_fraction < 1.0:
            raise ValueError(f"data.val_fraction={val_fraction}; expected a fraction strictly between 0 and 1")
        # Plain containers (Hydra may pass DictConfig / ListConfig), so checkpoints load weights-only.
        synthetic = dict(synthetic or {})
        val_subjects = [int(subject) for subject in (val_subjects or [])]
        train_subjects = None if train_subjects is None else [int(subject) for subject in train_subjects]
        test_subjects = None if test_subjects is None else [int(subject) for subject in test_subjects]
        excluded_sequences = [str(key) for key in (excluded_sequences or [])]
        self.settings = PrepareSettings(
            downsample=downsample,
            train_subjects=None if train_subjects is None else tuple(train_subjects),
            test_subjects=None if test_subjects is None else tuple(test_subjects),
            excluded_sequences=tuple(excluded_sequences),
            duplicates=duplicates,
        )
        if dataset == "synthetic" and self.settings != PrepareSettings():
            raise ValueError(
                "data.downsample, train_subjects, test_subjects, excluded_sequences and duplicates "
                "apply to the real releases, not to the synthetic data"
            )
        if odd_frame_augmentation and downsample != 2:
            raise ValueError(
                f"data.odd_frame_augmentation adds the odd frames of a 2x downsampling; data.downsample={downsample}"
            )
        self.save_hyperparameters(logger=False)
        self.dataset, self.source, self.sha256 = dataset, source, sha256
        self.cache_dir = cache_dir or default_cache_dir()  # `stochmotion.project`
        self.n_observed, self.n_predicted = n_observed, n_predicted
        self.batch_size, self.num_workers, self.seed = batch_size, num_workers, seed
        self.windows_per_epoch, self.val_windows = windows_per_epoch, val_windows
        self.odd_frame_augmentation, self.val_fraction = odd_frame_augmentation, val_fraction
        self.root_rotation = root_rotation
        self.val_subjects = [f"S{s}" for s in val_subjects]
        self.synthetic_options = synthetic
        self.skeleton: Skeleton = skeleton_for(dataset)
        self.n_joints = self.skeleton.n_joints
        self.actions: tuple[str, ...] = ()
        self.release: PreparedRelease | None = None
        self.synthetic_test: SyntheticMotion | None = None
        self.constants: ConstantRotations | None = None
        self.train_set: WindowDataset | None = None
        self.val_set: WindowDataset | None = None

    # ------------------------------------------------------------------ loading
    def prepare_data(self) -> None:
        if self.dataset != "synthetic":
            assert self.source is not None, "a release's source is checked in __init__"
            load_release(RELEASE_OF[self.dataset], self.source, self.cache_dir, self.settings, sha256=self.sha256)

    def load_release(self) -> PreparedRelease:
        if self.release is None:
            assert self.source is not None, "a release's source is checked in __init__"
            self.release = load_release(
                RELEASE_OF[self.dataset], self.source, self.cache_dir, self.settings, sha256=self.sha256
            )
        return self.release

    def setup(self, stage: str | None = None) -> None:
        if self.train_set is not None:
            return
        if self.dataset == "synthetic":
            train, val = self._synthetic_sequences()
        else:
            train, val = self._release_sequences(self.load_release())
        relative = self.root_rotation == "relative"
        self.train_set = WindowDataset(train, self.n_observed, self.n_predicted, relative)
        self.val_set = WindowDataset(val, self.n_observed, self.n_predicted, relative)
        log.info(
            "%s: %d training windows in %d sequences, %d validation windows available",
            self.dataset,
            len(self.train_set),
            len(self.train_set.sequences),
            len(self.val_set),
        )

    def _synthetic_sequences(self) -> tuple[list[MotionSequence], list[MotionSequence]]:
        options: dict[str, Any] = {"n_train": 4000, "n_val": 500, "n_test": 500, "noise_std": 0.01, "seed": 0}
        options.update(self.synthetic_options)
        self.actions = ("synthetic",)

        def make(n: int, seed: int) -> synthetic.SyntheticMotion:
            return synthetic.generate(n, self.n_observed, self.n_predicted, seed=seed, noise_std=options["noise_std"])

        # Three disjoint seeds: the splits share the generator but no sequence.
        seed = int(options["seed"])
        splits = [make(options["n_train"], 3 * seed), make(options["n_val"], 3 * seed + 1)]
        self.synthetic_test = make(options["n_test"], 3 * seed + 2)
        rows = splits[0].frames
        columns = constant_columns(rows, PrepareSettings.constant_threshold)
        self.constants = constant_rotations(columns, rows.reshape(-1, rows.shape[-1]).mean(axis=0))
        train, val = (
            [
                MotionSequence(f"synthetic/{name}/{i}", 0, quat, int(mode))
                for i, (quat, mode) in enumerate(zip(release_rows_to_quat(split.frames), split.modes))
            ]
            for name, split in zip(("train", "val"), splits)
        )
        return train, val

    def _release_sequences(self, release: PreparedRelease) -> tuple[list[MotionSequence], list[MotionSequence]]:
        self.actions = release.actions
        self.constants = constant_rotations(release.constant_columns, release.mean)
        action_index = {name: i for i, name in enumerate(self.actions)}
        phases = (0, 1) if self.odd_frame_augmentation else (0,)
        train, val = [], []
        for info in release.sequences("train"):
            action = action_index[info.action]
            if info.subject in self.val_subjects:
                val.append(MotionSequence(info.key, action, self._quat(release.frames(info.key))))
                continue
            for phase in phases:
                quat = self._quat(release.frames(info.key, phase))
                name = info.key if phase == 0 else f"{info.key}@odd"
                if self.val_subjects:
                    train.append(MotionSequence(name, action, quat))
                    continue
                split = len(quat) - int(round(self.val_fraction * len(quat)))
                train.append(MotionSequence(name, action, quat[:split]))
                if phase == 0:
                    val.append(MotionSequence(f"{info.key}@tail", action, quat[split:]))
        return train, val

    def _quat(self, rows: np.ndarray) -> torch.Tensor:
        """A release sequence's rows -> the module's quaternions: joint 0 the root's increment, or
        with `root_rotation="relative"` its orientation (each window makes it relative)."""
        quat = release_rows_to_quat(rows)
        return absolute_root(quat, rows) if self.root_rotation == "relative" else quat

    # -------------------------------------------------------------- dataloaders
    def train_dataloader(self) -> DataLoader:
        assert self.train_set is not None, "setup() runs first"
        rank, ranks = self.rank_and_world()
        sampler = RandomWindowSampler(len(self.train_set), self.windows_per_epoch, self.seed, rank, ranks)
        return self._loader(self.train_set, sampler=sampler, drop_last=True)

    def rank_and_world(self) -> tuple[int, int]:
        """(global rank, number of ranks) of the trainer this module serves; (0, 1) outside one."""
        trainer = self.trainer
        return (trainer.global_rank, trainer.world_size) if trainer is not None else (0, 1)

    def per_rank_batch_size(self) -> int:
        """`batch_size` is the global batch: each of the trainer's N ranks takes batch_size / N windows."""
        ranks = self.rank_and_world()[1]
        if self.batch_size % ranks:
            raise ValueError(
                f"data.batch_size={self.batch_size} is the global batch, shared by the {ranks} ranks: "
                f"choose a multiple of {ranks}"
            )
        return self.batch_size // ranks

    def val_dataloader(self) -> DataLoader:
        assert self.val_set is not None, "setup() runs first"
        n = min(self.val_windows, len(self.val_set))
        indices = spread_indices(len(self.val_set), n).tolist()
        rank, ranks = self.rank_and_world()
        indices = indices[rank::ranks]
        return self._loader(torch.utils.data.Subset(self.val_set, indices))

    def test_windows(self) -> list[positions.PositionWindow]:
        """The position protocol's test windows (SPEC 4.4), every 25 frames of S9 and S11 at 50 Hz."""
        if self.dataset != positions.DATASET:
            raise ValueError(
                f"data.dataset={self.dataset}: its test windows are the standard ones (stochmotion.data.protocols); "
                f"per-window test batches are the position protocol's ({positions.DATASET})"
            )
        return positions.protocol_windows(self.load_release())

    def test_dataloader(self) -> DataLoader:
        """Batches of `test_windows()` in order: observed (B, t, J, 4), future (B, 100, J, 4), action, window."""
        windows, release = self.test_windows(), self.load_release()
        quat = {key: self._quat(release.frames(key)) for key in dict.fromkeys(w.key for w in windows)}
        relative = self.root_rotation == "relative"
        test_set = positions.PositionTestSet(quat, windows, self.n_observed, release.actions, relative)
        return self._loader(test_set)

    def _loader(self, dataset: Dataset, **kwargs) -> DataLoader:
        return DataLoader(
            dataset,
            batch_size=self.per_rank_batch_size(),
            num_workers=self.num_workers,
            persistent_workers=self.num_workers > 0,
            # Its own generator, so that building the loader's iterator (worker seeds) leaves
            # the global torch stream, which training draws noise from, untouched.
            generator=torch.Generator().manual_seed(self.seed),
            **kwargs,
        )
