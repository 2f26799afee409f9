"""Figures 4-6, the samples GIF and the training curves behind Fig. 5-6 (stochmotion.reports.figures,
stochmotion.evaluation.curves), on small hand-made inputs and a few-step training run."""

from __future__ import annotations

import io
import json
import os
import shutil
from pathlib import Path
from types import SimpleNamespace

import numpy as np
import pandas as pd
import pytest
import torch
from conftest import TINY_TRAIN as TINY
from hydra import compose, initialize_config_dir
from PIL import Image

from stochmotion import scales
from stochmotion.baselines.barsoum import AdditiveNoise
from stochmotion.drivers import reproduce
from stochmotion.evaluation.curves import COLUMNS, NO_GATE, curves_from_checkpoints, gate_open, read_curves
from stochmotion.evaluation.curves import write_curves as write_curves_file
from stochmotion.evaluation.predictors import load_model
from stochmotion.reports import figures as F
from stochmotion.reports.cli import main as reports_main
from stochmotion.skeleton import skeleton_for
from stochmotion.training.run import train

os.environ["WANDB_MODE"] = "disabled"
ROOT = Path(__file__).resolve().parents[1]


def poses(shape: tuple[int, ...], seed: int) -> np.ndarray:
    """Positions (..., 32, 3) of the Human3.6M skeleton under small random rotations."""
    generator = torch.Generator().manual_seed(seed)
    quat = torch.zeros(*shape, 32, 4, dtype=torch.float64)
    quat[..., 0] = 1.0
    quat = quat + 0.1 * torch.randn(quat.shape, generator=generator, dtype=torch.float64)
    quat = quat / quat.norm(dim=-1, keepdim=True)
    return skeleton_for("h36m").forward_kinematics(quat).float().numpy()


def write_samples(path: Path, n: int = 3, k: int = 6, t: int = 4, horizon: int = 10) -> Path:
    path.parent.mkdir(parents=True, exist_ok=True)
    np.savez(
        path,
        obs_pos=poses((n, t), 0),
        gt_pos=poses((n, horizon), 1),
        pred_pos=poses((n, k, horizon), 2),
        window_id=np.array([f"walking/1/{i}" for i in range(n)]),
        action=np.zeros(n, dtype=np.int64),
    )
    return path


def write_curves(path: Path, steps=(0, 10, 20), quality: bool = True) -> Path:
    rows = [
        {
            "step": s,
            "latent_diversity_mean": 1 + s / 10,
            "latent_diversity_std": 0.1,
            "diversity": 0.5 + s / 20,
            "quality": (0.3 + s / 100) if quality else None,
        }
        for s in steps
    ]
    pd.DataFrame(rows).to_csv(path, index=False)
    return path


def test_fig4_and_gif_show_the_truth_and_the_samples_of_one_condition(tmp_path):
    samples = write_samples(tmp_path / "samples.npz")
    fig4 = F.fig4_samples(samples, "h36m", "mixmatch", tmp_path / "fig4.png", stride=5)
    with Image.open(fig4) as image:
        assert image.size[0] > 300 and image.size[1] > 300  # seven strips: truth + six samples
    gif = F.samples_gif(samples, "h36m", "mixmatch", tmp_path / "samples.gif", condition=1)
    with Image.open(gif) as image:
        assert image.n_frames == 7  # (4 observed + 10 predicted) frames, every second one
    with pytest.raises(ValueError, match="out of range"):
        F.fig4_samples(samples, "h36m", "mixmatch", tmp_path / "bad.png", condition=9)


def test_curve_figures_draw_what_exists_and_say_what_is_missing(tmp_path):
    curves = [F.Curve("mixmatch", "h36m", s, write_curves(tmp_path / f"mm{s}.csv")) for s in (0, 1)]
    curves.append(F.Curve("yan", "h36m", 0, write_curves(tmp_path / "yan.csv", quality=False)))
    path, problems, drawn = F.fig5_latent_diversity(curves, tmp_path / "fig5.png")
    assert path.is_file() and problems == ["fig5: barsoum: no curves on h36m"] and drawn == ["yan", "mixmatch"]
    path, problems, drawn6 = F.fig6_diversity_quality(curves, tmp_path / "fig6.png")
    assert path.is_file()
    assert "fig6: walker: no curves on h36m" in problems and any(
        p.startswith("fig6: yan: no quality") for p in problems
    )
    assert drawn6 == ["yan", "mixmatch"]  # yan's diversity is drawn though its quality is missing
    path, problems, _ = F.fig5_latent_diversity([], tmp_path / "empty.png")
    assert path.is_file() and "no run has a curves.csv" in problems[0]


