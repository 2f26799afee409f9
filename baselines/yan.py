"""Yan et al. (MT-VAE style) concatenation baseline (SPEC 3.2).

The Mix-and-Match pipeline with I fixed to {0..n-1} for ever: the past and
the noise occupy fixed slots (the noise g(z) only the units of I0', the past
only those of I0 at ResBlock2's input), so the network is free to learn to
ignore the noise. The same `placement` and `latent_size` options apply; with I
fixed, both placements give every unit a fixed role, and the noise-weight
ratio (SPEC 5) is exact.
"""

import torch
from torch import Tensor

from stochmotion.mixmatch import MixAndMatch


class Concatenation(MixAndMatch):
    """Fixed-index fusion of h_t and z: Resample(., .; I0) with I0 = {0..n-1}."""

    samples_index_sets = False

    def draw_indices(
        self, n_sets: int | None = None, generator: torch.Generator | None = None
    ) -> tuple[Tensor, Tensor]:
        """I0 every time: nothing is drawn."""
        return self.canonical_indices(n_sets)

    def prior(self, h_t: Tensor, k: int, share_indices: bool = False, share_noise: bool = False) -> Tensor:
        """K draws of z into the fixed slots; the options of index-set schemes do not apply."""
        return super().prior(h_t, k)

    def set_variation(self, fraction: float) -> None:
        """No curriculum: c stays 0."""

    def in_final_form(self) -> bool:
        """Always: the fixed index set is the scheme."""
        return True
