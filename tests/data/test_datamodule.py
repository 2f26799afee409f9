"""The one DataModule over synthetic, Human3.6M and CMU data (SPEC 2, 3.1)."""

from __future__ import annotations

import warnings
from pathlib import Path
from typing import Any

import numpy as np
import pytest
import torch
from hydra import compose, initialize_config_dir
from hydra.utils import instantiate

from stochmotion.data.datamodule import MotionDataModule, release_rows_to_quat
from stochmotion.data.prepare import load_release

CONF = str(Path(__file__).resolve().parents[2] / "conf")
SMALL_SYNTHETIC = {"n_train": 200, "n_val": 40, "n_test": 40}


def synthetic_module(**kwargs) -> MotionDataModule:
    options: dict[str, Any] = dict(
        dataset="synthetic", batch_size=16, windows_per_epoch=64, val_windows=32, synthetic=SMALL_SYNTHETIC
    )
    options.update(kwargs)
    module = MotionDataModule(**options)
    module.setup("fit")
    return module


def test_synthetic_batches_have_the_documented_shapes_and_quaternions():
    module = synthetic_module()
    batch = next(iter(module.train_dataloader()))
    assert batch["observed"].shape == (16, 16, 32, 4) and batch["future"].shape == (16, 60, 32, 4)
    assert batch["observed"].dtype == torch.float32 and batch["action"].dtype == torch.int64
    window = torch.cat([batch["observed"], batch["future"]], dim=1)
    torch.testing.assert_close(window.norm(dim=-1), torch.ones(window.shape[:-1]), atol=1e-5, rtol=0)
    assert ((window[:, 1:] * window[:, :-1]).sum(-1) >= 0).all()  # sign-continuous in time
    assert set(batch["mode"].tolist()) <= set(range(5)) and module.synthetic_test is not None
    assert module.skeleton.n_joints == module.n_joints == 32


def test_lengths_are_configurable():
    module = synthetic_module(n_observed=10, n_predicted=25)
    batch = next(iter(module.val_dataloader()))
    assert batch["observed"].shape[1:3] == (10, 32) and batch["future"].shape[1] == 25


def test_training_windows_are_random_per_epoch_and_reproducible():
    first, second = synthetic_module(), synthetic_module()
    loader_a, loader_b = first.train_dataloader(), second.train_dataloader()
    epoch0 = next(iter(loader_a))["sequence"]
    assert torch.equal(epoch0, next(iter(loader_b))["sequence"])  # same seed, same windows
    loader_a.sampler.set_epoch(1)
    assert not torch.equal(epoch0, next(iter(loader_a))["sequence"])  # a new draw each epoch
    assert len(loader_a) == 64 // 16
    val = [b["sequence"] for b in first.val_dataloader()]
    assert all(torch.equal(x, y) for x, y in zip(val, (b["sequence"] for b in first.val_dataloader())))


SMALL_RELEASE = {"batch_size": 8, "windows_per_epoch": 32, "n_observed": 10, "n_predicted": 20}


def test_validation_tail_never_overlaps_training_frames(build_release_module):
    module = build_release_module(**SMALL_RELEASE, val_fraction=0.2)
    release = module.release
    train = {s.key: s for s in module.train_set.sequences}
    val = {s.key: s for s in module.val_set.sequences}
    assert not any(key.startswith("S5/") for key in list(train) + list(val))  # the test subject stays out
    quat = release_rows_to_quat(release.frames("S1/walking_1"))
    split = len(quat) - round(0.2 * len(quat))
    torch.testing.assert_close(train["S1/walking_1"].quat, quat[:split])
    torch.testing.assert_close(val["S1/walking_1@tail"].quat, quat[split:])


def test_validation_subjects_and_odd_frame_augmentation(build_release_module):
    module = build_release_module(**SMALL_RELEASE, val_subjects=[11], odd_frame_augmentation=True)
    train_keys = {s.key for s in module.train_set.sequences}
    assert {s.key.split("/")[0] for s in module.val_set.sequences} == {"S11"}
    assert not any(key.startswith(("S11/", "S5/")) for key in train_keys)
    assert "S1/walking_1@odd" in train_keys and "S1/walking_1" in train_keys
    odd = next(s for s in module.train_set.sequences if s.key == "S1/walking_1@odd")
    torch.testing.assert_close(odd.quat, release_rows_to_quat(module.release.frames("S1/walking_1", phase=1)))
    assert module.actions[odd.action] == "walking"


def test_release_without_source_is_a_clear_error():
    with pytest.raises(ValueError, match="data.source is not set for h36m"):
        MotionDataModule(dataset="h36m", source=None)
    with pytest.raises(ValueError, match="data.dataset='h3.6m'"):
        MotionDataModule(dataset="h3.6m")


@pytest.mark.parametrize("name", ["synthetic", "h36m", "cmu"])
def test_hydra_data_configs_build_the_module(name, small_h36m, tmp_path):
    overrides = [f"data={name}", f"paths.cache_dir={tmp_path}"]
    with initialize_config_dir(config_dir=CONF, version_base="1.3"):
        cfg = compose(config_name="evaluate", overrides=overrides)
    module = instantiate(cfg.data)
    assert isinstance(module, MotionDataModule) and module.dataset == name
    assert (module.n_observed, module.n_predicted) == (16, 60)
    if name == "synthetic":
        module.synthetic_options.update(SMALL_SYNTHETIC)
        module.setup("fit")
        assert len(module.train_set) == SMALL_SYNTHETIC["n_train"]
    else:
        assert module.source.endswith(("h3.6m.zip", "cmu_mocap.zip"))


def test_release_rows_to_quat_matches_the_release(small_h36m, tmp_path):
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        release = load_release("h36m", small_h36m, tmp_path / "cache")
    from stochmotion.geometry import quat_to_release

    rows = release.frames("S1/eating_2")
    back = quat_to_release(release_rows_to_quat(rows).double()).numpy()
    # Same rotations: compare through rotation matrices is overkill here; the exp maps are short.
    np.testing.assert_allclose(back[:, 3:], rows[:, 3:], atol=1e-5)
