"""Evaluation outputs are complete and recomputable from samples.npz with plain numpy (SPEC 5, 6)."""

from __future__ import annotations

import json

import numpy as np
import pytest
import torch
from omegaconf import OmegaConf

from stochmotion.baselines.real_motion import RealMotion
from stochmotion.baselines.zero_velocity import ZeroVelocity
from stochmotion.data.datamodule import MotionDataModule
from stochmotion.evaluation.conditions import build_conditions
from stochmotion.evaluation.learned import quality_hook
from stochmotion.evaluation.predictors import BaselinePredictor
from stochmotion.evaluation.protocol import write_outputs
from stochmotion.evaluation.scoring import EvaluationOptions, evaluate_method, position_joints
from stochmotion.evaluators import quality as quality_classifier
from stochmotion.evaluators.inputs import evaluator_input
from stochmotion.geometry import quat_normalize
from stochmotion.skeleton import H36M_POSITION_JOINTS, skeleton_for

SAMPLE_KEYS = ("obs_quat", "gt_quat", "pred_quat", "obs_pos", "gt_pos", "pred_pos", "window_id")


class JitteredZeroVelocity(ZeroVelocity):
    """A stochastic stand-in: the last observed pose with a random drift per sample."""

    name = "jittered_zero_velocity"

    def sample(self, observed, k, n_predicted):
        base = super().sample(observed, k, n_predicted)  # (B, K, T, J, 4)
        drift = torch.randn(base.shape[0], k, 1, *base.shape[3:]) * 0.05
        steps = torch.arange(1, n_predicted + 1).view(1, 1, -1, 1, 1) / n_predicted
        return quat_normalize(base + drift * steps)


# ---------------------------------------------------------------- numpy references


def np_mean_pairwise(x: np.ndarray) -> float:
    """x (N, K, D): per condition the mean distance over ordered pairs i != j, then mean."""
    d = np.sqrt(((x[:, :, None] - x[:, None]) ** 2).sum(-1))  # (N, K, K)
    k = x.shape[1]
    return float((d.sum((1, 2)) / (k * (k - 1))).mean())


def np_layout(pos: np.ndarray) -> np.ndarray:
    """(..., 32, 3) -> (..., 16, 3): the 17-joint layout, root-relative, root dropped."""
    sel = pos[..., list(H36M_POSITION_JOINTS), :]
    return (sel - sel[..., :1, :])[..., 1:, :]


def np_rotmat(r: np.ndarray) -> np.ndarray:
    theta = np.linalg.norm(r, axis=-1)[..., None, None]
    a = r / (theta[..., 0] + np.finfo(np.float32).eps)
    x, y, z = a[..., 0], a[..., 1], a[..., 2]
    zero = np.zeros_like(x)
    k = np.stack([zero, -z, y, z, zero, -x, -y, x, zero], -1).reshape(a.shape + (3,))
    return np.eye(3) + np.sin(theta) * k + (1 - np.cos(theta)) * (k @ k)


def np_euler(rows: np.ndarray) -> np.ndarray:
    """(..., D) release rows -> Euler (x, y, z) of every joint, columns 0-5 zeroed (SPEC 4.1)."""
    R = np_rotmat(rows[..., 3:].reshape(rows.shape[:-1] + (-1, 3)))
    y = -np.arcsin(np.clip(R[..., 0, 2], -1, 1))
    x = np.arctan2(R[..., 1, 2] / np.cos(y), R[..., 2, 2] / np.cos(y))
    z = np.arctan2(R[..., 0, 1] / np.cos(y), R[..., 0, 0] / np.cos(y))
    out = np.concatenate(
        [np.zeros(rows.shape[:-1] + (3,)), np.stack([x, y, z], -1).reshape(rows.shape[:-1] + (-1,))], -1
    )
    out[..., :6] = 0
    return out


def np_best_of_k_euler(pred: np.ndarray, gt: np.ndarray, reference: np.ndarray) -> np.ndarray:
    """pred (W, K, T, D), gt (W, T, D) -> (T,) mean over windows of the best sample's error."""
    mask = np_euler(reference).std(1) > 1e-4  # (W, D)
    err = np.sqrt((((np_euler(pred) - np_euler(gt)[:, None]) * mask[:, None, None]) ** 2).sum(-1))  # (W, K, T)
    best = err.mean(-1).argmin(-1)
    return err[np.arange(len(err)), best].mean(0)


# ----------------------------------------------------------------------------- tests


