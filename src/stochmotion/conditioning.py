"""The conditioning interface (SPEC 3.2): how the backbone's noise enters.

A conditioning scheme turns the past encoding h_t (and, in training, the future
encoding h_T) into the decoder's initial hidden state h_z, with a KL term;
per-step schemes also give the decoder an extra input at every step. The
backbone talks to every scheme through `Conditioning` only, so a new scheme is
one subclass in one file plus one YAML in conf/conditioning/.

Notation: B batch, K samples per condition, L hidden size, P pose size (J * 4).
"""

import functools
import operator
from typing import NamedTuple

import torch
from torch import Tensor, nn


class ConditioningOutput(NamedTuple):
    h_z: Tensor  # (B, L) decoder initial state
    kl: Tensor  # (B,) KL(q || N(0, I)) per sequence; exactly 0 for schemes without a posterior


def resample(a: Tensor, b: Tensor, indices: Tensor, complement: Tensor) -> Tensor:
    """Resample(a, b; I): the L-vector with a's values at I and b's values at I' (SPEC 3.2).

    a: (..., L) (its values at I are taken) or (..., n) (taken as they are);
    b: (..., L) (its values at I' are taken) or (..., L - n);
    indices (n,) or (..., n), complement (L - n,) or (..., L - n): sorted,
    disjoint, together 0..L-1; a 1-D set is shared by the whole batch.
    Returns (..., L). Differentiable with respect to a and b.
    """
    n, m = indices.shape[-1], complement.shape[-1]
    size = n + m
    batch = torch.broadcast_shapes(a.shape[:-1], b.shape[:-1])
    indices = indices.expand(*batch, n)
    complement = complement.expand(*batch, m)
    a = a.expand(*batch, a.shape[-1])
    b = b.expand(*batch, b.shape[-1])
    a_part = a.gather(-1, indices) if a.shape[-1] == size else a  # (..., n)
    b_part = b.gather(-1, complement) if b.shape[-1] == size else b  # (..., L - n)
    assert a_part.shape[-1] == n and b_part.shape[-1] == m, (a.shape, b.shape, n, m)
    positions = torch.cat([indices, complement], dim=-1)  # (..., L)
    values = torch.cat([a_part, b_part], dim=-1)  # (..., L)
    return values.new_zeros(values.shape).scatter(-1, positions, values)


def gaussian_kl(mu: Tensor, logvar: Tensor) -> Tensor:
    """KL(N(mu, sigma^2) || N(0, I)) summed over the last dim: (..., D) -> (...)."""
    return 0.5 * (mu.pow(2) + logvar.exp() - 1.0 - logvar).sum(-1)


def reparameterise(mu: Tensor, logvar: Tensor, eps: Tensor | None = None) -> Tensor:
    """z = mu + sigma * eps, eps ~ N(0, I) (drawn here unless given)."""
    return mu + (0.5 * logvar).exp() * (torch.randn_like(mu) if eps is None else eps)


def weight_norm(*weights: Tensor) -> float:
    """Frobenius norm of several weight blocks taken together."""
    return float(torch.sqrt(functools.reduce(operator.add, (w.detach().pow(2).sum() for w in weights))))


class ResBlock2(nn.Module):
    """Two-layer residual block L -> out: r = W_s v + W_2 relu(W_1 v) (Mix-and-Match's; SPEC 3.2)."""

    def __init__(self, in_size: int, out_size: int):
        super().__init__()
        self.skip = nn.Linear(in_size, out_size)
        self.hidden = nn.Linear(in_size, in_size)
        self.out = nn.Linear(in_size, out_size)

    def forward(self, v: Tensor) -> Tensor:  # (..., L) -> (..., out)
        return self.skip(v) + self.out(torch.relu(self.hidden(v)))

    def input_weights(self) -> list[Tensor]:
        """The weight blocks that read v directly, each (out, L): column i acts on v[i]."""
        return [self.skip.weight, self.hidden.weight]


class CapacityBlock(nn.Module):
    """Mix-and-Match's deterministic h -> h_z path, tanh(W_d ResBlock2(h) + b_d), as a block of its own.

    The capacity ablation of the schemes that have no such block (the deterministic GRU,
    Barsoum's; `capacity_block=true`), so that a difference from Mix-and-Match is not one of
    size: 4 L^2 + 4 L parameters, Mix-and-Match's sampling path less its noise map g.
    """

    def __init__(self, size: int):
        super().__init__()
        self.resblock = ResBlock2(size, size)
        self.decoder = nn.Sequential(nn.Linear(size, size), nn.Tanh())

    def forward(self, h: Tensor) -> Tensor:  # (..., L) -> (..., L)
        return self.decoder(self.resblock(h))


