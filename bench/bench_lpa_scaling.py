"""LPA fit/predict scaling in the number of babbling samples N (issue 15).

Run on demand (not a test)::

    python bench/bench_lpa_scaling.py                       # N = 10k, 40k; sparse and dense
    python bench/bench_lpa_scaling.py --sizes 10000 40000 200000 --algorithms sparse
    python bench/bench_lpa_scaling.py --sizes 1000000 --algorithms sparse --verbose
    python bench/bench_lpa_scaling.py --sizes 200000 --algorithms sparse --resp-tol 1e-12

Every (N, algorithm) runs in its own subprocess under ``/usr/bin/time -v`` so that the
peak RSS is the whole process's (data generation included).  Data: the non-linear pair
of 4-DoF spatial arms of ``bench/_arm_pair.py`` (7-D domains: 4 joints + 3-D
end-effector), default hyper-parameters (``c_min = 0.005``, ``n_min = 15``).  Columns:
K, fit wall time and CPU time (the machine may be shared: CPU time is the steadier
number), EM iterations, peak RSS of the process, its growth during ``fit`` and the
memory guard's estimate of that growth (``fit`` refuses when the estimate exceeds the
memory available), predict throughput (``--n-query`` held-out points,
all cores), task error (mm: the target arm's forward kinematics at the predicted joints
against the true target end-effector, median over the held-out points), RMSE of the
7-D target vector and the 1-minute load average (the larger of start and end of the
run).  ``--compare`` also reports max |sparse - dense| of the predictions
(both fitted in the same process; only for small N).

What a query costs does not depend on K but on how many components overlap it: the
columns ``halo/q`` (components whose log-density the query computes: its k-d leaf's
halo) and ``kept/q`` (those within the per-point cut, whose maps it blends), over 2,000
held-out queries, and ``max|d|``, the largest difference from the exact all-K
prediction on them.  On this pair the overlap grows with N (the joint box is fixed,
so the components get thinner).  ``--density N0`` widens the joint box with N instead
(half range ``1.5 (N / N0)^(1/4)`` rad: the samples per unit volume of ``N0`` samples
in +-1.5 rad), which keeps the overlap about constant while K grows with N: that
separates the cost of K from the cost of overlap.  ``--resp-tol`` sets the estimator's
``resp_tol`` (default: the estimator's, 1e-6; the weight a point may leave out, which
sets the halos' and the per-point cut's width, so the overlap a query pays for); the
``tol`` column says which ran.
"""

from __future__ import annotations

import argparse
import json
import os
import re
import subprocess
import sys
import time
from pathlib import Path

import numpy as np

HERE = Path(__file__).resolve().parent


def _half_range(n: int, density: int) -> float:
    """Joint half range (rad) of N samples: 1.5, or N0's density for ``--density N0``."""
    return 1.5 if density <= 0 else 1.5 * (n / density) ** 0.25


