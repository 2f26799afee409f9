"""The shared Human3.6M and CMU archives: preparation facts and published zero-velocity rows.

Skipped, with the reason, when the archives are not in ../shared/data (or STOCHMOTION_DATA).
"""

from __future__ import annotations

import json
import warnings
from pathlib import Path

import pytest
from conftest import real_archive
from scripts import run_script

from stochmotion.data.prepare import LeakageWarning, MissingFilesWarning, load_release
from stochmotion.data.protocols import standard_windows

pytestmark = pytest.mark.real_data
ROOT = Path(__file__).resolve().parents[2]

# Published zero-velocity rows (SPEC 4.1): 80, 160, 320, 400, 560, 1000 ms.
PUBLISHED_ZERO_VELOCITY = {
    "walking": (0.39, 0.68, 0.99, 1.15, 1.35, 1.32),
    "eating": (0.27, 0.48, 0.73, 0.86, 1.04, 1.38),
    "smoking": (0.26, 0.48, 0.97, 0.95, 1.02, 1.69),
}


@pytest.fixture(scope="session")
def real_cache(tmp_path_factory) -> Path:
    return tmp_path_factory.mktemp("real-cache")


@pytest.fixture(scope="session")
def h36m(real_cache):
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always")
        release = load_release("h36m", real_archive("h3.6m.zip"), real_cache)
    return release, caught


def test_h36m_preparation_facts(h36m):
    release, caught = h36m
    columns = release.manifest["columns"]
    assert (columns["n_constant"], columns["n_used"]) == (45, 54)
    excluded = {(e["key"], e["duplicate_of"]) for e in release.manifest["excluded_duplicates"]}
    assert excluded == {
        ("S8/smoking_1", "S5/smoking_1"),
        ("S8/smoking_2", "S5/smoking_2"),
        ("S6/posing_1", "S5/posing_1"),
        ("S6/posing_2", "S5/posing_2"),
        ("S11/sittingdown_2", "S5/sittingdown_2"),
    }
    assert len(release.manifest["missing_files"]) == 21
    assert "S5/directions_1" in release.manifest["missing_files"]
    assert sum(issubclass(w.category, MissingFilesWarning) for w in caught) == 1
    leakage = [str(w.message) for w in caught if issubclass(w.category, LeakageWarning)]
    assert len(leakage) == 1 and all(key in leakage[0] for key, _ in excluded)
    assert all(entry["frames"] > 0 and len(entry["sha256"]) == 64 for entry in release.manifest["files"])


def test_h36m_windows_cover_the_actions_the_copy_allows(h36m):
    release, _ = h36m
    windows = standard_windows(release)
    assert set(windows) == set(release.actions) - {"directions", "discussion", "sittingdown", "waiting"}
    for action_windows in windows.values():
        assert [w.subaction for w in action_windows] == [1, 2] * 4
        for w in action_windows:
            assert 16 <= w.start and w.future_start + 100 <= len(release.frames(w.sequence))


def run_evaluate(tmp_path: Path, data: str, cache: Path) -> dict:
    archive = real_archive("h3.6m.zip" if data == "h36m" else "cmu_mocap.zip")
    out = tmp_path / f"zv-{data}"
    done = run_script(
        [
            "evaluate.py",
            "baseline=zero_velocity",
            f"data={data}",
            f"data.source={archive}",
            f"data.cache_dir={cache}",
            f"hydra.run.dir={out}",
            "inception=false",
            "quality=false",
        ],
        cwd=ROOT,
    )
    assert done.returncode == 0, done.stderr[-3000:]
    return json.loads((out / "metrics.json").read_text())


def test_zero_velocity_reproduces_the_published_h36m_rows(h36m, real_cache, tmp_path):
    metrics = run_evaluate(tmp_path, "h36m", real_cache)
    assert (metrics["method"], metrics["dataset"]) == ("zero_velocity", "h36m")
    for action, published in PUBLISHED_ZERO_VELOCITY.items():
        computed = [metrics["euler_error"][action][ms] for ms in ("80", "160", "320", "400", "560", "1000")]
        assert [round(e, 2) for e in computed] == list(published), action
    assert len(metrics["euler_error"]) == 11


def test_zero_velocity_on_cmu(real_cache, tmp_path):
    metrics = run_evaluate(tmp_path, "cmu", real_cache)
    assert metrics["dataset"] == "cmu"
    assert set(metrics["euler_error"]) == {"basketball", "jumping", "running", "soccer", "walking", "washwindow"}
    for row in metrics["euler_error"].values():
        errors = [row[ms] for ms in ("80", "160", "320", "400", "560", "1000")]
        assert 0 < errors[0] < errors[2] < errors[5] < 5  # grows with the horizon, in radians
