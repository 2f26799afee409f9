"""Atomic writes (a reader, or a process killed mid-write, never sees half a file or folder), and
how paths are shown.

Everything the platform saves goes through `atomic_path` (a file: configs, metrics, samples,
checkpoints, downloads) or `write_directory_atomically` (a folder: prepared releases, trained
evaluators): it is written under a temporary name beside its destination, on the same file
system, and renamed into place once complete. `shown` and `shown_in` print paths relative to the
checkout a report describes.
"""

from __future__ import annotations

import os
import shutil
import tempfile
from collections.abc import Callable, Iterator
from contextlib import contextmanager
from pathlib import Path


@contextmanager
def atomic_path(path: Path | str, suffix: str = "") -> Iterator[Path]:
    """A temporary path beside `path` to write to; renamed to `path` if the block succeeds, removed otherwise.

    suffix: the temporary name's ending, for writers that add one otherwise (np.savez: ".npz").
    """
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    handle, temporary = tempfile.mkstemp(prefix=f".{path.name}.", suffix=suffix, dir=path.parent)
    os.close(handle)
    try:
        yield Path(temporary)
        os.replace(temporary, path)
    finally:
        Path(temporary).unlink(missing_ok=True)


def write_text_atomically(path: Path | str, text: str) -> Path:
    """Write `text` to `path` through `atomic_path`."""
    with atomic_path(path) as temporary:
        temporary.write_text(text)
    return Path(path)


def write_directory_atomically(
    directory: Path, files: dict[str, str | Callable[[Path], None]], replace: bool = False
) -> None:
    """Write `files` ({name: text, or a function writing that path}) into a temporary sibling, then rename it.

    A reader sees the folder complete or not at all. An existing folder is kept
    (a concurrent twin with the same content, e.g. the same cache key) unless `replace`;
    with `replace` it is swapped out after the new one is complete.
    """
    directory = Path(directory)
    directory.parent.mkdir(parents=True, exist_ok=True)
    staging = Path(tempfile.mkdtemp(prefix=f".{directory.name}.", dir=directory.parent))
    old = None
    try:
        for name, content in files.items():
            if callable(content):
                content(staging / name)
            else:
                (staging / name).write_text(content)
        if replace and directory.exists():
            old = Path(tempfile.mkdtemp(prefix=f".{directory.name}.old.", dir=directory.parent))
            os.replace(directory, old / directory.name)
        try:
            os.replace(staging, directory)
        except OSError:
            if not directory.is_dir():  # not a concurrent twin: a real failure
                raise
    finally:
        shutil.rmtree(staging, ignore_errors=True)
        if old is not None:
            shutil.rmtree(old, ignore_errors=True)


_shown_from: Path | None = None  # `shown_relative_to`'s root, while its block runs


@contextmanager
def shown_relative_to(root: Path | None) -> Iterator[None]:
    """Within the block, `shown` and `shown_in` without a `root` make paths relative to `root`
    rather than to the working directory (None: no change). A report written into another
    checkout than the one it runs from (a worktree at a fixed commit, say) then names its paths
    as that checkout sees them."""
    global _shown_from
    before, _shown_from = _shown_from, None if root is None else Path(root).absolute()
    try:
        yield
    finally:
        _shown_from = before


def _root(root: Path | None) -> Path:
    return Path(root or _shown_from or Path.cwd()).absolute()


def shown(path: Path | str, root: Path | None = None) -> str:
    """A path as reports print it: relative to `root` (the working directory, or the root of
    `shown_relative_to`) when it lies below it.

    Reports and records made from the repository root then name `runs/...` rather than a
    machine's absolute path, and stay valid in any clone; other paths stay absolute.
    """
    path = Path(path).absolute()
    try:
        return str(path.relative_to(_root(root)))
    except ValueError:
        return str(path)


def shown_in(text: str, root: Path | None = None) -> str:
    """`text` (a command line, say) with the absolute paths below `root` (the working directory) made relative."""
    return text.replace(f"{_root(root)}{os.sep}", "")
