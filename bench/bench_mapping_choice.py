"""Issue 23, item 5: the auto mapping's choice among close candidates, checked by pinocchio.

For each arm (Panda, UR5, xArm7 from ``bench/public_arms.py``) and case (``letter``: the
LASA GShape letter of ``bench/bench_user_chain.py``, babbled around its home; ``walk``:
the real clip ``/work/realclips/cmu_02_01.bvh``, left arm, babbled around the clip's
median posture as ``bench/bench_real_clips.py`` does), babbling of N = 5,000 samples
simulated from the URDF (seed 0; ``--seeds``):

1. ``before``: the mapping :func:`auto_mapping` chose before this change (the module at
   git revision ``--before``, default ``9f92d69``, the last commit before it, loaded from
   git: the best score);
   ``after``: what ``fit`` chooses now (:func:`auto_mapping`, which prefers the chain
   order among close candidates, then :func:`lpalfd.transfer.mapping_choice.
   choose_mapping` on the demonstration);
2. every candidate within the close margin, the two choices and the hand mapping of
   ``public_arms.py`` are run through the chain on the demonstration
   (:func:`~lpalfd.transfer.mapping_choice.evaluate_mapping`, refined as ``transfer``
   does): ``est`` the estimated transfer error (mm, from the babbling alone), ``LPA`` the
   same before the refinement, ``true`` the TRUE error: pinocchio FK of the transferred
   joints against the target path (mm), ``post`` the posture distance (rad), ``chain``
   whether the pairing keeps the human arm's chain order (shoulder joints before the
   elbow along the robot's chain);
3. ``full``: the chosen mapping through the whole ``fit_transfer_model`` + ``make_skill``
   (held-out fit, refit, DMP): its printed estimate and its true error, to show that the
   estimate the choice uses is the chain's own.

``--noise-seeds K`` also prints the score's spread over K random subsamples of the same
babbling for the three best candidates (the reason for ``CLOSE_MARGIN``).

Usage::

    python bench/bench_mapping_choice.py                   # 3 arms x 2 cases (~3 min)
    python bench/bench_mapping_choice.py --arms panda --cases walk
    python bench/bench_mapping_choice.py --noise-seeds 8
"""

from __future__ import annotations

import argparse
import importlib.util
import os
import subprocess
import sys
import tempfile
import time
import warnings
from pathlib import Path
from typing import Any

import numpy as np

sys.path.insert(0, os.path.dirname(os.path.abspath(__file__)))

from bench_user_chain import _letter
from lpalfd.correspondence.auto_mapping import (
    _as_pairing,
    auto_mapping,
    chain_breaks,
    chain_segments,
    score_mapping,
)
from lpalfd.experiments.pipeline import place_and_trace
from lpalfd.io.tables import Demo
from lpalfd.kinematics.learned import learn_forward_model
from lpalfd.kinematics.registry import load_arm
from lpalfd.teach import workflow as tw
from lpalfd.transfer.mapping_choice import choose_mapping, evaluate_mapping
from lpalfd.transfer.model import TransferSettings, fit_transfer_model
from lpalfd.transfer.skill import make_skill
from public_arms import ARMS

WALK = "/work/realclips/cmu_02_01.bvh"
CMU_UNIT_M = 0.0254 / 0.45
SHORT = {"shoulder_pitch": "pitch", "shoulder_yaw": "yaw", "upper_arm_roll": "roll",
         "elbow_flex": "elbow"}  # fmt: skip


def _old_auto_mapping(rev: str) -> Any:
    """``auto_mapping`` as it was at git revision ``rev`` (None if git cannot show it)."""
    root = Path(__file__).resolve().parents[1]
    try:
        src = subprocess.run(
            ["git", "-C", str(root), "show", f"{rev}:src/lpalfd/correspondence/auto_mapping.py"],
            capture_output=True, text=True, check=True,
        ).stdout  # fmt: skip
    except (OSError, subprocess.CalledProcessError):
        return None
    path = Path(tempfile.mkdtemp(prefix="am_before_")) / "auto_mapping_before.py"
    path.write_text(src)
    spec = importlib.util.spec_from_file_location("auto_mapping_before", path)
    mod = importlib.util.module_from_spec(spec)  # type: ignore[arg-type]
    sys.modules[spec.name] = mod  # type: ignore[union-attr]  (dataclasses look it up)
    spec.loader.exec_module(mod)  # type: ignore[union-attr]
    return mod.auto_mapping


def _case(arm: str, case: str, human: Any) -> tuple[np.ndarray, list[Demo]]:
    """The teacher home and the demonstration of one case."""
    if case == "letter":
        letter, pts2d = _letter(arm)
        with warnings.catch_warnings():
            warnings.simplefilter("ignore")
            t = place_and_trace({letter: [pts2d]}, human, letter_size=0.12, seed=0)
        pts = t.points[letter][0]
        return np.asarray(t.home, float), [Demo(letter, np.arange(len(pts)) * 0.01, points=pts)]
    from lpalfd.data.mocap import read_bvh

    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        proj = read_bvh(WALK, arm="left", units=CMU_UNIT_M)
    return np.median(proj.joints, axis=0), [proj.to_demo("walk")]


