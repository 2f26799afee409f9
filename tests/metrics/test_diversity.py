"""Diversity, APD and latent diversity on samples at distances worked out by hand (SPEC 5)."""

from __future__ import annotations

import pytest
import torch

from stochmotion.metrics.common import mean_pairwise_distance, position_layout
from stochmotion.metrics.diversity import APD, Diversity, LatentDiversity
from stochmotion.skeleton import H36M_POSITION_JOINTS

f64 = torch.float64


def test_mean_pairwise_distance_of_three_points_on_a_line():
    # Points 0, 1, 3: distances 1, 3, 2. Per sample the mean distance to the other two is
    # 2, 1.5 and 2.5; their mean is 2 (= 2 * (1 + 3 + 2) / 6 over ordered pairs).
    x = torch.tensor([[[0.0], [1.0], [3.0]]], dtype=f64)  # (B=1, K=3, D=1)
    torch.testing.assert_close(mean_pairwise_distance(x), torch.tensor([2.0], dtype=f64))
    torch.testing.assert_close(mean_pairwise_distance(x[:, :1]), torch.tensor([0.0], dtype=f64))


def test_diversity_is_the_mean_over_conditions_in_quaternion_space():
    pred = torch.zeros(2, 3, 2, 1, 4, dtype=f64)  # (B=2, K=3, T=2, J=1, 4)
    pred[0, :, 0, 0, 1] = torch.tensor([0.0, 1.0, 3.0])  # condition 0: points 0, 1, 3 -> 2
    pred[1] = 0.5  # condition 1: three identical samples -> 0
    metric = Diversity()
    metric.update(pred)
    torch.testing.assert_close(metric.compute(), torch.tensor(1.0, dtype=f64))

    deterministic = Diversity()
    deterministic.update(pred[:, :1])  # K = 1
    assert deterministic.compute() == 0


def skeleton_samples(relative: list[tuple[float, float, float]]) -> torch.Tensor:
    """(B=1, K, T=2, 32, 3) poses: every joint at the root except joint 12, at root + relative[k].

    Each sample sits at its own root position and moves a joint outside the 17-joint layout
    (joint 4, a toe) far away; root-relative APD must see neither.
    """
    k = len(relative)
    pos = torch.zeros(1, k, 2, 32, 3, dtype=f64)
    pos += torch.arange(k, dtype=f64).view(1, k, 1, 1, 1) * torch.tensor([10.0, 5.0, -2.0], dtype=f64)
    pos[0, :, 0, 12] += torch.tensor(relative, dtype=f64)
    pos[0, :, :, 4] += 100.0 * torch.arange(1, k + 1, dtype=f64).view(k, 1, 1)
    return pos


def test_apd_uses_root_relative_positions_of_the_17_joint_layout():
    # Joint 12 at (0,0,0), (3,0,0), (0,4,0) relative to the root: distances 3, 4, 5 -> APD 4.
    pos = skeleton_samples([(0.0, 0.0, 0.0), (3.0, 0.0, 0.0), (0.0, 4.0, 0.0)])
    metric = APD()
    metric.update(pos)
    torch.testing.assert_close(metric.compute(), torch.tensor(4.0, dtype=f64))

    already_selected = APD()  # J == len(joints): taken as the layout itself
    already_selected.update(pos[..., list(H36M_POSITION_JOINTS), :])
    torch.testing.assert_close(already_selected.compute(), torch.tensor(4.0, dtype=f64))

    all_joints = APD(joints=range(32))  # the CMU-style choice: every joint but the root
    all_joints.update(pos)
    assert all_joints.compute() > 100  # now the toe counts


def test_position_layout_drops_the_root_and_checks_the_joint_count():
    pos = torch.randn(2, 32, 3, dtype=f64)
    layout = position_layout(pos)
    assert layout.shape == (2, 16, 3)
    torch.testing.assert_close(layout[:, 0], pos[:, 1] - pos[:, 0])
    with pytest.raises(AssertionError, match="neither the selected layout"):
        position_layout(torch.zeros(2, 20, 3))


def test_latent_diversity_reports_mean_and_population_std():
    h = torch.tensor(
        [
            [[0.0, 0.0], [3.0, 0.0], [0.0, 4.0]],  # distances 3, 4, 5 -> 4
            [[0.0, 0.0], [1.0, 0.0], [3.0, 0.0]],  # distances 1, 3, 2 -> 2
        ],
        dtype=f64,
    )  # (B=2, K=3, L=2)
    metric = LatentDiversity()
    metric.update(h)
    result = metric.compute()
    torch.testing.assert_close(result["mean"], torch.tensor(3.0, dtype=f64))
    torch.testing.assert_close(result["std"], torch.tensor(1.0, dtype=f64))


def test_shapes_are_checked():
    with pytest.raises(AssertionError, match=r"\(B, K, T, J, 4\)"):
        Diversity().update(torch.zeros(2, 3, 4, 5, 3))
    with pytest.raises(AssertionError, match=r"\(B, K, T, J, 3\)"):
        APD().update(torch.zeros(2, 4, 32, 3))
