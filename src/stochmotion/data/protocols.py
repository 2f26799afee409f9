"""The standard test windows of the literature (SPEC 4.1, 4.2, 4.3).

Human3.6M (S5): per action a fresh ``RandomState(1234567890)`` draws 8 start
indices alternating subactions 1, 2, 1, 2, ... with ``randint(16, T_sub - 150)``;
the future starts 50 frames after each start. CMU: per action a fresh
``RandomState(1234567890)`` draws 8 starts with ``randint(0, n - 75)`` on the
test sequence; 50 observed, 25 predicted.

A window is identified by (action, subaction, start frame), with the start
frame the first frame of the 50-frame observation at 25 Hz, so the observed
frames are ``start .. start + 49`` and the future begins at ``start + 50``. A
model observing only ``t`` frames sees ``start + 50 - t .. start + 49``.
"""

from __future__ import annotations

import csv
import json
from dataclasses import asdict, dataclass
from pathlib import Path

import numpy as np

from stochmotion.data.prepare import PreparedRelease

PROTOCOL_SEED = 1234567890
N_WINDOWS = 8
PROTOCOL_OBSERVED = 50  # frames before the future starts
H36M_SUFFIX = 100  # frames kept free after the future start by the H3.6M draw (50 + 100 = 150)
CMU_PREDICTED = 25
EULER_HORIZONS_MS = (80, 160, 320, 400, 560, 1000)
EULER_HORIZON_FRAMES = (1, 3, 7, 9, 13, 24)  # 0-based predicted frames at 25 Hz


@dataclass(frozen=True)
class Window:
    """One test window: `start` is the first of the 50 protocol-observed frames (25 Hz)."""

    dataset: str
    sequence: str  # sequence key, e.g. "S5/walking_1"
    action: str
    subaction: int
    start: int

    @property
    def future_start(self) -> int:
        return self.start + PROTOCOL_OBSERVED

    @property
    def identifier(self) -> str:
        return f"{self.action}/{self.subaction}/{self.start}"

    def slice(self, frames: np.ndarray, n_observed: int, n_predicted: int) -> tuple[np.ndarray, np.ndarray]:
        """(n_observed, D) observed and (n_predicted, D) future rows of this window."""
        if n_observed > PROTOCOL_OBSERVED:
            raise ValueError(f"the protocol provides {PROTOCOL_OBSERVED} observed frames, asked for {n_observed}")
        future = self.future_start
        if future + n_predicted > len(frames):
            raise ValueError(
                f"window {self.identifier} of {self.sequence} has {len(frames) - future} future frames, "
                f"asked for {n_predicted}"
            )
        return frames[future - n_observed : future], frames[future : future + n_predicted]


def h36m_windows(release: PreparedRelease, subject: str = "S5") -> dict[str, list[Window]]:
    """SPEC 4.1 windows per action, for every action whose two subactions are present as test
    sequences (on a release prepared with another split, e.g. the position protocol's, S5 trains)."""
    windows = {}
    for action in release.actions:
        keys = [f"{subject}/{action}_{sub}" for sub in (1, 2)]
        if not all(key in release.infos and release.infos[key].split == "test" for key in keys):
            continue
        lengths = [len(release.frames(key)) for key in keys]
        rng = np.random.RandomState(PROTOCOL_SEED)
        action_windows = []
        for i in range(N_WINDOWS):
            sub = i % 2
            start = int(rng.randint(16, lengths[sub] - PROTOCOL_OBSERVED - H36M_SUFFIX))
            action_windows.append(Window("h36m", keys[sub], action, sub + 1, start))
        windows[action] = action_windows
    return windows


def cmu_windows(release: PreparedRelease) -> dict[str, list[Window]]:
    """SPEC 4.2 windows per action, for every action whose test sequence is present."""
    windows = {}
    for action in release.actions:
        key = f"test/{action}/{action}_1"
        if key not in release.infos:
            continue
        n = len(release.frames(key))
        rng = np.random.RandomState(PROTOCOL_SEED)
        windows[action] = [
            Window("cmu", key, action, 1, int(rng.randint(0, n - PROTOCOL_OBSERVED - CMU_PREDICTED)))
            for _ in range(N_WINDOWS)
        ]
    return windows


def standard_windows(release: PreparedRelease) -> dict[str, list[Window]]:
    """The standard Euler-error windows of the release (SPEC 4.1 or 4.2)."""
    if release.name == "h36m":
        return h36m_windows(release)
    if release.name == "cmu":
        return cmu_windows(release)
    raise ValueError(f"no standard test windows for {release.name!r}")


def export_windows(windows: dict[str, list[Window]], path: str | Path) -> Path:
    """Write the windows to `path` as CSV (by suffix ``.csv``) or JSON, with their identifiers."""
    path = Path(path)
    rows = [
        {**asdict(window), "future_start": window.future_start, "identifier": window.identifier}
        for action_windows in windows.values()
        for window in action_windows
    ]
    path.parent.mkdir(parents=True, exist_ok=True)
    if path.suffix == ".csv":
        with open(path, "w", newline="") as handle:
            writer = csv.DictWriter(handle, fieldnames=list(rows[0]))
            writer.writeheader()
            writer.writerows(rows)
    else:
        path.write_text(json.dumps(rows, indent=1))
    return path


def euler_window_arrays(
    release: PreparedRelease, windows: list[Window], n_predicted: int = CMU_PREDICTED
) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Stack windows for the Euler error: observed (W, 50, D), future (W, T, D), and the
    reference frames whose ground-truth std selects the evaluated columns: the future on
    Human3.6M (SPEC 4.1), the whole observed + future window on CMU (SPEC 4.2)."""
    observed, future = zip(*(w.slice(release.frames(w.sequence), PROTOCOL_OBSERVED, n_predicted) for w in windows))
    observed, future = np.stack(observed), np.stack(future)
    reference = np.concatenate([observed, future], axis=1) if release.name == "cmu" else future
    return observed, future, reference


def sweep_windows(release: PreparedRelease, n_predicted: int, stride: int, split: str = "test") -> list[Window]:
    """Windows every `stride` frames over all `split` sequences, in key order (SPEC 4.3).

    As for the standard windows, `start` is 50 frames before the future, so
    `Window.slice(frames, t, T)` serves any model observing t <= 50 frames.
    """
    if stride < 1:
        raise ValueError(f"stride must be >= 1, got {stride}")
    windows = []
    for info in sorted(release.sequences(split), key=lambda info: info.key):
        length = len(release.frames(info.key))
        last = length - PROTOCOL_OBSERVED - n_predicted
        windows += [
            Window(release.name, info.key, info.action, info.subaction, start) for start in range(0, last + 1, stride)
        ]
    return windows
