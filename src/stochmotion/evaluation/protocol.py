"""Evaluation: sample a method on a dataset's test conditions, compute SPEC 5's metrics, save everything (SPEC 4, 6).

Two entries, one schema:

    python evaluate.py run_dir=RUN                         # a trained run -> RUN/eval/
    python evaluate.py baseline=zero_velocity data=h36m    # an untrained baseline -> the Hydra run dir

Both write ``metrics.json`` and ``samples.npz``. The samples hold every array the
sample-based metrics are computed from, in float32, and the metrics are computed
from exactly those arrays, so any number can be recomputed from the file:

- N conditions (``n_conditions``): on real data evenly spread over a sweep of
  the test sequences every ``stride`` frames (SPEC 4.3); on the synthetic data
  the first N test sequences. ``obs_quat`` (N, t, J, 4), ``gt_quat``
  (N, T, J, 4), ``pred_quat`` (N, K, T, J, 4) and the matching ``*_pos``
  (metres, forward kinematics on the dataset's full skeleton, root at the
  origin), ``window_id`` (N,) and ``action`` (N,).
- The standard Euler windows (SPEC 4.1 / 4.2, real data only): ``euler_action``
  (W,), ``euler_window_id`` (W,), ``euler_gt_expmap`` (W, 25, D),
  ``euler_pred_expmap`` (W, K_euler, 25, D) un-normalised in the release's D
  columns, and ``euler_reference`` (W, T_ref, D), the ground-truth frames whose
  std selects the evaluated columns.

Metrics that do not apply to a method are null with the reason in ``notes``.
"""

from __future__ import annotations

import json
import logging
from collections.abc import Mapping, Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, cast

import numpy as np
import torch
from hydra.core.hydra_config import HydraConfig
from hydra.utils import instantiate
from omegaconf import DictConfig, OmegaConf
from tqdm.auto import tqdm

from stochmotion import metrics as M
from stochmotion import resolvers  # noqa: F401  (conf/'s resolvers; Hydra's plugin scan registers them too)
from stochmotion.data.datamodule import MotionDataModule, release_rows_to_quat, spread_indices
from stochmotion.data.protocols import (
    EULER_HORIZON_FRAMES,
    EULER_HORIZONS_MS,
    euler_window_arrays,
    standard_windows,
    sweep_windows,
)
from stochmotion.data.synthetic import MODES, nearest_mode
from stochmotion.evaluators.inputs import evaluator_input
from stochmotion.evaluators.windows import evaluation_sequences, quality_split
from stochmotion.files import atomic_path, write_text_atomically
from stochmotion.geometry import quat_to_release
from stochmotion.methods import strip_report
from stochmotion.scales import with_eval_options
from stochmotion.skeleton import H36M_POSITION_JOINTS, Skeleton, in_frame_chunks

log = logging.getLogger(__name__)

EULER_FRAMES = max(EULER_HORIZON_FRAMES) + 1  # 25 predicted frames, up to 1000 ms


# ----------------------------------------------------------------------------- methods


class Method:
    """What evaluation needs of a method; optional abilities return None when absent."""

    name: str = "method"
    samples_index_sets: bool = False
    kl_kind: str = "none"  # what its KL is (`stochmotion.conditioning.Conditioning.kl_kind`)

    def sample(self, observed: torch.Tensor, k: int, steps: int, **options) -> torch.Tensor:
        """(B, t, J, 4) -> (B, K, T, J, 4) unit quaternions."""
        raise NotImplementedError

    def initial_states(self, observed: torch.Tensor, k: int) -> torch.Tensor | None:
        return None

    def elbo_terms(self, observed: torch.Tensor, future: torch.Tensor) -> tuple[torch.Tensor, torch.Tensor] | None:
        return None

    def noise_weight_norms(self) -> dict | None:
        return None

    def parameter_counts(self) -> dict | None:
        return None


class BaselineMethod(Method):
    """An untrained baseline with `sample(observed, k, n_predicted)` (e.g. zero velocity)."""

    def __init__(self, baseline):
        self.baseline = baseline
        self.name = baseline.name

    def sample(self, observed, k, steps, **options):
        return self.baseline.sample(observed, k, steps)


