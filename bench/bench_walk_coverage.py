"""Issue 24's Panda walk: the refined error against the recording's length, rate and speed.

``bench_nonideal.py``'s Panda ``walk100`` row (a smooth random walk recorded at 100 Hz for
200 s, the positions 20 ms behind the joints, compliance, calibration errors, 1 mm noise)
missed by 2-3 mm after the lag was re-paired, and so did the lag-free walk. This script
runs the same chain on the same robot with the walk changed one thing at a time: its
length (50-500 s), its rate (the 100 Hz recording kept every 10th sample), its speed, and
a second round planned from the first round's model (``lpalfd plan-babbling``'s API,
300 postures within the URDF's joint limits, recorded as the tour ``plan-babbling
--trajectory`` writes, at 1 rad/s and 2 rad/s^2, 100 Hz, 20 ms behind).

Columns: ``rows`` read, ``cov`` the share of its joint box the recording visits against a
random babbling of as many samples (``lpalfd.data.recording.recording_coverage``; below
30 % fit says "too short or moves too slowly"), ``lag`` found (ms), ``size`` the skill's
size factor "fit" chose and ``reach`` the share of the demonstration within the babbled
box's reach at full size (IK on the learned model), ``LPA``, ``+ref`` (refined) and its
``est``imate, ``L-IK`` (IK on the learned forward model), mm through the non-ideal robot;
``W`` the refined transfer's warnings as in bench_nonideal (``c``: the coverage note).

Measured (shared 2-core machine, 5-8 min a run). Before (lpalfd at 0150316: the skill's
"fit" size measured a recording in one time step, the workspace alignment fitted on every
row)::

    panda, 20 ms lag, noise 1 mm, seed 0; mm through the non-ideal robot
    walk         rows  cov   lag size reach |    LPA   +ref    est   L-IK | W
    -------------------------------------------------------------------------
    50s          4977  45%  19.9 0.50   84% |  15.24  0.218  1.288  0.255 | -
    100s         9951  52%  20.0 1.00   75% |  17.90  1.545  1.647  1.452 | r
    200s        19900  61%  20.0 1.00   64% |  44.31  1.945  1.945  1.934 | r
    500s        49748  68%  20.0 1.00  100% |  25.95  0.074  0.057  0.079 | -
    200s@10Hz    1991  97%  20.0 1.00   67% |  11.22  1.956  2.023  1.969 | r
    500s@10Hz    4977  99%  19.8 1.00  100% |   3.16  0.449  0.379  0.366 | -
    200s,2x     19900  84%  20.0 0.50   83% |  11.76  0.403  0.381  0.449 | r
    200s,0.5x   19900  38%  20.1 0.82  100% |  66.72  0.113  0.284  0.118 | -
    200s+plan   37674  19%  20.0 1.00  100% |  38.73  0.042  0.038  0.036 | c  (tour 178 s)

After (the ``walk`` branch: the workspace alignment on one row per visited joint cell,
the floor kept only beyond chance; measured while "fit" sized in the recording's region
unit, since reverted for the Franka bag: the 200 s row re-run after it, unchanged)::

    panda, 20 ms lag, noise 1 mm, seed 0; mm through the non-ideal robot
    walk         rows  cov   lag size reach |    LPA   +ref    est   L-IK | W
    -------------------------------------------------------------------------
    50s          4977  45%  19.9 0.82   96% |  53.10  0.304  1.302  0.312 | -
    100s         9951  52%  20.0 0.86   94% |  33.82  0.147  0.152  0.142 | -
    200s        19900  61%  20.0 0.71   97% |  34.32  0.112  0.141  0.130 | -
    500s        49748  68%  20.0 1.00  100% |  14.55  0.066  0.056  0.078 | -
    200s@10Hz    1991  97%  20.0 0.86   96% |   3.31  0.399  0.560  0.296 | -
    500s@10Hz    4977  99%  19.8 1.00  100% |   2.28  0.437  0.376  0.359 | -
    200s,2x     19900  84%  20.0 1.00  100% |  13.92  0.084  0.094  0.117 | -
    200s,0.5x   19900  38%  20.1 1.00  100% |  78.71  0.113  0.108  0.112 | -
    200s+plan   36940  28%  20.2 1.00  100% |  18.38  0.038  0.033  0.039 | c  (tour 170 s)

What it says. Before, the error followed the skill's reach, not the data's density:
where "fit" left 64-83 % of the letter within the babbled box's reach the robot missed
by 0.4-2 mm (``r``: "not reachable within the babbled joint ranges", with the estimated
miss, and the estimate matched the truth), elsewhere 0.1-0.3 mm, with no order in the
length, rate or speed. The cause: the walk's centroid (where the rough alignment puts
the skill's centre) lies where the walk lingered, 2.4 cm from a random babbling's for
the 200 s walk, so a third of the letter left the box's reach, and with the centre
itself at the edge shrinking about it brought less in, not more (64 % within reach at
full size, 53 % at half). A user could be told (the ``r`` warning) and
helped by a longer recording (500 s) or one planned round (``lpalfd plan-babbling``,
300 postures, a 3 min tour: 0.04 mm). After, every row is within 0.44 mm and the
longer, faster or planned ones within 0.04-0.11 mm; the 10 Hz recordings stay at
0.4 mm (the re-pairing's spline between samples 100 ms apart). Left: the planned round
widens the joint box to the URDF's limits, so "the recording visits 19-28 % of the
joint box" (``c``) fires on it although the second round covers what the skill needs.

Usage::

    python bench/bench_walk_coverage.py                 # every row, ~10 min
    python bench/bench_walk_coverage.py --rows 50s 200s
"""

