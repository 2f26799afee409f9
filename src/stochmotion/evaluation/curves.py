"""Diversity and quality over training (Fig. 5-6): `RUN_DIR/curves.csv`.

Two ways to fill the same file, one row per training step:

- during training, the `TrainingCurves` callback (conf/callbacks/training_curves.yaml;
  `python train.py 'callbacks=[default,training_curves]'`) measures the model every
  N training steps, the interval of the periodic checkpoints, so that every row matches a
  saved `checkpoints/periodic/stepNNNNNNN.ckpt`;
- afterwards, from those saved checkpoints,

      python -m stochmotion.evaluation.curves RUN_DIR [RUN_DIR ...] [--quality]

  which adds the rows the callback did not write and, with `--quality`, the Quality of
  every checkpoint (training a real-vs-generated classifier per checkpoint is too slow to
  do inside the training loop).

Columns: `step`, `checkpoint` (the periodic checkpoint of that step, or empty when the row
was measured in memory before one existed, e.g. step 0), `latent_diversity_mean` and
`latent_diversity_std` (SPEC 5, Fig. 5: mean pairwise distance of the decoder's initial
states h_z over K samples, mean and std over the N conditions), `diversity` (SPEC 5, in the
model's output space, of the K futures decoded from those same h_z), `gate_open` (the fraction
of g's units that a prior z switches on, `MixAndMatch.gate_open`: Mix-and-Match and Yan with
position placement; "N/A" for the schemes without g; empty where not measured, as in the rows
of a file written before the column existed, which the offline command fills), `quality`
(1 - held-out accuracy of a real-vs-generated classifier, empty until computed), `n_conditions`,
`k`, `source` ("callback" or "checkpoint").

The conditions are N windows evenly spread over the validation split (the test split stays
untouched during training), the same at every step; sampling uses a fixed seed inside a forked
random state, so consecutive rows differ only by the weights and training's own random
streams are not disturbed (an exact `resume=` stays exact).
"""

from __future__ import annotations

import argparse
import csv
import logging
import re
import sys
from pathlib import Path
from typing import cast

import lightning as L
import torch
from lightning.pytorch.callbacks import Callback

from stochmotion import metrics as M
from stochmotion.data.datamodule import spread_indices
from stochmotion.evaluation.predictors import load_model
from stochmotion.evaluators.inputs import evaluator_input
from stochmotion.evaluators.quality import QualityClassifierConfig, train_quality_classifier
from stochmotion.files import atomic_path
from stochmotion.model import Backbone
from stochmotion.network import MotionNetwork
from stochmotion.training.resume import load_run_config
from stochmotion.training.rundir import CURVES_FILE

log = logging.getLogger(__name__)

COLUMNS = (
    "step",
    "checkpoint",
    "latent_diversity_mean",
    "latent_diversity_std",
    "diversity",
    "gate_open",
    "quality",
    "n_conditions",
    "k",
    "source",
)
_STEP = re.compile(r"step(\d+)")
NO_GATE = "N/A"  # curves.csv's gate_open for a scheme without g


# ------------------------------------------------------------------------------ measuring


def validation_conditions(datamodule, n_conditions: int) -> tuple[torch.Tensor, torch.Tensor]:
    """N validation windows evenly spread over the split: observed (N, t, J, 4), future (N, T, J, 4)."""
    datamodule.setup("fit")
    dataset = datamodule.val_set
    n = min(n_conditions, len(dataset))
    picks = spread_indices(len(dataset), n).tolist()
    items = [dataset[i] for i in picks]
    return torch.stack([x["observed"] for x in items]), torch.stack([x["future"] for x in items])


@torch.no_grad()
def curve_point(network: MotionNetwork, observed: torch.Tensor, steps: int, k: int, seed: int = 0) -> dict:
    """Latent diversity and diversity of `network` on `observed` (N, t, J, 4).

    The K futures are decoded from the very h_z the latent diversity is measured on.
    Training mode and the global random state are restored afterwards.
    """
    device = next(network.parameters()).device
    observed = observed.to(device)
    n = observed.shape[0]
    was_training = network.training
    forked = [device.index or 0] if device.type == "cuda" else []
    with torch.random.fork_rng(devices=forked):
        torch.manual_seed(seed)
        network.eval()
        try:
            h_z = network.initial_states(observed, k)  # (N, K, L)
            last = observed[:, -1:].expand(n, k, *observed.shape[2:]).flatten(0, 1)  # (N K, J, 4)
            poses, _ = network.decode(h_z.flatten(0, 1), last, steps)  # (N K, T, J, 4)
        finally:
            network.train(was_training)
    latent = M.LatentDiversity()
    latent.update(h_z.double().cpu())
    summary = latent.compute()
    diversity = M.Diversity()
    diversity.update(poses.view(n, k, *poses.shape[1:]).double().cpu())
    return {
        "latent_diversity_mean": float(summary["mean"]),
        "latent_diversity_std": float(summary["std"]),
        "diversity": float(diversity.compute()),
        "gate_open": gate_open(network),
        "n_conditions": n,
        "k": k,
    }


