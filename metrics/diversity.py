"""Sample diversity: the paper's Diversity, APD, and the latent diversity of h_z (SPEC 5).

All three are the same statistic in different spaces: per condition, the mean over its K
samples of the mean Euclidean distance to the other K - 1 samples (equivalently the mean
over ordered pairs i != j), then the mean over conditions. K = 1 gives 0.

- `Diversity`: the model's output space, the flattened predicted quaternion sequence (T*J*4).
  The diversity decomposition of SPEC 5 (`diversity_z_only`, `diversity_index_only`) is this
  metric on samples drawn with the index set or the noise held fixed per condition.
- `APD` (average pairwise distance, DLow, Yuan and Kitani 2020): 3D positions in the layout of
  `common.position_layout` (17 joints, root-relative, root dropped), whole sequence flattened
  (T*16*3 values on Human3.6M), metres.
- `LatentDiversity` (Fig. 5): the decoder's initial states h_z (L values), reported as
  mean and population std over conditions.
"""

from __future__ import annotations

from collections.abc import Sequence

import torch

from stochmotion.metrics.common import (
    PerConditionStatistic,
    mean_pairwise_distance,
    position_layout,
)
from stochmotion.skeleton import H36M_POSITION_JOINTS


class Diversity(PerConditionStatistic):
    """Paper Diversity in output space (SPEC 5): `update(pred)`, pred (B, K, T, J, 4) quaternions.

    `compute()` -> scalar, mean over conditions of the mean pairwise distance of the K samples.
    """

    higher_is_better = True

    def update(self, pred: torch.Tensor) -> None:
        assert pred.ndim == 5 and pred.shape[-1] == 4, (
            f"Diversity expects quaternion samples (B, K, T, J, 4), got {tuple(pred.shape)}"
        )
        self._add(mean_pairwise_distance(pred.double().flatten(2)))  # (B, K, T*J*4) -> (B,)

    def compute(self) -> torch.Tensor:
        return self._mean()


class APD(PerConditionStatistic):
    """Average pairwise distance in 3D position space, metres (SPEC 5).

    `update(pred_pos)`, pred_pos (B, K, T, J, 3): the full skeleton (J = 32 on Human3.6M) or
    positions already in the selected layout (J == len(joints)). `compute()` -> scalar.

    Args:
        joints: skeleton joints to keep, root among them; default the 17-joint layout of
            Human3.6M. For CMU Mocap pass `joints=range(38)` (all joints; the root is then
            dropped). Joints with zero offsets coincide with their parent and add nothing.
        root: skeleton index of the root joint, subtracted from every joint and dropped.
    """

    higher_is_better = True

    def __init__(self, joints: Sequence[int] = H36M_POSITION_JOINTS, root: int = 0, **kwargs):
        super().__init__(**kwargs)
        self.joints, self.root = tuple(int(j) for j in joints), int(root)

    def update(self, pred_pos: torch.Tensor) -> None:
        assert pred_pos.ndim == 5 and pred_pos.shape[-1] == 3, (
            f"APD expects position samples (B, K, T, J, 3), got {tuple(pred_pos.shape)}"
        )
        layout = position_layout(pred_pos.double(), self.joints, self.root)  # (B, K, T, J', 3)
        self._add(mean_pairwise_distance(layout.flatten(2)))

    def compute(self) -> torch.Tensor:
        return self._mean()


class LatentDiversity(PerConditionStatistic):
    """Mean pairwise distance of the decoder's initial states h_z over K samples (SPEC 5, Fig. 5).

    `update(h)`, h (B, K, L); `compute()` -> {"mean", "std"} over conditions (population std).
    """

    higher_is_better = True

    def update(self, h: torch.Tensor) -> None:
        assert h.ndim == 3, f"LatentDiversity expects initial states (B, K, L), got {tuple(h.shape)}"
        self._add(mean_pairwise_distance(h.double()))

    def compute(self) -> dict[str, torch.Tensor]:
        return self._mean_std()
