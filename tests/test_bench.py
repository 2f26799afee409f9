"""bench/run.py's bookkeeping: how sections are merged into reports/bench.json, and which kept
runs the precision section (bench/real_data.py) may reuse."""

from __future__ import annotations

import importlib.util
import json
import sys
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]
_spec = importlib.util.spec_from_file_location("bench_run", ROOT / "bench" / "run.py")
assert _spec is not None and _spec.loader is not None
bench = importlib.util.module_from_spec(_spec)  # bench/run.py, which puts bench/ on the path for its modules
sys.modules["bench_run"] = bench
_spec.loader.exec_module(bench)
real_data = importlib.import_module("real_data")  # bench/real_data.py, as bench/run.py imported it


def section(cpu: str, finished: str, commit: str = "abc") -> dict:
    return {
        "command": f"python bench/run.py on {cpu}",
        "git_commit": commit,
        "seconds": 1.0,
        "finished": finished,
        "machine": {"cpu": cpu},
    }


def test_a_merged_section_keeps_the_others_with_the_machine_each_ran_on(tmp_path):
    out = tmp_path / "bench.json"
    old = {"train": {"command": "old", "git_commit": "c0", "seconds": 1.0, "finished": "2026-01-01T00:00:00+0000"}}
    out.write_text(json.dumps({"machine": {"cpu": "Xeon"}, "speedup_cpu_small": 1.5, "sections": old}))
    result = bench.write_figures(out, {"x": 1}, {"precision": section("EPYC", "2026-02-01T00:00:00+0000")}, True)
    assert json.loads(out.read_text()) == result
    assert result["speedup_cpu_small"] == 1.5 and result["x"] == 1
    assert result["sections"]["train"]["machine"] == {"cpu": "Xeon"}  # from the file's, as before sections had one
    assert result["sections"]["precision"]["machine"] == {"cpu": "EPYC"}
    assert result["machine"] == {"cpu": "Xeon"}  # the train section's: the speed targets' machine
    assert result["command"] == "python bench/run.py on EPYC"  # the latest section's


def test_two_invocations_merging_at_once_keep_both_sections(tmp_path):
    out = tmp_path / "bench.json"
    first = {"approaches": section("EPYC", "2026-02-01T00:00:00+0000")}
    bench.write_figures(out, {"a": 1}, first, True)
    # Another invocation, started before the first wrote, writes its own section after it.
    result = bench.write_figures(out, {"b": 2}, {"precision": section("EPYC", "2026-02-02T00:00:00+0000")}, True)
    assert result["a"] == 1 and result["b"] == 2
    assert set(result["sections"]) == {"approaches", "precision"}
    assert result["machine"] == {"cpu": "EPYC"}  # no train section: the latest


def test_without_merge_only_this_invocations_figures_are_written(tmp_path):
    out = tmp_path / "bench.json"
    out.write_text(json.dumps({"old": 1, "sections": {"train": section("Xeon", "2026-01-01T00:00:00+0000")}}))
    result = bench.write_figures(out, {"new": 2}, {"data": section("EPYC", "2026-02-01T00:00:00+0000")}, False)
    assert "old" not in result and set(result["sections"]) == {"data"}


@pytest.mark.parametrize(
    ("stamp", "commit", "reused"),
    [("c1", "c1", True), ("c0", "c1", False), (None, "c1", False), ("c1-dirty", "c1-dirty", False)],
)
def test_a_kept_run_is_reused_only_when_this_clean_commit_finished_it(tmp_path, monkeypatch, stamp, commit, reused):
    run = tmp_path / "seed0" / "fp32"
    run.mkdir(parents=True)
    (run / "metrics.json").write_text(json.dumps({"global_step": 500, "val/elbo": 1.0}))
    if stamp is not None:
        (run / "bench_commit").write_text(stamp)
    trained = []

    def train_run(archive, directory, overrides, inductor_cache):
        trained.append(overrides)
        directory.mkdir(parents=True)
        (directory / "metrics.json").write_text(json.dumps({"global_step": 500, "val/elbo": 2.0}))
        return 0.0, {"global_step": 500, "val/elbo": 2.0}

    monkeypatch.setattr(real_data, "train_run", train_run)
    metrics = real_data.kept_run(tmp_path / "h3.6m.zip", run, ["seed=0"], commit, tmp_path / "inductor")
    assert metrics["val/elbo"] == (1.0 if reused else 2.0)
    assert trained == ([] if reused else [["seed=0"]])
    assert (run / "bench_commit").read_text() == (stamp if reused else commit)


def test_the_precision_summary_is_per_seed_and_the_target_needs_every_seed():
    runs = {0: {"fp32": 100.0, "bf16": 102.0}, 1: {"fp32": 100.0, "bf16": 95.0}}
    diffs = real_data.paired_rel_diffs(runs, [0, 1], "bf16", "fp32")
    assert diffs["per_seed"] == pytest.approx({"0": 0.02, "1": 0.05})
    assert diffs["median"] == pytest.approx(0.035) and diffs["max"] == pytest.approx(0.05)
    assert real_data.on_every_seed(dict(diffs), 0.06)["meets_target"]
    missed = real_data.on_every_seed(dict(diffs), 0.03)  # the median is within it, one seed is not
    assert not missed["meets_target"] and missed["missed_by"] == pytest.approx(0.05 / 0.03)
