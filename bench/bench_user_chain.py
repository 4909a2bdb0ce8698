"""Issues 10 and 11 measured on the merged chain, the way a user runs it.

For each arm (Panda, UR5, xArm7, Jaco2 from ``bench/public_arms.py``; the shipped PR2 and
Meka), in a fresh directory:

1. babbling of N samples simulated from the URDF: ``lpalfd simulate-babbling`` (``--cli``;
   the Jaco2 goes through :func:`lpalfd.teach.workflow.simulate_babbling`, the same code,
   because ``simulate-babbling`` cannot hold a joint at a value other than 0, and its
   joint 5 must be held at 2.4 rad), with ``--noise`` Gaussian noise on the positions;
2. a ``robot.toml`` (hand-written mapping of ``public_arms.py`` / the shipped matrix, or
   ``[posture_mapping] auto = true``), one demonstration CSV ``t,x,y,z``: a 0.12 m
   letter in the human frame (LASA GShape; 2Dletters G for PR2 / Meka, as
   ``bench_refine.py``), 200 samples;
3. ``fit`` -> ``transfer`` (``--no-refine`` and refined) -> ``rollout``: through the CLI
   (``--cli``, the printed lines are parsed) or through :func:`lpalfd.teach.workflow.
   fit_model`, :func:`lpalfd.transfer.skill.make_skill`, :meth:`Skill.rollout` (the
   same code);
4. checked by the oracle, pinocchio FK on the URDF (lpalfd's FK for PR2 / Meka, whose
   models are shipped): ``map`` the transferred joints vs the target path (the
   demonstration located by ``T_R^H``), ``roll`` the rollout vs the target (resampled);
   ``est`` the chain's printed estimate (``estimated_error_m`` of the demonstration;
   the rollout's :func:`~lpalfd.transfer.skill.rollout_estimate`); ``shape`` the mean
   residual (mm, teacher frame) of the best similarity fit (rotation, one scale,
   translation) of the rolled-out oracle path onto the demonstration; ``L-IK`` the
   learned-model IK peer (:func:`~lpalfd.transfer.refine.learned_ik_baseline` from the
   robot home); ``post`` mean ``|q - f_post(q_h)|`` (rad); ``unr`` samples the
   refinement reports as not reached (``roll in``: the rollout error elsewhere);
   times: ``fit`` (s, including the mapping search), ``ref`` refinement (ms, one
   200-sample demonstration), ``auto`` the mapping search alone (s, from a separate call).

``--swap`` also fits with the hand mapping's first two robot joints swapped and reports
whether ``fit`` flags it (the summary's verdict, and whether the CLI prints it).

Measured (shared 2-core machine, load 7-10; seed 0 unless said): with the revolute-chain
basis of the learned model (``learn_forward_model`` picks it by the held-out error) the
refined transfer misses by 0.001-0.05 mm at N = 1,000-5,000 (0.3-0.4 mm on the Panda at
N = 500, where 28 of 200 target samples lie outside the babbled box and are reported),
the rollout by 0.08-0.17 mm (DMP encoding from rest; 0.09-0.10 mm with the start
velocity), the estimate equals the oracle to 0.01 mm, the shape residual is 0.06-0.46 mm
with the hand or the found mapping; 2 mm noise, N = 5,000, 2 seeds: 0.14-0.42 mm where
reachable. Before it (local fits alone): 0.14-0.37 mm at N = 5,000 but 0.6-2 mm at
N = 500-1,000. A letter partly outside the babbled region (seed 1 on the Panda and the
xArm7: 38-80 of 200 samples) is reported as such by ``transfer``; the rest is reached
to 0.13-0.37 mm.

Usage::

    python bench/bench_user_chain.py                               # 6 arms, N = 5000, hand
    python bench/bench_user_chain.py --n 500 1000 2000 5000 --mapping hand auto
    python bench/bench_user_chain.py --noise 0.002 --arms pr2 meka
    python bench/bench_user_chain.py --cli --swap                  # the CLI's own printout
"""

from __future__ import annotations

import argparse
import os
import re
import shutil
import subprocess
import sys
import tempfile
import time
import warnings
from pathlib import Path
from typing import Any

import numpy as np

sys.path.insert(0, os.path.dirname(os.path.abspath(__file__)))

