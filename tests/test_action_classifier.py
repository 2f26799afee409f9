"""Action classifier (SPEC 5, Inception Score): network shapes, learning, seeding, caching, CLI."""

from __future__ import annotations

import hashlib
import json
import math

import pytest
import torch
from conftest import trained_at_two_then_one_thread

from stochmotion.data.datamodule import MotionDataModule
from stochmotion.evaluators import action as ac
from stochmotion.evaluators import cli, common, hcn
from stochmotion.evaluators.inputs import evaluator_input
from stochmotion.skeleton import H36M_SKELETON

# Small widths: the behaviour under test does not depend on them.
TINY = dict(channels=(8, 16, 8, 16, 16, 32), hidden=32, dropout=0.1, batch_size=32, lr=3e-3)


pytestmark = pytest.mark.usefixtures("one_thread")


def toy_clips(n: int, seed: int, n_frames: int = 16, n_joints: int = 5) -> tuple[torch.Tensor, torch.Tensor]:
    """Two classes of clips: joints still (0) or oscillating along x (1), with noise."""
    generator = torch.Generator().manual_seed(seed)
    labels = torch.arange(n) % 2
    positions = torch.randn(n, 1, n_joints, 3, generator=generator) * 0.3  # a random rest pose per clip
    time = torch.arange(n_frames, dtype=torch.float32)[None, :, None]
    phase = torch.rand(n, 1, 1, generator=generator) * 2 * math.pi
    swing = 0.2 * torch.sin(2 * math.pi * time / 8 + phase) * labels[:, None, None]  # (n, T, 1)
    positions = positions.repeat(1, n_frames, 1, 1)
    positions[..., 0] += swing
    positions += 0.01 * torch.randn(positions.shape, generator=generator)
    return positions, labels


@pytest.mark.parametrize("n_frames, n_joints", [(60, 17), (25, 28), (16, 5)])
def test_hcn_forward_shapes(n_frames, n_joints):
    config = ac.ActionClassifierConfig(n_frames=n_frames)
    network = hcn.HCN(n_joints, n_frames, 15, config)
    assert network(torch.randn(3, n_frames, n_joints, 3)).shape == (3, 15)
    with pytest.raises(AssertionError, match="expected"):
        network(torch.randn(3, n_frames + 1, n_joints, 3))


def test_classifier_takes_quaternions_or_converted_positions(synthetic_datamodule):
    inputs = evaluator_input(synthetic_datamodule)
    classifier = ac.ActionClassifier(
        ac.ActionClassifierConfig(**TINY), ["a", "b", "c"], len(inputs.joints), inputs.to_dict()
    )
    quat = torch.nn.functional.normalize(torch.randn(4, 60, 32, 4), dim=-1)
    positions = inputs(quat)  # (4, 60, J', 3)
    from_quat, from_positions = classifier.predict_proba(quat), classifier.predict_proba(positions)
    assert from_quat.shape == (4, 3) and torch.equal(from_quat, from_positions)
    assert torch.allclose(from_quat.sum(-1), torch.ones(4))
    bare = ac.ActionClassifier(ac.ActionClassifierConfig(**TINY), ["a", "b"], len(inputs.joints))
    with pytest.raises(ValueError, match="no input conversion"):
        bare.predict_proba(quat)
    with pytest.raises(AssertionError, match="expected"):  # positions on the whole skeleton
        classifier.predict_proba(H36M_SKELETON.forward_kinematics(quat))


def test_learns_a_separable_toy_problem_and_seeding():
    config = ac.ActionClassifierConfig(n_frames=16, epochs=4, **TINY)
    train, val = toy_clips(256, seed=1), toy_clips(128, seed=2)
    classifier, curve = ac.train_action_classifier(train, val, ["still", "swinging"], config, seed=0, progress=False)
    assert [row["epoch"] for row in curve] == [1, 2, 3, 4] and set(curve[0]) == set(common.CURVE_COLUMNS)
    assert curve[-1]["val_accuracy"] > 0.9
    assert classifier.accuracy(*val) == pytest.approx(curve[-1]["val_accuracy"])

    state = classifier.network.state_dict()
    short = ac.ActionClassifierConfig(n_frames=16, epochs=1, **TINY)
    again, _ = ac.train_action_classifier(train, val, ["still", "swinging"], short, seed=0, progress=False)
    twin, _ = ac.train_action_classifier(train, val, ["still", "swinging"], short, seed=0, progress=False)
    other, _ = ac.train_action_classifier(train, val, ["still", "swinging"], short, seed=1, progress=False)
    assert all(
        torch.equal(a, b) for a, b in zip(again.network.state_dict().values(), twin.network.state_dict().values())
    )
    assert not all(
        torch.equal(a, b) for a, b in zip(again.network.state_dict().values(), other.network.state_dict().values())
    )
    assert not torch.equal(state["head.3.weight"], again.network.state_dict()["head.3.weight"])


