"""Benchmark: the posture mapping found from the babbling alone (issue 11, part 2).

For each arm (the paper's Meka and PR2 with their shipped matrices, public arms from
``bench/public_arms.py`` with their hand-written mappings), babbling of N samples around
the robot home (spread 0.6 rad):

1. :func:`lpalfd.correspondence.auto_mapping.auto_mapping` is timed (median of
   ``--runs``) and its best mapping compared with the hand-written one (same pairing and
   signs? largest offset difference), with the score of both and the runner-up's margin;
2. the whole chain (as ``bench/bench_shape.py``: LPA, DMP rollout, similarity ``T_aux``)
   is run with the hand-written and with the found mapping: ``rollout`` (mm) is the
   distance of the rolled-out robot path to the letter located by ``T_R^H``, ``shape``
   (mm) the residual of its best similarity fit onto the demonstration;
3. :func:`diagnose_mapping` is run on the hand-written mapping and on it with its first
   two robot joints swapped (``ok`` / ``FLAGGED``).

Usage::

    python bench/bench_auto_mapping.py [--arms meka,pr2,panda,ur5,xarm7,jaco] [--n 5000]
        [--runs 3] [--letters A,C,S] [--no-transfer]
"""

from __future__ import annotations

import argparse
import os
import sys
import time
import warnings
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parent))
from bench_shape import (
    DEFAULT_LETTERS,
    PAPER_N_MIN,
    arm_and_mapping,
    run_transfer,
    teacher_letters,
)
from lpalfd._checks import LpalfdWarning
from lpalfd.correspondence.auto_mapping import (
    _as_pairing,
    auto_mapping,
    diagnose_mapping,
    score_mapping,
)
from lpalfd.correspondence.babbling import babble
from lpalfd.correspondence.posture import PostureMapping
from lpalfd.experiments.setup import DEFAULT_BABBLE_SPREAD
from lpalfd.kinematics.registry import load_arm


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--arms", default="meka,pr2,panda,ur5,xarm7,jaco")
    parser.add_argument("--n", type=int, default=5000)
    parser.add_argument("--runs", type=int, default=3)
    parser.add_argument("--seed", type=int, default=0)
    parser.add_argument("--letters", default="A,C,S")
    parser.add_argument("--data", default=os.environ.get("LPALFD_2DLETTERS", DEFAULT_LETTERS))
    parser.add_argument("--no-transfer", action="store_true")
    args = parser.parse_args()
    warnings.simplefilter("ignore", LpalfdWarning)
    human = load_arm("human")
    teacher = (
        None
        if args.no_transfer
        else teacher_letters(args.letters.split(","), str(args.data), seed=args.seed)
    )
    home_t = human.home  # the robot babbles around f_post(human home)
    print(f"N = {args.n}; auto_mapping time: median of {args.runs} runs")
    print(
        f"{'arm':7s} {'time s':>6s} {'same':>5s} {'d_off':>6s} {'hand':>6s} {'auto':>6s} "
        f"{'margin':>6s} | {'rollout hand/auto':>17s} {'shape hand/auto':>15s} | "
        f"{'diag hand':>9s} {'diag swap':>9s}"
    )
    for name in args.arms.split(","):
        robot, mapping, home = arm_and_mapping(name, human)
        q, x = babble(robot, home, args.n, spread=DEFAULT_BABBLE_SPREAD, random_state=args.seed)
        times = []
        for _ in range(args.runs):
            t0 = time.perf_counter()
            res = auto_mapping(human, q, x, teacher_home=home_t, robot_names=robot.joint_names)
            times.append(time.perf_counter() - t0)
        hand = score_mapping(human, mapping, q, x)
        hp, bp = _as_pairing(mapping), res.best
        same = hp is not None and hp[0] == bp.permutation and hp[1] == bp.signs
        d_off = float(np.max(np.abs(np.subtract(hp[2], bp.offsets)))) if same and hp else np.nan
        cells = "      -          -"
        if teacher is not None:
            kw = {"n": args.n, "seed": args.seed, "babbling": (q, x),
                  "lpa_params": {"n_min": PAPER_N_MIN.get(name, 12)}}  # fmt: skip
            rh = run_transfer(teacher, robot, mapping, home, "similarity", **kw)
            ra = run_transfer(teacher, robot, res.mapping, home, "similarity", **kw)
            cells = (
                f"{rh['rollout_mm']:8.1f}/{ra['rollout_mm']:<8.1f} "
                f"{rh['shape_mm']:7.1f}/{ra['shape_mm']:<7.1f}"
            )
        swapped = mapping.matrix.copy()
        swapped[[0, 1]] = swapped[[1, 0]]
        d_hand = diagnose_mapping(human, mapping, q, x, auto=res)
        d_swap = diagnose_mapping(human, PostureMapping(swapped), q, x, auto=res)
        print(
            f"{name:7s} {np.median(times):6.2f} {'yes' if same else 'no':>5s} {d_off:6.3f} "
            f"{hand.score:6.3f} {res.best.score:6.3f} {res.margin:6.2f} | {cells} | "
            f"{'ok' if d_hand.ok else 'FLAGGED':>9s} {'ok' if d_swap.ok else 'FLAGGED':>9s}",
            flush=True,
        )


if __name__ == "__main__":
    main()
