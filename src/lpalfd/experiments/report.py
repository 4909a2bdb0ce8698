"""The ``reproduce`` commands: run, write the outputs, and DIR/report.md.

The report puts our Table 2 next to the paper's, lists the Fig. 14 numbers and checks
the paper's claims *from the numbers* (criteria stated in the report):

1. LPA beats PA at every size (mapping and encoding error, both robots);
2. LPA improves with data (>= 20 % lower mapping error at the largest size than at the
   smallest), PA does not (< 10 %);
3. the PR2 needs less data than the Meka (smallest size whose LPA mapping error is
   within 10 % of that robot's best);
4. the refined PR2 teacher is about as good as the human (means within the sum of the
   standard deviations, or better), the unrefined route is worse than both.
"""

from __future__ import annotations

import dataclasses
import time
from collections.abc import Callable
from pathlib import Path
from typing import Any

from lpalfd.exceptions import LpalfdError
from lpalfd.experiments.fig14 import Fig14Result, run_fig14, write_fig14
from lpalfd.experiments.runner import (
    ExperimentConfig,
    fmt_mm,
    load_demos,
    stage,
)
from lpalfd.experiments.setup import Letters
from lpalfd.experiments.table2 import (
    PAPER_TABLE2,
    ROUTE_TITLES,
    ROUTES,
    run_table2,
    table2_markdown,
    write_table2,
)

IMPROVES = 0.20
FLAT = 0.10
PLATEAU = 0.10
#: The issue's targets (Human -> Meka at the best size), metres.
TARGET_MAPPING = 0.0045
TARGET_ENCODING = 0.0140


# --------------------------------------------------------------------------- claims
def check_claims(fig14: dict[str, Any], table2: dict[str, Any] | None) -> list[dict[str, Any]]:
    """One entry per claim: ``{"claim", "holds": bool | None, "detail"}``."""
    out: list[dict[str, Any]] = []
    robots = fig14["robots"]

    # 1. LPA beats PA at every size
    bad = []
    for robot, f in robots.items():
        for i, n in enumerate(f["sizes"]):
            for m in ("mapping", "encoding"):
                if not f["lpa"][f"{m}_mean"][i] < f["pa"][f"{m}_mean"][i]:
                    bad.append(f"{robot} N={n} {m}")
    out.append({
        "claim": "LPA beats PA at every size (mapping and encoding, every robot)",
        "holds": not bad,
        "detail": "LPA lower everywhere" if not bad else "not at: " + ", ".join(bad),
    })  # fmt: skip

    # 2. LPA improves with data, PA does not
    parts, ok = [], True
    for robot, f in robots.items():
        if len(f["sizes"]) < 2:
            ok = None
            break
        gain = {k: 1.0 - f[k]["mapping_mean"][-1] / f[k]["mapping_mean"][0] for k in ("lpa", "pa")}
        ok = ok and gain["lpa"] >= IMPROVES and gain["pa"] < FLAT
        parts.append(
            f"{robot}: LPA {gain['lpa']:+.0%}, PA {gain['pa']:+.0%} lower mapping error "
            f"at N={f['sizes'][-1]} than at N={f['sizes'][0]}"
        )
    out.append({
        "claim": f"LPA improves with data (>= {IMPROVES:.0%} lower), PA does not (< {FLAT:.0%})",
        "holds": ok,
        "detail": "; ".join(parts) or "needs at least two sizes",
    })  # fmt: skip

    # 3. the PR2 needs less data than the Meka
    if {"pr2", "meka"} <= set(robots) and len(robots["pr2"]["sizes"]) >= 2:
        need = {}
        for robot in ("pr2", "meka"):
            f = robots[robot]
            best = min(f["lpa"]["mapping_mean"])
            need[robot] = next(
                n
                for n, v in zip(f["sizes"], f["lpa"]["mapping_mean"], strict=True)
                if v <= (1 + PLATEAU) * best
            )
        out.append({
            "claim": "The PR2 needs less data than the Meka (LPA)",
            "holds": need["pr2"] < need["meka"],
            "detail": f"LPA mapping error within {PLATEAU:.0%} of its best from N = "
            f"{need['pr2']} (PR2) and N = {need['meka']} (Meka)",
        })  # fmt: skip
    else:
        out.append({"claim": "The PR2 needs less data than the Meka (LPA)", "holds": None,
                    "detail": "needs both robots and two sizes"})  # fmt: skip

    # 4. refined robot teacher about as good as the human, unrefined worse
    if table2 is not None:
        from lpalfd.experiments.sensitivity import table2_verdicts

        r = table2["routes"]
        h, ref, unr = r["human-meka"], r["pr2-meka-refined"], r["human-pr2-meka-unrefined"]
        verdicts = table2_verdicts(r)
        similar, worse, det = verdicts["similar"], verdicts["worse"], []
        for m in ("mapping_error_m", "encoding_error_m"):
            dh, dr, du = h[m], ref[m], unr[m]
            det.append(
                f"{m.split('_')[0]}: human {fmt_mm(dh['mean'], dh['std'])}, refined "
                f"{fmt_mm(dr['mean'], dr['std'])}, unrefined {fmt_mm(du['mean'], du['std'])} mm"
            )
        out.append({
            "claim": "Refined PR2 teacher about as good as the human (within the std's, or better)",
            "holds": similar,
            "detail": "; ".join(det),
        })  # fmt: skip
        out.append({
            "claim": "Unrefined route (Human -> PR2 -> Meka) worse than both",
            "holds": worse,
            "detail": "; ".join(det),
        })  # fmt: skip
        out.append({
            "claim": f"Target: Human -> Meka mapping <= {TARGET_MAPPING * 1000:.1f} mm and "
            f"encoding <= {TARGET_ENCODING * 1000:.0f} mm at the best size",
            "holds": verdicts["target"],
            "detail": f"{fmt_mm(h['mapping_error_m']['mean'])} mm / "
            f"{fmt_mm(h['encoding_error_m']['mean'])} mm at N = {h['best_size']}; letters "
            f"{table2.get('meka_letter_size_m', float('nan')) * 1000:.0f} mm tall on the Meka",
        })  # fmt: skip
    return out


