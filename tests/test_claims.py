"""The claims' verdicts (stochmotion.reports.claims): Welch intervals over seeds from the tables' per-seed
values, and the README's blocks rewritten from them."""

from __future__ import annotations

import csv
import json
from pathlib import Path

import pytest
from report_runs import fake_run

from stochmotion.reports import claims
from stochmotion.reports.cli import main
from stochmotion.reports.intervals import welch

ROOT = Path(__file__).resolve().parents[1]


CLAIM = claims.Claim("c", "A beats B", "table1", "diversity", ("h36m",), "mixmatch", "yan", True, "3.5 vs 0.3")


def test_a_verdict_needs_an_interval_that_excludes_zero():
    assert claims.judge(CLAIM, "s", "h36m", [3.0, 3.1, 3.2], [1.0, 1.1, 1.2]).verdict == "supported"
    assert claims.judge(CLAIM, "s", "h36m", [1.0, 1.1, 1.2], [3.0, 3.1, 3.2]).verdict == "contradicted"
    assert claims.judge(CLAIM, "s", "h36m", [1.0, 3.0, 2.0], [2.1, 1.0, 3.1]).verdict.startswith("inconclusive (3")
    assert claims.judge(CLAIM, "s", "cmu", [], []).verdict == "not run"  # left out of the README's blocks
    single = claims.judge(CLAIM, "s", "h36m", [3.0], [1.0, 1.1])
    assert single.verdict == "inconclusive (1 and 2 seeds)" and single.low is None and single.difference == 1.95
    lower = claims.Claim("d", "A's error is lower", "table2", "80", ("walking",), "mixmatch", "yan", False)
    judged = claims.judge(lower, "s", "walking", [0.3, 0.31, 0.29], [0.6, 0.62, 0.61])
    assert judged.verdict == "supported" and judged.difference == pytest.approx(0.31) and judged.low > 0


def test_verdicts_come_from_the_tables_per_seed_values_and_reach_the_readme(tmp_path):
    runs = tmp_path / "runs"
    for seed in range(3):
        walking = {ms: 0.2 + 0.01 * seed for ms in ("80", "160", "320", "400", "560", "1000")}
        fake_run(
            runs, f"mm{seed}", "mixmatch", "h36m", seed, diversity=3.0 + 0.1 * seed, euler_error={"walking": walking}
        )
        fake_run(runs, f"yan{seed}", "yan", "h36m", seed, diversity=1.0 + 0.2 * seed)
    fake_run(runs, "mm_cmu", "mixmatch", "cmu", 0, diversity=2.0)
    out = tmp_path / "out"
    assert main(["--runs", str(runs), "--out", str(out), "--no-figures"]) == 0
    with open(out / "claims.csv", newline="") as stream:
        rows = {(r["id"], r["group"]): r for r in csv.DictReader(stream)}
    diversity = rows[("diversity_over_yan", "h36m")]
    assert diversity["verdict"] == "supported" and float(diversity["difference"]) == pytest.approx(1.9)
    difference, low, high = welch([3.0, 3.1, 3.2], [1.0, 1.2, 1.4])
    assert float(diversity["low"]) == pytest.approx(low) and float(diversity["high"]) == pytest.approx(high)
    assert rows[("diversity_over_yan", "cmu")]["verdict"] == "inconclusive (1 and 0 seeds)"
    # Tables 2-3: each seed's mean over the claim's actions; Yan has no Euler error here.
    # Tables 2-3: the claim's actions that have values (here walking only, the others named), each
    # seed's mean over them: Mix-and-Match 0.20-0.22 at 80 ms against Yan's 0.394.
    euler = rows[("euler_80_over_yan", "mean over walking (eating, smoking, discussion: no value)")]
    assert euler["verdict"] == "supported" and (euler["n_better"], euler["n_worse"]) == ("3", "3")
    assert float(euler["difference"]) == pytest.approx(0.394 - 0.21)
    assert "**supported**" in (out / "claims.md").read_text()
    keyed = json.loads((out / "claims.json").read_text())["settings"]["cpu_small"]  # for the documents
    entry = keyed["diversity_over_yan"]["h36m"]
    assert entry["verdict"] == "supported" and entry["difference"] == pytest.approx(float(diversity["difference"]))
    assert entry["mean_better"] == pytest.approx(3.1) and entry["mean_worse"] == pytest.approx(1.2)
    assert (entry["n_better"], entry["low"]) == (3, pytest.approx(low))
    assert keyed["euler_80_over_yan"]["actions"]["group"] == euler["group"]

    readme = tmp_path / "README.md"
    readme.write_text("intro\n<!-- claims:out -->\nold text\n<!-- /claims:out -->\nrest\n")
    assert claims.main(["--readme", str(readme)]) == 0
    text = readme.read_text()
    assert "old text" not in text and text.startswith("intro\n<!-- claims:out -->\n") and text.endswith("rest\n")
    header = next(line for line in text.splitlines() if line.startswith("| claim"))
    assert header.split(" | ") == ["| claim (cpu_small)", "Human3.6M", "CMU Mocap |"]  # one setting
    row = next(line for line in text.splitlines() if "more diverse than Yan" in line)
    human36m, cmu = row.strip("| ").split(" | ")[1:]
    assert human36m == f"**supported**: 1.9 [{low:.3g}, {high:.3g}], 3 and 3 seeds"
    assert cmu == "no run"  # one of the two has no run: no difference, and the block says what the cell means
    assert "no run: one of the two methods has no run in that setting." in text
    euler = next(line for line in text.splitlines() if "Euler error at 80 ms is lower than Yan" in line)
    assert "**supported**" in euler.split(" | ")[1]  # Tables 2-3 are Human3.6M's
    assert "paper:" not in text  # the paper's numbers are in claims.md
    assert claims.main(["--readme", str(readme)]) == 0 and readme.read_text() == text  # regenerated, the same


