"""The numbers that findings quote beyond the tables, computed from the same runs: summary.md/json.

Written into the reports folder beside the tables by `python -m stochmotion.reports`, for every
setting it reports:

- **Diversity decomposed**: each scheme's Diversity beside the diversity with only z varied
  (`diversity_z_only`) and with only Mix-and-Match's index sets varied (`diversity_index_only`),
  where the scheme has them;
- **The posterior**: test KL and Tr KL (Table 1's cells: the KL without its annealing weight at
  the evaluated checkpoint, on test windows and on a fixed set of training windows), for the
  schemes whose Table 1 has them;
- **Noise weights**: the noise-weight ratio of SPEC 5 and its two norms (z's, through g's
  weights and bias for Mix-and-Match and Yan, and the condition's), for the schemes that have it,
  with z's norm through g's weights without its gate (`noise_linear`): far above `noise`, g
  switches z off;
- **Sample accuracy**: ADE, FDE, MMADE and MMFDE of the K samples (metrics/displacement.py);
- **Euler win counts**: for every pair of methods, in how many (action, horizon) cells of the
  Euler-angle error one method's seed mean is lower than the other's, over the paper's actions
  (those present) and over every action;
- **Over training**: each scheme's training KL of the epoch (csv/metrics.csv) and the
  diversity of its periodic checkpoints (curves.csv, Figures 5-6) at fixed fractions of its
  training, seed means, with the fraction of g's units that a prior z switches on
  (`gate_open`, curves.csv) where the runs have it; and each run's lowest training KL of the
  epoch after its highest (the annealing's start, where the KL weight is near 0), with the
  step where it was logged (`kl_lowest`, `kl_lowest_step`): how far the KL falls, which the
  fractions can miss (a posterior that collapses while teacher forcing lasts and opens again
  after it).

Every value is a mean over the seeds that a table cell of the same method would use
(`stochmotion.reports.cells.select`), with its std and n, so the summary and the tables
cannot disagree; tests/test_summary.py regenerates the committed summaries from their runs.
"""

from __future__ import annotations

import csv
import json
import math
from collections.abc import Sequence
from itertools import permutations
from pathlib import Path

from stochmotion import methods
from stochmotion.reports.cells import cell_status, make_cell, select
from stochmotion.reports.discovery import Result
from stochmotion.reports.tables import HORIZONS_MS, STANDARD_ACTIONS
from stochmotion.training.rundir import CURVES_FILE, LOG_FILE

SUMMARY_MD, SUMMARY_JSON = "summary.md", "summary.json"
DECOMPOSITION = ("diversity", "diversity_z_only", "diversity_index_only")
POSTERIOR = ("kl_test", "kl_train")  # null in metrics.json where not comparable (Walker) or absent
ACCURACY = ("ade", "fde", "mmade", "mmfde")
NOISE_WEIGHTS = (  # noise_linear: z's weights through g without its gate (Mix-and-Match, Yan)
    "noise_weight_ratio",
    "noise_weight_norms.noise",
    "noise_weight_norms.noise_linear",
    "noise_weight_norms.condition",
)
FRACTIONS = (0.1, 0.25, 0.5, 0.75, 1.0)  # of a run's training steps, for the over-training rows
KL_COLUMN = "train/kl_epoch"
EULER_TABLES = ("table2", "table3")


def statistics(values: Sequence[float | None]) -> dict:
    """{"mean", "std" (sample std, None for one value), "n"} of finite values; n = 0 when none: the
    statistics of a table cell (`cells.make_cell`) for values that are not in metrics.json."""
    finite = [float(v) for v in values if v is not None and math.isfinite(float(v))]
    if not finite:
        return {"mean": None, "std": None, "n": 0}
    mean = sum(finite) / len(finite)
    std = math.sqrt(sum((v - mean) ** 2 for v in finite) / (len(finite) - 1)) if len(finite) > 1 else None
    return {"mean": mean, "std": std, "n": len(finite)}


