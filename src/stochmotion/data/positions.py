"""The data of the Human3.6M position protocol (SPEC 4.4): 17 joints at 50 Hz, 25 -> 100 frames.

The protocol of DLow, GSPS, BeLFusion and HumanMAC, with the rules of their public code
(literature/position_protocol.md), rebuilt on our data layer:

- **Positions.** Forward kinematics of the exponential-map release on the one Human3.6M
  skeleton of SPEC 2.1 (metres, root at the origin), then the 17 joints `JOINTS` of the 32,
  made relative to the root and the root dropped: (F, 16, 3), 48 values a frame
  (`protocol_positions`). Like the protocol's, they keep the body's orientation in the room.
  The release holds the root's rotation as a per-frame increment (columns 3-5: zero at frame
  0, then a median of 0.008 rad a frame), as it holds its translation, so the orientation is
  integrated along the sequence from the identity before frame 0 (`root_orientations`); the
  orientation at frame 0 is not in the release, so ours are the protocol's up to one rotation
  per sequence, which changes no distance within a sequence. The protocol reads the D3
  positions, on each subject's own skeleton; ours share one (`bone_lengths`), with y up.
- **Splits.** `SETTINGS`: train S1, S5, S6, S7, S8; test S9, S11; 50 Hz (``downsample=1``);
  S11 directions_2 used by neither split (`LEFT_OUT`); and of a sequence found in both splits
  the test copy goes (``duplicates="drop_test"``): on the circulating copies S11 sittingdown_2
  is S5's take, which is the genuine one (its length matches none of S11's two D3 takes).
  conf/data/h36m_positions.yaml holds the same settings for the data module, with a validation
  split the protocol does not have: the last 10 % of every training sequence.
- **Test windows.** Every 25th frame from 0 of each test sequence, ``range(0, n - 125, 25)``
  (`protocol_windows`); a window's `start` is its first observed frame (50 Hz).
- **Multimodal ground truth.** For each test window, the test windows whose last observed
  frame (the 48-vector) is within Euclidean distance 0.5 of its own, itself included
  (`multimodal_ground_truth`).
"""

from __future__ import annotations

import csv
from collections import Counter
from dataclasses import dataclass
from pathlib import Path

import numpy as np
import torch
from torch.utils.data import Dataset

from stochmotion.data.position_kinematics import JOINTS, kept_positions, protocol_positions, root_orientations
from stochmotion.data.prepare import PreparedRelease, PrepareSettings
from stochmotion.data.releases import release_layout
from stochmotion.data.root_rotation import relative_to
from stochmotion.geometry import expmap_to_rotmat
from stochmotion.metrics.displacement import MULTIMODAL_THRESHOLD
from stochmotion.skeleton import H36M_SKELETON, Skeleton

DATASET = "h36m_positions"  # the data module's name for this protocol
RELEASE = "h36m"  # the release it is built from

#: the protocol's tree over the 17 kept joints (`JOINTS`, indices of the 32-joint skeleton of
#: SPEC 2.1, root first): its shoulders, 11 and 14, re-attached to the thorax, 8
PARENTS = (-1, 0, 1, 2, 0, 4, 5, 0, 7, 8, 9, 8, 11, 12, 8, 14, 15)
#: the protocol's names of the 17 joints (VideoPose3D's)
NAMES = (
    "hip",
    "right hip",
    "right knee",
    "right foot",
    "left hip",
    "left knee",
    "left foot",
    "spine",
    "thorax",
    "neck/nose",
    "head",
    "left shoulder",
    "left elbow",
    "left wrist",
    "right shoulder",
    "right elbow",
    "right wrist",
)
N_VALUES = 3 * (len(JOINTS) - 1)  # 48 values a frame

