"""Synthetic default dataset: a walk that ends in one of five known continuations (SPEC 2.5).

Every sequence lives on the Human3.6M skeleton (32 joints, SPEC 2.1) and is written in the
release's own row format, so the rest of the data layer treats it like the real thing:
float64 rows of 99 columns at 25 Hz, columns 0-2 the root translation as per-frame increments
(millimetres, in the root's heading frame: x left, y up, z forward), columns 3+3j..5+3j the
exponential map of joint j (joint 0 is the root). The 45 columns that are exactly zero in the
release (end sites, fingers, the unused axes of knees, toes and elbows) are exactly zero here
too, so the constant-column rule of SPEC 2.1 leaves the same 54 used columns.

A sequence is ``n_observed`` frames of a shared observed motion followed by ``n_predicted``
frames of ONE continuation, drawn with a known probability:

| index | name           | p    | what the continuation does                                               |
| ----- | -------------- | ---- | ------------------------------------------------------------------------ |
| 0     | `keep_walking` | 0.30 | the walking cycle goes on unchanged                                      |
| 1     | `left_arm_up`  | 0.20 | the gait fades to standing; the left arm rises sideways overhead         |
| 2     | `right_arm_up` | 0.20 | the same with the right arm                                              |
| 3     | `crouch`       | 0.15 | the gait fades; hips and knees flex, the trunk leans and the arms reach  |
|       |                |      | forward; the pelvis drops about half a metre                             |
| 4     | `turn`         | 0.15 | the person walks a curve to the left and stops: the root's yaw ramps by  |
|       |                |      | about 90 degrees about the vertical axis                                 |

The observed motion is a walking cycle: thighs, knees, arms and elbows swing with sinusoids of
one stride phase, the pelvis yaws and the thorax counter-rotates; the root rises and falls with
the stance leg and moves forward at stride length times stride frequency. Each sequence draws
its own generator parameters (``PARAM_NAMES``): initial phase, stride frequency (0.8-1.0 Hz),
amplitude (0.85-1.15), and how far the modes go (arm elevation, crouch depth, turn angle), all
in small ranges. The parameters are drawn for every sequence whatever its mode, so
``SyntheticMotion.mode_templates`` can render the continuation of any sequence under every mode.

Design choices that the evaluation relies on:
- The observed part does not depend on the mode at all: it is rendered without the mode, and
  parameters, observed noise, mode draws and future noise come from four independent child
  streams of ``np.random.default_rng(seed)``. Custom probabilities change only the modes.
  Sequence i is the same for any ``n_sequences`` > i (with the same lengths and seed).
- Every continuation starts from the last observed pose: its controls (gait amplitude, arm
  elevation, crouch, turn) follow a smoothstep of 15-25 frames that starts with zero value and
  zero slope at the last observed frame, so the first predicted frame moves as much as a
  walking frame does.
- Joint rotations follow the row-vector forward kinematics of SPEC 2.3; `synthetic_render`
  holds the gait, the mode controls and the kinematics that turn them into release rows.
- Noise: i.i.d. Gaussian of ``noise_std`` radians on the 51 used rotation columns and of
  ``noise_std * 100`` mm on the three translation increments (1 mm at the default).
- Because the true future distribution is known, ``nearest_mode`` labels any future by its
  nearest noise-free mode template, which is what the mode-coverage metric (SPEC 5) counts.

Run ``python -m stochmotion.data.synthetic --plot docs/synthetic_modes.png`` to draw every
mode's continuation as a skeleton strip.
"""

from __future__ import annotations

import argparse
from dataclasses import dataclass

import numpy as np
import torch

from stochmotion.data.synthetic_render import FPS, N_COLUMNS, N_JOINTS, ramp_table, render
from stochmotion.skeleton import H36M_SKELETON


@dataclass(frozen=True)
class Mode:
    """One continuation of the synthetic dataset and its probability (SPEC 2.5)."""

    name: str
    probability: float
    description: str


MODES: tuple[Mode, ...] = (
    Mode("keep_walking", 0.30, "the walking cycle goes on unchanged"),
    Mode("left_arm_up", 0.20, "gait fades to standing while the left arm rises sideways overhead"),
    Mode("right_arm_up", 0.20, "gait fades to standing while the right arm rises sideways overhead"),
    Mode("crouch", 0.15, "gait fades while hips and knees flex, trunk leans and arms reach forward"),
    Mode("turn", 0.15, "walks a curve to the left and stops; root yaw ramps by about 90 degrees"),
)

