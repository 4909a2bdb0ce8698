"""A skill: the robot joint trajectories of a set of demonstrations, encoded as one DMP.

:func:`make_skill` maps demonstrations with a :class:`~lpalfd.transfer.model.TransferModel`
and fits the DMP (re-timed by DTW unless the model's settings say ``"none"``);
:class:`Skill` is saved as ``skill.json`` and rolled out for the robot.

``skill.json`` (format ``lpalfd.teach.skill``, version 2; version 1 files load):
``joints``, ``joint_ranges`` (``lower``/``upper``: the babbled ranges), ``alignment``
(4x4 ``T_R^H``) and ``alignment_inverse``, ``dt``, ``dmp`` (:meth:`DMP.to_dict`),
``demonstrations`` (per demonstration ``name``, ``kind``, ``t``, ``joints`` (robot joint
trajectory), ``robot_path`` (the mapping's predicted end-effector path, robot frame),
``target_path`` (the demonstration located by ``T_R^H``), ``demo_path`` (teacher
frame), ``outside_workspace_m``, ``n_clipped``), ``model`` and ``model_summary``.
"""

from __future__ import annotations

import dataclasses
import os
import sys
from collections.abc import Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np
from numpy.typing import ArrayLike, NDArray
from tqdm.auto import tqdm

from lpalfd._checks import as_float_array, shown
from lpalfd.correspondence.coverage import PLAN_ADVICE
from lpalfd.exceptions import ConfigError, DataError, FileFormatError
from lpalfd.io.atomic import atomic_write
from lpalfd.io.limits import rollout_samples
from lpalfd.io.tables import Demo
from lpalfd.skills.dmp import DMP
from lpalfd.skills.segmented import _FORMAT as SEGMENTED_FORMAT
from lpalfd.skills.segmented import SegmentedDMP
from lpalfd.taskspace import POSITION
from lpalfd.transfer.chain import check_coverage, fit_dmp, hold_unmapped, map_trajectories
from lpalfd.transfer.model import TransferModel, demo_points, teacher_trajectory

__all__ = ["SKILL_FORMAT", "SKILL_VERSION", "Skill", "SkillDemo", "make_skill"]

SKILL_FORMAT = "lpalfd.teach.skill"
SKILL_VERSION = 2
_READS = (1, 2)

FloatArray = NDArray[np.float64]


@dataclass
class SkillDemo:
    """One transferred demonstration (see the module docstring for the fields)."""

    name: str
    kind: str
    t: FloatArray
    joints: FloatArray
    robot_path: FloatArray
    target_path: FloatArray
    demo_path: FloatArray
    outside_workspace_m: float = 0.0
    n_clipped: int = 0
    extra: dict[str, Any] = field(default_factory=dict)

    def to_dict(self) -> dict[str, Any]:
        """JSON form."""
        return {
            "name": self.name,
            "kind": self.kind,
            "t": self.t.tolist(),
            "joints": self.joints.tolist(),
            "robot_path": self.robot_path.tolist(),
            "target_path": self.target_path.tolist(),
            "demo_path": self.demo_path.tolist(),
            "outside_workspace_m": float(self.outside_workspace_m),
            "n_clipped": int(self.n_clipped),
            **self.extra,
        }

    @classmethod
    def from_dict(cls, d: dict[str, Any], n_joints: int, where: str) -> SkillDemo:
        """Inverse of :meth:`to_dict` (checked shapes)."""
        if not isinstance(d, dict):
            raise FileFormatError(f"{where}: a demonstration entry is not an object")
        from lpalfd.io.values import get_float, get_int, get_str

        name = get_str(d, "name", f"{where}: a demonstration", default="?")
        w = f"{where}: demonstration {name!r}"
        try:
            t = as_float_array(d["t"], f"{w} t", ndim=1, min_rows=2)
            n = t.size
            joints = as_float_array(d["joints"], f"{w} joints", ndim=2, n_cols=n_joints)
            paths = {
                k: POSITION.check(d[k], f"{w} {k}")
                for k in ("robot_path", "target_path", "demo_path")
            }
        except KeyError as exc:
            raise FileFormatError(f"{w}: missing {exc.args[0]!r}") from None
        except DataError as exc:
            raise FileFormatError(str(exc)) from None
        if joints.shape[0] != n or any(p.shape[0] != n for p in paths.values()):
            raise FileFormatError(f"{w}: its arrays have different lengths")
        if np.any(np.diff(t) <= 0):
            raise FileFormatError(f"{w}: t must increase strictly")
        known = {"name", "kind", "t", "joints", "outside_workspace_m", "n_clipped", *paths}
        try:
            kind = get_str(d, "kind", w, default="task", choices=("task", "joint"))
            outside = get_float(d, "outside_workspace_m", w, default=0.0, minimum=0.0)
            n_clipped = get_int(d, "n_clipped", w, default=0, minimum=0)
            # the figures and the command line print these: numbers, or a traceback there
            for key in NUMERIC_EXTRAS:
                if key in d:
                    get_float(d, key, w, minimum=0.0)
        except ConfigError as exc:
            raise FileFormatError(str(exc)) from None
        return cls(
            name=name,
            kind=kind,
            t=t,
            joints=joints,
            outside_workspace_m=outside,
            n_clipped=n_clipped,
            extra={k: v for k, v in d.items() if k not in known},
            **paths,
        )


