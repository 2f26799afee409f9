"""Shared fixtures: small releases built on the fly, and the real archives when present."""

from __future__ import annotations

import hashlib
import os
import shutil
import subprocess
import zipfile
from collections.abc import Mapping
from pathlib import Path

import numpy as np
import pytest

os.environ.setdefault("WANDB_MODE", "disabled")
if "PYTEST_XDIST_WORKER" in os.environ:  # `make test` runs one worker per core: one thread each, for
    os.environ.setdefault("OMP_NUM_THREADS", "1")  # the worker and the train.py processes it starts

# The tests of the compiled path (marked `compiled(stage)`) run first, in one worker (one xdist
# group), in the order of their stage: the graphs of a stage are in the inductor cache for the
# next, whose sizes are chosen to match (tests/model/test_compiled.py). They run on one thread,
# as the DDP ranks do: inductor's C++ kernels, and so its cache, depend on the thread count.
COMPILED = "compiled"
# Every stage predicts 13 frames in compiled graphs of 3 decoder steps (model.decode_chunk): four
# compiled chunks, each starting from the last one's state, and one eager step. Inductor's time
# grows with a graph's steps; the default chunk (10) is for runs, not for tests.
COMPILED_FRAMES = 13
COMPILED_CHUNK = 3


def pytest_collection_modifyitems(config, items):
    def stage(item) -> int:
        marker = item.get_closest_marker(COMPILED)
        return marker.args[0] if marker else -1

    compiled = sorted((item for item in items if stage(item) >= 0), key=stage)
    for item in compiled:
        item.add_marker(pytest.mark.xdist_group(COMPILED))
    others = [item for item in items if stage(item) < 0]
    for item in others:  # the tests sharing a module-scoped fixture of their file: one worker builds it
        module = item.getparent(pytest.Module)
        if module is not None and shares_a_fixture_of(module, item):
            item.add_marker(pytest.mark.xdist_group(module.nodeid))
    items[:] = compiled + others


def shares_a_fixture_of(module: pytest.Module, item: pytest.Item) -> bool:
    """Whether `item` uses a fixture defined in `module` with a scope wider than one test."""
    definitions = getattr(item, "_fixtureinfo", None)
    if definitions is None:
        return False
    return any(
        fixture.scope != "function" and fixture.baseid == module.nodeid
        for name in definitions.names_closure
        for fixture in definitions.name2fixturedefs.get(name, ())
    )


# The overrides of a tiny train.py run on the synthetic data (two epochs of two steps): the tests'
# one tiny experiment, conf/experiment/tiny.yaml (experiment=smoke shrunk; smoke's `eval:` block).
TINY_TRAIN = ("experiment=tiny",)

CHECKOUT = Path(__file__).resolve().parents[1]
SHARED_DATA = Path(os.environ.get("STOCHMOTION_DATA", CHECKOUT / ".." / "shared" / "data"))


def real_archive(name: str) -> Path:
    """Path of a real release archive, or skip the test with the reason."""
    path = (SHARED_DATA / name).resolve()
    if not path.is_file():
        pytest.skip(f"real data {path} not found (set STOCHMOTION_DATA to the folder holding {name})")
    return path


def release_rows(n_frames: int, n_columns: int, seed: int, constant: tuple[int, ...] = ()) -> np.ndarray:
    """Smooth random release rows (a random walk) with the given columns held at zero."""
    rng = np.random.default_rng(seed)
    rows = np.cumsum(rng.normal(scale=0.02, size=(n_frames, n_columns)), axis=0)
    rows[:, list(constant)] = 0.0
    return rows


def write_release(root: Path, files: Mapping[str, np.ndarray | str | bytes], as_zip: bool, prefix: str = "") -> Path:
    """Lay out `files` ({relative path: rows or raw text}) as a folder or a zip under `root`."""
    root.mkdir(parents=True, exist_ok=True)

    def content(value) -> bytes:
        if isinstance(value, bytes):
            return value
        if isinstance(value, str):
            return value.encode()
        return format_rows(value)

    if as_zip:
        path = root / "release.zip"
        with zipfile.ZipFile(path, "w", compression=zipfile.ZIP_DEFLATED, compresslevel=1) as archive:
            for name, value in files.items():
                archive.writestr(prefix + name, content(value))
        return path
    for name, value in files.items():
        target = root / prefix / name
        target.parent.mkdir(parents=True, exist_ok=True)
        target.write_bytes(content(value))
    return root


