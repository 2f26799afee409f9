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
- `claims.{md,csv}`: the paper's claims of reports/claims.yaml judged on the tables
  (`stochmotion.reports.claims`);
- `summary.{md,json}`: the numbers findings quote beyond the tables: diversity decomposed,
  sample accuracy, Euler win counts, KL and diversity over training (`stochmotion.reports.summary`);
- `fig4_samples.png`, `samples.gif`, `fig5_latent_diversity.png`, `fig6_diversity_quality.png`
  (`stochmotion.reports.figures`), and `kl_over_training.png`, each scheme's training KL over
  training beside the teacher-forcing and KL-weight schedules (`stochmotion.reports.kl_figure`);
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
import sys
from collections.abc import Sequence
from pathlib import Path

from stochmotion import methods
from stochmotion.files import shown
from stochmotion.project import ProjectRootError, default_literature, project_root
from stochmotion.reports import claims
from stochmotion.reports.build import build_table
from stochmotion.reports.discovery import Result, collect
from stochmotion.reports.draw import FIGURE_FILES, draw_figures
from stochmotion.reports.euler import euler_listing, write_euler_table
from stochmotion.reports.index import write_index
from stochmotion.reports.kl_figure import KL_FIGURE, kl_over_training
from stochmotion.reports.literature import read_literature
from stochmotion.reports.render import write_table
from stochmotion.reports.summary import SUMMARY_JSON, SUMMARY_MD, write_summary
from stochmotion.reports.tables import HORIZONS_MS, STANDARD_ACTIONS, table1_spec, table2_spec, table3_spec

OUTPUT_FILES = (
    *(f"table{i}.{ext}" for i in (1, 2, 3) for ext in ("md", "tex", "csv")),
    "euler_error.md",
    "euler_error.csv",
    "claims.md",
    "claims.csv",
    SUMMARY_MD,
    SUMMARY_JSON,
    *FIGURE_FILES,
    KL_FIGURE,
    "index.md",
)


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


def write_reports(args: argparse.Namespace) -> tuple[list[Path], list[Result]]:
    """Every report of the results below `args.runs` into `args.out`, the index last (it lists the
    others); (the files written, the results read). A new kind of report is one more step here."""
    runs, out = [Path(r) for r in args.runs], Path(args.out)
    out.mkdir(parents=True, exist_ok=True)
    found = [collect(folder) for folder in runs]  # e.g. an archive and the live runs
    everything, results = [r for results in found for r in results], first_of_each(found)
    settings = settings_of(results, args.setting)
    # a run of another setting (say one still training beside these) is not this report's concern
    results = [r for r in results if r.baseline or not r.setting or r.setting in settings]
    source = default_literature() if args.literature is None else Path(args.literature) if args.literature else None
    literature, literature_problems = read_literature(source)
    actions, horizons = tuple(args.actions.split(",")), tuple(args.horizons.split(","))
    written = []
    for spec in (table1_spec(), table2_spec(actions, horizons), table3_spec(actions, horizons)):
        written += write_table([build_table(spec, results, s, literature) for s in settings], out)
    written += claims_for(out, literature_problems)
    command = f"python -m stochmotion.reports --runs {' '.join(shown(r) for r in runs)} --out {shown(out)}"
    written += write_summary(results, settings, out, command)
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
        path, notes = kl_over_training(results, settings, out)
        written.append(path)
        figure_notes += notes
    written.append(write_index(out, runs, written, results, settings, figure_notes, literature_problems))
    return written, results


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
    written, results = write_reports(args)
    for path in written:
        print(path)
    problems = [r for r in results if r.status != "ok"]
    if problems:
        print(
            f"{len(problems)} result(s) without numbers are marked in the tables; see {out / 'index.md'}",
            file=sys.stderr,
        )
    return 0
