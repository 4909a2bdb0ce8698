"""Serial-chain arm model with batched forward kinematics, Jacobians and IK.

An :class:`Arm` is a chain of 1-DoF joints. Each joint has a fixed origin transform
(the URDF ``<origin xyz rpy>``; fixed joints are folded into the next origin) followed
by a rotation about (revolute) or a translation along (prismatic) a unit axis. Some
movable joints may be *held* at constants (``fixed_positions``); they are folded into
constant transforms at construction time, so the run-time cost only depends on the
number of *active* joints. A tool offset (in the tip link frame) gives the controlled
point.

Everything is vectorised over samples: the Python loops run over the handful of
joints (and over IK iterations), never over samples.

The inverse kinematics is a batched Levenberg-Marquardt (damped least squares) solver
with one adaptive damping factor per target. Each target starts from its own row of
``q0`` and is never restarted elsewhere: in the paper (Section 4.2, Fig. 8) the start
posture is how the IK is biased toward a posture similar to the other agent's, so the
solver must stay in the basin of that start.
"""

from __future__ import annotations

import dataclasses
from collections.abc import Mapping, Sequence
from dataclasses import dataclass, field
from typing import Any

import numpy as np
from numpy.typing import ArrayLike, NDArray

from lpalfd._checks import as_float_array, as_points
from lpalfd.exceptions import LpalfdError
from lpalfd.kinematics.base import IKResult, JointRangeMixin
from lpalfd.kinematics.solver import LMOptions, solve_lm, solve_pose_lm, start_postures
from lpalfd.taskspace import POSITION, TaskSpace

__all__ = [
    "Arm",
    "IKResult",
    "JointSpec",
    "transform_from_xyz_rpy",
    "warm_started_ik",
    "warm_started_ik_many",
]

FloatArray = NDArray[np.float64]

# Rows per block inside the forward pass: large enough to amortise numpy's per-call
# overhead, small enough that the (rows, 3, k) temporaries stay in cache.
_CHUNK = 4096

# IK stall escape: joints stuck at a limit are moved this far inward (rad or m, at most
# 5 % of the range), at most this many times per target.
_NUDGE = 0.05
_MAX_NUDGES = 3


def transform_from_xyz_rpy(xyz: ArrayLike = (0.0, 0.0, 0.0), rpy: ArrayLike = (0.0, 0.0, 0.0)):
    """Homogeneous 4x4 transform of a URDF ``<origin xyz=... rpy=...>``.

    URDF uses fixed-axis roll-pitch-yaw: ``R = Rz(yaw) @ Ry(pitch) @ Rx(roll)``.

    Parameters
    ----------
    xyz : array_like, shape (3,)
        Translation in metres.
    rpy : array_like, shape (3,)
        Roll, pitch, yaw in radians.

    Returns
    -------
    numpy.ndarray, shape (4, 4)
    """
    x = as_float_array(xyz, "xyz", ndim=1, n_cols=3)
    r, p, y = as_float_array(rpy, "rpy", ndim=1, n_cols=3)
    cr, sr, cp, sp, cy, sy = np.cos(r), np.sin(r), np.cos(p), np.sin(p), np.cos(y), np.sin(y)
    rot = np.array(
        [
            [cy * cp, cy * sp * sr - sy * cr, cy * sp * cr + sy * sr],
            [sy * cp, sy * sp * sr + cy * cr, sy * sp * cr - cy * sr],
            [-sp, cp * sr, cp * cr],
        ]
    )
    out = np.eye(4)
    out[:3, :3] = rot
    out[:3, 3] = x
    return out


def _skew(a: FloatArray) -> FloatArray:
    return np.array([[0.0, -a[2], a[1]], [a[2], 0.0, -a[0]], [-a[1], a[0], 0.0]])


def _axis_transform(axis: FloatArray, kind: str, value: float) -> FloatArray:
    """4x4 transform of a joint's motion (rotation about / translation along ``axis``)."""
    out = np.eye(4)
    if kind == "prismatic":
        out[:3, 3] = axis * value
    else:
        k = _skew(axis)
        out[:3, :3] = np.eye(3) + np.sin(value) * k + (1.0 - np.cos(value)) * (k @ k)
    return out


