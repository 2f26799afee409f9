"""Tests for stochmotion.skeleton: skeleton constants (SPEC 2.1, 2.2) and FK (SPEC 2.3)."""

from __future__ import annotations

import math
import pickle

import pytest
import torch

from stochmotion import geometry as g
from stochmotion.skeleton import (
    CMU_SKELETON,
    H36M_POSITION_JOINTS,
    H36M_SKELETON,
    Skeleton,
    skeleton_for,
)

F64 = torch.float64
SKELETONS = [H36M_SKELETON, CMU_SKELETON]
IDS = ["h36m", "cmu"]


def random_quats(shape: tuple[int, ...], seed: int, dtype=F64) -> torch.Tensor:
    gen = torch.Generator().manual_seed(seed)
    return g.quat_normalize(torch.randn(*shape, 4, generator=gen, dtype=dtype))


def descendants(skeleton: Skeleton, joint: int) -> set[int]:
    out: set[int] = set()
    for j, p in enumerate(skeleton.parents):
        if p == joint or p in out:
            out.add(j)
    return out


def rest_positions(skeleton: Skeleton) -> torch.Tensor:
    """(J, 3) offsets summed along each joint's chain to the root."""
    pos = torch.zeros(skeleton.n_joints, 3, dtype=F64)
    for j, p in enumerate(skeleton.parents):
        if p >= 0:
            pos[j] = pos[p] + skeleton.offsets[j]
    return pos


def identity_quats(*shape: int) -> torch.Tensor:
    q = torch.zeros(*shape, 4, dtype=F64)
    q[..., 0] = 1.0
    return q


# --------------------------------------------------------------------------
# Constants
# --------------------------------------------------------------------------


def test_h36m_constants():
    s = H36M_SKELETON
    assert s.n_joints == 32 and len(s.parents) == 32
    assert s.offsets.shape == (32, 3) and s.offsets.dtype == F64
    assert s.parents[:6] == (-1, 0, 1, 2, 3, 4) and s.parents[-1] == 30
    # Millimetres in SPEC 2.1, metres here.
    assert s.offsets[2, 1].item() == pytest.approx(-0.442894612)
    assert s.offsets[30, 1].item() == pytest.approx(0.137499922)
    assert s.translation_scale == pytest.approx(1e-3)
    assert H36M_POSITION_JOINTS == (0, 1, 2, 3, 6, 7, 8, 12, 13, 14, 15, 17, 18, 19, 25, 26, 27)


def test_cmu_constants():
    s = CMU_SKELETON
    assert s.n_joints == 38 and len(s.parents) == 38
    assert s.offsets.shape == (38, 3)
    assert s.parents[20] == 15 and s.parents[-1] == 36
    # SPEC 2.2 raw values x 70 (millimetres) / 1000.
    assert s.offsets[3, 0].item() == pytest.approx(2.5972 * 0.07)
    assert s.offsets[37, 2].item() == pytest.approx(0.59786 * 0.07)
    assert s.translation_scale == pytest.approx(0.07)


@pytest.mark.parametrize("skeleton", SKELETONS, ids=IDS)
def test_children_and_bone_lengths(skeleton):
    kids = skeleton.children()
    assert len(kids) == skeleton.n_joints
    assert sum(len(k) for k in kids) == skeleton.n_joints - 1
    for j, p in enumerate(skeleton.parents):
        if p >= 0:
            assert j in kids[p]
    lengths = skeleton.bone_lengths()
    assert lengths.shape == (skeleton.n_joints,)
    assert lengths[0] == 0
    torch.testing.assert_close(lengths[1:], skeleton.offsets[1:].norm(dim=-1))


def test_skeleton_for():
    assert skeleton_for("h36m") is H36M_SKELETON
    assert skeleton_for("CMU") is CMU_SKELETON
    assert skeleton_for("synthetic") is H36M_SKELETON
    with pytest.raises(ValueError, match="unknown dataset"):
        skeleton_for("amass")


