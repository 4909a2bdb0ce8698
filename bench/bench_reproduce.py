"""The reproduction's tables in the docs, from one ``lpalfd reproduce all`` (issue 25).

Runs ``lpalfd reproduce all --protocols paper,ours,0.1`` (26 letters x 5 demonstrations,
sizes 1,000-10,000, 5 runs, refinement rows on run 0: 2-5 minutes on 2 cores) or reads
the ``fig14.json`` / ``table2.json`` of such a run (``--from DIR``), and prints the
tables the docs show:

- ``reproduce_table2`` and ``reproduce_fig14`` in docs/reproducing-the-paper.md, and its
  ``reproduce_v01`` sentence (Table 2 under lpalfd 0.1's defaults);
- ``reproduce_table2`` in README.md;
- ``reproduce_summary`` in docs/benchmarks.md ("The paper's experiments").

``--write-docs`` writes them into their blocks and keeps the run's two JSON files in
``bench/data/reproduce/``; ``--check-docs`` fails when a block differs from a new run
(bench/_docblock.py). Slow: run before a release, not in the test suite, which checks
only that the blocks are what the kept JSON files give (``tests/test_docs_generated.py``:
the docs were not edited by hand since the last ``--write-docs``).

Usage::

    python bench/bench_reproduce.py [--letters PATH] [--jobs 2] [--out DIR] [--check-docs]
    python bench/bench_reproduce.py --from DIR [--write-docs | --check-docs]
"""

from __future__ import annotations

import argparse
import json
import os
import tempfile
from collections.abc import Callable, Sequence
from pathlib import Path
from typing import Any

from _docblock import REPO, DocBlock, add_doc_args, publish
from lpalfd.experiments.paper import PAPER_TABLE2, ROUTE_TITLES, ROUTES
from lpalfd.experiments.runner import fmt_mm
from lpalfd.io.atomic import atomic_write

DEFAULT_LETTERS = Path(__file__).resolve().parents[2] / "shared/data/2Dletters/2Dletters.npz"
PROTOCOLS = "paper,ours,0.1"
#: Where --write-docs keeps the run the docs show.
KEPT = REPO / "bench" / "data" / "reproduce"


def load(src: Path) -> tuple[dict[str, Any], dict[str, Any]]:
    """``table2.json`` and ``fig14.json`` of a ``reproduce all`` output folder."""
    return tuple(  # type: ignore[return-value]
        json.loads((src / f).read_text(encoding="utf-8")) for f in ("table2.json", "fig14.json")
    )


#: Row titles of the refinement rows (docs/reproducing-the-paper.md, README.md).
REFINE_TITLES = {
    "human-meka": ("Human -> Meka, LPA + refinement (not the paper's)",) * 2,
    "pr2-meka-refined": (
        "PR2 -> Meka (refined), LPA + refinement (not the paper's)",
        "PR2 -> Meka (refined), LPA + refinement",
    ),
    "human-pr2-meka-unrefined": (
        "Human -> PR2 -> Meka (unrefined), LPA + refinement at both robots (not the paper's)",
        "Human -> PR2 -> Meka (unrefined), LPA + refinement",
    ),
}


def _mm(r: dict[str, Any], key: str, std: bool = True) -> str:
    return fmt_mm(r[key]["mean"], r[key]["std"] if std else None)


def table2_doc(t2: dict[str, Any]) -> str:
    """docs/reproducing-the-paper.md's Table 2 (mean ± std over runs, mm)."""
    paper, ours = (t2["protocols"][p]["routes"] for p in ("paper", "ours"))
    lines = [
        "| Route | mapping, paper's Table 2 | mapping, paper | mapping, ours "
        "| encoding, paper's Table 2 | encoding, paper | encoding, ours | best N |",
        "|---|---|---|---|---|---|---|---|",
    ]
    for name in ROUTES:
        pp, a, b = PAPER_TABLE2[name], paper[name], ours[name]
        best = (
            b["best_size"]
            if a["best_size"] == b["best_size"]
            else f"{a['best_size']}/{b['best_size']}"
        )
        lines.append(
            f"| {ROUTE_TITLES[name]} | {fmt_mm(*pp['mapping'])} | {_mm(a, 'mapping_error_m')} "
            f"| {_mm(b, 'mapping_error_m')} | {fmt_mm(*pp['encoding'])} "
            f"| {_mm(a, 'encoding_error_m')} | {_mm(b, 'encoding_error_m')} "
            f"| {best} |"
        )
    for name in ROUTES:
        pp, r = PAPER_TABLE2[name], ours[f"{name}+refine"]
        lines.append(
            f"| {REFINE_TITLES[name][0]} | ({fmt_mm(pp['mapping'][0])}) | - "
            f"| {_mm(r, 'mapping_error_m', std=r.get('runs', 1) > 1)} "
            f"| ({fmt_mm(pp['encoding'][0])}) | - "
            f"| {_mm(r, 'encoding_error_m', std=r.get('runs', 1) > 1)} | {r['best_size']} |"
        )
    return "\n".join(lines)


