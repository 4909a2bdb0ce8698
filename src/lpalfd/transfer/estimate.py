"""Where the robot will really be: task-space error estimated from babbling data only.

The LPA predicts robot joints *and* end-effector columns, but its end-effector columns are
an affine copy of the teacher's, so comparing them with the target path says nothing
(issue 10: "0.0 mm" every time while the robot missed by 2-45 mm). What the robot does at
joints ``q`` is what its babbling says: :func:`estimate_error` runs the forward model
learned from the babbling (:class:`lpalfd.kinematics.learned.BabbledArm`) on ``q`` and
compares with the target path (a pose target, :class:`~lpalfd.taskspace.pose.PoseSpace`:
the position and the orientation). The estimate carries its own uncertainty (the model's
leave-one-out standard error near the path) and says whether it can be trusted (is the
path inside the babbled region?).

Also here: the posture metrics of the benchmarks (:func:`posture_distance`,
:func:`direction_angles`) and the warning texts (:func:`error_warnings`).
"""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Any

import numpy as np
from numpy.typing import ArrayLike, NDArray

from lpalfd._checks import as_float_array, check_positive
from lpalfd.correspondence.coverage import PLAN_ADVICE
from lpalfd.exceptions import DataError
from lpalfd.kinematics.learned import BabbledArm
from lpalfd.taskspace.pose import PoseSpace

__all__ = [
    "DEFAULT_MAX_DISTANCE",
    "DEFAULT_THRESHOLD_DEG",
    "DEFAULT_THRESHOLD_M",
    "ErrorEstimate",
    "direction_angles",
    "error_warnings",
    "estimate_error",
    "posture_distance",
]

FloatArray = NDArray[np.float64]

#: Warn when the estimated mean error exceeds this (m).
DEFAULT_THRESHOLD_M = 0.01
#: Warn when the estimated mean orientation error of a pose target exceeds this (deg):
#: the angle by which a 0.1 m tool (a gripper's fingertips past its flange) misses by
#: about DEFAULT_THRESHOLD_M at its tip (atan(0.01 / 0.1) = 5.7 deg), rounded down.
DEFAULT_THRESHOLD_DEG = 5.0
#: A posture farther than this many typical sample gaps (:attr:`BabbledArm.spacing`) from
#: the nearest babbled posture is outside the babbled region (inside: about 1, at most
#: about 2 on a uniform box of 5,000 samples; 0.3 rad outside a 1.2 rad box: about 5).
DEFAULT_MAX_DISTANCE = 3.0


@dataclass(frozen=True)
class ErrorEstimate:
    """Estimated task-space error of a joint trajectory against its target path.

    Attributes
    ----------
    per_sample_m : ndarray (T,)
        Estimated distance (m) between where the robot will be and the target, per sample:
        ``sqrt(r_t^2 + u_t^2)`` with ``r_t`` the learned model's distance to the target
        (``residual_m``) and ``u_t`` the model's own error there (its standard error):
        after a refinement on the same model ``r_t`` is near 0, and what is left is the
        model's error.
    mean_m, max_m : float
        Its mean and maximum.
    uncertainty_m : float
        The estimate's own uncertainty (m): the mean over the path of the learned model's
        standard error (:meth:`BabbledArm.predict`); the true mean error is expected
        within about ``mean_m +- uncertainty_m``.
    uncertainty_max_m : float
        Largest per-sample uncertainty.
    residual_m : ndarray (T,)
        The learned model's distance to the target, ``r_t``.
    predicted : ndarray (T, 3)
        Where the robot will be (robot frame), by the learned model.
    n_clipped : int
        Samples with a joint outside the babbled joint ranges (clipped into them before
        predicting: the chain sends clipped joints to the robot).
    outside : ndarray of int
        Indices of samples outside the babbled region (clipped, or farther than
        ``max_distance`` sample gaps from the nearest babbled posture): there the model
        extrapolates and the estimate is not reliable.
    distance : ndarray (T,)
        Distance of each (clipped) posture to the nearest babbled one, in typical sample
        gaps (:attr:`BabbledArm.spacing`).
    reliable : bool
        No sample outside the babbled region.
    per_sample_rad : ndarray (T,) or None
        A pose target's estimated orientation error (rad) per sample, as ``per_sample_m``:
        ``sqrt(a_t^2 + v_t^2)`` with ``a_t`` the angle between the learned model's
        orientation and the target's (``residual_rad``) and ``v_t`` the model's
        orientation uncertainty (:meth:`BabbledArm.predict_pose`). ``None`` (and the
        other ``*_rad`` fields too) for a position target.
    mean_rad, max_rad : float or None
        Its mean and maximum.
    uncertainty_rad, uncertainty_max_rad : float or None
        Mean and largest orientation uncertainty of the model along the path.
    residual_rad : ndarray (T,) or None
        ``a_t``.
    """

    per_sample_m: FloatArray
    mean_m: float
    max_m: float
    uncertainty_m: float
    uncertainty_max_m: float
    residual_m: FloatArray
    predicted: FloatArray
    n_clipped: int
    outside: NDArray[np.intp]
    distance: FloatArray
    reliable: bool
    info: dict[str, Any] = field(default_factory=dict)
    per_sample_rad: FloatArray | None = None
    mean_rad: float | None = None
    max_rad: float | None = None
    uncertainty_rad: float | None = None
    uncertainty_max_rad: float | None = None
    residual_rad: FloatArray | None = None

    @property
    def has_orientation(self) -> bool:
        """Whether the target was a pose (the ``*_rad`` fields are set)."""
        return self.per_sample_rad is not None

    @property
    def fraction_outside(self) -> float:
        """Fraction of the samples outside the babbled region."""
        n = self.per_sample_m.size
        return float(self.outside.size / n) if n else 0.0

    def summary(self) -> dict[str, Any]:
        """JSON-compatible summary (the skill.json fields ``estimated_error_m`` etc.; a
        pose target adds ``estimated_error_deg``, ``estimated_error_max_deg`` and
        ``estimated_error_uncertainty_deg``)."""
        out: dict[str, Any] = {
            "estimated_error_m": self.mean_m,
            "estimated_error_max_m": self.max_m,
            "estimated_error_uncertainty_m": self.uncertainty_m,
        }
        if self.has_orientation:
            out["estimated_error_deg"] = float(np.degrees(self.mean_rad))
            out["estimated_error_max_deg"] = float(np.degrees(self.max_rad))
            out["estimated_error_uncertainty_deg"] = float(np.degrees(self.uncertainty_rad))
        return out | {
            "estimate_reliable": self.reliable,
            "n_outside_babbled_region": int(self.outside.size),
            "fraction_outside_babbled_region": self.fraction_outside,
            "max_distance_to_babbling": float(self.distance.max()) if self.distance.size else 0.0,
            "n_clipped": self.n_clipped,
        }