def methods_of(results: Sequence[Result], dataset: str, setting: str) -> list[str]:
    """The methods with usable results in (dataset, setting), in the tables' order."""
    present = {
        r.method for r in results if r.dataset == dataset and r.status == "ok" and (r.baseline or r.setting == setting)
    }
    order = {name: i for i, name in enumerate(methods.registry())}
    return sorted((m for m in present if m), key=lambda m: (order.get(m, len(order)), m))


def metric_rows(usable: dict[str, list[Result]], keys: Sequence[str]) -> dict[str, dict]:
    """{method: {key: {"mean", "std", "n"}}} for the methods whose results have at least one of
    `keys` (dotted: nested in metrics.json): the table cell of the metric (`cells.make_cell`), so
    the summary and the tables agree."""
    rows = {}
    for method, runs in usable.items():
        cells = {key: make_cell(runs, [], tuple(key.split(".")), method, "") for key in keys}
        row = {key: {"mean": cell.mean, "std": cell.std, "n": cell.n} for key, cell in cells.items()}
        if any(cell["n"] for cell in row.values()):
            rows[method] = row
    return rows


def euler_means(runs: Sequence[Result]) -> dict[tuple[str, str], float]:
    """{(action, horizon): mean over the runs} of the Euler-angle error."""
    cells: dict[tuple[str, str], list[float]] = {}
    for r in runs:
        for action, errors in ((r.metrics or {}).get("euler_error") or {}).items():
            for ms in HORIZONS_MS:
                value = (errors or {}).get(ms)
                if value is not None and math.isfinite(value):
                    cells.setdefault((action, ms), []).append(value)
    return {cell: sum(v) / len(v) for cell, v in cells.items()}


def shown_in_euler_tables(method: str) -> bool:
    """Whether Tables 2-3 show the method (or it is an ablation of a scheme they show): real motion,
    whose error is 0 by definition, is not compared."""
    entry = methods.registry().get(method)
    return entry is not None and (entry.ablation or entry.in_any(EULER_TABLES))


def euler_wins(usable: dict[str, list[Result]]) -> dict[str, dict[str, dict]]:
    """{a: {b: {"paper_actions": {"lower", "cells"}, "all_actions": {...}}}}: cells where a < b."""
    means = {method: euler_means(runs) for method, runs in usable.items() if shown_in_euler_tables(method)}
    means = {method: cells for method, cells in means.items() if cells}
    wins: dict[str, dict[str, dict]] = {}
    for a, b in permutations(means, 2):
        shared = sorted(set(means[a]) & set(means[b]))
        counts = {}
        for name, keep in (("paper_actions", set(STANDARD_ACTIONS)), ("all_actions", None)):
            cells = [cell for cell in shared if keep is None or cell[0] in keep]
            lower = sum(means[a][cell] < means[b][cell] for cell in cells)
            counts[name] = {"lower": lower, "cells": len(cells)}
        wins.setdefault(a, {})[b] = counts
    return wins


def read_rows(path: Path) -> list[dict]:
    if not path.is_file():
        return []
    with open(path, newline="") as stream:
        return list(csv.DictReader(stream))


def number_or_none(text: str | None) -> float | None:
    try:
        return float(text) if text not in (None, "") else None
    except ValueError:
        return None


def at_fractions(points: Sequence[tuple[float, float]], last_step: float) -> list[float | None]:
    """The last value logged at or before each FRACTIONS of `last_step` (None before the first)."""
    values = []
    for fraction in FRACTIONS:
        before = [value for step, value in points if step <= fraction * last_step + 1e-9]
        values.append(before[-1] if before else None)
    return values


def points_of(rows: Sequence[dict], column: str) -> list[tuple[float, float]]:
    """(step, value) of every row that has both, sorted by step."""
    points = [(number_or_none(row.get("step")), number_or_none(row.get(column))) for row in rows]
    return sorted((s, v) for s, v in points if s is not None and v is not None)


