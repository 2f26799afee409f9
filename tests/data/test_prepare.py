"""Preparation, caching, manifest, leakage guard, missing files and bad input (SPEC 2.4)."""

from __future__ import annotations

import json
import warnings

import numpy as np
import pytest
from conftest import H36M_CONSTANT, format_rows, release_rows, small_h36m_files, write_release

from stochmotion.data import prepare as prepare_module
from stochmotion.data.__main__ import main as data_cli
from stochmotion.data.prepare import (
    LeakageWarning,
    MissingFilesWarning,
    PrepareSettings,
    load_release,
)
from stochmotion.data.readers import DataFormatError
from stochmotion.data.releases import CMU, H36M


def load_quietly(*args, **kwargs):
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        return load_release(*args, **kwargs)


def cache_entries(cache_dir):
    return sorted(p.name for p in cache_dir.iterdir()) if cache_dir.exists() else []


def test_prepare_from_zip_downsamples_and_writes_manifest(small_h36m, tmp_path):
    release = load_quietly("h36m", small_h36m, tmp_path / "cache")
    files = small_h36m_files()
    raw = files["S1/walking_1.txt"]
    np.testing.assert_allclose(release.frames("S1/walking_1"), raw[::2], atol=1e-7)
    np.testing.assert_allclose(release.frames("S1/walking_1", phase=1), raw[1::2], atol=1e-7)

    manifest = json.loads((release.directory / "manifest.json").read_text())
    assert manifest["columns"]["constant"] == list(H36M_CONSTANT)
    assert manifest["columns"]["n_used"] == 99 - len(H36M_CONSTANT)
    entry = next(f for f in manifest["files"] if f["key"] == "S1/walking_1")
    assert entry["frames"] == raw.shape[0] and len(entry["sha256"]) == 64
    assert len(manifest["files"]) == len(files)
    training = np.concatenate([release.frames(info.key) for info in release.sequences("train")])
    np.testing.assert_allclose(manifest["statistics"]["mean"], training.mean(0), atol=1e-12)
    np.testing.assert_allclose(manifest["statistics"]["std"], training.std(0), atol=1e-12)
    assert {info.split for info in release.infos.values()} == {"train", "test"}
    assert all(info.subject == "S5" for info in release.sequences("test"))


def test_folder_and_zip_give_the_same_data(small_h36m, tmp_path):
    folder = write_release(tmp_path / "folder", small_h36m_files(), as_zip=False, prefix="dataset/")
    from_zip = load_quietly("h36m", small_h36m, tmp_path / "cache")
    from_folder = load_quietly("h36m", folder, tmp_path / "cache")
    assert from_zip.directory != from_folder.directory  # keyed by source content
    for key in from_zip.infos:
        np.testing.assert_array_equal(from_zip.frames(key), from_folder.frames(key))
    assert from_zip.manifest["statistics"] == from_folder.manifest["statistics"]


def test_second_load_uses_the_cache(small_h36m, tmp_path, monkeypatch):
    first = load_quietly("h36m", small_h36m, tmp_path / "cache")

    def refuse(*args, **kwargs):
        raise AssertionError("parsed again although a cache exists")

    monkeypatch.setattr(prepare_module, "parse_release_file", refuse)
    second = load_quietly("h36m", small_h36m, tmp_path / "cache")
    assert second.directory == first.directory
    assert cache_entries(tmp_path / "cache") == [first.directory.name]


def test_cache_key_follows_settings_and_content(small_h36m, tmp_path):
    base = load_quietly("h36m", small_h36m, tmp_path / "cache")
    other = load_quietly("h36m", small_h36m, tmp_path / "cache", settings=PrepareSettings(constant_threshold=1e-3))
    assert base.directory != other.directory
    files = small_h36m_files()
    files["S1/walking_1.txt"] = files["S1/walking_1.txt"] + 0.5
    changed = write_release(tmp_path / "changed", files, as_zip=True)
    assert load_quietly("h36m", changed, tmp_path / "cache").directory not in (base.directory, other.directory)


def test_test_duplicates_are_dropped_from_training_loudly(tmp_path):
    files = small_h36m_files()
    files["S8/smoking_1.txt"] = release_rows(300, 99, 7)
    files["S5/smoking_1.txt"] = files["S8/smoking_1.txt"]  # byte-identical copy in the test subject
    source = write_release(tmp_path / "src", files, as_zip=True)
    with pytest.warns(LeakageWarning, match=r"S8/smoking_1 \(= S5/smoking_1\)"):
        release = load_release("h36m", source, tmp_path / "cache")
    assert "S8/smoking_1" not in release.infos and "S5/smoking_1" in release.infos
    excluded = release.manifest["excluded_duplicates"]
    assert [(e["key"], e["duplicate_of"]) for e in excluded] == [("S8/smoking_1", "S5/smoking_1")]
    assert next(f for f in release.manifest["files"] if f["key"] == "S8/smoking_1")["excluded"]


