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
    Teachers,
    fig14_task,
    fmt_mm,
    run_tasks,
    scores,
    teacher_of,
)
from lpalfd.experiments.setup import Letters, TeacherDemos


def pr2_to_meka_mapping():
    """``f_post`` from PR2 postures to Meka postures: ``f_meka o f_pr2^-1``."""
    from lpalfd.correspondence.posture import PostureMapping

    return PostureMapping.for_robot("meka").compose(
        PostureMapping.for_robot("pr2").inverse_mapping()
    )


def table2_task(
    pr2_teachers: dict[str, TeacherDemos],
    mapped_pr2: dict[str, dict[str, Letters]],
    run: int,
    size: int,
    cfg: ExperimentConfig,
    keep_routes: bool = False,
) -> dict[str, Any]:
    """PR2 -> Meka at one (run, size): the refined and the unrefined route, per protocol.

    ``pr2_teachers`` / ``mapped_pr2`` are per ``T_aux`` form (from the human -> PR2 items).
    One Meka babbling; per ``T_aux`` one alignment and one LPA fit, shared by both
    routes. Protocols that refine add ``"<route>+refine"``: the refined route refined on
    the Meka's learned model; the unrefined route from what the PR2 got by LPA +
    refinement (on its own babbling), mapped by the same LPA and refined on the Meka's.
    Refinement runs at the largest size only, on the first ``cfg.refine_runs`` runs.
    """
    import functools

    from lpalfd.experiments.pipeline import (
        _robot_up,
        ik_joints,
        map_letters,
        refine_letters,
        score_routes,
    )
    from lpalfd.experiments.protocols import get_protocols
    from lpalfd.experiments.runner import (
        _encodings,
        _forward_model,
        babble_setups,
        reference_ik_dmp,
    )
    from lpalfd.kinematics import load_arm
    from lpalfd.transfer.chain import make_mapping

    t0 = time.perf_counter()
    seed = cfg.babble_seed(run, TABLE2_SEED_OFFSET)
    protos = get_protocols(cfg.protocols)
    meka = load_arm("meka")
    auxes = list(dict.fromkeys(p.aux_transform for p in protos))
    setups = babble_setups(
        {a: pr2_teachers[a] for a in auxes}, meka, pr2_to_meka_mapping(), size, seed,
        spread=cfg.babble_spread,
    )  # fmt: skip
    # refinement at the largest size only (its cost, see fig14_task)
    do_refine = size == max(cfg.sizes) and run < cfg.refine_runs and any(p.refine for p in protos)
    forward = _forward_model(setups[auxes[0]]) if do_refine else None
    out: dict[str, Any] = {"run": run, "size": size, "protocols": {}}
    kept: dict[str, Any] = {}
    for aux, setup in setups.items():
        teacher = pr2_teachers[aux]
        mine = [p for p in protos if p.aux_transform == aux]
        encs = _encodings(mine, teacher)
        targets = setup.targets(teacher.points)
        corr = setup.correspondences
        model = make_mapping("lpa", random_state=seed, **cfg.lpa_params("meka"))
        model.fit(corr.source, corr.target)
        info = {"n_samples": corr.n_samples, "n_components": int(model.n_components_)}
        score = functools.partial(
            score_routes, robot=meka, targets=targets, dt=teacher.dt, encodings=encs,
            up=_robot_up(setup, teacher), info=info,
        )  # fmt: skip
        refine = forward is not None and any(p.refine for p in mine)
        res: dict[str, dict[Any, RouteResult]] = {}
        sources = {
            "pr2-meka-refined": teacher.source_vectors(),
            "human-pr2-meka-unrefined": mapped_pr2[aux]["lpa"],
        }
        for route, src in sources.items():
            joints, _ = map_letters(model, src, meka.n_joints)
            res[route] = score(route, joints=joints)
            if refine:
                if route == "human-pr2-meka-unrefined":
                    joints, _ = map_letters(model, mapped_pr2[aux]["lpa+refine"], meka.n_joints)
                ref, _ = refine_letters(forward, meka, joints, targets)
                res[route + "+refine"] = score(route + "+refine", joints=ref)
        if keep_routes or cfg.encoding_reference == "ik-dmp":
            iks, _ = ik_joints(setup, teacher)
            res["ik"] = score("ik", joints=iks)
        if cfg.encoding_reference == "ik-dmp":
            res = reference_ik_dmp(res)
        for p in mine:
            pr = {m: r[p.encoding] for m, r in res.items()}
            if not p.refine:
                pr = {m: r for m, r in pr.items() if not m.endswith("+refine")}
            out["protocols"][p.name] = {m: scores(r) for m, r in pr.items() if m != "ik"}
            kept[p.name] = pr
    if keep_routes:
        out["routes"] = kept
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


