"""The transfer model: what is learned about one robot from its babbling (no robot model).

:func:`fit_transfer_model` runs the chain's learning steps (:mod:`lpalfd.transfer.chain`)
for any robot; :class:`TransferModel` holds the result and is saved as one archive
(:mod:`lpalfd.io.archive`: npz, no pickle) that ``lpalfd transfer`` reads.
"""

from __future__ import annotations

import os
import sys
import warnings
from collections.abc import Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np
from numpy.typing import ArrayLike, NDArray
from tqdm.auto import tqdm

from lpalfd._checks import as_float_array, check_random_state
from lpalfd.alignment.lpa import LocalProcrustesAnalysis
from lpalfd.alignment.rough import AffineTransform
from lpalfd.correspondence.posture import PostureMapping
from lpalfd.exceptions import DataError, FileFormatError, LpalfdWarning
from lpalfd.io.archive import (
    Archive,
    archive_bytes,
    read_archive,
    read_archive_bytes,
    write_archive,
)
from lpalfd.io.tables import Demo
from lpalfd.kinematics.learned import BabbledArm, learn_forward_model
from lpalfd.taskspace import POSITION
from lpalfd.transfer import defaults
from lpalfd.transfer.chain import align_and_correspond, coverage, make_mapping, trace
from lpalfd.transfer.refine import DEFAULT_REACH_TOL as REACH_TOL
from lpalfd.transfer.settings import TransferSettings
from lpalfd.transfer.teacher import TeacherSpec

__all__ = [
    "MODEL_FORMAT",
    "MODEL_VERSION",
    "TransferModel",
    "TransferSettings",
    "demo_points",
    "fit_transfer_model",
    "teacher_trajectory",
]

MODEL_FORMAT = "lpalfd.teach.model"
MODEL_VERSION = 2
_READS = (1, 2)
_LPA_PREFIX = "lpa/"  # lpalfd 0.1: the LPA's arrays flattened under this prefix
_TEACHER_PREFIX = "teacher/"
_ARRAYS = ["lower", "upper", "mapping", "teacher_home", "robot_home", "T_R_H", "workspace"]

FloatArray = NDArray[np.float64]


