"""What lets the Quality classifier (SPEC 5) tell a method's futures from real ones.

Quality = 1 - the held-out accuracy of a GRU trained to tell real test futures from generated
ones. To see what it keys on, each motion is reduced to plain statistics (`STATISTICS`) on the
evaluators' representation (`stochmotion.evaluators.inputs`: positions of the informative
joints, constant joints held, root aligned, metres, (N, T, J', 3)), and a one-feature
classifier (a threshold and a direction, chosen on the training folds) is scored on each, over
the same folds of whole groups as Quality's (`stochmotion.evaluators.splits.fold_splits`); the
statistics again on the motion low-passed (`smooth`), which removes the flat floor of real
motion's spectrum above about 5 Hz. Beside them, the Quality classifier itself on the future
alone (SPEC 5's Quality), on the observed past followed by the future (only this form can see
the seam between the last observed and the first predicted frame) and on the low-passed future.

    python -m stochmotion.evaluators.quality_features RUN [RUN ...] --out reports/quality_sanity

For each run (its last.ckpt, one generated future per condition) and for two references, real
motion (the true futures of the conditions, frame-disjoint from the real class, as
`baseline=real_motion` gives them) and zero velocity, on the evaluation's Quality split (same
n and seed): features_<dataset>.json and two figures, the histograms of every statistic (real
against generated) and the held-out accuracies of the one-feature classifiers and of the
Quality classifier's three forms.
"""

from __future__ import annotations

import argparse
import json
import shlex
import sys
from collections.abc import Callable
from pathlib import Path

import numpy as np
import torch
from matplotlib.figure import Figure
from tqdm.auto import tqdm

from stochmotion.evaluation.predictors import load_run, sample_in_chunks
from stochmotion.evaluators.inputs import evaluator_input
from stochmotion.evaluators.quality import QualityClassifierConfig, train_quality_classifier
from stochmotion.evaluators.splits import fold_splits
from stochmotion.evaluators.windows import evaluation_sequences, quality_split
from stochmotion.files import shown, shown_in, write_text_atomically
from stochmotion.project import git_state, machine

EPS = 1e-9
EDGE_FRAMES = 10  # frames at each end of the horizon compared by `speed_decay`
STILL_SPEED = 1e-3  # m/frame: mean joint speed below which a step counts as still
SMOOTH_SIGMA = 1.5  # frames: the low-pass of the "future_smoothed" form (`smooth`)
PROG = "stochmotion.evaluators.quality_features"
QUALITY_FORMS = {  # form -> (label, colour) in the figure; see `quality_accuracies`
    "future": ("Quality classifier: future (SPEC 5)", "#111111"),
    "past_future": ("Quality classifier: past + future", "#666666"),
    "future_smoothed": ("Quality classifier: future low-passed", "#aaaaaa"),
}


def _speeds(x: torch.Tensor) -> torch.Tensor:
    """(N, T, J, 3) -> (N, T - 1): mean over joints of each frame-to-frame displacement (m/frame)."""
    return x.diff(dim=1).norm(dim=-1).mean(-1)


def _difference_norm(x: torch.Tensor, order: int) -> np.ndarray:
    return x.diff(n=order, dim=1).norm(dim=-1).mean((1, 2)).double().numpy()


def _ratio(a: torch.Tensor, b: torch.Tensor) -> np.ndarray:
    return (a / b.clamp_min(EPS)).double().numpy()


