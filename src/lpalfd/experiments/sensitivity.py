"""``lpalfd reproduce sensitivity``: the paper protocol under the settings the paper omits.

Section 5 gives no letter size, no babbling range, two readings of what the encoding
error is measured against, and does not say what changes from one of its 5 runs to the
next. The reproduction fixes one reading of each (:data:`CHOSEN`, argued in
docs/reproducing-the-paper.md, "The settings the paper does not give") and this module
measures how the paper protocol's Table 2 numbers move when one setting at a time takes
its other values (:data:`SETTINGS`):

* ``letter_size``: letter height in the human frame, 0.1 / 0.14 / 0.2 m;
* ``babble_spread``: half-width of the babbling box around the robot home, 0.6 / 0.8 /
  1.0 rad;
* ``encoding_reference``: the encoding error against the letter (``"letter"``) or against
  the IK baseline's DMP reproduction (``"ik-dmp"``);
* ``draw_letters``: every run draws its own 5 demonstrations per letter and its own
  placement (``True``), or all runs share one set placed once (``False``).

Each variant is one Table 2 under the paper protocol (Human -> Meka at every size,
Human -> PR2 at the largest, PR2 -> Meka refined and unrefined at every size; best size
per route as in Table 2) plus the Human -> PR2 LPA row at the largest size. One variant
costs about what ``reproduce table2 --protocols paper`` does.
"""

from __future__ import annotations

import dataclasses
import time
from pathlib import Path
from typing import Any

import numpy as np

from lpalfd.exceptions import ConfigError
from lpalfd.experiments.paper import PAPER_TABLE2, ROUTE_TITLES, ROUTES
from lpalfd.experiments.runner import (
    ExperimentConfig,
    fig14_task,
    fmt_mm,
    load_demos,
    make_teachers,
    run_tasks,
    stage,
    teacher_of,
)

__all__ = [
    "CHOSEN",
    "SETTINGS",
    "run_sensitivity",
    "sensitivity_markdown",
    "table2_verdicts",
    "variants",
    "write_sensitivity",
]

#: The settings varied and their values (the paper gives none of them).
SETTINGS: dict[str, tuple[Any, ...]] = {
    "letter_size": (0.1, 0.14, 0.2),
    "babble_spread": (0.6, 0.8, 1.0),
    "encoding_reference": ("letter", "ik-dmp"),
    "draw_letters": (False, True),
}
#: What each setting means, for the table.
SETTING_TITLES = {
    "letter_size": "letter height (m)",
    "babble_spread": "babbling half-width (rad)",
    "encoding_reference": "encoding reference",
    "draw_letters": "runs draw their own letters and placement",
}
#: The reading the reproduction takes of each (docs/reproducing-the-paper.md says why);
#: equal to :class:`~lpalfd.experiments.runner.ExperimentConfig`'s defaults.
CHOSEN: dict[str, Any] = {
    "letter_size": 0.2,
    "babble_spread": 0.6,
    "encoding_reference": "letter",
    "draw_letters": False,
}
#: Routes of the table: Table 2's three and Human -> PR2 (Fig. 14's LPA at the largest size).
SENS_ROUTES = ("human-meka", "human-pr2", *ROUTES[1:])
SENS_TITLES = {**ROUTE_TITLES, "human-pr2": "Human -> PR2"}


def variants(
    cfg: ExperimentConfig, settings: tuple[str, ...] | list[str] | None = None
) -> list[tuple[str, Any]]:
    """``("chosen", None)`` then ``(setting, value)`` for each value other than ``cfg``'s.

    One setting at a time around the configuration's reading (not the full grid).
    """
    names = list(SETTINGS) if settings is None else list(settings)
    bad = [n for n in names if n not in SETTINGS]
    if bad or not names:
        raise ConfigError(f"--vary must be among {list(SETTINGS)}, got {names}")
    out: list[tuple[str, Any]] = [("chosen", None)]
    for n in dict.fromkeys(names):
        out += [(n, v) for v in SETTINGS[n] if v != getattr(cfg, n)]
    return out


def _summary(grid_map: np.ndarray, grid_enc: np.ndarray, sizes: list[int]) -> dict[str, Any]:
    from lpalfd.experiments.table2 import _route_summary

    r = _route_summary(grid_map, grid_enc, sizes)
    r.pop("curve")
    return r