@dataclass
class TransferModel:
    """Everything a transfer needs, learned from babbling data.

    Attributes
    ----------
    joints : list of str
        Robot joint names (babbling columns).
    lower, upper : ndarray (n,)
        Joint ranges seen in the babbling data.
    mapping : PostureMapping
        Teacher -> robot posture mapping.
    teacher : TeacherSpec
    teacher_home, robot_home : ndarray
    alignment : AffineTransform
        ``T_R^H``: teacher-frame points -> robot frame.
    lpa : LocalProcrustesAnalysis
        Fitted on ``[teacher joints, teacher x] -> [robot joints, robot x]``.
    workspace : ndarray (M, 3)
        A subsample of the babbled end-effector positions (robot frame).
    babble_q : ndarray (M, n)
        The joints of the same subsample.
    summary : dict
    settings : TransferSettings
    """

    joints: list[str]
    lower: FloatArray
    upper: FloatArray
    mapping: PostureMapping
    teacher: TeacherSpec
    teacher_home: FloatArray
    robot_home: FloatArray
    alignment: AffineTransform
    lpa: LocalProcrustesAnalysis
    workspace: FloatArray
    babble_q: FloatArray | None = None
    summary: dict[str, Any] = field(default_factory=dict)
    settings: TransferSettings = field(default_factory=TransferSettings)
    robot_name: str = "robot"
    #: robot joints held at constant values (not babbled), name -> value
    fixed: dict[str, float] = field(default_factory=dict)
    #: every robot joint in the controller's order (default: ``joints`` then ``fixed``)
    order: list[str] = field(default_factory=list)
    #: joint limits for a controller: {"velocity": {joint: rad/s}, "acceleration": {...}}
    limits: dict[str, dict[str, float]] = field(default_factory=dict)
    #: a pose task (issue 27): the tool orientations of the ``workspace`` samples (M, 3, 3)
    rotations: FloatArray | None = None
    #: ... and the tool offset ``R_c`` (3, 3) (:func:`lpalfd.correspondence.pose.tool_offset`)
    tool_offset: FloatArray | None = None

    @property
    def task(self) -> str:
        """``"pose"`` (position and orientation of the hand) or ``"position"``."""
        return "pose" if self.tool_offset is not None else "position"

    @property
    def n_joints(self) -> int:
        """Number of robot joints."""
        return len(self.joints)

    @property
    def config(self) -> dict[str, Any]:
        """The settings as a dictionary (compatibility with lpalfd 0.1's ``TeachModel``)."""
        return self.settings.to_dict()

    def workspace_in_teacher_frame(self) -> FloatArray:
        """The babbled end-effector positions located in the teacher frame."""
        return self.alignment.inverse()(self.workspace)

    def forward_model(self) -> BabbledArm | None:
        """The robot's forward model learned from the embedded babbling (the same one the
        fit chose; None for a model without the babbled joints)."""
        if self.babble_q is None or self.babble_q.shape[0] != self.workspace.shape[0]:
            return None
        cached = self.__dict__.get("_forward")
        if cached is None:
            params = dict(self.summary.get("forward_model", {}).get("params", {}))
            if params:
                cached = BabbledArm(
                    self.babble_q, self.workspace, joint_names=self.joints, name=self.robot_name,
                    **params,
                )  # fmt: skip
            else:  # an lpalfd 0.1 model: choose k on the embedded babbling
                cached = learn_forward_model(
                    self.babble_q, self.workspace, joint_names=self.joints, name=self.robot_name
                )
            self.__dict__["_forward"] = cached
        return cached

    def pose_model(self) -> BabbledArm | None:
        """A pose task's forward model of the tool's pose, learned from the embedded
        babbling (None for a position task)."""
        if self.rotations is None or self.babble_q is None:
            return None
        cached = self.__dict__.get("_pose_forward")
        if cached is None:
            from lpalfd.transfer.pose import SPACE, pose_samples

            params = dict(self.summary.get("pose", {}).get("forward_params", {}))
            xs = pose_samples(self.workspace, self.rotations)
            if params:
                params.pop("task_space", None)
                cached = BabbledArm(
                    self.babble_q, xs, joint_names=self.joints, name=self.robot_name,
                    task_space=SPACE, **params,
                )  # fmt: skip
            else:
                cached = learn_forward_model(
                    self.babble_q, xs, joint_names=self.joints, name=self.robot_name,
                    task_space=SPACE,
                )  # fmt: skip
            self.__dict__["_pose_forward"] = cached
        return cached

    # ------------------------------------------------------------------ persistence
    def save(self, path: str | os.PathLike[str]) -> Path:
        """Write the model atomically to ``path`` (npz, whatever the suffix)."""
        from lpalfd.alignment import _persist

        lpa_arc = _persist.to_archive(self.lpa)
        arrays: dict[str, NDArray[Any]] = {
            "lower": self.lower,
            "upper": self.upper,
            "mapping": self.mapping.matrix,
            "teacher_home": self.teacher_home,
            "robot_home": self.robot_home,
            "T_R_H": self.alignment.matrix,
            "workspace": self.workspace,
            "lpa": np.frombuffer(archive_bytes(lpa_arc), dtype=np.uint8),
        }
        if self.babble_q is not None:
            arrays["babble_q"] = self.babble_q
        if self.rotations is not None and self.tool_offset is not None:
            arrays["rotations"] = self.rotations
            arrays["tool_offset"] = self.tool_offset
        for k, v in self.teacher.arrays().items():
            arrays[_TEACHER_PREFIX + k] = v
        arc = Archive(
            format=MODEL_FORMAT,
            version=MODEL_VERSION,
            meta={
                "joints": self.joints,
                "robot_name": self.robot_name,
                "teacher": self.teacher.to_dict(),
                "summary": self.summary,
                "settings": self.settings.to_dict(),
                "fixed": self.fixed,
                "order": self.order,
                "limits": self.limits,
            },
            arrays=arrays,
        )
        return write_archive(Path(path), arc, compress=True)

    @classmethod
    def load(cls, path: str | os.PathLike[str]) -> TransferModel:
        """Read a model written by :meth:`save` (or by lpalfd 0.1's ``lpalfd fit``)."""
        from lpalfd.alignment import _persist

        p = Path(path)
        bad = f"{p} is not an lpalfd transfer model (written by 'lpalfd fit')"
        try:
            arc = read_archive(p, MODEL_FORMAT, what="model file", versions=_READS)
        except FileFormatError as exc:
            raise FileFormatError(f"{bad}: {exc}") from None
        arc.require(_ARRAYS, bad)
        meta, arrays = arc.meta, arc.arrays
        try:
            if "lpa" in arrays:
                lpa = _persist.from_archive(
                    LocalProcrustesAnalysis, read_archive_bytes(arrays["lpa"], f"{p}: the LPA")
                )
            else:  # lpalfd 0.1
                lpa_arrays = {
                    k[len(_LPA_PREFIX) :]: v for k, v in arrays.items() if k.startswith(_LPA_PREFIX)
                }
                lpa = _persist.from_legacy_arrays(LocalProcrustesAnalysis, lpa_arrays, str(p))
        except (FileFormatError, ValueError) as exc:
            raise FileFormatError(f"{p}: the LPA mapping is corrupt ({exc})") from None
        try:
            joints = [str(j) for j in meta["joints"]]
            n = len(joints)
            settings = TransferSettings.from_dict(
                meta.get("settings", meta.get("config", {})), f"{p}: settings"
            )
            model = cls(
                joints=joints,
                lower=np.asarray(arrays["lower"], float).reshape(n),
                upper=np.asarray(arrays["upper"], float).reshape(n),
                mapping=PostureMapping(arrays["mapping"]),
                teacher=TeacherSpec.from_dict(
                    meta["teacher"],
                    {
                        k[len(_TEACHER_PREFIX) :]: v
                        for k, v in arrays.items()
                        if k.startswith(_TEACHER_PREFIX)
                    },
                ),
                teacher_home=np.asarray(arrays["teacher_home"], float).ravel(),
                robot_home=np.asarray(arrays["robot_home"], float).reshape(n),
                alignment=AffineTransform(np.asarray(arrays["T_R_H"], float)),
                lpa=lpa,
                workspace=np.asarray(arrays["workspace"], float).reshape(-1, POSITION.dim),
                babble_q=np.asarray(arrays["babble_q"], float).reshape(-1, n)
                if "babble_q" in arrays
                else None,
                summary=dict(meta.get("summary", {})),
                settings=settings,
                fixed={str(k): float(v) for k, v in dict(meta.get("fixed", {})).items()},
                order=[str(o) for o in meta.get("order", [])],
                limits={
                    str(k): {str(j): float(v) for j, v in dict(d).items()}
                    for k, d in dict(meta.get("limits", {})).items()
                },
                robot_name=str(
                    meta.get("robot_name", meta.get("summary", {}).get("robot", "robot"))
                ),
                rotations=np.asarray(arrays["rotations"], float).reshape(-1, 3, 3)
                if "rotations" in arrays
                else None,
                tool_offset=np.asarray(arrays["tool_offset"], float).reshape(3, 3)
                if "tool_offset" in arrays
                else None,
            )
        except FileFormatError:
            raise
        except (KeyError, TypeError, ValueError) as exc:
            raise FileFormatError(f"{bad}: inconsistent content ({exc})") from None
        space = POSITION
        if model.tool_offset is not None:
            from lpalfd.transfer.pose import SPACE as space
        d_s = space.width(model.teacher_home.size)
        if lpa.n_features_in_ != d_s or lpa.n_targets_ != space.width(n):
            raise FileFormatError(f"{bad}: the LPA shapes do not match the joints")
        _check_loaded(model, str(p))
        return model


