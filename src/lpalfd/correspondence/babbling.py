"""Simulated motor babbling (step 1 of Fig. 4).

A real user records this on the robot: random joint postures around a home posture and
the measured end-effector positions. Here the robot's model is used only to simulate
that recording.
"""

from __future__ import annotations

from typing import TYPE_CHECKING, Any

import numpy as np
from numpy.typing import ArrayLike, NDArray

from lpalfd._checks import as_float_array, check_positive, check_random_state
from lpalfd.exceptions import LpalfdError

if TYPE_CHECKING:
    from lpalfd.kinematics.arm import Arm


def babble_box(
    arm: Arm, home: ArrayLike, spread: float | ArrayLike
) -> tuple[NDArray[np.float64], NDArray[np.float64]]:
    """The sampling box ``home +- spread`` intersected with the joint limits.

    Sampling uniformly in the intersection (rather than sampling the full box and
    clipping) keeps the distribution uniform instead of piling samples on the limits,
    where they would form degenerate clusters for the GMM.
    """
    h = as_float_array(home, "home", ndim=1)
    if h.size != arm.n_joints:
        raise LpalfdError(f"home has {h.size} joints, the arm {arm.name!r} has {arm.n_joints}")
    s = np.broadcast_to(as_float_array(spread, "spread"), h.shape).astype(float)
    if np.any(s <= 0):
        raise LpalfdError(f"spread must be > 0, got {s}")
    outside = (h < arm.lower - 1e-9) | (h > arm.upper + 1e-9)
    if np.any(outside):
        j = int(np.argmax(outside))
        raise LpalfdError(
            f"home posture is outside the joint limits of {arm.name!r}: joint "
            f"{arm.joint_names[j]} = {h[j]:.4f} not in [{arm.lower[j]:.4f}, {arm.upper[j]:.4f}]"
        )
    lo = np.maximum(h - s, arm.lower)
    hi = np.minimum(h + s, arm.upper)
    return lo, hi


def babble(
    arm: Arm,
    home: ArrayLike,
    n: int,
    *,
    spread: float | ArrayLike = 0.5,
    random_state: Any = None,
) -> tuple[NDArray[np.float64], NDArray[np.float64]]:
    """Random robot postures around ``home`` with their end-effector positions.

    Parameters
    ----------
    arm : Arm
        The (simulated) robot.
    home : array_like of shape (n_joints,)
        Home posture, typically ``f_post(human home)``.
    n : int
        Number of samples.
    spread : float or array_like of shape (n_joints,)
        Half-width (radians) of the uniform box around ``home``, per joint or for all.
    random_state : None, int or numpy.random.Generator
        Seed for reproducible babbling.

    Returns
    -------
    q : ndarray of shape (n, n_joints)
        Joint postures within the arm's limits.
    x : ndarray of shape (n, 3)
        End-effector positions in the robot's base frame.
    """
    check_positive(n, "n", integer=True)
    lo, hi = babble_box(arm, home, spread)
    rng = check_random_state(random_state)
    q = lo + (hi - lo) * rng.random((int(n), lo.size))
    return q, arm.fk(q)
