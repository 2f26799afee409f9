"""The capacity report (stochmotion.reports.capacity): one setting at several hidden sizes."""

from __future__ import annotations

import json

import pandas as pd
import pytest
import yaml
from report_runs import fake_run

from stochmotion.reports import capacity, claims


def run_at(root, method: str, width: int, seed: int, kl_test: float, diversity: float, val_kl: list[float]):
    """An evaluated run of `width` units with its training log and curves."""
    run = fake_run(
        root,
        f"{method}-{width}-{seed}",
        method,
        "h36m",
        seed,
        "cpu_long_short_tf",
        kl_test=kl_test,
        diversity=diversity,
        latent_diversity={"mean": diversity / 4, "std": 0.1},
    )
    config = yaml.safe_load((run / "config.yaml").read_text())
    (run / "config.yaml").write_text(yaml.safe_dump({**config, "model": {"hidden_size": width}}))
    (run / "csv").mkdir()
    log = pd.DataFrame({"step": [999, 1999, 1999], "val/kl": val_kl, "train/loss_step": [1.0, 1.0, 1.0]})
    log.to_csv(run / "csv" / "metrics.csv", index=False)  # step 1999 twice: a resumed run logged it again
    curves = pd.DataFrame({"step": [0, 2000], "diversity": [0.0, diversity], "latent_diversity_mean": [1.0, 2.0]})
    curves.to_csv(run / "curves.csv", index=False)
    return run


@pytest.fixture
def widths(tmp_path):
    narrow, wide = tmp_path / "h128", tmp_path / "h256"
    for seed, kl in ((0, 6.0), (1, 6.2), (2, 5.8)):
        run_at(narrow, "yan", 128, seed, kl, 4.0 + seed / 10, [90.0, 7.0, 6.0])
        run_at(narrow, "mixmatch", 128, seed, 5.0, 3.6, [80.0, 6.0, 5.0])
    run_at(wide, "yan", 256, 0, 0.5, 1.0, [70.0, 1.0, 0.5])  # collapsed, outside the narrow seeds' range
    run_at(wide, "mixmatch", 256, 0, 5.1, 3.6, [70.0, 5.0, 5.1])  # within it
    run_at(wide, "mixmatch", 256, 1, 4.9, 3.7, [70.0, 5.0, 4.9])
    fake_run(wide, "walker-256-0", "walker", "h36m", 0, "cpu_long_short_tf")  # not asked for
    return narrow, wide


def test_each_width_is_a_row_and_a_wider_width_is_judged_against_the_narrowest(widths, tmp_path):
    out = tmp_path / "out"
    assert capacity.main(["--runs", *map(str, widths), "--out", str(out)]) == 0
    summary = json.loads((out / "capacity.json").read_text())
    rows = {(r["method"], r["width"]): r for r in summary["rows"]}
    assert set(rows) == {("yan", 128), ("yan", 256), ("mixmatch", 128), ("mixmatch", 256)}
    assert rows[("yan", 128)]["kl_test"]["mean"] == pytest.approx(6.0)
    assert rows[("yan", 128)]["kl_test"]["std"] == pytest.approx(0.2)
    assert rows[("yan", 256)]["kl_test"]["std"] is None  # one seed
    assert rows[("mixmatch", 256)]["latent_diversity"]["values"] == pytest.approx([0.9, 0.925])
    verdicts = {(c["method"], c["metric"]): c for c in summary["comparisons"]}
    yan_kl = verdicts[("yan", "kl_test")]
    assert yan_kl["difference"] == pytest.approx(-5.5) and "interval" not in yan_kl
    assert yan_kl["verdict"].startswith("outside the narrower seeds' range [5.8, 6.2] (1 and 3 seeds")
    mixmatch_kl = verdicts[("mixmatch", "kl_test")]
    low, high = mixmatch_kl["interval"]
    assert low < 0 < high and mixmatch_kl["verdict"] == "no difference shown (2 and 3 seeds)"
    yan_diversity = verdicts[("yan", "diversity")]  # 1.0 against 4.0-4.2
    assert yan_diversity["verdict"].startswith("outside")
    text = (out / "capacity.md").read_text()
    assert "| Yan et al. (concatenation) | 256 | 0.5 (1) |" in text
    assert (out / "capacity.png").stat().st_size > 10_000
    assert summary["by"]["yan"]["256"] == rows[("yan", 256)]  # the keyed views documents read
    assert summary["against"]["mixmatch"]["kl_test"]["256"] == mixmatch_kl