def test_invalid_skeletons_rejected():
    with pytest.raises(AssertionError):
        Skeleton("bad", (0, -1), torch.zeros(2, 3))
    with pytest.raises(AssertionError):
        Skeleton("bad", (-1, 2, 0), torch.zeros(3, 3))
    with pytest.raises(AssertionError):
        Skeleton("bad", (-1, 0), torch.zeros(3, 3))


# --------------------------------------------------------------------------
# Forward kinematics
# --------------------------------------------------------------------------


@pytest.mark.parametrize("skeleton", SKELETONS, ids=IDS)
def test_identity_pose_is_cumulative_offsets(skeleton):
    positions = skeleton.forward_kinematics(identity_quats(skeleton.n_joints))
    torch.testing.assert_close(positions, rest_positions(skeleton))


@pytest.mark.parametrize("skeleton", SKELETONS, ids=IDS)
def test_bone_lengths_preserved(skeleton):
    q = random_quats((3, 4, skeleton.n_joints), seed=0)
    positions = skeleton.forward_kinematics(q)  # (3, 4, J, 3)
    assert positions.shape == (3, 4, skeleton.n_joints, 3)
    parents = torch.tensor(skeleton.parents[1:])
    bones = (positions[..., 1:, :] - positions[..., parents, :]).norm(dim=-1)
    torch.testing.assert_close(bones, skeleton.bone_lengths()[1:].expand_as(bones))


@pytest.mark.parametrize("skeleton", SKELETONS, ids=IDS)
def test_batching_over_leading_dims(skeleton):
    J = skeleton.n_joints
    q = random_quats((2, 3, J), seed=1)
    root = torch.randn(2, 3, 3, dtype=F64)
    batched = skeleton.forward_kinematics(q, root)
    for a in range(2):
        for b in range(3):
            torch.testing.assert_close(batched[a, b], skeleton.forward_kinematics(q[a, b], root[a, b]))
    # Root positions translate every joint.
    torch.testing.assert_close(batched - root[..., None, :], skeleton.forward_kinematics(q))


def test_single_joint_rotation_moves_descendants():
    s = H36M_SKELETON
    joint = 1  # right hip: its descendants are the right leg chain 2..5
    angle = math.pi / 2
    q = identity_quats(s.n_joints)
    q[joint] = g.expmap_to_quat(torch.tensor([0.0, 0.0, angle], dtype=F64))
    rest = rest_positions(s)
    moved = s.forward_kinematics(q)
    below = descendants(s, joint)
    assert below == {2, 3, 4, 5}
    # Row-vector convention: a descendant's offset from the rotated joint becomes v @ R.
    R = g.quat_to_rotmat(q[joint])
    for j in range(s.n_joints):
        if j in below:
            expected = (rest[j] - rest[joint]) @ R + rest[joint]
        else:
            expected = rest[j]
        torch.testing.assert_close(moved[j], expected)
    # Concretely, the knee's bone (0, -L, 0) is turned onto (-L, 0, 0).
    L = s.bone_lengths()[2]
    torch.testing.assert_close(moved[2], rest[1] + torch.stack((-L, L * 0, L * 0)))


def test_chain_composition_row_vectors():
    # A three-joint chain checks R_world = R_local @ R_world_parent explicitly.
    s = Skeleton("chain", (-1, 0, 1, 2), torch.tensor([[0, 0, 0], [1.0, 0, 0], [0, 1.0, 0], [0, 0, 1.0]]))
    q = random_quats((4,), seed=2)
    R = g.quat_to_rotmat(q)
    w0 = R[0]
    w1 = R[1] @ w0
    w2 = R[2] @ w1
    p1 = s.offsets[1] @ w0
    p2 = s.offsets[2] @ w1 + p1
    p3 = s.offsets[3] @ w2 + p2
    expected = torch.stack((torch.zeros(3, dtype=F64), p1, p2, p3))
    torch.testing.assert_close(s.forward_kinematics(q), expected)
    torch.testing.assert_close(s.forward_kinematics_rotmat(R), expected)