def gate_open(network: MotionNetwork) -> float | str:
    """The scheme's `gate_open` (fraction of g's units open under the prior), or "N/A" where it
    has no g: an empty cell is one not measured."""
    value = network.conditioning.gate_open()
    return NO_GATE if value is None else value


def checkpoint_quality(
    network: MotionNetwork, observed: torch.Tensor, future: torch.Tensor, epochs: int, inputs, seed: int = 0
) -> float:
    """Quality (SPEC 5) of one checkpoint: one generated future per condition against the true ones.

    `inputs`: the data's `EvaluatorInput`, through which the classifier reads both classes.
    """
    with torch.random.fork_rng(devices=[]):
        torch.manual_seed(seed)
        generated = network.sample(observed, 1, future.shape[1]).quaternions[:, 0].float()  # (N, T, J, 4)
    config = QualityClassifierConfig(n_per_class=len(future), epochs=epochs)
    _, metadata = train_quality_classifier(
        future.float(), generated, seed=seed, config=config, progress=False, inputs=inputs
    )
    return float(metadata["quality"])


# ------------------------------------------------------------------------------ the file


def read_curves(path: Path) -> dict[int, dict]:
    """Rows of a curves.csv by step (empty if the file does not exist)."""
    if not path.is_file():
        return {}
    with open(path, newline="") as stream:
        return {int(row["step"]): row for row in csv.DictReader(stream)}


def write_curves(path: Path, rows: dict[int, dict]) -> None:
    """All rows sorted by step, written to a temporary file and renamed into place (`atomic_path`)."""
    with atomic_path(path) as temporary, open(temporary, "w", newline="") as stream:
        writer = csv.DictWriter(stream, fieldnames=COLUMNS, extrasaction="ignore")
        writer.writeheader()
        for step in sorted(rows):
            writer.writerow({key: rows[step].get(key, "") for key in COLUMNS})


def checkpoint_step(path: Path) -> int | None:
    match = _STEP.search(path.stem)
    return int(match.group(1)) if match else None


# ------------------------------------------------------------------------------ callback


class TrainingCurves(Callback):
    """Appends a curve point (see the module docstring) every `every_n_train_steps` steps.

    Args:
        path: the CSV file, normally RUN_DIR/curves.csv.
        every_n_train_steps: the interval; set it to the periodic checkpoints' one.
        n_conditions, k: validation conditions and samples per condition (SPEC 5: 50 and 50).
        seed: of the sampling noise, the same at every step.
        at_start: also measure the untrained model at step 0.
    """

    def __init__(
        self,
        path: str,
        every_n_train_steps: int = 100,
        n_conditions: int = 50,
        k: int = 50,
        seed: int = 0,
        at_start: bool = True,
    ):
        if every_n_train_steps < 1 or n_conditions < 1 or k < 2:
            raise ValueError("training_curves: every_n_train_steps >= 1, n_conditions >= 1 and k >= 2 are needed")
        self.path = Path(path)
        self.every, self.n_conditions, self.k, self.seed = every_n_train_steps, n_conditions, k, seed
        self.at_start = at_start
        self._observed: torch.Tensor | None = None
        self._steps = 0

    def setup(self, trainer: L.Trainer, pl_module: L.LightningModule, stage: str) -> None:
        if stage == "fit" and trainer.is_global_zero:
            # Lightning's data connector sets trainer.datamodule at run time; Trainer does not declare it.
            datamodule = trainer.datamodule  # type: ignore[attr-defined]
            self._observed, future = validation_conditions(datamodule, self.n_conditions)
            self._steps = future.shape[1]

    def on_train_start(self, trainer: L.Trainer, pl_module: L.LightningModule) -> None:
        if self.at_start and trainer.global_step == 0:
            self._record(trainer, pl_module)

    def on_train_batch_end(
        self, trainer: L.Trainer, pl_module: L.LightningModule, outputs, batch, batch_idx: int
    ) -> None:
        if trainer.global_step > 0 and trainer.global_step % self.every == 0:
            self._record(trainer, pl_module)

    def _record(self, trainer: L.Trainer, pl_module: L.LightningModule) -> None:
        if not trainer.is_global_zero or self._observed is None:
            return
        step = trainer.global_step
        rows = read_curves(self.path)
        if step in rows:  # e.g. the step of a resumption, already measured
            return
        point = curve_point(cast(Backbone, pl_module).network, self._observed, self._steps, self.k, self.seed)
        checkpoint = self.path.parent / "checkpoints" / "periodic" / f"step{step:07d}.ckpt"
        rows[step] = {"step": step, "checkpoint": str(checkpoint) if step else "", "source": "callback", **point}
        self.path.parent.mkdir(parents=True, exist_ok=True)
        write_curves(self.path, rows)


