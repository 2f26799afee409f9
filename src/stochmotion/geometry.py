"""Rotation conversions for the platform (SPEC 2.3).

Pure torch functions, batched over any leading dimensions, differentiable, for
float32 and float64 tensors.

Conventions
-----------
- Quaternions are unit quaternions ordered (w, x, y, z). `roma` orders them
  (x, y, z, w); the wrappers here reorder at the boundary.
- Rotation matrices act on column vectors (R @ v); `expmap_to_rotmat`,
  `quat_to_rotmat` and `roma` agree on this. Forward kinematics
  (`stochmotion.skeleton`) uses these same matrices with row vectors
  (v @ R, SPEC 2.3), so a bone is in effect rotated by R^T.
- Exponential maps (axis-angle vectors) are (..., 3); a release frame
  (SPEC 2.1 / 2.2) is (..., 3 + 3J): root translation in columns 0-2, then the
  exp map of joint j in columns 3+3j .. 5+3j.
- Euler angles follow the error metric's convention (SPEC 2.3), order (x, y, z).
"""

from __future__ import annotations

import math

import roma
import torch

# SPEC 2.3 fixes the Rodrigues epsilon to float32's machine epsilon, whatever
# the dtype of the input, so that the Euler-angle error reproduces published
# numbers.
RODRIGUES_EPS = torch.finfo(torch.float32).eps


def _wxyz_to_xyzw(q: torch.Tensor) -> torch.Tensor:
    return roma.quat_wxyz_to_xyzw(q)


def _xyzw_to_wxyz(q: torch.Tensor) -> torch.Tensor:
    return roma.quat_xyzw_to_wxyz(q)


def _assert_last(t: torch.Tensor, size: int, name: str) -> None:
    assert t.shape[-1] == size, f"{name}: expected (..., {size}), got {tuple(t.shape)}"


# --------------------------------------------------------------------------
# Exponential map and Euler angles (the evaluation protocol, SPEC 2.3 / 4.1)
# --------------------------------------------------------------------------


def _cross_product_matrix(k: torch.Tensor) -> torch.Tensor:
    """(..., 3) -> (..., 3, 3) matrix K with K @ v = k x v."""
    kx, ky, kz = k.unbind(-1)
    zero = torch.zeros_like(kx)
    rows = (
        torch.stack((zero, -kz, ky), dim=-1),
        torch.stack((kz, zero, -kx), dim=-1),
        torch.stack((-ky, kx, zero), dim=-1),
    )
    return torch.stack(rows, dim=-2)


def expmap_to_rotmat(r: torch.Tensor) -> torch.Tensor:
    """Exponential map to rotation matrix by Rodrigues' formula (SPEC 2.3).

    R = I + sin(th) K + (1 - cos(th)) K^2 with th = |r| and K the cross-product
    matrix of r / (th + eps), eps = float32 machine epsilon. The epsilon is kept
    exactly as specified (it makes K very slightly shorter than a unit axis), so
    that the Euler error protocol reproduces the published numbers.

    At r = 0 exactly the result is the identity, but the gradient there is zero
    rather than the true derivative (a consequence of the eps in the formula).

    Args:
        r: (..., 3) axis-angle vectors, radians.
    Returns:
        (..., 3, 3) rotation matrices (column-vector convention).
    """
    _assert_last(r, 3, "expmap_to_rotmat")
    theta = torch.linalg.vector_norm(r, dim=-1, keepdim=True)  # (..., 1)
    k = _cross_product_matrix(r / (theta + RODRIGUES_EPS))  # (..., 3, 3)
    sin = torch.sin(theta)[..., None]  # (..., 1, 1)
    one_minus_cos = (1.0 - torch.cos(theta))[..., None]
    eye = torch.eye(3, dtype=r.dtype, device=r.device)
    return eye + sin * k + one_minus_cos * (k @ k)


