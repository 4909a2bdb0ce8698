"""Fig. 14: task-space error against training sample size, PA / LPA / IK baseline.

For each robot, run and size one :func:`~lpalfd.experiments.runner.fig14_task`;
means and one-standard-deviation error bars over runs. The IK baseline (whose ground
truth depends on each set-up's alignment) is summarised over all sizes and runs
(``ik_baseline``) and per size (``ik_baseline.per_size``).
"""

from __future__ import annotations

import csv
import json
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

from lpalfd.experiments.runner import (
    ExperimentConfig,
    Teachers,
    fig14_task,
    mean_std,
    run_tasks,
    teacher_of,
)

METHODS = ("pa", "lpa", "ik")
#: Methods aggregated per protocol (``lpa+refine``: ours, at the largest size only).
ALL_METHODS = ("pa", "lpa", "lpa+refine", "ik")


@dataclass
class Fig14Result:
    """Aggregated Fig. 14 numbers (``data``, the fig14.json content) and raw items."""

    data: dict[str, Any]
    items: list[dict[str, Any]] = field(repr=False)

    def items_for(self, robot: str, run: int | None = None, size: int | None = None) -> list:
        return [
            it
            for it in self.items
            if it["robot"] == robot
            and (run is None or it["run"] == run)
            and (size is None or it["size"] == size)
        ]


def _task_cost(robot: str, size: int) -> float:
    # LPA fit dominates and grows with N (more clusters on the PR2): schedule big first
    return size * (2.0 if robot == "pr2" else 1.0)


def fig14_tasks(
    teacher: Teachers,
    cfg: ExperimentConfig,
    *,
    robots: tuple[str, ...] | None = None,
    methods: tuple[str, ...] = METHODS,
    keep_routes_at: int | None = None,
    teacher_robot: str | None = None,
) -> list[tuple[Any, ...]]:
    """Work items (robot, run, size), most expensive first.

    ``keep_routes_at``: size at which run 0 keeps its trajectories (letter figures).
    ``teacher_robot``: this robot at the largest size also returns itself as a refined
    teacher (Table 2), for every run.
    """
    largest = max(cfg.sizes)
    tasks = []
    for robot in robots or cfg.robots:
        for run in range(cfg.runs):
            for size in cfg.sizes:
                keep = keep_routes_at is not None and run == 0 and size == keep_routes_at
                kt = robot == teacher_robot and size == largest
                tasks.append((teacher_of(teacher, run), robot, run, size, cfg, methods, keep, kt))
    tasks.sort(key=lambda t: -_task_cost(t[1], t[3]))
    return tasks


def aggregate(
    items: list[dict[str, Any]], cfg: ExperimentConfig, robots=None, protocol: str | None = None
) -> dict[str, Any]:
    """fig14.json content of one protocol (default: the first of ``cfg.protocols``).

    ``lpa+refine`` (protocols that refine) is scored at the largest size only, on the
    first ``cfg.refine_runs`` runs: its lists hold one value (``"runs"``: how many).
    """
    from lpalfd.experiments.protocols import PROTOCOLS

    pn = protocol or cfg.protocols[0]
    out: dict[str, Any] = {
        "robots": {},
        "config": cfg.to_dict(),
        "dataset": cfg.label,
        "protocol": PROTOCOLS[pn].to_dict(),
    }
    for robot in robots or cfg.robots:
        mine = [it for it in items if it["robot"] == robot]
        if not mine:
            continue
        sizes = sorted({it["size"] for it in mine})
        runs = sorted({it["run"] for it in mine})
        f: dict[str, Any] = {"sizes": sizes, "runs": len(runs)}
        for method in ALL_METHODS:
            ns = [n for n in sizes if any(
                it["size"] == n and method in it["protocols"][pn] for it in mine)]  # fmt: skip
            if not ns:
                continue
            rs = [r for r in runs if any(
                it["run"] == r and method in it["protocols"][pn] for it in mine)]  # fmt: skip
            grid = {
                m: np.array([[_get(mine, r, n, pn, method, m) for n in ns] for r in rs], float)
                for m in ("mapping", "encoding")
            }
            e: dict[str, Any] = {}
            if method == "lpa+refine":
                e["sizes"], e["runs"] = ns, len(rs)
            for m, g in grid.items():
                e[f"{m}_mean"] = g.mean(axis=0).tolist()
                e[f"{m}_std"] = g.std(axis=0).tolist()
            for m, g in grid.items():
                e[f"{m}_runs"] = g.tolist()
            if method == "ik":
                per_size = {k: v for k, v in e.items() if not k.endswith("_runs")}
                e1: dict[str, Any] = {}
                for m, g in grid.items():
                    mu, sd = mean_std(g)
                    e1[f"{m}_mean"], e1[f"{m}_std"] = mu, sd
                e1["per_size"] = per_size
                f["ik_baseline"] = e1
            else:
                if method == "lpa":
                    e["n_components_mean"] = [
                        float(np.mean([_get(mine, r, n, pn, method, "n_components") for r in runs]))
                        for n in sizes
                    ]
                f[method] = e
        f["letter_size_m"] = float(
            np.mean([
                it["protocols"][pn][k]["letter_size_m"]
                for it in mine for k in METHODS if k in it["protocols"][pn]
            ])
        )  # fmt: skip
        f["task_time_s"] = {
            str(n): float(np.mean([it["time_s"] for it in mine if it["size"] == n])) for n in sizes
        }
        out["robots"][robot] = f
    return out


