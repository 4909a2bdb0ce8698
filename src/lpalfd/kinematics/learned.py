"""An arm model learned from motor babbling alone: :class:`BabbledArm`.

A robot that teaches another robot (paper Section 4.3.3, "robot-to-robot transfer")
must play the part of the human model: the correspondences need its forward kinematics
and a (biased) IK. The paper assumes that the teacher robot "has successfully learned
its kinematic models". :class:`BabbledArm` is such a learned model, built only from the
teacher's own babbling ``(q, x)`` (joint angles and measured end-effector positions):

* ``fk(q)`` is locally weighted regression (LWR) on the ``k`` babbled samples
  nearest to ``q`` (joint distances scaled by the babbled ranges): per query, the
  weighted least-squares fit ``x_i ~ a + J (q_i - q) [+ c^T vech((q_i - q)(q_i - q)^T)]``
  with tricube (default) or Gaussian weights; ``a`` is the estimate of ``fk(q)`` and
  ``J`` of its Jacobian. The quadratic terms (``degree=2``, default; ``degree=1`` is
  the plain local linear fit) remove the linear fit's curvature bias. Every query is
  solved at once: the ``(M, k, p)`` designs (``p = n + 1`` for the linear fit) give
  ``(M, p, p)`` normal equations with a small ridge, solved by one batched
  :func:`numpy.linalg.solve` (no per-query ``lstsq``).
* ``jacobian(q)`` is that ``J``.
* optionally (``basis="trig"``, chosen by :func:`learn_forward_model` when the held-out
  error says so) the local fits model the residual of a global least-squares fit on the
  products of ``1, sin, 1 - cos`` of every joint angle (:func:`trig_features`), a basis
  that spans the forward kinematics of any serial revolute chain exactly: on the public
  arms and the shipped PR2 / Meka it is exact to numerical precision from ~400 noiseless
  samples, and with 2 mm of noise on 5,000 samples it errs by about 0.28 mm instead of
  0.9 mm. A deviation from pure interpolation (it assumes revolute joints; README
  "Where we deviate" 11); the
  held-out check falls back to the local fits when the assumption does not hold.
* a pose model (``task_space="pose-matrix"``, issue 27): the same fits of every
  feature column (position and rotation features alike: they are, like the tool
  point, in the revolute-chain basis' span); :meth:`BabbledArm.predict_pose` estimates
  the position (m) and orientation (rad) errors apart. With 7 joints the basis' 2,187
  terms get a ridge chosen by generalised cross-validation (``trig_ridge``, README
  "Where we deviate" 11). Measured in ``bench/bench_learned_pose.py``.
* ``ik`` is the same damped-least-squares (Levenberg-Marquardt) scheme as
  :meth:`lpalfd.kinematics.arm.Arm.ik`, with these ``fk``/``J`` and the babbled joint
  ranges as limits, so it stays in the start posture's basin as the paper's biased IK
  requires.

With the tricube kernel the bandwidth of each query is the distance to its ``k``-th
neighbour, whose weight is zero: a sample enters or leaves the neighbourhood with zero
weight, so ``fk`` is continuous (which the IK needs).

Accuracy: ``fk`` is an interpolation of the babbling. On 5,000 samples of the shipped
Meka arm babbled +-0.6 rad around a home posture, the held-out error inside the box is
about 0.15 mm median, 0.5 mm at the 95th percentile and 1.6 mm at worst (at the box's
faces and corners, where the neighbourhoods are one-sided); the local linear fit
(``degree=1``, ``k=20``) gives 2.6 mm median, 11 mm at worst (see
``tests/test_learned_arm.py``). Measurement noise passes into the model (1 mm of noise:
about 1 mm median error with ``k=60``, 0.7 mm with ``k=120``). IK tolerances below the model's accuracy are
meaningless; requested tolerances below :attr:`BabbledArm.min_tol` (default 0.1 mm)
are raised to it (``IKResult.converged`` is ``residual <= max(tol, min_tol)``), so
callers written for analytic arms (``tol = 1e-5`` or ``1e-6``) work unchanged.
"""

from __future__ import annotations

import copy
from collections.abc import Callable, Sequence
from typing import Any

import numpy as np
from numpy.typing import ArrayLike, NDArray
from scipy.spatial import cKDTree

from lpalfd._checks import as_float_array, as_points, check_positive
from lpalfd.exceptions import DataError, LpalfdError
from lpalfd.kinematics.arm import IKResult, warm_started_ik
from lpalfd.kinematics.base import JointRangeMixin
from lpalfd.kinematics.solver import LMOptions, solve_lm, start_postures
from lpalfd.taskspace import POSITION, TaskSpace
from lpalfd.taskspace.pose import PoseSpace
from lpalfd.taskspace.registry import task_space as resolve_task_space
from lpalfd.taskspace.rotations import angle_between, from_features

__all__ = [
    "TRIG_MAX_JOINTS",
    "BabbledArm",
    "LearnedArm",
    "find_outliers",
    "holdout_blocks",
    "learn_forward_model",
    "local_linear_fits",
    "trig_features",
    "volume_gap",
]

FloatArray = NDArray[np.float64]

#: Queries per block in :func:`local_linear_fits` (bounds the (block, k, n+1) temporaries).
_BLOCK = 8192
#: ... and fewer when one (block, p, k) temporary would exceed this many bytes (7 joints,
#: degree 2: p = 36, k up to 1,152: 330 KB a query). Each query's fit is its own batched
#: solve, so the block size does not change a result: on the Meka (k = 60 to 480, 20,000
#: queries) 16 MB and 1 MB blocks gave arrays equal bit for bit to 512 MB ones.
_BLOCK_BYTES = 2**24
#: The revolute-chain basis is built in blocks of rows when the whole design would exceed
#: this many bytes (7 joints: 20,000 x 2,187 is 350 MB); smaller designs in one piece
#: (every 4-joint one, and 6-joint ones up to 23,000 samples: as before)...
_DESIGN_BYTES = 2**27
#: ... in blocks of this many bytes.
_DESIGN_BLOCK = 2**25
_KERNELS = ("tricube", "gaussian", "uniform")
#: IK: every this many iterations, open targets that improved by less than this fraction
#: are stopped (stalled).
_CHECK_EVERY = 5
_MIN_PROGRESS = 0.02


#: The last eigendecompositions of trig normal matrices, by content: a pose task fits the
#: position model and the pose model on the same babbled postures (the same 2,187 x 2,187
#: matrix for 7 joints, whose decomposition is most of their cost), and a transfer
#: rebuilds both. Two entries of 38 MB each at most.
_EIGH_CACHE: dict[bytes, tuple[FloatArray, FloatArray]] = {}
_EIGH_KEEP = 2


def _eigh_cached(gram: FloatArray) -> tuple[FloatArray, FloatArray]:
    """``np.linalg.eigh(gram)``, reused for a matrix equal to one decomposed before (the
    same bytes: the same result, bit for bit). The arrays are shared, read-only: the
    models that hold them never write them."""
    import hashlib

    key = hashlib.blake2b(gram.tobytes(), digest_size=20).digest() + repr(gram.shape).encode()
    hit = _EIGH_CACHE.get(key)
    if hit is None:
        w, v = np.linalg.eigh(gram)
        w.setflags(write=False)
        v.setflags(write=False)
        hit = (w, v)
        while len(_EIGH_CACHE) >= _EIGH_KEEP:
            _EIGH_CACHE.pop(next(iter(_EIGH_CACHE)))
        _EIGH_CACHE[key] = hit
    return hit


#: The last normal matrices of the trig basis, by the postures they were built from (a
#: pose task builds the same 2,187 x 2,187 matrix for its position and its pose model:
#: one of 20,000 postures is ~2e11 flops). Two entries of 38 MB each at most.
_GRAM_CACHE: dict[bytes, FloatArray] = {}


def _gram_key(q: FloatArray, centre: FloatArray, rows: int) -> bytes:
    """The postures, the basis' centre and the row blocks summed (the same bytes: the
    same normal matrix, bit for bit)."""
    import hashlib

    h = hashlib.blake2b(digest_size=20)
    for a in (q, centre):
        h.update(np.ascontiguousarray(a, dtype=np.float64).tobytes())
        h.update(repr(a.shape).encode())
    h.update(repr(rows).encode())
    return h.digest()


def _gram_cached(key: bytes, gram: FloatArray) -> FloatArray:
    """Keep ``gram`` under ``key`` (read-only) and return a copy the caller may modify
    (the plain fit adds its ridge in place)."""
    if key not in _GRAM_CACHE:
        while len(_GRAM_CACHE) >= _EIGH_KEEP:
            _GRAM_CACHE.pop(next(iter(_GRAM_CACHE)))
        gram.setflags(write=False)
        _GRAM_CACHE[key] = gram
    return _GRAM_CACHE[key].copy()