# Per-sequence generator parameters, the columns of SyntheticMotion.params, with their ranges.
PARAM_NAMES = (
    "phase",  # stride phase at frame 0 (rad)
    "stride_frequency_hz",  # full strides (two steps) per second
    "amplitude",  # scale of every swing and of the stride length
    "arm_raise",  # arm elevation from hanging reached in the arm-up modes (rad, pi = vertical)
    "crouch_depth",  # scale of the hip and knee flexion reached in the crouch
    "turn_angle",  # root yaw reached in the turn (rad)
)
_PARAM_LOW = np.array([0.0, 0.8, 0.85, 2.6, 0.85, np.deg2rad(75.0)])
_PARAM_HIGH = np.array([2 * np.pi, 1.0, 1.15, 2.95, 1.0, np.deg2rad(105.0)])

# Smoothstep lengths of each mode's controls, (M, C), in the order of MODES.
_RAMP_TABLE = ramp_table([m.name for m in MODES])

_TRANSLATION_NOISE_MM = 100.0  # translation noise (mm) per unit of noise_std

# Columns the release uses: translation, then per joint the axes that are not always zero.
_X_ONLY_JOINTS = (2, 4, 7, 9, 18, 26)  # knees, toes, elbows
_UNUSED_JOINTS = (5, 10, 15, 20, 21, 22, 23, 28, 29, 30, 31)  # end sites and fingers
_used = np.ones(N_COLUMNS, dtype=bool)
for _j in _X_ONLY_JOINTS:
    _used[4 + 3 * _j : 6 + 3 * _j] = False
for _j in _UNUSED_JOINTS:
    _used[3 + 3 * _j : 6 + 3 * _j] = False
USED_COLUMNS = np.flatnonzero(_used)  # (54,) columns that carry motion (and noise)
del _used, _j


# --- the generator ---------------------------------------------------------------------------


def _column_runs(columns: np.ndarray) -> list[tuple[int, int, int]]:
    """Contiguous runs of sorted column indices as (first column, stop column, position in columns)."""
    breaks = np.flatnonzero(np.diff(columns) != 1) + 1
    starts = np.concatenate([[0], breaks])
    stops = np.concatenate([breaks, [columns.size]])
    return [(int(columns[a]), int(columns[b - 1]) + 1, int(a)) for a, b in zip(starts, stops, strict=True)]


@dataclass
class SyntheticMotion:
    """A generated synthetic dataset (SPEC 2.5) with everything needed to label its futures.

    frames: (N, n_observed + n_predicted, 99) float64 release rows at 25 Hz.
    modes:  (N,) int64 index into MODES of each sequence's continuation.
    params: (N, len(PARAM_NAMES)) float64 generator parameters.
    """

    frames: np.ndarray
    modes: np.ndarray
    params: np.ndarray
    n_observed: int
    n_predicted: int
    seed: int

    @property
    def observed(self) -> np.ndarray:
        """(N, n_observed, 99) observed frames."""
        return self.frames[:, : self.n_observed]

    @property
    def future(self) -> np.ndarray:
        """(N, n_predicted, 99) predicted frames."""
        return self.frames[:, self.n_observed :]

    def mode_templates(self, i: int | np.ndarray) -> np.ndarray:
        """Noise-free continuation of sequence(s) i under every mode.

        int -> (M, n_predicted, 99); index array of length n -> (n, M, n_predicted, 99).
        Row [..., modes[i], :, :] is the future of sequence i before the noise was added.
        """
        scalar = np.ndim(i) == 0
        params = self.params[np.atleast_1d(np.asarray(i))]  # (n, P)
        n_modes = len(MODES)
        rows: np.ndarray = np.zeros((len(params) * n_modes, N_COLUMNS, self.n_predicted))
        render(
            np.repeat(params, n_modes, axis=0),
            np.tile(_RAMP_TABLE, (len(params), 1)),
            self.n_observed,
            rows,
            self.n_observed,
        )
        rows = rows.transpose(0, 2, 1).reshape(len(params), n_modes, self.n_predicted, N_COLUMNS)
        return rows[0] if scalar else rows


