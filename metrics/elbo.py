"""Evidence lower bound on the test set, reported with its KL (SPEC 5).

With the posterior z, each test window gives a reconstruction loss (the model's L_rot + L_skl,
SPEC 3.1, minimised as an error) and the KL of its posterior to N(0, I). The negative ELBO
is their sum with weight 1 on the KL (no annealing at test time):

    elbo = mean(reconstruction) + mean(kl)

so lower is better. Values are in the loss's own units, per window; the metric averages
over every window it sees, whatever the batch sizes.
"""

from __future__ import annotations

import torch
from torchmetrics import Metric


class ELBO(Metric):
    """Test-set (negative) ELBO with its two terms, means per window (SPEC 5).

    `update(reconstruction, kl)`, both (B,) per-window values. `compute()` ->
    {"elbo": reconstruction + kl, "reconstruction", "kl"}.
    """

    full_state_update = False
    higher_is_better = False
    reconstruction_sum: torch.Tensor  # states (add_state)
    kl_sum: torch.Tensor
    windows: torch.Tensor

    def __init__(self, **kwargs):
        super().__init__(**kwargs)
        zero = torch.zeros((), dtype=torch.float64)
        self.add_state("reconstruction_sum", zero.clone(), dist_reduce_fx="sum")
        self.add_state("kl_sum", zero.clone(), dist_reduce_fx="sum")
        self.add_state("windows", zero.clone(), dist_reduce_fx="sum")

    def update(self, reconstruction: torch.Tensor, kl: torch.Tensor) -> None:
        assert reconstruction.ndim == 1 and kl.shape == reconstruction.shape, (
            f"expected per-window reconstruction (B,) and kl (B,), got "
            f"{tuple(reconstruction.shape)} and {tuple(kl.shape)}"
        )
        self.reconstruction_sum += reconstruction.double().sum()
        self.kl_sum += kl.double().sum()
        self.windows += reconstruction.numel()

    def compute(self) -> dict[str, torch.Tensor]:
        reconstruction = self.reconstruction_sum / self.windows
        kl = self.kl_sum / self.windows
        return {"elbo": reconstruction + kl, "reconstruction": reconstruction, "kl": kl}