from _docblock import DocBlock, add_doc_args, publish
from lpalfd.alignment.rough import fit_similarity
from lpalfd.correspondence.posture import PostureMapping
from lpalfd.experiments.pipeline import place_and_trace
from lpalfd.kinematics.registry import load_arm
from lpalfd.teach import workflow as tw
from lpalfd.transfer.estimate import posture_distance
from lpalfd.transfer.model import TransferModel, teacher_trajectory
from lpalfd.transfer.refine import learned_ik_baseline, refine_trajectory
from lpalfd.transfer.skill import Skill, make_skill, rollout_estimate
from public_arms import ARMS, HUMAN_HOME

LETTER_SIZE = 0.12
T_SAMPLES = 200
DT = 0.01
LETTERS_2D = "/work/shared/data/2Dletters/2Dletters.npz"
PAPER = ("pr2", "meka")


def letter_setup(arm: str, robot: Robot, seed: int) -> tuple[str, Any, np.ndarray, np.ndarray]:
    """The arm's letter traced in the human frame (``place_and_trace``), the teacher's home
    and the robot home ``f_post`` of it: the set-up every row of these benchmarks starts
    from."""
    human = load_arm("human")
    letter, pts2d = _letter(arm)
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        teacher = place_and_trace({letter: [pts2d]}, human, letter_size=LETTER_SIZE, seed=seed)
    h_home = np.asarray(teacher.home, float)
    r_home = robot.arm.clip(robot.mapping.forward(h_home))[0]
    return letter, teacher, h_home, r_home


def _letter(arm: str) -> tuple[str, np.ndarray]:
    if arm in PAPER:
        from lpalfd.data.letters import load_2dletters

        name, data = "G", load_2dletters(LETTERS_2D, letters=["G"], n_demos=1)
    else:
        from lpalfd.data.letters import load_lasa

        name, data = "GShape", load_lasa(["GShape"], n_demos=1)
    d = data[name][0]
    return name, d[np.linspace(0, d.shape[0] - 1, T_SAMPLES).round().astype(int)]


class Robot:
    """One arm: how to simulate it, its hand mapping, its oracle."""

    def __init__(self, name: str) -> None:
        self.name = name
        if name in ARMS:
            spec = ARMS[name]
            self.arm = spec.load()
            self.mapping = spec.mapping
            self.oracle = spec.pin_fk
            self.cli_args = ["--urdf", spec.path, "--base", spec.base_link, "--tip",
                             spec.tip_link, "--joints", *spec.active_joints]  # fmt: skip
            # simulate-babbling holds the other joints at 0: fine unless one is fixed elsewhere
            self.cli_ok = not any(v != 0.0 for v in spec.fixed_positions.values())
            self.fixed = dict(spec.fixed_positions)
        else:
            self.arm = load_arm(name)
            self.mapping = PostureMapping.for_robot(name)
            self.oracle = self.arm.fk
            self.cli_args, self.cli_ok, self.fixed = ["--urdf", name], True, {}
        self.joints = list(self.arm.joint_names)


def _toml(robot: Robot, mapping: PostureMapping | None, h_home: np.ndarray) -> str:
    lines = ["[robot]", f"joints = {robot.joints!r}".replace("'", '"'), f'name = "{robot.name}"']
    if robot.fixed:
        lines.append("fixed = {" + ", ".join(f'"{k}" = {v}' for k, v in robot.fixed.items()) + "}")
    lines.append("[posture_mapping]")
    if mapping is None:
        lines.append("auto = true")
    else:
        rows = ",".join("[" + ",".join(repr(float(v)) for v in r) + "]" for r in mapping.matrix)
        lines.append(f"matrix = [{rows}]")
    lines += ["[home]", "human = [" + ", ".join(repr(float(v)) for v in h_home) + "]"]
    return "\n".join(lines) + "\n"


def _cli(*args: str) -> tuple[str, str]:
    exe = shutil.which("lpalfd")
    cmd = [exe, *args] if exe else [sys.executable, "-m", "lpalfd.cli.main", *args]
    r = subprocess.run(cmd, capture_output=True, text=True, check=False)
    if r.returncode != 0:
        raise RuntimeError(f"lpalfd {args[0]} failed ({r.returncode}): {r.stderr[-2000:]}")
    return r.stdout, r.stderr


def _resample(path: np.ndarray, n: int) -> np.ndarray:
    s_old, s_new = np.linspace(0, 1, path.shape[0]), np.linspace(0, 1, n)
    return np.column_stack([np.interp(s_new, s_old, path[:, i]) for i in range(path.shape[1])])


def _shape_mm(path: np.ndarray, demo: np.ndarray) -> float:
    t = fit_similarity(path, demo)
    return 1000 * float(np.mean(np.linalg.norm(t(path) - demo, axis=1)))