def _check_loaded(model: TransferModel, where: str) -> None:
    """A loaded model's arrays are finite and consistent (a tampered file is refused in one
    line instead of giving NaN trajectories or joints outside the babbled ranges)."""
    named = {
        "lower": model.lower,
        "upper": model.upper,
        "mapping": model.mapping.matrix,
        "teacher_home": model.teacher_home,
        "robot_home": model.robot_home,
        "T_R_H": model.alignment.matrix,
        "workspace": model.workspace,
    }
    if model.babble_q is not None:
        named["babble_q"] = model.babble_q
    for name, a in named.items():
        if not np.all(np.isfinite(a)):
            raise FileFormatError(
                f"model file {where}: array {name!r} holds NaN/inf: the file is damaged or "
                "was edited"
            )
    if len(set(model.joints)) != model.n_joints or not model.n_joints:
        raise FileFormatError(f"model file {where}: the joint names must be unique and non-empty")
    if np.any(model.lower > model.upper):
        j = int(np.argmax(model.lower > model.upper))
        raise FileFormatError(
            f"model file {where}: joint {model.joints[j]!r} has lower > upper "
            f"({model.lower[j]:g} > {model.upper[j]:g})"
        )
    if model.alignment.matrix.shape != (4, 4) or abs(np.linalg.det(model.alignment.matrix)) < 1e-12:
        raise FileFormatError(f"model file {where}: T_R_H is not an invertible 4x4 transform")
    if model.workspace.shape[0] == 0:
        raise FileFormatError(f"model file {where}: the workspace is empty")
    if (model.rotations is None) != (model.tool_offset is None):
        raise FileFormatError(
            f"model file {where}: a pose model needs both its rotations and its tool offset"
        )
    if model.rotations is not None and model.tool_offset is not None:
        rot, off = model.rotations, model.tool_offset
        if rot.shape[0] != model.workspace.shape[0]:
            raise FileFormatError(
                f"model file {where}: {rot.shape[0]} rotations for {model.workspace.shape[0]} "
                "babbled positions"
            )
        for name, r in (("rotations", rot), ("tool_offset", off[None])):
            gram = r @ np.swapaxes(r, 1, 2)
            if not np.all(np.isfinite(r)) or np.abs(gram - np.eye(3)).max() > 1e-6:
                raise FileFormatError(
                    f"model file {where}: array {name!r} holds no rotation matrices: the file "
                    "is damaged or was edited"
                )


# --------------------------------------------------------------------------- helpers
def demo_points(demo: Demo, teacher: Any) -> FloatArray:
    """Task-space points of a demonstration in the teacher frame (FK for joint demos)."""
    if demo.points is not None:
        return demo.points
    assert demo.joints is not None
    return teacher.fk(teacher.clip(demo.joints))


