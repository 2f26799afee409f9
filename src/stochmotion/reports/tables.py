"""Reports from finished runs (`make tables`): Tables 1-3, Figures 4-6 and an animated GIF.

    python -m stochmotion.reports --runs runs --out reports

Reads every result below RUNS: training runs (a `config.yaml`, evaluated into `eval/`), failed
jobs of a multirun (`failure.json`) and evaluated baselines (a `metrics.json` of evaluate.py).
Writes into OUT:

- `table1.{md,tex,csv}`: quality and diversity of the four stochastic schemes on Human3.6M
  and CMU (Diversity, Quality, conditional Inception Score, test ELBO and KL, training KL);
- `table2.{md,tex,csv}`: their best-of-K Euler-angle error (S-MSE, K = euler_k, 50 by default)
  on the standard Human3.6M windows, per action and horizon (80 to 1000 ms);
- `table3.{md,tex,csv}`: the same for the zero-velocity baseline, the deterministic GRU and
  Mix-and-Match;
- in each of the three, above the computed rows, the published rows of the literature CSV
  (`--literature`, default reports/literature.csv), each marked "reported" with its citation,
  its numbers written as there, and the file's notes on the whole table beside them;
- `euler_error.{md,csv}`: every evaluated result's Euler error per action, with its run;
- `fig4_samples.png`, `samples.gif`, `fig5_latent_diversity.png`, `fig6_diversity_quality.png`
  (`stochmotion.reports.figures`);
- `index.md`: what was written, the settings and runs it comes from, and every missing, failed,
  incomplete, unevaluated or unreadable result.

Existing reports in OUT are not replaced without `--force` (`make tables FORCE=1`).
Cells are the mean over seeds, with the sample std when there are several. Runs are grouped
by setting (the training experiment, e.g. cpu_small or paper), one table per setting; a setting
holds at most one run per (method, dataset, seed), the latest that finished. A cell without a
number says why (failed, incomplete, not evaluated, missing, or the metric's own reason from
metrics.json `notes`) in a numbered note that names the run directory: never a crash, never a
silent zero. Every row's notes list the runs and seeds it comes from.
"""

from __future__ import annotations

import argparse
import csv
import math
import sys
from collections.abc import Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import pandas as pd

from stochmotion import methods
from stochmotion.files import shown
from stochmotion.project import ProjectRootError, default_literature, project_root
from stochmotion.reports.discovery import Result, collect

HORIZONS_MS = ("80", "160", "320", "400", "560", "1000")
STANDARD_ACTIONS = ("walking", "eating", "smoking", "discussion")
DATASET_LABELS = {"h36m": "Human3.6M", "cmu": "CMU Mocap", "synthetic": "synthetic"}
LITERATURE_COLUMNS = ("table", "dataset", "method", "action", "metric", "value", "citation", "source_table", "note")
FIGURE_FILES = ("fig4_samples.png", "samples.gif", "fig5_latent_diversity.png", "fig6_diversity_quality.png")
OUTPUT_FILES = (
    *(f"table{i}.{ext}" for i in (1, 2, 3) for ext in ("md", "tex", "csv")),
    "euler_error.md",
    "euler_error.csv",
    "claims.md",
    "claims.csv",
    *FIGURE_FILES,
    "index.md",
)


# ------------------------------------------------------------------------------ cells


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
            statuses.add((r.metrics.get("cell_status") or {}).get(key[0]))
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


# ------------------------------------------------------------------------------ tables


@dataclass(frozen=True)
class Column:
    key: str  # the column's name in the CSV
    label: str
    metric: tuple[str, ...]  # path into metrics.json
    digits: int = 2
    fmt: str | None = None  # a format spec replacing the fixed `digits` (e.g. ".3g", ",.0f")


@dataclass(frozen=True)
class Group:
    key: str
    label: str
    dataset: str
    columns: tuple[Column, ...]