def table2_readme(t2: dict[str, Any]) -> str:
    """README.md's Table 2 (means, mm)."""
    paper, ours = (t2["protocols"][p]["routes"] for p in ("paper", "ours"))
    lines = [
        "| Route | mapping: paper's / paper / ours | encoding: paper's / paper / ours |",
        "|---|---|---|",
    ]
    for name in ROUTES:
        pp, a, b = PAPER_TABLE2[name], paper[name], ours[name]
        cells = [
            " / ".join(
                (
                    fmt_mm(pp[m][0]),
                    fmt_mm(a[f"{m}_error_m"]["mean"]),
                    fmt_mm(b[f"{m}_error_m"]["mean"]),
                )
            )
            for m in ("mapping", "encoding")
        ]
        lines.append(f"| {ROUTE_TITLES[name]} | {cells[0]} | {cells[1]} |")
    for name in ROUTES:
        r = ours[f"{name}+refine"]
        lines.append(
            f"| {REFINE_TITLES[name][1]} | - / - / {_mm(r, 'mapping_error_m', False)} "
            f"| - / - / {_mm(r, 'encoding_error_m', False)} |"
        )
    return "\n".join(lines)


def _at_largest(e: dict[str, Any], m: str) -> float:
    return e[f"{m}_mean"][-1]


def fig14_doc(f14: dict[str, Any]) -> str:
    """docs/reproducing-the-paper.md's Fig. 14 at the largest size (mapping / encoding, mm)."""
    lines = [
        "| robot | PA | LPA | LPA + refinement (ours, run 0) | IK baseline encoding |",
        "|---|---|---|---|---|",
    ]
    for robot in ("pr2", "meka"):
        for p in ("paper", "ours"):
            f = f14["protocols"][p]["robots"][robot]
            cells = [
                f"{fmt_mm(_at_largest(f[k], 'mapping'))} / {fmt_mm(_at_largest(f[k], 'encoding'))}"
                for k in ("pa", "lpa")
            ]
            ref = f.get("lpa+refine")
            cells.append(
                f"{fmt_mm(_at_largest(ref, 'mapping'))} / {fmt_mm(_at_largest(ref, 'encoding'))}"
                if ref
                else "-"
            )
            cells.append(fmt_mm(f["ik_baseline"]["per_size"]["encoding_mean"][-1]))
            name = {"pr2": "PR2", "meka": "Meka"}[robot]
            lines.append(f"| {name}, {p} | " + " | ".join(cells) + " |")
    return "\n".join(lines)


def v01_sentence(t2: dict[str, Any]) -> str:
    """The Table 2 numbers under lpalfd 0.1's defaults, one line."""
    r = t2["protocols"]["0.1"]["routes"]
    return ", ".join(
        f"{_mm(r[n], 'mapping_error_m')} / {_mm(r[n], 'encoding_error_m')}" for n in ROUTES
    )


def refine_range(t2: dict[str, Any], f14: dict[str, Any]) -> str:
    """The LPA + refinement mapping errors (Fig. 14's robots and Table 2's routes), a range."""
    ours = t2["protocols"]["ours"]
    v = [ours["routes"][f"{n}+refine"]["mapping_error_m"]["mean"] for n in ROUTES]
    v += [
        _at_largest(f["lpa+refine"], "mapping") for f in f14["protocols"]["ours"]["robots"].values()
    ]
    return f"{fmt_mm(min(v))}-{fmt_mm(max(v))} mm"


def refine_cascade(t2: dict[str, Any]) -> str:
    """The refined teacher's and the refined unrefined cascade's mapping errors."""
    r = t2["protocols"]["ours"]["routes"]
    a, b = (_mm(r[f"{n}+refine"], "mapping_error_m", False) for n in ROUTES[1:])
    return f"{a} mm both" if a == b else f"{a} and {b} mm"