def _skill_scores(
    robot: Robot, model: TransferModel, skill: Skill, q_ref: np.ndarray, start_velocity: bool
) -> dict[str, Any]:
    d = skill.demonstrations[0]
    q, target = d.joints, d.target_path
    true = np.linalg.norm(robot.oracle(q) - target, axis=1)
    if start_velocity:
        # the DMP started with the demonstration's velocity (Skill.rollout starts at rest)
        v0 = (q[1] - q[0]) / skill.dt
        res = skill.dmp.rollout(start_velocity=v0)
        qr = np.clip(res.y, skill.lower, skill.upper)
    else:
        _, qr = skill.rollout()
    x_roll = robot.oracle(qr)
    tgt_r = _resample(target, qr.shape[0])
    true_r = np.linalg.norm(x_roll - tgt_r, axis=1)
    est_r = rollout_estimate(skill, model, qr)
    e = d.extra
    return {
        "map_mm": 1000 * true.mean(),
        "map_max_mm": 1000 * true.max(),
        "est_mm": 1000 * e["estimated_error_m"],
        "est_max_mm": 1000 * e["estimated_error_max_m"],
        "reliable": bool(e.get("estimate_reliable", True)),
        "roll_mm": 1000 * true_r.mean(),
        "roll_est_mm": 1000 * est_r.mean_m,
        "roll_true": true_r,
        "shape_mm": _shape_mm(x_roll, _resample(d.demo_path, qr.shape[0])),
        "post_rad": posture_distance(q, q_ref)["mean_rad"],
    }