def test_a_resumed_runs_step_logged_twice_keeps_its_last_value(widths):
    run = next(r for r in capacity.find_runs(widths, ["yan"], "h36m") if r.width == 256)
    curve = run.curve("val/kl", "log")
    assert curve["step"].tolist() == [999, 1999] and curve["val/kl"].tolist() == [70.0, 0.5]
    assert capacity.Run("yan", 1, 0, run.path / "absent", {}).curve("val/kl", "log").empty


def test_a_welch_interval_that_excludes_zero_names_the_direction():
    assert capacity.compare([1.0, 1.1, 0.9], [5.0, 5.2, 4.8])["verdict"] == "lower"
    assert capacity.compare([9.0, 9.1], [5.0, 5.2, 4.8])["verdict"] == "higher"
    assert capacity.compare([], [1.0])["verdict"] == "no values"


def test_no_run_of_the_methods_is_an_error_naming_the_folders(tmp_path, capsys):
    (tmp_path / "empty").mkdir()
    assert capacity.main(["--runs", str(tmp_path / "empty"), "--out", str(tmp_path / "out")]) == 1
    assert "no evaluated run of yan, mixmatch on h36m below" in capsys.readouterr().err
    assert not (tmp_path / "out").exists()
    with pytest.raises(SystemExit, match="no such runs folder"):
        capacity.main(["--runs", str(tmp_path / "absent"), "--out", str(tmp_path / "out")])


def test_the_readme_s_capacity_block_is_written_from_capacity_json(widths, tmp_path):
    out = tmp_path / "reports" / "capacity"
    assert capacity.main(["--runs", *map(str, widths), "--out", str(out)]) == 0
    readme = tmp_path / "README.md"
    readme.write_text("intro\n<!-- capacity:reports/capacity -->\nold\n<!-- /capacity:reports/capacity -->\nrest\n")
    assert claims.update_readme(readme, tmp_path) == ["reports/capacity"]
    text = readme.read_text()
    assert (
        "old" not in text
        and text.startswith("intro\n")
        and text.endswith("<!-- /capacity:reports/capacity -->\nrest\n")
    )
    yan = next(line for line in text.splitlines() if line.startswith("| Yan et al."))
    assert "128: 6 ± 0.2 (3); 256: 0.5 (1), outside the 128-unit range |" in yan  # test KL
    mixmatch = next(line for line in text.splitlines() if line.startswith("| Mix-and-Match"))
    summary = json.loads((out / "capacity.json").read_text())
    low, high = summary["against"]["mixmatch"]["kl_test"]["256"]["interval"]
    assert f"no difference shown (2 and 3 seeds) [{low:.3g}, {high:.3g}]" in mixmatch
    assert "[reports/capacity/capacity.md](reports/capacity/capacity.md)" in text
    assert claims.update_readme(readme, tmp_path) and readme.read_text() == text  # regenerated, the same


def test_a_capacity_block_without_its_file_says_so(tmp_path):
    assert "does not exist (`make capacity`)" in capacity.readme_block(tmp_path / "absent")


def test_the_gate_panel_draws_the_seeds_that_measured_it_and_counts_them(widths, tmp_path, monkeypatch):
    narrow, wide = widths
    for run, gate in ((narrow / "yan-128-0", 0.1), (wide / "yan-256-0", 0.02)):
        curves = pd.read_csv(run / "curves.csv")
        curves["gate_open"] = [None, gate]  # step 0's row is not measured
        curves.to_csv(run / "curves.csv", index=False)
    drawn = {}

    def keep(fig, out):
        drawn["figure"] = fig
        return out

    monkeypatch.setattr(capacity, "save", keep)
    capacity.figure(capacity.find_runs(widths, ["yan", "mixmatch"], "h36m"), tmp_path / "capacity.png")
    gate = drawn["figure"].axes[-1]
    assert "g's units" in gate.get_title()
    lines = {line.get_label(): list(line.get_ydata()) for line in gate.get_lines()}
    # Yan's other two 128-unit seeds and Mix-and-Match's runs have no gate column: not counted
    assert lines == {
        "Yan et al. (concatenation), 128 units (n = 1)": [0.1],
        "Yan et al. (concatenation), 256 units (n = 1)": [0.02],
    }