class Conditioning(nn.Module):
    """Base class of the conditioning schemes; the default hooks are the deterministic ones.

    Subclasses override `posterior` and `prior`, and per-step schemes also set
    `step_input_size` and override `step_input`. Hooks that a scheme does not
    need (`set_variation`, `schedule_state`) are no-ops here.
    """

    step_input_size: int = 0  # width of the extra decoder input per step
    # Whether `prior` draws an index set per sample (Mix-and-Match); then it honours its
    # share_indices / share_noise options, and evaluation splits diversity into the part of the
    # noise and the part of the index sets (SPEC 5).
    samples_index_sets: bool = False
    encodes_future: bool = False  # whether `posterior` reads h_future, the future encoder's output
    # What the KL term is (SPEC 5, Table 1): "latent", of one latent per sequence (comparable across
    # such schemes); "per_step", a sum over the decoder's steps of per-step latents (not comparable
    # with one latent's); "none", no posterior at all (KL and Tr KL are N/A, not 0).
    kl_kind: str = "none"
    # Under DDP the generator of the draws that every rank of a training step shares (Mix-and-Match's
    # index set: one mini-batch, one I), set by `stochmotion.training.callbacks.RNGState`; None: the global stream.
    shared_generator: torch.Generator | None = None

    def __init__(self, hidden_size: int, pose_size: int):
        super().__init__()
        self.hidden_size = hidden_size
        self.pose_size = pose_size

    @classmethod
    def upgrade_options(cls, options: dict, state_keys: set[str]) -> dict:
        """The options under which a checkpoint written by an older version of the scheme loads as it was.

        options: the scheme's config saved in the checkpoint; state_keys: the keys of the
        scheme's own state dict in it (e.g. "latent_map.0.weight"; `model.scheme_keys`).
        Default: unchanged.
        """
        return options

    def posterior(self, h_t: Tensor, h_future: Tensor | None) -> ConditioningOutput:
        """Training / ELBO path: (B, L), (B, L) -> h_z (B, L), kl (B,).

        h_future is None for a scheme whose `encodes_future` is False.
        """
        return ConditioningOutput(h_t, h_t.new_zeros(h_t.shape[0]))

    def prior(self, h_t: Tensor, k: int, share_indices: bool = False, share_noise: bool = False) -> Tensor:
        """Sampling path: (B, L) -> h_z (B, K, L), K independent draws per condition.

        share_indices: one index set per condition, so that only the noise varies across its K
        samples; share_noise: one noise draw per condition, so that only the index set varies.
        Both are for schemes with `samples_index_sets`; the others draw no index set and ignore them.
        """
        return h_t.unsqueeze(1).expand(-1, k, -1)

    def step_noise(self, steps: int, n: int, like: Tensor) -> Tensor | None:
        """The standard-normal draws of a whole decoding, (steps, N, step_input_size), or None.

        Drawn before decoding starts, so that the decoder's steps hold no random draw (the
        compiled and the eager decoder then take the same draws; `MotionNetwork.decode`).
        """
        if not self.step_input_size:
            return None
        return torch.randn(steps, n, self.step_input_size, device=like.device, dtype=like.dtype)

    def step_input(
        self, prev_pose: Tensor, next_pose: Tensor | None, noise: Tensor | None = None
    ) -> tuple[Tensor, Tensor]:
        """Extra decoder input at one step: (N, P), (N, P) or None, (N, D) -> (N, step_input_size), kl (N,).

        next_pose is the ground truth in training (posterior) and None when sampling;
        noise is this step's slice of `step_noise`.
        """
        n = prev_pose.shape[0]
        return prev_pose.new_zeros(n, self.step_input_size), prev_pose.new_zeros(n)

    def set_variation(self, fraction: float) -> None:
        """Curriculum of variation, as the fraction c / n in [0, 1] (SPEC 3.2)."""

    def schedule_state(self) -> dict[str, float]:
        """Scheme-specific schedule values to log (e.g. the curriculum's c)."""
        return {}

    def in_final_form(self) -> bool:
        """Whether the scheme is now the method it names, its curriculum over (Mix-and-Match: c = n).

        The best checkpoint is chosen only among such states, so that a run's best.ckpt is a
        model of its scheme (stochmotion.training.callbacks.BestAndLastCheckpoint).
        """
        return True

    def noise_weight_norms(self) -> dict[str, float]:
        """Norms of the weights acting on z ('noise') and on the condition ('condition') (SPEC 5)."""
        return {"noise": 0.0, "condition": float(self.hidden_size) ** 0.5}

    def gate_open(self) -> float | None:
        """The fraction of the units of the scheme's noise map g that a prior z switches on
        (`MixAndMatch.gate_open`); None for a scheme without g."""
        return None

    def posterior_modules(self) -> list[nn.Module]:
        """The scheme's modules that only the posterior (training, the ELBO) runs: not counted among
        the parameters used at sampling (Table 1's parameter count)."""
        return []

    def diagnostics(self) -> dict[str, Tensor]:
        """Values to log at every training step, as tensors on the model's device (no host
        synchronisation; e.g. Barsoum's ||W||). Default: none."""
        return {}
