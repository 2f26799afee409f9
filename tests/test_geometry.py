"""Tests for stochmotion.geometry against SPEC 2.3's formulas."""

from __future__ import annotations

import math

import numpy as np
import pytest
import torch

from stochmotion import geometry as g

F64 = torch.float64


# --------------------------------------------------------------------------
# Plain-numpy references, one element at a time, written from SPEC 2.3.
# --------------------------------------------------------------------------


def ref_expmap_to_rotmat(r: np.ndarray) -> np.ndarray:
    theta = np.linalg.norm(r)
    k = r / (theta + np.finfo(np.float32).eps)
    K = np.array([[0.0, -k[2], k[1]], [k[2], 0.0, -k[0]], [-k[1], k[0], 0.0]])
    return np.eye(3) + np.sin(theta) * K + (1.0 - np.cos(theta)) * (K @ K)


def ref_rotmat_to_euler(R: np.ndarray) -> np.ndarray:
    if R[0, 2] == 1 or R[0, 2] == -1:
        z = 0.0
        d = np.arctan2(R[0, 1], R[0, 2])
        if R[0, 2] == -1:
            y = np.pi / 2
            x = z + d
        else:
            y = -np.pi / 2
            x = -z + d
    else:
        y = -np.arcsin(R[0, 2])
        x = np.arctan2(R[1, 2] / np.cos(y), R[2, 2] / np.cos(y))
        z = np.arctan2(R[0, 1] / np.cos(y), R[0, 0] / np.cos(y))
    return np.array([x, y, z])


def random_expmaps(n: int, seed: int, max_angle: float = 2 * math.pi) -> torch.Tensor:
    """(n, 3) float64 exp maps with uniformly random axes and angles in [0, max_angle)."""
    gen = torch.Generator().manual_seed(seed)
    axis = torch.randn(n, 3, generator=gen, dtype=F64)
    axis = axis / axis.norm(dim=-1, keepdim=True)
    angle = torch.rand(n, 1, generator=gen, dtype=F64) * max_angle
    return axis * angle


def random_quats(shape: tuple[int, ...], seed: int, dtype=F64) -> torch.Tensor:
    gen = torch.Generator().manual_seed(seed)
    return g.quat_normalize(torch.randn(*shape, 4, generator=gen, dtype=dtype))


def gimbal_rotmats() -> torch.Tensor:
    """(8, 3, 3) exact rotation matrices with R[0,2] = +1 or -1."""
    mats = []
    for a in (0.0, 0.3, -1.2, 2.5):
        c, s = math.cos(a), math.sin(a)
        # det = s02 * det of the lower-left 2x2 block, so pick that block's det = s02.
        mats.append([[0.0, 0.0, 1.0], [c, -s, 0.0], [s, c, 0.0]])
        mats.append([[0.0, 0.0, -1.0], [c, s, 0.0], [s, -c, 0.0]])
    R = torch.tensor(mats, dtype=F64)
    assert torch.allclose(torch.linalg.det(R), torch.ones(8, dtype=F64))
    return R


def rot_x(a: float) -> torch.Tensor:
    c, s = math.cos(a), math.sin(a)
    return torch.tensor([[1, 0, 0], [0, c, -s], [0, s, c]], dtype=F64)


# --------------------------------------------------------------------------
# Exp map and Euler angles vs the references
# --------------------------------------------------------------------------


def test_expmap_to_rotmat_matches_reference():
    r = torch.cat(
        (
            random_expmaps(300, seed=0),
            torch.zeros(1, 3, dtype=F64),
            torch.full((1, 3), 1e-9, dtype=F64),
        )
    )
    ours = g.expmap_to_rotmat(r).numpy()
    ref = np.stack([ref_expmap_to_rotmat(v) for v in r.numpy()])
    np.testing.assert_allclose(ours, ref, atol=1e-6, rtol=0)
    # The formula's eps must be float32's even for float64 input.
    assert g.RODRIGUES_EPS == np.finfo(np.float32).eps


def test_rotmat_to_euler_matches_reference_general_and_gimbal():
    R_general = g.expmap_to_rotmat(random_expmaps(300, seed=1))
    # Formula-level gimbal cases: R[0,2] forced to exactly +-1 with arbitrary R[0,1].
    gen = torch.Generator().manual_seed(2)
    R_forced = torch.randn(20, 3, 3, generator=gen, dtype=F64)
    R_forced[:, 0, 2] = torch.tensor([1.0, -1.0]).repeat(10).to(F64)
    R = torch.cat((R_general, gimbal_rotmats(), R_forced))  # general and special mixed in one batch
    ours = g.rotmat_to_euler(R).numpy()
    ref = np.stack([ref_rotmat_to_euler(m) for m in R.numpy()])
    np.testing.assert_allclose(ours, ref, atol=1e-6, rtol=0)


