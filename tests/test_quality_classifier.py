"""Real-vs-generated classifier (SPEC 5, Quality): learning, chance level, balance, files, CLI."""

from __future__ import annotations

import json

import numpy as np
import pytest
import torch
from conftest import trained_at_two_then_one_thread

from stochmotion.evaluators import cli
from stochmotion.evaluators import quality as qc
from stochmotion.evaluators import splits as qsplits

CONFIG = qc.QualityClassifierConfig(hidden_size=32, epochs=8, batch_size=32)


pytestmark = pytest.mark.usefixtures("one_thread")


def motions(n: int, seed: int, offset: float = 0.0, n_frames: int = 12, n_features: int = 6) -> torch.Tensor:
    """Random-walk sequences (n, T, D), shifted by `offset`."""
    generator = torch.Generator().manual_seed(seed)
    return 0.1 * torch.randn(n, n_frames, n_features, generator=generator).cumsum(1) + offset


def test_separable_generated_motions_are_found():
    real = motions(300, seed=1)
    generated = [motions(100, seed=2, offset=3.0), motions(200, seed=3, offset=3.0)]
    classifier, metadata = qc.train_quality_classifier(real, generated, seed=0, config=CONFIG, progress=False)
    assert metadata["held_out_accuracy"] > 0.97
    assert metadata["quality"] == pytest.approx(1 - metadata["held_out_accuracy"])
    assert metadata["n_real"] == metadata["n_generated"] == 300
    assert metadata["n_held_out"] == 120 and metadata["n_train"] == 480  # 20 % of each class
    counts = metadata["generated_per_checkpoint"]
    assert [c["count"] for c in counts] == [100, 200] and sum(c["held_out"] for c in counts) == 60
    assert len(metadata["curve"]) == CONFIG.epochs
    probability = classifier.predict_proba(torch.cat((real[:5], generated[0][:5])))
    assert (probability[:5] > 0.5).all() and (probability[5:] < 0.5).all()


def test_same_distribution_is_near_chance():
    real, generated = motions(300, seed=1), motions(300, seed=2)
    _, metadata = qc.train_quality_classifier(real, generated, seed=0, config=CONFIG, progress=False)
    assert abs(metadata["held_out_accuracy"] - 0.5) < 0.15


def test_unbalanced_or_mismatched_inputs_raise():
    with pytest.raises(ValueError, match="balanced"):
        qc.train_quality_classifier(motions(10, 1), [motions(4, 2), motions(5, 3)], progress=False)
    with pytest.raises(ValueError, match="differ in shape"):
        qc.train_quality_classifier(motions(10, 1), motions(10, 2, n_frames=8), progress=False)
    with pytest.raises(ValueError, match="different shapes"):
        qc.concatenate_generated([motions(5, 1), motions(5, 2, n_features=3)])
    with pytest.raises(ValueError, match="held_out_fraction"):
        qc.train_quality_classifier(motions(10, 1), motions(10, 2), held_out_fraction=1.0, progress=False)
    with pytest.raises(ValueError, match="names"):
        qc.concatenate_generated([motions(5, 1)], names=["a", "b"])


def test_stratified_split():
    labels = torch.tensor([1] * 50 + [0] * 30)
    train, held_out = qsplits.stratified_split(labels, 0.2, seed=0)
    assert (labels[held_out] == 1).sum() == 10 and (labels[held_out] == 0).sum() == 6
    assert sorted(torch.cat((train, held_out)).tolist()) == list(range(80))
    assert torch.equal(held_out, qsplits.stratified_split(labels, 0.2, seed=0)[1])