#: How the report names the encoding reference (``ExperimentConfig.encoding_reference``).
_REFERENCE = {"letter": "letter", "ik-dmp": "IK baseline's DMP reproduction"}


def _verdict(h: bool | None) -> str:
    return "n/a" if h is None else ("PASS" if h else "FAIL")


def fig14_markdown(fig14: dict[str, Any]) -> str:
    """Fig. 14 numbers, mm, mean ± std over runs."""
    lines = []
    for robot, f in fig14["robots"].items():
        ik = f.get("ik_baseline")
        lines += [
            f"**{robot.upper()}** ({f['runs']} runs; letters {f['letter_size_m'] * 1000:.0f} mm tall"
            + (
                f"; IK baseline mapping {fmt_mm(ik['mapping_mean'], ik['mapping_std'])}, "
                f"encoding {fmt_mm(ik['encoding_mean'], ik['encoding_std'])} mm)"
                if ik
                else ")"
            ),
            "",
            "| N | PA mapping | LPA mapping | PA encoding | LPA encoding | LPA K |",
            "|---|---|---|---|---|---|",
        ]
        for i, n in enumerate(f["sizes"]):
            pa, lpa = f["pa"], f["lpa"]
            lines.append(
                f"| {n} | {fmt_mm(pa['mapping_mean'][i], pa['mapping_std'][i])} "
                f"| {fmt_mm(lpa['mapping_mean'][i], lpa['mapping_std'][i])} "
                f"| {fmt_mm(pa['encoding_mean'][i], pa['encoding_std'][i])} "
                f"| {fmt_mm(lpa['encoding_mean'][i], lpa['encoding_std'][i])} "
                f"| {lpa.get('n_components_mean', [float('nan')] * (i + 1))[i]:.0f} |"
            )
        ref = f.get("lpa+refine")
        if ref:
            for i, n in enumerate(ref["sizes"]):
                lines.append(
                    f"| {n}, LPA + refinement (not the paper's; {ref.get('runs', '?')} run(s)) | - "
                    f"| {fmt_mm(ref['mapping_mean'][i], ref['mapping_std'][i])} | - "
                    f"| {fmt_mm(ref['encoding_mean'][i], ref['encoding_std'][i])} | |"
                )
        lines.append("")
    return "\n".join(lines)


