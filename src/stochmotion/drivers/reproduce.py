"""The CPU-scale reproduction: train, evaluate and report every method on Human3.6M and CMU.

    make reproduce-cpu                      # both datasets, about 70 minutes on 2 cores
    make reproduce-cpu DATASET=h36m         # one part; run DATASET=cmu later
    python -m stochmotion.drivers.reproduce --dataset h36m --methods mixmatch,none
    python -m stochmotion.drivers.reproduce --scale cpu_long --dataset h36m --methods yan,mixmatch --jobs 2

For each dataset the reproduction evaluates the baselines (zero velocity, and real motion as the
Quality metric's reference row) and, for each method
(the four stochastic schemes and the deterministic GRU), trains one run, evaluates it and, for
the stochastic schemes on Human3.6M (`--curves-on`), records the Fig. 5-6 curves: the
training_curves callback during training, then the Quality of every periodic checkpoint. Every
step is a plain `train.py` / `evaluate.py` / `python -m stochmotion.evaluation.curves` command,
printed before it runs. Then it writes the
tables and figures (`python -m stochmotion.reports`) and a record of the reproduction.

A scale is an experiment with a `scale:` block (conf/experiment/<scale>.yaml, stochmotion.scales),
which gives, with its `eval:` block, the options of every command below. A scale with several
settings (`scale.settings`, e.g. cpu_long: two teacher-forcing lengths)
trains every method under each of them, in `RUNS/<dataset>/<experiment>/<method>-seed<seed>/`;
the report gives one table per setting. `--settings A` trains and reports setting A alone, into
`OUT/A/` by default (`reports/cpu_long/cpu_long/`), so that the settings of a scale too long for
one sitting can be run one at a time and each report stands on its own. `--jobs N` trains N runs
at a time, each with its share of the cores (`OMP_NUM_THREADS`), then evaluates them N at a time
with the same shares.

Resumable: the runs live at fixed places, `RUNS/<dataset>/<method>-seed<seed>/` and
`RUNS/<dataset>/<baseline>/`, and a step whose output exists is not redone. A run or baseline
whose folder is gone (it did not outlive its machine) but whose evaluated record is archived
in OUT/runs at the same path is not redone either: it stands in the tables from the archive
(delete the archived folder to train it again). An
interrupted training run continues from its last.ckpt (`train.py resume=`); one that left no
checkpoint is moved aside (`<dir>.attempt-<time>`) and started again. A failed step is
recorded and the others go on; the exit status is non-zero if any failed. `--train-only` trains
and stops (no baseline, evaluation, curve or report): the runs of a long plan can train while the
evaluation is still being settled, and a later invocation without it evaluates and reports them.

Record (stochmotion.drivers.record): `RUNS/reproduction_log.jsonl` gets a line per invocation
and per step (command, exit status, wall time), across all invocations; from it
`OUT/reproduction.json` and `OUT/REPRODUCTION.md` give the exact commands, the git commit, the
machine and the wall times per dataset, method and step. The record and the report show paths
relative to the checkout that holds OUT (`stochmotion.files.shown_relative_to`), also when the
driver runs from another one.

`--scale smoke` swaps the cpu_small settings for seconds-long ones (tests of this machinery).

What differs between the test protocols (`scale.protocol`: the paper's; the position protocol,
SPEC 4.4, `--scale position_protocol`) is in stochmotion.drivers.protocol_steps: the datasets,
the reference rows, the evaluation commands and the files that say they are done, the archive
and the report.
"""

from __future__ import annotations

import argparse
import dataclasses
import json
import os
import shlex
import shutil
import sys
import threading
import time
import uuid
from concurrent.futures import ThreadPoolExecutor
from pathlib import Path

from stochmotion import methods as registry
from stochmotion import scales
from stochmotion.drivers.commands import curves_command, python, resume_command, train_command
from stochmotion.drivers.protocol_steps import PAPER_DATASETS, PositionSteps, source_overrides, steps_for
from stochmotion.drivers.record import LOG_FILE, default_out, step_entry, write_record
from stochmotion.drivers.steps import run, thread_env
from stochmotion.evaluation.curves import checkpoint_step, read_curves
from stochmotion.files import shown_relative_to
from stochmotion.project import checkout_of, git_state, machine, project_root
from stochmotion.reports.discovery import ATTEMPT, training_status
from stochmotion.scales import Scale
from stochmotion.training.rundir import CURVES_FILE

