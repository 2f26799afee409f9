"""What the position protocol's data is on one copy of the release (SPEC 4.5), measured.

    python -m stochmotion.data facts --dataset h36m_positions --source h3.6m.zip \
        --out reports/position_protocol/facts.json

`position_facts` gives, as one JSON-ready mapping: the test windows per subject against the
complete release's (`COMPLETE_RELEASE_WINDOWS`), the test sequences without windows and why,
the duplicates, the multimodal sets (SPEC 4.4) on the integrated root and read frame by frame,
the root's per-frame rotation increments and the bone lengths of the 17 joints. `recorded` adds
the command, the git commit and the machine. docs/templates/position_data.md reads the file, so
that every number of reports/position_protocol/DATA.md is one of these.
"""

from __future__ import annotations

import json
from collections import defaultdict
from pathlib import Path

import numpy as np

from stochmotion.data import positions
from stochmotion.data.prepare import PreparedRelease
from stochmotion.data.releases import release_layout
from stochmotion.files import write_text_atomically
from stochmotion.project import code_changes, git_state, machine

#: the protocol's test windows on the complete release, per subject (literature/position_protocol.md)
COMPLETE_RELEASE_WINDOWS = {"S9": 3041, "S11": 2127}  # 5168 in all
#: windows without a neighbour that the protocol's papers report on the D3 positions ("about")
COMPLETE_RELEASE_ALONE = 73
#: why a test sequence of the complete release has no windows here
MISSING, DUPLICATE, NOT_PROTOCOL = "missing", "duplicate", "not_protocol"
REASONS = {
    MISSING: "missing from the source",
    DUPLICATE: "a byte copy of a training take: dropped from the test set (duplicates=drop_test)",
    NOT_PROTOCOL: "not a protocol sequence: neither split uses it",
}


def position_facts(release: PreparedRelease) -> dict:
    """The measured facts of `release` (prepared with `positions.SETTINGS`), JSON-ready."""
    windows = positions.protocol_windows(release)
    truth = positions.multimodal_ground_truth(positions.last_observed_poses(release, windows))
    # Each window's last observed row, its root increment read as the orientation.
    last_rows = np.stack([release.frames(w.key)[w.last_observed] for w in windows])  # (W, 99)
    frame_by_frame = positions.protocol_positions(last_rows[:, None], root="relative")  # (W, 1, 16, 3)
    crowded = positions.multimodal_ground_truth(frame_by_frame.reshape(len(windows), positions.N_VALUES).numpy())
    counts = positions.window_counts(windows)
    complete = {**COMPLETE_RELEASE_WINDOWS, "all": sum(COMPLETE_RELEASE_WINDOWS.values())}
    here = {subject: counts.get(subject, 0) for subject in COMPLETE_RELEASE_WINDOWS} | {"all": len(windows)}
    return {
        "release": release.name,
        "source_sha256": release.manifest["source_sha256"],
        "protocol": {
            "observed": positions.N_OBSERVED,
            "predicted": positions.N_PREDICTED,
            "stride": positions.WINDOW_STRIDE,
            "threshold": positions.MULTIMODAL_THRESHOLD,
            "complete_release": {"windows": complete, "alone": COMPLETE_RELEASE_ALONE},
        },
        "windows": here,
        "windows_short": {subject: complete[subject] - n for subject, n in here.items()},
        "test_sequences": _test_sequences(release, windows),
        "duplicates_dropped": [
            {"key": e["key"], "duplicate_of": e["duplicate_of"], "split": e["split"]}
            for e in release.excluded_duplicates
        ],
        "duplicates_in_training": _training_duplicates(release),
        "multimodal": {
            "windows": len(truth.sets),
            "alone": truth.n_alone,
            "with_neighbours": truth.n_with_neighbours,
            "set_size": _sizes(truth.sizes),
            "frame_by_frame": {"alone": crowded.n_alone, "set_size": _sizes(crowded.sizes)},
        },
        "root_increment_rad": _root_increments(release),
        "bones_mm": _bones(release),
    }


