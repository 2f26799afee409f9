"""`make tables` (stochmotion.reports): the published rows beside the computed ones.

The rows of the literature CSV (stochmotion.project.default_literature) are shown beside the
computed rows of Tables 1-3, each number as written in the file and with its citation; the
file holds every number of the paper's tables, the zero-velocity row as Martinez et al. report
it. The computed rows from run directories: tests/test_reports.py.
"""

from __future__ import annotations

import csv
import re
from pathlib import Path

import pandas as pd
import pytest
from report_runs import EULER, fake_run, lay_out_runs, markdown_cells

from stochmotion.project import default_literature
from stochmotion.reports.cli import main
from stochmotion.reports.tables import DATASET_LABELS, HORIZONS_MS, table1_spec

ROOT = Path(__file__).resolve().parents[1]
PAPER_TABLES = ROOT / ".." / "shared" / "literature" / "mixmatch_cvpr2020.csv"  # Tables 1-3 as read from the paper


@pytest.fixture
def runs(tmp_path) -> Path:
    return lay_out_runs(tmp_path)


# ------------------------------------------------------------------------------ published rows


def read_entries(path: Path) -> list[dict]:
    """The numbers of a literature CSV (comment lines and notes on whole tables left out)."""
    with open(path, newline="") as stream:
        return [r for r in csv.DictReader(line for line in stream if not line.startswith("#")) if r["method"]]


def zero_velocity_of_the_spec() -> dict[tuple[str, str], str]:
    """(action, horizon) -> the published zero-velocity value quoted in docs/SPEC.md 4.1."""
    spec = (ROOT / "docs" / "SPEC.md").read_text()
    quoted = spec.split("Published zero-velocity values", 1)[1].split(":", 1)[1].split("(The", 1)[0]
    values = {}
    for action, numbers in re.findall(r"(walking|eating|smoking|discussion) ((?:\d\.\d\d ?)+)", quoted):
        values.update({(action, ms): v for ms, v in zip(HORIZONS_MS, numbers.split())})
    return values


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
