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
- Joint rotations follow the row-vector forward kinematics of SPEC 2.3 (child position =
  offset . R_parent_world + parent position, child world rotation = R_local . R_parent_world):
  an exponential map r there acts as the ordinary (column-vector) rotation by -r, so each
  local rotation is built as an ordinary rotation and stored negated. In the rest pose the
  legs point down, the arms hang at the sides, the person faces +z with the left side at +x.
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

from stochmotion.skeleton import H36M_SKELETON

FPS = 25
N_JOINTS = 32
N_COLUMNS = 3 + 3 * N_JOINTS  # 99, the Human3.6M release row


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

# Smoothstep lengths (frames) of each mode's controls; a missing control stays off.
# "stop" fades the gait amplitude from 1 to 0.
_CONTROLS = ("stop", "left_raise", "right_raise", "crouch", "turn")
_MODE_RAMPS = {
    "keep_walking": {},
    "left_arm_up": {"stop": 15, "left_raise": 20},
    "right_arm_up": {"stop": 15, "right_raise": 20},
    "crouch": {"stop": 15, "crouch": 20},
    "turn": {"stop": 25, "turn": 20},
}
_RAMP_TABLE = np.array([[_MODE_RAMPS[m.name].get(c, 0) for c in _CONTROLS] for m in MODES], dtype=np.float64)  # (M, C)

# Walking and pose constants (radians unless stated); one stride phase drives every swing.
_HIP_SWING, _HIP_OFFSET = 0.30, 0.10  # thigh flexion amplitude and mean while walking
_KNEE_REST, _KNEE_WALK, _KNEE_SWING = 0.05, 0.10, 0.85  # knee flexion at rest, mean, swing peak
_KNEE_PEAK_PHASE = 0.2  # phase of peak knee flexion: mid swing, thigh flexing forward
_ARM_SWING = 0.30  # upper-arm flexion amplitude, opposite to the same-side thigh
_ARM_HANG = 0.12  # elevation of a hanging arm away from the trunk
_ELBOW_REST, _ELBOW_SWING = 0.25, 0.20
_CLAVICLE = np.pi / 2 + 0.15  # clavicle angle from the spine's up axis (slightly below horizontal)
_CLAVICLE_SHRUG = 0.25  # clavicle lift when the arm is overhead
_PELVIS_YAW = 0.07  # pelvis yaw amplitude; the thorax counter-rotates
_THORAX_TWIST = 1.6  # spine twist in units of pelvis yaw (so the thorax yaws opposite)
_TRUNK_LEAN, _CROUCH_LEAN, _CROUCH_HEAD = 0.05, 0.55, 0.35
_CROUCH_HIP, _CROUCH_KNEE, _CROUCH_ARMS = 1.30, 2.20, 1.25
_STRIDE_LENGTH_MM = 1300.0
_SWAY_MM = 20.0  # lateral sway of the pelvis, once per stride
_TRANSLATION_NOISE_MM = 100.0  # translation noise (mm) per unit of noise_std
_THIGH_MM, _SHIN_MM = (1000.0 * H36M_SKELETON.bone_lengths()[2:4]).tolist()  # SPEC 2.1 joints 2, 3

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


def _col(joint: int, axis: int) -> int:
    """Release column of one exp-map component of a joint (axis 0, 1, 2 = x, y, z)."""
    return 3 + 3 * joint + axis


# --- small rotation helpers (components first: quaternions (4, ...) as w, x, y, z) ------------
# Ordinary column-vector rotations; components-first keeps every array contiguous.
# NumPy float64, not geometry.py's torch: the generated data must not change with torch's kernels.


def _axis_quat(axis: int, angle: np.ndarray) -> np.ndarray:
    """Quaternion of an ordinary rotation by `angle` about coordinate axis 0/1/2. (...) -> (4, ...)"""
    q = np.zeros((4,) + angle.shape)
    q[0] = np.cos(angle / 2)
    q[1 + axis] = np.sin(angle / 2)
    return q


