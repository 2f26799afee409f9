"""Mode coverage and mode-frequency divergences on hand-counted labels (SPEC 2.5, 5)."""

from __future__ import annotations

import math

import numpy as np
import pytest
import torch

from stochmotion.data.synthetic import MODES, generate
from stochmotion.metrics.synthetic_modes import ModeCoverage, mode_labels

f64 = torch.float64


def test_coverage_and_divergences():
    metric = ModeCoverage(probabilities=[0.5, 0.5, 0.0])
    metric.update(torch.tensor([[0, 0, 1, 1], [0, 0, 0, 2]]))
    result = metric.compute()
    # Condition 0 reaches both true modes, condition 1 only mode 0 (mode 2 has p = 0).
    torch.testing.assert_close(result["coverage"], torch.tensor(0.75, dtype=f64))
    # Pooled counts 5, 2, 1 of 8.
    q = torch.tensor([5 / 8, 2 / 8, 1 / 8], dtype=f64)
    torch.testing.assert_close(result["frequencies"], q)
    torch.testing.assert_close(result["total_variation"], torch.tensor(0.25, dtype=f64))  # (1 + 2 + 1) / 16
    kl = 0.5 * math.log(0.5 / (5 / 8)) + 0.5 * math.log(0.5 / (2 / 8))
    torch.testing.assert_close(result["kl"], torch.tensor(kl, dtype=f64), atol=1e-5, rtol=0)
    m = [9 / 16, 6 / 16, 1 / 16]
    js = 0.5 * (0.5 * math.log(0.5 / m[0]) + 0.5 * math.log(0.5 / m[1])) + 0.5 * sum(
        qi * math.log(qi / mi) for qi, mi in zip(q.tolist(), m)
    )
    torch.testing.assert_close(result["jensen_shannon"], torch.tensor(js, dtype=f64))


def test_a_missed_mode_gives_a_large_but_finite_kl():
    metric = ModeCoverage(probabilities=[0.5, 0.5])
    metric.update(torch.zeros(3, 4, dtype=torch.long))
    result = metric.compute()
    assert result["coverage"] == 0.5 and result["total_variation"] == 0.5
    # q = (1, 0) smoothed to (1, 1e-6): KL = 0.5 log 0.5 + 0.5 log(0.5 / 1e-6) = 0.5 log(2.5e5)
    torch.testing.assert_close(result["kl"], torch.tensor(0.5 * math.log(2.5e5), dtype=f64), atol=1e-5, rtol=0)
    # m = (0.75, 0.25): KL(p || m) = 0.5 log(4/3), KL(q || m) = log(4/3); JS = 0.75 log(4/3)
    torch.testing.assert_close(result["jensen_shannon"], torch.tensor(0.75 * math.log(4 / 3), dtype=f64))


def test_default_probabilities_are_the_synthetic_modes():
    metric = ModeCoverage()
    assert metric.probabilities.tolist() == [mode.probability for mode in MODES]
    with pytest.raises(AssertionError, match="sum to 1"):
        ModeCoverage(probabilities=[0.5, 0.6])
    with pytest.raises(AssertionError, match="must lie in"):
        metric.update(torch.tensor([[len(MODES)]]))


def test_mode_labels_recover_the_drawn_modes():
    data = generate(6, n_observed=4, n_predicted=20, seed=3)
    templates = data.mode_templates(np.arange(6))  # (6, M, T, 99)
    labels = mode_labels(torch.from_numpy(data.future[:, None]), templates)  # (6, 1)
    assert labels[:, 0].tolist() == data.modes.tolist()
    noise_free = mode_labels(templates, templates)  # each template is its own nearest
    assert noise_free.tolist() == [list(range(len(MODES)))] * 6
