"""The position protocol's data (SPEC 4.4) on a miniature release built by the tests."""

from __future__ import annotations

import csv
import json
import warnings
from pathlib import Path

import numpy as np
import pytest
import torch
import torch.nn.functional as F
from conftest import release_rows, write_release
from hydra import compose, initialize_config_dir
from hydra.utils import instantiate
from position_release import ACTIONS, miniature_files

from stochmotion import geometry as g
from stochmotion.data import position_facts, positions
from stochmotion.data.__main__ import main as data_cli
from stochmotion.data.datamodule import MotionDataModule, release_rows_to_quat
from stochmotion.data.position_kinematics import kinematic_subset
from stochmotion.data.prepare import LeakageWarning, MissingFilesWarning, PrepareSettings, load_release
from stochmotion.data.protocols import standard_windows
from stochmotion.skeleton import H36M_SKELETON

CONF = str(Path(__file__).resolve().parents[2] / "conf")


@pytest.fixture(scope="module")
def miniature(tmp_path_factory) -> tuple[Path, dict[str, np.ndarray]]:
    files = miniature_files()
    return write_release(tmp_path_factory.mktemp("src"), files, as_zip=True, prefix="h3.6m/dataset/"), files


@pytest.fixture(scope="module")
def release(miniature, tmp_path_factory):
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        return load_release("h36m", miniature[0], tmp_path_factory.mktemp("cache"), positions.SETTINGS)


def expected_windows(files: dict[str, np.ndarray]) -> list[tuple[str, str, int]]:
    """(subject, stem, start) of the protocol on `files`: present test sequences, S9 first."""
    kept = [
        name[:-4]
        for name in files
        if name.startswith(("S9/", "S11/")) and name not in ("S11/directions_2.txt", "S11/sittingdown_2.txt")
    ]
    kept.sort(key=lambda key: (int(key.split("/")[0][1:]), key))
    return [
        (key.split("/")[0], key.split("/")[1], start)
        for key in kept
        for start in range(0, len(files[f"{key}.txt"]) - 125, 25)
    ]


# ------------------------------------------------------------------------------------ positions
def test_protocol_positions_are_the_kept_joints_relative_to_the_root():
    rows = torch.from_numpy(release_rows(40, 99, 3))
    per_frame = positions.protocol_positions(rows, root="relative")
    assert per_frame.shape == (40, 16, 3) and per_frame.dtype == torch.float64
    world = H36M_SKELETON.forward_kinematics_expmap(rows, use_root_translation=True)  # (40, 32, 3)
    torch.testing.assert_close(per_frame, world[:, list(positions.JOINTS[1:])] - world[:, :1])
    # The shoulders (11, 14), re-attached to the thorax (8), stay where forward kinematics puts them.
    for shoulder in (11, 14):
        distance = (per_frame[:, shoulder - 1] - per_frame[:, 7]).norm(dim=-1)
        np.testing.assert_allclose(distance, 0.151034226, atol=1e-5)
    with pytest.raises(ValueError, match="release rows or"):
        positions.protocol_positions(torch.zeros(5, 17, 3))


def test_the_root_rotation_is_integrated_along_the_frames():
    rows = torch.from_numpy(release_rows(30, 99, 4))
    absolute, orientation = rows.clone(), torch.eye(3, dtype=torch.float64)
    for f in range(len(rows)):  # R_f = increment_f R_{f-1}, written in the root's columns
        orientation = g.expmap_to_rotmat(rows[f, 3:6]) @ orientation
        absolute[f, 3:6] = g.quat_to_expmap(g.rotmat_to_quat(orientation))
    integrated = positions.protocol_positions(rows)
    expected = positions.protocol_positions(absolute, root="relative")
    # To the Rodrigues formula's eps (SPEC 2.3) that the round trip through an exp map adds.
    torch.testing.assert_close(integrated, expected, atol=1e-6, rtol=0)
    # A window's future continues from the orientation at its last observed frame.
    before = positions.root_orientations(g.expmap_to_rotmat(rows[:, 3:6]))[9]
    torch.testing.assert_close(positions.protocol_positions(rows[10:], initial=before), integrated[10:])
    from_quat = positions.protocol_positions(release_rows_to_quat(rows.numpy()).double())
    torch.testing.assert_close(from_quat, integrated, atol=1e-5, rtol=0)  # float32 quaternions
    batch = positions.protocol_positions(torch.stack([rows[10:], rows[10:]]), initial=before)
    torch.testing.assert_close(batch[1], integrated[10:])


