"""The README stays an overview: short, its links alive, its generated blocks current."""

from __future__ import annotations

import re
from pathlib import Path

from stochmotion.reports import claims

ROOT = Path(__file__).resolve().parents[1]
README = ROOT / "README.md"
MAX_README_BYTES = 20 * 1024
LINK = re.compile(r"\]\(([^)#\s]+)(?:#[^)]*)?\)")


def test_the_readme_is_at_most_20_kb():
    size = len(README.read_bytes())
    assert size <= MAX_README_BYTES, f"README.md is {size} bytes; move details to docs/ (at most {MAX_README_BYTES})"


def test_every_relative_link_of_the_readme_and_docs_exists():
    missing = []
    for page in [README, *sorted((ROOT / "docs").glob("*.md"))]:
        for target in LINK.findall(page.read_text()):
            if "://" not in target and not (page.parent / target).exists():
                missing.append(f"{page.relative_to(ROOT)} -> {target}")
    assert not missing


def test_the_readme_s_verdicts_are_those_of_the_committed_claims(tmp_path):
    copy = tmp_path / "README.md"
    copy.write_text(README.read_text())
    done = claims.update_readme(copy, ROOT)
    assert done, "the README has a claims block"
    assert copy.read_text() == README.read_text(), "run `python -m stochmotion.reports.claims --readme README.md`"
