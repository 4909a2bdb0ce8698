"""Workspace alignment ``T_R^H`` between the teacher's and the robot's task spaces (Fig. 9).

1. The babbled robot postures are mapped into the teacher's joint space with the
   inverse posture mapping and put through the teacher's forward kinematics, giving
   auxiliary points ``x_aux`` in the teacher frame, paired with the robot points.
2. ``T_aux``: least-squares map robot points -> ``x_aux`` (pairs are known): a
   similarity by default (``transform="similarity"``), see "Which T_aux" below.
3. ``T_aux^H``: the rough alignment (Eqs. 1-2) of ``x_aux`` onto the demonstrations
   (no pairs: Gaussians matched by KL).
4. robot -> teacher is ``T_aux^H ∘ T_aux``; ``T_R^H`` (teacher -> robot) is its inverse.

Which rough alignment: the paper uses the general solution of Eq. (2) (translation,
rotation and scaling). It makes the demonstrations' Gaussian match that of the babbled
points, so the letter drawn by the robot takes the size and orientation of the
*babbling cloud*: on our set-ups it scaled letters by a further 1.5x and rotated them
by about 48 degrees, and the robot then drew larger, turned letters (mapping errors 2-3x
larger). Since ``T_aux`` already relates the two frames through the posture mapping,
we default to the translation-only variant the paper mentions before Eq. (2) (README
"Where we deviate" 3; the reproduction's paper protocol keeps it too)
(``mode="translation"``): the demonstrations keep their orientation and are scaled by
``T_aux`` alone (the robot's size relative to the teacher). ``mode="full"`` is the
paper's variant.

Which ``T_aux``: the paper fits a general affine map (``transform="affine"``, the paper's
variant, kept). A general affine map stretches the robot's workspace unequally along
different axes, and ``T_R^H`` (its inverse, composed with the rough alignment) then
places a *distorted* copy of the demonstration in the robot's workspace: on arms that are
built unlike the human (a UR5, a Jaco2), its singular values differ by up to 1.8x and a
flat letter tilts into depth, so the robot draws a different shape. The paper's goal is
to keep "the shape and size of the letters, rather than mimicking the posture".
Deviation (README "Where we deviate" 4): we default to a similarity (rotation, one
scale, translation; Umeyama's closed form, :func:`lpalfd.alignment.rough.fit_similarity`),
so the demonstration's
shape is kept and only its size follows the relative size of the arms (the ratio of the
two clouds' spreads, ``scale="spread"``, rather than the least-squares scale, which
shrinks with the fit's quality);
``transform="rigid"`` also keeps its metric size (scale 1). The summary reports the
rotation, scale(s), anisotropy and fit residual, and a warning says when the chosen form
fits the babbling badly: 1.5x the affine fit's residual (the form does not suit), or a
relative residual above ``max_relative_residual`` (usually a poor posture mapping, see
:mod:`lpalfd.correspondence.auto_mapping`).

Following footnote 3 of the paper, ``T_R^H`` maps teacher-frame points into the robot
frame and its inverse maps robot points into the teacher frame.
"""

from __future__ import annotations

import warnings
from typing import TYPE_CHECKING, Any, Literal

import numpy as np
from numpy.typing import ArrayLike, NDArray

from lpalfd._checks import as_float_array
from lpalfd.alignment.rough import (
    AffineTransform,
    RoughAlignment,
    RoughMode,
    fit_affine,
    fit_similarity,
)
from lpalfd.exceptions import ConfigError, DataError, LpalfdError, LpalfdWarning
from lpalfd.taskspace import POSITION, TaskSpace

if TYPE_CHECKING:
    from lpalfd.correspondence.posture import PostureMapping
    from lpalfd.kinematics.arm import Arm

AuxTransform = Literal["similarity", "rigid", "affine"]
AUX_TRANSFORMS: tuple[str, ...] = ("similarity", "rigid", "affine")
AuxScale = Literal["spread", "lsq"]
AUX_SCALES: tuple[str, ...] = ("spread", "lsq")