def test_the_config_builds_the_protocol_s_data_module_at_50_hz(miniature, tmp_path):
    source, files = miniature
    overrides = ["data=h36m_positions", f"data.source={source}", f"paths.cache_dir={tmp_path}"]
    with initialize_config_dir(config_dir=CONF, version_base="1.3"):
        cfg = compose(config_name="evaluate", overrides=overrides)
        assert cfg.data.val_fraction == 0.1  # the last 10 % of every training sequence
        assert cfg.data.root_rotation == "relative"  # tests/data/test_root_rotation.py
        # Half, so that the miniature's short sequences hold windows of 125 frames on both sides;
        # the release's root increments, so that the windows are the release's quaternions.
        small = ["data.batch_size=4", "data.windows_per_epoch=8", "data.val_fraction=0.5"]
        small.append("data.root_rotation=increments")
        cfg = compose(config_name="evaluate", overrides=overrides + small)
    module = instantiate(cfg.data)
    assert isinstance(module, MotionDataModule) and module.dataset == "h36m_positions"
    assert module.settings == positions.SETTINGS and module.skeleton is H36M_SKELETON
    assert (module.n_observed, module.n_predicted) == (25, 100)
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        module.setup("fit")
    batch = next(iter(module.train_dataloader()))
    assert batch["observed"].shape == (4, 25, 32, 4) and batch["future"].shape == (4, 100, 32, 4)
    train = {s.key: s for s in module.train_set.sequences}
    val = {s.key: s for s in module.val_set.sequences}
    assert {key.split("/")[0] for key in train} == {"S1", "S5", "S6", "S7", "S8"}
    assert {key.split("/")[0] for key in val} == {"S1", "S5", "S6", "S7", "S8"}
    assert "S5/sittingdown_2" in train  # the genuine take stays in training
    raw = files["S1/walking_1.txt"]
    quat = release_rows_to_quat(module.release.frames("S1/walking_1"))
    assert len(quat) == len(raw)  # 50 Hz: every frame of the release
    split = len(quat) - round(0.5 * len(quat))
    torch.testing.assert_close(train["S1/walking_1"].quat, quat[:split])
    torch.testing.assert_close(val["S1/walking_1@tail"].quat, quat[split:])

    windows = module.test_windows()
    assert [(w.subject, w.sequence, w.start) for w in windows] == expected_windows(files)
    test_batch = next(iter(module.test_dataloader()))
    assert test_batch["observed"].shape == (4, 25, 32, 4) and test_batch["future"].shape == (4, 100, 32, 4)
    first = windows[0]
    sequence = release_rows_to_quat(module.release.frames(first.key))
    torch.testing.assert_close(test_batch["observed"][0], sequence[first.start : first.start + 25])
    torch.testing.assert_close(test_batch["future"][0], sequence[first.start + 25 : first.start + 125])
    assert test_batch["window"].tolist() == [0, 1, 2, 3]


def test_options_that_do_not_fit_are_errors(tmp_path):
    with pytest.raises(ValueError, match="odd frames of a 2x downsampling"):
        MotionDataModule(dataset="h36m_positions", source="x.zip", downsample=1, odd_frame_augmentation=True)
    with pytest.raises(ValueError, match="not to the synthetic data"):
        MotionDataModule(dataset="synthetic", downsample=1)
    with pytest.raises(ValueError, match="given together"):
        PrepareSettings(train_subjects=(1, 5))
    with pytest.raises(ValueError, match="duplicates='keep_both'"):
        PrepareSettings(duplicates="keep_both")
    with pytest.raises(ValueError, match="its test windows are the standard ones"):
        MotionDataModule(dataset="h36m", source="x.zip").test_windows()


# ------------------------------------------------------------------------------ leakage guard
def test_the_test_copy_of_a_duplicate_leaves_the_test_set_loudly(miniature, tmp_path):
    with pytest.warns(LeakageWarning, match=r"from the test set.*S11/sittingdown_2 \(= S5/sittingdown_2\)"):
        release = load_release("h36m", miniature[0], tmp_path / "cache", positions.SETTINGS)
    assert "S11/sittingdown_2" not in release.infos and release.infos["S5/sittingdown_2"].split == "train"
    dropped = [(e["key"], e["duplicate_of"], e["split"]) for e in release.excluded_duplicates]
    assert dropped == [("S11/sittingdown_2", "S5/sittingdown_2", "test")]
    assert next(f for f in release.manifest["files"] if f["key"] == "S11/sittingdown_2")["excluded"]
    assert release.manifest["settings"]["duplicates"] == "drop_test"
    absent = positions.absent_test_sequences(release)
    assert {key: reason for key, reason in absent.items() if key.split("/")[1][:-2] in ACTIONS} == {
        "S9/walking_2": "missing from the source",
        "S11/sittingdown_2": "dropped from the test set: a copy of S5/sittingdown_2",
    }
    # The release's own split keeps its rule: S5 is the test subject, S11's copy leaves training.
    with pytest.warns(LeakageWarning, match=r"from training.*S11/sittingdown_2 \(= S5/sittingdown_2\)"):
        standard = load_release("h36m", miniature[0], tmp_path / "cache")
    assert "S11/sittingdown_2" not in standard.infos and standard.infos["S5/sittingdown_2"].split == "test"


