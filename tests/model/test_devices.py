"""Device handling, checked without a GPU: every scheme's steps and sampling on `meta`.

The model and the batch are moved to PyTorch's `meta` device (shapes, dtypes and devices, no
data), where a training step (forward, losses, backward, Adam's step), a validation step,
`initial_states` and `sample` (K samples, index sets, per-step noise, teacher-forcing coins) run
for every scheme of conf/conditioning/, its ablations included (`stochmotion.methods.schemes`,
composed as train.py composes them, so a new scheme is checked without a change here). Why
`meta`, and what `DeviceGuard` adds to it: tests/device_guard.py. The metrics on the device:
tests/model/test_device_metrics.py.

Negative tests plant each kind of fault (a CPU `torch.randn` in a scheme hook, `.item()` in
the losses, `.cpu()` in the forward kinematics, Mix-and-Match's former read of its curriculum
`float(self.c)`, a CPU generator, a CPU index set) and check that the run fails naming it.

What cannot run on the device, and why:

- Lightning's logging. Without a Trainer `self.log` only warns and returns (nothing to check);
  with one, its result collection and the loggers turn the values into Python numbers, reads
  of device memory by design, at the logging interval. The tests replace `log`/`log_dict` by a
  recorder that checks what the step hands over: Python numbers or one-element tensors on the
  model's device, computed without a host read.
- Adam keeps its step count as a host scalar (torch.optim, `capturable=False`): the optimizer
  step runs under a guard that allows 0-d CPU tensors; parameters and moments stay on the device.
- The forward kinematics' offset cache does run: `Skeleton.offsets_like` uploads the offsets
  once per (device, dtype) and caches the copy. Under FakeTensorMode it could not (a fake tensor
  would be cached in the module-level skeleton, outside its mode); on meta the cached copy is
  a meta tensor, which the fixture `forget_meta_offsets` (tests/device_guard.py) removes from
  the shared skeletons.
- The compiled path (`model.compile`) is not run: inductor generates no kernels for meta.
- Host-side by design, not per step: `noise_weight_norms` and `noise_weight_ratio` (Python
  floats for the reports), `in_final_form` (read once per checkpoint).
"""

from __future__ import annotations

import functools
import numbers
from collections.abc import Callable
from types import SimpleNamespace
from typing import Any, cast

import pytest
import torch
from device_guard import (  # forget_meta_offsets: autouse, imported to apply here
    CHECKOUT,
    META,
    B,
    DeviceError,
    DeviceGuard,
    H,
    J,
    K,
    MetaGenerator,
    T,
    forget_meta_offsets,  # noqa: F401
    t,
)
from hydra import compose, initialize_config_dir
from omegaconf import OmegaConf
from torch import Tensor

from stochmotion import methods
from stochmotion.conditioning import Conditioning
from stochmotion.geometry import quat_normalize
from stochmotion.mixmatch import MixAndMatch
from stochmotion.model import Backbone
from stochmotion.training.callbacks import RNGState

CONF = CHECKOUT / "conf"
SCHEMES = methods.schemes(conf=CONF, ablations=True)  # every conf/conditioning/*.yaml, ablations too


# ------------------------------------------------------------------------------------ helpers


@functools.cache
def scheme_config(name: str) -> dict:
    """conf/conditioning/<name>.yaml as train.py composes it (an ablation's `defaults:` merged in)."""
    with initialize_config_dir(config_dir=str(CONF), version_base="1.3"):
        cfg = compose("train", overrides=[f"conditioning={name}"])
    return cast(dict, OmegaConf.to_container(cfg.conditioning, resolve=True))


def build(name: str) -> Backbone:
    """The scheme as train.py builds it (`report:` block included, as tests/model/test_backbone.py's
    `make`), small, mid-curriculum at step 0 (Mix-and-Match replaces c = n/2 of I0), on meta."""
    torch.manual_seed(0)
    config = scheme_config(name)
    curriculum = {"start_step": -4, "end_step": 4}  # fraction 0.5 at global step 0 (no Trainer: step 0)
    return Backbone(config, skeleton="h36m", n_predicted=T, hidden_size=H, curriculum=curriculum).to(META)


