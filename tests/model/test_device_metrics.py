"""The metrics on the device, checked without a GPU: each update and compute on `meta`.

Every torchmetrics class of `stochmotion.metrics` runs on the device under `DeviceGuard`
(tests/device_guard.py: why `meta`, and what the guard adds to it), or is pinned to the host
by the read that keeps it there. The schemes on the device: tests/model/test_devices.py.

What cannot run on the device, and why:

- Metrics that validate the values of their inputs with `bool(...)` (a host read): `CMD` (the
  action classes), `ConditionalInceptionScore` (rows summing to 1), `ModeCoverage` (the labels;
  its `torch.bincount` also has a data-dependent size); `mode_labels` (numpy's nearest mode) and
  `multimodal_indices` / `multimodal_futures` (`nonzero` and `tolist`: sizes that depend on the
  data). Evaluation runs all of them on the host anyway (on the float32 arrays it saves,
  `stochmotion.evaluation.scoring`; the training curves copy to the CPU first,
  `stochmotion.evaluation.curves`). `test_metrics_read_on_the_host` pins the reads down, so a
  metric that loses them moves to the device list.
"""

from __future__ import annotations

from collections.abc import Callable
from typing import Any

import pytest
import torch
from device_guard import (  # forget_meta_offsets: autouse, imported to apply here
    META,
    B,
    DeviceError,
    DeviceGuard,
    H,
    J,
    K,
    T,
    forget_meta_offsets,  # noqa: F401
    leaves,
)
from torch import Tensor

from stochmotion import metrics as M
from stochmotion.geometry import quat_normalize


def _positions(*shape: int) -> Tensor:
    return torch.randn(*shape, J, 3, device=META)


def _quaternions(*shape: int) -> Tensor:
    return quat_normalize(torch.randn(*shape, J, 4, device=META))


# Metric: (build it, the inputs of one update); inputs made on the device.
DEVICE_METRICS: dict[str, tuple[Callable[[], Any], Callable[[], tuple]]] = {
    "Diversity": (M.Diversity, lambda: (_quaternions(B, K, T),)),
    "APD": (M.APD, lambda: (_positions(B, K, T),)),
    "LatentDiversity": (M.LatentDiversity, lambda: (torch.randn(B, K, H, device=META),)),
    "ADE": (M.ADE, lambda: (_positions(B, K, T), _positions(B, T))),
    "FDE": (M.FDE, lambda: (_positions(B, K, T), _positions(B, T))),
    "MMADE": (M.MMADE, lambda: (_positions(B, K, T), [_positions(m, T) for m in (1, 2, 3)])),
    "MMFDE": (M.MMFDE, lambda: (_positions(B, K, T), [_positions(m, T) for m in (1, 2, 3)])),
    "ELBO": (M.ELBO, lambda: (torch.rand(B, device=META), torch.rand(B, device=META))),
    "EulerAngleError": (
        lambda: M.EulerAngleError(T),
        lambda: (torch.randn(B, K, T, 99, device=META), torch.randn(B, T, 99, device=META)),
    ),
    "Quality": (M.Quality, lambda: (torch.randn(B, device=META), torch.rand(B, device=META) > 0.5)),
}
# Metric: (build it, the inputs of one update, the host read that keeps it off the device).
HOST_METRICS: dict[str, tuple[Callable[[], Any], Callable[[], tuple], str]] = {
    "CMD": (
        lambda: M.CMD(n_frames=T, num_classes=2),
        lambda: (_positions(B, K, T), _positions(B, T), torch.zeros(B, dtype=torch.long, device=META)),
        "__bool__",
    ),
    "ConditionalInceptionScore": (
        M.ConditionalInceptionScore,
        lambda: (torch.rand(B, K, 5, device=META).softmax(-1),),
        "__bool__",
    ),
    "ModeCoverage": (M.ModeCoverage, lambda: (torch.zeros(B, K, dtype=torch.long, device=META),), "__bool__"),
    # its update refuses non-finite features, a read of each batch
    "FrechetDistance": (lambda: M.FrechetDistance(H), lambda: (torch.randn(B, H, device=META), True), "__bool__"),
}


def test_every_metric_is_placed() -> None:
    """Every torchmetrics class of stochmotion.metrics is checked on the device or pinned to the host."""
    classes = {name for name in M.__all__ if isinstance(getattr(M, name), type)}
    assert classes == set(DEVICE_METRICS) | set(HOST_METRICS)


@pytest.mark.parametrize("name", DEVICE_METRICS)
def test_metric_on_the_device(name: str) -> None:
    make, inputs = DEVICE_METRICS[name]
    metric = make().to(META)
    with DeviceGuard(META):
        metric.update(*inputs())
        metric.update(*inputs())
        result = metric.compute()
    values = list(leaves(result))
    assert values and all(isinstance(v, Tensor) and v.device == META for v in values), name
    assert all(state.device == META for state in metric.metric_state.values() if isinstance(state, Tensor))


@pytest.mark.parametrize("name", HOST_METRICS)
def test_metrics_read_on_the_host(name: str) -> None:
    make, inputs, read = HOST_METRICS[name]
    metric = make().to(META)
    with pytest.raises(DeviceError, match=rf"host read Tensor\.{read} .* at metrics/"):
        with DeviceGuard(META):
            metric.update(*inputs())
