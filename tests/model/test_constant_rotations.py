"""Rotations constant in the training data are held, not predicted (SPEC 3.1)."""

import numpy as np
import pytest
import torch
from conftest import real_archive

from stochmotion.data.constants import ConstantRotations, constant_columns, constant_rotations
from stochmotion.data.datamodule import MotionDataModule
from stochmotion.geometry import quat_normalize
from stochmotion.network import MotionNetwork

# Human3.6M (SPEC 3.1): joints that never rotate, and joints that rotate about x only.
H36M_CONSTANT = (5, 10, 15, 20, 21, 22, 23, 28, 29, 30, 31)
H36M_ONE_AXIS = (2, 4, 7, 9, 18, 26)


@pytest.fixture(scope="module")
def synthetic_constants() -> ConstantRotations:
    datamodule = MotionDataModule("synthetic", synthetic={"n_train": 200, "n_val": 20, "n_test": 20})
    datamodule.setup()
    assert datamodule.constants is not None
    return datamodule.constants


def test_constants_follow_the_columns():
    values = np.zeros(3 + 3 * 4)
    values[3 + 3 * 1 : 6 + 3 * 1] = [0.3, 0.0, 0.0]  # joint 1: constant rotation about x
    values[3 + 3 * 3] = 0.5  # joint 3: column x constant at 0.5, cannot be held by a component
    columns = [4, 5, 6, 7, 8, 10, 11, 12]  # joint 0: y, z; joint 1: all; joint 2: y, z; joint 3: x
    made = constant_rotations(np.array(columns), values)
    assert made.joints == (1,) and made.unheld == (3,)
    assert made.zero_components == ((0, 2), (0, 3), (2, 2), (2, 3))
    assert made.quaternions[0] == pytest.approx((np.cos(0.15), np.sin(0.15), 0.0, 0.0))
    assert made.moving_joints == (0, 2, 3)
    assert ConstantRotations.from_dict(made.to_dict()) == made
    rows = np.random.default_rng(0).normal(size=(50, 6))
    rows[:, 2] = 7.0
    assert constant_columns(rows).tolist() == [2]


def test_synthetic_constants_are_the_h36m_ones(synthetic_constants):
    assert synthetic_constants.joints == H36M_CONSTANT
    assert sorted({j for j, _ in synthetic_constants.zero_components}) == list(H36M_ONE_AXIS)


def test_h36m_constants_from_the_manifest(tmp_path):
    datamodule = MotionDataModule("h36m", str(real_archive("h3.6m.zip")), cache_dir=str(tmp_path))
    datamodule.setup()
    constants = datamodule.constants
    assert constants.joints == H36M_CONSTANT and constants.unheld == ()
    assert constants.zero_components == tuple((j, c) for j in H36M_ONE_AXIS for c in (2, 3))


def model_with(constants: ConstantRotations | None, hold: bool = True) -> MotionNetwork:
    torch.manual_seed(0)
    model = MotionNetwork(
        {"_target_": "stochmotion.mixmatch.MixAndMatch"},
        hidden_size=16,
        n_predicted=6,
        constants=constants.to_dict() if constants else None,
        hold_constant=hold,
    )
    with torch.no_grad():  # a head that moves every joint, unlike the zero initialisation
        model.pose_head.weight.normal_(std=0.5)
        model.pose_head.bias.normal_(std=0.5)
    return model


def observed_from(constants: ConstantRotations) -> torch.Tensor:
    """Random past poses that obey the constants, as real data does."""
    return model_with(constants).hold(torch.randn(3, 5, 32, 4))


def test_every_sample_holds_the_constant_rotations(synthetic_constants):
    model = model_with(synthetic_constants)
    samples = model.sample(observed_from(synthetic_constants), 4).quaternions  # (B, K, T, J, 4)
    held = list(synthetic_constants.joints)
    table = torch.tensor(synthetic_constants.quaternions)
    assert torch.equal(samples[..., held, :], table.expand_as(samples[..., held, :]))
    for joint, component in synthetic_constants.zero_components:
        assert torch.equal(samples[..., joint, component], torch.zeros_like(samples[..., joint, component]))
    moving = list(synthetic_constants.moving_joints)
    assert samples[..., moving, :].diff(dim=2).abs().amax() > 1e-3  # the other joints do move
    free = model_with(synthetic_constants, hold=False).sample(observed_from(synthetic_constants), 4).quaternions
    assert not torch.equal(free[..., held, :], table.expand_as(free[..., held, :]))


def test_losses_ignore_the_constant_joints(synthetic_constants):
    model = model_with(synthetic_constants)
    future = observed_from(synthetic_constants)
    predicted = future.clone()
    predicted[..., list(synthetic_constants.joints), :] = quat_normalize(torch.randn(3, 5, 11, 4))
    assert model.sequence_losses(predicted, future)["rot"].abs().max() == 0.0
    observed = observed_from(synthetic_constants)
    out, _ = model(observed, future)
    terms = model.losses(out, future, torch.zeros(3))
    (terms["rot"] + terms["skl"]).backward()
    rows = model.pose_head.weight.grad.view(32, 4, -1)
    assert rows[list(synthetic_constants.joints)].abs().max() == 0.0  # nothing is learnt for them
    assert rows[list(synthetic_constants.moving_joints)].abs().max() > 0.0
