"""`make tables` (stochmotion.reports) on run directories laid out by hand.

Every number a table shows must come from a run it names; a failed, unfinished, unevaluated
or absent run must leave its cell marked and explained, never a crash and never a zero.
"""

from __future__ import annotations

import csv
import json
import re
import subprocess
from pathlib import Path

import pandas as pd
import pytest
import yaml

from stochmotion.project import default_literature
from stochmotion.reports.cli import main
from stochmotion.reports.discovery import collect
from stochmotion.reports.tables import DATASET_LABELS, HORIZONS_MS, table1_spec

EULER = {"80": 0.394, "160": 0.678, "320": 0.986, "400": 1.152, "560": 1.351, "1000": 1.3155}
ROOT = Path(__file__).resolve().parents[1]
PAPER_TABLES = ROOT / ".." / "shared" / "literature" / "mixmatch_cvpr2020.csv"  # Tables 1-3 as read from the paper


def eval_metrics(method: str, dataset: str, **values) -> dict:
    metrics = {
        "method": method,
        "dataset": dataset,
        "k": 50,
        "n_conditions": 50,
        "diversity": 1.0,
        "quality": 0.4,
        "inception_score": {"mean": 2.0, "std": 0.1},
        "elbo": 100.0,
        "kl_test": 3.0,
        "kl_train": 2.5,
        "euler_error": {"walking": EULER},
        "notes": {},
    }
    metrics.update(values)
    return metrics


def fake_run(
    root: Path,
    name: str,
    method: str,
    dataset: str,
    seed: int,
    setting: str = "cpu_small",
    state: str = "evaluated",
    **values,
) -> Path:
    """A training run directory as train.py and evaluate.py leave it (without checkpoints)."""
    run = root / name
    (run / ".hydra").mkdir(parents=True)
    config = {
        "method": method,
        "seed": seed,
        "data": {"dataset": dataset},
        "conditioning": {"_target_": "x.Y"},
        "model": {},
    }
    (run / "config.yaml").write_text(yaml.safe_dump(config))
    (run / ".hydra" / "hydra.yaml").write_text(
        yaml.safe_dump({"hydra": {"runtime": {"choices": {"experiment": setting}}}})
    )
    if state == "failed":
        failure = {
            "job": name,
            "overrides": [f"conditioning={method}"],
            "error": "RuntimeError: boom",
            "traceback": "...",
        }
        (run / "failure.json").write_text(json.dumps(failure))
        return run
    if state == "incomplete":
        return run
    (run / "metrics.json").write_text(json.dumps({"val/elbo": 1.0, "seed": seed}))
    if state == "evaluated":
        (run / "eval").mkdir()
        (run / "eval" / "metrics.json").write_text(json.dumps(eval_metrics(method, dataset, **values)))
    return run


@pytest.fixture
def runs(tmp_path) -> Path:
    root = tmp_path / "runs"
    for seed, diversity in enumerate((1.0, 2.0, 3.0)):
        fake_run(root, f"h36m_mixmatch_seed{seed}", "mixmatch", "h36m", seed, diversity=diversity)
    fake_run(
        root,
        "cmu_mixmatch_seed0",
        "mixmatch",
        "cmu",
        0,
        quality=None,
        notes={"quality": "not computed (quality=false)"},
    )
    fake_run(root, "cmu_yan_seed0", "yan", "cmu", 0, state="failed")
    fake_run(root, "h36m_walker_seed0", "walker", "h36m", 0, state="trained")
    fake_run(root, "h36m_barsoum_seed0", "barsoum", "h36m", 0, state="incomplete")
    fake_run(root, "h36m_yan_seed0", "yan", "h36m", 0)
    fake_run(root, "h36m_none_seed0", "none", "h36m", 0, euler_error={"walking": {k: v / 2 for k, v in EULER.items()}})
    # A job that failed before writing its config: only failure.json names it.
    (root / "early").mkdir()
    (root / "early" / "failure.json").write_text(
        json.dumps(
            {
                "job": "early",
                "overrides": ["data=cmu", "conditioning=walker", "seed=0", "experiment=cpu_small"],
                "error": "ValueError: bad",
            }
        )
    )
    baseline = root / "h36m_zero_velocity"
    baseline.mkdir()
    (baseline / "metrics.json").write_text(json.dumps(eval_metrics("zero_velocity", "h36m", diversity=0.0)))
    return root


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