TABLES, CURVE_FIGURES = ("table1", "table2", "table3"), ("fig5", "fig6")


def trained_methods() -> tuple[str, ...]:
    """The schemes of conf/conditioning that a table shows (stochmotion.methods)."""
    return registry.schemes(TABLES)


def baselines() -> tuple[str, ...]:
    """The paper protocol's reference rows (conf/baseline), each evaluated once per dataset."""
    return registry.baselines()


ARCHIVE = "runs"  # OUT/runs: the evaluated runs' small files, committed with the report


def run_dir(runs: Path, dataset: str, method: str, seed: int, setting: str | None = None) -> Path:
    """Where a method's run lives; below its setting's folder for a scale with several settings."""
    return (runs / dataset / setting if setting else runs / dataset) / f"{method}-seed{seed}"


def baseline_dir(runs: Path, dataset: str, baseline: str = "zero_velocity") -> Path:
    return runs / dataset / baseline


# ------------------------------------------------------------------------------ steps


class Reproduction:
    """The steps of one invocation, each skipped when its output exists; see the module docstring."""

    def __init__(
        self,
        scale: Scale,
        runs: Path,
        out: Path,
        seed: int | tuple[int, ...] = 0,
        sources: dict | None = None,
        train_args: tuple = (),
        eval_args: tuple = (),
        curves: bool = True,
        dry_run: bool = False,
        report_args: tuple = (),
        curves_on: tuple = ("h36m",),
        jobs: int = 1,
        train_only: bool = False,
    ):
        self.scale, self.runs, self.out = scale, runs, out
        self.seeds = (seed,) if isinstance(seed, int) else tuple(seed)  # trained side by side, `jobs` at a time
        self.seed = self.seeds[0]
        self.train_only = train_only  # train the runs, evaluate and report nothing (a later invocation does)
        self.jobs = max(1, jobs)
        self._log_lock = threading.Lock()
        self.sources = sources or {}
        self.train_args, self.eval_args, self.curves, self.dry_run = train_args, eval_args, curves, dry_run
        self.report_args, self.curves_on = report_args, curves_on
        self.invocation = uuid.uuid4().hex[:12]
        self.failures: list[str] = []
        self.protocol = steps_for(scale, self.sources)  # what the scale's test protocol evaluates and reports

    # -- log
    def log(self, **entry) -> None:
        if self.dry_run:
            return
        self.runs.mkdir(parents=True, exist_ok=True)
        with self._log_lock, open(self.runs / LOG_FILE, "a") as stream:
            stream.write(json.dumps({"invocation": self.invocation, **entry}) + "\n")

    def step(self, kind: str, dataset: str, method: str, command: list[str], env: dict | None = None) -> bool:
        result = run(command, env, dry_run=self.dry_run)
        self.log(**step_entry(kind, dataset, method, command, result.returncode, result.wall_s, result.started))
        if result.returncode != 0:
            self.failures.append(f"{dataset}/{method}: {kind} exited {result.returncode}")
        return result.returncode == 0

    # -- one dataset
    def archived(self, directory: Path, done: str) -> Path | None:
        """The archived copy of a run or baseline folder (OUT/runs, at its path below RUNS) where
        the folder is gone and the copy holds its evaluation's record `done`: evaluated and
        archived by an earlier invocation, on a machine that did not keep its directory."""
        if directory.exists():
            return None
        copy = self.out / ARCHIVE / directory.relative_to(self.runs)
        if not (copy / done).is_file():
            return None
        print(f"= {directory}: evaluated and archived already, in {copy}; not redone")
        return copy

    def baseline(self, dataset: str, baseline: str) -> None:
        out = baseline_dir(self.runs, dataset, baseline)
        if (out / self.protocol.baseline_done).is_file():
            print(f"= {out}: evaluated already")
            return
        if self.archived(out, self.protocol.baseline_done):
            return
        self.step("baseline", dataset, baseline, self.protocol.baseline_command(dataset, baseline, out, self.eval_args))

    def wants_curves(self, dataset: str, method: str) -> bool:
        return self.curves and method in registry.schemes(CURVE_FIGURES) and dataset in self.curves_on

    def settings(self) -> tuple[str | None, ...]:
        """The experiments trained side by side (None: the scale's own, in the flat layout)."""
        return self.scale.settings or (None,)

    def run_dir(self, dataset: str, method: str, setting: str | None, seed: int | None = None) -> Path:
        return run_dir(self.runs, dataset, method, self.seed if seed is None else seed, setting)

    @staticmethod
    def label(method: str, setting: str | None, seed: int = 0) -> str:
        """The method's name in the record: `<setting>/<method>`, with `-seed<n>` for seeds other than 0."""
        return (f"{setting}/{method}" if setting else method) + (f"-seed{seed}" if seed else "")

    def train(
        self, dataset: str, method: str, setting: str | None = None, env: dict | None = None, seed: int | None = None
    ) -> bool:
        seed = self.seed if seed is None else seed
        directory = self.run_dir(dataset, method, setting, seed)
        label = self.label(method, setting, seed)
        status = training_status(directory)["status"] if directory.exists() else "absent"
        if status == "finished":
            print(f"= {directory}: trained already")
            return True
        if status != "absent" and (directory / "checkpoints" / "last.ckpt").is_file():
            return self.step("resume", dataset, label, resume_command(directory), env)
        if status != "absent" and not self.dry_run:
            aside = directory.with_name(f"{directory.name}{ATTEMPT}{time.strftime('%Y%m%d-%H%M%S')}")
            shutil.move(directory, aside)
            print(f"= {directory}: {status} without a checkpoint, moved to {aside}")
        command = train_command(
            setting or self.scale.experiment,
            dataset,
            method,
            seed,
            directory,
            self.scale,
            self.wants_curves(dataset, method),
            [*source_overrides(self.sources, dataset), *self.train_args],
        )
        return self.step("train", dataset, label, command, env)

    def evaluate(
        self, dataset: str, method: str, setting: str | None = None, seed: int | None = None, env: dict | None = None
    ) -> None:
        seed = self.seed if seed is None else seed
        directory = self.run_dir(dataset, method, setting, seed)
        if (directory / self.protocol.evaluation_done).is_file():
            print(f"= {directory}: evaluated already")
            return
        label = self.label(method, setting, seed)
        self.step("evaluate", dataset, label, self.protocol.evaluate_command(directory, self.eval_args), env)

    def quality_curves(
        self, dataset: str, method: str, setting: str | None = None, seed: int | None = None, env: dict | None = None
    ) -> None:
        seed = self.seed if seed is None else seed
        directory = self.run_dir(dataset, method, setting, seed)
        # A checkpoint without a step in its name has no row (the curves skip it).
        steps = {
            s for p in (directory / "checkpoints" / "periodic").glob("*.ckpt") if (s := checkpoint_step(p)) is not None
        }
        rows = read_curves(directory / CURVES_FILE)
        # A row without a gate_open (e.g. of a file from before the column): the curves command adds it.
        if steps and all(rows.get(s, {}).get("quality") and rows.get(s, {}).get("gate_open") for s in steps):
            print(f"= {directory}: quality curve and gate measured already")
            return
        self.step("curves", dataset, self.label(method, setting, seed), curves_command([directory], self.scale), env)

    def after_training(
        self, dataset: str, method: str, setting: str | None, seed: int | None = None, env: dict | None = None
    ) -> None:
        self.evaluate(dataset, method, setting, seed, env)
        if self.wants_curves(dataset, method):
            self.quality_curves(dataset, method, setting, seed, env)

    def dataset(self, dataset: str, methods: tuple[str, ...]) -> None:
        for baseline in () if self.train_only else self.protocol.baselines():
            self.baseline(dataset, baseline)
        # Seed-major: the first seed of every method finishes before the next seed starts.
        runs = [
            (setting, method, seed)
            for seed in self.seeds
            for setting in self.settings()
            for method in methods
            if not self.archived(self.run_dir(dataset, method, setting, seed), self.protocol.evaluation_done)
        ]
        if self.jobs == 1:  # each run evaluated as soon as it is trained, so a stopped invocation keeps it
            for setting, method, seed in runs:
                if (self.train(dataset, method, setting, seed=seed) or self.dry_run) and not self.train_only:
                    self.after_training(dataset, method, setting, seed)
            return
        # N trainings at a time, each with its share of the cores; then the evaluations (and curves)
        # of the trained runs, N at a time with the same shares, so that every core has work (an
        # evaluation beside N trainings would slow them all).
        env = thread_env(self.jobs)
        with ThreadPoolExecutor(max_workers=self.jobs) as pool:
            trained = list(pool.map(lambda run: self.train(dataset, run[1], run[0], env, run[2]), runs))
        ready = [run for run, done in zip(runs, trained) if (done or self.dry_run) and not self.train_only]
        with ThreadPoolExecutor(max_workers=self.jobs) as pool:
            list(pool.map(lambda run: self.after_training(dataset, run[1], run[0], run[2], env), ready))

    # -- record
    def report(self) -> None:
        """The runs' small files archived into OUT/runs (`stochmotion.reports.archive`), then the
        tables from the archive and the runs together: runs archived by earlier invocations, on
        other machines, stand in the tables beside today's."""
        if not self.dry_run:
            self.protocol.archive(self.runs, self.out / ARCHIVE)
        # its own folder, regenerated at every part
        command = self.protocol.report_command(self.out / ARCHIVE, self.runs, self.out, self.report_args)
        print("+ " + shlex.join(command), flush=True)
        if self.dry_run:
            return
        started = time.time()
        # in this process: the arguments after `python -m <module>`
        returncode = self.protocol.report_main(command[3:])
        self.log(**step_entry("report", "", "", command, returncode, time.time() - started, started))