def _one(cfg: ExperimentConfig, teachers: Any) -> dict[str, Any]:
    """Table 2 (and Human -> PR2) under the paper protocol for one configuration."""
    from lpalfd.experiments.table2 import run_table2

    sizes, runs, largest = list(cfg.sizes), list(range(cfg.runs)), max(cfg.sizes)
    tasks = [(teacher_of(teachers, r), "pr2", r, largest, cfg, ("lpa",), False, True)
             for r in runs]  # fmt: skip
    tasks += [(teacher_of(teachers, r), "meka", r, n, cfg, ("lpa",), False, False)
              for r in runs for n in sorted(sizes, reverse=True)]  # fmt: skip
    items = run_tasks(fig14_task, tasks, jobs=cfg.jobs, desc="human -> PR2/Meka",
                      progress=cfg.progress, backend=cfg.backend)  # fmt: skip
    t2 = run_table2(teachers, cfg, fig14_items=items)
    routes = {k: dict(v) for k, v in t2["protocols"]["paper"]["routes"].items()}
    for v in routes.values():
        v.pop("curve", None)
        v.pop("paper", None)
    pr2 = sorted((it for it in items if it["robot"] == "pr2"), key=lambda it: it["run"])
    grid = {m: np.array([[it["protocols"]["paper"]["lpa"][f"{m}_error_m"]] for it in pr2])
            for m in ("mapping", "encoding")}  # fmt: skip
    routes["human-pr2"] = _summary(grid["mapping"], grid["encoding"], [largest])
    routes["human-pr2"]["runs"] = len(pr2)
    return {"routes": routes, "meka_letter_size_m": t2["protocols"]["paper"]["meka_letter_size_m"]}


def run_sensitivity(
    cfg: ExperimentConfig, settings: tuple[str, ...] | list[str] | None = None
) -> dict[str, Any]:
    """Every variant of :func:`variants` under the paper protocol (the sensitivity.json content).

    The teacher (human IK traces) is made once per letter size and letter drawing and
    shared by the variants that differ only in the babbling or the encoding reference.
    """
    cfg = dataclasses.replace(cfg, protocols=("paper",), refine_runs=0)
    t_all = time.perf_counter()
    every = None
    shared = load_demos(cfg)
    teachers: dict[tuple[float, bool], Any] = {}
    rows = []
    for setting, value in variants(cfg, settings):
        vc = cfg if setting == "chosen" else dataclasses.replace(cfg, **{setting: value})
        stage(f"[sensitivity] {setting} = {value if setting != 'chosen' else 'as chosen'}",
              cfg.progress)  # fmt: skip
        t0 = time.perf_counter()
        key = (float(vc.letter_size), bool(vc.draw_letters))
        if key not in teachers:
            if vc.draw_letters and every is None:
                every = load_demos(cfg, every_demo=True)
            teachers[key] = make_teachers(every if vc.draw_letters else shared, vc)
        row = _one(vc, teachers[key])
        row.update({
            "setting": setting,
            "value": value,
            "config": {n: getattr(vc, n) for n in SETTINGS},
            "time_s": time.perf_counter() - t0,
        })  # fmt: skip
        rows.append(row)
    return {
        "format": "lpalfd-sensitivity-1",
        "protocol": "paper",
        "chosen": {n: getattr(cfg, n) for n in SETTINGS},
        "config": cfg.to_dict(),
        "dataset": cfg.label,
        "rows": rows,
        "wall_time_s": time.perf_counter() - t_all,
    }


def table2_verdicts(routes: dict[str, Any]) -> dict[str, bool]:
    """The paper's Table 2 claims from one Table 2 (``routes`` as in table2.json).

    ``similar``: the refined PR2 teacher about as good as the human (its means below the
    human's or within the sum of the standard deviations, mapping and encoding);
    ``worse``: the unrefined route worse than both (both metrics); ``target``: Human ->
    Meka mapping <= 4.5 mm and encoding <= 14 mm (``lpalfd.experiments.report``'s
    criteria, which uses this too).
    """
    from lpalfd.experiments.report import TARGET_ENCODING, TARGET_MAPPING

    h, ref, unr = (
        routes["human-meka"],
        routes["pr2-meka-refined"],
        routes["human-pr2-meka-unrefined"],
    )
    similar = worse = True
    for m in ("mapping_error_m", "encoding_error_m"):
        dh, dr, du = h[m], ref[m], unr[m]
        similar = similar and (
            dr["mean"] <= dh["mean"] or abs(dr["mean"] - dh["mean"]) <= dh["std"] + dr["std"]
        )
        worse = worse and du["mean"] > max(dh["mean"], dr["mean"])
    target = (
        h["mapping_error_m"]["mean"] <= TARGET_MAPPING
        and h["encoding_error_m"]["mean"] <= TARGET_ENCODING
    )
    return {"similar": bool(similar), "worse": bool(worse), "target": bool(target)}


