"""The sensitivity table in the docs, from one ``lpalfd reproduce sensitivity`` (issue 25).

Runs ``lpalfd reproduce sensitivity`` on the 2Dletters (26 letters x 5 demonstrations,
sizes 1,000-10,000, 5 runs, the paper protocol; one setting the paper does not give
changed at a time: 7 Table 2's, 15-25 minutes on 2 cores) or reads the
``sensitivity.json`` of such a run (``--from DIR``), and prints the table of
docs/reproducing-the-paper.md (block ``reproduce_sensitivity``, its time column volatile)
and the sentence that quotes it (block ``reproduce_sensitivity_range``, there and in
README.md).

``--write-docs`` writes the blocks and keeps the JSON in ``bench/data/sensitivity/``;
``--check-docs`` fails when a block differs from a new run (bench/_docblock.py). Slow:
run before a release; the test suite checks only that the blocks are what the kept JSON
gives (``tests/test_docs_generated.py``).

Usage::

    python bench/bench_sensitivity.py [--letters PATH] [--jobs 2] [--out DIR] [--check-docs]
    python bench/bench_sensitivity.py --from DIR [--write-docs | --check-docs]
"""

from __future__ import annotations

import json
from pathlib import Path
from typing import Any

from _docblock import REPO, DocBlock
from bench_reproduce import run_and_publish
from lpalfd.experiments.runner import fmt_mm
from lpalfd.experiments.sensitivity import SENS_ROUTES, sensitivity_markdown

#: Where --write-docs keeps the run the docs show.
KEPT = REPO / "bench" / "data" / "sensitivity"
DOC = "docs/reproducing-the-paper.md"
#: The run the docs show: ``reproduce sensitivity``'s defaults on the 2Dletters.
DOC_CONFIG = {"dataset": "2dletters", "letters": None, "n_demos": 5, "runs": 5, "seed": 0,
              "sizes": [1000, 2500, 5000, 7500, 10000], "quick": False}  # fmt: skip


def load(src: Path) -> dict[str, Any]:
    """``sensitivity.json`` of a ``reproduce sensitivity`` output folder."""
    return json.loads((src / "sensitivity.json").read_text(encoding="utf-8"))


def off_docs(data: dict[str, Any]) -> list[str]:
    """The settings of a run that differ from the docs' (``DOC_CONFIG``)."""
    cfg = data["config"]
    return [f"{k} {cfg.get(k)!r} (docs: {v!r})" for k, v in DOC_CONFIG.items() if cfg.get(k) != v]


def ranges(data: dict[str, Any]) -> str:
    """What each setting does to Human -> Meka, one line (the sentence the docs quote)."""
    rows = data["rows"]
    chosen = data["chosen"]

    def hm(row: dict[str, Any], m: str, key: str = "mean") -> str:
        return fmt_mm(row["routes"]["human-meka"][f"{m}_error_m"][key])

    def by(setting: str) -> list[tuple[Any, dict[str, Any]]]:
        got = {r["value"]: r for r in rows if r["setting"] == setting}
        got[chosen[setting]] = rows[0]
        return sorted(got.items(), key=lambda kv: str(kv[0]))

    parts = []
    size = by("letter_size")
    if len(size) > 1:
        parts.append(
            "encoding " + " / ".join(hm(r, "encoding") for _, r in size) + " mm with "
            + " / ".join(str(v) for v, _ in size) + " m letters"
        )  # fmt: skip
    box = by("babble_spread")
    if len(box) > 1:
        parts.append(
            "mapping " + " / ".join(hm(r, "mapping") for _, r in box) + " mm with ±"
            + " / ±".join(str(v) for v, _ in box) + " rad babbling"
        )  # fmt: skip
    ref = dict(by("encoding_reference"))
    if "ik-dmp" in ref and "letter" in ref:
        parts.append(
            f"encoding {hm(ref['ik-dmp'], 'encoding')} mm against the IK + DMP reproduction "
            f"({hm(ref['letter'], 'encoding')} against the letter)"
        )
    draw = dict(by("draw_letters"))
    if True in draw and False in draw:
        parts.append(
            f"encoding std {hm(draw[False], 'encoding', 'std')} -> "
            f"{hm(draw[True], 'encoding', 'std')} mm when every run draws its own letters "
            f"(mapping std {hm(draw[False], 'mapping', 'std')} -> "
            f"{hm(draw[True], 'mapping', 'std')})"
        )
    return "Human -> Meka " + "; ".join(parts)


def blocks(data: dict[str, Any]) -> list[DocBlock]:
    """Every docs block this script writes."""
    assert set(data["rows"][0]["routes"]) == set(SENS_ROUTES)
    return [
        DocBlock(DOC, "reproduce_sensitivity", sensitivity_markdown(data), volatile=("time [s]",)),
        DocBlock(DOC, "reproduce_sensitivity_range", ranges(data)),
        DocBlock("README.md", "reproduce_sensitivity_range", ranges(data)),
        DocBlock(DOC, "reproduce_sensitivity_time", f"{data['wall_time_s'] / 60:.0f} min"),
    ]


def main(argv: list[str] | None = None) -> None:
    run_and_publish(
        argv,
        description=__doc__.splitlines()[0],
        what="sensitivity",
        extra=[],
        kept=KEPT,
        files=("sensitivity.json",),
        load_run=lambda src: (load(src),),
        make_blocks=blocks,
        off=off_docs,
        # the wall time is measured anew on every run: written, never compared
        unchecked=("reproduce_sensitivity_time",),
    )


if __name__ == "__main__":
    main()
