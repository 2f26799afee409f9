"""The Human3.6M position protocol's table and figure (SPEC 4.4): our records beside the published numbers.

    python -m stochmotion.reports.positions --records reports/position_protocol/runs \
        --out reports/position_protocol

The records are those of `python -m stochmotion.evaluation.positions`, one `position_protocol.json`
per run and per baseline in the reproduction's archive (`stochmotion.reports.position_records`).
`our_rows` gives one row per (method, representation): each metric's mean over the training
seeds, with n and, where n >= 2, the 95 % Student-t interval over seeds (`intervals.mean_interval`).
`published_rows` gives one row per published method of the `positions` table of
reports/literature.csv, each number as printed with its status. `write_outputs` writes table.md,
table.csv, table.tex and fig_apd_ade.png into the out folder, each naming the command that made
it and the records' commands and machines, the verdicts (claims.md, claims.csv:
`stochmotion.reports.position_claims`), position_summary.json (our rows and the verdicts for documents:
`stochmotion.reports.position_summary`) and fig_samples.png
(`stochmotion.reports.position_samples`) where the runs' samples are on this machine.

APD, ADE, FDE, MMADE and MMFDE are in metres (distances between the protocol's 48-vectors),
averaged over every test window of a record ("all", as HumanMAC and BeLFusion score them).
"""

from __future__ import annotations

import argparse
import csv
import math
import statistics
import sys
from collections.abc import Sequence
from dataclasses import dataclass, field
from pathlib import Path

from matplotlib.figure import Figure

from stochmotion import methods
from stochmotion.data import positions
from stochmotion.data.position_facts import COMPLETE_RELEASE_WINDOWS
from stochmotion.files import shown, write_text_atomically
from stochmotion.project import default_literature
from stochmotion.reports.cells import Cell, Row
from stochmotion.reports.figures import save, wrap
from stochmotion.reports.intervals import LEVEL, mean_interval
from stochmotion.reports.labels import place_labels
from stochmotion.reports.literature import read_literature
from stochmotion.reports.position_claims import SAME_AS, position_verdicts, write_position_claims
from stochmotion.reports.position_records import (
    RecordError,
    machine_text,
    other_classifiers,
    read_records,
    samples_entries,
    seed_text,
    source_line,
)
from stochmotion.reports.position_samples import draw_position_samples
from stochmotion.reports.position_summary import write_summary
from stochmotion.reports.render import latex_escape, number
from stochmotion.training.rundir import POSITIONS_FILE

METRICS, SUBSETS = positions.METRICS, positions.SUBSETS  # a record's metrics and windows
TABLE = "positions"  # the table name of these rows in reports/literature.csv
DIGITS = 3  # decimals of our numbers (the published keep theirs)
DASH = "—"  # a metric without a number
COMPLETE_WINDOWS = sum(COMPLETE_RELEASE_WINDOWS.values())  # 5168: the protocol's test windows
PUBLISHED_REPRESENTATION = "D3 positions"
FILES = ("table.md", "table.csv", "table.tex", "fig_apd_ade.png")
SAMPLES_FIGURE = "fig_samples.png"  # stochmotion.reports.position_samples


@dataclass
class PositionRow(Row):
    """A row of the table: ours (source "computed", cells over seeds) or published ("reported")."""

    method: str = ""
    representation: str = ""
    same_as: str = ""  # the other name of the same method: DLow's for ours, our method for DLow's
    records: list[dict] = field(default_factory=list)


def half_width(cell: Cell) -> float | None:
    """Half the width of a cell's interval over seeds (its units); None below 2 seeds."""
    ci = mean_interval(cell.values)
    return None if ci is None else (ci[1] - ci[0]) / 2


def seed_cell(pairs: Sequence[tuple[int | None, float]]) -> Cell:
    """The cell of (training seed, value) pairs: mean, sample std (n >= 2), n, values and seeds."""
    if not pairs:
        return Cell(status="missing")
    values = [v for _, v in pairs]
    std = statistics.stdev(values) if len(values) > 1 else None
    return Cell(statistics.fmean(values), std, len(values), "ok", values=values, seeds=[s for s, _ in pairs])