def run(
    arm: str,
    n: int,
    *,
    mapping_kind: str = "hand",
    noise: float = 0.0,
    seed: int = 0,
    cli: bool = False,
    swap: bool = False,
    start_velocity: bool = False,
    time_auto: bool = True,
) -> dict[str, Any]:
    """One arm, one N, one mapping kind: the row of the tables."""
    robot = Robot(arm)
    human = load_arm("human")
    letter, teacher, h_home, r_home = letter_setup(arm, robot, seed)
    row: dict[str, Any] = {"arm": arm, "letter": letter, "n": n, "noise_mm": 1000 * noise,
                           "mapping": mapping_kind, "seed": seed, "cli": cli}  # fmt: skip
    work = Path(tempfile.mkdtemp(prefix=f"uc_{arm}_"))
    try:
        bab = work / "babble.csv"
        use_cli = cli and robot.cli_ok
        row["cli_babble"] = use_cli
        if use_cli:
            _cli("simulate-babbling", *robot.cli_args, "-n", str(n), "--home",
                 ",".join(repr(float(v)) for v in r_home), "--noise", str(noise),
                 "--seed", str(seed), "-o", str(bab))  # fmt: skip
        else:
            from lpalfd.io.tables import write_csv

            q, x = tw.simulate_babbling(robot.arm, n, home=r_home, noise=noise, random_state=seed)
            write_csv(bab, [*robot.joints, "x", "y", "z"], np.column_stack([q, x]))
        demo_csv = work / f"{letter}.csv"
        from lpalfd.io.tables import write_csv

        pts = teacher.points[letter][0]
        write_csv(demo_csv, ["t", "x", "y", "z"], np.column_stack([np.arange(len(pts)) * DT, pts]))
        cfgs = {"main": None if mapping_kind == "auto" else robot.mapping}
        if swap:
            m = robot.mapping.matrix.copy()
            m[[0, 1]] = m[[1, 0]]
            cfgs["swap"] = PostureMapping(m)
        for key, mp in cfgs.items():
            (work / f"{key}.toml").write_text(_toml(robot, mp, h_home))
        model_path = work / "model.npz"
        t0 = time.perf_counter()
        if cli:
            so, se = _cli("fit", "--robot-data", str(bab), "--config", str(work / "main.toml"),
                          "--demos", str(demo_csv), "-o", str(model_path), "--quiet")  # fmt: skip
            row["fit_stdout"], row["fit_stderr"] = so, se
            model = TransferModel.load(model_path)
        else:
            cfg = tw.load_config(work / "main.toml")
            qb, xb, _ = tw.read_babbling(bab, cfg.joints)
            demos = tw.read_demos([demo_csv], human.joint_names)
            with warnings.catch_warnings():
                warnings.simplefilter("ignore")
                model = tw.fit_model(qb, xb, cfg, demos, progress=False)
            model.save(model_path)
        row["t_fit_s"] = time.perf_counter() - t0
        pm = model.summary.get("posture_mapping", {})
        row["mapping_info"] = pm
        row["same_as_hand"] = bool(
            np.allclose(model.mapping.matrix, robot.mapping.matrix, atol=0.3)
        )
        demos = tw.read_demos([demo_csv], human.joint_names)
        q_h = teacher_trajectory(demos[0], human, model.teacher_home)
        q_ref = model.mapping.forward(q_h)
        for refine in (False, True):
            tag = "refine" if refine else "lpa"
            skill_path = work / f"skill_{tag}.json"
            if cli:
                so, se = _cli("transfer", str(model_path), str(demo_csv), "-o", str(skill_path),
                              "--quiet", *([] if refine else ["--no-refine"]))  # fmt: skip
                skill = Skill.load(skill_path)
                so2, _ = _cli("rollout", str(skill_path), "-o", str(work / f"roll_{tag}.csv"))
                row[f"{tag}_stdout"] = so + so2
                row[f"{tag}_stderr"] = se
                m = re.search(r"estimated error ([\d.]+) mm mean", so)
                m2 = re.search(r"rollout vs demonstration .*?: ([\d.]+) mm mean", so2)
                row[f"{tag}_printed"] = (
                    float(m.group(1)) if m else np.nan,
                    float(m2.group(1)) if m2 else np.nan,
                )
            else:
                with warnings.catch_warnings(record=True) as caught:
                    warnings.simplefilter("always")
                    t1 = time.perf_counter()
                    skill = make_skill(model, demos, progress=False, refine=refine)
                    row[f"t_skill_{tag}_s"] = time.perf_counter() - t1
                row[f"{tag}_warnings"] = [str(w.message) for w in caught]
            row[tag] = _skill_scores(robot, model, skill, q_ref, start_velocity)
        # the refinement alone (same call as make_skill's): time and what it cannot reach
        fwd = model.forward_model()
        d = skill.demonstrations[0]
        sk_lpa = Skill.load(work / "skill_lpa.json") if cli else None
        q_lpa = (
            (sk_lpa or make_skill(model, demos, progress=False, refine=False))
            .demonstrations[0]
            .joints
        )
        t1 = time.perf_counter()
        res = refine_trajectory(fwd, q_lpa, d.target_path, lower=model.lower, upper=model.upper)
        row["t_refine_s"] = time.perf_counter() - t1
        row["unreached"] = res.unreached
        inside = np.ones(T_SAMPLES, bool)
        inside[res.unreached] = False
        tr = row["refine"]["roll_true"]
        tr = tr[np.linspace(0, tr.size - 1, T_SAMPLES).round().astype(int)]
        row["refine"]["roll_in_mm"] = 1000 * float(tr[inside].mean()) if inside.any() else np.nan
        ik = learned_ik_baseline(fwd, d.target_path, model.robot_home)
        row["ik_mm"] = 1000 * float(
            np.linalg.norm(robot.oracle(ik.q) - d.target_path, axis=1).mean()
        )
        if mapping_kind == "auto" and time_auto:
            from lpalfd.correspondence.auto_mapping import auto_mapping

            qb, xb, _ = tw.read_babbling(bab, robot.joints)
            t1 = time.perf_counter()
            auto_mapping(human, qb, xb, teacher_home=h_home, robot_names=robot.joints,
                         transform=model.settings.aux_transform)  # fmt: skip
            row["t_auto_s"] = time.perf_counter() - t1
        if swap:
            t0 = time.perf_counter()
            if cli:
                so, se = _cli("fit", "--robot-data", str(bab), "--config",
                              str(work / "swap.toml"), "--demos", str(demo_csv), "-o",
                              str(work / "swap.npz"), "--quiet")  # fmt: skip
                sm = TransferModel.load(work / "swap.npz")
                row["swap_printed"] = so + se
            else:
                cfg = tw.load_config(work / "swap.toml")
                qb, xb, _ = tw.read_babbling(bab, cfg.joints)
                with warnings.catch_warnings(record=True) as caught:
                    warnings.simplefilter("always")
                    sm = tw.fit_model(qb, xb, cfg, demos, progress=False)
                row["swap_printed"] = "\n".join(str(w.message) for w in caught)
            info = sm.summary.get("posture_mapping", {})
            row["swap_flagged"] = info.get("ok") is False
            row["swap_message"] = info.get("message", "")
            row["swap_cli_mentions"] = "auto = true" in row["swap_printed"] or (
                "looks wrong" in row["swap_printed"]
            )
            row["t_swap_fit_s"] = time.perf_counter() - t0
    finally:
        shutil.rmtree(work, ignore_errors=True)
    return row


