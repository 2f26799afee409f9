"""Noise-weight ratio from weight tensors with known Frobenius norms (SPEC 5)."""

from __future__ import annotations

import math

import torch

from stochmotion.metrics.noise_weights import noise_weight_ratio


def test_norms_are_taken_over_all_tensors_together():
    # noise: [3] and [4] together have norm 5; condition: a matrix holding 6 and 8, norm 10.
    result = noise_weight_ratio([torch.tensor([3.0]), torch.tensor([[4.0]])], [torch.tensor([[0.0, 6.0], [8.0, 0.0]])])
    assert result == {"noise_norm": 5.0, "condition_norm": 10.0, "ratio": 0.5}


def test_ratio_is_infinite_when_the_condition_weights_vanish():
    assert math.isinf(noise_weight_ratio([torch.ones(2)], [torch.zeros(2)])["ratio"])
