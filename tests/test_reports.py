"""`make tables` (stochmotion.reports) on run directories laid out by hand.

Every number a table shows must come from a run it names; a failed, unfinished, unevaluated
or absent run must leave its cell marked and explained, never a crash and never a zero.
The published rows beside the computed ones: tests/test_reports_literature.py.
"""

from __future__ import annotations

import json
import re
import subprocess
from pathlib import Path

import pandas as pd
import pytest
from report_runs import EULER, eval_metrics, fake_run, lay_out_runs, markdown_cells

from stochmotion.reports.cli import main
from stochmotion.reports.discovery import collect

ROOT = Path(__file__).resolve().parents[1]


@pytest.fixture
def runs(tmp_path) -> Path:
    return lay_out_runs(tmp_path)


def test_cells_are_means_over_seeds_with_std_and_name_their_runs(runs, tmp_path):
    assert main(["--runs", str(runs), "--out", str(tmp_path / "out"), "--no-figures"]) == 0
    table = pd.read_csv(tmp_path / "out" / "table1.csv").set_index("method")
    assert table.loc["mixmatch", "h36m/diversity"] == pytest.approx(2.0)
    assert table.loc["mixmatch", "h36m/diversity/std"] == pytest.approx(1.0)  # sample std of 1, 2, 3
    assert table.loc["mixmatch", "h36m/diversity/n"] == 3
    assert all(f"h36m_mixmatch_seed{s}" in table.loc["mixmatch", "sources"] for s in range(3))
    markdown = (tmp_path / "out" / "table1.md").read_text()
    assert "| Mix-and-Match | 2.000 ± 1.000 (3) |" in markdown and "## Setting: cpu_small" in markdown
    assert table.loc["mixmatch", "h36m/diversity/values"] == "1.0;2.0;3.0"
    assert table.loc["mixmatch", "h36m/diversity/seeds"] == "0;1;2"
    assert "h36m, seeds 0, 1, 2: " in markdown


def test_sources_are_named_relative_to_the_working_directory_when_below_it(runs, tmp_path, monkeypatch, capsys):
    elsewhere = tmp_path / "elsewhere"
    elsewhere.mkdir()
    monkeypatch.chdir(elsewhere)  # runs not below the working directory: absolute paths
    monkeypatch.delenv("STOCHMOTION_ROOT", raising=False)
    assert main(["--runs", str(runs), "--out", "absolute", "--no-figures"]) == 1  # the methods come from conf/
    assert "is not a stochmotion checkout: no conf" in capsys.readouterr().err
    assert not (elsewhere / "absolute").exists()
    monkeypatch.setenv("STOCHMOTION_ROOT", str(ROOT))  # the checkout named, the working directory elsewhere
    assert main(["--runs", str(runs), "--out", "absolute", "--no-figures"]) == 0
    assert f"`{runs}/" in (elsewhere / "absolute" / "table1.md").read_text()
    monkeypatch.chdir(tmp_path)  # made from the folder holding runs/: the files name runs/...
    assert main(["--runs", "runs", "--out", "relative", "--no-figures"]) == 0
    markdown = (tmp_path / "relative" / "table1.md").read_text()
    assert "`runs/h36m_mixmatch_seed0`" in markdown and str(tmp_path) not in markdown
    assert str(tmp_path) not in (tmp_path / "relative" / "table1.csv").read_text()
    assert "--runs runs --out relative" in (tmp_path / "relative" / "index.md").read_text()


def test_existing_reports_are_kept_unless_forced(runs, tmp_path):
    out = tmp_path / "out"
    assert main(["--runs", str(runs), "--out", str(out), "--no-figures"]) == 0
    (out / "table1.md").write_text("edited by hand\n")
    assert main(["--runs", str(runs), "--out", str(out), "--no-figures"]) == 1
    assert (out / "table1.md").read_text() == "edited by hand\n"
    assert main(["--runs", str(runs), "--out", str(out), "--no-figures", "--force"]) == 0
    assert (out / "table1.md").read_text().startswith("# Table 1")


