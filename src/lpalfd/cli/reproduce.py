"""``lpalfd reproduce fig14 | table2 | letters | all | sensitivity``: the paper's Section 5."""

from __future__ import annotations

import argparse
import sys
import time
from pathlib import Path

from lpalfd.cli._types import integer, number
from lpalfd.experiments import runner


def _int_list(text: str) -> list[int]:
    try:
        if not text.isascii() or "_" in text:  # int()/float() read "1_0" and "١٠"
            raise ValueError(text)
        vals = [int(float(s)) for s in text.replace(" ", "").split(",") if s]
    except ValueError as exc:
        raise argparse.ArgumentTypeError(
            f"expected comma-separated integers, got {text!r}"
        ) from exc
    if not vals or min(vals) < 100:
        raise argparse.ArgumentTypeError(f"sample sizes must be >= 100, got {text!r}")
    return vals


def _name_list(text: str) -> list[str]:
    return [s.strip() for s in text.split(",") if s.strip()]


def _add_common(p: argparse.ArgumentParser) -> None:
    p.add_argument("--letters", metavar="PATH", default=None,
                   help="the 2Dletters .npz or a folder of its pbdlib .mat files "
                   f"(default: ${runner.LETTERS_ENV})")  # fmt: skip
    p.add_argument("--dataset", choices=("2dletters", "lasa"), default="2dletters",
                   help="'lasa': the same protocol on the embedded LASA shapes "
                   "(not the paper's data)")  # fmt: skip
    p.add_argument("--robots", type=_name_list, default=None, help="comma list (pr2,meka)")
    p.add_argument("--sizes", type=_int_list, default=None,
                   help=f"training sample sizes (default {','.join(map(str, runner.DEFAULT_SIZES))})")  # fmt: skip
    p.add_argument("--runs", type=integer, default=None, help="runs per size (default 5)")
    p.add_argument("--seed", type=integer, default=0, help="placement and babbling seed")
    p.add_argument("--shapes", type=_name_list, default=None, metavar="A,B,...",
                   help="letters (or LASA shapes) to use (default: all)")  # fmt: skip
    p.add_argument("--demos", type=integer, default=5, help="demonstrations per letter (default 5)")
    p.add_argument("--out", type=Path, default=Path("lpalfd-reproduce"), help="output folder")
    p.add_argument("--quick", action="store_true",
                   help="reduced run: 6 letters, sizes 1000,3000, 2 runs (< 2 min)")  # fmt: skip
    p.add_argument("--jobs", type=integer, default=1, help="parallel workers (joblib)")
    p.add_argument("--backend", choices=runner.BACKENDS, default="loky",
                   help="joblib backend of the sweeps: loky (local processes, default), dask "
                   "(the current dask.distributed Client, or a local one with --jobs "
                   "workers) or ray (the connected Ray cluster); same numbers on all")  # fmt: skip
    p.add_argument("--protocols", type=_name_list, default=None, metavar="P,Q",
                   help="protocols side by side: paper (as printed), ours (lpalfd's "
                   "defaults + refinement row), 0.1 (lpalfd 0.1's defaults); default "
                   "paper,ours")  # fmt: skip
    p.add_argument("--refine-runs", type=integer, default=1, metavar="K",
                   help="LPA + refinement rows (protocol ours) on the first K runs, largest "
                   "size only (default 1: refinement is ~45%% of the sweep's time per run)")  # fmt: skip
    p.add_argument("--no-progress", action="store_true", help="no progress bars")
    # the settings the paper does not give (README "Where we deviate" 9, 20-22; measured by
    # 'reproduce sensitivity'): the defaults are the reading docs/reproducing-the-paper.md
    # argues for, the others stay reachable here
    p.add_argument("--letter-size", type=number, default=None, metavar="M",
                   help="letter height in the human frame, metres (default 0.2)")  # fmt: skip
    p.add_argument("--babble-spread", type=number, default=None, metavar="RAD",
                   help="half-width of the babbling box around the robot home, radians "
                   "(default 0.6)")  # fmt: skip
    p.add_argument("--encoding-reference", choices=runner.ENCODING_REFERENCES, default=None,
                   help="encoding error against the letter (default) or against the IK "
                   "baseline's DMP reproduction (ik-dmp)")  # fmt: skip
    p.add_argument("--draw-letters", action="store_true",
                   help="every run draws its own --demos demonstrations per letter and its "
                   "own placement (default: one set, placed once, shared by the runs)")  # fmt: skip