@dataclass(frozen=True)
class JointSpec:
    """One movable joint of a serial chain.

    Parameters
    ----------
    name : str
        Joint name (unique in the chain).
    origin : numpy.ndarray, shape (4, 4)
        Fixed transform from the previous movable joint's child frame (or the base
        frame) to this joint's frame, with any fixed joints in between folded in.
    axis : numpy.ndarray, shape (3,)
        Motion axis in the joint frame; normalised on construction.
    kind : {"revolute", "prismatic"}
        Joint type (URDF ``continuous`` is a revolute joint with wide limits).
    lower, upper : float
        Joint limits (rad or m).
    """

    name: str
    origin: FloatArray
    axis: FloatArray
    kind: str = "revolute"
    lower: float = -np.pi
    upper: float = np.pi

    def __post_init__(self) -> None:
        origin = as_float_array(self.origin, f"origin of joint {self.name!r}", ndim=2)
        if origin.shape != (4, 4):
            raise LpalfdError(f"origin of joint {self.name!r} must be 4x4, got {origin.shape}")
        axis = as_float_array(self.axis, f"axis of joint {self.name!r}", ndim=1, n_cols=3)
        norm = float(np.linalg.norm(axis))
        if norm < 1e-12:
            raise LpalfdError(f"axis of joint {self.name!r} must be non-zero, got {axis}")
        if self.kind not in ("revolute", "prismatic"):
            raise LpalfdError(
                f"kind of joint {self.name!r} must be 'revolute' or 'prismatic', got {self.kind!r}"
            )
        lo, hi = float(self.lower), float(self.upper)
        if not (np.isfinite(lo) and np.isfinite(hi)) or lo > hi:
            raise LpalfdError(f"limits of joint {self.name!r} must be finite with lower <= upper")
        object.__setattr__(self, "origin", origin)
        object.__setattr__(self, "axis", axis / norm)
        object.__setattr__(self, "lower", lo)
        object.__setattr__(self, "upper", hi)


@dataclass
class _Stage:
    """Precomputed constants of one active joint (see :meth:`Arm._forward`)."""

    prismatic: bool
    # Columns multiplied by the previous rotation in one GEMM:
    # [t (origin translation), R_o a (axis), rotation/tool terms ...].
    cols: FloatArray = field(repr=False)
    # The same, transposed, for the component-major GEMM ``cols.T @ R[a]``.
    cols_t: FloatArray = field(init=False, repr=False)

    def __post_init__(self) -> None:
        self.cols_t = np.ascontiguousarray(self.cols.T)


