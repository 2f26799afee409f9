"""Kinematic skeletons and forward kinematics (SPEC 2.1, 2.2, 2.3).

A `Skeleton` owns the parent list and bone offsets of one dataset and turns
per-joint local rotations into joint positions in metres, with the row-vector
convention of SPEC 2.3 (the convention of the exp-map releases):

    R_world[child] = R_local[child] @ R_world[parent]
    p[child]       = offset[child] @ R_world[parent] + p[parent]

where the matrices come from `geometry.quat_to_rotmat` / `geometry.expmap_to_rotmat`
and `offset @ R` multiplies a row vector, i.e. a bone is rotated by R^T.
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass, field

import torch

from stochmotion.geometry import expmap_to_rotmat, quat_to_rotmat


@dataclass(frozen=True, eq=False)
class Skeleton:
    """A kinematic tree: joint 0 is the root, every parent precedes its children.

    Attributes:
        name: dataset name ("h36m", "cmu", ...).
        parents: (J,) parent index of every joint, -1 for the root.
        offsets: (J, 3) float64 bone offsets in metres, in the parent's frame.
        translation_scale: metres per unit of a release's root-translation
            columns 0-2 (used by `forward_kinematics_expmap`).
    """

    name: str
    parents: tuple[int, ...]
    offsets: torch.Tensor
    translation_scale: float = 1.0
    # (device, dtype) -> offsets converted once for that device and dtype.
    _offsets_cache: dict = field(default_factory=dict, init=False, repr=False, compare=False)

    def __post_init__(self) -> None:
        parents = tuple(int(p) for p in self.parents)
        offsets = torch.as_tensor(self.offsets, dtype=torch.float64).detach().clone()
        assert parents and parents[0] == -1, f"{self.name}: joint 0 must be the root (parent -1)"
        assert all(0 <= p < j for j, p in enumerate(parents) if j > 0), (
            f"{self.name}: every non-root joint's parent must come before it"
        )
        assert offsets.shape == (len(parents), 3), (
            f"{self.name}: offsets {tuple(offsets.shape)} do not match {len(parents)} joints"
        )
        object.__setattr__(self, "parents", parents)
        object.__setattr__(self, "offsets", offsets)

    def __getstate__(self) -> dict:
        # Device copies are rebuilt on demand; never pickle them (e.g. into workers).
        return {**self.__dict__, "_offsets_cache": {}}

    def __setstate__(self, state: dict) -> None:
        for key, value in state.items():
            object.__setattr__(self, key, value)

    @property
    def n_joints(self) -> int:
        return len(self.parents)

    def children(self) -> tuple[tuple[int, ...], ...]:
        """(J,) tuple: the child indices of every joint."""
        kids: list[list[int]] = [[] for _ in self.parents]
        for j, p in enumerate(self.parents):
            if p >= 0:
                kids[p].append(j)
        return tuple(tuple(k) for k in kids)

    def bone_lengths(self) -> torch.Tensor:
        """(J,) float64 length of the bone from each joint's parent, metres; 0 for the root."""
        lengths = torch.linalg.vector_norm(self.offsets, dim=-1)
        lengths[0] = 0.0
        return lengths

    def offsets_like(self, x: torch.Tensor) -> torch.Tensor:
        """(J, 3) offsets on x's device and dtype, converted once and cached.

        Inside a compiled graph the conversion is part of the graph: a cache filled while
        tracing would fail its own guard on the next call and compile the graph a second time.
        """
        if torch.compiler.is_compiling():
            return self.offsets.to(device=x.device, dtype=x.dtype)
        key = (x.device, x.dtype)
        cached = self._offsets_cache.get(key)
        if cached is None:
            cached = self.offsets.to(device=x.device, dtype=x.dtype)
            self._offsets_cache[key] = cached
        return cached

    def forward_kinematics_rotmat(
        self, rotations: torch.Tensor, root_positions: torch.Tensor | None = None
    ) -> torch.Tensor:
        """Joint positions from local rotation matrices (SPEC 2.3, row vectors).

        Args:
            rotations: (..., J, 3, 3) local rotation matrices (column-vector
                matrices as returned by `geometry`; applied as v @ R).
            root_positions: (..., 3) root position in metres, or None for zeros.
                The root's own offset is not added (it is zero in both datasets).
        Returns:
            (..., J, 3) joint positions in metres.
        """
        J = self.n_joints
        assert rotations.shape[-3:] == (J, 3, 3), (
            f"{self.name}: expected rotations (..., {J}, 3, 3), got {tuple(rotations.shape)}"
        )
        batch = rotations.shape[:-3]
        if root_positions is None:
            root_positions = rotations.new_zeros(batch + (3,))
        assert root_positions.shape == batch + (3,), (
            f"{self.name}: root_positions {tuple(root_positions.shape)} do not match batch {tuple(batch)}"
        )
        offsets = self.offsets_like(rotations)  # (J, 3)
        has_children = [bool(k) for k in self.children()]
        # Compiled (model.compile), the 3x3 products are written out as broadcast sums, which
        # inductor fuses into a few loops over the frames; as matmuls it calls a batched GEMM of
        # 3x3 matrices per joint, about twice as slow (bench: approaches.fk_batched_matmul). Eager keeps the matmuls.
        vecmat, matmat = (_vecmat_sum, _matmat_sum) if torch.compiler.is_compiling() else (torch.matmul,) * 2
        positions: list[torch.Tensor] = []  # J x (..., 3)
        world: list[torch.Tensor | None] = []  # J x (..., 3, 3), None for leaves
        # One unbind rather than a select per joint: its backward is one stack, not J zero-filled
        # (..., J, 3, 3) gradients.
        for j, (p, local) in enumerate(zip(self.parents, rotations.unbind(-3))):
            if p < 0:
                positions.append(root_positions.to(rotations.dtype))
                world.append(local)
                continue
            parent_world = world[p]
            assert parent_world is not None, f"{self.name}: joint {p} is a parent, not a leaf"
            positions.append(vecmat(offsets[j], parent_world) + positions[p])
            world.append(matmat(local, parent_world) if has_children[j] else None)
        return torch.stack(positions, dim=-2)

    def forward_kinematics(self, rotations: torch.Tensor, root_positions: torch.Tensor | None = None) -> torch.Tensor:
        """Joint positions from local unit quaternions (SPEC 2.3).

        Args:
            rotations: (..., J, 4) local unit quaternions (w, x, y, z).
            root_positions: (..., 3) root position in metres, or None for zeros.
        Returns:
            (..., J, 3) joint positions in metres.
        """
        assert rotations.shape[-2:] == (self.n_joints, 4), (
            f"{self.name}: expected rotations (..., {self.n_joints}, 4), got {tuple(rotations.shape)}"
        )
        return self.forward_kinematics_rotmat(quat_to_rotmat(rotations), root_positions)

    def forward_kinematics_expmap(self, frames: torch.Tensor, use_root_translation: bool = False) -> torch.Tensor:
        """Joint positions from exp-map release rows (SPEC 2.1, 2.2, 2.3).

        Rotations go through `expmap_to_rotmat` (the SPEC's Rodrigues formula).
        With `use_root_translation`, columns 0-2 times `translation_scale` are
        taken as the root position as they stand; Human3.6M stores per-frame
        increments there, which the caller must accumulate first if absolute
        positions are wanted.

        Args:
            frames: (..., 3 + 3J) release rows.
            use_root_translation: place the root at columns 0-2 instead of the origin.
        Returns:
            (..., J, 3) joint positions in metres.
        """
        J = self.n_joints
        assert frames.shape[-1] == 3 + 3 * J, (
            f"{self.name}: expected frames (..., {3 + 3 * J}), got {tuple(frames.shape)}"
        )
        rotations = expmap_to_rotmat(frames[..., 3:].unflatten(-1, (J, 3)))  # (..., J, 3, 3)
        root = frames[..., :3] * self.translation_scale if use_root_translation else None
        return self.forward_kinematics_rotmat(rotations, root)

    def align_globally(self, rotations: torch.Tensor) -> torch.Tensor:
        """Replace the root rotation by the identity (global alignment, SPEC 2.3).

        With root positions left at zero in `forward_kinematics`, this zeroes root
        translation and root rotation, as the skeleton loss L_skl requires.

        Args:
            rotations: (..., J, 4) local unit quaternions (w, x, y, z).
        Returns:
            (..., J, 4) the same with joint 0 set to (1, 0, 0, 0).
        """
        assert rotations.shape[-2:] == (self.n_joints, 4), (
            f"{self.name}: expected rotations (..., {self.n_joints}, 4), got {tuple(rotations.shape)}"
        )
        identity = torch.zeros_like(rotations[..., :1, :])
        identity[..., 0] = 1.0
        return torch.cat((identity, rotations[..., 1:, :]), dim=-2)


