"""kl_over_training.png (stochmotion.reports.kl_figure): what each panel draws, from hand-made logs."""

from __future__ import annotations

import csv
from pathlib import Path

import numpy as np
import pytest
from PIL import Image
from report_runs import fake_run

from stochmotion.reports.discovery import collect
from stochmotion.reports.kl_figure import KL_FIGURE, draw, kl_over_training, panels_of

# step -> (KL of the epoch, P_tf, KL weight); a validation row between the epochs has no KL
LOGS = {
    0: {100: (5.0, 0.5, 0.1), 200: (0.0, 0.0, 0.4), 300: (2.0, 0.0, 0.6), 400: (3.0, 0.0, 0.9)},
    1: {100: (7.0, 0.5, 0.1), 200: (0.2, 0.2, 0.3), 300: (4.0, 0.0, 0.5), 400: (5.0, 0.0, 0.9)},
}


def write_log(run: Path, rows: dict[int, tuple[float, float, float]]) -> None:
    (run / "csv").mkdir()
    with open(run / "csv" / "metrics.csv", "w", newline="") as stream:
        writer = csv.writer(stream)
        writer.writerow(["epoch", "step", "train/kl_epoch", "schedule/p_tf", "schedule/kl_weight", "val/elbo"])
        for epoch, (step, (kl, p_tf, weight)) in enumerate(rows.items()):
            writer.writerow([epoch, step, kl, p_tf, weight, ""])
            writer.writerow([epoch, step, "", "", "", 9.0])


@pytest.fixture
def runs(tmp_path) -> Path:
    root = tmp_path / "runs"
    for seed, rows in LOGS.items():
        write_log(fake_run(root, f"yan{seed}", "yan", "h36m", seed), rows)
        write_log(fake_run(root, f"mm{seed}", "mixmatch", "h36m", seed), rows)
    write_log(fake_run(root, "mm_cmu", "mixmatch", "cmu", 0), LOGS[0])
    write_log(fake_run(root, "walker0", "walker", "h36m", 0, cell_status={"kl_train": "not comparable"}), LOGS[0])
    write_log(fake_run(root, "none0", "none", "h36m", 0, cell_status={"kl_train": "N/A"}), LOGS[0])
    write_log(fake_run(root, "other", "yan", "h36m", 0, setting="cpu_long"), LOGS[1])  # another setting
    return root


def test_a_panel_draws_every_seed_their_mean_and_the_schedules_from_the_logs(runs):
    panels, logs, left_out = panels_of(collect(runs), ["cpu_small"])
    assert list(panels) == [("cpu_small", "h36m"), ("cpu_small", "cmu")]  # Human3.6M first
    assert sorted(panels[("cpu_small", "h36m")]) == ["mixmatch", "yan"]
    assert left_out == ["Deterministic GRU (N/A)", "Walker et al. (per-step noise) (not comparable)"]
    ax = draw(panels, logs, left_out).axes[0]
    lines = {line.get_label(): line for line in ax.get_lines()}
    mean = lines["Yan et al. (concatenation) (2)"]
    assert list(mean.get_xdata()) == [100, 200, 300, 400]
    # the seeds' mean per step, a logged 0 drawn at the log axis' floor
    assert np.allclose(mean.get_ydata(), [6.0, 0.1, 3.0, 4.0])
    thin = [
        line for line in ax.get_lines() if line.get_label().startswith("_") and line.get_color() == mean.get_color()
    ]
    assert len(thin) == 2 and np.allclose(sorted(thin[0].get_ydata()), [1e-4, 2.0, 3.0, 5.0])
    # P_tf is first 0 at step 200 (seed 0) and 300 (seed 1); the weight first reaches 1/2 at 300 both
    assert lines["teacher forcing over (step 250)"].get_xdata()[0] == 250
    assert lines["KL weight 1/2 (step 300)"].get_xdata()[0] == 300
    assert ax.get_yscale() == "log"


def test_the_figure_is_written_and_without_a_kl_trace_a_placeholder_says_why(runs, tmp_path):
    path, notes = kl_over_training(collect(runs), ["cpu_small"], tmp_path)
    assert path == tmp_path / KL_FIGURE and Image.open(path).size[0] > 1000  # two panels side by side
    assert notes[0] == f"{KL_FIGURE} draws Mix-and-Match, Yan et al. (concatenation)"
    assert "Walker et al. (per-step noise) (not comparable)" in notes[1]
    empty = tmp_path / "empty"
    fake_run(empty, "none0", "none", "h36m", 0, cell_status={"kl_train": "N/A"})
    path, notes = kl_over_training(collect(empty), ["cpu_small"], empty)
    assert path.is_file() and notes == [f"{KL_FIGURE}: no evaluated run with a KL trace"]


def test_a_second_row_draws_the_gate_where_the_curves_measured_it(runs):
    for seed, gate in enumerate(((0.4, 0.2, 0.0), (0.2, 0.1, 0.1))):
        with open(runs / f"mm{seed}" / "curves.csv", "w", newline="") as stream:
            writer = csv.writer(stream)
            writer.writerow(["step", "diversity", "gate_open"])
            writer.writerows([[0, 0.0, ""], *([step, 1.0, g] for step, g in zip((100, 200, 400), gate))])
    panels, logs, left_out = panels_of(collect(runs), ["cpu_small"])
    figure = draw(panels, logs, left_out)
    assert len(figure.axes) == 4  # two panels, each with its gate beneath
    gate_axis = figure.axes[2]  # beneath Human3.6M's KL (row-major)
    lines = {line.get_label(): line for line in gate_axis.get_lines()}
    mean = lines["Mix-and-Match (2)"]
    assert list(mean.get_xdata()) == [100, 200, 400] and np.allclose(mean.get_ydata(), [0.3, 0.15, 0.05])
    assert "Yan et al. (concatenation) (2)" not in lines  # its runs have no gate column
    assert gate_axis.get_ylim() == (0, 1)
    cmu = figure.axes[3]  # no gate: a text says so, the schedules are still drawn
    assert [line.get_label()[0] for line in cmu.get_lines()] == ["_", "_"] and "measured" in cmu.texts[0].get_text()
    assert len(draw(*panels_of(collect(runs), ["cpu_long"])).axes) == 1  # that setting's run has no curves
