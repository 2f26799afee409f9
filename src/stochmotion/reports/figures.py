"""Figures 4-6 and the animated samples, from samples.npz and curves.csv (matplotlib, no display).

- `fig4_samples`: the ground truth and six samples of one condition as skeleton strips (Fig. 4):
  the last observed pose, then every `stride`-th predicted frame, one row per sequence.
- `samples_gif`: the K samples of one condition (up to `max_panels`) beside the ground truth,
  animated over the observed and predicted frames.
- `fig5_latent_diversity`: latent diversity over training iterations, mean +- std over the
  conditions (Fig. 5).
- `fig6_diversity_quality`: diversity over training, quality over training, and quality against
  diversity (Fig. 6).

The methods a figure draws by default, their labels and colours are those of conf/
(`report:` in conf/conditioning/*.yaml, read by stochmotion.methods).

Skeletons are drawn from positions in metres (y up, the person facing +z) in a three-quarter
view; bones left of the body's midline are blue, right red, central grey. With several seeds,
curves are averaged step by step over seeds (the band is then the mean of the per-seed stds).
Every function draws what it has and writes the reason for anything it lacks onto the figure
(e.g. a method without curves), and returns those reasons, so a missing input never crashes a
report nor leaves an empty axis unexplained.
"""

from __future__ import annotations

import io
import math
from collections.abc import Sequence
from dataclasses import dataclass
from pathlib import Path

import numpy as np
import pandas as pd
from matplotlib.figure import Figure

from stochmotion import methods
from stochmotion.methods import label
from stochmotion.skeleton import skeleton_for

VIEW_DEGREES = 35.0  # rotation about the vertical axis: a three-quarter view
SIDE_COLOURS = {-1: "#c0392b", 0: "#555555", 1: "#2c6fbb"}
NO_CURVES = (
    "no run has a curves.csv (train with 'callbacks=[default,training_curves]' "
    "or run python -m stochmotion.evaluation.curves RUN)"
)


def save(fig: Figure, path: Path, dpi: int = 110) -> Path:
    path.parent.mkdir(parents=True, exist_ok=True)
    fig.savefig(path, dpi=dpi, bbox_inches="tight")
    return path


def placeholder(path: Path, title: str, reasons: Sequence[str]) -> Path:
    """A figure that says what it would show and why it cannot."""
    fig = Figure(figsize=(7, 2.5))
    ax = fig.add_subplot()
    ax.axis("off")
    ax.set_title(title)
    ax.text(0.0, 0.9, "\n".join(wrap(r) for r in reasons), va="top", ha="left", fontsize=9, transform=ax.transAxes)
    return save(fig, path)


def wrap(text: str, width: int = 110) -> str:
    words, lines, line = text.split(), [], ""
    for word in words:
        if line and len(line) + len(word) > width:
            lines.append(line)
            line = word
        else:
            line = f"{line} {word}".strip()
    return "\n".join([*lines, line])


# ------------------------------------------------------------------------------ skeletons


@dataclass(frozen=True)
class Drawing:
    """How to draw a skeleton: bones (child, parent) with a side each."""

    bones: tuple[tuple[int, int], ...]
    sides: tuple[int, ...]  # -1 right, 0 centre, 1 left, per bone

    @staticmethod
    def of(dataset: str) -> Drawing:
        skeleton = skeleton_for(dataset)
        offsets = skeleton.offsets.numpy()
        rest = np.zeros_like(offsets)  # (J, 3) rest positions: offsets accumulated down the tree
        for joint, parent in enumerate(skeleton.parents):
            if parent >= 0:
                rest[joint] = rest[parent] + offsets[joint]
        bones = tuple((j, p) for j, p in enumerate(skeleton.parents) if p >= 0)
        sides = tuple(int(np.sign(rest[j, 0])) if abs(rest[j, 0]) > 0.05 else 0 for j, _ in bones)
        return Drawing(bones, sides)


def project(positions: np.ndarray) -> np.ndarray:
    """(..., J, 3) metres -> (..., J, 2) screen coordinates of the three-quarter view."""
    angle = math.radians(VIEW_DEGREES)
    u = positions[..., 0] * math.cos(angle) + positions[..., 2] * math.sin(angle)
    return np.stack([u, positions[..., 1]], axis=-1)