# name -> (what it is, f(past (N, t, J, 3), future (N, T, J, 3)) -> (N,))
STATISTICS: dict[str, tuple[str, Callable[[torch.Tensor, torch.Tensor], np.ndarray]]] = {
    "mean_speed": ("mean joint speed over the horizon, m/frame", lambda p, f: _difference_norm(f, 1)),
    "mean_acceleration": ("mean norm of the second difference, m/frame^2", lambda p, f: _difference_norm(f, 2)),
    "seam_jump": (
        "mean joint distance between the last observed and the first predicted frame, m",
        lambda p, f: (f[:, 0] - p[:, -1]).norm(dim=-1).mean(-1).double().numpy(),
    ),
    "seam_velocity_change": (
        "mean joint change of velocity at the seam, |(f0 - p-1) - (p-1 - p-2)|, m/frame",
        lambda p, f: (f[:, 0] - 2 * p[:, -1] + p[:, -2]).norm(dim=-1).mean(-1).double().numpy(),
    ),
    "joint_range": (
        "mean over joints of the diagonal of the box a joint sweeps over the horizon, m",
        lambda p, f: (f.amax(1) - f.amin(1)).norm(dim=-1).mean(-1).double().numpy(),
    ),
    "speed_decay": (
        f"mean speed over the last {EDGE_FRAMES} steps / over the first {EDGE_FRAMES} (below 1: slowing down)",
        lambda p, f: _ratio(_speeds(f)[:, -EDGE_FRAMES:].mean(1), _speeds(f)[:, :EDGE_FRAMES].mean(1)),
    ),
    "jitter": (
        "mean acceleration / mean speed (high-frequency share of the motion), 1/frame",
        lambda p, f: _ratio(f.diff(n=2, dim=1).norm(dim=-1).mean((1, 2)), _speeds(f).mean(1)),
    ),
    "still_fraction": (
        f"share of steps whose mean joint speed is below {STILL_SPEED * 1000:g} mm/frame",
        lambda p, f: (_speeds(f) < STILL_SPEED).double().mean(1).numpy(),
    ),
}


def motion_statistics(past: torch.Tensor, future: torch.Tensor) -> dict[str, np.ndarray]:
    """{statistic: (N,) float64} of motions in the evaluators' representation (SPEC 5).

    past: (N, t, J', 3) the observed frames (t >= 2), future: (N, T, J', 3) (T > EDGE_FRAMES).
    """
    if past.ndim != 4 or future.shape[0] != past.shape[0] or past.shape[2:] != future.shape[2:]:
        raise ValueError(f"expected past (N, t, J, 3) and future (N, T, J, 3), got {past.shape}, {future.shape}")
    past, future = past.double(), future.double()
    return {name: function(past, future) for name, (_, function) in STATISTICS.items()}


def fit_threshold(values: np.ndarray, labels: np.ndarray) -> tuple[float, int]:
    """(threshold, direction) of the best one-feature rule on a training set.

    The rule says "real" (label 1) where direction * (value - threshold) > 0; the threshold is
    the midpoint between two neighbouring distinct values (or beyond every value).
    """
    order = np.argsort(values, kind="stable")
    x, y = values[order], labels[order].astype(np.int64)
    n = len(x)
    # Cut after the first i sorted values, i = 0 .. n; "real above": generated below the cut, real above it.
    generated_below = np.concatenate(([0], np.cumsum(1 - y)))
    real_above = y.sum() - np.concatenate(([0], np.cumsum(y)))
    above = (generated_below + real_above) / n
    valid = np.concatenate(([True], x[1:] > x[:-1], [True]))  # no cut between equal values
    scores = np.where(valid, np.maximum(above, 1 - above), -1.0)
    i = int(np.argmax(scores))
    direction = 1 if above[i] >= 1 - above[i] else -1
    if i == 0:
        threshold = -np.inf
    elif i == n:
        threshold = np.inf
    else:
        threshold = (x[i - 1] + x[i]) / 2
    return float(threshold), direction


def one_feature_accuracy(values: np.ndarray, labels: torch.Tensor, groups: torch.Tensor, folds: int, seed: int) -> dict:
    """Held-out accuracy of a threshold on one statistic, over Quality's folds of whole groups (SPEC 5).

    Every motion is held out once (`fold_splits`); the threshold and its direction are fitted on
    the other folds. Returns {"accuracy", "thresholds": per fold (None: beyond every value),
    "directions": per fold}.
    """
    y = labels.numpy()
    predicted = np.full(len(y), -1)
    thresholds, directions = [], []
    for train, held in fold_splits(labels, groups, folds, seed):
        threshold, direction = fit_threshold(values[train.numpy()], y[train.numpy()])
        predicted[held.numpy()] = (direction * (values[held.numpy()] - threshold) > 0).astype(int)
        thresholds.append(threshold if np.isfinite(threshold) else None)  # None: every motion on one side
        directions.append(direction)
    return {"accuracy": float((predicted == y).mean()), "thresholds": thresholds, "directions": directions}


