"""Benchmark of the end-to-end chain (issue: skills and the end-to-end pipeline).

Runs :func:`lpalfd.experiments.pipeline.run_pipeline` for each robot and mapping on the
paper's data (26 letters x 5 demonstrations of 2Dletters) at N = 5,000 correspondences
and prints, side by side, the errors of PA, LPA and the IK baseline and the wall time
of each whole call (human IK tracing, babbling, alignment, correspondences, fit,
transfer, DMPs, IK baseline).

Targets: LPA's mapping error below PA's on both robots; LPA's encoding error within
1 mm of the IK baseline's; one robot + one mapping in under 60 s on 2 cores.

``--profile``: where the time of ``lpalfd reproduce all`` goes. One in-process run
(``jobs = 1``) under cProfile on a reduced sweep (all letters x 5 demonstrations, sizes
``--sizes``, ``--runs`` runs, both robots, Table 2 included), cumulative seconds per stage
(a stage's time includes what it calls; the stages do not nest, except "scoring", which
holds the DMP and FK rows). Run it with another checkout first on ``PYTHONPATH`` for
a before/after comparison (the same API: ``ExperimentConfig`` and ``reproduce_all``).

Usage::

    python bench/bench_pipeline.py [--letters PATH] [--n 5000] [--seed 0] [--runs 3]
    python bench/bench_pipeline.py --profile [--sizes 1000,10000] [--runs 1]
"""

from __future__ import annotations

import argparse
import os
import time
import warnings
from pathlib import Path

import numpy as np

from _docblock import DocBlock, add_doc_args, publish
from lpalfd._checks import LpalfdWarning
from lpalfd.data.letters import load_2dletters
from lpalfd.experiments.pipeline import PipelineConfig, run_pipeline

DEFAULT_LETTERS = Path(__file__).resolve().parents[2] / "shared/data/2Dletters/2Dletters.npz"
PAPER_N_MIN = {"pr2": 15, "meka": 12}


#: Profile stages: (label, function names matched as "file-suffix:name").
STAGES = (
    ("human demonstrations (trace + DTW)", ("experiments/runner.py:make_teacher",)),
    ("babbling", ("correspondence/babbling.py:babble",)),
    ("workspace alignment", ("correspondence/workspace.py:fit",)),
    ("correspondences (teacher IK)", ("correspondence/generate.py:generate_correspondences",)),
    ("LPA fit", ("alignment/lpa.py:fit",)),
    ("PA fit", ("alignment/procrustes.py:fit",)),
    ("LPA / PA predict", ("alignment/lpa.py:predict", "alignment/procrustes.py:predict")),
    ("IK baseline traces", ("kinematics/arm.py:warm_started_ik_many",)),
    ("DTW warps (robot teacher)", ("skills/temporal.py:warp_indices",)),
    ("refinement", ("transfer/refine.py:refine_trajectory",)),
    ("scoring (FK, DMP fit + rollout)", ("experiments/pipeline.py:score_routes",
                                         "experiments/pipeline.py:score_joint_trajectories")),
    ("  of which DMP fit", ("skills/dmp.py:fit",)),
    ("  of which DMP rollout", ("skills/dmp.py:rollout",)),
    ("figures", ("experiments/figures.py:plot_fig14", "experiments/figures.py:plot_fig17",
                 "experiments/figures.py:plot_letters")),
)  # fmt: skip