def _grid(
    items: list[dict[str, Any]], proto: str, key: str, sizes: list[int], runs: list[int], m: str
) -> np.ndarray:
    look = {(it["run"], it["size"]): it for it in items}
    return np.array(
        [[look[(r, n)]["protocols"][proto][key][f"{m}_error_m"] for n in sizes] for r in runs],
        float,
    )


#: Route keys of the refinement rows (ours; not the paper's method) and their titles.
REFINE_ROUTES = tuple(f"{r}+refine" for r in ROUTES)


def route_title(name: str) -> str:
    """Title of a Table 2 row (``+refine``: LPA + refinement, not the paper's method)."""
    if name.endswith("+refine"):
        return f"{ROUTE_TITLES[name[: -len('+refine')]]}, LPA + refinement (not the paper's)"
    return ROUTE_TITLES[name]


def run_table2(
    teacher: Teachers,
    cfg: ExperimentConfig,
    *,
    fig14_items: list[dict[str, Any]] | None = None,
    keep_routes_at: int | None = None,
) -> dict[str, Any]:
    """Table 2 / Fig. 17 numbers per protocol (the table2.json content).

    ``data["protocols"][name]`` holds ``routes`` (the three routes, and for protocols
    that refine the ``+refine`` rows at the largest size), ``meka_letter_size_m`` and
    ``_routes`` (trajectories, for the letter figures).

    ``teacher``: one shared by every run, or one per run (``cfg.draw_letters``).
    ``fig14_items`` are reused when given (they must hold the Meka LPA items at every
    size and the PR2 items at the largest size with ``robot_teacher``); otherwise the
    needed human -> Meka and human -> PR2 items are computed here (LPA only).
    """
    from lpalfd.experiments.protocols import get_protocols

    sizes, runs, largest = list(cfg.sizes), list(range(cfg.runs)), max(cfg.sizes)
    if fig14_items is None:
        tasks = [
            (teacher_of(teacher, r), "pr2", r, largest, cfg, ("lpa",), False, True) for r in runs
        ]
        for r in runs:
            for n in sorted(sizes, reverse=True):
                keep = keep_routes_at == n and r == 0
                tasks.append((teacher_of(teacher, r), "meka", r, n, cfg, ("lpa",), keep, False))
        fig14_items = run_tasks(
            fig14_task,
            tasks,
            jobs=cfg.jobs,
            desc="table2: human -> PR2/Meka",
            progress=cfg.progress,
            backend=cfg.backend,
        )
    teachers = {
        it["run"]: (it["robot_teacher"], it["mapped"])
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
        table2_task,
        tasks2,
        jobs=cfg.jobs,
        desc="table2: PR2 -> Meka",
        progress=cfg.progress,
        backend=cfg.backend,
    )
    meka = [it for it in fig14_items if it["robot"] == "meka"]
    data: dict[str, Any] = {"protocols": {}, "config": cfg.to_dict(), "dataset": cfg.label}
    for proto in get_protocols(cfg.protocols):
        pn = proto.name
        grids: dict[str, tuple[list[dict[str, Any]], str, list[int], list[int]]] = {
            "human-meka": (meka, "lpa", sizes, runs),
            "pr2-meka-refined": (items2, "pr2-meka-refined", sizes, runs),
            "human-pr2-meka-unrefined": (items2, "human-pr2-meka-unrefined", sizes, runs),
        }
        if proto.refine:
            rr = runs[: cfg.refine_runs]
            grids["human-meka+refine"] = (meka, "lpa+refine", [largest], rr)
            for r in ROUTES[1:]:
                grids[r + "+refine"] = (items2, r + "+refine", [largest], rr)
        routes: dict[str, Any] = {}
        for name, (its, key, ns, rs) in grids.items():
            r = _route_summary(
                _grid(its, pn, key, ns, rs, "mapping"), _grid(its, pn, key, ns, rs, "encoding"),
                ns,
            )  # fmt: skip
            r["runs"] = len(rs)
            base = name.removesuffix("+refine")
            pp = PAPER_TABLE2[base]
            r["paper"] = {
                "mapping_error_m": {"mean": pp["mapping"][0], "std": pp["mapping"][1]},
                "encoding_error_m": {"mean": pp["encoding"][0], "std": pp["encoding"][1]},
            }
            routes[name] = r
        letter_sizes = [
            it["protocols"][pn][k]["letter_size_m"] for it in items2 for k in ROUTES[1:]
        ]
        kept: dict[str, RouteResult] = {}
        for it in items2:
            kept.update(it.get("routes", {}).get(pn, {}))
        for it in meka:
            got = it.get("routes", {}).get(pn)
            if got:
                kept["human-meka"] = got["lpa"]
                if "ik" in got:
                    kept["human-meka-ik"] = got["ik"]
        data["protocols"][pn] = {
            "title": proto.title,
            "protocol": proto.to_dict(),
            "routes": routes,
            "meka_letter_size_m": float(np.mean(letter_sizes)),
            "dataset": cfg.label,
            "_routes": kept,
        }
    return data


