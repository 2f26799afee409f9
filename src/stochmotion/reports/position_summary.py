"""The position protocol's numbers for documents: position_summary.json beside its table (SPEC 4.4).

`python -m stochmotion.reports.positions` writes it with the table; the documents whose numbers
are read from it (reports/position_protocol/FINDINGS.md, through `stochmotion.reports.fill`) then
give our rows' means over seeds and the verdicts' intervals exactly as the table and claims.md do:

    {"command": ...,
     "rows": {<representation, in a few words: "root relative", "positions">:
              {<method>: {"label", "n", "seeds",
                          <subset>: {<metric>: {"mean", "std", "n", "low", "high", "values"}}}}},
     "verdicts": {<claim id>: {<group>: {"text", "better", "worse", "difference", "low", "high",
                                         "verdict"}}}}

`low` and `high` of a row's metric are the 95 % Student-t interval of its mean over seeds
(None below 2 seeds); a verdict's are those of its difference (`stochmotion.reports.position_claims`).
"""

from __future__ import annotations

import json
from collections.abc import Sequence
from pathlib import Path

from stochmotion.data.root_rotation import short_representation
from stochmotion.files import write_text_atomically
from stochmotion.reports.cells import Cell
from stochmotion.reports.claims import Verdict
from stochmotion.reports.intervals import mean_interval

SUMMARY_JSON = "position_summary.json"


def cell_summary(cell: Cell) -> dict:
    low, high = mean_interval(cell.values) or (None, None)
    return {"mean": cell.mean, "std": cell.std, "n": cell.n, "low": low, "high": high, "values": list(cell.values)}


def row_summary(row) -> dict:
    """One of our rows (`stochmotion.reports.positions.PositionRow`): its seeds and every cell."""
    entry: dict = {"label": row.label, "n": len(row.records), "seeds": [r.get("training_seed") for r in row.records]}
    for (subset, metric), cell in row.cells.items():
        entry.setdefault(subset, {})[metric] = cell_summary(cell)
    return entry


def verdict_summary(verdict: Verdict) -> dict:
    return {
        "text": verdict.claim.text,
        "better": {"mean": _mean(verdict.better), "n": len(verdict.better)},
        "worse": {"mean": _mean(verdict.worse), "n": len(verdict.worse)},
        "difference": verdict.difference,
        "low": verdict.low,
        "high": verdict.high,
        "verdict": verdict.verdict,
    }


def _mean(values: Sequence[float]) -> float | None:
    return sum(values) / len(values) if values else None


def summary(rows: Sequence, verdicts: Sequence[Verdict], command: str) -> dict:
    """The summary of the table's rows (ours only: the published are in table.csv) and its verdicts."""
    ours: dict = {}
    for row in (r for r in rows if r.source == "computed"):
        ours.setdefault(short_representation(row.representation), {})[row.method] = row_summary(row)
    judged: dict = {}
    for verdict in verdicts:
        judged.setdefault(verdict.claim.id, {})[verdict.group] = verdict_summary(verdict)
    return {"command": command, "rows": ours, "verdicts": judged}


def write_summary(rows: Sequence, verdicts: Sequence[Verdict], out: Path, command: str) -> Path:
    text = json.dumps(summary(rows, verdicts, command), indent=1, allow_nan=False) + "\n"
    return write_text_atomically(out / SUMMARY_JSON, text)
