"""The learned evaluators' command line: `python -m stochmotion.evaluators COMMAND ...`.

    python -m stochmotion.evaluators action --dataset h36m --source ../shared/data/h3.6m.zip
    python -m stochmotion.evaluators quality --generated ckpt1.pt ckpt2.pt --dataset h36m --out OUT
    python -m stochmotion.evaluators position-action --source ../shared/data/h3.6m.zip

`action` trains (or loads from the cache) a dataset's action classifier, for the Inception
Score; `quality` trains the real-vs-generated classifier of one method (Quality = 1 - its
held-out accuracy); `position-action` trains (or loads) the Human3.6M position protocol's
action classifier, whose features give that protocol's FID. `--scale NAME` (action, quality)
takes the sizes of conf/evaluators/NAME.yaml (cpu, paper) in the checkout (run from the
repository root, or set $STOCHMOTION_ROOT); position-action's sizes are `PositionClassifierConfig`'s.
All print one `error:` line and exit 1 on bad input.
"""

from __future__ import annotations

import argparse
import dataclasses
import logging
import sys
from pathlib import Path
from typing import Any

import numpy as np
import torch

from stochmotion.data import positions
from stochmotion.data.datamodule import MotionDataModule
from stochmotion.data.prepare import load_release
from stochmotion.data.readers import DataFormatError
from stochmotion.data.sources import DataSourceError
from stochmotion.evaluators.action import LABEL_SOURCES, ActionClassifierConfig, load_or_train
from stochmotion.evaluators.common import METADATA_FILE, random_indices
from stochmotion.evaluators.inputs import evaluator_input
from stochmotion.evaluators.position_action import PositionClassifierConfig, load_or_train_position_classifier
from stochmotion.evaluators.quality import (
    QualityClassifierConfig,
    concatenate_generated,
    real_motions,
    train_quality_classifier,
)
from stochmotion.project import ProjectRootError, default_cache_dir
from stochmotion.scales import evaluator_names, evaluator_sizes


def _size_names() -> tuple[str, ...] | None:
    """The sizes of conf/evaluators/ as --scale's choices (None outside a checkout: the error comes later)."""
    try:
        return evaluator_names()
    except ProjectRootError:
        return None


def _positive(text: str) -> int:
    value = int(text)
    if value < 1:
        raise argparse.ArgumentTypeError(f"expected a positive integer, got {text}")
    return value


def _parsed(parser: argparse.ArgumentParser, argv: list[str] | None) -> argparse.Namespace:
    """The options every training command shares (--device, --threads, --retrain) added, the
    arguments parsed, warnings logged and torch's threads set."""
    parser.add_argument("--device", default="cpu")
    parser.add_argument(
        "--threads",
        type=_positive,
        default=None,
        help="torch CPU threads (1 is fastest on a busy machine; action classifiers train on one regardless)",
    )
    parser.add_argument("--retrain", action="store_true", help="train again and replace the cached classifier")
    args = parser.parse_args(argv)
    logging.basicConfig(level=logging.WARNING, format="%(message)s")
    if args.threads:
        torch.set_num_threads(args.threads)
    return args


def action_main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(
        prog="python -m stochmotion.evaluators action",
        description="Train (or load from the cache) the action classifier of a dataset, for the Inception Score.",
    )
    parser.add_argument("--dataset", required=True, choices=("h36m", "cmu", "synthetic"))
    parser.add_argument("--source", default=None, help="zip archive, unpacked folder or URL of the release")
    parser.add_argument(
        "--cache-dir",
        default=default_cache_dir(),
        help="default: $STOCHMOTION_CACHE or .cache/stochmotion",
    )
    parser.add_argument(
        "--scale",
        default="cpu",
        choices=_size_names(),
        help="sizes and widths: conf/evaluators/SCALE.yaml (default cpu)",
    )
    parser.add_argument("--epochs", type=_positive, default=None)
    parser.add_argument("--seed", type=int, default=0)
    parser.add_argument(
        "--train-windows",
        type=_positive,
        default=None,
        help="training clips (default: the scale's)",
    )
    parser.add_argument("--val-windows", type=_positive, default=None, help="held-out clips (default: the scale's)")
    parser.add_argument(
        "--frames",
        type=_positive,
        default=None,
        help="clip length (default 60, the predicted horizon)",
    )
    parser.add_argument(
        "--labels",
        default=None,
        choices=LABEL_SOURCES,
        help="default: mode on synthetic, else action",
    )
    parser.add_argument(
        "--val-fraction",
        type=float,
        default=0.1,
        help="held-out tail of every training sequence (default 0.1)",
    )
    parser.add_argument(
        "--val-subjects",
        type=int,
        nargs="*",
        default=None,
        help="Human3.6M: held-out subjects, e.g. 11",
    )
    args = _parsed(parser, argv)

    overrides = {
        name: value
        for name, value in (
            ("epochs", args.epochs),
            ("n_train_windows", args.train_windows),
            ("n_val_windows", args.val_windows),
            ("n_frames", args.frames),
        )
        if value is not None
    }
    try:
        config = dataclasses.replace(ActionClassifierConfig(**evaluator_sizes(args.scale)["action"]), **overrides)
        # Real clips need no observed part before them (more windows); the synthetic
        # sequences are generated with the data module's observed part, then a mode.
        observed: dict[str, Any] = {} if args.dataset == "synthetic" else {"n_observed": 0}
        datamodule = MotionDataModule(
            dataset=args.dataset,
            source=args.source,
            cache_dir=args.cache_dir,
            n_predicted=config.n_frames,
            val_fraction=args.val_fraction,
            val_subjects=args.val_subjects or None,
            **observed,
        )
        labels = args.labels or ("mode" if args.dataset == "synthetic" else "action")
        classifier = load_or_train(datamodule, args.cache_dir, config, args.seed, labels, args.retrain, args.device)
    except (ValueError, FileNotFoundError, DataFormatError, DataSourceError, ProjectRootError) as error:
        print(f"error: {error}", file=sys.stderr)
        return 1
    metadata = classifier.metadata
    print(
        f"held-out accuracy: {metadata['held_out_accuracy']:.4f} "
        f"({metadata['windows']['val']['windows']} clips, {len(metadata['classes'])} classes, seed {metadata['seed']})"
    )
    print(f"classifier: {metadata['directory']}")
    print(f"metadata: {Path(metadata['directory']) / METADATA_FILE}")
    return 0


