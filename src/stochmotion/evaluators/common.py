"""What the learned evaluators share (SPEC 5): their data, fit loop, seeding and saved folders.

The action classifier (`stochmotion.evaluators.action`) and the real-vs-generated classifier
(`stochmotion.evaluators.quality`) both draw clips from a data module's windows
(`window_clips`, `random_indices`, and `stochmotion.data.datamodule.spread_indices`), fit with
Adam on shuffled mini-batches under a fixed seed (`seeded`, `fit_classifier`) and save a folder
with model.pt, metadata.json and curve.csv, written into a temporary sibling and renamed
(`stochmotion.files.write_directory_atomically`).
"""

from __future__ import annotations

import csv
import io
import json
import logging
import os
import time
from collections.abc import Iterator
from contextlib import contextmanager
from pathlib import Path

import torch
import torch.nn.functional as F
from torch import nn
from tqdm.auto import tqdm

from stochmotion.data.datamodule import MotionDataModule, WindowDataset

log = logging.getLogger(__name__)

MODEL_FILE, METADATA_FILE, CURVE_FILE = "model.pt", "metadata.json", "curve.csv"


CURVE_COLUMNS = ("epoch", "train_loss", "train_accuracy", "val_loss", "val_accuracy", "seconds")


def read_saved_classifier(directory: str | os.PathLike, map_location: str | torch.device = "cpu") -> tuple[dict, dict]:
    """(model.pt's {"arguments", "state_dict"}, metadata.json) of a saved classifier folder."""
    directory = Path(directory)
    saved = torch.load(directory / MODEL_FILE, map_location=map_location, weights_only=True)
    return saved, json.loads((directory / METADATA_FILE).read_text())


def random_indices(n_available: int, n: int | None, seed: int) -> torch.Tensor:
    """`n` distinct indices of 0..n_available-1 drawn from `seed`, sorted; all of them if n is None or larger."""
    if n is None or n >= n_available:
        return torch.arange(n_available)
    return torch.randperm(n_available, generator=torch.Generator().manual_seed(seed))[:n].sort().values


def window_clips(dataset: WindowDataset, indices: torch.Tensor, n_frames: int) -> tuple[torch.Tensor, dict]:
    """The last `n_frames` frames of the given windows: (N, n_frames, J, 4) and their labels.

    Returns (clips, labels) with labels {"action": (N,), "mode": (N,)} int64 tensors.
    """
    if n_frames > dataset.length:
        raise ValueError(f"clips of {n_frames} frames do not fit in windows of {dataset.length} frames")
    clips, actions, modes = [], [], []
    for index in indices.tolist():
        sequence, start = dataset.locate(index)
        seq = dataset.sequences[sequence]
        stop = start + dataset.length
        clips.append(seq.quat[stop - n_frames : stop])
        actions.append(seq.action)
        modes.append(seq.mode)
    labels = {
        "action": torch.tensor(actions, dtype=torch.long),
        "mode": torch.tensor(modes, dtype=torch.long),
    }
    return torch.stack(clips), labels


# The data module's settings that change which windows (and labels) it yields.
_WINDOW_SETTINGS = ("dataset", "n_observed", "n_predicted", "odd_frame_augmentation", "val_fraction", "val_subjects")


def data_identity(datamodule: MotionDataModule) -> dict:
    """What determines the windows a data module yields: dataset, split settings, source hash."""
    identity = {key: datamodule.hparams[key] for key in _WINDOW_SETTINGS}
    if datamodule.dataset == "synthetic":
        identity["synthetic"] = dict(datamodule.synthetic_options)
    else:
        manifest = datamodule.load_release().manifest
        identity["source_sha256"] = manifest["source_sha256"]
        identity["release_cache_key"] = manifest["cache_key"]
    return identity


@contextmanager
def seeded(seed: int) -> Iterator[None]:
    """Seed torch's CPU generator for the block and restore it afterwards (weights, dropout)."""
    with torch.random.fork_rng(devices=[]):
        torch.manual_seed(seed)
        yield


