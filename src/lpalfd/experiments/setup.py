"""Building blocks of an experiment: teacher demonstrations and a robot's babbling set-up.

These are the steps of Fig. 4 up to the sample of correspondences:

* :func:`~lpalfd.transfer.chain.trace` — batched trajectory IK (re-exported here), used
  for the human demonstrations and for the IK baseline.
* :func:`teacher_demonstrations` — letters placed in the human workspace and traced by
  the human arm (Section 5: "we used an IK solver on the left arm of the human model").
* :func:`robot_setup` — motor babbling around ``f_post(home)``, workspace alignment and
  correspondences for one robot learner.
"""

from __future__ import annotations

import warnings
from dataclasses import dataclass, field
from typing import Any

import numpy as np
from numpy.typing import ArrayLike, NDArray

from lpalfd._checks import as_float_array, check_positive, check_random_state
from lpalfd.alignment.rough import RoughMode
from lpalfd.correspondence.babbling import babble
from lpalfd.correspondence.generate import Correspondences
from lpalfd.correspondence.posture import PostureMapping
from lpalfd.correspondence.workspace import WorkspaceAlignment
from lpalfd.exceptions import DataError, LpalfdWarning
from lpalfd.kinematics.arm import Arm
from lpalfd.transfer import defaults
from lpalfd.transfer.chain import (
    TraceResult,
    align_and_correspond,
    time_warps,
    trace,
    trace_many,
)

__all__ = [
    "RobotSetup",
    "TeacherDemos",
    "TraceResult",
    "human_robot_correspondences",
    "robot_setup",
    "teacher_demonstrations",
    "trace",
]

#: Half-width (rad) of the babbling box around the robot home posture (README deviation 20).
DEFAULT_BABBLE_SPREAD = defaults.BABBLE_SPREAD
#: Letter height in the human frame (m; the paper gives none: README deviation 9).
DEFAULT_LETTER_SIZE = defaults.LETTER_SIZE

Letters = dict[str, list[NDArray[np.float64]]]


@dataclass
class TeacherDemos:
    """Demonstrations of a teacher in its own frame.

    Attributes
    ----------
    arm : Arm
        The teacher's model.
    points : dict letter -> list of (T, 3)
        Task-space demonstrations (teacher frame).
    joints : dict letter -> list of (T, n)
        The teacher's joint trajectories.
    dt : float
        Sampling period (s).
    """

    arm: Arm
    points: Letters
    joints: Letters
    dt: float
    home: NDArray[np.float64]
    info: dict[str, Any] = field(default_factory=dict)

    @property
    def letters(self) -> list[str]:
        """Letter names, in order."""
        return list(self.points)

    def stacked_points(self) -> NDArray[np.float64]:
        """All demonstration points, ``(sum T, 3)``."""
        return np.vstack([p for demos in self.points.values() for p in demos])

    def time_warps(self) -> Letters:
        """DTW warps of demonstrations ``1..K-1`` of each letter onto demonstration 0.

        Computed once from the task-space demonstrations and cached (see
        :mod:`lpalfd.skills.temporal`).
        """
        cached = self.info.get("_time_warps")
        if cached is None:
            cached = {k: time_warps(demos) for k, demos in self.points.items()}
            self.info["_time_warps"] = cached
        return cached

    def source_vectors(self) -> Letters:
        """Domain vectors ``[joints, end-effector]`` per demonstration (``(T, n + 3)``)."""
        return {
            k: [np.hstack([q, x]) for q, x in zip(self.joints[k], self.points[k], strict=True)]
            for k in self.points
        }


def teacher_demonstrations(
    arm: Arm,
    points: Letters,
    *,
    home: ArrayLike | None = None,
    dt: float = 0.01,
    tol: float = 1e-6,
) -> TeacherDemos:
    """Trace task-space demonstrations with the teacher's IK (warm-started from ``home``).

    Raises
    ------
    ValueError
        If a demonstration point cannot be reached by the teacher (named, with how far).
    """
    if not points:
        raise DataError("no demonstrations given")
    check_positive(dt, "dt")
    points = {
        name: [
            as_float_array(d, f"demonstration {name!r} #{i}", ndim=2, n_cols=3, min_rows=2)
            for i, d in enumerate(demos)
        ]
        for name, demos in points.items()
    }
    empty = [name for name, demos in points.items() if not demos]
    if empty:
        raise DataError(f"letters without demonstrations: {empty}")
    h = arm.home if home is None else as_float_array(home, "home", ndim=1)
    if h is None:
        raise DataError(f"arm {arm.name!r} has no home posture: pass home=...")
    # all demonstrations of all letters in one batch per length (see trace_many)
    flat = [(name, i, d) for name, demos in points.items() for i, d in enumerate(demos)]
    solved = trace_many(arm, [d for _, _, d in flat], h, tol=tol)
    bad = [(name, i, r) for (name, i, _), r in zip(flat, solved, strict=True) if not r[2].all()]
    if bad:
        name, d_i, (_, res, conv) = bad[0]
        t_i = int(np.argmin(conv))
        n_bad = sum(int((~r[2]).sum()) for _, _, r in bad)
        raise DataError(
            f"the {arm.name!r} arm cannot reach demonstration {name!r} #{d_i} at "
            f"sample {t_i} (IK residual {res[t_i] * 1000:.1f} mm, {n_bad} points in all): "
            "place the letters closer to the arm or make them smaller"
        )
    joints: Letters = {name: [] for name in points}
    for (name, _, _), (q, _, _) in zip(flat, solved, strict=True):
        joints[name].append(q)
    return TeacherDemos(arm=arm, points=points, joints=joints, dt=dt, home=np.asarray(h, float))


