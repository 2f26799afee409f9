"""Command line for the data layer.

    python -m stochmotion.data prepare --dataset h36m --source ../shared/data/h3.6m.zip
    python -m stochmotion.data windows --dataset cmu --source cmu_mocap.zip --out windows.csv
    python -m stochmotion.data windows --dataset h36m_positions --source h3.6m.zip --out windows.csv
    python -m stochmotion.data bones [--source h3.6m.zip] [--out bones.md]
    python -m stochmotion.data facts --dataset h36m_positions --source h3.6m.zip --out facts.json

`prepare` is what training does on first use; running it ahead of time lets a
sweep start from a warm cache. `windows` exports the dataset's test windows:
the standard ones (SPEC 4.1, 4.2), or the position protocol's (SPEC 4.4:
columns subject, sequence, start, naming the test sequences this copy lacks).
`bones` writes the 16 bone lengths of the position protocol's 17 joints on our
skeleton, with their range over every frame of a release when given one.
`facts` writes what the position protocol's data is on this copy (SPEC 4.5:
windows, absent sequences, duplicates, multimodal sets, root increments, bone
lengths) with the command, commit and machine, as JSON for
docs/templates/position_data.md. Bad input exits with status 1 and one message
naming the file and line.
"""

from __future__ import annotations

import argparse
import json
import logging
import shlex
import sys
from pathlib import Path

from stochmotion.data import position_facts, positions
from stochmotion.data.prepare import PreparedRelease, PrepareSettings, load_release
from stochmotion.data.protocols import export_windows, standard_windows
from stochmotion.data.readers import DataFormatError
from stochmotion.data.sources import DataSourceError
from stochmotion.files import shown_in
from stochmotion.project import default_cache_dir

DATASETS = ("h36m", "cmu", positions.DATASET)


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(prog="python -m stochmotion.data", description=__doc__.split("\n\n")[0])
    commands = parser.add_subparsers(dest="command", required=True)
    for name, help_text in (
        ("prepare", "prepare and cache a release"),
        ("windows", "export the test windows"),
        ("bones", "the bone lengths of the position protocol's 17 joints (Markdown)"),
        ("facts", "the measured facts of the position protocol's data (JSON)"),
    ):
        command = commands.add_parser(name, help=help_text)
        if name != "bones":
            command.add_argument(
                "--dataset", required=True, choices=(positions.DATASET,) if name == "facts" else DATASETS
            )
        command.add_argument(
            "--source", required=name != "bones", help="zip archive, unpacked folder or URL of the release"
        )
        command.add_argument(
            "--cache-dir", default=default_cache_dir(), help="default: $STOCHMOTION_CACHE or .cache/stochmotion"
        )
        command.add_argument("--sha256", default=None, help="expected sha256 of the archive")
        if name != "prepare":
            command.add_argument(
                "--out", required=name in ("windows", "facts"), help="output file (.csv, .json or .md)"
            )
    args = parser.parse_args(argv)
    logging.basicConfig(level=logging.INFO, format="%(message)s")
    dataset = positions.DATASET if args.command == "bones" else args.dataset
    if args.command == "windows" and dataset == positions.DATASET and Path(args.out).suffix != ".csv":
        print(f"error: --out {args.out}: the position protocol's windows are written as CSV (.csv)", file=sys.stderr)
        return 1
    try:
        release = None if args.source is None else _load(dataset, args)
    except (DataFormatError, DataSourceError) as error:
        print(f"error: {error}", file=sys.stderr)
        return 1
    if args.command == "bones":
        sequences = [] if release is None else [release.frames(key) for key in release.infos]
        table = positions.bone_length_table(positions.bone_lengths(sequences=sequences))
        if args.out is None:
            print(table, end="")
        else:
            Path(args.out).write_text(table)
            print(args.out)
        return 0
    assert release is not None, "prepare, windows and facts require --source"
    if args.command == "facts":
        words = ["python", "-m", "stochmotion.data", *(sys.argv[1:] if argv is None else argv)]
        line = shown_in(shlex.join(words))  # paths below the working directory made relative
        facts = position_facts.recorded(position_facts.position_facts(release), line)
        print(position_facts.write_facts(facts, args.out))
    elif args.command == "prepare":
        columns = release.manifest["columns"]
        print(
            json.dumps(
                {
                    "cache": str(release.directory),
                    "sequences": len(release.infos),
                    "used_columns": columns["n_used"],
                    "constant_columns": columns["n_constant"],
                    "missing_files": len(release.manifest["missing_files"]),
                    "excluded_duplicates": [entry["key"] for entry in release.excluded_duplicates],
                },
                indent=1,
            )
        )
    elif dataset == positions.DATASET:
        windows = positions.protocol_windows(release)
        path = positions.export_windows(windows, args.out)
        counts = ", ".join(f"{subject} {n}" for subject, n in positions.window_counts(windows).items())
        print(f"{path}: {len(windows)} windows ({counts})")
        for key, reason in positions.absent_test_sequences(release).items():
            print(f"no windows for test sequence {key}: {reason}")
    else:
        print(export_windows(standard_windows(release), args.out))
    return 0


def _load(dataset: str, args: argparse.Namespace) -> PreparedRelease:
    """The release a dataset reads, prepared with that dataset's settings."""
    if dataset == positions.DATASET:
        return load_release(positions.RELEASE, args.source, args.cache_dir, positions.SETTINGS, sha256=args.sha256)
    return load_release(dataset, args.source, args.cache_dir, PrepareSettings(), sha256=args.sha256)


if __name__ == "__main__":
    sys.exit(main())