def in_frame_chunks(
    positions: Callable[[torch.Tensor], torch.Tensor], rotations: torch.Tensor, chunk: int = 4096
) -> torch.Tensor:
    """`positions` applied to every frame of `rotations`, `chunk` frames at a time, in float64.

    rotations: (..., J, 4) local unit quaternions; positions: (n, J, 4) float64 -> (n, J', 3),
    frame by frame (forward kinematics, with whatever the caller does first). Returns
    (..., J', 3) float32, without gradients. The evaluation's position metrics
    (`stochmotion.evaluation.scoring.positions`) and the learned evaluators' inputs
    (`stochmotion.evaluators.inputs.EvaluatorInput`) both go through it, each with its own joints.
    """
    flat = rotations.detach().reshape(-1, *rotations.shape[-2:])
    with torch.no_grad():
        parts = [positions(part.double()).float() for part in flat.split(chunk)]
    if not parts:
        width = positions(flat.new_zeros(1, *flat.shape[1:], dtype=torch.float64)).shape[-2]
        return flat.new_zeros(*rotations.shape[:-2], width, 3, dtype=torch.float32)
    out = torch.cat(parts)
    return out.reshape(*rotations.shape[:-2], *out.shape[-2:])


def _vecmat_sum(v: torch.Tensor, m: torch.Tensor) -> torch.Tensor:
    """v @ m for a row vector v (3,) and matrices m (..., 3, 3), as a broadcast sum."""
    return (v[:, None] * m).sum(-2)