from __future__ import annotations

import argparse
import os
import sys
import time
from typing import Any

import numpy as np

sys.path.insert(0, os.path.dirname(os.path.abspath(__file__)))

import bench_nonideal as ni

#: label -> (case, keyword arguments of bench_nonideal.run)
ROWS: dict[str, tuple[str, dict[str, Any]]] = {
    "50s": ("walk100", {"seconds": 50}),
    "100s": ("walk100", {"seconds": 100}),
    "200s": ("walk100", {}),  # bench_nonideal's walk100 row (4 N samples)
    "500s": ("walk100", {"seconds": 500}),
    "200s@10Hz": ("walk100", {"seconds": 200, "every": 10}),
    "500s@10Hz": ("walk10", {}),  # bench_nonideal's walk10 row
    "200s,2x": ("walk100", {"speed": 2.0}),
    "200s,0.5x": ("walk100", {"speed": 0.5}),
    "200s+plan": ("walk100", {"plan": 300}),
}


def one(label: str, arm: str, seed: int) -> dict[str, Any]:
    """One row: bench_nonideal.run with the row's walk, and what fit chose."""
    from lpalfd.data.recording import recording_coverage

    case, kw = ROWS[label]
    seen: dict[str, Any] = {}
    fit = ni._fit

    def _fit(*a: Any, **k: Any) -> Any:
        model, qb, xb = fit(*a, **k)
        seen["size"] = model.summary["alignment"].get("size", {})
        ok = np.all(np.isfinite(qb), axis=1)
        seen["cov"] = recording_coverage(qb[ok])["share"]
        return model, qb, xb

    ni._fit = _fit
    try:
        t0 = time.perf_counter()
        r = ni.run(arm, case, 5000, noise=0.001, droop=0.003, seed=seed, gp=False, **kw)
        r["wall_s"] = time.perf_counter() - t0
    finally:
        ni._fit = fit
    return r | {"label": label, "cov": seen["cov"], "size": seen["size"]}


def main(argv: list[str] | None = None) -> None:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--rows", nargs="+", default=list(ROWS), choices=list(ROWS))
    p.add_argument("--arm", default="panda", choices=list(ni.ARMS))
    p.add_argument("--seed", type=int, default=0)
    args = p.parse_args(argv)
    out = []
    for label in args.rows:
        out.append(one(label, args.arm, args.seed))
        print(f"  [{label}: {out[-1]['wall_s']:.0f} s]", file=sys.stderr, flush=True)
    head = (f"{'walk':10s} {'rows':>6s} {'cov':>4s} {'lag':>5s} {'size':>4s} {'reach':>5s} | "
            f"{'LPA':>6s} {'+ref':>6s} {'est':>6s} {'L-IK':>6s} | W")  # fmt: skip
    print(f"{args.arm}, 20 ms lag, noise 1 mm, seed {args.seed}; mm through the non-ideal robot")
    print(head)
    print("-" * len(head))
    for r in out:
        s = r["size"]
        flags = ni._warned(r["ref_warn"] + r["fit_warn"])
        if any("too short" in m for m in r["fit_warn"]):
            flags = flags.replace("-", "") + "c"
        reach = s.get("reach_before")
        print(
            f"{r['label']:10s} {r['n_rows']:6d} {r['cov']:4.0%} {r['lag_ms']:5.1f} "
            f"{s.get('factor', 1.0):4.2f} {'  -  ' if reach is None else f'{reach:5.0%}'} | "
            f"{r['lpa']:6.2f} {r['ref']:6.3f} {r['ref_est']:6.3f} {r['lik']:6.3f} | {flags}"
            + (f"  (tour {r['plan_s']:.0f} s)" if "plan_s" in r else "")
        )


if __name__ == "__main__":
    main()
