"""The forward model learned from pose babbling (issue 27, step 2), measured.

For the 7-joint Panda and xArm7 (every joint of the chain active, ``example-robot-data``
URDFs through ``bench/public_arms.py``; :meth:`lpalfd.kinematics.arm.Arm.fk_pose`, which
pinocchio matches to 1e-9), N postures babbled uniformly in home +/- 0.6 rad within the
limits, their tool frames as ``pose-matrix`` samples (x, y, z + 9 rotation-matrix
features), optionally with noise (Gaussian, per axis: ``--noise-mm`` on the position and
``--noise-deg`` on the rotation vector of a turn applied to the measured rotation). A
:class:`lpalfd.kinematics.learned.BabbledArm` with ``task_space="pose-matrix"`` is fitted
and scored on 1,000 noiseless held-out postures of the same box:

* ``local k=..``: the local quadratic fits alone (``basis="none"``);
* ``trig``: the revolute-chain basis alone (``basis="trig", local=False``; 3^7 = 2,187
  terms);
* ``trig+local``: the basis with the local fits on its residual (default ``k``);
* ``trig gcv`` / ``trig gcv+local``: the same with the basis' ridge chosen by
  generalised cross-validation (``trig_ridge="gcv"``, what ``learn_forward_model`` uses
  for 7 joints);
* ``auto``: what :func:`lpalfd.kinematics.learned.learn_forward_model` chooses
  (``auto w=0``: with the orientation weight 0, the position alone scoring the hold-out).

Columns: position error (mm) mean / p95 / max, orientation error of the projected
rotation (deg) mean / p95 / max, ``unc/err``: the model's own mean uncertainty
(:meth:`~lpalfd.kinematics.learned.BabbledArm.predict_pose`) over the mean true error
(position; orientation), fit seconds and the fit's peak traced memory (MB, tracemalloc).

A last table: fit time and peak memory at N = 20,000 of the 7-joint pose model against
the 4-joint position model of the Meka arm (the model the transfers use today).

Run: ``python bench/bench_learned_pose.py [--arms panda xarm7] [--n 5000 20000]``.
"""

from __future__ import annotations

import argparse
import time
import tracemalloc
from collections.abc import Callable
from typing import Any

import numpy as np
from scipy.spatial.transform import Rotation

from bench_pose_features import babble, full_arm
from lpalfd.correspondence.babbling import babble as babble_arm
from lpalfd.kinematics.learned import BabbledArm, learn_forward_model
from lpalfd.kinematics.registry import load_arm
from lpalfd.taskspace.registry import task_space

SPACE = task_space("pose-matrix")


def traced(make: Callable[..., Any], *args: Any, **kw: Any) -> tuple[Any, float, float]:
    """``make(*args, **kw)``, its wall time (s) and peak traced memory (MB)."""
    tracemalloc.start()
    t0 = time.perf_counter()
    out = make(*args, **kw)
    dt = time.perf_counter() - t0
    peak = tracemalloc.get_traced_memory()[1] / 1e6
    tracemalloc.stop()
    return out, dt, peak


def noisy(x: np.ndarray, mm: float, deg: float, rng: np.random.Generator) -> np.ndarray:
    if mm == 0 and deg == 0:
        return x
    p, r = SPACE.to_frames(x)
    p = p + rng.normal(0.0, mm * 1e-3, p.shape)
    turn = Rotation.from_rotvec(rng.normal(0.0, np.radians(deg), (p.shape[0], 3))).as_matrix()
    return SPACE.from_frames(p, r @ turn)


def score(model: BabbledArm, qt: np.ndarray, xt: np.ndarray) -> list[str]:
    a, _, um, ur = model.predict_pose(qt)
    pe = np.linalg.norm(a[:, :3] - xt[:, :3], axis=1) * 1e3
    ae = np.degrees(SPACE.angle(a, xt))
    cells = [f"{v:.4f}" for v in (pe.mean(), np.percentile(pe, 95), pe.max())]
    cells += [f"{v:.4f}" for v in (ae.mean(), np.percentile(ae, 95), ae.max())]
    ratio_p = um.mean() * 1e3 / max(pe.mean(), 1e-12)
    ratio_a = np.degrees(ur.mean()) / max(ae.mean(), 1e-12)
    cells.append(f"{ratio_p:.2f}; {ratio_a:.2f}")
    return cells


