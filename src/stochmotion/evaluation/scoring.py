"""SPEC 5's metrics of one predictor on a dataset's test conditions, and the arrays they are computed from.

`evaluate_method` samples the predictor on the conditions (`stochmotion.evaluation.conditions`),
keeps every array the sample-based metrics read in float32 (the samples.npz of
`stochmotion.evaluation.protocol`) and computes the metrics from exactly those arrays; the
latent diversity, the ELBO and KLs, the diversity decomposition and the standard Euler windows
(real data only) come from the predictor's other abilities. A metric that does not apply to
the predictor is None, with the reason in `notes`.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any

import numpy as np
import torch
from tqdm.auto import tqdm

from stochmotion import metrics as M
from stochmotion.data.datamodule import MotionDataModule, release_rows_to_quat
from stochmotion.data.protocols import EULER_HORIZON_FRAMES, EULER_HORIZONS_MS, euler_window_arrays, standard_windows
from stochmotion.data.synthetic import MODES, nearest_mode
from stochmotion.evaluation.conditions import Conditions, build_conditions
from stochmotion.evaluation.predictors import Predictor, sample_in_chunks
from stochmotion.geometry import quat_to_release
from stochmotion.network import MotionNetwork
from stochmotion.skeleton import H36M_POSITION_JOINTS, H36M_SKELETON, Skeleton, in_frame_chunks, skeleton_for

EULER_FRAMES = max(EULER_HORIZON_FRAMES) + 1  # 25 predicted frames, up to 1000 ms


def positions(skeleton: Skeleton, quat: torch.Tensor, chunk: int = 4096) -> torch.Tensor:
    """Forward kinematics (root at the origin) in chunks of frames: (..., J, 4) -> (..., J, 3) float32."""
    return in_frame_chunks(skeleton.forward_kinematics, quat, chunk)


def position_joints(dataset: str, skeleton: Skeleton) -> tuple[int, ...]:
    """Joints of the position metrics: the 17-joint layout on Human3.6M's skeleton (its releases and
    the synthetic data), every joint on CMU's (root 0 dropped)."""
    on_h36m = skeleton_for(dataset) is H36M_SKELETON
    return H36M_POSITION_JOINTS if on_h36m else tuple(range(skeleton.n_joints))


def scalar(value) -> float:
    return float(value.item() if isinstance(value, torch.Tensor) else value)


def mean_std(result: dict) -> dict:
    return {"mean": scalar(result["mean"]), "std": scalar(result["std"])}


# ---------------------------------------------------------------------------- evaluation


@dataclass
class EvaluationOptions:
    k: int = 50
    n_conditions: int = 50
    stride: int = 10
    euler_k: int = 50
    chunk: int = 10  # conditions sampled at once (each with all its K samples)
    mm_threshold: float = 0.5
    inception: bool = True
    quality: bool = True
    tr_kl_windows: int = 640  # training windows of the Tr KL (`training_kl`)
    tr_kl_seed: int = 0