def report_markdown(
    fig14: dict[str, Any],
    table2: dict[str, Any],
    claims: dict[str, list[dict[str, Any]]],
    wall_s: float,
) -> str:
    """report.md: Table 2 (paper's and each protocol's), Fig. 14 and the claims per protocol."""
    cfg = fig14["config"]
    protos = list(fig14["protocols"])
    warn = "" if cfg["dataset"] == "2dletters" else f"\n> **{fig14['dataset']}.**\n"
    lines = [
        "# Reproduction of Makondo et al., Section 5",
        warn,
        f"Data: {fig14['dataset']}; {len(cfg['letters'] or []) or 'all'} letters, "
        f"{cfg['n_demos']} demonstrations each, letters {cfg['letter_size']} m tall; sizes "
        f"{cfg['sizes']}; {cfg['runs']} runs; seed {cfg['seed']}; LPA c_min {cfg['c_min']}, "
        f"n_min {cfg['n_min']}; wall time {wall_s / 60:.1f} min with {cfg['jobs']} job(s)."
        + (" Quick mode (reduced)." if cfg["quick"] else ""),
        "",
        # the settings the paper does not give (README "Where we deviate" 9, 20-22)
        f"Unstated settings: babbling ±{cfg.get('babble_spread', 0.6)} rad around the robot "
        f"home; encoding error against the {_REFERENCE[cfg.get('encoding_reference', 'letter')]}; "
        + (
            "each run draws its own letters and placement."
            if cfg.get("draw_letters")
            else "one set of letters, placed once, shared by the runs."
        )
        + " `lpalfd reproduce sensitivity` measures the other readings.",
        "",
        'Protocols (docs/reproducing-the-paper.md, "Protocols"):',
        "",
    ]
    for p in protos:
        d = fig14["protocols"][p]["protocol"]
        lines.append(
            f"- **{p}**: {d['title']}. DMP {d['dmp_params'] or 'defaults'}, re-timing "
            f"{d['time_alignment']}, T_aux {d['aux_transform']}, refinement row "
            f"{'yes' if d['refine'] else 'no'}."
        )
    lines += [
        "- Both: LPA splits by the RMS of the cluster residuals (Eq. (5) as printed never "
        'splits: README "Where we deviate" 2); posture mappings: the Meka\'s as printed, '
        "the PR2's with its elbow entry flipped (deviation 1).",
        "",
        "## Table 2: transfer to the Meka",
        "",
        table2_markdown(table2),
        "## Fig. 14: error against training sample size (mm, mean ± std over runs)",
        "",
    ]
    for p in protos:
        lines += [f"### Protocol {p}", "", fig14_markdown(fig14["protocols"][p])]
    lines += [
        "## The paper's claims, under each protocol",
        "",
        "| claim | " + " | ".join(protos) + " | numbers (" + " / ".join(protos) + ") |",
        "|---|" + "---|" * len(protos) + "---|",
    ]
    first = claims[protos[0]]
    for i, c in enumerate(first):
        verdicts = [_verdict(claims[p][i]["holds"]) for p in protos]
        details = " / ".join(f"{p}: {claims[p][i]['detail']}" for p in protos)
        lines.append(f"| {c['claim']} | " + " | ".join(verdicts) + f" | {details} |")
    lines += [
        "",
        "Figures: fig14_<protocol>.png, fig17_<protocol>.png, fig15_*.png (LPA), "
        "fig16_*.png (PA), fig18_*.png (routes to the Meka), for the protocol "
        f"{protos[0]!r}.",
        "",
    ]
    return "\n".join(lines)