def test_missing_files_are_reported_once_and_skipped(small_h36m, tmp_path):
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always")
        release = load_release("h36m", small_h36m, tmp_path / "cache")
    missing = [w for w in caught if issubclass(w.category, MissingFilesWarning)]
    assert len(missing) == 1
    message = str(missing[0].message)
    assert "182 of 210" in message and "S5/smoking_1" in message and "S1/walking_1," not in message
    assert len(release.manifest["missing_files"]) == 182
    assert len(release.infos) == 28


BAD_CASES = {
    "non-numeric": (
        lambda good: good[:2] + ["abc," + good[2].split(",", 1)[1]] + good[3:],
        "line 3, column 1: expected a number, found 'abc'",
    ),
    "too few columns": (
        lambda good: good[:4] + [",".join(good[4].split(",")[:98])] + good[5:],
        "line 5: expected 99 comma-separated numbers, found 98",
    ),
    "too many columns": (
        lambda good: good[:4] + [good[4] + ",1.0"] + good[5:],
        "line 5: expected 99 comma-separated numbers, found 100",
    ),
    "nan": (
        lambda good: good[:6] + ["nan," + good[6].split(",", 1)[1]] + good[7:],
        "line 7, column 1: expected a finite number, found 'nan'",
    ),
    "inf": (
        lambda good: good[:1] + [good[1].rsplit(",", 1)[0] + ",inf"] + good[2:],
        "line 2, column 99: expected a finite number, found 'inf'",
    ),
    "empty": (lambda good: [], "file is empty"),
}


@pytest.mark.parametrize("case", sorted(BAD_CASES))
def test_bad_input_names_file_and_line_and_keeps_the_good_cache(case, small_h36m, tmp_path, capsys):
    cache = tmp_path / "cache"
    good = load_quietly("h36m", small_h36m, cache)
    before = {p.name: p.stat().st_mtime_ns for p in good.directory.iterdir()}

    files = small_h36m_files()
    text = format_rows(files["S6/eating_2.txt"]).decode()
    edit, expected = BAD_CASES[case]
    lines = edit(text.splitlines())
    files["S6/eating_2.txt"] = "\n".join(lines) + ("\n" if lines else "")
    bad = write_release(tmp_path / "bad", files, as_zip=True, prefix="h3.6m/dataset/")

    with pytest.raises(DataFormatError, match=expected) as error:
        load_quietly("h36m", bad, cache)
    assert "h3.6m/dataset/S6/eating_2.txt" in str(error.value)
    assert cache_entries(cache) == [good.directory.name]  # nothing partial cached
    assert {p.name: p.stat().st_mtime_ns for p in good.directory.iterdir()} == before

    status = data_cli(["prepare", "--dataset", "h36m", "--source", str(bad), "--cache-dir", str(cache)])
    assert status == 1
    assert "S6/eating_2.txt" in capsys.readouterr().err


def test_archive_without_release_layout_is_an_error(tmp_path):
    source = write_release(tmp_path / "src", {"notes/readme.txt": "hello\n", "walking.txt": "1,2\n"}, as_zip=True)
    with pytest.raises(DataFormatError, match=r"no file matches the h36m release layout.*S\{subject\}"):
        load_release("h36m", source, tmp_path / "cache")
    assert cache_entries(tmp_path / "cache") == []


def test_a_file_that_is_not_an_archive_is_an_error(tmp_path):
    path = tmp_path / "h3.6m.zip"
    path.write_text("not a zip")
    with pytest.raises(DataFormatError, match="not a zip archive"):
        load_release("h36m", path, tmp_path / "cache")


def test_cmu_layout(tmp_path):
    files = {
        f"cmu_mocap/{split}/{action}/{action}_{n}.txt": release_rows(
            300, 117, 10 * n + len(action) + 1000 * (split == "test")
        )
        for split, numbers in (("train", (1, 2)), ("test", (1,)))
        for action in ("walking", "basketball_signal")
        for n in numbers
    }
    source = write_release(tmp_path / "src", files, as_zip=True)
    release = load_quietly("cmu", source, tmp_path / "cache")
    assert sorted(release.infos) == sorted(path[len("cmu_mocap/") : -4] for path in files)
    assert release.frames("test/walking/walking_1").shape == (150, 117)
    assert len(release.manifest["missing_files"]) == 48 - len(files)


def test_the_default_settings_keep_the_cache_keys_of_the_first_version():
    # Keys computed before the position protocol's settings existed: caches already prepared stay valid.
    fingerprint = "0" * 64
    assert prepare_module._cache_key(H36M, fingerprint, PrepareSettings()) == "867a3c05227861f4"
    assert prepare_module._cache_key(CMU, fingerprint, PrepareSettings()) == "49ac2a5d74661ab1"
    assert prepare_module._cache_key(H36M, fingerprint, PrepareSettings(constant_threshold=1e-3)) == "302f88463e4b0a3f"
    protocol = PrepareSettings(downsample=1, train_subjects=(1, 5, 6, 7, 8), test_subjects=(9, 11))
    assert prepare_module._cache_key(H36M, fingerprint, protocol) != prepare_module._cache_key(
        H36M, fingerprint, PrepareSettings(downsample=1)
    )
