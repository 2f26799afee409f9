"""Training callbacks, and a checkpoint writer, that Lightning does not provide."""

import math
import random

import lightning as L
import numpy as np
import torch
from lightning.pytorch.callbacks import Callback, ModelCheckpoint
from lightning.pytorch.plugins.io import TorchCheckpointIO

from stochmotion.files import atomic_path


class RNGState(Callback):
    """Makes the random streams of a run a function of (seed, epoch), so `resume=` restores them.

    At the first batch of every epoch the Python, NumPy and torch generators are
    re-seeded from (seed, epoch); a run resumed from last.ckpt (written at the
    end of an epoch) therefore draws the same teacher-forcing coins, index sets
    and noise as an uninterrupted run. The re-seeding waits for the first batch
    because Lightning builds the epoch's dataloader iterator, which draws from
    the torch generator, at a different point when it resumes.

    The generator states are also kept in every checkpoint and put back when
    training starts, which carries the streams across a resumption from a
    mid-epoch checkpoint (close to, not exactly, an uninterrupted run, since the
    epoch's data order restarts). Lightning itself restores the model, the
    optimiser and the loop counters, of which every schedule is a function
    (`stochmotion.schedules`).

    With several ranks the streams are seeded from (seed, epoch, rank), so the
    noise and the teacher-forcing coins differ between ranks (rank 0 draws what
    one process would), while the draws that all ranks of a step share (the
    conditioning's `shared_generator`: Mix-and-Match's index set) come from a
    generator seeded from (seed, global step) at every step.
    """

    def __init__(self, seed: int = 0):
        self.seed = seed
        self._pending: dict | None = None

    def stream_seed(self, epoch: int, rank: int = 0) -> int:
        """The seed of the Python, NumPy and torch streams of `rank` in `epoch`."""
        return (self.seed + 1_000_003 * epoch + 7_919 * rank) % 2**32

    def shared_seed(self, step: int) -> int:
        """The seed of the draws shared by every rank at training step `step`."""
        return (0x9E3779B97F4A7C15 * (self.seed + 1) + step) % 2**63

    def on_train_batch_start(self, trainer, pl_module, batch, batch_idx: int) -> None:
        if batch_idx == 0:
            L.seed_everything(self.stream_seed(trainer.current_epoch, trainer.global_rank), verbose=False)
        conditioning = getattr(pl_module, "conditioning", None)
        if trainer.world_size > 1 and conditioning is not None:
            generator = conditioning.shared_generator or torch.Generator(device=pl_module.device)
            conditioning.shared_generator = generator.manual_seed(self.shared_seed(trainer.global_step))

    def on_train_end(self, trainer, pl_module) -> None:
        if getattr(pl_module, "conditioning", None) is not None:
            pl_module.conditioning.shared_generator = None

    def state_dict(self) -> dict:
        # Tensors and plain Python values only, so checkpoints load with torch.load(weights_only=True).
        legacy_state = np.random.get_state()
        assert isinstance(legacy_state, tuple), "numpy's global generator is the legacy MT19937 (a tuple state)"
        kind, keys, position, has_gauss, gauss = legacy_state
        numpy_state = (kind, torch.from_numpy(keys.astype(np.int64)), position, has_gauss, gauss)
        state = {"python": random.getstate(), "numpy": numpy_state, "torch": torch.get_rng_state()}
        if torch.cuda.is_available():
            state["cuda"] = torch.cuda.get_rng_state_all()
        return state

    def load_state_dict(self, state_dict: dict) -> None:
        self._pending = state_dict

    def on_train_start(self, trainer, pl_module) -> None:
        if self._pending is None:
            return
        random.setstate(self._pending["python"])
        kind, keys, position, has_gauss, gauss = self._pending["numpy"]
        np.random.set_state((kind, keys.numpy().astype(np.uint32), position, has_gauss, gauss))
        torch.set_rng_state(self._pending["torch"])
        if "cuda" in self._pending and torch.cuda.is_available():
            torch.cuda.set_rng_state_all(self._pending["cuda"])
        self._pending = None


class NonFiniteError(FloatingPointError):
    """A NaN or inf in the training loss, the gradients or the validation losses."""


