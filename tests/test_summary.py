"""The generated summaries (stochmotion.reports.summary) and the documents filled from generated files.

From a small fixture of runs, every summary value is computed here again from the runs' own
files; the committed summaries are regenerated from their archived runs and must be what is
committed, and their numbers must be the tables' numbers.
"""

from __future__ import annotations

import csv
import json
import statistics as stats
from pathlib import Path

import pytest
from report_runs import fake_run

from stochmotion.reports.discovery import collect
from stochmotion.reports.summary import FRACTIONS, SUMMARY_JSON, SUMMARY_MD, summarise, to_markdown, write_summary

ROOT = Path(__file__).resolve().parents[1]
COMMITTED = sorted(p.parent for p in (ROOT / "reports").glob("**/summary.json"))

WALKING = {"mixmatch": ((0.3, 0.5), (0.5, 0.7)), "yan": ((0.4, 0.4), (0.6, 0.6))}  # per seed: 80, 160 ms


def write_log(run: Path, kl_by_step: dict[int, float]) -> None:
    (run / "csv").mkdir()
    with open(run / "csv" / "metrics.csv", "w", newline="") as stream:
        writer = csv.writer(stream)
        writer.writerow(["epoch", "step", "train/kl_epoch", "val/elbo"])
        for i, (step, kl) in enumerate(kl_by_step.items()):
            writer.writerow([i, step, kl, ""])
            writer.writerow([i, step, "", 50.0])  # a validation row: no KL


def write_curves(run: Path, diversity_by_step: dict[int, float], gate_by_step: dict | None = None) -> None:
    """curves.csv with its diversity and, given `gate_by_step`, a gate_open column ("N/A": no g)."""
    with open(run / "curves.csv", "w", newline="") as stream:
        writer = csv.writer(stream)
        writer.writerow(["step", "diversity"] + (["gate_open"] if gate_by_step is not None else []))
        for step, diversity in diversity_by_step.items():
            writer.writerow([step, diversity] + ([gate_by_step[step]] if gate_by_step is not None else []))


@pytest.fixture
def runs(tmp_path) -> Path:
    root = tmp_path / "runs"
    for method, seeds in WALKING.items():
        for seed, (e80, e160) in enumerate(seeds):
            values: dict = {"diversity": 1.0 + seed, "ade": 0.4 + 0.1 * seed, "fde": 0.6, "mmade": 0.5, "mmfde": 0.7}
            values |= {"kl_test": 4.0 - seed if method == "yan" else 5.0, "kl_train": 3.0 + seed}
            if method == "mixmatch":
                values |= {"diversity_z_only": 0.8 + seed, "diversity_index_only": 0.5}
                values |= {
                    "noise_weight_ratio": 0.1 * (seed + 1),
                    "noise_weight_norms": {"noise": seed, "condition": 4.0, "noise_linear": 9.0},
                }
            euler = {"walking": {"80": e80, "160": e160}, "posing": {"80": e80 + 1, "160": e160}}
            run = fake_run(root, f"{method}{seed}", method, "h36m", seed, euler_error=euler, **values)
            write_log(run, {99: 5.0 + seed, 249: 3.0, 499: 2.0 + seed, 999: 1.0 - 0.5 * seed})
            write_curves(run, {0: 0.0, 500: 1.0, 1000: 2.0 + seed})
    fake_run(root, "yan_failed", "yan", "h36m", 2, state="failed")  # not a seed of any cell
    fake_run(root, "walker0", "walker", "h36m", 0, kl_test=None, kl_train=None)  # per-step KL: not comparable
    return root