def test_reports_draw_every_figure_from_runs(tmp_path):
    runs = tmp_path / "runs"
    for method in ("mixmatch", "yan"):
        run = runs / f"h36m_{method}"
        (run / "eval").mkdir(parents=True)
        (run / "config.yaml").write_text(
            json.dumps({"method": method, "seed": 0, "data": {"dataset": "h36m"}, "conditioning": {}})
        )
        (run / "metrics.json").write_text("{}")
        (run / "eval" / "metrics.json").write_text(json.dumps({"method": method, "dataset": "h36m", "diversity": 1.0}))
        write_samples(run / "eval" / "samples.npz")
        write_curves(run / "curves.csv")
    assert reports_main(["--runs", str(runs), "--out", str(tmp_path / "out")]) == 0
    for name in ("fig4_samples.png", "samples.gif", "fig5_latent_diversity.png", "fig6_diversity_quality.png"):
        assert (tmp_path / "out" / name).stat().st_size > 1000, name
    index = (tmp_path / "out" / "index.md").read_text()
    assert "h36m_mixmatch` (mixmatch on h36m)" in index and "barsoum: no curves" in index


def test_fig4_of_a_run_whose_samples_are_gone_is_kept_not_redrawn_from_another(tmp_path):
    runs = tmp_path / "runs"
    for seed in (0, 1):
        run = runs / f"h36m_mixmatch_seed{seed}"
        (run / "eval").mkdir(parents=True)
        (run / "config.yaml").write_text(
            json.dumps({"method": "mixmatch", "seed": seed, "data": {"dataset": "h36m"}, "conditioning": {}})
        )
        (run / "metrics.json").write_text("{}")
        (run / "eval" / "metrics.json").write_text(json.dumps({"method": "mixmatch", "dataset": "h36m"}))
    write_samples(runs / "h36m_mixmatch_seed1" / "eval" / "samples.npz")  # seed 0's, archived, has none
    out = tmp_path / "out"
    assert reports_main(["--runs", str(runs), "--out", str(out)]) == 0  # no figure yet: seed 1's is drawn
    assert "h36m_mixmatch_seed1` (mixmatch on h36m)" in (out / "index.md").read_text()
    (out / "fig4_samples.png").write_bytes(b"seed 0's figure")
    assert reports_main(["--runs", str(runs), "--out", str(out), "--force"]) == 0
    assert (out / "fig4_samples.png").read_bytes() == b"seed 0's figure"
    index = (out / "index.md").read_text()
    assert "kept as they were: no samples here of" in index
    assert "- [fig4_samples.png](fig4_samples.png)" in index  # kept, still one of the report's files
    # The same run archived (no samples) and live (its samples): drawn from the live one.
    live = tmp_path / "live" / "h36m_mixmatch_seed0"
    shutil.copytree(runs / "h36m_mixmatch_seed0", live)
    write_samples(live / "eval" / "samples.npz")
    assert reports_main(["--runs", str(runs), str(live.parent), "--out", str(out), "--force"]) == 0
    assert (out / "fig4_samples.png").read_bytes() != b"seed 0's figure"
    assert "live/h36m_mixmatch_seed0` (mixmatch on h36m)" in (out / "index.md").read_text()


# ------------------------------------------------------------------ the training curves


def tiny_run(run_dir: Path, curves: bool) -> dict:
    extra = (
        [
            "callbacks=[default,training_curves]",
            "callbacks.training_curves.n_conditions=4",
            "callbacks.training_curves.k=3",
        ]
        if curves
        else []
    )
    with initialize_config_dir(config_dir=str(ROOT / "conf"), version_base="1.3"):
        cfg = compose(
            "train",
            overrides=[
                *TINY,
                f"run_dir={run_dir}",
                f"paths.cache_dir={run_dir.parent / 'cache'}",
                "conditioning=mixmatch",
                *extra,
            ],
        )
    metrics, _ = train(cfg)
    return metrics