def _cell(r: dict[str, Any] | None, key: str) -> str:
    if r is None:
        return "-"
    return fmt_mm(r[key]["mean"], r[key]["std"])


def table2_markdown(data: dict[str, Any]) -> str:
    """Table 2 as markdown: the paper's numbers, then each protocol's (mm).

    Rows ``... LPA + refinement`` exist for protocols that refine (ours) and are not the
    paper's method: the paper's column repeats the plain LPA route's number for reference.
    """
    protos = list(data["protocols"])
    head = ["Route", "mapping, paper's Table 2"]
    head += [f"mapping, {p}" for p in protos] + ["encoding, paper's Table 2"]
    head += [f"encoding, {p}" for p in protos] + [f"best N ({'/'.join(protos)})"]
    lines = [
        f"Data: {data['dataset']}. Mean ± std over runs (mm), at each route's best size.",
        "",
        "| " + " | ".join(head) + " |",
        "|" + "---|" * len(head),
    ]
    names = list(ROUTES) + [
        r for r in REFINE_ROUTES if any(r in d["routes"] for d in data["protocols"].values())
    ]
    for name in names:
        pp = PAPER_TABLE2[name.removesuffix("+refine")]
        rs = [data["protocols"][p]["routes"].get(name) for p in protos]
        paper_m = "(" + fmt_mm(*pp["mapping"]) + ")" if name.endswith("+refine") else fmt_mm(
            *pp["mapping"])  # fmt: skip
        paper_e = "(" + fmt_mm(*pp["encoding"]) + ")" if name.endswith("+refine") else fmt_mm(
            *pp["encoding"])  # fmt: skip
        cells = [route_title(name), paper_m]
        cells += [_cell(r, "mapping_error_m") for r in rs] + [paper_e]
        cells += [_cell(r, "encoding_error_m") for r in rs]
        cells.append("/".join("-" if r is None else str(r["best_size"]) for r in rs))
        lines.append("| " + " | ".join(cells) + " |")
    lines.append("")
    for p in protos:
        lines.append(f"- **{p}**: {data['protocols'][p]['title']}.")
    if any(n.endswith("+refine") for n in names):
        lines.append(
            "- *LPA + refinement* rows: not the paper's method (our refinement on the "
            "forward model learned from the babbling), at the largest size only, on the "
            f"first {_refine_runs(data)} run(s) (std over those); the paper's column shows "
            "its plain-LPA number for reference."
        )
    return "\n".join(lines) + "\n"


def _refine_runs(data: dict[str, Any]) -> int:
    return max(
        (r.get("runs", 0) for d in data["protocols"].values() for n, r in d["routes"].items()
         if n.endswith("+refine")),
        default=0,
    )  # fmt: skip


def table2_json(data: dict[str, Any]) -> dict[str, Any]:
    """table2.json content (no trajectories)."""
    out = {k: v for k, v in data.items() if not k.startswith("_") and k != "protocols"}
    out["protocols"] = {
        p: {k: v for k, v in d.items() if not k.startswith("_")}
        for p, d in data["protocols"].items()
    }
    return out


def write_table2(data: dict[str, Any], out: Path) -> list[Path]:
    """DIR/table2.json, DIR/table2.md and DIR/fig17_<protocol>.png (one per protocol)."""
    from lpalfd.experiments.figures import plot_fig17

    out.mkdir(parents=True, exist_ok=True)
    pj, pm = out / "table2.json", out / "table2.md"
    pj.write_text(json.dumps(table2_json(data), indent=1))
    pm.write_text(
        "# Table 2: transfer to the Meka (best size per route, mean ± std over runs)\n\n"
        + table2_markdown(data)
    )
    pngs = []
    for p, d in data["protocols"].items():
        pp = out / f"fig17_{p}.png"
        plot_fig17({"routes": {k: d["routes"][k] for k in ROUTES}, "dataset": data["dataset"]}, pp)
        pngs.append(pp)
    return [*pngs, pj, pm]
