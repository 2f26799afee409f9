"""kl_over_training.png: each scheme's training KL of the epoch over training, beside its schedules.

One panel per (setting, dataset) of the report: every seed of every scheme whose Table 1 has a
comparable KL as a thin line, the seed mean (on the steps all of them logged) as a thick one, on
a log scale; and two vertical lines from the runs' own logs (csv/metrics.csv): the first step
where teacher forcing is over (`schedule/p_tf` 0) and the first where the KL weight reaches 1/2
(`schedule/kl_weight`, the logistic's midpoint), the medians over the panel's runs. So whether a
posterior collapses, and when against the schedules, can be seen; summary.json holds the numbers
(`over_training`: the KL at fractions of training and the lowest after the highest).

Where the panel's runs measured it at their periodic checkpoints (curves.csv's `gate_open`),
a second row beneath shows the fraction of g's units that a prior z switches on, per seed and
its mean, on the same steps: a posterior that collapses while g shuts z off can be read from
the two rows together.

Walker et al.'s KL (a sum of per-step KLs, "not comparable") and the schemes without a KL term
(N/A) are left out and named above the panels.
"""

from __future__ import annotations

import statistics
from collections.abc import Sequence
from pathlib import Path

import pandas as pd
from matplotlib.figure import Figure

from stochmotion import methods
from stochmotion.reports.cells import cell_status
from stochmotion.reports.discovery import Result
from stochmotion.reports.figures import dataset_order, placeholder, save, wrap
from stochmotion.reports.summary import KL_COLUMN, points_of, read_rows
from stochmotion.training.rundir import CURVES_FILE, LOG_FILE

KL_FIGURE = "kl_over_training.png"
P_TF, KL_WEIGHT = "schedule/p_tf", "schedule/kl_weight"
GATE = "gate_open"  # curves.csv: the fraction of g's units a prior z opens
FLOOR = 1e-4  # a KL logged as 0 is drawn here: the axis is logarithmic
Rows = list[dict]  # a CSV file's rows, as `summary.read_rows` gives them


def first_step(log: Rows, column: str, reached: float, above: bool) -> float | None:
    """The first logged step where `column` is at least (`above`) or at most `reached`."""
    hits = [step for step, value in points_of(log, column) if (value >= reached if above else value <= reached)]
    return hits[0] if hits else None


def trace(rows: Rows, column: str) -> pd.Series:
    """`column` by step, read as the summary reads it (`summary.points_of`): empty where absent."""
    points = points_of(rows, column)
    return pd.Series([v for _, v in points], index=[s for s, _ in points], dtype=float)


def median(values: Sequence[float | None]) -> float | None:
    found = [v for v in values if v is not None]
    return statistics.median(found) if found else None


def draw_seeds(ax, method: str, traces: Sequence[pd.Series], color: str, floor: float = 0.0) -> None:
    """Each seed's trace thin, their mean (on the steps all of them have) thick and labelled."""
    for trace in traces:
        ax.plot(trace.index, trace.clip(lower=floor), color=color, lw=0.6, alpha=0.45)
    if traces:
        mean = pd.concat(traces, axis=1).dropna().mean(axis=1)
        ax.plot(mean.index, mean.clip(lower=floor), color=color, lw=2, label=f"{methods.label(method)} ({len(traces)})")


def draw_schedules(ax, runs: dict[str, list[Result]], logs: dict[Path, Rows], labelled: bool) -> None:
    """Where teacher forcing is over and where the KL weight reaches 1/2: the medians over the runs."""
    every = [logs[r.path] for results in runs.values() for r in results]
    for step, text, style in (
        (median([first_step(log, P_TF, 0.0, above=False) for log in every]), "teacher forcing over", "--"),
        (median([first_step(log, KL_WEIGHT, 0.5, above=True) for log in every]), "KL weight 1/2", ":"),
    ):
        if step is not None:
            ax.axvline(step, color="0.3", ls=style, lw=1, label=f"{text} (step {step:.0f})" if labelled else None)


def draw_panel(ax, runs: dict[str, list[Result]], logs: dict[Path, Rows], colors: dict[str, str]) -> None:
    for method, results in runs.items():
        traces = [trace(logs[r.path], KL_COLUMN) for r in results]
        draw_seeds(ax, method, [t for t in traces if len(t)], colors[method], FLOOR)
    draw_schedules(ax, runs, logs, labelled=True)
    ax.set_yscale("log")
    ax.set_xlabel("training iteration")
    ax.set_ylabel("training KL of the epoch (no annealing weight)")
    ax.legend(fontsize=7, loc="upper right")


