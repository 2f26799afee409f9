"""The device guard of the meta-device tests (tests/model/test_devices.py, tests/model/test_device_metrics.py).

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

The fixture `forget_meta_offsets` (autouse where a test module imports it) removes the meta
copies of the skeletons' offsets that a run on meta leaves in their cache.
"""

from __future__ import annotations

import traceback
from collections.abc import Callable, Iterator
from pathlib import Path
from typing import Any

import pytest
import torch
from torch import Tensor
from torch.overrides import TorchFunctionMode

from stochmotion.skeleton import CMU_SKELETON, H36M_SKELETON

CHECKOUT = Path(__file__).resolve().parents[1]
THIS = Path(__file__).resolve()
META = torch.device("meta")
# The sizes of the checks: batch, observed and predicted frames, joints, hidden size, samples.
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


@pytest.fixture(autouse=True)
def forget_meta_offsets() -> Iterator[None]:
    """The skeletons are module-level singletons: drop the meta copies their offset cache gains."""
    yield
    for skeleton in (H36M_SKELETON, CMU_SKELETON):
        for key in [key for key in skeleton._offsets_cache if key[0] == META]:
            del skeleton._offsets_cache[key]
