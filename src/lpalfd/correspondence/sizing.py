"""The skill's size and place on the robot: a demonstration the robot can reach.

The workspace alignment ``T_R^H`` (:mod:`lpalfd.correspondence.workspace`) gives the
demonstration the arms' relative size (``T_aux``'s scale: a UR5 is ~1.7x a person's
arm) and puts its centre on the babbling's. A person's motion uses a large part of the
person's reach (a wave, an arm swing); at 1.7x, 9-37 % of a real clip then lay beyond
what a UR5's babbling covered, and the robot missed by centimetres there (issue 23).

Deviation from the paper (README "Where we deviate" 14; the paper places letters by
hand inside both workspaces):
``size="fit"`` (the users' default) keeps the arms' relative size when the babbled region
holds the demonstration, and otherwise shrinks the skill about its centre, by the least
factor of :data:`SHRINK_STEPS` (at most 2x) that brings every demonstration sample inside the babbled
region (the one policy of :func:`lpalfd.transfer.chain.check_coverage`: within
``max(tol, 3 x spacing)`` of a babbled sample). Shrinking the skill in the robot frame is
enlarging the robot's babbled cloud in the teacher frame about the demonstrations'
centre, so the correspondences of the LPA (the cloud's points and their teacher IK
solutions) then surround the demonstration instead of lying inside it. What is inside
the babbled region is near where the robot was; at the region's edge that is not yet
within reach (a walk on the Panda: every sample inside, 29 % of them missed by more than
1 mm), so with a reach check (``reach``: IK on the forward model learned from the
babbling, :meth:`lpalfd.kinematics.learned.BabbledArm.reachable`) ``"fit"`` shrinks
until every sample is within reach too, once 99 % are inside. ``recording``: "inside"
in the gap between a recording's passes, not one time step (not used by ``fit`` yet:
see :func:`lpalfd.transfer.chain.align_and_correspond`). ``size="arms"`` is the paper's
size (``T_aux``'s), ``"human"`` the demonstration's metric size, a number a given scale
(robot metres per teacher metre); ``centre`` puts the demonstrations' centre at a point
of the robot frame. Where no shrink brings the skill within reach, ``"fit"`` also moves
it (:func:`choose_placement`).
"""

from __future__ import annotations

from collections.abc import Callable, Sequence
from dataclasses import dataclass
from typing import Any

import numpy as np
from numpy.typing import ArrayLike, NDArray
from scipy.spatial import cKDTree

from lpalfd._checks import as_float_array, as_points
from lpalfd.alignment.rough import AffineTransform
from lpalfd.correspondence.coverage import (
    PLAN_ADVICE,
    babbling_spacing,
    distance_to_babbling,
    outside_limit,
)
from lpalfd.exceptions import ConfigError

__all__ = [
    "REACH_SAMPLES",
    "SIZES",
    "Reach",
    "SkillSize",
    "check_centre",
    "check_rotation",
    "check_size",
    "choose_placement",
    "choose_size",
    "inside_fraction",
    "reach_subsample",
    "resize_alignment",
    "rotation_about",
]

#: The named sizes (or a number > 0: robot metres per teacher metre).
SIZES: tuple[str, ...] = ("fit", "arms", "human")

#: The shrink factors ``size="fit"`` tries, from none to half the arms' relative size.
#: Not further: shrinking the skill enlarges the robot's cloud in the teacher frame by
#: the inverse, and beyond 2x most of it leaves the teacher's reach, so the teacher IK
#: finds no correspondences there (a demonstration 0.5 m off the babbling, shrunk 4x,
#: kept 262 of 600 babbled samples); what is still outside is reported as before.
SHRINK_STEPS = tuple(float(v) for v in np.geomspace(1.0, 0.5, 15))


