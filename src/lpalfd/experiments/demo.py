"""``lpalfd demo``: the whole system on the embedded LASA shapes, in about a minute.

A human arm model demonstrates a handful of LASA handwriting shapes (about 0.2 m
tall); the human -> PR2 and human -> Meka mappings are learned from each robot's motor
babbling (N samples) with Procrustes Analysis (PA) and Local Procrustes Analysis (LPA);
the mapped trajectories are encoded by DMPs and reproduced on the robots. The IK
baseline (which, unlike PA and LPA, uses the robot model) is the reference. The demo
runs lpalfd's own defaults (the ``ours`` protocol of :mod:`.protocols`: DTW re-timing,
similarity ``T_aux``) and shows LPA + refinement (on the forward model learned from
the babbling; not the paper's method) next to LPA.
"""

from __future__ import annotations

import json
import time
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

from lpalfd.experiments.runner import (
    LASA_LABEL,
    ROBOTS,
    ExperimentConfig,
    fig14_task,
    load_demos,
    make_teacher,
    run_tasks,
    stage,
)

DEMO_SHAPES = ("Angle", "GShape", "NShape", "Sshape", "WShape")
METHOD_TITLES = {"pa": "PA", "lpa": "LPA", "lpa+refine": "LPA + refine", "ik": "IK baseline"}
#: Protocol of the demo (lpalfd's defaults).
DEMO_PROTOCOL = "ours"


@dataclass
class DemoResult:
    rows: list[dict[str, Any]]
    table: str
    paths: list[Path]
    wall_s: float


def demo_table(rows: list[dict[str, Any]]) -> str:
    """The printed table: errors in mm and in % of the letter height."""
    head = f"{'robot':<6} {'method':<12} {'mapping (mm)':>12} {'encoding (mm)':>13} {'mapping %':>10} {'encoding %':>11}"
    lines = [head, "-" * len(head)]
    for r in rows:
        lines.append(
            f"{r['robot']:<6} {METHOD_TITLES[r['method']]:<12} {r['mapping_error_m'] * 1000:>12.2f} "
            f"{r['encoding_error_m'] * 1000:>13.2f} {r['mapping_error_rel'] * 100:>9.2f}% "
            f"{r['encoding_error_rel'] * 100:>10.2f}%"
        )
    return "\n".join(lines)


def plot_demo(items: list[dict[str, Any]], letters2d: dict, path: Path, title: str) -> Path:
    """Rows: robots; columns: shapes. Ground truth, IK baseline, PA and LPA reproductions."""
    from lpalfd.experiments.figures import COLORS, _plane_map, _plt

    plt = _plt()
    names = list(letters2d)
    fig, axes = plt.subplots(
        len(items), len(names), figsize=(2.3 * len(names), 2.5 * len(items) + 0.7), squeeze=False
    )
    for i, it in enumerate(items):
        routes = it["routes"][DEMO_PROTOCOL]
        for j, k in enumerate(names):
            ax = axes[i, j]
            tgt = routes["lpa"].targets[k][0]
            to2d = _plane_map(tgt, np.asarray(letters2d[k][0], float))
            ax.plot(*to2d(tgt).T, color="0.75", lw=5, solid_capstyle="round", label="ground truth")
            for m, style in (("ik", "--"), ("pa", "-"), ("lpa", "-")):
                ax.plot(*to2d(routes[m].reproduction[k]).T, style, color=COLORS[m], lw=1.3,
                        label=METHOD_TITLES[m])  # fmt: skip
            ax.set_aspect("equal", adjustable="datalim")
            ax.set_xticks([])
            ax.set_yticks([])
            if j == 0:
                ax.set_ylabel(it["robot"].upper())
            if i == 0:
                ax.set_title(k, fontsize=9)
    h, lab = axes[0, 0].get_legend_handles_labels()
    fig.legend(h, lab, loc="lower center", ncol=4, fontsize=8, frameon=False)
    fig.suptitle(title, fontsize=9)
    fig.tight_layout(rect=(0, 0.05, 1, 0.94))
    fig.savefig(path, dpi=100)
    plt.close(fig)
    return path


def run_demo(
    out: Path,
    *,
    shapes: tuple[str, ...] = DEMO_SHAPES,
    n_demos: int = 3,
    n_samples: int = 3000,
    robots: tuple[str, ...] = ROBOTS,
    seed: int = 0,
    jobs: int = 1,
    backend: str = "loky",
    progress: bool = True,
) -> DemoResult:
    """Learn human -> robot mappings, transfer the shapes, score, plot (see module doc)."""
    t0 = time.perf_counter()
    cfg = ExperimentConfig(
        dataset="lasa", letters=tuple(shapes), n_demos=n_demos, sizes=(n_samples,), runs=1,
        seed=seed, robots=tuple(robots), jobs=jobs, backend=backend, progress=progress,
        protocols=(DEMO_PROTOCOL,),
    )  # fmt: skip
    letters2d = load_demos(cfg)
    stage(f"[1/3] human demonstrations: {len(letters2d)} LASA shapes x {n_demos}", progress)
    teacher = make_teacher(letters2d, cfg)
    stage(f"[2/3] babbling {n_samples} samples per robot; PA, LPA, IK baseline", progress)
    tasks = [(teacher, r, 0, n_samples, cfg, ("pa", "lpa", "ik"), True, False) for r in robots]
    items = run_tasks(
        fig14_task, tasks, jobs=jobs, desc="robots", progress=progress, backend=backend
    )
    rows = [
        {"robot": it["robot"], "method": m, **it["protocols"][DEMO_PROTOCOL][m]}
        for it in items
        for m in METHOD_TITLES
        if m in it["protocols"][DEMO_PROTOCOL]
    ]
    stage("[3/3] figure", progress)
    out.mkdir(parents=True, exist_ok=True)
    fig = plot_demo(
        items, letters2d, out / "demo.png",
        f"lpalfd demo: human -> PR2 / Meka, N = {n_samples} babbling samples - {LASA_LABEL}",
    )  # fmt: skip
    wall = time.perf_counter() - t0
    js = out / "demo.json"
    js.write_text(json.dumps({"dataset": LASA_LABEL, "config": cfg.to_dict(), "results": rows,
                              "wall_time_s": wall}, indent=1))  # fmt: skip
    return DemoResult(rows, demo_table(rows), [fig, js], wall)
