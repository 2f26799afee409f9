"""The position protocol's action classifier (FID features) on a miniature release: clips, cache, features."""

from __future__ import annotations

import dataclasses
import json
import warnings
from pathlib import Path

import numpy as np
import pytest
import torch
from conftest import H36M_CONSTANT, release_rows, write_release

from stochmotion.data import positions
from stochmotion.data.prepare import PrepareSettings, load_release
from stochmotion.evaluators import cli
from stochmotion.evaluators import position_action as pa
from stochmotion.metrics import FrechetDistance

pytestmark = pytest.mark.usefixtures("one_thread")

ACTIONS = ("walking", "eating", "smoking")
# Training sequences of 150-220 frames (S1, S5), test ones of 160-200 (S9, S11: 2 or 3 windows each).
FILES = {
    **{
        f"S{s}/{a}_{k}.txt": (150 + 20 * j + 9 * k + s, 100 * s + 10 * j + k)
        for s in (1, 5)
        for j, a in enumerate(ACTIONS)
        for k in (1, 2)
    },
    **{
        f"S{s}/{a}_1.txt": (160 + 20 * j + s // 11, 5000 + 100 * s + 10 * j)
        for s in (9, 11)
        for j, a in enumerate(ACTIONS)
    },
}
TINY = pa.PositionClassifierConfig(
    channels=(4, 8, 4, 8, 8, 16), hidden=12, dropout=0.1, epochs=1, batch_size=16, n_train_clips=40, clip_stride=5
)


@pytest.fixture(scope="module")
def release(tmp_path_factory):
    files = {name: release_rows(n, 99, seed, H36M_CONSTANT) for name, (n, seed) in FILES.items()}
    source = write_release(tmp_path_factory.mktemp("src"), files, as_zip=True, prefix="h3.6m/dataset/")
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")  # the miniature lacks most of the release's files
        return load_release("h36m", source, tmp_path_factory.mktemp("cache"), positions.SETTINGS)


@pytest.fixture(scope="module")
def trained(release, tmp_path_factory):
    cache = tmp_path_factory.mktemp("classifiers")
    return pa.load_or_train_position_classifier(release, cache, TINY, seed=0, progress=False), cache


def test_classes_are_the_training_actions_sorted():
    assert pa.action_of("S1/walking_1") == "walking" and pa.action_of("S11/walkingdog_2") == "walkingdog"
    assert pa.action_of("takingphoto_12") == "takingphoto"


def test_training_clips_are_windows_of_the_whole_sequences_positions(release):
    classes = pa.position_classes(release)
    assert classes == tuple(sorted(ACTIONS))
    clips, available = pa.training_clips(release, classes, TINY, seed=0)
    train = {info.key: release.frames(info.key) for info in release.sequences("train")}
    assert available == sum(len(range(0, len(rows) - 100 + 1, TINY.clip_stride)) for rows in train.values())
    assert clips.positions.shape == (TINY.n_train_clips, 100, 16, 3) and clips.positions.dtype == torch.float32
    assert len(set(zip(clips.keys, clips.starts.tolist()))) == TINY.n_train_clips  # distinct clips
    whole = {key: positions.protocol_positions(rows).float() for key, rows in train.items()}
    for i, (key, start) in enumerate(zip(clips.keys, clips.starts.tolist())):
        assert key in train and start % TINY.clip_stride == 0 and start + 100 <= len(train[key])
        assert classes[clips.labels[i]] == key.split("/")[1].rsplit("_", 1)[0]
        torch.testing.assert_close(clips.positions[i], whole[key][start : start + 100], rtol=0, atol=0)
    assert sum(clips.per_class(classes).values()) == TINY.n_train_clips

    again, _ = pa.training_clips(release, classes, TINY, seed=0)
    other, _ = pa.training_clips(release, classes, TINY, seed=1)
    assert torch.equal(again.positions, clips.positions) and again.keys == clips.keys
    assert (other.keys, other.starts.tolist()) != (clips.keys, clips.starts.tolist())
    every, _ = pa.training_clips(release, classes, dataclasses.replace(TINY, n_train_clips=None), seed=0)
    assert len(every.labels) == available


def test_held_out_clips_are_the_test_windows_true_futures(release):
    classes = pa.position_classes(release)
    held_out = pa.held_out_clips(release, classes)
    windows = positions.protocol_windows(release)
    assert len(held_out.labels) == len(windows) >= 12
    assert {key.split("/")[0] for key in held_out.keys} == {"S9", "S11"}
    expected = positions.window_positions(release, windows)[:, 25:]
    np.testing.assert_array_equal(held_out.positions.numpy(), expected)
    assert [classes[i] for i in held_out.labels] == [w.sequence.rsplit("_", 1)[0] for w in windows]


def test_a_release_prepared_otherwise_is_refused(release):
    other = dataclasses.replace(
        release, manifest={**release.manifest, "settings": dataclasses.asdict(PrepareSettings())}
    )
    with pytest.raises(ValueError, match="position protocol's settings"):
        pa.position_classes(other)


def test_the_cache_is_reused_and_its_key_follows_config_and_seed(release, trained, monkeypatch):
    classifier, cache = trained
    directory = Path(classifier.metadata["directory"])
    assert directory.parent == cache / "evaluators" and directory.name.startswith("position-action-")
    assert sorted(p.name for p in directory.iterdir()) == ["curve.csv", "metadata.json", "model.pt"]
    assert [p.name for p in directory.parent.iterdir()] == [directory.name]  # no temporary sibling left
    metadata = json.loads((directory / "metadata.json").read_text())
    classes = list(pa.position_classes(release))
    assert metadata["classes"] == classes and metadata["config"] == TINY.to_dict()
    assert set(metadata["held_out_accuracy_per_class"]) == set(classes)
    assert metadata["clips"]["held_out"]["clips"] == len(positions.protocol_windows(release))
    assert metadata["data"]["source_sha256"] == release.manifest["source_sha256"]
    held_out = pa.held_out_clips(release, tuple(classes))
    assert metadata["held_out_accuracy"] == pytest.approx(classifier.accuracy(held_out.positions, held_out.labels))

    calls = []
    original = pa.train_action_classifier
    monkeypatch.setattr(pa, "train_action_classifier", lambda *a, **k: calls.append(1) or original(*a, **k))
    loaded = pa.load_or_train_position_classifier(release, cache, TINY, seed=0, progress=False)
    assert calls == [] and loaded.metadata["directory"] == str(directory)
    state, cached = classifier.network.state_dict(), loaded.network.state_dict()
    assert all(torch.equal(state[name], cached[name]) for name in state)

    keys = {
        pa.cache_key(release, TINY, 0),
        pa.cache_key(release, dataclasses.replace(TINY, epochs=2), 0),
        pa.cache_key(release, dataclasses.replace(TINY, clip_stride=7), 0),
        pa.cache_key(release, TINY, 1),
    }
    assert len(keys) == 4 and directory.name == f"position-action-{pa.cache_key(release, TINY, 0)}"
    retrained = pa.load_or_train_position_classifier(release, cache, TINY, seed=0, retrain=True, progress=False)
    assert calls == [1] and retrained.metadata["directory"] == str(directory)


def test_features_have_the_hidden_width_are_deterministic_and_give_the_logits(release, trained):
    classifier, _ = trained
    futures = pa.held_out_clips(release, pa.position_classes(release)).positions  # (W, 100, 16, 3)
    classifier.train()  # position_features switches to eval mode and back
    features = pa.position_features(classifier, futures)
    assert classifier.training
    assert features.shape == (len(futures), TINY.hidden) and features.dtype == torch.float32
    assert torch.equal(pa.position_features(classifier, futures.numpy()), features)
    torch.testing.assert_close(pa.position_features(classifier, futures, batch_size=5), features)
    classifier.eval()
    with torch.no_grad():  # the penultimate layer: fc8 of the features gives the classifier's logits
        torch.testing.assert_close(classifier.network.head[-1](features), classifier(futures))
    assert pa.position_features(classifier, futures[:0]).shape == (0, TINY.hidden)
    with pytest.raises(ValueError, match=r"expected protocol positions \(N, 100, 16, 3\)"):
        pa.position_features(classifier, futures[:, :60])


def test_fid_of_the_real_futures_is_zero_against_themselves_and_grows_with_a_perturbation(release, trained):
    classifier, _ = trained
    futures = pa.held_out_clips(release, pa.position_classes(release)).positions
    real = pa.position_features(classifier, futures)
    generator = torch.Generator().manual_seed(0)
    noise = torch.randn(futures.shape, generator=generator)

    def fid(generated: torch.Tensor) -> float:
        metric = FrechetDistance(TINY.hidden)
        metric.update(real, real=True)
        metric.update(pa.position_features(classifier, generated), real=False)
        return float(metric.compute())

    same, small, large = fid(futures), fid(futures + 0.01 * noise), fid(futures + 0.05 * noise)
    assert same < 1e-9 * large
    assert 0 < small < large


@pytest.mark.filterwarnings("ignore::stochmotion.data.prepare.MissingFilesWarning")
def test_command_line_trains_then_loads(release, tmp_path, capsys):
    source = release.manifest["source"]
    argv = ["--source", str(source), "--cache-dir", str(tmp_path), "--epochs", "1", "--train-clips", "20"]
    assert cli.main(["position-action", *argv]) == 0
    first = capsys.readouterr().out
    assert first.startswith("held-out accuracy: ") and "20 training clips" in first
    assert cli.main(["position-action", *argv]) == 0
    second = capsys.readouterr().out
    assert second == first  # the same cached classifier, its metadata printed again
    assert cli.main(["position-action", "--source", str(tmp_path / "absent.zip"), "--cache-dir", str(tmp_path)]) == 1
    assert capsys.readouterr().err.startswith("error: ")


def test_config_errors_name_what_was_expected():
    with pytest.raises(ValueError, match="clip_stride=0; expected 1 frame or more"):
        pa.PositionClassifierConfig(clip_stride=0)
    with pytest.raises(ValueError, match="expected 6 widths"):
        pa.PositionClassifierConfig(channels=(8, 8))
    with pytest.raises(ValueError, match="n_train_clips=0; expected a positive number"):
        pa.PositionClassifierConfig(n_train_clips=0)