@dataclass(frozen=True)
class TableSpec:
    name: str
    title: str
    caption: str
    rows: tuple[str, ...]  # methods, computed
    groups: tuple[Group, ...]
    literature_metric: str = "column"  # how literature rows address a column: by the column key
    # Computed rows that are not methods but what a metric gives real motion and the simplest
    # predictor (Table 1's Quality must be about 0.5 for real motion, far lower for zero velocity).
    references: tuple[str, ...] = ()


def table1_spec() -> TableSpec:
    columns = (
        Column("diversity", "Diversity", ("diversity",), 3),
        Column("quality", "Quality", ("quality",), 3),
        Column("inception_score", "IS", ("inception_score", "mean"), 2),
        Column("elbo", "ELBO", ("elbo",), 1),
        Column("kl_test", "KL", ("kl_test",), 2),
        Column("kl_train", "Tr KL", ("kl_train",), 2),
        Column("parameters", "Params", ("parameters_sampling",), 0, ",.0f"),
        Column("noise_weight_ratio", "Noise / cond. weights", ("noise_weight_ratio",), 3, ".3g"),
    )
    return TableSpec(
        "table1",
        "Table 1: quality and diversity of the stochastic schemes",
        "Diversity in the model's output space (higher: more diverse), Quality = 1 - held-out accuracy of a "
        "real-vs-generated classifier (0.5: indistinguishable), conditional Inception Score (IS), test ELBO "
        "(reconstruction + KL, lower is better) with its KL, the training KL of the evaluated model (Tr KL: KL "
        "without the annealing weight on a fixed, seeded set of training windows), the parameters used at "
        "sampling (Params) and the norm of the weights acting on z over that of the weights acting on the "
        "condition (SPEC 5; through g's weights and bias for Mix-and-Match and Yan; the paper's text gives "
        "0.008 / 232.85 for the concatenation model); SPEC 5. Every column of a row comes from one checkpoint "
        "of each run. N/A: the scheme has no posterior, hence no KL; not comparable: Walker's KL is a sum of "
        "per-step KLs (its values in the notes). Reference rows, computed by the same code: real test motion "
        "offered as a method's samples (`baseline=real_motion`; its Quality must be about 0.5) and the "
        "zero-velocity baseline.",
        methods.rows_of("table1"),
        tuple(Group(d, DATASET_LABELS[d], d, columns) for d in ("h36m", "cmu")),
        references=methods.references_of("table1"),
    )


def euler_groups(actions: Sequence[str], horizons: Sequence[str]) -> tuple[Group, ...]:
    return tuple(
        Group(a, a, "h36m", tuple(Column(ms, f"{ms}", ("euler_error", a, ms), 2) for ms in horizons)) for a in actions
    )


def table2_spec(actions: Sequence[str], horizons: Sequence[str]) -> TableSpec:
    return TableSpec(
        "table2",
        "Table 2: best-of-K Euler-angle error of the stochastic schemes on Human3.6M",
        "S-MSE (SPEC 5): per standard window (SPEC 4.1) the sample of lowest mean error over the 25 evaluated "
        "frames, out of K = euler_k samples; Euler-angle error (radians) at each horizon (ms), mean over 8 windows.",
        methods.rows_of("table2"),
        euler_groups(actions, horizons),
    )


def table3_spec(actions: Sequence[str], horizons: Sequence[str]) -> TableSpec:
    return TableSpec(
        "table3",
        "Table 3: Euler-angle error beside deterministic methods on Human3.6M",
        "Computed rows: the zero-velocity baseline, the deterministic GRU (conditioning=none) and Mix-and-Match "
        "(best of K = euler_k samples). Reported rows: numbers published by others, read from the literature CSV, "
        "with their citations; they come from other code and training budgets.",
        methods.rows_of("table3"),
        euler_groups(actions, horizons),
    )


def decimals(text: str) -> int | None:
    """Decimals written in a number's text: "0.51" -> 2, "7" -> 0; None for "1e-3"."""
    if "e" in text.lower():
        return None
    return len(text.split(".", 1)[1]) if "." in text else 0