def teacher_trajectory(
    demo: Demo, teacher: Any, home: ArrayLike, tol: float = defaults.TRACE_IK_TOL
) -> FloatArray:
    """Teacher joint trajectory of a demonstration (IK from ``home`` for task-space demos).

    Joint demonstrations outside the teacher's limits are clipped (with a warning
    counting the samples), the same in ``fit`` and ``transfer``.
    """
    if demo.joints is not None:
        q = demo.joints
        clipped = teacher.clip(q)
        n_bad = int(np.sum(np.any(np.abs(clipped - q) > 1e-9, axis=1)))
        if n_bad:
            what = (
                "the teacher's babbled range (a teacher known by its babbling is only "
                "known there: babble around the demonstration)"
                if hasattr(teacher, "q_")
                else "the teacher's joint limits"
            )
            warnings.warn(
                f"demonstration {demo.name!r}: {n_bad} of {q.shape[0]} samples are outside "
                f"{what}; clipped",
                LpalfdWarning,
                stacklevel=2,
            )
        return clipped
    res = trace(teacher, demo.points[None], home, tol=tol)  # type: ignore[index]
    if not res.converged.all():
        t_i = int(np.argmax(~res.converged[0]))
        raise DataError(
            f"the teacher {teacher.name!r} cannot reach demonstration {demo.name!r} at "
            f"sample {t_i} (IK residual {res.residual[0, t_i] * 1000:.1f} mm): the "
            "demonstration must be in the teacher's frame and reach"
        )
    return res.q[0]


def robot_q_clip(q: FloatArray, babbled: FloatArray) -> FloatArray:
    """Joint postures clipped into the babbled joint ranges."""
    return np.clip(q, babbled.min(axis=0), babbled.max(axis=0))


#: A recording's blocked hold-out is drawn again (another seed) up to this many times
#: until its blocks hold at least :data:`HOLDOUT_MIN_TEST` correspondences.
HOLDOUT_DRAWS = 10
HOLDOUT_MIN_TEST = 20


def need_min_rows(n_joints: int) -> int:
    """Rows below which the babbling is too small for the outlier check's local fits."""
    return max(2 * 20, 10 * (n_joints + 1))


def _drop_outliers(
    q: FloatArray, x: FloatArray, times: FloatArray | None, rot: FloatArray | None = None
) -> tuple[FloatArray, FloatArray, FloatArray | None, dict[str, Any], FloatArray | None]:
    """The babbling without its gross outliers (:func:`~lpalfd.kinematics.learned.
    find_outliers`), reported in one warning (count, first rows, cutoff); nothing is
    dropped, and nothing reported, on clean or Gaussian-noise babbling. ``rot``: a pose
    task's tool orientations, rows kept alike."""
    from lpalfd.kinematics.learned import find_outliers

    bad, cutoff = find_outliers(q, x)
    if not bad.size:
        return q, x, times, {}, rot
    keep = np.ones(q.shape[0], bool)
    keep[bad] = False
    shown = ", ".join(str(int(i)) for i in bad[:10]) + (", ..." if bad.size > 10 else "")
    turns = 0
    where = ""
    if times is not None:
        from lpalfd.data.recording import SHARP_SHARE, sharp_turns

        # a recording: jumps of the tracker, or the re-pairing's error where the joints
        # reverse within a sample (not the measurement's fault; dropped all the same)
        turns = int(np.count_nonzero(sharp_turns(times, q)[bad]))
        if turns:
            where = (
                f"; {turns} of them within a sample of the joints' sharpest "
                f"{SHARP_SHARE:.0%} of turns, where re-pairing interpolates worst"
            )
    warnings.warn(
        f"{bad.size} of {q.shape[0]} babbling samples are gross outliers (measured position "
        f"more than {cutoff * 1000:.1f} mm from the forward model of the others; rows "
        f"{shown}, counted from 0 among the rows read"
        f"{' in time order' if times is not None else ''}{where}): dropped",
        LpalfdWarning,
        stacklevel=3,
    )
    info = {"n": int(bad.size), "rows": bad[:200].tolist(), "cutoff_m": cutoff}
    if times is not None:
        info["at_sharp_turns"] = turns
    t_out = None if times is None else times[keep]
    return q[keep], x[keep], t_out, info, None if rot is None else rot[keep]


def _repair_recording(
    times: ArrayLike, q: FloatArray, x: FloatArray, rot: FloatArray | None = None
) -> tuple[FloatArray, FloatArray, FloatArray, dict[str, Any], FloatArray | None]:
    """A recording's rows re-paired by the lag of its positions behind its joints.

    Rows are put in time order (repeated stamps are an error); the lag is estimated
    (:func:`lpalfd.data.recording.estimate_lag`), and when measured the joints are
    interpolated at the positions' times minus it (rows the interpolation cannot reach,
    at the ends and across gaps, dropped). Warns (one line each) when the rows were
    re-paired, and for the estimate's notes (too short or slow to cover the region).
    ``rot``: a pose task's tool orientations, measured with the positions: they follow
    the positions' rows.
    """
    from lpalfd.data.recording import estimate_lag, repair

    t = as_float_array(times, "times", ndim=1)
    if t.size != q.shape[0]:
        raise DataError(f"times has {t.size} values but the babbling has {q.shape[0]} rows")
    order = np.argsort(t, kind="stable")
    t, q, x = t[order], q[order], x[order]
    rot = None if rot is None else rot[order]
    if np.any(np.diff(t) <= 0):
        i = int(np.argmax(np.diff(t) <= 0))
        raise DataError(f"babbling time stamps repeat ({t[i]:g} s twice): one row per time stamp")
    lag = estimate_lag(t, q, x)
    info = lag.summary()
    n0 = q.shape[0]
    # re-paired when the lag is more than a twentieth of a sample (below, the joints
    # would move by less than the interpolation's own error)
    info["repaired"] = bool(lag.measured and abs(lag.lag_s) > lag.period_s / 20)
    if info["repaired"]:
        q_new, keep = repair(t, q, lag.lag_s)
        q, x, t = q_new[keep], x[keep], t[keep]
        rot = None if rot is None else rot[keep]
    info["n_rows_dropped_repairing"] = int(n0 - q.shape[0])
    if info["repaired"]:
        warnings.warn(
            f"the babbling's positions are {lag.lag_s * 1000:.1f} ms "
            f"{'behind' if lag.lag_s > 0 else 'ahead of'} its joints (held-out residual "
            f"{lag.residual_zero_m * 1000:.2f} -> {lag.residual_m * 1000:.2f} mm): rows "
            "re-paired by it",
            LpalfdWarning,
            stacklevel=3,
        )
    for note in lag.notes:
        warnings.warn(f"babbling recording: {note}", LpalfdWarning, stacklevel=3)
    return q, x, t, info, rot