# --------------------------------------------------------------------------- letters
def write_letter_figures(
    fig14: Fig14Result | None,
    table2: dict[str, Any] | None,
    letters2d: Letters,
    out: Path,
    label: str,
    size: int,
    protocol: str | None = None,
) -> list[Path]:
    """Figs. 15 (LPA), 16 (PA) per robot and Fig. 18 (three routes to the Meka).

    One protocol's trajectories (default: the first one run, normally ``"paper"``).
    """
    from lpalfd.experiments.figures import ROUTE_COLORS, plot_letters

    out.mkdir(parents=True, exist_ok=True)
    paths: list[Path] = []
    if fig14 is not None:
        protocol = protocol or next(iter(fig14.data["protocols"]))
        for it in fig14.items:
            routes = it.get("routes", {}).get(protocol, {})
            if "pa" not in routes:
                continue
            robot = it["robot"]
            for fig, method, color in (("15", "lpa", "tab:blue"), ("16", "pa", "tab:orange")):
                r = routes[method]
                paths.append(plot_letters(
                    r, letters2d, out / f"fig{fig}_{robot}.png", ik=routes.get("ik"), color=color,
                    label=f"{method.upper()} reproduction",
                    title=f"Fig. {fig}: {robot.upper()}, {method.upper()}, N = {it['size']} "
                    f"(mapping {r.mapping_error_mean * 1000:.1f} mm, encoding "
                    f"{r.encoding_error_mean * 1000:.1f} mm) - {label}",
                ))  # fmt: skip
    if table2 is not None:
        protocol = protocol or next(iter(table2["protocols"]))
        kept = table2["protocols"][protocol].get("_routes", {})
        iks = {"human-meka": kept.get("human-meka-ik")}
        iks["pr2-meka-refined"] = iks["human-pr2-meka-unrefined"] = kept.get("ik")
        for name in ROUTES:
            if name not in kept:
                continue
            r = kept[name]
            paths.append(plot_letters(
                r, letters2d, out / f"fig18_{name}.png", ik=iks[name], color=ROUTE_COLORS[name],
                label="LPA reproduction",
                title=f"Fig. 18: {ROUTE_TITLES[name]}, N = {size} (mapping "
                f"{r.mapping_error_mean * 1000:.1f} mm, encoding "
                f"{r.encoding_error_mean * 1000:.1f} mm) - {label}",
            ))  # fmt: skip
    return paths


# --------------------------------------------------------------------------- commands
def _prepare(cfg: ExperimentConfig):
    """The 2-D letters (of run 0 when runs draw their own) and the teacher(s)."""
    from lpalfd.experiments.runner import draw_demos, make_teachers

    letters2d = load_demos(cfg, every_demo=cfg.draw_letters)
    stage(f"[1] human demonstrations: {len(letters2d)} letters ({cfg.label})", cfg.progress)
    t = time.perf_counter()
    teacher = make_teachers(letters2d, cfg)
    stage(f"    traced by the human IK in {time.perf_counter() - t:.1f} s", cfg.progress)
    if cfg.draw_letters:  # the letter figures show run 0
        letters2d = draw_demos(letters2d, cfg, 0)
    return letters2d, teacher


def _in_output_dir(out: Path, write: Callable[[Path], list[Path]]) -> list[Path]:
    """Run ``write(folder)`` in a temporary folder that replaces ``out`` only when every
    file is written (:func:`lpalfd.io.outdir.atomic_output_dir`): a kill leaves the previous
    complete output, never 0-byte files or a mix of two runs. Returns the final paths."""
    from lpalfd.io.outdir import atomic_output_dir

    out = Path(out)
    with atomic_output_dir(out, what="output folder") as tmp:
        paths = write(tmp)
    return [out / Path(p).relative_to(tmp) for p in paths]


def reproduce_fig14(cfg: ExperimentConfig, out: Path) -> list[Path]:
    """Fig. 14 into the output folder ``out`` (replaced as a whole, atomically)."""
    from lpalfd.io.outdir import check_output_dir

    check_output_dir(out)  # before the experiments, not after them
    _, teacher = _prepare(cfg)
    res = run_fig14(teacher, cfg)
    return _in_output_dir(out, lambda d: write_fig14(res, d))