def read_literature(path: Path | None) -> tuple[list[dict], list[str]]:
    """Rows of the literature CSV, and problems reading it (never an exception).

    A row without a method is a note on its whole table (its `note`; no value). A number keeps,
    as `digits`, the decimals it is written with, so that a table shows it as published.
    """
    if path is None:
        return [], []
    if not path.is_file():
        return [], [f"literature file `{path}` not found: no reported rows"]
    try:
        with open(path, newline="") as stream:
            rows = [r for r in csv.DictReader(line for line in stream if not line.startswith("#"))]
    except (OSError, csv.Error) as error:
        return [], [f"literature file `{path}` unreadable: {error}"]
    if rows and set(LITERATURE_COLUMNS) - set(rows[0]):
        return [], [f"literature file `{path}` lacks columns {sorted(set(LITERATURE_COLUMNS) - set(rows[0]))}"]
    good, problems = [], []
    for i, row in enumerate(rows, start=2):
        if not row["method"]:
            good.append({**row, "value": None, "digits": None})
            continue
        try:
            row["value"], row["digits"] = float(row["value"]), decimals(row["value"].strip())
            good.append(row)
        except ValueError:
            problems.append(f"literature file `{path}`, line {i}: value {row['value']!r} is not a number; row skipped")
    return good, problems


def literature_rows(spec: TableSpec, literature: Sequence[dict]) -> list[Row]:
    """The reported rows of a table, one per (method, citation), in the file's order.

    A note that every number of a row shares is the row's, with its source; a note that only
    some have (e.g. the printed std of one Inception Score) is on those cells.
    """
    entries: dict[tuple[str, str], list[dict]] = {}
    for entry in (e for e in literature if e["table"] == spec.name and e["method"]):
        entries.setdefault((entry["method"], entry["citation"]), []).append(entry)
    rows: list[Row] = []
    for (method, citation), found in entries.items():
        row = Row(f"reported:{len(rows)}", method, "reported", {}, citation=citation)
        notes = {e["note"] for e in found}
        shared = notes.pop() if len(notes) == 1 else ""
        for entry in found:
            for group in spec.groups:
                if group.dataset != entry["dataset"] or (entry["action"] and entry["action"] != group.key):
                    continue
                for column in (c for c in group.columns if c.key == entry["metric"]):
                    where = f"{citation}, {entry['source_table']}" + (f" ({shared})" if shared else "")
                    if where not in row.provenance:
                        row.provenance.append(where)
                    cell_notes = [entry["note"]] if entry["note"] and not shared else []
                    row.cells[(group.key, column.key)] = Cell(
                        entry["value"], None, 1, "reported", cell_notes, entry["digits"]
                    )
        for group in spec.groups:
            for column in group.columns:
                row.cells.setdefault((group.key, column.key), Cell(status="not reported"))
        rows.append(row)
    return rows


def literature_notes(spec: TableSpec, literature: Sequence[dict]) -> list[str]:
    """The literature's notes on a whole table, each with its source."""
    return [
        f"{e['note']} ({e['citation']}, {e['source_table']})" if e["citation"] else e["note"]
        for e in literature
        if e["table"] == spec.name and not e["method"] and e["note"]
    ]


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


def has_results(method: str, results: Sequence[Result], setting: str) -> bool:
    return any(r.method == method and (r.baseline or r.setting == setting) for r in results)


def computed_rows(spec: TableSpec, results: Sequence[Result], setting: str) -> list[Row]:
    rows = []
    for method in (*spec.rows, *spec.references):
        if methods.is_ablation(method) and not has_results(method, results, setting):
            continue  # an ablation has a row only where it was run
        label = methods.label(method) + (" (reference)" if method in spec.references else "")
        row = Row(method, label, "computed", {})
        for group in spec.groups:
            usable, problems = select(results, method, group.dataset, setting)
            for column in group.columns:
                row.cells[(group.key, column.key)] = make_cell(usable, problems, column.metric, method, group.dataset)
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