def meta_batch() -> dict[str, Tensor]:
    return {
        "observed": quat_normalize(torch.randn(B, t, J, 4, device=META)),
        "future": quat_normalize(torch.randn(B, T, J, 4, device=META)),
    }


def record_logs(model: Backbone, monkeypatch: pytest.MonkeyPatch) -> dict[str, Any]:
    """Replace `log`/`log_dict` by a recorder that checks what the step hands to Lightning.

    Without a Trainer, Lightning's `log` only warns and returns; with one, its loggers read the
    values into Python numbers by design (see the module docstring). What is checked here is
    the step's side: numbers, or one-element tensors on the model's device.
    """
    logged: dict[str, Any] = {}

    def log(name: str, value: Any, **options: Any) -> None:
        assert isinstance(value, numbers.Number) or (
            isinstance(value, Tensor) and value.device == model.device and value.numel() == 1
        ), f"{name} is logged as {type(value).__name__} on {getattr(value, 'device', 'the host')}"
        logged[name] = value

    def log_dict(values: dict[str, Any], **options: Any) -> None:
        for name, value in values.items():
            log(name, value)

    monkeypatch.setattr(model, "log", log)
    monkeypatch.setattr(model, "log_dict", log_dict)
    return logged


def prior_options(model: Backbone) -> list[dict[str, bool]]:
    """The sampling variants: the index-set schemes also with shared index sets or shared noise."""
    if not model.conditioning.samples_index_sets:
        return [{}]
    return [{}, {"share_indices": True}, {"share_noise": True}]


def training_step(model: Backbone, batch: dict[str, Tensor]) -> tuple[Tensor, DeviceGuard]:
    """One training step as Lightning runs it: step, backward, the pre-step hook, Adam's step."""
    optimizer = model.configure_optimizers()
    guard = DeviceGuard(META)
    with guard:
        loss = model.training_step(batch, 0)
        loss.backward()
        model.on_before_optimizer_step(optimizer)
    with DeviceGuard(META, host_scalars=True):  # Adam's step count is a host scalar by design
        optimizer.step()
        optimizer.zero_grad()
    return loss, guard


# ------------------------------------------------------------------------------ the schemes


@pytest.mark.parametrize("name", SCHEMES)
def test_training_step_on_the_device(name: str, monkeypatch: pytest.MonkeyPatch) -> None:
    model = build(name)
    logged = record_logs(model, monkeypatch)
    scheme = model.conditioning
    grads_seen: list[torch.device] = []

    def seen(p: Tensor) -> None:
        assert p.grad is not None
        grads_seen.append(p.grad.device)

    for p in model.parameters():
        if p.requires_grad:
            p.register_post_accumulate_grad_hook(seen)
    assert model.teacher_forcing(model.current_epoch) > 0.0  # so the coins are drawn
    loss, guard = training_step(model, meta_batch())
    assert loss.device == META and loss.shape == ()
    assert grads_seen and set(grads_seen) == {META}
    moved = [p for p in model.parameters() if p.device != META]
    assert not moved, f"{len(moved)} parameters left the device"
    assert {"train/loss", "train/rot", "train/skl", "train/kl", "train/grad_norm", "schedule/p_tf"} <= set(logged)
    assert ("rand", (T, B, 1)) in guard.draws  # the teacher-forcing coins, on the device
    if scheme.step_input_size:
        assert ("randn", (T, B, scheme.step_input_size)) in guard.draws  # the per-step noise
    if scheme.samples_index_sets:
        assert isinstance(scheme, MixAndMatch)
        assert ("rand", (H,)) in guard.draws  # one index set for the mini-batch
        assert scheme.last_indices is not None and scheme.last_indices.device == META
        assert scheme.host_c is not None and 0 < scheme.host_c < scheme.n_sampled  # mid-curriculum
        assert logged["schedule/curriculum_c"] == scheme.host_c
        assert scheme.c.device == META
    cached = [value for key, value in model.skeleton._offsets_cache.items() if key[0] == META]
    assert cached and all(value.device == META for value in cached)  # the offsets, uploaded once


