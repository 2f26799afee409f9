"""The position protocol's metrics (SPEC 4.4, 5) over every test window, checked against numpy."""

from __future__ import annotations

import json
import warnings
from pathlib import Path

import numpy as np
import pytest
import scipy.linalg
import torch
from conftest import H36M_CONSTANT, release_rows, write_release

from stochmotion.baselines.zero_velocity import ZeroVelocity
from stochmotion.data import positions
from stochmotion.data.datamodule import MotionDataModule, release_rows_to_quat
from stochmotion.evaluation import positions as evaluation
from stochmotion.evaluation.predictors import BaselinePredictor, Predictor
from stochmotion.evaluators.action import ActionClassifier, ActionClassifierConfig
from stochmotion.evaluators.position_action import position_features

CHECKOUT = Path(__file__).resolve().parents[2]
# Test sequences of 250 to 290 frames: 5 or 6 windows each; S1 trains, so the release has both splits.
FILES = {
    "S1/walking_1.txt": (300, 1),
    "S9/walking_1.txt": (250, 2),
    "S9/eating_1.txt": (275, 3),
    "S11/walking_1.txt": (290, 4),
}


def module(source: Path, cache: Path) -> MotionDataModule:
    settings = positions.SETTINGS
    return MotionDataModule(
        dataset=positions.DATASET,
        source=str(source),
        cache_dir=str(cache),
        n_observed=25,
        n_predicted=100,
        batch_size=4,
        downsample=1,
        train_subjects=list(settings.train_subjects or ()),
        test_subjects=list(settings.test_subjects or ()),
        excluded_sequences=list(settings.excluded_sequences),
        duplicates=settings.duplicates,
    )


@pytest.fixture(scope="module")
def source(tmp_path_factory) -> Path:
    # Slow random walks (a twentieth of the usual step): some windows lie within 0.5 of others.
    files = {name: release_rows(n, 99, seed, H36M_CONSTANT) / 20 for name, (n, seed) in FILES.items()}
    return write_release(tmp_path_factory.mktemp("src"), files, as_zip=True, prefix="h3.6m/dataset/")


@pytest.fixture(scope="module")
def data(source, tmp_path_factory) -> MotionDataModule:
    datamodule = module(source, tmp_path_factory.mktemp("cache"))
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")  # the miniature lacks most of the release's files
        datamodule.load_release()
    return datamodule


class Replay(Predictor):
    """Sample k of window i is the true future of window (i + offsets[k]) % W, in the loader's order."""

    name = "replay"

    def __init__(self, futures: torch.Tensor, offsets: tuple[int, ...]):
        self.futures, self.offsets, self.next = futures, torch.tensor(offsets), 0  # (W, 100, J, 4)

    def sample(self, observed, k, steps, **options):
        assert k == len(self.offsets) and steps == self.futures.shape[1]
        index = torch.arange(self.next, self.next + len(observed))
        self.next += len(observed)
        return self.futures[(index[:, None] + self.offsets) % len(self.futures)]  # (B, K, 100, J, 4)


def true_futures(data: MotionDataModule) -> torch.Tensor:
    release = data.load_release()
    return torch.stack(
        [
            release_rows_to_quat(release.frames(w.key)[w.future_start : w.future_start + positions.N_PREDICTED])
            for w in data.test_windows()
        ]
    )