def test_bad_training_inputs_raise():
    config = ac.ActionClassifierConfig(n_frames=16, epochs=1, **TINY)
    train, val = toy_clips(8, seed=1), toy_clips(8, seed=2)
    with pytest.raises(ValueError, match="labels must lie"):
        ac.train_action_classifier(train, val, ["only"], config, progress=False)
    with pytest.raises(ValueError, match="expected positions"):
        ac.train_action_classifier((train[0][:, :10], train[1]), val, ["a", "b"], config, progress=False)
    with pytest.raises(ValueError, match="6 widths"):
        ac.ActionClassifierConfig(channels=(8, 8))


# ------------------------------------------------------------------ synthetic pipeline and cache


@pytest.fixture(scope="module")
def synthetic_datamodule():
    return MotionDataModule(dataset="synthetic", synthetic={"n_train": 200, "n_val": 50, "n_test": 50})


SYNTHETIC_CONFIG = ac.ActionClassifierConfig(
    epochs=10, channels=(16, 16, 8, 16, 32, 64), hidden=64, n_train_windows=None, n_val_windows=50
)


@pytest.fixture(scope="module")
def cached(synthetic_datamodule, tmp_path_factory):
    """One end-to-end training on the synthetic data with modes as labels, cached in a fresh folder."""
    cache_dir = tmp_path_factory.mktemp("cache")
    threads = torch.get_num_threads()
    torch.set_num_threads(1)
    try:
        classifier = ac.load_or_train(
            synthetic_datamodule,
            cache_dir,
            SYNTHETIC_CONFIG,
            seed=0,
            label_source="mode",
            progress=False,
        )
    finally:
        torch.set_num_threads(threads)
    return cache_dir, classifier


def test_synthetic_modes_are_learned(cached):
    _, classifier = cached
    # The continuation (the predicted horizon) identifies the mode.
    assert classifier.metadata["held_out_accuracy"] > 0.85
    assert classifier.classes == ("keep_walking", "left_arm_up", "right_arm_up", "crouch", "turn")


def test_cache_folder_and_metadata(cached, synthetic_datamodule):
    cache_dir, classifier = cached
    key = ac.cache_key(common.data_identity(synthetic_datamodule), SYNTHETIC_CONFIG, 0, "mode")
    directory = cache_dir / "evaluators" / f"action-synthetic-{key}"
    assert classifier.metadata["directory"] == str(directory)
    assert sorted(p.name for p in (cache_dir / "evaluators").iterdir()) == [directory.name]  # no staging left
    assert {p.name for p in directory.iterdir()} == {"model.pt", "metadata.json", "curve.csv"}
    metadata = json.loads((directory / "metadata.json").read_text())
    assert metadata["key"] == key and metadata["seed"] == 0 and metadata["label_source"] == "mode"
    assert metadata["held_out_accuracy"] == metadata["curve"][-1]["val_accuracy"]
    assert len(metadata["curve"]) == SYNTHETIC_CONFIG.epochs
    assert metadata["config"] == SYNTHETIC_CONFIG.to_dict()
    assert metadata["windows"]["train"]["windows"] == 200 and metadata["windows"]["val"]["windows"] == 50
    assert sum(metadata["windows"]["train"]["per_class"].values()) == 200
    assert metadata["data"]["dataset"] == "synthetic" and metadata["wall_time_s"] > 0
    assert metadata["joints"] == list(evaluator_input(synthetic_datamodule).joints)
    assert metadata["input"]["constant_joints"] == list(synthetic_datamodule.constants.joints)
    lines = (directory / "curve.csv").read_text().splitlines()
    assert lines[0] == ",".join(common.CURVE_COLUMNS) and len(lines) == 1 + SYNTHETIC_CONFIG.epochs


