"""The position protocol's verdicts (stochmotion.reports.position_claims) from made-up records,
each interval recomputed here with scipy's own functions."""

from __future__ import annotations

import csv
from pathlib import Path

import numpy as np
import pytest
from scipy import stats

from stochmotion.data.root_rotation import representation
from stochmotion.reports import claims, position_claims, positions
from stochmotion.reports.literature import read_literature

ROOT = Path(__file__).resolve().parents[1]
FK = representation("quaternions", "relative")  # the protocol's default
APD = {"mixmatch": [7.1, 7.4, 6.9], "yan": [2.0, 2.6, 2.2], "walker": [6.0]}
ADE = {"mixmatch": [0.47, 0.46, 0.49], "yan": [0.55, 0.53, 0.52], "walker": [0.50]}


def record(method: str, seed: int, apd: float, ade: float) -> dict:
    metrics = {"apd": apd, "ade": ade, "fde": ade + 0.1, "mmade": ade + 0.05, "mmfde": ade + 0.15}
    return {
        "method": method,
        "representation": FK,
        "training_seed": seed,
        "k": 50,
        "windows": {"S9": 2263, "S11": 1982, "all": 4245},
        "alone": 48,
        "metrics": {"all": metrics},
        "path": Path(f"runs/{method}-seed{seed}/position_protocol.json"),
    }


@pytest.fixture
def verdicts() -> dict[str, claims.Verdict]:
    """Each verdict by its claim's id, and for the landing claims (one a method) by id/metric."""
    records = [record(m, s, APD[m][s], ADE[m][s]) for m in APD for s in range(len(APD[m]))]
    literature, problems = read_literature(ROOT / "reports" / "literature.csv")
    assert not problems
    table = positions.build(records, literature, "python -m stochmotion.reports.positions ...")
    found = position_claims.position_verdicts(table.rows)
    return {v.claim.id + ("" if v.group == "all" else f"/{v.group}"): v for v in found}


def welch_interval(a: list[float], b: list[float]) -> tuple[float, float]:
    result = stats.ttest_ind(a, b, equal_var=False)
    interval = result.confidence_interval(0.95)
    return float(interval.low), float(interval.high)


def test_mix_and_match_against_each_scheme_is_a_welch_interval_over_seeds(verdicts):
    apd = verdicts["apd_over_yan"]
    assert apd.difference == pytest.approx(np.mean(APD["mixmatch"]) - np.mean(APD["yan"]))
    assert (apd.low, apd.high) == pytest.approx(welch_interval(APD["mixmatch"], APD["yan"]))
    assert apd.verdict == "supported"  # the interval excludes 0, Mix-and-Match higher
    ade = verdicts["ade_over_yan"]  # lower is better: the difference is Yan's minus Mix-and-Match's
    low, high = welch_interval(ADE["mixmatch"], ADE["yan"])
    assert (ade.low, ade.high) == pytest.approx((-high, -low)) and ade.verdict == "supported"
    assert verdicts["apd_over_walker"].verdict == "inconclusive (3 and 1 seeds)"
    assert verdicts["apd_over_barsoum"].verdict == "inconclusive (3 and 0 seeds)"  # Barsoum not run
    assert verdicts["ade_over_none"].verdict == "inconclusive (3 and 0 seeds)"
    assert "apd_over_none" not in verdicts  # a deterministic scheme has APD 0: nothing to judge


def test_our_baselines_land_against_dlow_s_published_rows_with_our_interval(verdicts):
    published = 0.403  # MT-VAE (Yan)'s APD in reports/literature.csv
    yan = verdicts["yan_vs_published/apd"]
    interval = stats.t.interval(0.95, len(APD["yan"]) - 1, loc=np.mean(APD["yan"]), scale=stats.sem(APD["yan"]))
    assert yan.difference == pytest.approx(np.mean(APD["yan"]) - published)
    assert (yan.low, yan.high) == pytest.approx((interval[0] - published, interval[1] - published))
    assert yan.verdict == "above" and "0.403" in yan.claim.paper and "checked" in yan.claim.paper
    ade = verdicts["yan_vs_published/ade"]  # MT-VAE's ADE 0.457, below every seed of ours
    low, _ = stats.t.interval(0.95, 2, loc=np.mean(ADE["yan"]), scale=stats.sem(ADE["yan"]))
    assert low > 0.457 and ade.verdict == "above"
    walker = verdicts["walker_vs_published/ade"]
    assert walker.difference == pytest.approx(0.50 - 0.461) and walker.low is None  # Pose-Knows' ADE, one seed
    assert verdicts["walker_vs_published/apd"].verdict == "inconclusive (1 seed)"
    assert verdicts["barsoum_vs_published/apd"].verdict == claims.NOT_RUN


def test_the_claims_file_feeds_the_readme_block(verdicts, tmp_path):
    command = "python -m stochmotion.reports.positions --records r --out o"
    md, path = position_claims.write_position_claims(list(verdicts.values()), tmp_path, command)
    rows = list(csv.DictReader(open(path)))
    assert [r["id"] + ("" if r["group"] == "all" else f"/{r['group']}") for r in rows] == list(verdicts)
    assert {r["group"] for r in rows} == {"all", "apd", "ade", "fde", "mmade", "mmfde"}
    assert command in md.read_text()
    block = claims.readme_block(tmp_path, Path("reports/position_protocol"))
    assert (
        block.splitlines()[0]
        == "| claim (position_protocol) | Human3.6M positions, every window | APD | ADE | FDE | MMADE | MMFDE |"
    )
    mine = "Yan et al. (ours) against MT-VAE, as DLow published it"
    yan = next(line for line in block.splitlines() if mine in line).split(" | ")
    assert yan[1] == "" and yan[2].startswith("**above**") and yan[2].endswith(", 3 seeds")  # APD
    assert "**inconclusive (3 and 1 seeds)**" in block and "reports/position_protocol/claims.md" in block
