"""Fréchet distance between two sets of feature vectors: the FID (Heusel et al. 2017), as the
stochastic motion prediction literature computes it on an action classifier's features.

Each set is summarised by the mean mu and the covariance Sigma (unbiased, the 1 / (n - 1) of
`np.cov`) of its feature vectors, and the distance is that of the two Gaussians,

    FD = ||mu1 - mu2||^2 + Tr(S1 + S2 - 2 (S1 S2)^{1/2}).

S1 S2 is not symmetric, but it is similar to the symmetric positive semi-definite
A S2 A with A = S1^{1/2} (A^{-1} (A S2 A) A = S1 S2 for invertible A, and by continuity
otherwise), so Tr (S1 S2)^{1/2} = sum_i sqrt(lambda_i(A S2 A)): two symmetric eigen-decompositions
(`torch.linalg.eigh`), float64, the eigenvalues of round-off (negative, or below D eps times the
largest) set to zero. This stays accurate for singular covariances (fewer samples than features,
dead units), where the usual `scipy.linalg.sqrtm` of the product can return complex round-off.

`frechet_distance` takes the statistics; `FrechetDistance` is the `torchmetrics.Metric` that
accumulates them from batches of features (sums and sums of outer products, float64,
`dist_reduce_fx="sum"`, so a DDP sync or `merge_state` gives the value on all the data).
The distance is in squared feature units; it depends on the feature extractor, so values are
comparable only between sets embedded by the same network.
"""

from __future__ import annotations

import torch
from torchmetrics import Metric


def _psd_eigenvalues(eigenvalues: torch.Tensor) -> torch.Tensor:
    """A PSD matrix's computed eigenvalues with round-off removed: those below D eps |largest| set to 0.

    Round-off leaves eigenvalues of about eps |largest| (of either sign) where the true ones are
    zero (a singular covariance); their square roots, sqrt(eps), would add up in the trace.
    """
    tolerance = eigenvalues.abs().max() * len(eigenvalues) * torch.finfo(eigenvalues.dtype).eps
    return torch.where(eigenvalues > tolerance, eigenvalues, torch.zeros_like(eigenvalues))


def _psd_sqrt(matrix: torch.Tensor) -> torch.Tensor:
    """Symmetric square root of a symmetric positive semi-definite (D, D) matrix."""
    eigenvalues, eigenvectors = torch.linalg.eigh(matrix)
    return (eigenvectors * _psd_eigenvalues(eigenvalues).sqrt()) @ eigenvectors.mT


def frechet_distance(mu1: torch.Tensor, sigma1: torch.Tensor, mu2: torch.Tensor, sigma2: torch.Tensor) -> torch.Tensor:
    """Fréchet distance of N(mu1, sigma1) and N(mu2, sigma2): means (D,), covariances (D, D) -> float64 scalar.

    See the module docstring for the formula and how the trace of the matrix square root is taken.
    The covariances are symmetrised first; the result is clamped at 0 (it can only be negative
    by round-off).
    """
    mu1, mu2, sigma1, sigma2 = (torch.as_tensor(x, dtype=torch.float64) for x in (mu1, mu2, sigma1, sigma2))
    if mu1.ndim != 1 or mu2.shape != mu1.shape:
        raise ValueError(f"expected two means of shape (D,), got {tuple(mu1.shape)} and {tuple(mu2.shape)}")
    D = mu1.shape[0]
    for name, sigma in (("sigma1", sigma1), ("sigma2", sigma2)):
        if sigma.shape != (D, D):
            raise ValueError(
                f"{name}: expected a covariance of shape ({D}, {D}) for means of {D}, got {tuple(sigma.shape)}"
            )
    sigma1, sigma2 = (sigma1 + sigma1.mT) / 2, (sigma2 + sigma2.mT) / 2
    root1 = _psd_sqrt(sigma1)
    product = root1 @ sigma2 @ root1  # (D, D) similar to sigma1 sigma2, symmetric PSD
    trace_sqrt = _psd_eigenvalues(torch.linalg.eigvalsh((product + product.mT) / 2)).sqrt().sum()
    distance = (mu1 - mu2).square().sum() + torch.trace(sigma1) + torch.trace(sigma2) - 2 * trace_sqrt
    return distance.clamp(min=0)


class FrechetDistance(Metric):
    """Fréchet distance (FID) between the features of real and generated motions, lower is better.

    `update(features, real)`: features (B, num_features) of one batch, all real (`real=True`,
    e.g. the test windows' true futures) or all generated (`real=False`, the samples). Batches of
    either kind may come in any order and any number. `compute()` -> float64 scalar,
    `frechet_distance` of the two sets' means and unbiased covariances; it needs two feature
    vectors or more of each kind.
    """

    full_state_update = False
    higher_is_better = False
    real_n: torch.Tensor  # states (add_state): count, sum (D,) and sum of outer products (D, D) of each set
    real_sum: torch.Tensor
    real_outer: torch.Tensor
    generated_n: torch.Tensor
    generated_sum: torch.Tensor
    generated_outer: torch.Tensor

    def __init__(self, num_features: int, **kwargs):
        super().__init__(**kwargs)
        if int(num_features) < 1:
            raise ValueError(f"num_features={num_features}; expected a positive number of features")
        self.num_features = int(num_features)
        D = self.num_features
        for kind in ("real", "generated"):
            self.add_state(f"{kind}_n", torch.zeros((), dtype=torch.float64), dist_reduce_fx="sum")
            self.add_state(f"{kind}_sum", torch.zeros(D, dtype=torch.float64), dist_reduce_fx="sum")
            self.add_state(f"{kind}_outer", torch.zeros(D, D, dtype=torch.float64), dist_reduce_fx="sum")

    def update(self, features: torch.Tensor, real: bool) -> None:
        if not isinstance(real, bool):
            raise TypeError(f"real must be True (real motions) or False (generated ones), got {real!r}")
        if features.ndim != 2 or features.shape[1] != self.num_features:
            raise ValueError(f"expected features (B, {self.num_features}) of one batch, got {tuple(features.shape)}")
        features = features.detach().to(dtype=torch.float64, device=self.real_sum.device)
        if not bool(torch.isfinite(features).all()):
            raise ValueError("features hold NaN or infinite values")
        kind = "real" if real else "generated"
        setattr(self, f"{kind}_n", getattr(self, f"{kind}_n") + features.shape[0])
        setattr(self, f"{kind}_sum", getattr(self, f"{kind}_sum") + features.sum(0))
        setattr(self, f"{kind}_outer", getattr(self, f"{kind}_outer") + features.mT @ features)

    def _statistics(self, kind: str) -> tuple[torch.Tensor, torch.Tensor]:
        """(mean (D,), unbiased covariance (D, D)) of one set."""
        n = getattr(self, f"{kind}_n")
        if n < 2:
            raise ValueError(f"the Fréchet distance needs two or more {kind} feature vectors, got {int(n)}")
        mean = getattr(self, f"{kind}_sum") / n
        covariance = (getattr(self, f"{kind}_outer") - n * torch.outer(mean, mean)) / (n - 1)
        return mean, covariance

    def compute(self) -> torch.Tensor:
        return frechet_distance(*self._statistics("real"), *self._statistics("generated"))