class Arm(JointRangeMixin):
    """A serial arm with batched FK, Jacobian and damped-least-squares IK.

    Parameters
    ----------
    joints : sequence of JointSpec
        The movable joints of the chain from base to tip, in order.
    tip_transform : array_like, shape (4, 4), optional
        Fixed transform from the last joint's child frame to the tip link frame (the
        folded fixed joints after the last movable joint). Identity by default.
    active_joints : sequence of str, optional
        Names of the joints that form the configuration ``q``, in chain order.
        Default: all joints.
    fixed_positions : mapping of str to float, optional
        Constant positions of the inactive joints (default 0 for each). Must be within
        the joint's limits.
    tool_offset : array_like, shape (3,), optional
        Tool point in the tip link frame (default: the tip link origin).
    home : array_like, shape (n,), optional
        A default home posture of the active joints (within limits).
    name : str
        A name for messages and the registry.
    base_link, tip_link : str, optional
        Names of the links the chain spans (informational).

    Attributes
    ----------
    name : str
    joint_names : tuple of str
        The active joints, in order (the columns of ``q``).
    n_joints : int
    lower, upper : numpy.ndarray, shape (n,)
        Limits of the active joints.
    home : numpy.ndarray or None
    fixed_positions : dict of str to float
        Positions the inactive joints are held at.
    tool_offset : numpy.ndarray, shape (3,)
    point_names : tuple of str
        Labels of the points returned by :meth:`link_positions`: the origin of each
        active joint, then ``"tool"``.

    Notes
    -----
    Inactive joints are folded into constant transforms, so :meth:`link_positions`
    returns ``n_joints + 1`` points: each active joint's origin (expressed in the base
    frame), then the tool point.
    """

    #: What :meth:`fk` returns: the tool point's position (issue 27: one task-space type).
    task_space: TaskSpace = POSITION

    def __init__(
        self,
        joints: Sequence[JointSpec],
        *,
        tip_transform: ArrayLike | None = None,
        active_joints: Sequence[str] | None = None,
        fixed_positions: Mapping[str, float] | None = None,
        tool_offset: ArrayLike | None = None,
        home: ArrayLike | None = None,
        name: str = "arm",
        base_link: str | None = None,
        tip_link: str | None = None,
    ) -> None:
        joints = list(joints)
        if not joints or not all(isinstance(j, JointSpec) for j in joints):
            raise LpalfdError("joints must be a non-empty sequence of JointSpec")
        names = [j.name for j in joints]
        if len(set(names)) != len(names):
            raise LpalfdError(f"joint names must be unique, got {names}")
        if active_joints is None:
            active = list(names)
        else:
            if isinstance(active_joints, str):
                raise LpalfdError("active_joints must be a sequence of joint names, not a string")
            active = list(active_joints)
            unknown = [a for a in active if a not in names]
            if unknown:
                raise LpalfdError(
                    f"active_joints {unknown} are not movable joints of the chain; "
                    f"movable joints: {names}"
                )
            if len(set(active)) != len(active):
                raise LpalfdError(f"active_joints has duplicates: {active}")
            order = [names.index(a) for a in active]
            if order != sorted(order):
                raise LpalfdError(
                    f"active_joints must be in chain order (base to tip): {[names[i] for i in sorted(order)]}"
                )
        if not active:
            raise LpalfdError("active_joints must name at least one joint")
        fixed = dict(fixed_positions or {})
        for key, value in fixed.items():
            if key not in names:
                raise LpalfdError(
                    f"fixed_positions names {key!r}, which is not a movable joint of the chain; "
                    f"movable joints: {names}"
                )
            if key in active:
                raise LpalfdError(f"fixed_positions names {key!r}, which is an active joint")
            j = joints[names.index(key)]
            v = float(as_float_array(value, f"fixed_positions[{key!r}]", ndim=0))
            if not j.lower - 1e-12 <= v <= j.upper + 1e-12:
                raise LpalfdError(
                    f"fixed_positions[{key!r}] = {v} is outside the joint limits "
                    f"[{j.lower}, {j.upper}]"
                )
            fixed[key] = v
        held = {n: fixed.get(n, 0.0) for n in names if n not in active}
        for key, v in held.items():
            j = joints[names.index(key)]
            if not j.lower - 1e-12 <= v <= j.upper + 1e-12:
                raise LpalfdError(
                    f"inactive joint {key!r} is held at {v}, outside its limits "
                    f"[{j.lower}, {j.upper}]; give fixed_positions[{key!r}]"
                )
        tool = (
            np.zeros(3)
            if tool_offset is None
            else as_float_array(tool_offset, "tool_offset", ndim=1, n_cols=3)
        )
        tip = np.eye(4)
        if tip_transform is not None:
            tip = as_float_array(tip_transform, "tip_transform", ndim=2)
            if tip.shape != (4, 4):
                raise LpalfdError(f"tip_transform must be 4x4, got {tip.shape}")

        self.name = str(name)
        self.base_link = base_link
        self.tip_link = tip_link
        self.joint_names: tuple[str, ...] = tuple(active)
        self.n_joints = len(active)
        self.fixed_positions: dict[str, float] = held
        self.tool_offset = tool
        self.joints: tuple[JointSpec, ...] = tuple(joints)
        act = [joints[names.index(a)] for a in active]
        self.lower = np.array([j.lower for j in act])
        self.upper = np.array([j.upper for j in act])
        self.lower.setflags(write=False)
        self.upper.setflags(write=False)
        self.point_names: tuple[str, ...] = (*self.joint_names, "tool")

        # Fold fixed structure: the constant transform before each active joint
        # (everything since the previous active joint's motion) and after the last one.
        origins: list[FloatArray] = []
        acc = np.eye(4)
        for j in joints:
            if j.name in held:
                acc = acc @ j.origin @ _axis_transform(j.axis, j.kind, held[j.name])
            else:
                origins.append(acc @ j.origin)
                acc = np.eye(4)
        acc = acc @ tip
        t_tool = acc[:3, :3] @ tool + acc[:3, 3]
        self._t_tool = t_tool
        self._tip_rot = acc[:3, :3].copy()  # the tool frame's orientation in the last joint's
        self._axes = tuple(j.axis for j in act)
        self._kinds = tuple(j.kind for j in act)
        self._origins = origins

        # Per stage: columns to multiply by the previous rotation R_{i-1} in one GEMM.
        # A revolute joint i has R_i = R_{i-1} R_o (P + c (I - P) + s K) with P = a a^T,
        # K = [a]_x, so R_i = R_{i-1} B0 + c R_{i-1} B1 + s R_{i-1} B2. The last stage
        # only needs R_n t_tool, so it carries B0 t, B1 t, B2 t instead of full matrices.
        stages: list[_Stage] = []
        for i, (j, o) in enumerate(zip(act, origins, strict=True)):
            ro, to = o[:3, :3], o[:3, 3]
            a = j.axis
            last = i == self.n_joints - 1
            if j.kind == "revolute":
                p = np.outer(a, a)
                b0, b1, b2 = ro @ p, ro @ (np.eye(3) - p), ro @ _skew(a)
                rot = (
                    np.stack([b0 @ t_tool, b1 @ t_tool, b2 @ t_tool], axis=1)
                    if last
                    else np.concatenate([b0, b1, b2], axis=1)
                )
            else:
                rot = (ro @ t_tool)[:, None] if last else ro
            cols = np.concatenate([to[:, None], (ro @ a)[:, None], rot], axis=1)
            stages.append(_Stage(prismatic=j.kind == "prismatic", cols=np.ascontiguousarray(cols)))
        self._stages = stages

        self.home: FloatArray | None = None
        if home is not None:
            h = self.check_limits(
                as_float_array(home, "home", ndim=1, n_cols=self.n_joints), "home"
            )
            h = h.copy()
            h.setflags(write=False)
            self.home = h

    # ------------------------------------------------------------------ helpers
    def __repr__(self) -> str:
        return (
            f"Arm(name={self.name!r}, joint_names={self.joint_names}, "
            f"tool_offset={self.tool_offset.tolist()})"
        )

    def _forward(self, q: FloatArray, want_axes: bool) -> tuple[FloatArray, FloatArray | None]:
        """Points (n+1, 3, N) and, optionally, world joint axes (n, 3, N); no validation.

        Component-major ("structure of arrays") layout: every elementwise operation then
        runs over a contiguous row of samples, which is several times faster in numpy
        than operating on stacks of 3x3 matrices.
        """
        n_samples, n = q.shape
        pts = np.empty((n + 1, 3, n_samples))
        axes = np.empty((n, 3, n_samples)) if want_axes else None
        qt = np.ascontiguousarray(q.T)
        for start in range(0, n_samples, _CHUNK):
            sl = slice(start, min(start + _CHUNK, n_samples))
            self._forward_block(qt[:, sl], pts[:, :, sl], None if axes is None else axes[:, :, sl])
        return pts, axes

    def _forward_block(self, qt: FloatArray, pts: FloatArray, axes: FloatArray | None) -> None:
        m = qt.shape[1]
        rot: FloatArray | None = None  # R_{i-1} as (3, 3, m); None: identity (base frame)
        frame = np.zeros((3, 1))  # origin of the previous child frame, (3, m)
        n_stages = len(self._stages)
        for i, st in enumerate(self._stages):
            if rot is None:
                mcols = st.cols[:, :, None]  # (3, k, 1), broadcasts over samples
            else:
                # out[a, k, :] = sum_j R[a, j, :] cols[j, k]: three (k, 3) @ (3, m) GEMMs.
                mcols = np.matmul(st.cols_t, rot)
            p = frame + mcols[:, 0]
            z = mcols[:, 1]
            pts[i] = p
            if axes is not None:
                axes[i] = z
            qi = qt[i]
            last = i == n_stages - 1
            if st.prismatic:
                frame = p + z * qi
                if last:
                    pts[i + 1] = frame + mcols[:, 2]
                else:
                    rot = np.broadcast_to(mcols[:, 2:5], (3, 3, m))
            else:
                c = np.cos(qi)
                s = np.sin(qi)
                frame = p
                if last:
                    pts[i + 1] = p + mcols[:, 2] + c * mcols[:, 3] + s * mcols[:, 4]
                else:
                    rot = mcols[:, 2:5] + c * mcols[:, 5:8] + s * mcols[:, 8:11]

    def fk_jac(self, q: FloatArray) -> tuple[FloatArray, FloatArray]:
        """Tool points ``(N, 3)`` and Jacobians ``(N, 3, n)`` of valid postures ``(N, n)``,
        without validation: the solver's inner call (:func:`~lpalfd.kinematics.solver.
        solve_lm`), for callers that validated their input once."""
        return self._fk_jac(q)

    def _fk_jac(self, q: FloatArray) -> tuple[FloatArray, FloatArray]:
        """Tool points (N, 3) and Jacobians (N, 3, n); no validation."""
        pts, axes = self._forward(q, True)
        assert axes is not None
        tool = pts[-1]
        jac = np.empty((3, self.n_joints, q.shape[0]))
        for i, kind in enumerate(self._kinds):
            z = axes[i]
            if kind == "prismatic":
                jac[:, i] = z
            else:
                d = tool - pts[i]
                jac[0, i] = z[1] * d[2] - z[2] * d[1]
                jac[1, i] = z[2] * d[0] - z[0] * d[2]
                jac[2, i] = z[0] * d[1] - z[1] * d[0]
        return np.ascontiguousarray(tool.T), np.ascontiguousarray(jac.transpose(2, 0, 1))

    def fk(self, q: ArrayLike) -> FloatArray:
        """Tool point in the base frame.

        Parameters
        ----------
        q : array_like, shape (N, n) or (n,)
            Joint values of the active joints (not checked against the limits).

        Returns
        -------
        numpy.ndarray, shape (N, 3) (or (3,) for a 1-D ``q``)
        """
        arr, single = self._as_q(q, "q")
        tool = np.ascontiguousarray(self._forward(arr, False)[0][-1].T)
        return tool[0] if single else tool

    def fk_pose(self, q: ArrayLike) -> tuple[FloatArray, FloatArray]:
        """The tool frame in the base frame: its point and its orientation.

        The tool point equals :meth:`fk` (to round-off); the orientation is that of the
        tip link (``tool_offset`` only moves the point). Plain 4x4 chaining per joint
        (Rodrigues' formula): for pose tasks (issue 27), not on the position chain's hot
        path.

        Parameters
        ----------
        q : array_like, shape (N, n) or (n,)

        Returns
        -------
        position : numpy.ndarray, shape (N, 3) (or (3,))
        rotation : numpy.ndarray, shape (N, 3, 3) (or (3, 3))
            Columns: the tip frame's axes in the base frame.
        """
        arr, single = self._as_q(q, "q")
        pos, rot = self._pose_chain(arr)
        return (pos[0], rot[0]) if single else (pos, rot)

    def _pose_chain(
        self, arr: FloatArray, axes: FloatArray | None = None, origins: FloatArray | None = None
    ) -> tuple[FloatArray, FloatArray]:
        """:meth:`fk_pose` on valid ``(N, n)`` postures; with ``axes`` / ``origins``
        (``(N, n, 3)`` each) also each joint's world axis and origin, written into them."""
        m = arr.shape[0]
        rot = np.broadcast_to(np.eye(3), (m, 3, 3)).copy()
        pos = np.zeros((m, 3))
        for i, (o, a, kind) in enumerate(zip(self._origins, self._axes, self._kinds, strict=True)):
            pos = pos + rot @ o[:3, 3]
            rot = rot @ o[:3, :3]
            qi = arr[:, i]
            z = rot @ a
            if axes is not None and origins is not None:
                axes[:, i], origins[:, i] = z, pos
            if kind == "prismatic":
                pos = pos + z * qi[:, None]
            else:
                k = _skew(a)
                s, c = np.sin(qi)[:, None, None], np.cos(qi)[:, None, None]
                rot = rot @ (np.eye(3) + s * k + (1.0 - c) * (k @ k))
        pos = pos + rot @ self._t_tool
        return pos, rot @ self._tip_rot

    def fk_pose_jac(self, q: FloatArray) -> tuple[FloatArray, FloatArray, FloatArray]:
        """Tool points ``(N, 3)``, tool frame orientations ``(N, 3, 3)`` and geometric
        Jacobians ``(N, 6, n)`` (rows: linear velocity of the tool point, then angular
        velocity, base frame) of valid postures, without validation: the pose solver's
        inner call (:func:`~lpalfd.kinematics.solver.solve_pose_lm`). One pass of the
        frame chain gives all three."""
        m, n = q.shape
        axes, origins = np.empty((m, n, 3)), np.empty((m, n, 3))
        pos, rot = self._pose_chain(q, axes, origins)
        jac = np.zeros((m, 6, n))
        for i, kind in enumerate(self._kinds):
            if kind == "prismatic":
                jac[:, :3, i] = axes[:, i]
            else:  # z_i x (p_tool - p_i), and the tool turns about z_i
                jac[:, :3, i] = np.cross(axes[:, i], pos - origins[:, i])
                jac[:, 3:, i] = axes[:, i]
        return pos, rot, jac

    def ik_pose(
        self,
        points: ArrayLike,
        rotations: ArrayLike,
        q0: ArrayLike | None = None,
        *,
        weight: float = 0.1,
        tol: float = 1e-6,
        max_iter: int = 200,
        damping: float = 1e-3,
        max_step: float = 0.5,
        check_every: int = 0,
        min_progress: float = 0.02,
        stall_above: float = 0.0,
    ) -> IKResult:
        """Batched pose IK: the tool point at ``points`` and the tool frame at ``rotations``.

        The same Levenberg-Marquardt driver as :meth:`ik`
        (:func:`~lpalfd.kinematics.solver.solve_pose_lm`), each target from its own
        start, no restarts. An arm with fewer than 6 joints reaches most poses only
        approximately: the residual says how far.

        Parameters
        ----------
        points : array_like, shape (M, 3) or (3,)
        rotations : array_like, shape (M, 3, 3) or (3, 3)
            Target orientations (columns: the tool frame's axes in the base frame).
        q0 : array_like, shape (M, n) or (n,), optional
            Start postures; default :attr:`home` or the middle of the limits.
        weight : float
            Metres per radian: the orientation error's weight in the residual.
        tol, max_iter, damping, max_step
            As :meth:`ik`; ``tol`` applies to ``sqrt(|dp|^2 + (weight * angle)^2)``.
        check_every, min_progress, stall_above
            The stall check of :class:`~lpalfd.kinematics.solver.LMOptions` (off by
            default): for a caller that discards the targets not reached.

        Returns
        -------
        IKResult
            ``residual``: that weighted error (m).
        """
        x = as_points(points, "points", 3)
        m = x.shape[0]
        r = as_float_array(rotations, "rotations").reshape(-1, 3, 3)
        if r.shape[0] != m:
            raise LpalfdError(f"{m} target points but {r.shape[0]} target rotations")
        gram = r @ np.swapaxes(r, 1, 2)
        if np.max(np.abs(gram - np.eye(3))) > 1e-6 or np.any(np.linalg.det(r) < 0):
            raise LpalfdError("rotations must be proper rotation matrices (R R^T = I, det 1)")
        opt = self.lm_options(tol=tol, max_iter=max_iter, damping=damping, max_step=max_step)
        if check_every:
            opt = dataclasses.replace(
                opt, check_every=check_every, min_progress=min_progress, stall_above=stall_above
            )
        default = self.home if self.home is not None else 0.5 * (self.lower + self.upper)
        q = start_postures(q0, m, self.n_joints, default)
        return solve_pose_lm(
            self.fk_pose_jac, x, r, q, self.lower, self.upper, opt, weight=weight
        ).ik_result()

    def link_positions(self, q: ArrayLike) -> FloatArray:
        """Origins of the active joints, then the tool point, in the base frame.

        Parameters
        ----------
        q : array_like, shape (N, n) or (n,)

        Returns
        -------
        numpy.ndarray, shape (N, n + 1, 3) (or (n + 1, 3) for a 1-D ``q``)
            Labelled by :attr:`point_names`.
        """
        arr, single = self._as_q(q, "q")
        pts = np.ascontiguousarray(self._forward(arr, False)[0].transpose(2, 0, 1))
        return pts[0] if single else pts

    def jacobian(self, q: ArrayLike) -> FloatArray:
        """Positional Jacobian of the tool point, ``d fk / d q``.

        Analytic: column ``i`` is ``z_i x (p_tool - p_i)`` for a revolute joint and
        ``z_i`` for a prismatic one (``z_i`` the joint axis in the base frame, ``p_i``
        the joint origin).

        Parameters
        ----------
        q : array_like, shape (N, n) or (n,)

        Returns
        -------
        numpy.ndarray, shape (N, 3, n) (or (3, n) for a 1-D ``q``)
        """
        arr, single = self._as_q(q, "q")
        jac = self._fk_jac(arr)[1]
        return jac[0] if single else jac

    # ---------------------------------------------------------------------- IK
    def ik(
        self,
        targets: ArrayLike,
        q0: ArrayLike | None = None,
        *,
        tol: float = 1e-6,
        max_iter: int = 100,
        damping: float = 1e-3,
        max_step: float = 0.5,
    ) -> IKResult:
        """Batched position IK (Levenberg-Marquardt with per-target adaptive damping).

        Each target starts from its own row of ``q0`` and stays in that basin (no
        random restarts): the start posture is how callers bias the solution toward a
        similar posture (paper Section 4.2). Steps are clipped to the joint limits; a
        joint at a limit that the step pushes further out is frozen for that step so
        the remaining joints still make progress.

        Parameters
        ----------
        targets : array_like, shape (M, 3) or (3,)
            Tool points in the base frame.
        q0 : array_like, shape (M, n) or (n,), optional
            Start postures (one per target, or one for all). Values outside the joint
            limits are clipped into them (a start is only a guess). Default:
            :attr:`home` if set, else the middle of the limits.
        tol : float
            Success threshold on the position error, metres.
        max_iter : int
            Maximum LM iterations.
        damping : float
            Initial damping factor (m^2); adapted per target (x1/3 after a successful
            step, x5 after a rejected one).
        max_step : float
            Largest joint change per iteration (rad or m); longer steps are scaled
            down, which keeps the solver close to the start posture's branch.

        Returns
        -------
        IKResult
            ``converged`` is False (with the residual reported) for targets that are
            out of reach or not solved within ``max_iter``; ``q`` is then the best
            posture found.
        """
        x = as_points(targets, "targets", self.task_space.dim)
        m = x.shape[0]
        opt = self.lm_options(tol=tol, max_iter=max_iter, damping=damping, max_step=max_step)
        default = self.home if self.home is not None else 0.5 * (self.lower + self.upper)
        q = start_postures(q0, m, self.n_joints, default)
        return solve_lm(self._fk_jac, x, q, self.lower, self.upper, opt).ik_result()

    def lm_options(
        self,
        *,
        tol: float = 1e-6,
        max_iter: int = 100,
        damping: float = 1e-3,
        max_step: float = 0.5,
    ) -> LMOptions:
        """The :class:`~lpalfd.kinematics.solver.LMOptions` :meth:`ik` runs with.

        The arm's extra: up to 3 nudges of joints stalled at a limit (see
        :mod:`lpalfd.kinematics.solver`). :func:`warm_started_ik` solves with these.
        """
        return LMOptions(
            tol=float(tol),
            max_iter=int(max_iter),
            damping=float(damping),
            max_step=float(max_step),
            max_nudges=_MAX_NUDGES,
            nudge=_NUDGE,
        )

    def ik_trajectory(self, path: ArrayLike, q0: ArrayLike | None = None, **kw) -> IKResult:
        """IK along a path, each point warm-started from the previous solution.

        Warm-starting keeps consecutive solutions on the same branch, so the joint
        trajectory is continuous wherever the path is reachable.

        Parameters
        ----------
        path : array_like, shape (T, 3)
            Tool points in the base frame.
        q0 : array_like, shape (n,), optional
            Start posture for the first point (clipped into the limits). Default:
            :attr:`home`, else the middle of the limits.
        **kw
            ``tol``, ``max_iter``, ``damping``, ``max_step`` as in :meth:`ik`.

        Returns
        -------
        IKResult
            One row per path point.
        """
        x = self.task_space.check(path, "path")
        unknown = set(kw) - {"tol", "max_iter", "damping", "max_step"}
        if unknown:
            raise LpalfdError(f"unknown keyword argument(s) for ik_trajectory: {sorted(unknown)}")
        if q0 is None:
            start = self.home if self.home is not None else 0.5 * (self.lower + self.upper)
        else:
            start = as_float_array(q0, "q0", ndim=1, n_cols=self.n_joints)
        q, res, conv, n_iter = warm_started_ik(self, x[None], start, **kw)
        return IKResult(q=q[0], residual=res[0], converged=conv[0], n_iter=n_iter)