#: Above this RMS residual of ``T_aux``, relative to the RMS spread of the auxiliary
#: points, the fit is poor whatever its form (a swapped pair of joints gives 0.45-0.8; the
#: Meka and PR2 with their matrices 0.05 and 0.16, but public arms built unlike the human
#: 0.45-0.8 with their best mappings too, so this warns, it does not decide).
DEFAULT_MAX_RELATIVE_RESIDUAL = 0.5

#: The chosen form "fits badly" when its residual exceeds the affine fit's by this factor.
FORM_RESIDUAL_FACTOR = 1.5


def fit_aux(
    source: ArrayLike,
    target: ArrayLike,
    transform: AuxTransform = "similarity",
    scale: AuxScale = "spread",
) -> AffineTransform:
    """``T_aux`` of the chosen form: ``"similarity"``, ``"rigid"`` or ``"affine"`` (paper).

    ``scale`` (similarity only): ``"spread"`` (default) the ratio of the clouds' sizes,
    ``"lsq"`` the least-squares scale (see :func:`lpalfd.alignment.rough.fit_similarity`).
    """
    if transform == "affine":
        return fit_affine(source, target)
    if transform == "similarity":
        if scale not in AUX_SCALES:
            raise ConfigError(f"scale must be one of {AUX_SCALES}, got {scale!r}")
        return fit_similarity(source, target, scale=scale)
    if transform == "rigid":
        return fit_similarity(source, target, with_scale=False)
    raise ConfigError(f"transform must be one of {AUX_TRANSFORMS}, got {transform!r}")