def test_the_protocol_s_splits_and_the_sequence_it_leaves_out(release):
    assert {info.subject for info in release.sequences("train")} == {"S1", "S5", "S6", "S7", "S8"}
    assert {info.subject for info in release.sequences("test")} == {"S9", "S11"}
    assert "S11/directions_2" not in release.infos and "S11/directions_1" in release.infos
    missing = [key for key in release.manifest["missing_files"] if key.split("/")[1][:-2] in ACTIONS]
    assert missing == ["S9/walking_2"]  # S11/directions_2 is not expected
    assert release.settings == positions.SETTINGS
    assert standard_windows(release) == {}  # S5 trains here: no standard S5 test windows


def test_missing_files_are_counted_against_the_protocol_s_files(miniature, tmp_path):
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always")
        load_release("h36m", miniature[0], tmp_path / "cache", positions.SETTINGS)
    missing = [str(w.message) for w in caught if issubclass(w.category, MissingFilesWarning)]
    assert len(missing) == 1 and " of 209 files " in missing[0] and "directions_2" not in missing[0]


# ------------------------------------------------------------------------------- test windows
def test_windows_start_every_25_frames_of_the_present_test_sequences(release, miniature):
    files = miniature[1]
    windows = positions.protocol_windows(release)
    assert [(w.subject, w.sequence, w.start) for w in windows] == expected_windows(files)
    counts = positions.window_counts(windows)
    assert list(counts) == ["S9", "S11"] and sum(counts.values()) == len(windows)
    assert sum(len(range(0, len(files[f"{w}.txt"]) - 125, 25)) for w in {x.key for x in windows}) == len(windows)

    arrays = positions.window_positions(release, windows)
    assert arrays.shape == (len(windows), 125, 16, 3) and arrays.dtype == np.float32
    window = windows[-1]
    sequence = positions.protocol_positions(release.frames(window.key)).numpy()
    np.testing.assert_allclose(arrays[-1], sequence[window.start : window.start + 125], atol=1e-6)
    last = positions.last_observed_poses(release, windows)
    assert last.shape == (len(windows), 48)
    np.testing.assert_allclose(last, arrays[:, 24].reshape(-1, 48), atol=1e-6)
    initial = positions.last_observed_orientations(release, windows[-1:])
    future = positions.protocol_positions(release.frames(window.key)[window.future_start :][:100], initial=initial[0])
    np.testing.assert_allclose(future.numpy(), arrays[-1, 25:], atol=1e-6)


def test_a_release_at_25_hz_is_refused(small_h36m, tmp_path):
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        release = load_release("h36m", small_h36m, tmp_path / "cache")
    with pytest.raises(ValueError, match="1/2 of 50 Hz"):
        positions.protocol_windows(release)


def test_the_windows_command_exports_them_and_names_the_absent_sequences_once(miniature, tmp_path, capsys):
    source, files = miniature
    out = tmp_path / "windows.csv"
    args = ["windows", "--dataset", "h36m_positions", "--source", str(source), "--cache-dir", str(tmp_path)]
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        assert data_cli([*args, "--out", str(out)]) == 0
    printed = capsys.readouterr().out
    with open(out, newline="") as handle:
        rows = list(csv.DictReader(handle))
    assert list(rows[0]) == ["subject", "sequence", "start"]
    assert [(r["subject"], r["sequence"], int(r["start"])) for r in rows] == expected_windows(files)
    assert printed.count("S9/walking_2") == 1 and printed.count("S11/sittingdown_2") == 1
    assert printed.count("S11/eating_1") == 1 and "S1/eating_1" not in printed  # test sequences only
    assert f"{len(rows)} windows" in printed