def our_rows(records: Sequence[dict]) -> list[PositionRow]:
    """One row per (method, representation): each metric's mean (std, values, seeds) over its seeds.

    Raises RecordError when two records of one row have the same training seed.
    """
    groups: dict[tuple[str, str], list[dict]] = {}
    apart = {id(r) for r in other_classifiers(records)}  # their FIDs are left out (table_notes)
    for record in records:
        representation = record.get("representation") or "representation not recorded"
        groups.setdefault((record["method"], representation), []).append(record)
    rows = []
    for (method, representation), found in sorted(
        groups.items(), key=lambda item: (methods.label(item[0][0]), item[0][1])
    ):
        seeds = [r.get("training_seed") for r in found]
        for seed in {s for s in seeds if seeds.count(s) > 1}:
            files = ", ".join(str(r["path"]) for r in found if r.get("training_seed") == seed)
            raise RecordError(f"{method} / {representation}: several records of one training seed ({seed}): {files}")
        found = sorted(found, key=lambda r: (r.get("training_seed") is None, r.get("training_seed") or 0))
        dlow = next((name for name, ours in SAME_AS.items() if ours == method), "")
        row = PositionRow(f"{method}|{representation}", methods.label(method), "computed", {}, method=method)
        row.representation, row.same_as, row.records = representation, dlow, found
        row.provenance = [source_line(r) for r in found]
        for subset in SUBSETS:
            for metric in METRICS:
                kept = [r for r in found if metric != "fid" or id(r) not in apart]
                read = [(r.get("training_seed"), (r["metrics"].get(subset) or {}).get(metric)) for r in kept]
                row.cells[(subset, metric)] = seed_cell([(s, v) for s, v in read if v is not None and math.isfinite(v)])
        rows.append(row)
    return rows


def published_rows(literature: Sequence[dict]) -> list[PositionRow]:
    """One row per (method, citation) of the literature's `positions` table, in the file's order.

    Each number keeps the decimals it is printed with and its status (the row's `note`) as its note.
    """
    rows: dict[tuple[str, str], PositionRow] = {}
    for entry in (e for e in literature if e["table"] == TABLE and e["method"]):
        key = (entry["method"], entry["citation"])
        if key not in rows:
            row = PositionRow(f"published:{len(rows)}", entry["method"], "reported", {}, citation=entry["citation"])
            row.method, row.representation = entry["method"], PUBLISHED_REPRESENTATION
            row.same_as = SAME_AS.get(entry["method"], "")
            rows[key] = row
        row, where = rows[key], f"{entry['citation']}, {entry['source_table']}"
        row.provenance += [] if where in row.provenance else [where]
        notes = [entry["note"]] if entry["note"] else []
        row.cells[("all", entry["metric"])] = Cell(entry["value"], None, 1, "reported", notes, entry["digits"])
    return list(rows.values())


def table_notes(records: Sequence[dict], literature: Sequence[dict]) -> list[str]:
    """What makes our rows differ from the published ones, read from the records, and the literature's notes."""
    by_count: dict[str, list[str]] = {}
    for r in records:
        windows = r.get("windows") or {}
        n, alone = windows.get("all"), r.get("alone")
        subjects = ", ".join(f"{s} {c}" for s, c in windows.items() if s != "all")
        text = (
            f"{n} test windows ({subjects}) of the complete release's {COMPLETE_WINDOWS}, {COMPLETE_WINDOWS - n} "
            f"fewer{'' if alone is None else f'; {alone} of them without a neighbour in their multimodal set'}"
            if isinstance(n, int)
            else "windows not recorded"
        )
        by_count.setdefault(text, []).append(shown(r["path"]))
    plural = {True: "record", False: "records"}
    windows = "; ".join(f"{text} ({len(files)} {plural[len(files) == 1]})" for text, files in by_count.items())
    ks = sorted({str(r.get("k", "not recorded")) for r in records})
    apart = [shown(r["path"]) for r in other_classifiers(records)]
    fid = (
        [f"FID left out of {', '.join(apart)}: its classifier is not the one the other records share."] if apart else []
    )
    return [
        "Representation: our positions are the exponential-map release through forward kinematics on one "
        "skeleton for all subjects (SPEC 2.1); the published ones are VideoPose3D's D3 positions, each "
        "subject's own skeleton, so bone lengths, and every distance with them, differ. Each of our rows names "
        "the root's rotation its model predicted: per-frame increments, which the positions integrate over the "
        "100 predicted frames, or the orientation relative to the last observed frame (data.root_rotation).",
        f"Windows: our records score {windows}: the sequences this copy lacks or drops "
        "(reports/position_protocol/DATA.md). Every column averages over all windows (HumanMAC, BeLFusion); "
        "GSPS's script scores only those with a neighbour (our table.csv: with_neighbours/*).",
        f"K: {', '.join(ks)} samples per window in our records; 50 in the published rows.",
        "CMD and FID: ours come from our own action labels and classifier (SPEC 5) and are not comparable "
        "with BeLFusion's, computed with its own 48-input classifier.",
        "Same method: DLow re-implemented three of our baselines under other names: Pose-Knows = Walker et al., "
        "MT-VAE = Yan et al., HP-GAN = Barsoum et al. (column 'same method as').",
        *fid,
    ] + [f"{e['note']} ({e['citation']})" for e in literature if e["table"] == TABLE and not e["method"] and e["note"]]