def smooth(x: torch.Tensor, sigma: float = SMOOTH_SIGMA) -> torch.Tensor:
    """(N, T, ...) -> the same, low-passed along frames: a Gaussian of `sigma` frames, edges replicated.

    At 25 Hz and sigma 1.5 it keeps 93% of a 1 Hz component, 75% of 2 Hz and 17% of 5 Hz: the
    flat floor of real motion's spectrum above about 5 Hz (mocap jitter) is removed.
    """
    radius = int(np.ceil(3 * sigma))
    kernel = torch.exp(-0.5 * (torch.arange(-radius, radius + 1, dtype=x.dtype) / sigma) ** 2)
    flat = x.flatten(2).transpose(1, 2).reshape(-1, 1, x.shape[1])  # (N V, 1, T)
    padded = torch.nn.functional.pad(flat, (radius, radius), mode="replicate")
    out = torch.nn.functional.conv1d(padded, (kernel / kernel.sum()).view(1, 1, -1))
    return out.view(x.shape[0], -1, x.shape[1]).transpose(1, 2).reshape(x.shape)


def with_past(past: torch.Tensor, future: torch.Tensor) -> torch.Tensor:
    """(N, t, ...) and (N, T, ...) -> (N, t + T, ...): the observed frames, then the future."""
    return torch.cat((past, future), dim=1)


def smoothed_parts(past: torch.Tensor, future: torch.Tensor) -> tuple[torch.Tensor, torch.Tensor]:
    """(past, future) of the low-passed whole (`smooth` over past + future, so the seam is smoothed too)."""
    whole = smooth(with_past(past, future))
    return whole[:, : past.shape[1]], whole[:, past.shape[1] :]


def quality_accuracies(
    real: tuple[torch.Tensor, torch.Tensor],
    generated: tuple[torch.Tensor, torch.Tensor],
    groups: torch.Tensor,
    folds: int,
    seed: int,
    config: QualityClassifierConfig | None = None,
) -> dict:
    """The Quality classifier's held-out accuracy on three forms of its input (SPEC 5).

    real, generated: (past (N, t, J', 3), future (N, T, J', 3)) in the evaluators'
    representation. Forms: "future" (SPEC 5's input), "past_future" (the observed frames, then
    the future) and "future_smoothed" (the future low-passed by `smooth`, both classes alike); all
    with the same groups, folds and seed.
    """
    out = {}
    for form, (x_real, x_generated) in {
        "future": (real[1], generated[1]),
        "past_future": (with_past(*real), with_past(*generated)),
        "future_smoothed": (smooth(real[1]), smooth(generated[1])),
    }.items():
        _, metadata = train_quality_classifier(
            x_real,
            x_generated,
            seed=seed,
            config=config or QualityClassifierConfig(),
            groups=groups,
            folds=folds,
            progress=False,
        )
        out[form] = {
            key: metadata[key]
            for key in ("held_out_accuracy", "held_out_accuracy_real", "held_out_accuracy_generated", "train_accuracy")
        }
    return out


# ----------------------------------------------------------------------------- figures


def histogram_figure(real: dict[str, np.ndarray], rows: dict[str, dict[str, np.ndarray]], path: Path) -> Path:
    """One row per method, one column per statistic: real (grey) against generated (colour)."""
    names = list(STATISTICS)
    fig = Figure(figsize=(2.4 * len(names), 1.9 * len(rows)))
    axes = fig.subplots(len(rows), len(names), squeeze=False)
    for r, (method, values) in enumerate(rows.items()):
        for c, name in enumerate(names):
            ax = axes[r][c]
            both = np.concatenate((real[name], values[name]))
            low, high = (float(v) for v in np.percentile(both, [0.5, 99.5]))
            bins = np.linspace(low, high, 40) if high > low else 10
            ax.hist(real[name], bins=bins, color="#888888", alpha=0.6, label="real")
            ax.hist(values[name], bins=bins, color="#d62728", alpha=0.5, label="generated")
            ax.tick_params(labelsize=6)
            ax.set_yticks([])
            if r == 0:
                ax.set_title(name, fontsize=8)
            if c == 0:
                ax.set_ylabel(method, fontsize=8)
    axes[0][0].legend(fontsize=6)
    fig.tight_layout()
    path.parent.mkdir(parents=True, exist_ok=True)
    fig.savefig(path, dpi=100)
    return path


