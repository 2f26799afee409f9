"""Euler-angle error on the standard windows, and its best-of-K form S-MSE (SPEC 4.1, 4.2, 5).

Per window: convert every joint's exponential map (columns 3 onwards) to Euler
angles, zero columns 0-5 (root translation and rotation), keep the columns
whose ground-truth standard deviation over the reference frames is above
1e-4, and take per frame the Euclidean norm of the difference. The metric
averages that per-frame error over all windows it has seen. The reference
frames are the predicted window on Human3.6M and the whole observed+predicted
window on CMU (SPEC 4.2); the caller passes them.

With K samples per window the error of the sample with the lowest mean error
over the evaluated frames is kept (best of K, S-MSE).
"""

from __future__ import annotations

import torch
from torchmetrics import Metric

from stochmotion.geometry import expmap_to_euler

STD_THRESHOLD = 1e-4


def release_to_euler(frames: torch.Tensor) -> torch.Tensor:
    """(..., 3 + 3J) exp-map release rows -> (..., 3 + 3J) with Euler joints and columns 0-5 zeroed."""
    joints = frames[..., 3:].unflatten(-1, (-1, 3))  # (..., J, 3)
    euler = expmap_to_euler(joints).flatten(-2)  # (..., 3J)
    euler = torch.cat((torch.zeros_like(frames[..., :3]), euler), dim=-1)
    euler[..., :6] = 0.0
    return euler


def euler_error_per_frame(
    pred: torch.Tensor, target: torch.Tensor, reference: torch.Tensor | None = None
) -> torch.Tensor:
    """Per-frame Euler error of each window.

    Args:
        pred: (W, T, D) or (W, K, T, D) predicted exp-map release rows, un-normalised.
        target: (W, T, D) ground truth.
        reference: (W, T', D) ground-truth frames whose std selects the columns
            (default: `target`).
    Returns:
        (W, T) or (W, K, T) error per frame.
    """
    assert target.ndim == 3 and pred.shape[-2:] == target.shape[-2:], (
        f"pred {tuple(pred.shape)} does not match target {tuple(target.shape)}"
    )
    reference = target if reference is None else reference
    target_euler = release_to_euler(target)  # (W, T, D)
    reference_euler = release_to_euler(reference)  # (W, T', D)
    mask = reference_euler.std(dim=1, correction=0) > STD_THRESHOLD  # (W, D)
    pred_euler = release_to_euler(pred)
    if pred.ndim == 4:
        target_euler, mask = target_euler[:, None], mask[:, None]
    diff = (pred_euler - target_euler) * mask[..., None, :]
    return diff.square().sum(-1).sqrt()


class EulerAngleError(Metric):
    """Mean per-frame Euler-angle error over windows; best of K when given K samples.

    `update(pred, target, reference=None)` with pred (W, T, D) or (W, K, T, D)
    and target (W, T, D) exp-map release rows; `compute()` returns (T,).
    """

    full_state_update = False
    higher_is_better = False
    error_sum: torch.Tensor  # states (add_state)
    windows: torch.Tensor

    def __init__(self, n_frames: int, **kwargs):
        super().__init__(**kwargs)
        self.n_frames = n_frames
        self.add_state("error_sum", torch.zeros(n_frames, dtype=torch.float64), dist_reduce_fx="sum")
        self.add_state("windows", torch.zeros((), dtype=torch.float64), dist_reduce_fx="sum")

    def update(self, pred: torch.Tensor, target: torch.Tensor, reference: torch.Tensor | None = None) -> None:
        pred, target = pred.double(), target.double()
        reference = None if reference is None else reference.double()
        assert target.shape[1] == self.n_frames, f"expected {self.n_frames} frames, got {target.shape[1]}"
        error = euler_error_per_frame(pred, target, reference)  # (W, T) or (W, K, T)
        if error.ndim == 3:
            best = error.mean(-1).argmin(-1)  # (W,)
            error = error[torch.arange(error.shape[0], device=error.device), best]
        self.error_sum += error.sum(0)
        self.windows += error.shape[0]

    def compute(self) -> torch.Tensor:
        return self.error_sum / self.windows
