"""Area of the Cumulative Motion Distribution, CMD (BeLFusion, Barquero, Escalera and Palmero,
ICCV 2023, Sec. 4 and their public evaluation code).

CMD measures whether the predictions move as much as real motion does, frame by frame. With
positions in the layout of `common.position_layout` (17 joints, root-relative, root dropped,
metres) and T predicted frames, the motion of a sequence x between frames t and t + 1 is the
mean over joints of the joint displacement,

    m_t(x) = mean_j |x_{t+1,j} - x_{t,j}|,        t = 1 .. T - 1.

For each action class c: M~_t = mean of m_t over the class's conditions and their K samples;
M = mean of m_t over the class's ground-truth futures and over all their T - 1 steps (one
number: the test set's average motion per frame). Then

    CMD_c = sum_{i=1}^{T-1} sum_{j=1}^{i} |M~_j - M| = sum_{t=1}^{T-1} (T - t) |M~_t - M|,

so an early deviation counts for every later frame (the area between the cumulative
distributions). The reported CMD is the mean of CMD_c weighted by each class's share of the
conditions, as in BeLFusion's code. Only predicted frames enter (the step from the last
observed pose is not counted), and M comes from the ground truth of the same evaluated windows.

Units are metres per frame summed over the weighted steps, so values depend on the frame rate
and horizon: BeLFusion reports Human3.6M at 50 Hz over 100 frames, this platform predicts
60 frames at 25 Hz.
"""

from __future__ import annotations

from collections.abc import Sequence

import torch
from torchmetrics import Metric

from stochmotion.metrics.common import position_layout
from stochmotion.skeleton import H36M_POSITION_JOINTS


def frame_motion(positions: torch.Tensor) -> torch.Tensor:
    """Mean joint displacement between consecutive frames: (..., T, J, 3) -> (..., T - 1)."""
    steps = positions[..., 1:, :, :] - positions[..., :-1, :, :]
    return torch.linalg.vector_norm(steps, dim=-1).mean(-1)


class CMD(Metric):
    """Area of the Cumulative Motion Distribution (BeLFusion), lower is better.

    `update(pred_pos, gt_pos, classes=None)`: pred_pos (B, K, T, J, 3) samples, gt_pos
    (B, T, J, 3) ground truth, classes (B,) int action index in [0, num_classes) (may be
    omitted when num_classes = 1); J the full skeleton or already len(joints).

    `compute()` -> {"cmd": scalar, "per_class": (C,) CMD_c (nan for a class never seen),
    "motion": (C, T - 1) M~_t, "reference": (C,) M}; torchmetrics squeezes one-element
    outputs, so with one class "per_class" and "reference" come back as scalars.

    Args:
        n_frames: T, predicted frames per window.
        num_classes: number of action classes the CMD is averaged over.
        joints, root: the position layout, as in `APD`.
    """

    full_state_update = False
    higher_is_better = False
    pred_motion_sum: torch.Tensor  # states (add_state)
    gt_motion_sum: torch.Tensor
    conditions: torch.Tensor

    def __init__(
        self,
        n_frames: int,
        num_classes: int = 1,
        joints: Sequence[int] = H36M_POSITION_JOINTS,
        root: int = 0,
        **kwargs,
    ):
        super().__init__(**kwargs)
        assert n_frames >= 2, f"CMD needs at least 2 predicted frames, got {n_frames}"
        self.n_frames, self.num_classes = int(n_frames), int(num_classes)
        self.joints, self.root = tuple(int(j) for j in joints), int(root)
        c, steps = self.num_classes, self.n_frames - 1
        self.add_state("pred_motion_sum", torch.zeros(c, steps, dtype=torch.float64), dist_reduce_fx="sum")
        self.add_state("gt_motion_sum", torch.zeros(c, dtype=torch.float64), dist_reduce_fx="sum")
        self.add_state("conditions", torch.zeros(c, dtype=torch.float64), dist_reduce_fx="sum")

    def update(self, pred_pos: torch.Tensor, gt_pos: torch.Tensor, classes: torch.Tensor | None = None) -> None:
        assert pred_pos.ndim == 5 and pred_pos.shape[-1] == 3 and pred_pos.shape[2] == self.n_frames, (
            f"CMD expects position samples (B, K, {self.n_frames}, J, 3), got {tuple(pred_pos.shape)}"
        )
        assert gt_pos.shape == pred_pos.shape[:1] + pred_pos.shape[2:], (
            f"ground truth {tuple(gt_pos.shape)} does not match samples {tuple(pred_pos.shape)}"
        )
        b = pred_pos.shape[0]
        if classes is None:
            assert self.num_classes == 1, f"classes are needed with num_classes = {self.num_classes}"
            classes = torch.zeros(b, dtype=torch.long, device=pred_pos.device)
        classes = classes.to(device=pred_pos.device, dtype=torch.long)
        assert classes.shape == (b,), f"classes {tuple(classes.shape)} do not match {b} conditions"
        assert bool(((classes >= 0) & (classes < self.num_classes)).all()), (
            f"classes must lie in [0, {self.num_classes}), got {classes.tolist()}"
        )
        pred = frame_motion(position_layout(pred_pos.double(), self.joints, self.root)).mean(1)  # (B, T-1)
        gt = frame_motion(position_layout(gt_pos.double(), self.joints, self.root)).sum(-1)  # (B,)
        self.pred_motion_sum.index_add_(0, classes, pred)
        self.gt_motion_sum.index_add_(0, classes, gt)
        self.conditions.index_add_(0, classes, torch.ones_like(gt))

    def compute(self) -> dict[str, torch.Tensor]:
        seen = self.conditions > 0  # (C,)
        motion = self.pred_motion_sum / self.conditions[:, None]  # (C, T-1), nan where unseen
        reference = self.gt_motion_sum / (self.conditions * (self.n_frames - 1))  # (C,)
        weights = torch.arange(self.n_frames - 1, 0, -1, dtype=torch.float64, device=motion.device)  # T - t
        per_class = ((motion - reference[:, None]).abs() * weights).sum(-1)  # (C,)
        share = self.conditions / self.conditions.sum()
        cmd = (per_class[seen] * share[seen]).sum()
        return {"cmd": cmd, "per_class": per_class, "motion": motion, "reference": reference}
