"""The test windows of the Quality metric: frame-disjoint real and generated blocks (SPEC 5).

Quality trains a real-vs-generated classifier on real test futures (the real class) and on a
method's samples for test conditions (the generated class). Four things would let a classifier
tell the classes apart for reasons other than realism; this split rules them out:

- shared frames: a method that returns the real future of its condition (the real-motion
  reference) would hand the classifier the very motions of the real class, labelled the
  other way, if a condition's window overlapped a real-class window;
- neighbours across the held-out split: windows a few frames apart share most of their
  frames, and the motion goes on across a block's edge, so a classifier that trained on a
  held-out window's neighbour scores above chance without learning anything about realism;
- different mixes of actions or recordings in the two classes;
- classes unbalanced on the held-out side, hence the other way on the training side, which
  biases a classifier against the held-out majority.

So every test sequence is cut into an even number of equal blocks of about `block_frames`
frames (each at least one window long: t observed + T future frames). Consecutive blocks form a
pair: one block of a pair, drawn from a seed, gives real-class windows, the other the
conditions of the generated class, so both classes draw the same share of every sequence. A
window is used only if all its t + T frames lie inside its block, so no frame of a condition's
window is a frame of any real-class window. Windows start every `stride` frames;
both blocks of a pair give as many windows (the longer block's evenly thinned), and each class
keeps `n` of its windows, evenly spread over the same pairs, so every pair holds as many real as
generated windows. A sequence too short for two blocks is one block; such blocks are paired in
turn (every synthetic test sequence is one window, and independent).

The unit held out (`QualityWindow.group`, what `quality_classifier.fold_splits` and
`grouped_split` keep on one side) is a whole sequence, or a pair of one-block sequences: a
held-out window has no neighbour, no continuation, trained on. Holding out block pairs of a
sequence while training on its other pairs let the motion that goes on across the pairs'
edges through: on CMU real motion then scored 0.34-0.41, even with three seconds between pairs.
How much Quality moves with the draw of real blocks depends on how many sequences there are:
real motion's Quality moved by about 0.01 on Human3.6M (24 test sequences) and 0.07 on CMU
(5 usable), so `quality_seed` draws the blocks, the folds and the classifiers.

`evaluation_sequences` gives the test sequences in the model's representation, as the
evaluation's conditions and the real-motion reference (`stochmotion.baselines.real_motion`)
read them.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np
import torch

from stochmotion.data.datamodule import MotionDataModule, release_rows_to_quat, spread_indices


def evaluation_sequences(datamodule: MotionDataModule) -> dict[str, torch.Tensor]:
    """{key: (F, J, 4) float32 sign-continuous quaternions} of every test sequence.

    Real data: the release's test split, whole sequences. Synthetic data: the test set, one
    sequence ("synthetic/test/<i>") of t + T frames each.
    """
    if datamodule.dataset == "synthetic":
        datamodule.setup("test")
        assert datamodule.synthetic_test is not None, "setup() makes the synthetic test set"
        quat = release_rows_to_quat(datamodule.synthetic_test.frames)  # (P, t + T, J, 4)
        return {f"synthetic/test/{i}": sequence for i, sequence in enumerate(quat)}
    release = datamodule.load_release()
    return {info.key: release_rows_to_quat(release.frames(info.key)) for info in release.sequences("test")}


@dataclass(frozen=True)
class QualityWindow:
    """One window: frames future_start - t .. future_start + T - 1 of `sequence`, inside `block`."""

    sequence: str
    future_start: int
    block: tuple[int, int]  # first frame and end (exclusive) of its block
    pair: int  # the block pair: one block real, the other generated
    group: int  # the unit held out as a whole: its sequence (or pair of one-block sequences)


@dataclass
class QualitySplit:
    """The real-class windows and the generated-class conditions, `n` each; see the module docstring."""

    real: list[QualityWindow]
    generated: list[QualityWindow]
    n_observed: int
    n_predicted: int
    n_groups: int  # held-out units
    available: dict[str, int] = field(default_factory=dict)  # windows per class before the choice of n

    def groups(self) -> torch.Tensor:
        """(2n,) group ids, real windows first, as `train_quality_classifier(groups=...)` takes them."""
        return torch.tensor([w.group for w in (*self.real, *self.generated)], dtype=torch.long)

    def real_futures(self, sequences: dict[str, torch.Tensor]) -> torch.Tensor:
        """(n, T, J, 4): the real class."""
        T = self.n_predicted
        return torch.stack([sequences[w.sequence][w.future_start : w.future_start + T] for w in self.real])

    def conditions(self, sequences: dict[str, torch.Tensor]) -> torch.Tensor:
        """(n, t, J, 4): the observed frames a method is sampled on for the generated class."""
        t = self.n_observed
        return torch.stack([sequences[w.sequence][w.future_start - t : w.future_start] for w in self.generated])

    def describe(self) -> dict:
        return {
            "n_per_class": len(self.real),
            "available_per_class": dict(self.available),
            "groups": self.n_groups,
            "rule": (
                "frame-disjoint blocks, paired; one block of a pair real, the other conditions; "
                "sequences held out whole"
            ),
        }


def _blocks(length: int, span: int, block_frames: int) -> list[tuple[int, int]]:
    """An even number of equal blocks of about `block_frames` frames, each >= span; one block if too short."""
    m = max(2, length // block_frames // 2 * 2)
    while m > 2 and length // m < span:
        m -= 2
    if length // m < span:
        return [(0, length)] if length >= span else []
    edges = [round(b * length / m) for b in range(m + 1)]
    return list(zip(edges[:-1], edges[1:]))


def quality_split(
    lengths: dict[str, int],
    n_observed: int,
    n_predicted: int,
    n: int,
    block_frames: int | None = None,
    stride: int = 1,
    seed: int = 0,
) -> QualitySplit:
    """Real-class windows and generated-class conditions, n of each; see the module docstring.

    lengths: {sequence: frames}, in the order the sequences are to be read.
    block_frames: the blocks' target length (default: two windows, 2 (t + T)).
    n: windows per class; fewer if fewer are available (`QualitySplit.available` says how many).
    seed: which block of each pair is real, drawn at random.
    """
    span = n_observed + n_predicted
    block_frames = 2 * span if block_frames is None else block_frames
    if stride < 1 or block_frames < span or n < 1:
        raise ValueError(
            f"quality windows: stride={stride} >= 1, block_frames={block_frames} >= t + T = {span} "
            f"and n={n} >= 1 needed"
        )
    units: list[list[list[tuple[str, tuple[int, int]]]]] = []  # held-out units: their block pairs
    single: list[tuple[str, tuple[int, int]]] = []  # sequences of one block, paired in turn
    for key, length in lengths.items():
        blocks = _blocks(length, span, block_frames)
        if len(blocks) == 1:
            single.append((key, blocks[0]))
        elif blocks:
            units.append([[(key, blocks[b]), (key, blocks[b + 1])] for b in range(0, len(blocks), 2)])
    units += [[single[i : i + 2]] for i in range(0, len(single) - 1, 2)]
    real_first = np.random.RandomState(seed).rand(sum(len(unit) for unit in units)) < 0.5
    real: list[QualityWindow] = []
    generated: list[QualityWindow] = []
    pair = 0
    for group, unit in enumerate(units):
        for block_pair in unit:
            windows = [
                [
                    QualityWindow(key, f, (lo, hi), pair, group)
                    for f in range(lo + n_observed, hi - n_predicted + 1, stride)
                ]
                for key, (lo, hi) in block_pair
            ]
            m = min(len(w) for w in windows)  # as many of each class in every pair
            first, second = (real, generated) if real_first[pair] else (generated, real)
            for chosen, candidates in zip((first, second), windows):
                chosen += _spread(candidates, m) if m else []
            pair += 1
    available = {"real": len(real), "generated": len(generated)}
    n = min(n, len(real))
    if n < 1:
        raise ValueError(f"no test sequence is long enough for Quality windows of {span} frames")
    # The same positions in both lists: every pair gives as many real as generated windows.
    return QualitySplit(_spread(real, n), _spread(generated, n), n_observed, n_predicted, len(units), available)


def _spread(windows: list[QualityWindow], n: int) -> list[QualityWindow]:
    return [windows[i] for i in spread_indices(len(windows), n)]
