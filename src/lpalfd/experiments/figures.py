"""Figures of Section 5 (matplotlib, Agg backend: no display needed).

* :func:`plot_fig14` - error against sample size, PA / LPA with error bars, IK dashed;
* :func:`plot_fig17` - the three routes to the Meka against sample size;
* :func:`plot_letters` - reproductions overlaid on the ground truth (Figs. 15, 16, 18).

Letters live in 3-D (placed, scaled and rotated in the workspace); for the plots each
is mapped back onto its own 2-D plane by the least-squares affine map from the ground
truth to the original 2-D demonstration (point by point), so it reads upright.
"""

from __future__ import annotations

from pathlib import Path
from typing import Any

import numpy as np
from numpy.typing import NDArray

from lpalfd.experiments.pipeline import RouteResult
from lpalfd.experiments.setup import Letters

COLORS = {"pa": "tab:orange", "lpa": "tab:blue", "ik": "black"}
ROUTE_COLORS = {
    "human-meka": "tab:blue",
    "pr2-meka-refined": "tab:green",
    "human-pr2-meka-unrefined": "tab:red",
}


def _plt():
    import matplotlib

    matplotlib.use("Agg", force=True)
    import matplotlib.pyplot as plt

    return plt


def _save(fig: Any, path: Path, dpi: int) -> None:
    """Write a figure atomically (a kill never leaves a 0-byte or half-written image)."""
    from lpalfd.io.atomic import atomic_write

    fmt = Path(path).suffix.lstrip(".").lower() or "png"
    with atomic_write(path, "wb") as fh:
        fig.savefig(fh, format=fmt, dpi=dpi)


def plot_fig14(data: dict[str, Any], path: Path) -> Path:
    """Mapping (top) and encoding (bottom) error in mm against sample size, per robot."""
    plt = _plt()
    robots = list(data["robots"])
    fig, axes = plt.subplots(2, len(robots), figsize=(5.2 * len(robots), 7.0), squeeze=False)
    for j, robot in enumerate(robots):
        f = data["robots"][robot]
        sizes = np.asarray(f["sizes"])
        for i, m in enumerate(("mapping", "encoding")):
            ax = axes[i, j]
            for method, label in (("pa", "PA"), ("lpa", "LPA")):
                if method not in f:
                    continue
                ax.errorbar(sizes, np.asarray(f[method][f"{m}_mean"]) * 1000,
                            yerr=np.asarray(f[method][f"{m}_std"]) * 1000, marker="o",
                            capsize=4, color=COLORS[method], label=label)  # fmt: skip
            if "ik_baseline" in f:
                ik = f["ik_baseline"]
                ax.axhline(ik[f"{m}_mean"] * 1000, color="k", ls="--", label="IK baseline")
            ax.set_xlabel("training sample size N")
            ax.set_ylabel(f"{m} error (mm)")
            ax.set_title(f"{robot.upper()}: {m} error")
            ax.set_ylim(bottom=0)
            ax.grid(alpha=0.3)
            ax.legend(fontsize=8)
    fig.suptitle(f"Fig. 14 reproduction - {data['dataset']}", fontsize=10)
    fig.tight_layout()
    _save(fig, path, dpi=110)
    plt.close(fig)
    return path


def plot_fig17(data: dict[str, Any], path: Path) -> Path:
    """The three routes to the Meka: error against sample size (mm)."""
    from lpalfd.experiments.paper import ROUTE_TITLES

    plt = _plt()
    fig, axes = plt.subplots(1, 2, figsize=(10.5, 4.0))
    for i, m in enumerate(("mapping", "encoding")):
        ax = axes[i]
        for name, r in data["routes"].items():
            c = r["curve"]
            ax.errorbar(np.asarray(c["sizes"]), np.asarray(c[f"{m}_mean"]) * 1000,
                        yerr=np.asarray(c[f"{m}_std"]) * 1000, marker="o", capsize=4,
                        color=ROUTE_COLORS.get(name), label=ROUTE_TITLES.get(name, name))  # fmt: skip
        ax.set_xlabel("training sample size N")
        ax.set_ylabel(f"{m} error (mm)")
        ax.set_title(f"Meka: {m} error")
        ax.set_ylim(bottom=0)
        ax.grid(alpha=0.3)
        ax.legend(fontsize=8)
    fig.suptitle(f"Fig. 17 reproduction - {data['dataset']}", fontsize=10)
    fig.tight_layout()
    _save(fig, path, dpi=110)
    plt.close(fig)
    return path


def _plane_map(target: NDArray[np.float64], flat: NDArray[np.float64]):
    """Least-squares affine map 3-D -> 2-D sending ``target`` onto ``flat``."""
    n = min(target.shape[0], flat.shape[0])
    x = np.hstack([target[:n], np.ones((n, 1))])
    coef, *_ = np.linalg.lstsq(x, flat[:n], rcond=None)
    return lambda p: np.hstack([p, np.ones((p.shape[0], 1))]) @ coef


def plot_letters(
    route: RouteResult,
    letters2d: Letters,
    path: Path,
    *,
    title: str,
    ik: RouteResult | None = None,
    color: str = "tab:blue",
    label: str = "reproduction",
    ncols: int = 7,
) -> Path:
    """One panel per letter: ground truth (grey), IK baseline (dashed), reproduction."""
    plt = _plt()
    names = list(route.reproduction)
    ncols = min(ncols, len(names))
    nrows = int(np.ceil(len(names) / ncols))
    fig, axes = plt.subplots(nrows, ncols, figsize=(1.9 * ncols, 2.1 * nrows + 0.6), squeeze=False)
    for ax in axes.ravel():
        ax.set_axis_off()
    for ax, k in zip(axes.ravel(), names, strict=False):
        tgt = route.targets[k][0]
        to2d = _plane_map(tgt, np.asarray(letters2d[k][0], float))
        ax.plot(*to2d(tgt).T, color="0.7", lw=4, solid_capstyle="round")
        if ik is not None and k in ik.reproduction:
            ax.plot(*to2d(ik.reproduction[k]).T, "k--", lw=1)
        ax.plot(*to2d(route.reproduction[k]).T, color=color, lw=1.4)
        ax.set_title(f"{k[:10]}: {route.encoding_error[k] * 1000:.1f} mm", fontsize=8)
        ax.set_aspect("equal", adjustable="datalim")
    from matplotlib.lines import Line2D

    handles = [Line2D([], [], color="0.7", lw=4, label="ground truth (demonstration)")]
    if ik is not None:
        handles.append(Line2D([], [], color="k", ls="--", label="IK baseline reproduction"))
    handles.append(Line2D([], [], color=color, label=label))
    fig.legend(handles=handles, loc="lower center", ncol=3, fontsize=8, frameon=False)
    fig.suptitle(title, fontsize=10)
    # fixed margins: the panels have no axes, and tight_layout (measuring every panel's
    # text) was half the time of a 26-letter figure
    top = 1.0 - 0.55 / fig.get_figheight()
    fig.subplots_adjust(left=0.01, right=0.99, bottom=0.45 / fig.get_figheight(), top=top,
                        wspace=0.05, hspace=0.35)  # fmt: skip
    _save(fig, path, dpi=100)
    plt.close(fig)
    return path