def run_over_training(run: Path) -> dict | None:
    """A run's training KL of the epoch, its checkpoints' diversity and gate at FRACTIONS of training."""
    kl = points_of(read_rows(run / LOG_FILE), KL_COLUMN)
    curves = read_rows(run / CURVES_FILE)
    diversity, gate = points_of(curves, "diversity"), points_of(curves, "gate_open")
    last = max([s for s, _ in kl] + [s for s, _ in diversity], default=None)
    if not last:
        return None
    peak = max(range(len(kl)), key=lambda i: kl[i][1], default=0)
    lowest = min(kl[peak:], key=lambda point: point[1], default=(None, None))  # its first step at that value
    return {
        "kl": at_fractions(kl, last),
        "diversity": at_fractions(diversity, last) if diversity else [None] * len(FRACTIONS),
        "gate_open": at_fractions(gate, last) if gate else [None] * len(FRACTIONS),
        "last_step": last,
        "kl_lowest": lowest[1],
        "kl_lowest_step": lowest[0],
    }


def over_training(usable: dict[str, list[Result]]) -> dict[str, dict]:
    """{method: {"fractions", "kl": [statistics], "diversity": [statistics], "last_step", "kl_lowest",
    "kl_lowest_step": statistics}}, with "gate_open": [statistics] where a run's curves.csv has it."""
    rows = {}
    for method, runs in usable.items():
        traces = [t for t in (run_over_training(r.path) for r in runs) if t is not None]
        if not traces:
            continue
        # N/A: the scheme has no KL term; "not comparable": Walker's sum of per-step KLs.
        status = sorted(str(s) for r in runs if (s := cell_status(r, "kl_train")))
        traced = ("kl", "diversity") + (
            ("gate_open",) if any(v is not None for t in traces for v in t["gate_open"]) else ()
        )
        rows[method] = {
            "fractions": list(FRACTIONS),
            "kl_status": status[0] if status else None,
            **{key: statistics([t[key] for t in traces]) for key in ("last_step", "kl_lowest", "kl_lowest_step")},
            **{key: [statistics([t[key][i] for t in traces]) for i in range(len(FRACTIONS))] for key in traced},
        }
    return rows


def summarise(results: Sequence[Result], settings: Sequence[str]) -> dict:
    """The summary of every (setting, dataset) with usable results: see the module docstring."""
    summary: dict = {"settings": {}}
    for setting in settings:
        datasets = {}
        for dataset in sorted({r.dataset for r in results if r.dataset and r.status == "ok"}):
            usable = {m: select(results, m, dataset, setting)[0] for m in methods_of(results, dataset, setting)}
            if not any(not r.baseline for runs in usable.values() for r in runs):
                continue
            schemes = {m: runs for m, runs in usable.items() if not any(r.baseline for r in runs)}
            datasets[dataset] = {
                "seeds": {m: sorted(r.seed for r in runs if r.seed is not None) for m, runs in usable.items()},
                "decomposition": metric_rows(schemes, DECOMPOSITION),
                "posterior": metric_rows(schemes, POSTERIOR),
                "noise_weights": metric_rows(schemes, NOISE_WEIGHTS),
                "accuracy": metric_rows(usable, ACCURACY),
                "euler_wins": euler_wins(usable),
                "over_training": over_training(schemes),
            }
        if datasets:
            summary["settings"][setting] = datasets
    return summary


# ------------------------------------------------------------------------------ rendering


def cell(stats: dict, digits: int = 3) -> str:
    if not stats or not stats["n"]:
        return ""
    mean = f"{stats['mean']:.{digits}g}"
    return f"{mean} ± {stats['std']:.2g} ({stats['n']})" if stats["std"] is not None else f"{mean} ({stats['n']})"


def step_cell(stats: dict) -> str:
    """A cell of training steps: whole numbers."""
    if not stats["n"]:
        return ""
    spread = f" ± {stats['std']:.0f}" if stats["std"] is not None else ""
    return f"{stats['mean']:.0f}{spread} ({stats['n']})"


def metric_table(rows: dict[str, dict], keys: Sequence[str]) -> list[str]:
    lines = ["| method | " + " | ".join(keys) + " |", "|---" * (len(keys) + 1) + "|"]
    lines += [f"| {methods.label(m)} | " + " | ".join(cell(row[k]) for k in keys) + " |" for m, row in rows.items()]
    return lines