def test_missing_failed_and_unevaluated_runs_are_marked_and_named_never_zero(runs, tmp_path):
    assert main(["--runs", str(runs), "--out", str(tmp_path / "out"), "--no-figures"]) == 0
    table = pd.read_csv(tmp_path / "out" / "table1.csv").set_index("method")
    expected = {
        ("yan", "cmu"): "failed",
        ("walker", "h36m"): "not evaluated",
        ("barsoum", "h36m"): "incomplete",
        ("barsoum", "cmu"): "missing",
        ("walker", "cmu"): "failed",
        ("mixmatch", "cmu"): "ok",
    }
    for (method, dataset), status in expected.items():
        assert table.loc[method, f"{dataset}/diversity/status"] == status, (method, dataset)
        if status != "ok":
            assert pd.isna(table.loc[method, f"{dataset}/diversity"])
    assert table.loc["mixmatch", "cmu/quality/status"] == "unavailable" and pd.isna(
        table.loc["mixmatch", "cmu/quality"]
    )
    notes = (tmp_path / "out" / "table1.md").read_text()
    assert "cmu_yan_seed0" in notes and "RuntimeError: boom" in notes
    assert "early" in notes and "ValueError: bad" in notes  # identified from failure.json alone
    assert "python evaluate.py run_dir=" in notes and "barsoum / cmu: no run found" in notes
    assert "not computed (quality=false)" in notes
    index = (tmp_path / "out" / "index.md").read_text()
    assert "cmu_yan_seed0" in index and "h36m_barsoum_seed0" in index
    latex = (tmp_path / "out" / "table1.tex").read_text()
    assert r"\textit{failed}" in latex and "2.000 $\\pm$ 1.000" in latex
    assert not re.search(r"(?<!\\)_", latex)  # every underscore of a path or name is escaped


def test_settings_are_reported_apart_and_a_rerun_supersedes_a_failure(tmp_path):
    runs = tmp_path / "runs"
    fake_run(runs, "small", "mixmatch", "h36m", 0, setting="cpu_small", diversity=1.0)
    fake_run(runs, "big", "mixmatch", "h36m", 0, setting="paper", diversity=9.0)
    fake_run(runs, "small_failed", "mixmatch", "h36m", 1, setting="cpu_small", state="failed")
    fake_run(runs, "small_rerun", "mixmatch", "h36m", 1, setting="cpu_small", diversity=3.0)
    assert main(["--runs", str(runs), "--out", str(tmp_path / "out"), "--no-figures"]) == 0
    table = pd.read_csv(tmp_path / "out" / "table1.csv")
    mixmatch = table[table["method"] == "mixmatch"].set_index("setting")
    assert mixmatch.loc["cpu_small", "h36m/diversity"] == pytest.approx(2.0)  # seeds 0 and 1 (the rerun)
    assert mixmatch.loc["paper", "h36m/diversity"] == pytest.approx(9.0)
    assert "small_failed" not in str(mixmatch.loc["cpu_small", "notes"])
    assert {r.status for r in collect(runs)} == {"ok", "failed"}


def test_a_setting_s_report_names_no_run_of_another_setting_among_its_results_without_numbers(tmp_path):
    # the runs of another setting train in the same RUNS while this one is reported
    runs = tmp_path / "runs"
    fake_run(runs, "short", "mixmatch", "h36m", 0, setting="cpu_long_short_tf", diversity=1.0)
    fake_run(runs, "long", "mixmatch", "h36m", 0, setting="cpu_long", state="incomplete")
    fake_run(runs, "short_yan", "yan", "h36m", 0, setting="cpu_long_short_tf", state="incomplete")
    out = tmp_path / "out"
    assert main(["--runs", str(runs), "--out", str(out), "--setting", "cpu_long_short_tf", "--no-figures"]) == 0
    index = (out / "index.md").read_text()
    assert "Results found: 2 (1 incomplete, 1 ok)" in index
    assert "short_yan" in index and "long`" not in index and "long`" not in (out / "euler_error.md").read_text()


def test_tables_from_runs_name_their_sources_and_failures(tmp_path):
    runs = tmp_path / "runs"
    good = runs / "zv-h36m"
    good.mkdir(parents=True)
    (good / "metrics.json").write_text(
        json.dumps({"method": "zero_velocity", "dataset": "h36m", "euler_error": {"walking": EULER}})
    )
    (runs / "broken").mkdir()
    (runs / "broken" / "metrics.json").write_text('{"method": "yan", ')

    assert main(["--runs", str(runs), "--out", str(tmp_path / "out"), "--no-figures"]) == 0
    table = pd.read_csv(tmp_path / "out" / "euler_error.csv")
    assert table.loc[0, "action"] == "walking" and abs(table.loc[0, "160"] - 0.678) < 1e-4
    markdown = (tmp_path / "out" / "euler_error.md").read_text()
    assert "| walking | 0.39 | 0.68 | 0.99 | 1.15 | 1.35 | 1.32 |" in markdown
    assert "broken/metrics.json" in markdown and "JSONDecodeError" in markdown
    assert main(["--runs", str(tmp_path / "absent"), "--out", str(tmp_path / "out")]) == 1