def _overlap(lpa: object, xq: np.ndarray) -> tuple[float, float, float]:
    """Mean halo and kept components per query, and max |predict - exact| (2,000 queries).

    Reads the model's predict index (private attributes: a diagnostic, not API); the
    kept count is the kernel's cut ``lp >= max - (log H + delta)`` on the exact
    log-densities.  NaNs for a model without the index (dense).
    """
    from lpalfd.alignment import _kernels

    index = getattr(lpa, "_index", None)
    if index is None:
        return float("nan"), float("nan"), float("nan")
    part, halos = index
    xq = xq[:2000]
    g = np.ascontiguousarray(xq[:, lpa.gmm_columns_])
    node = _kernels.route(part, g)
    inside = node >= 0
    h = np.diff(halos.indptr)[halos.leaf_of_node[node[inside]]]
    all_k = np.arange(lpa.n_components_)
    kept = np.empty(h.size, dtype=np.intp)
    for a in range(0, h.size, 100):  # 100 rows at a time: small beside the fit's peak RSS
        lp = lpa._comp.log_prob(g[inside][a : a + 100], all_k)
        cut = lp.max(axis=1) - (np.log(h[a : a + 100]) + halos.delta)
        kept[a : a + 100] = np.sum(lp >= cut[:, None], axis=1)
    # the compiled kernel runs from M x K >= _KERNEL_MIN_WORK on: tile the 2,000 queries
    from lpalfd.alignment.lpa import _KERNEL_MIN_WORK

    reps = max(1, -(-_KERNEL_MIN_WORK // (xq.shape[0] * lpa.n_components_)))
    fast = lpa.predict(np.tile(xq, (reps, 1)))[: xq.shape[0]]
    exact = np.concatenate(
        [lpa.predict(xq[a : a + 100], exact=True) for a in range(0, xq.shape[0], 100)]
    )
    diff = float(np.abs(fast - exact).max())
    return float(h.mean()), float(kept.mean()), diff


def _child(
    n: int,
    algorithm: str,
    n_query: int,
    seed: int,
    verbose: bool,
    density: int,
    resp_tol: float | None,
) -> None:
    sys.path.insert(0, str(HERE))
    from _arm_pair import _fk, arm_pair
    from lpalfd import LocalProcrustesAnalysis

    half = _half_range(n, density)
    x, y = arm_pair(n, seed, half)
    xq, yq = arm_pair(n_query, seed + 1000, half)
    from lpalfd.alignment.lpa import _estimate_fit_bytes

    kw = {} if resp_tol is None else {"resp_tol": resp_tol}
    lpa = LocalProcrustesAnalysis(random_state=seed, algorithm=algorithm, verbose=verbose, **kw)
    import resource

    rss_before = resource.getrusage(resource.RUSAGE_SELF).ru_maxrss * 1024
    t0, c0 = time.perf_counter(), time.process_time()
    lpa.fit(x, y)
    rss_fit = resource.getrusage(resource.RUSAGE_SELF).ru_maxrss * 1024 - rss_before
    t_fit, c_fit = time.perf_counter() - t0, time.process_time() - c0
    # warm-up on the whole batch: the first call of the compiled kernel loads it from
    # numba's cache (or compiles it), which is not the cost of a prediction
    lpa.predict(xq)
    t_pred = np.inf
    for _ in range(3):  # the best of three (the machine may be shared)
        t0 = time.perf_counter()
        pred = lpa.predict(xq)
        t_pred = min(t_pred, time.perf_counter() - t0)
    ee = _fk(pred[:, :4], 0.40, 0.28)
    task_mm = 1000.0 * np.linalg.norm(ee - yq[:, 4:], axis=1)
    rmse = float(np.sqrt(np.mean(np.sum((pred - yq) ** 2, axis=1))))
    halo, kept, diff = _overlap(lpa, xq)
    print(
        "RESULT "
        + json.dumps(
            {
                "K": lpa.n_components_,
                "fit_s": t_fit,
                "fit_cpu_s": c_fit,
                "n_iter": lpa.n_iter_,
                "pred_pts_s": n_query / t_pred,
                "task_mm": float(np.median(task_mm)),
                "rmse": rmse,
                "half_range": half,
                "halo": halo,
                "kept": kept,
                "max_diff": diff,
                "tol": float(lpa.resp_tol),
                # the memory guard's estimate (beyond the inputs), for the growth of
                # the peak RSS during fit
                "est_gb": _estimate_fit_bytes(
                    n,
                    7,
                    7,
                    4,
                    lpa.init_n_components_ if lpa.algorithm_ == "dense" else None,
                    lpa.init_n_components_,
                )
                / 1e9,
                "fit_rss_gb": rss_fit / 1e9,
            }
        ),
        flush=True,
    )


def _run(n: int, algorithm: str, args: argparse.Namespace) -> dict:
    cmd = [
        "/usr/bin/time",
        "-v",
        sys.executable,
        __file__,
        "--child",
        str(n),
        algorithm,
        "--n-query",
        str(args.n_query),
        "--seed",
        str(args.seed),
        "--density",
        str(args.density),
    ]
    if args.resp_tol is not None:
        cmd += ["--resp-tol", repr(args.resp_tol)]
    if args.verbose:
        cmd.append("--verbose")
    env = dict(os.environ)
    load = os.getloadavg()[0]  # the machine may be shared: report its load
    t0 = time.perf_counter()
    proc = subprocess.run(cmd, capture_output=True, text=True, env=env)
    wall = time.perf_counter() - t0
    if args.verbose:
        sys.stderr.write(proc.stderr)
    m = re.search(r"Maximum resident set size \(kbytes\): (\d+)", proc.stderr)
    rss = int(m.group(1)) * 1024 if m else -1
    load = max(load, os.getloadavg()[0])
    res = {"N": n, "algorithm": algorithm, "wall_s": wall, "rss_gb": rss / 1e9, "load": load}
    line = [ln for ln in proc.stdout.splitlines() if ln.startswith("RESULT ")]
    if proc.returncode != 0 or not line:
        err = proc.stderr.strip().splitlines()
        tail = [ln for ln in err if "Error" in ln or "error" in ln][-1:] or err[-1:]
        res["error"] = tail[0] if tail else f"exit {proc.returncode}"
        return res
    res.update(json.loads(line[0][7:]))
    return res


def _compare(n: int, seed: int) -> float:
    sys.path.insert(0, str(HERE))
    from _arm_pair import arm_pair
    from lpalfd import LocalProcrustesAnalysis

    x, y = arm_pair(n, seed)
    xq, _ = arm_pair(20000, seed + 1000)
    ps = LocalProcrustesAnalysis(random_state=seed).fit(x, y).predict(xq)
    pd = LocalProcrustesAnalysis(random_state=seed, algorithm="dense").fit(x, y).predict(xq)
    return float(np.abs(ps - pd).max())


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawTextHelpFormatter)
    ap.add_argument("--sizes", type=int, nargs="+", default=[10_000, 40_000])
    ap.add_argument("--algorithms", nargs="+", default=["sparse", "dense"])
    ap.add_argument("--n-query", type=int, default=200_000)
    ap.add_argument("--seed", type=int, default=0)
    ap.add_argument("--verbose", action="store_true", help="show the fit's progress bars")
    ap.add_argument("--compare", type=int, nargs="*", default=[], metavar="N")
    ap.add_argument("--density", type=int, default=0, metavar="N0",
                    help="widen the joint box with N at the density of N0 samples in +-1.5 rad")  # fmt: skip
    ap.add_argument("--resp-tol", type=float, default=None,
                    help="the estimator's resp_tol (default: the estimator's default)")  # fmt: skip
    ap.add_argument("--child", nargs=2, help=argparse.SUPPRESS)
    args = ap.parse_args()
    if args.child:
        _child(int(args.child[0]), args.child[1], args.n_query, args.seed, args.verbose,
               args.density, args.resp_tol)  # fmt: skip
        return
    print(f"{'N':>9} {'algorithm':>9} {'K':>6} {'fit s':>8} {'fit CPU s':>9} {'iters':>5} {'peak RSS GB':>11} "
          f"{'fit RSS GB':>10} {'guard est GB':>12} {'predict pts/s':>13} {'task mm':>8} {'RMSE':>8} {'load':>5} "
          f"{'range':>5} {'halo/q':>6} {'kept/q':>6} {'max|d|':>8} {'tol':>6}")  # fmt: skip
    for n in args.sizes:
        for alg in args.algorithms:
            r = _run(n, alg, args)
            if "error" in r:
                print(f"{n:>9} {alg:>9}  FAILED after {r['wall_s']:.1f} s, peak RSS "
                      f"{r['rss_gb']:.2f} GB: {r['error']}")  # fmt: skip
                continue
            print(f"{n:>9} {alg:>9} {r['K']:>6} {r['fit_s']:>8.2f} {r['fit_cpu_s']:>9.2f} {r['n_iter']:>5} "
                  f"{r['rss_gb']:>11.2f} {r['fit_rss_gb']:>10.2f} {r['est_gb']:>12.2f} {r['pred_pts_s']:>13.3g} {r['task_mm']:>8.3f} "
                  f"{r['rmse']:>8.5f} {r['load']:>5.1f} {r['half_range']:>5.2f} {r['halo']:>6.0f} {r['kept']:>6.0f} "
                  f"{r['max_diff']:>8.1e} {r['tol']:>6.0e}", flush=True)  # fmt: skip
    for n in args.compare:
        print(f"N={n}: max |sparse - dense| prediction = {_compare(n, args.seed):.2e}")


if __name__ == "__main__":
    main()