@pytest.mark.parametrize("skeleton", SKELETONS, ids=IDS)
def test_expmap_fk_matches_quaternion_fk(skeleton):
    J = skeleton.n_joints
    gen = torch.Generator().manual_seed(3)
    frames = torch.randn(2, 5, 3 + 3 * J, generator=gen, dtype=F64)
    from_quats = skeleton.forward_kinematics(g.release_to_quat(frames))
    torch.testing.assert_close(skeleton.forward_kinematics_expmap(frames), from_quats, atol=1e-6, rtol=0)
    translated = skeleton.forward_kinematics_expmap(frames, use_root_translation=True)
    shift = frames[..., :3] * skeleton.translation_scale
    torch.testing.assert_close(translated, from_quats + shift[..., None, :], atol=1e-6, rtol=0)


@pytest.mark.parametrize("skeleton", SKELETONS, ids=IDS)
def test_align_globally(skeleton):
    J = skeleton.n_joints
    q = random_quats((2, J), seed=4)
    other_root = q.clone()
    other_root[:, 0] = random_quats((2,), seed=5)
    aligned = skeleton.align_globally(q)
    assert aligned.shape == q.shape
    torch.testing.assert_close(aligned[:, 0], identity_quats(2))
    torch.testing.assert_close(aligned[:, 1:], q[:, 1:])
    torch.testing.assert_close(
        skeleton.forward_kinematics(aligned),
        skeleton.forward_kinematics(skeleton.align_globally(other_root)),
    )
    assert not torch.equal(q[:, 0], aligned[:, 0])  # the input is not modified in place


def test_float32_and_offsets_cache():
    s = H36M_SKELETON
    q64 = random_quats((3, s.n_joints), seed=6)
    p32 = s.forward_kinematics(q64.float())
    assert p32.dtype == torch.float32
    torch.testing.assert_close(p32.double(), s.forward_kinematics(q64), atol=1e-5, rtol=0)
    assert s.offsets_like(p32) is s.offsets_like(p32)
    assert s.offsets_like(p32).dtype == torch.float32


def test_pickle_drops_device_cache():
    s = H36M_SKELETON
    s.offsets_like(torch.zeros(1, dtype=torch.float32))
    copy = pickle.loads(pickle.dumps(s))
    assert copy._offsets_cache == {}
    assert copy.parents == s.parents
    q = random_quats((s.n_joints,), seed=7)
    torch.testing.assert_close(copy.forward_kinematics(q), s.forward_kinematics(q))


def test_gradcheck_forward_kinematics():
    small = Skeleton(
        "small",
        (-1, 0, 1, 1, 3),
        torch.tensor([[0, 0, 0], [0, 1.0, 0], [0.5, 0, 0], [0, 0, 0.7], [0.2, 0.3, 0]]),
    )
    q = random_quats((2, 5), seed=8).requires_grad_()
    root = torch.randn(2, 3, dtype=F64, requires_grad=True)
    assert torch.autograd.gradcheck(small.forward_kinematics, (q, root))
    q_h36m = random_quats((H36M_SKELETON.n_joints,), seed=9).requires_grad_()
    assert torch.autograd.gradcheck(H36M_SKELETON.forward_kinematics, (q_h36m,))
    frames = torch.randn(1, 3 + 3 * 5, dtype=F64, requires_grad=True)
    assert torch.autograd.gradcheck(small.forward_kinematics_expmap, (frames, True))


def test_the_broadcast_products_of_compiled_forward_kinematics_are_matmuls():
    from stochmotion.skeleton import _matmat_sum, _vecmat_sum

    a, b, v = torch.randn(5, 7, 3, 3), torch.randn(5, 7, 3, 3), torch.randn(3)
    assert torch.allclose(_matmat_sum(a, b), a @ b, atol=1e-6)
    assert torch.allclose(_vecmat_sum(v, b), v @ b, atol=1e-6)
    assert not torch.allclose(_matmat_sum(a, b), b @ a, atol=1e-3)  # the order of the product matters