@dataclass
class RobotSetup:
    """Everything learned about one robot learner from its babbling (no robot model used).

    Attributes
    ----------
    robot : Arm
        The simulated robot (used only for babbling and scoring).
    mapping : PostureMapping
        Teacher -> robot posture mapping.
    home : ndarray (n,)
        Robot home posture ``f_post(teacher home)``.
    babble_q, babble_x : ndarray
        Babbling data.
    alignment : WorkspaceAlignment
        ``T_R^H``.
    correspondences : Correspondences
    """

    robot: Arm
    mapping: PostureMapping
    home: NDArray[np.float64]
    babble_q: NDArray[np.float64]
    babble_x: NDArray[np.float64]
    alignment: WorkspaceAlignment
    correspondences: Correspondences

    def targets(self, teacher_points: Letters) -> Letters:
        """Teacher-frame demonstrations located in the robot frame by ``T_R^H``."""
        return {k: [self.alignment.to_robot(p) for p in v] for k, v in teacher_points.items()}


def robot_setup(
    teacher: TeacherDemos,
    robot: Arm,
    mapping: PostureMapping,
    n_samples: int,
    *,
    spread: float | ArrayLike = DEFAULT_BABBLE_SPREAD,
    alignment_mode: RoughMode = "translation",
    aux_transform: str = defaults.PAPER_AUX_TRANSFORM,
    random_state: Any = None,
    babbling: tuple[NDArray[np.float64], NDArray[np.float64]] | None = None,
) -> RobotSetup:
    """Babble, align the workspaces and generate correspondences for one robot.

    The teacher's home posture is mapped to the robot with ``f_post`` and clipped to the
    robot's limits (with a warning if clipping was needed). ``babbling``, the ``(q, x)``
    of an earlier set-up of the same robot, home and seed, is reused instead of babbling
    again (the protocols of a reproduction share it).
    """
    rng = check_random_state(random_state)
    home_r = mapping.forward(teacher.home)[0]
    clipped = robot.clip(home_r[None, :])[0]
    if not np.allclose(clipped, home_r):
        warnings.warn(
            f"f_post(teacher home) = {np.round(home_r, 3).tolist()} is outside the joint "
            f"limits of {robot.name!r}; clipped to {np.round(clipped, 3).tolist()}",
            LpalfdWarning,
            stacklevel=2,
        )
    if babbling is None:
        q, x = babble(robot, clipped, n_samples, spread=spread, random_state=rng)
    else:
        q, x = babbling
    alignment, corr = align_and_correspond(
        teacher.arm,
        q,
        x,
        mapping,
        teacher.stacked_points(),
        alignment_mode=alignment_mode,
        aux_transform=aux_transform,
    )
    return RobotSetup(robot, mapping, clipped, q, x, alignment, corr)


def human_robot_correspondences(
    robot: str = "meka",
    n: int = 5000,
    random_state: Any = 0,
    *,
    letters: Letters | None = None,
) -> Correspondences:
    """Human -> robot correspondences on the default set-up (for benchmarks and tests).

    Uses the embedded LASA shapes placed in the human workspace unless ``letters``
    (2-D demonstrations) are given.
    """
    from lpalfd.data.letters import load_lasa
    from lpalfd.data.placement import place_letters
    from lpalfd.kinematics.registry import load_arm

    human = load_arm("human")
    if letters is None:
        letters = load_lasa(n_demos=2)
    placed = place_letters(
        letters,
        human.fk(human.home[None, :])[0],
        letter_size=DEFAULT_LETTER_SIZE,
        random_state=0,
    )
    demos = TeacherDemos(
        arm=human, points=placed, joints={}, dt=0.01, home=np.asarray(human.home, float)
    )
    setup = robot_setup(
        demos, load_arm(robot), PostureMapping.for_robot(robot), n, random_state=random_state
    )
    return setup.correspondences