def _test_sequences(release: PreparedRelease, windows: list[positions.PositionWindow]) -> dict:
    """The complete release's test sequences of the protocol's test subjects: how many have
    windows here, and those that have none, by reason."""
    layout, settings = release_layout(release.name), release.settings
    expected = [info for info in layout.expected if settings.split_of(info) == "test"]
    test_subjects = {f"S{subject}" for subject in settings.test_subjects or ()}
    absent = {
        MISSING: [info.key for info in expected if info.key in release.manifest["missing_files"]],
        DUPLICATE: [e["key"] for e in release.excluded_duplicates if e["split"] == "test"],
        NOT_PROTOCOL: [
            info.key
            for info in layout.expected
            if info.key in settings.excluded_sequences and info.subject in test_subjects
        ],
    }
    return {
        "expected": len(expected),
        "with_windows": len({window.key for window in windows}),
        "absent": {
            reason: {"reason": REASONS[reason], "count": len(keys), **_named(sorted(keys, key=_subject_order))}
            for reason, keys in absent.items()
        },
    }


def _subject_order(key: str) -> tuple[int, str]:
    """S9 before S11, then by file stem."""
    subject, stem = key.split("/")
    return int(subject[1:]), stem


def _named(keys: list[str]) -> dict:
    """The keys, and as one line for a template (the fill shows no lists)."""
    return {"sequences": keys, "named": ", ".join(keys) or "none"}


def _training_duplicates(release: PreparedRelease) -> dict:
    """The training files whose bytes equal another training file's: each take counts twice in
    training (no test data is involved)."""
    groups: dict[str, list[str]] = defaultdict(list)
    for entry in release.manifest["files"]:
        if entry["split"] == "train" and not entry["excluded"]:
            groups[entry["sha256"]].append(entry["key"])
    copies = sorted(sorted(keys, key=_subject_order) for keys in groups.values() if len(keys) > 1)
    return {"groups": copies, "count": len(copies), "named": ", ".join(" = ".join(keys) for keys in copies) or "none"}


def _sizes(sizes: np.ndarray) -> dict:
    return {"mean": float(sizes.mean()), "median": float(np.median(sizes)), "max": int(sizes.max())}


def _root_increments(release: PreparedRelease) -> dict:
    """The root rotation's per-frame angle (the norm of columns 3-5) over every frame after frame 0
    of every kept sequence, and the largest value at frame 0 (zero: the release's increments start there)."""
    keys = list(release.infos)
    angles = np.concatenate([np.linalg.norm(release.frames(key)[1:, 3:6], axis=1) for key in keys])
    first = max(float(np.abs(release.frames(key)[0, 3:6]).max()) for key in keys)
    return {
        "frames": int(angles.size),
        "median": float(np.median(angles)),
        "p99": float(np.quantile(angles, 0.99)),
        "frame_0_max": first,
    }


def _bones(release: PreparedRelease) -> dict:
    """The 16 bones, by joint name: at rest and their range over every frame of the release, in mm."""
    bones = positions.bone_lengths(sequences=[release.frames(key) for key in release.infos])
    return {
        bone.name: {
            "joint": bone.joint,
            "parent": positions.NAMES[bone.parent],
            "rest": 1000 * bone.rest,
            "min": 1000 * (bone.low if bone.low is not None else bone.rest),
            "max": 1000 * (bone.high if bone.high is not None else bone.rest),
        }
        for bone in bones
    }


def short_commit(git: dict) -> str | None:
    """`git_state()`'s commit, 7 hex digits, with "-dirty" when code differs from it (`code_changes`)."""
    if not git.get("commit"):
        return None
    dirty = bool(code_changes(git.get("changed_files", [])))
    return git["commit"][:7] + ("-dirty" if dirty else "")


def recorded(facts: dict, command: str) -> dict:
    """`facts` with how they were made: the command, the git commit and the machine first."""
    return {"command": command, "commit": short_commit(git_state()), "machine": machine(), **facts}


def write_facts(record: dict, path: str | Path) -> Path:
    """The record as JSON, written atomically: a reader sees it whole or not at all."""
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    return write_text_atomically(path, json.dumps(record, indent=1) + "\n")