class WorkspaceAlignment:
    """Learn ``T_R^H`` from babbling data, a posture mapping and the demonstrations.

    Parameters
    ----------
    teacher : Arm
        The teacher's arm model (the human model, or a robot teacher with known model).
    mapping : PostureMapping
        Teacher -> robot posture mapping.
    mode : {"translation", "rotation", "full"}
        Rough-alignment variant (see :class:`lpalfd.alignment.rough.RoughAlignment`);
        ``"full"`` is the paper's Eq. (2), ``"translation"`` (default) the variant that
        keeps the demonstrations' size and orientation (see the module docstring).
    transform : {"similarity", "rigid", "affine"}
        Form of ``T_aux``: ``"similarity"`` (default: rotation, one scale, translation;
        the demonstration's shape is kept), ``"rigid"`` (scale 1: its size is kept too)
        or ``"affine"`` (the paper's general affine fit; it may distort the shape).
    scale : {"spread", "lsq"}
        Scale of the similarity ``T_aux``: ``"spread"`` (default) the ratio of the RMS
        spreads of the robot's points and the auxiliary points; ``"lsq"`` the
        least-squares scale, which shrinks with the fit's quality (regression dilution)
        and so enlarged the letters of arms built unlike the human 1.3-1.8x more (Panda,
        xArm7: rollout errors 11 -> 6 mm and 84 -> 16 mm with ``"spread"``).
    max_relative_residual : float
        Warn (:class:`~lpalfd.exceptions.LpalfdWarning`) when the RMS residual of
        ``T_aux`` exceeds this fraction of the auxiliary points' RMS spread.

    Attributes
    ----------
    aux_ : AffineTransform
        ``T_aux``: robot points -> auxiliary teacher-frame points.
    rough_ : RoughAlignment
        ``T_aux^H``: auxiliary points -> demonstrations.
    robot_to_teacher_ : AffineTransform
        ``(T_R^H)^-1``.
    teacher_to_robot_ : AffineTransform
        ``T_R^H``.
    aux_residual_ : float
        RMS residual (m) of the auxiliary fit, a measure of how differently the two arms
        are built.
    aux_relative_residual_ : float
        ``aux_residual_`` divided by the RMS spread of the auxiliary points (0: perfect).
    aux_affine_residual_ : float
        RMS residual (m) the general affine fit would have (for comparison).
    """

    #: The samples ``T_R^H`` acts on (issue 27: one task-space type).
    task_space: TaskSpace = POSITION

    def __init__(
        self,
        teacher: Arm,
        mapping: PostureMapping,
        mode: RoughMode = "translation",
        transform: AuxTransform = "similarity",
        max_relative_residual: float = DEFAULT_MAX_RELATIVE_RESIDUAL,
        scale: AuxScale = "spread",
    ) -> None:
        if transform not in AUX_TRANSFORMS:
            raise ConfigError(f"transform must be one of {AUX_TRANSFORMS}, got {transform!r}")
        if scale not in AUX_SCALES:
            raise ConfigError(f"scale must be one of {AUX_SCALES}, got {scale!r}")
        self.scale = scale
        self.teacher = teacher
        self.mapping = mapping
        self.mode = mode
        self.transform = transform
        self.max_relative_residual = float(max_relative_residual)

    def fit(self, robot_q: ArrayLike, robot_x: ArrayLike, demos_x: ArrayLike) -> WorkspaceAlignment:
        """Fit from robot babbling ``(q, x)`` and the demonstrations' task-space points.

        Parameters
        ----------
        robot_q : array_like of shape (N, n_robot_joints)
        robot_x : array_like of shape (N, 3)
        demos_x : array_like of shape (T, 3)
            All demonstration points in the teacher frame, stacked.
        """
        q = as_float_array(robot_q, "robot_q", ndim=2, n_cols=self.mapping.n_target, min_rows=4)
        x = self.task_space.points(robot_x, "robot_x", min_rows=4)
        if x.shape[0] != q.shape[0]:
            raise DataError(f"robot_q has {q.shape[0]} rows but robot_x has {x.shape[0]}")
        demos = self.task_space.points(demos_x, "demos_x", min_rows=4)
        q_teacher = self.teacher.clip(self.mapping.inverse(q))
        x_aux = self.teacher.fk(q_teacher)
        self.aux_ = fit_aux(x, x_aux, self.transform, self.scale)
        self.aux_residual_ = _rms(self.aux_(x) - x_aux)
        spread = _rms(x_aux - x_aux.mean(axis=0))
        self.aux_relative_residual_ = self.aux_residual_ / max(spread, 1e-300)
        self.aux_affine_residual_ = (
            self.aux_residual_
            if self.transform == "affine"
            else _rms(fit_affine(x, x_aux)(x) - x_aux)
        )
        form_bad = (
            self.transform != "affine"
            and self.aux_relative_residual_ > 0.1
            and self.aux_residual_ > FORM_RESIDUAL_FACTOR * self.aux_affine_residual_
        )
        if form_bad:
            warnings.warn(
                f"the {self.transform} workspace fit T_aux leaves an RMS residual of "
                f"{self.aux_residual_ * 1000:.1f} mm, {self.aux_residual_ / self.aux_affine_residual_:.1f}"
                f"x the affine fit's ({self.aux_affine_residual_ * 1000:.1f} mm): "
                + (
                    "the arms differ in size; transform='similarity' scales the skill to the robot"
                    if self.transform == "rigid"
                    else "the arms differ in proportions along some axis; transform='affine' "
                    "follows the babbling more closely but distorts the skill's shape"
                ),
                LpalfdWarning,
                stacklevel=2,
            )
        elif self.aux_relative_residual_ > self.max_relative_residual:
            warnings.warn(
                f"the {self.transform} workspace fit T_aux leaves an RMS residual of "
                f"{self.aux_residual_ * 1000:.1f} mm ({self.aux_relative_residual_:.0%} of the "
                f"babbling's spread; affine fit: {self.aux_affine_residual_ * 1000:.1f} mm): "
                "the arms' workspaces differ in shape, or the posture mapping does not suit "
                "them (a hand-written one: compare it with `lpalfd suggest-mapping`, or set "
                "[posture_mapping] auto = true)",
                LpalfdWarning,
                stacklevel=2,
            )
        self.rough_ = RoughAlignment(mode=self.mode).fit(x_aux, demos)
        self.robot_to_teacher_ = self.rough_.transform_.compose(self.aux_)
        self.teacher_to_robot_ = self.robot_to_teacher_.inverse()
        return self

    def place(
        self,
        robot_x: ArrayLike,
        demos_x: ArrayLike,
        *,
        size: str | float = "arms",
        centre: ArrayLike | None = None,
        tol: float,
        reach: Any = None,
        rotation: Any = None,
        recording: bool = False,
        reach_miss: Any = None,
    ) -> WorkspaceAlignment:
        """Give the skill its size and place (:mod:`lpalfd.correspondence.sizing`).

        ``size="arms"`` without ``centre`` leaves the fitted ``T_R^H`` as it is (the
        paper's); the result is in ``size_`` (:class:`~lpalfd.correspondence.sizing.
        SkillSize`) either way. ``reach(points_robot) -> bool array`` (optional): which
        robot-frame points the babbling shows the robot can reach; ``"fit"`` then keeps
        the skill within reach too, and the share within reach is reported.
        ``reach_miss(points_robot) -> (bool array, miss)`` (optional, with ``reach``):
        also the vector (robot frame) from each point to the nearest point reached;
        ``"fit"`` without ``centre`` then moves the skill where shrinking alone leaves
        part of it beyond reach (:func:`~lpalfd.correspondence.sizing.choose_placement`).
        ``rotation`` (3 angles, degrees) turns the skill about its centre in the robot
        frame before it is sized (with ``centre``: the skill's frame on the robot).
        ``recording``: the babbling is a continuous recording (the region's unit of
        :func:`~lpalfd.correspondence.coverage.babbling_spacing`).
        """
        from lpalfd.correspondence.sizing import (
            SkillSize,
            choose_placement,
            inside_fraction,
            reach_subsample,
            resize_alignment,
            rotation_about,
        )

        self._check_fitted()
        x = self.task_space.points(robot_x, "robot_x", min_rows=4)
        demos = self.task_space.points(demos_x, "demos_x", min_rows=1)
        if rotation is not None:
            c_robot = self.teacher_to_robot_(demos.mean(axis=0)[None])[0]
            self.teacher_to_robot_ = rotation_about(c_robot, rotation).compose(
                self.teacher_to_robot_
            )
            self.robot_to_teacher_ = self.teacher_to_robot_.inverse()
        before = self.teacher_to_robot_
        cloud = self.robot_to_teacher_(x)
        inside_before, _ = inside_fraction(demos, cloud, tol, recording=recording)
        reach_t = None
        if reach_miss is not None and centre is None:
            # the misses back in the teacher frame (the similarity's linear part inverse)
            lin_inv = np.linalg.inv(before.matrix[:3, :3])

            def reach_t(p):  # type: ignore[no-untyped-def]
                ok, miss = reach_miss(before(p))
                return np.asarray(ok, bool), np.asarray(miss, float) @ lin_inv.T
        elif reach is not None:

            def reach_t(p):  # type: ignore[no-untyped-def]
                return np.asarray(reach(before(p)), bool), None

        factor, shift = choose_placement(
            demos,
            cloud,
            self.robot_to_teacher_,
            size=size,
            tol=tol,
            reach=reach_t,
            recording=recording,
            move=reach_miss is not None and centre is None,
        )
        moved = None
        if np.any(shift != 0):
            # the demonstrations' centre put at the moved point (robot frame)
            c_teacher = demos.mean(axis=0)
            centre = before((c_teacher + shift)[None])[0]
            moved = (centre - before(c_teacher[None])[0]).tolist()
        inside_after = inside_before
        if factor != 1.0 or centre is not None or rotation is not None:
            self.teacher_to_robot_ = resize_alignment(before, demos, factor, centre)
            self.robot_to_teacher_ = self.teacher_to_robot_.inverse()
            inside_after, _ = inside_fraction(
                demos, self.robot_to_teacher_(x), tol, recording=recording
            )
        reach_before = reach_after = None
        if reach is not None:
            sub = demos[reach_subsample(demos.shape[0])]
            reach_before = float(np.mean(reach(before(sub))))
            reach_after = float(np.mean(reach(self.teacher_to_robot_(sub))))
        self.size_ = SkillSize(
            mode=size if isinstance(size, str) else "scale",
            factor=float(factor),
            scale_before=before.scale(),
            scale_after=self.teacher_to_robot_.scale(),
            inside_before=inside_before,
            inside_after=inside_after,
            centre=None
            if centre is None or moved is not None
            else np.asarray(centre, float).reshape(3),
            reach_before=reach_before,
            reach_after=reach_after,
            rotation=None if rotation is None else [float(v) for v in rotation],
            moved=moved,
        )
        return self

    @classmethod
    def from_matrix(cls, teacher_to_robot: ArrayLike) -> FixedAlignment:
        """A fixed, already known ``T_R^H`` (4x4 homogeneous matrix)."""
        return FixedAlignment(AffineTransform(np.asarray(teacher_to_robot, dtype=float)))

    def to_robot(self, points: ArrayLike) -> NDArray[np.float64]:
        """Teacher-frame points -> robot frame (``T_R^H``)."""
        self._check_fitted()
        return self.task_space.transform(self.teacher_to_robot_, points)

    def to_teacher(self, points: ArrayLike) -> NDArray[np.float64]:
        """Robot-frame points -> teacher frame (``(T_R^H)^-1``)."""
        self._check_fitted()
        return self.task_space.transform(self.robot_to_teacher_, points)

    def _check_fitted(self) -> None:
        if not hasattr(self, "teacher_to_robot_"):
            raise LpalfdError(
                "WorkspaceAlignment is not fitted: call fit(robot_q, robot_x, demos_x)"
            )

    def summary(self) -> dict[str, Any]:
        """Diagnostics for logs and saved models.

        ``teacher_to_robot_shape`` describes ``T_R^H`` (rotation, scale, singular values,
        anisotropy: 1 means the demonstration's shape is kept), ``aux_shape`` the same
        for ``T_aux``.
        """
        self._check_fitted()
        return {
            "mode": self.mode,
            "transform": self.transform,
            "scale": self.scale,
            "aux_residual_m": self.aux_residual_,
            "aux_relative_residual": self.aux_relative_residual_,
            "aux_affine_residual_m": self.aux_affine_residual_,
            "aux_shape": self.aux_.describe(),
            "teacher_to_robot_shape": self.teacher_to_robot_.describe(),
            "scale_teacher_to_robot": self.teacher_to_robot_.scale(),
            "kl_before": self.rough_.kl_before_,
            "kl_after": self.rough_.kl_after_,
            "teacher_to_robot": self.teacher_to_robot_.to_list(),
            **({"size": self.size_.to_dict()} if hasattr(self, "size_") else {}),
        }


def _rms(d: NDArray[np.float64]) -> float:
    return float(np.sqrt(np.mean(np.sum(d**2, axis=1))))


class FixedAlignment:
    """A known workspace alignment with the same interface as a fitted one."""

    #: The samples ``T_R^H`` acts on (issue 27: one task-space type).
    task_space: TaskSpace = POSITION

    def __init__(self, teacher_to_robot: AffineTransform) -> None:
        self.teacher_to_robot_ = teacher_to_robot
        self.robot_to_teacher_ = teacher_to_robot.inverse()

    def to_robot(self, points: ArrayLike) -> NDArray[np.float64]:
        """Teacher-frame points -> robot frame."""
        return self.task_space.transform(self.teacher_to_robot_, points)

    def to_teacher(self, points: ArrayLike) -> NDArray[np.float64]:
        """Robot-frame points -> teacher frame."""
        return self.task_space.transform(self.robot_to_teacher_, points)
