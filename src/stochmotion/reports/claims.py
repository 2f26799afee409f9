"""The paper's claims tested on our tables, each with the 95 % interval of the difference over seeds.

    python -m stochmotion.reports.claims --tables reports/cpu_small --out reports/cpu_small
    python -m stochmotion.reports.claims --readme README.md   # the README's generated verdict blocks

The claims are in reports/claims.yaml: `better` beats `worse` on one column of one table, in
some of its column groups (Table 1's datasets, or Tables 2-3's actions). For each claim, group
and setting of the tables' CSVs (`table*.csv`, written by `python -m stochmotion.reports`, which
keep each seed's value of every cell), the difference of the two methods' means over seeds, in
the claimed direction (positive: as the paper says), gets a 95 % Welch interval (Welch-
Satterthwaite degrees of freedom). For Tables 2-3 the claim is about the mean over its actions:
each seed's values are averaged over them first (a seed that lacks an action does not count).
Verdict: "supported" when the interval lies above 0, "contradicted" when it lies below,
otherwise "inconclusive (n seeds)"; with fewer than 2 seeds of either method, "inconclusive"
(no interval); "not run" where neither method has a run (left out of the README's blocks).

`OUT/claims.md` and `OUT/claims.csv` hold every verdict with its numbers, `OUT/claims.json` the
same keyed by setting, claim and group for the documents that quote them. `--readme` rewrites the
README's blocks between `<!-- claims:<dir> -->` and `<!-- /claims:<dir> -->` from
`<dir>/claims.csv` (`<dir>` may name several folders, comma-separated: one table, a column for
each setting's dataset), so that the README's verdicts cannot drift from the tables (`make tables`
runs both); and its `<!-- capacity:<dir> -->` blocks from `<dir>/capacity.json`
(`stochmotion.reports.capacity`).
"""

from __future__ import annotations

import argparse
import csv
import json
import re
import sys
from collections.abc import Sequence
from dataclasses import dataclass
from pathlib import Path

from omegaconf import OmegaConf

from stochmotion import methods
from stochmotion.files import shown, write_text_atomically
from stochmotion.project import project_root
from stochmotion.reports import capacity
from stochmotion.reports.intervals import welch
from stochmotion.reports.tables import DATASET_LABELS

CLAIMS_FILE = Path("reports") / "claims.yaml"
NOT_RUN = "not run"  # neither method has a run in that group and setting
NO_RUN = "no run"  # a method without a run: claims.md's mean, the README's cell where one of the two has none
FIELDS = ("id", "setting", "group", "text", "better", "worse", "column", "table", "n_better", "n_worse")


@dataclass(frozen=True)
class Claim:
    id: str
    text: str
    table: str
    column: str
    groups: tuple[str, ...]
    better: str
    worse: str
    higher: bool
    paper: str = ""


@dataclass
class Verdict:
    claim: Claim
    setting: str
    group: str  # a dataset of Table 1, or "mean over <actions>"
    better: list[float]  # per-seed values of `better`
    worse: list[float]
    difference: float | None  # mean(better) - mean(worse), signed so that > 0 is as claimed
    low: float | None
    high: float | None
    verdict: str


def read_claims(path: Path) -> list[Claim]:
    """reports/claims.yaml, every entry checked, with the file and the entry in any error."""
    raw = OmegaConf.to_container(OmegaConf.load(path))
    entries = raw.get("claims") if isinstance(raw, dict) else None
    if not isinstance(entries, list):
        raise ValueError(f"{path}: expected a `claims:` list")
    claims = []
    for number, entry in enumerate(entries, start=1):
        needed = {"id", "text", "table", "column", "groups", "better", "worse", "higher"}
        if not isinstance(entry, dict) or needed - set(entry):
            missing = sorted(needed - set(entry)) if isinstance(entry, dict) else sorted(needed)
            raise ValueError(f"{path}: claim {number} lacks {missing}")
        if not isinstance(entry["groups"], list) or not isinstance(entry["higher"], bool):
            raise ValueError(f"{path}: claim {entry['id']}: `groups` must be a list and `higher` true or false")
        fields = {key: entry[key] for key in (*needed, "paper") if key in entry}
        claims.append(Claim(**{**fields, "column": str(entry["column"]), "groups": tuple(map(str, entry["groups"]))}))
    return claims


def seed_values(row: dict, key: str) -> dict[str, float]:
    """{seed: value} of one cell of a table CSV row (`<key>/values`, `<key>/seeds`)."""
    values, seeds = row.get(f"{key}/values") or "", row.get(f"{key}/seeds") or ""
    if not values:
        return {}
    return dict(zip(seeds.split(";"), (float(v) for v in values.split(";"))))


