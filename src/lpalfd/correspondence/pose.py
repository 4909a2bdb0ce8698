"""Pose correspondences: the hand's orientation paired too (issue 27, step 2).

The paper's task-space sample is the hand's "position and orientation (pose) vector"
(Section 3); its experiments pair positions only, with four human joints. Where the
task asks for orientation, the correspondences pair pose samples:

* the teacher is the human arm with all 7 joints active (:func:`pose_teacher`; the
  wrist centre does not move with the 3 wrist joints, so the position-only chain keeps
  the paper's 4);
* the posture mapping ``f_post`` found for the 4 paper joints is widened to 7
  (:func:`widen_mapping`): the wrist joints have no robot counterpart in it and are
  held at the teacher's home when a robot posture is mapped back (the start of the
  teacher's IK), which the pose IK then moves to reach the orientation;
* the robot's tool frame and the teacher's hand frame are different frames of
  different bodies. ``T_R^H`` turns the robot's orientations into the teacher frame by
  its rotation (:meth:`lpalfd.taskspace.pose.PoseSpace.transform`), and a constant
  *tool offset* ``R_c`` (:func:`placed_tool_offset`) relates the two frames, chosen so
  that the demonstrated orientations ask for the middle of those the robot babbled
  where the skill is drawn. So a robot orientation ``R_r`` is the teacher's hand
  ``turn @ R_r @ R_c``, and a demonstrated hand orientation ``R_d`` asks the robot's
  tool for ``turn^T @ R_d @ R_c^T``. Not in the paper (it names the
  pose, never pairs it); README "Where we deviate" 24.
* each babbled robot pose, so located, is reached by the teacher's pose IK
  (:meth:`lpalfd.kinematics.arm.Arm.ik_pose`) started at ``f_post^-1`` of the robot
  posture, as the position correspondences are (Section 4.2's biased IK).
"""

from __future__ import annotations

import warnings
from typing import Any

import numpy as np
from numpy.typing import ArrayLike, NDArray

from lpalfd._checks import as_float_array
from lpalfd.correspondence.generate import Correspondences
from lpalfd.correspondence.posture import PostureMapping
from lpalfd.exceptions import DataError, LpalfdWarning
from lpalfd.kinematics.arm import Arm
from lpalfd.taskspace.pose import PoseSpace
from lpalfd.taskspace.rotations import angle_between, nearest_rotations

__all__ = [
    "POSE_IK_WEIGHT",
    "POSE_TOL_RAD",
    "generate_pose_correspondences",
    "placed_tool_offset",
    "pose_teacher",
    "teacher_pose_path",
    "widen_mapping",
]

FloatArray = NDArray[np.float64]

#: The pose IK's weight (m/rad) of the orientation error against the position error.
POSE_IK_WEIGHT = 0.1
#: A correspondence is kept when the teacher reaches the located orientation within this
#: (rad; 0.1 deg) besides the position tolerance.
POSE_TOL_RAD = np.deg2rad(0.1)
#: The correspondences' pose IK stops a babbled pose whose weighted error (m) is still
#: above :data:`POSE_GIVE_UP_M` and fell by less than 1 % over the last 50 iterations:
#: a pose the teacher cannot take (its joints pressed against limits), which the
#: correspondences drop. Without it those rows ran all 200 iterations: 96-98 % of the
#: IK's row-iterations on the simulated Panda and xArm7 (N = 5,000 and 20,000: 59 % of
#: the babbled poses are out of the human arm's reach), the IK 30 % of the pose fit. On
#: those four babblings the kept pairs and their postures are bitwise the same with it
#: (checking every 5 to 40 iterations, or from 1-3 mm, lost 1 to 21 pairs that escape a
#: plateau of 50 to 150 iterations at a limit); the IK's CPU time fell 36-45 %.
POSE_GIVE_UP_EVERY = 50
POSE_GIVE_UP_PROGRESS = 0.01
POSE_GIVE_UP_M = 1e-2


def pose_teacher(teacher: Arm) -> Arm:
    """The teacher with every joint of its chain active (the human arm's 7).

    A teacher already moving every joint of its chain (or not a shipped arm) is returned
    as is. Its home is the shipped home extended by the other joints at 0 (the wrist
    straight): :func:`lpalfd.kinematics.registry.full_chain`.
    """
    from lpalfd.kinematics.registry import KNOWN_ARMS, full_chain

    key = teacher.name.lower()
    if key not in KNOWN_ARMS:
        return teacher
    full = full_chain(key)
    return teacher if full.n_joints == teacher.n_joints else full