def cell_marks(table: Table, cell: Cell) -> list[int]:
    return [table.note_number(t) for t in cell.notes]


def number(value: float, digits: int, fmt: str | None = None) -> str:
    return f"{value:{fmt}}" if fmt else f"{value:.{digits}f}"


def cell_text(
    table: Table, cell: Cell, digits: int, plus_minus: str = "±", fmt: str | None = None
) -> tuple[str, list[int]]:
    """(the cell's text, its note numbers): mean ± std (n seeds) for a computed cell."""
    marks = cell_marks(table, cell)
    if cell.mean is None:
        return cell.status, marks
    if cell.digits is not None:  # a reported number, as published
        return number(cell.mean, cell.digits), marks
    text = number(cell.mean, digits, fmt)
    if cell.std is not None:
        text += f" {plus_minus} {number(cell.std, digits, fmt)}"
    return f"{text} ({cell.n})", marks


def columns_of(spec: TableSpec) -> list[tuple[Group, Column]]:
    return [(g, c) for g in spec.groups for c in g.columns]


def row_name(row: Row) -> str:
    return f"{row.label} (reported)" if row.source == "reported" else row.label


def row_label(row: Row) -> str:
    return row_name(row) + "".join(f" [{m}]" for m in row.marks)


def to_markdown(tables: Sequence[Table]) -> str:
    spec = tables[0].spec
    lines = [
        f"# {spec.title}",
        "",
        spec.caption,
        "",
        "Cells: mean over seeds ± sample std when several seeds exist, with the number of seeds in "
        "parentheses. A cell without a number says why; numbers in brackets refer to the notes below each table.",
        "",
    ]
    lines += [line for note in tables[0].reported_notes for line in (f"Reported rows: {note}", "")]
    for table in tables:
        lines += [f"## Setting: {table.setting}", ""]
        if table.checkpoints:
            lines += [table.checkpoints, ""]
        header = ["method"] + [f"{g.label} {c.label}" for g, c in columns_of(spec)]
        lines += ["| " + " | ".join(header) + " |", "|---" * len(header) + "|"]
        for row in table.rows:
            cells = []
            for group, column in columns_of(spec):
                text, marks = cell_text(table, row.cells[(group.key, column.key)], column.digits, fmt=column.fmt)
                cells.append(text + "".join(f" [{m}]" for m in marks))
            lines.append(f"| {row_label(row)} | " + " | ".join(cells) + " |")
        lines += ["", "Sources:", ""]
        for row in table.rows:
            if row.source == "computed":
                for line in row.provenance or ["no usable run"]:
                    lines.append(f"- {row.label}: {line}")
        if table.notes:
            lines += ["", "Notes:", ""] + [f"{i}. {text}" for i, text in enumerate(table.notes, start=1)]
        lines.append("")
    return "\n".join(lines)


def latex_escape(text: str) -> str:
    replace = {
        "\\": r"\textbackslash{}",
        "&": r"\&",
        "%": r"\%",
        "$": r"\$",
        "#": r"\#",
        "_": r"\_",
        "{": r"\{",
        "}": r"\}",
        "~": r"\textasciitilde{}",
        "^": r"\textasciicircum{}",
        "`": "",
    }
    return "".join(replace.get(ch, ch) for ch in text)