# ------------------------------------------------------------------------------ offline


def curves_from_checkpoints(
    run_dir: Path,
    n_conditions: int = 50,
    k: int = 50,
    quality: bool = False,
    quality_n: int = 500,
    quality_epochs: int = 5,
    overwrite: bool = False,
    seed: int = 0,
) -> Path:
    """Fill RUN_DIR/curves.csv from the run's periodic checkpoints; returns the file's path.

    Rows already there are kept (their latent diversity and diversity are not recomputed unless
    `overwrite`), and a row without a `gate_open` (e.g. of a file from before the column) gets
    it; with `quality`, every checkpoint row without a Quality gets one, measured on
    `quality_n` validation windows (one generated future each against the true ones).
    """
    from hydra.utils import instantiate

    run_dir = Path(run_dir).resolve()
    checkpoints = sorted((run_dir / "checkpoints" / "periodic").glob("*.ckpt"), key=lambda p: checkpoint_step(p) or -1)
    if not checkpoints:
        raise FileNotFoundError(f"{run_dir}: no checkpoints/periodic/*.ckpt to measure (is it a training run?)")
    cfg = load_run_config(run_dir)
    datamodule = instantiate(cfg.data, _convert_="all")
    observed, future = validation_conditions(datamodule, n_conditions)
    if quality:
        quality_observed, quality_future = validation_conditions(datamodule, quality_n)
        inputs = evaluator_input(datamodule)
    path = run_dir / CURVES_FILE
    rows = read_curves(path)
    for checkpoint in checkpoints:
        step = checkpoint_step(checkpoint)
        if step is None:  # rows are keyed and sorted by step
            log.warning("%s: no step<N> in its name; skipped", checkpoint)
            continue
        row = rows.get(step, {})
        todo_point = overwrite or not row.get("diversity")
        todo_quality = quality and (overwrite or not row.get("quality"))
        todo_gate = not row.get("gate_open")  # "N/A": measured, the scheme has no g
        if not (todo_point or todo_quality or todo_gate):
            continue
        network = load_model(checkpoint).network
        if todo_point:
            row.update(curve_point(network, observed, future.shape[1], k, seed), source="checkpoint")
        elif todo_gate:
            row["gate_open"] = gate_open(network)
        if todo_quality:
            row["quality"] = checkpoint_quality(network, quality_observed, quality_future, quality_epochs, inputs, seed)
        row.update(step=step, checkpoint=str(checkpoint))
        rows[step] = row
        write_curves(path, rows)  # after every checkpoint, so an interruption keeps what was done
        log.info("%s: step %d %s", run_dir.name, step, {k: row.get(k) for k in ("diversity", "gate_open", "quality")})
    return path


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(
        prog="python -m stochmotion.evaluation.curves", description=__doc__.split("\n\n")[0]
    )
    parser.add_argument("runs", nargs="+", help="training run directories")
    parser.add_argument("--n-conditions", type=int, default=50)
    parser.add_argument("--k", type=int, default=50)
    parser.add_argument(
        "--quality", action="store_true", help="also train a real-vs-generated classifier per checkpoint"
    )
    parser.add_argument("--quality-n", type=int, default=500, help="real and generated motions per checkpoint")
    parser.add_argument("--quality-epochs", type=int, default=5)
    parser.add_argument("--overwrite", action="store_true", help="recompute rows that are already there")
    args = parser.parse_args(argv)
    logging.basicConfig(level=logging.INFO, format="%(message)s")
    failed = 0
    for run in args.runs:
        try:
            path = curves_from_checkpoints(
                Path(run), args.n_conditions, args.k, args.quality, args.quality_n, args.quality_epochs, args.overwrite
            )
            print(path)
        except (FileNotFoundError, ValueError) as error:
            print(f"error: {run}: {error}", file=sys.stderr)
            failed += 1
    return 1 if failed else 0


if __name__ == "__main__":
    sys.exit(main())
