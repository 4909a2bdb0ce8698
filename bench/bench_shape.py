"""Benchmark: does the robot draw the demonstration's shape? (issue 11, part 1)

For each arm (the paper's Meka and PR2, and public arms of ``example-robot-data`` from
``bench/public_arms.py``) and each form of the workspace alignment ``T_aux``
(``affine``: the paper's; ``similarity``: the default; ``rigid``), the full chain runs on
letters of the paper's 2Dletters set: human IK tracing, babbling (N samples around the
robot home, spread 0.6 rad), workspace alignment, correspondences, LPA, the mapped joint
trajectories encoded by one DMP per letter and its rollout of the first demonstration.

Printed per arm and form (means over the letters):

- ``rollout``: mean distance (mm) between the robot's FK along the DMP rollout and the
  letter located in the robot frame by ``T_R^H`` (the chain's encoding error);
- ``shape``: mean residual (mm, teacher frame) of the best similarity fit (rotation,
  one scale, translation) of that robot path onto the demonstration: 0 means the robot
  drew exactly the demonstrated shape, whatever its size and placement;
- ``aniso``: anisotropy of ``T_R^H`` (largest / smallest singular value);
- ``rot``: rotation angle of ``T_R^H`` (degrees); ``scale``: its scale;
- ``aux``: relative residual of ``T_aux``; ``kept``: share of babbling with a correspondence.

With ``--auto`` the posture mapping is the one :func:`lpalfd.correspondence.auto_mapping.
auto_mapping` finds from the babbling instead of the hand-written one.

Usage::

    python bench/bench_shape.py [--arms meka,pr2,panda,ur5,xarm7,jaco] [--forms affine,similarity]
        [--letters A,C,S] [--demos 1] [--n 5000] [--seed 0] [--auto]
"""

from __future__ import annotations

import argparse
import os
import sys
import time
import warnings
from pathlib import Path
from typing import Any

import numpy as np

from lpalfd._checks import LpalfdWarning
from lpalfd.alignment.rough import fit_similarity
from lpalfd.correspondence.babbling import babble
from lpalfd.correspondence.generate import generate_correspondences
from lpalfd.correspondence.posture import PostureMapping
from lpalfd.correspondence.workspace import WorkspaceAlignment
from lpalfd.data.letters import load_2dletters
from lpalfd.experiments.pipeline import evaluate_mapping, place_and_trace
from lpalfd.experiments.setup import DEFAULT_BABBLE_SPREAD, RobotSetup, TeacherDemos
from lpalfd.kinematics.arm import Arm
from lpalfd.kinematics.registry import load_arm

sys.path.insert(0, str(Path(__file__).resolve().parent))
from public_arms import ARMS

DEFAULT_LETTERS = Path(__file__).resolve().parents[2] / "shared/data/2Dletters/2Dletters.npz"
PAPER_N_MIN = {"pr2": 15, "meka": 12}


def arm_and_mapping(name: str, human: Arm) -> tuple[Arm, PostureMapping, np.ndarray]:
    """The robot, its hand-written human -> robot mapping, and its home posture."""
    if name in ("meka", "pr2"):
        robot, mapping = load_arm(name), PostureMapping.for_robot(name)
    else:
        spec = ARMS[name]
        robot, mapping = spec.load(), spec.mapping
    home = robot.clip(mapping.forward(human.home))[0]
    return robot, mapping, home


def teacher_letters(letters: list[str], path: str, seed: int = 0, n_demos: int = 1) -> TeacherDemos:
    """The letters (``n_demos`` demonstrations each) placed and traced in the human workspace.

    One demonstration per letter by default: the DMP then encodes one joint trajectory and
    the scores measure the correspondence and the alignment, not the averaging of several
    demonstrations (with a redundant 4-joint arm two demonstrations may be mapped to
    different elbow postures, and their average drawn elsewhere).
    """
    human = load_arm("human")
    d2 = load_2dletters(path, n_demos=n_demos)
    return place_and_trace({k: d2[k] for k in letters}, human, letter_size=0.2, seed=seed)