def _check_path(
    model: BabbledArm, q: ArrayLike, target: ArrayLike
) -> tuple[FloatArray, FloatArray]:
    qa = as_float_array(q, "q", ndim=2, n_cols=model.n_joints, min_rows=1)
    ta = model.task_space.check(target, "target")
    if qa.shape[0] != ta.shape[0]:
        raise DataError(
            f"q has {qa.shape[0]} samples but target has {ta.shape[0]}: one target point per "
            "joint sample"
        )
    return qa, ta


def estimate_error(
    model: BabbledArm,
    q: ArrayLike,
    target: ArrayLike,
    *,
    max_distance: float = DEFAULT_MAX_DISTANCE,
) -> ErrorEstimate:
    """Estimate, from babbling data only, how far the robot at ``q`` will be from ``target``.

    Parameters
    ----------
    model : BabbledArm
        The forward model learned from the robot's babbling
        (:func:`lpalfd.kinematics.learned.learn_forward_model`).
    q : array_like (T, n)
        Robot joint trajectory (as sent to the robot; samples outside the babbled ranges
        are clipped into them, and counted).
    target : array_like (T, dim)
        The target path in the robot frame (e.g. the demonstration located by ``T_R^H``),
        in the model's task space (``(T, 3)`` points; ``(T, 12)`` for a pose model).
    max_distance : float
        Samples farther than this from the nearest babbled posture (in typical sample
        gaps, see :attr:`BabbledArm.spacing`) count as outside the babbled region.

    Returns
    -------
    ErrorEstimate
        With the orientation fields (``per_sample_rad`` ...) for a pose model.
    """
    qa, ta = _check_path(model, q, target)
    check_positive(max_distance, "max_distance")
    qc = model.clip(qa)
    clipped = np.any(qc != qa, axis=1)
    space = model.task_space
    pose = isinstance(space, PoseSpace)
    if pose:
        x, _, unc, unc_rad = model.predict_pose(qc)
    else:
        x, _, unc = model.predict(qc)
    res = space.distance(x, ta)
    # The model's error adds to its residual in quadrature (independent directions): it
    # dominates after a refinement on the same model, where the residual is near 0.
    err = np.hypot(res, unc)
    rot: dict[str, Any] = {}
    if pose:
        # the same for the orientation: the angle to the target, and the model's own
        # angular error in quadrature
        ang = space.angle(x, ta)
        err_rad = np.hypot(ang, unc_rad)
        rot = {
            "per_sample_rad": err_rad,
            "mean_rad": float(err_rad.mean()),
            "max_rad": float(err_rad.max()),
            "uncertainty_rad": float(unc_rad.mean()),
            "uncertainty_max_rad": float(unc_rad.max()),
            "residual_rad": ang,
        }
    dist = model.distance_to_babbling(qc)
    outside = np.flatnonzero(clipped | (dist > max_distance))
    return ErrorEstimate(
        per_sample_m=err,
        mean_m=float(err.mean()),
        max_m=float(err.max()),
        uncertainty_m=float(unc.mean()),
        uncertainty_max_m=float(unc.max()),
        residual_m=res,
        predicted=x,
        n_clipped=int(clipped.sum()),
        outside=outside,
        distance=dist,
        reliable=outside.size == 0,
        info={"max_distance": float(max_distance)},
        **rot,
    )