def _flag(ok: bool) -> str:
    return " " if ok else "!"


def _est_ok(est: float, true: float) -> bool:
    return abs(est - true) <= max(0.3 * true, 1.0)


def print_rows(rows: list[dict[str, Any]]) -> None:
    """The tables of the module docstring ('!' marks a missed target)."""
    print("errors in mm (pinocchio FK vs target path); est = the chain's estimate; "
          "'!' = target missed (est: within 30 % or 1 mm; roll R <= 0.5 inside the babbled "
          "region; shape <= 2 (hand) / 3 (auto))")  # fmt: skip
    head = (
        f"{'arm':6s} {'map':4s} {'N':>5s} {'nz':>3s} | {'LPA':>6s} {'est':>6s} {'rollL':>6s} "
        f"{'est':>6s} | {'+ref':>6s} {'est':>6s} {'rollR':>6s} {'est':>6s} {'in':>6s} {'unr':>3s} "
        f"| {'L-IK':>6s} | {'shpL':>5s} {'shpR':>5s} | {'postL':>5s} {'postR':>5s} | "
        f"{'fit s':>5s} {'ref ms':>6s} {'auto s':>6s}"
    )
    print(head)
    print("-" * len(head))
    for r in rows:
        a, b = r["lpa"], r["refine"]
        shape_tgt = 3.0 if r["mapping"] == "auto" else 2.0
        print(
            f"{r['arm']:6s} {r['mapping']:4s} {r['n']:5d} {r['noise_mm']:3.0f} | "
            f"{a['map_mm']:6.2f} {a['est_mm']:6.2f}{_flag(_est_ok(a['est_mm'], a['map_mm']))}"
            f"{a['roll_mm']:6.2f} {a['roll_est_mm']:6.2f}"
            f"{_flag(_est_ok(a['roll_est_mm'], a['roll_mm']))}| "
            f"{b['map_mm']:6.3f} {b['est_mm']:6.3f}{_flag(_est_ok(b['est_mm'], b['map_mm']))}"
            f"{b['roll_mm']:6.3f} {b['roll_est_mm']:6.3f}"
            f"{_flag(_est_ok(b['roll_est_mm'], b['roll_mm']))}"
            f"{b['roll_in_mm']:6.3f}{_flag(b['roll_in_mm'] <= 0.5)}{r['unreached'].size:3d} | "
            f"{r['ik_mm']:6.3f} | {a['shape_mm']:5.2f} {b['shape_mm']:5.2f}"
            f"{_flag(b['shape_mm'] <= shape_tgt)}| {a['post_rad']:5.3f} {b['post_rad']:5.3f} | "
            f"{r['t_fit_s']:5.1f} {r['t_refine_s'] * 1000:6.0f} {r.get('t_auto_s', np.nan):6.1f}"
        )
    for r in rows:
        if r["mapping"] == "auto":
            pm = r["mapping_info"]
            print(f"  {r['arm']} N={r['n']} auto mapping: same pairing/signs as hand "
                  f"(offsets within 0.3 rad): {r['same_as_hand']}; "
                  f"{pm.get('report', '').splitlines()[0] if pm.get('report') else ''}")  # fmt: skip
        if "swap_flagged" in r:
            print(f"  {r['arm']} N={r['n']} swapped mapping flagged by fit: {r['swap_flagged']}; "
                  f"printed by the CLI/warned: {r['swap_cli_mentions']}")  # fmt: skip
        if r["cli"]:
            for tag in ("lpa", "refine"):
                pe, pr = r.get(f"{tag}_printed", (np.nan, np.nan))
                print(f"  {r['arm']} CLI {tag}: printed estimate {pe} mm (true "
                      f"{r[tag]['map_mm']:.2f}), printed rollout estimate {pr} mm (true "
                      f"{r[tag]['roll_mm']:.2f})")  # fmt: skip