def to_latex(tables: Sequence[Table]) -> str:
    spec = tables[0].spec
    out = [f"% {spec.title}; generated by python -m stochmotion.reports (booktabs)"]
    for table in tables:
        n = len(columns_of(spec))
        out += [r"\begin{table*}[t]", r"\centering", r"\small", r"\begin{tabular}{l" + "c" * n + "}", r"\toprule"]
        out.append(
            " & "
            + " & ".join(rf"\multicolumn{{{len(g.columns)}}}{{c}}{{{latex_escape(g.label)}}}" for g in spec.groups)
            + r" \\"
        )
        start, rules = 2, []
        for g in spec.groups:
            rules.append(rf"\cmidrule(lr){{{start}-{start + len(g.columns) - 1}}}")
            start += len(g.columns)
        out.append(" ".join(rules))
        out.append("Method & " + " & ".join(latex_escape(c.label) for _, c in columns_of(spec)) + r" \\")
        out.append(r"\midrule")
        for i, row in enumerate(table.rows):
            if i and row.source != table.rows[i - 1].source:
                out.append(r"\midrule")
            cells = []
            for group, column in columns_of(spec):
                text, marks = cell_text(
                    table, row.cells[(group.key, column.key)], column.digits, plus_minus="$\\pm$", fmt=column.fmt
                )
                text = (
                    text
                    if "$" in text or text[:1].isdigit() or text[:1] == "-"
                    else rf"\textit{{{latex_escape(text)}}}"
                )
                cells.append(text + (rf"\textsuperscript{{{','.join(map(str, marks))}}}" if marks else ""))
            label = latex_escape(row_name(row)) + (
                rf"\textsuperscript{{{','.join(map(str, row.marks))}}}" if row.marks else ""
            )
            out.append(f"{label} & " + " & ".join(cells) + r" \\")
        caption = " ".join(
            [spec.caption, table.checkpoints] + [f"Reported rows: {note}" for note in table.reported_notes]
        )
        out += [
            r"\bottomrule",
            r"\end{tabular}",
            rf"\caption{{{latex_escape(spec.title)} (setting: {latex_escape(table.setting)}). "
            rf"{latex_escape(caption)}}}",
        ]
        if table.notes:
            out.append(
                r"\par\footnotesize " + " ".join(f"{i}. {latex_escape(t)}" for i, t in enumerate(table.notes, start=1))
            )
        out += [r"\end{table*}", ""]
    return "\n".join(out)


def to_csv(tables: Sequence[Table], path: Path) -> None:
    """One line per row, per cell `<group>/<column>` (mean), `/std`, `/n`, `/status`, and `/values` and
    `/seeds` (each seed's value and the seeds, `;`-separated, in the same order: what the claims'
    intervals are computed from, `stochmotion.reports.claims`)."""
    spec = tables[0].spec
    fields = ["setting", "method", "label", "source", "citation"]
    for group, column in columns_of(spec):
        base = f"{group.key}/{column.key}"
        fields += [base, f"{base}/std", f"{base}/n", f"{base}/status", f"{base}/values", f"{base}/seeds"]
    fields += ["sources", "notes"]
    with open(path, "w", newline="") as stream:
        writer = csv.DictWriter(stream, fieldnames=fields)
        writer.writeheader()
        for table in tables:
            for row in table.rows:
                line: dict[str, Any] = {
                    "setting": table.setting,
                    "method": row.key,
                    "label": row.label,
                    "source": row.source,
                    "citation": row.citation,
                    "sources": "; ".join(row.provenance),
                }
                notes = []
                for group, column in columns_of(spec):
                    cell, base = row.cells[(group.key, column.key)], f"{group.key}/{column.key}"
                    line.update(
                        {
                            base: cell.mean,
                            f"{base}/std": cell.std,
                            f"{base}/n": cell.n or None,
                            f"{base}/status": cell.status,
                            f"{base}/values": ";".join(repr(v) for v in cell.values),
                            f"{base}/seeds": ";".join(str(seed) for seed in cell.seeds),
                        }
                    )
                    notes += [t for t in cell.notes if t not in notes]
                table_notes = table.reported_notes if row.source == "reported" else []
                line["notes"] = " | ".join(table_notes + [table.notes[m - 1] for m in row.marks] + notes)
                writer.writerow(line)


def write_table(tables: Sequence[Table], out: Path) -> list[Path]:
    name = tables[0].spec.name
    paths = [out / f"{name}.md", out / f"{name}.tex", out / f"{name}.csv"]
    paths[0].write_text(to_markdown(tables))
    paths[1].write_text(to_latex(tables))
    to_csv(tables, paths[2])
    return paths


