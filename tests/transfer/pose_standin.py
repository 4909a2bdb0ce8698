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
from lpalfd.taskspace.rotations import to_features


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


def smooth_pose_path(arm: Arm, home: np.ndarray, n: int = 150, scale: float = 1.0):
    """A smooth joint path around ``home`` (all joints), and its FK pose features."""
    t = np.linspace(0.0, 1.0, n)[:, None]
    k = np.arange(arm.n_joints)
    q = home + scale * 0.35 * np.sin(np.pi * t * (1 + 0.3 * k) + 0.7 * k) * (0.4 + 0.6 * (k >= 4))
    pos, rot = arm.fk_pose(q)
    return q, PoseSpace().from_frames(pos, rot), to_features(rot, "matrix")