def evaluate_method(
    predictor: Predictor,
    datamodule: MotionDataModule,
    options: EvaluationOptions,
    extras: dict | None = None,
) -> tuple[dict, dict]:
    """(metrics, samples) for `predictor` on `datamodule`'s test conditions; see the module docstring.

    extras: optional hooks, {"inception": callable(pred_quat (N*K, T, J, 4)) -> probs (the action
    classifier's `predict_proba`, which converts the quaternions as it converted its training
    clips), "quality": callable(conditions) -> (value, notes), "training_kl": callable() -> (KL,
    note), the Tr KL measured on the evaluated model, "kl_train_log": float, the training log's
    last-epoch KL}.
    """
    extras = extras or {}
    notes: dict[str, str] = {}
    skeleton, dataset = datamodule.skeleton, datamodule.dataset
    conditions = build_conditions(datamodule, options.n_conditions, options.stride)
    t, horizon = conditions.obs_quat.shape[1], conditions.gt_quat.shape[1]
    torch.manual_seed(0)

    pred_quat = sample_in_chunks(predictor, conditions.obs_quat, options.k, horizon, options.chunk, "sampling")
    samples = {
        "obs_quat": conditions.obs_quat.numpy(),
        "gt_quat": conditions.gt_quat.numpy(),
        "pred_quat": pred_quat.numpy(),
        "obs_pos": positions(skeleton, conditions.obs_quat).numpy(),
        "gt_pos": positions(skeleton, conditions.gt_quat).numpy(),
        "pred_pos": positions(skeleton, pred_quat).numpy(),
        "window_id": conditions.window_id,
        "action": conditions.action,
    }
    # Every sample-based number below is computed from the float32 arrays saved above.
    saved = {key: torch.from_numpy(value).double() for key, value in samples.items() if value.dtype == np.float32}
    joints = position_joints(dataset, skeleton)
    result: dict = {
        "method": predictor.name,
        "dataset": dataset,
        "k": options.k,
        "n_conditions": len(conditions.window_id),
    }

    diversity = M.Diversity()
    diversity.update(saved["pred_quat"])
    result["diversity"] = scalar(diversity.compute())
    for name, metric in (("apd", M.APD(joints=joints)),):
        metric.update(saved["pred_pos"])
        result[name] = scalar(metric.compute())
    for name, displacement in (("ade", M.ADE(joints=joints)), ("fde", M.FDE(joints=joints))):
        displacement.update(saved["pred_pos"], saved["gt_pos"])
        result[name] = scalar(displacement.compute())

    pool_pos = positions(skeleton, torch.cat([conditions.pool_obs_quat[:, -1:], conditions.pool_gt_quat], 1)).double()
    groups = M.multimodal_indices(pool_pos[:, 0], threshold=options.mm_threshold, joints=joints)
    futures = [pool_pos[groups[i], 1:] for i in conditions.pool_index]  # N x (M_i, T, J, 3)
    for name, multimodal in (("mmade", M.MMADE(joints=joints)), ("mmfde", M.MMFDE(joints=joints))):
        multimodal.update(saved["pred_pos"], futures)
        result[name] = scalar(multimodal.compute())
    result["mm_futures_per_condition"] = float(np.mean([len(f) for f in futures]))

    cmd = M.CMD(n_frames=horizon, num_classes=len(conditions.actions), joints=joints)
    cmd.update(saved["pred_pos"], saved["gt_pos"], torch.from_numpy(conditions.action))
    result["cmd"] = scalar(cmd.compute()["cmd"])

    result.update(_latent_metrics(predictor, conditions, options, notes))
    counts = predictor.parameter_counts()
    result["parameters_sampling"] = None if counts is None else counts["sampling"]
    result["parameters_total"] = None if counts is None else counts["total"]
    if counts is None:
        notes["parameters_sampling"] = f"{predictor.name} has no parameters"
    result.update(_elbo(predictor, conditions, notes, extras))
    result.update(_decomposition(predictor, conditions, horizon, options, notes))

    if conditions.templates is not None:
        rows = quat_to_release(saved["pred_quat"]).numpy()  # (N, K, T, 99)
        labels = nearest_mode(rows, conditions.templates)
        coverage = M.ModeCoverage(probabilities=[mode.probability for mode in MODES])
        coverage.update(torch.from_numpy(labels))
        summary = coverage.compute()
        result["mode_coverage"] = scalar(summary["coverage"])
        result["mode_divergence"] = scalar(summary["total_variation"])
        result["mode_frequencies"] = [float(f) for f in summary["frequencies"]]
        notes["mode_divergence"] = "total variation distance between pooled sampled mode frequencies and the true ones"
        samples["pred_mode"] = labels
        assert conditions.true_modes is not None, "the synthetic conditions have both templates and true modes"
        samples["true_mode"] = conditions.true_modes

    if "inception" in extras:
        n, k = saved["pred_quat"].shape[:2]
        probs = extras["inception"](saved["pred_quat"].flatten(0, 1)).view(n, k, -1)
        score = M.ConditionalInceptionScore()
        score.update(probs.double())
        result["inception_score"] = mean_std(score.compute())
    else:
        result["inception_score"] = None
        notes.setdefault("inception_score", "not computed (inception=false)")
    if "quality" in extras:
        result["quality"], quality_notes = extras["quality"](conditions)
        notes.update(quality_notes)
    else:
        result["quality"] = None
        notes.setdefault("quality", "not computed (quality=false)")

    if datamodule.dataset == "synthetic":
        result["euler_error"] = None
        notes["euler_error"] = "the standard Euler windows exist on Human3.6M and CMU only"
    else:
        euler, euler_samples = _euler(predictor, datamodule, t, options)
        result["euler_error"] = euler
        samples.update(euler_samples)
    result["notes"] = notes
    return result, samples