def per_seed(rows: dict[str, dict], method: str, claim: Claim, groups: tuple[str, ...]) -> list[float]:
    """Each seed's value of `method` over `groups` (their mean), for the seeds that have all of them."""
    row = rows.get(method)
    if row is None or not groups:
        return []
    cells = [seed_values(row, f"{group}/{claim.column}") for group in groups]
    seeds = set(cells[0]).intersection(*cells[1:])
    return [sum(cell[s] for cell in cells) / len(cells) for s in sorted(seeds)]


def present(rows: dict[str, dict], claim: Claim) -> tuple[tuple[str, ...], tuple[str, ...]]:
    """(the claim's groups that either method has a value in, those that neither has): an action
    without test windows in the evaluated release (the shared copy has no discussion) is left out
    of the mean, and named."""

    def has(group: str) -> bool:
        return any(seed_values(rows.get(m) or {}, f"{group}/{claim.column}") for m in (claim.better, claim.worse))

    return tuple(g for g in claim.groups if has(g)), tuple(g for g in claim.groups if not has(g))


def judge(claim: Claim, setting: str, group: str, better: list[float], worse: list[float]) -> Verdict:
    sign = 1.0 if claim.higher else -1.0
    if not better and not worse:
        return Verdict(claim, setting, group, better, worse, None, None, None, NOT_RUN)
    if len(better) < 2 or len(worse) < 2:
        difference = sign * (sum(better) / len(better) - sum(worse) / len(worse)) if better and worse else None
        seeds = f"{len(better)} and {len(worse)} seeds"
        return Verdict(claim, setting, group, better, worse, difference, None, None, f"inconclusive ({seeds})")
    difference, low, high = welch(better, worse)
    if sign < 0:
        difference, low, high = -difference, -high, -low
    if low > 0:
        verdict = "supported"
    elif high < 0:
        verdict = "contradicted"
    else:
        verdict = f"inconclusive ({len(better)} and {len(worse)} seeds)"
    return Verdict(claim, setting, group, better, worse, difference, low, high, verdict)


def read_table(path: Path) -> dict[str, dict[str, dict]]:
    """{setting: {method: row}} of a table CSV's computed rows."""
    found: dict[str, dict[str, dict]] = {}
    with open(path, newline="") as stream:
        for row in csv.DictReader(stream):
            if row["source"] == "computed":
                found.setdefault(row["setting"], {})[row["method"]] = row
    return found


def evaluate_claims(claims: list[Claim], tables: Path) -> list[Verdict]:
    verdicts = []
    read: dict[Path, dict[str, dict[str, dict]]] = {}  # each table once, whatever its claims
    for claim in claims:
        path = tables / f"{claim.table}.csv"
        if not path.is_file():
            continue
        if path not in read:
            read[path] = read_table(path)
        for setting, rows in read[path].items():
            splits: list[tuple[str, tuple[str, ...]]]
            if claim.table == "table1":
                splits = [(group, (group,)) for group in claim.groups]
            else:
                groups, absent = present(rows, claim)
                label = f"mean over {', '.join(groups) or 'no action'}"
                splits = [(label + (f" ({', '.join(absent)}: no value)" if absent else ""), groups)]
            for label, groups in splits:
                better = per_seed(rows, claim.better, claim, groups)
                worse = per_seed(rows, claim.worse, claim, groups)
                verdicts.append(judge(claim, setting, label, better, worse))
    return verdicts


def number(value: float | None) -> str:
    return "n/a" if value is None else f"{value:.3g}"


def interval(v: Verdict) -> str:
    return "no interval" if v.low is None else f"[{number(v.low)}, {number(v.high)}]"


def mean(values: Sequence[float]) -> float | None:
    """The mean of per-seed values; None where there are none."""
    return sum(values) / len(values) if values else None


def summary(values: list[float]) -> str:
    if not values:
        return NO_RUN
    return f"{mean(values):.3g} (n = {len(values)})"


def write_claims(verdicts: list[Verdict], out: Path, tables: Path) -> list[Path]:
    lines = [
        "# The paper's claims on our tables",
        "",
        f"Generated by `python -m stochmotion.reports.claims --tables {shown(tables)} --out {shown(out)}` from the "
        f"tables' per-seed values and `{CLAIMS_FILE}`. Difference: mean over seeds of the better-claimed method "
        "minus the other's, signed so that a positive difference is as the paper claims; 95 % Welch interval "
        "over seeds. Supported / contradicted only where the interval excludes 0.",
        "",
    ]
    for setting in sorted({v.setting for v in verdicts}):
        lines += [
            f"## Setting: {setting}",
            "",
            "| claim | where | ours (better-claimed) | ours (other) | difference | 95 % interval | verdict | paper |",
            "|---|---|---|---|---|---|---|---|",
        ]
        for v in (v for v in verdicts if v.setting == setting):
            lines.append(
                f"| {v.claim.text} | {v.group} | {methods.label(v.claim.better)}: {summary(v.better)} | "
                f"{methods.label(v.claim.worse)}: {summary(v.worse)} | {number(v.difference)} | {interval(v)} | "
                f"**{v.verdict}** | {v.claim.paper} |"
            )
        lines.append("")
    md = out / "claims.md"
    write_text_atomically(md, "\n".join(lines))
    return [md, write_claims_csv(verdicts, out / "claims.csv"), write_claims_json(verdicts, out / "claims.json")]


