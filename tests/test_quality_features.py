"""What separates real from generated futures (`stochmotion.evaluators.quality_features`, SPEC 5)."""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import pytest
import torch

from stochmotion.data.datamodule import MotionDataModule
from stochmotion.evaluators import quality_features as qf
from stochmotion.evaluators.quality import QualityClassifierConfig


def hand_made(n: int = 6, t: int = 4, T: int = 24, J: int = 3, seed: int = 0) -> tuple[np.ndarray, np.ndarray]:
    rng = np.random.default_rng(seed)
    past = rng.normal(size=(n, t, J, 3)).cumsum(1) * 0.01
    future = past[:, -1:] + rng.normal(size=(n, T, J, 3)).cumsum(1) * 0.01
    future[0, 5:] = future[0, 5]  # one motion stops after five frames
    return past, future


def test_every_statistic_matches_a_plain_numpy_computation():
    past, future = hand_made()
    got = qf.motion_statistics(torch.from_numpy(past), torch.from_numpy(future))
    norm = np.linalg.norm
    speed = norm(np.diff(future, axis=1), axis=-1).mean(-1)  # (n, T - 1)
    acceleration = norm(np.diff(future, 2, axis=1), axis=-1).mean((1, 2))
    expected = {
        "mean_speed": speed.mean(1),
        "mean_acceleration": acceleration,
        "seam_jump": norm(future[:, 0] - past[:, -1], axis=-1).mean(-1),
        "seam_velocity_change": norm((future[:, 0] - past[:, -1]) - (past[:, -1] - past[:, -2]), axis=-1).mean(-1),
        "joint_range": norm(future.max(1) - future.min(1), axis=-1).mean(-1),
        "speed_decay": speed[:, -10:].mean(1) / np.maximum(speed[:, :10].mean(1), qf.EPS),
        "jitter": acceleration / speed.mean(1),
        "still_fraction": (speed < qf.STILL_SPEED).mean(1),
    }
    assert set(got) == set(expected) == set(qf.STATISTICS)
    for name, values in expected.items():
        np.testing.assert_allclose(got[name], values, rtol=1e-10, atol=1e-12, err_msg=name)
    assert got["speed_decay"][0] == 0.0 and got["still_fraction"][0] == pytest.approx(18 / 23)


def test_a_still_future_has_zero_motion_and_is_all_still():
    past, _ = hand_made()
    still = np.repeat(past[:, -1:], 20, axis=1)
    got = qf.motion_statistics(torch.from_numpy(past), torch.from_numpy(still))
    for name in ("mean_speed", "mean_acceleration", "seam_jump", "joint_range", "speed_decay", "jitter"):
        assert np.all(got[name] == 0.0), name
    assert np.all(got["still_fraction"] == 1.0)


def test_the_threshold_rule_finds_direction_and_midpoint():
    values, labels = np.array([0.0, 1.0, 2.0, 3.0]), np.array([1, 1, 0, 0])
    assert qf.fit_threshold(values, labels) == (1.5, -1)
    assert qf.fit_threshold(values, 1 - labels) == (1.5, 1)
    threshold, _ = qf.fit_threshold(np.zeros(4), labels)  # no cut between equal values
    assert np.isinf(threshold)


def test_smoothing_keeps_slow_motion_and_removes_frame_to_frame_jitter():
    frames = torch.arange(60, dtype=torch.float64)
    slow = torch.sin(2 * torch.pi * frames / 25)[None, :, None, None].expand(2, 60, 3, 3)  # 1 Hz at 25 Hz
    jitter = (-1.0) ** frames[None, :, None, None] * torch.ones(2, 60, 3, 3)  # 12.5 Hz
    constant = torch.full((2, 60, 3, 3), 0.7, dtype=torch.float64)
    assert qf.smooth(slow).shape == slow.shape
    assert torch.allclose(qf.smooth(constant), constant)
    middle = slice(10, 50)
    assert qf.smooth(jitter)[:, middle].abs().max() < 1e-3
    gain = qf.smooth(slow)[:, middle].abs().max() / slow[:, middle].abs().max()
    assert 0.9 < gain < 0.95  # about 93% of a 1 Hz component