def copy_checkout(target: Path) -> Path:
    """The working tree (what git tracks or would track), symbolic links kept as links."""
    listed = subprocess.run(
        ["git", "ls-files", "--cached", "--others", "--exclude-standard"],
        cwd=CHECKOUT,
        capture_output=True,
        text=True,
        check=True,
    ).stdout.split("\n")
    for name in filter(None, listed):
        source, destination = CHECKOUT / name, target / name
        if not (source.exists() or source.is_symlink()):
            continue  # deleted in the working tree
        destination.parent.mkdir(parents=True, exist_ok=True)
        if source.is_symlink():
            destination.symlink_to(os.readlink(source))
        else:
            shutil.copy2(source, destination)
    return target


_FORMATTED: dict[bytes, bytes] = {}


def format_rows(rows: np.ndarray) -> bytes:
    """Release text of `rows` (7 decimals, as in the releases); memoised, formatting is slow."""
    key = hashlib.sha1(rows.tobytes()).digest() + bytes(str(rows.shape), "ascii")
    if key not in _FORMATTED:
        _FORMATTED[key] = "".join(",".join(f"{x:.7f}" for x in row) + "\n" for row in rows).encode()
    return _FORMATTED[key]


H36M_CONSTANT = (0, 1, 2, 30, 31, 32, 60)  # columns held at zero in the small release


def small_h36m_files(n_frames: int = 400) -> dict[str, np.ndarray]:
    """A few Human3.6M sequences: walking and eating for every subject, distinct content."""
    files = {}
    for i, subject in enumerate((1, 5, 6, 7, 8, 9, 11)):
        for j, action in enumerate(("walking", "eating")):
            for sub in (1, 2):
                seed = 100 * i + 10 * j + sub
                files[f"S{subject}/{action}_{sub}.txt"] = release_rows(n_frames + seed % 7, 99, seed, H36M_CONSTANT)
    return files


@pytest.fixture
def small_h36m(tmp_path) -> Path:
    return write_release(tmp_path / "src", small_h36m_files(), as_zip=True, prefix="h3.6m/dataset/")


@pytest.fixture
def build_release_module(small_h36m, tmp_path):
    """A function: a data module on the small release (S5 its test subject) with `options`, set up."""
    import warnings

    from stochmotion.data.datamodule import MotionDataModule

    def build(**options):
        module = MotionDataModule(dataset="h36m", source=str(small_h36m), cache_dir=str(tmp_path / "cache"), **options)
        with warnings.catch_warnings():
            warnings.simplefilter("ignore")
            module.setup("fit")
        return module

    return build


@pytest.fixture
def release_module(build_release_module):
    """A data module on the small release, set up; windows of 16 + 30 frames."""
    return build_release_module(n_observed=16, n_predicted=30, val_fraction=0.3)


@pytest.fixture
def one_thread():
    """One torch thread: much faster than two for small models on a shared 2-core machine."""
    import torch

    threads = torch.get_num_threads()
    torch.set_num_threads(1)
    yield
    torch.set_num_threads(threads)


def trained_at_two_then_one_thread(monkeypatch, module, train):
    """`train()` with the caller at two torch threads, then at one, `module.fit_classifier`
    counting the threads it ran on: (what each call returned, the threads seen). The caller's
    setting is restored after each call and at the end."""
    import torch

    seen, fit = [], module.fit_classifier

    def counting_fit(*args, **kwargs):
        seen.append(torch.get_num_threads())
        return fit(*args, **kwargs)

    monkeypatch.setattr(module, "fit_classifier", counting_fit)
    before, results = torch.get_num_threads(), []
    try:
        for threads in (2, 1):
            torch.set_num_threads(threads)
            results.append(train())
            assert torch.get_num_threads() == threads  # restored
    finally:
        torch.set_num_threads(before)
    return results, seen
