"""Documents whose numbers are read from generated files: a template in, the document out.

    python -m stochmotion.reports.fill            # every template of TEMPLATES
    python -m stochmotion.reports.fill --check    # exit 1 naming each document that is out of date

A template is Markdown with placeholders `{{FILE#KEY}}` or `{{FILE#KEY:FORMAT}}`:

- FILE is a JSON file relative to the checkout (reports/bench.json,
  reports/cpu_small/summary.json, ...), written by a command of the project;
- KEY is a dotted path into it; a part that is an integer indexes a list
  (`sections.0.commit`), other parts name keys (a key that holds dots is matched whole);
- FORMAT is a Python format spec (`.3g`, `.1%`, `,d`), or `verdict` for a target check
  (true: "met", false: "**missed**"); without one a float is shown with 3 significant digits,
  an integer and text as they are.

So every number of the document can be traced to its file and key, and `make tables`
regenerates the document when the file changes. A placeholder that does not resolve is an
error naming the template, its line and what was expected; nothing is written then.
The document starts with a line naming its template and the command, so that nobody edits
it by hand.
"""

from __future__ import annotations

import argparse
import json
import re
import sys
from collections.abc import Sequence
from functools import partial
from pathlib import Path

from stochmotion.project import project_root

# (template, document), relative to the checkout.
TEMPLATES = (
    ("docs/templates/performance.md", "docs/performance.md"),
    ("docs/templates/evaluators.md", "docs/evaluators.md"),
    ("docs/templates/cpu_small.md", "reports/cpu_small/FINDINGS.md"),
    ("docs/templates/cpu_long_short_tf.md", "reports/cpu_long/cpu_long_short_tf/FINDINGS.md"),
    ("docs/templates/cpu_long.md", "reports/cpu_long/cpu_long/FINDINGS.md"),
    ("docs/templates/quality_sanity.md", "reports/quality_sanity/FINDINGS.md"),
    ("docs/templates/position_data.md", "reports/position_protocol/DATA.md"),
    ("docs/templates/position_findings.md", "reports/position_protocol/FINDINGS.md"),
)
PLACEHOLDER = re.compile(r"\{\{([^{}#]+)#([^{}:]+)(?::([^{}]*))?\}\}")
VERDICT = "verdict"
HEADER = (
    "<!-- Generated from {template} by `python -m stochmotion.reports.fill`: edit the template, not this file. -->\n"
)


class FillError(ValueError):
    """A placeholder that does not resolve, with the template's file and line."""


def lookup(data: object, key: str) -> object:
    """`data` at the dotted `key`: integers index lists, and at a mapping the longest run of parts
    that is one of its keys is taken (so a key holding dots is reached); KeyError naming the first
    part that is missing."""
    node, parts, i = data, key.split("."), 0
    while i < len(parts):
        part = parts[i]
        if isinstance(node, list) and part.lstrip("-").isdigit() and -len(node) <= int(part) < len(node):
            node, i = node[int(part)], i + 1
            continue
        if isinstance(node, dict):
            found = next((j for j in range(len(parts), i, -1) if ".".join(parts[i:j]) in node), None)
            if found is not None:
                node, i = node[".".join(parts[i:found])], found
                continue
        have = (
            sorted(node)[:12]
            if isinstance(node, dict)
            else f"a list of {len(node)}"
            if isinstance(node, list)
            else repr(node)
        )
        raise KeyError(f"no {'.'.join(parts[: i + 1])!r} (there: {have})")
    return node


def shown(value: object, spec: str | None) -> str:
    if spec == VERDICT:
        if not isinstance(value, bool):
            raise TypeError(f"{VERDICT!r} shows a true/false target check, not {type(value).__name__}")
        return "met" if value else "**missed**"
    if spec:
        return format(value, spec)
    if isinstance(value, (bool, int)) or not isinstance(value, float):
        return str(value)
    return format(value, ".3g")


def resolve(match: re.Match, where: str, root: Path, cache: dict[str, object]) -> str:
    """The text of one placeholder; FillError naming `where` (the template's file and line)."""
    name, key, spec = match.group(1).strip(), match.group(2).strip(), match.group(3)
    where = f"{where}: {match.group(0)}"
    if name not in cache:
        path = root / name
        if not path.is_file():
            raise FillError(f"{where}: {path} does not exist; expected a JSON file written by the project")
        try:
            cache[name] = json.loads(path.read_text())
        except json.JSONDecodeError as error:
            raise FillError(f"{where}: {path} is not JSON ({error})") from None
    try:
        value = lookup(cache[name], key)
    except KeyError as error:
        raise FillError(f"{where}: {name} has {error.args[0]}") from None
    try:
        return shown(value, spec)
    except (TypeError, ValueError) as error:
        raise FillError(f"{where}: {value!r} cannot be shown as {spec!r} ({error})") from None


def render(template: Path, root: Path) -> str:
    """The document of `template`, its placeholders resolved against files below `root`."""
    cache: dict[str, object] = {}
    lines = []
    for number, line in enumerate(template.read_text().splitlines(keepends=True), start=1):
        where = f"{template}:{number}"
        lines.append(PLACEHOLDER.sub(partial(resolve, where=where, root=root, cache=cache), line))
    return HEADER.format(template=template.relative_to(root) if template.is_relative_to(root) else template) + "".join(
        lines
    )


def fill(pairs: Sequence[tuple[str, str]], root: Path, check: bool = False) -> list[str]:
    """Render every (template, document); write them, or with `check` only compare.
    Returns the documents that differ from their rendering (all of them are rendered first, so a
    broken placeholder writes nothing)."""
    rendered = {root / document: render(root / template, root) for template, document in pairs}
    stale = [
        str(path.relative_to(root)) for path, text in rendered.items() if not path.is_file() or path.read_text() != text
    ]
    if not check:
        for path, text in rendered.items():
            path.parent.mkdir(parents=True, exist_ok=True)
            path.write_text(text)
    return stale


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(prog="python -m stochmotion.reports.fill", description=__doc__.split("\n\n")[0])
    parser.add_argument("--check", action="store_true", help="write nothing; exit 1 if a document is out of date")
    args = parser.parse_args(argv)
    root = project_root()
    try:
        stale = fill(TEMPLATES, root, check=args.check)
    except FillError as error:
        print(f"error: {error}", file=sys.stderr)
        return 1
    if args.check and stale:
        print(f"out of date (run `python -m stochmotion.reports.fill`): {', '.join(stale)}", file=sys.stderr)
        return 1
    for document in stale:
        print(f"wrote {document}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