def expected(data: MotionDataModule, offsets: tuple[int, ...]) -> dict[str, dict[str, float]]:
    """The metrics of `Replay` in numpy from the flat 48-vectors: the five per window, then both
    means; CMD per action from the frames' mean joint displacement, weighted by the windows' share."""
    release, windows = data.load_release(), data.test_windows()
    W, T = len(windows), positions.N_PREDICTED
    both = positions.window_positions(release, windows).reshape(W, -1, 48).astype(np.float64)
    last, truth = both[:, positions.N_OBSERVED - 1], both[:, positions.N_OBSERVED :]  # (W, 48), (W, 100, 48)
    sets = [np.flatnonzero(np.linalg.norm(last - last[i], axis=1) < 0.5) for i in range(W)]
    initial = positions.last_observed_orientations(release, windows)
    futures = true_futures(data)
    per_window = {name: np.zeros(W) for name in ("apd", "ade", "fde", "mmade", "mmfde")}
    motion = np.zeros((W, T - 1))  # each window's mean over its K samples of the frame motion
    for i in range(W):
        quat = futures[[(i + o) % W for o in offsets]].double()  # (K, 100, J, 4)
        samples = positions.protocol_positions(quat, initial=initial[i]).numpy().reshape(len(offsets), T, 48)
        flat = samples.reshape(len(offsets), -1)
        pairs = [np.linalg.norm(flat[a] - flat[b]) for a in range(len(flat)) for b in range(a + 1, len(flat))]
        per_window["apd"][i] = np.mean(pairs) if pairs else 0.0

        errors = np.linalg.norm(samples[None] - truth[sets[i], None], axis=-1)  # (M, K, 100) against the set
        own = np.linalg.norm(samples - truth[i], axis=-1)  # (K, 100)
        per_window["ade"][i], per_window["fde"][i] = own.mean(1).min(), own[:, -1].min()
        per_window["mmade"][i] = errors.mean(2).min(1).mean()
        per_window["mmfde"][i] = errors[:, :, -1].min(1).mean()
        steps = np.diff(samples.reshape(len(offsets), T, 16, 3), axis=1)
        motion[i] = np.linalg.norm(steps, axis=-1).mean(-1).mean(0)
    true_motion = np.linalg.norm(np.diff(truth.reshape(W, T, 16, 3), axis=1), axis=-1).mean(-1)  # (W, T-1)
    actions = np.array([release.actions.index(w.sequence.rsplit("_", 1)[0]) for w in windows])
    neighboured = np.array([len(s) > 1 for s in sets])
    assert neighboured.any() and not neighboured.all(), "the miniature has windows with and without neighbours"
    assert len(set(actions)) > 1, "the miniature has windows of more than one action"

    def cmd(chosen: np.ndarray) -> float:
        total = 0.0
        for action in set(actions[chosen]):
            members = chosen & (actions == action)
            gap = np.abs(motion[members].mean(0) - true_motion[members].mean())
            total += members.sum() / chosen.sum() * (gap * np.arange(T - 1, 0, -1)).sum()
        return total

    return {
        "all": {**{name: float(v.mean()) for name, v in per_window.items()}, "cmd": cmd(np.ones(W, bool))},
        "with_neighbours": {
            **{name: float(v[neighboured].mean()) for name, v in per_window.items()},
            "cmd": cmd(neighboured),
        },
    }


@pytest.mark.parametrize("offsets", [(0,), (0, 3, 7), (5, 0, 1, 2)])
def test_the_metrics_are_those_computed_independently(data, offsets):
    result = evaluation.evaluate_positions(Replay(true_futures(data), offsets), data, k=len(offsets), chunk=3)
    truth = expected(data, offsets)
    for subset in evaluation.SUBSETS:
        assert result["metrics"][subset]["fid"] is None  # no classifier given
        for name in set(evaluation.METRICS) - {"fid"}:
            assert result["metrics"][subset][name] == pytest.approx(truth[subset][name], rel=1e-6, abs=1e-9), (
                subset,
                name,
            )
        # The window's own future is among the samples: ADE = FDE = 0 up to float32 quaternions (0.1 mm).
        assert result["metrics"][subset]["ade"] < 1e-4 and result["metrics"][subset]["fde"] < 1e-4
    windows = data.test_windows()
    assert result["windows"] == {**positions.window_counts(windows), "all": len(windows)}
    assert result["with_neighbours"] + result["alone"] == len(windows) and result["k"] == len(offsets)


