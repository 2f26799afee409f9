"""Walker et al. pose-conditioned per-step noise (SPEC 3.2).

h_z = h_t; at every decoder step k the input is the previous pose concatenated
with z_k. Training draws z_k from a posterior on (previous pose, true next
pose); sampling draws an independent z_k ~ N(0, I) at every step. The backbone
sums the per-step KL over the steps; that sum over 60 per-step latents of `noise_size` 32, whose
posterior reads each step's true next pose, cannot be compared with one latent's KL, so Table 1
shows Walker's KL, Tr KL and ELBO as not comparable (SPEC 5).
"""

import torch
from torch import Tensor, nn

from stochmotion.conditioning import Conditioning, gaussian_kl, reparameterise


class PoseConditionedNoise(Conditioning):
    kl_kind = "per_step"  # a sum over the steps of per-step KLs: not comparable with one latent's

    def __init__(self, hidden_size: int, pose_size: int, noise_size: int = 32):
        super().__init__(hidden_size, pose_size)
        self.step_input_size = noise_size
        self.step_encoder = nn.Sequential(  # q(z_k | previous pose, next pose)
            nn.Linear(2 * pose_size, hidden_size), nn.ReLU(), nn.Linear(hidden_size, 2 * noise_size)
        )

    def step_input(
        self, prev_pose: Tensor, next_pose: Tensor | None, noise: Tensor | None = None
    ) -> tuple[Tensor, Tensor]:
        """(N, P), (N, P) or None, eps (N, D_z) or None -> z_k (N, D_z), kl (N,).

        eps is this step's standard-normal draw (`step_noise`); None draws it here.
        """
        if noise is None:
            noise = torch.randn(prev_pose.shape[0], self.step_input_size, device=prev_pose.device)
        if next_pose is None:
            return noise, prev_pose.new_zeros(prev_pose.shape[0])
        mu, logvar = self.step_encoder(torch.cat([prev_pose, next_pose], dim=-1)).chunk(2, dim=-1)
        return reparameterise(mu, logvar, noise), gaussian_kl(mu, logvar)

    def posterior_modules(self) -> list[nn.Module]:
        return [self.step_encoder]  # q(z_k | previous pose, next pose): training and the ELBO only

    def noise_weight_norms(self) -> dict[str, float]:
        """z_k enters the backbone's decoder cell; the backbone reports those columns."""
        return {}