def warm_started_ik(
    arm: Any,
    paths: FloatArray,
    q_start: ArrayLike,
    *,
    carry_damping: bool = False,
    **ik_kw: Any,
) -> tuple[FloatArray, FloatArray, NDArray[np.bool_], int]:
    """Trajectory IK for ``K`` paths of ``T`` points at once, warm-started point by point.

    Point ``t`` of every path is solved from the solutions of point ``t - 1`` (sequential
    by nature: it keeps consecutive solutions on one branch, so the joint paths are
    continuous wherever the paths are reachable); the first point starts from
    ``q_start`` (``(n,)`` or ``(K, n)``, clipped into the arm's limits). Serves
    :meth:`Arm.ik_trajectory`, the learned arm's and :func:`lpalfd.experiments.setup.trace`.
    Solving many paths in one call is much cheaper than one call per path (the Python
    cost is per point, the numpy cost per point and path).

    Models with ``lm_options(**ik_kw)`` and ``_fk_jac`` (:class:`Arm`) are solved by
    :func:`~lpalfd.kinematics.solver.solve_lm` directly (no per-point validation);
    others through their ``ik(targets, q0, **ik_kw)``.

    Parameters
    ----------
    carry_damping : bool
        Start each point's LM damping from the damping the previous point of the same
        path ended with (at most the initial ``damping``), instead of from ``damping``.
        On the letters it saves about 10 % of the iterations at the same convergence;
        on hard paths (near the limits) it converges less often and is slower (unreached
        points need more rejected steps to stall), so it is off by default (see
        bench/bench_kinematics.py). Only with the fast path.
    **ik_kw
        ``tol``, ``max_iter``, ``damping``, ``max_step`` as in the model's ``ik``.

    Returns
    -------
    q : (K, T, n)
    residual : (K, T)
    converged : (K, T) bool
    n_iter : int
        The largest iteration count of any point.
    """
    k, t_len, _ = paths.shape
    q_prev = arm.clip(np.broadcast_to(np.asarray(q_start, float), (k, arm.n_joints)).copy())
    q_out = np.empty((k, t_len, arm.n_joints))
    res_out = np.empty((k, t_len))
    conv_out = np.empty((k, t_len), dtype=bool)
    n_iter = 0
    fast = hasattr(arm, "lm_options") and hasattr(arm, "_fk_jac")
    if fast:
        opt = arm.lm_options(**ik_kw)
        fk_jac, lo, hi = arm._fk_jac, arm.lower, arm.upper
        targets = np.ascontiguousarray(paths, dtype=float)
        lam = None
        for t in range(t_len):
            r = solve_lm(fk_jac, targets[:, t], q_prev, lo, hi, opt, damping=lam)
            q_out[:, t], res_out[:, t], conv_out[:, t] = r.q, r.residual, r.converged
            n_iter = max(n_iter, r.n_iter)
            q_prev = r.q
            if carry_damping:
                # A stalled point (huge damping) must not slow the next one down.
                lam = np.minimum(r.damping, opt.damping)
        return q_out, res_out, conv_out, n_iter
    for t in range(t_len):
        r = arm.ik(paths[:, t], q_prev, **ik_kw)
        q_out[:, t], res_out[:, t], conv_out[:, t] = r.q, r.residual, r.converged
        n_iter = max(n_iter, r.n_iter)
        q_prev = r.q
    return q_out, res_out, conv_out, n_iter