def _matmat_sum(a: torch.Tensor, b: torch.Tensor) -> torch.Tensor:
    """a @ b for matrices (..., 3, 3), as a broadcast sum."""
    return (a[..., :, :, None] * b[..., None, :, :]).sum(-2)


# Human3.6M, SPEC 2.1: offsets in millimetres, stored in metres.
_H36M_PARENTS = (
    -1,
    0,
    1,
    2,
    3,
    4,
    0,
    6,
    7,
    8,
    9,
    0,
    11,
    12,
    13,
    14,
    12,
    16,
    17,
    18,
    19,
    20,
    19,
    22,
    12,
    24,
    25,
    26,
    27,
    28,
    27,
    30,
)
_H36M_OFFSETS_MM = (
    (0, 0, 0),
    (-132.948591, 0, 0),
    (0, -442.894612, 0),
    (0, -454.206447, 0),
    (0, 0, 162.767078),
    (0, 0, 74.999437),
    (132.948826, 0, 0),
    (0, -442.894413, 0),
    (0, -454.206590, 0),
    (0, 0, 162.767426),
    (0, 0, 74.999948),
    (0, 0.100000, 0),
    (0, 233.383263, 0),
    (0, 257.077681, 0),
    (0, 121.134938, 0),
    (0, 115.002227, 0),
    (0, 257.077681, 0),
    (0, 151.034226, 0),
    (0, 278.882773, 0),
    (0, 251.733451, 0),
    (0, 0, 0),
    (0, 0, 99.999627),
    (0, 100.000188, 0),
    (0, 0, 0),
    (0, 257.077681, 0),
    (0, 151.031437, 0),
    (0, 278.892924, 0),
    (0, 251.728680, 0),
    (0, 0, 0),
    (0, 0, 99.999888),
    (0, 137.499922, 0),
    (0, 0, 0),
)