#: Numbers (>= 0) a skill's demonstration may hold beside its arrays (make_skill's).
NUMERIC_EXTRAS = (
    "estimated_error_m",
    "estimated_error_max_m",
    "estimated_error_uncertainty_m",
    "lpa_estimated_error_m",
    "refine_posture_change_rad",
    "max_distance_to_babbling",
    "fraction_outside_babbled_region",
    "n_outside_babbled_region",
    "rollout_vs_transfer_rad_max",
    "rollout_vs_transfer_m",
    "rollout_vs_transfer_max_m",
    "dmp_n_basis",
    "dmp_segments",
)


@dataclass
class Skill:
    """A robot skill: one DMP over the robot joints, and what it was made from.

    Attributes
    ----------
    joints : list of str
    lower, upper : ndarray (n,)
        The babbled joint ranges (rollouts are kept inside them).
    alignment : ndarray (4, 4)
        ``T_R^H``.
    dt : float
    dmp : DMP or SegmentedDMP
        One DMP, or for a clip one DMP cannot reproduce several joined
        (:func:`lpalfd.skills.segmented.fit_long`).
    demonstrations : list of SkillDemo
    model : str
        The model file the skill was made with.
    model_summary : dict
    """

    joints: list[str]
    lower: FloatArray
    upper: FloatArray
    alignment: FloatArray
    dt: float
    dmp: DMP | SegmentedDMP
    demonstrations: list[SkillDemo]
    model: str = ""
    model_summary: dict[str, Any] = field(default_factory=dict)
    #: robot joints held at constant values, name -> value
    fixed: dict[str, float] = field(default_factory=dict)
    #: every robot joint in the controller's order (default: ``joints`` then ``fixed``)
    order: list[str] = field(default_factory=list)
    #: joint limits for a controller: {"velocity": {joint: rad/s}, "acceleration": {...}}
    limits: dict[str, dict[str, float]] = field(default_factory=dict)

    @property
    def n_joints(self) -> int:
        """Number of robot joints."""
        return len(self.joints)

    @property
    def all_joints(self) -> list[str]:
        """Every robot joint, moving and held, in the controller's order."""
        return list(self.order) if self.order else [*self.joints, *self.fixed]

    def full_trajectory(self, q: ArrayLike) -> FloatArray:
        """Joint trajectory ``(T, n)`` of the moving joints -> every joint (held ones at
        their value), in :attr:`all_joints` order, for a controller to play as it is."""
        return full_joint_columns(q, self.joints, self.fixed, self.all_joints)

    # -------------------------------------------------------------------- rollout
    def rollout(
        self,
        *,
        start: ArrayLike | None = None,
        goal: ArrayLike | None = None,
        duration: float | None = None,
        dt: float | None = None,
    ) -> tuple[FloatArray, FloatArray]:
        """Integrate the DMP: times ``(T,)`` and joints ``(T, n)`` within the babbled ranges.

        ``start``/``goal`` default to the DMP's (mean demonstrated) start and goal; values
        outside the babbled joint ranges are rejected.
        """
        names = self.joints
        lo, hi = self.lower, self.upper
        for label, v in (("start", start), ("goal", goal)):
            if v is None:
                continue
            a = as_float_array(v, label, ndim=1)
            if a.size != len(names):
                raise ConfigError(
                    f"{label} needs {len(names)} joint values ({names}), got {a.size}"
                )
            bad = (a < lo - 1e-9) | (a > hi + 1e-9)
            if bad.any():
                j = int(np.argmax(bad))
                raise ConfigError(
                    f"{label}: joint {names[j]} = {a[j]:.4f} is outside the babbled range "
                    f"[{lo[j]:.4f}, {hi[j]:.4f}]"
                )
        for label, v in (("duration", duration), ("dt", dt)):
            if v is not None and (
                isinstance(v, bool)
                or not isinstance(v, int | float | np.integer | np.floating)
                or not (np.isfinite(v) and v > 0)
            ):
                raise ConfigError(f"{label} must be > 0 seconds, got {shown(v)}")
        tau = self.dmp.duration_ if duration is None else float(duration)
        step = self.dmp.dt_ if dt is None else float(dt)
        if step > tau:
            raise ConfigError(
                f"dt {step:g} s is longer than the duration {tau:g} s: the trajectory would "
                "have a single sample; give a smaller dt or a longer duration"
            )
        # bounded before the DMP allocates (duration / dt)-sized arrays
        rollout_samples(tau, step, name="duration / dt")
        # Reproducing the demonstrations (their start), the DMP starts with their first
        # velocity, as it was fitted: a clip cut out of a longer motion does not start at
        # rest, and a start at rest costs a transient of millimetres (a DMP normally starts
        # at rest: a new start does). Velocities follow the duration (the demo's / tau's).
        v0 = None if start is not None else self.dmp.start_velocity_ * (self.dmp.duration_ / tau)
        res = self.dmp.rollout(start=start, goal=goal, duration=duration, dt=dt, start_velocity=v0)
        t, q = np.asarray(res.t, float), np.asarray(res.y, float)
        if not (np.isfinite(t).all() and np.isfinite(q).all()):
            # DMP.rollout raises first; kept so that no caller ever gets NaN/inf joints
            raise DataError(
                "the skill's rollout is not finite (NaN/inf): its DMP is damaged; refit it"
            )
        return t, np.clip(q, lo, hi)

    # ----------------------------------------------------------------- persistence
    def to_dict(self) -> dict[str, Any]:
        """The JSON document of ``skill.json``."""
        inv = np.linalg.inv(self.alignment)
        return {
            "format": SKILL_FORMAT,
            "version": SKILL_VERSION,
            "model": self.model,
            "joints": list(self.joints),
            "joint_ranges": {"lower": self.lower.tolist(), "upper": self.upper.tolist()},
            "alignment": self.alignment.tolist(),
            "alignment_inverse": inv.tolist(),
            "dt": float(self.dt),
            "dmp": self.dmp.to_dict(),
            "demonstrations": [d.to_dict() for d in self.demonstrations],
            "model_summary": self.model_summary,
            "fixed_joints": dict(self.fixed),
            "all_joints": self.all_joints,
            "limits": self.limits,
        }

    @classmethod
    def from_dict(cls, doc: Any, where: str = "skill") -> Skill:
        """Rebuild a skill from its JSON document (checked)."""
        if not isinstance(doc, dict) or doc.get("format") != SKILL_FORMAT:
            raise FileFormatError(
                f"{where} is not an lpalfd skill file (written by 'lpalfd transfer')"
            )
        version = doc.get("version")
        # True == 1 in Python: a bool is no version
        if isinstance(version, bool) or version not in _READS:
            raise FileFormatError(
                f"{where}: unsupported skill version {version!r}; this lpalfd reads "
                f"versions {list(_READS)}"
            )
        for key in ("joints", "joint_ranges", "dmp", "demonstrations", "alignment"):
            if key not in doc:
                raise FileFormatError(f"{where}: the skill file has no {key!r} entry")
        joints = doc["joints"]
        if (
            not isinstance(joints, list)
            or not joints
            or not all(isinstance(j, str) for j in joints)
        ):
            raise FileFormatError(f"{where}: 'joints' must be a list of joint names")
        n = len(joints)
        if len(set(joints)) != n:
            raise FileFormatError(f"{where}: 'joints' must not repeat a name, got {joints}")
        from lpalfd.io.limits import MAX_N_BASIS
        from lpalfd.io.values import get_float, get_int

        try:
            ranges = doc["joint_ranges"]
            if not isinstance(ranges, dict):
                raise TypeError(f"'joint_ranges' must be an object, got {type(ranges).__name__}")
            lower = as_float_array(ranges["lower"], "joint_ranges.lower", ndim=1, n_cols=n)
            upper = as_float_array(ranges["upper"], "joint_ranges.upper", ndim=1, n_cols=n)
            alignment = as_float_array(doc["alignment"], "alignment", ndim=2, n_cols=4)
            dt = get_float(doc, "dt", where, default=0.01, minimum=0.0, min_inclusive=False)
        except (KeyError, TypeError, DataError, ConfigError) as exc:
            raise FileFormatError(f"{where}: bad joint ranges or alignment ({exc})") from None
        if alignment.shape != (4, 4):
            raise FileFormatError(f"{where}: 'alignment' must be a 4x4 matrix")
        if not np.allclose(alignment[3], [0.0, 0.0, 0.0, 1.0]) or not (
            abs(np.linalg.det(alignment[:3, :3])) > 1e-12
        ):
            # T_R^H maps teacher-frame points into the robot frame: a singular one sends
            # every goal to one point (an all-zero matrix was rolled out, exit 0)
            raise FileFormatError(
                f"{where}: 'alignment' must be an invertible 4x4 transform with last row "
                "[0, 0, 0, 1]"
            )
        if np.any(lower > upper):
            j = int(np.argmax(lower > upper))
            raise FileFormatError(
                f"{where}: joint_ranges of {joints[j]!r}: lower {lower[j]:g} > upper {upper[j]:g}"
            )
        raw_dmp = doc["dmp"]
        try:
            # bounded before the DMP allocates its basis
            params = raw_dmp.get("params") if isinstance(raw_dmp, dict) else None
            if isinstance(raw_dmp, dict) and raw_dmp.get("format") == SEGMENTED_FORMAT:
                # a long clip's DMPs joined (lpalfd.skills.segmented; each segment's
                # basis bounded by DMP.from_dict)
                dmp = SegmentedDMP.from_dict(raw_dmp)
            else:
                if isinstance(params, dict) and "n_basis" in params:
                    get_int(params, "n_basis", f"{where}: dmp params", maximum=MAX_N_BASIS)
                dmp = DMP.from_dict(raw_dmp)
        except ValueError as exc:
            raise FileFormatError(f"{where}: dmp: {' '.join(str(exc).split())}") from None
        if not dmp.is_fitted or dmp.n_dims != n:
            raise FileFormatError(f"{where}: the DMP does not drive the {n} joints {joints}")
        demos = doc["demonstrations"]
        if not isinstance(demos, list) or not demos:
            # a skill is made of at least one (make_skill); rollouts compare with the first
            raise FileFormatError(
                f"{where}: 'demonstrations' must be a list of at least one demonstration"
            )
        summary = doc.get("model_summary") or {}
        if not isinstance(summary, dict):
            raise FileFormatError(f"{where}: 'model_summary' must be an object")
        if not isinstance(doc.get("model", ""), str):
            raise FileFormatError(f"{where}: 'model' must be a file name (a string)")
        fixed, order, limits = _controller_entries(doc, list(joints), where)
        return cls(
            joints=list(joints),
            lower=lower,
            upper=upper,
            alignment=alignment,
            dt=dt,
            dmp=dmp,
            demonstrations=[SkillDemo.from_dict(d, n, where) for d in demos],
            model=str(doc.get("model", "")),
            model_summary=dict(summary),
            fixed=fixed,
            order=order,
            limits=limits,
        )

    def save(self, path: str | os.PathLike[str]) -> Path:
        """Write ``skill.json`` atomically, as strict JSON.

        Raises
        ------
        DataError
            If the skill holds NaN or inf (a failed computation, e.g. a DMP fitted on a
            degenerate sampling period), naming where (``dmp.fitted.weights[3][1]``);
            nothing is written.
        """
        from lpalfd.io.jsonsafe import dumps_strict

        text = dumps_strict(self.to_dict(), indent=1) + "\n"
        with atomic_write(path) as fh:
            fh.write(text)
        return Path(path)

    @classmethod
    def load(cls, path: str | os.PathLike[str]) -> Skill:
        """Read and check a ``skill.json``."""
        from lpalfd.io.jsonsafe import read_json

        p = Path(path)
        if not p.is_file():
            raise FileNotFoundError(f"skill file not found: {p}")
        # strict: NaN/Infinity tokens, duplicated keys, deep nesting and huge files refused
        doc = read_json(p, "skill file")
        return cls.from_dict(doc, str(p))


