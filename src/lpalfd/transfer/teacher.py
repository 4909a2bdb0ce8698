"""The teacher's kinematic model, as a saved model records it.

A teacher is the shipped human arm, a robot whose URDF is known, or a robot known only
by its own babbling (Section 4.3.3's robot-to-robot transfer; modelled by
:class:`~lpalfd.kinematics.learned.BabbledArm`).
"""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Any

import numpy as np
from numpy.typing import NDArray

from lpalfd.exceptions import ConfigError, FileFormatError

__all__ = ["TEACHER_MAX_SAMPLES", "TeacherSpec"]


#: At most this many teacher babbling samples are kept (a seeded random subsample
#: beyond), embedded in the model so that ``transfer`` rebuilds the same teacher.
TEACHER_MAX_SAMPLES = 50_000


@dataclass(eq=False)
class TeacherSpec:
    """The teacher's model: the shipped human arm, a URDF chain (a known robot), or a
    robot known only by its babbling (``kind = "babbling"``: ``babble_q``/``babble_x``
    build a :class:`~lpalfd.kinematics.learned.BabbledArm` with ``params``)."""

    kind: str = "human"  # "human", "urdf" or "babbling"
    urdf_text: str = ""
    urdf_path: str = ""
    base: str = ""
    tip: str = ""
    joints: list[str] | None = None
    name: str = "human"
    babbling_path: str = ""
    params: dict[str, Any] = field(default_factory=dict)
    n_babbled: int = 0
    dropped: list[tuple[int, str]] = field(default_factory=list)
    babble_q: NDArray[np.float64] | None = field(default=None, repr=False)
    babble_x: NDArray[np.float64] | None = field(default=None, repr=False)

    def load(self) -> Any:
        """Build the teacher arm (:class:`~lpalfd.kinematics.arm.Arm` or ``BabbledArm``)."""
        from lpalfd.kinematics.registry import load_arm
        from lpalfd.kinematics.urdf import arm_from_urdf

        if self.kind == "human":
            human = load_arm("human")
            if self.joints and len(self.joints) > human.n_joints:
                # a pose task's teacher: the arm with its wrist (issue 27)
                from lpalfd.correspondence.pose import pose_teacher

                human = pose_teacher(human)
                if list(human.joint_names) != list(self.joints):
                    raise ConfigError(
                        f"teacher 'human': joints {list(self.joints)} are not the arm's "
                        f"{list(human.joint_names)}"
                    )
            return human
        if self.kind == "babbling":
            return self._babbled_arm()
        return arm_from_urdf(
            self.urdf_text, self.base, self.tip, active_joints=self.joints, name=self.name
        )

    def _babbled_arm(self) -> Any:
        from lpalfd.kinematics.learned import BabbledArm, learn_forward_model

        cached = self.__dict__.get("_arm")
        if cached is not None:
            return cached
        if self.babble_q is None or self.babble_x is None:
            raise ConfigError(f"teacher {self.name!r}: its babbling samples are missing")
        given = {k: v for k, v in self.params.items() if k in ("k", "degree")}
        if given:  # the user chose the local fits' parameters: exactly those
            arm = BabbledArm(
                self.babble_q, self.babble_x, joint_names=self.joints, name=self.name, **given
            )
        else:  # the same learned model as the robot's (deterministic: the same teacher
            # is rebuilt from the embedded babbling at transfer)
            arm = learn_forward_model(
                self.babble_q, self.babble_x, joint_names=self.joints, name=self.name
            )
        self.__dict__["_arm"] = arm
        return arm

    def arrays(self) -> dict[str, NDArray[np.float64]]:
        """The arrays a saved model embeds (the teacher's babbling), by name."""
        if self.kind != "babbling" or self.babble_q is None or self.babble_x is None:
            return {}
        return {"q": self.babble_q, "x": self.babble_x}

    def to_dict(self) -> dict[str, Any]:
        """JSON form (the URDF text is embedded so a saved model is self-contained; the
        babbling arrays are separate, see :meth:`arrays`)."""
        return {
            "kind": self.kind,
            "urdf_text": self.urdf_text,
            "urdf_path": self.urdf_path,
            "base": self.base,
            "tip": self.tip,
            "joints": self.joints,
            "name": self.name,
            "babbling_path": self.babbling_path,
            "params": self.params,
            "n_babbled": self.n_babbled,
        }

    @classmethod
    def from_dict(
        cls, d: dict[str, Any], arrays: dict[str, NDArray[np.float64]] | None = None
    ) -> TeacherSpec:
        """Inverse of :meth:`to_dict` (+ :meth:`arrays` for a babbling teacher)."""
        skip = {"babble_q", "babble_x"}
        spec = cls(**{k: d[k] for k in cls.__dataclass_fields__ if k in d and k not in skip})
        if spec.kind == "babbling":
            arrays = arrays or {}
            if "q" not in arrays or "x" not in arrays:
                raise FileFormatError("the teacher's babbling arrays are missing")
            n = len(spec.joints or [])
            spec.babble_q = np.asarray(arrays["q"], float).reshape(-1, n)
            spec.babble_x = np.asarray(arrays["x"], float).reshape(-1, 3)
        return spec
