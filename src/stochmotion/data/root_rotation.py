"""The root's rotation in the backbone's representation (``data.root_rotation``, SPEC 4.4).

The release holds the root's rotation as a per-frame increment (columns 3-5, as it holds the
translation), and so does the backbone's quaternion of joint 0 by default (``increments``). The
position protocol scores the body's orientation in the room, which a predicted future then
integrates over its 100 frames: an error in every increment turns the body further and further
(`stochmotion.evaluation.root_drift` measures it). ``relative`` gives the backbone, in every
window, each frame's root orientation relative to the window's last observed frame's instead: the
last observed frame's root is the identity, and a predicted frame's error stays that frame's.

- `absolute_root`: a sequence's quaternions with the root's orientation (integrated from the
  identity before frame 0, `position_kinematics.root_orientations`) in place of its increments;
- `relative_to`: a window of those, its root relative to one of its frames, q_f * conj(q_ref), so
  that orientation_f = rotation_f @ orientation_ref (`protocol_positions(root="relative")`).
"""

from __future__ import annotations

import numpy as np
import torch

from stochmotion.data.position_kinematics import ROOT_ROTATIONS, root_orientations
from stochmotion.geometry import expmap_to_rotmat, quat_conjugate, quat_multiply, quat_sign_continuity, rotmat_to_quat

__all__ = [
    "ROOT_ROTATIONS",
    "absolute_root",
    "check_root_rotation",
    "relative_to",
    "representation",
    "short_representation",
]

#: what a position-protocol row predicts (its record's "representation"): positions, or rotations
#: through forward kinematics with the root's rotation of `ROOT_ROTATIONS`
_ROOT_WORDS = {"increments": "root as per-frame increments", "relative": "root relative to the last observed frame"}
#: the name records made before the root's rotation was an option give the increments
LEGACY_REPRESENTATIONS = {"rotations through forward kinematics": "increments"}


def representation(space: str, root_rotation: str = "increments") -> str:
    """The representation's name of a predictor sampling in `space` ("quaternions" or "positions")."""
    if space == "positions":
        return "positions"
    return f"rotations through forward kinematics, {_ROOT_WORDS[root_rotation]}"


def short_representation(name: str) -> str:
    """A few words of a representation's name, for a figure's labels: "root relative", "positions"."""
    for root in _ROOT_WORDS:
        if name == representation("quaternions", root):
            return f"root {root}"
    return name


def recorded_representation(name: str | None) -> str | None:
    """A record's representation under today's name (the legacy name of the increments mapped)."""
    return representation("quaternions", LEGACY_REPRESENTATIONS[name]) if name in LEGACY_REPRESENTATIONS else name


def check_root_rotation(root_rotation: str, dataset: str, positions_dataset: str) -> None:
    """A clear error for a value `data.root_rotation` does not take, or a dataset it does not apply to."""
    if root_rotation not in ROOT_ROTATIONS:
        raise ValueError(f"data.root_rotation={root_rotation!r}; expected one of {ROOT_ROTATIONS}")
    if root_rotation != "increments" and dataset != positions_dataset:
        raise ValueError(
            f"data.root_rotation={root_rotation} applies to the position protocol's data ({positions_dataset}), "
            f"the one protocol that scores the root's rotation; data.dataset={dataset} keeps the increments"
        )


def absolute_root(quat: torch.Tensor, rows: np.ndarray) -> torch.Tensor:
    """(F, J, 4) quaternions of the release rows `rows` (F, 3 + 3J) -> the same with joint 0 the
    root's orientation at each frame, float32, sign-continuous in time."""
    if len(rows) != len(quat):
        raise ValueError(f"{len(rows)} release rows for {len(quat)} frames of quaternions")
    increments = expmap_to_rotmat(torch.from_numpy(np.ascontiguousarray(rows[:, 3:6], dtype=np.float64)))
    orientation = quat_sign_continuity(rotmat_to_quat(root_orientations(increments)), dim=0)
    out = quat.clone()
    out[:, 0] = orientation.to(quat.dtype)
    return out


def relative_to(window: torch.Tensor, frame: int) -> torch.Tensor:
    """(..., F, J, 4) quaternions whose joint 0 is the root's orientation -> the same with joint 0
    relative to frame `frame`'s: q_f * conj(q_frame), the identity at `frame`."""
    root = window[..., 0, :]  # (..., F, 4)
    relative = quat_multiply(root, quat_conjugate(root[..., frame : frame + 1, :]))
    out = window.clone()
    out[..., 0, :] = relative
    return out
