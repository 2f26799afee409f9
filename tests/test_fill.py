"""Documents filled from generated files (stochmotion.reports.fill)."""

from __future__ import annotations

import json
from pathlib import Path

import pytest

from stochmotion.reports.fill import TEMPLATES, FillError, fill, render

ROOT = Path(__file__).resolve().parents[1]


@pytest.fixture
def checkout(tmp_path) -> Path:
    (tmp_path / "reports").mkdir()
    (tmp_path / "reports" / "x.json").write_text(
        json.dumps(
            {"a": {"b": 0.123456, "n": 1500, "ok": False, "list": [{"v": 2.5}], "within 0.05": True}, "name": "EPYC"}
        )
    )
    (tmp_path / "t.md").write_text(
        "speed {{reports/x.json#a.b}} at {{reports/x.json#a.n}} steps\n"
        "{{reports/x.json#a.list.0.v:.1f}} {{reports/x.json#a.b:.1%}} on {{reports/x.json#name}}:"
        " {{reports/x.json#a.ok:verdict}}\n"
    )
    return tmp_path


def test_placeholders_are_replaced_by_the_file_s_values(checkout):
    text = render(checkout / "t.md", checkout)
    assert text.splitlines()[1:] == ["speed 0.123 at 1500 steps", "2.5 12.3% on EPYC: **missed**"]
    (checkout / "t.md").write_text("{{reports/x.json#a.within 0.05:verdict}}\n")  # a key holding a dot
    assert render(checkout / "t.md", checkout).splitlines()[1] == "met"
    assert "t.md" in text.splitlines()[0] and "edit the template" in text.splitlines()[0]


@pytest.mark.parametrize(
    "placeholder, expected",
    [
        ("{{reports/x.json#a.c}}", r"t\.md:2: .*no 'a\.c' \(there: \['b', 'list', 'n', 'ok', 'within 0\.05'\]\)"),
        ("{{reports/y.json#a}}", r"t\.md:2: .*y\.json does not exist"),
        ("{{reports/x.json#a.list.3}}", r"t\.md:2: .*no 'a\.list\.3' \(there: a list of 1\)"),
        ("{{reports/x.json#name:.2f}}", r"t\.md:2: .*'EPYC' cannot be shown as '\.2f'"),
        ("{{reports/x.json#a.b:verdict}}", r"t\.md:2: .*true/false"),
    ],
)
def test_a_placeholder_that_does_not_resolve_names_the_template_line_and_what_was_expected(
    checkout, placeholder, expected
):
    (checkout / "t.md").write_text(f"first line\nvalue {placeholder}\n")
    (checkout / "out.md").write_text("kept")
    with pytest.raises(FillError, match=expected):
        fill([("t.md", "out.md")], checkout)
    assert (checkout / "out.md").read_text() == "kept"


def test_check_names_a_stale_document_and_writes_nothing(checkout):
    assert fill([("t.md", "out.md")], checkout, check=True) == ["out.md"]
    assert not (checkout / "out.md").exists()
    assert fill([("t.md", "out.md")], checkout) == ["out.md"]
    assert fill([("t.md", "out.md")], checkout, check=True) == []


def test_every_committed_document_is_its_template_filled_from_the_committed_files():
    assert TEMPLATES
    assert fill(TEMPLATES, ROOT, check=True) == [], "run `python -m stochmotion.reports.fill` and commit"