def widen_mapping(mapping: PostureMapping, teacher: Arm, full: Arm) -> PostureMapping:
    """``f_post`` of the ``teacher``'s joints, as a mapping of the ``full`` teacher's.

    The joints ``full`` adds (the wrist) get zero columns: no robot joint follows them,
    and mapping a robot posture back holds them at ``full.home`` (``source_rest``).
    """
    if mapping.n_source != teacher.n_joints:
        raise DataError(
            f"the posture mapping has {mapping.n_source} teacher joints, the teacher "
            f"{teacher.name!r} {teacher.n_joints}"
        )
    cols = [list(full.joint_names).index(j) for j in teacher.joint_names]
    m = np.zeros((mapping.n_target + 1, full.n_joints + 1))
    m[:, cols] = mapping.matrix[:, :-1]
    m[:, -1] = mapping.matrix[:, -1]
    rest = np.asarray(full.home if full.home is not None else np.zeros(full.n_joints), float)
    return PostureMapping(m, name=mapping.name, source_rest=rest)


def placed_tool_offset(
    turn: ArrayLike,
    robot_x: ArrayLike,
    robot_rotations: ArrayLike,
    demo_x: ArrayLike,
    demo_rotations: ArrayLike,
    *,
    k: int = 20,
) -> FloatArray:
    """``R_c`` that puts the demonstrated orientations where the robot babbled (3, 3).

    The orientation's counterpart of the skill's placement: at each demonstration sample
    (its point ``demo_x`` already in the robot frame), the ``k`` babbled samples nearest
    to it say which tool orientations the robot takes there; ``R_c`` is the rotation
    mean (chordal) of ``(turn @ R_robot)^T @ R_demo`` over all of them, so the
    demonstration's orientations ask for the middle of the babbled ones where it is
    drawn. The home postures' relation (``R_c`` making the robot's tool at its home the
    teacher's hand at its home) put 56 of 200 samples of a
    55-degree turn within a Panda's +-0.6 rad babbling, because the arms reach the skill's
    place with different postures than their homes (``T_R^H``'s residual is 66 % of the
    babbling's spread on the 4-joint Panda).
    """
    from scipy.spatial import cKDTree

    t = as_float_array(turn, "turn", ndim=2)
    xr = as_float_array(robot_x, "robot_x", ndim=2, n_cols=3)
    rr = as_float_array(robot_rotations, "robot_rotations", ndim=3)
    xd = as_float_array(demo_x, "demo_x", ndim=2, n_cols=3)
    rd = as_float_array(demo_rotations, "demo_rotations", ndim=3)
    kk = int(min(k, xr.shape[0]))
    _, idx = cKDTree(xr).query(xd, k=kk)
    idx = np.asarray(idx).reshape(xd.shape[0], kk)
    tr = t @ rr  # (N, 3, 3) robot orientations turned into the teacher frame
    acc = np.einsum("ikba,ibc->ac", tr[idx], rd)  # sum over samples and neighbours
    return nearest_rotations(acc)


def teacher_pose_path(
    teacher: Arm,
    points: ArrayLike,
    rotations: ArrayLike,
    q_start: ArrayLike,
    *,
    tol: float = 1e-6,
    tol_rad: float = POSE_TOL_RAD,
    weight: float = POSE_IK_WEIGHT,
    give_up: bool = False,
) -> tuple[FloatArray, NDArray[np.bool_], FloatArray, FloatArray]:
    """The teacher's postures reaching poses, each from its own start ``q_start``.

    Returns ``(q, reached, position_error_m, angle_error_rad)``: ``reached`` where the
    position is within ``tol`` and the orientation within ``tol_rad``. ``give_up``: poses
    that stall far from their target are stopped early (:data:`POSE_GIVE_UP_M`), for a
    caller that drops the poses not reached (their ``q`` is then not the best found).
    """
    p = as_float_array(points, "points", ndim=2, n_cols=3)
    r = as_float_array(rotations, "rotations", ndim=3)
    stall = (
        {"check_every": POSE_GIVE_UP_EVERY, "min_progress": POSE_GIVE_UP_PROGRESS,
         "stall_above": POSE_GIVE_UP_M}
        if give_up
        else {}
    )  # fmt: skip
    res = teacher.ik_pose(p, r, q_start, weight=weight, tol=tol * 1e-2, max_iter=200, **stall)
    pos, rot = teacher.fk_pose(res.q)
    dp = np.linalg.norm(pos - p, axis=1)
    da = angle_between(rot, r)
    return res.q, (dp <= tol) & (da <= tol_rad), dp, da


