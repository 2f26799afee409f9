"""Mix-and-Match perturbation (SPEC 3.2), the platform's method.

The noise z and the past encoding h_t are fused at a random index set I of
n = ceil(alpha L) of the L hidden units, drawn afresh for every mini-batch, so
the network cannot learn which units carry the noise and cannot ignore it.

Placement is by position (`placement="position"`, the default, as in the
authors' public tutorial): z (of `latent_size`, default L - n) is first mapped
to L values by a learned layer g(z) = relu(W_g z + b_g), and Resample takes
g(z)'s values at the positions of I'; ResBlock2 gives L values, of which those
at I are used. Unit u therefore always receives the same noise feature
g(z)_u whenever it is in I', whatever the rest of I. `placement="rank"` is the
ablation that writes z (of size L - n) into the sorted positions of I' (its
j-th entry to the j-th smallest index) and ResBlock2's n outputs into the
sorted positions of I, so z_j lands on a different unit in every mini-batch;
checkpoints written before the option existed are of that kind.

Posterior convention: u = Resample(h_t, h_T; I), i.e. the past at I and the
future at I' (the SPEC's). `posterior_future_at_indices=True` swaps them, as in
the authors' public MNIST tutorial (the future at I, the past at I').
"""

import math

import torch
from torch import Tensor, nn

from stochmotion.conditioning import (
    Conditioning,
    ConditioningOutput,
    ResBlock2,
    gaussian_kl,
    reparameterise,
    resample,
    weight_norm,
)

PLACEMENTS = ("position", "rank")
NORM_DRAWS = 256  # draws of z over which the noise-weight norm through g's gate is averaged