# ------------------------------------------------------------------------------ entry


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(
        prog="python -m stochmotion.drivers.reproduce", description=__doc__.split("\n\n")[0]
    )
    parser.add_argument(
        "--scale",
        default=os.environ.get("STOCHMOTION_REPRODUCE_SCALE", "cpu_small"),
        choices=scales.available(),
        help="an experiment with a `scale:` block (default cpu_small)",
    )
    parser.add_argument(
        "--dataset",
        default="all",
        choices=("all", *PAPER_DATASETS, *PositionSteps.datasets),
        help="default: the scale's datasets",
    )
    known = trained_methods()
    variants = registry.ablations(TABLES)
    parser.add_argument(
        "--methods",
        default=",".join(known),
        help=f"comma-separated subset of {','.join(known)} (conf/conditioning), or of its ablations "
        f"{','.join(variants)} (trained only when named)",
    )
    parser.add_argument("--seed", type=int, default=0)
    parser.add_argument("--seeds", help="comma-separated seeds trained side by side (replaces --seed), e.g. 0,1,2")
    parser.add_argument("--runs", help="where the runs go (default runs/SCALE)")
    parser.add_argument("--out", help="where tables, figures and the record go (default reports/SCALE)")
    parser.add_argument(
        "--source",
        action="append",
        default=[],
        metavar="DATASET=PATH",
        help="the release of a dataset, if not in the default place (repeatable)",
    )
    parser.add_argument("--train-arg", action="append", default=[], help="extra train.py override (repeatable)")
    parser.add_argument("--eval-arg", action="append", default=[], help="extra evaluate.py override (repeatable)")
    parser.add_argument("--report-arg", action="append", default=[], help="extra python -m stochmotion.reports option")
    parser.add_argument("--no-curves", action="store_true", help="skip the Fig. 5-6 training curves")
    parser.add_argument("--curves-on", default="h36m", help="datasets whose runs get Fig. 5-6 curves (default h36m)")
    parser.add_argument(
        "--settings",
        help="comma-separated subset of the scale's settings (default all); "
        "the report goes to OUT/<settings> unless --out is given",
    )
    parser.add_argument("--jobs", type=int, default=1, help="training runs at a time, the cores shared out (default 1)")
    parser.add_argument("--dry-run", action="store_true", help="print the commands without running them")
    parser.add_argument(
        "--train-only",
        action="store_true",
        help="train the runs and stop: no baseline, evaluation, curve or report (a later invocation does them)",
    )
    args = parser.parse_args(argv)
    methods = tuple(m for m in args.methods.split(",") if m)
    unknown = sorted(set(methods) - set(known) - set(variants))
    sources = dict(s.split("=", 1) for s in args.source if "=" in s)
    if unknown or len(sources) != len(args.source):
        print(f"error: unknown methods {unknown} or a --source without DATASET=PATH", file=sys.stderr)
        return 2
    scale = scales.load(args.scale)
    if args.settings:
        settings = tuple(s for s in args.settings.split(",") if s)
        if not settings or set(settings) - set(scale.settings) - set(scale.extra_settings):
            print(
                f"error: --settings {args.settings}: "
                f"the {scale.name} scale has {', '.join(scale.settings + scale.extra_settings) or 'no settings'}",
                file=sys.stderr,
            )
            return 2
        scale = dataclasses.replace(scale, settings=settings)
    refused = [f"--{name}-arg" for name in ("eval", "report") if getattr(args, f"{name}_arg")]
    if refused and not steps_for(scale).takes_extra_args:
        print(
            f"error: {' and '.join(refused)}: the {scale.name} scale's evaluation and report "
            "(python -m stochmotion.evaluation.positions, python -m stochmotion.reports.positions) take none",
            file=sys.stderr,
        )
        return 2
    runs = Path(args.runs or f"runs/{args.scale}").resolve()
    out = Path(args.out or default_out(args.scale, scale.settings if args.settings else ())).resolve()
    report_args = tuple(args.report_arg) + (
        ("--setting", scale.settings[0]) if args.settings and len(scale.settings) == 1 else ()
    )
    reproduction = Reproduction(
        scale,
        runs,
        out,
        tuple(int(s) for s in args.seeds.split(",")) if args.seeds else args.seed,
        sources,
        tuple(args.train_arg),
        tuple(args.eval_arg),
        not args.no_curves,
        args.dry_run,
        report_args,
        tuple(args.curves_on.split(",")),
        args.jobs,
        args.train_only,
    )
    started = time.time()
    command = shlex.join(python("-m", "stochmotion.drivers.reproduce", *(sys.argv[1:] if argv is None else argv)))
    reproduction.log(
        event="start",
        command=command,
        started=time.strftime("%Y-%m-%dT%H:%M:%S"),
        git=git_state(),
        machine=machine(),
        scale=args.scale,
        out=str(out.relative_to(checkout)) if (checkout := checkout_of(out)) else str(out),
    )
    reproducible = reproduction.protocol.datasets
    chosen = reproducible if args.dataset == "all" else (args.dataset,)
    if set(chosen) - set(reproducible):
        print(f"error: --dataset {args.dataset} is not a dataset of the {scale.name} scale", file=sys.stderr)
        return 2
    for dataset in chosen:
        reproduction.dataset(dataset, methods)
    reports = not (args.dry_run or args.train_only)
    # The record and the report name their paths as the checkout that holds OUT sees them, also
    # when this one is another (a worktree at a fixed commit writing into the main checkout).
    with shown_relative_to(checkout_of(out) or project_root(())):
        if reports:
            write_record(runs, out)  # so that the report's index links it; rewritten below with the report's time
        if not args.train_only:
            reproduction.report()
        reproduction.log(event="end", wall_s=round(time.time() - started, 1))
        if reports:
            write_record(runs, out)
    for failure in reproduction.failures:
        print(f"failed: {failure}", file=sys.stderr)
    return 1 if reproduction.failures else 0


if __name__ == "__main__":
    sys.exit(main())
