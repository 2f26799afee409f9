"""The checkout that commands run in (conf/, sweeps/, train.py, evaluate.py, reports/), and the cache.

The package may be installed anywhere (editable or not), so nothing is found beside it.
Commands that need the checkout (the sweeps, the reproduction, the quality sanity rows, the
published rows of the tables) take it from `$STOCHMOTION_ROOT` or, by default, the working
directory: run them from the repository root. `git_state` and `machine` are what every record
of the project says about how it was made (the reproduction's, the position protocol's, the
quality sanity's).
"""

from __future__ import annotations

import os
import platform
import subprocess
from pathlib import Path

ROOT_VARIABLE = "STOCHMOTION_ROOT"
LITERATURE = Path("reports") / "literature.csv"
CACHE_VARIABLE = "STOCHMOTION_CACHE"
DEFAULT_CACHE = ".cache/stochmotion"  # below the working directory


def default_cache_dir() -> str:
    """Where prepared releases and trained evaluators are cached: $STOCHMOTION_CACHE or .cache/stochmotion.

    The one default of `data.cache_dir` / `paths.cache_dir` (conf/paths/default.yaml reads it
    through the `stochmotion_cache_dir` resolver) and of every command's --cache-dir.
    """
    return os.environ.get(CACHE_VARIABLE) or DEFAULT_CACHE


class ProjectRootError(RuntimeError):
    """The working directory (or $STOCHMOTION_ROOT) is not a checkout of the project."""


def project_root(needs: tuple[str, ...] = ("conf/train.yaml", "train.py")) -> Path:
    """The checkout's root, checked to hold `needs` (paths relative to it)."""
    root = _candidate_root()
    missing = [need for need in needs if not (root / need).exists()]
    if missing:
        where = f"${ROOT_VARIABLE}" if os.environ.get(ROOT_VARIABLE) else "the working directory"
        raise ProjectRootError(
            f"{root} ({where}) is not a stochmotion checkout: no {', '.join(missing)}; "
            f"run from the repository root or set {ROOT_VARIABLE}"
        )
    return root


def checkout_of(path: Path) -> Path | None:
    """The checkout of the project that holds `path` (the nearest folder above it with train.py and
    conf/train.yaml), or None."""
    for folder in [path.absolute(), *path.absolute().parents]:
        if (folder / "train.py").is_file() and (folder / "conf" / "train.yaml").is_file():
            return folder
    return None


def default_literature() -> Path:
    """reports/literature.csv of the checkout (the working directory or $STOCHMOTION_ROOT)."""
    return _candidate_root() / LITERATURE


def _candidate_root() -> Path:
    return Path(os.environ.get(ROOT_VARIABLE) or Path.cwd()).absolute()


# The packages whose versions every record of a result names (reproductions, benchmarks, sanity rows).
VERSIONED = ("torch", "lightning", "hydra-core", "omegaconf", "torchmetrics", "numpy")


def versions() -> dict[str, str | None]:
    """The installed versions of the packages whose behaviour a result depends on (None: not installed)."""
    from importlib.metadata import PackageNotFoundError, version

    found: dict[str, str | None] = {}
    for package in VERSIONED:
        try:
            found[package] = version(package)
        except PackageNotFoundError:
            found[package] = None
    return found


# ------------------------------------------------------------------------------ the facts of a record


#: what a run reads besides its data: the package, the configs, the entry points, the pins. A
#: change to any other file (a console log, a stamp, a document) cannot change a result.
CODE_PATHS = ("src/", "conf/", "baselines/", "metrics/", "bench/", "constraints/", "train.py", "evaluate.py")
CODE_FILES = ("pyproject.toml", "Makefile")


def code_changes(changed_files: list[str]) -> list[str]:
    """The changed files that a run could read (`CODE_PATHS`, `CODE_FILES`)."""
    return [path for path in changed_files if path.startswith(CODE_PATHS) or path in CODE_FILES]


def git_state() -> dict:
    """The commit of the working tree, the files that differ from it (changed or not yet added),
    and whether any of them is code (`dirty`: `code_changes`)."""

    def git(*args: str) -> str:
        done = subprocess.run(["git", *args], cwd=project_root(()), capture_output=True, text=True)
        return done.stdout if done.returncode == 0 else ""

    # Porcelain lines are "XY path": the status columns may start with a space.
    changed = [line[3:] for line in git("status", "--porcelain").splitlines() if line.strip()]
    return {
        "commit": git("rev-parse", "HEAD").strip() or None,
        "dirty": bool(code_changes(changed)),
        "changed_files": changed,
    }


def machine() -> dict:
    """CPU model, cores, memory and software versions of this machine."""
    import torch

    info = {
        "platform": platform.platform(),
        "machine": platform.machine(),
        "python": platform.python_version(),
        "torch": torch.__version__,
        "cpu_count": os.cpu_count(),
        "torch_threads": torch.get_num_threads(),
        "versions": versions(),
    }
    for path, key, field in (("/proc/cpuinfo", "cpu", "model name"), ("/proc/meminfo", "memory", "MemTotal")):
        try:
            line = next(x for x in Path(path).read_text().splitlines() if x.startswith(field))
            info[key] = line.split(":", 1)[1].strip()
        except (OSError, StopIteration):
            info[key] = None
    return info