def error_warnings(
    estimate: ErrorEstimate,
    *,
    name: str = "demonstration",
    threshold_m: float = DEFAULT_THRESHOLD_M,
    threshold_deg: float = DEFAULT_THRESHOLD_DEG,
) -> list[str]:
    """The warnings (one line each) a transfer or rollout should print for ``estimate``.

    Conditions: the estimated mean error exceeds ``threshold_m``; (a pose target) the
    estimated mean orientation error exceeds ``threshold_deg``; samples were clipped to
    the babbled joint ranges; the estimate is unreliable (samples outside the babbled
    region). An empty list means nothing to report.
    """
    check_positive(threshold_m, "threshold_m")
    check_positive(threshold_deg, "threshold_deg")
    out = []
    if estimate.mean_m > threshold_m:
        out.append(
            f"{name}: the robot is estimated to miss the target by {estimate.mean_m * 1000:.1f} "
            f"mm on average (max {estimate.max_m * 1000:.1f} mm; threshold "
            f"{threshold_m * 1000:.1f} mm): babble more densely around it ({PLAN_ADVICE}), or refine"
        )
    if estimate.has_orientation and np.degrees(estimate.mean_rad) > threshold_deg:
        out.append(
            f"{name}: the robot's tool is estimated to be turned away from the target "
            f"orientation by {np.degrees(estimate.mean_rad):.1f} deg on average (max "
            f"{np.degrees(estimate.max_rad):.1f} deg; threshold {threshold_deg:.1f} deg): "
            f"babble more densely around it ({PLAN_ADVICE}), or refine"
        )
    if estimate.n_clipped:
        out.append(
            f"{name}: {estimate.n_clipped} of {estimate.per_sample_m.size} samples were clipped "
            f"to the babbled joint ranges: babble a wider range around the demonstration ({PLAN_ADVICE})"
        )
    if not estimate.reliable:
        idx = estimate.outside
        out.append(
            f"{name}: the error estimate is unreliable: {idx.size} of "
            f"{estimate.per_sample_m.size} samples (first {int(idx[0])}, last {int(idx[-1])}) "
            "lie outside the babbled region (up to "
            f"{float(estimate.distance.max()):.1f} sample gaps away): babble there ({PLAN_ADVICE})"
        )
    return out


def posture_distance(q: ArrayLike, q_ref: ArrayLike) -> dict[str, Any]:
    """How far a joint trajectory is from reference postures (e.g. the posture-mapped teacher).

    Returns
    -------
    dict
        ``mean_rad``: mean over samples and joints of ``|q - q_ref|``; ``per_joint_rad``:
        per joint; ``max_rad``: largest.
    """
    a = as_float_array(q, "q", ndim=2)
    b = as_float_array(q_ref, "q_ref", ndim=2, n_cols=a.shape[1])
    if a.shape != b.shape:
        raise DataError(f"q has shape {a.shape} but q_ref has {b.shape}: they must match")
    d = np.abs(a - b)
    return {
        "mean_rad": float(d.mean()),
        "per_joint_rad": d.mean(axis=0).tolist(),
        "max_rad": float(d.max()),
    }


def direction_angles(links: ArrayLike, links_ref: ArrayLike) -> FloatArray:
    """Angles (rad) between the limb directions of two postures, per sample.

    Parameters
    ----------
    links, links_ref : array_like (T, 3, 3)
        Shoulder, elbow and tool points per sample (e.g. from a URDF).

    Returns
    -------
    ndarray (T, 2)
        Angle between the upper-arm directions (elbow - shoulder) and between the
        forearm directions (tool - elbow).
    """
    a = as_float_array(links, "links", ndim=3)
    b = as_float_array(links_ref, "links_ref", ndim=3)
    if a.shape != b.shape or a.shape[1:] != (3, 3):
        raise DataError(
            f"links and links_ref must both have shape (T, 3, 3), got {a.shape} and {b.shape}"
        )
    out = np.empty((a.shape[0], 2))
    for c in range(2):
        u = a[:, c + 1] - a[:, c]
        v = b[:, c + 1] - b[:, c]
        cos = np.einsum("ij,ij->i", u, v) / np.maximum(
            np.linalg.norm(u, axis=1) * np.linalg.norm(v, axis=1), 1e-300
        )
        out[:, c] = np.arccos(np.clip(cos, -1.0, 1.0))
    return out