def write_claims_csv(verdicts: list[Verdict], path: Path) -> Path:
    """claims.csv: a verdict a line (`FIELDS`, then difference, interval, verdict and the paper's numbers)."""
    with open(path, "w", newline="") as stream:
        writer = csv.writer(stream)
        writer.writerow([*FIELDS, "difference", "low", "high", "verdict", "paper"])
        for v in verdicts:
            c = v.claim
            writer.writerow(
                [c.id, v.setting, v.group, c.text, c.better, c.worse, c.column, c.table, len(v.better)]
                + [len(v.worse), v.difference, v.low, v.high, v.verdict, c.paper]
            )
    return path


def group_key(group: str) -> str:
    """A verdict's group as claims.json keys it: a README column's (a dataset, a position metric) as
    it is, Tables 2-3's mean over the claim's actions as `actions` (its text, which names the
    actions, is the entry's `group`)."""
    return group if group in GROUP_LABELS else "actions"


def write_claims_json(verdicts: list[Verdict], path: Path) -> Path:
    """claims.json: the verdicts keyed `settings.<setting>.<claim id>.<group_key>`, with both
    methods' means and seed counts, for the documents that quote them (`stochmotion.reports.fill`)."""
    settings: dict[str, dict[str, dict[str, dict]]] = {}
    for v in verdicts:
        settings.setdefault(v.setting, {}).setdefault(v.claim.id, {})[group_key(v.group)] = {
            "text": v.claim.text,
            "group": v.group,
            "better": v.claim.better,
            "worse": v.claim.worse,
            "mean_better": mean(v.better),
            "mean_worse": mean(v.worse),
            "n_better": len(v.better),
            "n_worse": len(v.worse),
            "difference": v.difference,
            "low": v.low,
            "high": v.high,
            "verdict": v.verdict,
        }
    write_text_atomically(path, json.dumps({"settings": settings}, indent=1) + "\n")
    return path


#: the README's columns: Table 1's datasets; the position protocol's every window and its metrics
GROUP_LABELS = {
    **DATASET_LABELS,
    "all": "Human3.6M positions, every window",
    **{metric: metric.upper() for metric in ("apd", "ade", "fde", "mmade", "mmfde")},
}
#: a generated block of the README: its kind (claims: `readme_block`; capacity:
#: `stochmotion.reports.capacity.readme_block`) and the folder it is made from (a claims block:
#: one or more, comma-separated, set side by side in one table)
BLOCK = re.compile(
    r"(<!-- (?P<kind>claims|capacity):(?P<dir>[^ ]+) -->\n)(?P<body>.*?)(<!-- /(?P=kind):(?P=dir) -->)", re.S
)


def readme_cell(row: dict) -> str:
    """One claim in one group: its verdict, the difference with its interval, and the seeds."""
    if row["verdict"] == NOT_RUN:
        return NOT_RUN
    if not row["difference"]:  # one of the two has no run (claims.md gives the seeds of each)
        return NO_RUN
    numbers = number(float(row["difference"]))
    if row["low"]:
        numbers += f" [{number(float(row['low']))}, {number(float(row['high']))}]"
    if "seed" in row["verdict"]:  # inconclusive (n and m seeds), within (n seeds): said already
        seeds = ""
    elif row["n_worse"] == "0":  # against a published number, which has no seeds
        seeds = f", {row['n_better']} seeds"
    else:
        seeds = f", {row['n_better']} and {row['n_worse']} seeds"
    return f"**{row['verdict']}**: {numbers}{seeds}"


def read_verdicts(path: Path) -> list[dict[str, str]]:
    with open(path, newline="") as stream:
        return list(csv.DictReader(stream))