class TrainedMethod(Method):
    """A trained `stochmotion.model.Backbone`."""

    checkpoint: Path | None = None  # the file it was loaded from, where known (`load_run`)

    def __init__(self, model, name: str):
        self.model = model.eval()
        self.name = name
        self.samples_index_sets = model.conditioning.samples_index_sets
        self.kl_kind = model.conditioning.kl_kind
        self.step_latent_size = model.conditioning.step_input_size  # per-step schemes' latent size

    def sample(self, observed, k, steps, **options):
        return self.model.sample(observed, k, steps, **options).quaternions

    def initial_states(self, observed, k):
        return self.model.initial_states(observed, k)

    @torch.no_grad()
    def elbo_terms(self, observed, future):
        predicted, kl = self.model(observed, future, p_tf=0.0)
        terms = self.model.sequence_losses(predicted, future)
        return self.model.hparams.rot_weight * terms["rot"] + self.model.hparams.skl_weight * terms["skl"], kl

    def noise_weight_norms(self):
        return self.model.noise_weight_norms()

    def parameter_counts(self):
        return self.model.parameter_counts()


# -------------------------------------------------------------------------- conditions


@dataclass
class Conditions:
    """The N evaluation conditions and the pool of test futures MMADE compares against."""

    window_id: np.ndarray  # (N,) str
    action: np.ndarray  # (N,) int64 index into `actions`
    actions: tuple[str, ...]
    obs_quat: torch.Tensor  # (N, t, J, 4)
    gt_quat: torch.Tensor  # (N, T, J, 4)
    pool_obs_quat: torch.Tensor  # (P, t, J, 4) every test window of the sweep
    pool_gt_quat: torch.Tensor  # (P, T, J, 4)
    pool_index: np.ndarray  # (N,) row of each condition in the pool
    sequences: dict[str, torch.Tensor] = field(default_factory=dict)  # every test sequence, (F, J, 4)
    templates: np.ndarray | None = None  # synthetic: (N, M, T, 99) noise-free mode continuations
    true_modes: np.ndarray | None = None  # synthetic: (N,)
    notes: dict = field(default_factory=dict)


def build_conditions(datamodule: MotionDataModule, n_conditions: int, stride: int) -> Conditions:
    t, horizon = datamodule.n_observed, datamodule.n_predicted
    sequences = evaluation_sequences(datamodule)
    if datamodule.dataset == "synthetic":
        test = datamodule.synthetic_test
        assert test is not None, "evaluation_sequences sets the synthetic data up"
        quat = torch.stack(list(sequences.values()))  # (P, t + T, J, 4)
        n = min(n_conditions, len(quat))
        return Conditions(
            window_id=np.array([f"synthetic/test/{i}" for i in range(n)]),
            action=np.zeros(n, dtype=np.int64),
            actions=datamodule.actions,
            obs_quat=quat[:n, :t],
            gt_quat=quat[:n, t:],
            pool_obs_quat=quat[:, :t],
            pool_gt_quat=quat[:, t:],
            pool_index=np.arange(n),
            sequences=sequences,
            templates=test.mode_templates(np.arange(n)),
            true_modes=test.modes[:n],
        )
    release = datamodule.load_release()
    windows = sweep_windows(release, n_predicted=horizon, stride=stride)
    if not windows:
        raise ValueError(f"{release.name}: no test sequence is long enough for {50 + horizon} frames")
    observed, future = [], []
    for window in windows:
        quat = sequences[window.sequence]
        observed.append(quat[window.future_start - t : window.future_start])
        future.append(quat[window.future_start : window.future_start + horizon])
    pick = spread_indices(len(windows), n_conditions)
    action_index = {name: i for i, name in enumerate(release.actions)}
    return Conditions(
        window_id=np.array([windows[i].identifier for i in pick]),
        action=np.array([action_index[windows[i].action] for i in pick], dtype=np.int64),
        actions=release.actions,
        obs_quat=torch.stack([observed[i] for i in pick]),
        gt_quat=torch.stack([future[i] for i in pick]),
        pool_obs_quat=torch.stack(observed),
        pool_gt_quat=torch.stack(future),
        pool_index=pick,
        sequences=sequences,
    )


# ----------------------------------------------------------------------------- helpers