def test_metrics_are_recomputed_from_samples_npz_with_numpy(release_module, tmp_path):
    options = EvaluationOptions(k=6, n_conditions=8, stride=5, euler_k=5, inception=False, quality=False)
    metrics, samples = evaluate_method(BaselinePredictor(JitteredZeroVelocity()), release_module, options)
    write_outputs(tmp_path / "eval", metrics, samples)
    saved = np.load(tmp_path / "eval" / "samples.npz")
    written = json.loads((tmp_path / "eval" / "metrics.json").read_text())

    n, k, horizon = 8, 6, 30
    assert saved["pred_quat"].shape == (n, k, horizon, 32, 4) and saved["obs_quat"].shape == (n, 16, 32, 4)
    assert saved["pred_pos"].shape == (n, k, horizon, 32, 3) and saved["window_id"].shape == (n,)
    assert saved["euler_pred_expmap"].shape[1:] == (5, 25, 99)
    assert len(saved["euler_action"]) == len(saved["euler_gt_expmap"]) == 16  # 2 actions x 8 windows

    pred_pos, gt_pos = np_layout(saved["pred_pos"].astype(np.float64)), np_layout(saved["gt_pos"].astype(np.float64))
    frame_err = np.sqrt(((pred_pos - gt_pos[:, None]) ** 2).sum((-1, -2)))  # (N, K, T)
    expected = {
        "diversity": np_mean_pairwise(saved["pred_quat"].astype(np.float64).reshape(n, k, -1)),
        "apd": np_mean_pairwise(pred_pos.reshape(n, k, -1)),
        "ade": float(frame_err.mean(-1).min(-1).mean()),
        "fde": float(frame_err[..., -1].min(-1).mean()),
    }
    for key, value in expected.items():
        assert written[key] == pytest.approx(value, abs=1e-5), key
    assert expected["diversity"] > 0.01  # a real check: the samples differ

    for action in ("walking", "eating"):
        rows = saved["euler_action"] == action
        per_frame = np_best_of_k_euler(
            saved["euler_pred_expmap"][rows].astype(np.float64),
            saved["euler_gt_expmap"][rows].astype(np.float64),
            saved["euler_reference"][rows].astype(np.float64),
        )
        for ms, frame in (("80", 1), ("400", 9), ("1000", 24)):
            assert written["euler_error"][action][ms] == pytest.approx(per_frame[frame], abs=1e-5)


def test_zero_velocity_gives_the_schema_with_zero_diversity(release_module):
    options = EvaluationOptions(k=4, n_conditions=5, stride=7, euler_k=3, inception=False, quality=False)
    metrics, samples = evaluate_method(BaselinePredictor(ZeroVelocity()), release_module, options)
    for key in (
        "method",
        "dataset",
        "k",
        "n_conditions",
        "elbo",
        "kl_test",
        "kl_train",
        "kl_train_log_last_epoch",
        "parameters_sampling",
        "cell_status",
        "diversity",
        "apd",
        "ade",
        "fde",
        "mmade",
        "mmfde",
        "quality",
        "inception_score",
        "latent_diversity",
        "noise_weight_ratio",
        "cmd",
        "euler_error",
    ):
        assert key in metrics, key
    assert metrics["diversity"] == 0 and metrics["apd"] == 0
    assert metrics["elbo"] is None and "elbo" in metrics["notes"]
    assert metrics["kl_train"] is None and metrics["notes"]["kl_train"] == "zero_velocity was not trained"
    assert metrics["parameters_sampling"] is None and metrics["cell_status"] == {}
    assert metrics["mmade"] > 0 and metrics["mm_futures_per_condition"] >= 1
    # best of K equals the single prediction: every sample is the last observed pose
    assert np.allclose(samples["pred_quat"], samples["obs_quat"][:, None, -1:])


def test_synthetic_evaluation_reports_mode_coverage():
    module = MotionDataModule(dataset="synthetic", synthetic={"n_train": 50, "n_val": 20, "n_test": 30})
    options = EvaluationOptions(k=5, n_conditions=20, inception=False, quality=False)
    metrics, samples = evaluate_method(BaselinePredictor(ZeroVelocity()), module, options)
    assert metrics["euler_error"] is None and "euler_error" in metrics["notes"]
    # K identical predictions per condition hit exactly one of the five modes.
    assert metrics["mode_coverage"] == pytest.approx(0.2)
    assert samples["pred_mode"].shape == (20, 5) and (samples["pred_mode"] == samples["pred_mode"][:, :1]).all()
    assert 0 <= metrics["mode_divergence"] <= 1


# ----------------------------------------------------------------------------- Quality