def test_a_summary_holds_the_runs_own_numbers(runs):
    summary = summarise(collect(runs), ["cpu_small"])["settings"]["cpu_small"]["h36m"]
    assert summary["seeds"] == {"yan": [0, 1], "mixmatch": [0, 1], "walker": [0]}
    mm = summary["decomposition"]["mixmatch"]
    assert mm["diversity"] == {"mean": 1.5, "std": pytest.approx(stats.stdev([1.0, 2.0])), "n": 2}
    assert mm["diversity_z_only"]["mean"] == pytest.approx(1.3) and mm["diversity_index_only"]["n"] == 2
    assert "yan" in summary["decomposition"] and summary["decomposition"]["yan"]["diversity_z_only"]["n"] == 0
    assert summary["accuracy"]["yan"]["ade"]["mean"] == pytest.approx(0.45)
    posterior = summary["posterior"]
    assert posterior["yan"]["kl_test"] == {"mean": 3.5, "std": pytest.approx(stats.stdev([4.0, 3.0])), "n": 2}
    assert posterior["mixmatch"]["kl_train"]["mean"] == 3.5 and posterior["mixmatch"]["kl_test"]["std"] == 0.0
    assert "walker" not in posterior  # its KL is null: no row, rather than a number that compares with none
    noise = summary["noise_weights"]
    assert list(noise) == ["mixmatch"]  # the others have no noise weights in their metrics.json
    assert noise["mixmatch"]["noise_weight_ratio"]["mean"] == pytest.approx(0.15)
    assert noise["mixmatch"]["noise_weight_norms.noise"]["mean"] == 0.5  # nested in metrics.json
    assert noise["mixmatch"]["noise_weight_norms.condition"] == {"mean": 4.0, "std": 0.0, "n": 2}
    assert noise["mixmatch"]["noise_weight_norms.noise_linear"]["mean"] == 9.0

    # Seed means, walking: Mix-and-Match (0.4, 0.6) against Yan (0.5, 0.5); posing: +1 at 80 ms.
    wins = summary["euler_wins"]
    assert wins["mixmatch"]["yan"]["paper_actions"] == {"lower": 1, "cells": 2}
    assert wins["yan"]["mixmatch"]["paper_actions"] == {"lower": 1, "cells": 2}
    assert wins["mixmatch"]["yan"]["all_actions"] == {"lower": 2, "cells": 4}

    trace = summary["over_training"]["mixmatch"]
    assert trace["fractions"] == list(FRACTIONS) and trace["last_step"]["mean"] == 1000
    # At 10 % (step 100): the KL logged at step 99; at 25 % (250): step 249's; at 100 %: step 999's.
    assert [s["mean"] for s in trace["kl"]] == pytest.approx([5.5, 3.0, 2.5, 2.5, 0.75])
    assert [s["mean"] for s in trace["diversity"]] == pytest.approx([0.0, 0.0, 1.0, 1.0, 2.5])


def test_the_gate_is_traced_for_the_runs_whose_curves_measured_it(runs):
    diversity = {0: 0.0, 500: 1.0, 1000: 2.0}
    for seed in (0, 1):
        write_curves(runs / f"mixmatch{seed}", diversity, {0: "", 500: 0.3, 1000: 0.01 * (seed + 1)})
        write_curves(runs / f"yan{seed}", diversity, {0: "", 500: "N/A", 1000: "N/A"})  # measured: no g
    summary = summarise(collect(runs), ["cpu_small"])
    over_training = summary["settings"]["cpu_small"]["h36m"]["over_training"]
    gate = over_training["mixmatch"]["gate_open"]
    # Step 0 has no gate, so 10 % and 25 % (steps 100, 250) have none; 50 %, 75 % step 500's; 100 % step 1000's.
    assert [s["n"] for s in gate] == [0, 0, 2, 2, 2]
    assert [s["mean"] for s in gate[2:]] == pytest.approx([0.3, 0.3, 0.015])
    assert "gate_open" not in over_training["yan"]
    rows = [line for line in to_markdown(summary, "test").splitlines() if "units open under the prior" in line]
    assert len(rows) == 1 and rows[0].startswith("| Mix-and-Match |") and "0.015 ± 0.0071 (2)" in rows[0]