def _check_probabilities(probabilities: tuple[float, ...] | None) -> np.ndarray:
    """Validated mode probabilities as an (M,) array; MODES' own when None."""
    if probabilities is None:
        return np.array([m.probability for m in MODES])
    p = np.asarray(probabilities, dtype=np.float64)
    names = ", ".join(m.name for m in MODES)
    if p.shape != (len(MODES),):
        raise ValueError(f"probabilities must have one value per mode ({len(MODES)}: {names}), got shape {p.shape}")
    if not np.all(np.isfinite(p)) or np.any(p < 0):
        raise ValueError(f"probabilities must be finite and non-negative, got {p.tolist()}")
    if abs(p.sum() - 1.0) > 1e-6:
        raise ValueError(f"probabilities must sum to 1, got {p.tolist()} (sum {p.sum():.6g})")
    return p


_USED_RUNS = _column_runs(USED_COLUMNS)
_CHUNK = 256  # sequences rendered at a time by generate()


def generate(
    n_sequences: int,
    n_observed: int = 16,
    n_predicted: int = 60,
    seed: int = 0,
    noise_std: float = 0.01,
    probabilities: tuple[float, ...] | None = None,
) -> SyntheticMotion:
    """Generate the synthetic dataset of SPEC 2.5 (see the module docstring for the modes).

    probabilities: one per entry of MODES (non-negative, summing to 1); None = MODES' own.
    Deterministic in `seed`; the observed part is the same whatever the mode probabilities.
    """
    if n_sequences < 0 or n_observed < 1 or n_predicted < 1:
        raise ValueError(
            f"need n_sequences >= 0, n_observed >= 1 and n_predicted >= 1, got "
            f"{n_sequences}, {n_observed}, {n_predicted}"
        )
    if not noise_std >= 0:
        raise ValueError(f"noise_std must be non-negative, got {noise_std}")
    p = _check_probabilities(probabilities)
    params_rng, observed_rng, mode_rng, future_rng = np.random.default_rng(seed).spawn(4)

    params = _PARAM_LOW + (_PARAM_HIGH - _PARAM_LOW) * params_rng.random((n_sequences, len(PARAM_NAMES)))
    cumulative = np.cumsum(p)
    cumulative[-1] = np.inf  # never index past the last mode on rounding
    modes = np.searchsorted(cumulative, mode_rng.random(n_sequences), side="right").astype(np.int64)
    # a zero-probability mode has an empty interval, so it is never drawn

    # Rendered channels first, (B, 99, T), in chunks of sequences, so that every column and
    # noise block is contiguous and the working buffers stay small; chunked draws from a
    # stream equal one draw of the whole, so chunking changes no value.
    n_frames = n_observed + n_predicted
    scale = np.where(USED_COLUMNS < 3, noise_std * _TRANSLATION_NOISE_MM, noise_std)[:, None]
    frames = np.empty((n_sequences, n_frames, N_COLUMNS))
    for a in range(0, n_sequences, _CHUNK):
        b = min(a + _CHUNK, n_sequences)
        channels = np.zeros((b - a, N_COLUMNS, n_frames))
        observed, future = channels[..., :n_observed], channels[..., n_observed:]
        render(params[a:b], None, 0, observed, n_observed)
        render(params[a:b], _RAMP_TABLE[modes[a:b]], n_observed, future, n_observed)
        for rng, part in ((observed_rng, observed), (future_rng, future)) if noise_std > 0 else ():
            noise = rng.standard_normal((b - a, USED_COLUMNS.size, part.shape[-1]))
            noise *= scale
            for first, stop, at in _USED_RUNS:
                part[:, first:stop] += noise[:, at : at + stop - first]
        frames[a:b] = channels.transpose(0, 2, 1)
    return SyntheticMotion(
        frames=frames,
        modes=modes,
        params=params,
        n_observed=n_observed,
        n_predicted=n_predicted,
        seed=seed,
    )