#: The kinds of joint limits a skill file may hold (rad/s, rad/s^2; rad or m for the
#: position range a planned babbling round may cover, any sign).
LIMIT_KINDS = ("velocity", "acceleration", "position_lower", "position_upper")


def _controller_entries(
    doc: dict[str, Any], joints: list[str], where: str
) -> tuple[dict[str, float], list[str], dict[str, dict[str, float]]]:
    """``fixed_joints``, ``all_joints`` and ``limits`` of a skill document, checked.

    A hand-edited file must not change the trajectory silently: a held joint that is
    also a moving one (it would be written constant), an ``all_joints`` that is not
    exactly the moving and held joints (a column left out or written twice), a value
    that is not a finite number, a limit for an unknown joint or kind.
    """
    from lpalfd.io.values import _got, get_float

    raw_fixed = doc.get("fixed_joints") or {}
    if not isinstance(raw_fixed, dict):
        raise FileFormatError(
            f"{where}: 'fixed_joints' must be an object joint -> value (rad or m), "
            f"{_got(raw_fixed)}"
        )
    fixed: dict[str, float] = {}
    for name in raw_fixed:
        if name in joints:
            raise FileFormatError(
                f"{where}: fixed_joints {name!r} is a moving joint of the skill ('joints'); "
                "a joint is either moving or held"
            )
        try:
            fixed[name] = get_float(raw_fixed, name, f"{where}: fixed_joints")
        except ConfigError as exc:
            raise FileFormatError(str(exc)) from None
    moving_and_held = [*joints, *fixed]
    raw_order = doc.get("all_joints")
    order: list[str] = []
    if raw_order is not None and raw_order != []:
        if not isinstance(raw_order, list) or not all(isinstance(o, str) for o in raw_order):
            raise FileFormatError(
                f"{where}: 'all_joints' must be a list of joint names, {_got(raw_order)}"
            )
        repeated = sorted({o for o in raw_order if raw_order.count(o) > 1})
        unknown = [o for o in raw_order if o not in moving_and_held]
        missing = [j for j in moving_and_held if j not in raw_order]
        if repeated or unknown or missing:
            what = (
                f"repeats {repeated}"
                if repeated
                else f"names {unknown}, which is neither moving nor held"
                if unknown
                else f"leaves out {missing}"
            )
            raise FileFormatError(
                f"{where}: 'all_joints' {what}; it must order exactly the moving and held "
                f"joints {moving_and_held}"
            )
        order = list(raw_order)
    raw_limits = doc.get("limits") or {}
    if not isinstance(raw_limits, dict):
        raise FileFormatError(
            f"{where}: 'limits' must be an object {{'velocity': {{joint: rad/s}}, "
            f"'acceleration': {{joint: rad/s^2}}, ...}}, {_got(raw_limits)}"
        )
    limits: dict[str, dict[str, float]] = {}
    for kind, per_joint in raw_limits.items():
        if kind not in LIMIT_KINDS:
            raise FileFormatError(
                f"{where}: unknown limits kind {kind!r}; kinds: {list(LIMIT_KINDS)}"
            )
        if not isinstance(per_joint, dict):
            raise FileFormatError(
                f"{where}: limits.{kind} must be an object joint -> value, {_got(per_joint)}"
            )
        bad = [j for j in per_joint if j not in moving_and_held]
        if bad:
            raise FileFormatError(
                f"{where}: limits.{kind} names {bad[0]!r}, not a joint of the skill "
                f"{moving_and_held}"
            )
        positive = kind in ("velocity", "acceleration")
        try:
            limits[kind] = {
                j: get_float(per_joint, j, f"{where}: limits.{kind}",
                             minimum=0.0 if positive else None, min_inclusive=not positive)
                for j in per_joint
            }  # fmt: skip
        except ConfigError as exc:
            raise FileFormatError(str(exc)) from None
    return fixed, order, limits


