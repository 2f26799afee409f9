"""The position protocol's data (SPEC 4.4) on the shared Human3.6M archive: windows, duplicates,
multimodal sets and bone lengths, printed for the docs (pytest -s).

Skipped, with the reason, when the archive is not in ../shared/data (or STOCHMOTION_DATA).
"""

from __future__ import annotations

import csv
import json
import warnings
from pathlib import Path

import numpy as np
import pytest
from conftest import real_archive

from stochmotion.data import position_facts, positions
from stochmotion.data.__main__ import main as data_cli
from stochmotion.data.prepare import LeakageWarning, MissingFilesWarning, load_release

pytestmark = pytest.mark.real_data
FACTS = Path(__file__).resolve().parents[2] / "reports" / "position_protocol" / "facts.json"

# What this copy lacks of the protocol's 59 test sequences (../shared/data/README.md).
ABSENT = {
    "S9/discussion_1": "missing from the source",
    "S9/discussion_2": "missing from the source",
    "S9/smoking_1": "missing from the source",
    "S9/smoking_2": "missing from the source",
    "S11/sittingdown_1": "missing from the source",
    "S11/sittingdown_2": "dropped from the test set: a copy of S5/sittingdown_2",
}
# On the complete release: S9 3041, S11 2127 (literature/position_protocol.md).
WINDOWS_HERE = {"S9": 2263, "S11": 1982}


@pytest.fixture(scope="module")
def cache(tmp_path_factory):
    return tmp_path_factory.mktemp("real-positions-cache")


@pytest.fixture(scope="module")
def prepared(cache):
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always")
        release = load_release(positions.RELEASE, real_archive("h3.6m.zip"), cache, positions.SETTINGS)
    return release, caught


@pytest.fixture(scope="module")
def windows(prepared):
    return positions.protocol_windows(prepared[0])


def test_the_copy_of_s5_leaves_the_test_set_and_s5_stays_in_training(prepared):
    release, caught = prepared
    leakage = [str(w.message) for w in caught if issubclass(w.category, LeakageWarning)]
    assert len(leakage) == 1 and "S11/sittingdown_2 (= S5/sittingdown_2)" in leakage[0]
    assert [(e["key"], e["duplicate_of"], e["split"]) for e in release.excluded_duplicates] == [
        ("S11/sittingdown_2", "S5/sittingdown_2", "test")
    ]
    assert release.infos["S5/sittingdown_2"].split == "train" and "S11/sittingdown_2" not in release.infos
    assert sum(issubclass(w.category, MissingFilesWarning) for w in caught) == 1
    assert len(release.manifest["missing_files"]) == 21 and "S11/directions_2" not in release.infos
    assert {info.subject for info in release.sequences("train")} == {"S1", "S5", "S6", "S7", "S8"}


def test_windows_per_subject_and_the_absent_sequences(prepared, windows):
    release = prepared[0]
    counts = positions.window_counts(windows)
    absent = positions.absent_test_sequences(release)
    print(f"\nposition protocol test windows: {len(windows)} {counts}; absent: {absent}")
    assert counts == WINDOWS_HERE and absent == ABSENT
    expected = sum(len(range(0, len(release.frames(info.key)) - 125, 25)) for info in release.sequences("test"))
    assert len(windows) == expected and len(release.sequences("test")) == 59 - len(ABSENT)


def test_the_windows_command_writes_them(prepared, windows, cache, tmp_path, capsys):
    out = tmp_path / "windows.csv"
    args = ["windows", "--dataset", "h36m_positions", "--source", str(real_archive("h3.6m.zip"))]
    assert data_cli([*args, "--cache-dir", str(cache), "--out", str(out)]) == 0
    printed = capsys.readouterr().out
    with open(out, newline="") as handle:
        rows = list(csv.DictReader(handle))
    assert len(rows) == len(windows) and rows[0] == {"subject": "S9", "sequence": "directions_1", "start": "0"}
    assert all(printed.count(key) == 1 for key in ABSENT)


def test_the_root_rotation_of_the_release_is_a_per_frame_increment(prepared):
    release = prepared[0]
    first = np.stack([release.frames(key)[0, 3:6] for key in release.infos])
    angles = np.concatenate([np.linalg.norm(release.frames(key)[1:, 3:6], axis=1) for key in release.infos])
    print(f"\nroot rotation column norms: median {np.median(angles):.4f}, 99 % {np.quantile(angles, 0.99):.4f} rad")
    assert np.abs(first).max() < 1e-6 and np.median(angles) < 0.01 and np.quantile(angles, 0.99) < 0.1


def test_multimodal_sets(prepared, windows):
    release = prepared[0]
    truth = positions.multimodal_ground_truth(positions.last_observed_poses(release, windows))
    sizes = truth.sizes
    print(
        f"\nmultimodal sets (threshold {truth.threshold}): {truth.n_alone} of {len(windows)} windows alone "
        f"(HumanMAC, BeLFusion score {len(windows)}, GSPS {truth.n_with_neighbours}); "
        f"set size mean {sizes.mean():.1f}, median {np.median(sizes):.0f}, max {sizes.max()}"
    )
    assert all(i in members for i, members in enumerate(truth.sets))
    pairs = {(i, int(j)) for i, members in enumerate(truth.sets) for j in members}
    assert all((j, i) in pairs for i, j in pairs)
    assert 0 < truth.n_alone < len(windows) // 20 and truth.n_alone + truth.n_with_neighbours == len(windows)
    # Read frame by frame (the root's increment as its orientation), the poses lose their heading
    # and crowd together: fewer windows are alone.
    frame_by_frame = np.stack(
        [
            positions.protocol_positions(release.frames(w.key)[w.last_observed][None], root="relative")
            .reshape(48)
            .numpy()
            for w in windows
        ]
    )
    crowded = positions.multimodal_ground_truth(frame_by_frame)
    print(f"root read frame by frame: {crowded.n_alone} alone, set size mean {crowded.sizes.mean():.1f}")
    assert crowded.sizes.mean() > sizes.mean()


def test_bone_lengths_over_every_frame(prepared):
    release = prepared[0]
    bones = positions.bone_lengths(sequences=[release.frames(key) for key in release.infos])
    print("\n" + positions.bone_length_table(bones))
    for bone in bones:
        assert bone.low is not None and bone.high is not None
        assert bone.high - bone.low < (0.2e-3 if bone.name == "spine" else 1e-6), bone


def _flat(node: object, prefix: str = "") -> dict:
    """Nested mappings and lists -> {"a.b.0": leaf}."""
    items = node.items() if isinstance(node, dict) else enumerate(node) if isinstance(node, list) else None
    if items is None:
        return {prefix: node}
    return {key: leaf for name, child in items for key, leaf in _flat(child, f"{prefix}{name}.").items()}


def test_the_committed_facts_are_those_of_this_archive(prepared):
    committed = json.loads(FACTS.read_text())
    facts = position_facts.position_facts(prepared[0])
    assert set(committed) == {"command", "commit", "machine", *facts}
    # How the file was made (command, commit, machine) is not compared; every number and name is,
    # the floats to their last digits (another machine's BLAS may sum in another order).
    measured, expected = _flat(facts), _flat({key: committed[key] for key in facts})
    assert measured.keys() == expected.keys()
    floats = {key for key, value in expected.items() if isinstance(value, float)}
    assert {key: measured[key] for key in floats} == pytest.approx({key: expected[key] for key in floats}, rel=1e-9)
    assert {key: value for key, value in measured.items() if key not in floats} == {
        key: value for key, value in expected.items() if key not in floats
    }
