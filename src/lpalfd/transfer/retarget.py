"""Live retargeting: a person moves, the robot follows, frame by frame (issue 28).

Not in the paper, which transfers whole recordings offline; this is an addition that
reuses the offline chain's parts causally (README "Live retargeting"). A
:class:`Retargeter` is built from a fitted :class:`~lpalfd.transfer.model.TransferModel`;
:meth:`Retargeter.step` takes one frame and returns the robot's joint command for that
instant using only the frames before it (the shape of movement_primitives' stateful
``step`` API: the state lives in the object, ``reset`` starts over):

1. the frame: a hand position in the teacher frame (``input="position"``), teacher
   joints (``"joints"``, e.g. a BVH frame projected onto the human model), or skeleton
   keypoints (``"keypoints"``: a mapping role -> (3,) position, projected per frame with
   :func:`lpalfd.data.skeleton.joint_angles_from_directions`);
2. a causal low-pass with state, the One Euro filter (Casiez, Roussel and Vogel, CHI
   2012) on the teacher's coordinates: a first-order low-pass whose cut-off rises with
   the filtered speed. Why this one: a fixed low-pass trades jitter for lag at every
   speed, and lag is error here (the robot is behind the person); the One Euro filter
   smooths a still person's jitter (cut-off ``min_cutoff``) and lets a moving one through
   (cut-off ``min_cutoff + beta * |speed|``; the lag of a steady motion is below
   ``1 / (2 pi beta)`` whatever its speed). ``filter=None`` switches it off;
3. for a position: the teacher's IK warm-started from the previous frame's teacher joints
   (the first frame from the model's teacher home, as the offline trace);
4. the LPA's prediction on one row (computed directly: the batched ``predict``'s
   validation costs 0.7 ms per call);
5. a warm-started refinement on the learned forward model: a few Levenberg-Marquardt
   iterations of the offline refinement's cost restricted to the present sample,
   ``|f(q) - y|^2 + alpha^2 |q - q_lpa|^2 + beta^2 |(q - q_lpa) - c_prev|^2`` with
   ``c_prev`` the previous frame's correction (the offline smoothness term, one-sided
   because the next frame is not known yet), started at ``q_lpa + c_prev``, the same
   weights (:data:`lpalfd.transfer.refine.DEFAULT_POSTURE_WEIGHT`, ``..._SMOOTH_WEIGHT``),
   relaxed where the target stays unreached (the offline factors 0.1, then 0.01), until
   the learned model's miss is below :data:`STREAM_AIM` (half the offline reach
   tolerance); where the result jumped away from the previous frame's posture (a
   step beyond the offline jump size, or a missed target) it is also solved from that
   posture (the causal half of the offline continuity repair), a target still missed
   from the babbled posture whose hand is nearest the target (the warm start cannot
   leave a joint-range corner or a branch that stopped reaching, the offline refinement
   sees the frames ahead), the closest kept unless one that follows on from the
   previous posture misses by at most the reach tolerance more (no branch change for
   less), within :data:`MAX_EVALS` model evaluations a frame; never kept when it misses
   by more than the LPA's posture; a target missed after all that is tried from babbled
   postures of other IK branches (:data:`BRANCH_STARTS`), taken only when it reaches the
   target and the robot can be there this step within the limits (step 6);
6. velocity and acceleration limits (the model's ``limits``): each joint moves toward
   the refined posture at most as fast as the limits allow, braking in time, with the
   desired motion's own velocity fed forward (a feasible motion is followed exactly);
7. a per-frame error estimate with the offline rules
   (:func:`lpalfd.transfer.estimate.estimate_error`): the learned model at the command
   against the frame's target, with the model's own uncertainty; a command outside the
   babbled region (farther than ``max_distance`` sample gaps, or clipped) is flagged
   ``reliable = False``.

A pose model (``model.task == "pose"``, issue 27's chain) follows the hand's orientation
too, through the same steps on poses as its offline transfer (``make_skill``): a position
frame is the hand's pose (point and unit quaternion ``x, y, z, qx, qy, qz, qw`` in the
teacher frame, as a pose demonstration's rows; :class:`Retargeter` lists its forms), its
point and its rotation filtered apart (the rotation's entries by their own filter, then
projected back onto a rotation); step 3 is the teacher's pose IK (the human arm with its
wrist, ``Arm.ik_pose``'s solver for one target, compiled:
``_retarget_kernels.pose_ik``) warm-started at the previous frame's joints; the LPA maps
``[teacher joints, hand pose]``; the refinement runs on the learned model of the tool's
pose with the offline weights (``refine.DEFAULT_ORIENTATION_WEIGHT``: one radian costs
0.1 m), so that its miss, :data:`STREAM_AIM` and the reach tolerance are the weighted
pose residual of the offline refinement and continuity repair; the target is the
hand's pose located by ``T_R^H`` and the tool offset (``transfer.pose.demo_target``); the
estimate adds the orientation's (``Command.estimated_error_rad``). Keypoint frames are
refused for a pose model: the offline reader's hand frame offset
(:func:`lpalfd.data.skeleton.hand_pose_demo`) is a mean over the whole clip.

Late, repeated and missing frames never make the command jump: a frame older than the
last one or than the last command (``"late"``) or with the same time stamp (``"repeated"``) returns the last
command again; with no frame (:meth:`Retargeter.missing`) the desired motion is
extrapolated for ``max_extrapolation`` seconds (``"extrapolated"``), then the robot
brakes to a stop within the acceleration limit and holds (``"held"``); after a gap the
step is computed over at most ``1.5`` frame periods, so the robot catches up within the
limits instead of jumping (``"gap"``). A malformed frame raises
:class:`~lpalfd.exceptions.DataError` (one line) and leaves the state untouched.
"""

from __future__ import annotations

import math
import statistics
import time
from collections import deque
from collections.abc import Mapping
from dataclasses import dataclass, field
from typing import Any

import numpy as np
from numpy.typing import ArrayLike, NDArray
from scipy.spatial import cKDTree

from lpalfd.correspondence.pose import POSE_IK_WEIGHT
from lpalfd.exceptions import ConfigError, DataError
from lpalfd.kinematics.solver import solve_lm
from lpalfd.taskspace.rotations import QUAT_TOLERANCE
from lpalfd.transfer import defaults
from lpalfd.transfer.estimate import DEFAULT_MAX_DISTANCE
from lpalfd.transfer.model import TransferModel
from lpalfd.transfer.refine import (
    DEFAULT_ORIENTATION_WEIGHT,
    DEFAULT_POSTURE_WEIGHT,
    DEFAULT_REACH_TOL,
    DEFAULT_SMOOTH_WEIGHT,
    JUMP_FACTOR,
    JUMP_MIN_RAD,
    SMOOTH_RELAXATION,
)

__all__ = ["INPUTS", "STATUSES", "Command", "OneEuroFilter", "Retargeter"]

FloatArray = NDArray[np.float64]

#: What a frame is (:class:`Retargeter`'s ``input``).
INPUTS = ("position", "joints", "keypoints")
#: The ``status`` of a command.
STATUSES = ("ok", "gap", "late", "repeated", "extrapolated", "held")
#: The One Euro filter's default ``beta`` per input (its unit: 1 / the frame's unit): the
#: lag of a steady motion stays below ``1 / (2 pi beta)``, 0.05 mm for a hand position
#: and 0.16 mrad for teacher joints (0.04 mm at the hand of the 0.25 m human forearm),
#: so that the filter does not cost the accuracy of the offline transfer; a jittery
#: tracker wants a smaller beta (more smoothing of slow motion, more lag). ``"orientation"``:
#: a pose frame's rotation matrix entries (filtered apart from its point; 1 / rad: a lag
#: below 0.16 mrad, 0.009 deg).
FILTER_BETA = {"position": 3000.0, "joints": 1000.0, "keypoints": 1000.0, "orientation": 1000.0}
#: A pose frame's teacher pose IK: the offline trace's tolerance
#: (transfer.pose.teacher_pose_trajectory: 1e-4, its solver's merit tolerance 1e-2 of it).
_TEACHER_POSE_TOL = 1e-6
_TEACHER_POSE_ITER = 200
#: After a gap longer than this many frame periods the step is computed over this many.
GAP_PERIODS = 1.5
#: Frame periods of the recent past the nominal period is the median of.
_PERIOD_WINDOW = 16
#: The refinement's smoothness weight factors, in turn while the target is not reached.
_RELAXATION = (1.0, *SMOOTH_RELAXATION)
#: The learned model's miss (m) the per-frame refinement aims below: it relaxes the
#: smoothness and tries other starts while the miss is above this. Half the reach
#: tolerance (refine.DEFAULT_REACH_TOL, 1 mm) and not the tolerance itself: the offline
#: refinement goes on converging on reached samples (0.01 mm typical) while a stream that
#: stopped at 1 mm was 1.0-1.16 mm from it on 7 of the 15 real-clip x arm runs with a
#: planned babbling round (cmu_05_06 x Panda 1.76 mm), the learned model's own error on
#: top; with 0.5 mm all those within 0.9 mm, for 0.3-1.6 more model evaluations a frame.
STREAM_AIM = 0.5e-3
#: The learned-model evaluations one frame's refinement may spend at most (the warm
#: descent, then the other starts in turn; each descent is up to 3 relaxation stages of
#: ``refine_iter`` steps): bounds a frame's worst-case time (bench/bench_stream.py: the
#: p99 of a frame mostly out of reach spent 40-46 before this bound, 36 loses nothing
#: measured, 24 lost two rows' agreement).
MAX_EVALS = 36
#: The global fit's leverage is computed whole per frame up to this many basis terms (729:
#: 6 joints); above, it is amortised over :data:`_LEV_CHUNKS` frames (_OneRowForward).
_LEV_EXACT_MAX = 729
_LEV_CHUNKS = 16
#: A frame still missed after the refinement is tried from the babbled postures of other
#: IK branches (Retargeter._other_branch): among the hands this many nearest the target,
#: postures farther than BRANCH_MIN_RAD (rad, max over the joints) from the result and
#: from each other, at most BRANCH_STARTS of them, within BRANCH_EVALS evaluations (one
#: evaluation is ~1-2 us compiled: the budget bounds the worst case, 0.1-0.2 ms).
BRANCH_NEIGHBOURS = 16
BRANCH_MIN_RAD = 1.0
BRANCH_STARTS = 3
BRANCH_EVALS = 48
#: Frames of the recent past whose median step sets the jump size (Retargeter._jump_limit).
_STEP_WINDOW = 256
#: The refinement's largest joint step per iteration (rad).
_MAX_STEP = 0.2