def full_joint_columns(
    q: ArrayLike, joints: Sequence[str], fixed: dict[str, float], order: Sequence[str]
) -> FloatArray:
    """Columns ``(T, len(order))`` of every robot joint in ``order``: the moving
    ``joints`` from ``q`` ``(T, len(joints))``, the held ones at their ``fixed`` value."""
    qa = as_float_array(q, "q", ndim=2, n_cols=len(joints))
    cols = {name: qa[:, i] for i, name in enumerate(joints)}
    cols |= {name: np.full(qa.shape[0], float(v)) for name, v in fixed.items()}
    return np.column_stack([cols[name] for name in order])


def make_skill(
    model: TransferModel,
    demos: Sequence[Demo],
    *,
    progress: bool = True,
    model_path: str = "",
    time_alignment: str | None = None,
    refine: bool | None = None,
    error_threshold: float | None = None,
) -> Skill:
    """Map every demonstration to the robot and fit one DMP on the robot trajectories.

    Each demonstration is mapped by the LPA (the posture-similar first guess), refined on
    the robot's own babbling (:func:`lpalfd.transfer.refine.refine_trajectory`: the
    learned forward model is driven onto the target path, staying close to the LPA's
    postures and smooth; a deviation from the paper, README "Where we deviate" 5, off
    with ``refine=False``), and its
    real task-space error is estimated from the babbling alone
    (:func:`lpalfd.transfer.estimate.estimate_error`): ``estimated_error_m`` /
    ``estimated_error_max_m`` per demonstration, with an :class:`LpalfdWarning` above
    ``error_threshold`` (m), for clipped samples and for an unreliable estimate.

    ``time_alignment`` overrides the model's setting (``"dtw"``: re-time the
    demonstrations onto the first before the fit; ``"none"``: the paper's variant);
    ``refine`` and ``error_threshold`` override the model's settings.
    """
    import warnings

    from lpalfd.exceptions import LpalfdWarning
    from lpalfd.transfer.estimate import error_warnings, estimate_error
    from lpalfd.transfer.refine import (
        JUMP_FACTOR,
        continuity_repair,
        refine_trajectory,
        refine_warnings,
        reseed_unreached,
    )

    if not demos:
        raise DataError("no demonstrations given")
    from lpalfd.io.tables import DT_RANGE

    for d in demos:
        # The timing, checked before the mapping's work: read_demo checks files alike, a
        # Demo built in Python is not (t * 1e300 overflowed in the DMP fit, at the end).
        t = as_float_array(d.t, f"demonstration {d.name!r}: t", ndim=1, min_rows=2)
        if np.any(np.diff(t) <= 0):
            raise DataError(f"demonstration {d.name!r}: the times t must increase strictly")
        lo, hi = DT_RANGE
        if not lo <= d.dt <= hi:
            raise DataError(
                f"demonstration {d.name!r}: its sampling period is {d.dt:.4g} s; it must be "
                f"between {lo:g} and {hi:g} s (t is in seconds"
                + ("; milliseconds? divide t by 1000)" if d.dt > hi else ")")
            )
        # a demonstration whose samples are all the same teaches a skill that does not
        # move (the CLI's wording, "lpalfd transfer: warning: ..." on the command line)
        values = np.asarray(d.points if d.points is not None else d.joints)
        if (
            values.dtype.kind in "fiu"
            and values.ndim == 2
            and values.size
            and float(np.ptp(values, axis=0).max()) < 1e-9
        ):
            warnings.warn(
                f"demonstration {d.name!r} does not move (all {values.shape[0]} samples are "
                "the same): the skill will stand still",
                LpalfdWarning,
                stacklevel=2,
            )
    teacher = model.teacher.load()
    # the overrides checked as the settings are (TransferSettings' declarations)
    given = {"refine": refine, "error_threshold": error_threshold, "time_alignment": time_alignment}
    st = dataclasses.replace(model.settings, **{k: v for k, v in given.items() if v is not None})
    do_refine, threshold = st.refine, st.error_threshold
    forward = model.forward_model()
    pose = model.task == "pose"
    if pose:
        from lpalfd.transfer.pose import SPACE, demo_target, teacher_pose_trajectory, wants_pose

        wants_pose("pose", True, demos)  # every demonstration has the hand's orientation
        # the forward model of the tool's pose: refinement, repair and estimate on poses
        forward = model.pose_model()
    pts_all = [demo_points(d, teacher) for d in demos]
    outside = check_coverage(
        {d.name: p for d, p in zip(demos, pts_all, strict=True)},
        model.workspace_in_teacher_frame(),
        tol=st.outside_tolerance,
        recording=bool(model.summary.get("recording")),
    )
    out: list[SkillDemo] = []
    trajs, dts = [], []
    for demo, pts in tqdm(
        list(zip(demos, pts_all, strict=True)),
        desc="transferring",
        disable=not progress,
        file=sys.stderr,
    ):
        if pose:
            q_h = teacher_pose_trajectory(demo, teacher, model.teacher_home)
            source = SPACE.join(q_h, SPACE.from_frames(*teacher.fk_pose(q_h)))
            assert model.tool_offset is not None and demo.orientations is not None
            target = demo_target(model.alignment, model.tool_offset, pts, demo.orientations)
        else:
            q_h = teacher_trajectory(demo, teacher, model.teacher_home)
            source = np.hstack([q_h, teacher.fk(q_h)])
            target = model.alignment(pts)
        (q_r,), (pred,), (n_clip,) = map_trajectories(
            model.lpa, [source], model.n_joints, lower=model.lower, upper=model.upper
        )
        if not pose:  # the joints f_post holds: not the LPA's noise (hold_unmapped)
            q_r = hold_unmapped(q_r, q_h, model.mapping, lower=model.lower, upper=model.upper)
        extra: dict[str, Any] = {}
        robot_path = pred[:, model.n_joints : model.n_joints + 3]
        if forward is not None:
            lines: list[str] = []
            if do_refine:
                res = refine_trajectory(forward, q_r, target, lower=model.lower, upper=model.upper)
                # unreached samples started again where the babbling reaches them
                res = reseed_unreached(forward, res, target, lower=model.lower, upper=model.upper)
                est, lpa_est = res.after, res.before
                q_r = res.q
                lines += refine_warnings(res, name=demo.name)
                extra["refined"] = True
                extra["lpa_estimated_error_m"] = lpa_est.mean_m
                extra["refine_posture_change_rad"] = float(res.posture_change_rad)
                # one IK branch along the path (README deviation 19: see continuity_repair)
                q_c, n_rep, n_left = continuity_repair(
                    forward, q_r, target, lower=model.lower, upper=model.upper
                )
                if n_rep:
                    q_r, est = q_c, estimate_error(forward, q_c, target)
                extra["continuity_repaired"] = int(n_rep)
                extra["joint_jumps"] = int(n_left)
                if n_left:
                    lines.append(
                        f"{demo.name}: the joint trajectory jumps between IK branches at "
                        f"{n_left} samples (a joint moves more than {JUMP_FACTOR:g}x its usual "
                        "step between two samples) and the repair found no continuous "
                        "posture that reaches the target there (another babbling round "
                        "may hold one): the robot may not follow it at this speed; slow "
                        "the skill down, crop the clip there (--start/--end) or move it"
                    )
            else:
                est = estimate_error(forward, q_r, target)
                extra["refined"] = False
            summary = est.summary()
            summary.pop("n_clipped", None)  # the LPA's clipping is SkillDemo.n_clipped
            extra |= summary
            # where the babbling says the robot goes at these joints (not the mapping's
            # own end-effector columns, which copy the teacher's: a tautology)
            robot_path = est.predicted[:, :3]
            if pose:
                # where the babbling says the tool turns, and where it should
                extra["robot_rotations"] = SPACE.to_frames(est.predicted)[1].round(9).tolist()
            # every task's warnings (since the pose chain they were only a pose task's: a
            # position transfer said nothing of its estimate, jumps or clipped samples)
            lines = error_warnings(est, name=demo.name, threshold_m=threshold) + lines
            if n_clip and not est.n_clipped:
                lines.append(
                    f"{demo.name}: {n_clip} of {q_r.shape[0]} LPA samples were clipped to the "
                    f"babbled joint ranges: babble a wider range around the demonstration ({PLAN_ADVICE})"
                )
            for line in lines:
                warnings.warn(line, LpalfdWarning, stacklevel=2)
        if pose:
            extra["target_rotations"] = SPACE.to_frames(target)[1].round(12).tolist()
        out.append(
            SkillDemo(
                name=demo.name,
                kind=demo.kind,
                t=demo.t,
                joints=q_r,
                robot_path=robot_path,
                target_path=target[:, :3],
                demo_path=pts,
                outside_workspace_m=outside[demo.name],
                n_clipped=n_clip,
                extra=extra,
            )
        )
        trajs.append(q_r)
        dts.append(demo.dt)
    dmp = fit_dmp(
        trajs,
        dts,
        time_alignment=st.time_alignment,
        teacher_points=pts_all,
        dmp_params=st.dmp,
    )
    skill = Skill(
        joints=list(model.joints),
        lower=model.lower.copy(),
        upper=model.upper.copy(),
        alignment=model.alignment.matrix.copy(),
        dt=float(dts[0]),
        dmp=dmp,
        demonstrations=out,
        model=model_path,
        model_summary={
            k: model.summary.get(k) for k in ("n_used", "n_clusters", "held_out", "lpa")
        },
        fixed=dict(model.fixed),
        order=list(model.order),
        limits={k: dict(v) for k, v in model.limits.items()},
    )
    _check_rollout(skill, forward, warn=len(demos) == 1)
    return skill


