"""LPA fit/predict scaling in the number of babbling samples N (issue 15).

Run on demand (not a test)::

    python bench/bench_lpa_scaling.py                       # N = 10k, 40k; sparse and dense
    python bench/bench_lpa_scaling.py --sizes 10000 40000 200000 --algorithms sparse
    python bench/bench_lpa_scaling.py --sizes 1000000 --algorithms sparse --verbose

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


def _child(n: int, algorithm: str, n_query: int, seed: int, verbose: bool) -> None:
    sys.path.insert(0, str(HERE))
    from _arm_pair import _fk, arm_pair
    from lpalfd import LocalProcrustesAnalysis

    x, y = arm_pair(n, seed)
    xq, yq = arm_pair(n_query, seed + 1000)
    from lpalfd.alignment.lpa import _estimate_fit_bytes

    lpa = LocalProcrustesAnalysis(random_state=seed, algorithm=algorithm, verbose=verbose)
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
    ]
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
    ap.add_argument("--child", nargs=2, help=argparse.SUPPRESS)
    args = ap.parse_args()
    if args.child:
        _child(int(args.child[0]), args.child[1], args.n_query, args.seed, args.verbose)
        return
    print(f"{'N':>9} {'algorithm':>9} {'K':>6} {'fit s':>8} {'fit CPU s':>9} {'iters':>5} {'peak RSS GB':>11} "
          f"{'fit RSS GB':>10} {'guard est GB':>12} {'predict pts/s':>13} {'task mm':>8} {'RMSE':>8} {'load':>5}")  # fmt: skip
    for n in args.sizes:
        for alg in args.algorithms:
            r = _run(n, alg, args)
            if "error" in r:
                print(f"{n:>9} {alg:>9}  FAILED after {r['wall_s']:.1f} s, peak RSS "
                      f"{r['rss_gb']:.2f} GB: {r['error']}")  # fmt: skip
                continue
            print(f"{n:>9} {alg:>9} {r['K']:>6} {r['fit_s']:>8.2f} {r['fit_cpu_s']:>9.2f} {r['n_iter']:>5} "
                  f"{r['rss_gb']:>11.2f} {r['fit_rss_gb']:>10.2f} {r['est_gb']:>12.2f} {r['pred_pts_s']:>13.3g} {r['task_mm']:>8.3f} "
                  f"{r['rmse']:>8.5f} {r['load']:>5.1f}", flush=True)  # fmt: skip
    for n in args.compare:
        print(f"N={n}: max |sparse - dense| prediction = {_compare(n, args.seed):.2e}")


if __name__ == "__main__":
    main()