def main() -> None:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--arms", nargs="+", default=["panda", "xarm7"])
    p.add_argument("--n", nargs="+", type=int, default=[5000, 20000])
    p.add_argument("--noise-mm", type=float, default=1.0)
    p.add_argument("--noise-deg", type=float, default=0.5)
    p.add_argument("--spread", type=float, default=0.6)
    p.add_argument("--seed", type=int, default=0)
    p.add_argument("--no-auto", action="store_true", help="skip learn_forward_model rows")
    p.add_argument("--cost-only", action="store_true", help="only the fit time/memory table")
    args = p.parse_args()
    if args.cost_only:
        args.n = []
    head = (
        "| arm | N | noise | model | pos mean | pos p95 | pos max | deg mean | deg p95 "
        "| deg max | unc/err | fit s | MB |"
    )
    print(
        f"pose-matrix babbling, home +/- {args.spread} rad, 1,000 noiseless held-out "
        f"postures; noise: {args.noise_mm} mm / {args.noise_deg} deg per axis\n"
    )
    print(head)
    print("|" + "---|" * 13, flush=True)
    for name in args.arms:
        arm = full_arm(name)
        for n in args.n:
            for nz in (False, True):
                rng = np.random.default_rng(args.seed)
                q = babble(arm, n, args.spread, rng)
                qt = babble(arm, 1000, args.spread, rng)
                x = SPACE.from_frames(*arm.fk_pose(q))
                xt = SPACE.from_frames(*arm.fk_pose(qt))
                if nz:
                    x = noisy(x, args.noise_mm, args.noise_deg, np.random.default_rng(1))
                tag = f"{args.noise_mm:g} mm/{args.noise_deg:g} deg" if nz else "0"
                base = 4 * 36  # BabbledArm's default k for 7 joints, degree 2
                pose: dict[str, Any] = {"task_space": SPACE}
                gcv = {"trig_ridge": "gcv"}
                cands: list[tuple[str, Callable[..., BabbledArm], dict[str, Any]]] = [
                    ("trig", BabbledArm, pose | {"basis": "trig", "local": False}),
                    ("trig+local", BabbledArm, pose | {"basis": "trig"}),
                    ("trig gcv", BabbledArm, pose | {"basis": "trig", "local": False, **gcv}),
                    ("trig gcv+local", BabbledArm, pose | {"basis": "trig", **gcv}),
                ]
                cands += [
                    (f"local k={c * base}", BabbledArm, pose | {"k": c * base})
                    for c in (1, 2, 4, 8)
                    if 2 * c * base <= n
                ]
                if not args.no_auto:
                    cands.append(("auto", learn_forward_model, pose))
                    if nz:
                        cands.append(
                            ("auto w=0", learn_forward_model, pose | {"orientation_weight": 0.0})
                        )
                for label, make, kw in cands:
                    model, dt, mb = traced(make, q, x, **kw)
                    if label.startswith("auto"):
                        ridge = model.params().get("trig_ridge")
                        label += (
                            f" ({model.basis}{'' if model.local else ' global'}, k={model.k}"
                            + (f", ridge {ridge[0]:.0e}/{ridge[-1]:.0e}" if ridge else "")
                            + ")"
                        )
                    row = [
                        name,
                        str(n),
                        tag,
                        label,
                        *score(model, qt, xt),
                        f"{dt:.1f}",
                        f"{mb:.0f}",
                    ]
                    print("| " + " | ".join(row) + " |", flush=True)
                    del model
    # fit cost at N = 20,000: 7-joint pose vs 4-joint position (today's transfers)
    print("\n| model | N | what | s | peak MB |\n|---|---|---|---|---|")
    n = 20000
    meka = load_arm("meka")
    home = 0.5 * (meka.lower + meka.upper)
    q4, x4 = babble_arm(meka, home, n, spread=args.spread, random_state=args.seed)
    x4 = x4 + np.random.default_rng(1).normal(0.0, args.noise_mm * 1e-3, x4.shape)
    m4, dt, mb = traced(learn_forward_model, q4, x4)
    print(f"| meka 4 joints position | {n} | learn_forward_model (noisy) | {dt:.1f} | {mb:.0f} |")
    kw4 = m4.params()
    _, dt, mb = traced(BabbledArm, q4, x4, **kw4)
    print(f"| meka 4 joints position | {n} | BabbledArm({kw4['basis']}) | {dt:.1f} | {mb:.0f} |")
    for name in args.arms:
        arm = full_arm(name)
        rng = np.random.default_rng(args.seed)
        q = babble(arm, n, args.spread, rng)
        x = noisy(SPACE.from_frames(*arm.fk_pose(q)), args.noise_mm, args.noise_deg, rng)
        m7, dt, mb = traced(learn_forward_model, q, x, task_space=SPACE)
        print(f"| {name} 7 joints pose | {n} | learn_forward_model (noisy) | {dt:.1f} | {mb:.0f} |")
        kw7 = m7.params()
        _, dt, mb = traced(BabbledArm, q, x, **kw7)
        print(f"| {name} 7 joints pose | {n} | BabbledArm({kw7['basis']}) | {dt:.1f} | {mb:.0f} |")


if __name__ == "__main__":
    main()