N_OBSERVED = 25
N_PREDICTED = 100
WINDOW_STRIDE = 25
#: what a record of the protocol scores (`stochmotion.evaluation.positions`), and over which windows:
#: every one, and those whose multimodal set holds another too
METRICS = ("apd", "ade", "fde", "mmade", "mmfde", "cmd", "fid")
SUBSETS = ("all", "with_neighbours")
TRAIN_SUBJECTS = (1, 5, 6, 7, 8)
TEST_SUBJECTS = (9, 11)
#: corrupted in the D3 data, so the protocol has one S11 directions take: by its frame count the
#: release's directions_1
LEFT_OUT = ("S11/directions_2",)
SETTINGS = PrepareSettings(
    downsample=1,
    train_subjects=TRAIN_SUBJECTS,
    test_subjects=TEST_SUBJECTS,
    excluded_sequences=LEFT_OUT,
    duplicates="drop_test",
)


# ------------------------------------------------------------------------------ test windows
@dataclass(frozen=True)
class PositionWindow:
    """One test window: observed frames start .. start + 24, future the next 100 (50 Hz)."""

    subject: str  # "S9"
    sequence: str  # the release's file stem, "walking_1"
    start: int  # the first observed frame

    @property
    def key(self) -> str:
        """The release's sequence key, "S9/walking_1"."""
        return f"{self.subject}/{self.sequence}"

    @property
    def last_observed(self) -> int:
        return self.start + N_OBSERVED - 1

    @property
    def future_start(self) -> int:
        return self.start + N_OBSERVED


def _require_full_rate(release: PreparedRelease) -> None:
    if release.settings.downsample != 1:
        raise ValueError(
            f"{release.directory}: prepared at 1/{release.settings.downsample} of 50 Hz; the position "
            "protocol reads the release's 50 Hz (stochmotion.data.positions.SETTINGS)"
        )


def protocol_windows(release: PreparedRelease, stride: int = WINDOW_STRIDE) -> list[PositionWindow]:
    """Every test sequence's windows, starts ``range(0, n - 125, stride)``, S9 before S11, by file stem."""
    _require_full_rate(release)
    length = N_OBSERVED + N_PREDICTED
    infos = sorted(release.sequences("test"), key=lambda info: (int(info.subject[1:]), info.key))
    return [
        PositionWindow(info.subject, info.key.split("/")[1], start)
        for info in infos
        for start in range(0, len(release.frames(info.key)) - length, stride)
    ]


def window_counts(windows: list[PositionWindow]) -> dict[str, int]:
    """Windows per subject, in the windows' order."""
    return dict(Counter(window.subject for window in windows))


def absent_test_sequences(release: PreparedRelease) -> dict[str, str]:
    """Test sequences of the complete release that have no windows here, each with the reason."""
    layout, settings = release_layout(release.name), release.settings
    absent = {}
    for key in release.manifest["missing_files"]:
        info = layout.identify(f"{key}.txt")
        if info is not None and settings.split_of(info) == "test":
            absent[key] = "missing from the source"
    for entry in release.excluded_duplicates:
        if entry.get("split") == "test":
            absent[entry["key"]] = f"dropped from the test set: a copy of {entry['duplicate_of']}"
    return absent


def export_windows(windows: list[PositionWindow], path: str | Path) -> Path:
    """Write the windows to a CSV file with the columns subject, sequence, start."""
    path = Path(path)
    if path.suffix != ".csv":
        raise ValueError(f"{path}: the position protocol's windows are written as CSV; expected a .csv path")
    path.parent.mkdir(parents=True, exist_ok=True)
    with open(path, "w", newline="") as handle:
        writer = csv.writer(handle)
        writer.writerow(("subject", "sequence", "start"))
        writer.writerows((window.subject, window.sequence, window.start) for window in windows)
    return path


def sequence_positions(
    release: PreparedRelease, windows: list[PositionWindow], skeleton: Skeleton = H36M_SKELETON
) -> dict[str, np.ndarray]:
    """(F, 16, 3) float64 positions of every sequence the windows read, each computed once; give
    them to `window_positions` and `last_observed_poses` to compute them once for both."""
    _require_full_rate(release)
    keys = dict.fromkeys(window.key for window in windows)
    return {key: protocol_positions(release.frames(key), skeleton).numpy() for key in keys}