def rotmat_to_euler(R: torch.Tensor) -> torch.Tensor:
    """Rotation matrix to Euler angles, the error metric's convention (SPEC 2.3).

    y = -asin(R[0,2]); x = atan2(R[1,2] / cos y, R[2,2] / cos y);
    z = atan2(R[0,1] / cos y, R[0,0] / cos y). Where R[0,2] is exactly +1 or -1:
    z = 0, d = atan2(R[0,1], R[0,2]); if R[0,2] == -1 then y = pi/2, x = z + d,
    else y = -pi/2, x = -z + d.

    Vectorised with `torch.where`; the inputs of each branch are replaced by safe
    values where the branch is not selected, so gradients have no NaN. R[0,2] is
    clamped to [-1, 1] before the asin, which changes nothing for rotation
    matrices and avoids NaN from rounding just outside that range.

    Args:
        R: (..., 3, 3) rotation matrices (column-vector convention).
    Returns:
        (..., 3) Euler angles ordered (x, y, z), radians.
    """
    assert R.shape[-2:] == (3, 3), f"rotmat_to_euler: expected (..., 3, 3), got {tuple(R.shape)}"
    r00, r01, r02 = R[..., 0, 0], R[..., 0, 1], R[..., 0, 2]
    r12, r22 = R[..., 1, 2], R[..., 2, 2]
    plus_one = r02 == 1.0
    minus_one = r02 == -1.0
    gimbal = plus_one | minus_one

    # General case, with R[0,2] moved away from +-1 where it is not used.
    r02_general = torch.where(gimbal, torch.zeros_like(r02), r02).clamp(-1.0, 1.0)
    y_general = -torch.asin(r02_general)
    cos_y = torch.cos(y_general)
    x_general = torch.atan2(r12 / cos_y, r22 / cos_y)
    z_general = torch.atan2(r01 / cos_y, r00 / cos_y)

    # Gimbal lock: z = 0, so both x = z + d (R[0,2] = -1) and x = -z + d
    # (R[0,2] = +1) reduce to d = atan2(R[0,1], R[0,2]).
    r02_gimbal = torch.where(gimbal, r02, torch.ones_like(r02))
    x_gimbal = torch.atan2(r01, r02_gimbal)
    zero = torch.zeros_like(r02)
    half_pi = torch.full_like(r02, math.pi / 2)
    y_gimbal = torch.where(minus_one, half_pi, -half_pi)

    x = torch.where(gimbal, x_gimbal, x_general)
    y = torch.where(gimbal, y_gimbal, y_general)
    z = torch.where(gimbal, zero, z_general)
    return torch.stack((x, y, z), dim=-1)


def expmap_to_euler(r: torch.Tensor) -> torch.Tensor:
    """Exponential map to the metric's Euler angles (SPEC 2.3, 4.1).

    Args:
        r: (..., 3) axis-angle vectors.
    Returns:
        (..., 3) Euler angles (x, y, z).
    """
    return rotmat_to_euler(expmap_to_rotmat(r))


# --------------------------------------------------------------------------
# Quaternions (the model representation, SPEC 2.3), (w, x, y, z)
# --------------------------------------------------------------------------


def quat_normalize(q: torch.Tensor) -> torch.Tensor:
    """Scale quaternions to unit norm (undefined for the zero quaternion).

    Args:
        q: (..., 4) quaternions.
    Returns:
        (..., 4) unit quaternions.
    """
    _assert_last(q, 4, "quat_normalize")
    return roma.quat_normalize(q)


def quat_multiply(a: torch.Tensor, b: torch.Tensor) -> torch.Tensor:
    """Hamilton product a * b (rotation b followed by rotation a).

    Args:
        a, b: (..., 4) quaternions (w, x, y, z); leading dims broadcast.
    Returns:
        (..., 4) quaternions (w, x, y, z), with
        quat_to_rotmat(a * b) == quat_to_rotmat(a) @ quat_to_rotmat(b).
    """
    _assert_last(a, 4, "quat_multiply")
    _assert_last(b, 4, "quat_multiply")
    return _xyzw_to_wxyz(roma.quat_product(_wxyz_to_xyzw(a), _wxyz_to_xyzw(b)))


def quat_conjugate(q: torch.Tensor) -> torch.Tensor:
    """Conjugate (w, -x, -y, -z), the inverse of a unit quaternion.

    Args:
        q: (..., 4) quaternions.
    Returns:
        (..., 4) quaternions.
    """
    _assert_last(q, 4, "quat_conjugate")
    return torch.cat((q[..., :1], -q[..., 1:]), dim=-1)


def quat_to_rotmat(q: torch.Tensor) -> torch.Tensor:
    """Unit quaternion to rotation matrix (column-vector convention).

    Args:
        q: (..., 4) unit quaternions (w, x, y, z); not renormalised here.
    Returns:
        (..., 3, 3) rotation matrices; q and -q give the same matrix.
    """
    _assert_last(q, 4, "quat_to_rotmat")
    return roma.unitquat_to_rotmat(_wxyz_to_xyzw(q))


def rotmat_to_quat(R: torch.Tensor) -> torch.Tensor:
    """Rotation matrix to unit quaternion, sign chosen so that w >= 0.

    Args:
        R: (..., 3, 3) rotation matrices.
    Returns:
        (..., 4) unit quaternions (w, x, y, z).
    """
    assert R.shape[-2:] == (3, 3), f"rotmat_to_quat: expected (..., 3, 3), got {tuple(R.shape)}"
    q = _xyzw_to_wxyz(roma.rotmat_to_unitquat(R))
    return torch.where(q[..., :1] < 0, -q, q)


def expmap_to_quat(r: torch.Tensor) -> torch.Tensor:
    """Exponential map to unit quaternion (cos(th/2), sin(th/2) r/th).

    Consistent with `expmap_to_rotmat`: quat_to_rotmat(expmap_to_quat(r)) equals
    expmap_to_rotmat(r) up to the SPEC's Rodrigues epsilon (~1e-7).

    Args:
        r: (..., 3) axis-angle vectors.
    Returns:
        (..., 4) unit quaternions (w, x, y, z); w < 0 when |r| > pi.
    """
    _assert_last(r, 3, "expmap_to_quat")
    # Written out rather than through roma.rotvec_to_unitquat, which is slower on
    # the whole-dataset conversion at load time (bench: expmap_to_quat_speedup_over_roma).
    # sin(th/2) / th = sinc(th / (2 pi)) / 2 with torch.sinc(x) = sin(pi x) / (pi x),
    # finite and differentiable at th = 0.
    theta = torch.linalg.vector_norm(r, dim=-1, keepdim=True)  # (..., 1)
    return torch.cat((torch.cos(0.5 * theta), r * (0.5 * torch.sinc(theta / (2 * math.pi)))), dim=-1)


