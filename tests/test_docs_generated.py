"""Measured tables in the docs are what their scripts print (issue 25).

The helper (bench/_docblock.py) on its own, then the blocks of the scripts fast enough
for the test suite. The slow scripts have ``--check-docs`` instead (docs/benchmarks.md,
"Numbers in the docs").
"""

from __future__ import annotations

import argparse
import sys
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT / "bench"))

import _docblock  # noqa: E402
from _docblock import DocBlock, compare_block, publish, read_block, replace_block  # noqa: E402

DOC = """# Title

Some text.

<!-- begin: demo -->
| N | err [mm] | wall [s] |
|---|---|---|
| 100 | 1.25 | 3.1 |
<!-- end: demo -->

An estimate of <!-- begin: inline -->0.35 mm<!-- end: inline --> here.
"""


@pytest.fixture
def doc(tmp_path: Path) -> Path:
    p = tmp_path / "doc.md"
    p.write_text(DOC, encoding="utf-8")
    return p


def test_replace_block_changes_only_the_block(doc: Path) -> None:
    new = "| N | err [mm] | wall [s] |\n|---|---|---|\n| 100 | 1.30 | 2.9 |\n| 200 | 0.90 | 5.0 |"
    assert replace_block(doc, "demo", new)
    text = doc.read_text(encoding="utf-8")
    assert read_block(doc, "demo") == new
    assert text.replace(new, "X") == DOC.replace(read_block_of(DOC, "demo"), "X")
    assert not replace_block(doc, "demo", new)  # unchanged: not rewritten
    assert replace_block(doc, "inline", "0.0056 mm")
    assert "An estimate of <!-- begin: inline -->0.0056 mm<!-- end: inline --> here." in (
        doc.read_text(encoding="utf-8")
    )


def read_block_of(text: str, name: str) -> str:
    b, e = f"<!-- begin: {name} -->\n", f"<!-- end: {name} -->"
    return text[text.index(b) + len(b) : text.index(e)].removesuffix("\n")


def test_check_reports_the_first_differing_line(doc: Path) -> None:
    same = read_block(doc, "demo")
    assert compare_block(doc, "demo", same) is None
    changed = same.replace("1.25", "1.26")
    msg = compare_block(doc, "demo", changed)
    assert msg is not None and "line 3" in msg and "1.25" in msg and "1.26" in msg
    assert "'demo'" in msg and "doc.md" in msg
    # a missing or extra row is a difference too
    assert "line 4" in compare_block(doc, "demo", same + "\n| 200 | 0.90 | 5.0 |")
    assert compare_block(doc, "inline", "0.36 mm") is not None


def test_volatile_columns_are_not_compared(doc: Path) -> None:
    timed = read_block(doc, "demo").replace("3.1", "9.9")
    assert compare_block(doc, "demo", timed) is not None
    assert compare_block(doc, "demo", timed, volatile=("wall [s]",)) is None
    # but the other columns still are
    both = timed.replace("1.25", "1.26")
    assert compare_block(doc, "demo", both, volatile=("wall [s]",)) is not None


def test_missing_or_doubled_markers_are_refused(doc: Path) -> None:
    with pytest.raises(_docblock.DocBlockError, match="exactly one"):
        read_block(doc, "nope")
    doc.write_text(DOC + "<!-- begin: demo -->\n", encoding="utf-8")
    with pytest.raises(_docblock.DocBlockError, match="found 2 and 1"):
        replace_block(doc, "demo", "x")
    with pytest.raises(_docblock.DocBlockError, match="inline"):
        replace_block(doc, "inline", "two\nlines")


def test_publish_writes_and_checks(doc: Path, capsys: pytest.CaptureFixture[str]) -> None:
    parser = argparse.ArgumentParser()
    _docblock.add_doc_args(parser)
    block = DocBlock(doc, "inline", "0.0056 mm")
    assert publish(parser.parse_args(["--check-docs"]), [block]) == 1
    assert "0.35 mm" in capsys.readouterr().err
    assert publish(parser.parse_args(["--write-docs"]), [block]) == 0
    assert publish(parser.parse_args(["--check-docs"]), [block]) == 0
    assert publish(parser.parse_args([]), [DocBlock(doc, "inline", "other")]) == 0  # no flag
    assert read_block(doc, "inline") == "0.0056 mm"
    with pytest.raises(SystemExit):
        parser.parse_args(["--check-docs", "--write-docs"])


def test_every_marker_in_the_docs_is_paired() -> None:
    """Every ``begin`` marker in README.md and docs/ has its ``end`` (and is read)."""
    import re

    for md in [ROOT / "README.md", *sorted((ROOT / "docs").glob("*.md"))]:
        text = md.read_text(encoding="utf-8")
        for name in re.findall(r"<!-- begin: ([\w:.-]+) -->", text):
            read_block(md, name)


# --------------------------------------------------------------------------- fast scripts
def test_dmp_forms_rest_to_rest_table_is_what_the_script_prints() -> None:
    """docs/dmp-forms.md's rest-to-rest table (bench_dmp_forms.py, under a second)."""
    import bench_dmp_forms as b

    block = b.rest_block({form: b.rest_to_rest_table(form) for form in b.FORMS})
    diff = compare_block(block.file, block.name, block.text, block.volatile)
    assert diff is None, diff


def test_reproduce_blocks_are_what_the_kept_run_gives() -> None:
    """README / reproducing-the-paper / benchmarks say what bench/data/reproduce/ holds.

    The run itself (``lpalfd reproduce all``, minutes) is re-measured only by
    ``python bench/bench_reproduce.py --check-docs``; this catches hand edits.
    """
    import bench_reproduce as b

    t2, f14 = b.load(b.KEPT)
    assert not b.off_docs(t2), b.off_docs(t2)
    blocks = b.blocks(t2, f14)
    assert {(str(x.path), x.name) for x in blocks} >= {
        ("README.md", "reproduce_table2"),
        ("docs/reproducing-the-paper.md", "reproduce_table2"),
        ("docs/benchmarks.md", "reproduce_summary"),
    }
    for x in blocks:
        diff = compare_block(x.file, x.name, x.text, x.volatile)
        assert diff is None, diff


def test_sensitivity_blocks_are_what_the_kept_run_gives() -> None:
    """docs/reproducing-the-paper.md's sensitivity table is what bench/data/sensitivity/ holds
    (the run, ~20 minutes, is re-measured only by ``bench_sensitivity.py --check-docs``)."""
    import bench_sensitivity as b

    data = b.load(b.KEPT)
    assert not b.off_docs(data), b.off_docs(data)
    for x in b.blocks(data):
        diff = compare_block(x.file, x.name, x.text, x.volatile)
        assert diff is None, diff