try:  # the gufunc behind np.linalg.solve, without its per-call checks (10 us of 12 for 4 x 4)
    from numpy.linalg import _umath_linalg

    _solve = _umath_linalg.solve1
except (ImportError, AttributeError):  # pragma: no cover - another numpy's layout
    _solve = np.linalg.solve


#: Column orders of a cross product written out: z x d = z[R1] d[R2] - z[R2] d[R1].
_ROLL1 = np.array([1, 2, 0])
_ROLL2 = np.array([2, 0, 1])


# ------------------------------------------------------------------------ the filter
class OneEuroFilter:
    """The One Euro filter (Casiez et al. 2012): a causal adaptive first-order low-pass.

    ``x_hat = a x + (1 - a) x_hat_prev`` with ``a = 1 / (1 + tau / dt)``,
    ``tau = 1 / (2 pi f_c)`` and ``f_c = min_cutoff + beta ||dx_hat||``, ``dx_hat`` the
    derivative low-passed at ``d_cutoff`` (one cut-off for the vector, from its speed).

    Parameters
    ----------
    min_cutoff : float
        Cut-off (Hz) at rest.
    beta : float
        Cut-off increase per unit of speed (Hz per unit/s): the lag of a steady motion is
        below ``1 / (2 pi beta)`` units.
    d_cutoff : float
        Cut-off (Hz) of the derivative.
    """

    def __init__(self, min_cutoff: float = 1.0, beta: float = 300.0, d_cutoff: float = 1.0):
        for name, v in (("min_cutoff", min_cutoff), ("beta", beta), ("d_cutoff", d_cutoff)):
            if (
                isinstance(v, bool)
                or not isinstance(v, int | float)
                or not (math.isfinite(v) and v >= 0)
            ):
                raise ConfigError(f"filter {name} must be a number >= 0, got {v!r}")
        if min_cutoff <= 0 or d_cutoff <= 0:
            raise ConfigError("filter min_cutoff and d_cutoff must be > 0 Hz")
        self.min_cutoff, self.beta, self.d_cutoff = float(min_cutoff), float(beta), float(d_cutoff)
        self.reset()

    def reset(self) -> None:
        """Forget the past."""
        self.x: FloatArray | None = None
        self.dx: FloatArray | None = None

    @staticmethod
    def _alpha(cutoff: float, dt: float) -> float:
        tau = 1.0 / (2.0 * math.pi * cutoff)
        return 1.0 / (1.0 + tau / dt)

    def __call__(self, x: FloatArray, dt: float) -> FloatArray:
        """Filter one sample ``x`` taken ``dt`` seconds after the previous one."""
        if self.x is None or self.dx is None or dt <= 0:
            if self.x is None:
                self.x, self.dx = x.copy(), np.zeros_like(x)
            return self.x.copy()
        dx = (x - self.x) / dt
        a_d = self._alpha(self.d_cutoff, dt)
        self.dx = a_d * dx + (1.0 - a_d) * self.dx
        # one cut-off for the whole vector, from its speed (the filter's own advice for
        # several dimensions): one joint turning back while the others move must not
        # drop its cut-off (the lag of that joint then jumps, and the robot jerks)
        a = self._alpha(self.min_cutoff + self.beta * math.sqrt(float(self.dx @ self.dx)), dt)
        self.x = a * x + (1.0 - a) * self.x
        return self.x.copy()


# ---------------------------------------------------------------------- the command
@dataclass(frozen=True)
class Command:
    """One joint command of :class:`Retargeter`.

    Attributes
    ----------
    t : float
        The instant it is for (s, the frames' clock).
    q, qd : ndarray (n,)
        Joint positions (rad) and velocities (rad/s) of the moving joints, in the
        model's ``joints`` order.
    status : str
        One of :data:`STATUSES` (see the module docstring).
    estimated_error_m : float
        Estimated distance (m) between where the robot will be at ``q`` and the frame's
        target (the learned model's residual and its own uncertainty in quadrature); NaN
        without a target (a model without babbled joints).
    reliable : bool
        ``q`` is inside the babbled region (the estimate can be trusted there).
    distance_to_babbling : float
        Distance of ``q`` to the nearest babbled posture, in typical sample gaps.
    limited : bool
        The velocity or acceleration limits held the command back from the refined
        posture (the robot is behind the person).
    target : ndarray (3,)
        The frame's target in the robot frame.
    latency_s : float
        Time spent in :meth:`Retargeter.step` for this command.
    estimated_error_rad : float
        A pose model's: the estimated angle (rad) between the tool's orientation at ``q``
        and the frame's target orientation (the learned model's angle and its own
        orientation uncertainty in quadrature, as the offline estimate's
        ``per_sample_rad``); NaN for a position model.
    target_rotation : ndarray (3, 3) or None
        A pose model's target orientation of the tool in the robot frame (columns: its
        axes); None for a position model.
    info : dict
        ``lpa_error_m`` (the LPA posture's estimated miss), ``teacher_residual_m`` (a
        position frame's IK residual), ``message`` (why a frame was not used),
        ``lpa_posture_change_rad`` (the refinement's largest joint change),
        ``model_evals`` (the refinement's learned-model evaluations: its cost, at most
        :data:`MAX_EVALS` + 1 + :data:`BRANCH_EVALS`), ``branch_change_rad`` (present
        when the frame's posture is another IK branch's, ``Retargeter._other_branch``:
        the largest joint change from the LPA's posture); a pose model's position frame
        also ``teacher_residual_deg`` (the teacher's pose IK: ``teacher_residual_m`` is
        then its position miss).
    """

    t: float
    q: FloatArray
    qd: FloatArray
    status: str
    estimated_error_m: float
    reliable: bool
    distance_to_babbling: float
    limited: bool
    target: FloatArray
    latency_s: float = 0.0
    info: dict[str, Any] = field(default_factory=dict)
    estimated_error_rad: float = math.nan
    target_rotation: FloatArray | None = None


# ------------------------------------------------------------------ one-row helpers
class _OneRowLPA:
    """The LPA's prediction (Eq. 12) for one row, from its fitted arrays.

    The direct form of the responsibilities (``predict(exact=True)``): the same numbers
    as the batched ``predict`` to rounding, without its validation and thread pools.
    ``n_out``: only the first ``n_out`` outputs (the robot's joints of a model whose LPA
    also predicts more); the local linear maps and their intercepts are one matrix per
    component, applied to ``[x, 1]`` after the responsibilities are summed.
    """

    def __init__(self, lpa: Any, n_out: int | None = None) -> None:
        self.cols = np.asarray(lpa.gmm_columns_, dtype=np.intp)
        self.means = np.asarray(lpa.means_, float)
        self.chol = np.asarray(lpa.precisions_cholesky_, float)
        d = self.means.shape[1]
        logdet = np.sum(np.log(np.diagonal(self.chol, axis1=1, axis2=2)), axis=1)
        self.log_w = np.log(np.asarray(lpa.weights_, float)) + logdet
        self.coefs = np.asarray(lpa.coefs_, float)
        self.intercepts = np.asarray(lpa.intercepts_, float)
        self._d = d
        k, e, i = self.coefs.shape
        e = e if n_out is None else min(int(n_out), e)
        self._e = e
        self._maps = np.concatenate(
            [self.coefs[:, :e, :], self.intercepts[:, :e, None]], axis=2
        ).reshape(k, e * (i + 1))
        # the GMM's columns are usually the first d (no fancy indexing then)
        self._prefix = bool(np.array_equal(self.cols, np.arange(d)))
        self._xa = np.ones(i + 1)

    def __call__(self, x: FloatArray) -> FloatArray:
        g = x[: self._d] if self._prefix else x[self.cols]
        # ||(g - mu_k) L_k||^2 for every component k
        y = np.einsum("ki,kij->kj", g - self.means, self.chol)
        lp = self.log_w - 0.5 * np.einsum("kj,kj->k", y, y)
        lp -= lp.max()
        w = np.exp(lp)
        w /= w.sum()
        self._xa[:-1] = x
        return (w @ self._maps).reshape(self._e, -1) @ self._xa