def test_a_readme_block_sets_several_folders_side_by_side(tmp_path):
    runs = {"small": tmp_path / "small", "long": tmp_path / "long"}
    for seed in range(2):
        fake_run(runs["small"], f"mm{seed}", "mixmatch", "h36m", seed, diversity=3.0 + 0.1 * seed)
        fake_run(runs["small"], f"yan{seed}", "yan", "h36m", seed, diversity=1.0 + 0.2 * seed)
        fake_run(runs["small"], f"mmc{seed}", "mixmatch", "cmu", seed, diversity=2.0 + 0.1 * seed)
        fake_run(runs["long"], f"mm{seed}", "mixmatch", "h36m", seed, "cpu_long", diversity=1.0 + 0.1 * seed)
        fake_run(runs["long"], f"yan{seed}", "yan", "h36m", seed, "cpu_long", diversity=2.0 + 0.05 * seed)
    for name, folder in runs.items():
        assert main(["--runs", str(folder), "--out", str(tmp_path / "reports" / name), "--no-figures"]) == 0
    readme = tmp_path / "README.md"
    marker = "reports/small,reports/long,reports/absent"
    readme.write_text(f"<!-- claims:{marker} -->\n<!-- /claims:{marker} -->\n")
    assert claims.update_readme(readme, tmp_path) == [marker]
    lines = readme.read_text().splitlines()
    # cpu_long has no CMU run: its CMU column is left out; so is every claim without a run anywhere.
    assert lines[1] == "| claim | Human3.6M, cpu_small | CMU Mocap, cpu_small | Human3.6M, cpu_long |"
    diverse = next(line for line in lines if "more diverse than Yan" in line).strip("| ").split(" | ")
    small, _, _ = welch([3.0, 3.1], [1.0, 1.2])
    assert diverse[1].startswith(f"**supported**: {small:.3g} [") and diverse[2] == "no run"
    long, low, high = welch([1.0, 1.1], [2.0, 2.05])  # Yan more diverse at cpu_long
    assert diverse[3] == f"**contradicted**: {long:.3g} [{low:.3g}, {high:.3g}], 2 and 2 seeds"
    assert any("than Walker" in line for line in lines)  # Mix-and-Match has runs: a row, without a difference
    assert "No verdicts yet for reports/absent" in lines[-2]
    assert "[reports/small/claims.md](reports/small/claims.md), [reports/long/claims.md]" in lines[-2]
    # A claim neither of whose methods has a run in any folder has no row.
    for seed in range(2):
        fake_run(tmp_path / "yan_only", f"yan{seed}", "yan", "h36m", seed, diversity=1.0 + 0.2 * seed)
    assert main(["--runs", str(tmp_path / "yan_only"), "--out", str(tmp_path / "yan"), "--no-figures"]) == 0
    block = claims.readme_block(tmp_path / "yan", Path("yan"))
    assert "than Yan et al. | no run |" in block and "than Barsoum" not in block


def test_the_claims_file_names_columns_and_methods_the_tables_have():
    from stochmotion.reports.tables import table1_spec, table2_spec, table3_spec

    specs = {s.name: s for s in (table1_spec(), table2_spec(("walking",), ("80",)), table3_spec(("w",), ("80",)))}
    for claim in claims.read_claims(ROOT / claims.CLAIMS_FILE):
        spec = specs[claim.table]
        assert {claim.better, claim.worse} <= set(spec.rows), claim
        if claim.table == "table1":
            assert claim.column in {c.key for c in spec.groups[0].columns} and set(claim.groups) <= {"h36m", "cmu"}
        else:
            assert claim.column in ("80", "160", "320", "400", "560", "1000"), claim
        assert claim.paper, f"{claim.id}: what the paper prints is the evidence for its direction"


def test_a_claims_file_with_a_bad_entry_names_it(tmp_path):
    path = tmp_path / "claims.yaml"
    path.write_text("claims:\n  - id: x\n    text: y\n")
    with pytest.raises(ValueError, match=r"claims.yaml: claim 1 lacks \['better', 'column'"):
        claims.read_claims(path)


COMMITTED = sorted(p.parent for p in (ROOT / "reports").glob("**/claims.json"))


@pytest.mark.parametrize("folder", COMMITTED, ids=[str(p.relative_to(ROOT / "reports")) for p in COMMITTED])
def test_a_committed_claims_json_holds_the_verdicts_of_its_claims_csv(folder):
    keyed = json.loads((folder / "claims.json").read_text())["settings"]
    with open(folder / "claims.csv", newline="") as stream:
        rows = list(csv.DictReader(stream))
    assert rows and sum(len(groups) for claims in keyed.values() for groups in claims.values()) == len(rows)
    for row in rows:
        entry = keyed[row["setting"]][row["id"]][claims.group_key(row["group"])]
        expected = (row["verdict"], row["group"], row["n_better"])
        assert (entry["verdict"], entry["group"], str(entry["n_better"])) == expected
        assert entry["difference"] == (float(row["difference"]) if row["difference"] else None)
