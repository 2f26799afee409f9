"""Mode coverage and mode-frequency divergence on the synthetic dataset (SPEC 2.5, 5).

The synthetic data draws each future from one of M known modes with known probabilities p,
so the modes a model samples can be counted. Label each of the K sampled futures of a
condition by its nearest noise-free mode template (`mode_labels`, which wraps
`stochmotion.data.synthetic.nearest_mode`), then:

- coverage: per condition, the fraction of the true modes (those with p > 0) that at least
  one of its K samples falls in; mean over conditions. 1 = every mode is reached.
- divergence between the sampled mode frequencies q (pooled over all conditions and
  samples) and p. The headline number is the total variation distance
  TV = 1/2 sum_m |q_m - p_m|, in [0, 1]: the largest difference in probability the two
  give any set of modes. Also reported: KL(p || q) with q smoothed as
  (q + eps) / (1 + M eps) so that a missed mode gives a large finite value, and the
  Jensen-Shannon divergence (natural log, in [0, ln 2]), finite without smoothing.
"""

from __future__ import annotations

from collections.abc import Sequence

import numpy as np
import torch
from torchmetrics import Metric

from stochmotion.data.synthetic import MODES, nearest_mode

KL_EPS = 1e-6


def mode_labels(samples: torch.Tensor | np.ndarray, templates: torch.Tensor | np.ndarray) -> torch.Tensor:
    """Nearest mode of each sampled future (SPEC 2.5).

    Args:
        samples: (B, K, T, 99) sampled futures as release rows (exp maps; columns 0-2 unused).
        templates: (B, M, T, 99) each condition's noise-free continuation under every mode,
            from `SyntheticMotion.mode_templates(indices)`.
    Returns:
        (B, K) int64 mode index of every sample.
    """
    samples, templates = (
        x.detach().cpu().double().numpy() if torch.is_tensor(x) else np.asarray(x) for x in (samples, templates)
    )
    assert samples.ndim == 4 and templates.ndim == 4 and len(samples) == len(templates), (
        f"expected samples (B, K, T, 99) and templates (B, M, T, 99), got {samples.shape} and {templates.shape}"
    )
    return torch.from_numpy(nearest_mode(samples, templates))


def kl_divergence(p: torch.Tensor, q: torch.Tensor) -> torch.Tensor:
    """KL(p || q) in nats for (M,) distributions; terms with p = 0 are 0."""
    return (torch.xlogy(p, p) - torch.xlogy(p, q)).sum()


class ModeCoverage(Metric):
    """Mode coverage and mode-frequency divergence on the synthetic data (SPEC 5).

    `update(sample_modes)`, sample_modes (B, K) int in [0, M): the mode of each of the K
    samples of each condition (see `mode_labels`). `compute()` -> {"coverage",
    "total_variation", "kl", "jensen_shannon", "frequencies" (M,) the pooled q}.

    Args:
        probabilities: (M,) true mode probabilities; default those of the synthetic MODES.
        eps: smoothing of q in the KL.
    """

    full_state_update = False
    higher_is_better = True  # for coverage; the divergences are better when lower
    probabilities: torch.Tensor  # a buffer (register_buffer)
    covered_sum: torch.Tensor  # states (add_state)
    conditions: torch.Tensor
    counts: torch.Tensor

    def __init__(
        self,
        probabilities: Sequence[float] | torch.Tensor | None = None,
        eps: float = KL_EPS,
        **kwargs,
    ):
        super().__init__(**kwargs)
        if probabilities is None:
            probabilities = [mode.probability for mode in MODES]
        p = torch.as_tensor(probabilities, dtype=torch.float64).flatten()
        assert bool((p >= 0).all()) and abs(float(p.sum()) - 1.0) < 1e-6, (
            f"probabilities must be non-negative and sum to 1, got {p.tolist()}"
        )
        self.n_modes, self.eps = p.numel(), float(eps)
        self.register_buffer("probabilities", p, persistent=False)
        self.add_state("covered_sum", torch.zeros((), dtype=torch.float64), dist_reduce_fx="sum")
        self.add_state("conditions", torch.zeros((), dtype=torch.float64), dist_reduce_fx="sum")
        self.add_state("counts", torch.zeros(self.n_modes, dtype=torch.float64), dist_reduce_fx="sum")

    def update(self, sample_modes: torch.Tensor) -> None:
        assert sample_modes.ndim == 2, f"expected mode labels (B, K), got {tuple(sample_modes.shape)}"
        modes = sample_modes.to(device=self.counts.device, dtype=torch.long)
        assert bool(((modes >= 0) & (modes < self.n_modes)).all()), f"mode labels must lie in [0, {self.n_modes})"
        hit = torch.zeros(modes.shape[0], self.n_modes, dtype=torch.bool, device=modes.device)
        hit.scatter_(1, modes, True)  # (B, M) modes reached by at least one sample
        support = self.probabilities > 0  # (M,)
        self.covered_sum += (hit & support).sum(1).double().sum() / support.sum()
        self.conditions += modes.shape[0]
        self.counts += torch.bincount(modes.flatten(), minlength=self.n_modes).double()

    def compute(self) -> dict[str, torch.Tensor]:
        p = self.probabilities
        q = self.counts / self.counts.sum()
        smoothed = (q + self.eps) / (1.0 + self.n_modes * self.eps)
        middle = (p + q) / 2
        return {
            "coverage": self.covered_sum / self.conditions,
            "total_variation": 0.5 * (q - p).abs().sum(),
            "kl": kl_divergence(p, smoothed),
            "jensen_shannon": 0.5 * kl_divergence(p, middle) + 0.5 * kl_divergence(q, middle),
            "frequencies": q,
        }
