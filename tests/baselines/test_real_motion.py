"""The real-motion reference (baseline=real_motion): each condition's true future, found in the test sequences."""

from __future__ import annotations

import pytest
import torch

from stochmotion.baselines.real_motion import RealMotion
from stochmotion.data.datamodule import MotionDataModule, release_rows_to_quat
from stochmotion.data.protocols import euler_window_arrays, standard_windows
from stochmotion.evaluation.conditions import build_conditions


@pytest.mark.parametrize("dataset", ["synthetic", "h36m"])
def test_samples_are_the_true_futures_of_the_conditions(dataset, release_module):
    module = (
        release_module
        if dataset == "h36m"
        else MotionDataModule(dataset="synthetic", synthetic={"n_train": 20, "n_val": 5, "n_test": 12})
    )
    conditions = build_conditions(module, n_conditions=8, stride=7)
    samples = RealMotion(module).sample(conditions.obs_quat, 3, conditions.gt_quat.shape[1])
    assert samples.shape == (len(conditions.obs_quat), 3, *conditions.gt_quat.shape[1:])
    assert all(torch.equal(samples[:, k], conditions.gt_quat) for k in range(3))


def test_conditions_cut_from_another_start_are_found_in_their_own_sign(release_module):
    """The standard Euler windows are sign-continuous from their own first frame, not the sequence's."""
    release = release_module.load_release()
    windows = standard_windows(release)["walking"]
    observed, future, _ = euler_window_arrays(release, windows, 25)
    obs_quat = release_rows_to_quat(observed[:, -16:])
    obs_quat[:, :, 3] *= -1  # another sign for a whole joint
    predicted = RealMotion(release_module).sample(obs_quat, 1, 25)[:, 0]  # (W, 25, J, 4)
    truth = release_rows_to_quat(future)
    assert torch.allclose((predicted * truth).sum(-1).abs(), torch.ones(()), atol=1e-6)  # same rotations
    assert ((predicted[:, 0] * obs_quat[:, -1]).sum(-1) > 0).all()  # continuous with the condition


def test_a_condition_outside_the_test_sequences_or_too_long_a_future_is_an_error(release_module):
    conditions = build_conditions(release_module, n_conditions=2, stride=7)
    method = RealMotion(release_module)
    moved = conditions.obs_quat.clone()
    moved[0, :, 5] = torch.nn.functional.normalize(moved[0, :, 5] + 0.05, dim=-1)
    with pytest.raises(ValueError, match="not a window of the test sequences"):
        method.sample(moved, 1, 30)
    with pytest.raises(ValueError, match="frames after it in its test sequence"):
        method.sample(conditions.obs_quat, 1, 10_000)