def test_the_fid_compares_the_classifier_features_of_the_true_futures_and_of_every_sample(data):
    """An untrained classifier's features (deterministic in eval mode) against scipy's FID."""
    torch.manual_seed(0)
    config = ActionClassifierConfig(n_frames=100, channels=(4, 8, 4, 8, 8, 16), hidden=6)
    classifier = ActionClassifier(config, ("walking", "eating"), n_joints=16).eval()
    for offsets in ((0, 3, 7), (2, 2, 2)):  # K different samples; K equal ones, embedded once
        check_fid(data, classifier, offsets)


def check_fid(data: MotionDataModule, classifier: ActionClassifier, offsets: tuple[int, ...]) -> None:
    result = evaluation.evaluate_positions(
        Replay(true_futures(data), offsets), data, k=3, chunk=2, classifier=classifier
    )
    release, windows = data.load_release(), data.test_windows()
    truth = torch.from_numpy(positions.window_positions(release, windows)[:, 25:]).double()  # (W, 100, 16, 3)
    initial = positions.last_observed_orientations(release, windows)
    futures, W = true_futures(data).double(), len(windows)
    samples = torch.cat(
        [positions.protocol_positions(futures[[(i + o) % W for o in offsets]], initial=initial[i]) for i in range(W)]
    )  # (W K, 100, 16, 3)

    def fid(real: np.ndarray, fake: np.ndarray) -> float:
        mu1, mu2, s1, s2 = real.mean(0), fake.mean(0), np.cov(real, rowvar=False), np.cov(fake, rowvar=False)
        return float(((mu1 - mu2) ** 2).sum() + np.trace(s1 + s2 - 2 * scipy.linalg.sqrtm(s1 @ s2).real))

    real, fake = (position_features(classifier, x.float()).double().numpy() for x in (truth, samples))
    assert result["metrics"]["all"]["fid"] == pytest.approx(fid(real, fake), rel=1e-4, abs=1e-6)
    assert result["metrics"]["all"]["fid"] > 0  # the samples are other windows' futures
    assert (
        evaluation.evaluate_positions(Replay(true_futures(data), offsets), data, k=3)["metrics"]["all"]["fid"] is None
    )


def test_a_perfect_predictor_s_mm_errors_are_the_other_futures_distances(data):
    result = evaluation.evaluate_positions(Replay(true_futures(data), (0,)), data, k=1)
    release, windows = data.load_release(), data.test_windows()
    both = positions.window_positions(release, windows).reshape(len(windows), -1, 48).astype(np.float64)
    last, truth = both[:, 24], both[:, 25:]
    mmade = []
    for i in range(len(windows)):
        members = np.flatnonzero(np.linalg.norm(last - last[i], axis=1) < 0.5)
        mmade.append(np.mean([np.linalg.norm(truth[i] - truth[m], axis=-1).mean() for m in members]))
    # The samples are the futures up to float32 quaternions (0.1 mm).
    assert result["metrics"]["all"]["mmade"] == pytest.approx(np.mean(mmade), abs=1e-4)
    assert result["metrics"]["all"]["apd"] == 0.0


@pytest.mark.parametrize("space", ["positions", "quaternions"])
def test_a_deterministic_baseline_gives_k_equal_samples(data, space):
    one = evaluation.evaluate_positions(BaselinePredictor(ZeroVelocity(), space), data, k=1)
    many = evaluation.evaluate_positions(BaselinePredictor(ZeroVelocity(), space), data, k=5, chunk=2)
    assert many["metrics"]["all"]["apd"] == 0.0 and many["metrics"]["with_neighbours"]["apd"] == 0.0
    assert many["space"] == space
    for subset in evaluation.SUBSETS:
        for name in ("ade", "fde", "mmade", "mmfde"):
            assert many["metrics"][subset][name] == pytest.approx(one["metrics"][subset][name], rel=1e-12)
            assert many["metrics"][subset][name] > 0