def test_curves_match_the_saved_checkpoints_and_leave_training_unchanged(tmp_path):
    with_curves = tiny_run(tmp_path / "with", curves=True)
    without = tiny_run(tmp_path / "without", curves=False)
    assert with_curves["val/elbo"] == without["val/elbo"]  # the callback draws from a forked random state

    rows = read_curves(tmp_path / "with" / "curves.csv")
    assert sorted(rows) == [0, 2, 4] and set(rows[2]) == set(COLUMNS)
    assert rows[2]["checkpoint"].endswith("checkpoints/periodic/step0000002.ckpt") and rows[0]["checkpoint"] == ""
    assert float(rows[0]["diversity"]) == 0.0  # the untrained decoder repeats the last pose for every sample
    assert float(rows[4]["latent_diversity_mean"]) > 0 and not rows[4]["quality"]

    before = {step: dict(row) for step, row in rows.items()}
    curves_from_checkpoints(
        tmp_path / "with", n_conditions=4, k=3, quality=True, quality_n=8, quality_epochs=1, overwrite=True
    )
    after = read_curves(tmp_path / "with" / "curves.csv")
    for step in (2, 4):  # measured again from the saved checkpoint: the same numbers
        for column in ("latent_diversity_mean", "latent_diversity_std", "diversity"):
            assert float(after[step][column]) == pytest.approx(float(before[step][column]), rel=1e-6), (step, column)
        assert 0.0 <= float(after[step]["quality"]) <= 1.0 and after[step]["source"] == "checkpoint"
    assert after[0] == before[0]  # no checkpoint at step 0: the callback's row stays


def test_a_curves_file_from_before_the_gate_column_gets_it_from_the_checkpoints(tmp_path, capsys):
    run = tmp_path / "with"
    tiny_run(run, curves=True)
    path = run / "curves.csv"
    rows = read_curves(path)
    for step in (2, 4):  # Mix-and-Match has g: the callback measured the checkpoint's gate
        network = load_model(Path(rows[step]["checkpoint"])).network
        assert float(rows[step]["gate_open"]) == pytest.approx(network.conditioning.gate_open(), rel=1e-9)
    old = pd.read_csv(path).drop(columns=["gate_open"])  # a file written before the column existed
    old.to_csv(path, index=False)
    repro = reproduce.Reproduction(scales.load("smoke"), tmp_path / "runs", tmp_path / "out", dry_run=True)
    repro.run_dir = lambda *args, **kwargs: run  # type: ignore[method-assign]
    repro.quality_curves("h36m", "mixmatch")  # quality is missing too: a step either way
    assert "stochmotion.evaluation.curves" in capsys.readouterr().out

    curves_from_checkpoints(run, n_conditions=4, k=3)  # neither overwrite nor quality
    after = read_curves(path)
    for step in (2, 4):  # the gate is back, and nothing else was measured again
        assert float(after[step]["gate_open"]) == pytest.approx(float(rows[step]["gate_open"]), rel=1e-9)
        assert after[step]["source"] == "callback"  # a measured point would say "checkpoint"
    assert after[0]["gate_open"] == ""  # no checkpoint at step 0 to measure
    for step in (2, 4):
        after[step]["quality"] = "0.5"
    write_curves_file(path, after)
    repro.quality_curves("h36m", "mixmatch")
    assert "measured already" in capsys.readouterr().out
    # A run resumed under the new code: its callback rewrote the old rows with an empty gate.
    after[2]["gate_open"] = ""
    write_curves_file(path, after)
    repro.quality_curves("h36m", "mixmatch")  # every Quality there, one gate missing: a step
    assert "stochmotion.evaluation.curves" in capsys.readouterr().out
    curves_from_checkpoints(run, n_conditions=4, k=3)
    assert float(read_curves(path)[2]["gate_open"]) == pytest.approx(float(rows[2]["gate_open"]), rel=1e-9)


def test_a_scheme_without_g_has_its_gate_written_as_not_applicable():
    assert gate_open(SimpleNamespace(conditioning=AdditiveNoise(16, 12))) == NO_GATE == "N/A"  # Barsoum's
    assert pd.isna(pd.read_csv(io.StringIO(f"step,gate_open\n2,{NO_GATE}\n"))["gate_open"][0])  # read as no value
