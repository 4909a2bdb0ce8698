"""Public arm descriptions the project never saw, for benchmarks: a small registry.

Each :class:`ArmSpec` names a URDF of the ``example-robot-data`` package, the chain
(``base_link`` -> ``tip_link``), 4 active joints, the positions of the other joints
(``fixed_positions``), and a posture mapping from the shipped human arm
(``load_arm("human")``, docs/ARCHITECTURE.md), chosen as a user would (docs/teach-your-robot.md):
by reading the two chains and pairing each robot joint with the human joint that moves
the arm the same way (sign: same direction of motion; offset: keeps the mapped human home
inside the robot's limits, in a bent-elbow, non-singular posture).

``ArmSpec.pin_fk`` is an independent oracle: pinocchio's forward kinematics on the same
URDF (the tool point is the ``tip_link`` origin, expressed in ``base_link``).

API (kept stable; other benchmarks import it)::

    ARMS: dict[str, ArmSpec]          # "panda", "ur5", "xarm7", "jaco"
    spec.load() -> lpalfd.kinematics.arm.Arm        # the 4 active joints
    spec.mapping -> PostureMapping                  # human (4 joints) -> robot (4 joints)
    spec.home -> ndarray (4,)                       # f_post(human home)
    spec.pin_fk(q) -> ndarray (N, 3)                # q: (N, 4) active joints (or (4,))
    spec.pin_fk_full(q_full) -> ndarray (N, 3)      # q_full: pinocchio configurations (N, nq)
    spec.link_positions(q) -> ndarray (N, 3, 3)     # shoulder, elbow, tool points (pinocchio)

Run ``python bench/public_arms.py`` to print each arm's home, its tool point, and the
largest difference between lpalfd's FK and pinocchio's over random postures.
"""

from __future__ import annotations

import os
from dataclasses import dataclass, field
from functools import cached_property
from pathlib import Path
from typing import Any

import numpy as np
from numpy.typing import ArrayLike, NDArray

from lpalfd.correspondence.posture import PostureMapping
from lpalfd.kinematics.arm import Arm
from lpalfd.kinematics.registry import load_arm

__all__ = ["ARMS", "HUMAN_HOME", "REDUNDANT_ARMS", "ArmSpec", "robots_dir"]

#: The shipped human arm's default home posture (pitch, yaw, roll, elbow), radians.
HUMAN_HOME = np.array([0.3, 0.2, -0.5, 1.2])


def robots_dir() -> Path:
    """The ``robots/`` folder of the installed ``example-robot-data`` package."""
    import importlib.metadata as md

    dist = md.distribution("example-robot-data")
    for f in dist.files or []:
        s = str(f)
        if s.endswith("panda_description/urdf/panda.urdf"):
            return Path(dist.locate_file(f)).parents[2]
    raise FileNotFoundError("example-robot-data is not installed (pip install example-robot-data)")


