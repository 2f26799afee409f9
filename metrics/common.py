"""Pieces the metrics share: the position layout of the literature and per-condition statistics.

`position_layout` turns joint positions into the layout of the position-based literature
(SPEC 2.1, 5): the 17 joints `H36M_POSITION_JOINTS`, made root-relative, root dropped, so a
Human3.6M pose is 16 x 3 = 48 values in metres. APD, ADE/FDE, MMADE/MMFDE and CMD all use it.

`PerConditionStatistic` is the base of every metric that computes one value per condition
(per window with its K samples) and reports the mean, and where asked the population
standard deviation, over conditions. Its states are sums (value, squared value, count) with
`dist_reduce_fx="sum"`, so a DDP sync or `merge_state` gives the exact result on all data.
"""

from __future__ import annotations

from collections.abc import Sequence

import torch
from torchmetrics import Metric

from stochmotion.skeleton import H36M_POSITION_JOINTS


def position_layout(
    positions: torch.Tensor, joints: Sequence[int] = H36M_POSITION_JOINTS, root: int = 0
) -> torch.Tensor:
    """Root-relative positions of the selected joints with the root dropped (SPEC 5).

    Args:
        positions: (..., J, 3) joint positions in metres, either on the full skeleton
            (J > max(joints)) or already in the selected layout (J == len(joints)).
        joints: skeleton indices to keep, the root among them.
        root: skeleton index of the root joint.
    Returns:
        (..., len(joints) - 1, 3) positions relative to the root, in the order of `joints`.
    """
    joints = tuple(int(j) for j in joints)
    assert root in joints, f"the root {root} must be one of the selected joints {joints}"
    assert positions.shape[-1] == 3, f"expected positions (..., J, 3), got {tuple(positions.shape)}"
    if positions.shape[-2] != len(joints):
        assert positions.shape[-2] > max(joints), (
            f"positions have {positions.shape[-2]} joints: neither the selected layout "
            f"({len(joints)} joints) nor a skeleton holding joint {max(joints)}"
        )
        positions = positions[..., list(joints), :]
    at = joints.index(root)
    kept = [i for i in range(len(joints)) if i != at]
    return positions[..., kept, :] - positions[..., at : at + 1, :]


def mean_pairwise_distance(x: torch.Tensor) -> torch.Tensor:
    """Mean Euclidean distance between the K vectors of each row, over ordered pairs i != j.

    Equals, per row, the mean over samples of the mean distance to the other K - 1 samples.
    (B, K, D) -> (B,); 0 when K = 1.
    """
    assert x.ndim == 3, f"expected (B, K, D), got {tuple(x.shape)}"
    k = x.shape[1]
    if k < 2:
        return x.new_zeros(x.shape[0])
    # The direct form keeps identical samples at exactly zero distance (the mm form need not).
    dist = torch.cdist(x, x, compute_mode="donot_use_mm_for_euclid_dist")  # (B, K, K)
    return dist.sum((1, 2)) / (k * (k - 1))  # the diagonal is zero


class PerConditionStatistic(Metric):
    """Accumulates one value per condition; mean and population std over all conditions.

    Subclasses compute their (B,) per-condition values in `update` and pass them to `_add`.
    """

    full_state_update = False
    value_sum: torch.Tensor  # states (add_state)
    value_sq_sum: torch.Tensor
    conditions: torch.Tensor

    def __init__(self, **kwargs):
        super().__init__(**kwargs)
        zero = torch.zeros((), dtype=torch.float64)
        self.add_state("value_sum", zero.clone(), dist_reduce_fx="sum")
        self.add_state("value_sq_sum", zero.clone(), dist_reduce_fx="sum")
        self.add_state("conditions", zero.clone(), dist_reduce_fx="sum")

    def _add(self, values: torch.Tensor) -> None:
        """values: (B,) one value per condition."""
        values = values.double()
        self.value_sum += values.sum()
        self.value_sq_sum += values.square().sum()
        self.conditions += values.numel()

    def _mean(self) -> torch.Tensor:
        return self.value_sum / self.conditions

    def _std(self) -> torch.Tensor:
        mean = self._mean()
        return (self.value_sq_sum / self.conditions - mean.square()).clamp_min(0.0).sqrt()

    def _mean_std(self) -> dict[str, torch.Tensor]:
        return {"mean": self._mean(), "std": self._std()}
