"""Rotations that never change in the training data, and what the model holds fixed (SPEC 3.1).

A release row holds the root translation (columns 0-2) and one exponential map per joint
(columns 3+3j..5+3j). Preparation marks a column constant when its training-set standard
deviation is below a threshold (1e-4, `PrepareSettings.constant_threshold`); the synthetic data
is measured the same way (`constant_columns`). Two kinds of joint follow from those columns:

- a **constant joint** has all three exp-map columns constant: it never rotates (Human3.6M: 11
  of 32 joints, the end sites and finger/toe duplicates). The model does not predict it; every
  output holds its constant rotation, the exp map's quaternion.
- a **restricted joint** has one or two constant columns, all at zero (Human3.6M: knees, toes
  and elbows, which rotate about the x axis only; CMU has ten such joints). An exp map r with
  r_a = 0 has quaternion component 1 + a equal to zero whatever the angle, so the quaternion
  equivalent of not predicting that column is to hold that component at exactly zero (the
  decoder zeroes it before normalising). "At zero" means within `ZERO_TOLERANCE`. A constant
  column at a value other than zero cannot be held by a quaternion component; such a joint is
  left free, and `unheld` lists it (no joint of Human3.6M, CMU or the synthetic data).

`ConstantRotations` travels in the model's hyper-parameters as plain lists (`to_dict`), so a
checkpoint samples with the same rotations held whatever data is loaded later.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np
import torch

from stochmotion.geometry import expmap_to_quat

#: a constant column whose value is within this of zero counts as zero for a restricted joint: the
#: preparation's constant threshold (CMU's "zero" columns vary by about 5e-7 around 1e-8)
ZERO_TOLERANCE = 1e-4


def _quaternion(values) -> tuple[float, float, float, float]:
    """(w, x, y, z) as floats, from four numbers."""
    w, x, y, z = (float(v) for v in values)
    return (w, x, y, z)


@dataclass(frozen=True)
class ConstantRotations:
    """Which joint rotations (and quaternion components) are constant in the training data.

    n_joints: J. joints: the constant joints, ascending. quaternions: their unit quaternions
    (w, x, y, z), one per entry of `joints`. zero_components: (joint, component) pairs, component
    in 1..3 (x, y, z), held at zero for restricted joints. unheld: joints with a constant
    exp-map column at a value other than zero, left free (none in Human3.6M or CMU).
    """

    n_joints: int
    joints: tuple[int, ...] = ()
    quaternions: tuple[tuple[float, float, float, float], ...] = ()
    zero_components: tuple[tuple[int, int], ...] = ()
    unheld: tuple[int, ...] = field(default=())

    def __post_init__(self) -> None:
        if len(self.joints) != len(self.quaternions):
            raise ValueError(f"{len(self.joints)} constant joints but {len(self.quaternions)} quaternions")
        for joint in (*self.joints, *(j for j, _ in self.zero_components), *self.unheld):
            if not 0 <= joint < self.n_joints:
                raise ValueError(f"joint {joint} out of range for {self.n_joints} joints")
        if any(c not in (1, 2, 3) for _, c in self.zero_components):
            raise ValueError(f"zero components must be 1, 2 or 3 (x, y, z): {self.zero_components}")

    @property
    def moving_joints(self) -> tuple[int, ...]:
        """The joints whose rotation changes in the training data: all but `joints`."""
        fixed = set(self.joints)
        return tuple(j for j in range(self.n_joints) if j not in fixed)

    def joint_mask(self) -> torch.Tensor:
        """(J,) bool, True at the constant joints."""
        mask = torch.zeros(self.n_joints, dtype=torch.bool)
        mask[list(self.joints)] = True
        return mask

    def quaternion_table(self) -> torch.Tensor:
        """(J, 4) float32: the constant quaternion at the constant joints, identity elsewhere."""
        table = torch.zeros(self.n_joints, 4)
        table[:, 0] = 1.0
        if self.joints:
            table[list(self.joints)] = torch.tensor(self.quaternions, dtype=torch.float32)
        return table

    def component_mask(self) -> torch.Tensor:
        """(J, 4) float32: 0 at the components held at zero, 1 elsewhere."""
        mask = torch.ones(self.n_joints, 4)
        for joint, component in self.zero_components:
            mask[joint, component] = 0.0
        return mask

    def to_dict(self) -> dict:
        """Plain lists and ints (for hyper-parameters and JSON)."""
        return {
            "n_joints": self.n_joints,
            "joints": list(self.joints),
            "quaternions": [list(q) for q in self.quaternions],
            "zero_components": [list(pair) for pair in self.zero_components],
            "unheld": list(self.unheld),
        }

    @classmethod
    def from_dict(cls, values: dict) -> ConstantRotations:
        return cls(
            n_joints=int(values["n_joints"]),
            joints=tuple(int(j) for j in values.get("joints", ())),
            quaternions=tuple(_quaternion(q) for q in values.get("quaternions", ())),
            zero_components=tuple((int(j), int(c)) for j, c in values.get("zero_components", ())),
            unheld=tuple(int(j) for j in values.get("unheld", ())),
        )


def constant_columns(frames: np.ndarray, threshold: float = 1e-4) -> np.ndarray:
    """Columns of training rows (N, D) (or (S, F, D)) whose standard deviation is below `threshold`."""
    rows = np.asarray(frames, dtype=np.float64).reshape(-1, np.shape(frames)[-1])
    return np.flatnonzero(rows.std(axis=0) < threshold)


def constant_rotations(columns: np.ndarray, values: np.ndarray) -> ConstantRotations:
    """From the constant columns of the release rows and every column's value (e.g. the training mean).

    columns: indices into the 3 + 3J release columns; values: (3 + 3J,) the value of each column
    (only those in `columns` are read).
    """
    values = np.asarray(values, dtype=np.float64)
    n_columns = values.shape[-1]
    if n_columns <= 3 or n_columns % 3:
        raise ValueError(f"release rows have 3 + 3J columns; got {n_columns}")
    n_joints = (n_columns - 3) // 3
    constant = set(int(c) for c in columns)
    joints: list[int] = []
    quaternions: list[tuple[float, float, float, float]] = []
    zero_components: list[tuple[int, int]] = []
    unheld: list[int] = []
    for joint in range(n_joints):
        axes = [a for a in range(3) if 3 + 3 * joint + a in constant]
        expmap = values[3 + 3 * joint : 6 + 3 * joint]
        if len(axes) == 3:
            joints.append(joint)
            quaternions.append(_quaternion(expmap_to_quat(torch.from_numpy(expmap))))
        elif axes and all(abs(expmap[a]) < ZERO_TOLERANCE for a in axes):
            zero_components.extend((joint, 1 + a) for a in axes)
        elif axes:
            unheld.append(joint)
    return ConstantRotations(n_joints, tuple(joints), tuple(quaternions), tuple(zero_components), tuple(unheld))