def _teacher_summary(spec: TeacherSpec, teacher: Any, ik_tol: float) -> dict[str, Any]:
    out: dict[str, Any] = {"kind": spec.kind}
    if spec.kind == "babbling":
        out |= {
            "n_babbled": spec.n_babbled,
            "n_samples": int(teacher.q_.shape[0]),
            "k": teacher.k,
            "degree": teacher.degree,
            "ik_tol_m": teacher.effective_tol(ik_tol),
        }
    return out


# ------------------------------------------------------------------------------ fit
def fit_transfer_model(
    babble_q: ArrayLike,
    babble_x: ArrayLike,
    demos: Sequence[Demo],
    *,
    joints: Sequence[str],
    mapping: PostureMapping | None,
    teacher: TeacherSpec | None = None,
    teacher_home: ArrayLike | None = None,
    robot_home: ArrayLike | None = None,
    settings: TransferSettings | None = None,
    robot_name: str = "robot",
    tune: bool = False,
    progress: bool = True,
    babble_info: dict[str, Any] | None = None,
    diagnose: bool = True,
    fixed: dict[str, float] | None = None,
    order: Sequence[str] | None = None,
    limits: dict[str, dict[str, float]] | None = None,
    times: ArrayLike | None = None,
    babble_rotations: ArrayLike | None = None,
) -> TransferModel:
    """Learn the workspace alignment and the LPA mapping from a robot's babbling.

    Parameters
    ----------
    babble_q : array_like (N, n_robot_joints)
        Babbled robot joint angles (radians), columns in ``joints`` order.
    babble_x : array_like (N, 3)
        The measured end-effector positions (robot frame, metres).
    demos : sequence of Demo
        The teacher's demonstrations (their points drive the rough alignment).
    joints : sequence of str
        The robot's joint names.
    mapping : PostureMapping or None
        Teacher -> robot posture mapping. None: searched from the babbling
        (:func:`lpalfd.correspondence.auto_mapping.auto_mapping`; the result, its score and
        the runner-up are in ``summary["posture_mapping"]``). A given mapping is checked
        against the babbling (:func:`~lpalfd.correspondence.auto_mapping.diagnose_mapping`)
        unless ``diagnose=False``; the verdict is in the same place.
    teacher : TeacherSpec, optional
        Default: the shipped human arm.
    teacher_home : array_like, optional
        Default: the teacher's own home posture.
    robot_home : array_like, optional
        Default: ``f_post(teacher_home)``.
    settings : TransferSettings, optional
    tune : bool
        Choose ``n_min``/``c_min`` by cross-validation (:func:`lpalfd.transfer.tuning.tune_lpa`).
    times : array_like (N,), optional
        Time stamps (s) of the babbling rows: the babbling is a recording of a continuous
        motion (:mod:`lpalfd.data.recording`). The lag of the positions behind the joints
        is estimated and the rows re-paired by it (``summary["recording"]``; a warning
        when re-paired, and when the recording is too short or slow to cover its
        region); the hold-outs (the LPA's and the forward model's choice) are
        blocks of time with guard bands; the forward model's estimate gets the floor of
        :func:`~lpalfd.kinematics.learned.learn_forward_model`.
    babble_rotations : array_like (N, 3, 3), optional
        The tool's measured orientations (robot frame; columns: the tool frame's axes).
        With them and demonstrations that carry the hand's orientation, ``settings.task``
        ``"auto"`` (or ``"pose"``) transfers the pose (:mod:`lpalfd.transfer.pose`): the
        human arm with its 7 joints, pose correspondences and LPA on pose samples, a
        forward model of the pose for the refinement and the estimate.

    Returns
    -------
    TransferModel
    """
    st = settings or TransferSettings()
    spec = teacher or TeacherSpec()
    n_r = len(joints)
    q = as_float_array(babble_q, "babble_q", ndim=2, n_cols=n_r)
    x = POSITION.check(babble_x, "babble_x")
    if q.shape[0] != x.shape[0]:
        raise DataError(f"babble_q has {q.shape[0]} rows but babble_x has {x.shape[0]}")
    if not demos:
        raise DataError("at least one demonstration is needed (for the workspace alignment)")
    from lpalfd.transfer.pose import wants_pose

    pose = wants_pose(st.task, babble_rotations, demos)
    rot: FloatArray | None = None
    if pose:
        rot = as_float_array(babble_rotations, "babble_rotations", ndim=3)
        if rot.shape != (q.shape[0], 3, 3):
            raise DataError(
                f"babble_rotations must be ({q.shape[0]}, 3, 3) (one rotation per babbling "
                f"row), got {rot.shape}"
            )
    n_given = int(q.shape[0])
    t_rec: FloatArray | None = None
    recording: dict[str, Any] = {}
    outliers: dict[str, Any] = {}
    if times is not None:
        q, x, t_rec, recording, rot = _repair_recording(times, q, x, rot)
    # after the re-pairing: a lag's error, largest where the motion is fast, is not an
    # outlier (before it, 12 of 8,000 rows of a lagged 100 Hz walk were dropped)
    if st.drop_outliers and q.shape[0] >= need_min_rows(n_r):
        q, x, t_rec, outliers, rot = _drop_outliers(q, x, t_rec, rot)
    n_min = int(st.lpa["n_min"])
    need = max(2 * n_min, 20)
    if q.shape[0] < need:
        raise DataError(
            f"too few babbling samples: {q.shape[0]}, need at least {need} for n_min = "
            f"{n_min} (and thousands for an accurate mapping)"
        )
    arm = spec.load()
    # the robot's forward model learned from the babbling: the mapping choice, the
    # skill's reach (placement), the held-out estimate, the transfer's error estimate and
    # refinement all use it
    forward = learn_forward_model(
        q, x, joint_names=list(joints), name=robot_name, random_state=st.seed, times=t_rec
    )
    mapping_info: dict[str, Any]
    if mapping is None:
        from lpalfd.correspondence.auto_mapping import auto_mapping

        found = auto_mapping(
            arm, q, x, teacher_home=teacher_home, robot_home=robot_home,
            transform=st.aux_transform, robot_names=list(joints), random_state=st.seed,
        )  # fmt: skip
        # close candidates: decided by the transfer of these demonstrations (issue 23)
        from lpalfd.transfer.mapping_choice import choose_mapping

        found, trials = choose_mapping(found, arm, q, x, demos, settings=st, forward=forward,
                                       teacher_home=teacher_home, robot_home=robot_home)  # fmt: skip
        mapping = found.mapping
        mapping_info = {"auto": True, "report": found.report(), "toml": found.to_toml()}
        mapping_info |= found.summary() | {"trials": [t.to_dict() for t in trials]}
        if teacher_home is None and robot_home is not None:
            teacher_home = arm.clip(mapping.inverse(np.asarray(robot_home, float)))[0]
    elif diagnose:
        from lpalfd.correspondence.auto_mapping import diagnose_mapping

        verdict = diagnose_mapping(
            arm, mapping, q, x, transform=st.aux_transform, teacher_home=teacher_home,
            robot_home=robot_home, robot_names=list(joints), random_state=st.seed,
        )  # fmt: skip
        mapping_info = {"auto": False, "ok": bool(verdict.ok), "message": verdict.message}
    else:
        mapping_info = {"auto": False}
    h_home = np.asarray(arm.home if teacher_home is None else teacher_home, float)
    pts = [demo_points(d, arm) for d in demos]
    alignment, corr = align_and_correspond(
        arm, q, x, mapping, np.vstack(pts), alignment_mode=st.alignment_mode,
        aux_transform=st.aux_transform, aux_scale=st.aux_scale, ik_tol=st.ik_tol,
        size=st.size, centre=st.centre, outside_tol=st.outside_tolerance,
        reach=lambda p: forward.reachable(p, tol=REACH_TOL), rotation=st.rotation,
        reach_miss=lambda p: forward.reach_miss(p, tol=REACH_TOL),
        recording=t_rec is not None, correspond=not pose,
    )  # fmt: skip
    pose_info: dict[str, Any] = {}
    if pose:
        assert rot is not None
        arm, mapping, h_home, corr, pose_info = _pose_correspondences(
            arm, mapping, h_home, q, x, rot, alignment, st, t_rec, demos, pts
        )
    rng = check_random_state(st.seed)
    ws_idx = rng.permutation(x.shape[0])[: defaults.MODEL_WORKSPACE_SAMPLES]
    if "trig_ridge" in forward.params():
        # a 7-joint forward model (the ridge fit: one 2,187 x 2,187 eigendecomposition):
        # the rows kept in the babbling's order, so that the models the transfer rebuilds
        # from them (TransferModel.forward_model, pose_model) are the fit's own, from the
        # same normal matrix (learned._GRAM_CACHE / _EIGH_CACHE hit in the same process).
        # Other models keep the drawn order (their results bitwise as before).
        ws_idx = np.sort(ws_idx)
    covered = coverage(
        {d.name: p for d, p in zip(demos, pts, strict=True)},
        alignment.to_teacher(x[ws_idx]),
        tol=st.outside_tolerance,
        recording=t_rec is not None,
    )
    if corr.n_samples < need:
        raise DataError(
            f"only {corr.n_samples} of {q.shape[0]} babbled samples could be reached by the "
            f"teacher {arm.name!r} (need {need} for n_min = {n_min}): check the posture "
            "mapping, the home posture and the demonstrations"
        )
    lpa_params = dict(st.lpa)
    tuning = None
    if tune:
        from lpalfd.transfer.tuning import tune_lpa

        tuning = tune_lpa(
            corr.source,
            corr.target,
            arm.n_joints,
            forward,
            n_min_grid=st.tune_n_min,
            c_min_grid=st.tune_c_min or [float(lpa_params["c_min"])],
            cv=st.tune_cv,
            seed=st.seed,
            base_params={k: v for k, v in lpa_params.items() if k not in ("n_min", "c_min")},
            progress=progress,
        )
        lpa_params["n_min"], lpa_params["c_min"] = tuning["n_min"], tuning["c_min"]
    holdout: dict[str, Any] = {}
    n = corr.n_samples
    n_test = round(st.holdout * n)
    steps = (["held-out fit"] if n_test else []) + (["final fit"] if st.refit or not n_test else [])
    bar = tqdm(total=len(steps), desc="fitting LPA", disable=not progress, file=sys.stderr)
    # progress bars through initEM and EM at large N (both fits)
    verbose = progress and corr.n_samples >= 20_000
    lpa = None
    rows = np.flatnonzero(corr.kept)  # the babbling row of each correspondence
    if n_test:
        perm = rng.permutation(n)
        test, train = perm[:n_test], perm[n_test:]
        seen = np.ones(q.shape[0], bool)  # babbling rows the held-out forward model sees
        seen[rows[test]] = False
        split = "random"
        if t_rec is not None:
            split = "time blocks"
            # a recording: blocks of time, the guard bands seen by neither side
            from lpalfd.kinematics.learned import holdout_blocks

            # the blocks must hold correspondences (babbled rows the teacher reaches): a
            # slow recording of which the teacher reaches a part (the Franka bag: 566 of
            # 1,454 rows) can have none in its first draw of blocks; drawn again then
            best_draw: tuple[int, Any, Any] = (-1, None, None)
            for attempt in range(HOLDOUT_DRAWS):
                b_test, b_train = holdout_blocks(
                    t_rec, st.holdout, random_state=int(st.seed or 0) + attempt
                )
                k = int(np.count_nonzero(np.isin(rows, b_test)))
                if k > best_draw[0]:
                    best_draw = (k, b_test, b_train)
                if k >= min(HOLDOUT_MIN_TEST, n_test):
                    break
            k, b_test, b_train = best_draw
            if k > 0:
                test = np.flatnonzero(np.isin(rows, b_test))
                train = np.flatnonzero(np.isin(rows, b_train))
                n_test = int(test.size)
                seen[:] = False
                seen[b_train] = True
            else:  # no block of any draw holds a correspondence: random samples
                split = "random (no correspondence in the blocks of time)"
        # the held-out error's forward model never saw the held-out samples (issue 25:
        # one trained on all the babbling recalls their measured positions)
        if forward.q_.shape == q.shape and np.array_equal(forward.q_, q):
            # the same fit without the unseen rows, for its FK (a 7-joint ridge model:
            # from the fit's normal matrix, no eigendecomposition; BabbledArm.fk_without)
            forward_ho = forward.fk_without(~seen)
        else:
            forward_ho = BabbledArm(q[seen], x[seen], **forward.params())
        lpa = make_mapping(
            "lpa", random_state=st.seed, n_joints=arm.n_joints, verbose=verbose, **lpa_params
        )
        lpa.fit(corr.source[train], corr.target[train])
        pred = lpa.predict(corr.source[test])
        # where the babbling says the predicted joints take the robot, vs the held-out
        # sample's measured position
        err = forward_ho.task_space.distance(
            forward_ho.fk(robot_q_clip(pred[:, :n_r], q)), corr.target[test, n_r : n_r + 3]
        )
        jerr = pred[:, :n_r] - corr.target[test, :n_r]
        holdout = {
            "n_test": int(n_test),
            "fraction": st.holdout,
            "ee_rmse_m": float(np.sqrt(np.mean(err**2))),
            "ee_mean_m": float(err.mean()),
            "ee_p95_m": float(np.percentile(err, 95)),
            "joint_rmse_rad": float(np.sqrt(np.mean(jerr**2))),
            "refit_on_all": bool(st.refit),
            "split": split,
        }
        bar.update()
    if lpa is None or st.refit:
        lpa = make_mapping(
            "lpa", random_state=st.seed, n_joints=arm.n_joints, verbose=verbose, **lpa_params
        )
        lpa.fit(corr.source, corr.target)
        bar.update()
    bar.close()
    assert isinstance(lpa, LocalProcrustesAnalysis)
    summary = {
        "robot": robot_name,
        "teacher": arm.name,
        "teacher_model": _teacher_summary(spec, arm, st.ik_tol),
        "n_babbled": n_given,
        **({"babbling_rows_dropped": babble_info.get("dropped", 0)} if babble_info else {}),
        "n_used": int(corr.n_samples),
        "n_unreachable_by_teacher": int(corr.n_dropped),
        "n_clusters": int(lpa.n_components_),
        "lpa": dict(lpa_params),
        "held_out": holdout,
        "alignment": alignment.summary() | {"T_R_H": alignment.teacher_to_robot_.to_list()},
        "posture_mapping": mapping_info,
        "demos": {
            name: {"outside_workspace_m": far, "inside_babbled": inside}
            for name, (far, inside) in covered.items()
        },
        "forward_model": {"params": forward.params(), "k": int(forward.k)},
        **({"recording": recording} if recording else {}),
        **({"babbling_outliers": outliers} if outliers else {}),
        **({"pose": pose_info} if pose else {}),
    }
    if tuning is not None:
        summary["tuning"] = tuning
    st_out = TransferSettings.from_dict(
        st.to_dict() | {"lpa": lpa_params, "task": "pose" if pose else "position"}
    )
    st_out.tune_n_min, st_out.tune_c_min, st_out.tune_cv = st.tune_n_min, st.tune_c_min, st.tune_cv
    return TransferModel(
        joints=list(joints),
        lower=q.min(axis=0),
        upper=q.max(axis=0),
        mapping=mapping,
        teacher=_pose_spec(spec, arm) if pose else spec,
        teacher_home=h_home,
        robot_home=mapping.forward(h_home)[0]
        if robot_home is None
        else np.asarray(robot_home, float).reshape(n_r),
        alignment=alignment.teacher_to_robot_,
        lpa=lpa,
        workspace=x[ws_idx],
        babble_q=q[ws_idx],
        summary=summary,
        settings=st_out,
        robot_name=robot_name,
        fixed=dict(fixed or {}),
        order=list(order) if order else [*joints, *(fixed or {})],
        limits={k: dict(v) for k, v in (limits or {}).items() if v},
        rotations=None if rot is None else rot[ws_idx],
        tool_offset=None if not pose else np.asarray(pose_info["tool_offset"], float),
    )