# ------------------------------------------------------------------------------ Euler listing


def euler_listing(results: Sequence[Result]) -> pd.DataFrame:
    """One row per (evaluated result, action) with the Euler error at each horizon and its run."""
    rows = []
    for r in results:
        if r.status != "ok":
            continue
        assert r.metrics is not None, "a usable result (status ok) has its metrics.json"
        for action, errors in (r.metrics.get("euler_error") or {}).items():
            rows.append(
                {
                    "setting": r.setting or "-",
                    "method": r.method,
                    "dataset": r.dataset,
                    "seed": r.seed,
                    "action": action,
                    **{ms: (errors or {}).get(ms) for ms in HORIZONS_MS},
                    "run": shown(r.path),
                }
            )
    return pd.DataFrame(rows, columns=["setting", "method", "dataset", "seed", "action", *HORIZONS_MS, "run"])


def write_euler_table(table: pd.DataFrame, without_numbers: Sequence[Result], out: Path) -> list[Path]:
    csv_path, md_path = out / "euler_error.csv", out / "euler_error.md"
    table.to_csv(csv_path, index=False, float_format="%.4f")
    lines = [
        "# Euler-angle error (radians) on the standard test windows",
        "",
        "Every evaluated result, per action and horizon (ms): best of K = euler_k samples for stochastic "
        "methods. Each block names the run it comes from.",
        "",
    ]
    if table.empty:
        lines.append("No evaluated run with an Euler error was found.")
    for (dataset, method, run), group in table.groupby(["dataset", "method", "run"], sort=True):
        lines += [
            f"## {dataset}: {method}",
            "",
            f"Run: `{run}`",
            "",
            "| action | " + " | ".join(f"{ms} ms" for ms in HORIZONS_MS) + " |",
        ]
        lines.append("|---" * (len(HORIZONS_MS) + 1) + "|")
        for action, errors in zip(group["action"], group[list(HORIZONS_MS)].to_numpy()):
            lines.append(f"| {action} | " + " | ".join("n/a" if pd.isna(e) else f"{e:.2f}" for e in errors) + " |")
        lines.append("")
    if without_numbers:
        lines += ["## Results without numbers", "", "Failed, unfinished, unevaluated or unreadable:", ""]
        lines += [f"- {r.method or '?'} / {r.dataset or '?'}: {r.describe()}" for r in without_numbers]
    md_path.write_text("\n".join(lines) + "\n")
    return [md_path, csv_path]


# ------------------------------------------------------------------------------ figures


def pick_samples(results: Sequence[Result], path: Path | None) -> Result | None:
    """The result Fig. 4 and the GIF show: `path` if given, else a method of conf/ with fig4
    (Mix-and-Match) on Human3.6M, lowest seed; failing that, another trained scheme."""
    with_samples = [r for r in results if r.samples is not None and r.method and r.dataset]
    if path is not None:
        return next((r for r in with_samples if r.path.resolve() == path.resolve()), None)
    featured, trained = methods.drawn_in("fig4"), methods.schemes()

    def preference(r: Result) -> tuple:
        return (r.method not in featured, r.dataset != "h36m", r.method not in trained, r.setting, r.seed or 0)

    return min(with_samples, key=preference, default=None)