def load_motions(path: str, key: str | None = None) -> torch.Tensor:
    """A motion tensor from a .pt (a tensor or a dict of them), .npy or .npz file."""
    file = Path(path)
    if not file.is_file():
        raise FileNotFoundError(f"{path}: no such file")
    if file.suffix == ".pt":
        content = torch.load(file, map_location="cpu", weights_only=True)
    elif file.suffix == ".npy":
        content = np.load(file)
    elif file.suffix == ".npz":
        with np.load(file) as archive:
            content = {name: archive[name] for name in archive.files}
    else:
        raise ValueError(f"{path}: expected a .pt, .npy or .npz file")
    if isinstance(content, dict):
        if key is None and len(content) == 1:
            key = next(iter(content))
        if key not in content:
            raise ValueError(f"{path}: choose the array with --key; it holds {sorted(content)}")
        content = content[key]
    tensor = torch.as_tensor(content).float()
    if tensor.ndim < 3:
        raise ValueError(f"{path}: expected motions (N, T, ...), found shape {tuple(tensor.shape)}")
    return tensor


def quality_main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(
        prog="python -m stochmotion.evaluators quality",
        description="Train the real-vs-generated classifier of one method and print its held-out accuracy "
        "(Quality = 1 - accuracy).",
    )
    parser.add_argument(
        "--generated",
        nargs="+",
        required=True,
        help="one file per training checkpoint, each with generated motions (N_k, T, J, 4)",
    )
    parser.add_argument("--real", help="a file of real motions (N, T, ...); default: drawn from --dataset")
    parser.add_argument(
        "--dataset",
        choices=("h36m", "cmu", "synthetic"),
        help="the motions' dataset: its skeleton and constant rotations convert quaternions (needed for them), "
        "and without --real the real motions are drawn from it",
    )
    parser.add_argument("--source", default=None, help="with --dataset: the release's zip, folder or URL")
    parser.add_argument("--cache-dir", default=default_cache_dir())
    parser.add_argument("--split", default="train", choices=("train", "val"), help="with --dataset: which split")
    parser.add_argument("--key", default=None, help="array name inside .pt dicts / .npz files")
    parser.add_argument("--out", required=True, help="output folder for model.pt, metadata.json, curve.csv")
    parser.add_argument(
        "--scale", default="cpu", choices=_size_names(), help="sizes: conf/evaluators/SCALE.yaml (default cpu)"
    )
    parser.add_argument("--n-per-class", type=int, default=None, help="default: the scale's (2000 cpu, 25000 paper)")
    parser.add_argument("--epochs", type=int, default=None)
    parser.add_argument("--seed", type=int, default=0)
    parser.add_argument("--held-out-fraction", type=float, default=0.2)
    parser.add_argument("--device", default="cpu")
    parser.add_argument("--threads", type=int, default=None, help="torch CPU threads")
    parser.add_argument("--overwrite", action="store_true")
    args = parser.parse_args(argv)
    logging.basicConfig(level=logging.WARNING, format="%(message)s")
    if args.threads:
        torch.set_num_threads(args.threads)

    if args.real is None and args.dataset is None:
        parser.error("give --real (a file of real motions) or --dataset (draw them from a dataset), or both")
    try:
        config = QualityClassifierConfig(**evaluator_sizes(args.scale)["quality"])
        if args.n_per_class is not None:
            config = dataclasses.replace(config, n_per_class=args.n_per_class)
        parts = [load_motions(path, args.key) for path in args.generated]
        generated, origin, names = concatenate_generated(parts, [Path(p).stem for p in args.generated])
        real = load_motions(args.real, args.key) if args.real else None
        n = min(config.n_per_class, len(generated), len(real) if real is not None else len(generated))
        if n < len(generated):
            keep = random_indices(len(generated), n, args.seed)
            generated, origin = generated[keep], origin[keep]
        inputs = None
        if args.dataset is not None:
            datamodule = MotionDataModule(
                dataset=args.dataset,
                source=args.source,
                cache_dir=args.cache_dir,
                n_predicted=generated.shape[1],
            )
            inputs = evaluator_input(datamodule)
        if real is None:
            real = real_motions(datamodule, n, generated.shape[1], args.seed + 1, args.split)
        elif n < len(real):
            real = real[random_indices(len(real), n, args.seed + 1)]
        per_checkpoint = [generated[origin == k] for k in range(len(names))]
        _, metadata = train_quality_classifier(
            real,
            per_checkpoint,
            args.seed,
            args.epochs,
            args.held_out_fraction,
            config,
            names,
            args.out,
            args.overwrite,
            args.device,
            inputs=inputs,
        )
    except (
        ValueError,
        FileNotFoundError,
        FileExistsError,
        DataFormatError,
        DataSourceError,
        ProjectRootError,
    ) as error:
        print(f"error: {error}", file=sys.stderr)
        return 1
    print(
        f"held-out accuracy: {metadata['held_out_accuracy']:.4f} (Quality {metadata['quality']:.4f}; "
        f"{metadata['n_real']} real + {metadata['n_generated']} generated, {metadata['n_held_out']} held out)"
    )
    print(f"metadata: {Path(args.out) / METADATA_FILE}")
    return 0


