"""Preparation and caching of a real release (SPEC 2.1, 2.2, 2.4).

`load_release` is what everything else calls: it resolves the source, computes
the cache key from the source's content hash and the preparation settings, and
either loads the cached result or prepares it. Preparation

1. finds the release's files in the source (any prefix above the layout),
2. parses each one strictly (`readers.parse_release_file`),
3. assigns each file its split: the release's own (SPEC 2.1, 2.2), or a
   protocol's subject lists (`PrepareSettings.train_subjects`, e.g. the
   position protocol of SPEC 4.4), leaving out the files the protocol does not use,
4. drops one copy of every sequence whose bytes appear in both splits
   (leakage): by default the training copy (SPEC 2.4), or the test copy where
   the protocol's training file is the genuine one (`duplicates="drop_test"`),
5. computes constant columns and normalisation statistics on the training
   split at the model's frame rate (every `downsample`-th frame: 25 Hz by default),
6. writes ``frames.npy`` (every sequence at the release's full 50 Hz rate,
   concatenated) and ``manifest.json`` into a temporary folder and renames it
   into place, so a cache folder either is complete or does not exist.

Downsampling happens on load: ``frames[phase::2]`` with phase 0 the standard
even frames and phase 1 the odd-frame copy used as training augmentation
(``downsample=1`` keeps the release's 50 Hz).
"""

from __future__ import annotations

import dataclasses
import hashlib
import json
import logging
import os
import warnings
from dataclasses import dataclass
from datetime import datetime, timezone
from pathlib import Path

import numpy as np
from tqdm.auto import tqdm

from stochmotion.data.readers import DataFormatError, parse_release_file
from stochmotion.data.releases import ReleaseLayout, SequenceInfo, release_layout
from stochmotion.data.sources import Source, open_source
from stochmotion.files import write_directory_atomically

log = logging.getLogger(__name__)

PREPARATION_VERSION = 1


class MissingFilesWarning(UserWarning):
    """Some files of a complete release are absent from the source; the rest is used."""


class LeakageWarning(UserWarning):
    """Sequences found in both splits lost one copy: the training one, or the test one."""


DUPLICATE_RULES = ("drop_train", "drop_test")


@dataclass(frozen=True)
class PrepareSettings:
    """Everything besides the source that changes what preparation produces."""

    downsample: int = 2  # 50 Hz -> 25 Hz; 1 keeps 50 Hz
    constant_threshold: float = 1e-4  # training-set std below this marks a constant column
    drop_test_duplicates: bool = True  # the leakage guard is on: one copy of a train/test duplicate goes
    # Fields added after the first version; each enters the cache key only when it differs from its
    # default (`_cache_key`), so the caches prepared before they existed keep their keys.
    train_subjects: tuple[int, ...] | None = None  # Human3.6M subject numbers; None: the release's split
    test_subjects: tuple[int, ...] | None = None  # given together with train_subjects
    excluded_sequences: tuple[str, ...] = ()  # sequence keys that neither split uses, e.g. "S11/directions_2"
    duplicates: str = "drop_train"  # which copy goes: the training one (SPEC 2.4) or, "drop_test", the test one

    def __post_init__(self) -> None:
        if (self.train_subjects is None) != (self.test_subjects is None):
            raise ValueError("train_subjects and test_subjects are given together, or neither")
        if self.train_subjects is not None and self.test_subjects is not None:
            object.__setattr__(self, "train_subjects", tuple(int(s) for s in self.train_subjects))
            object.__setattr__(self, "test_subjects", tuple(int(s) for s in self.test_subjects))
            if set(self.train_subjects) & set(self.test_subjects):
                raise ValueError(f"subjects {self.train_subjects} and {self.test_subjects} overlap")
        object.__setattr__(self, "excluded_sequences", tuple(str(key) for key in self.excluded_sequences))
        if self.duplicates not in DUPLICATE_RULES:
            raise ValueError(f"duplicates={self.duplicates!r}; expected one of {DUPLICATE_RULES}")
        if self.downsample < 1:
            raise ValueError(f"downsample={self.downsample}; expected 1 or more")

    def split_of(self, info: SequenceInfo) -> str | None:
        """The split `info` belongs to under these settings, or None when no split uses it."""
        if info.key in self.excluded_sequences:
            return None
        if self.train_subjects is None or self.test_subjects is None:
            return info.split
        number = int(info.subject.lstrip("S"))
        return "train" if number in self.train_subjects else "test" if number in self.test_subjects else None


