"""Best-of-K displacement errors: ADE, FDE and their multimodal forms MMADE, MMFDE (SPEC 5).

Positions are taken in the layout of `common.position_layout` (17 joints, root-relative,
root dropped: a 48-value pose on Human3.6M, metres). Per frame the error of a sample is the
L2 norm of the difference of the two 48-value vectors (DLow, Yuan and Kitani 2020):

    ADE = min_k mean_t |x_k,t - y_t|        FDE = min_k |x_k,T - y_T|

averaged over conditions. The multimodal forms (introduced with DLow) compare the K samples
of a condition with every test future whose last observed pose lies within `threshold`
(0.5, strictly less, distance between the 48-value last observed poses) of the condition's
own, take the best of K against each, and average over those futures:

    MMADE = mean_m min_k mean_t |x_k,t - y^m_t|        MMFDE likewise on the last frame.

The condition's own future is always among them (distance 0), so a condition without
neighbours counts with its ordinary ADE/FDE, as in DLow (BeLFusion leaves such conditions
out instead). `multimodal_futures` groups the futures over the whole test set.
"""

from __future__ import annotations

from collections.abc import Sequence

import torch

from stochmotion.metrics.common import PerConditionStatistic, position_layout
from stochmotion.skeleton import H36M_POSITION_JOINTS

MULTIMODAL_THRESHOLD = 0.5


def best_of_k_displacement(pred: torch.Tensor, futures: torch.Tensor, final: bool) -> torch.Tensor:
    """Best-of-K average (or final) displacement of every sample set against every future.

    Args:
        pred: (B, K, T, J', 3) samples in the position layout.
        futures: (B, M, T, J', 3) futures to compare with, in the same layout.
        final: use the last frame only (FDE) instead of the mean over frames (ADE).
    Returns:
        (B, M): per condition and future, min over k of the displacement.
    """
    if final:
        pred, futures = pred[:, :, -1:], futures[:, :, -1:]
    # Per frame, distances between the K samples and the M futures, (B, T, K, M), without
    # materialising the (B, M, K, T, D) differences; the direct form keeps exact matches at 0.
    per_frame = torch.cdist(
        pred.flatten(-2).transpose(1, 2),  # (B, T, K, D)
        futures.flatten(-2).transpose(1, 2),  # (B, T, M, D)
        compute_mode="donot_use_mm_for_euclid_dist",
    )
    return per_frame.mean(1).amin(1)  # (B, K, M) -> (B, M)


class _Displacement(PerConditionStatistic):
    """Shared layout handling of the four displacement metrics; `final` picks FDE over ADE."""

    final = False
    higher_is_better = False

    def __init__(self, joints: Sequence[int] = H36M_POSITION_JOINTS, root: int = 0, **kwargs):
        super().__init__(**kwargs)
        self.joints, self.root = tuple(int(j) for j in joints), int(root)

    def _layout(self, positions: torch.Tensor) -> torch.Tensor:
        return position_layout(positions.double(), self.joints, self.root)

    def _check_pred(self, pred_pos: torch.Tensor) -> None:
        assert pred_pos.ndim == 5 and pred_pos.shape[-1] == 3, (
            f"{type(self).__name__} expects position samples (B, K, T, J, 3), got {tuple(pred_pos.shape)}"
        )

    def compute(self) -> torch.Tensor:
        return self._mean()


class ADE(_Displacement):
    """Best-of-K average displacement error, metres (SPEC 5).

    `update(pred_pos, gt_pos)`: pred_pos (B, K, T, J, 3), gt_pos (B, T, J, 3), J the full
    skeleton or already len(joints) (see `APD` for `joints` and `root`). `compute()` -> scalar.
    """

    def update(self, pred_pos: torch.Tensor, gt_pos: torch.Tensor) -> None:
        self._check_pred(pred_pos)
        assert gt_pos.shape == pred_pos.shape[:1] + pred_pos.shape[2:], (
            f"ground truth {tuple(gt_pos.shape)} does not match samples {tuple(pred_pos.shape)}"
        )
        futures = self._layout(gt_pos)[:, None]  # (B, 1, T, J', 3)
        self._add(best_of_k_displacement(self._layout(pred_pos), futures, self.final)[:, 0])


