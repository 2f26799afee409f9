"""Metrics read from learned classifiers: conditional Inception Score and Quality (SPEC 5).

The classifiers themselves (an HCN-style action classifier, a recurrent real-versus-generated
classifier) live elsewhere; these metrics only accumulate their outputs.

- `ConditionalInceptionScore`: per condition, over the action classifier's probabilities for
  its K samples, IS = exp(mean_k KL(p(y|x_k) || p(y))) with p(y) the mean of the K
  distributions, i.e. the Inception Score (Salimans et al. 2016) computed within one
  condition. 1 when every sample gets the same distribution (no diversity of actions), at
  most min(K, C). Reported as mean and population std over conditions.
- `Quality`: 1 - held-out accuracy of the real-versus-generated classifier; 0.5 means the
  classifier cannot tell generated motions from real ones, 0 that it always can.
"""

from __future__ import annotations

import torch
from torchmetrics import Metric

from stochmotion.metrics.common import PerConditionStatistic

PROBABILITY_TOLERANCE = 1e-3  # how far a row of probabilities may be from summing to 1


def conditional_inception_score(probs: torch.Tensor) -> torch.Tensor:
    """Inception Score of each condition's K samples: (B, K, C) probabilities -> (B,)."""
    marginal = probs.mean(1, keepdim=True)  # (B, 1, C) p(y)
    # xlogy gives 0 log 0 = 0, so classes a sample rules out contribute nothing
    kl = (torch.xlogy(probs, probs) - torch.xlogy(probs, marginal)).sum(-1)  # (B, K)
    return kl.mean(-1).exp()


class ConditionalInceptionScore(PerConditionStatistic):
    """Conditional Inception Score (SPEC 5), higher is better.

    `update(probs)`, probs (B, K, C): the action classifier's class probabilities (softmax
    outputs, not logits) for the K samples of each condition. `compute()` -> {"mean", "std"}
    over conditions (population std).
    """

    higher_is_better = True

    def update(self, probs: torch.Tensor) -> None:
        assert probs.ndim == 3, f"expected class probabilities (B, K, C), got {tuple(probs.shape)}"
        probs = probs.double()
        assert bool((probs >= 0).all()) and bool(((probs.sum(-1) - 1).abs() <= PROBABILITY_TOLERANCE).all()), (
            "probs must be probabilities (non-negative, each row summing to 1); apply softmax to logits"
        )
        self._add(conditional_inception_score(probs))

    def compute(self) -> dict[str, torch.Tensor]:
        return self._mean_std()


class Quality(Metric):
    """Quality = 1 - held-out accuracy of a real-versus-generated classifier (SPEC 5).

    `update(scores, is_real)`: scores (B,) the classifier's output for "real" (a logit, or a
    probability with `from_logits=False`), is_real (B,) bool ground truth. A motion is
    classified real when its logit is > 0 (probability > 0.5). `compute()` -> scalar.
    """

    full_state_update = False
    higher_is_better = True
    correct: torch.Tensor  # states (add_state)
    total: torch.Tensor

    def __init__(self, from_logits: bool = True, **kwargs):
        super().__init__(**kwargs)
        self.from_logits = from_logits
        self.add_state("correct", torch.zeros((), dtype=torch.float64), dist_reduce_fx="sum")
        self.add_state("total", torch.zeros((), dtype=torch.float64), dist_reduce_fx="sum")

    def update(self, scores: torch.Tensor, is_real: torch.Tensor) -> None:
        assert scores.ndim == 1 and is_real.shape == scores.shape, (
            f"expected scores (B,) and is_real (B,), got {tuple(scores.shape)} and {tuple(is_real.shape)}"
        )
        assert is_real.dtype == torch.bool, f"is_real must be bool, got {is_real.dtype}"
        predicted_real = scores > (0.0 if self.from_logits else 0.5)
        self.correct += (predicted_real == is_real).sum()
        self.total += scores.numel()

    def compute(self) -> torch.Tensor:
        return 1.0 - self.correct / self.total