def draw_pose(ax, drawing: Drawing, pose: np.ndarray, dx: float = 0.0, alpha: float = 1.0, faded: bool = False) -> None:
    """One pose (J, 2) shifted right by dx."""
    for (joint, parent), side in zip(drawing.bones, drawing.sides):
        colour = "#aaaaaa" if faded else SIDE_COLOURS[side]
        ax.plot(
            [pose[joint, 0] + dx, pose[parent, 0] + dx],
            [pose[joint, 1], pose[parent, 1]],
            color=colour,
            linewidth=1.2,
            alpha=alpha,
            solid_capstyle="round",
        )


@dataclass
class ConditionSamples:
    """One condition of a samples.npz: observed (t, J, 3), truth (T, J, 3), samples (K, T, J, 3)."""

    window_id: str
    index: int
    observed: np.ndarray
    truth: np.ndarray
    samples: np.ndarray

    @staticmethod
    def load(path: Path, condition: int | None = None) -> ConditionSamples:
        """Condition `condition`, or by default the one whose sample spread is the median.

        The median condition is neither the most nor the least diverse, so the figure is typical
        rather than chosen to flatter.
        """
        with np.load(path) as data:
            pred = data["pred_pos"]  # (N, K, T, J, 3)
            if condition is None:
                spread = pred.std(axis=1).mean(axis=(1, 2, 3))  # (N,)
                condition = int(np.argsort(spread)[len(spread) // 2])
            if not 0 <= condition < len(pred):
                raise ValueError(f"{path}: condition {condition} out of range (N = {len(pred)})")
            return ConditionSamples(
                str(data["window_id"][condition]),
                condition,
                data["obs_pos"][condition],
                data["gt_pos"][condition],
                pred[condition],
            )


def fig4_samples(
    samples_path: Path,
    dataset: str,
    method: str,
    out: Path,
    condition: int | None = None,
    n_samples: int = 6,
    stride: int = 10,
) -> Path:
    """Ground truth and `n_samples` samples of one condition as skeleton strips (Fig. 4)."""
    data = ConditionSamples.load(samples_path, condition)
    drawing = Drawing.of(dataset)
    frames = list(range(stride - 1, data.truth.shape[0], stride))  # predicted frames shown
    rows = [("ground truth", data.truth)] + [(f"sample {i + 1}", s) for i, s in enumerate(data.samples[:n_samples])]
    screen = project(np.concatenate([data.truth, data.samples[:n_samples].reshape(-1, *data.truth.shape[1:])]))
    spacing = np.ptp(screen[..., 0]) + 0.2  # metres between consecutive poses
    height = np.ptp(screen[..., 1]) + 0.2
    row_inches = 1.3
    fig = Figure(figsize=(row_inches * (len(frames) + 1) * spacing / height + 1.0, row_inches * len(rows)))
    for r, (name, sequence) in enumerate(rows):
        ax = fig.add_subplot(len(rows), 1, r + 1)
        draw_pose(ax, drawing, project(data.observed[-1]), faded=True)
        for c, frame in enumerate(frames):
            draw_pose(ax, drawing, project(sequence[frame]), dx=(c + 1) * spacing)
        ax.set_aspect("equal")
        ax.set_xticks([])
        ax.set_yticks([])
        ax.set_ylabel(name, fontsize=8)
        for spine in ax.spines.values():
            spine.set_visible(False)
    times = ", ".join(f"{(f + 1) * 40} ms" for f in frames)
    fig.suptitle(
        f"{label(method)} on {dataset}, condition {data.window_id}\nlast observed pose (grey), then {times}", fontsize=8
    )
    return save(fig, out)


def samples_gif(
    samples_path: Path,
    dataset: str,
    method: str,
    out: Path,
    condition: int | None = None,
    max_panels: int = 11,
    frame_step: int = 2,
    frame_ms: int = 80,
) -> Path:
    """The K samples of one condition (the first `max_panels`) and the ground truth, animated.

    Every `frame_step`-th frame is drawn, shown for `frame_ms` (2 and 80 ms: real time at 25 Hz).
    """
    from PIL import Image

    data = ConditionSamples.load(samples_path, condition)
    drawing = Drawing.of(dataset)
    sequences = [("truth", data.truth)] + [(f"sample {i + 1}", s) for i, s in enumerate(data.samples[:max_panels])]
    observed = project(data.observed)  # (t, J, 2)
    projected = [(name, np.concatenate([observed, project(s)])) for name, s in sequences]  # (t + T, J, 2)
    everything = np.concatenate([p for _, p in projected])
    low, high = everything.min(axis=(0, 1)) - 0.1, everything.max(axis=(0, 1)) + 0.1
    columns = min(6, len(projected))
    n_rows = math.ceil(len(projected) / columns)
    frames = []
    for frame in range(0, projected[0][1].shape[0], frame_step):
        fig = Figure(figsize=(1.3 * columns, 1.9 * n_rows))
        for i, (name, sequence) in enumerate(projected):
            ax = fig.add_subplot(n_rows, columns, i + 1)
            draw_pose(ax, drawing, sequence[frame], faded=frame < len(observed))
            ax.set_xlim(low[0], high[0])
            ax.set_ylim(low[1], high[1])
            ax.set_aspect("equal")
            ax.axis("off")
            ax.set_title(name, fontsize=7)
        phase = "observed" if frame < len(observed) else "predicted"
        fig.suptitle(f"{label(method)}, {data.window_id}: frame {frame + 1} ({phase})", fontsize=7)
        buffer = io.BytesIO()
        fig.savefig(buffer, format="png", dpi=60)
        frames.append(Image.open(buffer).convert("P", palette=Image.Palette.ADAPTIVE))
    out.parent.mkdir(parents=True, exist_ok=True)
    frames[0].save(out, save_all=True, append_images=frames[1:], duration=frame_ms, loop=0)
    return out


# ------------------------------------------------------------------------------ curves


@dataclass(frozen=True)
class Curve:
    """One run's curves.csv, with what identifies it."""

    method: str
    dataset: str
    seed: int | None
    path: Path

    def frame(self) -> pd.DataFrame:
        return pd.read_csv(self.path)


def mean_over_seeds(curves: Sequence[Curve], column: str, spread: str | None = None) -> pd.DataFrame:
    """Per step, the mean of `column` over the seeds that have it (and the mean of `spread`)."""
    parts = []
    for curve in curves:
        frame = curve.frame()
        keep = ["step", column] + ([spread] if spread else [])
        if column in frame:
            parts.append(frame[keep].dropna(subset=[column]))
    if not parts:
        return pd.DataFrame(columns=["step", column] + ([spread] if spread else []))
    return pd.concat(parts).groupby("step", as_index=False).mean().sort_values("step")


def by_method(curves: Sequence[Curve], dataset: str) -> dict[str, list[Curve]]:
    grouped: dict[str, list[Curve]] = {}
    for curve in curves:
        if curve.dataset == dataset:
            grouped.setdefault(curve.method, []).append(curve)
    return grouped


DATASET_ORDER = ("h36m", "cmu", "synthetic")  # the order of the figures' panels; any other after, by name


def dataset_order(dataset: str) -> tuple[int, str]:
    """A sort key: the datasets of DATASET_ORDER first, in that order, then the others by name."""
    return (DATASET_ORDER.index(dataset) if dataset in DATASET_ORDER else len(DATASET_ORDER), dataset)


def datasets_of(curves: Sequence[Curve]) -> list[str]:
    return sorted({c.dataset for c in curves}, key=dataset_order)


def note(ax, lines: Sequence[str]) -> None:
    if lines:
        ax.text(
            0.02,
            0.98,
            "\n".join(wrap(x, 60) for x in lines),
            transform=ax.transAxes,
            va="top",
            ha="left",
            fontsize=7,
            color="#a00000",
        )


def fig5_latent_diversity(
    curves: Sequence[Curve], out: Path, shown: Sequence[str] | None = None
) -> tuple[Path, list[str], list[str]]:
    """Latent diversity, mean +- std over conditions, over training iterations (Fig. 5).

    `shown`: the methods to draw (default: those of conf/ with fig5). Returns the figure's path,
    the problems met and the methods drawn.
    """
    shown = methods.drawn_in("fig5") if shown is None else shown
    problems: list[str] = []
    drawn: list[str] = []
    datasets = datasets_of(curves)
    if not datasets:
        reason = NO_CURVES
        return placeholder(out, "Fig. 5: latent diversity over training", [reason]), [reason], []
    fig = Figure(figsize=(5.5 * len(datasets), 3.8))
    for i, dataset in enumerate(datasets):
        ax = fig.add_subplot(1, len(datasets), i + 1)
        grouped, missing = by_method(curves, dataset), []
        for method in shown:
            table = mean_over_seeds(grouped.get(method, []), "latent_diversity_mean", "latent_diversity_std")
            if table.empty:
                missing.append(f"{method}: no curves on {dataset}")
                continue
            drawn.append(method)
            colour = methods.colour(method)
            ax.plot(table["step"], table["latent_diversity_mean"], color=colour, label=label(method), marker=".")
            ax.fill_between(
                table["step"],
                table["latent_diversity_mean"] - table["latent_diversity_std"],
                table["latent_diversity_mean"] + table["latent_diversity_std"],
                color=colour,
                alpha=0.2,
            )
        note(ax, missing)
        problems += [f"fig5: {m}" for m in missing]
        ax.set_title(f"{dataset}: latent diversity of h_z (mean ± std over conditions)", fontsize=9)
        ax.set_xlabel("training iteration")
        ax.set_ylabel("latent diversity")
        if ax.get_legend_handles_labels()[0]:
            ax.legend(fontsize=7)
    return save(fig, out), problems, list(dict.fromkeys(drawn))


def fig6_diversity_quality(
    curves: Sequence[Curve], out: Path, shown: Sequence[str] | None = None
) -> tuple[Path, list[str], list[str]]:
    """Diversity over training, quality over training, quality against diversity (Fig. 6).

    `shown`: the methods to draw (default: those of conf/ with fig6); returns as Fig. 5 does.
    """
    shown = methods.drawn_in("fig6") if shown is None else shown
    problems: list[str] = []
    drawn: list[str] = []
    datasets = datasets_of(curves)
    if not datasets:
        reason = NO_CURVES
        return placeholder(out, "Fig. 6: diversity and quality over training", [reason]), [reason], []
    fig = Figure(figsize=(14, 3.8 * len(datasets)))
    for i, dataset in enumerate(datasets):
        axes = [fig.add_subplot(len(datasets), 3, 3 * i + j + 1) for j in range(3)]
        grouped = by_method(curves, dataset)
        missing: dict[int, list[str]] = {0: [], 1: [], 2: []}
        for method in shown:
            colour, name = methods.colour(method), label(method)
            diversity = mean_over_seeds(grouped.get(method, []), "diversity")
            quality = mean_over_seeds(grouped.get(method, []), "quality")
            if diversity.empty:
                missing[0].append(f"{method}: no curves on {dataset}")
                missing[1].append(f"{method}: no curves on {dataset}")
                continue
            drawn.append(method)
            axes[0].plot(diversity["step"], diversity["diversity"], color=colour, label=name, marker=".")
            if quality.empty:
                missing[1].append(
                    f"{method}: no quality measured (python -m stochmotion.evaluation.curves --quality RUN)"
                )
            else:
                axes[1].plot(quality["step"], quality["quality"], color=colour, label=name, marker=".")
                both = diversity.merge(quality, on="step")
                axes[2].plot(both["diversity"], both["quality"], color=colour, label=name, marker="o", linewidth=0.8)
        missing[2] = list(missing[1])
        for j, (ax, title, xlabel, ylabel) in enumerate(
            zip(
                axes,
                ("diversity over training", "quality over training", "quality against diversity"),
                ("training iteration", "training iteration", "diversity"),
                ("diversity", "quality (0.5 = indistinguishable)", "quality"),
            )
        ):
            note(ax, missing[j])
            ax.set_title(f"{dataset}: {title}", fontsize=9)
            ax.set_xlabel(xlabel)
            ax.set_ylabel(ylabel)
            if ax.get_legend_handles_labels()[0]:
                ax.legend(fontsize=7)
        problems += [f"fig6: {m}" for m in dict.fromkeys(missing[0] + missing[1])]
    fig.subplots_adjust(wspace=0.3, hspace=0.35)
    return save(fig, out), problems, list(dict.fromkeys(drawn))