class FDE(ADE):
    """Best-of-K final displacement error (last predicted frame), metres (SPEC 5); API of `ADE`."""

    final = True


class MMADE(_Displacement):
    """Multimodal best-of-K average displacement error, metres (SPEC 5).

    `update(pred_pos, multimodal_futures)`: pred_pos (B, K, T, J, 3) and a list of B tensors
    (M_b, T, J, 3), the futures grouped with each condition (see `multimodal_futures`), each
    holding the condition's own future. `compute()` -> scalar.
    """

    def update(self, pred_pos: torch.Tensor, multimodal_futures: Sequence[torch.Tensor]) -> None:
        self._check_pred(pred_pos)
        assert len(multimodal_futures) == pred_pos.shape[0], (
            f"{len(multimodal_futures)} sets of multimodal futures for {pred_pos.shape[0]} conditions"
        )
        pred = self._layout(pred_pos)  # (B, K, T, J', 3)
        values = []
        for b, futures in enumerate(multimodal_futures):  # ragged: M_b differs per condition
            assert futures.ndim == 4 and futures.shape[0] > 0 and futures.shape[1:] == pred_pos.shape[2:], (
                f"multimodal futures of condition {b}: expected (M, {', '.join(map(str, pred_pos.shape[2:]))}) "
                f"with M >= 1, got {tuple(futures.shape)}"
            )
            futures = self._layout(futures.to(pred.device))[None]  # (1, M_b, T, J', 3)
            values.append(best_of_k_displacement(pred[b : b + 1], futures, self.final).mean())
        if values:
            self._add(torch.stack(values))


class MMFDE(MMADE):
    """Multimodal best-of-K final displacement error, metres (SPEC 5); API of `MMADE`."""

    final = True


def multimodal_indices(
    last_observed: torch.Tensor,
    threshold: float = MULTIMODAL_THRESHOLD,
    joints: Sequence[int] = H36M_POSITION_JOINTS,
    root: int = 0,
) -> list[torch.Tensor]:
    """For each test window, the windows whose last observed pose lies within `threshold`.

    Args:
        last_observed: (N, J, 3) last observed pose of every test window, metres.
        threshold: strict bound on the distance between two poses in the position layout
            (48 values on Human3.6M); must be positive, so each window is in its own group.
    Returns:
        N int64 tensors of window indices, ascending, each holding its own index.
    """
    assert threshold > 0, f"threshold must be positive, got {threshold}"
    assert last_observed.ndim == 3 and last_observed.shape[-1] == 3, (
        f"expected last observed poses (N, J, 3), got {tuple(last_observed.shape)}"
    )
    poses = position_layout(last_observed.double(), joints, root).flatten(1)  # (N, 48)
    close = torch.cdist(poses, poses, compute_mode="donot_use_mm_for_euclid_dist") < threshold
    close.fill_diagonal_(True)
    _, cols = close.nonzero(as_tuple=True)  # row-major, so grouped by row
    return list(cols.split(close.sum(1).tolist()))


def multimodal_futures(
    last_observed: torch.Tensor,
    futures: torch.Tensor,
    threshold: float = MULTIMODAL_THRESHOLD,
    joints: Sequence[int] = H36M_POSITION_JOINTS,
    root: int = 0,
) -> list[torch.Tensor]:
    """Group the test set's futures by the last observed pose (SPEC 5, MMADE / MMFDE).

    Args:
        last_observed: (N, J, 3) last observed pose of every test window, metres.
        futures: (N, T, J, 3) the ground-truth future of every window.
        threshold, joints, root: as in `multimodal_indices`.
    Returns:
        N tensors (M_i, T, J, 3): the futures of the windows close to window i, its own
        included, in the input's layout and dtype. Each is a copy; on a large test set, hold
        `multimodal_indices` instead and index `futures` per batch.
    """
    assert futures.ndim == 4 and futures.shape[0] == last_observed.shape[0], (
        f"futures {tuple(futures.shape)} do not match last observed poses {tuple(last_observed.shape)}"
    )
    return [futures[i] for i in multimodal_indices(last_observed, threshold, joints, root)]