@dataclass(frozen=True)
class SkillSize:
    """The size chosen for a skill and why.

    Attributes
    ----------
    mode : str
        ``"fit"``, ``"arms"``, ``"human"`` or ``"scale"``.
    factor : float
        The skill's size relative to the arms' relative size (1: ``T_aux``'s scale).
    scale_before, scale_after : float
        ``T_R^H``'s scale (robot metres per teacher metre) before and after.
    inside_before, inside_after : float
        Fraction of the demonstration samples inside the babbled region.
    centre : numpy.ndarray or None
        The robot-frame point the demonstrations' centre was put at, if asked.
    """

    mode: str
    factor: float
    scale_before: float
    scale_after: float
    inside_before: float
    inside_after: float
    centre: NDArray[np.float64] | None = None
    #: share of the demonstration samples (a subsample) within the robot's reach as the
    #: babbling shows it (IK on the learned forward model), at full size and as placed
    reach_before: float | None = None
    reach_after: float | None = None
    #: the rotation (degrees, robot frame's x, y, z) given to the skill about its centre
    rotation: list[float] | None = None
    #: how far (m, robot frame x, y, z) ``"fit"`` moved the skill's centre from where
    #: ``T_R^H`` put it, so that more of it is inside the babbled region and within
    #: reach (:func:`choose_placement`)
    moved: list[float] | None = None

    def message(self) -> str:
        """One line for ``lpalfd fit``."""
        reach = "" if self.reach_after is None else f", {self.reach_after:.0%} within reach"
        line = (
            f"skill size: {self.factor:.2f} x the arms' relative size (T_R^H scale "
            f"{self.scale_after:.3f}, {self.mode!r}); {self.inside_after:.0%} of the "
            f"demonstration samples inside the babbled region{reach}"
        )
        if self.rotation is not None:
            line += f"; turned {[round(v, 1) for v in self.rotation]} deg about its centre"
        if self.moved is not None:
            mm = [round(1000 * v) for v in self.moved]
            line += (
                f"; moved {1000 * float(np.linalg.norm(self.moved)):.0f} mm ({mm} mm in x, "
                "y, z) from where T_R^H put it: there, at this size and smaller ones, part "
                "of it lay outside the babbled region or beyond the reach the babbling shows"
            )
        if self.mode == "fit" and self.factor < 1.0:
            at_full = f"{self.inside_before:.0%}" + (
                "" if self.reach_before is None else f" inside, {self.reach_before:.0%} in reach"
            )
            line += (
                f" ({at_full} at the full size: shrunk to fit what the robot "
                f"babbled; to teach it at full size, babble where it needs: {PLAN_ADVICE}, "
                "then fit on every round)"
            )
        elif self.mode == "fit" and (
            self.inside_after < 0.999 or (self.reach_after is not None and self.reach_after < 0.999)
        ):
            # "fit" kept the full size: shrinking about the skill's centre brought no more
            # of it within reach (the centre itself is at the edge of the babbled region)
            line += (
                " (shrinking it brings no more within reach: its centre is at the edge of "
                f"the babbled region; babble around the demonstrations ({PLAN_ADVICE}), or "
                "move it: [placement] centre = [x, y, z])"
            )
        elif self.inside_after < 0.999 or (
            self.reach_after is not None and self.reach_after < 0.999
        ):
            line += (
                f" (the rest is extrapolated: babble around the demonstrations ({PLAN_ADVICE}), "
                'or [placement] size = "fit")'
            )
        return line

    @classmethod
    def from_dict(cls, d: dict[str, Any]) -> SkillSize:
        """Inverse of :meth:`to_dict`."""
        centre = d.get("centre")
        return cls(**(d | {"centre": None if centre is None else np.asarray(centre, float)}))

    def to_dict(self) -> dict[str, Any]:
        """JSON form (the model's summary)."""
        return {
            "mode": self.mode,
            "factor": self.factor,
            "scale_before": self.scale_before,
            "scale_after": self.scale_after,
            "inside_before": self.inside_before,
            "inside_after": self.inside_after,
            "centre": None if self.centre is None else self.centre.tolist(),
            "reach_before": self.reach_before,
            "reach_after": self.reach_after,
            "rotation": self.rotation,
            "moved": self.moved,
        }


def check_size(value: Any, where: str = "size") -> str | float:
    """A skill size setting, checked: one of :data:`SIZES` or a number > 0."""
    if isinstance(value, str) and value in SIZES:
        return value
    if (
        not isinstance(value, bool)
        and isinstance(value, int | float | np.integer | np.floating)
        and np.isfinite(value)
        and value > 0
    ):
        return float(value)
    raise ConfigError(f"{where} must be one of {SIZES} or a number > 0, got {value!r}")


