"""The shared backbone's training (SPEC 3.1): one LightningModule around `MotionNetwork`.

The network (`stochmotion.network`) computes; this module trains it. Loss:
L = L_rot + L_skl + lambda * KL, minimised as errors, with L_rot and L_skl the network's
losses averaged over the batch (`MotionNetwork.losses`, `reconstruction`). lambda follows a
logistic curve, teacher forcing a linear decay per epoch, and the curriculum of variation a
linear ramp in steps (`stochmotion.schedules`).

Checkpoints hold the network's state under "network."; checkpoints written before the
network was a submodule hold it at the top level and are moved into that layout when they
load, to sample or to resume training (`network_layout`).
"""

import inspect
from collections.abc import Mapping
from pathlib import Path
from typing import Any, cast

import hydra
import lightning as L
import torch
from omegaconf import DictConfig, OmegaConf
from torch import Tensor

from stochmotion.conditioning import Conditioning
from stochmotion.network import MotionNetwork, Samples
from stochmotion.schedules import Curriculum, KLAnnealing, TeacherForcing
from stochmotion.skeleton import Skeleton

NETWORK = "network."  # the prefix of the network's keys in a checkpoint's state dict
# The network's options and their defaults (skeleton, n_predicted, hidden_size, rot_weight,
# skl_weight, constants, hold_constant, compile, decode_chunk): Backbone passes them through.
NETWORK_OPTIONS = {
    name: parameter.default
    for name, parameter in inspect.signature(MotionNetwork.__init__).parameters.items()
    if parameter.default is not inspect.Parameter.empty
}


def _plain(config: Mapping | None) -> dict:
    if isinstance(config, DictConfig):
        return cast(dict, OmegaConf.to_container(config, resolve=True))
    return dict(config or {})


def network_layout(state_dict: Mapping[str, Any]) -> dict[str, Any]:
    """A checkpoint's state dict with the network's keys under "network.".

    Every key of a checkpoint written before the network was a submodule was the network's
    ("past_encoder.weight_ih_l0", "conditioning.latent_map.0.weight", ...); the parameters keep
    their order, so the optimizer state saved with them still matches.
    """
    if any(key.startswith(NETWORK) for key in state_dict):
        return dict(state_dict)
    return {NETWORK + key: value for key, value in state_dict.items()}


def scheme_keys(state_dict: Mapping[str, Any]) -> set[str]:
    """The keys of the scheme's own state dict in a checkpoint's, of either layout (`network_layout`):
    what `Conditioning.upgrade_options` reads."""
    prefix = NETWORK + "conditioning."
    return {key.removeprefix(prefix) for key in network_layout(state_dict) if key.startswith(prefix)}