def last_observed_orientations(release: PreparedRelease, windows: list[PositionWindow]) -> torch.Tensor:
    """(W, 3, 3) float64 root orientation at each window's last observed frame: the `initial`
    that continues the window's positions into its (predicted) future (`protocol_positions`)."""
    _require_full_rate(release)
    keys = dict.fromkeys(window.key for window in windows)
    orientations = {
        key: root_orientations(expmap_to_rotmat(torch.from_numpy(release.frames(key)[:, 3:6]))) for key in keys
    }
    if not windows:
        return torch.zeros(0, 3, 3, dtype=torch.float64)
    return torch.stack([orientations[window.key][window.last_observed] for window in windows])


def window_positions(
    release: PreparedRelease,
    windows: list[PositionWindow],
    skeleton: Skeleton = H36M_SKELETON,
    sequences: dict[str, np.ndarray] | None = None,
) -> np.ndarray:
    """(W, 125, 16, 3) float32: each window's observed then future positions (from `sequences`,
    `sequence_positions`' output, when given)."""
    positions = sequences if sequences is not None else sequence_positions(release, windows, skeleton)
    stop = N_OBSERVED + N_PREDICTED
    out = np.empty((len(windows), stop, len(JOINTS) - 1, 3), dtype=np.float32)
    for i, window in enumerate(windows):
        out[i] = positions[window.key][window.start : window.start + stop]
    return out


def last_observed_poses(
    release: PreparedRelease,
    windows: list[PositionWindow],
    skeleton: Skeleton = H36M_SKELETON,
    sequences: dict[str, np.ndarray] | None = None,
) -> np.ndarray:
    """(W, 48) float64: each window's last observed frame, the protocol's flat vector (from
    `sequences` when given)."""
    positions = sequences if sequences is not None else sequence_positions(release, windows, skeleton)
    poses = [positions[window.key][window.last_observed].reshape(N_VALUES) for window in windows]
    return np.stack(poses) if poses else np.zeros((0, N_VALUES))


class PositionTestSet(Dataset):
    """The test windows in the backbone's representation: item i is window i's quaternions.

    `sequences`: key -> (F, J, 4) quaternions at 50 Hz. A model observing t <= 25 frames
    sees the last t of the window's 25. `relative_root`: joint 0 of `sequences` is the root's
    orientation, made relative to each window's last observed frame's
    (`stochmotion.data.root_rotation`).
    """

    def __init__(
        self,
        sequences: dict[str, torch.Tensor],
        windows: list[PositionWindow],
        n_observed: int,
        actions: tuple[str, ...],
        relative_root: bool = False,
    ):
        if not 0 < n_observed <= N_OBSERVED:
            raise ValueError(f"the protocol provides {N_OBSERVED} observed frames, asked for {n_observed}")
        self.sequences, self.windows, self.n_observed = sequences, windows, n_observed
        self.relative_root = relative_root
        self.action_index = {name: i for i, name in enumerate(actions)}

    def __len__(self) -> int:
        return len(self.windows)

    def __getitem__(self, index: int) -> dict[str, torch.Tensor]:
        window = self.windows[index]
        future = window.future_start
        quat = self.sequences[window.key][future - self.n_observed : future + N_PREDICTED]
        if self.relative_root:
            quat = relative_to(quat, self.n_observed - 1)
        return {
            "observed": quat[: self.n_observed],  # (t, J, 4)
            "future": quat[self.n_observed :],  # (100, J, 4)
            "action": torch.tensor(self.action_index[window.sequence.rsplit("_", 1)[0]]),
            "window": torch.tensor(index),
        }


# ------------------------------------------------------------------------- multimodal futures
@dataclass(frozen=True)
class MultimodalGroundTruth:
    """Per test window, the indices of the windows whose last observed pose is within `threshold`."""

    threshold: float
    sets: tuple[np.ndarray, ...]  # (W,) sorted int64 index arrays, each holding its own window

    @property
    def sizes(self) -> np.ndarray:
        return np.array([len(members) for members in self.sets], dtype=np.int64)

    @property
    def n_alone(self) -> int:
        """Windows whose set holds only themselves: kept by HumanMAC and BeLFusion, skipped by GSPS."""
        return int((self.sizes == 1).sum())

    @property
    def n_with_neighbours(self) -> int:
        """The windows GSPS's evaluation script scores."""
        return len(self.sets) - self.n_alone