def retiming(f14: dict[str, Any]) -> str:
    """README deviation 8: the IK baseline's encoding error without and with re-timing."""
    ik = {
        (p, r): f14["protocols"][p]["robots"][r]["ik_baseline"]["per_size"]["encoding_mean"][-1]
        for p in ("paper", "ours")
        for r in ("meka", "pr2")
    }
    ratio = min(ik[("paper", r)] / ik[("ours", r)] for r in ("meka", "pr2"))
    n = f14["protocols"]["ours"]["robots"]["meka"]["sizes"][-1]
    parts = [
        f"{name}: {ik[('paper', r)] * 1e3:.1f} -> {ik[('ours', r)] * 1e3:.1f} mm"
        for r, name in (("meka", "Meka"), ("pr2", "PR2"))
    ]
    return f"{ratio:.1f}x or more ({', '.join(parts)}; N = {n:,})"


CLAIM_TITLES = (
    "LPA beats PA at every size (mapping and encoding, every robot)",
    "LPA improves with data (>= 20 % lower), PA does not (< 10 %)",
    "The PR2 needs less data than the Meka (LPA)",
    "Refined PR2 teacher about as good as the human (within the std's, or better)",
    "Unrefined route (Human -> PR2 -> Meka) worse than both",
    "Target: Human -> Meka mapping <= 4.5 mm and encoding <= 14 mm",
)


def _claim_numbers(f: dict[str, Any], t: dict[str, Any]) -> list[str]:
    """A short detail per claim (the verdicts come from ``check_claims``)."""
    from lpalfd.experiments.report import PLATEAU, TARGET_ENCODING, TARGET_MAPPING

    robots = f["robots"]
    gains = []
    for r, name in (("pr2", "PR2"), ("meka", "Meka")):
        g = [1 - robots[r][k]["mapping_mean"][-1] / robots[r][k]["mapping_mean"][0]
             for k in ("lpa", "pa")]  # fmt: skip
        gains.append(f"{name} {-g[0]:+.0%} / {-g[1]:+.0%}".replace("%", " %"))
    need = {}
    for r in ("pr2", "meka"):
        m = robots[r]["lpa"]["mapping_mean"]
        need[r] = next(n for n, v in zip(robots[r]["sizes"], m, strict=True)
                       if v <= (1 + PLATEAU) * min(m))  # fmt: skip
    level = (
        f"both level off at N = {need['pr2']:,}"
        if need["pr2"] == need["meka"]
        else f"PR2 levels off at N = {need['pr2']:,}, Meka at {need['meka']:,}"
    )
    routes = t["routes"]
    h, ref = routes["human-meka"], routes["pr2-meka-refined"]
    far = []
    for m in ("mapping", "encoding"):
        dh, dr = h[f"{m}_error_m"], ref[f"{m}_error_m"]
        if not (dr["mean"] <= dh["mean"] or abs(dr["mean"] - dh["mean"]) <= dh["std"] + dr["std"]):
            far.append(f"{m} {fmt_mm(dr['mean'])} vs {fmt_mm(dh['mean'])} mm")
    hm, he = h["mapping_error_m"]["mean"], h["encoding_error_m"]["mean"]
    missed = [f"{m} {fmt_mm(v)} mm" for m, v, lim in (("mapping", hm, TARGET_MAPPING),
              ("encoding", he, TARGET_ENCODING)) if v > lim]  # fmt: skip
    return [
        "",
        ", ".join(gains),
        level,
        ", ".join(far),
        "",
        ", ".join(missed) if missed else f"{fmt_mm(hm)} / {fmt_mm(he)} mm",
    ]


def claims_doc(t2: dict[str, Any], f14: dict[str, Any]) -> str:
    """docs/reproducing-the-paper.md's claims table: the verdict per protocol, and why."""
    from lpalfd.experiments.report import check_claims

    cells: dict[str, list[str]] = {}
    for p in ("paper", "ours"):
        f, t = f14["protocols"][p], t2["protocols"][p]
        verdicts = [c["holds"] for c in check_claims(f, t)]
        assert len(verdicts) == len(CLAIM_TITLES), "a claim was added: name it in CLAIM_TITLES"
        cells[p] = [
            ("PASS" if v else "FAIL") + (f" ({d})" if d else "")
            for v, d in zip(verdicts, _claim_numbers(f, t), strict=True)
        ]
    lines = ["| claim | paper | ours |", "|---|---|---|"]
    for k, title in enumerate(CLAIM_TITLES):
        ours = cells["ours"][k]
        if cells["ours"][k] == cells["paper"][k] and "(" in ours:
            ours = ours.split(" (")[0] + " (same)"
        lines.append(f"| {title} | {cells['paper'][k]} | {ours} |")
    return "\n".join(lines)