def _latent_metrics(predictor: Predictor, conditions: Conditions, options: EvaluationOptions, notes: dict) -> dict:
    states = predictor.initial_states(conditions.obs_quat, options.k)
    norms = predictor.noise_weight_norms()
    out: dict[str, Any] = {"latent_diversity": None, "noise_weight_ratio": None}
    if states is None:
        notes["latent_diversity"] = f"{predictor.name} has no decoder initial state"
    else:
        latent = M.LatentDiversity()
        latent.update(states.double())
        out["latent_diversity"] = mean_std(latent.compute())
    if norms is None:
        notes["noise_weight_ratio"] = f"{predictor.name} has no weights"
    else:
        out["noise_weight_ratio"] = float(norms["ratio"])
        out["noise_weight_norms"] = {key: float(value) for key, value in norms.items()}
    return out


def _elbo(predictor: Predictor, conditions: Conditions, notes: dict, extras: dict) -> dict:
    """Test ELBO and KL, Tr KL, and which of them the scheme's KL makes N/A or not comparable (SPEC 5).

    `cell_status` names the columns that have no number for a reason of the scheme, not of the
    run: "N/A" (no posterior, hence no KL: Barsoum's, the deterministic GRU) and "not
    comparable" (Walker's sum of per-step KLs, whose values are kept under `*_per_step_sum`).
    """
    out: dict[str, Any] = {"elbo": None, "kl_test": None, "kl_train": None, "cell_status": {}}
    out["kl_train_log_last_epoch"] = extras.get("kl_train_log")
    if extras.get("training_kl") is None:
        notes["kl_train"] = f"{predictor.name} was not trained"
        kl_train = None
    else:
        kl_train, notes["kl_train"] = extras["training_kl"]()
    metric = M.ELBO()
    for start in range(0, len(conditions.pool_obs_quat), 256):
        terms = predictor.elbo_terms(
            conditions.pool_obs_quat[start : start + 256], conditions.pool_gt_quat[start : start + 256]
        )
        if terms is None:
            notes["elbo"] = notes["kl_test"] = f"{predictor.name} has no posterior reconstruction"
            return out
        metric.update(terms[0].double(), terms[1].double())
    summary = metric.compute()
    elbo, kl, reconstruction = (scalar(summary[key]) for key in ("elbo", "kl", "reconstruction"))
    windows = len(conditions.pool_obs_quat)
    out["reconstruction_test"] = reconstruction
    notes["elbo"] = f"posterior reconstruction + KL per test window, over all {windows} test windows"
    if predictor.kl_kind == "none":
        out["elbo"] = elbo  # the reconstruction alone: there is no KL to add
        reason = (
            f"N/A: {predictor.name} has no posterior, hence no KL term (it trains on the reconstruction losses only)"
        )
        for key in ("kl_test", "kl_train"):
            out["cell_status"][key], notes[key] = "N/A", reason
        notes["elbo"] = f"posterior reconstruction per test window (no KL), over all {windows} test windows"
    elif predictor.kl_kind == "per_step":
        steps = conditions.gt_quat.shape[1]
        out.update(elbo_per_step_sum=elbo, kl_test_per_step_sum=kl, kl_train_per_step_sum=kl_train)
        size = getattr(predictor, "step_latent_size", None)
        why = (
            f"not comparable: the KL of {predictor.name} is a sum over the {steps} decoder steps of per-step latents "
            f"(of size {size}) whose posterior reads each step's true next pose, not one latent's"
        )
        per_step = {"elbo": elbo, "kl_test": kl, "kl_train": kl_train}
        for key, value in per_step.items():
            out["cell_status"][key] = "not comparable"
            shown_value = "n/a" if value is None else f"{value:.4g}"
            if key == "elbo":
                notes[key] = f"{why}; its sum over the steps is {shown_value} (`elbo_per_step_sum`)"
            else:
                mean = "n/a" if value is None else f"{value / steps:.4g}"
                notes[key] = f"{why}; {shown_value} summed over the steps, {mean} per step (`{key}_per_step_sum`)"
    else:
        out.update(elbo=elbo, kl_test=kl, kl_train=kl_train)
    return out


