"""Kinematic renderer of the synthetic walk and its continuations (SPEC 2.5, `synthetic`).

`render` writes noise-free Human3.6M release rows (SPEC 2.1) of the walking cycle and of the
mode controls that end it. Joint rotations follow the row-vector forward kinematics of SPEC 2.3
(child position = offset . R_parent_world + parent position, child world rotation =
R_local . R_parent_world): an exponential map r there acts as the ordinary (column-vector)
rotation by -r, so each local rotation is built as an ordinary rotation and stored negated. In
the rest pose the legs point down, the arms hang at the sides, the person faces +z with the left
side at +x.
"""

from __future__ import annotations

from collections.abc import Sequence

import numpy as np

from stochmotion.skeleton import H36M_SKELETON

FPS = 25
N_JOINTS = 32
N_COLUMNS = 3 + 3 * N_JOINTS  # 99, the Human3.6M release row

# Smoothstep lengths (frames) of each mode's controls; a missing control stays off.
# "stop" fades the gait amplitude from 1 to 0.
CONTROLS = ("stop", "left_raise", "right_raise", "crouch", "turn")
_MODE_RAMPS = {
    "keep_walking": {},
    "left_arm_up": {"stop": 15, "left_raise": 20},
    "right_arm_up": {"stop": 15, "right_raise": 20},
    "crouch": {"stop": 15, "crouch": 20},
    "turn": {"stop": 25, "turn": 20},
}


def ramp_table(mode_names: Sequence[str]) -> np.ndarray:
    """Smoothstep length of every control of each named mode, 0 = off. -> (M, len(CONTROLS))"""
    return np.array([[_MODE_RAMPS[name].get(c, 0) for c in CONTROLS] for name in mode_names], dtype=np.float64)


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
_THIGH_MM, _SHIN_MM = (1000.0 * H36M_SKELETON.bone_lengths()[2:4]).tolist()  # SPEC 2.1 joints 2, 3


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


# --- the renderer ----------------------------------------------------------------------------


def render(params: np.ndarray, ramps: np.ndarray | None, start: int, out: np.ndarray, n_observed: int) -> None:
    """Write the noise-free release rows of frames start .. start + F - 1 into `out`.

    params (N, P) in the order of `synthetic.PARAM_NAMES`, ramps (N, len(CONTROLS)) each
    sequence's row of `ramp_table` or None for the plain walk, out (N, 99, F) channels first,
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

    if ramps is None:
        w = np.zeros((len(CONTROLS), n, t.size))
    else:
        assert ramps.shape == (n, len(CONTROLS)), ramps.shape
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
