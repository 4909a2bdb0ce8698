"""A stand-in for the pose forward model learned from babbling (tests and bench only).

``BabbledArm(q, x, task_space=PoseSpace())`` (issue 27 step 2, another helper's work)
returns raw pose features ``(N, 12)`` and their Jacobians ``(N, 12, n)`` from
``fk_jac``, ``predict(q) -> (x, jac, position uncertainty m)`` and
``predict_pose(q) -> (x, jac, unc_m, unc_rad)``. Until it exists, refinement and the
error estimate are developed against this: the analytic :class:`~lpalfd.kinematics.arm.Arm`
(:meth:`~lpalfd.kinematics.arm.Arm.fk_pose_jac`) converted to PoseSpace features, with
the attributes refine/estimate use (``lower``, ``upper``, ``n_joints``, ``clip``,
``distance_to_babbling``, ``spacing``, ``task_space``, ``effective_tol``, ``lm_options``).

``bias_rad`` turns every predicted orientation by a fixed rotation about ``bias_axis``
(a model that is wrong about the orientation while claiming ``unc_rad``): what the
estimate cannot know.
"""

from __future__ import annotations

import numpy as np
from scipy.spatial import cKDTree
from scipy.spatial.transform import Rotation

from lpalfd.kinematics.arm import Arm
from lpalfd.kinematics.base import JointRangeMixin
from lpalfd.kinematics.solver import LMOptions
from lpalfd.taskspace.pose import PoseSpace


def _skew(w: np.ndarray) -> np.ndarray:
    """(..., 3) -> (..., 3, 3) cross-product matrices."""
    z = np.zeros(w.shape[:-1])
    return np.stack(
        [
            np.stack([z, -w[..., 2], w[..., 1]], -1),
            np.stack([w[..., 2], z, -w[..., 0]], -1),
            np.stack([-w[..., 1], w[..., 0], z], -1),
        ],
        -2,
    )


