"""The position protocol's forward kinematics (SPEC 4.4): release rows or quaternions -> the
17 kept joints, root-relative (`stochmotion.data.positions` re-exports the public names).

Only the joints that the kept ones hang from (20 of Human3.6M's 32) are converted and chained
(`kinematic_subset`): each kept joint's position is the same sequence of operations on the same
inputs as over the whole skeleton, so the result is bit for bit the full skeleton's (a test
compares them), in 0.6 of the time and memory.
"""

from __future__ import annotations

from functools import cache

import numpy as np
import torch

from stochmotion.geometry import expmap_to_rotmat, quat_to_rotmat
from stochmotion.skeleton import H36M_POSITION_JOINTS, H36M_SKELETON, Skeleton

JOINTS = H36M_POSITION_JOINTS  # the 17 joints of 32 that the protocol keeps, root first
#: what the root's rotation of a frame is (`kept_positions`): the release's per-frame increment,
#: integrated, or the orientation relative to a reference frame's (`initial`), used as it stands
ROOT_ROTATIONS = ("increments", "relative")


def protocol_positions(
    motion: torch.Tensor | np.ndarray,
    skeleton: Skeleton = H36M_SKELETON,
    initial: torch.Tensor | None = None,
    root: str = "increments",
) -> torch.Tensor:
    """The protocol's positions of consecutive frames: (..., F, 3 + 3J) release rows or
    (..., F, J, 4) quaternions -> (..., F, 16, 3), metres, relative to the root, the root dropped.

    `root="increments"` (the release's): the root's rotations are per-frame increments,
    integrated from `initial` ((..., 3, 3), the orientation before the first frame; None: the
    identity), e.g. a window's future continued from its last observed frame
    (`last_observed_orientations`). `root="relative"`: each frame's root rotation is its
    orientation relative to `initial` (the orientation is rotation @ initial, nothing
    integrated); with no `initial` each frame is read as it stands (the body's own frame,
    heading and tilt removed). Rows give float64, quaternions their dtype.
    """
    return kept_positions(motion, skeleton, initial, root)[..., 1:, :]


def root_orientations(increments: torch.Tensor, initial: torch.Tensor | None = None) -> torch.Tensor:
    """(..., F, 3, 3) per-frame root rotations -> (..., F, 3, 3) orientations R_f = increment_f R_{f-1}.

    R_{-1} = `initial` (..., 3, 3), or the identity. The matrices of `geometry` (SPEC 2.3),
    composed as the release's reference code integrates its root.
    """
    dtype, device = increments.dtype, increments.device
    orientation = torch.eye(3, dtype=dtype, device=device).expand(increments[..., 0, :, :].shape)
    if initial is not None:
        orientation = torch.as_tensor(initial, dtype=dtype, device=device).expand(orientation.shape)
    orientations = []
    for increment in increments.unbind(-3):
        orientation = increment @ orientation
        orientations.append(orientation)
    return torch.stack(orientations, dim=-3)


@cache
def kinematic_subset(
    skeleton: Skeleton, joints: tuple[int, ...] = JOINTS
) -> tuple[Skeleton, tuple[int, ...], tuple[int, ...]]:
    """The part of `skeleton` that positions `joints`: the skeleton of the joints they hang from
    (themselves included, in the original order, root first), those joints' indices in
    `skeleton`, and where each of `joints` is among them."""
    needed: set[int] = set()
    for joint in joints:
        while joint >= 0 and joint not in needed:
            needed.add(joint)
            joint = skeleton.parents[joint]
    chain = tuple(sorted(needed))  # parents come before their children, as in `skeleton`
    position = {joint: i for i, joint in enumerate(chain)}
    parents = tuple(-1 if skeleton.parents[j] < 0 else position[skeleton.parents[j]] for j in chain)
    subset = Skeleton(f"{skeleton.name}[{len(chain)} joints]", parents, skeleton.offsets[list(chain)])
    return subset, chain, tuple(position[joint] for joint in joints)


def kept_positions(
    motion: torch.Tensor | np.ndarray,
    skeleton: Skeleton = H36M_SKELETON,
    initial: torch.Tensor | None = None,
    root: str = "increments",
) -> torch.Tensor:
    """(..., F, 17, 3) positions of `JOINTS` relative to the root (the root's row is zero);
    `root` and `initial` as in `protocol_positions`."""
    if root not in ROOT_ROTATIONS:
        raise ValueError(f"root={root!r}; expected one of {ROOT_ROTATIONS}")
    subset, chain, kept = kinematic_subset(skeleton)
    rotations = _rotations(torch.as_tensor(motion), skeleton, list(chain))  # (..., F, len(chain), 3, 3)
    if root == "increments" or initial is not None:
        own = rotations[..., 0, :, :]  # (..., F, 3, 3)
        if root == "increments":
            orientation = root_orientations(own, initial)
        else:  # relative to `initial`, the same for every frame
            orientation = own @ torch.as_tensor(initial, dtype=own.dtype, device=own.device).unsqueeze(-3)
        rotations = torch.cat((orientation.unsqueeze(-3), rotations[..., 1:, :, :]), dim=-3)
    positions = subset.forward_kinematics_rotmat(rotations)[..., list(kept), :]
    return positions - positions[..., :1, :]


def _rotations(motion: torch.Tensor, skeleton: Skeleton, joints: list[int]) -> torch.Tensor:
    """(..., F, len(joints), 3, 3) local rotations of `joints` from release rows (float64) or
    quaternions (their dtype)."""
    J = skeleton.n_joints
    if motion.ndim >= 2 and motion.shape[-1] == 3 + 3 * J:
        return expmap_to_rotmat(motion.double()[..., 3:].unflatten(-1, (J, 3))[..., joints, :])
    if motion.ndim >= 3 and motion.shape[-2:] == (J, 4):
        return quat_to_rotmat(motion[..., joints, :])
    raise ValueError(
        f"expected (..., F, {3 + 3 * J}) release rows or (..., F, {J}, 4) quaternions, got {tuple(motion.shape)}"
    )
