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

``--write-docs`` writes the table into docs/benchmarks.md (block ``bench_predict_batches``,
the defaults only); ``--check-docs`` compares everything but the times
(bench/_docblock.py).
"""

from __future__ import annotations

import argparse
import re
import sys
import time
from pathlib import Path

import numpy as np

HERE = Path(__file__).resolve().parent
sys.path.insert(0, str(HERE))

from _docblock import DocBlock, add_doc_args, publish  # noqa: E402


def _e(v: float) -> str:
    """``8.4e4``, ``1.2e-8``: the docs' short exponent form."""
    return re.sub(r"e\+?(-?)0*(\d)", r"e\1\2", f"{v:.1e}")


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
    add_doc_args(ap)
    args = ap.parse_args()
    docs_ok = (args.sizes, args.rows, args.seed) == (
        [10_000, 40_000, 200_000],
        [200, 1000, 5000],
        0,
    )
    if (args.write_docs or args.check_docs) and not docs_ok:
        raise SystemExit("--write-docs / --check-docs: the docs show the default settings")
    lines = [
        "| N | K | rows | M x K | dense | kernel | predict uses | max \\|kernel - exact\\| |",
        "|---|---|---|---|---|---|---|---|",
    ]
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
            dense_ms, kernel_ms = times["dense"] * 1e3, times["kernel"] * 1e3
            lines.append(
                f"| {n // 1000}k | {k:,} | {m:,} | {_e(m * k)} "
                f"| {dense_ms:.3g} | {kernel_ms:.2g} | {uses} | {_e(diff)} |"
            )
    if docs_ok:
        block = DocBlock("docs/benchmarks.md", "bench_predict_batches", "\n".join(lines),
                         volatile=("dense", "kernel"))  # fmt: skip
        raise SystemExit(publish(args, [block]))


if __name__ == "__main__":
    main()