def nearest_mode(future: np.ndarray, templates: np.ndarray) -> np.ndarray:
    """Index of the nearest mode template of each future.

    future (..., K, T, 99), templates (..., M, T, 99) -> (..., K) int64; distance = mean squared
    difference over the exp-map columns 3: (root translation left out).
    """
    assert future.shape[-2:] == templates.shape[-2:], (future.shape, templates.shape)
    f = future[..., 3:].reshape(future.shape[:-2] + (-1,))  # (..., K, D)
    g = templates[..., 3:].reshape(templates.shape[:-2] + (-1,))  # (..., M, D)
    # |f - g|^2 = |f|^2 - 2 f.g + |g|^2, without materialising (..., K, M, D)
    dist = (
        (f * f).sum(-1)[..., :, None] - 2.0 * (f @ np.swapaxes(g, -1, -2)) + (g * g).sum(-1)[..., None, :]
    )  # (..., K, M)
    return np.argmin(dist, axis=-1).astype(np.int64)


# --- pose checks and the plot ------------------------------------------------------------------


def joint_positions(frames: np.ndarray) -> np.ndarray:
    """Joint positions (mm) of release rows by the skeleton's forward kinematics (SPEC 2.3).

    frames (..., 99) -> (..., 32, 3), root at the origin; the root rotation is applied, the
    translation is not.
    """
    rows = torch.from_numpy(np.asarray(frames, dtype=np.float64))
    return 1000.0 * H36M_SKELETON.forward_kinematics_expmap(rows).numpy()


def plot_modes(path: str, seed: int = 0, n_observed: int = 16, n_predicted: int = 60, every: int = 6) -> None:
    """Draw one strip per mode: the last observed pose, then every `every`-th predicted pose."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    data = generate(1, n_observed, n_predicted, seed=seed, noise_std=0.0)
    templates = data.mode_templates(0)  # (M, T, 99)
    last = data.frames[0, n_observed - 1]
    picks = np.arange(every - 1, n_predicted, every)
    left = {j for j in range(N_JOINTS) if j in (6, 7, 8, 9, 10) or 16 <= j <= 23}
    right = {j for j in range(N_JOINTS) if j in (1, 2, 3, 4, 5) or 24 <= j <= 31}
    view = np.deg2rad(35.0)  # camera turned about the vertical, so arms and legs both show

    fig, axes = plt.subplots(len(MODES), 1, figsize=(1.3 * (len(picks) + 1), 2.6 * len(MODES)))
    for ax, mode, rows in zip(axes, MODES, templates, strict=True):
        seq = np.concatenate([last[None], rows[picks]])  # (S, 99)
        height = np.concatenate([[0.0], np.cumsum(rows[:, 1])[picks]])  # root rise from last observed
        pos = joint_positions(seq)  # (S, 32, 3)
        for s, p in enumerate(pos):
            u = p[:, 0] * np.cos(view) + p[:, 2] * np.sin(view) + 900.0 * s
            v = p[:, 1] + height[s]
            for j, parent in enumerate(H36M_SKELETON.parents):
                if parent < 0:
                    continue
                color = "tab:blue" if j in left else "tab:red" if j in right else "k"
                ax.plot(
                    [u[parent], u[j]],
                    [v[parent], v[j]],
                    color=color,
                    lw=1.5,
                    alpha=0.45 if s == 0 else 1.0,
                )
        labels = ["last obs."] + [f"+{(f + 1) * 1000 // FPS} ms" for f in picks]
        ax.set_xticks(900.0 * np.arange(len(labels)), labels, fontsize=7)
        ax.set_yticks([])
        ax.set_aspect("equal")
        ax.set_title(f"{mode.name} (p = {mode.probability:.2f}): {mode.description}", fontsize=9)
    fig.suptitle("Synthetic modes (left side blue, right side red)", fontsize=10)
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    plt.close(fig)


def main(argv: list[str] | None = None) -> None:
    parser = argparse.ArgumentParser(description="Synthetic default dataset (SPEC 2.5).")
    parser.add_argument("--plot", metavar="PNG", help="draw every mode's continuation to this file")
    parser.add_argument("--seed", type=int, default=0)
    args = parser.parse_args(argv)
    if args.plot:
        plot_modes(args.plot, seed=args.seed)
    else:
        data = generate(1000, seed=args.seed)
        counts = np.bincount(data.modes, minlength=len(MODES))
        for mode, count in zip(MODES, counts, strict=True):
            print(f"{mode.name:14s} p={mode.probability:.2f} drawn={count / len(data.modes):.3f}")


if __name__ == "__main__":
    main()