def labelled(n: int, n_groups: int) -> tuple[torch.Tensor, torch.Tensor]:
    labels = torch.cat((torch.ones(n), torch.zeros(n))).long()
    groups = torch.arange(n).repeat(2) % n_groups  # both classes in every group, as the Quality split has it
    return labels, groups


def test_one_feature_accuracy_is_one_on_a_separable_feature_and_chance_on_noise():
    n = 2000
    labels, groups = labelled(n, 24)
    rng = np.random.default_rng(0)
    separable = np.concatenate((rng.uniform(1, 2, n), rng.uniform(0, 0.9, n)))
    assert qf.one_feature_accuracy(separable, labels, groups, 5, seed=0)["accuracy"] == 1.0
    flipped = qf.one_feature_accuracy(-separable, labels, groups, 5, seed=0)
    assert flipped["accuracy"] == 1.0 and set(flipped["directions"]) == {-1}
    noise = qf.one_feature_accuracy(rng.normal(size=2 * n), labels, groups, 5, seed=0)
    assert abs(noise["accuracy"] - 0.5) < 0.05
    constant = qf.one_feature_accuracy(np.ones(2 * n), labels, groups, 5, seed=0)
    assert constant["accuracy"] == 0.5  # balanced folds, nothing to cut


def test_past_then_future_concatenates_along_frames_and_feeds_both_quality_forms():
    past, future = (torch.from_numpy(x).float() for x in hand_made(n=40, t=5, T=12))
    joined = qf.with_past(past, future)
    assert joined.shape == (40, 17, 3, 3)
    assert torch.equal(joined[:, :5], past) and torch.equal(joined[:, 5:], future)
    smoothed_past, smoothed_future = qf.smoothed_parts(past, future)
    assert smoothed_past.shape == past.shape and smoothed_future.shape == future.shape
    assert torch.equal(torch.cat((smoothed_past, smoothed_future), 1), qf.smooth(joined))
    labels, groups = labelled(40, 8)
    still = past[:, -1:].expand(-1, 12, -1, -1)
    config = QualityClassifierConfig(hidden_size=8, epochs=1, batch_size=16)
    out = qf.quality_accuracies((past, future), (past, still), groups, folds=2, seed=0, config=config)
    assert set(out) == set(qf.QUALITY_FORMS)
    for form in out.values():
        assert 0.0 <= form["held_out_accuracy"] <= 1.0 and set(form) >= {"held_out_accuracy_real", "train_accuracy"}


class StillMethod:
    """A stand-in for a trained run's method: the last observed frame, repeated."""

    name, checkpoint = "still", None

    def sample(self, observed: torch.Tensor, k: int, steps: int) -> torch.Tensor:
        return observed[:, None, -1:].expand(-1, k, steps, -1, -1).clone()


def test_command_line_writes_the_record_and_both_figures(tmp_path, monkeypatch):
    data = MotionDataModule(dataset="synthetic", synthetic={"n_train": 40, "n_val": 8, "n_test": 60})
    monkeypatch.setattr(qf, "load_run", lambda run, checkpoint, source, choice="last": (StillMethod(), data, {}, []))
    monkeypatch.setattr(qf, "git_state", lambda: {"commit": None})
    out = tmp_path / "out"
    assert qf.main([str(tmp_path / "run"), "--out", str(out), "--quality-n", "30", "--epochs", "1"]) == 0
    record = json.loads((out / "features_synthetic.json").read_text())
    assert list(record["rows"]) == ["real_motion", "zero_velocity", "still"]
    assert record["n_per_class"] == 30
    for row in record["rows"].values():
        assert set(row["features"]) == set(qf.STATISTICS)
        assert set(row["features_smoothed"]) == set(qf.STATISTICS)
        assert set(row["quality"]) == set(qf.QUALITY_FORMS)
    assert record["rows"]["zero_velocity"]["features"]["mean_speed"]["generated_mean"] == 0.0
    assert record["rows"]["still"]["features"]["mean_speed"]["accuracy"] == 1.0
    for figure in ("histograms", "accuracy"):
        assert Path(out / f"features_synthetic_{figure}.png").stat().st_size > 1000
