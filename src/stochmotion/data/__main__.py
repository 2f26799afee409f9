"""Command line for the data layer.

    python -m stochmotion.data prepare --dataset h36m --source ../shared/data/h3.6m.zip
    python -m stochmotion.data windows --dataset cmu --source cmu_mocap.zip --out windows.csv

`prepare` is what training does on first use; running it ahead of time lets a
sweep start from a warm cache. Bad input exits with status 1 and one message
naming the file and line.
"""

from __future__ import annotations

import argparse
import json
import logging
import sys

from stochmotion.data.prepare import load_release
from stochmotion.data.protocols import export_windows, standard_windows
from stochmotion.data.readers import DataFormatError
from stochmotion.data.sources import DataSourceError
from stochmotion.project import default_cache_dir


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(prog="python -m stochmotion.data", description=__doc__.split("\n\n")[0])
    commands = parser.add_subparsers(dest="command", required=True)
    for name, help_text in (
        ("prepare", "prepare and cache a release"),
        ("windows", "export the standard test windows"),
    ):
        command = commands.add_parser(name, help=help_text)
        command.add_argument("--dataset", required=True, choices=("h36m", "cmu"))
        command.add_argument("--source", required=True, help="zip archive, unpacked folder or URL of the release")
        command.add_argument(
            "--cache-dir", default=default_cache_dir(), help="default: $STOCHMOTION_CACHE or .cache/stochmotion"
        )
        command.add_argument("--sha256", default=None, help="expected sha256 of the archive")
        if name == "windows":
            command.add_argument("--out", required=True, help="output file (.csv or .json)")
    args = parser.parse_args(argv)
    logging.basicConfig(level=logging.INFO, format="%(message)s")
    try:
        release = load_release(args.dataset, args.source, args.cache_dir, sha256=args.sha256)
    except (DataFormatError, DataSourceError) as error:
        print(f"error: {error}", file=sys.stderr)
        return 1
    if args.command == "prepare":
        columns = release.manifest["columns"]
        print(
            json.dumps(
                {
                    "cache": str(release.directory),
                    "sequences": len(release.infos),
                    "used_columns": columns["n_used"],
                    "constant_columns": columns["n_constant"],
                    "missing_files": len(release.manifest["missing_files"]),
                    "excluded_duplicates": [entry["key"] for entry in release.manifest["excluded_duplicates"]],
                },
                indent=1,
            )
        )
    else:
        print(export_windows(standard_windows(release), args.out))
    return 0


if __name__ == "__main__":
    sys.exit(main())