def test_expmap_to_euler_composes():
    r = random_expmaps(50, seed=3)
    torch.testing.assert_close(g.expmap_to_euler(r), g.rotmat_to_euler(g.expmap_to_rotmat(r)))


def test_gimbal_branch_values():
    e = g.rotmat_to_euler(gimbal_rotmats())
    # R[0,1] = 0 in these exact rotations, so d = atan2(0, +-1) is 0 or pi.
    plus = e[0::2]
    minus = e[1::2]
    torch.testing.assert_close(plus[:, 1], torch.full((4,), -math.pi / 2, dtype=F64))
    torch.testing.assert_close(minus[:, 1], torch.full((4,), math.pi / 2, dtype=F64))
    torch.testing.assert_close(plus[:, 0], torch.zeros(4, dtype=F64))
    torch.testing.assert_close(minus[:, 0].abs(), torch.full((4,), math.pi, dtype=F64))
    assert torch.all(e[:, 2] == 0)


# --------------------------------------------------------------------------
# Known rotations: 90 degrees about each axis
# --------------------------------------------------------------------------

HALF_PI = math.pi / 2
KNOWN = {
    # axis: (exp map, rotation matrix (column vectors), Euler (x, y, z) of that matrix)
    "x": ((HALF_PI, 0, 0), [[1, 0, 0], [0, 0, -1], [0, 1, 0]], (-HALF_PI, 0, 0)),
    "y": ((0, HALF_PI, 0), [[0, 0, 1], [0, 1, 0], [-1, 0, 0]], (0, -HALF_PI, 0)),
    "z": ((0, 0, HALF_PI), [[0, -1, 0], [1, 0, 0], [0, 0, 1]], (0, 0, -HALF_PI)),
}


@pytest.mark.parametrize("axis", sorted(KNOWN))
def test_known_rotations(axis):
    r, mat, euler = (torch.tensor(v, dtype=F64) for v in KNOWN[axis])
    # The SPEC's eps shortens K by ~1e-7, so the matrix is exact only to that level.
    torch.testing.assert_close(g.expmap_to_rotmat(r), mat, atol=1e-6, rtol=0)
    torch.testing.assert_close(g.quat_to_rotmat(g.expmap_to_quat(r)), mat, atol=1e-12, rtol=0)
    # On the exact matrix the Euler angles are exact (y goes through the gimbal branch).
    torch.testing.assert_close(g.rotmat_to_euler(mat), euler, atol=1e-12, rtol=0)
    # Through the eps-perturbed matrix, R[0,2] misses +-1 by ~1e-7 and y = -asin(.)
    # lands ~sqrt(2e-7) ~ 4e-4 from -pi/2: that is the published protocol's behaviour.
    torch.testing.assert_close(g.expmap_to_euler(r), euler, atol=1e-3, rtol=0)


def test_quat_known_values():
    i = torch.tensor([0.0, 1, 0, 0], dtype=F64)
    j = torch.tensor([0.0, 0, 1, 0], dtype=F64)
    k = torch.tensor([0.0, 0, 0, 1], dtype=F64)
    torch.testing.assert_close(g.quat_multiply(i, j), k)
    torch.testing.assert_close(g.quat_multiply(j, i), -k)
    torch.testing.assert_close(g.quat_multiply(i, i), torch.tensor([-1.0, 0, 0, 0], dtype=F64))
    q = g.expmap_to_quat(torch.tensor([0.0, 0.0, HALF_PI], dtype=F64))
    h = math.sqrt(0.5)
    torch.testing.assert_close(q, torch.tensor([h, 0, 0, h], dtype=F64))


# --------------------------------------------------------------------------
# Round trips and mutual consistency
# --------------------------------------------------------------------------


def test_quat_rotmat_consistent_with_rodrigues():
    r = random_expmaps(300, seed=4).reshape(3, 100, 3)
    torch.testing.assert_close(g.quat_to_rotmat(g.expmap_to_quat(r)), g.expmap_to_rotmat(r), atol=1e-6, rtol=0)


def test_expmap_quat_round_trip():
    r = random_expmaps(300, seed=5, max_angle=math.pi - 1e-3)
    q = g.expmap_to_quat(r)
    torch.testing.assert_close(q.norm(dim=-1), torch.ones(300, dtype=F64))
    torch.testing.assert_close(g.quat_to_expmap(q), r, atol=1e-10, rtol=0)
    torch.testing.assert_close(g.quat_to_expmap(-q), r, atol=1e-10, rtol=0)


