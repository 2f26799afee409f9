"""Evaluation metrics as torchmetrics.Metric classes, independent of training code (SPEC 5).

Every metric keeps sums and counts (float64, `dist_reduce_fx="sum"`), so DDP sync and
`merge_state` give the exact value on all the data. See docs/metrics.md for definitions.
"""

if __name__ != "stochmotion.metrics":  # `import metrics` from the checkout would be a second copy
    raise ImportError(f"import stochmotion.metrics, not {__name__} (src/stochmotion/metrics is this folder)")

from stochmotion.metrics.cmd import CMD
from stochmotion.metrics.common import mean_pairwise_distance, position_layout
from stochmotion.metrics.displacement import (
    ADE,
    FDE,
    MMADE,
    MMFDE,
    multimodal_futures,
    multimodal_indices,
)
from stochmotion.metrics.diversity import APD, Diversity, LatentDiversity
from stochmotion.metrics.elbo import ELBO
from stochmotion.metrics.euler_error import EulerAngleError
from stochmotion.metrics.fid import FrechetDistance, frechet_distance
from stochmotion.metrics.learned import ConditionalInceptionScore, Quality
from stochmotion.metrics.noise_weights import noise_weight_ratio
from stochmotion.metrics.synthetic_modes import ModeCoverage, mode_labels

__all__ = [
    "ADE",
    "APD",
    "CMD",
    "ConditionalInceptionScore",
    "Diversity",
    "ELBO",
    "EulerAngleError",
    "FDE",
    "FrechetDistance",
    "LatentDiversity",
    "MMADE",
    "MMFDE",
    "ModeCoverage",
    "Quality",
    "frechet_distance",
    "mean_pairwise_distance",
    "mode_labels",
    "multimodal_futures",
    "multimodal_indices",
    "noise_weight_ratio",
    "position_layout",
]