def _pairing_text(mapping: Any, robot_names: list[str], teacher_names: list[str]) -> str:
    p = _as_pairing(mapping)
    if p is None:
        return "(matrix)"
    out = []
    for i, (j, s, o) in enumerate(zip(*p, strict=True)):
        name = SHORT.get(teacher_names[j], teacher_names[j]) if j >= 0 else "held"
        off = f"{o:+.2f}" if abs(o) > 1e-9 else ""
        out.append(f"j{i + 1}={'-' if s < 0 else ''}{name}{off}")
    return " ".join(out)


def _key(mapping: Any) -> tuple[Any, ...]:
    p = _as_pairing(mapping)
    return (p[0], p[1]) if p is not None else (mapping.matrix.round(6).tobytes(),)


def run(
    arm_name: str, case: str, *, n: int, before_fn: Any, noise_seeds: int, seed: int = 0
) -> dict[str, Any]:
    human = load_arm("human")
    spec = ARMS[arm_name]
    arm = spec.load()
    h_home, demos = _case(arm_name, case, human)
    r_home = arm.clip(spec.mapping.forward(h_home[None]))[0]
    q, x = tw.simulate_babbling(arm, n, home=r_home, random_state=seed)
    names = list(arm.joint_names)
    tnames = list(human.joint_names)
    kw = {"teacher_home": h_home, "robot_names": names}
    row: dict[str, Any] = {"arm": arm_name, "case": case, "seed": seed}
    old = before_fn(human, q, x, **kw) if before_fn is not None else None
    t0 = time.perf_counter()
    found = auto_mapping(human, q, x, **kw)
    row["t_search_s"] = time.perf_counter() - t0
    forward = learn_forward_model(q, x, random_state=0)
    st = TransferSettings()
    t0 = time.perf_counter()
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        chosen, _ = choose_mapping(
            found, human, q, x, demos, settings=st, forward=forward, teacher_home=h_home
        )
    row["t_choice_s"] = time.perf_counter() - t0
    row["report"] = chosen.report()
    row["decided_by"] = chosen.decided_by
    row["margin"] = found.margin
    row["n_close"] = len(found.contenders)
    segments = chain_segments(tnames)
    # the candidates: close ones, both choices, the hand mapping
    cands: dict[Any, dict[str, Any]] = {}

    def add(mapping: Any, tag: str, score: float | None = None) -> None:
        k = _key(mapping)
        if k not in cands:
            p = _as_pairing(mapping)
            cands[k] = {"mapping": mapping, "tags": [], "score": score,
                        "chain": None if p is None else not chain_breaks(p[0], segments)}  # fmt: skip
        cands[k]["tags"].append(tag)
        if score is not None and cands[k]["score"] is None:
            cands[k]["score"] = score

    for c in found.contenders:
        add(c.mapping(4), "close", c.score)
    if old is not None:
        add(old.mapping, "before", old.best.score)
    add(chosen.mapping, "after", chosen.best.score)
    add(spec.mapping, "hand")
    for c in cands.values():
        if c["score"] is None:
            c["score"] = score_mapping(human, c["mapping"], q, x).score
        with warnings.catch_warnings():
            warnings.simplefilter("ignore")
            tr = evaluate_mapping(
                human, q, x, c["mapping"], demos, settings=st, forward=forward, teacher_home=h_home
            )
        c["trial"] = tr
        c["true_mm"] = (
            1000 * float(np.mean([np.linalg.norm(spec.pin_fk(j) - t, axis=1).mean()
                                  for j, t in zip(tr.joints, tr.targets, strict=True)]))
            if not tr.failed else np.nan
        )  # fmt: skip
        c["text"] = _pairing_text(c["mapping"], names, tnames)
    row["cands"] = list(cands.values())
    top = min(c.score for c in found.ranking)
    row["top_score"] = top
    # the whole chain with the chosen mapping (held-out fit, refit, DMP)
    t0 = time.perf_counter()
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        model = fit_transfer_model(q, x, demos, joints=names, mapping=chosen.mapping,
                                   teacher_home=h_home, progress=False, diagnose=False)  # fmt: skip
        skill = make_skill(model, demos, progress=False)
    d = skill.demonstrations[0]
    row["full_est_mm"] = 1000 * float(d.extra["estimated_error_m"])
    row["full_true_mm"] = 1000 * float(
        np.linalg.norm(spec.pin_fk(d.joints) - d.target_path, axis=1).mean()
    )
    row["t_full_s"] = time.perf_counter() - t0
    if noise_seeds:
        row["noise"] = [
            (
                c.permutation,
                c.signs,
                np.std([score_mapping(human, c.mapping(4), q, x, random_state=k).score
                        for k in range(noise_seeds)]) / c.score,
            )
            for c in found.ranking[:3]
        ]  # fmt: skip
    return row