def draw_figures(
    results: Sequence[Result], out: Path, samples_run: Path | None, condition: int | None
) -> tuple[list[Path], list[str]]:
    from stochmotion.reports import figures as F

    paths, problems = [], []
    chosen = pick_samples(results, samples_run)
    if chosen is None:
        reason = (
            f"no evaluated run at {samples_run}" if samples_run else "no evaluated result with a samples.npz was found"
        )
        paths += [F.placeholder(out / "fig4_samples.png", "Fig. 4: samples of one condition", [reason])]
        problems.append(f"fig4 and samples.gif: {reason}")
    else:
        samples, dataset, method = chosen.samples, chosen.dataset, chosen.method
        assert samples is not None and dataset and method, "pick_samples picks a result with all three"
        for draw, name, title in (
            (F.fig4_samples, "fig4_samples.png", "Fig. 4: samples of one condition"),
            (F.samples_gif, "samples.gif", None),
        ):
            try:
                paths.append(draw(samples, dataset, method, out / name, condition))
            except (OSError, ValueError, KeyError) as error:  # a damaged samples.npz or a bad --condition
                reason = f"{name}: cannot draw `{chosen.samples}`: {type(error).__name__}: {error}"
                problems.append(reason)
                if title:
                    paths.append(F.placeholder(out / name, title, [reason]))
    curves = [
        F.Curve(r.method, r.dataset, r.seed, r.curves)
        for r in results
        if r.curves is not None and r.method and r.dataset and r.status in ("ok", "not evaluated")
    ]
    for plot, name in (
        (F.fig5_latent_diversity, "fig5_latent_diversity.png"),
        (F.fig6_diversity_quality, "fig6_diversity_quality.png"),
    ):
        path, missing, drawn = plot(curves, out / name)
        paths.append(path)
        if drawn:
            problems.append(f"{name.split('_')[0]} draws {', '.join(methods.label(m) for m in drawn)}")
        problems += missing
    if chosen is not None:
        problems.insert(0, f"fig4 and samples.gif show `{shown(chosen.path)}` ({chosen.method} on {chosen.dataset})")
    return paths, problems


# ------------------------------------------------------------------------------ entry


def first_of_each(found: Sequence[Sequence[Result]]) -> list[Result]:
    """The results of several folders, a run that is in an earlier folder left out of the later
    ones (its archive and its live directory): the tables name the first, archived copy."""
    seen: set[tuple] = set()
    kept: list[Result] = []
    for results in found:
        keys = {(r.baseline, r.method, r.dataset, r.seed, r.setting) for r in results if r.method}
        kept += [r for r in results if (r.baseline, r.method, r.dataset, r.seed, r.setting) not in seen]
        seen |= keys
    return kept


def claims_for(out: Path, problems: list[str]) -> list[Path]:
    """OUT/claims.{md,csv}: the paper's claims (reports/claims.yaml) judged on the tables just written."""
    from stochmotion.reports import claims

    try:
        path = project_root((str(claims.CLAIMS_FILE),)) / claims.CLAIMS_FILE
        return claims.write_claims(claims.evaluate_claims(claims.read_claims(path), out), out, out)
    except (ProjectRootError, OSError, ValueError) as error:
        problems.append(f"no claims.md: {error}")
        return []


def settings_of(results: Sequence[Result], only: str | None) -> list[str]:
    found = sorted({r.setting for r in results if not r.baseline and r.setting})
    if only:
        return [only]
    return found or ["default"]


