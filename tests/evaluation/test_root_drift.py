"""The root-drift diagnostic's pieces (stochmotion.evaluation.root_drift)."""

from __future__ import annotations

import math

import torch

from stochmotion import geometry as g
from stochmotion.evaluation.root_drift import IDENTITY, best_of_k_ade, increment_angle


def test_the_increment_angle_is_the_rotation_s_angle_whatever_the_quaternion_s_sign():
    axis = torch.tensor([[0.0, 0.3, 0.0], [0.2, 0.0, 0.1]], dtype=torch.float64)
    quaternions = g.expmap_to_quat(axis)
    expected = torch.linalg.vector_norm(axis, dim=-1)
    torch.testing.assert_close(increment_angle(quaternions), expected)
    torch.testing.assert_close(increment_angle(-quaternions), expected)
    assert float(increment_angle(torch.tensor(IDENTITY))) == 0.0


def test_best_of_k_ade_takes_the_closest_sample_s_mean_distance_of_the_48_vectors():
    truth = torch.zeros(1, 4, 16, 3, dtype=torch.float64)
    pred = torch.zeros(1, 3, 4, 16, 3, dtype=torch.float64)
    pred[0, 0] += 1.0  # every value 1: distance sqrt(48) a frame
    pred[0, 1, :, 0, 0] = 0.5  # one value 0.5: distance 0.5 a frame
    pred[0, 2, :2] += 2.0
    assert math.isclose(float(best_of_k_ade(pred, truth)[0]), 0.5)
    assert math.isclose(float(best_of_k_ade(pred[:, :1], truth)[0]), math.sqrt(48))