H36M_SKELETON = Skeleton(
    name="h36m",
    parents=_H36M_PARENTS,
    offsets=torch.tensor(_H36M_OFFSETS_MM, dtype=torch.float64) / 1000.0,
    # The release's columns 0-2 are in millimetres.
    translation_scale=1.0 / 1000.0,
)
"""Human3.6M skeleton, 32 joints (SPEC 2.1); offsets converted from mm to metres."""

# The 17-joint layout of the position-based literature (SPEC 2.1, used by APD / ADE).
H36M_POSITION_JOINTS: tuple[int, ...] = (0, 1, 2, 3, 6, 7, 8, 12, 13, 14, 15, 17, 18, 19, 25, 26, 27)

# CMU Mocap, SPEC 2.2: raw offsets, times 70 for the skeleton's units.
_CMU_PARENTS = (
    -1,
    0,
    1,
    2,
    3,
    4,
    5,
    0,
    7,
    8,
    9,
    10,
    11,
    0,
    13,
    14,
    15,
    16,
    17,
    18,
    15,
    20,
    21,
    22,
    23,
    24,
    25,
    23,
    27,
    15,
    29,
    30,
    31,
    32,
    33,
    34,
    32,
    36,
)
_CMU_OFFSETS_RAW = (
    (0, 0, 0),
    (0, 0, 0),
    (1.65674, -1.80282, 0.62477),
    (2.5972, -7.13576, 0),
    (2.49236, -6.8477, 0),
    (0.19704, -0.54136, 2.14581),
    (0, 0, 1.11249),
    (0, 0, 0),
    (-1.6107, -1.80282, 0.62476),
    (-2.59502, -7.12977, 0),
    (-2.4678, -6.78024, 0),
    (-0.23024, -0.63258, 2.13368),
    (0, 0, 1.11569),
    (0, 0, 0),
    (0.01961, 2.0545, -0.14112),
    (0.01021, 2.06436, -0.05921),
    (0, 0, 0),
    (0.00713, 1.56711, 0.14968),
    (0.03429, 1.56041, -0.10006),
    (0.01305, 1.6256, -0.05265),
    (0, 0, 0),
    (3.54205, 0.90436, -0.17364),
    (4.86513, 0, 0),
    (3.35554, 0, 0),
    (0, 0, 0),
    (0.66117, 0, 0),
    (0.53306, 0, 0),
    (0, 0, 0),
    (0.5412, 0, 0.5412),
    (0, 0, 0),
    (-3.49802, 0.75994, -0.32616),
    (-5.02649, 0, 0),
    (-3.36431, 0, 0),
    (0, 0, 0),
    (-0.73041, 0, 0),
    (-0.58887, 0, 0),
    (0, 0, 0),
    (-0.59786, 0, 0.59786),
)
# SPEC 2.2 says "multiply by 70 to get the skeleton's units" without naming
# them; they are taken to be millimetres (a thigh of about 0.53 m), so one raw
# unit is 0.07 m. The release's root position (columns 0-2) uses the same raw
# units as the offsets.
_CMU_METRES_PER_UNIT = 70.0 / 1000.0

CMU_SKELETON = Skeleton(
    name="cmu",
    parents=_CMU_PARENTS,
    offsets=torch.tensor(_CMU_OFFSETS_RAW, dtype=torch.float64) * _CMU_METRES_PER_UNIT,
    translation_scale=_CMU_METRES_PER_UNIT,
)
"""CMU Mocap skeleton, 38 joints (SPEC 2.2).

Raw offsets x 70 are read as millimetres, then converted to metres (x 0.07 in
all); the root-position columns of the release are scaled the same way.
"""

_SKELETONS = {"h36m": H36M_SKELETON, "cmu": CMU_SKELETON, "synthetic": H36M_SKELETON, "h36m_positions": H36M_SKELETON}


def skeleton_for(name: str) -> Skeleton:
    """The skeleton of a dataset: "h36m", "cmu", "synthetic" (on H36M's, SPEC 2.5) or
    "h36m_positions" (the position protocol's Human3.6M, SPEC 4.4)."""
    try:
        return _SKELETONS[name.lower()]
    except KeyError:
        raise ValueError(f"unknown dataset {name!r}; expected one of {sorted(_SKELETONS)}") from None