def test_table3_puts_computed_rows_beside_reported_ones_with_citations(runs, tmp_path):
    literature = tmp_path / "literature.csv"
    literature.write_text(
        "# comment lines are allowed\n"
        "table,dataset,method,action,metric,value,citation,source_table,note\n"
        "table3,h36m,Residual sup.,walking,80,0.28,A. Author. A paper. 2017,Table 9,\n"
        "table3,h36m,Residual sup.,walking,160,oops,A. Author. A paper. 2017,Table 9,\n"
    )
    assert (
        main(["--runs", str(runs), "--out", str(tmp_path / "out"), "--no-figures", "--literature", str(literature)])
        == 0
    )
    table = pd.read_csv(tmp_path / "out" / "table3.csv").set_index("label")
    reported = table.loc["Residual sup."]
    assert reported["source"] == "reported" and reported["walking/80"] == pytest.approx(0.28)
    assert reported["walking/160/status"] == "not reported" and "A. Author. A paper. 2017, Table 9" in reported["notes"]
    assert table.loc["Zero-velocity", "source"] == "computed" and table.loc[
        "Zero-velocity", "walking/80"
    ] == pytest.approx(0.394)
    assert table.loc["Deterministic GRU", "walking/80"] == pytest.approx(0.197)
    markdown = (tmp_path / "out" / "table3.md").read_text()
    assert "| Residual sup. (reported) [1] | 0.28 |" in markdown
    assert "none / h36m: no eating test windows in the evaluated release (it has walking)" in markdown
    assert "value 'oops' is not a number" in (tmp_path / "out" / "index.md").read_text()


def test_table1_takes_a_publication_s_numbers_beside_the_computed_rows(runs, tmp_path):
    """How the paper's Table 1 is added: rows of the literature CSV addressed by column key."""
    literature = tmp_path / "literature.csv"
    literature.write_text(
        "table,dataset,method,action,metric,value,citation,source_table,note\n"
        "table1,h36m,Mix-and-Match,,diversity,3.5,A. Author. The paper. 2020,Table 1,\n"
        "table1,cmu,Mix-and-Match,,kl_train,1.25,A. Author. The paper. 2020,Table 1,\n"
    )
    assert (
        main(["--runs", str(runs), "--out", str(tmp_path / "out"), "--no-figures", "--literature", str(literature)])
        == 0
    )
    table = pd.read_csv(tmp_path / "out" / "table1.csv")
    rows = table[table["label"] == "Mix-and-Match"].set_index("source")
    reported = rows.loc["reported"]
    assert reported["h36m/diversity"] == pytest.approx(3.5) and rows.loc["computed", "h36m/diversity"] == pytest.approx(
        2.0
    )
    assert reported["cmu/kl_train"] == pytest.approx(1.25) and reported["h36m/quality/status"] == "not reported"
    markdown = (tmp_path / "out" / "table1.md").read_text()
    assert "(reported) [1] | 3.5 |" in markdown and "A. Author. The paper. 2020, Table 1" in markdown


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


# ------------------------------------------------------------------------------ published rows


def read_entries(path: Path) -> list[dict]:
    """The numbers of a literature CSV (comment lines and notes on whole tables left out)."""
    with open(path, newline="") as stream:
        return [r for r in csv.DictReader(line for line in stream if not line.startswith("#")) if r["method"]]


def markdown_cells(markdown: str, label: str) -> dict[str, str]:
    """{column header: cell text} of the first table row whose method cell starts with `label`."""
    lines = markdown.splitlines()
    header = next(line for line in lines if line.startswith("| method |")).strip("| ").split(" | ")
    row = next(line for line in lines if line.startswith(f"| {label} "))
    return dict(zip(header, row.strip("| ").split(" | ")))


def zero_velocity_of_the_spec() -> dict[tuple[str, str], str]:
    """(action, horizon) -> the published zero-velocity value quoted in docs/SPEC.md 4.1."""
    spec = (ROOT / "docs" / "SPEC.md").read_text()
    quoted = spec.split("Published zero-velocity values", 1)[1].split(":", 1)[1].split("(The", 1)[0]
    values = {}
    for action, numbers in re.findall(r"(walking|eating|smoking|discussion) ((?:\d\.\d\d ?)+)", quoted):
        values.update({(action, ms): v for ms, v in zip(HORIZONS_MS, numbers.split())})
    return values


