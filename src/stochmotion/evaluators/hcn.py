"""The action classifier's network: an HCN-style co-occurrence CNN (SPEC 5).

Network (`HCN`), after Li et al. 2018, "Co-occurrence Feature Learning from Skeleton Data
for Action Recognition and Detection with Hierarchical Aggregation": two streams, one on
the positions and one on their temporal difference (velocity in m/s), each

    conv1 1x1 over the coordinates of every joint and frame (point-level features)
    conv2 3x1 over time, per joint
    transpose: joints become the channels, so that conv3 / conv4 (3x3, max-pooled) see
               every joint at once and learn co-occurrence features
    conv3, conv4

then the streams are concatenated on channels -> conv5, conv6 (3x3, max-pooled) -> fc7 ->
fc8 (logits over the classes). Widths are configurable (`ActionClassifierConfig.channels`):
HCN's own (64, 32, 32, 64, 128, 256; fc7 256) at paper scale, half of that at CPU scale
(conf/evaluators/*.yaml). Unlike HCN, each stream starts with a BatchNorm over the three coordinates:
without it training sat at chance for several epochs.
"""

from __future__ import annotations

from typing import TYPE_CHECKING

import torch
from torch import nn

if TYPE_CHECKING:
    from stochmotion.evaluators.action import ActionClassifierConfig

FPS = 25  # the clips' frame rate: the velocity stream is in m/s


class HCN(nn.Module):
    """Two-stream co-occurrence CNN; see the module docstring. (N, T, J, 3) -> (N, C) logits."""

    def __init__(self, n_joints: int, n_frames: int, n_classes: int, config: ActionClassifierConfig):
        super().__init__()
        c1, c2, c3, c4, c5, c6 = config.channels
        self.n_joints, self.n_frames = n_joints, n_frames
        self.position_stream = self._stream(n_joints, c1, c2, c3, c4, config.dropout)
        self.motion_stream = self._stream(n_joints, c1, c2, c3, c4, config.dropout)
        self.fused = nn.Sequential(
            nn.Conv2d(2 * c4, c5, 3, padding=1),
            nn.ReLU(),
            nn.Dropout(config.dropout),
            _pool(),
            nn.Conv2d(c5, c6, 3, padding=1),
            nn.ReLU(),
            nn.Dropout(config.dropout),
            _pool(),
            nn.Flatten(),
        )
        with torch.no_grad():
            n_features = self.fused(torch.zeros(1, 2 * c4, *self._cooccurrence_size(n_frames, c2))).shape[1]
        self.head = nn.Sequential(
            nn.Linear(n_features, config.hidden),
            nn.ReLU(),
            nn.Dropout(config.dropout),
            nn.Linear(config.hidden, n_classes),
        )

    @staticmethod
    def _stream(n_joints: int, c1: int, c2: int, c3: int, c4: int, dropout: float) -> nn.ModuleDict:
        return nn.ModuleDict(
            {
                "point": nn.Sequential(
                    nn.BatchNorm2d(3), nn.Conv2d(3, c1, 1), nn.ReLU(), nn.Conv2d(c1, c2, (3, 1), padding=(1, 0))
                ),
                "cooccurrence": nn.Sequential(
                    nn.Conv2d(n_joints, c3, 3, padding=1),
                    nn.ReLU(),
                    _pool(),
                    nn.Conv2d(c3, c4, 3, padding=1),
                    nn.ReLU(),
                    nn.Dropout(dropout),
                    _pool(),
                ),
            }
        )

    @staticmethod
    def _cooccurrence_size(n_frames: int, c2: int) -> tuple[int, int]:
        """(T', c2') after conv3 / conv4 and their two poolings."""
        return (-(-n_frames // 4), -(-c2 // 4))

    @staticmethod
    def _run_stream(stream: nn.ModuleDict, x: torch.Tensor) -> torch.Tensor:
        x = stream["point"](x)  # (N, c2, T, J)
        x = x.permute(0, 3, 2, 1)  # (N, J, T, c2): joints as channels, for co-occurrence
        return stream["cooccurrence"](x)  # (N, c4, T/4, c2/4)

    def _fused_features(self, positions: torch.Tensor) -> torch.Tensor:
        """(N, T, J, 3) -> (N, F): conv6's pooled, flattened output, what fc7 reads."""
        N, T, J, _ = positions.shape
        assert (T, J) == (self.n_frames, self.n_joints) and positions.shape[-1] == 3, (
            f"HCN: expected (N, {self.n_frames}, {self.n_joints}, 3), got {tuple(positions.shape)}"
        )
        x = positions.permute(0, 3, 1, 2)  # (N, 3, T, J)
        velocity = (x[:, :, 1:] - x[:, :, :-1]) * FPS  # (N, 3, T-1, J), m/s
        velocity = torch.cat((velocity[:, :, :1], velocity), dim=2)  # (N, 3, T, J)
        points = self._run_stream(self.position_stream, x)  # (N, c4, T/4, c2/4)
        motion = self._run_stream(self.motion_stream, velocity)  # (N, c4, T/4, c2/4)
        features = torch.cat((points, motion), dim=1)  # (N, 2 c4, T/4, c2/4)
        return self.fused(features)  # (N, F)

    def forward(self, positions: torch.Tensor) -> torch.Tensor:
        return self.head(self._fused_features(positions))  # (N, C)

    def features(self, positions: torch.Tensor) -> torch.Tensor:
        """(N, T, J, 3) -> (N, hidden): the penultimate layer, fc7's activations after its ReLU.

        In eval mode (dropout the identity) the logits are fc8 of them: `head[-1](features(x))`.
        """
        return self.head[:2](self._fused_features(positions))  # (N, hidden)


def _pool() -> nn.MaxPool2d:
    return nn.MaxPool2d(2, ceil_mode=True)