@dataclass(frozen=True)
class ArmSpec:
    """One public arm: chain, active joints, posture mapping from the human arm.

    Attributes
    ----------
    name : str
    urdf : str
        Path relative to :func:`robots_dir`.
    base_link, tip_link : str
    active_joints : tuple of str (4)
    fixed_positions : dict
        The other joints of the chain (default 0; a joint whose 0 lies outside its
        limits must be given here).
    permutation, signs, offsets : tuples (4)
        ``robot[i] = signs[i] * human[permutation[i]] + offsets[i]``.
    elbow_link, shoulder_link : str
        Links whose origins give the elbow and shoulder points (posture metrics).
    note : str
        Why this mapping.
    """

    name: str
    urdf: str
    base_link: str
    tip_link: str
    active_joints: tuple[str, ...]
    permutation: tuple[int, ...]
    signs: tuple[float, ...]
    offsets: tuple[float, ...]
    shoulder_link: str
    elbow_link: str
    fixed_positions: dict[str, float] = field(default_factory=dict)
    note: str = ""

    # -------------------------------------------------------------- lpalfd side
    @property
    def path(self) -> str:
        """Absolute URDF path."""
        return os.fspath(robots_dir() / self.urdf)

    def load(self) -> Arm:
        """The lpalfd arm (4 active joints; the others at ``fixed_positions``)."""
        return load_arm(
            self.path,
            base_link=self.base_link,
            tip_link=self.tip_link,
            active_joints=self.active_joints,
            fixed_positions=dict(self.fixed_positions),
            name=self.name,
        )

    @property
    def mapping(self) -> PostureMapping:
        """Human (4 joints) -> robot (4 active joints; 5 for :data:`REDUNDANT_ARMS`) mapping."""
        return PostureMapping.from_permutation(
            self.permutation, self.signs, self.offsets, n_source=4, name=f"human->{self.name}"
        )

    @property
    def home(self) -> NDArray[np.float64]:
        """Robot home: ``f_post`` of the human home posture."""
        return self.mapping.forward(HUMAN_HOME[None, :])[0]

    # ----------------------------------------------------------- pinocchio side
    @cached_property
    def _pin(self) -> tuple[Any, Any, int, int, int, int, list[int], NDArray[np.float64]]:
        import pinocchio as pin

        model = pin.buildModelFromUrdf(self.path)
        data = model.createData()
        fid = {
            k: model.getFrameId(link)
            for k, link in (
                ("base", self.base_link),
                ("tip", self.tip_link),
                ("shoulder", self.shoulder_link),
                ("elbow", self.elbow_link),
            )
        }
        for k, v in fid.items():
            if v >= model.nframes:
                raise ValueError(f"{self.name}: link {k} not found by pinocchio")
        q0 = pin.neutral(model)
        for jname, val in self.fixed_positions.items():
            _set_joint(model, q0, jname, val)
        active = [model.getJointId(j) for j in self.active_joints]
        return model, data, fid["base"], fid["tip"], fid["shoulder"], fid["elbow"], active, q0

    def full_configuration(self, q: ArrayLike) -> NDArray[np.float64]:
        """Pinocchio configurations ``(N, nq)`` of active-joint postures ``(N, 4)``."""
        model, _, _, _, _, _, active, q0 = self._pin
        qa = np.atleast_2d(np.asarray(q, float))
        out = np.tile(q0, (qa.shape[0], 1))
        for c, jid in enumerate(active):
            j = model.joints[jid]
            if j.nq == 1:
                out[:, j.idx_q] = qa[:, c]
            else:  # continuous joint: (cos, sin)
                out[:, j.idx_q] = np.cos(qa[:, c])
                out[:, j.idx_q + 1] = np.sin(qa[:, c])
        return out

    def _frames(self, q_full: NDArray[np.float64], which: tuple[int, ...]) -> NDArray[np.float64]:
        import pinocchio as pin

        model, data, base, *_ = self._pin
        qf = np.atleast_2d(np.asarray(q_full, float))
        out = np.empty((qf.shape[0], len(which), 3))
        for i, qi in enumerate(qf):
            pin.framesForwardKinematics(model, data, qi)
            b = data.oMf[base]
            for c, f in enumerate(which):
                out[i, c] = b.rotation.T @ (data.oMf[f].translation - b.translation)
        return out

    def pin_fk_full(self, q_full: ArrayLike) -> NDArray[np.float64]:
        """Tool point ``(N, 3)`` (base frame) of pinocchio configurations ``(N, nq)``."""
        tip = self._pin[3]
        return self._frames(np.asarray(q_full, float), (tip,))[:, 0]

    def pin_fk(self, q: ArrayLike) -> NDArray[np.float64]:
        """Tool point ``(N, 3)`` (base frame) of active-joint postures ``(N, 4)`` or ``(4,)``."""
        single = np.ndim(q) == 1
        out = self.pin_fk_full(self.full_configuration(q))
        return out[0] if single else out

    def link_positions(self, q: ArrayLike) -> NDArray[np.float64]:
        """Shoulder, elbow and tool points ``(N, 3, 3)`` (base frame) by pinocchio."""
        _, _, _, tip, sh, el, _, _ = self._pin
        return self._frames(self.full_configuration(q), (sh, el, tip))


def _set_joint(model: Any, q: NDArray[np.float64], name: str, value: float) -> None:
    j = model.joints[model.getJointId(name)]
    if j.nq == 1:
        q[j.idx_q] = value
    else:
        q[j.idx_q], q[j.idx_q + 1] = np.cos(value), np.sin(value)


_HP = np.pi / 2