def multimodal_ground_truth(
    last_poses: np.ndarray, threshold: float = MULTIMODAL_THRESHOLD, chunk: int = 1024
) -> MultimodalGroundTruth:
    """The windows within `threshold` (Euclidean, strictly less) of each window's last observed pose.

    last_poses: (W, 48) the windows' last observed frames (`last_observed_poses`).
    """
    poses = torch.as_tensor(np.asarray(last_poses, dtype=np.float64))
    assert poses.ndim == 2, f"expected (W, D) poses, got {tuple(poses.shape)}"
    sets: list[np.ndarray] = []
    for part in poses.split(chunk):
        # Without the matrix-product shortcut: exact differences, so d(a, b) == d(b, a).
        distance = torch.cdist(part, poses, compute_mode="donot_use_mm_for_euclid_dist")  # (chunk, W)
        sets += [np.flatnonzero(row) for row in (distance < threshold).numpy()]
    return MultimodalGroundTruth(float(threshold), tuple(sets))


# ------------------------------------------------------------------------------ bone lengths
@dataclass(frozen=True)
class Bone:
    """The bone from a kept joint's protocol parent to it, in metres."""

    joint: int  # index among the 17
    name: str
    parent: int  # index among the 17
    rest: float  # at the rest pose (every rotation the identity)
    low: float | None = None  # over the frames measured, when any
    high: float | None = None


def bone_lengths(skeleton: Skeleton = H36M_SKELETON, sequences: list[np.ndarray] | None = None) -> list[Bone]:
    """The 16 bones of the 17-joint tree, at rest and (given release rows (F, 99)) their range over frames.

    On one skeleton a bone's length changes only where it spans a joint the protocol drops
    (the spine, over joint 11), by at most that joint's 0.1 mm offset.
    """
    rest = kept_positions(torch.zeros(1, 3 + 3 * skeleton.n_joints, dtype=torch.float64), skeleton)
    # The root's orientation moves no bone: each frame read as it stands, without integrating.
    measured = [_lengths(kept_positions(rows, skeleton, root="relative")) for rows in sequences or []]
    low = torch.cat(measured).amin(0) if measured else None
    high = torch.cat(measured).amax(0) if measured else None
    lengths = _lengths(rest)[0]
    return [
        Bone(
            joint,
            NAMES[joint],
            PARENTS[joint],
            float(lengths[joint - 1]),
            None if low is None else float(low[joint - 1]),
            None if high is None else float(high[joint - 1]),
        )
        for joint in range(1, len(JOINTS))
    ]


def _lengths(kept: torch.Tensor) -> torch.Tensor:
    """(F, 17, 3) -> (F, 16) distance of each non-root joint to its protocol parent."""
    parents = torch.tensor(PARENTS[1:])
    return torch.linalg.vector_norm(kept[:, 1:] - kept[:, parents], dim=-1)


def bone_length_table(bones: list[Bone]) -> str:
    """A Markdown table of `bone_lengths`, in millimetres."""
    measured = bones[0].low is not None
    head = "| joint | name | parent | length at rest (mm) |" + (" min (mm) | max (mm) |" if measured else "")
    rule = "| --- | --- | --- | --- |" + (" --- | --- |" if measured else "")
    rows = []
    for bone in bones:
        row = f"| {bone.joint} | {bone.name} | {bone.parent} ({NAMES[bone.parent]}) | {1000 * bone.rest:.2f} |"
        if bone.low is not None and bone.high is not None:
            row += f" {1000 * bone.low:.2f} | {1000 * bone.high:.2f} |"
        rows.append(row)
    return "\n".join([head, rule, *rows]) + "\n"
