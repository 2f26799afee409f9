"""CMD (BeLFusion) on motions whose per-frame displacement is worked out by hand."""

from __future__ import annotations

import pytest
import torch

from stochmotion.metrics.cmd import CMD, frame_motion

f64 = torch.float64


def moving(steps: list[float], joints: int = 17) -> torch.Tensor:
    """(T = len(steps) + 1, joints, 3) poses in the 17-joint layout whose non-root joints all
    move along x by steps[t] between frames t and t + 1 (the root stays put)."""
    x = torch.cat([torch.zeros(1, dtype=f64), torch.tensor(steps, dtype=f64).cumsum(0)])
    pos = torch.zeros(len(x), joints, 3, dtype=f64)
    pos[:, 1:, 0] = x[:, None]
    return pos


def test_frame_motion_is_the_mean_over_joints_of_the_displacement():
    pos = torch.zeros(2, 4, 3, dtype=f64)
    pos[1, 0] = torch.tensor([3.0, 4.0, 0.0])  # one of four joints moves by 5
    torch.testing.assert_close(frame_motion(pos), torch.tensor([1.25], dtype=f64))


def test_cmd_of_one_class():
    # T = 3 frames, K = 2 samples. Sample 0 moves 1 then 1, sample 1 moves 0 then 2:
    # M~ = (0.5, 1.5). The ground truth moves 1 then 1: M = 1.
    # CMD = (T - 1) |0.5 - 1| + (T - 2) |1.5 - 1| = 2 * 0.5 + 1 * 0.5 = 1.5.
    pred = torch.stack([moving([1.0, 1.0]), moving([0.0, 2.0])])[None]  # (1, 2, 3, 17, 3)
    metric = CMD(n_frames=3)
    metric.update(pred, moving([1.0, 1.0])[None])
    result = metric.compute()
    torch.testing.assert_close(result["cmd"], torch.tensor(1.5, dtype=f64))
    torch.testing.assert_close(result["motion"], torch.tensor([[0.5, 1.5]], dtype=f64))
    # torchmetrics squeezes one-element outputs, so with one class per_class and reference are scalars
    torch.testing.assert_close(result["reference"], torch.tensor(1.0, dtype=f64))


def test_cmd_pools_each_class_then_weights_classes_by_their_conditions():
    still, fast = moving([0.0, 0.0]), moving([2.0, 2.0])
    pred = torch.stack(
        [
            torch.stack([moving([1.0, 1.0]), moving([0.0, 2.0])]),  # class 0: CMD 1.5 (above)
            torch.stack([still, still]),  # class 1, condition A
            torch.stack([fast, fast]),  # class 1, condition B
        ]
    )  # (B=3, K=2, T=3, 17, 3)
    gt = torch.stack([moving([1.0, 1.0]), fast, still])
    # Class 1 pools before comparing: M~ = (1, 1) and M = (2 + 2 + 0 + 0) / 4 = 1, so CMD_1 = 0
    # although each condition on its own moves at the wrong speed.
    metric = CMD(n_frames=3, num_classes=3)
    metric.update(pred, gt, torch.tensor([0, 1, 1]))
    result = metric.compute()
    torch.testing.assert_close(result["cmd"], torch.tensor(1.5 / 3, dtype=f64))  # (1 * 1.5 + 2 * 0) / 3
    torch.testing.assert_close(result["per_class"][:2], torch.tensor([1.5, 0.0], dtype=f64))
    assert result["per_class"][2].isnan()  # class 2 never seen: left out of the weighting


def test_cmd_checks_its_inputs():
    pred = torch.zeros(1, 2, 3, 17, 3)
    with pytest.raises(AssertionError, match="classes are needed"):
        CMD(n_frames=3, num_classes=2).update(pred, torch.zeros(1, 3, 17, 3))
    with pytest.raises(AssertionError, match=r"\(B, K, 4, J, 3\)"):
        CMD(n_frames=4).update(pred, torch.zeros(1, 3, 17, 3))
    with pytest.raises(AssertionError, match="must lie in"):
        CMD(n_frames=3, num_classes=2).update(pred, torch.zeros(1, 3, 17, 3), torch.tensor([2]))
