"""The DMP on long, mocap-rate clips: basis count and derivatives (docs/dmp-forms.md).

A clip per duration: per joint (4), six sines of 0.1-1.5 Hz and 0.15 rad each (a waving
arm), sampled at 30 Hz. Each DMP is fitted on the clip and rolled out from its start,
to its goal, over its duration, with its first velocity as the fit saw it
(:meth:`lpalfd.skills.dmp.DMP.reproduction_error`); the table gives the largest
deviation (rad) over the clip, for finite differences (``derivatives="gradient"``, the
paper's reproduction) and the spline on a 4x grid (``derivatives="spline"``,
``oversample=4``, the users' default), at fixed basis counts and with ``n_basis="auto"``
(the count it chose in brackets).

Usage::

    python bench/bench_dmp_long_clips.py [--durations 3.7 10 20] [--fps 30] [--seed 0]
    python bench/bench_dmp_long_clips.py --write-docs | --check-docs

``--write-docs`` writes the table into docs/dmp-forms.md (block ``bench_dmp_long_clips``,
the default durations, rate and seed only), ``--check-docs`` fails when it differs
(bench/_docblock.py).
"""

from __future__ import annotations

import argparse

import numpy as np

from _docblock import DocBlock, add_doc_args, publish
from lpalfd.skills.dmp import DMP

COUNTS = (50, 200, 400, 800)


def clip(duration: float, fps: float, rng: np.random.Generator) -> np.ndarray:
    """``(T, 4)`` joint clip: six sines of 0.1-1.5 Hz, 0.15 rad each, per joint."""
    t = np.arange(0.0, duration, 1.0 / fps)
    q = np.zeros((t.size, 4))
    for j in range(4):
        for f in rng.uniform(0.1, 1.5, 6):
            q[:, j] += 0.15 * np.sin(2 * np.pi * f * t + rng.uniform(0, 6))
    return q


def table(durations: list[float], fps: float, seed: int) -> tuple[str, dict]:
    """The Markdown table: largest deviation (rad) per clip, form and basis count; and the
    numbers ``{(duration, form): (errors at COUNTS, auto error, auto count)}``."""
    found = {}
    rng = np.random.default_rng(seed)
    forms = {
        "finite differences": {"derivatives": "gradient"},
        "spline, 4x grid": {"derivatives": "spline", "oversample": 4},
    }
    head = " / ".join(str(n) for n in COUNTS)
    lines = ["| clip | " + " | ".join(f"{k}, {head} / auto" for k in forms) + " |"]
    lines.append("|---|" + "---|" * len(forms))
    for duration in durations:
        q = clip(duration, fps, rng)
        dt = 1.0 / fps
        cells = []
        for params in forms.values():
            errs = [
                DMP(n_basis=n, **params).fit(q, dt).reproduction_error(q, dt)[0] for n in COUNTS
            ]
            auto = DMP(n_basis="auto", **params).fit(q, dt)
            e_auto = auto.reproduction_error(q, dt)[0]
            found[(duration, params["derivatives"])] = (errs, e_auto, auto.n_basis)
            cells.append(" / ".join(f"{e:.1e}" for e in errs) + f" / {e_auto:.1e} ({auto.n_basis})")
        lines.append(f"| {duration:g} s, {fps:g} Hz | " + " | ".join(cells) + " |")
    return "\n".join(lines), found


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--durations", type=float, nargs="+", default=[3.7, 10.0, 20.0])
    ap.add_argument("--fps", type=float, default=30.0)
    ap.add_argument("--seed", type=int, default=0)
    add_doc_args(ap)
    args = ap.parse_args()
    text, found = table(args.durations, args.fps, args.seed)
    print(text)
    if (args.durations, args.fps, args.seed) == ([3.7, 10.0, 20.0], 30.0, 0):
        # README deviation 15: the finite differences' floor on the 20 s clip and what
        # the spline's "auto" reaches there
        floor = min(found[(20.0, "gradient")][0])
        _, e_auto, n_auto = found[(20.0, "spline")]
        blocks = [
            DocBlock("docs/dmp-forms.md", "bench_dmp_long_clips", text),
            DocBlock(
                "README.md", "bench_dmp_long_clips:floor", f"{floor:.1e}".replace("e-0", "e-")
            ),
            DocBlock(
                "README.md",
                "bench_dmp_long_clips:auto",
                f"{e_auto:.1e} rad at worst ({n_auto} basis functions".replace("e-0", "e-"),
            ),
        ]
        raise SystemExit(publish(args, blocks))
    if args.write_docs or args.check_docs:
        raise SystemExit("--write-docs / --check-docs: the docs show the default clips")


if __name__ == "__main__":
    main()