@dataclass
class PreparedRelease:
    """A prepared release: full-rate frames per sequence plus its manifest."""

    name: str
    directory: Path
    manifest: dict
    infos: dict[str, SequenceInfo]  # key -> identity, training duplicates excluded
    _frames: np.ndarray  # (sum F, D) all sequences at full rate
    _spans: dict[str, tuple[int, int]]

    def frames(self, key: str, phase: int = 0) -> np.ndarray:
        """(F, D) release rows of `key` at the model's rate: every `downsample`-th frame from `phase`."""
        start, stop = self._spans[key]
        return self._frames[start + phase : stop : self.manifest["settings"]["downsample"]]

    def sequences(self, split: str) -> list[SequenceInfo]:
        return [info for info in self.infos.values() if info.split == split]

    @property
    def actions(self) -> tuple[str, ...]:
        """The release's actions in its canonical order."""
        return release_layout(self.name).actions

    @property
    def settings(self) -> PrepareSettings:
        """The settings the release was prepared with."""
        return PrepareSettings(**self.manifest["settings"])

    @property
    def excluded_duplicates(self) -> list[dict]:
        """The copies the leakage guard dropped: key, duplicate_of (the copy kept), split, sha256."""
        return list(self.manifest["excluded_duplicates"])

    @property
    def constant_columns(self) -> np.ndarray:
        return np.asarray(self.manifest["columns"]["constant"], dtype=np.int64)

    @property
    def used_columns(self) -> np.ndarray:
        return np.asarray(self.manifest["columns"]["used"], dtype=np.int64)

    @property
    def mean(self) -> np.ndarray:
        return np.asarray(self.manifest["statistics"]["mean"], dtype=np.float64)

    @property
    def std(self) -> np.ndarray:
        return np.asarray(self.manifest["statistics"]["std"], dtype=np.float64)


def load_release(
    name: str,
    source: str | os.PathLike,
    cache_dir: str | os.PathLike,
    settings: PrepareSettings = PrepareSettings(),
    sha256: str | None = None,
) -> PreparedRelease:
    """Load release `name` ("h36m" or "cmu") from `source`, preparing and caching it on first use."""
    layout = release_layout(name)
    cache_dir = Path(cache_dir)
    with open_source(source, cache_dir, sha256=sha256) as src:
        found = _select_files(layout, _find_release_files(layout, src), settings)
        fingerprint = src.fingerprint(sorted(found.values()))
        key = _cache_key(layout, fingerprint, settings)
        directory = cache_dir / f"{layout.name}-{key}"
        if (directory / "manifest.json").is_file() and (directory / "frames.npy").is_file():
            log.info("loading prepared %s from %s", layout.name, directory)
            return _load_prepared(directory)
        _prepare(layout, src, found, settings, fingerprint, key, directory)
    return _load_prepared(directory)


def _find_release_files(layout: ReleaseLayout, src: Source) -> dict[SequenceInfo, str]:
    """Map each release sequence found in `src` to its member path."""
    found: dict[SequenceInfo, str] = {}
    members = src.members()
    for member in members:
        info = layout.identify(member)
        if info is None:
            continue
        if info in found:
            raise DataFormatError(
                f"{src.origin}: two files hold {info.key}: {found[info]} and {member}; "
                f"expected one copy of the release laid out as {layout.expected_layout}"
            )
        found[info] = member
    if not found:
        examples = ", ".join(members[:3]) or "no files at all"
        raise DataFormatError(
            f"{src.origin}: no file matches the {layout.name} release layout; expected files "
            f"named {layout.expected_layout}, found {len(members)} files ({examples})"
        )
    return found


def _select_files(
    layout: ReleaseLayout, found: dict[SequenceInfo, str], settings: PrepareSettings
) -> dict[SequenceInfo, str]:
    """The files `settings` uses, each with its split under `settings`."""
    if settings.train_subjects is not None and layout.name != "h36m":
        raise ValueError(f"train_subjects / test_subjects apply to Human3.6M only, not {layout.name}")
    selected = {}
    for info, member in found.items():
        split = settings.split_of(info)
        if split is not None:
            selected[dataclasses.replace(info, split=split)] = member
    if not selected:
        raise DataFormatError(f"{layout.name}: no file of the source belongs to a split of {settings}")
    return selected


# The settings fields of the first version, always in the cache key.
_FIRST_SETTINGS = ("downsample", "constant_threshold", "drop_test_duplicates")


def _cache_key(layout: ReleaseLayout, fingerprint: str, settings: PrepareSettings) -> str:
    values, defaults = dataclasses.asdict(settings), dataclasses.asdict(PrepareSettings())
    description = {
        "release": layout.name,
        "version": PREPARATION_VERSION,
        "source_sha256": fingerprint,
        "settings": {
            name: value for name, value in values.items() if name in _FIRST_SETTINGS or value != defaults[name]
        },
    }
    return hashlib.sha256(json.dumps(description, sort_keys=True).encode()).hexdigest()[:16]