def sample_in_chunks(
    method: Method, observed: torch.Tensor, k: int, steps: int, chunk: int, desc: str, **options
) -> torch.Tensor:
    """Batched sampling over conditions (all K samples of a condition at once), with a progress bar."""
    parts = []
    for start in tqdm(range(0, len(observed), chunk), desc=desc, unit="batch", leave=False):
        parts.append(method.sample(observed[start : start + chunk], k, steps, **options).float())
    return torch.cat(parts)


def positions(skeleton: Skeleton, quat: torch.Tensor, chunk: int = 4096) -> torch.Tensor:
    """Forward kinematics (root at the origin) in chunks of frames: (..., J, 4) -> (..., J, 3) float32."""
    return in_frame_chunks(skeleton.forward_kinematics, quat, chunk)


def position_joints(dataset: str, skeleton: Skeleton) -> tuple[int, ...]:
    """Joints of the position metrics: H36M's 17-joint layout, or all joints on CMU (root 0 dropped)."""
    return H36M_POSITION_JOINTS if dataset in ("h36m", "synthetic") else tuple(range(skeleton.n_joints))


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
    method: Method,
    datamodule: MotionDataModule,
    options: EvaluationOptions,
    extras: dict | None = None,
) -> tuple[dict, dict]:
    """(metrics, samples) for `method` on `datamodule`'s test conditions; see the module docstring.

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

    pred_quat = sample_in_chunks(method, conditions.obs_quat, options.k, horizon, options.chunk, "sampling")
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
        "method": method.name,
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

    result.update(_latent_metrics(method, conditions, options, notes))
    counts = method.parameter_counts()
    result["parameters_sampling"] = None if counts is None else counts["sampling"]
    result["parameters_total"] = None if counts is None else counts["total"]
    if counts is None:
        notes["parameters_sampling"] = f"{method.name} has no parameters"
    result.update(_elbo(method, conditions, notes, extras))
    result.update(_decomposition(method, conditions, horizon, options, notes))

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
        euler, euler_samples = _euler(method, datamodule, t, options)
        result["euler_error"] = euler
        samples.update(euler_samples)
    result["notes"] = notes
    return result, samples


def _latent_metrics(method: Method, conditions: Conditions, options: EvaluationOptions, notes: dict) -> dict:
    states = method.initial_states(conditions.obs_quat, options.k)
    norms = method.noise_weight_norms()
    out: dict[str, Any] = {"latent_diversity": None, "noise_weight_ratio": None}
    if states is None:
        notes["latent_diversity"] = f"{method.name} has no decoder initial state"
    else:
        latent = M.LatentDiversity()
        latent.update(states.double())
        out["latent_diversity"] = mean_std(latent.compute())
    if norms is None:
        notes["noise_weight_ratio"] = f"{method.name} has no weights"
    else:
        out["noise_weight_ratio"] = float(norms["ratio"])
        out["noise_weight_norms"] = {key: float(value) for key, value in norms.items()}
    return out


def _elbo(method: Method, conditions: Conditions, notes: dict, extras: dict) -> dict:
    """Test ELBO and KL, Tr KL, and which of them the scheme's KL makes N/A or not comparable (SPEC 5).

    `cell_status` names the columns that have no number for a reason of the scheme, not of the
    run: "N/A" (no posterior, hence no KL: Barsoum's, the deterministic GRU) and "not
    comparable" (Walker's sum of per-step KLs, whose values are kept under `*_per_step_sum`).
    """
    out: dict[str, Any] = {"elbo": None, "kl_test": None, "kl_train": None, "cell_status": {}}
    out["kl_train_log_last_epoch"] = extras.get("kl_train_log")
    if extras.get("training_kl") is None:
        notes["kl_train"] = f"{method.name} was not trained"
        kl_train = None
    else:
        kl_train, notes["kl_train"] = extras["training_kl"]()
    metric = M.ELBO()
    for start in range(0, len(conditions.pool_obs_quat), 256):
        terms = method.elbo_terms(
            conditions.pool_obs_quat[start : start + 256], conditions.pool_gt_quat[start : start + 256]
        )
        if terms is None:
            notes["elbo"] = notes["kl_test"] = f"{method.name} has no posterior reconstruction"
            return out
        metric.update(terms[0].double(), terms[1].double())
    summary = metric.compute()
    elbo, kl, reconstruction = (scalar(summary[key]) for key in ("elbo", "kl", "reconstruction"))
    windows = len(conditions.pool_obs_quat)
    out["reconstruction_test"] = reconstruction
    notes["elbo"] = f"posterior reconstruction + KL per test window, over all {windows} test windows"
    if method.kl_kind == "none":
        out["elbo"] = elbo  # the reconstruction alone: there is no KL to add
        reason = f"N/A: {method.name} has no posterior, hence no KL term (it trains on the reconstruction losses only)"
        for key in ("kl_test", "kl_train"):
            out["cell_status"][key], notes[key] = "N/A", reason
        notes["elbo"] = f"posterior reconstruction per test window (no KL), over all {windows} test windows"
    elif method.kl_kind == "per_step":
        steps = conditions.gt_quat.shape[1]
        out.update(elbo_per_step_sum=elbo, kl_test_per_step_sum=kl, kl_train_per_step_sum=kl_train)
        size = getattr(method, "step_latent_size", None)
        why = (
            f"not comparable: the KL of {method.name} is a sum over the {steps} decoder steps of per-step latents "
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
    model, datamodule: MotionDataModule, n_windows: int, seed: int, batch: int = 256
) -> tuple[float | None, str]:
    """Tr KL (SPEC 5): the evaluated model's KL without the annealing weight, averaged over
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
            kls.append(model(observed, future, p_tf=0.0)[1].double())
    value = float(torch.cat(kls).mean())
    note = (
        f"KL without the annealing weight on {n_windows} training windows drawn with seed {seed}, "
        "measured on the evaluated checkpoint (p_tf = 0)"
    )
    return value, note


def _decomposition(
    method: Method, conditions: Conditions, horizon: int, options: EvaluationOptions, notes: dict
) -> dict:
    out: dict[str, Any] = {"diversity_z_only": None, "diversity_index_only": None}
    if not method.samples_index_sets:
        notes["diversity_z_only"] = notes["diversity_index_only"] = f"{method.name} samples no index sets"
        return out
    for key, share in (("diversity_z_only", "share_indices"), ("diversity_index_only", "share_noise")):
        pred = sample_in_chunks(method, conditions.obs_quat, options.k, horizon, options.chunk, key, **{share: True})
        metric = M.Diversity()
        metric.update(pred.double())
        out[key] = scalar(metric.compute())
    return out


def _euler(method: Method, datamodule: MotionDataModule, t: int, options: EvaluationOptions) -> tuple[dict, dict]:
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
        pred = sample_in_chunks(method, obs_quat, options.euler_k, EULER_FRAMES, options.chunk, action)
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


# ---------------------------------------------------------------------------- entries


def evaluate(cfg: DictConfig, command_line: Sequence[str] = (), conf: Path | None = None) -> dict:
    """Entry of evaluate.py: a training run (`run_dir=`) or an untrained baseline (`baseline=`).

    The options of `cfg` that `command_line` (its overrides) does not set come from the `eval:`
    block of the run's config.yaml, or of the experiment `scale=` names (`stochmotion.scales`);
    `conf`: the folder of evaluate.yaml (default: the checkout's conf/).
    """
    cfg = with_eval_options(cfg, command_line, conf)
    options = EvaluationOptions(**{key: cfg[key] for key in EvaluationOptions.__dataclass_fields__ if key in cfg})
    if cfg.get("run_dir"):
        run_dir = Path(cfg.run_dir).resolve()
        output_dir = run_dir / "eval"
        refuse_overwrite(output_dir, cfg.get("overwrite", False))
        choice = "explicit" if cfg.get("checkpoint") else str(cfg.get("checkpoint_choice", "last"))
        method, datamodule, run_metrics, checkpoints = load_run(
            run_dir, cfg.get("checkpoint"), cfg.get("data_source"), choice
        )
        generators: list[tuple[str, Method]] = [
            (path.stem, TrainedMethod(load_model(path), method.name)) for path in checkpoints
        ]
        model = cast(TrainedMethod, method).model
        extras: dict[str, Any] = {
            "kl_train_log": run_metrics.get("kl_train_final"),
            "training_kl": lambda: training_kl(model, datamodule, options.tr_kl_windows, options.tr_kl_seed),
        }
        provenance = {"run_dir": str(run_dir), "checkpoint": str(method.checkpoint), "checkpoint_choice": choice}
    elif cfg.get("baseline") is not None:
        output_dir = Path(HydraConfig.get().runtime.output_dir) if HydraConfig.initialized() else Path.cwd()
        refuse_overwrite(output_dir, cfg.get("overwrite", False))
        datamodule = instantiate(cfg.data, _convert_="all")
        method = BaselineMethod(instantiate(strip_report(cfg.baseline)))
        generators, extras, provenance = [(method.name, method)], {}, {}
    else:
        raise ValueError("evaluate.py needs a method: run_dir=RUN (a training run) or baseline=zero_velocity")
    if options.inception:
        sizes = OmegaConf.select(cfg, "evaluators.action")
        extras["inception"] = action_classifier(datamodule, cfg.paths.cache_dir, sizes).predict_proba
    if options.quality:
        extras["quality"] = quality_hook(generators, output_dir / "quality", cfg, datamodule)
    metrics, samples = evaluate_method(method, datamodule, options, extras)
    metrics.update(provenance, config=OmegaConf.to_container(cfg, resolve=True))
    write_outputs(output_dir, metrics, samples)
    return metrics


def load_model(checkpoint: Path):
    """A trained Backbone from a checkpoint, with a clear error for a truncated or foreign file."""
    from stochmotion.model import Backbone

    try:
        return Backbone.load(checkpoint, map_location="cpu").eval()
    except Exception as error:  # torch and Lightning raise many kinds for a bad file
        raise ValueError(
            f"{checkpoint}: not a readable checkpoint of a stochmotion model ({type(error).__name__}: {error})"
        ) from error


CHECKPOINT_CHOICES = ("last", "best")


def load_run(run_dir: Path, checkpoint: str | None, data_source: str | None, choice: str = "last"):
    """(method, datamodule, the run's metrics.json, the checkpoints for Quality) of a training run.

    The evaluated checkpoint: `checkpoint` when given, else by `choice`: "last", the model at the
    end of training (the paper's "at convergence", the default), or "best", the lowest val/elbo.
    Every metric of the evaluation comes from that one checkpoint, looked for in the run directory
    first (a run copied or moved elsewhere evaluates its own file), then where metrics.json says.
    """
    from stochmotion.training.run import CONFIG_FILE, METRICS_FILE, load_run_config, method_name

    if not (run_dir / CONFIG_FILE).is_file():
        raise ValueError(f"run_dir={run_dir} is not a training run: it has no {CONFIG_FILE} (train.py writes one)")
    if not checkpoint and choice not in CHECKPOINT_CHOICES:
        raise ValueError(f"checkpoint_choice={choice!r}; expected one of {CHECKPOINT_CHOICES} (or checkpoint=PATH)")
    run_cfg = load_run_config(run_dir)
    run_metrics = json.loads((run_dir / METRICS_FILE).read_text()) if (run_dir / METRICS_FILE).is_file() else {}
    candidates = (
        [checkpoint]
        if checkpoint
        else [run_dir / "checkpoints" / f"{choice}.ckpt", run_metrics.get(f"{choice}_checkpoint")]
    )
    chosen = next((Path(c) for c in candidates if c and Path(c).is_file()), None)
    if chosen is None:
        other = "best" if choice == "last" else "last"
        raise ValueError(
            f"run_dir={run_dir} has no {'such' if checkpoint else choice} checkpoint (looked for "
            f"{', '.join(str(c) for c in candidates if c)}); "
            + ("check the path" if checkpoint else f"checkpoint_choice={other} evaluates the other one")
        )
    method = TrainedMethod(load_model(chosen), method_name(run_cfg))
    method.checkpoint = chosen
    data = cast(dict, OmegaConf.to_container(run_cfg.data, resolve=True))
    if data_source:
        data["source"] = data_source
    datamodule = instantiate(data, _convert_="all")
    periodic = sorted((run_dir / "checkpoints" / "periodic").glob("*.ckpt"))
    return method, datamodule, run_metrics, periodic + [chosen]


def action_classifier(datamodule: MotionDataModule, cache_dir: str, sizes: Mapping | None = None):
    """The cached (or freshly trained) action classifier of the dataset, for the Inception Score.

    sizes: `ActionClassifierConfig`'s fields (conf/evaluators/<name>.yaml's `action:`; None: its defaults).
    """
    from stochmotion.evaluators.action import ActionClassifierConfig, load_or_train

    datamodule.setup("fit")
    label_source = "mode" if datamodule.dataset == "synthetic" else "action"
    config = ActionClassifierConfig(**plain(sizes))
    return load_or_train(datamodule, cache_dir, config, seed=0, label_source=label_source)


def plain(sizes: Mapping | None) -> dict:
    """A config node (or None) as a plain dict of a classifier config's fields."""
    return cast(dict, OmegaConf.to_container(sizes) if isinstance(sizes, DictConfig) else dict(sizes or {}))


def quality_hook(generators: list[tuple[str, Method]], output_dir: Path, cfg: DictConfig, datamodule: MotionDataModule):
    """Quality = 1 - held-out accuracy of a real-vs-generated classifier (SPEC 5).

    Windows from `quality_windows.quality_split` over the test sequences: `quality_n` real
    futures from one block of every block pair, as many conditions from the other block, none
    sharing a frame with a real-class window. The conditions are dealt out in turn to the
    generators (a run's periodic checkpoints and its evaluated one, or the baseline itself),
    one future each. Whole sequences are held out, each once in one of `quality_folds` folds (at
    most one fold a sequence); both classes are read through the data's `EvaluatorInput`, as the
    action classifier reads them.
    """
    from stochmotion.evaluators.quality import QualityClassifierConfig, train_quality_classifier

    inputs = evaluator_input(datamodule)
    config = QualityClassifierConfig(**plain(OmegaConf.select(cfg, "evaluators.quality")))

    def compute(conditions: Conditions):
        t, horizon = conditions.obs_quat.shape[1], conditions.gt_quat.shape[1]
        lengths = {key: len(sequence) for key, sequence in conditions.sequences.items()}
        seed = int(cfg.get("quality_seed", 0))
        split = quality_split(
            lengths, t, horizon, int(cfg.get("quality_n", 2000)), cfg.get("quality_block_frames"), seed=seed
        )
        n = len(split.real)
        parts = [np.arange(k, n, len(generators)) for k in range(len(generators))]
        observed = split.conditions(conditions.sequences)  # (n, t, J, 4)
        generated = [
            sample_in_chunks(method, observed[part], 1, horizon, 256, f"quality {name}")[:, 0]
            for (name, method), part in zip(generators, parts)
        ]
        groups = split.groups()
        groups = torch.cat((groups[:n], groups[n:][torch.from_numpy(np.concatenate(parts))]))
        _, metadata = train_quality_classifier(
            split.real_futures(conditions.sequences),
            generated,
            seed=seed,
            config=config,
            checkpoint_names=[name for name, _ in generators],
            output_dir=output_dir,
            overwrite=bool(cfg.get("overwrite", False)),
            inputs=inputs,
            groups=groups,
            folds=min(int(cfg.get("quality_folds", 1)), split.n_groups),
        )
        note = (
            f"1 - held-out accuracy of a real-vs-generated GRU classifier on {n} real test futures + {n} "
            f"generated ones from {len(generators)} generator(s), for conditions in test windows sharing no frame "
            f"with the real ones (held out by sequence: {metadata['held_out_split']}); "
            f"classifier and curve in {output_dir}"
        )
        return float(metadata["quality"]), {"quality": note}

    return compute


def refuse_overwrite(output_dir: Path, overwrite: bool) -> None:
    existing = [output_dir / name for name in ("metrics.json", "samples.npz") if (output_dir / name).exists()]
    if existing and not overwrite:
        raise FileExistsError(f"{existing[0]} already exists; choose another output directory or pass overwrite=true")


def write_outputs(output_dir: Path, metrics: dict, samples: dict) -> None:
    """samples.npz then metrics.json, each written atomically."""
    output_dir.mkdir(parents=True, exist_ok=True)
    with atomic_path(output_dir / "samples.npz", suffix=".npz") as temporary:
        np.savez(temporary, **samples)
    write_json(output_dir / "metrics.json", metrics)
    log.info("wrote %s and %s", output_dir / "metrics.json", output_dir / "samples.npz")


def write_json(path: Path, payload: dict) -> Path:
    """Write JSON atomically; values json cannot encode (e.g. paths) are written as strings."""
    return write_text_atomically(path, json.dumps(payload, indent=1, default=str))