#: Human joints: 0 shoulder_pitch (+: arm down), 1 shoulder_yaw (+: out to the left),
#: 2 upper_arm_roll, 3 elbow_flex (+: flexion).
ARMS: dict[str, ArmSpec] = {
    "panda": ArmSpec(
        name="panda",
        urdf="panda_description/urdf/panda.urdf",
        base_link="panda_link0",
        tip_link="panda_link8",
        active_joints=("panda_joint1", "panda_joint2", "panda_joint3", "panda_joint4"),
        # j1 vertical yaw <- yaw; j2 shoulder pitch <- pitch (the Panda's 0 is arm up,
        # the human's is arm forward: +0.8 keeps home inside j2 <= 1.76); j3 upper-arm
        # roll <- roll; j4 elbow flexes with negative angles <- -elbow.
        permutation=(1, 0, 2, 3),
        signs=(1.0, 1.0, 1.0, -1.0),
        offsets=(0.0, 0.8, 0.0, 0.0),
        shoulder_link="panda_link2",
        elbow_link="panda_link4",
        note="7-DoF; wrist joints 5-7 held at 0",
    ),
    "ur5": ArmSpec(
        name="ur5",
        urdf="ur_description/urdf/ur5_robot.urdf",
        base_link="base_link",
        tip_link="wrist_3_link",
        active_joints=("shoulder_pan_joint", "shoulder_lift_joint", "elbow_joint", "wrist_1_joint"),
        # pan <- yaw; lift (negative raises the arm) <- pitch (-pi/2 + pitch: the arm
        # forward-down as the human's); elbow <- elbow; wrist 1 has no human counterpart
        # (the UR5 has no upper-arm roll): it is paired with the roll so the mapping stays
        # invertible, offset -pi/2 (wrist pointing down).
        permutation=(1, 0, 3, 2),
        signs=(1.0, 1.0, 1.0, 1.0),
        offsets=(0.0, -1.2, 0.0, -_HP),
        shoulder_link="shoulder_link",
        elbow_link="forearm_link",
        note="6-DoF; wrist 1 has no human counterpart; wrists 2-3 held at 0",
    ),
    "xarm7": ArmSpec(
        name="xarm7",
        urdf="xarm_description/urdf/xarm7.urdf",
        base_link="link_base",
        tip_link="link7",
        active_joints=("joint1", "joint2", "joint3", "joint4"),
        # Same structure as the Panda (yaw, pitch, roll, elbow), elbow positive.
        permutation=(1, 0, 2, 3),
        signs=(1.0, 1.0, 1.0, 1.0),
        offsets=(0.0, 0.5, 0.0, 0.0),
        shoulder_link="link2",
        elbow_link="link4",
        note="7-DoF; wrist joints 5-7 held at 0",
    ),
    "jaco": ArmSpec(
        name="jaco",
        urdf="kinova_description/robots/kinova.urdf",
        base_link="j2s6s200_link_base",
        tip_link="j2s6s200_end_effector",
        active_joints=(
            "j2s6s200_joint_1",
            "j2s6s200_joint_2",
            "j2s6s200_joint_3",
            "j2s6s200_joint_4",
        ),
        # Jaco2: j1 (axis -z) yaw <- -yaw; j2 shoulder (limits [0.82, 5.46]; pi/2 = upper arm
        # forward, smaller = down) <- pi/2 - pitch; j3 elbow (limits [0.33, 5.95]; pi =
        # straight) <- pi - elbow; j4 forearm roll <- upper-arm roll (no exact
        # counterpart). j5's 0 is outside its limits [0.52, 5.76]: held bent at 2.4 rad
        # so that j4 moves the tool point; j6 at 0.
        permutation=(1, 0, 3, 2),
        signs=(-1.0, -1.0, -1.0, 1.0),
        offsets=(0.0, _HP, np.pi, 0.0),
        shoulder_link="j2s6s200_link_2",
        elbow_link="j2s6s200_link_3",
        fixed_positions={"j2s6s200_joint_5": 2.4, "j2s6s200_joint_6": 0.0},
        note="6-DoF; joint 5 (0 outside its limits) held at 2.4 rad",
    ),
}


#: Arms with more active joints than the human's 4 (redundancy beyond the 3-D task): the
#: extra joint has no human counterpart; the mapping holds it at its offset (a zero row),
#: so ``f_post`` says where a human-like posture keeps it. Not in :data:`ARMS` (which
#: other benchmarks iterate expecting 4 joints).
REDUNDANT_ARMS: dict[str, ArmSpec] = {
    "panda5": ArmSpec(
        name="panda5",
        urdf="panda_description/urdf/panda.urdf",
        base_link="panda_link0",
        tip_link="panda_link8",
        active_joints=(
            "panda_joint1",
            "panda_joint2",
            "panda_joint3",
            "panda_joint4",
            "panda_joint5",
        ),
        permutation=(1, 0, 2, 3, 0),
        signs=(1.0, 1.0, 1.0, -1.0, 0.0),
        offsets=(0.0, 0.8, 0.0, 0.0, 0.0),
        shoulder_link="panda_link2",
        elbow_link="panda_link4",
        note="Panda with joint 5 (forearm roll) active too: held at 0 by the mapping",
    ),
}


def _check() -> None:
    rng = np.random.default_rng(0)
    print(f"{'arm':8s} {'home (rad)':34s} {'tool at home (m)':26s} {'|lpalfd-pin| max':>16s}  "
          "cond(J)")  # fmt: skip
    for name, spec in (ARMS | REDUNDANT_ARMS).items():
        arm = spec.load()
        home = spec.home
        inside = bool(np.all((home >= arm.lower) & (home <= arm.upper)))
        q = np.clip(home + rng.uniform(-0.6, 0.6, (200, home.size)), arm.lower, arm.upper)
        diff = np.abs(arm.fk(q) - spec.pin_fk(q)).max()
        cond = np.linalg.cond(arm.jacobian(home[None])[0])
        print(
            f"{name:8s} {np.round(home, 2)!s:34s} {np.round(arm.fk(home[None])[0], 3)!s:26s} "
            f"{diff:16.2e}  {cond:6.1f}{'' if inside else '  HOME OUTSIDE LIMITS'}"
        )


if __name__ == "__main__":
    _check()