# ------------------------------------------------------------------------------- multimodal
def test_multimodal_sets_hold_the_windows_within_the_threshold():
    poses = np.zeros((4, 48))
    poses[:, 0] = (0.0, 0.3, 0.6, 5.0)
    truth = positions.multimodal_ground_truth(poses, threshold=0.5)
    assert [members.tolist() for members in truth.sets] == [[0, 1], [0, 1, 2], [1, 2], [3]]
    assert (truth.n_alone, truth.n_with_neighbours) == (1, 3)
    assert truth.sizes.tolist() == [2, 3, 2, 1]


def test_multimodal_sets_on_the_miniature_are_reflexive_and_symmetric(release):
    windows = positions.protocol_windows(release)
    truth = positions.multimodal_ground_truth(positions.last_observed_poses(release, windows), chunk=7)
    assert len(truth.sets) == len(windows)
    member = {(i, int(j)) for i, members in enumerate(truth.sets) for j in members}
    assert all((i, i) in member for i in range(len(windows)))
    assert all((j, i) in member for i, j in member)
    assert truth.n_alone + truth.n_with_neighbours == len(windows)


# ------------------------------------------------------------------------------ bone lengths
def test_bone_lengths_are_constant_and_those_of_the_skeleton(capsys):
    rows = [release_rows(60, 99, seed) for seed in (1, 2)]
    bones = positions.bone_lengths(sequences=rows)
    assert [bone.parent for bone in bones] == list(positions.PARENTS[1:])
    offsets = H36M_SKELETON.offsets.norm(dim=-1)
    for bone in bones:
        assert bone.low is not None and bone.high is not None
        if bone.name == "spine":  # spans joint 11 (0.1 mm): its length moves by at most that
            assert bone.rest == pytest.approx(0.1e-3 + 0.233383263)
            assert bone.high - bone.low <= 0.2e-3 + 1e-12
        else:
            assert bone.rest == pytest.approx(float(offsets[positions.JOINTS[bone.joint]]), abs=1e-12)
            # The SPEC's Rodrigues formula normalises the axis by |r| + eps, so its rotations are
            # orthogonal to about 1e-9 m on a bone: constant to a micrometre.
            assert bone.high - bone.low < 1e-6
    table = positions.bone_length_table(bones)
    assert table.count("\n") == 18 and "| 11 | left shoulder | 8 (thorax) | 151.03 |" in table
    assert data_cli(["bones"]) == 0
    assert "| 16 | right wrist | 15 (right elbow) | 251.73 |" in capsys.readouterr().out


# ------------------------------------------------------------------------------------- facts
def _alone(poses: np.ndarray, threshold: float = 0.5) -> tuple[int, np.ndarray]:
    """Windows without a neighbour and the set sizes, from every pairwise difference."""
    distance = np.sqrt(((poses[:, None] - poses[None]) ** 2).sum(-1))  # (W, W)
    sizes = (distance < threshold).sum(1)
    return int((sizes == 1).sum()), sizes