def profile_reproduce(args: argparse.Namespace) -> None:
    """cProfile one in-process ``reproduce all`` and print seconds per stage."""
    import cProfile
    import dataclasses
    import pstats
    import tempfile

    import lpalfd
    from lpalfd.experiments import report, runner

    fields = {f.name for f in dataclasses.fields(runner.ExperimentConfig)}
    kw = {"protocols": tuple(args.protocols.split(","))} if "protocols" in fields else {}
    cfg = runner.ExperimentConfig(
        letters_path=str(args.letters), sizes=tuple(int(n) for n in args.sizes.split(",")),
        runs=args.runs, jobs=1, progress=False, **kw,
    )  # fmt: skip
    prof = cProfile.Profile()
    t0 = time.perf_counter()
    with tempfile.TemporaryDirectory() as out:
        prof.runcall(report.reproduce_all, cfg, Path(out))
    wall = time.perf_counter() - t0
    st = pstats.Stats(prof).stats  # type: ignore[attr-defined]
    print(f"lpalfd at {Path(lpalfd.__file__).parent}; protocols {kw.get('protocols', '(one)')}")
    print(f"reproduce all, jobs 1, sizes {cfg.sizes}, {cfg.runs} run(s): {wall:.1f} s wall")
    print(f"{'stage':40s} {'s':>7s} {'%':>6s} {'calls':>6s}")
    for label, names in STAGES:
        ct, nc = 0.0, 0
        for (fname, _, fn), (_, ncalls, _, cum, _) in st.items():
            if any(fname.endswith(n.split(":")[0]) and fn == n.split(":")[1] for n in names):
                ct += cum
                nc += ncalls
        print(f"{label:40s} {ct:7.1f} {ct / wall * 100:5.1f}% {nc:6d}")


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--letters", default=os.environ.get("LPALFD_2DLETTERS", DEFAULT_LETTERS))
    parser.add_argument("--n", type=int, default=5000)
    parser.add_argument("--seed", type=int, default=0)
    parser.add_argument("--runs", type=int, default=3, help="seeds seed..seed+runs-1")
    parser.add_argument("--profile", action="store_true", help="profile reproduce all")
    parser.add_argument("--sizes", default="1000,10000", help="--profile: sample sizes")
    parser.add_argument("--protocols", default="paper,ours", help="--profile: protocols")
    add_doc_args(parser)
    args = parser.parse_args()
    if args.profile:
        profile_reproduce(args)
        return
    letters = load_2dletters(args.letters, n_demos=5)
    warnings.simplefilter("ignore", LpalfdWarning)
    rows = {}
    for robot in ("pr2", "meka"):
        for mapping in ("pa", "lpa"):
            runs = []
            for seed in range(args.seed, args.seed + args.runs):
                cfg = PipelineConfig(
                    robot=robot,
                    mapping=mapping,
                    n_samples=args.n,
                    seed=seed,
                    lpa_params={"n_min": PAPER_N_MIN[robot]},
                )
                t0 = time.perf_counter()
                res = run_pipeline(letters, cfg)
                wall = time.perf_counter() - t0
                r, b = res.result, res.baseline
                assert b is not None
                runs.append(
                    {
                        "map": r.mapping_error_mean,
                        "enc": r.encoding_error_mean,
                        "map_rel": r.relative("mapping"),
                        "enc_rel": r.relative("encoding"),
                        "ik_enc": b.encoding_error_mean,
                        "k": r.info.get("n_components", 1),
                        "wall": wall,
                    }
                )
                print(
                    f"{robot:5s} {mapping:4s} seed {seed}: map {r.mapping_error_mean * 1e3:6.2f} mm "
                    f"enc {r.encoding_error_mean * 1e3:6.2f} mm (IK {b.encoding_error_mean * 1e3:5.2f}) "
                    f"{wall:5.1f} s",
                    flush=True,
                )
            rows[(robot, mapping)] = {k: float(np.mean([x[k] for x in runs])) for k in runs[0]}
    print()
    print(
        f"2Dletters, {len(letters)} letters x 5 demos, N = {args.n}, "
        f"mean over {args.runs} seeds (from {args.seed})"
    )
    header = (
        "robot  mapping  K    mapping [mm]  (rel)   encoding [mm]  (rel)   "
        "IK enc [mm]  LPA-IK enc [mm]  wall [s]"
    )
    print(header)
    print("-" * len(header))
    for (robot, mapping), m in rows.items():
        print(
            f"{robot:5s}  {mapping:7s}  {m['k']:<4.0f} {m['map'] * 1e3:9.2f}  "
            f"{m['map_rel']:7.3f}  {m['enc'] * 1e3:10.2f}  "
            f"{m['enc_rel']:7.3f}  {m['ik_enc'] * 1e3:10.2f}  "
            f"{(m['enc'] - m['ik_enc']) * 1e3:13.2f}  {m['wall']:8.1f}"
        )
    print()
    verdicts = []
    for robot in ("pr2", "meka"):
        lpa, pa = rows[(robot, "lpa")], rows[(robot, "pa")]
        ok1 = lpa["map"] < pa["map"]
        gap = abs(lpa["enc"] - lpa["ik_enc"]) * 1e3
        verdicts.append(
            f"{robot}: LPA mapping < PA: {'yes' if ok1 else 'NO'}; "
            f"LPA encoding within 1 mm of IK: {'yes' if gap <= 1.0 else 'NO'} "
            f"(gap {gap:.2f} mm)"
        )
        print(verdicts[-1])
    slow = [(k, m["wall"]) for k, m in rows.items() if m["wall"] > 60]
    print("every run under 60 s (mean)" if not slow else f"over 60 s: {slow}")
    if args.n == 5000 and args.seed == 0 and args.runs == 3:  # the docs' settings
        raise SystemExit(publish(args, [_doc_block(rows, verdicts)]))


def _doc_block(rows: dict, verdicts: list[str]) -> DocBlock:
    """The table of docs/benchmarks.md's "The whole chain" (block ``bench_pipeline``)."""
    lines = [
        "| robot | mapping | K | mapping [mm] | (rel) | encoding [mm] | (rel) "
        "| IK enc [mm] | LPA-IK enc [mm] | wall [s] |",
        "|---|---|---|---|---|---|---|---|---|---|",
    ]
    for (robot, mapping), m in rows.items():
        lines.append(
            f"| {robot} | {mapping} | {m['k']:.0f} | {m['map'] * 1e3:.2f} | {m['map_rel']:.3f} "
            f"| {m['enc'] * 1e3:.2f} | {m['enc_rel']:.3f} | {m['ik_enc'] * 1e3:.2f} "
            f"| {(m['enc'] - m['ik_enc']) * 1e3:.2f} | {m['wall']:.1f} |"
        )
    lines += ["", *(v + "." for v in verdicts)]
    return DocBlock("docs/benchmarks.md", "bench_pipeline", "\n".join(lines), ("wall [s]",))


if __name__ == "__main__":
    main()