def check_centre(value: Any, where: str = "centre") -> list[float]:
    """A skill centre setting, checked: 3 finite numbers (robot frame, m)."""
    c = np.asarray(value, dtype=object).ravel() if isinstance(value, list | tuple) else None
    if (
        c is None
        or c.size != 3
        or not all(
            not isinstance(v, bool) and isinstance(v, int | float) and np.isfinite(v) for v in c
        )
    ):
        raise ConfigError(
            f"{where} must be 3 finite numbers (x, y, z in the robot frame, m), got {value!r}"
        )
    return [float(v) for v in c]


def check_rotation(value: Any, where: str = "rotation") -> list[float]:
    """A skill rotation setting, checked: 3 finite angles (degrees, about the robot
    frame's x, y, z in turn, :func:`rotation_about`), each within +-360."""
    c = list(value) if isinstance(value, list | tuple) else None
    if (
        c is None
        or len(c) != 3
        or not all(
            not isinstance(v, bool)
            and isinstance(v, int | float)
            and np.isfinite(v)
            and abs(v) <= 360
            for v in c
        )
    ):
        raise ConfigError(
            f"{where} must be 3 angles in degrees (about the robot frame's x, y, z; each "
            f"within +-360), got {value!r}"
        )
    return [float(v) for v in c]


def rotation_about(centre: ArrayLike, degrees: Sequence[float]) -> AffineTransform:
    """The rotation by ``degrees`` (extrinsic x, y, z: about the robot frame's axes, in
    that order) about the point ``centre`` (robot frame)."""
    from scipy.spatial.transform import Rotation

    c = as_float_array(centre, "centre", ndim=1, n_cols=3)
    r = Rotation.from_euler("xyz", list(degrees), degrees=True).as_matrix()
    return AffineTransform.from_parts(r, c - r @ c)


def inside_fraction(
    points: ArrayLike, babbled: ArrayLike, tol: float, *, recording: bool = False
) -> tuple[float, NDArray[np.bool_]]:
    """Fraction of ``points`` inside the babbled region, and which (the coverage policy;
    ``recording``: the babbling is a continuous recording, :func:`~lpalfd.correspondence.
    coverage.babbling_spacing`)."""
    p = as_points(points, "points")
    b = as_points(babbled, "babbled", min_rows=2)
    inside = distance_to_babbling(p, b) <= outside_limit(b, tol, recording=recording)
    return float(inside.mean()), inside


def _scaling_about(centre: NDArray[np.float64], factor: float) -> AffineTransform:
    return AffineTransform.from_parts(factor * np.eye(3), centre - factor * centre)


def choose_size(
    demo_points: ArrayLike,
    babbled_teacher: ArrayLike,
    robot_to_teacher: AffineTransform,
    *,
    size: str | float = "fit",
    tol: float,
    reach: Reach | None = None,
    recording: bool = False,
) -> float:
    """The factor (relative to the arms' size) a skill gets; see the module docstring.

    Parameters
    ----------
    demo_points : array_like (M, 3)
        Every demonstration sample, teacher frame.
    babbled_teacher : array_like (N, 3)
        The babbled end-effector positions located in the teacher frame.
    robot_to_teacher : AffineTransform
        ``(T_R^H)^-1`` as fitted (for its scale).
    size : {"fit", "arms", "human"} or float
    tol : float
        The coverage tolerance (m, teacher frame).
    reach : callable, optional
        ``reach(points)``: which teacher-frame points ``(M, 3)`` (placed by
        ``robot_to_teacher``'s inverse) the robot can reach, as its babbling shows. With
        it, ``"fit"`` also shrinks until every sample (of an even subsample) is within
        reach: inside the babbled region is not yet reachable at the region's edge (a
        walk on the Panda: 100 % inside, 29 % of the samples missed by more than 1 mm).
    recording : bool
        The babbling is a continuous recording: the region's unit is the gap between the
        recording's passes, not one time step (:func:`~lpalfd.correspondence.coverage.
        babbling_spacing`); in one 10 ms step a 100 Hz walk's region ends a few
        millimetres from each pass.
    """
    return choose_placement(
        demo_points, babbled_teacher, robot_to_teacher, size=size, tol=tol,
        reach=None if reach is None else (lambda p: (np.asarray(reach(p), bool), None)),
        recording=recording, move=False,
    )[0]  # fmt: skip