def _f(v: float, nd: int = 2) -> str:
    return "fails" if v is None or not np.isfinite(v) else f"{v:.{nd}f}"


def print_rows(rows: list[dict[str, Any]]) -> None:
    print("Candidates (est, LPA, true in mm; true = pinocchio FK of the transferred joints vs "
          "the target path; post in rad; dscore = score above the best, %):")  # fmt: skip
    head = ("| arm | case | seed | mapping | tags | dscore | chain | est | LPA | true | post |\n"
            "|---|---|---|---|---|---|---|---|---|---|---|")  # fmt: skip
    print(head)
    for r in rows:
        for c in sorted(r["cands"], key=lambda c: c["score"]):
            t = c["trial"]
            ds = 100 * (c["score"] - r["top_score"]) / r["top_score"]
            print(f"| {r['arm']} | {r['case']} | {r['seed']} | {c['text']} | {','.join(c['tags'])} | {ds:.1f} "
                  f"| {'yes' if c['chain'] else 'no'} | {_f(1000 * t.error_m)} | "
                  f"{_f(1000 * t.lpa_error_m)} | {_f(c['true_mm'])} | {_f(t.posture_rad, 3)} |")  # fmt: skip
    print()
    print(
        "Before / after (est / true in mm; margin: runner-up's score over the best's; "
        "full: the chosen mapping through fit_transfer_model + make_skill, est / true):"
    )
    print("| arm | case | seed | before | after | same | margin % | close | decided by | chain b/a "
          "| est b/a | true b/a | full est/true | search s | choice s |")  # fmt: skip
    print("|---|---|---|---|---|---|---|---|---|---|---|---|---|---|---|")
    for r in rows:
        b = next((c for c in r["cands"] if "before" in c["tags"]), None)
        a = next(c for c in r["cands"] if "after" in c["tags"])
        bt = b["text"] if b else "?"
        yn = {True: "yes", False: "no", None: "?"}
        print(
            f"| {r['arm']} | {r['case']} | {r['seed']} | {bt} | {a['text']} | {'yes' if b is a else 'no'} | "
            f"{100 * r['margin']:.1f} | {r['n_close']} | {r['decided_by']} | "
            f"{yn[b['chain'] if b else None]}/{yn[a['chain']]} | "
            f"{_f(1000 * b['trial'].error_m) if b else '?'}/{_f(1000 * a['trial'].error_m)} | "
            f"{_f(b['true_mm']) if b else '?'}/{_f(a['true_mm'])} | "
            f"{_f(r['full_est_mm'])}/{_f(r['full_true_mm'])} | {r['t_search_s']:.1f} | "
            f"{r['t_choice_s']:.1f} |"
        )
    if any("noise" in r for r in rows):
        print()
        print("Score spread over random subsamples (sd / score) of the three best candidates:")
        for r in rows:
            for perm, signs, rel in r.get("noise", []):
                print(f"  {r['arm']} {r['case']} {perm} {signs}: {100 * rel:.1f} %")


def main(argv: list[str] | None = None) -> None:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--arms", nargs="+", default=["panda", "ur5", "xarm7"])
    p.add_argument("--cases", nargs="+", default=["letter", "walk"], choices=["letter", "walk"])
    p.add_argument("--n", type=int, default=5000)
    p.add_argument("--seeds", nargs="+", type=int, default=[0], help="babbling seeds")
    p.add_argument("--before", default="9f92d69",
                   help="git revision of the 'before' auto_mapping (default: the last one before "
                   "the chain-order / transfer-error choice)")  # fmt: skip
    p.add_argument("--noise-seeds", type=int, default=0)
    p.add_argument("--reports", action="store_true", help="print the chosen mapping's report")
    args = p.parse_args(argv)
    before_fn = _old_auto_mapping(args.before)
    if before_fn is None:
        print(f"(git cannot show revision {args.before!r}: no 'before' column)", file=sys.stderr)
    rows = []
    for case in args.cases:
        if case == "walk" and not Path(WALK).exists():
            print(f"(skipping walk: {WALK} not found)", file=sys.stderr)
            continue
        for arm in args.arms:
            for seed in args.seeds:
                t0 = time.perf_counter()
                rows.append(run(arm, case, n=args.n, before_fn=before_fn,
                                noise_seeds=args.noise_seeds, seed=seed))  # fmt: skip
                print(f"  [{arm} {case} seed {seed}: {time.perf_counter() - t0:.0f} s]",
                      file=sys.stderr, flush=True)  # fmt: skip
                if args.reports:
                    print(rows[-1]["report"], file=sys.stderr)
    print(
        f"N = {args.n}, babbling seeds {args.seeds}; before = auto_mapping at {args.before!r}; pinocchio FK is the oracle"
    )
    print_rows(rows)


if __name__ == "__main__":
    main()