def test_quat_rotmat_round_trip():
    q = random_quats((4, 50), seed=6)
    canonical = torch.where(q[..., :1] < 0, -q, q)
    back = g.rotmat_to_quat(g.quat_to_rotmat(q))
    assert back.shape == q.shape
    assert torch.all(back[..., 0] >= 0)
    torch.testing.assert_close(back, canonical, atol=1e-10, rtol=0)
    R = g.expmap_to_rotmat(random_expmaps(100, seed=7))
    torch.testing.assert_close(g.quat_to_rotmat(g.rotmat_to_quat(R)), R, atol=1e-6, rtol=0)


def test_quat_multiply_and_conjugate_match_matrices():
    a, b = random_quats((3, 20), seed=8), random_quats((3, 20), seed=9)
    torch.testing.assert_close(g.quat_to_rotmat(g.quat_multiply(a, b)), g.quat_to_rotmat(a) @ g.quat_to_rotmat(b))
    torch.testing.assert_close(g.quat_to_rotmat(g.quat_conjugate(a)), g.quat_to_rotmat(a).transpose(-1, -2))
    identity = torch.tensor([1.0, 0, 0, 0], dtype=F64).expand(3, 20, 4)
    torch.testing.assert_close(g.quat_multiply(a, g.quat_conjugate(a)), identity)
    # Broadcasting of leading dims.
    assert g.quat_multiply(a, b[:1]).shape == (3, 20, 4)


def test_quat_normalize():
    q = torch.tensor([[2.0, 0, 0, 0], [1.0, 1.0, 1.0, 1.0]], dtype=F64)
    torch.testing.assert_close(g.quat_normalize(q), torch.tensor([[1.0, 0, 0, 0], [0.5, 0.5, 0.5, 0.5]], dtype=F64))


def test_release_round_trip():
    J = 32
    gen = torch.Generator().manual_seed(10)
    expmaps = random_expmaps(2 * 5 * J, seed=11, max_angle=math.pi - 1e-3).reshape(2, 5, 3 * J)
    translation = torch.randn(2, 5, 3, generator=gen, dtype=F64)
    frames = torch.cat((translation, expmaps), dim=-1)  # (2, 5, 99)
    q = g.release_to_quat(frames)
    assert q.shape == (2, 5, J, 4)
    torch.testing.assert_close(q[..., 3, :], g.expmap_to_quat(frames[..., 12:15]))
    torch.testing.assert_close(g.quat_to_release(q, translation), frames, atol=1e-10, rtol=0)
    zero_root = g.quat_to_release(q)
    assert zero_root.shape == (2, 5, 99)
    assert torch.all(zero_root[..., :3] == 0)
    assert g.release_to_quat(torch.zeros(7, 117)).shape == (7, 38, 4)


def test_float32_and_shapes():
    r = random_expmaps(24, seed=12).reshape(2, 3, 4, 3).float()
    assert g.expmap_to_rotmat(r).dtype == torch.float32
    assert g.expmap_to_rotmat(r).shape == (2, 3, 4, 3, 3)
    assert g.expmap_to_euler(r).shape == (2, 3, 4, 3)
    q = g.expmap_to_quat(r)
    assert q.dtype == torch.float32 and q.shape == (2, 3, 4, 4)
    assert g.quat_to_expmap(q).dtype == torch.float32
    assert g.rotmat_to_quat(g.quat_to_rotmat(q)).dtype == torch.float32
    torch.testing.assert_close(g.expmap_to_rotmat(r), g.expmap_to_rotmat(r.double()).float(), atol=1e-5, rtol=0)


# --------------------------------------------------------------------------
# Sign continuity and the sign-aware error
# --------------------------------------------------------------------------