def reproduce_table2(cfg: ExperimentConfig, out: Path) -> list[Path]:
    """Table 2 / Fig. 17 into the output folder ``out`` (replaced as a whole, atomically)."""
    from lpalfd.io.outdir import check_output_dir

    if set(cfg.robots) != {"pr2", "meka"}:
        raise LpalfdError("table2 needs both robots (pr2 and meka)")
    check_output_dir(out)
    _, teacher = _prepare(cfg)
    data = run_table2(teacher, cfg)
    return _in_output_dir(out, lambda d: write_table2(data, d))


def reproduce_letters(cfg: ExperimentConfig, out: Path) -> list[Path]:
    """Run 0 at the largest size only, both robots and the three Meka routes."""
    from lpalfd.io.outdir import check_output_dir

    check_output_dir(out)
    size = max(cfg.sizes)
    one = dataclasses.replace(cfg, runs=1, sizes=(size,))
    letters2d, teacher = _prepare(one)
    res = run_fig14(teacher, one, keep_routes_at=size, teacher_robot="pr2")
    t2 = None
    if {"pr2", "meka"} <= set(one.robots):
        t2 = run_table2(teacher, one, fig14_items=res.items, keep_routes_at=size)
    return _in_output_dir(
        out, lambda d: write_letter_figures(res, t2, letters2d, d, cfg.label, size)
    )


def reproduce_sensitivity(
    cfg: ExperimentConfig, out: Path, settings: list[str] | None = None
) -> list[Path]:
    """The paper protocol under the settings the paper omits (:mod:`.sensitivity`)."""
    from lpalfd.experiments.sensitivity import run_sensitivity, variants, write_sensitivity
    from lpalfd.io.outdir import check_output_dir

    if set(cfg.robots) != {"pr2", "meka"}:
        raise LpalfdError("sensitivity needs both robots (pr2 and meka)")
    variants(cfg, settings)  # an unknown --vary before the experiments
    check_output_dir(out)
    data = run_sensitivity(cfg, settings)
    return _in_output_dir(out, lambda d: write_sensitivity(data, d))


def reproduce_all(cfg: ExperimentConfig, out: Path) -> list[Path]:
    """Fig. 14, Table 2 / Fig. 17 (reusing Fig. 14's Meka runs), letter figures, report."""
    if set(cfg.robots) != {"pr2", "meka"}:
        raise LpalfdError("'reproduce all' needs both robots (pr2 and meka)")
    from lpalfd.io.outdir import check_output_dir

    check_output_dir(out)
    t0 = time.perf_counter()
    letters2d, teacher = _prepare(cfg)
    size = max(cfg.sizes)
    stage("[2] Fig. 14: human -> PR2 / Meka, PA / LPA / IK", cfg.progress)
    res = run_fig14(teacher, cfg, keep_routes_at=size, teacher_robot="pr2")
    stage("[3] Table 2 / Fig. 17: PR2 -> Meka (refined, unrefined)", cfg.progress)
    t2 = run_table2(teacher, cfg, fig14_items=res.items, keep_routes_at=size)
    claims = {p: check_claims(res.data["protocols"][p], t2["protocols"][p]) for p in cfg.protocols}

    def write(d: Path) -> list[Path]:
        from lpalfd.io.atomic import atomic_write
        from lpalfd.io.jsonsafe import write_json

        paths = write_fig14(res, d)
        paths += write_table2(t2, d)
        stage("[4] letter figures (Figs. 15, 16, 18)", cfg.progress)
        paths += write_letter_figures(res, t2, letters2d, d, cfg.label, size)
        wall = time.perf_counter() - t0
        write_json(d / "claims.json", {"claims": claims, "dataset": cfg.label,
                                       "wall_time_s": wall}, indent=1)  # fmt: skip
        with atomic_write(d / "report.md") as fh:
            fh.write(report_markdown(res.data, t2, claims, wall))
        return [*paths, d / "claims.json", d / "report.md"]

    return _in_output_dir(out, write)


__all__ = [
    "PAPER_TABLE2",
    "check_claims",
    "report_markdown",
    "reproduce_all",
    "reproduce_fig14",
    "reproduce_letters",
    "reproduce_sensitivity",
    "reproduce_table2",
    "write_letter_figures",
]
