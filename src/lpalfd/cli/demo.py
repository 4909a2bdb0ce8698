"""``lpalfd demo``: show the system to a new user on the embedded LASA shapes."""

from __future__ import annotations

import argparse
from pathlib import Path
from typing import Any

from lpalfd.cli._types import integer
from lpalfd.exceptions import ConfigError


def _run(args: argparse.Namespace) -> int:
    from lpalfd.data.letters import lasa_shapes
    from lpalfd.experiments.demo import DEMO_SHAPES
    from lpalfd.experiments.runner import LASA_LABEL

    shapes = (
        tuple(s.strip() for s in args.shapes.split(",") if s.strip())
        if args.shapes
        else DEMO_SHAPES
    )
    known = {s.lower(): s for s in lasa_shapes()}
    bad = [s for s in shapes if s.lower() not in known]
    if bad:
        raise ConfigError(
            f"unknown LASA shapes {bad}; available: {', '.join(sorted(known.values()))}"
        )
    if args.samples < 200:
        raise ConfigError(f"--samples must be >= 200, got {args.samples}")
    from lpalfd.io.limits import MAX_BABBLING_SAMPLES, check_size
    from lpalfd.io.outdir import atomic_output_dir, check_output_dir

    check_size(args.samples, "--samples", maximum=MAX_BABBLING_SAMPLES, unit="samples")
    check_size(args.demos, "--demos", maximum=1000)
    if args.demos < 1:
        raise ConfigError(f"--demos must be >= 1, got {args.demos}")
    if args.seed < 0:
        raise ConfigError(f"--seed must be >= 0, got {args.seed}")
    if args.jobs == 0 or args.jobs < -1:
        raise ConfigError(f"--jobs must be >= 1 (or -1: every core), got {args.jobs}")
    out = Path(args.out)
    check_output_dir(out, what="--out")
    # every file in a temporary folder that replaces --out only when complete
    with atomic_output_dir(out, what="--out") as tmp:
        res = _demo(args, tmp, tuple(known[s.lower()] for s in shapes))
    paths = [out / Path(p).relative_to(tmp) for p in res.paths]
    print(
        f"\nHuman -> robot transfer of {len(shapes)} LASA shapes ({LASA_LABEL}), "
        f"{args.samples} babbling samples per robot:\n"
    )
    print(res.table)
    print(
        "\nmapping: robot path along the mapped joint trajectories; encoding: after DMP "
        "reproduction; % of the letter height. PA and LPA never see the robot model, the IK "
        "baseline does. LPA + refine: refined on the model learned from the babbling (not "
        "the paper's method)."
    )
    print(f"\nDone in {res.wall_s:.0f} s. Wrote:")
    for p in paths:
        print(f"  {p}")
    return 0


def _demo(args: argparse.Namespace, out: Path, shapes: tuple[str, ...]) -> Any:
    from lpalfd.experiments.demo import run_demo

    return run_demo(
        out,
        shapes=shapes,
        n_demos=args.demos,
        n_samples=args.samples,
        seed=args.seed,
        jobs=args.jobs,
        backend=args.backend,
        progress=not args.no_progress,
    )


def register(subparsers: argparse._SubParsersAction) -> None:
    """Add the ``demo`` command."""
    p = subparsers.add_parser(
        "demo",
        help="learn human -> PR2 / Meka mappings on LASA shapes, print errors, plot (about 10 s)",
        description="Teach the PR2 and Meka arms a few LASA handwriting shapes from human "
        "demonstrations with PA and LPA (learned from babbling, no robot model) and compare "
        "with the IK baseline.",
    )
    p.add_argument("--out", type=Path, default=Path("lpalfd-demo"), help="output folder")
    p.add_argument("--shapes", default=None, help="comma list of LASA shapes (default: 5)")
    p.add_argument("--demos", type=integer, default=3, help="demonstrations per shape")
    p.add_argument("--samples", type=integer, default=3000, help="babbling samples per robot")
    p.add_argument("--seed", type=integer, default=0)
    p.add_argument("--jobs", type=integer, default=1, help="parallel workers (one per robot)")
    p.add_argument("--backend", choices=("loky", "dask", "ray"), default="loky",
                   help="joblib backend (dask/ray: a cluster; same numbers)")  # fmt: skip
    p.add_argument("--no-progress", action="store_true")
    p.set_defaults(func=_run)