def _check_counts(args: argparse.Namespace) -> None:
    from lpalfd.exceptions import ConfigError
    from lpalfd.io.limits import MAX_BABBLING_SAMPLES, check_size

    for name, value, low in (("--runs", args.runs, 1), ("--demos", args.demos, 1),
                             ("--seed", args.seed, 0)):  # fmt: skip
        if value is not None and value < low:
            raise ConfigError(f"{name} must be >= {low}, got {value}")
    if args.jobs == 0 or args.jobs < -1:
        raise ConfigError(f"--jobs must be >= 1 (or -1: every core), got {args.jobs}")
    for n in args.sizes or ():
        check_size(n, "--sizes", maximum=MAX_BABBLING_SAMPLES, unit="samples")
    check_size(args.runs or 0, "--runs", maximum=1000)
    check_size(args.demos, "--demos", maximum=1000)
    for name, value, unit in (("--letter-size", args.letter_size, "m"),
                              ("--babble-spread", args.babble_spread, "rad")):  # fmt: skip
        if value is not None and not (0 < value < 10):
            raise ConfigError(f"{name} must be > 0 and < 10 ({unit}), got {value}")


def config_from_args(args: argparse.Namespace) -> runner.ExperimentConfig:
    """Build the experiment configuration (``--quick`` only fills unset options)."""
    _check_counts(args)
    lasa = args.dataset == "lasa"
    shapes = args.shapes
    if args.quick and shapes is None:
        shapes = list(runner.QUICK_LASA if lasa else runner.QUICK_LETTERS)
    if shapes is not None and not lasa:
        shapes = [s.upper() for s in shapes]
    sizes = args.sizes or (runner.QUICK_SIZES if args.quick else runner.DEFAULT_SIZES)
    runs = args.runs if args.runs is not None else (runner.QUICK_RUNS if args.quick else 5)
    return runner.ExperimentConfig(
        dataset=args.dataset,
        letters_path=None if args.letters is None else str(args.letters),
        letters=None if shapes is None else tuple(shapes),
        n_demos=args.demos,
        sizes=tuple(sizes),
        runs=runs,
        seed=args.seed,
        robots=tuple(args.robots or runner.ROBOTS),
        jobs=args.jobs,
        backend=args.backend,
        refine_runs=args.refine_runs,
        protocols=tuple(args.protocols or runner.DEFAULT_PROTOCOLS),
        quick=bool(args.quick),
        progress=not args.no_progress,
        **{
            k: v
            for k, v in (
                ("letter_size", args.letter_size),
                ("babble_spread", args.babble_spread),
                ("encoding_reference", args.encoding_reference),
            )
            if v is not None
        },
        draw_letters=bool(args.draw_letters),
    )


def _run(args: argparse.Namespace) -> int:
    from lpalfd.experiments import report
    from lpalfd.io.outdir import check_output_dir

    cfg = config_from_args(args)
    # before the experiments: an unusable --out (a file, a foreign folder, read-only)
    inputs = [args.letters] if args.letters else []
    check_output_dir(args.out, inputs=inputs, what="--out")
    commands = {
        "fig14": report.reproduce_fig14,
        "table2": report.reproduce_table2,
        "letters": report.reproduce_letters,
        "all": report.reproduce_all,
        "sensitivity": lambda c, o: report.reproduce_sensitivity(c, o, getattr(args, "vary", None)),
    }
    t0 = time.perf_counter()
    paths = commands[args.what](cfg, Path(args.out))
    wall = time.perf_counter() - t0
    if args.what == "sensitivity":
        print((Path(args.out) / "sensitivity.md").read_text(encoding="utf-8"))
    print(f"lpalfd reproduce {args.what}: {cfg.label}; done in {wall:.0f} s. Wrote:")
    for p in paths:
        print(f"  {p}")
    if args.what == "all":
        print(f"Report: {Path(args.out) / 'report.md'}")
    sys.stdout.flush()
    return 0


def register(subparsers: argparse._SubParsersAction) -> None:
    """Add ``reproduce`` and its sub-commands."""
    p = subparsers.add_parser(
        "reproduce",
        help="reproduce the paper's Section 5 (Fig. 14, Table 2, letter figures)",
        description="Reproduce the paper's Section 5 experiments. The paper's 2Dletters data "
        "is not shipped: pass --letters PATH (or set "
        f"{runner.LETTERS_ENV}), or use --dataset lasa.",
    )
    sub = p.add_subparsers(dest="what", metavar="WHAT")
    helps = {
        "fig14": "error vs training sample size for PA / LPA / IK (fig14.json/.csv, fig14_<protocol>.png)",
        "table2": "three routes to the Meka (table2.json/.md, fig17.png)",
        "letters": "reproduced letters on the ground truth (Figs. 15, 16, 18)",
        "all": "everything above and report.md (ours vs the paper's, claims checked)",
        "sensitivity": "the paper protocol's Table 2 under the settings the paper does not give, "
        "one at a time (sensitivity.json/.md; slower than 'all')",
    }
    for name, h in helps.items():
        q = sub.add_parser(name, help=h, description=h)
        _add_common(q)
        if name == "sensitivity":
            q.add_argument("--vary", type=_name_list, default=None, metavar="S,T",
                           help="settings to vary, one at a time: letter_size, babble_spread, "
                           "encoding_reference, draw_letters (default: all four)")  # fmt: skip
        q.set_defaults(func=_run)
    p.set_defaults(func=lambda a: (p.print_help(), 2)[1])