def main(argv: list[str] | None = None) -> None:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--arms", nargs="+", default=[*ARMS, *PAPER])
    p.add_argument("--n", nargs="+", type=int, default=[5000])
    p.add_argument("--mapping", nargs="+", default=["hand"], choices=["hand", "auto"])
    p.add_argument("--noise", type=float, default=0.0, help="babbling noise std (m)")
    p.add_argument("--seeds", nargs="+", type=int, default=[0])
    p.add_argument("--cli", action="store_true", help="run every step through the CLI")
    p.add_argument("--swap", action="store_true", help="also fit a wrong (swapped) mapping")
    p.add_argument("--start-velocity", action="store_true",
                   help="roll the DMP out with the demonstration's start velocity")  # fmt: skip
    add_doc_args(p)
    args = p.parse_args(argv)
    docs = args.write_docs or args.check_docs
    if docs and _doc_settings(args) is None:
        raise SystemExit(f"--write-docs / --check-docs: run with the docs' settings: {DOC_RUNS}")
    rows = []
    for n in args.n:
        for kind in args.mapping:
            for arm in args.arms:
                for seed in args.seeds:
                    r = run(arm, n, mapping_kind=kind, noise=args.noise, seed=seed,
                            cli=args.cli, swap=args.swap, start_velocity=args.start_velocity)  # fmt: skip
                    rows.append(r)
                    print(f"  [{arm} {kind} N={n} seed {seed}: fit {r['t_fit_s']:.1f} s]",
                          file=sys.stderr, flush=True)  # fmt: skip
    print(f"seeds {args.seeds}; HUMAN_HOME {HUMAN_HOME.tolist()} (public arms' hand mappings)")
    print_rows(rows)
    if docs:
        raise SystemExit(publish(args, doc_blocks(rows, _doc_settings(args))))


#: The runs whose numbers the docs show (docs/benchmarks.md, README deviation 5).
DOC_RUNS = (
    "`--cli` (six arms, N = 5000, hand mappings, seed 0) or "
    "`--noise 0.002 --seeds 0 1` (the same, 2 mm noise on the babbled positions)"
)


def _doc_settings(args: argparse.Namespace) -> str | None:
    """Which docs run ``args`` is ("exact", "noise"), or None."""
    base = (
        list(args.arms) == [*ARMS, *PAPER] and args.n == [5000] and args.mapping == ["hand"]
        and not args.swap and not args.start_velocity
    )  # fmt: skip
    if base and args.noise == 0.0 and args.seeds == [0] and args.cli:
        return "exact"
    if base and args.noise == 0.002 and args.seeds == [0, 1]:
        return "noise"
    return None


def doc_blocks(rows: list[dict[str, Any]], which: str | None) -> list[DocBlock]:
    """docs/benchmarks.md's six-arm table and the ranges README deviation 5 quotes."""
    ref = [r["refine"]["map_mm"] for r in rows]
    if which == "noise":
        est = max(abs(r["refine"]["est_mm"] - r["refine"]["map_mm"]) for r in rows)
        text = f"{min(ref):.2f}-{max(ref):.2f} mm"
        reached = [r["refine"]["map_mm"] for r in rows if r["unreached"].size == 0]
        detail = f"refined {text}"
        if len(reached) < len(rows):  # a run that leaves samples unreached says so
            detail += (
                f" ({min(reached):.2f}-{max(reached):.2f} mm on the {len(reached)} of "
                f"{len(rows)} runs that reach every sample)"
            )
        return [
            DocBlock("README.md", "bench_user_chain:noise", text),
            DocBlock("README.md", "bench_user_chain:estimate", f"{est:.2f} mm"),
            DocBlock(
                "docs/benchmarks.md",
                "bench_user_chain:noise",
                f"{detail}, estimates within {est:.2f} mm",
            ),
        ]
    lines = [
        "| arm | LPA true / estimated | LPA + refine true / estimated | rollout "
        "| learned-model IK | shape residual LPA / refined |",
        "|---|---|---|---|---|---|",
    ]
    for r in rows:
        a, b = r["lpa"], r["refine"]
        lines.append(
            f"| {r['arm']} | {a['map_mm']:.2f} / {a['est_mm']:.2f} "
            f"| {b['map_mm']:.3f} / {b['est_mm']:.3f} | {b['roll_mm']:.3f} | {r['ik_mm']:.3f} "
            f"| {a['shape_mm']:.2f} / {b['shape_mm']:.2f} |"
        )
    lpa = [r["lpa"]["map_mm"] for r in rows]
    return [
        DocBlock("docs/benchmarks.md", "bench_user_chain", "\n".join(lines)),
        DocBlock(
            "README.md",
            "bench_user_chain:exact",
            f"{min(lpa):.1f}-{max(lpa):.1f} mm to {min(ref):.3f}-{max(ref):.3f} mm",
        ),
    ]


if __name__ == "__main__":
    main()
