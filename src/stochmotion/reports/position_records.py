"""The position protocol's records (SPEC 4.4): what `python -m stochmotion.evaluation.positions`
writes, one `position_protocol.json` per run and per baseline, read back for the table.

`read_records` reads and checks them (a record that cannot be used is a `RecordError` naming
its file); `seed_text`, `machine_text` and `source_line` say where a record came from;
`samples_entries` finds the kept samples of the samples figure beside the live records.
"""

from __future__ import annotations

import json
from collections.abc import Sequence
from pathlib import Path

from stochmotion import methods
from stochmotion.data.root_rotation import recorded_representation, short_representation
from stochmotion.files import shown
from stochmotion.reports import classifiers
from stochmotion.training.rundir import POSITIONS_FILE


class RecordError(ValueError):
    """A record that cannot be used; the message names its file."""


def _problem(record: object) -> str | None:
    """What makes a record unusable, or None."""
    if not isinstance(record, dict):
        return "not a JSON object"
    if not isinstance(record.get("method"), str) or not record["method"]:
        return 'no "method"'
    metrics = record.get("metrics")
    if not isinstance(metrics, dict) or not isinstance(metrics.get("all"), dict):
        return 'no "metrics": {"all": {...}}'
    for subset, values in metrics.items():
        if values is not None and not isinstance(values, dict):
            return f'"metrics.{subset}" is {values!r}, not an object of metrics'
        for name, value in (values or {}).items():
            if value is not None and (isinstance(value, bool) or not isinstance(value, (int, float))):
                return f'"metrics.{subset}.{name}" is {value!r}, not a number or null'
    seed = record.get("training_seed")
    if seed is not None and (isinstance(seed, bool) or not isinstance(seed, int)):
        return f'"training_seed" is {seed!r}, not an integer or null'
    windows = record.get("windows")
    if windows is not None and not (isinstance(windows, dict) and isinstance(windows.get("all"), int)):
        return f'"windows" is {windows!r}, not {{"all": <count>, ...}}'
    return None


def read_records(folder: Path) -> list[dict]:
    """The records below `folder` (every `position_protocol.json`, by path: a run's or a baseline
    folder's, as `stochmotion.reports.archive.archive_positions` keeps them), each with its file
    as "path", its "representation" under today's name (`root_rotation.recorded_representation`);
    [] for none or no folder.

    Raises RecordError, naming the file, for a record that is not JSON, lacks "method" or
    "metrics.all", or holds a metric that is neither a number nor null.
    """
    records = []
    for path in sorted(Path(folder).rglob(POSITIONS_FILE)):
        try:
            record = json.loads(path.read_text())
        except (OSError, UnicodeDecodeError, json.JSONDecodeError) as error:
            raise RecordError(f"{path}: not a readable JSON record ({error})") from error
        problem = _problem(record)
        if problem:
            raise RecordError(f"{path}: {problem}")
        if "representation" in record:  # today's name for a record made before the root's rotation was an option
            record["representation"] = recorded_representation(record["representation"])
        records.append({**record, "path": Path(path)})
    return records


def machine_text(machine: object) -> str:
    """A record's "machine" in a few words: CPU (cores), GPU when named, torch."""
    if not isinstance(machine, dict):
        return str(machine) if machine else "machine not recorded"
    cores = f" ({machine['cpu_count']} cores)" if machine.get("cpu_count") else ""
    parts = [f"{machine.get('cpu') or machine.get('machine') or 'CPU not recorded'}{cores}"]
    parts += [str(machine[k]) for k in ("gpu", "device") if machine.get(k)]
    return ", ".join(parts + ([f"torch {machine['torch']}"] if machine.get("torch") else []))


def seed_text(record: dict) -> str:
    """A record's training seed: the number, "untrained" (null) or "seed not recorded" (absent)."""
    if "training_seed" not in record:
        return "seed not recorded"
    return "untrained" if record["training_seed"] is None else str(record["training_seed"])


def source_line(record: dict) -> str:
    """How a record was made: its file, training seed, command, commit and machine."""
    return (
        f"`{shown(record['path'])}` (training seed: {seed_text(record)}): "
        f"`{record.get('command') or 'command not recorded'}`, commit {record.get('commit') or '?'}, "
        f"{machine_text(record.get('machine'))}"
    )


def samples_entries(records: Sequence[dict]) -> tuple[list[tuple[str, Path]], list[str]]:
    """(entries, missing): (label, samples file) of each method and representation's lowest training
    seed whose kept samples are on this machine, in the table's order, and the labels of those
    whose samples are not. The samples hold poses, so they stay beside the runs and are never
    archived: on another machine, or once a run's folder is gone, there are none."""
    chosen: dict[tuple, tuple] = {}
    for record in records:
        key = (methods.label(record["method"]), record.get("representation") or "")
        seed = record.get("training_seed")
        order = -1 if seed is None else int(seed)
        if key not in chosen or order < chosen[key][0]:
            chosen[key] = (order, Path(record.get("samples_file") or ""))
    # A row is its method's short label ("Yan et al."), with the representation only where one
    # method has rows of two (the figure's row labels have little room).
    labels = [label for label, _ in chosen]
    named = [
        (label.split(" (")[0] + (f", {short_representation(representation)}" if labels.count(label) > 1 else ""), path)
        for (label, representation), (_, path) in sorted(chosen.items())
    ]
    return [(n, p) for n, p in named if p.is_file()], [n for n, p in named if not p.is_file()]


def classifier_of(record: dict) -> tuple | None:
    """The FID classifier a record names (`classifiers.identity`), or None."""
    return classifiers.identity(record.get("fid_classifier"))


def other_classifiers(records: Sequence[dict]) -> list[dict]:
    """The records whose FID comes from another classifier than the one most records name (on a
    tie, the first record's in the order given), or that name none where others do: their FIDs
    cannot stand beside the others'."""
    with_fid = [r for r in records if (r.get("metrics") or {}).get("all", {}).get("fid") is not None]
    if not with_fid:
        return []
    kinds = [classifier_of(r) for r in with_fid]
    shared = classifiers.majority(kinds)
    return [r for r, kind in zip(with_fid, kinds) if not classifiers.same(kind, shared)]
