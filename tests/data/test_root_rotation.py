"""The root's rotation of the position protocol's data (`data.root_rotation`, SPEC 4.4): relative
to each window's last observed frame, it gives back the protocol's true positions."""

from __future__ import annotations

import json
import warnings
from pathlib import Path

import pytest
import torch
from conftest import write_release
from hydra import compose, initialize_config_dir
from hydra.utils import instantiate
from position_release import miniature_files

from stochmotion import geometry as g
from stochmotion.data import positions
from stochmotion.data.datamodule import MotionDataModule
from stochmotion.data.root_rotation import recorded_representation, representation, short_representation
from stochmotion.evaluation.positions import sample_positions
from stochmotion.evaluation.root_drift import root_increments
from stochmotion.reports.position_records import read_records

CONF = str(Path(__file__).resolve().parents[2] / "conf")
IDENTITY = torch.tensor([1.0, 0.0, 0.0, 0.0])


@pytest.fixture(scope="module")
def source(tmp_path_factory) -> Path:
    return write_release(tmp_path_factory.mktemp("src"), miniature_files(), as_zip=True, prefix="h3.6m/dataset/")


def module_of(source: Path, cache: Path, *overrides: str) -> MotionDataModule:
    base = ["data=h36m_positions", f"data.source={source}", f"paths.cache_dir={cache}"]
    small = ["data.batch_size=4", "data.windows_per_epoch=8", "data.val_fraction=0.5"]
    with initialize_config_dir(config_dir=CONF, version_base="1.3"):
        cfg = compose(config_name="evaluate", overrides=base + small + list(overrides))
    module = instantiate(cfg.data)
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        module.setup("fit")
    return module


@pytest.fixture(scope="module")
def relative(source, tmp_path_factory) -> MotionDataModule:
    return module_of(source, tmp_path_factory.mktemp("cache"))


def test_the_protocol_s_default_is_the_root_relative_to_the_last_observed_frame(relative):
    assert relative.root_rotation == "relative"
    batch = next(iter(relative.test_dataloader()))
    last = batch["observed"][:, -1, 0]  # (B, 4)
    torch.testing.assert_close(last, IDENTITY.expand_as(last), atol=1e-6, rtol=0)
    item = relative.train_set[3]
    torch.testing.assert_close(item["observed"][-1, 0], IDENTITY, atol=1e-6, rtol=0)
    assert not torch.allclose(item["future"][:, 0], IDENTITY.expand(100, 4), atol=1e-3)  # the root turns
    # Sign-continuous in time, as every joint's quaternion is.
    root = torch.cat((item["observed"][:, 0], item["future"][:, 0]))
    assert bool(((root[1:] * root[:-1]).sum(-1) >= 0).all())


def test_relative_test_windows_give_back_the_protocol_s_positions(relative):
    release, windows = relative.load_release(), relative.test_windows()
    truth = torch.from_numpy(positions.window_positions(release, windows)).double()  # (W, 125, 16, 3)
    initial = positions.last_observed_orientations(release, windows)
    test_set = relative.test_dataloader().dataset
    for index in (0, len(windows) // 2, len(windows) - 1):
        item = test_set[index]
        future = sample_positions(item["future"][None, None], initial[index : index + 1], "relative")
        torch.testing.assert_close(future[0, 0], truth[index, 25:], atol=2e-5, rtol=0)
        observed = positions.protocol_positions(item["observed"].double(), initial=initial[index], root="relative")
        torch.testing.assert_close(observed, truth[index, :25], atol=2e-5, rtol=0)


def test_relative_training_windows_give_back_the_release_s_positions(relative):
    sequence, start = relative.train_set.locate(5)
    key = relative.train_set.sequences[sequence].key  # a training sequence from frame 0 of the release
    item = relative.train_set[5]
    orientation = relative.train_set.sequences[sequence].quat[start + 24, 0].double()  # absolute
    window = torch.cat((item["observed"], item["future"])).double()
    ours = positions.protocol_positions(window, initial=g.quat_to_rotmat(orientation), root="relative")
    truth = positions.protocol_positions(relative.release.frames(key))[start : start + 125]
    torch.testing.assert_close(ours, truth, atol=2e-5, rtol=0)


def test_the_increments_of_a_relative_root_are_the_release_s(relative, source, tmp_path):
    increments = module_of(source, tmp_path, "data.root_rotation=increments")
    ours, theirs = (module.test_dataloader().dataset[7]["future"][:, 0] for module in (relative, increments))
    recovered = root_increments(ours.double(), "relative")
    same_sign = torch.where((recovered * theirs.double()).sum(-1, keepdim=True) < 0, -recovered, recovered)
    torch.testing.assert_close(same_sign, theirs.double(), atol=1e-5, rtol=0)
    torch.testing.assert_close(root_increments(theirs, "increments"), theirs)


def test_the_option_takes_two_values_and_the_positions_data_only():
    with pytest.raises(
        ValueError, match=r"data.root_rotation='absolute'; expected one of \('increments', 'relative'\)"
    ):
        MotionDataModule(dataset="h36m_positions", source="x.zip", downsample=1, root_rotation="absolute")
    for dataset in ("synthetic", "h36m"):
        with pytest.raises(ValueError, match=f"applies to the position protocol's data.*data.dataset={dataset}"):
            MotionDataModule(dataset=dataset, source="x.zip", root_rotation="relative")
    with pytest.raises(ValueError, match="root='sideways'"):
        positions.protocol_positions(torch.zeros(1, 32, 4), root="sideways")


def test_records_before_the_option_read_as_the_increments(tmp_path):
    legacy = "rotations through forward kinematics"
    assert recorded_representation(legacy) == representation("quaternions", "increments") != legacy
    assert recorded_representation("positions") == "positions" == representation("positions", "relative")
    for name, value in (("old", legacy), ("new", representation("quaternions", "relative"))):
        (tmp_path / name).mkdir()
        record = {"method": "yan", "representation": value, "metrics": {"all": {"ade": 1.0}}}
        (tmp_path / name / "position_protocol.json").write_text(json.dumps(record))
    read = [r["representation"] for r in read_records(tmp_path)]
    assert read == [representation("quaternions", "relative"), representation("quaternions", "increments")]


def test_a_figure_names_a_representation_in_a_few_words():
    assert short_representation(representation("quaternions", "relative")) == "root relative"
    assert short_representation(representation("quaternions", "increments")) == "root increments"
    assert short_representation("positions") == "positions"