@dataclass
class PositionTable:
    """What every output of the table shows."""

    rows: list[PositionRow]  # the published first, then ours
    notes: list[str]
    statuses: list[str]  # the published numbers' statuses, footnote [i] = statuses[i - 1]
    command: str


def build(records: Sequence[dict], literature: Sequence[dict], command: str) -> PositionTable:
    """The published rows, then ours, with the statuses numbered in order of appearance."""
    rows = published_rows(literature) + our_rows(records)
    published = (cell for row in rows if row.source == "reported" for cell in row.cells.values())
    statuses = list(dict.fromkeys(note for cell in published for note in cell.notes))
    return PositionTable(rows, table_notes(records, literature), statuses, command)


def cell_text(table: PositionTable, row: PositionRow, metric: str, pm: str = "±") -> tuple[str, list[int]]:
    """(a cell's text, its status footnotes): ours "mean ± half-width of the 95 % interval", a
    published number as printed, DASH for none; "(n = i)" where fewer seeds than the row's have it."""
    cell = row.cells.get(("all", metric)) or Cell(status="missing")
    if cell.mean is None:
        return DASH, []
    if cell.digits is not None:
        return number(cell.mean, cell.digits), [table.statuses.index(n) + 1 for n in cell.notes]
    text, half = number(cell.mean, DIGITS), half_width(cell)
    text += f" {pm} {number(half, DIGITS)}" if half is not None else ""
    return text + (f" (n = {cell.n})" if cell.n < len(row.records) else ""), []


def row_columns(row: PositionRow) -> list[str]:
    """[method, representation, n (seeds), same method as] of a row."""
    if row.source == "reported":
        ours = f"ours: {methods.label(row.same_as)}" if row.same_as else ""
        return [f"{row.label} (published)", row.representation, "", ours]
    seeds = f"{len(row.records)} ({', '.join(seed_text(r) for r in row.records)})"
    return [row.label, row.representation, seeds, f"DLow's {row.same_as}" if row.same_as else ""]


def cells_of(table: PositionTable, row: PositionRow, marked, plain=str, pm: str = "±") -> list[str]:
    """A row's cells: its text columns through `plain`, its metrics through `marked(text, footnotes)`."""
    method, representation, seeds, same = map(plain, row_columns(row))
    return [method, representation, seeds, *(marked(*cell_text(table, row, m, pm)) for m in METRICS), same]


HEADER = ["method", "representation", "n (seeds)", *(m.upper() for m in METRICS), "same method as"]
CAPTION = (
    "Human3.6M position protocol (SPEC 4.4), K samples per window; APD, ADE, FDE, MMADE, MMFDE in metres. "
    f"Ours: mean over training seeds, ± the half-width of the {LEVEL:.0%} Student-t interval over seeds "
    f"where n >= 2. Published: as printed, [i] its status. {DASH}: no number."
)


def to_markdown(table: PositionTable) -> str:
    """The table in Markdown, with the statuses, the notes and every row's sources below it."""
    lines = [f"<!-- Generated by `{table.command}`: do not edit. -->", "# The Human3.6M position protocol", ""]
    lines += [f"Made by `{table.command}` from the records listed under Sources.", "", CAPTION, ""]
    lines += ["| " + " | ".join(HEADER) + " |", "|---" * len(HEADER) + "|"]
    for row in table.rows:
        cells = cells_of(table, row, lambda text, marks: text + "".join(f" [{m}]" for m in marks))
        lines.append("| " + " | ".join(cells) + " |")
    lines += ["", "Status of the published numbers:", ""] + [f"{i}. {s}" for i, s in enumerate(table.statuses, 1)]
    lines += ["", "Notes:", ""] + [f"- {note}" for note in table.notes] + ["", "Sources:", ""]
    for row in table.rows:
        lines += [f"- {row_columns(row)[0]}, {row.representation}: {line}" for line in row.provenance]
    return "\n".join(lines) + "\n"


