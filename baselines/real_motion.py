"""Real motion, offered as a method's samples: a reference row for the sample-based metrics.

`sample` returns, for each condition, the true future that follows it in the test sequences
(`quality_windows.evaluation_sequences`), K identical copies. It is not a method, it knows
the test set: its rows show what a metric gives real motion. On Quality it must score about
0.5 (the classifier cannot tell real from real) and the zero-velocity baseline far lower; a
Quality that does not is broken (a leak, a subject or a representation difference). The
evaluation's Quality offers it conditions from test windows that share no frame with the
classifier's real class (`quality_windows.quality_split`).

A condition is found by its observed frames, joint by joint up to each quaternion's sign
(conditions cut from another start, as the standard Euler windows are, are sign-continuous
from another frame): first exactly, else as the test window closest to it, within
`TOLERANCE` of sum_j (1 - |q_j . q'_j|) on every frame. The future is returned in the sign
of the condition's last frame. A condition found nowhere in the test sequences is an error.
"""

from __future__ import annotations

import torch

from stochmotion.data.datamodule import MotionDataModule
from stochmotion.evaluators.windows import evaluation_sequences

#: largest sum_j (1 - |q_j . q'_j|) of a frame that counts as the same pose: float32 rounding
#: gives about 1e-6; one joint 0.5 degrees away gives 1e-5
TOLERANCE = 1e-5


def sign_free(quat: torch.Tensor) -> torch.Tensor:
    """(..., 4) quaternions in the sign that makes each one's largest-magnitude component positive."""
    largest = quat.gather(-1, quat.abs().argmax(-1, keepdim=True))  # (..., 1)
    return quat * torch.where(largest < 0, -1.0, 1.0).to(quat.dtype)


def pose_distance(a: torch.Tensor, b: torch.Tensor) -> torch.Tensor:
    """sum_j (1 - |q_j . q'_j|) of poses side by side, sign-free: (..., J, 4) twice -> (...)."""
    return a.shape[-2] - (a * b).sum(-1).abs().sum(-1)


class RealMotion:
    """The true future of every condition, looked up in the test sequences of `data`; deterministic."""

    name = "real_motion"

    def __init__(self, data: MotionDataModule):
        self.data = data
        self._sequences: list[torch.Tensor] | None = None
        self._frames = torch.zeros(0)  # (F, J, 4) every test frame
        self._where: list[tuple[int, int]] = []  # (sequence, frame) of each row of _frames
        self._exact: dict[bytes, list[int]] = {}  # sign-free pose -> its rows of _frames

    def _index(self) -> None:
        self._sequences = [sequence.float() for sequence in evaluation_sequences(self.data).values()]
        self._frames = torch.cat(self._sequences)
        self._where = [(s, f) for s, sequence in enumerate(self._sequences) for f in range(len(sequence))]
        for row, pose in enumerate(sign_free(self._frames)):
            self._exact.setdefault(pose.numpy().tobytes(), []).append(row)

    def _window(self, row: int, t: int) -> tuple[int, int, torch.Tensor] | None:
        """(sequence, future start, the t frames before it) for a last observed frame at `row`."""
        assert self._sequences is not None, "_index runs first (futures)"
        s, last = self._where[row]
        start = last + 1
        return (s, start, self._sequences[s][start - t : start]) if start >= t else None

    def _find(self, condition: torch.Tensor) -> tuple[int, int]:
        """(sequence, future start) of the test window whose observed frames are `condition` (t, J, 4)."""
        t, wanted = len(condition), sign_free(condition)
        for row in self._exact.get(wanted[-1].numpy().tobytes(), []):
            window = self._window(row, t)
            if window is not None and torch.equal(sign_free(window[2]), wanted):
                return window[:2]
        best = None  # (distance, sequence, future start)
        near = torch.nonzero(pose_distance(condition[-1], self._frames) <= TOLERANCE).squeeze(1)
        for row in near.tolist():
            window = self._window(row, t)
            if window is not None:
                distance = float(pose_distance(condition, window[2]).max())
                if distance <= TOLERANCE and (best is None or distance < best[0]):
                    best = (distance, *window[:2])
        if best is None:
            raise ValueError(
                "real_motion: a condition is not a window of the test sequences (its observed frames occur nowhere)"
            )
        return best[1:]

    def futures(self, observed: torch.Tensor, n_predicted: int) -> torch.Tensor:
        """(B, t, J, 4) conditions -> (B, T, J, 4) their true futures, in the sign of each observed[-1]."""
        if self._sequences is None:
            self._index()
        assert self._sequences is not None
        futures = []
        for condition in observed.detach().cpu().float():
            s, start = self._find(condition)
            sequence = self._sequences[s]
            if start + n_predicted > len(sequence):
                raise ValueError(
                    f"real_motion: a condition has {len(sequence) - start} frames after it in its test sequence; "
                    f"{n_predicted} were asked for"
                )
            sign = torch.where((sequence[start - 1] * condition[-1]).sum(-1) < 0, -1.0, 1.0)  # (J,)
            futures.append(sequence[start : start + n_predicted] * sign[:, None])
        return torch.stack(futures)

    def sample(self, observed: torch.Tensor, k: int, n_predicted: int) -> torch.Tensor:
        """(B, t, J, 4) observed -> (B, K, n_predicted, J, 4): K copies of each condition's true future."""
        futures = self.futures(observed, n_predicted)  # (B, T, J, 4)
        return futures[:, None].expand(-1, k, *futures.shape[1:]).to(observed).clone()
