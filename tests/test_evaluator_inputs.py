"""What the learned evaluators read (SPEC 5): informative joints only, one conversion for training and evaluation."""

from __future__ import annotations

import warnings

import pytest
import torch
from conftest import real_archive, release_rows

from stochmotion.data.constants import constant_columns, constant_rotations
from stochmotion.data.datamodule import MotionDataModule
from stochmotion.evaluation.predictors import Predictor
from stochmotion.evaluation.scoring import EvaluationOptions, evaluate_method
from stochmotion.evaluators import action as ac
from stochmotion.evaluators import common
from stochmotion.evaluators import quality as qc
from stochmotion.evaluators.inputs import EvaluatorInput, evaluator_input, informative_joints
from stochmotion.geometry import quat_normalize
from stochmotion.skeleton import CMU_SKELETON, H36M_SKELETON

pytestmark = pytest.mark.usefixtures("one_thread")

TINY = ac.ActionClassifierConfig(channels=(8, 8, 8, 8, 8, 8), hidden=8, n_train_windows=6, n_val_windows=4)
SYNTHETIC = {"n_train": 40, "n_val": 10, "n_test": 12}


@pytest.fixture(scope="module")
def synthetic_module():
    module = MotionDataModule(dataset="synthetic", synthetic=SYNTHETIC)
    module.setup()
    return module


@pytest.fixture(scope="module")
def real_cache(tmp_path_factory):
    return tmp_path_factory.mktemp("real-cache")


def real_module(dataset: str, cache) -> MotionDataModule:
    archive = real_archive("h3.6m.zip" if dataset == "h36m" else "cmu_mocap.zip")
    module = MotionDataModule(dataset=dataset, source=str(archive), cache_dir=str(cache))
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")  # the releases' known duplicates and missing files
        module.setup()
    return module


def cmu_constants_measured_on_random_rows():
    """CMU rows (a random walk) whose hip (1) and collar (20) joints never rotate, measured as the data is."""
    held = [3 + 3 * j + a for j in (1, 20) for a in range(3)]
    rows = release_rows(500, 3 + 3 * CMU_SKELETON.n_joints, seed=7, constant=tuple(held))
    return constant_rotations(constant_columns(rows), rows.mean(axis=0))


def random_clips(n: int, n_joints: int, seed: int) -> torch.Tensor:
    generator = torch.Generator().manual_seed(seed)
    return quat_normalize(torch.randn(n, 60, n_joints, 4, generator=generator))


def assert_informative(inputs: EvaluatorInput) -> None:
    lengths = inputs.skeleton.bone_lengths()
    constant = set(inputs.constants.joints)
    assert inputs.constants.joints, "the data should have constant joints"
    assert not constant & set(inputs.joints)
    assert all(lengths[j] > 0 for j in inputs.joints)
    # Nothing else is left out: every joint that moves and has a bone is read.
    assert set(inputs.joints) == {j for j in range(inputs.skeleton.n_joints) if j not in constant and lengths[j] > 0}


# ---------------------------------------------------------------------------- joints


def test_synthetic_joints_read_are_neither_constant_nor_on_their_parent(synthetic_module):
    inputs = evaluator_input(synthetic_module)
    assert_informative(inputs)
    data, _ = ac.training_clips(synthetic_module, TINY, seed=0, label_source="mode", classes=list("abcde"))
    assert data["train"][0].shape == (6, 60, len(inputs.joints), 3)


@pytest.mark.real_data
@pytest.mark.slow
@pytest.mark.parametrize("dataset", ["h36m", "cmu"])
def test_real_joints_read_are_neither_constant_nor_on_their_parent(dataset, real_cache):
    module = real_module(dataset, real_cache)
    inputs = evaluator_input(module)
    assert_informative(inputs)
    assert inputs.constants.joints == module.constants.joints  # the prepared manifest's
    assert 0 not in inputs.joints  # the root sits at the origin


def test_a_constant_joint_rotation_changes_no_classifier_output(synthetic_module):
    for inputs in (
        evaluator_input(synthetic_module),
        EvaluatorInput(CMU_SKELETON, cmu_constants_measured_on_random_rows()),
    ):
        clips = random_clips(4, inputs.skeleton.n_joints, seed=1)
        moved = clips.clone()
        held = list(inputs.constants.joints)
        moved[:, :, held] = random_clips(4, inputs.skeleton.n_joints, seed=2)[:, :, held]
        assert not torch.equal(
            inputs.skeleton.forward_kinematics(clips.double()), inputs.skeleton.forward_kinematics(moved.double())
        )
        assert torch.equal(inputs(clips), inputs(moved))
        action = ac.ActionClassifier(TINY, ["a", "b"], len(inputs.joints), inputs.to_dict()).eval()
        assert torch.equal(action.predict_proba(clips), action.predict_proba(moved))
        quality = qc.QualityClassifier(6 * len(inputs.joints), 8, inputs=inputs.to_dict())
        assert torch.equal(quality.predict_proba(clips), quality.predict_proba(moved))
    # CMU's hip 1 carries the leg 2..6: without holding it, the leg would move.
    assert {2, 3, 4, 5} <= set(inputs.joints)