def readme_block(directories: Path | Sequence[Path], link_dirs: Path | Sequence[Path] | None = None) -> str:
    """The README's lines for the claims of one or more folders' tables (their claims.csv): a table
    of the verdicts, a claim a row and a setting's dataset (or column group) a column, with the
    differences and intervals (the paper's numbers and both methods' means are in claims.md), its
    links to `link_dirs` (the folders as the README names them; default `directories`). A column
    where no claim has a run is left out; so is a claim with no run in any column."""
    directories = [directories] if isinstance(directories, Path) else list(directories)
    links = directories if link_dirs is None else [link_dirs] if isinstance(link_dirs, Path) else list(link_dirs)
    rows, notes, targets = [], [], []
    for directory, link in zip(directories, links):
        path = directory / "claims.csv"
        if not path.is_file():
            notes.append(f"No verdicts yet for {link}: `{path}` does not exist (`make tables`).")
            continue
        rows += read_verdicts(path)
        targets.append(link / "claims.md")
    if not rows:
        return " ".join(notes) + "\n"
    settings = list(dict.fromkeys(r["setting"] for r in rows))
    column_of = {r["group"]: (r["group"] if r["group"] in GROUP_LABELS else "h36m") for r in rows}
    pooled = sorted({g for g in column_of if g not in GROUP_LABELS})  # Tables 2-3: Human3.6M
    claims: dict[str, dict] = {}
    for row in rows:
        claim = claims.setdefault(row["id"], {"text": row["text"], "cells": {}})
        claim["cells"][(row["setting"], column_of[row["group"]])] = row
    run = {key for c in claims.values() for key, row in c["cells"].items() if row["verdict"] != NOT_RUN}
    columns = [(s, g) for s in settings for g in GROUP_LABELS if (s, g) in run]
    if len(settings) == 1:
        lines = [f"| claim ({settings[0]}) | " + " | ".join(GROUP_LABELS[g] for _, g in columns) + " |"]
    else:
        lines = ["| claim | " + " | ".join(f"{GROUP_LABELS[g]}, {s}" for s, g in columns) + " |"]
    lines.append("|---" * (len(columns) + 1) + "|")
    shown_cells: list[str] = []
    for claim in claims.values():
        cells = [claim["cells"].get(column) for column in columns]
        if any(cell and cell["verdict"] != NOT_RUN for cell in cells):
            texts = [readme_cell(c) if c else "" for c in cells]
            lines.append(f"| {claim['text']} | " + " | ".join(texts) + " |")
            shown_cells += texts
    if NO_RUN in shown_cells:
        notes.append(f"{NO_RUN}: one of the two methods has no run in that setting.")
    notes += [f"The Euler claims (Tables 2-3, Human3.6M) are judged on the {group}." for group in pooled]
    shown_targets = ", ".join(f"[{t}]({t})" for t in targets)
    notes.append(f"Every number, with both methods' means and the paper's: {shown_targets}.")
    return "\n".join(lines) + "\n\n" + " ".join(notes) + "\n"


def update_readme(readme: Path, root: Path) -> list[str]:
    """Rewrite every generated block of `readme`: a claims block from its directory's claims.csv,
    a capacity block from its capacity.json; the directories done."""
    text = readme.read_text()
    done: list[str] = []

    def replace(match: re.Match) -> str:
        done.append(match["dir"])
        if match["kind"] == "claims":  # one folder or several, comma-separated, in one table
            folders = [Path(folder) for folder in match["dir"].split(",")]
            block = readme_block([root / folder for folder in folders], folders)
        else:
            block = capacity.readme_block(root / match["dir"], Path(match["dir"]))
        return match.group(1) + block + match.group(5)

    write_text_atomically(readme, BLOCK.sub(replace, text))
    return done


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(prog="python -m stochmotion.reports.claims", description=__doc__.splitlines()[0])
    parser.add_argument("--tables", help="a folder of table*.csv (python -m stochmotion.reports --out)")
    parser.add_argument("--out", help="where claims.md and claims.csv go (default: --tables)")
    parser.add_argument("--claims", help=f"the claims (default: {CLAIMS_FILE} of the checkout)")
    parser.add_argument("--readme", help="rewrite this README's claims and capacity blocks from their folders' files")
    args = parser.parse_args(argv)
    if not args.tables and not args.readme:
        parser.error("nothing to do: give --tables, --readme or both")
    if args.tables:
        tables = Path(args.tables)
        claims_path = Path(args.claims) if args.claims else project_root((str(CLAIMS_FILE),)) / CLAIMS_FILE
        try:
            claims = read_claims(claims_path)
        except (OSError, ValueError) as error:
            print(f"error: {error}", file=sys.stderr)
            return 1
        for path in write_claims(evaluate_claims(claims, tables), Path(args.out or tables), tables):
            print(path)
    if args.readme:
        readme = Path(args.readme)
        done = update_readme(readme, readme.parent)
        print(f"{readme}: generated blocks of {', '.join(done) or 'no folder'} rewritten")
    return 0


if __name__ == "__main__":
    sys.exit(main())