def run_transfer(
    teacher: TeacherDemos,
    robot: Arm,
    mapping: PostureMapping,
    home: np.ndarray,
    transform: str,
    *,
    n: int,
    seed: int,
    babbling: tuple[np.ndarray, np.ndarray] | None = None,
    lpa_params: dict[str, Any] | None = None,
) -> dict[str, Any]:
    """The chain with a given mapping and ``T_aux`` form; scores as in the module docstring."""
    if babbling is None:
        q, x = babble(robot, home, n, spread=DEFAULT_BABBLE_SPREAD, random_state=seed)
    else:
        q, x = babbling
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", LpalfdWarning)
        al = WorkspaceAlignment(teacher.arm, mapping, transform=transform).fit(  # type: ignore[arg-type]
            q, x, teacher.stacked_points()
        )
        corr = generate_correspondences(teacher.arm, q, x, mapping, al)
        setup = RobotSetup(robot, mapping, home, q, x, al, corr)
        res, _, _ = evaluate_mapping(
            setup, teacher, "lpa", lpa_params=lpa_params or {"n_min": 12}, random_state=seed
        )
    shape = []
    for k, rep in res.reproduction.items():
        demo = teacher.points[k][0]
        m = min(rep.shape[0], demo.shape[0])
        t = fit_similarity(rep[:m], demo[:m])
        shape.append(float(np.mean(np.linalg.norm(t(rep[:m]) - demo[:m], axis=1))))
    desc = al.teacher_to_robot_.describe()
    return {
        "rollout_mm": 1000 * float(np.mean(list(res.encoding_error.values()))),
        "mapping_mm": 1000 * float(np.mean(list(res.mapping_error.values()))),
        "shape_mm": 1000 * float(np.mean(shape)),
        "aniso": desc["anisotropy"],
        "rot_deg": desc["rotation_deg"],
        "scale": desc["scale"],
        "aux_rel": al.aux_relative_residual_,
        "kept": corr.n_samples / q.shape[0],
    }


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--arms", default="meka,pr2,panda,ur5,xarm7,jaco")
    parser.add_argument("--forms", default="affine,similarity")
    parser.add_argument("--letters", default="A,C,S")
    parser.add_argument("--data", default=os.environ.get("LPALFD_2DLETTERS", DEFAULT_LETTERS))
    parser.add_argument("--n", type=int, default=5000)
    parser.add_argument("--demos", type=int, default=1, help="demonstrations per letter")
    parser.add_argument("--seed", type=int, default=0)
    parser.add_argument("--auto", action="store_true", help="use the auto mapping")
    args = parser.parse_args()
    from lpalfd.correspondence.auto_mapping import auto_mapping

    teacher = teacher_letters(
        args.letters.split(","), str(args.data), seed=args.seed, n_demos=args.demos
    )
    human = teacher.arm
    print(
        f"N = {args.n}, letters {args.letters} ({args.demos} demos each), seed {args.seed}, "
        "mapping "
        f"{'auto' if args.auto else 'hand-written'}"
    )
    print(
        f"{'arm':7s} {'T_aux':10s} {'rollout':>8s} {'shape':>7s} {'aniso':>6s} {'rot':>6s} "
        f"{'scale':>6s} {'aux':>6s} {'kept':>5s} {'s':>5s}"
    )
    for name in args.arms.split(","):
        robot, mapping, home = arm_and_mapping(name, human)
        q, x = babble(robot, home, args.n, spread=DEFAULT_BABBLE_SPREAD, random_state=args.seed)
        if args.auto:
            mapping = auto_mapping(human, q, x).mapping  # anchored at the human home
        for form in args.forms.split(","):
            t0 = time.perf_counter()
            r = run_transfer(
                teacher,
                robot,
                mapping,
                home,
                form,
                n=args.n,
                seed=args.seed,
                babbling=(q, x),
                lpa_params={"n_min": PAPER_N_MIN.get(name, 12)},
            )
            print(
                f"{name:7s} {form:10s} {r['rollout_mm']:8.1f} {r['shape_mm']:7.1f} "
                f"{r['aniso']:6.2f} {r['rot_deg']:6.1f} {r['scale']:6.2f} {r['aux_rel']:6.3f} "
                f"{r['kept']:5.2f} {time.perf_counter() - t0:5.1f}",
                flush=True,
            )


if __name__ == "__main__":
    main()
