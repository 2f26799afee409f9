"""Published numbers (reports/literature.csv, `--literature`): the reported rows of Tables 1-3.

A line of the CSV (columns `LITERATURE_COLUMNS`) is one published number: its table, dataset,
method, action (Tables 2-3), metric (a column key of the table's spec), value, citation, the
table of its source and a note; a line without a method is a note on its whole table. Each row
is marked "reported" with its citation, its numbers shown with the decimals they are written with.
"""

from __future__ import annotations

import csv
from collections.abc import Sequence
from pathlib import Path

from stochmotion.reports.cells import Cell, Row
from stochmotion.reports.tables import TableSpec

LITERATURE_COLUMNS = ("table", "dataset", "method", "action", "metric", "value", "citation", "source_table", "note")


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