def encoding_ranges(f14: dict[str, Any]) -> list[DocBlock]:
    """The encoding figures in the prose (largest size): IK baseline as printed, ours."""
    rob = {p: f14["protocols"][p]["robots"] for p in ("paper", "ours")}

    def ik(p: str, r: str) -> float:
        return rob[p][r]["ik_baseline"]["per_size"]["encoding_mean"][-1]

    ik_paper = [ik("paper", r) for r in rob["paper"]]
    ours = [_at_largest(f["lpa"], "encoding") for f in rob["ours"].values()]
    ours += [ik("ours", r) for r in rob["ours"]]
    meka = rob["ours"]["meka"]
    doc = "docs/reproducing-the-paper.md"
    return [
        DocBlock(
            doc, "reproduce_ik_paper", f"{min(ik_paper) * 1e3:.0f}-{max(ik_paper) * 1e3:.0f} mm"
        ),
        DocBlock(doc, "reproduce_enc_ours", f"{min(ours) * 1e3:.0f}-{max(ours) * 1e3:.0f} mm"),
        DocBlock(
            "README.md",
            "reproduce_readme_ik",
            f"Meka {fmt_mm(_at_largest(meka['lpa'], 'encoding'))} vs {fmt_mm(ik('ours', 'meka'))} mm",
        ),
    ]


def summary_doc(t2: dict[str, Any], f14: dict[str, Any]) -> str:
    """docs/benchmarks.md's summary: Table 2 under both protocols and Fig. 14's largest size."""
    paper, ours = (t2["protocols"][p]["routes"] for p in ("paper", "ours"))
    lines = [
        "| Route | mapping (mm), both protocols | paper's Table 2 | encoding (mm), paper "
        "protocol | encoding (mm), ours | paper's Table 2 | best size |",
        "|---|---|---|---|---|---|---|",
    ]
    for name in ROUTES:
        pp, a, b = PAPER_TABLE2[name], paper[name], ours[name]
        m = _mm(b, "mapping_error_m")
        if _mm(a, "mapping_error_m") != m:  # the protocols share T_aux: equal so far
            m = f"{_mm(a, 'mapping_error_m')} / {m}"
        lines.append(
            f"| {ROUTE_TITLES[name]} | {m} | {fmt_mm(*pp['mapping'])} "
            f"| {_mm(a, 'encoding_error_m')} | {_mm(b, 'encoding_error_m')} "
            f"| {fmt_mm(*pp['encoding'])} | {b['best_size']} |"
        )
    parts = []
    for robot in ("pr2", "meka"):
        fp, fo = (f14["protocols"][p]["robots"][robot] for p in ("paper", "ours"))
        n = fo["sizes"][-1]

        def one(v: float) -> str:
            return f"{v * 1000:.1f}"

        parts.append(
            f"{robot.upper() if robot == 'pr2' else 'Meka'} PA {one(_at_largest(fo['pa'], 'mapping'))}"
            f" / LPA {one(_at_largest(fo['lpa'], 'mapping'))} mm mapping, encoding paper "
            f"{one(_at_largest(fp['pa'], 'encoding'))} / {one(_at_largest(fp['lpa'], 'encoding'))}"
            f" mm (IK {one(fp['ik_baseline']['per_size']['encoding_mean'][-1])}), ours "
            f"{one(_at_largest(fo['pa'], 'encoding'))} / {one(_at_largest(fo['lpa'], 'encoding'))}"
            f" mm (IK {one(fo['ik_baseline']['per_size']['encoding_mean'][-1])})"
        )
    lines += ["", f"Fig. 14 at N = {n:,}: " + "; ".join(parts) + "."]
    return "\n".join(lines)


#: The run the docs show: ``reproduce all``'s defaults on the 2Dletters.
DOC_CONFIG = {"dataset": "2dletters", "letters": None, "n_demos": 5, "runs": 5, "seed": 0,
              "sizes": [1000, 2500, 5000, 7500, 10000], "refine_runs": 1, "quick": False}  # fmt: skip