def locate(motion: torch.Tensor, sequences: dict[str, torch.Tensor]) -> tuple[str, int]:
    """(sequence, first frame) where `motion` (T, J, 4) occurs in the test sequences, up to each joint's sign."""
    for key, sequence in sequences.items():
        for start in range(len(sequence) - len(motion) + 1):
            if torch.allclose(
                (sequence[start : start + len(motion)] * motion).sum(-1).abs(), torch.ones(()), atol=1e-6
            ):
                return key, start
    raise AssertionError("motion not found in the test sequences")


def quality_of(method, module: MotionDataModule, tmp_path, quality_n: int, folds: int = 1) -> tuple[float, dict]:
    cfg = OmegaConf.create({"quality_n": quality_n, "quality_folds": folds})
    hook = quality_hook([(method.name, method)], tmp_path / method.name, cfg, module)
    return hook(build_conditions(module, n_conditions=4, stride=5))


def test_real_motion_is_offered_conditions_that_share_no_frame_with_the_real_class(
    release_module, tmp_path, monkeypatch
):
    seen = {}

    def capture(real, generated, **options):
        seen.update(real=real, generated=generated, **options)
        return None, {"quality": 0.5, "held_out_split": "captured"}

    monkeypatch.setattr(quality_classifier, "train_quality_classifier", capture)
    method = BaselinePredictor(RealMotion(release_module))
    quality_of(method, release_module, tmp_path, quality_n=60, folds=5)
    sequences = build_conditions(release_module, n_conditions=4, stride=5).sequences
    t, horizon = release_module.n_observed, release_module.n_predicted
    real = [locate(motion, sequences) for motion in seen["real"]]
    generated = [locate(motion, sequences) for motion in seen["generated"][0]]
    assert len(real) == len(generated) == 60 and len(seen["groups"]) == 120
    real_frames = {(key, f) for key, start in real for f in range(start, start + horizon)}
    # the conditions' whole windows (observed and future frames) miss every real-class future
    assert not any((key, f) in real_frames for key, start in generated for f in range(start - t, start + horizon))
    assert seen["inputs"].joints == evaluator_input(release_module).joints
    assert seen["folds"] == 4  # at most one fold a test sequence: the small release's S5 has four


def test_quality_of_real_motion_is_near_one_half_and_of_zero_velocity_far_lower(tmp_path, one_thread):
    module = MotionDataModule(dataset="synthetic", synthetic={"n_train": 50, "n_val": 10, "n_test": 400})
    real, _ = quality_of(BaselinePredictor(RealMotion(module)), module, tmp_path, quality_n=200)
    zero, _ = quality_of(BaselinePredictor(ZeroVelocity()), module, tmp_path, quality_n=200)
    # Over Quality seeds 0-5 real motion gave 0.46-0.59 here (one split, 40 of 200 sequence pairs
    # held out); holding out single windows of overlapping blocks instead gave 0.05 on Human3.6M.
    assert abs(real - 0.5) < 0.15 and zero < 0.1


@pytest.mark.parametrize("chunk", [1, 7, 4096])
def test_chunked_kinematics_leave_the_position_metrics_unchanged(chunk):
    """`positions` (stochmotion.skeleton.in_frame_chunks) equals forward kinematics of the whole tensor."""
    from stochmotion import metrics as M
    from stochmotion.evaluation.scoring import positions
    from stochmotion.skeleton import H36M_SKELETON

    generator = torch.Generator().manual_seed(3)
    quat = quat_normalize(torch.randn(3, 5, 10, 32, 4, generator=generator))  # (B, K, T, J, 4)
    truth = positions(H36M_SKELETON, quat_normalize(torch.randn(3, 10, 32, 4, generator=generator)))
    whole = H36M_SKELETON.forward_kinematics(quat.double()).float()  # unchunked
    chunked = positions(H36M_SKELETON, quat, chunk=chunk)
    assert torch.equal(chunked, whole)
    for make, args in ((M.APD, ()), (M.ADE, (truth,)), (lambda: M.CMD(n_frames=10), (truth,))):
        values = []
        for pred in (whole, chunked):
            metric = make()
            metric.update(pred, *args)
            value = metric.compute()
            values.append(torch.cat([v.flatten() for v in value.values()]) if isinstance(value, dict) else value)
        assert torch.equal(values[0], values[1])


@pytest.mark.parametrize("dataset", ["h36m", "synthetic", "h36m_positions", "cmu"])
def test_the_position_metrics_read_the_17_joints_on_human36m_s_skeleton_and_every_joint_on_cmu(dataset):
    skeleton = skeleton_for(dataset)
    expected = tuple(range(38)) if dataset == "cmu" else H36M_POSITION_JOINTS
    assert position_joints(dataset, skeleton) == expected