Panels = dict[tuple[str, str], dict[str, list[Result]]]


def panels_of(results: Sequence[Result], settings: Sequence[str]) -> tuple[Panels, dict[Path, Rows], list[str]]:
    """{(setting, dataset): {method: its evaluated runs, by seed}} of the schemes with a comparable
    KL and a trace, h36m first; their logs; the schemes left out, with why."""
    panels: Panels = {}
    left_out: set[str] = set()
    for r in results:
        if r.baseline or not r.method or not r.dataset or r.setting not in settings or r.status != "ok":
            continue
        if status := cell_status(r, "kl_train"):  # N/A, or Walker's "not comparable"
            left_out.add(f"{methods.label(r.method)} ({status})")
            continue
        panels.setdefault((r.setting, r.dataset), {}).setdefault(r.method, []).append(r)
    logs = {r.path: read_rows(r.path / LOG_FILE) for group in panels.values() for runs in group.values() for r in runs}
    kept = {
        key: {m: sorted(runs, key=lambda r: r.seed or 0) for m, runs in sorted(group.items())}
        for key, group in sorted(panels.items(), key=lambda item: (item[0][0], dataset_order(item[0][1])))
        if any(logs[r.path] and KL_COLUMN in logs[r.path][0] for runs in group.values() for r in runs)
    }
    return kept, logs, sorted(left_out)


def draw_gate_panel(
    ax,
    runs: dict[str, list[Result]],
    gates: dict[Path, pd.Series],
    logs: dict[Path, Rows],
    colors: dict[str, str],
) -> None:
    for method, results in runs.items():
        draw_seeds(ax, method, [gates[r.path] for r in results if len(gates[r.path])], colors[method])
    measured = bool(ax.get_lines())
    draw_schedules(ax, runs, logs, labelled=False)  # the KL panel's legend names them
    ax.set_ylim(0, 1)
    ax.set_xlabel("training iteration")
    ax.set_ylabel("fraction of g's units open under the prior")
    if measured:
        ax.legend(fontsize=7, loc="upper right")
    else:
        ax.text(0.5, 0.5, "no run of this panel measured g's gate", transform=ax.transAxes, ha="center", fontsize=8)


def draw(panels: Panels, logs: dict[Path, Rows], left_out: Sequence[str]) -> Figure:
    drawn = sorted({m for group in panels.values() for m in group})
    colors = {m: f"C{i % 10}" for i, m in enumerate(drawn)}  # one colour a method in every panel
    runs = [r for group in panels.values() for results in group.values() for r in results]
    gates = {r.path: trace(read_rows(r.path / CURVES_FILE), GATE) for r in runs}
    rows = 2 if any(len(gate) for gate in gates.values()) else 1
    fig = Figure(figsize=(6.5 * len(panels), 4.4 * rows), constrained_layout=True)
    axes = fig.subplots(rows, len(panels), squeeze=False, sharex="col")
    for column, ((setting, dataset), group) in enumerate(panels.items()):
        draw_panel(axes[0, column], group, logs, colors)
        axes[0, column].set_title(f"{setting}, {dataset}: thin lines seeds, thick their mean (n)", fontsize=9)
        if rows == 2:
            draw_gate_panel(axes[1, column], group, gates, logs, colors)
            axes[0, column].set_xlabel("")  # the gate's panel beneath carries the shared axis
    if left_out:
        text = f"Left out (KL absent or not comparable): {', '.join(left_out)}"
        fig.suptitle(wrap(text, 60 * len(panels)), fontsize=8)
    return fig


def kl_over_training(results: Sequence[Result], settings: Sequence[str], out: Path) -> tuple[Path, list[str]]:
    """The figure into OUT/kl_over_training.png (a placeholder where no run has a KL trace);
    (its path, notes for the index)."""
    panels, logs, left_out = panels_of(results, settings)
    path = out / KL_FIGURE
    if not panels:
        reason = "no evaluated run with a KL trace"
        return placeholder(path, "Training KL over training", [reason]), [f"{KL_FIGURE}: {reason}"]
    drawn = sorted({m for group in panels.values() for m in group})
    notes = [f"{KL_FIGURE} draws {', '.join(methods.label(m) for m in drawn)}"]
    notes += [f"{KL_FIGURE} leaves out {', '.join(left_out)}"] if left_out else []
    return save(draw(panels, logs, left_out), path), notes