def latex_cell(text: str, marks: list[int]) -> str:
    text = text if "$" in text else latex_escape(text)
    return text + (rf"\textsuperscript{{{','.join(map(str, marks))}}}" if marks else "")


def to_latex(table: PositionTable) -> str:
    """The table in LaTeX (booktabs): the published rows, a rule, ours; statuses, notes and sources in the caption."""
    out = [f"% Generated by {table.command} (booktabs)", r"\begin{table*}[t]", r"\centering", r"\small"]
    out += [r"\begin{tabular}{lll" + "c" * len(METRICS) + "l}", r"\toprule"]
    out += [" & ".join(latex_escape(h) for h in HEADER) + r" \\", r"\midrule"]
    for i, row in enumerate(table.rows):
        if i and row.source != table.rows[i - 1].source:
            out.append(r"\midrule")
        out.append(" & ".join(cells_of(table, row, latex_cell, latex_escape, pm="$\\pm$")) + r" \\")
    statuses = " ".join(f"[{i}] {s}." for i, s in enumerate(table.statuses, 1))
    published = "; ".join(
        dict.fromkeys(line for row in table.rows if row.source == "reported" for line in row.provenance)
    )
    ours = "; ".join(line for row in table.rows if row.source == "computed" for line in row.provenance)
    notes = " ".join(table.notes)
    caption = f"{CAPTION} {statuses} {notes} Published: {published}. Made by {table.command}. Ours: {ours}."
    out += [r"\bottomrule", r"\end{tabular}", rf"\caption{{{latex_escape(caption)}}}", r"\end{table*}", ""]
    return "\n".join(out)


ROW_FIELDS = ("source", "method", "label", "representation", "same_as", "citation")
CELL_FIELDS = ("", "/low", "/high", "/n", "/status", "/values", "/seeds")


def cell_fields(key: str, cell: Cell) -> dict:
    """A cell's CSV fields: mean, interval, n, status, and each seed's value and seed (`;`-separated)."""
    low, high = mean_interval(cell.values) or (None, None)
    values, seeds = ";".join(map(repr, cell.values)), ";".join(map(str, cell.seeds))
    return dict(zip((key + s for s in CELL_FIELDS), (cell.mean, low, high, cell.n or None, cell.status, values, seeds)))


def to_csv(table: PositionTable, path: Path) -> Path:
    """One line per row: `<subset>/<metric>` for "all" and "with_neighbours", with `CELL_FIELDS`."""
    keys = [(subset, metric) for subset in SUBSETS for metric in METRICS]
    fields = [*ROW_FIELDS, "n", "seeds", *(f"{s}/{m}{part}" for s, m in keys for part in CELL_FIELDS)]
    with open(path, "w", newline="") as stream:
        writer = csv.DictWriter(stream, fieldnames=[*fields, "notes", "sources", "command"])
        writer.writeheader()
        for row in table.rows:
            line = {name: getattr(row, name) for name in ROW_FIELDS} | {"command": table.command}
            line["n"] = len(row.records) or None
            line["seeds"] = ";".join(str(r.get("training_seed")) for r in row.records)
            line["notes"] = " | ".join(dict.fromkeys(n for c in row.cells.values() for n in c.notes))
            line["sources"] = " | ".join(row.provenance)
            for key in (k for k in keys if k in row.cells):
                line |= cell_fields("/".join(key), row.cells[key])
            writer.writerow(line)
    return path