def _n_params(n: int, degree: int) -> int:
    return 1 + n + (n * (n + 1) // 2 if degree == 2 else 0)


#: Global bases of :class:`BabbledArm` (``basis``).
_BASES = ("none", "trig")
#: The "trig" basis is used for at most this many joints (3^n terms: 729 for 6, 2,187 for
#: 7: the Panda and xArm7, issue 27).
TRIG_MAX_JOINTS = 7


def _n_trig(n: int) -> int:
    return int(3**n)


#: :func:`trig_features` builds at most this many rows at once.
_TRIG_ROWS = 128


def trig_features(
    q: FloatArray, centre: FloatArray, *, jacobian: bool = False
) -> tuple[FloatArray, FloatArray | None]:
    """The revolute-chain basis: every product of one of ``1, sin u_i, 1 - cos u_i`` per joint.

    ``u = q - centre``. The position of the tool point of a serial chain of revolute
    joints is, in each joint, a combination of ``1, cos q_i, sin q_i`` (one rotation per
    joint), so it lies exactly in the span of these ``3^n`` products (``1 - cos`` and
    ``sin`` of the angle from the babbling's centre span the same space, better scaled
    over a babbled box). Returns the features ``(M, 3^n)`` and, with ``jacobian``, their
    derivatives ``(M, n, 3^n)`` per joint.
    """
    m, n = q.shape
    if m > _TRIG_ROWS:
        # in blocks of rows, whose strided writes stay in the cache (5,000 x 2,187: 25 %
        # faster than one pass); each row's products are its own, so the same numbers
        feats_all = np.empty((m, _n_trig(n)))
        d_all = np.empty((m, n, _n_trig(n))) if jacobian else None
        for s in range(0, m, _TRIG_ROWS):
            fb, db = trig_features(q[s : s + _TRIG_ROWS], centre, jacobian=jacobian)
            feats_all[s : s + _TRIG_ROWS] = fb
            if d_all is not None:
                d_all[s : s + _TRIG_ROWS] = db
        return feats_all, d_all
    u = q - centre
    phi = np.stack([np.ones_like(u), np.sin(u), 1.0 - np.cos(u)], axis=2)  # (M, n, 3)

    def product(factors: list[FloatArray], out: FloatArray | None = None) -> FloatArray:
        # the Kronecker product of the rows, the first factor the slowest index: column
        # a * 3 + b of a step is (column a of the step before) * (factor's b), written as
        # three (M, size) products into strided columns (the (M, size, 1) * (M, 1, 3)
        # broadcast's inner loop of 3 was 2.5x slower at 7 joints); the same products,
        # so the same numbers bit for bit
        acc = factors[0]
        for i, f in enumerate(factors[1:], start=2):
            size = acc.shape[1]
            nxt = out if i == len(factors) and out is not None else np.empty((m, size * 3))
            cols = nxt.reshape(m, size, 3)
            for b in range(3):
                np.multiply(acc, f[:, b : b + 1], out=cols[:, :, b])
            acc = nxt
        if out is not None and acc is not out:  # one factor
            out[...] = acc
            return out
        return acc

    feats = product([phi[:, i] for i in range(n)])
    if not jacobian:
        return feats, None
    dphi = np.stack([np.zeros_like(u), np.cos(u), np.sin(u)], axis=2)
    d = np.empty((m, n, feats.shape[1]))
    for j in range(n):
        product([dphi[:, i] if i == j else phi[:, i] for i in range(n)], out=d[:, j])
    return feats, d


def local_linear_fits(
    tree: cKDTree,
    q: FloatArray,
    x: FloatArray,
    scale: FloatArray,
    queries: FloatArray,
    k: int,
    *,
    kernel: str = "tricube",
    ridge: float = 1e-8,
    degree: int = 1,
    return_loo: bool = False,
    loo_norm: Callable[[NDArray[np.intp], FloatArray], FloatArray] | None = None,
) -> tuple[FloatArray, FloatArray] | tuple[FloatArray, FloatArray, FloatArray]:
    """Batched locally weighted regression ``x ~ a + J (q_nb - q*) [+ quadratic terms]``.

    Parameters
    ----------
    tree : scipy.spatial.cKDTree
        Built on ``q / scale``.
    q : ndarray (N, n), x : ndarray (N, d)
        Samples (inputs and outputs).
    scale : ndarray (n,)
        Per-input scale (the babbled ranges): the design uses ``(q_nb - q*) / scale``
        so the ridge acts alike on every joint.
    queries : ndarray (M, n)
    k : int
        Neighbours per query.
    kernel : {"tricube", "gaussian", "uniform"}
        Weights of the neighbours by scaled distance ``d``: ``(1 - (d/h)^3)^3`` with
        ``h`` the ``k``-th neighbour's distance (continuous in the query), a Gaussian
        with standard deviation ``h / 2``, or 1.
    ridge : float
        Added to the diagonal of the non-constant terms of the normal equations
        (relative to the sum of the weights); keeps degenerate neighbourhoods solvable.
    degree : {1, 2}
        1: local linear (design ``(M, k, n + 1)``); 2: local quadratic (adds the
        ``n (n + 1) / 2`` products of the joint offsets, which removes the curvature
        bias of the linear fit; ``J`` is still the slope at the query).
    return_loo : bool
        Also return each query's leave-one-out residual (see ``loo`` below).
    loo_norm : callable, optional
        ``loo_norm(idx (b, k), residuals (b, k, d)) -> (b, k, g)``: the sizes of each
        neighbour's residual in ``g`` groups (a pose model: metres of the position, radians
        of the orientation); default one group, the Euclidean norm over every column.

    Returns
    -------
    a : ndarray (M, d)
        Fitted values at the queries.
    jac : ndarray (M, d, n)
        Fitted slopes ``d x / d q`` at the queries (per radian).
    loo : ndarray (M,) (or (M, g) with ``loo_norm``), only with ``return_loo``
        The standard error (m) of the fitted value at each query: ``sigma * |s_0|``, with
        ``a = s_0 . x_nb`` the fit's value as a weighted sum of the neighbours' positions
        and ``sigma`` the neighbourhood's weighted RMS leave-one-out residual
        ``sqrt(sum_i w_i^2 |r_i / (1 - h_ii)|^2 / sum_i w_i^2)`` (``r_i`` the residual at
        neighbour ``i``, ``h_ii`` its leverage: the exact leave-one-out residual of a
        weighted least-squares fit, without refitting). It is the model's own estimate of
        its error near the query (misfit and measurement noise alike). The squared
        weights favour the nearest neighbours, whose residuals say most about the fit at
        the query. On the UR5 and Jaco2 of ``bench/public_arms.py`` it is 1.35-1.4 times
        the true mean error of ``fk`` noiseless (N = 500 to 5,000; 0.25 vs 0.18 mm at
        5,000) and 1.15-1.2 times with 2 mm of noise (1.02 vs 0.86 mm, k = 240).
    """
    m, n = queries.shape
    d_out = x.shape[1]
    p = _n_params(n, degree)
    a_out = np.empty((m, d_out))
    j_out = np.empty((m, d_out, n))
    loo_out = None
    if return_loo:
        loo_out = np.empty(m) if loo_norm is None else np.empty((m, 0))
    reg = np.ones(p)
    reg[0] = 0.0
    iu = np.triu_indices(n)
    block = max(min(_BLOCK, _BLOCK_BYTES // (8 * p * k)), 1)
    for s in range(0, m, block):
        qs = queries[s : s + block]
        b = qs.shape[0]
        dist, idx = tree.query(qs / scale, k=k)
        dist = dist.reshape(b, k)
        idx = idx.reshape(b, k)
        h = np.maximum(dist[:, -1:], 1e-12)
        if kernel == "tricube":
            w = (1.0 - np.clip(dist / h, 0.0, 1.0) ** 3) ** 3
        elif kernel == "gaussian":
            w = np.exp(-2.0 * (dist / h) ** 2)
        else:
            w = np.ones_like(dist)
        # the design is built transposed, (b, p, k): contiguous rows per term (writing
        # the (b, k, p) layout column by column was most of the cost at large k)
        off = np.swapaxes((q[idx] - qs[:, None, :]) / scale, 1, 2)  # (b, n, k)
        dt = np.empty((b, p, k))
        dt[:, 0] = 1.0
        dt[:, 1 : n + 1] = off
        if degree == 2:
            for c, (i, j) in enumerate(zip(*iu, strict=True), start=n + 1):
                np.multiply(off[:, i], off[:, j], out=dt[:, c])
        design = np.swapaxes(dt, 1, 2)  # (b, k, p) view
        wdt = dt * w[:, None, :]  # (b, p, k)
        lhs = wdt @ design
        lhs += (ridge * w.sum(axis=1))[:, None, None] * np.diag(reg)
        xn = x[idx]
        if loo_out is None:
            coef = np.linalg.solve(lhs, wdt @ xn)  # (b, p, d)
        else:
            smat = np.linalg.solve(lhs, wdt)  # (b, p, k): coef = smat @ xn
            coef = smat @ xn
            lev = np.einsum("bpk,bpk->bk", dt, smat)  # hat-matrix diagonal
            w2 = w**2
            if loo_norm is None:
                r = np.linalg.norm(xn - design @ coef, axis=2) / np.maximum(1.0 - lev, 1e-3)
                sigma = np.sqrt((w2 * r**2).sum(axis=1) / np.maximum(w2.sum(axis=1), 1e-300))
            else:  # per group (b, k, g)
                r = loo_norm(idx, xn - design @ coef) / np.maximum(1.0 - lev, 1e-3)[:, :, None]
                sigma = np.sqrt(
                    (w2[:, :, None] * r**2).sum(axis=1)
                    / np.maximum(w2.sum(axis=1), 1e-300)[:, None]
                )
                if loo_out.shape[1] != sigma.shape[1]:
                    loo_out = np.empty((m, sigma.shape[1]))
            # squared weights: the nearest neighbours' residuals say most about the fit at
            # the query (plain weights overstate the error 1.7 times noiseless). The fitted
            # value at the query is a = smat[0] @ xn: its standard error is
            # sigma * |smat[0]| for independent errors of size sigma
            se = np.linalg.norm(smat[:, 0], axis=1)
            loo_out[s : s + b] = sigma * (se if loo_norm is None else se[:, None])
        a_out[s : s + b] = coef[:, 0]
        j_out[s : s + b] = np.swapaxes(coef[:, 1 : n + 1], 1, 2) / scale
    if loo_out is not None:
        return a_out, j_out, loo_out
    return a_out, j_out


def _check_samples(space: TaskSpace, x: ArrayLike, name: str = "x") -> FloatArray:
    """``x`` as ``(N, space.dim)`` samples; a wrong column count names the task space."""
    xa = as_float_array(x, name, ndim=2)
    if xa.shape[1] != space.dim:
        raise DataError(
            f"{name} must have {space.dim} columns (a {space.name} sample: "
            f"{', '.join(space.columns)}), got {xa.shape[1]}"
        )
    return space.check(xa, name)


class BabbledArm(JointRangeMixin):
    """An arm known only by its babbling: LWR forward model, Jacobian and DLS IK.

    Usable wherever an :class:`~lpalfd.kinematics.arm.Arm` is used as a *teacher*
    (workspace alignment, correspondences, tracing demonstrations).

    Parameters
    ----------
    q : array_like (N, n)
        Babbled joint angles (rad).
    x : array_like (N, task_space.dim)
        Measured end-effector samples, the arm's base frame: positions (m) ``(N, 3)`` by
        default; with a pose ``task_space`` the position and the rotation's features
        (``pose-matrix``: ``(N, 12)``).
    joint_names : sequence of str, optional
        Default ``j0 .. j{n-1}``.
    name : str
    k : int, optional
        Neighbours per local fit; default four times the number of local parameters
        (``1 + n`` for degree 1, ``1 + n + n (n + 1) / 2`` for degree 2), at least 20:
        60 for 4 joints and degree 2.
    home : array_like (n,), optional
        Default start posture of the IK; default the babbling's per-joint median.
    ridge : float
        Ridge on the local slopes (see :func:`local_linear_fits`).
    kernel : {"tricube", "gaussian", "uniform"}
        Neighbour weights; tricube (default) keeps ``fk`` continuous.
    degree : {1, 2}
        Local linear (1) or local quadratic (2, default) regression. The quadratic terms
        remove the curvature bias of the linear fit: on the Meka test set-up the
        median error drops from about 2.6 mm (degree 1) to 0.15 mm (degree 2).
    min_tol : float
        Floor (m) of the IK tolerance (see the module docstring).
    basis : {"none", "trig"}
        ``"trig"``: a global least-squares fit on the revolute-chain basis
        (:func:`trig_features`, ``3^n`` terms, exact for a serial revolute arm) under the
        local fits, which then model only its residual. ``"none"`` (default): the local
        fits alone (pure interpolation of the babbling).
    local : bool
        With ``basis="trig"``: ``False`` drops the local fits (the global fit alone,
        which averages measurement noise over every sample; its uncertainty is the
        fit's standard error).
    error_floor : float
        An error (m) added in quadrature to the model's own uncertainty everywhere
        (:meth:`predict`): what a blocked hold-out of a recording showed that the
        leave-one-out residuals of neighbouring samples hide (:func:`learn_forward_model`
        with ``times``; 0 for independent babbling).
    recording : bool
        The samples are a continuous recording (consecutive samples one time step
        apart): :attr:`spacing` is then at least :func:`volume_gap`.
    task_space : TaskSpace or str
        What ``x`` holds (a :class:`~lpalfd.taskspace.base.TaskSpace` or its name in
        :func:`lpalfd.taskspace.registry.task_space`): default
        :data:`~lpalfd.taskspace.POSITION`. A pose model fits every feature column
        alike (``fk`` returns the raw fitted features) and estimates its position and
        orientation errors apart (:meth:`predict_pose`).
    error_floor_rad : float
        The orientation's ``error_floor`` (rad), for a pose model.
    trig_ridge : "gcv", float, sequence of float or None
        With ``basis="trig"``: the ridge of the global fit, relative to the mean diagonal
        of its normal matrix, one per column group (the position; a pose's rotation
        features), or ``"gcv"``: each chosen by generalised cross-validation
        (:meth:`_fit_ridge`; :meth:`params` then records the chosen numbers). None
        (default): the plain least-squares fit.

    Attributes
    ----------
    joint_names, n_joints, name, home
    lower, upper : ndarray (n,)
        The babbled joint ranges: the only region where the model is known.
    point_names : tuple of str
        ``("tool",)``: :meth:`link_positions` only knows the end-effector.
    q_, x_ : ndarray
        The babbling samples.
    """

    _RANGE = "babbled range"
    #: What the babbling measured and :meth:`fk` estimates (the ``task_space`` argument):
    #: the tool point's position by default.
    task_space: TaskSpace = POSITION

    def __init__(
        self,
        q: ArrayLike,
        x: ArrayLike,
        *,
        joint_names: Sequence[str] | None = None,
        name: str = "babbled",
        k: int | None = None,
        home: ArrayLike | None = None,
        ridge: float = 1e-8,
        kernel: str = "tricube",
        degree: int = 2,
        min_tol: float = 1e-4,
        basis: str = "none",
        local: bool = True,
        error_floor: float = 0.0,
        recording: bool = False,
        task_space: TaskSpace | str = POSITION,
        error_floor_rad: float = 0.0,
        trig_ridge: str | float | Sequence[float] | None = None,
        _centre: FloatArray | None = None,
        _gram: FloatArray | None = None,
        _fk_only: bool = False,
    ) -> None:
        # _centre, _gram, _fk_only: private, for fk_without (a model for its FK only)
        qa = as_float_array(q, "q", ndim=2)
        n = qa.shape[1]
        if n < 1:
            raise LpalfdError("q must have at least one joint column")
        self.task_space = space = resolve_task_space(task_space)
        xa = _check_samples(space, x)
        if xa.shape[0] != qa.shape[0]:
            raise LpalfdError(f"q has {qa.shape[0]} rows but x has {xa.shape[0]}")
        if degree not in (1, 2) or isinstance(degree, bool):
            raise LpalfdError(
                f"degree must be 1 (local linear) or 2 (local quadratic), got {degree!r}"
            )
        n_par = _n_params(n, degree)
        kk = max(4 * n_par, 20) if k is None else k
        if isinstance(kk, bool) or not isinstance(kk, (int, np.integer)) or kk < n_par + 1:
            raise LpalfdError(
                f"k must be an integer >= {n_par + 1} (the {n_par} local parameters + 1) "
                f"for {n} joints and degree {degree}, got {k!r}"
            )
        kk = int(kk)
        need = max(2 * kk, 10 * (n + 1))
        if qa.shape[0] < need:
            raise LpalfdError(
                f"too few babbling samples: {qa.shape[0]}, need at least {need} for "
                f"{n} joints and k = {kk} (thousands for mm accuracy)"
            )
        if kernel not in _KERNELS:
            raise LpalfdError(f"kernel must be one of {_KERNELS}, got {kernel!r}")
        if basis not in _BASES:
            raise LpalfdError(f"basis must be one of {_BASES}, got {basis!r}")
        if basis == "trig" and (n > TRIG_MAX_JOINTS or qa.shape[0] < 2 * _n_trig(n)):
            raise LpalfdError(
                f"basis 'trig' needs at most {TRIG_MAX_JOINTS} joints and at least "
                f"{2 * _n_trig(n)} samples for {n} joints, got {n} joints and {qa.shape[0]}"
            )
        if not local and basis == "none":
            raise LpalfdError("local=False needs a global basis (basis='trig')")
        check_positive(min_tol, "min_tol")
        if not (np.isfinite(ridge) and ridge >= 0):
            raise LpalfdError(f"ridge must be a finite number >= 0, got {ridge!r}")
        lower, upper = qa.min(axis=0), qa.max(axis=0)
        span = upper - lower
        if np.any(span <= 1e-9):
            j = int(np.argmin(span))
            raise LpalfdError(
                f"joint {j} does not move in the babbling (range {span[j]:.3g}): every "
                "joint must be babbled"
            )
        if joint_names is None:
            names = tuple(f"j{i}" for i in range(n))
        else:
            if isinstance(joint_names, str):
                raise LpalfdError("joint_names must be a sequence of names, not a string")
            names = tuple(str(s) for s in joint_names)
            if len(names) != n or len(set(names)) != n:
                raise LpalfdError(f"joint_names must be {n} unique names, got {list(names)}")
        self.name = str(name)
        self.joint_names: tuple[str, ...] = names
        self.n_joints = n
        self.point_names: tuple[str, ...] = ("tool",)
        self.k = kk
        self.ridge = float(ridge)
        self.kernel = kernel
        self.degree = int(degree)
        self.min_tol = float(min_tol)
        self.basis = basis
        self.q_ = qa.copy()
        self.x_ = xa.copy()
        # a pose: the measured rotations, against which each residual's orientation part
        # is measured (its rotation angle, see _loo_norm)
        self._rot: FloatArray | None = None
        if isinstance(space, PoseSpace):
            self._rot = from_features(xa[:, 3:], space.rotation)
        # "trig": a global least-squares fit on the revolute-chain basis (exact for a
        # serial revolute arm, and it averages noise over every sample); the local fits
        # then model only what it leaves (unmodelled effects, noise)
        self._centre = (qa.min(axis=0) + qa.max(axis=0)) / 2 if _centre is None else _centre
        self._fk_only = bool(_fk_only)
        self._gram_key: bytes | None = None
        self._coef: FloatArray | None = None
        self._resid = self.x_
        self._levw: FloatArray | None = None
        self._ridge_rel: list[float] | None = None
        if trig_ridge is not None:
            if basis != "trig":
                raise LpalfdError("trig_ridge needs basis='trig'")
            if isinstance(trig_ridge, str):
                if trig_ridge != "gcv":
                    raise LpalfdError(f"trig_ridge must be 'gcv' or numbers, got {trig_ridge!r}")
                self._ridge_rel = []
            else:
                vals = np.atleast_1d(np.asarray(trig_ridge, float)).ravel()
                if vals.size == 1 and self._rot is not None:
                    vals = np.repeat(vals, 2)
                if not np.all(np.isfinite(vals) & (vals >= 0)):
                    raise LpalfdError(f"trig_ridge must be numbers >= 0, got {trig_ridge!r}")
                self._ridge_rel = [float(v) for v in vals]
        self.local = bool(local)
        if basis == "trig":
            f = _n_trig(n)
            whole = qa.shape[0] * f * 8 <= _DESIGN_BYTES
            rows = qa.shape[0] if whole else max(_DESIGN_BLOCK // (8 * f), 1)
            # the normal matrix depends on the postures only: a pose task's position and
            # pose models (and their selection fits) share it (_gram_cached)
            gram_key = self._gram_key = _gram_key(qa, self._centre, rows)
            gram = _GRAM_CACHE.get(gram_key) if _gram is None else _gram
            if whole:
                feats, _ = trig_features(qa, self._centre)
                # normal equations with a tiny ridge (an SVD of the tall design was measured
                # 50-100x slower with the OpenBLAS builds we run on, as in skills.dmp)
                if gram is None:
                    gram = feats.T @ feats
                rhs = feats.T @ xa
            else:
                # the same normal equations summed over blocks of rows: the whole design
                # (7 joints, 20,000 samples: 350 MB) is never held
                new_gram = gram is None
                if new_gram:
                    gram = np.zeros((f, f))
                rhs = np.zeros((f, xa.shape[1]))
                for s in range(0, qa.shape[0], rows):
                    fb = trig_features(qa[s : s + rows], self._centre)[0]
                    if new_gram:
                        gram += fb.T @ fb
                    rhs += fb.T @ xa[s : s + rows]
            if _gram is None:  # a given normal matrix (fk_without's) is not kept
                gram = _gram_cached(gram_key, gram)
            if self._ridge_rel is None:
                self._fit_plain(gram, rhs, qa, xa, rows, feats if whole else None)
            else:
                self._fit_ridge(gram, rhs, qa, xa, rows)
        self.error_floor = float(error_floor)
        self.error_floor_rad = float(error_floor_rad)
        self.recording = bool(recording)
        if not (np.isfinite(self.error_floor) and self.error_floor >= 0):
            raise LpalfdError(f"error_floor must be a finite number >= 0 (m), got {error_floor!r}")
        if not (np.isfinite(self.error_floor_rad) and self.error_floor_rad >= 0):
            raise LpalfdError(
                f"error_floor_rad must be a finite number >= 0 (rad), got {error_floor_rad!r}"
            )
        self.lower = lower
        self.upper = upper
        self.lower.setflags(write=False)
        self.upper.setflags(write=False)
        self._scale = span
        self._tree = cKDTree(qa / span)
        self._spacing: float | None = None
        h = np.median(qa, axis=0) if home is None else as_float_array(home, "home", ndim=1)
        self.home: FloatArray = self.check_limits(h, "home").copy()
        self.home.setflags(write=False)

    def __repr__(self) -> str:
        return (
            f"BabbledArm(name={self.name!r}, joint_names={self.joint_names}, "
            f"n_samples={self.q_.shape[0]}, k={self.k})"
        )

    def params(self) -> dict[str, Any]:
        """The constructor's scalar parameters (to rebuild the same model)."""
        return {
            "k": self.k,
            "ridge": self.ridge,
            "kernel": self.kernel,
            "degree": self.degree,
            "min_tol": self.min_tol,
            "home": self.home.tolist(),
            "basis": self.basis,
            "local": self.local,
            **({"error_floor": self.error_floor} if self.error_floor else {}),
            **({"error_floor_rad": self.error_floor_rad} if self.error_floor_rad else {}),
            **({"trig_ridge": list(self._ridge_rel)} if self._ridge_rel is not None else {}),
            **({"recording": True} if self.recording else {}),
            # by name (lpalfd.taskspace.registry); a position model's parameters are as
            # they were before pose models (saved models stay the same)
            **({"task_space": self.task_space.name} if self.task_space != POSITION else {}),
        }

    # ------------------------------------------------------ the global fit
    def _residual(self, qa: FloatArray, xa: FloatArray, rows: int) -> FloatArray:
        """``xa`` minus the global fit, the design built ``rows`` at a time (one block
        held at once)."""
        assert self._coef is not None
        out = np.empty_like(xa)
        for s in range(0, qa.shape[0], rows):
            fb = trig_features(qa[s : s + rows], self._centre)[0]
            out[s : s + rows] = xa[s : s + rows] - fb @ self._coef
        return out

    def _set_sigma(self, dof: FloatArray) -> None:
        """The global fit's noise level: the residual's RMS (m, the three axes summed; a
        pose also the orientation's, rad) over ``dof`` ``(groups,)`` degrees of freedom."""
        r = self._resid
        if self._rot is None:
            self._sigma = float(np.sqrt(np.sum(r**2) / dof[0]))
        else:
            self._sigma = float(np.sqrt(np.sum(r[:, :3] ** 2) / dof[0]))
            ang = self._loo_norm(np.arange(r.shape[0])[None], r[None])[0, :, 1]
            self._sigma_rad = float(np.sqrt(np.sum(ang**2) / dof[-1]))

    def _fit_plain(
        self,
        gram: FloatArray,
        rhs: FloatArray,
        qa: FloatArray,
        xa: FloatArray,
        rows: int,
        feats: FloatArray | None,
    ) -> None:
        """Least squares with a tiny ridge (numerically the plain fit)."""
        lam = 1e-13 * float(np.trace(gram)) / gram.shape[0]
        gram[np.diag_indices_from(gram)] += lam
        self._ginv = np.linalg.inv(gram)
        self._coef = self._ginv @ rhs
        if feats is not None:  # the whole design
            self._resid = xa - feats @ self._coef
        else:
            self._resid = self._residual(qa, xa, rows)
        dof = max(qa.shape[0] - gram.shape[0], 1)
        self._set_sigma(np.array([dof, dof], float))

    def _groups(self, d: int) -> list[slice]:
        return [slice(0, d)] if self._rot is None else [slice(0, 3), slice(3, d)]

    def _fit_ridge(
        self, gram: FloatArray, rhs: FloatArray, qa: FloatArray, xa: FloatArray, rows: int
    ) -> None:
        """Ridge regression, one ridge per column group (position; rotation features),
        each ``"gcv"``-chosen or given (relative to the mean diagonal of the normal
        matrix), from one eigendecomposition ``gram = V diag(s) V^T``.

        Generalised cross-validation: ``N rss(l) / (N - df(l))^2`` with ``df(l) = sum s /
        (s + l)`` and ``rss(l) = rss_0 + sum_j s_j bt_j^2 (1/(s_j + l_0) - 1/(s_j + l))^2``
        (``bt = V^T rhs``; ``rss_0`` the residual of the plain fit, computed directly: the
        textbook ``|y|^2 - ...`` form cancels to nothing on noiseless babbling). A deviation
        from the plain least squares (README "Where we deviate" 11): with 7 joints the
        basis has 2,187 terms, and a few thousand noisy samples leave it ill-determined.
        """
        m, f = qa.shape[0], gram.shape[0]
        scale = float(np.trace(gram)) / f
        if self._fk_only and self._fit_ridge_fk(gram, rhs, qa, xa, rows, scale):
            return
        s_, v = _eigh_cached(gram)
        s_ = np.maximum(s_, 0.0)
        bt = v.T @ rhs
        lam0 = 1e-13 * scale
        groups = self._groups(xa.shape[1])
        rel = np.asarray(self._ridge_rel, float)
        if rel.size == 0:  # "gcv"
            # the plain fit's residual, which only the choice needs (given ridges, as a
            # model rebuilt from its parameters has, skip this pass over the design)
            self._coef = v @ (bt / (s_ + lam0)[:, None])
            r0 = self._residual(qa, xa, rows)
            grid = 10.0 ** np.arange(-13.0, 0.01, 0.25)
            picks = []
            for g in groups:
                rss0 = float(np.sum(r0[:, g] ** 2))
                b2 = np.sum(bt[:, g] ** 2, axis=1)
                lam = grid[:, None] * scale
                rss = rss0 + np.sum(s_ * b2 * (1 / (s_ + lam0) - 1 / (s_ + lam)) ** 2, axis=1)
                df = np.sum(s_ / (s_ + lam), axis=1)
                gcv = m * rss / np.maximum(m - df, 1.0) ** 2
                picks.append(float(grid[int(np.argmin(gcv))]))
            rel = np.array(picks)
        if rel.size != len(groups):
            raise LpalfdError(
                f"trig_ridge must be 'gcv', one number or {len(groups)} (one per column "
                f"group), got {self._ridge_rel!r}"
            )
        self._ridge_rel = [float(r) for r in rel]
        coef = np.empty_like(bt)
        self._levw = np.empty((f, len(groups)))
        dof = np.empty(len(groups))
        for i, (g, r) in enumerate(zip(groups, rel, strict=True)):
            lam = max(float(r) * scale, lam0)
            coef[:, g] = bt[:, g] / (s_ + lam)[:, None]
            # the ridge fit's prediction variance: sigma^2 sum_j (v_j . f)^2 s_j/(s_j + l)^2
            self._levw[:, i] = s_ / (s_ + lam) ** 2
            dof[i] = max(m - float(np.sum(s_ / (s_ + lam))), 1.0)
        self._coef = v @ coef
        self._eigv = v
        self._resid = self._residual(qa, xa, rows)
        self._set_sigma(dof)

    def _fit_ridge_fk(
        self,
        gram: FloatArray,
        rhs: FloatArray,
        qa: FloatArray,
        xa: FloatArray,
        rows: int,
        scale: float,
    ) -> bool:
        """The given ridges' coefficients by a Cholesky solve, without the
        eigendecomposition (a model for its FK only: no uncertainty); False when a
        ridged matrix is not numerically positive definite (then the eigendecomposition).

        Why: the held-out check's forward model (``transfer.model``) needs only its FK,
        and with 7 joints the 2,187 x 2,187 eigendecomposition is ~2-5 s of the fit.
        """
        from scipy.linalg import LinAlgError, cho_factor, cho_solve

        rel = np.asarray(self._ridge_rel, float)
        groups = self._groups(xa.shape[1])
        if rel.size != len(groups):
            return False
        coef = np.empty_like(rhs)
        lam0 = 1e-13 * scale
        for g, r in zip(groups, rel, strict=True):
            a = gram.copy()
            a[np.diag_indices_from(a)] += max(float(r) * scale, lam0)
            try:
                coef[:, g] = cho_solve(cho_factor(a, check_finite=False), rhs[:, g])
            except LinAlgError:
                return False
        self._coef = coef
        self._levw = None
        self._resid = self._residual(qa, xa, rows)
        self._sigma = self._sigma_rad = float("nan")
        return True

    def fk_without(self, drop: NDArray[np.bool_]) -> BabbledArm:
        """This model's fit (same parameters) on the babbling rows ``drop`` does not mark,
        for its FK only (:meth:`predict` raises): the held-out check's forward model.

        A 7-joint ridge model (the revolute-chain basis, given ridges) takes its normal
        matrix from this model's (cached) one minus the dropped rows' part, keeps this
        model's basis centre and solves without the eigendecomposition
        (:meth:`_fit_ridge_fk`); other models are refitted as the constructor does.
        """
        drop = np.asarray(drop, bool)
        if drop.shape != (self.q_.shape[0],):
            raise LpalfdError(f"drop must be ({self.q_.shape[0]},) booleans, got {drop.shape}")
        keep = ~drop
        params = self.params()
        full = None if self._gram_key is None else _GRAM_CACHE.get(self._gram_key)
        if full is None or self._ridge_rel is None or self._fk_only:
            return BabbledArm(self.q_[keep], self.x_[keep], **params)
        gram = full.copy()
        idx = np.flatnonzero(drop)
        step = max(_DESIGN_BLOCK // (8 * gram.shape[0]), 1)
        for s in range(0, idx.size, step):
            fb = trig_features(self.q_[idx[s : s + step]], self._centre)[0]
            gram -= fb.T @ fb
        return BabbledArm(
            self.q_[keep], self.x_[keep], **params, _centre=self._centre, _gram=gram,
            _fk_only=True,
        )  # fmt: skip

    # --------------------------------------------------------------- helpers
    def _global(self, q: FloatArray) -> tuple[FloatArray, FloatArray] | None:
        if self._coef is None:
            return None
        per_row = 8 * self._coef.shape[0] * (self.n_joints + 1)
        if q.shape[0] * per_row > _DESIGN_BYTES:  # the (M, n, 3^n) derivatives in blocks
            rows = max(_DESIGN_BLOCK // per_row, 1)
            parts = [self._global(q[s : s + rows]) for s in range(0, q.shape[0], rows)]
            return (
                np.vstack([pp[0] for pp in parts if pp is not None]),
                np.vstack([pp[1] for pp in parts if pp is not None]),
            )
        feats, d = trig_features(q, self._centre, jacobian=True)
        assert d is not None
        return feats @ self._coef, np.einsum("mjf,fd->mdj", d, self._coef)

    def _loo_norm(self, idx: NDArray[np.intp], r: FloatArray) -> FloatArray:
        """Sizes ``(b, k, 2)`` of a pose model's residuals ``(b, k, dim)`` at samples
        ``idx`` ``(b, k)``: the position's (m) and the orientation's (rad).

        The orientation part is the angle by which the residual turns the sample's
        measured rotation ``R_i`` once projected back onto a rotation, to first order:
        for ``"matrix"`` features the residual ``E`` (a 3x3 matrix) moves ``R_i`` to the
        nearest rotation ``R_i exp([w])`` with ``[w]`` the skew part of ``R_i^T E``, so the
        angle is ``|w| = ||R_i^T E - E^T R_i||_F / (2 sqrt 2)`` (the symmetric part of
        ``R_i^T E`` only stretches the matrix and projects away; a residual that is a pure
        rotation error has ``||E||_F = sqrt(2) |w|``). Other forms: the angle between
        ``R_i`` and the rotation of its features plus the residual (their own inverse).
        """
        space = self.task_space
        assert isinstance(space, PoseSpace) and self._rot is not None
        pos = np.linalg.norm(r[..., :3], axis=-1)
        rot = self._rot[idx]  # (b, k, 3, 3)
        if space.rotation == "matrix":
            e = np.swapaxes(r[..., 3:].reshape(*r.shape[:-1], 3, 3), -1, -2)
            a = np.swapaxes(rot, -1, -2) @ e
            ang = np.linalg.norm(a - np.swapaxes(a, -1, -2), axis=(-2, -1)) / (2 * np.sqrt(2))
        else:
            feats = self.x_[idx, 3:] + r[..., 3:]
            moved = from_features(feats.reshape(-1, feats.shape[-1]), space.rotation)
            ang = angle_between(rot.reshape(-1, 3, 3), moved).reshape(pos.shape)
        return np.stack([pos, ang], axis=-1)

    def fk_jac(self, q: FloatArray) -> tuple[FloatArray, FloatArray]:
        """Estimated task-space samples ``(N, dim)`` (tool points ``(N, 3)`` for
        :data:`~lpalfd.taskspace.POSITION`) and Jacobians ``(N, dim, n)`` of postures
        ``(N, n)`` within the babbled ranges, without validation: the solver's inner call
        (:func:`~lpalfd.kinematics.solver.solve_lm`, the refinement). A pose model's
        rotation features are the raw fit (not exactly a rotation):
        :meth:`~lpalfd.taskspace.pose.PoseSpace.to_frames` projects them."""
        return self._fk_jac(q)

    def _fk_jac(self, q: FloatArray) -> tuple[FloatArray, FloatArray]:
        if not self.local:
            g = self._global(q)
            assert g is not None
            return g
        x, jac = local_linear_fits(
            self._tree, self.q_, self._resid, self._scale, q, self.k,
            kernel=self.kernel, ridge=self.ridge, degree=self.degree,
        )  # fmt: skip
        g = self._global(q)
        if g is not None:
            x, jac = x + g[0], jac + g[1]
        return x, jac

    # ------------------------------------------------------------ kinematics
    def fk(self, q: ArrayLike) -> FloatArray:
        """Estimated tool point ``(N, 3)`` (or ``(3,)``) at postures ``(N, n)`` (or ``(n,)``);
        a pose model: its samples ``(N, dim)`` (the raw fitted features, see :meth:`fk_jac`).

        Outside the babbled ranges the local fits extrapolate (no error is raised, as
        for :meth:`Arm.fk`); keep queries inside with :meth:`clip`.
        """
        arr, single = self._as_q(q, "q")
        x = self._fk_jac(arr)[0]
        return x[0] if single else x

    def jacobian(self, q: ArrayLike) -> FloatArray:
        """Estimated Jacobian ``(N, dim, n)`` (or ``(dim, n)``; positional for
        :data:`~lpalfd.taskspace.POSITION`): the local slopes."""
        arr, single = self._as_q(q, "q")
        jac = self._fk_jac(arr)[1]
        return jac[0] if single else jac

    def link_positions(self, q: ArrayLike) -> FloatArray:
        """Only the tool point is known: ``(N, 1, 3)`` (or ``(1, 3)``)."""
        arr, single = self._as_q(q, "q")
        pts = self._fk_jac(arr)[0][:, None, :3]
        return pts[0] if single else pts

    # ------------------------------------------------------------ uncertainty
    def predict(self, q: ArrayLike) -> tuple[FloatArray, FloatArray, FloatArray]:
        """Forward model with its own error estimate, in one pass.

        Returns
        -------
        x : ndarray (N, dim)
            Estimated samples (as :meth:`fk`; tool points ``(N, 3)`` for a position model).
        jac : ndarray (N, dim, n)
            Estimated Jacobians (as :meth:`jacobian`).
        uncertainty : ndarray (N,)
            The model's own estimate (m) of the error of the position (standard error of
            the local fit from its leave-one-out residuals, see :func:`local_linear_fits`);
            1.15-1.4 times the true mean error on the public arms (conservative). A pose
            model's comes from its position columns alone (:meth:`predict_pose` gives
            the orientation's too).
        """
        x, jac, unc = self._predict(q)
        return x, jac, unc if unc.ndim == 1 else unc[:, 0]

    def predict_pose(self, q: ArrayLike) -> tuple[FloatArray, FloatArray, FloatArray, FloatArray]:
        """A pose model's :meth:`predict` with the orientation's error estimate too.

        Returns
        -------
        x, jac
            As :meth:`predict` (``(N, dim)``, ``(N, dim, n)``).
        uncertainty_m : ndarray (N,)
            The position's (m), as :meth:`predict`.
        uncertainty_rad : ndarray (N,)
            The orientation's (rad): the same standard error of the fit from the rotation
            columns' leave-one-out residuals, each measured as the angle by which it turns
            its sample's measured rotation (:meth:`_loo_norm`), with
            ``error_floor_rad`` added in quadrature. An estimate, not the truth: compare
            it with a held-out error (``bench/bench_learned_pose.py``).

        Raises
        ------
        LpalfdError
            For a model of positions only.
        """
        if self._rot is None:
            raise LpalfdError(
                f"predict_pose needs a pose model; this one's task space is "
                f"{self.task_space.name!r} (use predict)"
            )
        x, jac, unc = self._predict(q)
        return x, jac, unc[:, 0], unc[:, 1]

    def _predict(self, q: ArrayLike) -> tuple[FloatArray, FloatArray, FloatArray]:
        """``x, jac`` and the uncertainty ``(N,)`` (position) or ``(N, 2)`` (pose: m, rad)."""
        if self._fk_only:
            raise LpalfdError("this model (fk_without's) has its FK only, no uncertainty")
        arr, _ = self._as_q(q, "q")
        pose = self._rot is not None
        if not self.local:
            assert self._coef is not None
            f = self._coef.shape[0]
            per_row = 8 * f * (self.n_joints + 1)
            if arr.shape[0] * per_row > _DESIGN_BYTES:  # the derivatives in blocks of queries
                rows = max(_DESIGN_BLOCK // per_row, 1)
                parts = [self._predict(arr[s : s + rows]) for s in range(0, arr.shape[0], rows)]
                return (
                    np.vstack([pp[0] for pp in parts]),
                    np.vstack([pp[1] for pp in parts]),
                    np.concatenate([pp[2] for pp in parts]),
                )
            # the global fit's standard error at the query: sigma * sqrt(leverage)
            feats, d = trig_features(arr, self._centre, jacobian=True)
            assert d is not None
            if self._levw is not None:  # ridge: per column group
                lev = ((feats @ self._eigv) ** 2) @ self._levw
                lev_m, lev_r = lev[:, 0], lev[:, -1]
            elif f <= _n_trig(TRIG_MAX_JOINTS - 1):
                lev_m = lev_r = np.einsum("mf,fg,mg->m", feats, self._ginv, feats)
            else:  # 2,187 terms: the three-operand einsum's loop is M * f^2 slow
                lev_m = lev_r = np.sum((feats @ self._ginv) * feats, axis=1)
            unc = np.hypot(self._sigma * np.sqrt(lev_m), self.error_floor)
            if pose:
                rad = np.hypot(self._sigma_rad * np.sqrt(lev_r), self.error_floor_rad)
                unc = np.column_stack([unc, rad])
            return (
                feats @ self._coef,
                np.einsum("mjf,fd->mdj", d, self._coef),
                unc,
            )
        x, jac, unc = local_linear_fits(
            self._tree, self.q_, self._resid, self._scale, arr, self.k,
            kernel=self.kernel, ridge=self.ridge, degree=self.degree, return_loo=True,
            loo_norm=self._loo_norm if pose else None,
        )  # type: ignore[misc]  # fmt: skip
        g = self._global(arr)
        if g is not None:
            x, jac = x + g[0], jac + g[1]
        if pose:
            floors = np.array([self.error_floor, self.error_floor_rad])
            return x, jac, np.hypot(unc, floors)
        return x, jac, np.hypot(unc, self.error_floor) if self.error_floor else unc

    def fk_uncertainty(self, q: ArrayLike) -> FloatArray:
        """The model's own error estimate (m) near each posture ``(N,)``; see :meth:`predict`."""
        return self.predict(q)[2]

    @property
    def spacing(self) -> float:
        """Median distance between a babbled posture and its nearest babbled neighbour;
        for a recording (``recording=True``) at least :func:`volume_gap`.

        In the scaled joint space (each joint divided by its babbled range) used by the
        neighbour search; the unit of :meth:`distance_to_babbling`.
        """
        if self._spacing is None:
            m = self.q_.shape[0]
            sub = np.random.default_rng(0).permutation(m)[: min(m, 2000)]
            d = self._tree.query(self.q_[sub] / self._scale, k=2)[0][:, 1]
            gap = float(np.median(d))
            if self.recording:
                gap = max(gap, volume_gap(self.q_ / self._scale))
            self._spacing = max(gap, 1e-12)
        return self._spacing

    def distance_to_babbling(self, q: ArrayLike) -> FloatArray:
        """Distance of postures ``(N, n)`` to the nearest babbled posture, in :attr:`spacing`.

        About 1 inside the babbled region (a typical gap between samples); much larger
        away from it, where the model extrapolates.
        """
        arr, single = self._as_q(q, "q")
        d = self._tree.query(arr / self._scale, k=1)[0] / self.spacing
        return d[0] if single else d

    # -------------------------------------------------------------------- IK
    def effective_tol(self, tol: float) -> float:
        """The tolerance the IK uses: ``max(tol, min_tol)``."""
        return max(float(tol), self.min_tol)

    def ik(
        self,
        targets: ArrayLike,
        q0: ArrayLike | None = None,
        *,
        tol: float = 1e-4,
        max_iter: int = 100,
        damping: float = 1e-3,
        max_step: float = 0.3,
    ) -> IKResult:
        """Batched damped-least-squares IK on the learned model, within the babbled ranges.

        Same scheme as :meth:`lpalfd.kinematics.arm.Arm.ik` (per-target adaptive
        damping, steps accepted only when they reduce the error, joints at a range
        limit frozen when pushed outward, no restarts: each target stays in the basin
        of its start posture).

        Parameters
        ----------
        targets : array_like (M, 3) or (3,)
        q0 : array_like (M, n) or (n,), optional
            Start postures (clipped into the babbled ranges); default :attr:`home`.
        tol : float
            Position tolerance (m); raised to :attr:`min_tol` when smaller (the model is
            an interpolation, accurate to about a millimetre: ``1e-4`` to ``1e-3`` m are
            sensible values).
        max_iter, damping, max_step
            As in :meth:`Arm.ik`.

        Returns
        -------
        IKResult
            ``converged = residual <= max(tol, min_tol)``; residuals are with respect to
            the learned ``fk``.
        """
        x = as_points(targets, "targets", self.task_space.dim)
        m = x.shape[0]
        opt = self.lm_options(tol=tol, max_iter=max_iter, damping=damping, max_step=max_step)
        q = start_postures(q0, m, self.n_joints, self.home)
        return solve_lm(self._fk_jac, x, q, self.lower, self.upper, opt).ik_result()

    def lm_options(
        self,
        *,
        tol: float = 1e-4,
        max_iter: int = 100,
        damping: float = 1e-3,
        max_step: float = 0.3,
    ) -> LMOptions:
        """The :class:`~lpalfd.kinematics.solver.LMOptions` :meth:`ik` runs with (the one
        solver of lpalfd): ``tol`` raised to :attr:`min_tol`, and targets that improved by
        less than 2 % in 5 iterations stopped (stalled, typically outside the babbling)."""
        check_positive(tol, "tol")
        check_positive(max_iter, "max_iter", integer=True)
        check_positive(damping, "damping")
        check_positive(max_step, "max_step")
        return LMOptions(
            tol=self.effective_tol(tol),
            max_iter=int(max_iter),
            damping=float(damping),
            max_step=float(max_step),
            check_every=_CHECK_EVERY,
            min_progress=_MIN_PROGRESS,
        )

    def ik_trajectory(self, path: ArrayLike, q0: ArrayLike | None = None, **kw: Any) -> IKResult:
        """IK along a path ``(T, 3)``, each point warm-started from the previous solution.

        ``**kw``: ``tol``, ``max_iter``, ``damping``, ``max_step`` as in :meth:`ik`.
        """
        x = self.task_space.check(path, "path")
        unknown = set(kw) - {"tol", "max_iter", "damping", "max_step"}
        if unknown:
            raise LpalfdError(f"unknown keyword argument(s) for ik_trajectory: {sorted(unknown)}")
        start = self.home if q0 is None else as_float_array(q0, "q0", ndim=1, n_cols=self.n_joints)
        q, res, conv, n_iter = warm_started_ik(self, x[None], start, **kw)
        return IKResult(q=q[0], residual=res[0], converged=conv[0], n_iter=n_iter)

    def reachable(self, targets: ArrayLike, tol: float = 1e-3) -> NDArray[np.bool_]:
        """Which task-space points ``(M, 3)`` the babbling shows the arm can reach.

        IK on this model within the babbled ranges, each target started at the posture
        of the babbled sample nearest to it in task space; reached when the model's
        residual is at most ``max(tol, min_tol)`` (m). What the refinement of a transfer
        can reach, by the same model.
        """
        return self.reach_solve(targets, tol)[0]  # the IK alone: no FK of the misses

    def reach_miss(
        self, targets: ArrayLike, tol: float = 1e-3
    ) -> tuple[NDArray[np.bool_], NDArray[np.float64]]:
        """:meth:`reachable`, and where each target is missed: ``(reached, miss)``, the
        second ``(M, dim)`` the model's point at the IK's answer minus the target (zero
        rows where reached within ``max(tol, min_tol)``).

        Where a target lies beyond the reach (within the babbled ranges), the IK stops
        at the nearest point it can reach, so the miss points from the target back into
        the reach: the way to move a skill that a shrink about its centre cannot bring
        within reach (:func:`lpalfd.correspondence.sizing.choose_placement`).
        """
        x = as_points(targets, "targets", self.task_space.dim)
        ok, q, _ = self.reach_solve(x, tol)
        miss = self.fk(q) - x
        miss[ok] = 0.0
        return ok, miss

    def reach_solve(
        self,
        targets: ArrayLike,
        tol: float = 1e-3,
        *,
        k: int = 1,
        lower: ArrayLike | None = None,
        upper: ArrayLike | None = None,
    ) -> tuple[NDArray[np.bool_], FloatArray, FloatArray]:
        """The IK of :meth:`reachable`: ``(reached, q, residual)``, each target solved
        within the babbled ranges (or the narrower ``lower`` / ``upper``) from the
        posture of the babbled sample nearest to it in task space; with ``k`` > 1 from
        each of the ``k`` nearest, the outputs then ``(M, k)``, ``(M, k, n_joints)`` and
        ``(M, k)``."""
        x = as_points(targets, "targets", self.task_space.dim)
        lo = self.lower if lower is None else np.maximum(np.asarray(lower, float), self.lower)
        hi = self.upper if upper is None else np.minimum(np.asarray(upper, float), self.upper)
        if not hasattr(self, "_x_tree"):
            self._x_tree = cKDTree(self.x_)
        kk = int(min(max(k, 1), self.q_.shape[0]))
        _, idx = self._x_tree.query(x, k=kk)
        opt = self.lm_options(tol=tol, max_iter=60)
        seeds = np.clip(self.q_[np.asarray(idx).ravel()], lo, hi)
        res = solve_lm(self._fk_jac, np.repeat(x, kk, axis=0), seeds, lo, hi, opt)
        ok = np.asarray(res.residual <= self.effective_tol(tol), dtype=bool)
        if k == 1:
            return ok, res.q, res.residual
        m = x.shape[0]
        return ok.reshape(m, kk), res.q.reshape(m, kk, -1), res.residual.reshape(m, kk)


#: The one forward model learned from babbling (estimate, refinement, babbled teacher).
LearnedArm = BabbledArm

#: Samples per grid cell of the covered-volume estimate of :func:`volume_gap`.
_SAMPLES_PER_CELL = 5.0


def volume_gap(points: ArrayLike, *, n_probes: int = 2000) -> float:
    """The typical distance from a point of the region the samples cover to the nearest
    sample: the median over random probes in the grid cells the samples visit (cells of
    about 5 samples each).

    On independent random babbling it is about the median gap between neighbouring
    samples; on a dense recording (a continuous walk, whose nearest neighbours are the
    previous and next samples, one time step apart) it is the gap between the walk's
    passes, the unit in which a point is inside or outside what was babbled (issue 24).
    """
    p = as_float_array(points, "points", ndim=2, min_rows=2)
    m, d = p.shape
    lo, hi = p.min(axis=0), p.max(axis=0)
    span = np.where(hi > lo, hi - lo, 1.0)
    c = max(int(np.floor((m / _SAMPLES_PER_CELL) ** (1.0 / d))), 1)
    cells = np.unique(np.minimum(((p - lo) / span * c).astype(np.int64), c - 1), axis=0)
    rng = np.random.default_rng(0)  # deterministic: the same unit for the same samples
    pick = cells[rng.integers(0, cells.shape[0], n_probes)]
    probes = lo + (pick + rng.uniform(0, 1, (n_probes, d))) * span / c
    return float(np.median(cKDTree(p).query(probes)[0]))


#: :func:`even_rows` thins only on a grid of at least this many cells a joint.
EVEN_MIN_CELLS = 4


def even_rows(points: ArrayLike) -> NDArray[np.intp]:
    """One row per grid cell the samples visit (cells of about 5 samples each, as
    :func:`volume_gap`): the first in each, in row order.

    A recording's density follows its motion (a walk lingers where it turns and passes
    some places more often than others); these rows are spread over the region it
    covered as a random babbling of the same region would be. Every row when the grid
    would have fewer than :data:`EVEN_MIN_CELLS` cells a joint (too few rows for their
    joints: the 1,454 rows of the 7-joint Franka bag make 2 a joint, and one row per
    visited half-box cell left about 15 rows for the workspace alignment).
    """
    p = as_float_array(points, "points", ndim=2, min_rows=2)
    m, d = p.shape
    lo, hi = p.min(axis=0), p.max(axis=0)
    span = np.where(hi > lo, hi - lo, 1.0)
    c = max(int(np.floor((m / _SAMPLES_PER_CELL) ** (1.0 / d))), 1)
    if c < EVEN_MIN_CELLS:
        return np.arange(m, dtype=np.intp)
    cells = np.minimum(((p - lo) / span * c).astype(np.int64), c - 1)
    _, first = np.unique(cells, axis=0, return_index=True)
    return np.sort(first).astype(np.intp)


#: The estimate's floor is kept only when the blocked hold-out's mean squared error
#: exceeds the random one's by this many standard errors of the difference.
FLOOR_SIGNIFICANCE = 2.0


def _floor(sq_blocked: FloatArray, sq_random: FloatArray) -> float:
    """The error floor of a recording's model (m): ``sqrt(e_blocked^2 - e_random^2)``
    from the squared errors of the two hold-outs, or 0 when that difference is within
    :data:`FLOOR_SIGNIFICANCE` standard errors of 0.

    Two means of a few hundred squared errors differ by chance: on a 10 Hz walk, whose
    re-paired rows carry the cubic spline's error at every turn (2.8-3.5 mm RMS held
    out against 1.7 mm of noise), the blocked and random hold-outs of an xArm7 came out
    at 4.17 and 3.85 mm, a 1.6 mm floor on a skill the model put within 0.13 mm. A lag
    that the local fits memorise (what the floor is for) raises the blocked error over
    the whole hold-out, far beyond chance (52 vs 5.6 mm, 12 standard errors, on a
    100 Hz walk of the Meka arm 30 ms behind, tests/data/test_recording.py)."""
    nb, nr = max(sq_blocked.size, 1), max(sq_random.size, 1)
    diff = float(np.mean(sq_blocked) - np.mean(sq_random))
    se = float(np.sqrt(np.var(sq_blocked) / nb + np.var(sq_random) / nr))
    return float(np.sqrt(diff)) if diff > FLOOR_SIGNIFICANCE * se else 0.0


#: Metres per radian of orientation error in :func:`learn_forward_model`'s held-out score
#: of a pose model: 1 deg counts as 1.75 mm (the issue 27 targets, 0.5 mm and 1 deg, are
#: then of a size). Measured (``bench/bench_learned_pose.py``: Panda and xArm7, N = 5,000
#: and 20,000, 1 mm / 0.5 deg of noise): the score with this weight and the position
#: alone (0) chose the same model every time, the position and orientation errors of
#: the candidates ranking alike; the weight is kept so that an orientation the basis
#: fits worse than the position (a wrist outside it) still counts.
ORIENTATION_WEIGHT = 0.1


def _variant(model: BabbledArm, k: int, local: bool) -> BabbledArm:
    """``model`` with another ``k`` and ``local`` (a shallow copy sharing its samples and
    global fit: both are used only at query time). ``k`` must suit ``model``'s samples."""
    out = copy.copy(model)
    out.k, out.local = int(k), bool(local)
    return out


def trig_min_samples(n: int) -> int:
    """Samples :func:`learn_forward_model` needs to try the revolute-chain basis for
    ``n`` joints: ``4 * 3^n`` up to 6 joints (324 for 4, 2,916 for 6); for 7 joints
    ``2 * 3^7 + 300`` (4,674: the 2,187 terms' minimum of the fit plus the hold-out).

    Why less for 7: the local fits alone are poor in 7 joints while the basis is exact
    from that few samples (``bench/bench_learned_pose.py``, Panda / xArm7, N = 5,000,
    1,000 held-out postures: local fits 3.6-3.9 mm / 0.72 deg mean noiseless, the basis
    below 1e-4 mm; with 1 mm / 0.5 deg of noise the basis with its GCV ridge 0.61 mm /
    0.24 deg, the best local fit 3.8-4.1 mm / 0.88-0.90 deg); the hold-out decides.
    """
    return 4 * _n_trig(n) if n < 7 else 2 * _n_trig(n) + 300


def learn_forward_model(
    q: ArrayLike,
    x: ArrayLike,
    *,
    joint_names: Sequence[str] | None = None,
    name: str = "learned",
    k: int | str | None = "auto",
    degree: int | None = None,
    n_holdout: int = 300,
    random_state: int = 0,
    basis: str = "auto",
    times: ArrayLike | None = None,
    task_space: TaskSpace | str = POSITION,
    orientation_weight: float | None = None,
    trig_ridge: str | float | Sequence[float] | None = "auto",
    **kw: Any,
) -> BabbledArm:
    """Learn the forward model of a robot from its babbling ``(q, x)``.

    The local quadratic fit (``degree=2``) needs ``k >= 4 (1 + n + n (n + 1) / 2)``
    neighbours and twice as many samples (120 for 4 joints); with fewer samples (or
    ``degree=1``) the local linear fit is used (``k = max(4 (n + 1), 20)``), which needs
    ``max(2 k, 10 (n + 1))`` samples (40 for 4 joints).

    Parameters
    ----------
    q : array_like (N, n), x : array_like (N, task_space.dim)
        Babbled joint angles (rad) and measured tool points (m) or poses.
    joint_names, name
        As in :class:`BabbledArm`.
    k : int, "auto" or None
        Neighbours per local fit. ``None``: :class:`BabbledArm`'s default (60 for 4
        joints, degree 2). ``"auto"`` (default): chosen among 1, 2, 4 and 8 times that
        default by the error on ``n_holdout`` babbled samples left out of the fit (the
        measurement noise adds the same to every candidate, so the smallest held-out
        error is the most accurate model): noiseless babbling keeps the default, noisy
        babbling gets larger neighbourhoods that average the noise (2 mm of noise, 5,000
        samples on the public arms: k = 240 to 480, model error 1.9 -> about 1 mm).
    degree : {1, 2}, optional
        Default: 2 when there are enough samples for the default ``k``, else 1.
    n_holdout : int
        Held-out samples for ``k="auto"``.
    random_state : int
        Seed of the held-out draw.
    basis : {"auto", "none", "trig"}
        Global basis under the local fits (:class:`BabbledArm`). ``"auto"`` (default):
        ``"trig"`` (the revolute-chain basis, exact for a serial revolute arm) is tried
        too, when there are at most :data:`TRIG_MAX_JOINTS` joints and at least
        :func:`trig_min_samples` (324 for 4 joints), and kept only when it lowers the
        held-out error (a prismatic joint or a coupled chain is not in its span; the
        local fits then carry the misfit). A deviation from the pure interpolation of the
        babbling: it assumes revolute joints, which the held-out check verifies. On the
        public arms (N = 1,000 to 5,000, ``bench/bench_user_chain.py``) the model error
        drops from 0.2-1 mm to numerical precision noiseless, and with 2 mm of noise to
        about ``2 mm * sqrt(81 / N)``.
    times : array_like (N,), optional
        Time stamps of a recording (a continuous motion). The hold-out is then
        :func:`holdout_blocks`: blocks of time with guard bands, not random samples
        (whose neighbours in time, in the training set, share their errors: local fits
        memorise a lag and the random hold-out rewards them for it). The chosen model
        gets ``recording=True`` and an ``error_floor``: the part of its blocked hold-out
        error that a random hold-out of the same size does not see,
        ``sqrt(max(e_blocked^2 - e_random^2, 0))``, added to its own uncertainty when
        the difference is beyond chance (:func:`_floor`).
    task_space : TaskSpace or str
        What ``x`` holds (:class:`BabbledArm`); a pose (``"pose-matrix"``, ...): the
        hold-outs score each candidate by ``|position error|^2 + (orientation_weight *
        angle)^2`` (the angle of the projected rotations, rad).
    orientation_weight : float, optional
        Metres per radian of orientation error in that score; default
        :data:`ORIENTATION_WEIGHT` (None) for a pose, unused for a position.
    trig_ridge : "auto", "gcv", number(s) or None
        The ridge of the revolute-chain basis (:class:`BabbledArm`). ``"auto"``:
        ``"gcv"`` (chosen by generalised cross-validation) for 7 or more joints, where
        the basis' 2,187 terms meet a few thousand noisy samples (Panda, N = 5,000,
        1 mm / 0.5 deg of noise: 2.05 -> 0.62 mm and 0.86 -> 0.24 deg mean error, the
        worst 38 -> 4.7 mm), else None (the plain fit, as before).
    **kw
        Other :class:`BabbledArm` parameters (``home``, ``ridge``, ``kernel``, ``min_tol``).
    """
    qa = as_float_array(q, "q", ndim=2)
    space = resolve_task_space(task_space)
    xa = _check_samples(space, x)
    if xa.shape[0] != qa.shape[0]:
        raise LpalfdError(f"q has {qa.shape[0]} rows but x has {xa.shape[0]}")
    kw = kw | ({"task_space": space} if space != POSITION else {})
    wt = ORIENTATION_WEIGHT if orientation_weight is None else float(orientation_weight)
    if not (np.isfinite(wt) and wt >= 0):
        raise LpalfdError(f"orientation_weight must be a finite number >= 0 (m/rad), got {wt!r}")

    def sq_errors(fit: BabbledArm, rows: NDArray[np.intp]) -> tuple[FloatArray, FloatArray]:
        # squared position error (m^2) and squared angle (rad^2; zeros for a position)
        pred = fit.fk(qa[rows])
        if not isinstance(space, PoseSpace):
            return np.sum((pred - xa[rows]) ** 2, axis=1), np.zeros(rows.size)
        return np.sum((pred[:, :3] - xa[rows, :3]) ** 2, axis=1), space.angle(pred, xa[rows]) ** 2

    n = qa.shape[1]
    m = qa.shape[0]
    if degree is None:
        k2 = max(4 * _n_params(n, 2), 20) if not isinstance(k, (int, np.integer)) else int(k)
        degree = 2 if m >= max(2 * k2, 10 * (n + 1)) and k2 > _n_params(n, 2) else 1
    base = max(4 * _n_params(n, degree), 20)
    if basis not in ("auto", *_BASES):
        raise LpalfdError(f"basis must be 'auto' or one of {_BASES}, got {basis!r}")
    trig_ok = n <= TRIG_MAX_JOINTS and m >= trig_min_samples(n)
    bases = ["none", "trig"] if basis == "auto" and trig_ok else [basis]
    if basis == "auto" and not trig_ok:
        bases = ["none"]
    if isinstance(trig_ridge, str) and trig_ridge == "auto":
        trig_ridge = "gcv" if n >= 7 else None
    trig_kw = {"trig_ridge": trig_ridge} if trig_ridge is not None else {}
    check_positive(n_holdout, "n_holdout", integer=True)
    n_out = min(int(n_holdout), m // 10)
    if isinstance(k, str):
        if k != "auto":
            raise LpalfdError(f"k must be an integer, 'auto' or None, got {k!r}")
        k_cands: list[int | None] = [
            c * base for c in (1, 2, 4, 8) if 2 * c * base <= m - n_out
        ] or [base]
    else:
        k_cands = [k]
    chosen: tuple[str, int | None, bool] = (bases[0], k_cands[0], True)
    ta = None if times is None else as_float_array(times, "times", ndim=1, n_cols=None)
    if ta is not None and ta.size != m:
        raise LpalfdError(f"times has {ta.size} values but q has {m} rows")
    perm = np.random.default_rng(random_state).permutation(m)
    test, train = perm[:n_out], perm[n_out:]
    if ta is not None:
        test, train = holdout_blocks(ta, n_out / m, random_state=random_state)
    best = np.inf
    if n_out >= 20 and len(bases) * len(k_cands) > 1:
        # candidates in order of cost; "trig" without local fits (the global fit alone:
        # cheapest, and the best noise averaging when the arm is a revolute chain) first
        cands = [("trig", kk, False) for kk in k_cands[:1] if "trig" in bases]
        cands += [(bb, kk, True) for bb in bases for kk in k_cands]
        trig_fit: BabbledArm | None = None
        for bb, kk, loc in cands:
            if bb == "trig":
                # one global fit for every "trig" candidate (it does not depend on k or
                # on the local fits, which run at query time): 7 joints, N = 20,000 take
                # seconds per fit
                if trig_fit is None:
                    trig_fit = BabbledArm(qa[train], xa[train], k=kk, degree=degree,
                                          basis=bb, local=loc, **kw, **trig_kw)  # fmt: skip
                fit = _variant(trig_fit, int(trig_fit.k if kk is None else kk), loc)
            else:
                fit = BabbledArm(
                    qa[train], xa[train], k=kk, degree=degree, basis=bb, local=loc, **kw
                )
            sq_p, sq_a = sq_errors(fit, test)
            e = float(np.mean(sq_p + wt**2 * sq_a)) if wt else float(np.mean(sq_p))
            # a costlier candidate must clearly win; below 1 micrometre (a model exact to
            # numerical precision) nothing can
            if e < best * 0.97 and best > 1e-12:
                best, chosen = e, (bb, kk, loc)
            if best <= 1e-12:
                break
    if chosen[0] == "trig":
        kw = kw | trig_kw
    if ta is not None:
        kw = kw | {"recording": True}
        if test.size >= 20:
            # the floor: what blocks of time reveal that random samples do not
            fit = BabbledArm(qa[train], xa[train], k=chosen[1], degree=degree,
                             basis=chosen[0], local=chosen[2], **kw)  # fmt: skip
            sq_b, ang_b = sq_errors(fit, test)
            r_test, r_train = perm[: test.size], perm[test.size :]
            fit = BabbledArm(qa[r_train], xa[r_train], k=chosen[1], degree=degree,
                             basis=chosen[0], local=chosen[2], **kw)  # fmt: skip
            sq_r, ang_r = sq_errors(fit, r_test)
            kw["error_floor"] = _floor(sq_b, sq_r)
            if isinstance(space, PoseSpace):  # the orientation's floor, the same way (rad)
                kw["error_floor_rad"] = _floor(ang_b, ang_r)
    return BabbledArm(
        qa, xa, joint_names=joint_names, name=name, k=chosen[1], degree=degree,
        basis=chosen[0], local=chosen[2], **kw,
    )  # fmt: skip


#: Gross outliers: a residual beyond this many noise standard deviations (per axis,
#: from the median residual) and beyond :data:`OUTLIER_MIN_M`.
OUTLIER_SIGMAS = 10.0
#: Below this residual (m) a sample is never an outlier (tails of the model's misfit on
#: clean data, at the babbled box's corners, stay in).
OUTLIER_MIN_M = 0.01
#: ... and beyond this many times the model's own standard error at the sample.
OUTLIER_UNCERTAINTIES = 5.0


def find_outliers(
    q: ArrayLike, x: ArrayLike, *, passes: int = 4, random_state: int = 0
) -> tuple[NDArray[np.intp], float]:
    """Babbling samples whose measured position is a gross outlier (a marker swap, a
    tracking jump): ``(indices, cutoff_m)``.

    Each sample's residual is taken from a forward model (:class:`BabbledArm`, default
    ``k``) fitted to the *other half* of the samples kept so far (two random halves, each
    predicting the other: a local fit at a sample's own posture would follow its jump);
    samples whose residual exceeds ``max(OUTLIER_SIGMAS * sigma, OUTLIER_MIN_M)`` and
    :data:`OUTLIER_UNCERTAINTIES` times the model's standard error there
    (:meth:`BabbledArm.predict`: large at the box's corners, where a local fit
    extrapolates) are dropped, ``sigma`` the per-axis noise level estimated robustly
    from the median residual (for 3-D Gaussian noise the median residual norm is ``1.538 sigma``). The
    next pass refits without them, so that neighbours a jump pulled off come back; up
    to ``passes`` passes, until nothing changes. On clean or Gaussian-noise babbling
    nothing is dropped (a 10-sigma residual has probability below ``1e-20``), so the
    chain is unchanged there.
    """
    qa = as_float_array(q, "q", ndim=2)
    xa = POSITION.check(x, "x")
    m, n = qa.shape
    half = np.random.default_rng(random_state).permutation(m) % 2 == 0
    keep = np.ones(m, bool)
    cutoff = np.inf
    for _ in range(max(int(passes), 1)):
        r = np.full(m, np.inf)
        unc = np.zeros(m)
        for side in (True, False):
            train = keep & (half == side)
            degree = 2 if train.sum() >= 2 * max(4 * _n_params(n, 2), 20) else 1
            if train.sum() < max(2 * max(4 * _n_params(n, degree), 20), 10 * (n + 1)):
                return np.zeros(0, np.intp), float(cutoff)  # too few samples to judge
            model = BabbledArm(qa[train], xa[train], degree=degree)
            other = half != side
            pred, _, unc[other] = model.predict(qa[other])
            r[other] = np.linalg.norm(pred - xa[other], axis=1)
        sigma = float(np.median(r[keep])) / 1.538
        cutoff = max(OUTLIER_SIGMAS * sigma, OUTLIER_MIN_M)
        # where the model itself is unsure (the babbled box's corners, sparse places)
        # its misfit is not an outlier: OUTLIER_UNCERTAINTIES of its standard error too
        new = (r <= cutoff) | (r <= OUTLIER_UNCERTAINTIES * unc)
        if np.array_equal(new, keep):
            break
        keep = new
    return np.flatnonzero(~keep).astype(np.intp), float(cutoff)


def holdout_blocks(
    times: ArrayLike, fraction: float, *, n_blocks: int | None = 20, random_state: int = 0
) -> tuple[NDArray[np.intp], NDArray[np.intp]]:
    """A blocked hold-out of a recording: ``(test, train)`` row indices.

    The recording is cut into ``n_blocks`` stretches of equal time (None: stretches of
    the longer of 10 sampling periods and 1/200 of the recording; on the walks of
    ``bench/bench_nonideal.py`` these short stretches made the estimate's floor no
    closer to the truth than 20 blocks, and 4x too high on one); ``round(fraction *
    n_blocks)`` of them (at least one), drawn by ``random_state``, are the test set; the
    training set is every row more than half a stretch away from a test stretch (a guard
    band on either side: rows next in time to a test row share its lag and noise
    history).
    """
    t = np.asarray(times, float)
    if n_blocks is None:
        ts = np.sort(t)
        period = float(np.median(np.diff(ts))) if ts.size > 1 else 1.0
        span = float(ts[-1] - ts[0])
        n_blocks = max(int(span / max(10 * period, span / 200, 1e-300)), 10)
    edges = np.linspace(t.min(), t.max(), n_blocks + 1)
    width = edges[1] - edges[0]
    block = np.minimum(((t - edges[0]) / max(width, 1e-300)).astype(np.int64), n_blocks - 1)
    n_test = min(max(round(fraction * n_blocks), 1), n_blocks - 1)
    chosen = np.random.default_rng(random_state).permutation(n_blocks)[:n_test]
    is_test = np.isin(block, chosen)
    # rows within half a stretch of a test stretch: its neighbours' stretches, partly
    near_block = np.zeros(n_blocks + 2, bool)
    near_block[chosen + 1] = True
    pos = (t - edges[0]) / max(width, 1e-300)  # position in stretches
    lo_b = np.floor(pos - 0.5).astype(np.int64)
    hi_b = np.floor(pos + 0.5).astype(np.int64)
    near = (
        near_block[np.clip(lo_b, -1, n_blocks) + 1]
        | near_block[np.clip(hi_b, -1, n_blocks) + 1]
        | is_test
    )
    return np.flatnonzero(is_test), np.flatnonzero(~near)