def test_the_facts_are_those_measured_on_the_files(release, miniature, tmp_path):
    files = miniature[1]
    facts = position_facts.position_facts(release)
    kept = expected_windows(files)
    test_keys = {f"{subject}/{stem}" for subject, stem, _ in kept}
    per_subject = {
        subject: sum(len(range(0, len(files[f"{key}.txt"]) - 125, 25)) for key in test_keys if key.startswith(subject))
        for subject in ("S9/", "S11/")
    }
    assert facts["windows"] == {"S9": per_subject["S9/"], "S11": per_subject["S11/"], "all": len(kept)}
    assert facts["protocol"]["complete_release"]["windows"] == {"S9": 3041, "S11": 2127, "all": 5168}
    assert facts["windows_short"]["all"] == 5168 - len(kept)

    sequences = facts["test_sequences"]
    absent = sequences["absent"]
    # The complete release's 59 test sequences: S9's 30 and S11's 29 (directions_2 is no protocol sequence).
    assert (sequences["expected"], sequences["with_windows"]) == (59, len(test_keys))
    assert absent["duplicate"]["sequences"] == ["S11/sittingdown_2"]
    assert absent["not_protocol"]["sequences"] == ["S11/directions_2"]
    assert "S9/walking_2" in absent["missing"]["sequences"] and absent["missing"]["count"] == 59 - len(test_keys) - 1
    assert absent["missing"]["named"] == ", ".join(absent["missing"]["sequences"])
    assert facts["duplicates_dropped"] == [
        {"key": "S11/sittingdown_2", "duplicate_of": "S5/sittingdown_2", "split": "test"}
    ]
    assert facts["duplicates_in_training"] == {"groups": [], "count": 0, "named": "none"}

    windows = positions.protocol_windows(release)
    integrated = {key: positions.protocol_positions(files[f"{key}.txt"]).numpy() for key in test_keys}
    alone, sizes = _alone(np.stack([integrated[w.key][w.last_observed].reshape(48) for w in windows]))
    by_frame = [
        positions.protocol_positions(files[f"{w.key}.txt"][w.last_observed][None], root="relative") for w in windows
    ]
    alone_by_frame, _ = _alone(np.stack([frame.reshape(48).numpy() for frame in by_frame]))
    multimodal = facts["multimodal"]
    assert (multimodal["windows"], multimodal["alone"], multimodal["with_neighbours"]) == (
        len(kept),
        alone,
        len(kept) - alone,
    )
    assert multimodal["set_size"] == pytest.approx(
        {"mean": sizes.mean(), "median": np.median(sizes), "max": sizes.max()}
    )
    assert multimodal["frame_by_frame"]["alone"] == alone_by_frame

    rows = [files[f"{key}.txt"] for key in release.infos]
    angles = np.concatenate([np.linalg.norm(r[1:, 3:6], axis=1) for r in rows])
    root = facts["root_increment_rad"]
    assert root["frames"] == sum(len(r) - 1 for r in rows)
    assert root["median"] == pytest.approx(np.median(angles), abs=1e-6)
    assert root["p99"] == pytest.approx(np.quantile(angles, 0.99), abs=1e-6)
    assert root["frame_0_max"] == pytest.approx(max(np.abs(r[0, 3:6]).max() for r in rows), abs=1e-6)

    bones = facts["bones_mm"]
    assert list(bones) == list(positions.NAMES[1:])
    offsets = 1000 * H36M_SKELETON.offsets.norm(dim=-1)
    assert bones["right knee"]["rest"] == pytest.approx(float(offsets[positions.JOINTS[2]]))
    assert bones["right knee"]["parent"] == "right hip" and bones["right knee"]["joint"] == 2
    assert all(bone["min"] <= bone["rest"] + 1e-9 and bone["max"] >= bone["min"] for bone in bones.values())

    # The command writes them with how they were made.
    out = tmp_path / "facts.json"
    args = ["facts", "--dataset", "h36m_positions", "--source", str(miniature[0]), "--cache-dir", str(tmp_path)]
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        assert data_cli([*args, "--out", str(out)]) == 0
    written = json.loads(out.read_text())
    assert list(written)[:3] == ["command", "commit", "machine"]
    assert written["command"].startswith("python -m stochmotion.data facts --dataset h36m_positions")
    assert {key: written[key] for key in facts} == json.loads(json.dumps(facts))


def test_the_windows_export_refuses_a_path_that_is_not_csv(tmp_path, capsys):
    from stochmotion.data.__main__ import main

    out = tmp_path / "windows.json"
    assert (
        main(["windows", "--dataset", "h36m_positions", "--source", str(tmp_path / "absent.zip"), "--out", str(out)])
        == 1
    )
    assert "written as CSV" in capsys.readouterr().err and not out.exists()


@pytest.mark.parametrize("kind", ["quaternions", "rows"])
def test_the_kept_joints_chain_gives_the_whole_skeleton_s_positions_bit_for_bit(kind):
    skeleton = H36M_SKELETON
    generator = torch.Generator().manual_seed(3)
    if kind == "quaternions":
        motion = F.normalize(torch.randn(2, 7, skeleton.n_joints, 4, dtype=torch.float64, generator=generator), dim=-1)
        rotations = g.quat_to_rotmat(motion)
    else:
        motion = 0.4 * torch.randn(2, 7, 3 + 3 * skeleton.n_joints, dtype=torch.float64, generator=generator)
        rotations = g.expmap_to_rotmat(motion[..., 3:].unflatten(-1, (skeleton.n_joints, 3)))
    initial = g.expmap_to_rotmat(torch.tensor([[0.1, -0.7, 0.2], [0.0, 2.0, 0.3]], dtype=torch.float64))
    root = positions.root_orientations(rotations[..., 0, :, :], initial)
    whole = skeleton.forward_kinematics_rotmat(torch.cat((root.unsqueeze(-3), rotations[..., 1:, :, :]), dim=-3))
    kept = whole[..., list(positions.JOINTS), :]
    expected = (kept - kept[..., :1, :])[..., 1:, :]
    assert torch.equal(positions.protocol_positions(motion, initial=initial), expected)
    subset, chain, where = kinematic_subset(skeleton)
    assert len(chain) < skeleton.n_joints and [chain[i] for i in where] == list(positions.JOINTS)
