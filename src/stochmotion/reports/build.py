"""A table of one setting: its reported rows (the literature), its computed rows (the runs) and its notes.

Runs are grouped by setting (the training experiment, e.g. cpu_small or paper); a setting holds
at most one run per (method, dataset, seed), the latest that finished (`cells.select`). The
notes are numbered in reading order; every computed row lists the runs and seeds it comes from.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass, field

from stochmotion import methods
from stochmotion.files import shown
from stochmotion.reports.cells import Cell, Row, make_cell, select
from stochmotion.reports.classifiers import COLUMN as IS_COLUMN
from stochmotion.reports.classifiers import reference_classifier, same_classifier
from stochmotion.reports.discovery import Result
from stochmotion.reports.literature import literature_notes, literature_rows
from stochmotion.reports.tables import TableSpec


def weight_norm_note(method: str, dataset: str, usable: Sequence[Result]) -> str | None:
    """||W^{z->h}|| at initialisation and at the evaluated checkpoint, for a scheme that records both."""
    pairs: list[tuple[float, float]] = []
    for r in usable:
        norms = (r.metrics or {}).get("noise_weight_norms")
        initial, final = (norms.get("noise_initial"), norms.get("noise")) if isinstance(norms, dict) else (None, None)
        if isinstance(initial, float) and isinstance(final, float) and math.isfinite(initial):
            pairs.append((initial, final))
    if not pairs:
        return None
    initial, final = (sum(p[i] for p in pairs) / len(pairs) for i in (0, 1))
    seeds = f"mean over {len(pairs)} seeds" if len(pairs) > 1 else "one seed"
    return (
        f"{methods.label(method)} / {dataset}: ||W|| (z -> h) {initial:.3g} at initialisation, "
        f"{final:.3g} at the evaluated checkpoint ({seeds})"
    )


def column_cell(
    usable: Sequence[Result],
    problems: Sequence[Result],
    metric: tuple[str, ...],
    method: str,
    dataset: str,
    classifier: tuple | None,
) -> Cell:
    """`make_cell`, the Inception Score's from the evaluations of the table's one `classifier` only."""
    if metric[0] != IS_COLUMN:
        return make_cell(usable, problems, metric, method, dataset)
    kept, apart = same_classifier(usable, classifier)
    if apart and not kept:
        return Cell(status="unavailable", notes=apart)
    cell = make_cell(kept, problems, metric, method, dataset)
    cell.notes += apart
    return cell


def has_results(method: str, results: Sequence[Result], setting: str) -> bool:
    return any(r.method == method and (r.baseline or r.setting == setting) for r in results)


def computed_rows(spec: TableSpec, results: Sequence[Result], setting: str) -> list[Row]:
    rows = []
    references = {group.dataset: reference_classifier(results, group.dataset, setting) for group in spec.groups}
    for method in (*spec.rows, *spec.references):
        if methods.is_ablation(method) and not has_results(method, results, setting):
            continue  # an ablation has a row only where it was run
        label = methods.label(method) + (" (reference)" if method in spec.references else "")
        row = Row(method, label, "computed", {})
        for group in spec.groups:
            usable, problems = select(results, method, group.dataset, setting)
            for column in group.columns:
                row.cells[(group.key, column.key)] = column_cell(
                    usable, problems, column.metric, method, group.dataset, references[group.dataset]
                )
            note = weight_norm_note(method, group.dataset, usable) if spec.name == "table1" else None
            if note and note not in row.notes:
                row.notes.append(note)
            if usable:
                seeds = ", ".join(str(r.seed) for r in sorted(usable, key=lambda r: (r.seed is None, r.seed or 0)))
                runs = ", ".join(f"`{shown(r.path)}`" for r in usable)
                seeds = f"seed {seeds}" if len(usable) == 1 else f"seeds {seeds}"
                row.provenance.append(
                    f"{group.dataset}, {seeds}: {runs}" if not usable[0].baseline else f"{group.dataset}: {runs}"
                )
        provenance = dict.fromkeys(row.provenance)  # Euler groups share the dataset: list it once
        row.provenance = list(provenance)
        rows.append(row)
    return rows


@dataclass
class Table:
    spec: TableSpec
    setting: str
    rows: list[Row]
    notes: list[str] = field(default_factory=list)  # numbered footnotes
    reported_notes: list[str] = field(default_factory=list)  # the literature's notes on the reported rows
    checkpoints: str = ""  # which checkpoint the runs were evaluated at (`checkpoint_note`)

    def note_number(self, text: str) -> int:
        if text not in self.notes:
            self.notes.append(text)
        return self.notes.index(text) + 1


def build_table(spec: TableSpec, results: Sequence[Result], setting: str, literature: Sequence[dict]) -> Table:
    reported = literature_rows(spec, literature)
    table = Table(spec, setting, reported + computed_rows(spec, results, setting))
    table.reported_notes = literature_notes(spec, literature) if reported else []
    for row in table.rows:  # number the notes in reading order
        if row.source == "reported":
            row.marks = [table.note_number(f"{row.label}: reported in {where}") for where in row.provenance]
        row.marks += [table.note_number(text) for text in row.notes]
        for cell in row.cells.values():
            for text in cell.notes:
                table.note_number(text)
    table.checkpoints = checkpoint_note(results, setting)
    return table


CHOICES = {
    "last": "last.ckpt, the model at the end of training",
    "best": "best.ckpt, the lowest val/elbo",
    "explicit": "a checkpoint named on the command line",
}


def checkpoint_note(results: Sequence[Result], setting: str) -> str:
    """Which checkpoint the setting's evaluated runs used (`checkpoint_choice` of their metrics.json)."""
    used: dict[str, int] = {}
    for r in results:
        if r.status == "ok" and not r.baseline and r.setting == setting:
            choice = str((r.metrics or {}).get("checkpoint_choice") or "best (an evaluation from before the choice)")
            used[choice] = used.get(choice, 0) + 1
    if not used:
        return ""
    described = [f"{CHOICES.get(c, c)} ({n} run{'s' if n > 1 else ''})" for c, n in sorted(used.items())]
    return "Evaluated checkpoint of every run, all of a row's columns from it: " + "; ".join(described) + "."