def generate_pose_correspondences(
    teacher: Arm,
    robot_q: ArrayLike,
    robot_x: ArrayLike,
    robot_rotations: ArrayLike,
    mapping: PostureMapping,
    to_teacher: Any,
    offset: ArrayLike,
    *,
    space: PoseSpace | None = None,
    tol: float = 1e-5,
    tol_rad: float = POSE_TOL_RAD,
    min_kept_fraction: float = 0.5,
) -> Correspondences:
    """Pose correspondences: ``[teacher joints, teacher pose]`` <-> ``[robot joints, robot pose]``.

    Parameters
    ----------
    teacher : Arm
        The teacher with its wrist (:func:`pose_teacher`).
    robot_q, robot_x, robot_rotations : (N, n_r), (N, 3), (N, 3, 3)
        The babbling: postures, measured tool points and tool orientations (robot frame).
    mapping : PostureMapping
        ``f_post`` on the teacher's joints (:func:`widen_mapping`).
    to_teacher : (4, 4) array or AffineTransform
        ``(T_R^H)^-1``: robot frame -> teacher frame.
    offset : (3, 3)
        The tool offset ``R_c`` (:func:`placed_tool_offset`).
    space : PoseSpace
        The features of the pose samples (default ``PoseSpace()``, rotation matrices).
    tol, tol_rad
        A pair is kept when the teacher's pose IK reaches the located point within
        ``tol`` (m) and its orientation within ``tol_rad``.
    """
    sp = space or PoseSpace()
    q = as_float_array(robot_q, "robot_q", ndim=2, n_cols=mapping.n_target)
    x = as_float_array(robot_x, "robot_x", ndim=2, n_cols=3)
    r = as_float_array(robot_rotations, "robot_rotations", ndim=3)
    if not (q.shape[0] == x.shape[0] == r.shape[0]):
        raise DataError(
            f"robot_q, robot_x and robot_rotations have {q.shape[0]}, {x.shape[0]} and "
            f"{r.shape[0]} rows"
        )
    if mapping.n_source != teacher.n_joints:
        raise DataError(
            f"the posture mapping expects {mapping.n_source} teacher joints, the teacher "
            f"{teacher.name!r} has {teacher.n_joints}"
        )
    rc = as_float_array(offset, "offset", ndim=2)
    # located in the teacher frame as any pose sample is, the tool offset on the right
    p_s, r_s = sp.to_frames(sp.transform(to_teacher, sp.from_frames(x, r @ rc)))
    q_init = teacher.clip(mapping.inverse(q))
    q_t, kept, dp, da = teacher_pose_path(
        teacher, p_s, r_s, q_init, tol=tol, tol_rad=tol_rad, give_up=True
    )
    if kept.size and kept.mean() < min_kept_fraction:
        warnings.warn(
            f"only {int(kept.sum())} of {kept.size} babbled poses could be reached by the "
            f"teacher {teacher.name!r} (position within {tol * 1000:g} mm, orientation "
            f"within {np.rad2deg(tol_rad):g} deg): check the workspace alignment, the "
            "posture mapping and the home postures",
            LpalfdWarning,
            stacklevel=2,
        )
    qk = q_t[kept]
    # the teacher's side from its own FK: the source domain is kinematically exact
    pos, rot = teacher.fk_pose(qk) if kept.any() else (None, None)
    source = (
        sp.join(qk, sp.from_frames(pos, rot))
        if kept.any()
        else np.empty((0, sp.width(teacher.n_joints)))
    )
    target = sp.join(q[kept], sp.from_frames(x[kept], r[kept]))
    return Correspondences(
        source=source,
        target=target,
        n_dropped=int((~kept).sum()),
        kept=kept,
        ik_residual=np.hypot(dp, POSE_IK_WEIGHT * da),
    )
