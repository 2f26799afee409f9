"""Tests of the synthetic default dataset (SPEC 2.5)."""

from __future__ import annotations

import time

import numpy as np
import pytest

from stochmotion.data import synthetic
from stochmotion.data.synthetic import MODES, PARAM_NAMES, generate, joint_positions, nearest_mode

M = len(MODES)
N_OBS, N_PRED = 16, 60
ONE_HOT = [tuple(float(i == m) for i in range(M)) for m in range(M)]
INDEX = {mode.name: i for i, mode in enumerate(MODES)}

# H36M joints used in the pose checks
PELVIS, R_FOOT, L_FOOT, R_TOE, L_TOE, HEAD_TOP = 0, 3, 8, 4, 9, 15
L_SHOULDER, L_HAND, R_SHOULDER, R_HAND = 17, 19, 25, 27


@pytest.fixture(scope="module")
def data() -> synthetic.SyntheticMotion:
    return generate(300, N_OBS, N_PRED, seed=7)


@pytest.fixture(scope="module")
def clean() -> synthetic.SyntheticMotion:
    return generate(40, N_OBS, N_PRED, seed=11, noise_std=0.0)


def test_modes_table_is_a_distribution():
    assert [m.name for m in MODES] == [
        "keep_walking",
        "left_arm_up",
        "right_arm_up",
        "crouch",
        "turn",
    ]
    assert np.isclose(sum(m.probability for m in MODES), 1.0)
    assert all(m.description for m in MODES)


def test_same_seed_same_arrays_other_seed_differs():
    a, b, c = generate(50, seed=3), generate(50, seed=3), generate(50, seed=4)
    for field in ("frames", "modes", "params"):
        np.testing.assert_array_equal(getattr(a, field), getattr(b, field))
    assert not np.allclose(a.frames, c.frames)
    assert not np.allclose(a.params, c.params)


def test_sequences_do_not_depend_on_how_many_are_drawn():
    small, large = generate(20, seed=5), generate(70, seed=5)
    np.testing.assert_array_equal(small.frames, large.frames[:20])
    np.testing.assert_array_equal(small.modes, large.modes[:20])


def test_shapes_dtypes_and_release_columns(data):
    n = len(data.modes)
    assert data.frames.shape == (n, N_OBS + N_PRED, 99) and data.frames.dtype == np.float64
    assert data.modes.shape == (n,) and data.modes.dtype == np.int64
    assert data.params.shape == (n, len(PARAM_NAMES)) and data.params.dtype == np.float64
    assert (data.n_observed, data.n_predicted, data.seed) == (N_OBS, N_PRED, 7)
    assert np.isfinite(data.frames).all()
    assert set(np.unique(data.modes)) <= set(range(M))
    assert np.all(data.params >= synthetic._PARAM_LOW) and np.all(data.params <= synthetic._PARAM_HIGH)
    # Like the release: 45 columns exactly zero, the 54 others moving (SPEC 2.1).
    std = data.frames.reshape(-1, 99).std(axis=0)
    unused = np.setdiff1d(np.arange(99), synthetic.USED_COLUMNS)
    assert synthetic.USED_COLUMNS.size == 54 and unused.size == 45
    assert np.all(data.frames[..., unused] == 0)
    assert np.all(std[synthetic.USED_COLUMNS] > 1e-4)
    np.testing.assert_array_equal(data.observed, data.frames[:, :N_OBS])
    np.testing.assert_array_equal(data.future, data.frames[:, N_OBS:])


def test_mode_frequencies_match_probabilities():
    n = 20_000
    modes = generate(n, n_observed=2, n_predicted=2, seed=1).modes
    freq = np.bincount(modes, minlength=M) / n
    p = np.array([m.probability for m in MODES])
    standard_error = np.sqrt(p * (1 - p) / n)
    assert np.all(np.abs(freq - p) < 4 * standard_error), (freq, p)


def test_custom_probabilities_are_respected():
    n = 10_000
    p = (0.5, 0.0, 0.0, 0.5, 0.0)
    modes = generate(n, n_observed=2, n_predicted=2, seed=2, probabilities=p).modes
    freq = np.bincount(modes, minlength=M) / n
    assert freq[1] == freq[2] == freq[4] == 0
    assert abs(freq[0] - 0.5) < 4 * np.sqrt(0.25 / n)


@pytest.mark.parametrize(
    "probabilities, message",
    [
        ((0.5, 0.5, 0.5, 0.0, 0.0), "sum to 1"),
        ((0.2, 0.2, 0.2, 0.2), "one value per mode"),
        ((0.2,) * 6, "one value per mode"),
        ((1.2, -0.2, 0.0, 0.0, 0.0), "non-negative"),
        ((np.nan, 0.25, 0.25, 0.25, 0.25), "finite"),
    ],
)
def test_invalid_probabilities_raise(probabilities, message):
    with pytest.raises(ValueError, match=message):
        generate(4, probabilities=probabilities)