def _prepare(
    layout: ReleaseLayout,
    src: Source,
    found: dict[SequenceInfo, str],
    settings: PrepareSettings,
    fingerprint: str,
    key: str,
    directory: Path,
) -> None:
    infos = sorted(found, key=lambda info: info.key)
    arrays: dict[str, np.ndarray] = {}
    files = []
    for info in tqdm(infos, desc=f"preparing {layout.name}", unit="file"):
        data = src.read(found[info])
        arrays[info.key] = parse_release_file(data, layout.n_columns, src.display(found[info]))
        files.append(
            {
                "key": info.key,
                "member": found[info],
                "split": info.split,
                "frames": int(arrays[info.key].shape[0]),
                "sha256": hashlib.sha256(data).hexdigest(),
            }
        )

    excluded = _split_duplicates(files, settings.duplicates) if settings.drop_test_duplicates else []
    excluded_keys = {entry["key"] for entry in excluded}
    for entry in files:
        entry["excluded"] = entry["key"] in excluded_keys
    if excluded:
        pairs = ", ".join(f"{e['key']} (= {e['duplicate_of']})" for e in excluded)
        if settings.duplicates == "drop_train":
            what = "training sequences identical to test sequences from training, to keep test data out of training"
        else:
            what = (
                "test sequences identical to training sequences from the test set (duplicates=drop_test: "
                "the training file is the genuine take), so that no test window is seen in training"
            )
        warnings.warn(f"{layout.name}: dropped {len(excluded)} {what}: {pairs}", LeakageWarning, stacklevel=3)

    found_keys = {info.key for info in infos}
    expected = [info.key for info in layout.expected if settings.split_of(info) is not None]
    missing = [key for key in expected if key not in found_keys]
    if missing:
        warnings.warn(
            f"{layout.name}: {len(missing)} of {len(expected)} files of the complete release "
            f"are missing from {src.origin} and are skipped: {', '.join(missing)}",
            MissingFilesWarning,
            stacklevel=3,
        )

    training = [
        arrays[info.key][:: settings.downsample]
        for info in infos
        if info.split == "train" and info.key not in excluded_keys
    ]
    if not training:
        raise DataFormatError(f"{src.origin}: the {layout.name} release holds no training sequence")
    stacked = np.concatenate(training)
    mean, std = stacked.mean(axis=0), stacked.std(axis=0)
    constant = np.flatnonzero(std < settings.constant_threshold)
    used = np.flatnonzero(std >= settings.constant_threshold)

    kept = [info for info in infos if info.key not in excluded_keys]
    sequences, start = {}, 0
    for info in kept:
        stop = start + arrays[info.key].shape[0]
        sequences[info.key] = {
            "split": info.split,
            "subject": info.subject,
            "action": info.action,
            "subaction": info.subaction,
            "span": [start, stop],
        }
        start = stop
    manifest = {
        "release": layout.name,
        "preparation_version": PREPARATION_VERSION,
        "created": datetime.now(timezone.utc).isoformat(timespec="seconds"),
        "source": src.origin,
        "source_sha256": fingerprint,
        "cache_key": key,
        "settings": dataclasses.asdict(settings),
        "files": files,
        "missing_files": missing,
        "excluded_duplicates": excluded,
        "sequences": sequences,
        "columns": {
            "total": layout.n_columns,
            "used": used.tolist(),
            "constant": constant.tolist(),
            "n_used": int(used.size),
            "n_constant": int(constant.size),
        },
        "statistics": {
            "frames": int(stacked.shape[0]),
            "mean": mean.tolist(),
            "std": std.tolist(),
        },
    }
    frames = np.concatenate([arrays[info.key] for info in kept])
    write_directory_atomically(
        directory, {"frames.npy": lambda path: np.save(path, frames), "manifest.json": json.dumps(manifest, indent=1)}
    )


def _split_duplicates(files: list[dict], rule: str) -> list[dict]:
    """The files `rule` drops: those of one split whose bytes equal a file's of the other split,
    each naming the file kept ("drop_train": training copies of test files; "drop_test": the reverse)."""
    dropped, kept = ("train", "test") if rule == "drop_train" else ("test", "train")
    kept_by_hash = {entry["sha256"]: entry["key"] for entry in files if entry["split"] == kept}
    return [
        {
            "key": entry["key"],
            "duplicate_of": kept_by_hash[entry["sha256"]],
            "split": dropped,
            "sha256": entry["sha256"],
        }
        for entry in files
        if entry["split"] == dropped and entry["sha256"] in kept_by_hash
    ]


def _load_prepared(directory: Path) -> PreparedRelease:
    manifest = json.loads((directory / "manifest.json").read_text())
    frames = np.load(directory / "frames.npy")
    infos = {
        key: SequenceInfo(key, entry["split"], entry["subject"], entry["action"], entry["subaction"])
        for key, entry in manifest["sequences"].items()
    }
    spans = {key: tuple(entry["span"]) for key, entry in manifest["sequences"].items()}
    return PreparedRelease(manifest["release"], directory, manifest, infos, frames, spans)
