"""The capacity point of the fair comparison: one setting trained at several hidden sizes.

The paper's mechanism (a decoder strong enough learns to ignore z) is a matter of capacity: its
models have 1024 units, ours 128. `cpu_long_short_tf_h256` trains Yan and Mix-and-Match at 256
units, everything else as cpu_long_short_tf; this report sets the widths side by side:

    python -m stochmotion.reports.capacity \\
        --runs reports/cpu_long/cpu_long_short_tf/runs reports/cpu_long/cpu_long_short_tf_h256/runs \\
        --out reports/cpu_long/capacity

Each evaluated training run below `--runs` of the named methods and dataset is read with its
width (config.yaml's model.hidden_size): its curves over training (the validation KL from
csv/metrics.csv; diversity, latent diversity and the fraction of g's units a prior z opens,
`gate_open`, from curves.csv: each panel's n counts the seeds that have it) and its evaluation
(eval/metrics.json: test KL, Tr KL, diversity, latent diversity, all from one checkpoint).
Written: capacity.png (the curves, mean over seeds per method and width), capacity.json and
capacity.md (the final values, mean ± std (n), and each wider width against the narrowest: the
95 % Welch interval of the difference where both have two seeds or more; otherwise whether the
wider runs' values lie outside the range of the narrowest's seeds, which is no verdict).
capacity.json also holds them keyed by method and width (`by`, `against`), for documents.
"""

from __future__ import annotations

import argparse
import json
import os
import statistics
import sys
from collections.abc import Sequence
from dataclasses import dataclass
from pathlib import Path

import pandas as pd
from matplotlib.figure import Figure
from omegaconf import OmegaConf

from stochmotion import methods
from stochmotion.files import shown
from stochmotion.reports.cells import lookup
from stochmotion.reports.discovery import collect
from stochmotion.reports.figures import save
from stochmotion.reports.intervals import welch
from stochmotion.training.rundir import LOG_FILE

# (key, label, where eval/metrics.json holds it: `cells.lookup`'s path)
FINAL: tuple[tuple[str, str, tuple[str, ...]], ...] = (
    ("kl_test", "test KL", ("kl_test",)),
    ("kl_train", "Tr KL", ("kl_train",)),
    ("diversity", "diversity", ("diversity",)),
    ("latent_diversity", "latent diversity", ("latent_diversity", "mean")),
)
# (column, file, label, log scale) of the curves over training
CURVES: tuple[tuple[str, str, str, bool], ...] = (
    ("val/kl", "log", "validation KL", True),
    ("diversity", "curves", "diversity", False),
    ("latent_diversity_mean", "curves", "latent diversity of h_z", False),
    ("gate_open", "curves", "fraction of g's units open under the prior", False),
)
STYLES = ("-", "--", ":", "-.")
#: the final values the README's block shows (capacity.md has every one of FINAL; latent diversity's
#: values do not compare across widths: h_z has one dimension per unit)
README_FINAL = ("kl_test", "diversity")


@dataclass(frozen=True)
class Run:
    method: str
    width: int
    seed: int | None
    path: Path
    metrics: dict

    def curve(self, column: str, source: str) -> pd.DataFrame:
        """(step, column) over training; a step logged twice (a resumed run) keeps its last value."""
        path = self.path / (LOG_FILE if source == "log" else Path("curves.csv"))
        if not path.is_file():
            return pd.DataFrame(columns=["step", column])
        frame = pd.read_csv(path)
        if column not in frame:
            return pd.DataFrame(columns=["step", column])
        frame = frame[["step", column]].dropna()
        return frame.groupby("step", as_index=False).last().sort_values("step")


def find_runs(roots: Sequence[Path], wanted: Sequence[str], dataset: str) -> list[Run]:
    """The evaluated runs of `wanted` on `dataset` below `roots`, each once (method, width, seed:
    the first root that holds it wins, so a live run before its archive)."""
    found: dict[tuple, Run] = {}
    for root in roots:
        if not root.is_dir():
            raise SystemExit(f"error: {root}: no such runs folder")
        for result in collect(root):
            if result.baseline or result.status != "ok" or result.method not in wanted or result.dataset != dataset:
                continue
            width = int(OmegaConf.load(result.path / "config.yaml").model.hidden_size)
            run = Run(str(result.method), width, result.seed, result.path, result.metrics or {})
            found.setdefault((run.method, run.width, run.seed), run)
    return sorted(found.values(), key=lambda r: (list(wanted).index(r.method), r.width, r.seed or 0))


def groups(runs: Sequence[Run]) -> dict[tuple[str, int], list[Run]]:
    grouped: dict[tuple[str, int], list[Run]] = {}
    for run in runs:
        grouped.setdefault((run.method, run.width), []).append(run)
    return grouped


def values(runs: Sequence[Run], where: tuple[str, ...]) -> list[float]:
    return [float(v) for v in (lookup(r.metrics, where) for r in runs) if v is not None]


