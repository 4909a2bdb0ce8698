"""Table 2 and Fig. 17: three routes to the Meka (paper Section 5.2).

* ``human-meka``: human -> Meka with LPA (the Meka LPA results of Fig. 14);
* ``pr2-meka-refined``: the PR2 as a teacher that mastered the skills (its own IK
  traces the letters, :func:`~lpalfd.experiments.pipeline.robot_teacher`), PR2 -> Meka
  with LPA;
* ``human-pr2-meka-unrefined``: what the PR2 received from the human by LPA, mapped on
  to the Meka by the same PR2 -> Meka LPA model (errors accumulate).

The PR2 teacher of run ``r`` is the human -> PR2 set-up of run ``r`` at the largest
size. The PR2 -> Meka posture mapping is ``f_meka o f_pr2^-1``. For each route the
*best size* is the size with the lowest mean mapping error; Table 2 reports mean and
standard deviation over runs at that size.
"""

from __future__ import annotations

import json
import time
from pathlib import Path
from typing import Any

import numpy as np

from lpalfd.exceptions import LpalfdError
from lpalfd.experiments.paper import PAPER_TABLE2, ROUTE_TITLES, ROUTES
from lpalfd.experiments.pipeline import RouteResult
from lpalfd.experiments.runner import (
    TABLE2_SEED_OFFSET,
    ExperimentConfig,
    fig14_task,
    fmt_mm,
    run_tasks,
    scores,
)
from lpalfd.experiments.setup import Letters, TeacherDemos


def pr2_to_meka_mapping():
    """``f_post`` from PR2 postures to Meka postures: ``f_meka o f_pr2^-1``."""
    from lpalfd.correspondence.posture import PostureMapping

    return PostureMapping.for_robot("meka").compose(
        PostureMapping.for_robot("pr2").inverse_mapping()
    )


def table2_task(
    pr2_teacher: TeacherDemos,
    mapped_pr2: Letters,
    run: int,
    size: int,
    cfg: ExperimentConfig,
    keep_routes: bool = False,
) -> dict[str, Any]:
    """PR2 -> Meka at one (run, size): the refined and the unrefined route."""
    from lpalfd.experiments.pipeline import evaluate_ik_baseline, evaluate_mapping
    from lpalfd.experiments.setup import robot_setup
    from lpalfd.kinematics import load_arm

    t0 = time.perf_counter()
    seed = cfg.babble_seed(run, TABLE2_SEED_OFFSET)
    setup = robot_setup(
        pr2_teacher, load_arm("meka"), pr2_to_meka_mapping(), size, random_state=seed
    )
    refined, model, _ = evaluate_mapping(
        setup, pr2_teacher, "lpa", lpa_params=cfg.lpa_params("meka"), random_state=seed
    )
    unrefined, _, _ = evaluate_mapping(setup, pr2_teacher, "lpa", source=mapped_pr2, model=model)
    out: dict[str, Any] = {
        "run": run,
        "size": size,
        "pr2-meka-refined": scores(refined),
        "human-pr2-meka-unrefined": scores(unrefined),
    }
    if keep_routes:
        out["routes"] = {
            "pr2-meka-refined": refined,
            "human-pr2-meka-unrefined": unrefined,
            "ik": evaluate_ik_baseline(setup, pr2_teacher),
        }
    out["time_s"] = time.perf_counter() - t0
    return out


def _route_summary(grid_map: np.ndarray, grid_enc: np.ndarray, sizes: list[int]) -> dict[str, Any]:
    """R of table2.json from (runs, sizes) grids."""
    m_mean, e_mean = grid_map.mean(axis=0), grid_enc.mean(axis=0)
    best = int(np.argmin(m_mean))
    return {
        "mapping_error_m": {"mean": float(m_mean[best]), "std": float(grid_map[:, best].std())},
        "encoding_error_m": {"mean": float(e_mean[best]), "std": float(grid_enc[:, best].std())},
        "best_size": int(sizes[best]),
        "curve": {
            "sizes": list(sizes),
            "mapping_mean": m_mean.tolist(),
            "mapping_std": grid_map.std(axis=0).tolist(),
            "encoding_mean": e_mean.tolist(),
            "encoding_std": grid_enc.std(axis=0).tolist(),
            "mapping_runs": grid_map.tolist(),
            "encoding_runs": grid_enc.tolist(),
        },
    }


def _grid(items: list[dict[str, Any]], key: str, sizes: list[int], runs: list[int], m: str):
    look = {(it["run"], it["size"]): it for it in items}
    return np.array([[look[(r, n)][key][f"{m}_error_m"] for n in sizes] for r in runs], float)


