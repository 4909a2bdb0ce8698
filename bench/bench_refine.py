"""Issue 10: LPA alone vs LPA + refinement vs learned-model IK, checked by an oracle.

For each arm: babble N samples around ``f_post(human home)`` (spread 0.6 rad), align the
workspaces, generate correspondences, fit the LPA (n_init = 3); a letter demonstrated in
the human frame (0.12 m, traced by the human IK, 200 samples) is mapped by the LPA;
then

* ``lpa``: the LPA joint trajectory as is;
* ``refine``: :func:`lpalfd.transfer.refine.refine_trajectory` on the forward model
  learned from the same babbling;
* ``ik``: the learned-model IK peer (:func:`lpalfd.transfer.refine.learned_ik_baseline`,
  from ``f_post(home)``, no LPA).

Errors are against the target path (the demonstration located by ``T_R^H``), by the
oracle: pinocchio FK on the URDF for the public arms (bench/public_arms.py), the lpalfd
FK for the paper's PR2 / Meka. ``est`` is :func:`lpalfd.transfer.estimate.estimate_error`
(babbling data only). ``map`` is before the DMP, ``roll`` after a DMP fit (50 basis
functions) and rollout of the (refined) trajectory, started with the demonstration's
start velocity (``--at-rest``: from rest, the DMP default). Posture distance: mean ``|q -
f_post(q_human)|`` (rad) and, for the public arms, the mean angle between the robot's
upper-arm directions at ``q`` and at ``f_post(q_human)`` (pinocchio link positions).

Usage::

    python bench/bench_refine.py                          # 4 public arms, N = 5000
    python bench/bench_refine.py --n 500 1000 2000
    python bench/bench_refine.py --arms pr2 meka          # paper routes, 2Dletters
    python bench/bench_refine.py --noise 0.002
    python bench/bench_refine.py --weights                # posture/smooth weight sweep
"""

from __future__ import annotations

import argparse
import os
import sys
import time
import warnings
from typing import Any

import numpy as np

sys.path.insert(0, os.path.dirname(os.path.abspath(__file__)))

from lpalfd.alignment.lpa import LocalProcrustesAnalysis
from lpalfd.correspondence.babbling import babble
from lpalfd.correspondence.generate import generate_correspondences
from lpalfd.correspondence.posture import PostureMapping
from lpalfd.correspondence.workspace import WorkspaceAlignment
from lpalfd.experiments.pipeline import place_and_trace
from lpalfd.experiments.setup import RobotSetup, robot_setup
from lpalfd.kinematics.learned import learn_forward_model
from lpalfd.kinematics.registry import load_arm
from lpalfd.skills.dmp import DMP
from lpalfd.transfer.estimate import (
    direction_angles,
    estimate_error,
    posture_distance,
)
from lpalfd.transfer.refine import (
    DEFAULT_POSTURE_WEIGHT,
    DEFAULT_SMOOTH_WEIGHT,
    learned_ik_baseline,
    refine_trajectory,
)
from public_arms import ARMS, REDUNDANT_ARMS

LETTER_SIZE = 0.12
T_SAMPLES = 200


def _letters(arm: str, letter: str) -> dict[str, list[np.ndarray]]:
    if arm in ("pr2", "meka"):
        from lpalfd.data.letters import load_2dletters

        path = "/work/shared/data/2Dletters/2Dletters.npz"
        data = load_2dletters(path, letters=[letter], n_demos=1)
    else:
        from lpalfd.data.letters import load_lasa

        data = load_lasa([letter], n_demos=1)
    out = {}
    for k, demos in data.items():
        d = demos[0]
        idx = np.linspace(0, d.shape[0] - 1, T_SAMPLES).round().astype(int)
        out[k] = [d[idx]]
    return out


def _robot(arm: str) -> tuple[Any, PostureMapping, Any, Any]:
    """(Arm, mapping, oracle fk(q), link positions(q) or None)."""
    if arm in ARMS or arm in REDUNDANT_ARMS:
        spec = (ARMS | REDUNDANT_ARMS)[arm]
        return spec.load(), spec.mapping, spec.pin_fk, spec.link_positions
    robot = load_arm(arm)
    return robot, PostureMapping.for_robot(arm), robot.fk, None


def _err(fk: Any, q: np.ndarray, target: np.ndarray) -> np.ndarray:
    return np.linalg.norm(fk(q) - target, axis=1)