def test_every_number_of_the_literature_file_is_shown_beside_the_computed_rows(runs, tmp_path):
    entries = [e for e in read_entries(default_literature()) if e["table"] != "positions"]  # its own table
    assert {e["table"] for e in entries} == {"table1", "table2", "table3"}
    table1_columns = {c.key: c.label for c in table1_spec().groups[0].columns}
    assert main(["--runs", str(runs), "--out", str(tmp_path / "out"), "--no-figures"]) == 0
    for name in ("table1", "table2", "table3"):
        table = pd.read_csv(tmp_path / "out" / f"{name}.csv")
        reported = table[table["source"] == "reported"].set_index(["label", "citation"])
        markdown = (tmp_path / "out" / f"{name}.md").read_text()
        for e in (e for e in entries if e["table"] == name):
            column = f"{e['action'] or e['dataset']}/{e['metric']}"
            row = reported.loc[(e["method"], e["citation"])]
            assert row[f"{column}/status"] == "reported" and row[column] == pytest.approx(float(e["value"])), e
            if e["action"]:  # Tables 2-3: "<action> <ms>"
                header = f"{e['action']} {e['metric']}"
            else:  # Table 1: "<dataset> <column label>"
                header = f"{DATASET_LABELS[e['dataset']]} {table1_columns[e['metric']]}"
            shown = markdown_cells(markdown, f"{e['method']} (reported)")[header]
            assert shown.split(" [")[0] == e["value"], (e, shown)  # as written in the file, e.g. 0.51, not 0.5
        assert (table["source"] == "computed").any()  # beside the computed rows


def test_the_literature_file_holds_every_number_of_the_paper_s_tables_but_its_zero_velocity_reprint():
    if not PAPER_TABLES.is_file():
        pytest.skip(f"{PAPER_TABLES} is absent: the paper's tables as read from it are not in this checkout")
    ours = {
        (e["table"], e["dataset"], e["method"], e["action"], e["metric"], e["citation"]): e
        for e in read_entries(default_literature())
        if e["table"] != "positions"  # stochmotion.reports.positions' rows
    }
    # The Tr KL column is `kl_train` here (measured at evaluation); the paper's file names it kl_train_final.
    paper = [
        {**e, "metric": "kl_train" if e["metric"] == "kl_train_final" else e["metric"]}
        for e in read_entries(PAPER_TABLES)
    ]
    assert len(paper) > 300 and len(ours) == len(paper)  # nothing else: the original row replaces the reprint
    for e in paper:
        if e["method"] == "Zero Velocity":  # the reprint of Martinez et al.'s row: the original stands in for it
            continue
        mine = ours[(e["table"], e["dataset"], e["method"], e["action"], e["metric"], e["citation"])]
        assert float(mine["value"]) == float(e["value"]) and mine["source_table"] == e["source_table"], e
    reprint = {(e["action"], e["metric"]): e for e in paper if e["method"] == "Zero Velocity"}
    original = {
        (e["action"], e["metric"]): e for e in read_entries(default_literature()) if e["method"] == "Zero-velocity"
    }
    assert set(original) == set(reprint)
    differ = {k for k in reprint if float(reprint[k]["value"]) != float(original[k]["value"])}
    assert differ == {("walking", "160")} and "typo" in reprint[("walking", "160")]["note"]
    assert reprint[("walking", "160")]["value"] in original[("walking", "160")]["note"]  # the misprint is named