def run_table2(
    teacher: TeacherDemos,
    cfg: ExperimentConfig,
    *,
    fig14_items: list[dict[str, Any]] | None = None,
    keep_routes_at: int | None = None,
) -> dict[str, Any]:
    """Table 2 / Fig. 17 numbers (the table2.json content; ``_routes``: trajectories).

    ``fig14_items`` are reused when given (they must hold the Meka LPA items at every
    size and the PR2 items at the largest size with ``robot_teacher``); otherwise the
    needed human -> Meka and human -> PR2 items are computed here (LPA only).
    """
    sizes, runs, largest = list(cfg.sizes), list(range(cfg.runs)), max(cfg.sizes)
    if fig14_items is None:
        tasks = [(teacher, "pr2", r, largest, cfg, ("lpa",), False, True) for r in runs]
        tasks += [
            (teacher, "meka", r, n, cfg, ("lpa",), keep_routes_at == n and r == 0, False)
            for r in runs
            for n in sorted(sizes, reverse=True)
        ]
        fig14_items = run_tasks(
            fig14_task,
            tasks,
            jobs=cfg.jobs,
            desc="table2: human -> PR2/Meka",
            progress=cfg.progress,
        )
    teachers = {
        it["run"]: (it["robot_teacher"], it["mapped_lpa"])
        for it in fig14_items
        if it["robot"] == "pr2" and "robot_teacher" in it
    }
    missing = [r for r in runs if r not in teachers]
    if missing:
        raise LpalfdError(f"no PR2 teacher for runs {missing}: run fig14 with teacher_robot='pr2'")
    tasks2 = [
        (teachers[r][0], teachers[r][1], r, n, cfg, keep_routes_at == n and r == 0)
        for r in runs
        for n in sorted(sizes, reverse=True)
    ]
    items2 = run_tasks(
        table2_task, tasks2, jobs=cfg.jobs, desc="table2: PR2 -> Meka", progress=cfg.progress
    )
    meka = [it for it in fig14_items if it["robot"] == "meka"]
    routes: dict[str, Any] = {}
    grids = {
        "human-meka": (meka, "lpa"),
        "pr2-meka-refined": (items2, "pr2-meka-refined"),
        "human-pr2-meka-unrefined": (items2, "human-pr2-meka-unrefined"),
    }
    for name, (its, key) in grids.items():
        r = _route_summary(
            _grid(its, key, sizes, runs, "mapping"), _grid(its, key, sizes, runs, "encoding"), sizes
        )
        p = PAPER_TABLE2[name]
        r["paper"] = {
            "mapping_error_m": {"mean": p["mapping"][0], "std": p["mapping"][1]},
            "encoding_error_m": {"mean": p["encoding"][0], "std": p["encoding"][1]},
        }
        routes[name] = r
    letter_sizes = [it[k]["letter_size_m"] for it in items2 for k in ROUTES[1:]]
    data: dict[str, Any] = {
        "routes": routes,
        "config": cfg.to_dict(),
        "dataset": cfg.label,
        "meka_letter_size_m": float(np.mean(letter_sizes)),
    }
    kept: dict[str, RouteResult] = {}
    for it in items2:
        kept.update(it.get("routes", {}))
    for it in meka:
        if "routes" in it:
            kept["human-meka"] = it["routes"]["lpa"]
            if "ik" in it["routes"]:
                kept["human-meka-ik"] = it["routes"]["ik"]
    data["_routes"] = kept
    return data


def table2_markdown(data: dict[str, Any]) -> str:
    """Table 2 as markdown, ours next to the paper's (mm)."""
    lines = [
        f"Data: {data['dataset']}.",
        "",
        "| Route | mapping error (mm), ours | paper | encoding error (mm), ours | paper | best size |",
        "|---|---|---|---|---|---|",
    ]
    for name in ROUTES:
        r = data["routes"][name]
        p = PAPER_TABLE2[name]
        lines.append(
            f"| {ROUTE_TITLES[name]} "
            f"| {fmt_mm(r['mapping_error_m']['mean'], r['mapping_error_m']['std'])} "
            f"| {fmt_mm(*p['mapping'])} "
            f"| {fmt_mm(r['encoding_error_m']['mean'], r['encoding_error_m']['std'])} "
            f"| {fmt_mm(*p['encoding'])} | {r['best_size']} |"
        )
    return "\n".join(lines) + "\n"


def write_table2(data: dict[str, Any], out: Path) -> list[Path]:
    """DIR/table2.json, DIR/table2.md and DIR/fig17.png."""
    from lpalfd.experiments.figures import plot_fig17

    out.mkdir(parents=True, exist_ok=True)
    pj, pm, pp = out / "table2.json", out / "table2.md", out / "fig17.png"
    pj.write_text(json.dumps({k: v for k, v in data.items() if not k.startswith("_")}, indent=1))
    pm.write_text(
        "# Table 2: transfer to the Meka (best size per route, mean ± std over runs)\n\n"
        + table2_markdown(data)
    )
    plot_fig17(data, pp)
    return [pp, pj, pm]
