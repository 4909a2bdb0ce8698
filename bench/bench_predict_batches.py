"""Predict on batches of a few hundred to a few thousand rows: dense vs compiled (issue 15).

Run on demand (not a test)::

    python bench/bench_predict_batches.py                      # N = 10k, 40k, 200k
    python bench/bench_predict_batches.py --sizes 40000 --rows 200 1000 5000

``LocalProcrustesAnalysis.predict`` computes a batch densely over all K components
(no compilation) while its estimated dense work (``M x K``, more where the quadratic
form's rounding bound fails: ``_dense_work``) is below ``_KERNEL_MIN_WORK``, and
through the compiled halo kernel from there on.  For every model (sparse fit of the 4-DoF pair of
``bench/_arm_pair.py``, default hyper-parameters) and batch size this prints the
time of both paths side by side (in-process, after a warm-up call, best of 3) and the
path ``predict`` takes, and the largest difference of the kernel from the exact
all-K prediction.  The first kernel call of a process also loads numba and the cached
kernel (~0.6 s, printed once).
"""

from __future__ import annotations

import argparse
import sys
import time
from pathlib import Path

import numpy as np

HERE = Path(__file__).resolve().parent


def _best(fn, arg, n: int = 3) -> float:
    best = np.inf
    for _ in range(n):
        t0 = time.perf_counter()
        fn(arg)
        best = min(best, time.perf_counter() - t0)
    return best


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawTextHelpFormatter)
    ap.add_argument("--sizes", type=int, nargs="+", default=[10_000, 40_000, 200_000])
    ap.add_argument("--rows", type=int, nargs="+", default=[200, 1000, 5000])
    ap.add_argument("--seed", type=int, default=0)
    args = ap.parse_args()
    sys.path.insert(0, str(HERE))
    import lpalfd.alignment.lpa as lpa_mod
    from _arm_pair import arm_pair
    from lpalfd import LocalProcrustesAnalysis

    default = lpa_mod._KERNEL_MIN_WORK
    print(f"threshold M x K = {default:.0e}")
    print(f"{'N':>8} {'K':>6} {'rows':>6} {'M x K':>8} {'dense ms':>9} {'kernel ms':>9} "
          f"{'predict uses':>12} {'max|kernel - exact|':>19}")  # fmt: skip
    first = True
    for n in args.sizes:
        x, y = arm_pair(n, args.seed)
        lpa = LocalProcrustesAnalysis(algorithm="sparse", random_state=args.seed).fit(x, y)
        k = lpa.n_components_
        for m in args.rows:
            xq, _ = arm_pair(m, args.seed + 1000)
            times = {}
            for name, thr in (("dense", np.inf), ("kernel", 0)):
                lpa_mod._KERNEL_MIN_WORK = thr
                t0 = time.perf_counter()
                pred = lpa.predict(xq)  # warm-up (the kernel: loads numba once)
                if name == "kernel" and first:
                    print(f"(first kernel call of the process: {time.perf_counter() - t0:.2f} s)")
                    first = False
                times[name] = _best(lpa.predict, xq)
            lpa_mod._KERNEL_MIN_WORK = default
            diff = float(np.abs(pred - lpa.predict(xq, exact=True)).max())
            g = np.ascontiguousarray(xq[:, lpa.gmm_columns_])
            uses = "kernel" if lpa._dense_work(g) >= default else "dense"
            print(f"{n:>8} {k:>6} {m:>6} {m * k:>8.1e} {times['dense'] * 1e3:>9.1f} "
                  f"{times['kernel'] * 1e3:>9.1f} {uses:>12} {diff:>19.1e}", flush=True)  # fmt: skip


if __name__ == "__main__":
    main()
