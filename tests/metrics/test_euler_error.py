"""Euler-angle error and best-of-K on small cases worked out by hand (SPEC 4.1, 5)."""

from __future__ import annotations

import torch

from stochmotion.metrics.euler_error import EulerAngleError, euler_error_per_frame


def frames_rotating_about_z(angles, root_rotation=(0.0, 0.0, 0.0)) -> torch.Tensor:
    """(T, 9) release rows: root translation, root rotation, one joint turning about z."""
    rows = torch.zeros(len(angles), 9, dtype=torch.float64)
    rows[:, 3:6] = torch.tensor(root_rotation, dtype=torch.float64)
    rows[:, 8] = torch.tensor(angles, dtype=torch.float64)
    return rows


def test_error_is_the_angle_difference_for_a_single_axis():
    # A rotation about z alone has Euler angles (0, 0, +-angle): the error is |a - b| per frame.
    target = frames_rotating_about_z([0.1, 0.3, 0.6])[None]
    pred = frames_rotating_about_z([0.2, 0.0, 0.6], root_rotation=(0.5, -0.2, 0.9))[None]  # root ignored
    error = euler_error_per_frame(pred, target)
    torch.testing.assert_close(error, torch.tensor([[0.1, 0.3, 0.0]], dtype=torch.float64), atol=1e-6, rtol=0)


def test_columns_constant_in_the_reference_are_not_evaluated():
    target = frames_rotating_about_z([0.1, 0.3, 0.6])[None]
    pred = frames_rotating_about_z([0.2, 0.0, 0.6])[None]
    constant_reference = frames_rotating_about_z([0.4, 0.4, 0.4])[None]
    assert euler_error_per_frame(pred, target, constant_reference).abs().max() == 0


def test_metric_averages_windows_and_keeps_the_best_of_k():
    target = torch.stack([frames_rotating_about_z([0.1, 0.3]), frames_rotating_about_z([0.0, 0.4])])  # (W=2, T=2, 9)
    samples = torch.stack(
        [
            torch.stack(
                [frames_rotating_about_z([0.2, 0.0]), frames_rotating_about_z([0.15, 0.8])]
            ),  # errors (.1,.3) (.05,.5)
            torch.stack(
                [frames_rotating_about_z([0.0, 0.4]), frames_rotating_about_z([1.0, 1.0])]
            ),  # errors (0,0) (1,.6)
        ]
    )  # (W, K=2, T, 9)
    metric = EulerAngleError(n_frames=2)
    metric.update(samples, target)
    # Window 1 keeps sample 1 (mean 0.2 < 0.275) even though sample 2 is better at frame 0.
    torch.testing.assert_close(metric.compute(), torch.tensor([0.05, 0.15], dtype=torch.float64), atol=1e-6, rtol=0)

    single = EulerAngleError(n_frames=2)
    single.update(samples[:, 1], target)
    single.update(samples[:, 1], target)  # accumulates over updates
    torch.testing.assert_close(single.compute(), torch.tensor([0.525, 0.55], dtype=torch.float64), atol=1e-6, rtol=0)