@contextmanager
def one_thread() -> Iterator[None]:
    """torch on one CPU thread for the block, then as before. The sums of a layer split over
    threads in another order round differently, and over epochs the weights drift apart: trained
    on one thread, a classifier is the same, bit for bit, in every process on one kind of CPU."""
    threads = torch.get_num_threads()
    torch.set_num_threads(1)
    try:
        yield
    finally:
        torch.set_num_threads(threads)


def _loss_and_hits(logits: torch.Tensor, labels: torch.Tensor) -> tuple[torch.Tensor, torch.Tensor]:
    """Mean loss and number of correct predictions: (B,) logits are binary, (B, C) multi-class."""
    if logits.ndim == 1:
        loss = F.binary_cross_entropy_with_logits(logits, labels.float())
        return loss, ((logits > 0).long() == labels).sum()
    return F.cross_entropy(logits, labels), (logits.argmax(-1) == labels).sum()


@torch.no_grad()
def evaluate_classifier(network: nn.Module, x: torch.Tensor, y: torch.Tensor, batch_size: int) -> tuple[float, float]:
    """(mean loss, accuracy) of `network` on (x, y), in eval mode."""
    network.eval()
    device = next(network.parameters()).device
    total, hits = 0.0, 0
    for xb, yb in zip(x.split(batch_size), y.split(batch_size)):
        loss, correct = _loss_and_hits(network(xb.to(device)), yb.to(device))
        total, hits = total + float(loss) * len(yb), hits + int(correct)
    return total / max(len(y), 1), hits / max(len(y), 1)


def fit_classifier(
    network: nn.Module,
    train: tuple[torch.Tensor, torch.Tensor],
    val: tuple[torch.Tensor, torch.Tensor],
    *,
    epochs: int,
    batch_size: int,
    lr: float,
    weight_decay: float,
    seed: int,
    progress: bool = True,
    description: str = "classifier",
) -> list[dict]:
    """Adam on shuffled mini-batches for `epochs` epochs; returns the per-epoch curve.

    Labels are class indices (multi-class logits (B, C)) or 0/1 (a binary logit (B,)).
    Each row of the curve has the `CURVE_COLUMNS`; val is evaluated after every epoch.
    Call inside `seeded(seed)` for reproducible dropout; the shuffling uses `seed` itself.
    """
    (train_x, train_y), (val_x, val_y) = train, val
    device = next(network.parameters()).device
    generator = torch.Generator().manual_seed(seed)
    optimiser = torch.optim.Adam(network.parameters(), lr=lr, weight_decay=weight_decay)
    curve, start = [], time.perf_counter()
    bar = tqdm(range(1, epochs + 1), desc=description, unit="epoch", disable=not progress)
    for epoch in bar:
        network.train()
        total, hits = 0.0, 0
        for batch in torch.randperm(len(train_y), generator=generator).split(batch_size):
            x, y = train_x[batch].to(device), train_y[batch].to(device)
            loss, correct = _loss_and_hits(network(x), y)
            optimiser.zero_grad(set_to_none=True)
            loss.backward()
            optimiser.step()
            total, hits = total + loss.item() * len(batch), hits + int(correct)
        val_loss, val_accuracy = evaluate_classifier(network, val_x, val_y, 4 * batch_size)
        row = {
            "epoch": epoch,
            "train_loss": total / len(train_y),
            "train_accuracy": hits / len(train_y),
            "val_loss": val_loss,
            "val_accuracy": val_accuracy,
            "seconds": time.perf_counter() - start,
        }
        curve.append(row)
        bar.set_postfix(
            loss=f"{row['train_loss']:.3f}",
            acc=f"{row['train_accuracy']:.3f}",
            val_acc=f"{val_accuracy:.3f}",
        )
        log.info(
            "%s epoch %d: %s",
            description,
            epoch,
            ", ".join(f"{k}={v:.4g}" for k, v in row.items() if k != "epoch"),
        )
    network.eval()
    return curve


def curve_csv(curve: list[dict]) -> str:
    """The training curve as CSV text with the `CURVE_COLUMNS`."""
    buffer = io.StringIO()
    writer = csv.DictWriter(buffer, fieldnames=CURVE_COLUMNS, lineterminator="\n")
    writer.writeheader()
    writer.writerows({k: row[k] for k in CURVE_COLUMNS} for row in curve)
    return buffer.getvalue()
