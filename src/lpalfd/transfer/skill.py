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

import os
import sys
from collections.abc import Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np
from numpy.typing import ArrayLike, NDArray
from tqdm.auto import tqdm

from lpalfd._checks import as_float_array
from lpalfd.exceptions import ConfigError, DataError, FileFormatError
from lpalfd.io.atomic import atomic_write
from lpalfd.io.tables import Demo
from lpalfd.skills.dmp import DMP
from lpalfd.transfer.chain import check_coverage, fit_dmp, map_trajectories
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
                k: as_float_array(d[k], f"{w} {k}", ndim=2, n_cols=3)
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
    dmp : DMP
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
    dmp: DMP
    demonstrations: list[SkillDemo]
    model: str = ""
    model_summary: dict[str, Any] = field(default_factory=dict)

    @property
    def n_joints(self) -> int:
        """Number of robot joints."""
        return len(self.joints)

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
        if duration is not None and not (np.isfinite(duration) and duration > 0):
            raise ConfigError(f"duration must be > 0 seconds, got {duration}")
        if dt is not None and not (np.isfinite(dt) and dt > 0):
            raise ConfigError(f"dt must be > 0 seconds, got {dt}")
        res = self.dmp.rollout(start=start, goal=goal, duration=duration, dt=dt)
        return np.asarray(res.t, float), np.clip(np.asarray(res.y, float), lo, hi)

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
        }

    @classmethod
    def from_dict(cls, doc: Any, where: str = "skill") -> Skill:
        """Rebuild a skill from its JSON document (checked)."""
        if not isinstance(doc, dict) or doc.get("format") != SKILL_FORMAT:
            raise FileFormatError(
                f"{where} is not an lpalfd skill file (written by 'lpalfd transfer')"
            )
        if doc.get("version") not in _READS:
            raise FileFormatError(f"{where}: unsupported skill version {doc.get('version')!r}")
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
        if np.any(lower > upper):
            j = int(np.argmax(lower > upper))
            raise FileFormatError(
                f"{where}: joint_ranges of {joints[j]!r}: lower {lower[j]:g} > upper {upper[j]:g}"
            )
        raw_dmp = doc["dmp"]
        try:
            # bounded before the DMP allocates its basis
            params = raw_dmp.get("params") if isinstance(raw_dmp, dict) else None
            if isinstance(params, dict) and "n_basis" in params:
                get_int(params, "n_basis", f"{where}: dmp params", maximum=MAX_N_BASIS)
            dmp = DMP.from_dict(raw_dmp)
        except ValueError as exc:
            raise FileFormatError(f"{where}: dmp: {' '.join(str(exc).split())}") from None
        if not dmp.is_fitted or dmp.n_dims != n:
            raise FileFormatError(f"{where}: the DMP does not drive the {n} joints {joints}")
        demos = doc["demonstrations"]
        if not isinstance(demos, list):
            raise FileFormatError(f"{where}: 'demonstrations' must be a list")
        summary = doc.get("model_summary") or {}
        if not isinstance(summary, dict):
            raise FileFormatError(f"{where}: 'model_summary' must be an object")
        if not isinstance(doc.get("model", ""), str):
            raise FileFormatError(f"{where}: 'model' must be a file name (a string)")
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


def make_skill(
    model: TransferModel,
    demos: Sequence[Demo],
    *,
    progress: bool = True,
    model_path: str = "",
    time_alignment: str | None = None,
) -> Skill:
    """Map every demonstration to the robot and fit one DMP on the robot trajectories.

    ``time_alignment`` overrides the model's setting (``"dtw"``: re-time the
    demonstrations onto the first before the fit; ``"none"``: the paper's variant).
    """
    if not demos:
        raise DataError("no demonstrations given")
    teacher = model.teacher.load()
    st = model.settings
    pts_all = [demo_points(d, teacher) for d in demos]
    outside = check_coverage(
        {d.name: p for d, p in zip(demos, pts_all, strict=True)},
        model.workspace_in_teacher_frame(),
        tol=st.outside_tolerance,
    )
    out: list[SkillDemo] = []
    trajs, dts = [], []
    for demo, pts in tqdm(
        list(zip(demos, pts_all, strict=True)),
        desc="transferring",
        disable=not progress,
        file=sys.stderr,
    ):
        q_h = teacher_trajectory(demo, teacher, model.teacher_home)
        x_h = teacher.fk(q_h)
        (q_r,), (pred,), (n_clip,) = map_trajectories(
            model.lpa, [np.hstack([q_h, x_h])], model.n_joints, lower=model.lower, upper=model.upper
        )
        out.append(
            SkillDemo(
                name=demo.name,
                kind=demo.kind,
                t=demo.t,
                joints=q_r,
                robot_path=pred[:, model.n_joints :],
                target_path=model.alignment(pts),
                demo_path=pts,
                outside_workspace_m=outside[demo.name],
                n_clipped=n_clip,
            )
        )
        trajs.append(q_r)
        dts.append(demo.dt)
    dmp = fit_dmp(
        trajs,
        dts,
        time_alignment=time_alignment or st.time_alignment,
        teacher_points=pts_all,
        dmp_params=st.dmp,
    )
    return Skill(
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
    )
