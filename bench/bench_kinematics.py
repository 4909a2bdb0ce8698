"""Benchmark of lpalfd's batched kinematics against ikpy, scipy and pinocchio.

Run on demand (not part of the tests)::

    python bench/bench_kinematics.py [--n 10000] [--subset 300] [--seed 0]

Every IK solver gets the same Meka targets (FK of random postures within limits) and
the same start postures (the true postures perturbed by up to +-0.3 rad, clipped).
ikpy and the scipy loop are slow, so they solve the first ``--subset`` targets and
their rate is extrapolated (said so in the table).

``--write-docs`` writes the IK table and the throughput ratios into docs/benchmarks.md
(block ``bench_kinematics``; the defaults only); ``--check-docs`` compares the targets,
success rates and errors, not the rates (bench/_docblock.py).
"""

from __future__ import annotations

import argparse
import time
import warnings
from importlib import resources

import numpy as np

from _docblock import DocBlock, add_doc_args, publish
from lpalfd.kinematics.registry import KNOWN_ARMS, load_arm

TOL = 1e-6


def _row(name: str, n: int, seconds: float, err: np.ndarray, note: str = "") -> dict:
    return {
        "solver": name,
        "n": n,
        "rate": n / seconds,
        "success": float(np.mean(err <= TOL)),
        "median": float(np.median(err)),
        "max": float(np.max(err)),
        "note": note,
    }


def bench_ours(arm, x, q0) -> dict:
    arm.ik(x[:100], q0[:100])  # warm-up
    t = time.perf_counter()
    r = arm.ik(x, q0, tol=TOL)
    dt = time.perf_counter() - t
    err = np.linalg.norm(arm.fk(r.q) - x, axis=1)
    return _row("lpalfd Arm.ik (batched LM)", len(x), dt, err, f"{r.n_iter} iterations")


def bench_ikpy(arm, urdf_path: str, x, q0) -> dict:
    from ikpy.chain import Chain

    # The chain spelled out link / joint / link ... from the base to the palm.
    elements = ["upper"]
    links = [
        "shoulderupper_left",
        "shoulderpitch_left",
        "bicep_left",
        "elbowclevis_left",
        "wrist_left",
        "w_differential_left",
        "handmount_left",
    ]
    for i, link in enumerate(links):
        elements += [f"left_arm_j{i}", link]
    elements += ["palm_joint_left", "palm_left"]
    # Links of the ikpy chain: origin, j0..j6, palm joint; only j0..j3 move.
    mask = [False, True, True, True, True, False, False, False, False]
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        chain = Chain.from_urdf_file(
            urdf_path, base_elements=elements, active_links_mask=mask, symbolic=False
        )
    n_links = len(chain.links)
    assert n_links == len(mask), [lk.name for lk in chain.links]
    full = np.zeros((len(x), n_links))
    full[:, 1:5] = q0
    # Sanity: ikpy's FK agrees with ours.
    fk_ikpy = chain.forward_kinematics(full[0])[:3, 3]
    assert np.allclose(fk_ikpy, arm.fk(q0[0]), atol=1e-9), (fk_ikpy, arm.fk(q0[0]))
    sol = np.empty((len(x), 4))
    t = time.perf_counter()
    for k in range(len(x)):  # ikpy solves one target at a time
        sol[k] = chain.inverse_kinematics(x[k], initial_position=full[k])[1:5]
    dt = time.perf_counter() - t
    err = np.linalg.norm(arm.fk(sol) - x, axis=1)
    return _row("ikpy inverse_kinematics", len(x), dt, err, "subset, rate extrapolated")


def bench_scipy(arm, x, q0) -> dict:
    from scipy.optimize import least_squares

    sol = np.empty_like(q0)
    lo, hi = np.asarray(arm.lower), np.asarray(arm.upper)
    t = time.perf_counter()
    for k in range(len(x)):  # one problem per target
        r = least_squares(
            lambda q, k=k: arm.fk(q) - x[k],
            q0[k],
            jac=lambda q: arm.jacobian(q),
            bounds=(lo, hi),
            xtol=1e-12,
            ftol=1e-12,
            gtol=1e-12,
            max_nfev=200,
        )
        sol[k] = r.x
    dt = time.perf_counter() - t
    err = np.linalg.norm(arm.fk(sol) - x, axis=1)
    return _row("scipy least_squares (trf, bounds)", len(x), dt, err, "subset, rate extrapolated")