def test_grouped_split_holds_out_whole_groups():
    labels = torch.tensor([1] * 40 + [0] * 40)
    groups = torch.arange(80) // 4 % 10  # ten groups, each with real and generated motions
    train, held_out = qsplits.grouped_split(labels, groups, 0.2, seed=0)
    assert sorted(torch.cat((train, held_out)).tolist()) == list(range(80))
    assert not set(groups[train].tolist()) & set(groups[held_out].tolist())
    assert len(held_out) == 16 and set(labels[held_out].tolist()) == {0, 1}
    assert not torch.equal(held_out, qsplits.grouped_split(labels, groups, 0.2, seed=1)[1])
    with pytest.raises(ValueError, match="one side of the split"):
        qsplits.grouped_split(labels, torch.arange(80) // 40, 0.2, seed=0)  # a group per class
    with pytest.raises(ValueError, match="one per motion"):
        qsplits.grouped_split(labels, groups[:10], 0.2, seed=0)


def test_folds_hold_out_every_motion_once_and_no_group_on_both_sides():
    labels = torch.tensor([1] * 60 + [0] * 60)
    groups = torch.arange(120) // 3 % 20  # twenty groups of both classes
    splits = qsplits.fold_splits(labels, groups, 4, seed=0)
    held = torch.cat([h for _, h in splits])
    assert sorted(held.tolist()) == list(range(120))
    for train, held_out in splits:
        assert not set(groups[train].tolist()) & set(groups[held_out].tolist())
    with pytest.raises(ValueError, match="cannot fill"):
        qsplits.fold_splits(labels, groups, 21, seed=0)

    real, generated = motions(90, seed=1), motions(90, seed=2, offset=3.0)
    _, metadata = qc.train_quality_classifier(
        real, generated, seed=0, config=CONFIG, folds=3, groups=torch.arange(180) % 30, progress=False
    )
    assert metadata["n_held_out"] == 180 and len(metadata["folds"]) == 3
    assert sum(f["n_held_out"] for f in metadata["folds"]) == 180
    assert metadata["held_out_accuracy"] > 0.97 and "3 folds" in metadata["held_out_split"]


def test_quaternions_are_read_through_the_evaluator_input():
    from stochmotion.data.datamodule import MotionDataModule
    from stochmotion.evaluators.inputs import evaluator_input

    inputs = evaluator_input(MotionDataModule(dataset="synthetic", synthetic={"n_train": 20, "n_val": 5, "n_test": 5}))
    quat = torch.nn.functional.normalize(torch.randn(6, 10, 32, 4), dim=-1)
    flipped = quat * torch.where(torch.rand(6, 10, 32, 1) < 0.5, -1.0, 1.0)
    features = qc.motion_features(quat, inputs)
    assert features.shape == (6, 10, 6 * len(inputs.joints))
    assert torch.equal(features, qc.motion_features(flipped, inputs))
    with pytest.raises(ValueError, match="need the data's EvaluatorInput"):
        qc.motion_features(quat)
    with pytest.raises(ValueError, match="need inputs=EvaluatorInput"):
        qc.train_quality_classifier(quat, flipped, config=CONFIG, progress=False)
    _, metadata = qc.train_quality_classifier(
        quat,
        flipped,
        config=qc.QualityClassifierConfig(hidden_size=4, epochs=1),
        inputs=inputs,
        held_out_fraction=0.5,
        progress=False,
    )
    assert metadata["input"]["joints"] == list(inputs.joints) and metadata["input"]["features_per_frame"] == 6 * len(
        inputs.joints
    )


def test_output_folder_and_reload(tmp_path):
    real, generated = motions(60, seed=1), motions(60, seed=2, offset=3.0)
    out = tmp_path / "quality"
    config = qc.QualityClassifierConfig(hidden_size=16, epochs=2)
    classifier, metadata = qc.train_quality_classifier(
        real,
        [generated],
        seed=3,
        config=config,
        checkpoint_names=["step100"],
        output_dir=out,
        progress=False,
    )
    assert {p.name for p in out.iterdir()} == {"model.pt", "metadata.json", "curve.csv"}
    saved = json.loads((out / "metadata.json").read_text())
    assert saved["seed"] == 3 and saved["generated_per_checkpoint"][0]["name"] == "step100"
    assert saved["held_out_accuracy"] == metadata["held_out_accuracy"]
    assert len((out / "curve.csv").read_text().splitlines()) == 1 + config.epochs
    loaded = qc.QualityClassifier.load(out)
    assert torch.allclose(loaded.predict_proba(real[:4]), classifier.predict_proba(real[:4]))
    with pytest.raises(FileExistsError):
        qc.train_quality_classifier(real, generated, config=config, output_dir=out, progress=False)


def test_cli(tmp_path, capsys):
    real, generated = motions(40, seed=1), motions(40, seed=2, offset=3.0)
    torch.save(real, tmp_path / "real.pt")
    np.save(tmp_path / "step1.npy", generated[:20].numpy())
    torch.save({"samples": generated[20:]}, tmp_path / "step2.pt")
    out = tmp_path / "out"
    argv = [
        "--real",
        str(tmp_path / "real.pt"),
        "--generated",
        str(tmp_path / "step1.npy"),
        str(tmp_path / "step2.pt"),
        "--out",
        str(out),
        "--epochs",
        "2",
    ]
    assert cli.quality_main(argv) == 0
    printed = capsys.readouterr().out
    assert "held-out accuracy" in printed and str(out / "metadata.json") in printed
    counts = json.loads((out / "metadata.json").read_text())["generated_per_checkpoint"]
    assert [(c["name"], c["count"]) for c in counts] == [("step1", 20), ("step2", 20)]
    assert cli.quality_main(argv) == 1 and "already exists" in capsys.readouterr().err
    assert (
        cli.quality_main(
            [
                "--real",
                str(tmp_path / "missing.pt"),
                "--generated",
                str(tmp_path / "step1.npy"),
                "--out",
                str(tmp_path / "o2"),
            ]
        )
        == 1
    )
    assert "no such file" in capsys.readouterr().err
    np.save(tmp_path / "quat.npy", torch.nn.functional.normalize(torch.randn(4, 6, 32, 4), dim=-1).numpy())
    assert (
        cli.quality_main(
            [
                "--real",
                str(tmp_path / "quat.npy"),
                "--generated",
                str(tmp_path / "quat.npy"),
                "--out",
                str(tmp_path / "o3"),
            ]
        )
        == 1
    )
    assert "need inputs=EvaluatorInput" in capsys.readouterr().err


def test_real_motions_from_a_data_module():
    from stochmotion.data.datamodule import MotionDataModule

    datamodule = MotionDataModule(dataset="synthetic", synthetic={"n_train": 30, "n_val": 10, "n_test": 10})
    real = qc.real_motions(datamodule, 20, 60, seed=0)
    assert real.shape == (20, 60, 32, 4)
    assert torch.equal(real, qc.real_motions(datamodule, 20, 60, seed=0))
    with pytest.raises(ValueError, match="windows"):
        qc.real_motions(datamodule, 31, 60, seed=0)


def test_a_quality_classifier_trains_on_one_thread_whatever_the_caller_s_setting(monkeypatch):
    real, generated = motions(48, 1), motions(48, 2)
    results, seen = trained_at_two_then_one_thread(
        monkeypatch, qc, lambda: qc.train_quality_classifier(real, generated, seed=0, config=CONFIG, progress=False)
    )
    (two, first), (one, second) = results
    assert seen == [1, 1] and first["held_out_accuracy"] == second["held_out_accuracy"]
    assert all(torch.equal(a, b) for a, b in zip(two.state_dict().values(), one.state_dict().values()))
