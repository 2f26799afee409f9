"""The install as a fresh machine sees it: metadata that today's setuptools builds without a
deprecation, and the pinned versions that `make install` takes by default (constraints/)."""

from __future__ import annotations

import re
import shutil
import subprocess
import sys
from importlib.metadata import version
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]
CONSTRAINTS = ROOT / "constraints" / f"py{sys.version_info.major}.{sys.version_info.minor}.txt"
STAMP = ROOT / ".venv" / ".installed"
RECORDED = ("torch", "lightning", "hydra-core", "omegaconf", "torchmetrics")


def pins(path: Path) -> dict[str, str]:
    found = {}
    for number, line in enumerate(path.read_text().splitlines(), 1):
        if line.strip() and not line.startswith("#"):
            match = re.fullmatch(r"([A-Za-z0-9_.\-]+)==([^\s;]+)", line.strip())
            assert match, f"{path}, line {number}: expected NAME==VERSION, found {line!r}"
            found[match[1].lower().replace("_", "-")] = match[2]
    return found


def test_the_metadata_builds_without_a_setuptools_deprecation(tmp_path):
    """The project as the build backend reads it: every deprecation an error, the SPDX license in."""
    for name in ("pyproject.toml", "README.md", "LICENSE"):
        shutil.copy(ROOT / name, tmp_path / name)
    (tmp_path / "src" / "stochmotion").mkdir(parents=True)
    (tmp_path / "src" / "stochmotion" / "__init__.py").write_text("")
    code = (
        "import warnings; warnings.simplefilter('error');"
        "from setuptools import build_meta; print(build_meta.prepare_metadata_for_build_wheel('meta'))"
    )
    (tmp_path / "meta").mkdir()
    done = subprocess.run([sys.executable, "-c", code], cwd=tmp_path, capture_output=True, text=True)
    assert done.returncode == 0, done.stderr[-3000:]
    assert "deprecat" not in (done.stdout + done.stderr).lower(), done.stderr
    metadata = (tmp_path / "meta" / done.stdout.strip().splitlines()[-1] / "METADATA").read_text()
    assert "License-Expression: MIT" in metadata and "License-File: LICENSE" in metadata


def test_the_constraints_pin_every_recorded_package_and_the_build_backend():
    assert CONSTRAINTS.is_file(), f"no {CONSTRAINTS.relative_to(ROOT)}: make constraints"
    pinned = pins(CONSTRAINTS)
    assert {*RECORDED, "setuptools"} <= set(pinned), sorted(set(RECORDED) - set(pinned))
    assert all("+" not in value for value in pinned.values()), "local labels (+cpu) would refuse a CUDA build"


@pytest.mark.skipif(
    not STAMP.is_file() or not STAMP.read_text().startswith("pinned"), reason="not installed from the pins"
)
def test_a_pinned_install_has_exactly_the_pinned_versions():
    pinned = pins(CONSTRAINTS)
    installed = {name: version(name).split("+")[0] for name in (*RECORDED, "numpy", "setuptools")}
    assert installed == {name: pinned[name] for name in installed}


def test_make_install_takes_the_pins_by_default_and_the_latest_versions_on_request():
    def dry(*variables: str) -> str:
        command = ["make", "-n", "-B", "install", *variables]
        return subprocess.run(command, cwd=ROOT, capture_output=True, text=True, check=True).stdout

    relative = CONSTRAINTS.relative_to(ROOT)
    assert f"-e '.[dev]' -c {relative}" in dry() and "--no-build-isolation" in dry()
    assert " -c " not in dry("LATEST=1") and "the latest versions pyproject.toml allows" in dry("LATEST=1")