def accuracy_figure(record: dict, path: Path) -> Path:
    """Held-out accuracies per method: each one-feature classifier and the Quality forms; below, the
    one-feature classifiers on the low-passed motion (`smooth`)."""
    methods = list(record["rows"])
    fig = Figure(figsize=(max(9.0, 1.7 * len(methods)), 7.5))
    for panel, key in enumerate(("features", "features_smoothed")):
        ax = fig.add_subplot(2, 1, panel + 1)
        bars = [*STATISTICS, *(QUALITY_FORMS if key == "features" else ())]
        width = 0.8 / len(bars)
        for b, bar in enumerate(bars):
            rows = [record["rows"][m] for m in methods]
            if bar in STATISTICS:
                heights, colour = [row[key][bar]["accuracy"] for row in rows], f"C{b}"
            else:
                heights, colour = [row["quality"][bar]["held_out_accuracy"] for row in rows], QUALITY_FORMS[bar][1]
            label = QUALITY_FORMS[bar][0] if bar in QUALITY_FORMS else bar
            ax.bar(
                np.arange(len(methods)) + (b - len(bars) / 2 + 0.5) * width, heights, width, color=colour, label=label
            )
        ax.axhline(0.5, color="black", linewidth=0.8, linestyle="--")
        ax.set_xticks(np.arange(len(methods)), methods)
        ax.set_ylim(0.4, 1.02)
        ax.set_ylabel("held-out accuracy")
        ax.legend(fontsize=7, ncol=1, loc="upper left", bbox_to_anchor=(1.0, 1.0))
        ax.set_title(
            f"motion low-passed (sigma {SMOOTH_SIGMA:g} frames)" if panel else "motion as evaluated", fontsize=9
        )
    fig.suptitle(f"{record['dataset']}: real against generated futures, n = {record['n_per_class']} each (0.5: chance)")
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    return path


# ------------------------------------------------------------------------ command line


def compare(real: dict[str, np.ndarray], generated: dict[str, np.ndarray], groups, folds: int, seed: int) -> dict:
    """Per statistic: the one-feature accuracy, and the mean and std of each class."""
    labels = torch.cat((torch.ones(len(real["mean_speed"])), torch.zeros(len(generated["mean_speed"])))).long()
    out = {}
    for name in STATISTICS:
        values = np.concatenate((real[name], generated[name]))
        fitted = one_feature_accuracy(values, labels, groups, folds, seed)
        out[name] = {
            "accuracy": fitted["accuracy"],
            "real_mean": float(real[name].mean()),
            "real_std": float(real[name].std()),
            "generated_mean": float(generated[name].mean()),
            "generated_std": float(generated[name].std()),
            "thresholds": fitted["thresholds"],
            "directions": fitted["directions"],
        }
    return out