def write_index(
    out: Path,
    runs: Sequence[Path],
    written: Sequence[Path],
    results: Sequence[Result],
    settings: Sequence[str],
    figure_notes: Sequence[str],
    literature_problems: Sequence[str],
) -> Path:
    counts = pd.Series([r.status for r in results]).value_counts().to_dict() if results else {}
    lines = [
        "# Reports",
        "",
        f"Generated by `python -m stochmotion.reports --runs {' '.join(shown(r) for r in runs)} --out {shown(out)}`.",
        "",
        f"Settings: {', '.join(settings)}. Results found: {len(results)} "
        f"({', '.join(f'{v} {k}' for k, v in sorted(counts.items())) or 'none'}).",
        "",
        "## Files",
        "",
    ]
    lines += [f"- [{p.name}]({p.name})" for p in written]
    if (out / "REPRODUCTION.md").is_file():
        lines.append(
            "- [REPRODUCTION.md](REPRODUCTION.md): how these files were made (commands, commit, machine, wall times)"
        )
    problems = [r for r in results if r.status != "ok"]
    lines += ["", "## Results without numbers", ""]
    lines += [f"- {r.method or '?'} / {r.dataset or '?'} / seed {r.seed}: {r.describe()}" for r in problems] or [
        "None."
    ]
    lines += ["", "## Figures", ""] + [f"- {n}" for n in figure_notes]
    if literature_problems:
        lines += ["", "## Literature", ""] + [f"- {p}" for p in literature_problems]
    path = out / "index.md"
    path.write_text("\n".join(lines) + "\n")
    return path


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(prog="python -m stochmotion.reports", description=__doc__.split("\n\n")[0])
    parser.add_argument(
        "--runs",
        nargs="+",
        default=["runs"],
        help="folders searched for runs and evaluations (e.g. an archive, stochmotion.reports.archive, and live runs)",
    )
    parser.add_argument("--out", default="reports", help="folder the tables and figures are written to")
    parser.add_argument(
        "--literature",
        default=None,
        help="CSV of published numbers (default: reports/literature.csv of the checkout; '' for none)",
    )
    parser.add_argument("--setting", help="only runs of this training experiment (e.g. cpu_small)")
    parser.add_argument("--actions", default=",".join(STANDARD_ACTIONS), help="actions of Tables 2-3")
    parser.add_argument("--horizons", default=",".join(HORIZONS_MS), help="horizons (ms) of Tables 2-3")
    parser.add_argument("--samples-run", help="the run (or baseline folder) Fig. 4 and the GIF show")
    parser.add_argument("--condition", type=int, help="the condition of Fig. 4 and the GIF (default: median spread)")
    parser.add_argument("--no-figures", action="store_true")
    parser.add_argument("--force", action="store_true", help="replace the reports already in OUT")
    args = parser.parse_args(argv)
    runs, out = [Path(r) for r in args.runs], Path(args.out)
    for folder in runs:
        if not folder.is_dir():
            print(
                f"error: runs folder {folder} does not exist; train and evaluate first, or pass RUNS=dir",
                file=sys.stderr,
            )
            return 1
    try:  # the methods of each table come from the checkout's conf/ (stochmotion.methods)
        methods.registry()
    except (ProjectRootError, ValueError) as error:
        print(f"error: {error}", file=sys.stderr)
        return 1
    existing = [name for name in OUTPUT_FILES if (out / name).exists()]
    if existing and not args.force:
        print(
            f"error: {out} already holds reports ({', '.join(existing)}); replace them with --force "
            "(make tables FORCE=1) or choose another --out",
            file=sys.stderr,
        )
        return 1
    out.mkdir(parents=True, exist_ok=True)
    found = [collect(folder) for folder in runs]  # e.g. an archive and the live runs
    everything, results = [r for results in found for r in results], first_of_each(found)
    settings = settings_of(results, args.setting)
    source = default_literature() if args.literature is None else Path(args.literature) if args.literature else None
    literature, literature_problems = read_literature(source)
    actions, horizons = tuple(args.actions.split(",")), tuple(args.horizons.split(","))
    written = []
    for spec in (table1_spec(), table2_spec(actions, horizons), table3_spec(actions, horizons)):
        written += write_table([build_table(spec, results, s, literature) for s in settings], out)
    written += claims_for(out, literature_problems)
    without_numbers = [r for r in results if r.status != "ok"]
    written += write_euler_table(
        euler_listing([r for r in results if r.baseline or r.setting in settings]), without_numbers, out
    )
    figure_notes: list[str] = ["not drawn (--no-figures)"]
    if not args.no_figures:
        chosen = [r for r in everything if r.baseline or r.setting in settings]  # the live runs have the samples
        paths, figure_notes = draw_figures(
            chosen, out, Path(args.samples_run) if args.samples_run else None, args.condition
        )
        written += paths
    written.append(write_index(out, runs, written, results, settings, figure_notes, literature_problems))
    for path in written:
        print(path)
    problems = [r for r in results if r.status != "ok"]
    if problems:
        print(
            f"{len(problems)} result(s) without numbers are marked in the tables; see {out / 'index.md'}",
            file=sys.stderr,
        )
    return 0