def test_one_zero_velocity_row_is_reported_martinez_s_with_its_walking_160_ms(runs, tmp_path):
    spec = zero_velocity_of_the_spec()
    assert {a for a, _ in spec} == {"walking", "eating", "smoking"} and len(spec) == 18
    entries = [
        e for e in read_entries(default_literature()) if re.sub("[^a-z]", "", e["method"].lower()) == "zerovelocity"
    ]
    assert {(e["method"], e["citation"]) for e in entries} == {("Zero-velocity", entries[0]["citation"])}
    assert "Martinez" in entries[0]["citation"]
    by_cell = {(e["action"], e["metric"]): e for e in entries}
    assert len(by_cell) == len(entries) == 24  # four actions, six horizons, each once
    for key, value in spec.items():
        assert by_cell[key]["value"] == value, key
    assert "0.86" in by_cell[("walking", "160")]["note"] and "typo" in by_cell[("walking", "160")]["note"]

    assert main(["--runs", str(runs), "--out", str(tmp_path / "out"), "--no-figures"]) == 0
    table = pd.read_csv(tmp_path / "out" / "table3.csv")
    reported = table[table["source"] == "reported"]
    zero = reported[reported["label"].str.lower().str.replace("[^a-z]", "", regex=True) == "zerovelocity"]
    assert len(zero) == 1 and zero.iloc[0]["walking/160"] == pytest.approx(float(spec[("walking", "160")]))
    for action in ("walking", "eating", "smoking", "discussion"):
        assert all(zero.iloc[0][f"{action}/{ms}/status"] == "reported" for ms in HORIZONS_MS), action
    markdown = (tmp_path / "out" / "table3.md").read_text()
    assert markdown.count("| Zero-velocity (reported)") == 1
    assert markdown_cells(markdown, "Zero-velocity (reported)")["walking 160"] == spec[("walking", "160")]
    table_note = next(line for line in markdown.splitlines() if line.startswith("Reported rows:"))
    assert "0.86" in table_note and "typo" in table_note and "Martinez" in table_note


def test_tables_2_and_3_show_every_published_horizon_even_where_a_computed_row_lacks_it(tmp_path):
    runs = tmp_path / "runs"
    short = {"walking": {ms: EULER[ms] for ms in HORIZONS_MS[:4]}}  # up to 400 ms
    fake_run(runs, "h36m_mixmatch", "mixmatch", "h36m", 0, euler_error=short)
    published = {e["metric"] for e in read_entries(default_literature()) if e["table"] in ("table2", "table3")}
    assert published == set(HORIZONS_MS)
    assert main(["--runs", str(runs), "--out", str(tmp_path / "out"), "--no-figures"]) == 0
    for name in ("table2", "table3"):
        table = pd.read_csv(tmp_path / "out" / f"{name}.csv")
        for _, row in table[table["source"] == "reported"].iterrows():
            for action in ("walking", "eating", "smoking", "discussion"):
                assert all(row[f"{action}/{ms}/status"] == "reported" for ms in HORIZONS_MS), (
                    name,
                    row["label"],
                    action,
                )
        mixmatch = table[(table["source"] == "computed") & (table["method"] == "mixmatch")].iloc[0]
        assert mixmatch["walking/400"] == pytest.approx(EULER["400"])
        assert (
            mixmatch["walking/1000/status"] == "unavailable"
            and "euler_error.walking.1000 is absent" in mixmatch["notes"]
        )
        markdown = (tmp_path / "out" / f"{name}.md").read_text()
        published_row = markdown_cells(markdown, "Mix-and-Match (reported)")
        assert all(
            published_row[f"{action} {ms}"][:1].isdigit() for action in ("walking", "discussion") for ms in HORIZONS_MS
        )
        assert markdown_cells(markdown, "Mix-and-Match |")["walking 1000"].startswith("unavailable [")  # says why


def test_table1_says_the_paper_s_elbo_and_diversity_are_not_in_our_units(runs, tmp_path):
    assert main(["--runs", str(runs), "--out", str(tmp_path / "out"), "--no-figures"]) == 0
    markdown = (tmp_path / "out" / "table1.md").read_text()
    note = next(line for line in markdown.splitlines() if line.startswith("Reported rows:"))
    assert "ELBO" in note and "Diversity" in note and "sum per test sequence" in note and "orderings" in note
    table = pd.read_csv(tmp_path / "out" / "table1.csv")
    assert all(note.removeprefix("Reported rows: ") in notes for notes in table[table["source"] == "reported"]["notes"])
    assert "Reported rows:" in (tmp_path / "out" / "table1.tex").read_text()
    assert main(["--runs", str(runs), "--out", str(tmp_path / "none"), "--no-figures", "--literature", ""]) == 0
    assert "Reported rows:" not in (tmp_path / "none" / "table1.md").read_text()  # no reported rows, no note on them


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