def position_action_main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(
        prog="python -m stochmotion.evaluators position-action",
        description="Train (or load from the cache) the Human3.6M position protocol's action classifier, "
        "whose features give the protocol's FID, and print its held-out accuracy on the test windows' futures.",
    )
    parser.add_argument("--source", required=True, help="zip archive, unpacked folder or URL of the Human3.6M release")
    parser.add_argument(
        "--cache-dir",
        default=default_cache_dir(),
        help="default: $STOCHMOTION_CACHE or .cache/stochmotion",
    )
    defaults = PositionClassifierConfig()
    parser.add_argument("--epochs", type=_positive, default=None, help=f"default {defaults.epochs}")
    parser.add_argument(
        "--train-clips", type=_positive, default=None, help=f"training clips (default {defaults.n_train_clips})"
    )
    parser.add_argument(
        "--stride", type=_positive, default=None, help=f"frames between training clips (default {defaults.clip_stride})"
    )
    parser.add_argument("--seed", type=int, default=0)
    args = _parsed(parser, argv)

    overrides = {
        name: value
        for name, value in (("epochs", args.epochs), ("n_train_clips", args.train_clips), ("clip_stride", args.stride))
        if value is not None
    }
    try:
        config = dataclasses.replace(defaults, **overrides)
        release = load_release(positions.RELEASE, args.source, args.cache_dir, positions.SETTINGS)
        classifier = load_or_train_position_classifier(
            release, args.cache_dir, config, args.seed, args.retrain, args.device
        )
    except (ValueError, FileNotFoundError, DataFormatError, DataSourceError) as error:
        print(f"error: {error}", file=sys.stderr)
        return 1
    metadata = classifier.metadata
    clips = metadata["clips"]
    print(
        f"held-out accuracy: {metadata['held_out_accuracy']:.4f} ({clips['held_out']['clips']} test futures, "
        f"{len(metadata['classes'])} classes, {clips['train']['clips']} training clips, seed {metadata['seed']}, "
        f"trained in {metadata['wall_time_s']:.0f} s)"
    )
    print(f"classifier: {metadata['directory']}")
    print(f"metadata: {Path(metadata['directory']) / METADATA_FILE}")
    return 0


COMMANDS = {"action": action_main, "quality": quality_main, "position-action": position_action_main}


def main(argv: list[str] | None = None) -> int:
    argv = sys.argv[1:] if argv is None else list(argv)
    if not argv or argv[0] not in COMMANDS:
        print(
            f"usage: python -m stochmotion.evaluators {{{','.join(COMMANDS)}}} ... (--help after one for its options)",
            file=sys.stderr,
        )
        return 2
    return COMMANDS[argv[0]](argv[1:])