#: A single-demonstration skill's rollout farther than this (mean, m) from its transferred
#: path, or 5x this at its worst sample, is a warning: the DMP did not encode the motion.
ROLLOUT_TOLERANCE = 0.001


def _check_rollout(skill: Skill, forward: Any, *, warn: bool) -> None:
    """Roll the skill out as it stands and compare it with the first transferred path.

    The DMP is the last step of the chain: a long or fast clip that its basis cannot
    follow would make the robot miss by centimetres while the transfer reads
    sub-millimetre. The difference (through the learned forward model, task space; and
    in joints) goes into the first demonstration's ``extra``; with one demonstration,
    above :data:`ROLLOUT_TOLERANCE`, a warning says what to do.
    """
    import warnings

    from lpalfd.exceptions import LpalfdWarning

    first = skill.demonstrations[0]
    _, q = skill.rollout(
        duration=float(first.t[-1] - first.t[0]), dt=float(first.t[1] - first.t[0])
    )
    n = min(len(q), len(first.joints))
    dq = np.abs(q[:n] - first.joints[:n]).max(axis=1)
    first.extra["rollout_vs_transfer_rad_max"] = float(dq.max())
    first.extra["dmp_n_basis"] = int(skill.dmp.n_basis)
    segmented = isinstance(skill.dmp, SegmentedDMP)
    first.extra["dmp_segments"] = skill.dmp.n_segments if segmented else 1
    form = (
        f"{skill.dmp.n_segments} DMPs of about {skill.dmp.segment_s:g} s joined, up to "
        f"{skill.dmp.n_basis} basis functions each"
        if segmented
        else f"a DMP of {skill.dmp.n_basis} basis functions"
    )
    if forward is None:
        return
    d = forward.task_space.distance(forward.fk(q[:n]), forward.fk(first.joints[:n]))
    first.extra["rollout_vs_transfer_m"] = float(d.mean())
    first.extra["rollout_vs_transfer_max_m"] = float(d.max())
    if warn and (d.mean() > ROLLOUT_TOLERANCE or d.max() > 5 * ROLLOUT_TOLERANCE):
        i = int(np.argmax(d))
        warnings.warn(
            f"{first.name}: the skill's rollout ({form}) leaves the transferred path by "
            f"{d.mean() * 1000:.1f} mm on average, {d.max() * 1000:.1f} mm at its worst "
            f"(t = {first.t[i] - first.t[0]:.2f} s): "
            + (
                "the transferred joints change faster there than the DMPs follow (see the "
                "joint-jump warning, if any): crop the clip (--start/--end) or slow it down"
                if segmented or hasattr(skill.dmp, "n_basis_report_")
                else 'set [dmp] n_basis = "auto" (one DMP or several joined, chosen by '
                "measurement), or crop the clip (--start/--end)"
            ),
            LpalfdWarning,
            stacklevel=3,
        )


