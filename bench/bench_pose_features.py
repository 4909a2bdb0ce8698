"""Which rotation features a pose sample should hold (issue 27, step 2), measured.

For each public arm with every joint of its chain active (Panda 7, UR5 6, xArm7 7;
``example-robot-data`` URDFs through ``bench/public_arms.py``), N postures babbled
uniformly in home +/- ``--spread`` rad (within the limits) and their tool frames
(:meth:`lpalfd.kinematics.arm.Arm.fk_pose`; pinocchio agrees to 1e-9,
tests/kinematics/test_pose.py). A forward model of the orientation features is
learned from the babbling for every form of :mod:`lpalfd.taskspace.rotations`, and
scored on 1,000 held-out postures by the angle between the true and the predicted
rotation (the prediction projected onto a rotation by the form's own inverse):

* ``basis``: the learned model's global revolute-chain basis
  (:func:`lpalfd.kinematics.learned.trig_features`, ridge least squares);
* ``local``: a local linear fit on the ``k`` nearest babbled postures (the learned
  model's other kind, and the LPA's local maps' kind).

``rotvec@home`` / ``quat@home``: the same forms of the rotation relative to the home
posture's (``R_home^T R``), which moves their jump away from the babbled region: what is
left is that they are not in the basis' span.

Columns: mean / max angle error (deg) per form and model; ``jump%``: share of
neighbouring posture pairs (0.05 rad apart) whose features differ by more than 10x the
median (a discontinuity of the form in the babbled region).

Run: ``python bench/bench_pose_features.py [--n 5000] [--spread 0.6]`` (the defaults
write / check the block ``bench_pose_features`` of docs/benchmarks.md with
``--write-docs`` / ``--check-docs``).
"""

from __future__ import annotations

import argparse
import time

import numpy as np
from scipy.spatial import cKDTree

from _docblock import DocBlock, add_doc_args, publish
from lpalfd.kinematics.learned import trig_features
from lpalfd.kinematics.registry import load_arm
from lpalfd.taskspace.rotations import ROTATION_FORMS, angle_between, from_features, to_features
from public_arms import ARMS

DOC = "docs/benchmarks.md"

FULL = {"panda": "panda", "ur5": "ur5", "xarm7": "xarm7"}


def full_arm(name: str):
    spec = ARMS[name]
    return load_arm(spec.path, base_link=spec.base_link, tip_link=spec.tip_link, name=name)


def babble(arm, n: int, spread: float, rng: np.random.Generator) -> np.ndarray:
    home = np.clip(0.5 * (arm.lower + arm.upper), arm.lower, arm.upper)
    lo = np.maximum(arm.lower, home - spread)
    hi = np.minimum(arm.upper, home + spread)
    return rng.uniform(lo, hi, size=(n, arm.n_joints))


def fit_basis(q: np.ndarray, y: np.ndarray, q_test: np.ndarray, ridge: float = 1e-8):
    centre = np.median(q, axis=0)
    f, _ = trig_features(q, centre)
    a = f.T @ f
    a[np.diag_indices_from(a)] += ridge * np.trace(a) / a.shape[0]
    coef = np.linalg.solve(a, f.T @ y)
    return trig_features(q_test, centre)[0] @ coef


def fit_local(q: np.ndarray, y: np.ndarray, q_test: np.ndarray, k: int = 40):
    tree = cKDTree(q)
    _, idx = tree.query(q_test, k=k)
    out = np.empty((q_test.shape[0], y.shape[1]))
    for i, nb in enumerate(idx):
        d = np.hstack([np.ones((k, 1)), q[nb] - q_test[i]])
        coef, *_ = np.linalg.lstsq(d, y[nb], rcond=None)
        out[i] = coef[0]
    return out


def jump_share(arm, form: str, turn: np.ndarray, rng: np.random.Generator, spread: float) -> float:
    q = babble(arm, 2000, spread, rng)
    dq = rng.normal(size=q.shape)
    dq *= 0.05 / np.linalg.norm(dq, axis=1, keepdims=True)
    q2 = np.clip(q + dq, arm.lower, arm.upper)
    f1 = to_features(turn @ arm.fk_pose(q)[1], form)
    f2 = to_features(turn @ arm.fk_pose(q2)[1], form)
    d = np.linalg.norm(f1 - f2, axis=1)
    return float(np.mean(d > 10 * np.median(d)) * 100)


def main() -> None:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--n", type=int, default=5000)
    p.add_argument("--spread", type=float, default=0.6)
    p.add_argument("--seed", type=int, default=0)
    p.add_argument("--arms", nargs="+", default=list(FULL))
    add_doc_args(p)
    args = p.parse_args()
    lines = [
        f"N = {args.n} babbled postures, home +/- {args.spread} rad, 1,000 held out; angle "
        "error of the predicted orientation, deg.",
        "",
        "| arm | joints | form | basis mean | basis max | local mean | local max | jump% | s |",
        "|---|---|---|---|---|---|---|---|---|",
    ]
    print("\n".join(lines), flush=True)
    for name in args.arms:
        rng = np.random.default_rng(args.seed)
        arm = full_arm(name)
        q = babble(arm, args.n, args.spread, rng)
        q_test = babble(arm, 1000, args.spread, rng)
        r, r_test = arm.fk_pose(q)[1], arm.fk_pose(q_test)[1]
        home = np.clip(0.5 * (arm.lower + arm.upper), arm.lower, arm.upper)
        r_home = arm.fk_pose(home)[1]
        for form in (*ROTATION_FORMS, "rotvec@home", "quat@home"):
            t0 = time.perf_counter()
            base, rel = form.partition("@")[::2]
            turn = r_home.T if rel else np.eye(3)  # features of R_home^T R
            y = to_features(turn @ r, base)
            cells = []
            for fit in (fit_basis, fit_local):
                pred = turn.T @ from_features(fit(q, y, q_test), base)
                e = np.degrees(angle_between(pred, r_test))
                cells += [f"{e.mean():.3f}", f"{e.max():.2f}"]
            jumps = jump_share(arm, base, turn, np.random.default_rng(args.seed + 1), args.spread)
            row = (
                f"| {name} | {arm.n_joints} | {form} | {' | '.join(cells)} | {jumps:.2f} "
                f"| {time.perf_counter() - t0:.1f} |"
            )
            lines.append(row)
            print(row, flush=True)
    if args.arms == list(FULL) and (args.n, args.spread, args.seed) == (5000, 0.6, 0):
        raise SystemExit(
            publish(args, [DocBlock(DOC, "bench_pose_features", "\n".join(lines), ("s",))])
        )


if __name__ == "__main__":
    main()