def apd_ade_figure(table: PositionTable, path: Path) -> Path:
    """ADE against APD (metres), one point per row: ours filled, with the 95 % interval's bars where
    n >= 2; the published hollow and labelled. A row without both numbers is named on the figure."""
    fig = Figure(figsize=(8, 6))
    ax = fig.add_subplot()
    left_out: list[str] = []
    markers: dict[str, str] = {}  # one marker per representation of ours
    published: list[tuple[float, float, str]] = []
    ours: list[tuple[float, float]] = []
    for row in table.rows:
        apd, ade = (row.cells.get(("all", m)) or Cell() for m in ("apd", "ade"))
        if apd.mean is None or ade.mean is None:
            left_out.append(row_columns(row)[0])
        elif row.source == "reported":
            ax.scatter([apd.mean], [ade.mean], s=36, facecolors="none", edgecolors="#555555")
            published.append((apd.mean, ade.mean, row.label))
        else:
            xerr, yerr = half_width(apd), half_width(ade)
            ours.append((apd.mean, ade.mean))
            label = f"{row.label}, {row.representation} (n = {len(row.records)})"
            marker = markers.setdefault(row.representation, "osD^v"[len(markers) % 5])
            colour = methods.colour(row.method) or "#000000"
            ax.errorbar(apd.mean, ade.mean, yerr, xerr, fmt=marker, capsize=3, color=colour, label=label)
    place_labels(ax, published, ours, fontsize=7, color="#555")
    ax.set_xlabel("APD (m; higher: more diverse)")
    ax.set_ylabel("ADE (m; lower: closer to the truth)")
    ax.set_title("Human3.6M position protocol: ours (filled) and published (hollow)")
    if any(row.source == "computed" for row in table.rows):
        ax.legend(fontsize=7, loc="upper left", bbox_to_anchor=(1.01, 1.0))
    machines = sorted({machine_text(r.get("machine")) for row in table.rows for r in row.records})
    caption = [f"Made by {table.command}; records from {'; '.join(machines)}."]
    caption += [f"Not drawn (no APD or ADE): {', '.join(left_out)}."] if left_out else []
    fig.text(0.01, 0.0, "\n".join(wrap(c, 120) for c in caption), fontsize=6, va="top")
    return save(fig, path)


def write_outputs(records: Sequence[dict], literature: Sequence[dict], out: Path, command: str) -> list[Path]:
    """table.md, table.csv, table.tex and fig_apd_ade.png of `records` beside the published rows, in
    `out`, with claims.md, claims.csv and position_summary.json, and fig_samples.png from the records'
    samples on this machine (`samples_entries`); an existing figure is kept where the samples of
    any of its rows are not here."""
    out.mkdir(parents=True, exist_ok=True)
    table = build(records, literature, command)
    written = [
        write_text_atomically(out / FILES[0], to_markdown(table)),
        to_csv(table, out / FILES[1]),
        write_text_atomically(out / FILES[2], to_latex(table)),
        apd_ade_figure(table, out / FILES[3]),
    ]
    verdicts = position_verdicts(table.rows)
    written += [*write_position_claims(verdicts, out, command), write_summary(table.rows, verdicts, out, command)]
    entries, missing = samples_entries(records)
    if missing and (out / SAMPLES_FIGURE).is_file():  # a figure of some rows would replace one of all
        print(f"{shown(out / SAMPLES_FIGURE)} kept: no samples here of {'; '.join(missing)}", file=sys.stderr)
        return written
    return written + ([draw_position_samples(entries, out / SAMPLES_FIGURE)] if entries else [])


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(
        prog="python -m stochmotion.reports.positions", description=__doc__.split("\n\n")[0]
    )
    parser.add_argument(
        "--records", type=Path, required=True, help=f"the folder below which the records ({POSITIONS_FILE}) lie"
    )
    parser.add_argument("--out", type=Path, required=True, help="where table.md, .csv, .tex and the figure go")
    parser.add_argument("--literature", type=Path, help="published numbers (default: reports/literature.csv)")
    args = parser.parse_args(argv)
    try:
        records = read_records(args.records)
        if not records:
            raise RecordError(
                f"no record ({POSITIONS_FILE}) below {args.records}: "
                "write them with python -m stochmotion.evaluation.positions"
            )
        literature, problems = read_literature(args.literature or default_literature())
        command = f"python -m stochmotion.reports.positions --records {shown(args.records)} --out {shown(args.out)}"
        command += f" --literature {shown(args.literature)}" if args.literature else ""
        written = write_outputs(records, literature, args.out, command)
    except RecordError as error:
        print(f"error: {error}", file=sys.stderr)
        return 1
    for problem in problems:
        print(f"warning: {problem}", file=sys.stderr)
    print("\n".join(shown(p) for p in written))
    return 0


if __name__ == "__main__":
    sys.exit(main())
