"""Barsoum et al. (HP-GAN style) additive transformed noise (SPEC 3.2).

h_z = h_t + W z with W a learned linear map and z ~ N(0, I) in training and
in sampling. There is no posterior, hence no KL term (exactly 0): the scheme
trains on the reconstruction losses only, as in the paper's comparison.
"""

import torch
from torch import Tensor, nn

from stochmotion.conditioning import Conditioning, ConditioningOutput, weight_norm


class AdditiveNoise(Conditioning):
    def __init__(self, hidden_size: int, pose_size: int, noise_size: int | None = None):
        super().__init__(hidden_size, pose_size)
        self.noise_size = noise_size or hidden_size
        self.noise_transform = nn.Linear(self.noise_size, hidden_size, bias=False)  # W

    def _perturb(self, h: Tensor) -> Tensor:  # (..., L) -> (..., L)
        z = torch.randn(*h.shape[:-1], self.noise_size, device=h.device)
        return h + self.noise_transform(z)

    def posterior(self, h_t: Tensor, h_future: Tensor | None) -> ConditioningOutput:
        return ConditioningOutput(self._perturb(h_t), h_t.new_zeros(h_t.shape[0]))

    def prior(self, h_t: Tensor, k: int, share_indices: bool = False, share_noise: bool = False) -> Tensor:
        return self._perturb(h_t.unsqueeze(1).expand(-1, k, -1))  # (B, K, L)

    def noise_weight_norms(self) -> dict[str, float]:
        """|W| on z against the identity map on h_t."""
        return {
            "noise": weight_norm(self.noise_transform.weight),
            "condition": float(self.hidden_size) ** 0.5,
        }