def compare(wide: list[float], base: list[float]) -> dict:
    """A wider width's values against the narrowest's: a Welch interval where both have n >= 2."""
    if not wide or not base:
        return {"verdict": "no values"}
    if len(wide) >= 2 and len(base) >= 2:
        difference, low, high = welch(wide, base)
        verdict = (
            "higher" if low > 0 else "lower" if high < 0 else f"no difference shown ({len(wide)} and {len(base)} seeds)"
        )
        return {"difference": difference, "interval": [low, high], "verdict": verdict}
    mean = statistics.fmean(wide)
    outside = mean < min(base) or mean > max(base)
    where = "outside" if outside else "within"
    return {
        "difference": mean - statistics.fmean(base),
        "range": where,
        "verdict": f"{where} the narrower seeds' range [{min(base):.3g}, {max(base):.3g}] "
        f"({len(wide)} and {len(base)} seeds: no interval)",
    }


def summarise(runs: Sequence[Run]) -> dict:
    grouped = groups(runs)
    rows, comparisons = [], []
    for (method, width), members in grouped.items():
        row: dict = {"method": method, "width": width, "seeds": [r.seed for r in members]}
        row["runs"] = [shown(r.path) for r in members]
        for key, _, where in FINAL:
            found = values(members, where)
            row[key] = {"values": found, "mean": statistics.fmean(found) if found else None}
            row[key]["std"] = statistics.stdev(found) if len(found) > 1 else None
        rows.append(row)
    for method in dict.fromkeys(r.method for r in runs):
        widths = sorted(w for m, w in grouped if m == method)
        for width in widths[1:]:
            for key, _, where in FINAL:
                wide, base = values(grouped[(method, width)], where), values(grouped[(method, widths[0])], where)
                entry = {"method": method, "metric": key, "width": width, "against": widths[0]}
                comparisons.append({**entry, **compare(wide, base)})
    return {"rows": rows, "comparisons": comparisons, **keyed(rows, comparisons)}


def keyed(rows: Sequence[dict], comparisons: Sequence[dict]) -> dict:
    """The rows as by.METHOD.WIDTH and the comparisons as against.METHOD.METRIC.WIDTH: keys that
    documents (`stochmotion.reports.fill`) can name, whatever order the runs were found in."""
    by: dict[str, dict[str, dict]] = {}
    against: dict[str, dict[str, dict[str, dict]]] = {}
    for row in rows:
        by.setdefault(row["method"], {})[str(row["width"])] = row
    for c in comparisons:
        against.setdefault(c["method"], {}).setdefault(c["metric"], {})[str(c["width"])] = c
    return {"by": by, "against": against}


def cell(entry: dict) -> str:
    if entry["mean"] is None:
        return "no value"
    n = len(entry["values"])
    return f"{entry['mean']:.3g}" + (f" ± {entry['std']:.2g}" if entry["std"] is not None else "") + f" ({n})"


def markdown(summary: dict, command: str, records: Sequence[Path], out: Path) -> str:
    """capacity.md; `records`: the REPRODUCTION.md files beside the runs, linked from `out`."""
    links = [f"[{shown(r)}]({os.path.relpath(r.absolute(), out.absolute())})" for r in records]
    made = ", ".join(links) or "no REPRODUCTION.md beside the runs"
    lines = [
        "# Capacity: the same setting at several hidden sizes",
        "",
        f"Generated by `{command}` from the runs listed below. Final values: mean ± sample std",
        "(seeds) at the evaluated checkpoint of each run (every column from one checkpoint). Against the",
        "narrowest width: the difference of the means with its 95 % Welch interval where both widths",
        "have two seeds or more; otherwise only whether the wider runs' mean lies outside the range",
        "of the narrower seeds, which decides nothing. The curves over training: [capacity.png](capacity.png).",
        "Latent diversity is a distance between h_z vectors of as many dimensions as hidden units: across",
        "widths compare its course over training, not its values (at initialisation a distance between",
        "random vectors grows with the square root of their dimension).",
        f"How the runs were made (commands, commit, machine): {made}.",
        "",
        "| method | hidden units | " + " | ".join(label for _, label, _ in FINAL) + " | runs |",
        "|---|---|" + "---|" * len(FINAL) + "---|",
    ]
    for row in summary["rows"]:
        cells = " | ".join(cell(row[key]) for key, _, _ in FINAL)
        lines.append(f"| {methods.label(row['method'])} | {row['width']} | {cells} | {', '.join(row['runs'])} |")
    if summary["comparisons"]:
        lines += ["", "| method | metric | wider - narrower | 95 % interval | verdict |", "|---|---|---|---|---|"]
    labels = {key: label for key, label, _ in FINAL}
    for c in summary["comparisons"]:
        difference = f"{c['difference']:.3g}" if "difference" in c else "n/a"
        span = f"[{c['interval'][0]:.3g}, {c['interval'][1]:.3g}]" if "interval" in c else "no interval"
        what = f"{labels[c['metric']]}, {c['width']} against {c['against']} units"
        lines.append(f"| {methods.label(c['method'])} | {what} | {difference} | {span} | {c['verdict']} |")
    return "\n".join(lines) + "\n"