def quat_to_expmap(q: torch.Tensor) -> torch.Tensor:
    """Unit quaternion to the shortest exponential map (|r| <= pi).

    Args:
        q: (..., 4) unit quaternions (w, x, y, z); q and -q give the same result.
    Returns:
        (..., 3) axis-angle vectors.
    """
    _assert_last(q, 4, "quat_to_expmap")
    return roma.unitquat_to_rotvec(_wxyz_to_xyzw(q), shortest_arc=True)


def quat_sign_continuity(q: torch.Tensor, dim: int) -> torch.Tensor:
    """Make quaternions sign-continuous along the time axis `dim` (SPEC 2.3).

    Each quaternion's sign is flipped so that its dot product with its
    (already fixed) predecessor is non-negative; the decision is cumulative, as
    in QuaterNet's `qfix`, and computed as a cumulative product of per-step
    flips. The rotations represented are unchanged.

    Args:
        q: (..., T, ..., 4) quaternions with time on axis `dim` (not the last).
        dim: the time axis.
    Returns:
        Tensor of the same shape, with q_t . q_{t-1} >= 0 along `dim`.
    """
    _assert_last(q, 4, "quat_sign_continuity")
    dim = dim % q.ndim
    assert dim != q.ndim - 1, "quat_sign_continuity: dim must be a time axis, not the quaternion axis"
    steps = q.shape[dim]
    if steps < 2:
        return q
    with torch.no_grad():
        dots = (q.narrow(dim, 1, steps - 1) * q.narrow(dim, 0, steps - 1)).sum(-1, keepdim=True)
        flips = torch.where(dots < 0, -1.0, 1.0).to(q.dtype)  # (..., T-1, ..., 1)
        first = torch.ones_like(flips.narrow(dim, 0, 1))
        signs = torch.cat((first, torch.cumprod(flips, dim=dim)), dim=dim)  # (..., T, ..., 1)
    return q * signs


def quat_sign_aware_sq_error(pred: torch.Tensor, target: torch.Tensor) -> torch.Tensor:
    """Squared error that treats q and -q as equal (L_rot, SPEC 3.1).

    Args:
        pred, target: (..., 4) quaternions; leading dims broadcast.
    Returns:
        (...) min(|pred - target|^2, |pred + target|^2).
    """
    _assert_last(pred, 4, "quat_sign_aware_sq_error")
    _assert_last(target, 4, "quat_sign_aware_sq_error")
    minus = (pred - target).square().sum(-1)
    plus = (pred + target).square().sum(-1)
    return torch.minimum(minus, plus)


# --------------------------------------------------------------------------
# Release frames (SPEC 2.1 / 2.2) <-> per-joint quaternions
# --------------------------------------------------------------------------


def release_to_quat(frames: torch.Tensor) -> torch.Tensor:
    """Exp-map release frames to per-joint quaternions (SPEC 2.1, 2.2).

    Columns 0-2 (root translation) are dropped; joint j's exp map is read from
    columns 3+3j .. 5+3j (joint 0 is the root rotation).

    Args:
        frames: (..., 3 + 3J) release rows (99 for Human3.6M, 117 for CMU).
    Returns:
        (..., J, 4) unit quaternions (w, x, y, z), not yet sign-continuous.
    """
    columns = frames.shape[-1]
    assert columns > 3 and columns % 3 == 0, f"release_to_quat: expected (..., 3 + 3J), got {tuple(frames.shape)}"
    expmaps = frames[..., 3:].unflatten(-1, ((columns - 3) // 3, 3))  # (..., J, 3)
    return expmap_to_quat(expmaps)


def quat_to_release(q: torch.Tensor, root_translation: torch.Tensor | None = None) -> torch.Tensor:
    """Per-joint quaternions back to release rows (inverse of `release_to_quat`).

    Args:
        q: (..., J, 4) unit quaternions (w, x, y, z).
        root_translation: (..., 3) for columns 0-2, or None for zeros.
    Returns:
        (..., 3 + 3J) release rows with shortest exp maps (|r| <= pi).
    """
    assert q.ndim >= 2 and q.shape[-1] == 4, f"quat_to_release: expected (..., J, 4), got {tuple(q.shape)}"
    expmaps = quat_to_expmap(q).flatten(-2)  # (..., 3J)
    if root_translation is None:
        root_translation = expmaps.new_zeros(expmaps.shape[:-1] + (3,))
    assert root_translation.shape == expmaps.shape[:-1] + (3,), (
        f"quat_to_release: root_translation {tuple(root_translation.shape)} does not match q {tuple(q.shape)}"
    )
    return torch.cat((root_translation.to(expmaps.dtype), expmaps), dim=-1)