def run(
    arm: str,
    n: int,
    *,
    noise: float = 0.0,
    seed: int = 0,
    letter: str | None = None,
    posture_weight: float = DEFAULT_POSTURE_WEIGHT,
    smooth_weight: float = DEFAULT_SMOOTH_WEIGHT,
    weights: list[tuple[float, float]] | None = None,
    repeat: int = 1,
    n_basis: int = 50,
    at_rest: bool = False,
) -> dict[str, Any]:
    """One arm, one letter: every method's errors, estimates and posture distances."""
    letter = letter or ("G" if arm in ("pr2", "meka") else "GShape")
    human = load_arm("human")
    robot, mapping, oracle, links = _robot(arm)
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        teacher = place_and_trace(_letters(arm, letter), human, letter_size=LETTER_SIZE, seed=seed)
        if noise:
            # noisy measured positions feed the whole chain (alignment, correspondences,
            # the learned model), as a real recording would
            home = robot.clip(mapping.forward(teacher.home))[0]
            bq, bx = babble(robot, home, n, spread=0.6, random_state=seed)
            bx = bx + np.random.default_rng(seed + 1).normal(0.0, noise, bx.shape)
            align = WorkspaceAlignment(human, mapping, mode="translation").fit(
                bq, bx, teacher.stacked_points()
            )
            corr = generate_correspondences(human, bq, bx, mapping, align)
            setup = RobotSetup(robot, mapping, home, bq, bx, align, corr)
        else:
            setup = robot_setup(teacher, robot, mapping, n, spread=0.6, random_state=seed)
            bx = setup.babble_x
        t0 = time.perf_counter()
        lpa = LocalProcrustesAnalysis(n_joints=human.n_joints, n_init=3, random_state=seed)
        lpa.fit(setup.correspondences.source, setup.correspondences.target)
        t_lpa = time.perf_counter() - t0
    model = learn_forward_model(setup.babble_q, bx, name=arm)
    q_h = teacher.joints[letter][0]
    pts = teacher.points[letter][0]
    target = setup.alignment.to_robot(pts)
    pred = lpa.predict(np.hstack([q_h, human.fk(q_h)]))
    nj = robot.n_joints
    q_lpa = np.clip(pred[:, :nj], model.lower, model.upper)
    q_post = mapping.forward(q_h)
    times, cpu = [], []
    for _ in range(repeat):
        t0, c0 = time.perf_counter(), time.process_time()
        ref = refine_trajectory(
            model, q_lpa, target, posture_weight=posture_weight, smooth_weight=smooth_weight
        )
        times.append(time.perf_counter() - t0)
        cpu.append(time.process_time() - c0)
    t_ref = float(np.median(times))
    ik = learned_ik_baseline(model, target, setup.home)
    row: dict[str, Any] = {
        "arm": arm,
        "letter": letter,
        "k": model.k,
        "n": n,
        "noise_mm": noise * 1000,
        "t_lpa_s": t_lpa,
        "t_refine_s": t_ref,
        "cpu_refine_s": float(np.median(cpu)),
        "refine_iter": ref.n_iter,
        "accepted": ref.accepted,
        "n_unreached": int(ref.unreached.size),
    }
    dt = teacher.dt
    for key, q in (("lpa", q_lpa), ("refine", ref.q), ("ik", ik.q)):
        true = _err(oracle, q, target)
        est = estimate_error(model, q, target)
        # the demonstration starts moving: a DMP started at rest lags behind it (up to
        # 0.5 mm more on the W shapes), so the rollout gets the demonstration's start velocity
        v0 = (q[1] - q[0]) / dt if at_rest is False else None
        roll = DMP(n_basis=n_basis).fit([q], dt).rollout(start_velocity=v0).y
        roll = roll[np.linspace(0, roll.shape[0] - 1, q.shape[0]).round().astype(int)]
        est_r = estimate_error(model, roll, target)
        true_r = _err(oracle, model.clip(roll), target)
        inside = np.ones(q.shape[0], bool)
        inside[ref.unreached] = False  # where the tool says the target is not reachable
        row[key] = {
            "map_mm": true.mean() * 1000,
            "map_in_mm": true[inside].mean() * 1000,
            "roll_in_mm": true_r[inside].mean() * 1000,
            "map_max_mm": true.max() * 1000,
            "est_mm": est.mean_m * 1000,
            "est_max_mm": est.max_m * 1000,
            "unc_mm": est.uncertainty_m * 1000,
            "reliable": est.reliable,
            "roll_mm": true_r.mean() * 1000,
            "roll_est_mm": est_r.mean_m * 1000,
            "post_rad": posture_distance(q, q_post)["mean_rad"],
            "post_joint_rad": posture_distance(q, q_post)["per_joint_rad"],
            "upper_deg": float(np.degrees(direction_angles(links(q), links(q_post))[:, 0].mean()))
            if links is not None
            else float("nan"),
        }
    if weights:
        sweep = []
        for pw, sw in weights:
            r = refine_trajectory(model, q_lpa, target, posture_weight=pw, smooth_weight=sw)
            true = _err(oracle, r.q, target)
            sweep.append(
                {
                    "pw": pw,
                    "sw": sw,
                    "map_mm": true.mean() * 1000,
                    "post_rad": posture_distance(r.q, q_post)["mean_rad"],
                    "jerk": float(np.abs(np.diff(r.q, 2, axis=0)).mean()),
                    "t_ms": r.time_s * 1000,
                }
            )
        row["sweep"] = sweep
        row["lpa_jerk"] = float(np.abs(np.diff(q_lpa, 2, axis=0)).mean())
    return row


