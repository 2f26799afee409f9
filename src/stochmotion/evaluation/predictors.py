"""What evaluation samples from (SPEC 4, 5): a trained network or an untrained baseline, behind one interface.

A `Predictor` gives K futures per condition and, where the method has them, the decoder's
initial states, the ELBO's terms, the noise-weight norms and the parameter counts; a trained
run's predictor is its `MotionNetwork` used as it is (`TrainedPredictor`), loaded from the
run's checkpoint (`load_run`).
"""

from __future__ import annotations

import json
from pathlib import Path
from typing import cast

import torch
from hydra.utils import instantiate
from omegaconf import OmegaConf
from tqdm.auto import tqdm

from stochmotion.data.datamodule import MotionDataModule
from stochmotion.model import Backbone
from stochmotion.network import MotionNetwork
from stochmotion.training.resume import load_run_config, method_name
from stochmotion.training.rundir import CONFIG_FILE, METRICS_FILE

CHECKPOINT_CHOICES = ("last", "best")
SPACES = ("quaternions", "positions")  # what a predictor samples in (`Predictor.space`)


class Predictor:
    """What evaluation needs of a method; optional abilities return None when absent."""

    name: str = "method"
    samples_index_sets: bool = False
    kl_kind: str = "none"  # what its KL is (`stochmotion.conditioning.Conditioning.kl_kind`)
    #: what `sample` reads and gives: "quaternions" (B, t, J, 4) -> (B, K, T, J, 4), or, for an
    #: untrained baseline under the position protocol, "positions" (B, t, 16, 3) -> (B, K, T, 16, 3)
    space: str = "quaternions"

    def sample(self, observed: torch.Tensor, k: int, steps: int, **options) -> torch.Tensor:
        """(B, t, J, 4) -> (B, K, T, J, 4) unit quaternions (in `space`)."""
        raise NotImplementedError

    def initial_states(self, observed: torch.Tensor, k: int) -> torch.Tensor | None:
        return None

    def elbo_terms(self, observed: torch.Tensor, future: torch.Tensor) -> tuple[torch.Tensor, torch.Tensor] | None:
        """Reconstruction (B,) and KL (B,) of the posterior path, or None."""
        return None

    def noise_weight_norms(self) -> dict | None:
        return None

    def parameter_counts(self) -> dict | None:
        return None


class BaselinePredictor(Predictor):
    """An untrained baseline with `sample(observed, k, n_predicted)` (e.g. zero velocity), in `space`."""

    def __init__(self, baseline, space: str = "quaternions"):
        if space not in SPACES:
            raise ValueError(f"space={space!r}; expected one of {SPACES}")
        self.baseline = baseline
        self.name = baseline.name
        self.space = space

    def sample(self, observed, k, steps, **options):
        return self.baseline.sample(observed, k, steps)


class TrainedPredictor(Predictor):
    """A trained `MotionNetwork`, in eval mode."""

    checkpoint: Path | None = None  # the file it was loaded from, where known (`load_run`)

    def __init__(self, network: MotionNetwork, name: str):
        self.network = network.eval()
        self.name = name
        self.samples_index_sets = network.conditioning.samples_index_sets
        self.kl_kind = network.conditioning.kl_kind
        self.step_latent_size = network.conditioning.step_input_size  # per-step schemes' latent size

    def sample(self, observed, k, steps, **options):
        return self.network.sample(observed, k, steps, **options).quaternions

    def initial_states(self, observed, k):
        return self.network.initial_states(observed, k)

    @torch.no_grad()
    def elbo_terms(self, observed, future):
        return self.network.elbo_terms(observed, future)

    def noise_weight_norms(self):
        return self.network.noise_weight_norms()

    def parameter_counts(self):
        return self.network.parameter_counts()


def sample_in_chunks(
    predictor: Predictor, observed: torch.Tensor, k: int, steps: int, chunk: int, desc: str, **options
) -> torch.Tensor:
    """Batched sampling over conditions (all K samples of a condition at once), with a progress bar."""
    parts = []
    for start in tqdm(range(0, len(observed), chunk), desc=desc, unit="batch", leave=False):
        parts.append(predictor.sample(observed[start : start + chunk], k, steps, **options).float())
    return torch.cat(parts)


# ----------------------------------------------------------------------------- trained runs


def load_model(checkpoint: Path) -> Backbone:
    """A trained Backbone from a checkpoint, with a clear error for a truncated or foreign file."""
    try:
        return Backbone.load(checkpoint, map_location="cpu").eval()
    except Exception as error:  # torch and Lightning raise many kinds for a bad file
        raise ValueError(
            f"{checkpoint}: not a readable checkpoint of a stochmotion model ({type(error).__name__}: {error})"
        ) from error


def load_run(
    run_dir: Path, checkpoint: str | None, data_source: str | None, choice: str = "last"
) -> tuple[TrainedPredictor, MotionDataModule, dict, list[Path]]:
    """(predictor, datamodule, the run's metrics.json, the checkpoints for Quality) of a training run.

    The evaluated checkpoint: `checkpoint` when given, else by `choice`: "last", the model at the
    end of training (the paper's "at convergence", the default), or "best", the lowest val/elbo.
    Every metric of the evaluation comes from that one checkpoint, looked for in the run directory
    first (a run copied or moved elsewhere evaluates its own file), then where metrics.json says.
    """
    if not (run_dir / CONFIG_FILE).is_file():
        raise ValueError(f"run_dir={run_dir} is not a training run: it has no {CONFIG_FILE} (train.py writes one)")
    if not checkpoint and choice not in CHECKPOINT_CHOICES:
        raise ValueError(f"checkpoint_choice={choice!r}; expected one of {CHECKPOINT_CHOICES} (or checkpoint=PATH)")
    run_cfg = load_run_config(run_dir)
    run_metrics = json.loads((run_dir / METRICS_FILE).read_text()) if (run_dir / METRICS_FILE).is_file() else {}
    candidates = (
        [checkpoint]
        if checkpoint
        else [run_dir / "checkpoints" / f"{choice}.ckpt", run_metrics.get(f"{choice}_checkpoint")]
    )
    chosen = next((Path(c) for c in candidates if c and Path(c).is_file()), None)
    if chosen is None:
        other = "best" if choice == "last" else "last"
        raise ValueError(
            f"run_dir={run_dir} has no {'such' if checkpoint else choice} checkpoint (looked for "
            f"{', '.join(str(c) for c in candidates if c)}); "
            + ("check the path" if checkpoint else f"checkpoint_choice={other} evaluates the other one")
        )
    predictor = TrainedPredictor(load_model(chosen).network, method_name(run_cfg))
    predictor.checkpoint = chosen
    data = cast(dict, OmegaConf.to_container(run_cfg.data, resolve=True))
    if data_source:
        data["source"] = data_source
    datamodule = instantiate(data, _convert_="all")
    periodic = sorted((run_dir / "checkpoints" / "periodic").glob("*.ckpt"))
    return predictor, datamodule, run_metrics, periodic + [chosen]
