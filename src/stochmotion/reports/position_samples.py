"""The samples figure of the Human3.6M position protocol (SPEC 4.4), from position_samples.npz files.

Each evaluated run of the protocol saves `position_samples.npz` beside its record: `observed`
(n, 25, 16, 3), `truth` (n, 100, 16, 3), `samples` (n, K, 100, 16, 3), all float32 metres
relative to the root (dropped), in the room's orientation with y up, and `windows` (n,) str, e.g.
"S9/walking_1@1200". `read_samples` reads and checks one file; `draw_position_samples` draws one
row per method for one shared test window (the first window of the first file; every file must
hold the same windows): the observed poses faded, then at a few predicted frames the true pose in
black and the first S of the method's K samples in colours, projected on the x-y plane.
"""

from __future__ import annotations

import zipfile
from collections.abc import Sequence
from pathlib import Path

import matplotlib
import numpy as np
from matplotlib.collections import LineCollection
from matplotlib.figure import Figure

from stochmotion.data import positions
from stochmotion.reports.figures import Drawing, draw_pose, save, wrap

ARRAYS = ("observed", "truth", "samples", "windows")
N_JOINTS = len(positions.PARENTS) - 1  # 16: the root is dropped
FPS = 50
#: the protocol's tree, drawn with sides from the joints' names (-1 right, 1 left, 0 centre)
DRAWING = Drawing(
    bones=tuple((j, p) for j, p in enumerate(positions.PARENTS) if p >= 0),
    sides=tuple(
        -1 if positions.NAMES[j].startswith("right") else 1 if positions.NAMES[j].startswith("left") else 0
        for j, p in enumerate(positions.PARENTS)
        if p >= 0
    ),
)


def read_samples(path: Path | str) -> dict:
    """The four arrays of one position_samples.npz, checked; a ValueError naming the file otherwise."""
    path = Path(path)
    try:
        with np.load(path, allow_pickle=False) as data:
            files = list(data.files)
            arrays = {name: data[name] for name in ARRAYS if name in files}
    except (OSError, EOFError, ValueError, zipfile.BadZipFile) as error:  # ValueError: e.g. a pickled array
        raise ValueError(f"{path}: cannot read it as a position_samples.npz: {error}") from error
    missing = [name for name in ARRAYS if name not in arrays]
    if missing:
        raise ValueError(f"{path}: missing array(s) {', '.join(missing)} (it has {', '.join(files) or 'none'})")
    n = len(arrays["windows"])
    pose = (N_JOINTS, 3)
    expected = {
        "observed": (n, positions.N_OBSERVED, *pose),
        "truth": (n, positions.N_PREDICTED, *pose),
        "samples": (n, None, positions.N_PREDICTED, *pose),
        "windows": (n,),
    }
    for name, shape in expected.items():
        actual = arrays[name].shape
        if len(actual) != len(shape) or any(e is not None and a != e for a, e in zip(actual, shape)):
            wanted = "(" + ", ".join("K" if e is None else str(e) for e in shape) + ")"
            raise ValueError(f"{path}: `{name}` has shape {actual}, expected {wanted} (n = {n} windows)")
    if n == 0 or arrays["samples"].shape[1] == 0:
        raise ValueError(f"{path}: no windows or no samples (samples {arrays['samples'].shape})")
    if arrays["windows"].dtype.kind not in "US":
        raise ValueError(f"{path}: `windows` must hold strings, not {arrays['windows'].dtype}")
    arrays["windows"] = arrays["windows"].astype(str)
    return arrays


def with_root(poses: np.ndarray) -> np.ndarray:
    """(..., 16, 3) -> (..., 17, 3): the root, joint 0, back at the origin."""
    return np.concatenate([np.zeros((*poses.shape[:-2], 1, 3), poses.dtype), poses], axis=-2)


def sticks(ax, pose: np.ndarray, dx: float, colour, linewidth: float = 1.0, alpha: float = 1.0) -> None:
    """One pose (17, 2) in one colour, shifted right by dx."""
    segments = [[(pose[j, 0] + dx, pose[j, 1]), (pose[p, 0] + dx, pose[p, 1])] for j, p in DRAWING.bones]
    ax.add_collection(LineCollection(segments, colors=[colour], linewidths=linewidth, alpha=alpha, capstyle="round"))