def test_quat_sign_continuity():
    # A smooth track per (batch, joint), then random sign flips along time (dim 1).
    B, T, J = 2, 40, 3
    t = torch.linspace(0, 3, T, dtype=F64)[None, :, None, None]
    axis = torch.tensor([0.3, -0.5, 0.8], dtype=F64)
    smooth = g.expmap_to_quat(axis * t * torch.arange(1, J + 1, dtype=F64)[None, None, :, None])
    smooth = smooth.expand(B, T, J, 4)
    gen = torch.Generator().manual_seed(13)
    signs = torch.where(torch.rand(B, T, J, 1, generator=gen) < 0.5, -1.0, 1.0).to(F64)
    flipped = smooth * signs
    for dim in (1, -3):
        fixed = g.quat_sign_continuity(flipped, dim=dim)
        dots = (fixed[:, 1:] * fixed[:, :-1]).sum(-1)
        assert torch.all(dots >= 0)
        torch.testing.assert_close(g.quat_to_rotmat(fixed), g.quat_to_rotmat(flipped))
        # Recovers the smooth track up to one sign per track (the first frame's).
        torch.testing.assert_close(fixed, smooth * signs[:, :1])
    # Time on dim 0, a single frame, and float32.
    fixed0 = g.quat_sign_continuity(flipped.transpose(0, 1).float(), dim=0)
    assert torch.all((fixed0[1:] * fixed0[:-1]).sum(-1) >= 0)
    single = flipped[:, :1]
    assert torch.equal(g.quat_sign_continuity(single, dim=1), single)
    with pytest.raises(AssertionError):
        g.quat_sign_continuity(flipped, dim=-1)


def test_sign_aware_error():
    q = random_quats((5, 7), seed=14)
    assert torch.all(g.quat_sign_aware_sq_error(q, -q) == 0)
    assert torch.all(g.quat_sign_aware_sq_error(q, q) == 0)
    p = random_quats((5, 7), seed=15)
    err = g.quat_sign_aware_sq_error(p, q)
    assert err.shape == (5, 7)
    expected = torch.minimum(((p - q) ** 2).sum(-1), ((p + q) ** 2).sum(-1))
    torch.testing.assert_close(err, expected)
    torch.testing.assert_close(g.quat_sign_aware_sq_error(p, -q), err)
    assert torch.all(err <= 2.0 + 1e-12)  # min over the sign is at most |p|^2 + |q|^2


# --------------------------------------------------------------------------
# Gradients
# --------------------------------------------------------------------------


def test_gradcheck_conversions():
    r = (random_expmaps(4, seed=16, max_angle=3.0) + 0.05).requires_grad_()
    assert torch.autograd.gradcheck(g.expmap_to_rotmat, (r,))
    assert torch.autograd.gradcheck(g.expmap_to_quat, (r,))
    assert torch.autograd.gradcheck(g.expmap_to_euler, (r,))
    q = random_quats((4,), seed=17).requires_grad_()
    assert torch.autograd.gradcheck(g.quat_to_rotmat, (q,))
    assert torch.autograd.gradcheck(g.quat_to_expmap, (q,))
    assert torch.autograd.gradcheck(g.quat_normalize, (q,))
    p = random_quats((4,), seed=18).requires_grad_()
    assert torch.autograd.gradcheck(g.quat_multiply, (q, p))
    assert torch.autograd.gradcheck(g.quat_sign_aware_sq_error, (q, p))
    R = g.expmap_to_rotmat(random_expmaps(4, seed=19, max_angle=3.0)).detach().requires_grad_()
    assert torch.autograd.gradcheck(g.rotmat_to_quat, (R,))
    assert torch.autograd.gradcheck(g.rotmat_to_euler, (R,))
    frames = torch.cat((torch.zeros(2, 3, dtype=F64), random_expmaps(4, seed=20, max_angle=3.0).reshape(2, 6)), -1)
    assert torch.autograd.gradcheck(g.release_to_quat, (frames.requires_grad_(),))


def test_gradients_finite_at_special_points():
    # Identity, exact gimbal lock and zero rotation: no NaN in the backward pass.
    R = torch.cat((torch.eye(3, dtype=F64)[None], gimbal_rotmats(), rot_x(0.4)[None])).requires_grad_()
    g.rotmat_to_euler(R).sum().backward()
    assert torch.isfinite(R.grad).all()
    r = torch.zeros(2, 3, dtype=F64, requires_grad=True)
    (g.expmap_to_euler(r).sum() + g.expmap_to_quat(r).sum()).backward()
    assert torch.isfinite(r.grad).all()
    q = torch.tensor([[1.0, 0, 0, 0]], dtype=F64, requires_grad=True)
    g.quat_to_expmap(q).sum().backward()
    assert torch.isfinite(q.grad).all()


def test_expmap_to_quat_matches_roma_which_it_replaces_for_speed():
    import roma

    r = torch.randn(5000, 3, dtype=torch.float64) * 2.0
    r[:10] *= 1e-9  # near the identity, where the closed form needs care
    expected = roma.quat_xyzw_to_wxyz(roma.rotvec_to_unitquat(r))
    torch.testing.assert_close(g.expmap_to_quat(r), expected, atol=1e-12, rtol=0)