#: Columns of the verdicts (:func:`table2_verdicts`) in the table.
VERDICT_TITLES = {
    "similar": "refined PR2 ≈ human",
    "worse": "unrefined worst",
    "target": "Human -> Meka <= 4.5 / 14 mm",
}


def _value(v: Any) -> str:
    if isinstance(v, bool):
        return "yes" if v else "no (shared)"
    return str(v)


def sensitivity_markdown(data: dict[str, Any], *, times: bool = True) -> str:
    """The sensitivity table: one row per variant, Table 2's cells (mm, mean ± std over runs).

    ``times``: a wall-time column per variant (volatile: measured anew on every run).
    """
    chosen = data["chosen"]
    head = ["setting", "value"]
    head += [f"{SENS_TITLES[r]}: mapping / encoding" for r in SENS_ROUTES]
    head += ["best N", *VERDICT_TITLES.values()] + (["time [s]"] if times else [])
    lines = ["| " + " | ".join(head) + " |", "|" + "---|" * len(head)]
    paper = ["paper's Table 2", "-"]
    for r in SENS_ROUTES:
        pp = PAPER_TABLE2.get(r)
        paper.append(f"{fmt_mm(*pp['mapping'])} / {fmt_mm(*pp['encoding'])}" if pp else "-")
    own = table2_verdicts({
        r: {f"{m}_error_m": dict(zip(("mean", "std"), PAPER_TABLE2[r][m], strict=True))
            for m in ("mapping", "encoding")}
        for r in ROUTES
    })  # fmt: skip
    paper += ["-"] + ["PASS" if own[k] else "FAIL" for k in VERDICT_TITLES]
    lines.append("| " + " | ".join(paper + (["-"] if times else [])) + " |")
    for row in data["rows"]:
        if row["setting"] == "chosen":
            name = "chosen reading"
            value = (
                f"{chosen['letter_size']} m, ±{chosen['babble_spread']} rad, "
                f"{chosen['encoding_reference']}, "
                + ("drawn per run" if chosen["draw_letters"] else "shared")
            )
        else:
            name, value = SETTING_TITLES[row["setting"]], _value(row["value"])
        cells = [name, value]
        for r in SENS_ROUTES:
            d = row["routes"][r]
            cells.append(" / ".join(fmt_mm(d[f"{m}_error_m"]["mean"], d[f"{m}_error_m"]["std"])
                                    for m in ("mapping", "encoding")))  # fmt: skip
        cells.append("/".join(str(row["routes"][r]["best_size"]) for r in ROUTES))
        verdicts = table2_verdicts(row["routes"])
        cells += ["PASS" if verdicts[k] else "FAIL" for k in VERDICT_TITLES]
        if times:
            cells.append(f"{row['time_s']:.0f}")
        lines.append("| " + " | ".join(cells) + " |")
    cfg = data["config"]
    lines += [
        "",
        f"Paper protocol; {data['dataset']}; {len(cfg['letters'] or []) or 'all'} letters x "
        f"{cfg['n_demos']} demonstrations, sizes {', '.join(map(str, cfg['sizes']))}, "
        f"{cfg['runs']} runs, seed {cfg['seed']}. One setting changed at a time from the "
        "chosen reading; best N: Human -> Meka / PR2 -> Meka / Human -> PR2 -> Meka "
        "(Human -> PR2: the largest size). The last columns are the paper's Table 2 "
        "claims checked as `reproduce all` checks them (docs/reproducing-the-paper.md, "
        '"How the claims are checked", 4 and 5).',
    ]
    return "\n".join(lines) + "\n"


def write_sensitivity(data: dict[str, Any], out: Path) -> list[Path]:
    """DIR/sensitivity.json and DIR/sensitivity.md."""
    from lpalfd.io.atomic import atomic_write
    from lpalfd.io.jsonsafe import write_json

    out.mkdir(parents=True, exist_ok=True)
    pj, pm = out / "sensitivity.json", out / "sensitivity.md"
    write_json(pj, data, indent=1)
    with atomic_write(pm) as fh:
        fh.write(
            "# The paper protocol under the settings the paper does not give\n\n"
            + sensitivity_markdown(data)
        )
    return [pj, pm]
