"""The saved model of ``lpalfd fit``: one ``.npz`` file, no pickle.

It holds a JSON header (format tag, version, robot joints, teacher, configuration,
summary), the babbling joint ranges and workspace, the posture mapping, the homes, the
workspace alignment ``T_R^H`` (and its inverse), the LPA's own saved arrays under the
``lpa/`` prefix (written and read by :meth:`LocalProcrustesAnalysis.save` / ``load``) and,
for a teacher robot known by its babbling, that babbling under ``teacher/`` (``q``, ``x``:
``transfer`` rebuilds the same :class:`~lpalfd.kinematics.learned.BabbledArm`).
"""

from __future__ import annotations

import json
import os
import tempfile
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np
from numpy.typing import NDArray

from lpalfd._checks import read_npz
from lpalfd.alignment.lpa import LocalProcrustesAnalysis
from lpalfd.alignment.rough import AffineTransform
from lpalfd.correspondence.posture import PostureMapping
from lpalfd.teach.config import TeacherSpec
from lpalfd.teach.io import atomic_write

__all__ = ["MODEL_FORMAT", "MODEL_VERSION", "TeachModel"]

MODEL_FORMAT = "lpalfd.teach.model"
MODEL_VERSION = 1
_HEADER = "__lpalfd_teach__"
_LPA_PREFIX = "lpa/"
_TEACHER_PREFIX = "teacher/"
_ARRAYS = ("lower", "upper", "mapping", "teacher_home", "robot_home", "T_R_H", "T_H_R",
           "workspace")  # fmt: skip


@dataclass
class TeachModel:
    """Everything ``transfer`` needs, learned from babbling data (no robot model).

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
        A subsample of the babbled end-effector positions (robot frame) to check how far
        a demonstration lies outside the babbled workspace.
    summary : dict
    config : dict
    """

    joints: list[str]
    lower: NDArray[np.float64]
    upper: NDArray[np.float64]
    mapping: PostureMapping
    teacher: TeacherSpec
    teacher_home: NDArray[np.float64]
    robot_home: NDArray[np.float64]
    alignment: AffineTransform
    lpa: LocalProcrustesAnalysis
    workspace: NDArray[np.float64]
    summary: dict[str, Any] = field(default_factory=dict)
    config: dict[str, Any] = field(default_factory=dict)
    babble_q: NDArray[np.float64] | None = None

    @property
    def n_joints(self) -> int:
        """Number of robot joints."""
        return len(self.joints)

    def save(self, path: str | os.PathLike[str]) -> Path:
        """Write the model atomically to ``path`` (npz, whatever the suffix)."""
        header = {
            "format": MODEL_FORMAT,
            "version": MODEL_VERSION,
            "joints": self.joints,
            "teacher": self.teacher.to_dict(),
            "summary": self.summary,
            "config": self.config,
        }
        arrays: dict[str, NDArray[Any]] = {
            "lower": self.lower,
            "upper": self.upper,
            "mapping": self.mapping.matrix,
            "teacher_home": self.teacher_home,
            "robot_home": self.robot_home,
            "T_R_H": self.alignment.matrix,
            "T_H_R": self.alignment.inverse().matrix,
            "workspace": self.workspace,
        }
        if self.babble_q is not None:
            arrays["babble_q"] = self.babble_q
        for k, v in self.teacher.arrays().items():
            arrays[_TEACHER_PREFIX + k] = v
        with tempfile.TemporaryDirectory() as tmp:
            lpa_file = self.lpa.save(Path(tmp) / "lpa.npz")
            with np.load(lpa_file, allow_pickle=False) as npz:
                for k in npz.files:
                    arrays[_LPA_PREFIX + k] = npz[k]
        arrays[_HEADER] = np.array(json.dumps(header))
        with atomic_write(path, "wb") as fh:
            np.savez_compressed(fh, **arrays)  # type: ignore[arg-type]
        return Path(path)

    @classmethod
    def load(cls, path: str | os.PathLike[str]) -> TeachModel:
        """Read a model written by :meth:`save` (``ValueError`` for foreign/corrupt files)."""
        p = Path(path)
        if not p.is_file():
            raise FileNotFoundError(f"model file not found: {p}")
        bad = f"{p} is not an lpalfd teach model (written by 'lpalfd fit')"
        try:
            arrays = read_npz(p, "model file")
        except ValueError as exc:
            raise ValueError(f"{bad}: {exc}") from None
        if _HEADER not in arrays:
            raise ValueError(f"{bad}: no lpalfd teach header")
        try:
            header = json.loads(str(arrays[_HEADER][()]))
        except (ValueError, TypeError) as exc:
            raise ValueError(f"{bad}: corrupt header ({exc})") from None
        if not isinstance(header, dict) or header.get("format") != MODEL_FORMAT:
            raise ValueError(f"{bad}: format tag {header.get('format')!r}")
        if header.get("version") != MODEL_VERSION:
            raise ValueError(
                f"{p}: unsupported model version {header.get('version')!r} "
                f"(this lpalfd reads version {MODEL_VERSION})"
            )
        missing = [k for k in _ARRAYS if k not in arrays]
        if missing:
            raise ValueError(f"{bad}: missing arrays {missing}")
        lpa_arrays = {
            k[len(_LPA_PREFIX) :]: v for k, v in arrays.items() if k.startswith(_LPA_PREFIX)
        }
        with tempfile.TemporaryDirectory() as tmp:
            f = Path(tmp) / "lpa.npz"
            np.savez(f, **lpa_arrays)  # type: ignore[arg-type]
            try:
                lpa = LocalProcrustesAnalysis.load(f)
            except ValueError as exc:
                raise ValueError(f"{p}: the LPA mapping is corrupt ({exc})") from None
        try:
            joints = [str(j) for j in header["joints"]]
            n = len(joints)
            model = cls(
                joints=joints,
                lower=np.asarray(arrays["lower"], float).reshape(n),
                upper=np.asarray(arrays["upper"], float).reshape(n),
                mapping=PostureMapping(arrays["mapping"]),
                teacher=TeacherSpec.from_dict(
                    header["teacher"],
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
                workspace=np.asarray(arrays["workspace"], float).reshape(-1, 3),
                summary=dict(header.get("summary", {})),
                config=dict(header.get("config", {})),
                babble_q=np.asarray(arrays["babble_q"], float).reshape(-1, n)
                if "babble_q" in arrays
                else None,
            )
        except (KeyError, TypeError, ValueError) as exc:
            raise ValueError(f"{bad}: inconsistent content ({exc})") from None
        d_s = model.teacher_home.size + 3
        if lpa.n_features_in_ != d_s or lpa.n_targets_ != n + 3:
            raise ValueError(f"{bad}: the LPA shapes do not match the joints")
        return model
