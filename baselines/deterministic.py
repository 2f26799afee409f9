"""The deterministic GRU (`conditioning=none`, SPEC 3.2): h_z = h_t, no noise, no KL (N/A).

`capacity_block=true` (an ablation) gives it Mix-and-Match's h_t -> h_z block,
h_z = CapacityBlock(h_t) (`stochmotion.conditioning.CapacityBlock`), so that its difference
from Mix-and-Match is not one of size.
"""

from torch import Tensor

from stochmotion.conditioning import CapacityBlock, Conditioning, ConditioningOutput


class Deterministic(Conditioning):
    """h_z = h_t (or the capacity block's output) in training and sampling; all K samples coincide."""

    def __init__(self, hidden_size: int, pose_size: int, capacity_block: bool = False):
        super().__init__(hidden_size, pose_size)
        self.block = CapacityBlock(hidden_size) if capacity_block else None

    def posterior(self, h_t: Tensor, h_future: Tensor | None) -> ConditioningOutput:
        h_z = h_t if self.block is None else self.block(h_t)
        return ConditioningOutput(h_z, h_t.new_zeros(h_t.shape[0]))

    def prior(self, h_t: Tensor, k: int, share_indices: bool = False, share_noise: bool = False) -> Tensor:
        h = h_t.unsqueeze(1).expand(-1, k, -1)  # (B, K, L)
        return h if self.block is None else self.block(h)