def test_second_load_uses_the_cache(cached, synthetic_datamodule, monkeypatch):
    cache_dir, classifier = cached

    def no_training(*args, **kwargs):
        raise AssertionError("the cached classifier should have been loaded")

    monkeypatch.setattr(ac, "train_action_classifier", no_training)
    loaded = ac.load_or_train(synthetic_datamodule, cache_dir, SYNTHETIC_CONFIG, seed=0, label_source="mode")
    assert all(torch.equal(a, b) for a, b in zip(loaded.state_dict().values(), classifier.state_dict().values()))
    assert loaded.metadata["held_out_accuracy"] == classifier.metadata["held_out_accuracy"]
    clips = torch.nn.functional.normalize(torch.randn(2, 60, 32, 4), dim=-1)
    assert torch.allclose(loaded.predict_proba(clips), classifier.predict_proba(clips))
    # A different seed (or config) is another classifier: it would train.
    with pytest.raises(AssertionError, match="should have been loaded"):
        ac.load_or_train(synthetic_datamodule, cache_dir, SYNTHETIC_CONFIG, seed=1, label_source="mode")


def test_cache_key_depends_on_seed_config_labels_and_data(synthetic_datamodule):
    identity = common.data_identity(synthetic_datamodule)
    key = ac.cache_key(identity, SYNTHETIC_CONFIG, 0, "mode")
    assert key == ac.cache_key(dict(identity), SYNTHETIC_CONFIG, 0, "mode")
    assert key != ac.cache_key(identity, SYNTHETIC_CONFIG, 1, "mode")
    assert key != ac.cache_key(identity, ac.ActionClassifierConfig(), 0, "mode")
    assert key != ac.cache_key(identity, SYNTHETIC_CONFIG, 0, "action")
    assert key != ac.cache_key({**identity, "synthetic": {"seed": 5}}, SYNTHETIC_CONFIG, 0, "mode")


def test_cache_key_is_not_that_of_the_first_format(synthetic_datamodule):
    """Format 1 read other joints: its cached classifiers must never be loaded again."""
    identity = common.data_identity(synthetic_datamodule)
    first = {"version": 1, "data": identity, "config": SYNTHETIC_CONFIG.to_dict(), "seed": 0, "labels": "mode"}
    first_key = hashlib.sha256(json.dumps(first, sort_keys=True).encode()).hexdigest()[:16]
    assert ac.cache_key(identity, SYNTHETIC_CONFIG, 0, "mode") != first_key


def test_label_source_errors(synthetic_datamodule, tmp_path):
    with pytest.raises(ValueError, match="label_source='mode'"):
        ac.load_or_train(synthetic_datamodule, tmp_path, SYNTHETIC_CONFIG, label_source="action")
    with pytest.raises(ValueError, match="expected one of"):
        ac.load_or_train(synthetic_datamodule, tmp_path, SYNTHETIC_CONFIG, label_source="subject")
    assert not (tmp_path / "evaluators").exists()


def test_window_clips_are_the_last_frames(synthetic_datamodule):
    synthetic_datamodule.setup()
    dataset = synthetic_datamodule.val_set
    clips, labels = common.window_clips(dataset, torch.tensor([0, 3]), 60)
    assert clips.shape == (2, 60, 32, 4)
    assert torch.equal(clips[1], dataset[3]["future"]) and labels["mode"][1] == dataset[3]["mode"]
    with pytest.raises(ValueError, match="do not fit"):
        common.window_clips(dataset, torch.tensor([0]), dataset.length + 1)


def test_cli_errors(capsys):
    assert cli.action_main(["--dataset", "h36m"]) == 1
    assert "data.source is not set" in capsys.readouterr().err
    assert cli.action_main(["--dataset", "synthetic", "--labels", "action", "--cache-dir", "/nonexistent/x"]) == 1
    assert "label_source='mode'" in capsys.readouterr().err
    with pytest.raises(SystemExit):
        cli.action_main(["--dataset", "h36m", "--epochs", "0"])
    assert "expected a positive integer" in capsys.readouterr().err


def test_a_classifier_trains_on_one_thread_whatever_the_caller_s_setting(monkeypatch):
    config = ac.ActionClassifierConfig(n_frames=16, epochs=1, **TINY)
    train, val = toy_clips(64, seed=1), toy_clips(32, seed=2)
    results, seen = trained_at_two_then_one_thread(
        monkeypatch,
        ac,
        lambda: ac.train_action_classifier(train, val, ["still", "swinging"], config, seed=0, progress=False),
    )
    (two, _), (one, _) = results
    assert seen == [1, 1]
    assert all(torch.equal(a, b) for a, b in zip(two.network.state_dict().values(), one.network.state_dict().values()))