def test_positions_are_aligned_forward_kinematics_of_the_informative_joints(synthetic_module):
    inputs = evaluator_input(synthetic_module)
    clips = synthetic_module.train_set.sequences[0].quat[None, :60]
    aligned = clips.double().clone()
    aligned[..., 0, :] = torch.tensor([1.0, 0, 0, 0], dtype=torch.float64)
    expected = H36M_SKELETON.forward_kinematics(aligned)[..., list(inputs.joints), :].float()
    # No joint read descends from a constant one on this skeleton: holding them moves nothing read.
    assert torch.allclose(inputs(clips), expected, atol=1e-6)
    assert torch.equal(inputs(clips), inputs(-clips))  # a quaternion's sign is no information


def test_the_input_round_trips_and_refuses_other_joints(synthetic_module):
    inputs = evaluator_input(synthetic_module)
    again = EvaluatorInput.from_dict(inputs.to_dict())
    assert again.joints == inputs.joints and again.constants == inputs.constants
    saved = {**inputs.to_dict(), "joints": [0, *inputs.joints]}
    with pytest.raises(ValueError, match="differ from those recomputed"):
        EvaluatorInput.from_dict(saved)
    with pytest.raises(ValueError, match="constant rotations of 32 joints"):
        informative_joints(CMU_SKELETON, inputs.constants)


# ------------------------------------------------------- training path = evaluation path


class OfferedClips(Predictor):
    """A method whose samples are the given clips, in the order of the conditions; still elsewhere."""

    name = "offered_clips"

    def __init__(self, clips: torch.Tensor):
        self.clips, self.used = clips, 0

    def sample(self, observed, k, steps, **options):
        if steps != self.clips.shape[1]:  # the standard Euler windows: hold the last pose
            return observed[:, None, -1:].expand(-1, k, steps, -1, -1).clone()
        batch = self.clips[self.used : self.used + len(observed)]
        self.used += len(observed)
        return batch[:, None].expand(-1, k, -1, -1, -1).clone()


def assert_same_inputs_on_both_paths(module: MotionDataModule, label_source: str) -> float:
    """Real training clips through `training_clips` and, as a method's samples, through `evaluate_method`.

    Returns how far (metres) the clips' positions with the root rotation kept are from those inputs.
    """
    classes = ac.class_names(module, label_source)
    config = ac.ActionClassifierConfig(**{**TINY.to_dict(), "n_train_windows": 5})
    trained_on, _ = ac.training_clips(module, config, seed=3, label_source=label_source, classes=classes)
    assert module.train_set is not None
    indices = common.random_indices(len(module.train_set), config.n_train_windows, seed=3)
    clips, _ = common.window_clips(module.train_set, indices, config.n_frames)  # the same clips, as quaternions

    inputs = evaluator_input(module)
    classifier = ac.ActionClassifier(config, classes, len(inputs.joints), inputs.to_dict())
    seen = []
    classifier.network.register_forward_pre_hook(lambda network, args: seen.append(args[0]))
    options = EvaluationOptions(k=2, n_conditions=len(clips), euler_k=1, quality=False)
    method = OfferedClips(clips)
    metrics, _ = evaluate_method(method, module, options, {"inception": classifier.predict_proba})
    assert method.used == len(clips) and metrics["inception_score"] is not None
    evaluated = torch.cat(seen).unflatten(0, (len(clips), 2))  # (N, K, T, J', 3)
    for sample in range(2):
        assert torch.equal(evaluated[:, sample], trained_on["train"][0])
    unaligned = module.skeleton.forward_kinematics(clips.double())[..., list(inputs.joints), :]
    return float((unaligned - trained_on["train"][0]).abs().max())


def test_training_and_evaluation_give_the_classifier_the_same_inputs_synthetic(synthetic_module):
    assert assert_same_inputs_on_both_paths(synthetic_module, "mode") > 0.01


@pytest.mark.real_data
@pytest.mark.slow
@pytest.mark.parametrize("dataset", ["h36m", "cmu"])
def test_training_and_evaluation_give_the_classifier_the_same_inputs_real(dataset, real_cache):
    # Keeping the root rotation (as the evaluation's pred_pos does) would move the inputs by centimetres at least.
    assert assert_same_inputs_on_both_paths(real_module(dataset, real_cache), "action") > 0.01