class FiniteGuard(Callback):
    """Stops a run at the first NaN or inf in the loss or the gradients, before it can do harm.

    The check runs after the backward pass and before gradient clipping and the
    optimiser step, so the weights never take a non-finite value; the
    validation losses and the weights are checked at the end of every
    validation, before any `ModelCheckpoint` (Lightning runs checkpoint
    callbacks last), so last.ckpt, best.ckpt and the periodic checkpoints are
    never written from a broken state and the last good one stays intact.
    The error names the global step (the `step` column of csv/metrics.csv) and
    that checkpoint. Under DDP the decision is shared, so every rank stops.
    """

    def __init__(self, check_gradients: bool = True):
        self.check_gradients = check_gradients
        self._loss: float | None = None  # the latest non-finite loss since the last optimiser step

    def on_before_backward(self, trainer, pl_module, loss: torch.Tensor) -> None:
        if not torch.isfinite(loss.detach()).all():
            self._loss = float(loss.detach().sum())

    def on_before_optimizer_step(self, trainer, pl_module, optimizer) -> None:
        problems = [] if self._loss is None else [f"the training loss is {self._loss}"]
        self._loss = None
        if self.check_gradients:
            grads = [p.grad for group in optimizer.param_groups for p in group["params"] if p.grad is not None]
            norm = float(torch.nn.utils.get_total_norm(grads)) if grads else 0.0
            if not math.isfinite(norm):
                problems.append(f"the gradient norm is {norm}")
        if trainer.strategy.reduce_boolean_decision(bool(problems), all=False):
            self._stop(
                trainer,
                " and ".join(problems) or "another process saw a non-finite loss or gradient",
                "stopped before the optimiser step, so the weights were not updated",
            )

    def on_validation_end(self, trainer, pl_module) -> None:
        if trainer.sanity_checking:
            return
        problems = [
            f"{name} is {float(value)}"
            for name, value in trainer.callback_metrics.items()
            if name.startswith("val/") and not math.isfinite(float(value))
        ]
        broken = [name for name, p in pl_module.named_parameters() if not torch.isfinite(p).all()]
        if broken:
            problems.append(f"the weights {', '.join(broken[:3])}{' ...' if len(broken) > 3 else ''} are not finite")
        if trainer.strategy.reduce_boolean_decision(bool(problems), all=False):
            self._stop(
                trainer,
                " and ".join(problems) or "another process saw a non-finite value",
                "stopped before this validation's checkpoints were written",
            )

    @staticmethod
    def _stop(trainer, problem: str, consequence: str) -> None:
        last = next(
            (
                c.last_model_path
                for c in trainer.checkpoint_callbacks
                if isinstance(c, ModelCheckpoint) and c.last_model_path
            ),
            None,
        )
        where = f"the last good checkpoint is {last}, left untouched" if last else "no checkpoint had been written yet"
        raise NonFiniteError(
            f"{problem} at global step {trainer.global_step} (epoch {trainer.current_epoch}); training "
            f"{consequence}; {where}. A smaller model.lr or trainer.gradient_clip_val may help."
        )


class AtomicCheckpointIO(TorchCheckpointIO):
    """Writes each checkpoint to a temporary file beside it, then renames it into place.

    A run killed while saving leaves the previous last.ckpt whole. (Lightning's
    own writer stages the file in the system temporary folder, and moving it
    from there to another file system is a copy that a kill can cut short.)
    Remote paths (`s3://...`) go to Lightning's writer.
    """

    def save_checkpoint(self, checkpoint: dict, path, storage_options=None) -> None:
        if "://" in str(path) or storage_options is not None:
            return super().save_checkpoint(checkpoint, path, storage_options)
        with atomic_path(path) as temporary, open(temporary, "wb") as stream:
            torch.save(checkpoint, stream)


class BestAndLastCheckpoint(ModelCheckpoint):
    """`ModelCheckpoint` whose last.ckpt follows every save point, not only the improvements.

    Lightning 2.x writes `save_last` checkpoints only at a step where it also wrote a top-k
    one, so once the monitored value stops improving last.ckpt stays at the best epoch: a
    resumed run would restart from there and an evaluation of last.ckpt would see an older
    model. This writes last.ckpt at every validation end (or training-epoch end, where
    checkpoints are saved then) that did not already write it.

    best.ckpt is chosen only among the states in which the model's conditioning scheme is in
    its final form (`Conditioning.in_final_form`: for Mix-and-Match, once its curriculum of
    variation has made the index sets fully random), so that evaluating a run's best
    checkpoint evaluates its scheme; a run that stops before then has no best.ckpt, and
    evaluation takes last.ckpt.

    Lightning has no public hook for either: this overrides `_save_topk_checkpoint` and calls
    four other private methods of ModelCheckpoint; tests/reliability/test_last_checkpoint.py
    pins their signatures and the behaviour built on them.
    """

    def _save_topk_checkpoint(self, trainer: L.Trainer, monitor_candidates: dict) -> None:
        conditioning = getattr(trainer.lightning_module, "conditioning", None)
        if conditioning is not None and not conditioning.in_final_form():
            return  # a best checkpoint is chosen among states of the scheme itself (its curriculum over)
        super()._save_topk_checkpoint(trainer, monitor_candidates)

    def _keep_last_current(self, trainer: L.Trainer) -> None:
        if self.save_last and not self._should_skip_saving_checkpoint(trainer):
            self._save_last_checkpoint(trainer, self._monitor_candidates(trainer))

    def on_validation_end(self, trainer: L.Trainer, pl_module: L.LightningModule) -> None:
        super().on_validation_end(trainer, pl_module)
        if not self._should_save_on_train_epoch_end(trainer):
            self._keep_last_current(trainer)

    def on_train_epoch_end(self, trainer: L.Trainer, pl_module: L.LightningModule) -> None:
        super().on_train_epoch_end(trainer, pl_module)
        if self._should_save_on_train_epoch_end(trainer):
            self._keep_last_current(trainer)
