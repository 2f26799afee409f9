"""What the reproduction does differently under each test protocol (`Scale.protocol`).

The reproduction (stochmotion.drivers.reproduce) trains the same way under every protocol; what
differs is which datasets and reference rows a scale has, how a run or a baseline is evaluated and
which file says it was, how the evaluated runs are archived, and which report is made from them.
`steps_for(scale)` gives the scale's `ProtocolSteps`:

- `PaperSteps` (`protocol: paper`, SPEC 4.1-4.3): Human3.6M and CMU at 25 Hz; every baseline of
  conf/baseline (zero velocity, real motion) through `evaluate.py baseline=`, each run through
  `evaluate.py run_dir=` into `RUN/eval/metrics.json`; Tables 1-3 and the figures
  (`python -m stochmotion.reports`) from the archive and the live runs together.
- `PositionSteps` (`protocol: positions`, SPEC 4.4): its one dataset, `h36m_positions`; zero
  velocity on the protocol's 48-vectors and every run through `python -m
  stochmotion.evaluation.positions` into `position_protocol.json`; the position table
  (`python -m stochmotion.reports.positions`) from the archived records. It has no real-motion
  row (the true futures would score 0) and no curves.
"""

from __future__ import annotations

from collections.abc import Callable, Sequence
from pathlib import Path

from stochmotion import methods as registry
from stochmotion.data.positions import DATASET as POSITIONS_DATASET
from stochmotion.drivers.commands import (
    baseline_command,
    evaluate_command,
    positions_baseline_command,
    positions_command,
    positions_reports_command,
    reports_command,
)
from stochmotion.reports.archive import archive, archive_positions
from stochmotion.reports.cli import main as reports_main
from stochmotion.reports.positions import main as positions_main
from stochmotion.scales import Scale, quoted
from stochmotion.training.rundir import POSITIONS_FILE

PAPER_DATASETS = ("h36m", "cmu")
POSITION_BASELINES = ("zero_velocity",)  # the position protocol's reference rows


def source_overrides(sources: dict[str, str], dataset: str) -> list[str]:
    """train.py / evaluate.py's override for the dataset's release, if `--source` gave one."""
    return [f"data.source={quoted(sources[dataset])}"] if dataset in sources else []


class ProtocolSteps:
    """The protocol-specific parts of a reproduction; see the module docstring."""

    datasets: tuple[str, ...]  # what `--dataset all` reproduces
    baseline_done: str  # the file below a baseline's folder that says it was evaluated
    evaluation_done: str  # the file below a run that says it was evaluated
    report_main: Callable[[list[str]], int]  # runs the report command's arguments in this process
    takes_extra_args = True  # whether --eval-arg and --report-arg reach its commands

    def __init__(self, scale: Scale, sources: dict[str, str]):
        self.scale, self.sources = scale, sources

    def baselines(self) -> tuple[str, ...]:
        raise NotImplementedError

    def baseline_command(self, dataset: str, baseline: str, out: Path, eval_args: Sequence[str]) -> list[str]:
        raise NotImplementedError

    def evaluate_command(self, run_dir: Path, eval_args: Sequence[str]) -> list[str]:
        raise NotImplementedError

    def report_command(self, archived: Path, runs: Path, out: Path, report_args: Sequence[str]) -> list[str]:
        raise NotImplementedError

    def archive(self, runs: Path, archived: Path) -> list[Path]:
        """The evaluated runs' small files, from RUNS into OUT/runs."""
        raise NotImplementedError


class PaperSteps(ProtocolSteps):
    datasets = PAPER_DATASETS
    baseline_done = "metrics.json"
    evaluation_done = "eval/metrics.json"
    report_main = staticmethod(reports_main)

    def baselines(self) -> tuple[str, ...]:
        return registry.baselines()

    def baseline_command(self, dataset: str, baseline: str, out: Path, eval_args: Sequence[str]) -> list[str]:
        overrides = [
            *source_overrides(self.sources, dataset),
            *eval_args,
            *(["overwrite=true"] if out.exists() else []),
        ]
        return baseline_command(baseline, dataset, out, self.scale, overrides)

    def evaluate_command(self, run_dir: Path, eval_args: Sequence[str]) -> list[str]:
        # Reached only without eval/metrics.json: what an earlier, interrupted evaluation left (its
        # samples, its Quality classifier's folder) is replaced.
        overrides = [*eval_args, *(["overwrite=true"] if (run_dir / "eval").exists() else [])]
        return evaluate_command(run_dir, self.scale, overrides)

    def report_command(self, archived: Path, runs: Path, out: Path, report_args: Sequence[str]) -> list[str]:
        # runs archived by earlier invocations, on other machines, stand beside today's
        return reports_command([archived, runs], out, report_args)

    def archive(self, runs: Path, archived: Path) -> list[Path]:
        # A scale with settings shares RUNS between them (and its extra settings): each report
        # archives the runs of the settings it reports.
        return archive(runs, archived, self.scale.settings or None)


class PositionSteps(ProtocolSteps):
    datasets = (POSITIONS_DATASET,)
    baseline_done = POSITIONS_FILE
    evaluation_done = POSITIONS_FILE
    report_main = staticmethod(positions_main)
    takes_extra_args = False  # its commands have fixed options (K = 50 over every window)

    def baselines(self) -> tuple[str, ...]:
        return POSITION_BASELINES

    def baseline_command(self, dataset: str, baseline: str, out: Path, eval_args: Sequence[str]) -> list[str]:
        return positions_baseline_command(baseline, out, self.sources.get(dataset))

    def evaluate_command(self, run_dir: Path, eval_args: Sequence[str]) -> list[str]:
        return positions_command(run_dir)

    def report_command(self, archived: Path, runs: Path, out: Path, report_args: Sequence[str]) -> list[str]:
        return positions_reports_command(archived, out)

    def archive(self, runs: Path, archived: Path) -> list[Path]:
        return archive_positions(runs, archived)


STEPS: dict[str, type[ProtocolSteps]] = {"paper": PaperSteps, "positions": PositionSteps}


def steps_for(scale: Scale, sources: dict[str, str] | None = None) -> ProtocolSteps:
    """The steps of `scale.protocol` (one of stochmotion.scales.PROTOCOLS)."""
    return STEPS[scale.protocol](scale, sources or {})
