"""Barsoum et al. (HP-GAN) additive transformed noise (SPEC 3.2).

h_z = h_t + W z with W a learned linear map (no bias). There is no posterior, hence no KL
term: the scheme trains on the reconstruction losses only, as in the paper's comparison, and
its KL and Tr KL are N/A, not 0.

The noise as the original HP-GAN code draws it (github ebarsoum/hpgan, which the paper cites
for how Barsoum's noise is combined), the default: z of `noise_size` 128 drawn from
U(-`noise_scale`, `noise_scale`) = U(-0.1, 0.1) in training and in sampling, and W initialised
from a normal of std `init_std` = 1e-3 truncated at two standard deviations (TensorFlow's
`truncated_normal_initializer`), so that at L = 128 the initial perturbation of a hidden unit
has a std of about 6e-4 (the paper reads ||W|| as O(1e-3)). What differs from HP-GAN: it adds
W z to the encoder state of each of its 2 GRU layers, and our one-layer backbone has one, h_t;
and HP-GAN trains with a WGAN-GP critic, which the paper's comparison (and ours) drops.

`noise=normal init_std=null noise_size=null` is the ablation of earlier versions of this
platform: z ~ N(0, I) of size L and W with PyTorch's default initialisation, an initial
perturbation some 900x larger that reconstruction-only training then decays; checkpoints
written before these options load as that.

`capacity_block=true` (an ablation, SPEC 3.2) adds Mix-and-Match's h_t -> h_z block
(`stochmotion.conditioning.CapacityBlock`) after the sum: h_z = block(h_t + W z).
"""

import torch
from torch import Tensor, nn

from stochmotion.conditioning import CapacityBlock, Conditioning, ConditioningOutput, weight_norm

NOISES = ("uniform", "normal")


class AdditiveNoise(Conditioning):
    """h_z = h_t + W z (HP-GAN's noise by default; see the module docstring)."""

    kl_kind = "none"
    initial_weight_norm: Tensor  # ||W|| at initialisation, a buffer (saved in checkpoints)

    def __init__(
        self,
        hidden_size: int,
        pose_size: int,
        noise_size: int | None = 128,
        noise: str = "uniform",
        noise_scale: float = 0.1,
        init_std: float | None = 1e-3,
        capacity_block: bool = False,
    ):
        super().__init__(hidden_size, pose_size)
        if noise not in NOISES:
            raise ValueError(f"conditioning.noise={noise!r}; expected one of {NOISES}")
        if noise_scale <= 0 or (init_std is not None and init_std <= 0):
            raise ValueError(f"conditioning.noise_scale={noise_scale}, init_std={init_std}: expected positive values")
        self.noise_size = int(noise_size or hidden_size)
        self.noise, self.noise_scale = noise, float(noise_scale)
        self.noise_transform = nn.Linear(self.noise_size, hidden_size, bias=False)  # W
        if init_std is not None:
            nn.init.trunc_normal_(self.noise_transform.weight, std=init_std, a=-2 * init_std, b=2 * init_std)
        self.register_buffer("initial_weight_norm", self.noise_transform.weight.detach().norm().clone())
        self.block = CapacityBlock(hidden_size) if capacity_block else None

    @classmethod
    def upgrade_options(cls, options: dict, state_keys: set[str]) -> dict:
        """A checkpoint from before the `noise` option drew z ~ N(0, I) of size L (noise_size null)."""
        if "noise" in options or "initial_weight_norm" in state_keys:
            return options
        return {**options, "noise": "normal", "noise_size": options.get("noise_size"), "init_std": None}

    def _load_from_state_dict(self, state_dict, prefix, *args, **kwargs) -> None:
        # A checkpoint from before the buffer existed does not know W's initial norm: NaN says so.
        state_dict.setdefault(prefix + "initial_weight_norm", torch.tensor(float("nan")))
        super()._load_from_state_dict(state_dict, prefix, *args, **kwargs)

    def draw(self, shape: tuple[int, ...], like: Tensor) -> Tensor:
        """z of `shape` + (noise_size,), on `like`'s device and in its dtype."""
        size = (*shape, self.noise_size)
        if self.noise == "normal":
            return torch.randn(size, device=like.device, dtype=like.dtype)
        return (torch.rand(size, device=like.device, dtype=like.dtype) * 2 - 1) * self.noise_scale

    def _perturb(self, h: Tensor) -> Tensor:  # (..., L) -> (..., L)
        h_z = h + self.noise_transform(self.draw(h.shape[:-1], h))
        return h_z if self.block is None else self.block(h_z)

    def posterior(self, h_t: Tensor, h_future: Tensor | None) -> ConditioningOutput:
        return ConditioningOutput(self._perturb(h_t), h_t.new_zeros(h_t.shape[0]))

    def prior(self, h_t: Tensor, k: int, share_indices: bool = False, share_noise: bool = False) -> Tensor:
        return self._perturb(h_t.unsqueeze(1).expand(-1, k, -1))  # (B, K, L)

    def diagnostics(self) -> dict[str, Tensor]:
        return {"noise_weight_norm": self.noise_transform.weight.detach().norm()}

    def noise_weight_norms(self) -> dict[str, float]:
        """||W|| on z (now and at initialisation) against the identity map on h_t."""
        return {
            "noise": weight_norm(self.noise_transform.weight),
            "condition": float(self.hidden_size) ** 0.5,
            "noise_initial": float(self.initial_weight_norm),
        }
