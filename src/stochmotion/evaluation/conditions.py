"""The evaluation conditions of a dataset's test split (SPEC 4.3), and the test futures MMADE compares against.

On real data the N conditions are evenly spread over a sweep of the test sequences every
`stride` frames; on the synthetic data they are the first N test sequences, with the
noise-free continuations of every mode (`stochmotion.data.synthetic`).
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np
import torch

from stochmotion.data.datamodule import MotionDataModule, spread_indices
from stochmotion.data.protocols import sweep_windows
from stochmotion.evaluators.windows import evaluation_sequences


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