def test_zero_velocity_in_positions_holds_the_last_observed_48_vector(data):
    """The literature's zero velocity: every future frame the last observed 48-vector, so its ADE
    is the mean distance of the true future's frames to that vector (numpy, from the positions)."""
    release, windows = data.load_release(), data.test_windows()
    both = positions.window_positions(release, windows).reshape(len(windows), -1, 48).astype(np.float64)
    held = np.linalg.norm(both[:, 25:] - both[:, 24:25], axis=-1)  # (W, 100)
    result = evaluation.evaluate_positions(BaselinePredictor(ZeroVelocity(), "positions"), data, k=2)
    assert result["metrics"]["all"]["ade"] == pytest.approx(held.mean(), rel=1e-6)
    assert result["metrics"]["all"]["fde"] == pytest.approx(held[:, -1].mean(), rel=1e-6)
    # The quaternions' copy repeats the last root increment: its body turns, so its errors differ.
    turning = evaluation.evaluate_positions(BaselinePredictor(ZeroVelocity(), "quaternions"), data, k=1)
    assert turning["metrics"]["all"]["ade"] != pytest.approx(result["metrics"]["all"]["ade"], rel=1e-3)


def test_the_command_records_the_baseline_s_metrics(source, tmp_path, capsys):
    out = tmp_path / "zero_velocity.json"
    argv = [
        "--baseline",
        "zero_velocity",
        "--source",
        str(source),
        "--cache-dir",
        str(tmp_path),
        "--k",
        "3",
        "--no-fid",
    ]
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        assert evaluation.main([*argv, "--out", str(out)]) == 0
    record = json.loads(out.read_text())
    assert record["command"].startswith("python -m stochmotion.evaluation.positions --baseline zero_velocity")
    assert {"commit", "machine", "source_sha256", "wall_s"} <= set(record)
    assert record["method"] == "zero_velocity" and record["k"] == 3
    assert set(record["metrics"]) == set(evaluation.SUBSETS)
    assert set(record["metrics"]["all"]) == set(evaluation.METRICS)
    assert str(out) in capsys.readouterr().out
    # Beside it, for the samples figure: the kept windows' observed, true and sampled positions.
    kept = np.load(record["samples_file"])
    assert Path(record["samples_file"]) == (tmp_path / evaluation.SAMPLES_FILE).resolve()
    n = len(evaluation.kept_windows(record["windows"]["all"]))
    assert kept["samples"].shape == (n, 3, 100, 16, 3) and kept["truth"].shape == (n, 100, 16, 3)
    np.testing.assert_allclose(kept["samples"], np.broadcast_to(kept["observed"][:, None, -1:], kept["samples"].shape))
    assert len(set(kept["windows"].tolist())) == n


def test_the_command_evaluates_a_run_of_the_protocol_only(data, tmp_path, monkeypatch, capsys):
    replay = Replay(true_futures(data), (0, 1))
    replay.checkpoint = tmp_path / "last.ckpt"  # type: ignore[attr-defined]
    monkeypatch.setattr(evaluation, "load_run", lambda run, checkpoint, source, choice: (replay, data, {}, []))
    out = tmp_path / "run.json"
    assert evaluation.main(["--run", str(tmp_path), "--k", "2", "--no-fid", "--out", str(out)]) == 0
    record = json.loads(out.read_text())
    assert record["run"] == str(tmp_path) and record["method"] == "replay"
    assert record["metrics"]["all"]["ade"] < 1e-4
    other = MotionDataModule(dataset="synthetic")
    monkeypatch.setattr(evaluation, "load_run", lambda run, checkpoint, source, choice: (replay, other, {}, []))
    assert evaluation.main(["--run", str(tmp_path), "--out", str(tmp_path / "no.json")]) == 1
    assert "not h36m_positions" in capsys.readouterr().err


def test_the_space_option_is_refused_for_a_run(tmp_path, capsys):
    with pytest.raises(SystemExit) as exit:
        evaluation.main(["--run", str(tmp_path), "--space", "quaternions", "--out", str(tmp_path / "no.json")])
    assert exit.value.code == 2 and "--space quaternions applies to --baseline" in capsys.readouterr().err
    assert not (tmp_path / "no.json").exists()