def choose_placement(
    demo_points: ArrayLike,
    babbled_teacher: ArrayLike,
    robot_to_teacher: AffineTransform,
    *,
    size: str | float = "fit",
    tol: float,
    reach: ReachMiss | None = None,
    recording: bool = False,
    move: bool = True,
) -> tuple[float, NDArray[np.float64]]:
    """:func:`choose_size`, and for ``"fit"`` the skill moved where a shrink alone
    leaves part of it beyond reach: ``(factor, shift)``, the shift (teacher frame, at
    the babbled cloud's scale) added to the shrunk demonstrations.

    ``reach(points) -> (reached, miss)``: :func:`choose_size`'s ``reach`` and, per point,
    the vector from it to the nearest point the robot reaches (teacher frame; None: no
    move is tried). Deviation from the paper (README "Where we deviate" 14): where
    some samples lie beyond reach or outside the babbled region, the skill is moved by
    the mean of their misses (the vector to the nearest point reached; outside the
    region, to the nearest babbled sample), a few times (:data:`MOVE_STEPS`), kept
    while more samples count (inside and within reach; with nearly every sample inside,
    :data:`REACH_INSIDE_SHARE`, within reach); the largest size that comes entirely
    within reach so wins, shrinking only when no move helps. The move is needed where
    the reach is not a ball about the babbling's centre: a dance on a 4-joint xArm7
    after a planned round was at best 97 % within reach at any size about its centre
    (0.82x; the rest at the joints' limits), and entirely within reach at 0.74x moved by
    115 mm. The caller undoes a move that costs the teacher its correspondences
    (:func:`lpalfd.transfer.chain.align_and_correspond`, :data:`TEACHER_KEEP`).

    ``move=False``: sizes only (no move is tried).
    """
    size = check_size(size)
    scale = 1.0 / robot_to_teacher.scale()  # T_R^H's: robot metres per teacher metre
    zero = np.zeros(3)
    if size == "arms":
        return 1.0, zero
    if size == "human":
        return 1.0 / scale, zero
    if not isinstance(size, str):
        return float(size) / scale, zero
    demos = as_points(demo_points, "demo_points")
    b = as_points(babbled_teacher, "babbled_teacher", min_rows=2)
    centre = demos.mean(axis=0)
    spacing = babbling_spacing(b, recording=recording)
    tree = cKDTree(b)
    sub = reach_subsample(demos.shape[0])
    best = (-1.0, 1.0, zero)
    for factor in SHRINK_STEPS:
        # the babbled cloud enlarged by 1/factor about the centre (the skill shrunk by
        # factor on the robot), its spacing and the tolerance alike; measured at the
        # cloud's own scale: the demonstrations shrunk by factor, the limit max(factor *
        # tol, 3 x spacing) (one tree for every factor)
        placed = centre + factor * (demos - centre)
        limit = max(factor * float(tol), 3.0 * spacing)

        def judge(shift: NDArray[np.float64], placed=placed, limit=limit) -> tuple[Any, Any]:
            """Which samples count at this shift, and the move that would bring the
            others in (None without misses)."""
            d_b, i_b = tree.query(placed + shift)
            ins = d_b <= limit
            if reach is None:
                return ins, None
            gate = ins.mean() >= REACH_INSIDE_SHARE
            if gate:
                # within reach decides; a sample or two just beyond the region's limit
                # that the babbling still reaches do not shrink the skill (a planned
                # round left 1 of 150 samples 2 cm off the region: a 0.71x skill)
                r_ok, miss = reach(placed[sub] + shift)
                ok = np.asarray(r_ok, bool)
            else:
                # partly outside: a sample counts where it is inside AND within reach
                # (inside alone ranked a 0.5x skill 99 % inside, 76 % within reach,
                # above a 0.67x one 95 % inside, 85 % within reach: a dance on the UR5);
                # reach is asked only where inside does not already fail the sample
                ok = ins[sub].copy()
                miss = np.zeros((sub.size, 3))
                if ok.any():
                    r_ok, m = reach((placed[sub] + shift)[ok])
                    if m is not None:
                        miss[ok] = np.asarray(m, float)
                    else:
                        miss = None
                    ok[ok] = np.asarray(r_ok, bool)
            if miss is None or not move or ok.all():
                return ok, None
            vec = np.asarray(miss, float).copy()
            outside = ~ins[sub]
            # outside the region: towards the babbled sample nearest to it
            vec[outside] = b[i_b[sub][outside]] - (placed[sub] + shift)[outside]
            return ok, vec[~ok]

        shift = zero
        ok, moves = judge(shift)
        for _ in range(MOVE_STEPS):
            if moves is None:
                break
            # the mean of the misses, or as far as the largest one along it (the mean
            # alone creeps: each step brings in the nearest samples only), a quarter
            # beyond (a step of the misses' length leaves them on the reach's edge)
            mean = MOVE_OVERSHOOT * moves.mean(axis=0)
            norm = float(np.linalg.norm(mean))
            steps = [mean] if norm == 0 else [
                mean * float(np.linalg.norm(moves, axis=1).max()) / norm, mean
            ]  # fmt: skip
            for step in steps:
                ok_t, moves_t = judge(shift + step)
                if ok_t.mean() > ok.mean():
                    shift, ok, moves = shift + step, ok_t, moves_t
                    break
            else:
                break
        frac = float(np.mean(ok))
        if frac > best[0] + 1e-12:
            best = (frac, factor, shift)
        if frac >= 1.0:
            return factor, shift
    return best[1], best[2]


