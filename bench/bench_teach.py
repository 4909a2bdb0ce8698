"""The user's path (fit -> transfer -> rollout) with the old teach settings and the new.

Before the restructure the teach workflow fitted its multi-demonstration DMP without the
DTW re-timing the experiments use, and its LPA with ``n_init = 1`` (3 elsewhere). This
runs the one transfer core (:func:`lpalfd.transfer.model.fit_transfer_model`,
:func:`lpalfd.transfer.skill.make_skill`) with each combination and scores, with the
robot's own URDF forward kinematics (never seen by the method):

* mapping error: FK of each transferred joint trajectory vs the demonstration located
  in the robot frame by T_R^H (mean over samples, demonstrations and letters);
* rollout error: FK of the skill's rollout reproducing the first demonstration (its
  start, goal and duration) vs that demonstration.

Usage::

    python bench/bench_teach.py [--letters PATH] [--n 5000] [--letters-used C,S,W] [--seeds 0,1]
    python bench/bench_teach.py --write-docs | --check-docs

``--write-docs`` writes the table into docs/benchmarks.md (block ``bench_teach``; the
defaults only), ``--check-docs`` fails when it differs (bench/_docblock.py).
"""

from __future__ import annotations

import argparse
import os
import time
import warnings
from pathlib import Path

import numpy as np

from _docblock import DocBlock, add_doc_args, publish
from lpalfd.correspondence.babbling import babble
from lpalfd.correspondence.posture import PostureMapping
from lpalfd.data.letters import load_2dletters, load_lasa
from lpalfd.data.placement import place_letters
from lpalfd.exceptions import LpalfdWarning
from lpalfd.io.tables import Demo
from lpalfd.kinematics.registry import load_arm
from lpalfd.teach.config import load_config
from lpalfd.transfer.model import TransferSettings, fit_transfer_model
from lpalfd.transfer.skill import make_skill

ROOT = Path(__file__).resolve().parents[1]
DEFAULT_LETTERS = ROOT.parent / "shared/data/2Dletters/2Dletters.npz"
LANKY = ROOT / "tests/fixtures/lanky_arm.urdf"
LANKY_TOML = ROOT / "tests/fixtures/lanky.toml"

VARIANTS = {
    "0.1 (none, n_init 1)": ("none", 1),
    "dtw, n_init 1": ("dtw", 1),
    "none, n_init 3": ("none", 3),
    "0.2 (dtw, n_init 3)": ("dtw", 3),
}


def robots():
    """(name, arm, mapping, robot home) of the arms tried."""
    human = load_arm("human")
    meka = load_arm("meka")
    m_meka = PostureMapping.for_robot("meka")
    cfg = load_config(LANKY_TOML)
    lanky = load_arm(str(LANKY), base_link="base", tip_link="tool")
    order = [list(lanky.joint_names).index(j) for j in cfg.joints]
    assert order == sorted(order), "lanky.toml lists the joints in chain order"
    return [
        ("meka", meka, m_meka, m_meka.forward(human.home)[0]),
        ("lanky", lanky, cfg.mapping, cfg.robot_home),
    ]


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--letters", default=os.environ.get("LPALFD_2DLETTERS", DEFAULT_LETTERS))
    parser.add_argument("--n", type=int, default=5000)
    parser.add_argument("--letters-used", default="C,S,W,A,G,P")
    parser.add_argument("--demos", type=int, default=3)
    parser.add_argument("--seeds", default="0,1")
    add_doc_args(parser)
    args = parser.parse_args()
    defaults = (args.n, args.letters_used, args.demos, args.seeds) == (
        5000,
        "C,S,W,A,G,P",
        3,
        "0,1",
    )
    if (args.write_docs or args.check_docs) and not defaults:
        raise SystemExit("--write-docs / --check-docs: the docs show the default settings")
    lines = ["| robot | variant | mapping [mm] | rollout [mm] |", "|---|---|---|---|"]
    names = args.letters_used.split(",")
    if Path(args.letters).is_file():
        letters = load_2dletters(args.letters, letters=names, n_demos=args.demos)
        source = "2Dletters"
    else:
        letters = {k: v[: args.demos] for k, v in list(load_lasa().items())[: len(names)]}
        source = "LASA"
    human = load_arm("human")
    centre = human.fk(human.home[None])[0]
    placed = place_letters(letters, centre, letter_size=0.2, spread=0.0, max_tilt=0.0)
    warnings.simplefilter("ignore", LpalfdWarning)
    print(f"{source}: letters {list(placed)} x {args.demos} demos, 0.2 m, N = {args.n}")
    print(
        f"{'robot':6s} {'variant':22s} {'mapping [mm]':>12s} {'rollout [mm]':>12s} {'wall [s]':>9s}"
    )
    for rname, arm, mapping, home in robots():
        for label, (time_alignment, n_init) in VARIANTS.items():
            mapping_err, rollout_err, wall = [], [], []
            for seed in [int(s) for s in args.seeds.split(",")]:
                q, x = babble(arm, home, args.n, spread=0.6, random_state=seed)
                settings = TransferSettings(
                    lpa={"n_min": 15, "c_min": 0.005, "n_init": n_init},
                    time_alignment=time_alignment,
                    seed=seed,
                    holdout=0.0,
                )
                t0 = time.perf_counter()
                for k, demos in placed.items():
                    ds = [
                        Demo(f"{k}{i}", np.arange(len(p)) * 0.01, points=p)
                        for i, p in enumerate(demos)
                    ]
                    model = fit_transfer_model(
                        q,
                        x,
                        ds,
                        joints=list(arm.joint_names),
                        mapping=mapping,
                        teacher_home=human.home,
                        robot_home=home,
                        settings=settings,
                        progress=False,
                    )
                    skill = make_skill(model, ds, progress=False)
                    for d in skill.demonstrations:
                        mapping_err.append(
                            np.linalg.norm(arm.fk(d.joints) - d.target_path, axis=1).mean()
                        )
                    first = skill.demonstrations[0]
                    _t, qr = skill.rollout(
                        start=first.joints[0],
                        goal=first.joints[-1],
                        duration=float(first.t[-1] - first.t[0]),
                        dt=0.01,
                    )
                    n = min(len(qr), len(first.target_path))
                    rollout_err.append(
                        np.linalg.norm(arm.fk(qr[:n]) - first.target_path[:n], axis=1).mean()
                    )
                wall.append(time.perf_counter() - t0)
            print(
                f"{rname:6s} {label:22s} {np.mean(mapping_err) * 1e3:12.2f} "
                f"{np.mean(rollout_err) * 1e3:12.2f} {np.median(wall):9.1f}"
            )
            lines.append(
                f"| {rname} | {label} | {np.mean(mapping_err) * 1e3:.2f} "
                f"| {np.mean(rollout_err) * 1e3:.2f} |"
            )
    if source == "2Dletters" and defaults:
        raise SystemExit(
            publish(args, [DocBlock("docs/benchmarks.md", "bench_teach", "\n".join(lines))])
        )


if __name__ == "__main__":
    main()
