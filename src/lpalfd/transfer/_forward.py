"""A forward model learned from the babbling (to estimate the task-space error of a mapping).

TEMPORARY HOME: replaced by the one learned forward model of :mod:`lpalfd.kinematics.learned`.
"""

from __future__ import annotations

import numpy as np
from numpy.typing import ArrayLike, NDArray
from scipy.spatial import cKDTree

from lpalfd.kinematics.learned import local_linear_fits

__all__ = ["LocalForwardModel", "task_error_estimate"]


class LocalForwardModel:
    """Data-driven forward kinematics from babbling: local linear fits on nearest neighbours.

    ``predict(q)`` fits ``x = a + J (q - q_query)`` by (unweighted) least squares on the
    ``k`` babbled samples nearest to each query (joint distances scaled by the babbled
    ranges), all queries at once (:func:`lpalfd.kinematics.learned.local_linear_fits`).
    It is what the babbling data say about where the robot goes; no robot model is used.
    """

    def __init__(self, q: NDArray[np.float64], x: NDArray[np.float64], k: int = 24) -> None:
        self.q, self.x = np.asarray(q, float), np.asarray(x, float)
        self.scale = np.maximum(np.ptp(self.q, axis=0), 1e-9)
        self.k = int(min(k, self.q.shape[0]))
        self.tree = cKDTree(self.q / self.scale)

    def _fits(self, qs: NDArray[np.float64]) -> tuple[NDArray[np.float64], NDArray[np.float64]]:
        qs = np.atleast_2d(np.asarray(qs, float))
        return local_linear_fits(
            self.tree, self.q, self.x, self.scale, qs, self.k, kernel="uniform", ridge=1e-10
        )

    def predict(self, qs: ArrayLike) -> NDArray[np.float64]:
        """Estimated end-effector positions ``(M, 3)`` at joint postures ``(M, n)``."""
        return self._fits(np.asarray(qs, float))[0]

    def jacobian(self, qs: ArrayLike) -> NDArray[np.float64]:
        """Estimated positional Jacobians ``(M, 3, n)``."""
        return self._fits(np.asarray(qs, float))[1]


def task_error_estimate(
    forward: LocalForwardModel, q_true: NDArray[np.float64], q_pred: NDArray[np.float64]
) -> NDArray[np.float64]:
    """Task-space distance (m) between the robot at ``q_pred`` and at ``q_true`` (estimated).

    The LPA's own end-effector columns are a near-linear function of the teacher's, so
    they say little about the robot; what matters is where the predicted joints take
    the robot, estimated with the babbling data's local Jacobian at ``q_true``.
    """
    jac = forward.jacobian(q_true)
    return np.linalg.norm(np.einsum("mij,mj->mi", jac, q_pred - q_true), axis=1)