class Backbone(L.LightningModule):
    """`MotionNetwork` trained with teacher forcing, KL annealing and a curriculum (SPEC 3.1).

    Args (the hyper-parameters of conf/model/backbone.yaml, saved in every checkpoint):
        lr: Adam learning rate.
        teacher_forcing_epochs: epochs over which P_tf falls from 1 to 0.
        kl_annealing: `KLAnnealing` options (steepness, midpoint in steps).
        curriculum: `Curriculum` options (start_step, end_step).
        the others: the network's (`MotionNetwork`): conditioning (the scheme's config),
            skeleton, n_predicted, hidden_size, rot_weight, skl_weight, constants (of the
            training data; train.py fills them in from the data module), hold_constant
            (checkpoints written before this option have no `constants` and hold nothing),
            compile (the exact fast path) and decode_chunk.
    """

    def __init__(
        self,
        conditioning: Mapping,
        lr: float = 1e-3,
        teacher_forcing_epochs: int = 10,
        kl_annealing: Mapping | None = None,
        curriculum: Mapping | None = None,
        **network: Any,
    ):
        unknown = sorted(set(network) - set(NETWORK_OPTIONS))
        if unknown:
            raise TypeError(f"Backbone got unknown options {unknown}; the network's are {sorted(NETWORK_OPTIONS)}")
        conditioning, kl_annealing, curriculum = map(_plain, (conditioning, kl_annealing, curriculum))
        network = {**NETWORK_OPTIONS, **network}
        network["constants"] = _plain(network["constants"]) or None
        super().__init__()
        # Every option, the network's defaults included, is saved in the checkpoint.
        self.save_hyperparameters(
            {
                "conditioning": conditioning,
                "lr": lr,
                "teacher_forcing_epochs": teacher_forcing_epochs,
                "kl_annealing": kl_annealing,
                "curriculum": curriculum,
                **network,
            }
        )
        self.network = MotionNetwork(conditioning, **network)
        self.teacher_forcing = TeacherForcing(teacher_forcing_epochs)
        self.kl_annealing = KLAnnealing(**kl_annealing)
        self.curriculum = Curriculum(**curriculum)

    # ------------------------------------------------------------- the network's use
    # What a user of a trained model calls (docs/training.md); the rest is `network`'s.
    @property
    def conditioning(self) -> Conditioning:
        return self.network.conditioning

    @property
    def skeleton(self) -> Skeleton:
        return self.network.skeleton

    @property
    def n_joints(self) -> int:
        return self.network.n_joints

    def forward(self, observed: Tensor, future: Tensor, p_tf: float = 0.0) -> tuple[Tensor, Tensor]:
        """`MotionNetwork.forward`: the posterior reconstruction (B, T, J, 4) and KL (B,)."""
        return self.network(observed, future, p_tf)

    def sample(self, observed: Tensor, k: int, steps: int | None = None, **prior_options) -> Samples:
        """`MotionNetwork.sample`: K futures per condition, (B, t, J, 4) -> Samples (B, K, T, J, 4|3)."""
        return self.network.sample(observed, k, steps, **prior_options)

    def initial_states(self, observed: Tensor, k: int, **prior_options) -> Tensor:
        """`MotionNetwork.initial_states`: h_z of K prior samples, (B, t, J, 4) -> (B, K, L)."""
        return self.network.initial_states(observed, k, **prior_options)

    def noise_weight_norms(self) -> dict[str, float]:
        """`MotionNetwork.noise_weight_norms` (SPEC 5)."""
        return self.network.noise_weight_norms()

    # ---------------------------------------------------------------- checkpoints
    @classmethod
    def load(cls, checkpoint: str | Path, map_location: str | torch.device = "cpu") -> "Backbone":
        """`load_from_checkpoint`, with the scheme's options upgraded for a checkpoint of an older
        version (e.g. Mix-and-Match before `placement`: it loads with placement=rank and samples as
        it did), of either state-dict layout (`network_layout`)."""
        state = torch.load(checkpoint, map_location="cpu", weights_only=True, mmap=True)
        options = dict(state.get("hyper_parameters", {}).get("conditioning") or {})
        scheme: type[Conditioning] = Conditioning
        if "_target_" in options:
            scheme = hydra.utils.get_class(options["_target_"])
        upgraded = scheme.upgrade_options(options, scheme_keys(state.get("state_dict", {})))
        extra: dict[str, Any] = {"conditioning": upgraded} if upgraded != options else {}
        return cls.load_from_checkpoint(checkpoint, map_location=map_location, **extra)

    def on_load_checkpoint(self, checkpoint: dict) -> None:
        """Move the state dict into today's layout (`network_layout`; Lightning loads it after this
        hook, from `load_from_checkpoint` and when resuming), and refuse, in one line naming the
        options, a checkpoint that needs options this model lacks."""
        if "state_dict" in checkpoint:
            checkpoint["state_dict"] = network_layout(checkpoint["state_dict"])
        options = dict(self.hparams["conditioning"])
        upgraded = type(self.conditioning).upgrade_options(options, scheme_keys(checkpoint.get("state_dict", {})))
        if upgraded != options:
            needed = " ".join(f"conditioning.{k}={v}" for k, v in upgraded.items() if options.get(k) != v)
            raise ValueError(
                f"the checkpoint was written by an older version of {options.get('_target_')}; load it with {needed}"
            )

    # ---------------------------------------------------------------- training
    def training_step(self, batch: dict[str, Tensor], batch_idx: int) -> Tensor:
        p_tf = self.teacher_forcing(self.current_epoch)
        kl_weight = self.kl_annealing(self.global_step)
        self.conditioning.set_variation(self.curriculum(self.global_step))
        predicted, kl = self.network(batch["observed"], batch["future"], p_tf)
        terms = self.network.losses(predicted, batch["future"], kl)
        loss = self.network.reconstruction(terms) + kl_weight * terms["kl"]
        size = len(batch["observed"])
        self.log("train/loss", loss, on_step=True, on_epoch=True, prog_bar=True, batch_size=size)
        self.log_dict(
            {f"train/{k}": v for k, v in terms.items()},
            on_step=True,
            on_epoch=True,
            batch_size=size,
        )
        schedules = {"p_tf": p_tf, "kl_weight": kl_weight, **self.conditioning.schedule_state()}
        self.log_dict({f"schedule/{k}": float(v) for k, v in schedules.items()}, on_step=True, on_epoch=False)
        diagnostics = self.conditioning.diagnostics()  # e.g. Barsoum's ||W|| over training
        if diagnostics:
            self.log_dict({f"diagnostics/{k}": v for k, v in diagnostics.items()}, on_step=True, on_epoch=False)
        return loss

    def validation_step(self, batch: dict[str, Tensor], batch_idx: int) -> None:
        """Posterior reconstruction, fully autoregressive; val/elbo = rot + skl + KL (lambda = 1)."""
        predicted, kl = self.network(batch["observed"], batch["future"], p_tf=0.0)
        terms = self.network.losses(predicted, batch["future"], kl)
        options: dict[str, Any] = dict(on_epoch=True, batch_size=len(batch["observed"]), sync_dist=True)
        self.log_dict({f"val/{k}": v for k, v in terms.items()}, **options)
        self.log("val/elbo", self.network.reconstruction(terms) + terms["kl"], prog_bar=True, **options)

    def on_before_optimizer_step(self, optimizer: torch.optim.Optimizer) -> None:
        """Log the gradient norm before clipping."""
        grads = [p.grad for p in self.parameters() if p.grad is not None]
        self.log("train/grad_norm", torch.nn.utils.get_total_norm(grads), on_step=True, on_epoch=False)

    def configure_optimizers(self) -> torch.optim.Optimizer:
        return torch.optim.Adam(self.parameters(), lr=self.hparams["lr"])
