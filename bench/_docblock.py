"""Measured tables in the docs, written by the script that measures them (issue 25).

A table of measured numbers in README.md or docs/ lives between two markers named after
the script (and the table) that prints it::

    <!-- begin: bench_pipeline -->
    | robot | mapping | ... |
    <!-- end: bench_pipeline -->

or, for a number inside a sentence, on one line:
``... an estimated error of <!-- begin: ur5_example -->0.0056 mm<!-- end: ur5_example -->``.

A script that measures such a table builds :class:`DocBlock` objects and hands them to
:func:`publish` with its parsed arguments (:func:`add_doc_args` adds the flags):

- ``--write-docs`` replaces each block's content by what the script printed (atomically:
  a reader sees the old file or the new one, :func:`lpalfd.io.atomic.atomic_write`);
- ``--check-docs`` writes nothing and fails (exit code 1) at the first line of a block
  that differs from what the script printed, naming the file, block and line.

Wall times and rates are measured again on every run and are never equal twice: a block
names them as ``volatile`` columns (header cells of its Markdown tables), whose cells are
not compared. Everything else is compared as text, to the printed digit.

The fast scripts are checked by ``tests/test_docs_generated.py``; the slow ones by their
own ``--check-docs`` before a release (docs/benchmarks.md says which).
"""

from __future__ import annotations

import argparse
import re
import sys
from collections.abc import Iterable, Sequence
from dataclasses import dataclass, field
from pathlib import Path

from lpalfd.io.atomic import atomic_write

REPO = Path(__file__).resolve().parents[1]

__all__ = [
    "REPO",
    "DocBlock",
    "DocBlockError",
    "add_doc_args",
    "compare_block",
    "publish",
    "read_block",
    "replace_block",
]


class DocBlockError(Exception):
    """A marked block is missing, duplicated or malformed (one-line message)."""


@dataclass(frozen=True)
class DocBlock:
    """What a script writes into one marked block of one Markdown file.

    Parameters
    ----------
    path : str or Path
        The Markdown file, relative to the repository root (or absolute).
    name : str
        The block's marker name (``<!-- begin: NAME -->``).
    text : str
        The block's content; one line for an inline block.
    volatile : sequence of str
        Header cells of the block's Markdown tables whose column is not compared by
        ``--check-docs`` (wall times, rates: measured anew on every run).
    """

    path: str | Path
    name: str
    text: str
    volatile: Sequence[str] = field(default_factory=tuple)

    @property
    def file(self) -> Path:
        p = Path(self.path)
        return p if p.is_absolute() else REPO / p


def _markers(name: str) -> tuple[str, str]:
    return f"<!-- begin: {name} -->", f"<!-- end: {name} -->"


def _locate(doc: str, name: str, where: str) -> tuple[int, int, bool]:
    """Start and end offsets of the block's content in ``doc``, and whether it is inline."""
    begin, end = _markers(name)
    n_begin, n_end = doc.count(begin), doc.count(end)
    if n_begin != 1 or n_end != 1:
        raise DocBlockError(
            f"{where}: block {name!r} needs exactly one {begin!r} and one {end!r} "
            f"(found {n_begin} and {n_end})"
        )
    i = doc.index(begin) + len(begin)
    j = doc.index(end)
    if j < i:
        raise DocBlockError(f"{where}: block {name!r} ends before it begins")
    inline = "\n" not in doc[i:j]
    if not inline:
        # a multi-line block: the markers stand on their own lines
        if not doc[i:].startswith("\n") or (j > 0 and doc[j - 1] != "\n"):
            raise DocBlockError(
                f"{where}: block {name!r}: put {begin!r} and {end!r} on lines of their own "
                "(or both on one line for an inline block)"
            )
        i += 1
    return i, j, inline


def read_block(path: str | Path, name: str) -> str:
    """The content of block ``name`` in ``path`` (without a final newline)."""
    p = DocBlock(path, name, "").file
    doc = p.read_text(encoding="utf-8")
    i, j, _ = _locate(doc, name, _shown(p))
    return doc[i:j].removesuffix("\n")