class _OneRowForward:
    """The learned forward model's ``fk_jac`` for one posture.

    A model that is the global revolute-chain fit alone (``basis="trig"``,
    ``local=False``: what :func:`~lpalfd.kinematics.learned.learn_forward_model` chooses
    on an exact revolute chain) is evaluated here as a product of per-joint factors
    (the same features, products and coefficients as the model's, so the same numbers
    to the last bit, about 10x cheaper for one row); any other model through its own
    ``_fk_jac``. The factors and products live in buffers allocated once: for one row
    numpy's cost is per call, not per number, and a frame evaluates the model 5-10 times.
    """

    def __init__(self, forward: Any) -> None:
        self.forward = forward
        coef = getattr(forward, "_coef", None)
        self.fast = coef is not None and not getattr(forward, "local", True)
        self.floor = float(getattr(forward, "error_floor", 0.0) or 0.0)
        self.floor_rad = float(getattr(forward, "error_floor_rad", 0.0) or 0.0)
        #: a pose model (its outputs a point and a rotation matrix's nine entries)
        self.pose = getattr(forward, "_rot", None) is not None
        #: the compiled kernels (_retarget_kernels) when numba is there, else None
        self.kernels: Any = None
        # the amortised leverage (_leverage): its matrix and per-row weights of each
        # column group (position, orientation), the posture's features being summed,
        # how far, the partial sums, the last complete leverages
        self._lev_w: FloatArray | None = None
        self._lev_c: FloatArray | None = None
        self._lev_phi: FloatArray | None = None
        self._lev_at = 0
        self._lev_acc = np.zeros(1)
        self._lev: FloatArray | None = None  # None: none yet
        if not self.fast:
            return
        self.coef = np.ascontiguousarray(coef, dtype=float)
        self.centre = np.ascontiguousarray(forward._centre, dtype=float)
        n = self.n = int(forward.n_joints)
        if self.coef.shape[0] > _LEV_EXACT_MAX:  # the amortised leverage's matrix, once
            levw = getattr(forward, "_levw", None)
            if levw is not None:  # |W phi|^2 weighted per row: W = V^T, weights w per group
                w = forward._eigv.T
                cw = np.maximum(np.asarray(levw, float), 0.0)
            else:  # W = L^T with G^-1 = L L^T, one leverage for every column
                w = np.linalg.cholesky(forward._ginv).T
                cw = np.ones((w.shape[0], 1))
            self._lev_w = np.ascontiguousarray(w)
            self._lev_c = np.ascontiguousarray(cw)
            self._lev_acc = np.zeros(cw.shape[1])
        try:
            from lpalfd.transfer import _retarget_kernels
        except ImportError:  # pragma: no cover - numba is a dependency; numpy then
            pass
        else:
            self.kernels = _retarget_kernels
            self._kbuf = np.empty((n + 1, self.coef.shape[0]))
            self._kwork = np.empty((n + 1, self.coef.shape[0] // 3, self.coef.shape[1]))
            self._kout = np.empty((n + 1, self.coef.shape[1]))
        r = n + 1
        # the factors' values, [1, 0, sin u (n), cos u (n), 1 - cos u (n)], written in
        # place; per joint the features are [1, sin u, 1 - cos u] and their derivatives
        # [0, cos u, sin u], gathered from there in one take
        self._f = np.empty(2 + 3 * n)
        self._f[0], self._f[1] = 1.0, 0.0
        self._sin, self._cos, self._omc = (self._f[2 + k * n : 2 + (k + 1) * n] for k in range(3))
        feats = [[0, 2 + j, 2 + 2 * n + j] for j in range(n)]
        derivs = [[1, 2 + n + j, 2 + j] for j in range(n)]
        # product row 0 takes every joint's features, row 1 + j joint j's derivative
        self._take = np.array(
            [derivs[j] if i == 1 + j else feats[j] for i in range(r) for j in range(n)],
            dtype=np.intp,
        ).ravel()
        self._a = np.empty((r, n, 3))
        self._a_flat = self._a.reshape(-1)
        # the Kronecker products in trig_features' order (the first joint the slowest
        # index): prod_j = prod_{j-1} (x) factor_j, as views set up once
        self._steps: list[tuple[FloatArray, FloatArray, FloatArray]] = []
        prev = self._a[:, 0].reshape(r, 3)
        for j in range(1, n):
            out = np.empty((r,) + (3,) * (j + 1))
            fac = self._a[:, j].reshape((r,) + (1,) * j + (3,))
            self._steps.append((prev.reshape((*prev.shape, 1)), fac, out))
            prev = out
        self._rows_view = prev.reshape(r, 3**n)

    def predict(self, q: FloatArray) -> tuple[FloatArray, float]:
        """``x (dim,)`` and the model's own uncertainty (m) at ``q`` (``BabbledArm.predict``,
        with its error floor)."""
        x, unc, _ = self.predict_pose(q)
        return x, unc

    def predict_pose(self, q: FloatArray) -> tuple[FloatArray, float, float]:
        """``x (dim,)``, the model's own uncertainty of the position (m) and, a pose
        model's, of the orientation (rad; NaN for a position model) at ``q``
        (``BabbledArm.predict_pose``, with its error floors)."""
        if not self.fast:
            if self.pose:
                x, _, unc, unc_r = self.forward.predict_pose(q[None])
                return x[0], float(unc[0]), float(unc_r[0])
            x, _, unc = self.forward.predict(q[None])
            return x[0], float(unc[0]), math.nan
        if self.kernels is not None:
            self.kernels.trig_rows(q, self.centre, self.coef, self._kbuf, self._kout, False)
            phi, x = self._kbuf[0], self._kout[0].copy()
        else:
            phi = self._rows(q)[0]
            x = phi @ self.coef
        lev = self._leverage(phi)
        unc = float(self.forward._sigma * math.sqrt(max(float(lev[0]), 0.0)))
        unc = math.hypot(unc, self.floor) if self.floor else unc
        if not self.pose:
            return x, unc, math.nan
        unc_r = float(self.forward._sigma_rad * math.sqrt(max(float(lev[-1]), 0.0)))
        return x, unc, math.hypot(unc_r, self.floor_rad)

    def _leverage(self, phi: FloatArray) -> FloatArray:
        """The global fit's leverages at the features ``phi`` per column group (the
        position's first, a pose model's orientation's last; ``BabbledArm._predict``'s:
        the plain fit's ``phi G^-1 phi`` for all, a ridge fit's ``|(phi V)^2| w``).

        With the 7-joint basis (2,187 terms) one exact leverage reads a 38 MB matrix, 2-4
        ms, more than the frame may cost. There it is amortised (a deviation from the
        offline estimate's arithmetic, not in the paper): the leverage of the posture of
        a frame is summed over the next :data:`_LEV_CHUNKS` frames, a slice of
        ``|W phi|^2`` per frame (``W`` with ``W^T W`` the leverage's matrix), and a
        frame's uncertainty is that of the last posture whose sum is complete (the first
        frame's computed whole): the model's own uncertainty lags by up to twice
        :data:`_LEV_CHUNKS` frames, the residual part of the estimate does not.
        """
        fw = self.forward
        levw = getattr(fw, "_levw", None)
        if self.coef.shape[0] <= _LEV_EXACT_MAX:
            if levw is not None:
                return ((phi @ fw._eigv) ** 2) @ levw
            return np.array([float(phi @ fw._ginv @ phi)])
        w, cw = self._lev_w, self._lev_c
        assert w is not None and cw is not None
        if self._lev is None:
            self._lev = ((w @ phi) ** 2) @ cw  # the first frame, whole
            return self._lev
        if self._lev_phi is None:
            self._lev_phi, self._lev_at = phi.copy(), 0
            self._lev_acc = np.zeros(cw.shape[1])
        i = self._lev_at  # the chunk of this frame, 0 .. _LEV_CHUNKS - 1
        a, b = (i * w.shape[0]) // _LEV_CHUNKS, ((i + 1) * w.shape[0]) // _LEV_CHUNKS
        part = w[a:b] @ self._lev_phi
        self._lev_acc += (part * part) @ cw[a:b]
        self._lev_at = i + 1
        if self._lev_at == _LEV_CHUNKS:
            self._lev, self._lev_phi = self._lev_acc, None
        return self._lev

    def point(self, q: FloatArray) -> FloatArray:
        """``x (3,)`` at ``q (n,)`` (no Jacobian)."""
        if self.kernels is not None:
            self.kernels.trig_rows(q, self.centre, self.coef, self._kbuf, self._kout, False)
            return self._kout[0].copy()
        return self(q)[0]

    def _rows(self, q: FloatArray) -> FloatArray:
        """The features and their derivatives per joint, ``(1 + n, 3^n)`` (a buffer: valid
        until the next call)."""
        u = q - self.centre
        np.sin(u, out=self._sin)
        np.cos(u, out=self._cos)
        np.subtract(1.0, self._cos, out=self._omc)
        self._f.take(self._take, out=self._a_flat)
        for prev, fac, out in self._steps:
            np.multiply(prev, fac, out=out)
        return self._rows_view

    def __call__(self, q: FloatArray) -> tuple[FloatArray, FloatArray]:
        """``x (3,)`` and ``J (3, n)`` at ``q (n,)``."""
        if not self.fast:
            x, jac = self.forward._fk_jac(q[None])
            return x[0], jac[0]
        out = self._rows(q) @ self.coef  # (1 + n, 3), a new array
        return out[0], out[1:].T


class _OneRowArm:
    """An :class:`~lpalfd.kinematics.arm.Arm`'s ``_fk_jac`` for one posture (the teacher).

    The same stages and arithmetic as ``Arm._forward_block`` with 3 x k matrices instead
    of batches (the batched layout costs about 0.15 ms per call for one row); another
    model (a teacher known by its babbling) through its own ``_fk_jac``.
    """

    def __init__(self, arm: Any) -> None:
        self.arm = arm
        self.stages = getattr(arm, "_stages", None)
        self.kinds = getattr(arm, "_kinds", None)
        self._eye3 = np.eye(3)
        # (q, x, J) of the last ik() solution (a stream's next warm start)
        self._last: tuple[FloatArray, FloatArray, FloatArray] | None = None
        self._pose_consts: tuple[FloatArray, ...] | bool | None = False  # False: not yet

    def _chain(self, q: FloatArray, jac: bool) -> tuple[FloatArray, FloatArray | None]:
        """The tool point and, with ``jac``, the Jacobian ``(3, n)`` (``Arm._forward_block``
        and ``Arm._fk_jac``'s arithmetic for one posture)."""
        assert self.stages is not None
        n = len(self.stages)
        qs = q.tolist()  # math.cos / sin of Python floats: the same numbers, cheaper
        pts = np.empty((n + 1, 3)) if jac else None
        axes = np.empty((n, 3)) if jac else None
        rot = None
        frame = np.zeros(3)
        tool = frame
        for i, st in enumerate(self.stages):
            m = st.cols if rot is None else rot @ st.cols  # (3, k)
            p = frame + m[:, 0]
            z = m[:, 1]
            if pts is not None and axes is not None:
                pts[i], axes[i] = p, z
            last = i == n - 1
            if st.prismatic:
                frame = p + z * qs[i]
                if last:
                    tool = frame + m[:, 2]
                else:
                    rot = m[:, 2:5]
            else:
                c, s = math.cos(qs[i]), math.sin(qs[i])
                frame = p
                if last:
                    tool = p + m[:, 2] + c * m[:, 3] + s * m[:, 4]
                else:
                    rot = m[:, 2:5] + c * m[:, 5:8] + s * m[:, 8:11]
        if pts is None or axes is None:
            return tool, None
        d = tool - pts[:-1]
        # z x d per joint, written out (np.cross costs more than the rest for 4 rows):
        # (z1 d2 - z2 d1, z2 d0 - z0 d2, z0 d1 - z1 d0) with the columns rolled
        j = axes[:, _ROLL1] * d[:, _ROLL2] - axes[:, _ROLL2] * d[:, _ROLL1]
        for i, kind in enumerate(self.kinds or ()):
            if kind == "prismatic":
                j[i] = axes[i]
        return tool, j.T

    def __call__(self, q: FloatArray) -> tuple[FloatArray, FloatArray]:
        """``x (3,)`` and ``J (3, n)`` at ``q (n,)``."""
        if self.stages is None:
            x, jac = self.arm._fk_jac(q[None])
            return x[0], jac[0]
        x, jac = self._chain(q, True)
        assert jac is not None
        return x, jac

    def point(self, q: FloatArray) -> FloatArray:
        """``x (3,)`` at ``q (n,)`` (no Jacobian)."""
        if self.stages is None:
            return self.arm._fk_jac(q[None])[0][0]
        return self._chain(q, False)[0]

    def batch(self, q: FloatArray) -> tuple[FloatArray, FloatArray]:
        """``solve_lm``'s ``fk_jac`` for a batch of one."""
        x, jac = self(q[0])
        return x[None], jac[None]

    def ik(self, target: FloatArray, q0: FloatArray, opt: Any) -> tuple[FloatArray, float]:
        """:func:`~lpalfd.kinematics.solver.solve_lm` for one target, without the batch
        bookkeeping (the same steps, damping schedule and limits; no nudges): the
        posture and its residual.

        A stream warm-starts at the previous solution: when ``q0`` is the posture the
        last call returned, its hand and Jacobian are that call's (kept, not computed
        again: a third of the teacher's cost per frame).
        """
        lo, hi = self.arm.lower, self.arm.upper
        last = self._last
        if last is not None and last[0] is q0:
            q, x, jac = last
        else:
            q = np.minimum(np.maximum(q0, lo), hi)
            x, jac = self(q)
        e = target - x
        r = math.sqrt(float(e @ e))
        lam = opt.damping
        eye = self._eye3
        for _ in range(opt.max_iter):
            if r <= opt.tol or lam > 1e8:
                break
            dq = jac.T @ _solve(jac @ jac.T + lam * eye, e)
            blocked = ((q <= lo) & (dq < 0)) | ((q >= hi) & (dq > 0))
            if blocked.any():
                jf = jac * ~blocked
                dq = (jf.T @ _solve(jf @ jf.T + lam * eye, e)) * ~blocked
            big = float(np.abs(dq).max())
            if big > opt.max_step:
                dq *= opt.max_step / big
            q_t = np.minimum(np.maximum(q + dq, lo), hi)
            x_t, j_t = self(q_t)
            e_t = target - x_t
            r_t = math.sqrt(float(e_t @ e_t))
            if r_t < r:
                q, x, jac, e, r = q_t, x_t, j_t, e_t, r_t
                lam = max(lam / 3.0, 1e-12)
            else:
                lam *= 5.0
        self._last = (q, x, jac)
        return q, r

    def hand(self, q: FloatArray) -> FloatArray:
        """The hand at ``q``: the last :meth:`ik` solution's without computing it again."""
        last = self._last
        if last is not None and last[0] is q:
            return last[1]
        return self(q)[0]

    # ------------------------------------------------------------ the hand's pose
    def pose_constants(self) -> tuple[FloatArray, ...] | None:
        """The chain's constants of the compiled pose kernels
        (``_retarget_kernels.chain_pose_jac``), or None (not a revolute Arm, or no numba):
        per joint ``R_o (I + K^2)``, ``R_o K``, ``-R_o K^2``, its origin's offset and
        ``R_o a``; the tool point and the tip rotation."""
        if self._pose_consts is not False:
            return self._pose_consts  # type: ignore[return-value]
        out = None
        origins = getattr(self.arm, "_origins", None)
        if origins is not None and all(k == "revolute" for k in self.kinds or ()):
            try:
                from lpalfd.transfer import _retarget_kernels  # noqa: F401
            except ImportError:  # pragma: no cover - numba is a dependency
                pass
            else:
                n = len(origins)
                a0, a1, a2 = (np.empty((n, 3, 3)) for _ in range(3))
                t_o, z_o = np.empty((n, 3)), np.empty((n, 3))
                for i, (o, a) in enumerate(zip(origins, self.arm._axes, strict=True)):
                    ro = o[:3, :3]
                    k = np.array([[0.0, -a[2], a[1]], [a[2], 0.0, -a[0]], [-a[1], a[0], 0.0]])
                    kk = k @ k
                    a0[i], a1[i], a2[i] = ro @ (np.eye(3) + kk), ro @ k, -ro @ kk
                    t_o[i], z_o[i] = o[:3, 3], ro @ a
                tool = np.asarray(self.arm._t_tool, float)
                tip = np.ascontiguousarray(self.arm._tip_rot, dtype=float)
                out = (a0, a1, a2, t_o, z_o, tool, tip)
        self._pose_consts = out
        return out

    def ik_pose(
        self, point: FloatArray, rot: FloatArray, q0: FloatArray, *, tol: float,
        max_iter: int, weight: float,
    ) -> tuple[FloatArray, FloatArray, FloatArray, float, float]:  # fmt: skip
        """The teacher's pose IK for one target from ``q0`` (``Arm.ik_pose``, the offline
        ``teacher_pose_path``'s solver, for a batch of one; compiled for a revolute
        chain): the posture, its tool point and orientation, the position miss (m) and
        the angle (rad) to the target."""

        consts = self.pose_constants()
        arm = self.arm
        if consts is not None:
            from lpalfd.transfer import _retarget_kernels as k

            q, _, pos, rr = k.pose_ik(
                point, rot, q0, arm.lower, arm.upper, *consts, weight, tol, max_iter,
                1e-3, 0.5,
            )  # fmt: skip
        else:
            res = arm.ik_pose(point[None], rot[None], q0[None], weight=weight, tol=tol,
                              max_iter=max_iter)  # fmt: skip
            q = res.q[0]
            pos, rr = (v[0] for v in arm.fk_pose(q[None]))
        dp = point - pos
        return q, pos, rr, math.sqrt(float(dp @ dp)), _angle(rr, rot)

    def fk_pose(self, q: FloatArray) -> tuple[FloatArray, FloatArray]:
        """The tool point (3,) and orientation (3, 3) at ``q``."""
        consts = self.pose_constants()
        if consts is None:
            pos, rr = self.arm.fk_pose(q[None])
            return pos[0], rr[0]
        from lpalfd.transfer import _retarget_kernels as k

        pos, rr, jac = np.empty(3), np.empty((3, 3)), np.empty((6, q.size))
        k.chain_pose_jac(q, *consts, pos, rr, jac)
        return pos, rr


def _angle(ra: FloatArray, rb: FloatArray) -> float:
    """The angle (rad) of ``ra^T rb`` (``taskspace.rotations.angle_between`` for one
    pair: from the skew part and the trace, accurate near 0 as the rotation vector's)."""
    (a, b, c), (d, e, f), (g, h, i) = (ra.T @ rb).tolist()  # Python floats: cheaper
    v0, v1, v2 = h - f, c - g, d - b
    return math.atan2(0.5 * math.sqrt(v0 * v0 + v1 * v1 + v2 * v2), 0.5 * (a + e + i - 1.0))


def _nearest_rotation(m: FloatArray) -> FloatArray:
    """The rotation nearest (Frobenius) to a 3 x 3 matrix
    (``taskspace.rotations.nearest_rotations`` for one)."""
    u, _, vt = np.linalg.svd(m)
    if np.linalg.det(u @ vt) < 0:
        u[:, 2] = -u[:, 2]
    return u @ vt


def _quat_matrix(q: FloatArray) -> FloatArray:
    """The rotation matrix of a unit quaternion ``x, y, z, w`` (scalar last)."""
    x, y, z, w = q.tolist()
    return np.array(
        [
            [1 - 2 * (y * y + z * z), 2 * (x * y - z * w), 2 * (x * z + y * w)],
            [2 * (x * y + z * w), 1 - 2 * (x * x + z * z), 2 * (y * z - x * w)],
            [2 * (x * z - y * w), 2 * (y * z + x * w), 1 - 2 * (x * x + y * y)],
        ]
    )


# ---------------------------------------------------------------------- retargeter
class Retargeter:
    """Causal frame-by-frame retargeting with a fitted transfer model.

    Parameters
    ----------
    model : TransferModel
    input : {"position", "joints", "keypoints"}
        What a frame is: a hand position ``(3,)`` in the teacher frame (m), teacher joints
        ``(n_teacher,)`` (rad), or a mapping of skeleton roles (``shoulder``, ``elbow``,
        ``wrist``, ``other_shoulder`` and ``hips`` or ``left_hip``/``right_hip``, see
        :mod:`lpalfd.data.skeleton`) to ``(3,)`` positions in the tracker's frame.
        A pose model (``model.task == "pose"``, issue 27) follows the hand's orientation
        too: a ``"position"`` frame is then the hand's pose in the teacher frame, as a
        pose demonstration's rows (``x, y, z, qx, qy, qz, qw``: a unit quaternion, scalar
        last), given as those 7 numbers, a pair ``(position (3,), orientation)`` or a
        mapping with ``position`` and ``orientation`` (the quaternion, or a rotation
        matrix ``(3, 3)`` whose columns are the hand frame's axes); a ``"joints"`` frame
        the 7 joints of the teacher with its wrist (``model.teacher``); ``"keypoints"``
        is refused (the offline keypoint pose reader's hand frame offset is a mean over
        the whole clip: not causal).
    arm : {"left", "right"}
        The demonstrating arm of a keypoint frame.
    filter : "auto", dict, OneEuroFilter or None
        The causal low-pass (module docstring): ``"auto"`` the One Euro filter with
        ``min_cutoff`` 1 Hz, ``d_cutoff`` 1 Hz and :data:`FILTER_BETA`; a dict overrides
        some of them; None: off.
    refine : bool, optional
        Default: the model's setting (``[transfer] refine``).
    refine_iter : int
        Levenberg-Marquardt iterations at most per frame.
    posture_weight, smooth_weight : float
        The refinement's weights (m/rad), as offline.
    limits : dict, optional
        ``{"velocity": {joint: rad/s}, "acceleration": {joint: rad/s^2}}``; default the
        model's ``limits``. A joint without a limit is not limited.
    start : array_like (n,), optional
        The robot's posture when the stream starts (it moves from there within the
        limits). Default: the first frame's refined posture (the robot is assumed to be
        there already, as a replayed offline skill starts at its first sample).
    max_extrapolation : float
        Seconds without a frame during which the desired motion is extrapolated at its
        last velocity (:meth:`missing`); then the robot brakes and holds.
    max_distance : float
        Outside the babbled region beyond this many typical sample gaps (the estimate's
        honesty rule, :func:`lpalfd.transfer.estimate.estimate_error`).
    """

    def __init__(
        self,
        model: TransferModel,
        *,
        input: str = "position",
        arm: str = "left",
        filter: OneEuroFilter | Mapping[str, float] | str | None = "auto",
        refine: bool | None = None,
        refine_iter: int = 5,
        posture_weight: float = DEFAULT_POSTURE_WEIGHT,
        smooth_weight: float = DEFAULT_SMOOTH_WEIGHT,
        limits: Mapping[str, Mapping[str, float]] | None = None,
        start: ArrayLike | None = None,
        max_extrapolation: float = 0.1,
        max_distance: float = DEFAULT_MAX_DISTANCE,
    ) -> None:
        if input not in INPUTS:
            raise ConfigError(f"input must be one of {INPUTS}, got {input!r}")
        #: a pose model: the frames' hand orientation is followed too (issue 27's chain)
        self.pose = getattr(model, "task", "position") == "pose"
        if self.pose and input == "keypoints":
            raise ConfigError(
                "a pose model streams input 'position' (the hand's pose: x, y, z, qx, qy, "
                "qz, qw) or 'joints' (the 7 teacher joints), not 'keypoints' (their hand "
                "orientation needs a whole clip's offset)"
            )
        if arm not in ("left", "right"):
            raise ConfigError(f"arm must be 'left' or 'right', got {arm!r}")
        if isinstance(refine_iter, bool) or not isinstance(refine_iter, int) or refine_iter < 1:
            raise ConfigError(f"refine_iter must be an integer >= 1, got {refine_iter!r}")
        if not (math.isfinite(max_extrapolation) and max_extrapolation >= 0):
            raise ConfigError(f"max_extrapolation must be >= 0 s, got {max_extrapolation!r}")
        self.model = model
        self.input = input
        self.arm = arm
        self.teacher = model.teacher.load()
        # a pose model's refinement and estimate are on the learned model of the tool's
        # pose, as offline (make_skill)
        self.forward = model.pose_model() if self.pose else model.forward_model()
        self.n = model.n_joints
        self.lower, self.upper = model.lower.copy(), model.upper.copy()
        if self.forward is not None:  # never outside the babbled ranges (as offline)
            self.lower = np.maximum(self.lower, self.forward.lower)
            self.upper = np.minimum(self.upper, self.forward.upper)
        self.do_refine = (model.settings.refine if refine is None else bool(refine)) and (
            self.forward is not None
        )
        self.refine_iter = int(refine_iter)
        self.alpha2 = float(posture_weight) ** 2
        self.beta2 = float(smooth_weight) ** 2
        self.max_extrapolation = float(max_extrapolation)
        self.max_distance = float(max_distance)
        lim = model.limits if limits is None else limits
        self.v_max = self._limit_vector(lim, "velocity")
        self.a_max = self._limit_vector(lim, "acceleration")
        self._a_all_finite = bool(np.all(np.isfinite(self.a_max)))
        self._a_any_finite = bool(np.any(np.isfinite(self.a_max)))
        self._a_finite = np.isfinite(self.a_max)
        self._neg_v_max = -self.v_max
        if isinstance(filter, str):
            if filter != "auto":
                raise ConfigError(
                    f"filter must be 'auto', None, a dict or a OneEuroFilter, got {filter!r}"
                )
            filter = {}
        if isinstance(filter, Mapping):
            filter = {"beta": FILTER_BETA[input], **filter}
        if isinstance(filter, OneEuroFilter):
            self._filter_proto: dict[str, float] | None = {
                "min_cutoff": filter.min_cutoff, "beta": filter.beta,
                "d_cutoff": filter.d_cutoff,
            }  # fmt: skip
        elif filter is None:
            self._filter_proto = None
        else:
            self._filter_proto = dict(filter)
        self._t_rh = np.asarray(model.alignment.matrix, float)  # T_R^H
        self._rot_rh = np.ascontiguousarray(self._t_rh[:3, :3])
        self._pos_rh = self._t_rh[:3, 3].copy()
        self._n_teacher = int(self.teacher.n_joints)
        # the LPA's input, [q_h, x_h] (x_h a pose model's point and rotation matrix entries)
        self._row = np.empty(self._n_teacher + (12 if self.pose else 3))
        self._teacher_fk = _OneRowArm(self.teacher)
        self._lpa = _OneRowLPA(model.lpa, n_out=self.n)
        self._fk_jac = None if self.forward is None else _OneRowForward(self.forward)
        self._relaxes = np.array(_RELAXATION, float)
        # the descent's output weights: 1 for a position; a pose's the offline
        # refinement's (refine.DEFAULT_ORIENTATION_WEIGHT: one radian costs 0.1 m), so
        # that the miss, STREAM_AIM and the reach tolerance are the weighted pose residual
        # of refine_trajectory and continuity_repair (m)
        self._w_out = np.ones(3)
        if self.pose:
            from lpalfd.taskspace.rotations import polar_rotation
            from lpalfd.transfer.pose import SPACE

            self._w_out = SPACE.residual_weights(DEFAULT_ORIENTATION_WEIGHT)
            # a hand orientation R asks the tool for turn R R_c^T (transfer.pose.demo_target)
            self._turn = polar_rotation(self._t_rh)
            assert model.tool_offset is not None
            self._rc_t = np.ascontiguousarray(np.asarray(model.tool_offset, float).T)
            home = np.asarray(model.teacher_home, float)
            p_home, r_home = self._teacher_fk.fk_pose(home)
            # the pose IK compiled (or loaded) here, not in the first frame
            self._teacher_fk.ik_pose(p_home, r_home, home, tol=_TEACHER_POSE_TOL,
                                     max_iter=2, weight=POSE_IK_WEIGHT)  # fmt: skip
        if self._fk_jac is not None and self._fk_jac.kernels is not None:
            # compiled (or loaded from numba's cache) here, not in the first frame
            self._evals_left = 2
            c = self._fk_jac.centre.copy()
            self._descend(c, self._fk_jac.point(c), np.zeros(self.n))
        self._eye = np.eye(self.n)
        self._zero = np.zeros(self.n)
        self._lo_list, self._hi_list = self.lower.tolist(), self.upper.tolist()
        # the babbled hands, for the refinement's start nearest a missed target (a pose
        # model's poses in the weighted features: nearest in the refinement's miss)
        self._x_tree = None
        if self.forward is not None:
            xb = np.asarray(self.forward.x_, float)
            self._x_tree = cKDTree(xb * self._w_out if self.pose else xb[:, :3])
        # _limited's buffers: [upper, -lower] and the sign that makes them distances
        self._bounds = np.vstack([self.upper, -self.lower])
        self._bound_sign = np.array([[1.0], [-1.0]])
        self._dist_buf = np.empty((3, self.n))
        self._teacher_opt = (
            self.teacher.lm_options(tol=defaults.TRACE_IK_TOL, max_iter=300)
            if hasattr(self.teacher, "lm_options")
            else None
        )
        self._start = None if start is None else self._check_q(start, "start")
        # computed once here, not in the first frame's latency
        self._spacing = math.nan if self.forward is None else float(self.forward.spacing)
        self.reset()

    # ------------------------------------------------------------------ set-up
    def _limit_vector(self, lim: Mapping[str, Mapping[str, float]], kind: str) -> FloatArray:
        table = dict(lim.get(kind, {}) or {})
        out = np.full(self.n, np.inf)
        for i, j in enumerate(self.model.joints):
            if j in table:
                v = float(table[j])
                if not (v > 0):
                    raise ConfigError(f"limits {kind} {j!r} must be > 0, got {v!r}")
                out[i] = v
        return out

    def _check_q(self, q: ArrayLike, what: str) -> FloatArray:
        a = np.asarray(q, dtype=float).ravel()
        if a.size != self.n or not np.all(np.isfinite(a)):
            raise ConfigError(f"{what} must be {self.n} finite joint values ({self.model.joints})")
        return np.clip(a, self.lower, self.upper)

    def reset(self, start: ArrayLike | None = None) -> None:
        """Start over (no past frames); ``start``: the robot's posture now (see the class)."""
        if start is not None:
            self._start = self._check_q(start, "start")
        self.filter = None if self._filter_proto is None else OneEuroFilter(**self._filter_proto)
        # a pose frame's orientation (its rotation matrix entries) is filtered on its own:
        # its unit is not the position's (the cut-off follows its own speed, rad/s), then
        # projected back onto a rotation
        self._rot_filter = None
        if self.filter is not None and self.pose and self.input == "position":
            proto = self._filter_proto or {}
            self._rot_filter = OneEuroFilter(
                min_cutoff=proto.get("min_cutoff", 1.0), d_cutoff=proto.get("d_cutoff", 1.0),
                beta=FILTER_BETA["orientation"],
            )  # fmt: skip
        self.last_frame_t: float | None = None
        self.last_cmd: Command | None = None
        self.q_teacher: FloatArray = np.asarray(self.model.teacher_home, float).copy()
        self.q_des: FloatArray | None = None  # the refined posture of the last frame
        self.v_des = np.zeros(self.n)
        self.correction = np.zeros(self.n)
        self.target: FloatArray | None = None
        self._lpa_clipped = False
        self._evals = 0
        self._miss = 0.0  # the refinement's learned-model miss (m) of the last frame
        self._steps: deque[float] = deque(maxlen=_STEP_WINDOW)  # the desired postures' steps
        self._jump: float | None = None  # _jump_limit's value until the next step
        self._periods: deque[float] = deque(maxlen=_PERIOD_WINDOW)
        self._period: float | None = None

    @property
    def period(self) -> float | None:
        """The frames' nominal period (median of the recent ones), None before two frames."""
        if self._period is None and self._periods:
            self._period = statistics.median(self._periods)  # kept until the next frame
        return self._period

    # ------------------------------------------------------------------ frames
    def _parse(self, frame: Any) -> FloatArray:
        """The frame as a float vector (teacher joints or position); DataError if malformed."""
        if self.input == "keypoints":
            return self._keypoint_joints(frame)
        if self.pose and self.input == "position":
            return self._pose_frame(frame)
        size = 3 if self.input == "position" else self.teacher.n_joints
        try:
            a = np.asarray(frame, dtype=float).ravel()
        except (TypeError, ValueError):
            raise DataError(f"malformed frame: expected {size} numbers ({self.input})") from None
        if a.size != size:
            raise DataError(
                f"malformed frame: expected {size} numbers ({self.input}), got {a.size}"
            )
        if not np.all(np.isfinite(a)):
            raise DataError(f"malformed frame: NaN/inf in the {self.input}")
        return a

    def _pose_frame(self, frame: Any) -> FloatArray:
        """A hand pose frame as ``[x, y, z]`` and the rotation matrix's entries column by
        column (the pose samples' features, ``transfer.pose.SPACE``); DataError if bad."""
        need = (
            "a pose model's frame is the hand's pose: x, y, z, qx, qy, qz, qw (7 numbers), "
            "(position, orientation) or {position, orientation}"
        )
        if isinstance(frame, Mapping):
            if "position" not in frame or "orientation" not in frame:
                raise DataError(f"malformed frame: {need}; it has {sorted(map(str, frame))}")
            parts: Any = (frame["position"], frame["orientation"])
        elif isinstance(frame, tuple | list) and len(frame) == 2:
            parts = frame
        else:
            try:
                a = np.asarray(frame, dtype=float).ravel()
            except (TypeError, ValueError):
                raise DataError(f"malformed frame: {need}") from None
            if a.size != 7:
                raise DataError(f"malformed frame: {need}; got {a.size} numbers")
            parts = (a[:3], a[3:])
        try:
            p = np.asarray(parts[0], dtype=float).ravel()
            o = np.asarray(parts[1], dtype=float)
        except (TypeError, ValueError):
            raise DataError(f"malformed frame: {need}") from None
        if p.size != 3 or o.size not in (4, 9):
            raise DataError(
                f"malformed frame: {need}; got {p.size} position and {o.size} orientation numbers"
            )
        if not (np.all(np.isfinite(p)) and np.all(np.isfinite(o))):
            raise DataError("malformed frame: NaN/inf in the hand pose")
        if o.size == 4:
            norm = float(np.linalg.norm(o))
            if not abs(norm - 1.0) <= QUAT_TOLERANCE:
                raise DataError(
                    f"malformed frame: a quaternion of norm {norm:.6g}; the orientation is a "
                    f"unit quaternion x, y, z, w (scalar last), norm 1 +- {QUAT_TOLERANCE:g}"
                )
            rot = _quat_matrix(o.ravel() / norm)
        else:
            rot = o.reshape(3, 3)
            if np.abs(rot.T @ rot - np.eye(3)).max() > 1e-3 or np.linalg.det(rot) <= 0:
                raise DataError("malformed frame: the orientation matrix is not a rotation")
            rot = _nearest_rotation(rot)
        out = np.empty(12)
        out[:3] = p
        out[3:] = rot.T.ravel()  # column-major, as the pose samples' features
        return out

    def _filtered(self, a: FloatArray, dt: float) -> FloatArray:
        """The frame through the causal filter (a pose: its point and its rotation
        filtered apart, the rotation projected back)."""
        assert self.filter is not None
        if self._rot_filter is None:
            return self.filter(a, dt)
        out = np.empty(12)
        out[:3] = self.filter(a[:3], dt)
        rot = _nearest_rotation(self._rot_filter(a[3:], dt).reshape(3, 3).T)
        out[3:] = rot.T.ravel()
        return out

    def _to_robot(self, target_h: FloatArray) -> FloatArray:
        """The frame's target in the robot frame: ``T_R^H`` of the point; a pose's tool
        orientation ``turn R R_c^T`` too (``transfer.pose.demo_target``)."""
        p = self._rot_rh @ target_h[:3] + self._pos_rh
        if not self.pose:
            return p
        rot = self._turn @ target_h[3:].reshape(3, 3).T @ self._rc_t
        out = np.empty(12)
        out[:3] = p
        out[3:] = rot.T.ravel()
        return out

    def _keypoint_joints(self, frame: Any) -> FloatArray:
        from lpalfd.data.skeleton import joint_angles_from_directions, skeleton_directions

        if not isinstance(frame, Mapping):
            raise DataError("malformed frame: keypoints must map roles to (x, y, z)")
        pts: dict[str, FloatArray] = {}
        for role, v in frame.items():
            try:
                a = np.asarray(v, dtype=float).reshape(1, 3)
            except (TypeError, ValueError):
                raise DataError(f"malformed frame: keypoint {role!r} is not 3 numbers") from None
            if not np.all(np.isfinite(a)):
                raise DataError(f"malformed frame: keypoint {role!r} is NaN/inf")
            pts[str(role)] = a
        missing = [r for r in ("shoulder", "elbow", "wrist", "other_shoulder") if r not in pts]
        if missing:
            raise DataError(f"malformed frame: missing keypoint(s) {missing}")
        try:
            upper, fore = skeleton_directions(pts, self.arm, np.zeros(1))  # type: ignore[arg-type]
            q = joint_angles_from_directions(upper, fore, self.teacher)[0]
        except DataError as exc:
            raise DataError(f"malformed frame: {exc}") from None
        # undefined angles (straight elbow: roll; upper arm along the shoulder line:
        # pitch) keep the previous frame's value, as the offline projection takes the
        # nearest defined frame's
        if np.sin(q[3]) < 1e-3:
            q[2] = self.q_teacher[2]
        if abs(np.cos(q[1])) < 1e-9:
            q[0] = self.q_teacher[0]
        return q

    def _teacher_joints(self, a: FloatArray) -> tuple[FloatArray, FloatArray, float]:
        """Teacher joints, the LPA's source hand position (a pose model's pose features)
        and a position frame's IK residual (m)."""
        if self.pose:
            return self._teacher_pose(a)
        if self.input == "position":
            # warm start at the previous frame's joints, as the offline trace (not moved
            # on by their last step: the human arm is redundant for a position, and a
            # start moved on would carry the self-motion on from frame to frame)
            q0 = self.q_teacher
            if self._teacher_opt is not None and self._teacher_fk.stages is not None:
                q_h, res = self._teacher_fk.ik(a, q0, self._teacher_opt)
            elif self._teacher_opt is not None:
                r = solve_lm(
                    self._teacher_fk.batch, a[None], q0[None], self.teacher.lower,
                    self.teacher.upper, self._teacher_opt,
                )  # fmt: skip
                q_h, res = r.q[0], float(r.residual[0])
            else:
                ik = self.teacher.ik(a[None], q0[None], tol=defaults.TRACE_IK_TOL)
                q_h, res = ik.q[0], float(ik.residual[0])
            # converged: the hand is at the frame's position (to the trace's 1e-6 m
            # tolerance), no second FK
            x_h = a if res <= defaults.TRACE_IK_TOL else self._teacher_fk.hand(q_h)
            return q_h, x_h, res
        q_h = np.minimum(np.maximum(a, self.teacher.lower), self.teacher.upper)
        x_h = self._teacher_fk.point(q_h)
        return q_h, x_h, 0.0

    def _teacher_pose(self, a: FloatArray) -> tuple[FloatArray, FloatArray, float]:
        """A pose model's teacher joints and hand pose features: a position frame's
        pose IK warm-started at the previous frame's joints (the offline
        ``teacher_pose_trajectory``'s solve from the predecessor; the first frame from the
        teacher home, as its first sample), a joints frame's pose by FK."""
        x_h = np.empty(12)
        self._teacher_res_rad = 0.0
        if self.input == "position":
            # C order, as the compiled solver was called with in the constructor (another
            # layout is another signature, compiled in the first frame: 40 ms)
            r_t = np.ascontiguousarray(a[3:].reshape(3, 3).T)
            q_h, pos, rot, res, ang = self._teacher_fk.ik_pose(
                a[:3], r_t, self.q_teacher, tol=_TEACHER_POSE_TOL,
                max_iter=_TEACHER_POSE_ITER, weight=POSE_IK_WEIGHT,
            )  # fmt: skip
            self._teacher_res_rad = ang
        else:
            q_h = np.minimum(np.maximum(a, self.teacher.lower), self.teacher.upper)
            pos, rot = self._teacher_fk.fk_pose(q_h)
            res = 0.0
        # the source is the pose the teacher reaches (offline: its FK along the trace)
        x_h[:3] = pos
        x_h[3:] = rot.T.ravel()
        return q_h, x_h, res

    # ------------------------------------------------------------ refinement
    def _refine(self, q_lpa: FloatArray, y: FloatArray) -> FloatArray:
        """A few LM iterations of the one-sample refinement (module docstring, 5.).

        The cost's terms are carried along with the posture (residual, posture change,
        correction change, their squares) and the gradient and Gauss-Newton matrix are
        formed once per accepted step, not per damping trial: for one sample of a few
        joints the time is numpy's per-call cost, and these are the same numbers as
        forming them again.
        """
        assert self._fk_jac is not None
        fk_jac = self._fk_jac
        lo, hi = self.lower, self.upper
        lower, upper = np.maximum, np.minimum  # clip(v, lo, hi) = upper(lower(v, lo), hi)
        self._evals_left = MAX_EVALS
        q, rr = self._descend(q_lpa, y, self.correction)
        aim2 = STREAM_AIM**2
        cands = [(q, rr)]
        # the posture jumped away from the previous frame's (the LPA extrapolates wildly
        # near the babbling's edge, and near a singularity of the target - the hand near
        # the base axis - its joint swings while the hand stays put): plain damped IK from
        # the previous posture (no posture term, which pulls toward the branch the LPA
        # jumped to, nor smoothness, which held a planned tennis serve on the xArm7 1.5 mm
        # off a target the offline transfer reached to 0.4 mm). The causal half
        # of the offline continuity_repair, which re-solves each jump (a step beyond
        # refine.joint_jumps' size, JUMP_FACTOR x the median step: of the recent steps
        # here) from the previous sample: a dance on the UR5 jumped to a posture 0.85 m
        # off for 50 ms where the offline transfer reached it; a planned tennis serve on
        # the xArm7, every frame reached, swung joint 1 by 1.6 rad in one frame and stayed
        # 4 rad from the offline transfer for 80 % of the clip, then missed by 43.9 mm
        # where that branch stopped reaching and the offline one did not
        step = 0.0 if self.q_des is None else float(np.abs(q - self.q_des).max())
        if step > JUMP_MIN_RAD and (rr > aim2 or step > self._jump_limit()):
            assert self.q_des is not None
            cands.append(self._descend(self.q_des, y, self._zero, ik=True))
        # still missed: the descent from the babbled posture whose hand is nearest the
        # target (as BabbledArm.reachable starts its IK). The warm start stays in the basin
        # it is in; at a joint-range corner or on an IK branch that has stopped reaching
        # the target, the stream has no future frames to tell it (the offline refinement
        # has, and changes branch early). A dance on the UR5 (one babbling round) ran into
        # the corner of two joints' ranges and missed by 5-23 mm for 30 ms where the
        # offline transfer reached every frame (the LPA's posture, the start this replaces,
        # led to the same corner). Run on every missed frame (the LPA's posture was tried
        # every second one only, for its cost): the evaluation budget bounds the cost.
        if min(c[1] for c in cands) > aim2 and self._evals_left > 0:
            assert self._x_tree is not None and self.forward is not None
            q_near = self.forward.q_[self._x_tree.query(y * self._w_out if self.pose else y)[1]]
            cands.append(self._descend(q_lpa, y, q_near - q_lpa))
        # still above the aim: plain IK on from the best result (its descent stopped at
        # refine_iter steps a stage while converging, e.g. moving between IK branches in
        # a fast serve: 1.34 mm at one frame on the UR5 where the offline transfer
        # reached to 0.01 and the next frame to 0.03 mm); within the evaluation budget
        if min(c[1] for c in cands) > aim2 and self._evals_left > 0:
            q_best = min(cands, key=lambda c: c[1])[0]
            cands.append(self._descend(q_best, y, self._zero, ik=True))
        q, rr = self._pick(cands)
        # never kept when it misses by more than the LPA's posture (as offline; a
        # reached target needs no check)
        miss = self._miss = math.sqrt(rr)
        self._evals = MAX_EVALS - self._evals_left
        if miss <= DEFAULT_REACH_TOL:
            return q
        q_lpa = upper(lower(q_lpa, lo), hi)
        self._evals += 1
        r_lpa = fk_jac.point(q_lpa) - y
        if self.pose:  # the weighted pose residual, as the refinement's miss
            r_lpa *= self._w_out
        miss_lpa = math.sqrt(float(r_lpa @ r_lpa))
        if miss > miss_lpa:
            self._miss = miss_lpa
            return q_lpa
        return q

    def _pick(self, cands: list[tuple[FloatArray, float]]) -> tuple[FloatArray, float]:
        """The refinement's result among its descents ``(q, squared miss)``: the closest,
        unless one that follows on from the previous posture (no jump) misses by at most
        the reach tolerance more: a branch change only where it gains more than that (the
        offline continuity_repair keeps a continuous solution within the tolerance; out
        of reach, a planned tennis serve on the xArm7 changed branch for a 0.2 mm gain and
        missed by 43.9 mm 15 frames later, where the offline transfer's branch reached)."""
        best = min(cands, key=lambda c: c[1])
        if self.q_des is None or len(cands) == 1:
            return best
        limit = self._jump_limit()
        on = [c for c in cands if float(np.abs(c[0] - self.q_des).max()) <= limit]
        if on:
            cont = min(on, key=lambda c: c[1])
            if math.sqrt(cont[1]) <= math.sqrt(best[1]) + DEFAULT_REACH_TOL:
                return cont
        return best

    def _jump_limit(self) -> float:
        """The step (rad, largest joint) beyond which a frame's posture jumps: the offline
        rule (refine._steps) on the recent steps."""
        if self._jump is None:  # once per frame (the median sorts the window)
            med = statistics.median(self._steps) if self._steps else 0.0
            self._jump = max(JUMP_FACTOR * med, JUMP_MIN_RAD)
        return self._jump

    def _other_branch(self, q_lpa: FloatArray, y: FloatArray, q: FloatArray) -> FloatArray | None:
        """A posture that reaches the target ``y`` (the learned model's miss <= the reach
        tolerance) from another basin than ``q``'s, or None.

        The starts: the babbled postures whose hands are the :data:`BRANCH_NEIGHBOURS`
        nearest the target, farther than :data:`BRANCH_MIN_RAD` from ``q`` and from each
        other (other IK branches), at most :data:`BRANCH_STARTS`, within
        :data:`BRANCH_EVALS` evaluations. Why: the warm start follows its branch, and where
        that branch stops reaching (a joint-range corner) the offline refinement, which
        sees the frames ahead, may already be on another one that reaches. Measured
        without limits (bench_stream, planned round): cmu_05_06 x xArm7 1.06 -> 0.82 mm
        from the offline transfer at the frames it reaches, tennis x xArm7 1.00 -> 0.97 mm
        (its largest per-frame difference 19.0 -> 4.3 mm). Whether the robot may change
        branch there is the caller's (the limits).
        """
        assert self._x_tree is not None and self.forward is not None
        k = min(BRANCH_NEIGHBOURS, self.forward.q_.shape[0])
        idx = self._x_tree.query(y * self._w_out if self.pose else y, k=k)[1]
        cands = self.forward.q_[np.atleast_1d(idx)]
        cands = cands[np.abs(cands - q).max(axis=1) > BRANCH_MIN_RAD]
        self._evals_left = BRANCH_EVALS
        best, best_rr = None, DEFAULT_REACH_TOL**2
        tried: list[FloatArray] = []
        for qb in cands:
            if any(float(np.abs(qb - t).max()) <= BRANCH_MIN_RAD for t in tried):
                continue  # a basin tried already
            tried.append(qb)
            q2, rr2 = self._descend(q_lpa, y, qb - q_lpa)
            if rr2 <= best_rr:
                best, best_rr = q2, rr2
            if len(tried) >= BRANCH_STARTS or self._evals_left <= 0:
                break
        self._evals += BRANCH_EVALS - self._evals_left
        return best

    def _descend(
        self, q_lpa: FloatArray, y: FloatArray, corr: FloatArray, *, ik: bool = False
    ) -> tuple[FloatArray, float]:
        """The LM iterations from ``q_lpa + corr`` (``corr`` the previous correction):
        the posture and its squared miss. ``ik``: without the posture and smoothness
        terms (plain damped IK from the start, as the offline continuity_repair's),
        three times ``refine_iter`` iterations."""
        assert self._fk_jac is not None
        fk_jac = self._fk_jac
        a2, beta2, iters = (0.0, 0.0, 3 * self.refine_iter) if ik else (
            self.alpha2, self.beta2, self.refine_iter
        )  # fmt: skip
        if fk_jac.kernels is not None:  # the same descent compiled (_retarget_kernels)
            q, rr, self._evals_left = fk_jac.kernels.descend(
                q_lpa, y, self._w_out, corr, self.lower, self.upper, fk_jac.centre,
                fk_jac.coef, fk_jac._kwork, a2, beta2, self._relaxes,
                iters, self._evals_left, STREAM_AIM, _MAX_STEP,
            )  # fmt: skip
            return q, rr
        lo, hi = self.lower, self.upper
        lower, upper = np.maximum, np.minimum  # clip(v, lo, hi) = upper(lower(v, lo), hi)
        if self.pose:  # the weighted features (refine.WeightedPoseModel)
            w_out, plain = self._w_out, fk_jac

            def fk_jac(q: FloatArray) -> tuple[FloatArray, FloatArray]:
                x, jac = plain(q)
                return x * w_out, jac * w_out[:, None]

            y = y * w_out
        q = upper(lower(q_lpa + corr, lo), hi)
        x, jac = fk_jac(q)
        self._evals_left -= 1
        r = x - y
        dq = q - q_lpa
        dc = dq - corr
        rr, dqq, dcc = float(r @ r), float(dq @ dq), float(dc @ dc)
        with np.errstate(invalid="ignore"):  # a singular system: NaN, handled below
            # the offline schedule (refine.SMOOTH_RELAXATION: 0.1, then 0.01) where the
            # target stays unreached; skipping 0.1 (as this did) let the relaxed
            # correction swing to another IK branch more often (a planned tennis serve on
            # the UR5: 8.4 mm from the offline transfer at a frame it reaches, 1.0 mm so)
            for relax in _RELAXATION:
                b2 = beta2 * relax
                cost = rr + a2 * dqq + b2 * dcc
                lam = 1e-4
                fresh = True  # the posture (or b2) changed: gradient and J'J again
                for _ in range(iters):
                    if fresh:
                        grad = jac.T @ r + a2 * dq + b2 * dc
                        # joints at a range limit that the gradient pushes out are held
                        # (no mask needed, the usual case, when no joint is at a limit)
                        bounded = any(
                            a <= b or a >= c
                            for a, b, c in zip(
                                q.tolist(), self._lo_list, self._hi_list, strict=True
                            )
                        )  # (in Python: four numpy calls cost more for a few joints)
                        if bounded:
                            free = ~(((q <= lo) & (grad > 0)) | ((q >= hi) & (grad < 0)))
                            jf = jac * free
                            jtj = jf.T @ jf
                            rhs = -np.where(free, grad, 0.0)
                        else:
                            jtj = jac.T @ jac
                            rhs = -grad
                        fresh = False
                    step = _solve(jtj + (a2 + b2 + lam) * self._eye, rhs)
                    if bounded:
                        step[~free] = 0.0
                    big = float(np.abs(step).max())
                    if not math.isfinite(big):  # singular (np.linalg.solve would raise)
                        lam *= 10.0
                        continue
                    if big > _MAX_STEP:
                        step *= _MAX_STEP / big
                    q_try = upper(lower(q + step, lo), hi)
                    if self._evals_left <= 0:
                        break
                    x_t, j_t = fk_jac(q_try)
                    self._evals_left -= 1
                    r_t = x_t - y
                    dq_t = q_try - q_lpa
                    dc_t = dq_t - corr
                    rr_t, dqq_t, dcc_t = float(r_t @ r_t), float(dq_t @ dq_t), float(dc_t @ dc_t)
                    c_try = rr_t + a2 * dqq_t + b2 * dcc_t
                    if c_try < cost:
                        gain = (cost - c_try) / max(cost, 1e-300)
                        q, x, jac, r, dq, dc, cost = q_try, x_t, j_t, r_t, dq_t, dc_t, c_try
                        rr, dqq, dcc = rr_t, dqq_t, dcc_t
                        fresh = True
                        lam = max(lam / 3.0, 1e-9)
                        if gain < 1e-3 or math.sqrt(rr) < 1e-6:
                            break
                    else:
                        lam *= 5.0
                        if lam > 1e4:
                            break
                if math.sqrt(rr) <= STREAM_AIM or beta2 == 0 or self._evals_left <= 0:
                    break
        return q, rr

    # ---------------------------------------------------------------- limits
    def _brake(self, dist: FloatArray, adt: FloatArray, stop: FloatArray) -> FloatArray:
        """The largest speed from which a joint stops within ``dist`` decelerating at the
        acceleration limit in steps of ``dt`` (infinite without a limit); ``adt`` is
        ``a_max dt`` and ``stop`` ``a_max dt^2`` (``dist`` may be several rows)."""
        if self._a_all_finite:  # the usual case: no inf arithmetic, no errstate
            return adt * (np.sqrt(0.25 + 2.0 * dist / stop) - 0.5)
        if not self._a_any_finite:
            return np.full(dist.shape, np.inf)
        with np.errstate(invalid="ignore", over="ignore", divide="ignore"):
            b = adt * (np.sqrt(0.25 + 2.0 * dist / stop) - 0.5)
        return np.where(self._a_finite, b, np.inf)

    def _limited(
        self, q: FloatArray, v: FloatArray, q_des: FloatArray, v_des: FloatArray, dt: float
    ) -> tuple[FloatArray, FloatArray, bool]:
        """One step toward ``q_des`` (moving at ``v_des``) within the velocity and
        acceleration limits, braking in time: returns the new position, velocity and
        whether the limits held it back.

        The three braking distances (to the target, to the upper and to the lower range
        limit) go through the braking curve as one (3, n) array: per-call cost again.
        """
        vmax, amax, nvmax = self.v_max, self.a_max, self._neg_v_max
        lower, upper = np.maximum, np.minimum  # clip(v, lo, hi) = upper(lower(v, lo), hi)
        v_ff = upper(lower(v_des, nvmax), vmax)
        # the error the desired motion's own velocity does not explain
        e = q_des - (q + v_ff * dt)
        adt = amax * dt
        stop = adt * dt
        # never faster toward a joint's range limit than it can stop before it (a stop
        # at the limit must not be an acceleration beyond the limit), with a margin for
        # the discrete steps (the braking curve is continuous): one step of full
        # deceleration, at most one step at the present speed (large limits must not
        # hold a joint back)
        if self._a_all_finite:
            margin: FloatArray | float = upper(stop, np.abs(v) * dt)
        elif self._a_any_finite:
            margin = np.where(self._a_finite, upper(stop, np.abs(v) * dt), 0.0)
        else:
            margin = 0.0
        # distances to the upper and the lower range limit, (2, n)
        d = lower(self._bounds - self._bound_sign * q, 0.0)
        dist = self._dist_buf
        np.abs(e, out=dist[0])
        lower(d - margin, 0.0, out=dist[1:])
        b = self._brake(dist, adt, stop)
        v_rel = np.sign(e) * upper(dist[0] / dt, b[0])
        # or land on the limit this step when the stop after it is within the limit
        up_down = lower(b[1:], np.where(d <= stop, d / dt, 0.0))
        v_want = upper(lower(upper(lower(v_ff + v_rel, -up_down[1]), up_down[0]), nvmax), vmax)
        v_new = upper(lower(v_want, v - adt), v + adt)
        q_new = upper(lower(q + v_new * dt, self.lower), self.upper)
        v_new = (q_new - q) / dt
        limited = float(np.abs(q_new - q_des).max()) > 1e-9
        return q_new, v_new, limited

    # ------------------------------------------------------------------ estimate
    def _estimate(self, q: FloatArray, y: FloatArray | None) -> tuple[float, bool, float, float]:
        """The estimated error (m), reliable, the distance to the babbling (sample gaps)
        and a pose model's estimated orientation error (rad; NaN for a position)."""
        if self.forward is None or y is None:
            return math.nan, True, 0.0, math.nan
        assert self._fk_jac is not None
        if self.pose:
            x, unc, unc_rad = self._fk_jac.predict_pose(q)
        else:
            (x, unc), unc_rad = self._fk_jac.predict(q), math.nan
        # BabbledArm.distance_to_babbling without its input checks
        fw = self.forward
        dist = float(fw._tree.query(q / fw._scale, k=1)[0]) / self._spacing
        r = x[:3] - y[:3]
        err = math.hypot(math.sqrt(float(r @ r)), unc)
        err_rad = math.nan
        if self.pose:
            # the offline estimate's orientation: the angle between the model's rotation
            # (its nearest) and the target's, and the model's own uncertainty in quadrature
            ang = _angle(_nearest_rotation(x[3:].reshape(3, 3).T), y[3:].reshape(3, 3).T)
            err_rad = math.hypot(ang, unc_rad)
        # a command is never outside the babbled ranges (every step clips it to them,
        # self.lower / upper); the LPA's posture may have been
        return err, not (self._lpa_clipped or dist > self.max_distance), dist, err_rad

    def _command(
        self, t: float, q: FloatArray, qd: FloatArray, status: str, limited: bool,
        t0: float, info: dict[str, Any],
    ) -> Command:  # fmt: skip
        err, reliable, dist, err_rad = self._estimate(q, self.target)
        y = self.target
        cmd = Command(
            t=float(t), q=q.copy(), qd=qd.copy(), status=status, estimated_error_m=err,
            reliable=reliable, distance_to_babbling=dist, limited=limited,
            target=np.full(3, np.nan) if y is None else y[:3].copy(),
            latency_s=time.perf_counter() - t0, info=info, estimated_error_rad=err_rad,
            target_rotation=None if y is None or not self.pose else y[3:].reshape(3, 3).T.copy(),
        )  # fmt: skip
        self.last_cmd = cmd
        return cmd

    def _again(self, status: str, t0: float, message: str) -> Command:
        last = self.last_cmd
        assert last is not None
        return Command(
            t=last.t, q=last.q.copy(), qd=last.qd.copy(), status=status,
            estimated_error_m=last.estimated_error_m, reliable=last.reliable,
            distance_to_babbling=last.distance_to_babbling, limited=last.limited,
            target=last.target.copy(), latency_s=time.perf_counter() - t0,
            info={"message": message}, estimated_error_rad=last.estimated_error_rad,
            target_rotation=None if last.target_rotation is None else last.target_rotation.copy(),
        )  # fmt: skip

    # ------------------------------------------------------------------ step
    def step(self, frame: Any, t: float) -> Command:
        """The robot's joint command for the frame taken at time ``t`` (s).

        Raises
        ------
        DataError
            A malformed frame (wrong size, NaN, not numbers) or time; nothing changes.
        """
        t0 = time.perf_counter()
        try:
            tt = float(t)
        except (TypeError, ValueError):
            raise DataError(f"malformed frame: its time {t!r} is not a number") from None
        if not math.isfinite(tt):
            raise DataError(f"malformed frame: its time {t!r} is not finite")
        a = self._parse(frame)
        last_t = self.last_frame_t
        if last_t is not None and self.last_cmd is not None:
            if tt == last_t:
                return self._again("repeated", t0, f"frame at t = {tt:g} s again: ignored")
            if tt < last_t or tt <= self.last_cmd.t:
                # older than the last frame, or than a command already sent for a missing
                # frame (missing()): a frame from the past cannot change the present
                return self._again(
                    "late", t0, f"frame at t = {tt:g} s after t = {self.last_cmd.t:g} s: ignored"
                )
        dt_frame = None if last_t is None else tt - last_t
        if self.filter is not None:
            a = self._filtered(a, dt_frame or 0.0)
        q_h, x_h, res_h = self._teacher_joints(a)
        self.q_teacher = q_h
        target_h = a if self.input == "position" else x_h
        y = self._to_robot(target_h)
        row = self._row
        row[: self._n_teacher], row[self._n_teacher :] = q_h, x_h
        q_raw = self._lpa(row)
        q_lpa = np.minimum(np.maximum(q_raw, self.lower), self.upper)
        # the LPA's posture outside the babbled ranges: it extrapolates there, and the
        # estimate is not reliable (the offline rule: clipped samples count as outside)
        self._lpa_clipped = not bool((q_lpa == q_raw).all())
        q_ref = self._refine(q_lpa, y) if self.do_refine else q_lpa
        info: dict[str, Any] = {}
        if self.do_refine and self._miss > DEFAULT_REACH_TOL:
            # missed on this branch: another that reaches, where the robot can be there
            # within the limits this step (never a jump beyond them)
            q_alt = self._other_branch(q_lpa, y, q_ref)
            if q_alt is not None and self._within_limits(q_alt, tt, dt_frame):
                q_ref = q_alt
                info["branch_change_rad"] = float(np.abs(q_alt - q_lpa).max())
        if self.input == "position":
            info["teacher_residual_m"] = res_h
            if self.pose:
                info["teacher_residual_deg"] = math.degrees(self._teacher_res_rad)
        status = "ok"
        if self.last_cmd is None:
            # the first frame: the robot is at ``start`` (or already at the posture)
            q0 = q_ref if self._start is None else self._start
            v0 = np.zeros(self.n)
            if self._start is None:
                q_new, v_new, limited = q_ref.copy(), v0, False
            else:
                q_new, v_new, limited = self._limited(q0, v0, q_ref, v0, self._first_dt())
        else:
            assert self.q_des is not None and dt_frame is not None
            self.v_des = (q_ref - self.q_des) / dt_frame
            period = self.period
            if period is not None and dt_frame > GAP_PERIODS * period:
                status = "gap"
                info["message"] = f"{dt_frame:.3g} s since the last frame"
            dt_lim = self._step_dt(tt, dt_frame)
            q_new, v_new, limited = self._limited(
                self.last_cmd.q, self.last_cmd.qd, q_ref, self.v_des, dt_lim
            )
            self._periods.append(dt_frame)
            self._period = None
        if self.q_des is not None:
            self._steps.append(float(np.abs(q_ref - self.q_des).max()))
            self._jump = None
        self.correction = q_ref - q_lpa
        self.q_des = q_ref
        self.target = y
        self.last_frame_t = tt
        info["lpa_posture_change_rad"] = float(np.abs(q_ref - q_lpa).max())
        info["model_evals"] = self._evals if self.do_refine else 0
        return self._command(tt, q_new, v_new, status, limited, t0, info)

    def _step_dt(self, tt: float, dt_frame: float) -> float:
        """The time the command of the frame at ``tt`` moves over: since the last command,
        never more than GAP_PERIODS frame periods (after a gap the robot catches up
        within the limits instead of jumping)."""
        assert self.last_cmd is not None
        dt_cmd = tt - self.last_cmd.t
        period = self.period
        dt_lim = dt_cmd if period is None else min(dt_cmd, GAP_PERIODS * period)
        if dt_lim <= 0:
            dt_lim = period or dt_frame
        return dt_lim

    def _within_limits(self, q_ref: FloatArray, tt: float, dt_frame: float | None) -> bool:
        """Whether this step's command reaches ``q_ref`` within the velocity and
        acceleration limits (the first frame: the robot is assumed there, unless a
        ``start`` was given)."""
        if self.last_cmd is None or self.q_des is None or dt_frame is None:
            return self._start is None
        if not (np.isfinite(self.v_max).any() or self._a_any_finite):
            return True
        v_des = (q_ref - self.q_des) / dt_frame
        dt = self._step_dt(tt, dt_frame)
        return not self._limited(self.last_cmd.q, self.last_cmd.qd, q_ref, v_des, dt)[2]

    def _first_dt(self) -> float:
        return self.period or 1.0 / 120.0

    def missing(self, t: float) -> Command:
        """The command at time ``t`` when no frame came: the desired motion extrapolated
        at its last velocity for ``max_extrapolation`` s after the last frame, then a stop
        within the acceleration limit and a hold (``status`` says which)."""
        t0 = time.perf_counter()
        tt = float(t)
        if self.last_cmd is None or self.q_des is None or self.last_frame_t is None:
            raise DataError("no frame yet: there is no command to hold")
        if not math.isfinite(tt) or tt <= self.last_cmd.t:
            return self._again("late", t0, f"t = {t!r} s is not after the last command")
        since = tt - self.last_frame_t
        dt = tt - self.last_cmd.t
        period = self.period
        if period is not None:
            dt = min(dt, GAP_PERIODS * period)
        if since <= self.max_extrapolation:
            status = "extrapolated"
            q_des = np.clip(self.q_des + self.v_des * since, self.lower, self.upper)
            v_des = self.v_des
        else:
            status = "held"
            # brake to a stop where the extrapolation ended
            q_des = np.clip(
                self.q_des + self.v_des * self.max_extrapolation, self.lower, self.upper
            )
            v_des = np.zeros(self.n)
        q_new, v_new, limited = self._limited(self.last_cmd.q, self.last_cmd.qd, q_des, v_des, dt)
        msg = f"no frame for {since:.3g} s"
        return self._command(tt, q_new, v_new, status, limited, t0, {"message": msg})