def _get(
    items: list[dict[str, Any]], run: int, size: int, proto: str, method: str, metric: str
) -> float:
    for it in items:
        if it["run"] == run and it["size"] == size:
            key = metric if metric == "n_components" else f"{metric}_error_m"
            return float(it["protocols"][proto][method].get(key, np.nan))
    return float("nan")


def run_fig14(
    teacher: Teachers,
    cfg: ExperimentConfig,
    *,
    keep_routes_at: int | None = None,
    teacher_robot: str | None = None,
) -> Fig14Result:
    """Every (robot, run, size) item, aggregated per protocol (``data["protocols"]``)."""
    tasks = fig14_tasks(teacher, cfg, keep_routes_at=keep_routes_at, teacher_robot=teacher_robot)
    items = run_tasks(
        fig14_task,
        tasks,
        jobs=cfg.jobs,
        desc="fig14 (robot, run, size)",
        progress=cfg.progress,
        backend=cfg.backend,
    )
    data = {
        "protocols": {p: aggregate(items, cfg, protocol=p) for p in cfg.protocols},
        "config": cfg.to_dict(),
        "dataset": cfg.label,
    }
    return Fig14Result(data, items)


def write_fig14(result: Fig14Result, out: Path) -> list[Path]:
    """DIR/fig14.json, DIR/fig14.csv and DIR/fig14_<protocol>.png (one per protocol)."""
    from lpalfd.experiments.figures import plot_fig14

    out.mkdir(parents=True, exist_ok=True)
    data = result.data
    pj, pc = out / "fig14.json", out / "fig14.csv"
    pj.write_text(json.dumps(data, indent=1))
    with pc.open("w", newline="") as fh:
        w = csv.writer(fh)
        w.writerow(["dataset", "protocol", "robot", "method", "size", "metric", "mean_m",
                    "std_m", "runs"])  # fmt: skip
        for proto, pdata in data["protocols"].items():
            for row in _csv_rows(pdata):
                w.writerow([data["dataset"], proto, *row])
    pngs = []
    for proto, pdata in data["protocols"].items():
        pp = out / f"fig14_{proto}.png"
        plot_fig14(pdata, pp)
        pngs.append(pp)
    return [*pngs, pj, pc]


def _csv_rows(data: dict[str, Any]) -> list[list[Any]]:
    """fig14.csv rows of one protocol (without dataset and protocol)."""
    rows: list[list[Any]] = []
    for robot, f in data["robots"].items():
        for method in ("pa", "lpa", "lpa+refine"):
            if method not in f:
                continue
            for i, n in enumerate(f[method].get("sizes", f["sizes"])):
                for m in ("mapping", "encoding"):
                    rows.append([robot, method, n, m, f[method][f"{m}_mean"][i],
                                 f[method][f"{m}_std"][i], f["runs"]])  # fmt: skip
        if "ik_baseline" in f:
            ik = f["ik_baseline"]
            for i, n in enumerate(f["sizes"]):
                for m in ("mapping", "encoding"):
                    rows.append([robot, "ik", n, m, ik["per_size"][f"{m}_mean"][i],
                                 ik["per_size"][f"{m}_std"][i], f["runs"]])  # fmt: skip
            for m in ("mapping", "encoding"):
                rows.append([robot, "ik", "all", m, ik[f"{m}_mean"], ik[f"{m}_std"], f["runs"]])
    return rows