def short_verdict(c: dict) -> str:
    """A comparison in a few words, for the README (its range and seeds are in the cells)."""
    if "interval" in c:
        return f"{c['verdict']} [{c['interval'][0]:.3g}, {c['interval'][1]:.3g}]"
    if "range" not in c:
        return c["verdict"]  # no values
    return f"{c['range']} the {c['against']}-unit range"


def readme_block(directory: Path, link_dir: Path | None = None) -> str:
    """The README's lines for the capacity point of `directory` (its capacity.json): a method a row,
    a final value of README_FINAL a column, each width's cell and each wider width's comparison
    with the narrowest; links to `link_dir` (the directory as the README names it; default
    `directory`)."""
    path = directory / "capacity.json"
    if not path.is_file():
        return f"No capacity point yet: `{path}` does not exist (`make capacity`).\n"
    summary = json.loads(path.read_text())
    labels = {key: label for key, label, _ in FINAL}
    lines = ["| method | " + " | ".join(labels[k] for k in README_FINAL) + " |", "|---" * (len(README_FINAL) + 1) + "|"]
    for method, widths in summary["by"].items():
        narrowest = min(widths, key=int)
        cells = []
        for key in README_FINAL:
            parts = [f"{narrowest}: {cell(widths[narrowest][key])}"]
            for width in sorted(widths, key=int)[1:]:
                against = summary["against"][method][key][width]
                parts.append(f"{width}: {cell(widths[width][key])}, {short_verdict(against)}")
            cells.append("; ".join(parts))
        lines.append(f"| {methods.label(method)} | " + " | ".join(cells) + " |")
    target = (link_dir or directory) / "capacity.md"
    note = (
        "Cells: units: mean ± std (seeds) at the evaluated checkpoints; a wider width against the narrowest, "
        "with a Welch interval where both have 2 seeds or more, otherwise none and no verdict. Tr KL, latent diversity "
        f"and the curves over training: [{target}]({target})."
    )
    return "\n".join(lines) + "\n\n" + note + "\n"


def figure(runs: Sequence[Run], out: Path) -> Path:
    grouped = groups(runs)
    widths = sorted({w for _, w in grouped})
    fig = Figure(figsize=(5 * len(CURVES), 4))
    for i, (column, source, title, log) in enumerate(CURVES):
        ax = fig.add_subplot(1, len(CURVES), i + 1)
        for (method, width), members in grouped.items():
            parts = [r.curve(column, source) for r in members]
            parts = [p for p in parts if not p.empty]
            if not parts:
                continue
            mean = pd.concat(parts).groupby("step", as_index=False).mean().sort_values("step")
            ax.plot(
                mean["step"],
                mean[column],
                color=methods.colour(method),
                linestyle=STYLES[widths.index(width) % len(STYLES)],
                marker=".",
                label=f"{methods.label(method)}, {width} units (n = {len(parts)})",
            )
        ax.set_title(f"{title}\nover training (mean over seeds)", fontsize=9)
        ax.set_xlabel("training iteration")
        ax.set_ylabel(title + (" (log scale)" if log else ""))
        if log:
            ax.set_yscale("log")
        if ax.get_legend_handles_labels()[0]:
            ax.legend(fontsize=7)
    fig.subplots_adjust(wspace=0.3)
    return save(fig, out)


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(
        prog="python -m stochmotion.reports.capacity", description=__doc__.split("\n\n")[0]
    )
    parser.add_argument("--runs", nargs="+", type=Path, required=True, help="runs folders or their archives")
    parser.add_argument("--out", type=Path, required=True)
    parser.add_argument("--methods", default="yan,mixmatch", help="comma-separated (default yan,mixmatch)")
    parser.add_argument("--dataset", default="h36m")
    args = parser.parse_args(argv)
    wanted = [m for m in args.methods.split(",") if m]
    runs = find_runs(args.runs, wanted, args.dataset)
    if not runs:
        print(
            f"error: no evaluated run of {', '.join(wanted)} on {args.dataset} below {' '.join(map(str, args.runs))}",
            file=sys.stderr,
        )
        return 1
    command = (
        f"python -m stochmotion.reports.capacity --runs {' '.join(shown(r) for r in args.runs)} --out {shown(args.out)}"
        + (f" --methods {args.methods}" if args.methods != "yan,mixmatch" else "")
        + (f" --dataset {args.dataset}" if args.dataset != "h36m" else "")
    )
    args.out.mkdir(parents=True, exist_ok=True)
    summary = {"command": command, **summarise(runs)}
    (args.out / "capacity.json").write_text(json.dumps(summary, indent=1) + "\n")
    records = [root.parent / "REPRODUCTION.md" for root in args.runs if (root.parent / "REPRODUCTION.md").is_file()]
    (args.out / "capacity.md").write_text(markdown(summary, command, records, args.out))
    figure(runs, args.out / "capacity.png")
    print(f"wrote {shown(args.out / 'capacity.md')}, capacity.json, capacity.png")
    return 0


if __name__ == "__main__":
    sys.exit(main())