@pytest.mark.parametrize("name", SCHEMES)
def test_training_step_with_the_shared_generator_of_ddp(name: str, monkeypatch: pytest.MonkeyPatch) -> None:
    """Under DDP, RNGState gives the scheme a generator for the draws all ranks share: it is made
    on the model's device, and the step draws from it there."""
    model = build(name)
    record_logs(model, monkeypatch)
    requested: list[torch.device] = []

    def generator(device: torch.device | str | None = None) -> torch.Generator:
        requested.append(torch.device(device or "cpu"))
        return MetaGenerator()

    trainer = SimpleNamespace(world_size=2, global_step=3, current_epoch=0, global_rank=0)
    with monkeypatch.context() as patch:
        patch.setattr(torch, "Generator", generator)
        RNGState(seed=0).on_train_batch_start(trainer, model, None, batch_idx=1)
    assert requested == [META]
    assert isinstance(model.conditioning.shared_generator, MetaGenerator)
    training_step(model, meta_batch())
    RNGState(seed=0).on_train_end(trainer, model)
    assert model.conditioning.shared_generator is None


@pytest.mark.parametrize("name", SCHEMES)
def test_validation_step_on_the_device(name: str, monkeypatch: pytest.MonkeyPatch) -> None:
    model = build(name)
    logged = record_logs(model, monkeypatch)
    with torch.no_grad(), DeviceGuard(META):
        model.validation_step(meta_batch(), 0)
    assert {"val/rot", "val/skl", "val/kl", "val/elbo"} <= set(logged)
    assert all(value.device == META for value in logged.values())


@pytest.mark.parametrize("name", SCHEMES)
def test_sampling_on_the_device(name: str) -> None:
    model = build(name).eval()
    scheme = model.conditioning
    observed = meta_batch()["observed"]
    for options in prior_options(model):
        guard = DeviceGuard(META)
        with guard:
            samples = model.sample(observed, K, **options)
            states = model.initial_states(observed, K, **options)
        assert samples.quaternions.shape == (B, K, T, J, 4) and samples.quaternions.device == META, options
        assert samples.positions.shape == (B, K, T, J, 3) and samples.positions.device == META, options
        assert states.shape == (B, K, H) and states.device == META, options
        if scheme.step_input_size:
            assert ("randn", (T, B * K, scheme.step_input_size)) in guard.draws  # noise at every step
        if scheme.samples_index_sets:  # an index set per sample, or one per condition
            sets = B if options.get("share_indices") else B * K
            assert ("rand", (sets, H)) in guard.draws, (options, guard.draws)


# ------------------------------------------------------------------------- the check can fail


def _plant_cpu_noise_in_the_posterior(monkeypatch: pytest.MonkeyPatch, model: Backbone) -> None:
    hook = model.conditioning.posterior

    def planted_posterior(h_t: Tensor, h_future: Tensor | None) -> Any:
        h_z, kl = hook(h_t, h_future)
        return h_z + torch.randn(h_z.shape[-1]), kl  # a draw on the host, from the host stream

    monkeypatch.setattr(model.conditioning, "posterior", planted_posterior)


@pytest.mark.parametrize("name", SCHEMES)
def test_a_host_tensor_in_a_scheme_hook_is_named(name: str, monkeypatch: pytest.MonkeyPatch) -> None:
    model = build(name)
    record_logs(model, monkeypatch)
    _plant_cpu_noise_in_the_posterior(monkeypatch, model)
    with pytest.raises(DeviceError, match=r"torch\.randn made a cpu tensor \(16,\) at tests/model/test_devices\.py:"):
        training_step(model, meta_batch())


def _planted_item(monkeypatch: pytest.MonkeyPatch, model: Backbone) -> None:
    losses = model.network.losses

    def planted_losses(predicted: Tensor, future: Tensor, kl: Tensor) -> dict[str, Tensor]:
        terms = losses(predicted, future, kl)
        print("rot", terms["rot"].item())  # a host synchronisation in every step
        return terms

    monkeypatch.setattr(model.network, "losses", planted_losses)


def _planted_cpu_positions(monkeypatch: pytest.MonkeyPatch, model: Backbone) -> None:
    positions = model.network.positions
    monkeypatch.setattr(model.network, "positions", lambda quaternions: positions(quaternions.cpu()))


def _planted_curriculum_read(monkeypatch: pytest.MonkeyPatch, model: Backbone) -> None:
    """Mix-and-Match's schedule_state as it was: the buffer read back at every step."""
    scheme = model.conditioning
    assert isinstance(scheme, MixAndMatch)
    monkeypatch.setattr(scheme, "schedule_state", lambda: {"curriculum_c": float(scheme.c)})