def test_table1_shows_real_motion_and_zero_velocity_as_reference_rows(runs, tmp_path):
    real = runs / "h36m_real_motion"
    real.mkdir()
    (real / "metrics.json").write_text(json.dumps(eval_metrics("real_motion", "h36m", diversity=0.0, quality=0.49)))
    assert main(["--runs", str(runs), "--out", str(tmp_path / "out"), "--no-figures"]) == 0
    table = pd.read_csv(tmp_path / "out" / "table1.csv").set_index("method")
    assert table.loc["real_motion", "label"] == "Real motion (reference)"
    assert table.loc["zero_velocity", "label"] == "Zero-velocity (reference)"
    assert table.loc["real_motion", "h36m/quality"] == pytest.approx(0.49)
    assert table.loc["zero_velocity", "h36m/quality"] == pytest.approx(0.4)
    assert table.loc["real_motion", "cmu/quality/status"] == "missing"  # no CMU evaluation of it
    markdown = (tmp_path / "out" / "table1.md").read_text()
    assert "| Real motion (reference) | 0.000 (1) | 0.490 (1) |" in markdown and "h36m_real_motion" in markdown


def test_an_attempt_the_reproduction_moved_aside_is_not_a_result(tmp_path):
    fake_run(tmp_path, "mixmatch-seed0", "mixmatch", "h36m", 0)
    fake_run(tmp_path, "mixmatch-seed0.attempt-20261215-120000", "mixmatch", "h36m", 0)
    assert [r.path.name for r in collect(tmp_path)] == ["mixmatch-seed0"]


def test_a_scheme_s_own_n_a_and_not_comparable_cells_say_so_with_the_values_in_a_note(tmp_path):
    root = tmp_path / "runs"
    per_step = "not comparable: the KL of walker is a sum over the 60 decoder steps; 13.3 summed, 0.221 per step"
    for seed in (0, 1):
        fake_run(
            root,
            f"walker{seed}",
            "walker",
            "h36m",
            seed,
            kl_test=None,
            elbo=None,
            cell_status={"kl_test": "not comparable", "elbo": "not comparable"},
            notes={"kl_test": per_step, "elbo": "not comparable: see the KL"},
        )
        fake_run(
            root,
            f"barsoum{seed}",
            "barsoum",
            "h36m",
            seed,
            kl_test=None,
            kl_train=None,
            cell_status={"kl_test": "N/A", "kl_train": "N/A"},
            notes={"kl_test": "N/A: barsoum has no posterior", "kl_train": "N/A: barsoum has no posterior"},
            noise_weight_norms={"noise": 0.05 + seed * 0.01, "noise_initial": 0.11, "condition": 11.3},
            checkpoint_choice="last",
        )
    assert main(["--runs", str(root), "--out", str(tmp_path / "out"), "--no-figures"]) == 0
    markdown = (tmp_path / "out" / "table1.md").read_text()
    walker = markdown_cells(markdown, "Walker et al. (per-step noise)")
    barsoum = markdown_cells(markdown, "Barsoum et al. (additive noise)")
    assert walker["Human3.6M KL"].startswith("not comparable [") and walker["Human3.6M ELBO"].startswith("not comp")
    assert barsoum["Human3.6M KL"].startswith("N/A [") and barsoum["Human3.6M Tr KL"].startswith("N/A [")
    assert barsoum["Human3.6M Diversity"] == "1.000 ± 0.000 (2)"
    assert per_step in markdown  # the per-step values, once for the seeds that share it
    assert "||W|| (z -> h) 0.11 at initialisation, 0.055 at the evaluated checkpoint (mean over 2 seeds)" in markdown
    assert "last.ckpt, the model at the end of training (2 runs)" in markdown
    assert "(an evaluation from before the choice) (2 runs)" in markdown  # walker's metrics name no choice


def test_an_ablation_has_a_row_only_where_it_was_run(runs, tmp_path):
    assert main(["--runs", str(runs), "--out", str(tmp_path / "out"), "--no-figures"]) == 0
    assert "raw z in fixed slots" not in (tmp_path / "out" / "table1.md").read_text()
    fake_run(runs, "h36m_yan_rank_seed0", "yan_rank", "h36m", 0)
    assert main(["--runs", str(runs), "--out", str(tmp_path / "again"), "--no-figures"]) == 0
    row = markdown_cells((tmp_path / "again" / "table1.md").read_text(), "Yan et al., raw z in fixed slots (ablation)")
    assert row["Human3.6M Diversity"] == "1.000 (1)"