#: With a reach check, the share of samples that must be inside the babbled region before
#: the reach check decides (the rest must be within reach too).
REACH_INSIDE_SHARE = 0.99

#: ``reach(points) -> bool array``: which points the robot reaches (see choose_size).
Reach = Callable[[NDArray[np.float64]], NDArray[np.bool_]]
#: ``reach(points) -> (bool array, miss or None)``: which points the robot reaches and
#: the vector from each to the nearest point it reaches (see choose_placement).
ReachMiss = Callable[[NDArray[np.float64]], tuple[NDArray[np.bool_], NDArray[np.float64] | None]]

#: How many times :func:`choose_placement` moves a skill towards its misses at one size.
MOVE_STEPS = 4
#: Each move goes this much farther than the misses it answers.
MOVE_OVERSHOOT = 1.25
#: A move is kept only where the teacher IK still reaches this share of the babbled
#: samples it reaches without it (:func:`lpalfd.transfer.chain.align_and_correspond`).
TEACHER_KEEP = 0.8


#: Demonstration samples the reach check solves IK for (evenly spaced in time).
REACH_SAMPLES = 400


def reach_subsample(n: int) -> NDArray[np.intp]:
    """The samples of ``n`` the reach check looks at (all of them up to REACH_SAMPLES)."""
    return np.unique(np.linspace(0, n - 1, min(n, REACH_SAMPLES)).round().astype(np.intp))


def resize_alignment(
    teacher_to_robot: AffineTransform,
    demo_points: ArrayLike,
    factor: float,
    centre: Sequence[float] | ArrayLike | None = None,
) -> AffineTransform:
    """``T_R^H`` with the skill scaled by ``factor`` about the demonstrations' centre, and
    that centre moved to ``centre`` (robot frame) if given."""
    demos = as_points(demo_points, "demo_points")
    c_teacher = demos.mean(axis=0)
    c_robot = teacher_to_robot(c_teacher[None])[0]
    out = _scaling_about(c_robot, float(factor)).compose(teacher_to_robot)
    if centre is not None:
        target = as_float_array(centre, "centre", ndim=1, n_cols=3)
        out = AffineTransform.from_parts(np.eye(3), target - c_robot).compose(out)
    return out