def test_invalid_sizes_raise():
    with pytest.raises(ValueError, match="n_observed"):
        generate(4, n_observed=0)
    with pytest.raises(ValueError, match="noise_std"):
        generate(4, noise_std=-1.0)


def test_observed_part_does_not_depend_on_the_mode():
    # Forcing every sequence into each mode in turn changes the future only.
    runs = [generate(30, N_OBS, N_PRED, seed=9, probabilities=p) for p in ONE_HOT]
    default = generate(30, N_OBS, N_PRED, seed=9)
    for m, run in enumerate(runs):
        assert np.all(run.modes == m)
        np.testing.assert_array_equal(run.params, default.params)
        np.testing.assert_array_equal(run.observed, default.observed)
    for a in range(M):
        for b in range(a + 1, M):
            assert not np.allclose(runs[a].future, runs[b].future)


def test_templates_are_the_noise_free_futures(clean, data):
    templates = clean.mode_templates(np.arange(len(clean.modes)))  # (N, M, T, 99)
    assert templates.shape == (len(clean.modes), M, N_PRED, 99)
    truth = templates[np.arange(len(clean.modes)), clean.modes]
    np.testing.assert_array_equal(truth, clean.future)
    np.testing.assert_array_equal(clean.mode_templates(3), templates[3])
    # With noise, the residual is the noise: std noise_std on the rotation columns.
    idx = np.arange(100)
    residual = data.future[idx] - data.mode_templates(idx)[idx, data.modes[idx]]
    rotations = synthetic.USED_COLUMNS[synthetic.USED_COLUMNS >= 3]
    assert abs(residual[..., rotations].std() - 0.01) < 0.0005
    assert abs(residual[..., :3].std() - 0.01 * synthetic._TRANSLATION_NOISE_MM) < 0.05


def test_modes_are_far_apart_compared_with_the_noise(data):
    templates = data.mode_templates(np.arange(len(data.modes)))[..., 3:]  # (N, M, T, 96)
    noise_msd = 2 * 0.01**2  # mean squared distance of two noisy copies, per moving column
    for a in range(M):
        for b in range(a + 1, M):
            msd = ((templates[:, a] - templates[:, b]) ** 2).mean(axis=(-2, -1))  # (N,)
            assert msd.min() > 100 * noise_msd, (MODES[a].name, MODES[b].name, msd.min())


def test_nearest_mode_recovers_the_true_mode(data):
    templates = data.mode_templates(np.arange(len(data.modes)))  # (N, M, T, 99)
    found = nearest_mode(data.future[:, None], templates)  # (N, 1)
    assert found.shape == (len(data.modes), 1) and found.dtype == np.int64
    assert (found[:, 0] == data.modes).mean() > 0.99


def test_nearest_mode_matches_brute_force():
    rng = np.random.default_rng(0)
    future, templates = rng.normal(size=(2, 3, 7, 5, 99)), rng.normal(size=(2, 3, 4, 5, 99))
    brute = ((future[:, :, :, None, :, 3:] - templates[:, :, None, :, :, 3:]) ** 2).mean(axis=(-2, -1))
    np.testing.assert_array_equal(nearest_mode(future, templates), brute.argmin(-1))
    # the root translation columns are ignored
    shifted = future.copy()
    shifted[..., :3] += 1e3
    np.testing.assert_array_equal(nearest_mode(shifted, templates), brute.argmin(-1))


def _steps(frames: np.ndarray) -> np.ndarray:
    """Frame-to-frame change of the exp-map columns. (..., T, 99) -> (..., T - 1)"""
    return np.linalg.norm(np.diff(frames[..., 3:], axis=-2), axis=-1)


def test_continuation_is_continuous_at_the_boundary(clean):
    observed_steps = _steps(clean.observed)  # (N, N_OBS - 1)
    for m in range(M):
        forced = generate(len(clean.modes), N_OBS, N_PRED, seed=11, noise_std=0.0, probabilities=ONE_HOT[m])
        jump = _steps(forced.frames[:, N_OBS - 1 : N_OBS + 1])[:, 0]  # (N,)
        assert np.all(jump <= 1.2 * observed_steps.max(axis=1)), MODES[m].name
        assert np.all(jump <= 3.0 * np.median(observed_steps, axis=1)), MODES[m].name
        # and no later frame jumps either: joint speeds stay human (< 6 m/s at 25 Hz)
        pos = joint_positions(forced.frames)  # (N, T, 32, 3) mm
        speed = np.linalg.norm(np.diff(pos, axis=1), axis=-1) * synthetic.FPS / 1000.0
        assert speed.max() < 6.0, (MODES[m].name, speed.max())


