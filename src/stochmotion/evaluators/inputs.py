"""What the learned evaluators read: positions of the informative joints (SPEC 5).

The action classifier of the Inception Score and the real-vs-generated classifier of Quality
see a motion through one function, `EvaluatorInput`, whether it is a real training clip, a
real test future or a method's sample:

1. every constant joint (its rotation never changes in the training data,
   `stochmotion.data.constants.ConstantRotations`) gets its constant rotation, so that nothing
   a sample does with such a joint reaches any position (CMU's constant hip and collar joints
   1, 7, 20 and 29 carry the legs and the arms);
2. global alignment (`Skeleton.align_globally`, SPEC 2.3): the root rotation is replaced by
   the identity and the root sits at the origin, so positions are root-relative and
   facing-independent (CMU's root orientation is absolute: without this its positions move
   by decimetres with the facing direction);
3. forward kinematics in float64, metres, returned as float32;
4. the informative joints (`informative_joints`) only.

A joint is informative when it is not a constant joint and does not sit on its parent: a
joint whose bone offset is zero (and the root, at the origin) has exactly its parent's
position, a duplicate. Human3.6M keeps 20 of its 32 joints, CMU 20 of 38. The constant joints
dropped include end sites whose positions move with their parent's rotation (Human3.6M's head
end 15, toe ends 5 and 10, hand ends 21, 22, 29 and 30): the own rotations of the head, toes
and wrists are therefore not seen by either evaluator.

`EvaluatorInput.to_dict` holds plain lists (for weights-only checkpoints and metadata.json);
`from_dict` rebuilds it and checks that the joints it recomputes are those saved.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import torch

from stochmotion.data.constants import ConstantRotations
from stochmotion.skeleton import Skeleton, in_frame_chunks, skeleton_for

REPRESENTATION = "positions (m) of the informative joints: constant joints held, root aligned (SPEC 2.3, 5)"


def informative_joints(skeleton: Skeleton, constants: ConstantRotations) -> tuple[int, ...]:
    """The joints that are neither constant nor on their parent (zero bone offset), ascending."""
    if constants.n_joints != skeleton.n_joints:
        raise ValueError(
            f"constant rotations of {constants.n_joints} joints for the {skeleton.name} skeleton of {skeleton.n_joints}"
        )
    fixed = set(constants.joints)
    lengths = skeleton.bone_lengths()  # (J,), 0 for the root
    return tuple(j for j in range(skeleton.n_joints) if j not in fixed and lengths[j] > 0)


@dataclass(frozen=True, eq=False)
class EvaluatorInput:
    """Quaternion sequences -> the learned evaluators' input; see the module docstring."""

    skeleton: Skeleton
    constants: ConstantRotations
    joints: tuple[int, ...] = field(init=False, default=())  # `informative_joints`

    def __post_init__(self) -> None:
        object.__setattr__(self, "joints", informative_joints(self.skeleton, self.constants))

    def __call__(self, quat: torch.Tensor, chunk: int = 16384) -> torch.Tensor:
        """(N, T, J, 4) local unit quaternions -> (N, T, J', 3) float32 metres, J' = len(joints).

        chunk: frames converted at a time (`stochmotion.skeleton.in_frame_chunks`).
        """
        J = self.skeleton.n_joints
        assert quat.ndim == 4 and quat.shape[-2:] == (J, 4), (
            f"evaluator input: expected quaternions (N, T, {J}, 4), got {tuple(quat.shape)}"
        )
        return in_frame_chunks(self._positions, quat, chunk)

    def _positions(self, quat: torch.Tensor) -> torch.Tensor:
        """(n, J, 4) float64 frames -> (n, J', 3): constant joints held, root aligned, informative joints."""
        if self.constants.joints:
            held = list(self.constants.joints)
            quat = quat.clone()
            quat[..., held, :] = self.constants.quaternion_table().to(quat)[held]
        positions = self.skeleton.forward_kinematics(self.skeleton.align_globally(quat))  # (n, J, 3)
        return positions[..., list(self.joints), :]

    def describe(self) -> dict:
        """What metadata.json records: the representation, the joints read and the constant joints held."""
        return {
            "representation": REPRESENTATION,
            "skeleton": self.skeleton.name,
            "joints": list(self.joints),
            "constant_joints": list(self.constants.joints),
        }

    def to_dict(self) -> dict:
        return {"skeleton": self.skeleton.name, "joints": list(self.joints), "constants": self.constants.to_dict()}

    @classmethod
    def from_dict(cls, values: dict) -> EvaluatorInput:
        inputs = cls(skeleton_for(values["skeleton"]), ConstantRotations.from_dict(values["constants"]))
        if list(inputs.joints) != list(values["joints"]):
            raise ValueError(
                f"saved evaluator joints {values['joints']} differ from those recomputed now {list(inputs.joints)}"
            )
        return inputs


def evaluator_input(datamodule) -> EvaluatorInput:
    """The `EvaluatorInput` of a `MotionDataModule`: its skeleton and its training data's constant rotations."""
    datamodule.setup()
    if datamodule.constants is None:
        raise ValueError(f"{datamodule.dataset}: the data module found no constant rotations after setup()")
    return EvaluatorInput(datamodule.skeleton, datamodule.constants)