def training_kl(
    network: MotionNetwork, datamodule: MotionDataModule, n_windows: int, seed: int, batch: int = 256
) -> tuple[float | None, str]:
    """Tr KL (SPEC 5): the evaluated network's KL without the annealing weight, averaged over
    `n_windows` training windows drawn with `seed`, fully autoregressive (p_tf = 0, as at the
    end of training), in batches of `batch` (Mix-and-Match draws one index set per batch, as in
    training). The draws (z, the index sets) come from `seed` too, in a stream of their own, so the
    other metrics' draws are as without it."""
    datamodule.setup("fit")
    train_set = datamodule.train_set
    assert train_set is not None, "setup('fit') builds the training windows"
    picks = torch.randint(len(train_set), (n_windows,), generator=torch.Generator().manual_seed(seed))
    kls = []
    with torch.random.fork_rng(devices=[]), torch.no_grad():
        torch.manual_seed(seed)
        for start in range(0, n_windows, batch):
            items = [train_set[int(i)] for i in picks[start : start + batch]]
            observed = torch.stack([item["observed"] for item in items])
            future = torch.stack([item["future"] for item in items])
            kls.append(network(observed, future, p_tf=0.0)[1].double())
    value = float(torch.cat(kls).mean())
    note = (
        f"KL without the annealing weight on {n_windows} training windows drawn with seed {seed}, "
        "measured on the evaluated checkpoint (p_tf = 0)"
    )
    return value, note


def _decomposition(
    predictor: Predictor, conditions: Conditions, horizon: int, options: EvaluationOptions, notes: dict
) -> dict:
    out: dict[str, Any] = {"diversity_z_only": None, "diversity_index_only": None}
    if not predictor.samples_index_sets:
        notes["diversity_z_only"] = notes["diversity_index_only"] = f"{predictor.name} samples no index sets"
        return out
    for key, share in (("diversity_z_only", "share_indices"), ("diversity_index_only", "share_noise")):
        pred = sample_in_chunks(predictor, conditions.obs_quat, options.k, horizon, options.chunk, key, **{share: True})
        metric = M.Diversity()
        metric.update(pred.double())
        out[key] = scalar(metric.compute())
    return out


def _euler(predictor: Predictor, datamodule: MotionDataModule, t: int, options: EvaluationOptions) -> tuple[dict, dict]:
    """Best-of-K Euler error (S-MSE) on the standard windows, per action and horizon (ms)."""
    release = datamodule.load_release()
    errors: dict[str, dict[str, float]] = {}
    arrays: dict[str, list] = {
        key: []
        for key in ("euler_action", "euler_window_id", "euler_gt_expmap", "euler_pred_expmap", "euler_reference")
    }
    for action, windows in tqdm(standard_windows(release).items(), desc="euler windows", unit="action", leave=False):
        observed, future, reference = euler_window_arrays(release, windows, EULER_FRAMES)
        obs_quat = release_rows_to_quat(observed[:, -t:])  # the model sees the last t of the 50
        pred = sample_in_chunks(predictor, obs_quat, options.euler_k, EULER_FRAMES, options.chunk, action)
        pred_rows = quat_to_release(pred.double()).float().numpy()  # (W, K, 25, D)
        gt_rows, reference = future.astype(np.float32), reference.astype(np.float32)
        metric = M.EulerAngleError(EULER_FRAMES)
        metric.update(torch.from_numpy(pred_rows), torch.from_numpy(gt_rows), torch.from_numpy(reference))
        per_frame = metric.compute()
        errors[action] = {str(ms): float(per_frame[f]) for ms, f in zip(EULER_HORIZONS_MS, EULER_HORIZON_FRAMES)}
        arrays["euler_action"] += [action] * len(windows)
        arrays["euler_window_id"] += [w.identifier for w in windows]
        arrays["euler_gt_expmap"].append(gt_rows)
        arrays["euler_pred_expmap"].append(pred_rows)
        arrays["euler_reference"].append(reference)
    samples = {"euler_action": np.array(arrays["euler_action"]), "euler_window_id": np.array(arrays["euler_window_id"])}
    for key in ("euler_gt_expmap", "euler_pred_expmap"):
        samples[key] = np.concatenate(arrays[key])
    # The reference has 25 frames on Human3.6M and 75 on CMU: stack per dataset.
    samples["euler_reference"] = np.concatenate(arrays["euler_reference"])
    return errors, samples