class MixAndMatch(Conditioning):
    """Mix-and-Match conditioning (SPEC 3.2).

    - Training: one I per forward pass (per mini-batch), shared by the posterior
      Resample and the decoding Resample; z ~ q(z | u) of size `latent_size`.
    - Decoding (placement "position"): v = Resample(h_t, g(z); I), r = ResBlock2(v)
      (L values), w = Resample(r, h_t; I), h_z = tanh(W_d w + b_d); see the
      module docstring for "rank".
    - Sampling: z ~ N(0, I) and each of the K samples draws its own I.
    - Curriculum of variation: I starts as I0 = {0..n-1}; c of I0's indices
      are dropped (chosen at random) and c indices are drawn uniformly from all
      those not kept, so c = 0 gives I0 and c = n a uniform n-subset of 0..L-1.
      c = round(fraction * n) is set by the backbone through `set_variation`
      and kept in a buffer, so a loaded checkpoint samples with its final c.
    """

    samples_index_sets = True  # evaluation may split diversity into noise vs index parts
    encodes_future = True  # the posterior reads h_future
    kl_kind = "latent"  # one latent z per sequence
    c: Tensor  # the curriculum's c, a buffer (register_buffer)

    def __init__(
        self,
        hidden_size: int,
        pose_size: int,
        alpha: float = 0.5,
        posterior_future_at_indices: bool = False,
        placement: str = "position",
        latent_size: int | None = None,
    ):
        super().__init__(hidden_size, pose_size)
        if not 0.0 < alpha < 1.0:
            raise ValueError(f"conditioning.alpha={alpha}; expected a fraction strictly between 0 and 1")
        if placement not in PLACEMENTS:
            raise ValueError(f"conditioning.placement={placement!r}; expected one of {PLACEMENTS}")
        size = hidden_size
        self.n_sampled = n = math.ceil(alpha * size)  # |I|
        self.placement = placement
        self.noise_size = latent_size = int(latent_size or size - n)  # dim z
        if placement == "rank" and latent_size != size - n:
            raise ValueError(
                f"conditioning.latent_size={latent_size}: rank placement writes z into the L - n = {size - n} "
                "units of I', so z must have that size; use conditioning.placement=position for another size"
            )
        self.posterior_future_at_indices = posterior_future_at_indices
        self.encoder = nn.Sequential(  # VAE encoder: u (L) -> mu, log sigma^2 (latent_size each)
            nn.Linear(size, size), nn.ReLU(), nn.Linear(size, 2 * latent_size)
        )
        self.latent_map: nn.Sequential | None
        if placement == "position":
            self.latent_map = nn.Sequential(nn.Linear(latent_size, size), nn.ReLU())  # g: z -> L values
            self.resblock = ResBlock2(size, size)  # v (L) -> r (L), read at I
        else:
            self.latent_map = None
            self.resblock = ResBlock2(size, n)  # v (L) -> r (n), written into I by rank
        self.decoder = nn.Sequential(nn.Linear(size, size), nn.Tanh())  # VAE decoder: w -> h_z
        self.register_buffer("c", torch.zeros((), dtype=torch.long))
        # c as the host last set it (`set_variation`), so that logging it (`schedule_state`) reads
        # nothing back from the device; None once a state dict has loaded the buffer.
        self.host_c: int | None = 0
        self.last_indices: Tensor | None = None  # the I of the last training forward pass

    @classmethod
    def upgrade_options(cls, options: dict, state_keys: set[str]) -> dict:
        """A checkpoint from before `placement` existed has no g: it placed the noise by rank."""
        if "placement" in options or "latent_map.0.weight" in state_keys:
            return options
        return {**options, "placement": "rank"}

    # --- index sets -----------------------------------------------------------------
    def canonical_indices(self, n_sets: int | None = None) -> tuple[Tensor, Tensor]:
        """I0 = {0..n-1} and its complement: (n,), (L - n,) or (n_sets, n), (n_sets, L - n)."""
        order = torch.arange(self.hidden_size, device=self.c.device)
        if n_sets is not None:
            order = order.expand(n_sets, -1)
        return order[..., : self.n_sampled], order[..., self.n_sampled :]

    def draw_indices(
        self, n_sets: int | None = None, generator: torch.Generator | None = None
    ) -> tuple[Tensor, Tensor]:
        """Draw I under the current curriculum c: sorted (n,), (L - n,), or one per row with n_sets.

        generator: where the draw comes from (default: the global torch stream).
        """
        n, size = self.n_sampled, self.hidden_size
        shape = () if n_sets is None else (n_sets,)
        scores = torch.rand(*shape, size, device=self.c.device, generator=generator)  # the lowest n scores form I
        rank_in_i0 = torch.rand(*shape, n, device=self.c.device, generator=generator).argsort(-1).argsort(-1)
        keep = rank_in_i0 < n - self.c  # n - c random members of I0 stay in I (c read on the device)
        scores[..., :n] = torch.where(keep, torch.full_like(scores[..., :n], -1.0), scores[..., :n])
        order = scores.argsort(-1)
        return order[..., :n].sort(-1).values, order[..., n:].sort(-1).values

    # --- the two paths ----------------------------------------------------------------
    def noise_input(self, h_t: Tensor, z: Tensor, indices: Tensor, complement: Tensor) -> Tensor:
        """v = Resample(h_t, g(z); I): (..., L), (..., latent_size) -> (..., L), the past at I, noise at I'.

        Position placement: unit u in I' gets g(z)_u. Rank placement: the j-th
        smallest unit of I' gets z_j.
        """
        noise = self.latent_map(z) if self.latent_map is not None else z
        return resample(h_t, noise, indices, complement)

    def merge_output(self, r: Tensor, h_t: Tensor, indices: Tensor, complement: Tensor) -> Tensor:
        """w = Resample(r, h_t; I): ResBlock2's output at I, the past at I'.

        Position placement: r has L values and unit u in I gets r_u. Rank
        placement: r has n values and the j-th smallest unit of I gets r_j.
        """
        return resample(r, h_t, indices, complement)

    def decode(self, h_t: Tensor, z: Tensor, indices: Tensor, complement: Tensor) -> Tensor:
        """(..., L), (..., latent_size), I, I' -> h_z (..., L)."""
        v = self.noise_input(h_t, z, indices, complement)
        return self.decoder(self.merge_output(self.resblock(v), h_t, indices, complement))

    def posterior(self, h_t: Tensor, h_future: Tensor | None) -> ConditioningOutput:
        assert h_future is not None, "Mix-and-Match reads the future encoding (encodes_future)"
        # One I for the whole mini-batch; under DDP the same on every rank (`shared_generator`).
        indices, complement = self.draw_indices(generator=self.shared_generator)
        self.last_indices = indices
        first, second = (h_future, h_t) if self.posterior_future_at_indices else (h_t, h_future)
        u = resample(first, second, indices, complement)  # (B, L)
        mu, logvar = self.encoder(u).chunk(2, dim=-1)  # (B, latent_size) each
        z = reparameterise(mu, logvar)
        return ConditioningOutput(self.decode(h_t, z, indices, complement), gaussian_kl(mu, logvar))

    def prior(self, h_t: Tensor, k: int, share_indices: bool = False, share_noise: bool = False) -> Tensor:
        """(B, L) -> h_z (B, K, L). By default every sample has its own I and z.

        share_indices: one I per condition, only z varies across the K samples;
        share_noise: one z per condition, only I varies (SPEC 5, diversity
        decomposition).
        """
        b, size = h_t.shape
        indices, complement = self.draw_indices(n_sets=b if share_indices else b * k)
        indices = indices.view(b, -1, self.n_sampled).expand(b, k, -1)  # (B, K, n)
        complement = complement.view(b, -1, size - self.n_sampled).expand(b, k, -1)  # (B, K, L - n)
        z = torch.randn(b, 1 if share_noise else k, self.noise_size, device=h_t.device)
        h = h_t.unsqueeze(1).expand(b, k, size)  # (B, K, L)
        return self.decode(h, z.expand(b, k, -1), indices, complement)

    def posterior_modules(self) -> list[nn.Module]:
        return [self.encoder]  # q(z | u): training and the ELBO only

    # --- schedule and diagnostics -----------------------------------------------------
    def set_variation(self, fraction: float) -> None:
        self.host_c = round(fraction * self.n_sampled)
        self.c.fill_(self.host_c)

    def schedule_state(self) -> dict[str, float]:
        if self.host_c is None:  # after a load: the buffer is read once, not at every step
            self.host_c = int(self.c)
        return {"curriculum_c": float(self.host_c)}

    def _load_from_state_dict(self, *args, **kwargs) -> None:
        super()._load_from_state_dict(*args, **kwargs)
        self.host_c = None  # the loaded buffer holds c now

    def in_final_form(self) -> bool:
        """Fully random index sets: before that, the model is partly the fixed-index one (Yan's)."""
        return int(self.c) == self.n_sampled

    def noise_weight_norms(self, indices: Tensor | None = None, draws: int = NORM_DRAWS) -> dict[str, float]:
        """Norms of the weights acting on z ('noise') and on h_t ('condition') at ResBlock2's input.

        ResBlock2 reads v through two weight blocks (skip and hidden layer); the condition
        norm is that of their columns at I, where v holds h_t: the Jacobian of ResBlock2's
        first pre-activations with respect to h_t's part. Rank placement: v holds z itself at
        I', so the noise norm is that of the columns at I'. Position placement: v holds
        g(z) = relu(W_g z + b_g) at I', whose Jacobian with respect to z is
        W[:, I'] D(z) W_g[I', :] with D(z) = diag(1[(W_g z + b_g)_{I'} > 0]): g's weights and its
        bias (through the gate) both count, so a z that g switches off shows as a small norm.
        The noise norm is the root mean square of that Jacobian's Frobenius norm over `draws`
        seeded draws z ~ N(0, I) (the prior; SPEC 5); 'noise_linear' keeps the gate-free
        W[:, I'] W_g[I', :]. With the canonical I0 by default: exact for a fixed-index scheme
        (Yan's); for Mix-and-Match, whose units carry z or h_t by turns, one index set's snapshot.
        """
        if indices is None:
            indices, complement = self.canonical_indices()
        else:
            mask = torch.ones(self.hidden_size, dtype=torch.bool, device=indices.device)
            mask[indices] = False
            complement = mask.nonzero().squeeze(-1)
        weights = self.resblock.input_weights()
        condition = weight_norm(*(w[:, indices] for w in weights))
        if self.latent_map is None:
            return {"noise": weight_norm(*(w[:, complement] for w in weights)), "condition": condition}
        g = self.latent_map[0]
        assert isinstance(g, nn.Linear), g
        with torch.no_grad():
            w_g = g.weight[complement].double().cpu()  # (L - n, latent_size)
            b_g = g.bias[complement].double().cpu()  # (L - n,)
            w_v = torch.cat([w[:, complement] for w in weights]).double().cpu()  # (2 out, L - n)
            z = torch.randn(draws, self.noise_size, generator=torch.Generator().manual_seed(0), dtype=torch.float64)
            gate = (z @ w_g.T + b_g > 0).double()  # (draws, L - n): D(z)
            # ||W_v D W_g||_F^2 = sum_{a, d} (sum_m W_v[a, m] D[m] W_g[m, d])^2, per draw
            squared = torch.einsum("am,sm,md->sad", w_v, gate, w_g).square().sum((1, 2))  # (draws,)
        gate_open = self.gate_open(draws)
        assert gate_open is not None  # g exists
        return {
            "noise": float(squared.mean().sqrt()),
            "noise_linear": weight_norm(*(w[:, complement] @ g.weight[complement] for w in weights)),
            "condition": condition,
            "gate_open": gate_open,
        }

    def gate_open(self, draws: int = NORM_DRAWS) -> float | None:
        """The fraction of g's units that a prior z switches on, over the units that carry z.

        The mean of 1[(W_g z + b_g)_u > 0] over `draws` seeded draws z ~ N(0, I) (the same
        draws as the noise norm's) and over the units u that can receive z: all L for
        Mix-and-Match, whose index sets move z across every unit; I0' for a fixed-index
        scheme (Yan's), whose other units never read g. Near 0, g passes (almost) no noise
        on, whatever its weights: the decoder's input no longer depends on z. None for rank
        placement (no g).
        """
        if self.latent_map is None:
            return None
        g = self.latent_map[0]
        assert isinstance(g, nn.Linear), g
        units = torch.arange(self.hidden_size) if self.samples_index_sets else self.canonical_indices()[1].cpu()
        with torch.no_grad():
            z = torch.randn(draws, self.noise_size, generator=torch.Generator().manual_seed(0), dtype=torch.float64)
            pre = z @ g.weight[units].double().cpu().T + g.bias[units].double().cpu()  # (draws, units)
        return float((pre > 0).double().mean())