def test_forward_kinematics_follows_the_row_vector_convention():
    frames = np.zeros(99)
    rest = joint_positions(frames)
    np.testing.assert_allclose(rest[HEAD_TOP], [0, 0.1 + 233.383263 + 257.077681 + 121.134938 + 115.002227, 0])
    # exp map (0, -pi/2, 0) on the root: as a row-vector rotation it turns +z (forward) to +x
    frames[3:6] = [0, -np.pi / 2, 0]
    turned = joint_positions(frames)
    np.testing.assert_allclose(turned[L_TOE] - turned[L_FOOT], [162.767426, 0, 0], atol=1e-3)


def test_forward_kinematics_matches_the_skeleton_module(clean):
    torch = pytest.importorskip("torch")
    skeleton = pytest.importorskip("stochmotion.skeleton", reason="stochmotion.skeleton not importable")
    frames = clean.frames[:3]
    theirs = skeleton.H36M_SKELETON.forward_kinematics_expmap(torch.from_numpy(frames)).numpy()
    np.testing.assert_allclose(joint_positions(frames), 1000.0 * theirs, atol=1e-6)


def test_poses_look_like_a_person(clean):
    pos = joint_positions(clean.frames)  # (N, T, 32, 3) mm, root at the origin
    y = pos[..., 1]
    assert np.all(y[..., HEAD_TOP] > 550) and np.all(y[..., [L_FOOT, R_FOOT]] < -350)
    # walking: arms hang, hands below the shoulders, on their own sides; toes ahead of ankles
    walk = pos[:, :N_OBS]
    assert np.all(walk[..., HEAD_TOP, 1] > 700)
    assert np.all(walk[..., [L_HAND, R_HAND], 1] < walk[..., [L_SHOULDER, R_SHOULDER], 1] - 350)
    assert np.all(walk[..., L_HAND, 0] > 100) and np.all(walk[..., R_HAND, 0] < -100)
    assert np.all(walk[..., L_TOE, 2] > walk[..., L_FOOT, 2] + 100)
    # the stance foot stays on the ground: root height (summed increments) cancels the leg
    height = np.cumsum(clean.frames[..., 1], axis=1)  # (N, T)
    ground = height + np.minimum(y[..., L_FOOT], y[..., R_FOOT])
    assert np.ptp(ground, axis=1).max() < 1.0


def test_each_mode_ends_in_its_pose(clean):
    idx = np.arange(len(clean.modes))
    end = joint_positions(clean.mode_templates(idx)[:, :, -1])  # (N, M, 32, 3)
    y = end[..., 1]
    left_up, right_up, crouch, turn = (INDEX[n] for n in ("left_arm_up", "right_arm_up", "crouch", "turn"))
    assert np.all(y[:, left_up, L_HAND] > y[:, left_up, HEAD_TOP] + 100)
    assert np.all(y[:, left_up, R_HAND] < y[:, left_up, R_SHOULDER] - 350)
    assert np.all(y[:, right_up, R_HAND] > y[:, right_up, HEAD_TOP] + 100)
    assert np.all(y[:, right_up, L_HAND] < y[:, right_up, L_SHOULDER] - 350)
    # crouch: feet far closer to the pelvis than when standing, and the summed increments agree
    assert np.all(y[:, left_up, [L_FOOT, R_FOOT]] < -890)  # standing
    assert np.all(y[:, crouch, [L_FOOT, R_FOOT]] - y[:, left_up, [L_FOOT, R_FOOT]] > 300)
    drop = clean.mode_templates(idx)[:, crouch, :, 1].sum(axis=1)
    assert np.all(drop < -300)
    # turn: facing direction (ankle to toe) swung from +z to about +x (75-105 degrees)
    facing = end[:, turn, L_TOE] - end[:, turn, L_FOOT]
    angle = np.degrees(np.arctan2(facing[:, 0], facing[:, 2]))
    assert np.all((angle > 65) & (angle < 115)), angle
    # the modes that stop walking come to rest
    templates = clean.mode_templates(idx)
    for m in (left_up, right_up, crouch, turn):
        assert np.abs(templates[:, m, -1, 3:] - templates[:, m, -2, 3:]).max() < 1e-6
        assert np.abs(templates[:, m, -1, 2]).max() < 1e-6  # no forward motion


def test_generation_is_vectorised():
    generate(100, n_observed=4, n_predicted=4)
    start = time.perf_counter()
    data = generate(10_000, n_observed=4, n_predicted=4)
    assert time.perf_counter() - start < 3.0  # a per-sequence Python loop takes far longer
    assert data.frames.shape == (10_000, 8, 99)


def test_plot_writes_a_figure(tmp_path):
    pytest.importorskip("matplotlib")
    path = tmp_path / "modes.png"
    synthetic.plot_modes(str(path), n_predicted=24, every=8)
    assert path.stat().st_size > 10_000