class PoseStandIn(JointRangeMixin):
    """An analytic arm seen through the pose-model interface of the learned model.

    Parameters
    ----------
    arm : Arm
        Every joint of its chain active.
    lower, upper : array_like (n,)
        The "babbled" joint ranges.
    unc_m, unc_rad : float
        The claimed per-sample uncertainty (constant).
    bias_rad : float
        A fixed rotation of every predicted orientation (the model is wrong there).
    n_babble : int
        Uniform samples in the box, for ``distance_to_babbling`` / ``spacing``.
    """

    _RANGE = "babbled range"

    def __init__(
        self,
        arm: Arm,
        lower: np.ndarray,
        upper: np.ndarray,
        *,
        unc_m: float = 2e-4,
        unc_rad: float = 2e-3,
        bias_rad: float = 0.0,
        bias_axis: tuple[float, float, float] = (0.0, 0.0, 1.0),
        n_babble: int = 3000,
        seed: int = 0,
    ) -> None:
        self.arm = arm
        self.name = f"standin-{arm.name}"
        self.n_joints = arm.n_joints
        self.joint_names = arm.joint_names
        self.lower = np.asarray(lower, float).copy()
        self.upper = np.asarray(upper, float).copy()
        self.task_space = PoseSpace()
        self.unc_m, self.unc_rad = float(unc_m), float(unc_rad)
        ax = np.asarray(bias_axis, float)
        self.bias = Rotation.from_rotvec(bias_rad * ax / np.linalg.norm(ax)).as_matrix()
        self.min_tol = 1e-4
        self.home = 0.5 * (self.lower + self.upper)
        rng = np.random.default_rng(seed)
        self._scale = self.upper - self.lower
        self._q = rng.uniform(self.lower, self.upper, size=(n_babble, self.n_joints))
        self._tree = cKDTree(self._q / self._scale)
        d = self._tree.query(self._q / self._scale, k=2)[0][:, 1]
        self.spacing = float(np.median(d))

    # ------------------------------------------------------------- kinematics
    def fk_jac(self, q: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        pos, rot, gj = self.arm.fk_pose_jac(np.asarray(q, float))
        rot = self.bias @ rot  # a world-frame turn: dR/dq_j = [B w_j]x (B R), see below
        # dR/dq_j = [w_j]x R (w_j: joint j's world axis, the angular rows); the
        # bias turns the world axes too (B [w]x R = [B w]x B R)
        w = np.einsum("ab,mbj->mja", self.bias, gj[:, 3:])  # (m, n, 3)
        dr = _skew(w) @ rot[:, None]  # (m, n, 3, 3)
        feats = self.task_space.from_frames(pos, rot)
        dfeat = np.swapaxes(dr, 2, 3).reshape(q.shape[0], self.n_joints, 9)  # column-major
        jac = np.concatenate([gj[:, :3], np.swapaxes(dfeat, 1, 2)], axis=1)
        return feats, jac

    _fk_jac = fk_jac

    def fk(self, q: np.ndarray) -> np.ndarray:
        arr, single = self._as_q(q, "q")
        x = self.fk_jac(arr)[0]
        return x[0] if single else x

    def predict(self, q: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        x, jac, unc_m, _ = self.predict_pose(q)
        return x, jac, unc_m

    def predict_pose(self, q: np.ndarray):
        arr, _ = self._as_q(q, "q")
        x, jac = self.fk_jac(arr)
        m = arr.shape[0]
        return x, jac, np.full(m, self.unc_m), np.full(m, self.unc_rad)

    # ------------------------------------------------------------ babbled region
    def distance_to_babbling(self, q: np.ndarray) -> np.ndarray:
        arr, single = self._as_q(q, "q")
        d = self._tree.query(arr / self._scale, k=1)[0] / self.spacing
        return d[0] if single else d

    def effective_tol(self, tol: float) -> float:
        return max(float(tol), self.min_tol)

    def lm_options(self, *, tol=1e-4, max_iter=100, damping=1e-3, max_step=0.3) -> LMOptions:
        return LMOptions(
            tol=self.effective_tol(tol),
            max_iter=int(max_iter),
            damping=float(damping),
            max_step=float(max_step),
            check_every=5,
            min_progress=0.02,
        )


def rotation_features_check(model: PoseStandIn, q: np.ndarray, eps: float = 1e-6) -> float:
    """Largest difference between ``fk_jac``'s Jacobian and central finite differences."""
    _, jac = model.fk_jac(q)
    num = np.empty_like(jac)
    for j in range(q.shape[1]):
        dq = np.zeros_like(q)
        dq[:, j] = eps
        num[:, :, j] = (model.fk_jac(q + dq)[0] - model.fk_jac(q - dq)[0]) / (2 * eps)
    return float(np.abs(num - jac).max())


def path_length(points: np.ndarray) -> float:
    """Length (m) of a polyline ``(T, 3)``."""
    return float(np.linalg.norm(np.diff(points, axis=0), axis=1).sum())


def demo_path(
    arm: Arm,
    home: np.ndarray,
    *,
    n: int = 100,
    length: float = 0.12,
    wrist_turn: float = 1.2,
    wrist: tuple[float, float, float] = (0.25, 0.3, 1.0),
) -> tuple[np.ndarray, np.ndarray]:
    """A reachable pose demonstration: FK of a smooth joint path from ``home``.

    The last three joints turn by ``wrist_turn * wrist`` rad (by default mostly the
    last, about the axis the tool point lies on for the Panda and xArm7: the orientation
    changes by tens of degrees, the point hardly moves); the others follow a smooth curve scaled
    (bisection) so that the tool point's path is ``length`` metres long. Returns the
    joint path ``(n, n_joints)`` and its poses ``(n, 12)``.
    """
    t = np.linspace(0.0, 1.0, n)[:, None]
    s = 0.5 * (1.0 - np.cos(np.pi * t))  # smooth start and stop
    k = arm.n_joints
    d_arm = np.zeros(k)
    d_arm[: k - 3] = np.resize([1.0, -0.6, 0.8, 0.5], k - 3)
    bend = np.zeros(k)
    bend[: k - 3] = np.resize([0.3, 0.5, -0.4, 0.6], k - 3)
    d_wrist = np.zeros(k)
    d_wrist[k - 3 :] = wrist_turn * np.asarray(wrist, float)

    def path(c: float) -> np.ndarray:
        return home + c * (s * d_arm + np.sin(np.pi * t) * bend) + s * d_wrist

    lo, hi = 0.0, 2.0
    for _ in range(50):
        c = 0.5 * (lo + hi)
        if path_length(arm.fk(path(c))) < length:
            lo = c
        else:
            hi = c
    q = path(0.5 * (lo + hi))
    pos, rot = arm.fk_pose(q)
    return q, PoseSpace().from_frames(pos, rot)


def lpa_like(q: np.ndarray, amplitude: float = 0.15, seed: int = 0) -> np.ndarray:
    """``q`` off by a smooth joint offset of about ``amplitude`` rad (0.1-0.2: an LPA's
    miss), one random phase and frequency per joint."""
    rng = np.random.default_rng(seed)
    t = np.linspace(0.0, 1.0, q.shape[0])[:, None]
    amp = amplitude * rng.uniform(0.67, 1.33, q.shape[1])
    return q + amp * np.sin(
        np.pi * rng.uniform(0.5, 1.5, q.shape[1]) * t + rng.uniform(0, 6.3, q.shape[1])
    )


def pin_pose(urdf: str, base: str, tip: str, joint_names, q: np.ndarray, fixed=None):
    """Pinocchio's tool points ``(N, 3)`` and rotations ``(N, 3, 3)`` of ``tip`` in
    ``base`` at postures ``q`` of the named (1-dof) joints; the joints of ``fixed``
    (name -> value) there, the others neutral."""
    import pinocchio as pin

    model = pin.buildModelFromUrdf(urdf)
    data = model.createData()
    fb, ft = model.getFrameId(base), model.getFrameId(tip)
    idx = [model.joints[model.getJointId(j)].idx_q for j in joint_names]
    start = pin.neutral(model)
    for j, v in (fixed or {}).items():
        start[model.joints[model.getJointId(j)].idx_q] = v
    pos, rot = np.empty((q.shape[0], 3)), np.empty((q.shape[0], 3, 3))
    for i, qi in enumerate(np.asarray(q, float)):
        full = start.copy()
        full[idx] = qi
        pin.framesForwardKinematics(model, data, full)
        b, e = data.oMf[fb], data.oMf[ft]
        pos[i] = b.rotation.T @ (e.translation - b.translation)
        rot[i] = b.rotation.T @ e.rotation
    return pos, rot