def test_an_archive_of_the_runs_gives_the_same_tables_and_holds_no_pose(runs, tmp_path):
    from stochmotion.reports.archive import archive
    from stochmotion.reports.archive import main as archive_main

    (runs / "h36m_mixmatch_seed0" / "checkpoints").mkdir()
    (runs / "h36m_mixmatch_seed0" / "checkpoints" / "last.ckpt").write_bytes(b"weights")
    (runs / "h36m_mixmatch_seed0" / "eval" / "samples.npz").write_bytes(b"poses")
    written = archive(runs, tmp_path / "archive")
    names = {p.relative_to(tmp_path / "archive").as_posix() for p in written}
    assert "h36m_mixmatch_seed0/eval/metrics.json" in names and "h36m_zero_velocity/metrics.json" in names
    assert not any(n.endswith((".ckpt", ".npz")) for n in names)
    assert not any(n.startswith("h36m_walker_seed0") for n in names)  # trained, not evaluated: nothing to show
    assert main(["--runs", str(runs), "--out", str(tmp_path / "live"), "--no-figures"]) == 0
    both = ["--runs", str(tmp_path / "archive"), str(runs), "--out", str(tmp_path / "both"), "--no-figures"]
    assert main(both) == 0
    live, merged = (pd.read_csv(tmp_path / d / "table1.csv") for d in ("live", "both"))
    numbers = [c for c in live.columns if c.endswith(("/diversity", "/quality", "/n"))]
    pd.testing.assert_frame_equal(live[numbers], merged[numbers])  # each run once, from the archive
    assert "archive/h36m_mixmatch_seed0" in (tmp_path / "both" / "table1.md").read_text()
    other = tmp_path / "other"
    fake_run(other, "h36m_mixmatch_seed0", "mixmatch", "h36m", 5)  # the same folder name, another seed
    assert archive_main(["--runs", str(other), "--out", str(tmp_path / "archive")]) == 1


@pytest.mark.parametrize(
    "archived",
    [
        "reports/cpu_small/runs/h36m/yan-seed0/metrics.json",  # a scale's archive
        "reports/cpu_long/cpu_long_short_tf/runs/h36m/cpu_long_short_tf/yan-seed0/eval/metrics.json",  # a setting's
        "reports/position_protocol/runs/h36m_positions/zero_velocity/position_protocol.json",
    ],
)
def test_git_keeps_the_reports_run_archives_that_runs_folders_elsewhere_are_not(archived):
    """A report's tables are regenerated from its archive (tests/test_summary.py), so git must track it."""

    def ignored(path: str) -> bool:
        done = subprocess.run(["git", "check-ignore", "-q", "--no-index", path], cwd=ROOT)
        assert done.returncode in (0, 1), f"git check-ignore failed on {path}"
        return done.returncode == 0

    assert not ignored(archived)
    assert ignored("runs/cpu_small/h36m/yan-seed0/metrics.json")  # live runs stay out


def test_the_index_links_the_findings_and_the_reproduction_record_where_they_exist(tmp_path):
    from stochmotion.reports.index import write_index

    def links() -> set[str]:
        text = write_index(tmp_path, [tmp_path / "runs"], [], [], ["cpu_small"], [], []).read_text()
        return {name for name in ("FINDINGS.md", "REPRODUCTION.md") if f"[{name}]({name})" in text}

    assert links() == set()
    (tmp_path / "FINDINGS.md").write_text("# Findings\n")
    assert links() == {"FINDINGS.md"}
    (tmp_path / "REPRODUCTION.md").write_text("# How\n")
    assert links() == {"FINDINGS.md", "REPRODUCTION.md"}


def test_a_setting_s_report_archives_its_own_runs_and_the_baselines_not_the_other_settings(tmp_path):
    import dataclasses

    from stochmotion import scales
    from stochmotion.drivers.protocol_steps import steps_for
    from stochmotion.reports.archive import main as archive_main

    runs = tmp_path / "runs"
    for setting in ("cpu_long_short_tf", "cpu_long_short_tf_h256"):  # they share RUNS, as the capacity point does
        fake_run(runs / "h36m" / setting, "yan-seed0", "yan", "h36m", 0, setting)
    (runs / "h36m" / "zero_velocity").mkdir(parents=True)
    (runs / "h36m" / "zero_velocity" / "metrics.json").write_text(json.dumps(eval_metrics("zero_velocity", "h36m")))

    def archived(folder: Path) -> set[str]:
        return {p.relative_to(folder).parts[1] for p in folder.rglob("*.json")}

    scale = dataclasses.replace(scales.load("cpu_long"), settings=("cpu_long_short_tf",))  # --settings
    steps_for(scale).archive(runs, tmp_path / "one")
    assert archived(tmp_path / "one") == {"cpu_long_short_tf", "zero_velocity"}
    steps_for(scales.load("cpu_long")).archive(runs, tmp_path / "default")  # both of the scale's settings
    assert archived(tmp_path / "default") == {"cpu_long_short_tf", "zero_velocity"}  # h256 is an extra setting
    assert archive_main(["--runs", str(runs), "--out", str(tmp_path / "all")]) == 0
    assert archived(tmp_path / "all") == {"cpu_long_short_tf", "cpu_long_short_tf_h256", "zero_velocity"}
    assert (
        archive_main(["--runs", str(runs), "--out", str(tmp_path / "h256"), "--setting", "cpu_long_short_tf_h256"]) == 0
    )
    assert archived(tmp_path / "h256") == {"cpu_long_short_tf_h256", "zero_velocity"}