def _planted_cpu_generator(monkeypatch: pytest.MonkeyPatch, model: Backbone) -> None:
    monkeypatch.setattr(model.conditioning, "shared_generator", torch.Generator())


def _planted_cpu_index_set(monkeypatch: pytest.MonkeyPatch, model: Backbone) -> None:
    """A fixed index set kept on the host: meta's gather takes a CPU index without a word."""
    indices, complement = torch.arange(H // 2), torch.arange(H // 2, H)
    monkeypatch.setattr(model.conditioning, "draw_indices", lambda *args, **kwargs: (indices, complement))


PLANTS: dict[str, tuple[str, Callable[[pytest.MonkeyPatch, Backbone], None], str, str]] = {
    # fault: (scheme, plant, what is run, the message it must fail with)
    "item in the losses": ("none", _planted_item, "train", r"host read Tensor\.item .* in planted_losses"),
    "cpu in the forward kinematics": (
        "walker",
        _planted_cpu_positions,
        "sample",
        r"host read Tensor\.cpu .* in <lambda>",
    ),
    "the former curriculum read": ("mixmatch", _planted_curriculum_read, "train", r"host read Tensor\.__float__"),
    "a cpu generator": (
        "mixmatch",
        _planted_cpu_generator,
        "train",
        r"torch\.rand draws from a cpu generator .* at src/stochmotion/mixmatch\.py:\d+ in draw_indices",
    ),
    "a cpu index set": (
        "yan",
        _planted_cpu_index_set,
        "validate",
        r"Tensor\.expand is given a cpu tensor \(8,\) at src/stochmotion/conditioning\.py:\d+ in resample",
    ),
}


@pytest.mark.parametrize("fault", PLANTS)
def test_a_planted_fault_is_named(fault: str, monkeypatch: pytest.MonkeyPatch) -> None:
    name, plant, run, message = PLANTS[fault]
    model = build(name)
    record_logs(model, monkeypatch)
    plant(monkeypatch, model)
    with pytest.raises(DeviceError, match=message):
        if run == "train":
            training_step(model, meta_batch())
        elif run == "validate":
            with torch.no_grad(), DeviceGuard(META):
                model.validation_step(meta_batch(), 0)
        else:  # the samples' positions are computed when read
            with DeviceGuard(META):
                assert model.sample(meta_batch()["observed"], K).positions is not None


def test_the_guard_names_the_place_of_every_refusal() -> None:
    """A host tensor meeting a device tensor, a host read, and meta's own refusal (a size that
    depends on the data), each with the op and the place."""
    host, device = torch.zeros(3, 4), torch.zeros(3, 4, device=META)
    with pytest.raises(
        DeviceError, match=r"Tensor\.add is given a cpu tensor \(3, 4\) at tests/model/test_devices\.py"
    ):
        with DeviceGuard(META):
            device + host
    with pytest.raises(DeviceError, match=r"host read Tensor\.numpy of a meta tensor \(3, 4\) at tests/model/"):
        with DeviceGuard(META):
            device.numpy()
    with pytest.raises(DeviceError, match=r"nonzero failed: .* at tests/model/test_devices\.py:\d+ in test_the_guard"):
        with DeviceGuard(META):
            device.nonzero()


def test_the_curriculum_is_read_back_once_after_a_load() -> None:
    """Mix-and-Match logs c as the host set it; a loaded state dict is read back once, not per step."""
    trained, fresh = MixAndMatch(H, 4 * J), MixAndMatch(H, 4 * J)
    trained.set_variation(1.0)
    assert fresh.schedule_state() == {"curriculum_c": 0.0}
    fresh.load_state_dict(trained.state_dict())
    assert fresh.host_c is None
    assert fresh.schedule_state() == {"curriculum_c": float(trained.n_sampled)} == trained.schedule_state()
    assert fresh.host_c == trained.n_sampled


def test_every_scheme_is_checked() -> None:
    assert set(SCHEMES) >= {"mixmatch", "yan", "walker", "barsoum", "none"} | set(methods.schemes(conf=CONF))
    for name in SCHEMES:
        assert isinstance(build(name).conditioning, Conditioning)
