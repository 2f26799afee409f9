"""Table cells from the runs' metrics.json: the mean ± std over seeds, n, each seed's value, or why none.

A cell is the mean over the seeds that have a finite value (the sample std when there are
several), with those values and seeds kept for the claims' intervals
(`stochmotion.reports.claims`). A cell without a number has a status that says why: the
scheme's own (`cell_status` of metrics.json, e.g. "N/A" or "not comparable"), failed,
incomplete, not evaluated, unreadable, unavailable or missing, and notes naming the runs.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass, field

import pandas as pd

from stochmotion.files import shown
from stochmotion.reports.discovery import Result


def lookup(metrics: dict, key: tuple[str, ...]):
    value = metrics
    for part in key:
        if not isinstance(value, dict) or part not in value:
            return None
        value = value[part]
    return value


def why_missing(metrics: dict, key: tuple[str, ...]) -> str:
    """Why metrics.json has no number at `key`: the evaluation's own note, else what is absent or null."""
    note = (metrics.get("notes") or {}).get(key[0])
    if note:
        return note
    value = metrics
    for depth, part in enumerate(key, start=1):
        if not isinstance(value, dict) or part not in value:
            if key[0] == "euler_error" and depth == 2 and isinstance(value, dict):  # every action with windows
                covered = ", ".join(sorted(value)) or "no action"
                return f"no {part} test windows in the evaluated release (it has {covered})"
            return f"{'.'.join(key[:depth])} is absent"
        value = value[part]
        if value is None:
            return f"{'.'.join(key[:depth])} is null"
    return f"{'.'.join(key)} is not a finite number ({value!r})"


@dataclass
class Cell:
    """One table cell: the mean (and std) over the seeds that have a value, or why there is none."""

    mean: float | None = None
    std: float | None = None
    n: int = 0
    status: str = (
        "ok"  # ok | reported | not reported | failed | incomplete | not evaluated | missing | unavailable | unreadable
    )
    notes: list[str] = field(default_factory=list)
    digits: int | None = None  # a reported number keeps the decimals of its source, not the column's
    values: list[float] = field(default_factory=list)  # a computed cell's value of each seed, in `seeds` order
    seeds: list = field(default_factory=list)


@dataclass
class Row:
    key: str  # method, or "reported:<n>" for a literature row
    label: str
    source: str  # computed | reported
    cells: dict[tuple[str, str], Cell]  # (group, column) -> Cell
    provenance: list[str] = field(default_factory=list)
    citation: str = ""
    marks: list[int] = field(default_factory=list)  # notes of the row itself (a reported row's sources)
    notes: list[str] = field(default_factory=list)  # a computed row's own notes (e.g. Barsoum's ||W||)


def select(results: Sequence[Result], method: str, dataset: str, setting: str) -> tuple[list[Result], list[Result]]:
    """(the usable results, one per seed, latest first; the problems nobody replaced) of a cell."""
    mine = [r for r in results if r.method == method and r.dataset == dataset and (r.baseline or r.setting == setting)]
    usable: dict = {}
    for r in sorted((r for r in mine if r.status == "ok"), key=lambda r: r.mtime, reverse=True):
        usable.setdefault(r.seed, r)
    problems = [r for r in mine if r.status != "ok" and r.seed not in usable]
    return list(usable.values()), problems


def cell_status(result: Result, key: str) -> str | None:
    """The scheme's own reason why `key` has no number in the result's metrics.json ("N/A", "not
    comparable"; its `cell_status`), or None."""
    return ((result.metrics or {}).get("cell_status") or {}).get(key)


def make_cell(
    usable: Sequence[Result], problems: Sequence[Result], key: tuple[str, ...], method: str, dataset: str
) -> Cell:
    values, seeds, reasons, statuses = [], [], [], set()
    own: dict[str, None] = {}  # the reasons themselves, without the file: one note for the seeds that share one
    for r in sorted(usable, key=lambda r: (r.seed is None, r.seed or 0)):
        assert r.metrics is not None, "a usable result (status ok) has its metrics.json"
        value = lookup(r.metrics, key)
        if isinstance(value, (int, float)) and math.isfinite(value):
            values.append(float(value))
            seeds.append(r.seed)
        else:
            reason = f"{method} / {dataset}: {why_missing(r.metrics, key)}"
            reasons.append(f"{reason} (`{shown(r.eval_dir / 'metrics.json')}`)")
            own[reason] = None
            # "N/A" or "not comparable": the scheme's own reason, the same for every seed
            statuses.add(cell_status(r, key[0]))
    problem_notes = [f"{method} / {dataset}: {r.describe()}" for r in problems]
    if not values and len(statuses) == 1 and None not in statuses:  # the scheme's status, whatever the other seeds
        return Cell(status=str(statuses.pop()), notes=list(own) + problem_notes)
    if values:
        series = pd.Series(values)
        std = float(series.std(ddof=1)) if len(values) > 1 else None
        notes = problem_notes + reasons  # seeds that failed or lack the metric are named, not hidden
        return Cell(float(series.mean()), std, len(values), "ok", notes, values=values, seeds=seeds)
    if problems:
        status = min((r.status for r in problems), key=("not evaluated", "incomplete", "failed", "unreadable").index)
        return Cell(status=status, notes=problem_notes + reasons)
    if reasons:
        return Cell(status="unavailable", notes=reasons)
    return Cell(status="missing", notes=[f"{method} / {dataset}: no run found"])