def _pose_spec(spec: TeacherSpec, arm: Any) -> TeacherSpec:
    """The teacher spec of a pose task's teacher (every joint named: the 7-joint arm)."""
    import dataclasses

    return dataclasses.replace(spec, joints=list(arm.joint_names))


def _pose_correspondences(
    arm: Any,
    mapping: PostureMapping,
    h_home: FloatArray,
    q: FloatArray,
    x: FloatArray,
    rot: FloatArray,
    alignment: Any,
    st: TransferSettings,
    t_rec: FloatArray | None,
    demos: Sequence[Demo],
    pts: Sequence[FloatArray],
) -> tuple[Any, PostureMapping, FloatArray, Any, dict[str, Any]]:
    """A pose task's teacher (with its wrist), ``f_post`` on its joints, its home, the
    pose correspondences and what the summary says of them (:mod:`lpalfd.correspondence.pose`)."""
    from lpalfd.correspondence.pose import (
        generate_pose_correspondences,
        placed_tool_offset,
        pose_teacher,
        widen_mapping,
    )
    from lpalfd.kinematics.learned import learn_forward_model as learn
    from lpalfd.taskspace.rotations import polar_rotation
    from lpalfd.transfer.pose import SPACE

    full = pose_teacher(arm)
    mapping7 = widen_mapping(mapping, arm, full)
    names = list(full.joint_names)
    home7 = np.asarray(full.home, float).copy()
    for j, v in zip(arm.joint_names, h_home, strict=True):
        home7[names.index(j)] = v
    # the tool offset R_c: the demonstrated orientations put where the robot babbled, at
    # the skill's place (correspondence.pose.placed_tool_offset)
    turn = polar_rotation(alignment.robot_to_teacher_)
    t_rh = alignment.teacher_to_robot_
    offset = placed_tool_offset(
        turn, x, rot, t_rh(np.vstack(pts)), np.concatenate([d.orientations for d in demos])
    )
    # the forward model of the tool's pose, learned from the babbling: the refinement's
    # and the estimate's (rebuilt from its parameters at transfer: TransferModel.pose_model)
    fwd = learn(q, SPACE.from_frames(x, rot), task_space=SPACE, random_state=st.seed, times=t_rec)
    corr = generate_pose_correspondences(
        full, q, x, rot, mapping7, alignment.robot_to_teacher_.matrix, offset, space=SPACE,
        tol=max(st.ik_tol, 1e-4),
    )  # fmt: skip
    info = {
        "teacher_joints": names,
        "tool_offset": offset.tolist(),
        "forward_params": fwd.params(),
        "n_kept": int(corr.n_samples),
        "space": SPACE.name,
        "recording": t_rec is not None,
    }
    return full, mapping7, home7, corr, info