def test_the_lowest_training_kl_is_the_trace_s_minimum_where_the_fractions_miss_it(tmp_path):
    # A posterior that collapses while teacher forcing lasts and opens again after it: the
    # fractions (10 % ... 100 % of step 1000) never land on its lowest epoch. The first epoch's
    # KL, before the annealing lets it grow, is lower still but comes before the highest.
    for seed, (low, at) in enumerate(((0.01, 300), (0.03, 350))):
        run = fake_run(tmp_path, f"yan{seed}", "yan", "h36m", seed, kl_test=1.0, kl_train=1.0)
        write_log(run, {49: 0.001, 99: 5.0, at: low, at + 10: low, 400: 2.0, 600: 1.0 + seed, 1000: 1.5})
    summary = summarise(collect(tmp_path), ["cpu_small"])["settings"]["cpu_small"]["h36m"]
    trace = summary["over_training"]["yan"]
    assert trace["kl_lowest"]["mean"] == pytest.approx(0.02) and trace["kl_lowest"]["n"] == 2
    assert trace["kl_lowest_step"]["mean"] == pytest.approx(325)  # the first step at the lowest value
    assert min(s["mean"] for s in trace["kl"]) > 1.0
    markdown = to_markdown(summarise(collect(tmp_path), ["cpu_small"]), "test")
    row = next(line for line in markdown.splitlines() if "training KL of the epoch" in line)
    assert row.rstrip(" |").endswith("(at 325 ± 35 (2))")  # whole steps


def test_a_method_without_a_kl_term_has_no_kl_trace_in_the_summary(runs, tmp_path):
    run = fake_run(runs, "barsoum0", "barsoum", "h36m", 0, cell_status={"kl_train": "N/A"}, kl_train=None)
    write_log(run, {99: 0.0, 999: 0.0})
    write_summary(collect(runs), ["cpu_small"], tmp_path, "test")
    markdown = (tmp_path / SUMMARY_MD).read_text()
    barsoum = [line for line in markdown.splitlines() if line.startswith("| Barsoum")]
    assert barsoum and not any("training KL" in line for line in barsoum)
    assert any("Mix-and-Match | training KL of the epoch |" in line for line in markdown.splitlines())


@pytest.mark.parametrize("folder", COMMITTED, ids=[p.name for p in COMMITTED])
def test_a_committed_summary_is_what_its_archived_runs_give(folder, tmp_path):
    committed = json.loads((folder / SUMMARY_JSON).read_text())
    results = collect(folder / "runs")
    write_summary(results, list(committed["settings"]), tmp_path, committed["command"])
    assert json.loads((tmp_path / SUMMARY_JSON).read_text()) == committed
    assert (tmp_path / SUMMARY_MD).read_text() == (folder / SUMMARY_MD).read_text()


@pytest.mark.parametrize("folder", COMMITTED, ids=[p.name for p in COMMITTED])
def test_a_committed_summary_agrees_with_its_table(folder):
    summary = json.loads((folder / SUMMARY_JSON).read_text())["settings"]
    table = {(row["setting"], row["method"]): row for row in csv.DictReader(open(folder / "table1.csv"))}
    checked = 0
    for setting, datasets in summary.items():
        for dataset, parts in datasets.items():
            for method, row in parts["decomposition"].items():
                if (setting, method) not in table:  # Table 1 shows the stochastic schemes only
                    continue
                cell = table[(setting, method)]
                assert row["diversity"]["mean"] == float(cell[f"{dataset}/diversity"])  # the very table cell
                assert row["diversity"]["n"] == int(cell[f"{dataset}/diversity/n"])
                for key, stat in parts["posterior"].get(method, {}).items():
                    if stat["n"]:
                        assert stat["mean"] == float(cell[f"{dataset}/{key}"]), (method, key)
                checked += 1
    assert checked