def draw_position_samples(
    entries: list[tuple[str, Path]],
    out: Path,
    frames: Sequence[int] = (20, 50, 100),
    n_samples: int = 5,
    n_observed: int = 5,
) -> Path:
    """One row per (label, position_samples.npz): window 0 of the first file at `frames` predicted frames."""
    if not entries:
        raise ValueError("draw_position_samples: no (label, path) entries to draw")
    if any(not 1 <= f <= positions.N_PREDICTED for f in frames):
        raise ValueError(f"frames {tuple(frames)} must lie in 1..{positions.N_PREDICTED}")
    rows = [(label, Path(path), read_samples(path)) for label, path in entries]
    first_path, windows = rows[0][1], list(rows[0][2]["windows"])
    for _, path, data in rows[1:]:
        if list(data["windows"]) != windows:
            differs = next((i for i, (a, b) in enumerate(zip(data["windows"], windows)) if a != b), None)
            where = (
                f"window {differs}: {data['windows'][differs]!r} vs {windows[differs]!r}" if differs is not None else ""
            )
            raise ValueError(
                f"{path}: its windows differ from those of {first_path} "
                f"({len(data['windows'])} vs {len(windows)} windows{'; ' + where if where else ''})"
            )
    window = windows[0]
    observed = with_root(rows[0][2]["observed"][0])[..., :2]  # (25, 17, 2): the x-y plane, y up
    truth = with_root(rows[0][2]["truth"][0])[..., :2]
    shown = [with_root(data["samples"][0, :n_samples])[..., :2] for _, _, data in rows]  # (S, 100, 17, 2) each
    ks = [data["samples"].shape[1] for _, _, data in rows]

    poses = np.concatenate([observed, truth, *(s.reshape(-1, *truth.shape[1:]) for s in shown)])
    spacing = float(np.ptp(poses[..., 0]) + 0.3)  # metres between consecutive time steps
    low, high = float(poses[..., 1].min()) - 0.1, float(poses[..., 1].max()) + 0.25
    palette = matplotlib.colormaps["tab10"]
    columns = ["observed", *(f"+{f / FPS:g} s ({f})" for f in frames)]
    width = (len(frames) + 1) * spacing
    fig = Figure(figsize=(max(6.0, 1.6 * width / (high - low) * 1.8 + 1.5), 1.8 * len(rows) + 0.9))
    for r, ((label, _, _), samples, k) in enumerate(zip(rows, shown, ks)):
        ax = fig.add_subplot(len(rows), 1, r + 1)
        chosen = np.linspace(0, len(observed) - 1, min(n_observed, len(observed))).round().astype(int)
        for i, t in enumerate(chosen):  # older poses fainter
            draw_pose(ax, DRAWING, observed[t], alpha=0.25 + 0.6 * (i + 1) / len(chosen), faded=True)
        for c, frame in enumerate(frames):
            dx = (c + 1) * spacing
            for s, sample in enumerate(samples):
                sticks(ax, sample[frame - 1], dx, palette(s % 10), linewidth=1.0, alpha=0.8)
            sticks(ax, truth[frame - 1], dx, "black", linewidth=1.8)
        if r == 0:
            for c, text in enumerate(columns):
                ax.text(c * spacing, high, text, ha="center", va="bottom", fontsize=8)
        ax.set_xlim(-spacing / 2, width - spacing / 2)
        ax.set_ylim(low, high)
        ax.set_aspect("equal")
        ax.set_xticks([])
        ax.set_yticks([])
        ax.set_ylabel(f"{label}\n{len(samples)} of {k} samples", fontsize=8)
        for spine in ax.spines.values():
            spine.set_visible(False)
    pairs = [(len(samples), k) for samples, k in zip(shown, ks)]
    if len(set(pairs)) == 1:
        counts = f"{pairs[0][0]} samples of {pairs[0][1]}"
    else:
        counts = "samples shown of K, by row: " + ", ".join(f"{s} of {k}" for s, k in pairs)
    fig.suptitle(f"Human3.6M positions, window {window}: {counts}", fontsize=9)
    fig.text(
        0.5,
        0.0,
        wrap(
            f"Observed poses (25 frames at {FPS} Hz) faded grey, then at each predicted frame the true pose in black "
            "and the samples in colours; root-relative positions on the x-y plane (y up), each time step shifted "
            f"along x. The first of the {len(windows)} test windows the files share.",
            120,
        ),
        ha="center",
        va="top",
        fontsize=7,
    )
    return save(fig, out)