def bench_fk(arm, urdf_path: str, rng, n_ours: int, n_pin: int) -> list[tuple[str, float, str]]:
    q = rng.uniform(arm.lower, arm.upper, (n_ours, arm.n_joints))
    arm.fk(q[:1000])
    t = time.perf_counter()
    arm.fk(q)
    rows = [("lpalfd Arm.fk (batched)", n_ours / (time.perf_counter() - t), f"{n_ours} configs")]
    try:
        import pinocchio as pin
    except ImportError:
        return rows
    model = pin.buildModelFromUrdf(urdf_path)
    data = model.createData()
    fid = model.getFrameId("palm_left")
    idx = [model.joints[model.getJointId(j)].idx_q for j in arm.joint_names]
    qp = pin.neutral(model)
    out = np.empty((n_pin, 3))
    t = time.perf_counter()
    for k in range(n_pin):
        qp[idx] = q[k]
        pin.forwardKinematics(model, data, qp)
        pin.updateFramePlacements(model, data)
        out[k] = data.oMf[fid].translation
    rate = n_pin / (time.perf_counter() - t)
    assert np.max(np.abs(out - arm.fk(q[:n_pin]))) < 1e-9
    rows.append(("pinocchio loop (FK + frames)", rate, f"{n_pin} configs, per-config loop"))
    return rows


class _ViaIK:
    """The arm seen through its public ``ik`` only (warm_started_ik's generic path)."""

    def __init__(self, arm) -> None:
        self.arm, self.n_joints, self.clip, self.ik = arm, arm.n_joints, arm.clip, arm.ik