def rollout_estimate(
    skill: Skill, model: TransferModel, q: ArrayLike, *, reference: int = 0
) -> Any:
    """Where a rollout ``q`` (T, n) will take the robot, and how far from the demonstration.

    The target is demonstration ``reference``'s path in the robot frame, resampled to the
    rollout's length over normalised time (a rollout reproducing the demonstrations: the
    default start, goal and duration, or another duration). Estimated from the babbling
    alone (:func:`lpalfd.transfer.estimate.estimate_error`); ``None`` when the model has
    no babbled joints to learn the forward model from.
    """
    from lpalfd.transfer.estimate import estimate_error

    forward = model.forward_model()
    if forward is None:
        return None
    qa = as_float_array(q, "q", ndim=2, n_cols=skill.n_joints, min_rows=2)
    demo = skill.demonstrations[reference]
    tgt = demo.target_path
    s_old = np.linspace(0.0, 1.0, tgt.shape[0])
    s_new = np.linspace(0.0, 1.0, qa.shape[0])
    target = np.column_stack([np.interp(s_new, s_old, tgt[:, i]) for i in range(3)])
    rots = demo.extra.get("target_rotations")
    if model.task == "pose" and rots is not None:
        from lpalfd.transfer.pose import SPACE

        # the orientations too, along the shortest rotation between the nearest samples
        pose = SPACE.from_frames(tgt, np.asarray(rots, float).reshape(-1, 3, 3))
        u = s_new * (tgt.shape[0] - 1)
        i0 = np.minimum(np.floor(u).astype(int), tgt.shape[0] - 1)
        i1 = np.minimum(i0 + 1, tgt.shape[0] - 1)
        target = SPACE.interpolate(pose[i0], pose[i1], u - i0)
        forward = model.pose_model()
    return estimate_error(forward, qa, target)
