"""The Fréchet distance (FID): against a numpy / scipy reference, its exact cases, merging, errors."""

from __future__ import annotations

import copy

import numpy as np
import pytest
import scipy.linalg
import torch
from torchmetrics.utilities.data import dim_zero_sum

from stochmotion.metrics import FrechetDistance, frechet_distance

D = 6


def gaussian(n: int, seed: int, shift: float = 0.0, d: int = D) -> np.ndarray:
    """n samples (n, d) of a Gaussian with a random mean and a random full covariance."""
    rng = np.random.default_rng(seed)
    mixing = rng.normal(size=(d, d))
    return rng.normal(size=(n, d)) @ mixing + rng.normal(size=d) + shift


def reference(x: np.ndarray, y: np.ndarray) -> float:
    """The FID as the literature computes it: np.cov and scipy's matrix square root of the product."""
    mu1, mu2 = x.mean(0), y.mean(0)
    s1, s2 = np.cov(x, rowvar=False), np.cov(y, rowvar=False)
    covmean = scipy.linalg.sqrtm(s1 @ s2).real
    return float(np.sum((mu1 - mu2) ** 2) + np.trace(s1) + np.trace(s2) - 2 * np.trace(covmean))


def fid(x: np.ndarray, y: np.ndarray, batch: int = 7) -> float:
    """The metric on x (real) and y (generated), given in batches of `batch` rows."""
    metric = FrechetDistance(x.shape[1])
    for part in torch.from_numpy(x).split(batch):
        metric.update(part, real=True)
    for part in torch.from_numpy(y).split(batch):
        metric.update(part, real=False)
    return float(metric.compute())


@pytest.mark.parametrize("seeds, shift", [((0, 1), 0.0), ((2, 3), 1.5), ((4, 4), 3.0)])
def test_matches_the_scipy_reference(seeds, shift):
    x, y = gaussian(300, seeds[0]), gaussian(250, seeds[1] + 100, shift)
    expected = reference(x, y)
    assert expected > 1.0  # different distributions: far from the zero that an error would hide in
    assert fid(x, y) == pytest.approx(expected, rel=1e-8)


def test_frechet_distance_of_statistics_matches_the_reference():
    x, y = gaussian(200, 5), gaussian(220, 6)
    mu1, mu2 = x.mean(0), y.mean(0)
    s1, s2 = np.cov(x, rowvar=False), np.cov(y, rowvar=False)
    value = frechet_distance(*(torch.from_numpy(a) for a in (mu1, s1, mu2, s2)))
    assert value.dtype == torch.float64 and value.ndim == 0
    assert float(value) == pytest.approx(reference(x, y), rel=1e-8)
    # float32 inputs are computed in float64 too
    low = frechet_distance(*(torch.from_numpy(a).float() for a in (mu1, s1, mu2, s2)))
    assert low.dtype == torch.float64 and float(low) == pytest.approx(reference(x, y), rel=1e-5)


def test_zero_for_identical_sets_and_symmetric():
    x, y = gaussian(100, 7), gaussian(120, 8, shift=0.5)
    assert abs(fid(x, x)) < 1e-9 * reference(x, y)
    assert fid(x, y) == pytest.approx(fid(y, x), rel=1e-10)
    # A set against a copy in a shuffled order and other batches: the same statistics.
    assert abs(fid(x, x[np.random.default_rng(0).permutation(len(x))], batch=13)) < 1e-9 * reference(x, y)


def test_exact_values_of_translated_and_scaled_sets_even_with_singular_covariances():
    # 5 samples of 8 features, two of them copies: a covariance of rank 4, where sqrtm of the
    # product is unreliable but the distance is known in closed form.
    base = gaussian(5, 9, d=7)
    x = np.concatenate((base, base[:, :1]), axis=1)  # (5, 8)
    mu, trace = x.mean(0), np.trace(np.cov(x, rowvar=False))
    shift = np.linspace(-1.0, 2.0, 8)
    # A translation moves the mean only: FD = ||shift||^2.
    assert fid(x, x + shift) == pytest.approx(float(np.sum(shift**2)), rel=1e-9)
    # A scaling by a: mu -> a mu, S -> a^2 S, so FD = (1 - a)^2 (||mu||^2 + Tr S).
    a = 2.5
    assert fid(x, a * x) == pytest.approx((1 - a) ** 2 * (float(mu @ mu) + trace), rel=1e-9)


def test_states_are_float64_sums_and_merged_halves_equal_the_whole():
    metric = FrechetDistance(D)
    assert metric.full_state_update is False and metric.higher_is_better is False
    for name, default in metric._defaults.items():
        assert metric._reductions[name] is dim_zero_sum, f"state {name} is not reduced by sum"
        assert default.dtype == torch.float64, f"state {name} is {default.dtype}"

    batches = [(torch.from_numpy(gaussian(11 + i, 20 + i, shift=i % 2)), i % 2 == 0) for i in range(6)]
    whole, first, second = FrechetDistance(D), FrechetDistance(D), FrechetDistance(D)
    for i, (features, real) in enumerate(batches):
        whole.update(features, real=real)
        (first if i < 3 else second).update(features, real=real)
    expected = whole.compute()
    all_real = np.concatenate([f.numpy() for f, real in batches if real])
    all_generated = np.concatenate([f.numpy() for f, real in batches if not real])
    assert float(expected) == pytest.approx(reference(all_real, all_generated), rel=1e-8)

    summed = copy.deepcopy(first)  # what a sum all-reduce across two processes leaves on each
    for name in first._defaults:
        setattr(summed, name, first.metric_state[name] + second.metric_state[name])
    torch.testing.assert_close(summed.compute(), expected)
    first.merge_state(second)
    torch.testing.assert_close(first.compute(), expected)


def test_clear_errors():
    metric = FrechetDistance(4)
    with pytest.raises(ValueError, match=r"expected features \(B, 4\)"):
        metric.update(torch.zeros(3, 5), real=True)
    with pytest.raises(ValueError, match=r"expected features \(B, 4\)"):
        metric.update(torch.zeros(2, 3, 4), real=True)
    with pytest.raises(TypeError, match="real must be True"):
        metric.update(torch.zeros(3, 4), real=torch.tensor(True))  # type: ignore[arg-type]
    with pytest.raises(ValueError, match="NaN or infinite"):
        metric.update(torch.full((3, 4), float("nan")), real=False)
    metric.update(torch.randn(3, 4), real=True)
    metric.update(torch.randn(1, 4), real=False)
    with pytest.raises(ValueError, match="two or more generated feature vectors, got 1"):
        metric.compute()
    with pytest.raises(ValueError, match="num_features=0"):
        FrechetDistance(0)

    mu, sigma = torch.zeros(3), torch.eye(3)
    with pytest.raises(ValueError, match=r"two means of shape \(D,\)"):
        frechet_distance(mu, sigma, torch.zeros(4), torch.eye(4))
    with pytest.raises(ValueError, match=r"sigma2: expected a covariance of shape \(3, 3\)"):
        frechet_distance(mu, sigma, mu, torch.eye(4))