def _print_main(rows: list[dict[str, Any]]) -> None:
    head = (
        f"{'arm:letter':13s} {'N':>5s} {'noise':>5s} | {'LPA':>6s} {'est':>6s} | {'+ref':>6s} "
        f"{'est':>6s} {'max':>6s} | {'L-IK':>6s} {'est':>6s} | {'roll L':>6s} {'est':>6s} "
        f"{'roll R':>6s} {'est':>6s} | {'post L':>6s} {'R':>5s} {'IK':>5s} | {'upA L':>5s} "
        f"{'R':>5s} {'IK':>5s} | {'t ref':>5s}"
    )
    print("errors in mm (oracle FK vs target path; est = babbling-only estimate); posture in "
          "rad (mean |q - f_post(q_h)|); upA = upper-arm direction angle (deg); t ref in ms")  # fmt: skip
    print(head)
    print("-" * len(head))
    for r in rows:
        a, b, c = r["lpa"], r["refine"], r["ik"]
        print(
            f"{r['arm'] + ':' + r['letter'][:6]:13s} {r['n']:5d} {r['noise_mm']:5.1f} | {a['map_mm']:6.2f} {a['est_mm']:6.2f} | "
            f"{b['map_mm']:6.3f} {b['est_mm']:6.3f} {b['map_max_mm']:6.2f} | {c['map_mm']:6.3f} "
            f"{c['est_mm']:6.3f} | {a['roll_mm']:6.2f} {a['roll_est_mm']:6.2f} {b['roll_mm']:6.3f} "
            f"{b['roll_est_mm']:6.3f} | {a['post_rad']:6.3f} {b['post_rad']:5.3f} "
            f"{c['post_rad']:5.3f} | {a['upper_deg']:5.1f} {b['upper_deg']:5.1f} "
            f"{c['upper_deg']:5.1f} | {r['t_refine_s'] * 1000:5.0f}"
            + ("" if b["reliable"] else "  (outside babbled region)")
            + (
                ""
                if r["n_unreached"] == 0
                else f"  {r['n_unreached']} unreached; elsewhere: +ref {b['map_in_mm']:.3f}, "
                f"L-IK {c['map_in_mm']:.3f}, roll R {b['roll_in_mm']:.3f}"
            )
        )


def main(argv: list[str] | None = None) -> None:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--arms", nargs="+", default=list(ARMS))
    p.add_argument("--n", nargs="+", type=int, default=[5000])
    p.add_argument("--noise", type=float, default=0.0, help="babbling noise std (m)")
    p.add_argument("--seed", type=int, default=0)
    p.add_argument("--letters", nargs="+", default=[None], help="default GShape / G")
    p.add_argument("--n-basis", type=int, default=50, help="DMP basis functions")
    p.add_argument("--at-rest", action="store_true", help="DMP rollout from rest (v0 = 0)")
    p.add_argument("--repeat", type=int, default=1, help="refinement timing repeats (median)")
    p.add_argument("--weights", action="store_true", help="sweep posture/smooth weights")
    args = p.parse_args(argv)
    grid = None
    if args.weights:
        grid = [(pw, sw) for pw in (0.001, 0.003, 0.01, 0.03, 0.1) for sw in (0.0, 0.1, 0.3)]
    rows = []
    for n in args.n:
        for arm in args.arms:
            for letter in args.letters:
                rows.append(
                    run(
                        arm,
                        n,
                        noise=args.noise,
                        seed=args.seed,
                        letter=letter,
                        weights=grid,
                        repeat=args.repeat,
                        n_basis=args.n_basis,
                        at_rest=args.at_rest,
                    )
                )
            print(f"  [{arm} N={n} done, LPA fit {rows[-1]['t_lpa_s']:.1f} s]", file=sys.stderr)
    _print_main(rows)
    print("\nrefinement time (median of --repeat runs): wall / CPU (ms), learned-model k")
    for r in rows:
        print(
            f"{r['arm'] + ':' + r['letter'][:6]:13s} {r['n']:5d}  {r['t_refine_s'] * 1000:6.0f} / "
            f"{r['cpu_refine_s'] * 1000:6.0f}  k = {r['k']}"
        )
    print("\nper-joint posture distance (rad) to f_post(q_h): LPA / refine / IK")
    for r in rows:
        print(
            f"{r['arm'] + ':' + r['letter'][:6]:13s} {r['n']:5d}  "
            + " / ".join(
                str(np.round(r[k]["post_joint_rad"], 3).tolist()) for k in ("lpa", "refine", "ik")
            )
        )
    if grid:
        print("\nweight sweep: posture_weight, smooth_weight -> refined error (mm), posture "
              "distance (rad), mean |second difference| (rad), time (ms)")  # fmt: skip
        for r in rows:
            print(f"{r['arm']} N={r['n']} (LPA jerk {r['lpa_jerk']:.2e})")
            for s in r["sweep"]:
                print(
                    f"   {s['pw']:6.3f} {s['sw']:5.2f} -> {s['map_mm']:7.3f} {s['post_rad']:6.3f} "
                    f"{s['jerk']:.2e} {s['t_ms']:5.0f}"
                )


if __name__ == "__main__":
    main()