def main(argv: list[str] | None = None) -> int:

    parser = argparse.ArgumentParser(prog=f"python -m {PROG}", description=__doc__)
    parser.add_argument("runs", nargs="+", type=Path, help="training runs (their checkpoints/last.ckpt)")
    parser.add_argument("--out", type=Path, default=Path("reports/quality_sanity"))
    parser.add_argument(
        "--quality-n", type=int, default=2000, help="real and generated futures each (evaluation: 2000)"
    )
    parser.add_argument("--quality-seed", type=int, default=0)
    parser.add_argument("--quality-folds", type=int, default=5)
    parser.add_argument("--quality-block-frames", type=int, default=None)
    parser.add_argument("--epochs", type=int, default=None, help="the Quality classifier's epochs (default: its own)")
    parser.add_argument("--data-source", default=None, help="the release, if not where the runs' configs say")
    args = parser.parse_args(argv)
    seed = args.quality_seed
    config = QualityClassifierConfig(**({"epochs": args.epochs} if args.epochs else {}))

    _, datamodule, _, _ = load_run(args.runs[0].resolve(), None, args.data_source)
    t, T, dataset = datamodule.n_observed, datamodule.n_predicted, datamodule.dataset
    sequences = evaluation_sequences(datamodule)
    lengths = {key: len(sequence) for key, sequence in sequences.items()}
    split = quality_split(lengths, t, T, args.quality_n, args.quality_block_frames, seed=seed)
    inputs = evaluator_input(datamodule)

    def frames(windows, start: int, stop: int) -> torch.Tensor:
        return torch.stack([sequences[w.sequence][w.future_start + start : w.future_start + stop] for w in windows])

    real = (inputs(frames(split.real, -t, 0)), inputs(frames(split.real, 0, T)))
    conditions_quat = split.conditions(sequences)
    conditions = inputs(conditions_quat)
    groups, folds, n = split.groups(), min(args.quality_folds, split.n_groups), len(split.real)
    real_statistics = motion_statistics(*real)
    real_smoothed = motion_statistics(*smoothed_parts(*real))
    record: dict = {
        "dataset": dataset,
        "invocation": shown_in(shlex.join([sys.executable, "-m", PROG, *(sys.argv[1:] if argv is None else argv)])),
        "git": git_state(),
        "machine": machine(),
        "n_per_class": n,
        "folds": folds,
        "seed": seed,
        "split": split.describe(),
        "representation": inputs.describe(),
        "statistics": {name: description for name, (description, _) in STATISTICS.items()},
        "smooth_sigma_frames": SMOOTH_SIGMA,
        "notes": (
            "one generated future per condition from each run's last.ckpt (the evaluation's Quality deals the "
            "conditions out to the periodic checkpoints and last.ckpt); real_motion: the true futures of the "
            "conditions (frame-disjoint from the real class, as baseline=real_motion); zero_velocity: the last "
            "observed frame repeated. Quality forms: 'future' is SPEC 5's input, 'past_future' the observed frames "
            "followed by the future, 'future_smoothed' the future low-passed (smooth), for both classes alike; "
            "features_smoothed: the statistics of the low-passed past + future (smoothed_parts)."
        ),
        "rows": {},
    }
    sources: list[tuple[str, Path | None]] = [("real_motion", None), ("zero_velocity", None)]
    sources += [(str(run), run) for run in args.runs]
    rows_statistics: dict[str, dict[str, np.ndarray]] = {}
    path = args.out / f"features_{dataset}.json"
    for key, run in tqdm(sources, desc="quality features", unit="row"):
        if run is None:
            name, source = key, f"reference: {key}"
            future = (
                inputs(frames(split.generated, 0, T))
                if key == "real_motion"
                else conditions[:, -1:].expand(-1, T, -1, -1)
            )
        else:
            method, data, _, _ = load_run(run.resolve(), None, args.data_source)
            if (data.dataset, data.n_observed, data.n_predicted) != (dataset, t, T):
                raise ValueError(f"{run}: {data.dataset} t={data.n_observed} T={data.n_predicted}; expected {dataset}")
            name = method.name if method.name not in record["rows"] else run.name
            source = shown(method.checkpoint or run)
            torch.manual_seed(seed)
            future = inputs(sample_in_chunks(method, conditions_quat, 1, T, 256, f"sampling {name}")[:, 0])
        rows_statistics[name] = motion_statistics(conditions, future)
        smoothed = motion_statistics(*smoothed_parts(conditions, future))
        record["rows"][name] = {
            "source": source,
            "features": compare(real_statistics, rows_statistics[name], groups, folds, seed),
            "features_smoothed": compare(real_smoothed, smoothed, groups, folds, seed),
            "quality": quality_accuracies(real, (conditions, future), groups, folds, seed, config),
        }
        write_text_atomically(path, json.dumps(record, indent=1) + "\n")
    histogram_figure(real_statistics, rows_statistics, args.out / f"features_{dataset}_histograms.png")
    accuracy_figure(record, args.out / f"features_{dataset}_accuracy.png")
    for name, row in record["rows"].items():
        cells = " ".join(f"{f}={v['accuracy']:.2f}" for f, v in row["features"].items())
        forms = ", ".join(f"{form} {row['quality'][form]['held_out_accuracy']:.3f}" for form in QUALITY_FORMS)
        print(f"{name}: {cells} | Quality classifier accuracy: {forms}")
    print(f"record: {shown(path)}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