def bench_trajectories(arm, rng, k: int = 130, t_len: int = 200) -> list[tuple]:
    """warm_started_ik on ``k`` smooth reachable paths of ``t_len`` points."""
    from lpalfd.kinematics.arm import warm_started_ik

    # FK of smooth joint paths: every point is reachable (a real trace's case).
    q_c = 0.5 * (arm.lower + arm.upper)
    span = 0.25 * (arm.upper - arm.lower)
    s = np.linspace(0, 1, t_len)[None, :, None]
    ph = rng.uniform(0, 2 * np.pi, (k, 1, arm.n_joints))
    freq = rng.uniform(0.5, 1.5, (k, 1, arm.n_joints))
    q_path = arm.clip((q_c + span * np.sin(2 * np.pi * freq * s + ph)).reshape(-1, arm.n_joints))
    paths = arm.fk(q_path).reshape(k, t_len, 3)
    q_mid = arm.clip(
        q_path.reshape(k, t_len, -1)[:, 0] + rng.uniform(-0.05, 0.05, (k, arm.n_joints))
    )
    rows = []
    variants = [
        ("arm.ik per point, per path", _ViaIK(arm), False, {}),
        ("solve_lm per point, per path", arm, False, {"carry_damping": False}),
        ("+ carried damping, per path", arm, False, {}),
        ("arm.ik per point, all paths", _ViaIK(arm), True, {}),
        ("solve_lm, all paths at once", arm, True, {"carry_damping": False}),
        ("+ carried damping, all paths", arm, True, {}),
    ]
    for name, model, batched, kw in variants:
        t0 = time.perf_counter()
        if batched:
            _, res, conv, _ = warm_started_ik(model, paths, q_mid, tol=TOL, **kw)
        else:
            parts = [
                warm_started_ik(model, paths[i : i + 1], q_mid[i], tol=TOL, **kw) for i in range(k)
            ]
            res = np.concatenate([p[1] for p in parts])
            conv = np.concatenate([p[2] for p in parts])
        dt = time.perf_counter() - t0
        rows.append((name, dt, float(conv.mean()), float(res.max()), float(res.mean())))
    return rows


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--n", type=int, default=10_000, help="number of IK targets")
    ap.add_argument("--subset", type=int, default=300, help="targets for ikpy / scipy")
    ap.add_argument("--seed", type=int, default=0)
    add_doc_args(ap)
    args = ap.parse_args()
    docs_ok = (args.n, args.subset, args.seed) == (10_000, 300, 0)
    if (args.write_docs or args.check_docs) and not docs_ok:
        raise SystemExit("--write-docs / --check-docs: the docs show the default settings")

    rng = np.random.default_rng(args.seed)
    arm = load_arm("meka")
    ref = resources.files("lpalfd.kinematics").joinpath("models", KNOWN_ARMS["meka"].file)
    with resources.as_file(ref) as path:
        urdf_path = str(path)
        q_true = rng.uniform(arm.lower, arm.upper, (args.n, arm.n_joints))
        x = arm.fk(q_true)
        q0 = arm.clip(q_true + rng.uniform(-0.3, 0.3, q_true.shape))
        s = slice(0, min(args.subset, args.n))
        rows = [bench_ours(arm, x, q0)]
        try:
            rows.append(bench_ikpy(arm, urdf_path, x[s], q0[s]))
        except ImportError:
            print("ikpy not installed: skipped")
        rows.append(bench_scipy(arm, x[s], q0[s]))
        fk_rows = bench_fk(arm, urdf_path, rng, 1_000_000, 20_000)
        try:
            traj_rows = bench_trajectories(arm, rng)
        except TypeError as exc:  # an older lpalfd without carry_damping
            print(f"trajectory IK skipped: {exc}")
            traj_rows = []

    print(f"\nIK on Meka left arm (4 DoF), tolerance {TOL:g} m, same targets and starts")
    head = f"{'solver':36s} {'targets':>8s} {'solves/s':>12s} {'success':>8s} "
    head += f"{'median err':>11s} {'max err':>10s}  note"
    print(head)
    print("-" * len(head))
    for r in rows:
        print(
            f"{r['solver']:36s} {r['n']:8d} {r['rate']:12.0f} {100 * r['success']:7.2f}% "
            f"{r['median']:11.2e} {r['max']:10.2e}  {r['note']}"
        )
    by = {r["solver"].split()[0]: r for r in rows}
    if "ikpy" in by:
        print(
            f"\nbatched IK / ikpy solves per second: {by['lpalfd']['rate'] / by['ikpy']['rate']:.0f}x"
        )
    print(
        f"batched IK / scipy loop solves per second: {by['lpalfd']['rate'] / by['scipy']['rate']:.0f}x"
    )

    print("\nTrajectory IK (warm_started_ik): 130 reachable paths x 200 points, tol 1e-6 m")
    head = f"{'variant':32s} {'time [s]':>9s} {'points/s':>10s} {'converged':>10s} "
    head += f"{'max res':>9s} {'mean res':>9s}"
    print(head)
    print("-" * len(head))
    for name, dt, conv, rmax, rmean in traj_rows:
        print(
            f"{name:32s} {dt:9.2f} {130 * 200 / dt:10.0f} {100 * conv:9.2f}% "
            f"{rmax:9.2e} {rmean:9.2e}"
        )

    print("\nForward kinematics throughput (Meka palm point)")
    for name, rate, note in fk_rows:
        print(f"{name:36s} {rate:14.0f} configs/s  ({note})")
    if len(fk_rows) > 1:
        print(f"batched FK / pinocchio loop: {fk_rows[0][1] / fk_rows[1][1]:.0f}x")
    if docs_ok:
        raise SystemExit(publish(args, [_doc_block(rows, by, fk_rows)]))


def _doc_block(rows: list[dict], by: dict, fk_rows: list) -> DocBlock:
    """docs/benchmarks.md's kinematics tables (rates are volatile)."""
    lines = [
        "| solver | targets | solves/s | success | median err [m] | max err [m] | note |",
        "|---|---|---|---|---|---|---|",
    ]
    for r in rows:
        lines.append(
            f"| {r['solver']} | {r['n']} | {r['rate']:.0f} | {100 * r['success']:.2f} % "
            f"| {r['median']:.2e} | {r['max']:.2e} | {r['note']} |"
        )
    lines += ["", "| throughput | measured | target |", "|---|---|---|"]
    if "ikpy" in by:
        lines.append(
            f"| batched IK / ikpy, solves/s | {by['lpalfd']['rate'] / by['ikpy']['rate']:.0f}x | 500x |"
        )
    lines.append(
        f"| batched IK / scipy loop, solves/s | {by['lpalfd']['rate'] / by['scipy']['rate']:.0f}x | |"
    )
    lines.append(f"| batched FK, configs/s | {fk_rows[0][1]:.3g} | 1e6 |")
    if len(fk_rows) > 1:
        lines.append(f"| batched FK / pinocchio loop | {fk_rows[0][1] / fk_rows[1][1]:.0f}x | |")
    return DocBlock("docs/benchmarks.md", "bench_kinematics", "\n".join(lines),
                    volatile=("solves/s", "measured"))  # fmt: skip


if __name__ == "__main__":
    main()