def off_docs(t2: dict[str, Any]) -> list[str]:
    """The settings of a run that differ from the docs' (``DOC_CONFIG``)."""
    cfg = t2["config"]
    return [f"{k} {cfg.get(k)!r} (docs: {v!r})" for k, v in DOC_CONFIG.items() if cfg.get(k) != v]


def blocks(t2: dict[str, Any], f14: dict[str, Any]) -> list[DocBlock]:
    """Every docs block this script writes."""
    out = [
        DocBlock("docs/reproducing-the-paper.md", "reproduce_table2", table2_doc(t2)),
        DocBlock("docs/reproducing-the-paper.md", "reproduce_fig14", fig14_doc(f14)),
        DocBlock("README.md", "reproduce_table2", table2_readme(t2)),
        DocBlock("docs/benchmarks.md", "reproduce_summary", summary_doc(t2, f14)),
    ]
    out += [
        DocBlock("docs/reproducing-the-paper.md", "reproduce_refine_range", refine_range(t2, f14)),
        DocBlock("docs/reproducing-the-paper.md", "reproduce_refine_cascade", refine_cascade(t2)),
    ]
    out.append(DocBlock("README.md", "reproduce_dev8", retiming(f14)))
    out += encoding_ranges(f14)
    out.append(DocBlock("docs/reproducing-the-paper.md", "reproduce_claims", claims_doc(t2, f14)))
    if "0.1" in t2["protocols"]:
        out.append(DocBlock("docs/reproducing-the-paper.md", "reproduce_v01", v01_sentence(t2)))
    return out


def run_and_publish(
    argv: list[str] | None,
    *,
    description: str,
    what: str,
    extra: Sequence[str],
    kept: Path,
    files: Sequence[str],
    load_run: Callable[[Path], tuple[Any, ...]],
    make_blocks: Callable[..., list[DocBlock]],
    off: Callable[[Any], list[str]],
    unchecked: Sequence[str] = (),
) -> None:
    """The main of a script that measures by ``lpalfd reproduce WHAT`` (this one and
    ``bench_sensitivity.py``): run it (or read ``--from`` a folder), keep its ``files`` in
    ``kept`` on ``--write-docs``, print and publish ``make_blocks(*load_run(folder))``.
    ``off(first loaded item)`` lists why a run is not the one the docs show; the blocks
    named in ``unchecked`` are written, never compared (wall times)."""
    p = argparse.ArgumentParser(description=description)
    p.add_argument("--from", dest="src", type=Path, help=f"a `reproduce {what}` output folder")
    p.add_argument("--letters", default=os.environ.get("LPALFD_2DLETTERS", DEFAULT_LETTERS))
    p.add_argument("--jobs", type=int, default=2)
    p.add_argument("--out", type=Path, help="where the run writes (default: a temporary folder)")
    add_doc_args(p)
    args = p.parse_args(argv)
    with tempfile.TemporaryDirectory() as tmp:
        src = args.src
        if src is None:
            from lpalfd.cli.main import main as lpalfd

            src = args.out or Path(tmp)
            cmd = ["reproduce", what, "--letters", str(args.letters), "--jobs", str(args.jobs)]
            cmd += [*extra, "--out", str(src), "--no-progress"]
            print("lpalfd " + " ".join(cmd), flush=True)
            if lpalfd(cmd) != 0:
                raise SystemExit(f"reproduce {what} failed")
        data = load_run(src)
        if args.write_docs and not off(data[0]):
            kept.mkdir(parents=True, exist_ok=True)
            for f in files:
                with atomic_write(kept / f) as fh:
                    fh.write((src / f).read_text(encoding="utf-8"))
    bs = make_blocks(*data)
    for b in bs:
        print(f"\n[{b.path}: {b.name}]\n{b.text}")
    why = off(data[0])
    if why and (args.write_docs or args.check_docs):
        raise SystemExit("not the run the docs show: " + "; ".join(why))
    if args.check_docs:
        bs = [b for b in bs if b.name not in unchecked]
    raise SystemExit(publish(args, bs))


def main(argv: list[str] | None = None) -> None:
    run_and_publish(
        argv,
        description=__doc__.splitlines()[0],
        what="all",
        extra=["--protocols", PROTOCOLS],
        kept=KEPT,
        files=("table2.json", "fig14.json"),
        load_run=load,
        make_blocks=blocks,
        off=off_docs,
    )


if __name__ == "__main__":
    main()