def _quat_mul(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    """Hamilton product, so that rotation(a * b) = rotation(a) @ rotation(b). (4, ...) -> (4, ...)"""
    aw, ax, ay, az = a
    bw, bx, by, bz = b
    return np.stack(
        [
            aw * bw - ax * bx - ay * by - az * bz,
            aw * bx + ax * bw + ay * bz - az * by,
            aw * by - ax * bz + ay * bw + az * bx,
            aw * bz + ax * by - ay * bx + az * bw,
        ]
    )


def _release_expmap(q: np.ndarray) -> np.ndarray:
    """Release exp map of an ordinary rotation: minus its axis-angle (SPEC 2.3 row vectors). (4, ...) -> (3, ...)"""
    q = np.where(q[0] < 0, -q, q)  # angle in [0, pi]
    w, v = q[0], q[1:]
    norm = np.sqrt((v * v).sum(0))
    safe = np.maximum(norm, 1e-12)
    scale = np.where(norm > 1e-12, 2.0 * np.arctan2(norm, w) / safe, 2.0 / w)
    return -scale * v


def _smoothstep(x: np.ndarray) -> np.ndarray:
    """0 before 0, 1 after 1, C1 in between."""
    x = np.clip(x, 0.0, 1.0)
    return x * x * (3.0 - 2.0 * x)


# --- the generator ---------------------------------------------------------------------------


def _render(params: np.ndarray, modes: np.ndarray | None, start: int, out: np.ndarray, n_observed: int) -> None:
    """Write the noise-free release rows of frames start .. start + F - 1 into `out`.

    params (N, P), modes (N,) int or None for the plain walk, out (N, 99, F) channels first,
    zero where the release never moves. Frame n_observed - 1 is the last observed one; the
    mode controls start there. One extra frame before `start` is evaluated so that the first
    translation increment is a true difference.
    """
    n, n_frames = params.shape[0], out.shape[-1]
    assert out.shape == (n, N_COLUMNS, n_frames), out.shape
    phase0, freq, amp, arm_raise, crouch_depth, turn_angle = (params[:, i : i + 1] for i in range(6))
    t = np.arange(start - 1, start + n_frames, dtype=np.float64)  # (F + 1,)
    phi = phase0 + 2 * np.pi * freq * t / FPS  # (N, F + 1)

    def put(column: int, value: np.ndarray) -> None:
        out[:, column] = value[..., 1:]  # drop the extra leading frame

    if modes is None:
        w = np.zeros((len(_CONTROLS), n, t.size))
    else:
        ramps = _RAMP_TABLE[modes]  # (N, C)
        k = t - (n_observed - 1)  # frames since the last observed one
        active = ramps > 0
        x = k[None, None, :] / np.where(active, ramps, 1.0)[..., None]
        w = np.moveaxis(np.where(active[..., None], _smoothstep(x), 0.0), 1, 0)  # (C, N, F + 1)
    stop, left_raise, right_raise, crouch, turn = w
    gait = amp * (1.0 - stop)  # (N, F + 1) swing amplitude
    sin_phi = np.sin(phi)

    # Legs (sagittal, x-only): thigh flexion h, knee flexion kappa, feet kept flat.
    # An ordinary Rx(-h) swings the thigh forward (+z); Rx(+kappa) folds the shin back.
    extents = []
    for hip_joint, knee_joint, foot_joint, sign in ((6, 7, 8, 1.0), (1, 2, 3, -1.0)):
        bump = ((1.0 + np.cos(phi + (0.0 if sign > 0 else np.pi) - _KNEE_PEAK_PHASE)) / 2.0) ** 3
        hip = gait * (_HIP_OFFSET + _HIP_SWING * sign * sin_phi) + crouch * (_CROUCH_HIP * crouch_depth)
        knee = (
            _KNEE_REST + gait * (_KNEE_WALK + _KNEE_SWING * bump) + crouch * (_CROUCH_KNEE * crouch_depth - _KNEE_REST)
        )
        put(_col(hip_joint, 0), hip)
        put(_col(knee_joint, 0), -knee)
        put(_col(foot_joint, 0), knee - hip)
        extents.append(_THIGH_MM * np.cos(hip) + _SHIN_MM * np.cos(hip - knee))

    # Root translation increments: height follows the stance (longer) leg, forward speed the gait.
    out[:, 0] = np.diff(_SWAY_MM * gait * sin_phi, axis=1)
    out[:, 1] = np.diff(np.maximum(*extents), axis=1)
    put(2, _STRIDE_LENGTH_MM / FPS * freq * gait)  # mm per frame
    # Root rotation: the turn about the vertical plus the pelvis yaw of walking (pure y).
    put(_col(0, 1), _PELVIS_YAW * gait * sin_phi - turn * turn_angle)

    # Spine twists against the pelvis and leans forward in the crouch; the neck lifts the head.
    spine = _quat_mul(
        _axis_quat(1, _THORAX_TWIST * _PELVIS_YAW * gait * sin_phi),
        _axis_quat(0, _TRUNK_LEAN + crouch * _CROUCH_LEAN),
    )
    for axis, value in enumerate(_release_expmap(spine)):
        put(_col(11, axis), value)
    put(_col(13, 0), crouch * _CROUCH_HEAD)

    # Arms: clavicle about z, then the upper arm placed in the thorax frame as
    # Rx(-flexion) Rz(abduction), undoing the clavicle first; elbows fold forward about x.
    for shoulder, arm, elbow, sign, raise_w in (
        (16, 17, 18, 1.0, left_raise),
        (24, 25, 26, -1.0, right_raise),
    ):
        clavicle = -sign * (_CLAVICLE - _CLAVICLE_SHRUG * raise_w)  # (N, F + 1)
        elevation = _ARM_HANG + raise_w * (arm_raise - _ARM_HANG)
        abduction = -sign * (np.pi - elevation)
        flexion = crouch * _CROUCH_ARMS - sign * _ARM_SWING * gait * sin_phi
        upper = _quat_mul(_quat_mul(_axis_quat(2, -clavicle), _axis_quat(0, -flexion)), _axis_quat(2, abduction))
        put(_col(shoulder, 2), -clavicle)
        for axis, value in enumerate(_release_expmap(upper)):
            put(_col(arm, axis), value)
        bend = _ELBOW_REST + _ELBOW_SWING * gait * (1.0 + sign * sin_phi) / 2.0 - 0.15 * raise_w + 0.1 * crouch
        put(_col(elbow, 0), -bend)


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
        _render(
            np.repeat(params, n_modes, axis=0),
            np.tile(np.arange(n_modes), len(params)),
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
        _render(params[a:b], None, 0, observed, n_observed)
        _render(params[a:b], modes[a:b], n_observed, future, n_observed)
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