def warm_started_ik_many(
    arm: Any, paths: Sequence[ArrayLike], q_start: ArrayLike, **ik_kw: Any
) -> list[tuple[FloatArray, FloatArray, NDArray[np.bool_]]]:
    """:func:`warm_started_ik` for many paths of possibly different lengths, batched.

    The cost of a trajectory IK is mostly Python per point, so paths are grouped by
    length and each group is solved in one batch (the 130 letter demonstrations of the
    paper: 26x fewer LM loops than one call per letter). Each path is solved exactly as
    alone (the targets of a batch are independent).

    Parameters
    ----------
    paths : sequence of array_like
        ``P`` paths, each ``(T_i, 3)``.
    q_start : array_like
        ``(n,)`` for all, or ``(P, n)``: each path's start posture.
    **ik_kw
        As in :func:`warm_started_ik`.

    Returns
    -------
    list of (q (T_i, n), residual (T_i,), converged (T_i,))
        One per path, in order.
    """
    ps = [as_float_array(p, f"paths[{i}]", ndim=2, n_cols=3) for i, p in enumerate(paths)]
    starts = np.broadcast_to(np.asarray(q_start, float), (len(ps), arm.n_joints))
    out: list[Any] = [None] * len(ps)
    by_len: dict[int, list[int]] = {}
    for i, p in enumerate(ps):
        by_len.setdefault(p.shape[0], []).append(i)
    for members in by_len.values():
        q, res, conv, _ = warm_started_ik(
            arm, np.stack([ps[i] for i in members]), starts[members], **ik_kw
        )
        for j, i in enumerate(members):
            out[i] = (q[j], res[j], conv[j])
    return out