def replace_block(path: str | Path, name: str, text: str) -> bool:
    """Replace the content of block ``name`` in ``path`` by ``text``, atomically.

    Returns
    -------
    bool
        True when the file changed.
    """
    p = DocBlock(path, name, text).file
    doc = p.read_text(encoding="utf-8")
    i, j, inline = _locate(doc, name, _shown(p))
    text = text.strip("\n")
    if inline and "\n" in text:
        raise DocBlockError(f"{_shown(p)}: block {name!r} is inline: its text must be one line")
    new = doc[:i] + (text if inline else text + "\n") + doc[j:]
    if new == doc:
        return False
    with atomic_write(p) as fh:
        fh.write(new)
    return True


def _cells(line: str) -> list[str] | None:
    s = line.strip()
    if not (s.startswith("|") and s.endswith("|")):
        return None
    # "\|" is a literal bar inside a cell
    return [c.strip() for c in re.split(r"(?<!\\)\|", s[1:-1])]


def _masked(lines: list[str], volatile: Iterable[str]) -> list[str]:
    """``lines`` with the cells of the ``volatile`` columns of each table replaced by ``*``."""
    volatile = set(volatile)
    out, masked_cols = [], None
    for line in lines:
        cells = _cells(line)
        if cells is None:
            masked_cols = None
            out.append(line.rstrip())
            continue
        if masked_cols is None:  # a table's header row
            masked_cols = {k for k, c in enumerate(cells) if c in volatile}
        else:
            cells = ["*" if k in masked_cols else c for k, c in enumerate(cells)]
        out.append("| " + " | ".join(cells) + " |")
    return out


def compare_block(
    path: str | Path, name: str, text: str, volatile: Iterable[str] = ()
) -> str | None:
    """None when block ``name`` of ``path`` says ``text``; else where they first differ."""
    p = DocBlock(path, name, text).file
    volatile = tuple(volatile)
    doc_lines = read_block(p, name).split("\n")
    new_lines = text.strip("\n").split("\n")
    a, b = _masked(doc_lines, volatile), _masked(new_lines, volatile)
    for k in range(max(len(a), len(b))):
        old = a[k] if k < len(a) else None
        new = b[k] if k < len(b) else None
        if old != new:
            shown_old = doc_lines[k] if k < len(doc_lines) else "(no line)"
            shown_new = new_lines[k] if k < len(new_lines) else "(no line)"
            return (
                f"{_shown(p)}: block {name!r}, line {k + 1} differs from what the script "
                f"printed\n  docs:   {shown_old}\n  script: {shown_new}"
            )
    return None


def _shown(p: Path) -> str:
    try:
        return str(p.relative_to(REPO))
    except ValueError:
        return str(p)


def add_doc_args(parser: argparse.ArgumentParser) -> None:
    """Add ``--write-docs`` and ``--check-docs`` to a script's parser."""
    g = parser.add_mutually_exclusive_group()
    g.add_argument(
        "--write-docs", action="store_true", help="write the tables into their docs blocks"
    )
    g.add_argument(
        "--check-docs",
        action="store_true",
        help="fail (exit 1) when a docs block differs from what this run printed",
    )


def publish(args: argparse.Namespace, blocks: Iterable[DocBlock]) -> int:
    """Write or check ``blocks`` as ``args`` asks (:func:`add_doc_args`).

    Returns
    -------
    int
        0, or 1 when ``--check-docs`` found a difference (the first one is printed).
    """
    blocks = list(blocks)
    if getattr(args, "write_docs", False):
        for b in blocks:
            changed = replace_block(b.file, b.name, b.text)
            print(f"{_shown(b.file)}: block {b.name!r} {'written' if changed else 'unchanged'}")
    elif getattr(args, "check_docs", False):
        for b in blocks:
            diff = compare_block(b.file, b.name, b.text, b.volatile)
            if diff is not None:
                print(diff, file=sys.stderr)
                return 1
        print(f"docs: {len(blocks)} block(s) say what this run printed")
    return 0
