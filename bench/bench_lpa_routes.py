"""Sparse vs dense LPA on the paper's routes (issue 15: "the same errors to 0.01 mm").

Run on demand (not a test)::

    python bench/bench_lpa_routes.py                   # pr2 and meka, seeds 0 and 1
    python bench/bench_lpa_routes.py --robots meka --seeds 0 --n 5000

Runs :func:`lpalfd.experiments.pipeline.run_pipeline` (the chain of
``bench/bench_pipeline.py``, paper hyper-parameters ``n_min`` 15 / 12) with
``algorithm="sparse"``, ``"auto"`` (the default: dense EM here, predict through the
certified index when K >= 64) and ``"dense"`` (exact, the paper's) for each robot and
seed and prints the mapping and encoding errors (mm) and the largest difference of
sparse and auto from dense.
"""

from __future__ import annotations

import argparse
import os
import time
import warnings
from pathlib import Path

from lpalfd._checks import LpalfdWarning
from lpalfd.data.letters import load_2dletters
from lpalfd.experiments.pipeline import PipelineConfig, run_pipeline

DEFAULT_LETTERS = Path(__file__).resolve().parents[2] / "shared/data/2Dletters/2Dletters.npz"
PAPER_N_MIN = {"pr2": 15, "meka": 12}


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--letters", default=os.environ.get("LPALFD_2DLETTERS", DEFAULT_LETTERS))
    ap.add_argument("--n", type=int, default=5000)
    ap.add_argument("--robots", nargs="+", default=["pr2", "meka"])
    ap.add_argument("--seeds", type=int, nargs="+", default=[0, 1])
    args = ap.parse_args()
    letters = load_2dletters(args.letters, n_demos=5)
    warnings.simplefilter("ignore", LpalfdWarning)
    print(f"{'robot':5} {'seed':>4} {'K':>5} {'map sparse':>10} {'map dense':>10} "
          f"{'enc sparse':>10} {'enc dense':>10} {'max |diff| mm':>13} {'auto |diff|':>11} "
          f"{'s sparse':>8} {'s dense':>8}")  # fmt: skip
    worst = 0.0
    for robot in args.robots:
        for seed in args.seeds:
            out = {}
            for alg in ("sparse", "auto", "dense"):
                cfg = PipelineConfig(
                    robot=robot,
                    mapping="lpa",
                    n_samples=args.n,
                    seed=seed,
                    lpa_params={"n_min": PAPER_N_MIN[robot], "algorithm": alg},
                )
                t0 = time.perf_counter()
                r = run_pipeline(letters, cfg).result
                out[alg] = (
                    r.mapping_error_mean * 1e3,
                    r.encoding_error_mean * 1e3,
                    r.info.get("n_components", 1),
                    time.perf_counter() - t0,
                )
            (ms, es, k, ts), (md, ed, _, td) = out["sparse"], out["dense"]
            ma, ea = out["auto"][:2]
            diff = max(abs(ms - md), abs(es - ed))
            diff_auto = max(abs(ma - md), abs(ea - ed))
            worst = max(worst, diff, diff_auto)
            print(f"{robot:5} {seed:>4} {k:>5} {ms:>10.4f} {md:>10.4f} {es:>10.4f} {ed:>10.4f} "
                  f"{diff:>13.2e} {diff_auto:>11.2e} {ts:>8.1f} {td:>8.1f}", flush=True)  # fmt: skip
    print(f"largest |sparse or auto - dense| error difference: {worst:.2e} mm (target <= 0.01 mm)")


if __name__ == "__main__":
    main()