def wins_table(wins: dict[str, dict[str, dict]], scope: str) -> list[str]:
    names = list(wins)
    lines = ["| lower than → | " + " | ".join(methods.label(b) for b in names) + " |", "|---" * (len(names) + 1) + "|"]
    for a in names:
        entries = ["" if a == b else f"{wins[a][b][scope]['lower']} of {wins[a][b][scope]['cells']}" for b in names]
        lines.append(f"| {methods.label(a)} | " + " | ".join(entries) + " |")
    return lines


def training_table(rows: dict[str, dict]) -> list[str]:
    header = " | ".join(f"{int(f * 100)} %" for f in FRACTIONS)
    lines = [
        f"| method | quantity | {header} | lowest after the highest (at step) |",
        "|---" * (len(FRACTIONS) + 3) + "|",
    ]
    for method, row in rows.items():
        kl_name = "training KL of the epoch" + (f" ({row['kl_status']})" if row["kl_status"] else "")
        lowest = f"{cell(row['kl_lowest'])} (at {step_cell(row['kl_lowest_step'])})" if row["kl_lowest"]["n"] else ""
        for key, name, last in (
            ("kl", kl_name, lowest),
            ("diversity", "diversity of the checkpoint", ""),
            ("gate_open", "fraction of g's units open under the prior", ""),
        ):
            if key == "kl" and row["kl_status"] == "N/A":
                continue
            if any(s["n"] for s in row.get(key, ())):
                cells = " | ".join(cell(s) for s in row[key])
                lines.append(f"| {methods.label(method)} | {name} | {cells} | {last} |")
    return lines


def to_markdown(summary: dict, command: str) -> str:
    lines = [
        "# Summary: decompositions, posteriors, win counts and training traces",
        "",
        f"Generated by `{command}` from the same runs as the tables (`stochmotion.reports.summary`).",
        "Cells: mean ± std (n seeds) of the runs a table cell of the method uses.",
    ]
    for setting, datasets in summary["settings"].items():
        for dataset, parts in datasets.items():
            lines += ["", f"## {setting}, {dataset}", ""]
            if parts["decomposition"]:
                lines += ["Diversity, and with only z or only the index sets varied:", ""]
                lines += metric_table(parts["decomposition"], DECOMPOSITION) + [""]
            if parts["posterior"]:
                lines += ["The posterior: KL on test windows and on the fixed training windows (Tr KL):", ""]
                lines += metric_table(parts["posterior"], POSTERIOR) + [""]
            if parts["noise_weights"]:
                lines += [
                    "The weights acting on z and on the condition (SPEC 5; z's through g for Mix-and-Match and Yan):",
                    "",
                ]
                lines += metric_table(parts["noise_weights"], NOISE_WEIGHTS) + [""]
            if parts["accuracy"]:
                lines += (
                    ["Sample accuracy of the K samples (metres):", ""]
                    + metric_table(parts["accuracy"], ACCURACY)
                    + [""]
                )
            if parts["euler_wins"]:
                for scope, title in (("paper_actions", "the paper's actions"), ("all_actions", "every action")):
                    lines += [
                        f"Euler-angle error, cells (action, horizon) of {title} where the row's seed mean "
                        "is lower than the column's:",
                        "",
                    ]
                    lines += wins_table(parts["euler_wins"], scope) + [""]
            if parts["over_training"]:
                steps = ", ".join(
                    f"{methods.label(m)} {step_cell(r['last_step'])}" for m, r in parts["over_training"].items()
                )
                lines += [f"Over training, at fractions of each run's last logged step ({steps}):", ""]
                lines += training_table(parts["over_training"]) + [""]
    return "\n".join(lines).rstrip() + "\n"


def write_summary(results: Sequence[Result], settings: Sequence[str], out: Path, command: str) -> list[Path]:
    summary = summarise(results, settings)
    json_path, md_path = out / SUMMARY_JSON, out / SUMMARY_MD
    json_path.write_text(json.dumps({"command": command, **summary}, indent=1, sort_keys=False) + "\n")
    md_path.write_text(to_markdown(summary, command))
    return [md_path, json_path]
