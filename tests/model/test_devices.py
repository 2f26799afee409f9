"""Device handling, checked without a GPU: every scheme's steps and sampling, and the metrics, on `meta`.

The model and the batch are moved to PyTorch's `meta` device (shapes, dtypes and devices, no
data), where a training step (forward, losses, backward, Adam's step), a validation step,
`initial_states` and `sample` (K samples, index sets, per-step noise, teacher-forcing coins) run
for every scheme of conf/conditioning/, its ablations included (`stochmotion.methods.schemes`,
composed as train.py composes them, so a new scheme is checked without a change here).

`meta` rather than `FakeTensorMode` with device "cuda": on this CPU build of torch the fake CUDA
tensors cannot even initialise a layer (`nn.init` draws through a CUDA generator: "PyTorch is
not linked with support for cuda devices"), a fake tensor's `.cpu()` succeeds silently, and
FakeTensorMode ignores a CPU generator given to a CUDA draw. Meta refuses to mix a non-scalar
CPU tensor into a meta op ("Tensor on device cpu is not on the expected device meta!") and
refuses every host read (`.item()`, `float()`, `bool()`, `.cpu()`, `.numpy()`, `.tolist()`), as
a GPU would (a GPU answers the reads with a host synchronisation).

Meta alone misses three things, which `DeviceGuard` (a TorchFunctionMode around the calls)
adds, each failing with the op and the place in the code (file:line in function, innermost
first, the two callers after it):

- a tensor made on the host (`torch.randn(n)` without `device=`) that never meets a meta
  tensor, or meets one where meta lets a CPU tensor through (`gather`'s index): every result and
  every non-scalar input of an op must be on the model's device (`.to(device)` of a host
  constant, e.g. the skeleton's offsets, is an upload and allowed);
- a draw from a generator of another device: meta's random ops ignore their generator, and no
  generator of the meta device can be made ("META device type not an accelerator"); the guard
  compares the generator's `device` with the model's, and `MetaGenerator` (a CPU generator
  that reports the meta device, harmless since meta draws nothing) stands for a generator on
  the model's device where the code takes one (Mix-and-Match's `shared_generator`);
- a host read that meta would answer without complaint (`repr`/`format` of a device tensor).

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
  a meta tensor, which the fixture `forget_meta_offsets` removes from the shared skeletons.
- The compiled path (`model.compile`) is not run: inductor generates no kernels for meta.
- Host-side by design, not per step: `noise_weight_norms` and `noise_weight_ratio` (Python
  floats for the reports), `in_final_form` (read once per checkpoint).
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

import functools
import numbers
import traceback
from collections.abc import Callable, Iterator
from pathlib import Path
from types import SimpleNamespace
from typing import Any, cast

import pytest
import torch
from hydra import compose, initialize_config_dir
from omegaconf import OmegaConf
from torch import Tensor
from torch.overrides import TorchFunctionMode

from stochmotion import methods
from stochmotion import metrics as M
from stochmotion.conditioning import Conditioning
from stochmotion.geometry import quat_normalize
from stochmotion.mixmatch import MixAndMatch
from stochmotion.model import Backbone
from stochmotion.skeleton import CMU_SKELETON, H36M_SKELETON
from stochmotion.training.callbacks import RNGState

CHECKOUT = Path(__file__).resolve().parents[2]
THIS = Path(__file__).resolve()
CONF = CHECKOUT / "conf"
SCHEMES = methods.schemes(conf=CONF, ablations=True)  # every conf/conditioning/*.yaml, ablations too
META = torch.device("meta")
B, t, T, J, H, K = 3, 5, 7, 32, 16, 4

# Reads of device memory into the host: a synchronisation on a GPU, an error on meta.
HOST_READS = frozenset(
    {
        "item",
        "tolist",
        "numpy",
        "cpu",
        "__float__",
        "__int__",
        "__bool__",
        "__index__",
        "__complex__",
        "__array__",
        "__repr__",
        "__str__",
        "__format__",
    }
)
TRANSFERS = frozenset({"to", "copy_", "cuda", "type_as"})  # may take a host tensor: an upload
# Reads of a tensor's metadata (properties, sizes), held on the host whatever the device.
METADATA = frozenset(
    {"__get__", "__set__", "size", "dim", "ndimension", "numel", "nelement", "stride", "is_contiguous"}
)
RANDOM = frozenset(
    {
        "rand",
        "randn",
        "randint",
        "randperm",
        "rand_like",
        "randn_like",
        "randint_like",
        "bernoulli",
        "bernoulli_",
        "multinomial",
        "normal",
        "normal_",
        "uniform_",
        "exponential_",
        "random_",
    }
)
GUARD_FRAMES = frozenset({"__torch_function__", "_fail", "place"})


class DeviceError(AssertionError):
    """A tensor, a generator or a read on the wrong side of the device boundary, with its place."""


class MetaGenerator(torch.Generator):
    """A generator "on the meta device": a CPU generator reporting meta (meta ops draw nothing).

    No generator of the meta device can be made, and meta's random ops ignore the one they are
    given; the guard reads `device` at the Python call, where this object is still itself.
    """

    @property
    def device(self) -> torch.device:  # type: ignore[override]
        return META


def place() -> str:
    """The innermost frames of the checkout on the stack (library frames skipped), innermost first."""
    frames = []
    for frame in reversed(traceback.extract_stack()):
        if frame.filename.startswith("<"):  # <frozen runpy>, <string>
            continue
        path = Path(frame.filename).resolve()
        if CHECKOUT not in path.parents or ".venv" in path.parts:
            continue
        if path == THIS and frame.name in GUARD_FRAMES:
            continue
        frames.append(f"{path.relative_to(CHECKOUT)}:{frame.lineno} in {frame.name}")
        if len(frames) == 3:
            break
    return " <- ".join(frames) or "(no frame of the checkout)"


def describe(func: Callable) -> str:
    name = getattr(func, "__name__", repr(func))
    owner = getattr(func, "__qualname__", name).rpartition(".")[0]
    if owner in ("_VariableFunctionsClass", ""):
        return f"torch.{name}"
    if owner in ("TensorBase", "Tensor"):
        return f"Tensor.{name}"
    return f"{getattr(func, '__module__', None) or 'torch'}.{name}"


def leaves(value: Any) -> Iterator[Any]:
    if isinstance(value, (list, tuple)):
        for item in value:
            yield from leaves(item)
    elif isinstance(value, dict):
        for item in value.values():
            yield from leaves(item)
    else:
        yield value


class DeviceGuard(TorchFunctionMode):
    """Fails, naming the place, on a host tensor, a generator of another device or a host read.

    host_scalars: allow 0-d host tensors (Adam's step count). `draws` records the random
    draws taken, (op, result shape), so a test can check that they happened on the device.
    """

    def __init__(self, device: torch.device, host_scalars: bool = False):
        super().__init__()
        self.device, self.host_scalars = device, host_scalars
        self.draws: list[tuple[str, tuple[int, ...]]] = []

    def _fail(self, message: str) -> None:
        raise DeviceError(f"{self.device} device check: {message} at {place()}")

    def __torch_function__(self, func, types, args=(), kwargs=None):
        kwargs = kwargs or {}
        name, inputs = getattr(func, "__name__", ""), list(leaves((args, kwargs)))
        first = args[0] if args else None
        if name in HOST_READS and isinstance(first, Tensor) and first.device == self.device:
            self._fail(f"host read {describe(func)} of a {self.device} tensor {tuple(first.shape)}")
        for generator in inputs:
            if isinstance(generator, torch.Generator) and generator.device != self.device:
                self._fail(f"{describe(func)} draws from a {generator.device} generator for the {self.device} model")
        if name not in TRANSFERS and name not in METADATA:
            for x in inputs:
                if isinstance(x, Tensor) and x.device != self.device and x.dim() > 0:
                    self._fail(f"{describe(func)} is given a {x.device} tensor {tuple(x.shape)}")
        try:
            out = func(*args, **kwargs)
        except DeviceError:
            raise
        except Exception as error:  # meta's own refusals: a mixed device, a copy out of meta
            message = (str(error).strip().splitlines() or [type(error).__name__])[0]
            raise DeviceError(f"{self.device} device check: {describe(func)} failed: {message} at {place()}") from error
        for x in leaves(out):
            if isinstance(x, Tensor) and x.device != self.device and not (self.host_scalars and x.dim() == 0):
                self._fail(f"{describe(func)} made a {x.device} tensor {tuple(x.shape)}")
        if name in RANDOM and isinstance(out, Tensor):
            self.draws.append((name, tuple(out.shape)))
        return out


# ------------------------------------------------------------------------------------ helpers


@pytest.fixture(autouse=True)
def forget_meta_offsets() -> Iterator[None]:
    """The skeletons are module-level singletons: drop the meta copies their offset cache gains."""
    yield
    for skeleton in (H36M_SKELETON, CMU_SKELETON):
        for key in [key for key in skeleton._offsets_cache if key[0] == META]:
            del skeleton._offsets_cache[key]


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


# ------------------------------------------------------------------------------ the metrics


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
