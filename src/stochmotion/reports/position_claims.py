"""The position protocol's verdicts (SPEC 4.4): claims.md and claims.csv beside its table.

Two kinds, each judged on every test window ("all") from the table's per-seed values:

- **Mix-and-Match leads among ours** (`LEADS`): its APD higher, its ADE lower than each other
  scheme's, each a two-method claim judged as the paper's claims are (`claims.judge`: the 95 %
  Welch interval of the difference over seeds; supported or contradicted only where it excludes 0).
- **Where our baselines land against DLow's re-implementations** (`landing`): our Walker, Yan and
  Barsoum against the published rows of Pose-Knows, MT-VAE and HP-GAN, per metric (the verdict's
  group, so that the README shows a method a row and a metric a column): our mean
  minus the published number, with the 95 % Student-t interval of our mean over seeds (the
  published number has none); "above" or "below" the published number only where that interval
  excludes it, "within" where it holds it, "inconclusive (1 seed)" with one.

claims.csv has the columns of the paper's (`stochmotion.reports.claims`), so that the README's
block `<!-- claims:reports/position_protocol -->` is written by `python -m
stochmotion.reports.claims --readme README.md` like the others.
"""

from __future__ import annotations

from collections.abc import Sequence
from pathlib import Path

from stochmotion import methods
from stochmotion.data.root_rotation import representation
from stochmotion.files import write_text_atomically
from stochmotion.reports.claims import (
    NOT_RUN,
    Claim,
    Verdict,
    judge,
    number,
    summary,
    write_claims_csv,
)
from stochmotion.reports.intervals import mean_interval

SETTING = "position_protocol"
GROUP = "all"  # every test window, as HumanMAC and BeLFusion score them
#: our schemes' rows that the verdicts read: the position protocol's default representation
#: (conf/data/h36m_positions.yaml), whose root's error does not add up over the future
REPRESENTATION = representation("quaternions", "relative")
OTHERS = ("yan", "walker", "barsoum", "none")
#: (metric, higher is better, the schemes it is judged against)
LEADS = (("apd", True, OTHERS[:3]), ("ade", False, OTHERS))
LANDING_METRICS = ("apd", "ade", "fde", "mmade", "mmfde")
#: the methods DLow re-implemented, under its names, and our baselines they are
SAME_AS = {"Pose-Knows (Walker)": "walker", "MT-VAE (Yan)": "yan", "HP-GAN (Barsoum)": "barsoum"}


def short(method: str) -> str:
    """A method's label without its parenthesis: "Yan et al." (the README's claims stay short)."""
    return methods.label(method).split(" (")[0]


def _claim(id: str, text: str, column: str, better: str, worse: str, higher: bool, paper: str = "") -> Claim:
    return Claim(id, text, "positions", column, (GROUP,), better, worse, higher, paper)


def _values(row) -> dict[str, list[float]]:
    """{metric: per-seed values} of one of our rows, over every window."""
    return {metric: list(cell.values) for (subset, metric), cell in row.cells.items() if subset == GROUP}


def leads(ours: dict[str, dict[str, list[float]]]) -> list[Verdict]:
    """Mix-and-Match against each other scheme, on APD (higher) and ADE (lower)."""
    verdicts = []
    for metric, higher, others in LEADS:
        for other in others:
            name = short(other)
            text = (
                f"Mix-and-Match is more diverse (APD) than {name}"
                if higher
                else f"Mix-and-Match's ADE is lower than {name}'s"
            )
            claim = _claim(f"{metric}_over_{other}", text, metric, "mixmatch", other, higher)
            better, worse = (ours.get(m, {}).get(metric, []) for m in ("mixmatch", other))
            verdicts.append(judge(claim, SETTING, GROUP, better, worse))
    return verdicts


def landing(
    ours: dict[str, dict[str, list[float]]], published: dict[str, dict[str, tuple[float, str]]]
) -> list[Verdict]:
    """Our Walker, Yan and Barsoum against DLow's published Pose-Knows, MT-VAE and HP-GAN: one
    claim a method, its groups the metrics (the README's columns APD ... MMFDE)."""
    verdicts = []
    for name, method in SAME_AS.items():
        text = f"{short(method)} (ours) against {name.split(' (')[0]}, as DLow published it"
        for metric in LANDING_METRICS:
            if metric not in published.get(name, {}):
                continue
            value, status = published[name][metric]
            paper = f"{metric.upper()} {value} ({status})"
            claim = Claim(f"{method}_vs_published", text, "positions", metric, (metric,), method, name, True, paper)
            verdicts.append(_landing_verdict(claim, ours.get(method, {}).get(metric, []), value))
    return verdicts


def _landing_verdict(claim: Claim, seeds: list[float], value: float) -> Verdict:
    """Our seeds against one published number (no seeds of its own: `worse` is empty)."""
    if not seeds:
        return Verdict(claim, SETTING, claim.column, [], [], None, None, None, NOT_RUN)
    difference = sum(seeds) / len(seeds) - value
    ci = mean_interval(seeds)
    if ci is None:
        return Verdict(claim, SETTING, claim.column, seeds, [], difference, None, None, "inconclusive (1 seed)")
    low, high = ci[0] - value, ci[1] - value
    verdict = "above" if low > 0 else "below" if high < 0 else f"within ({len(seeds)} seeds)"
    return Verdict(claim, SETTING, claim.column, seeds, [], difference, low, high, verdict)


def position_verdicts(rows: Sequence) -> list[Verdict]:
    """Both kinds of verdict from the position table's rows (`stochmotion.reports.positions.build`)."""
    ours = {r.method: _values(r) for r in rows if r.source == "computed" and r.representation == REPRESENTATION}
    published = {
        r.label: {m: (c.mean, "; ".join(c.notes)) for (s, m), c in r.cells.items() if s == GROUP and c.mean is not None}
        for r in rows
        if r.source == "reported"
    }
    return leads(ours) + landing(ours, published)


def write_position_claims(verdicts: list[Verdict], out: Path, command: str) -> list[Path]:
    """claims.md and claims.csv (the paper's claims' columns) into `out`."""
    lines = [
        "# The position protocol's verdicts",
        "",
        f"Generated by `{command}` from the table's per-seed values (every test window) of our rows of one "
        f"representation, {REPRESENTATION} (the protocol's default; the table holds the others). Mix-and-Match "
        "against each other scheme: difference = Mix-and-Match's mean minus the other's, signed so that a "
        "positive difference is as claimed, 95 % Welch interval over seeds; supported / contradicted only "
        "where it excludes 0. Ours against DLow's published re-implementations of the same methods: our mean "
        "minus the published number, with the 95 % Student-t interval of our mean over seeds; above / below "
        "only where that interval excludes the published number.",
        "",
        "| claim | where | ours | the other | difference | 95 % interval | verdict |",
        "|---|---|---|---|---|---|---|",
    ]
    for v in verdicts:
        other = (
            f"{v.claim.worse}: {v.claim.paper}"
            if v.claim.paper
            else f"{methods.label(v.claim.worse)}: {summary(v.worse)}"
        )
        lines.append(
            f"| {v.claim.text} | {v.group} | {summary(v.better)} | {other} | {number(v.difference)} | "
            f"{'no interval' if v.low is None else f'[{number(v.low)}, {number(v.high)}]'} | **{v.verdict}** |"
        )
    md = write_text_atomically(out / "claims.md", "\n".join(lines) + "\n")
    return [md, write_claims_csv(verdicts, out / "claims.csv")]
