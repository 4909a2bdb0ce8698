"""Discrete Dynamic Movement Primitives (paper Section 4.4, Eqs. 13-17).

Per dimension ``d`` (all dimensions share the phase ``x`` and the time constant ``tau``)::

    tau * dz/dt = alpha_z * (beta_z * (g_d - y_d) - z_d) + f_d(x)     (13)
    tau * dy/dt = z_d                                                   (14)
    tau * dx/dt = -alpha_x * x                                          (15)

    f_d(x) = s_d * sum_i w_id Psi_i(x) / sum_i Psi_i(x) * x             (16)
    Psi_i(x) = exp(-h_i (x - c_i)^2)                                    (17)

``s_d`` is the spatial scaling of the forcing term. The paper's Eq. (16) has none:
``s_d = 1``, the default (``scaling="none"``). ``scaling="span"`` is the variant of
Ijspeert et al. (2013), ``s_d = g_d - y0_d``, so that moving the goal stretches the
learned shape; it was the default of lpalfd 0.1.x (a deviation from Eq. (16), kept
as an option; see docs/dmp-forms.md for the measurements that made Eq. (16) as printed
the default: lower encoding errors on the paper's routes, and smaller shape errors when
the goal of a letter moves). The span scaling is singular when a demonstration starts
and ends at (almost) the same value (a closed letter such as "O", or a joint that hardly
moves): dividing the target forcing term by a tiny span amplifies noise, and any new goal
then blows the shape up or mirrors it. Such *degenerate* dimensions are therefore left
unscaled (``s_d = 1``) even with ``scaling="span"``: a dimension is scaled only when, in
every demonstration, ``|g - y0|`` is at least ``span_tol`` times that dimension's range
of motion.

The weights are learned by one **global ridge regression** (not locally weighted
regression) over all samples of all demonstrations: neighbouring basis functions overlap,
and a joint least-squares fit reproduces the demonstration more accurately than fitting
each basis function on its own.

The phase is integrated as a differential equation alongside the transformation system
(as the paper asks, so that it can be modulated, e.g. for phase stopping); see the
``phase_modulation`` argument of :meth:`DMP.rollout`.
"""

from __future__ import annotations

import math
from collections.abc import Callable, Iterator, Sequence
from dataclasses import dataclass
from os import PathLike
from typing import Any

import numpy as np
from numpy.typing import ArrayLike, NDArray

from lpalfd._checks import as_float_array, check_positive, shown
from lpalfd.exceptions import ConfigError, DataError, FileFormatError, LpalfdError
from lpalfd.io.limits import MAX_N_BASIS, MAX_ROLLOUT_SAMPLES, check_size, rollout_samples

__all__ = ["DERIVATIVES", "DMP", "MAX_OVERSAMPLE", "PARAMS", "DMPRollout", "NotFittedError"]

_FORMAT = "lpalfd.DMP"
_FORMAT_VERSION = 1
_SCALINGS = ("none", "span")
#: How the fit differentiates the demonstrations (``derivatives=``).
DERIVATIVES = ("gradient", "spline")
#: The constructor's parameters (the ``params`` of a saved DMP, ``[dmp]`` in robot.toml).
PARAMS = (
    "n_basis",
    "alpha_z",
    "beta_z",
    "alpha_x",
    "scaling",
    "span_tol",
    "regularization",
    "derivatives",
    "oversample",
    "auto_tol",
)
_FITTED = ("weights", "scaled", "start", "goal", "duration", "dt", "n_demos")
#: Largest oversampling factor of the spline fit (the fit's rows are samples x factor).
MAX_OVERSAMPLE = 16
#: Basis counts ``n_basis="auto"`` tries, smallest first.
AUTO_N_BASIS = (25, 50, 100, 200, 400, 800, 1600)
#: ``n_basis="auto"``: the largest rollout deviation from the demonstrations accepted
#: (1e-3 rad is ~0.5-1 mm at the tool of a 0.5-1 m arm).
AUTO_TOL = 1e-3

#: Shortest sampling period (s) :meth:`DMP.fit` accepts: below it the finite differences
#: of the fit overflow or lose every digit (1e-300 gave NaN weights); a demonstration
#: timed in seconds is never sampled at a nanosecond.
MIN_DT = 1e-9

#: Largest float64 temporary (elements) the fit and the rollout build at once: the
#: features are (samples x n_basis), which for a 1e6-sample rollout of 50 basis
#: functions would be 1.6 GB in one piece.
_CHUNK_ELEMENTS = 1 << 22


class NotFittedError(ValueError, AttributeError):
    """Raised when a DMP is used before :meth:`DMP.fit` (like scikit-learn's)."""


def rollout_arguments(
    model: Any,
    start: ArrayLike | None,
    goal: ArrayLike | None,
    duration: float | None,
    dt: float | None,
) -> tuple[NDArray[np.float64], NDArray[np.float64], float, float, int]:
    """A fitted DMP's (or SegmentedDMP's) rollout arguments, validated, defaults filled
    in: ``start``, ``goal`` ``(n_dims,)``, the duration and step (s) and the number of
    samples (bounded by :func:`~lpalfd.io.limits.rollout_samples`)."""
    d = model.n_dims
    y0 = model.start_ if start is None else as_float_array(start, "start", ndim=1, n_cols=d)
    g = model.goal_ if goal is None else as_float_array(goal, "goal", ndim=1, n_cols=d)
    tau = model.duration_ if duration is None else float(check_positive(duration, "duration"))
    step = model.dt_ if dt is None else float(check_positive(dt, "dt"))
    if step > tau:
        raise ConfigError(
            f"dt = {step:g} s is longer than the duration {tau:g} s: the rollout would have "
            "a single sample; give a smaller dt or a longer duration"
        )
    return y0, g, tau, step, rollout_samples(tau, step)


@dataclass(frozen=True)
class DMPRollout:
    """Result of :meth:`DMP.rollout`.

    Attributes
    ----------
    t : numpy.ndarray
        ``(T,)`` sample times, seconds, starting at 0.
    y, yd, ydd : numpy.ndarray
        ``(T, d)`` positions, velocities and accelerations at ``t``.
    x : numpy.ndarray
        ``(T,)`` phase at ``t``.

    Iterating yields ``(t, y)`` so that ``t, y = dmp.rollout()`` works.
    """

    t: NDArray[np.float64]
    y: NDArray[np.float64]
    yd: NDArray[np.float64]
    ydd: NDArray[np.float64]
    x: NDArray[np.float64]

    def __iter__(self) -> Iterator[NDArray[np.float64]]:
        return iter((self.t, self.y))


class DMP:
    """Multi-dimensional discrete DMP with a shared phase (Eqs. 13-17).

    Parameters
    ----------
    n_basis : int
        Number of radial basis functions ``N`` per dimension.
    alpha_z : float
        Spring-damper gain ``alpha_z`` of Eq. (13).
    beta_z : float, optional
        Stiffness ``beta_z``; default ``alpha_z / 4`` (critically damped, the paper's
        condition for a unique point attractor).
    alpha_x : float
        Decay rate of the phase, Eq. (15). The default 4.6 gives ``x(tau) = 0.01``: the
        forcing term (proportional to ``x``) is still active near the end of the movement,
        which a closed shape like a letter needs.
    scaling : {"none", "span"}
        Spatial scaling of the forcing term: ``"none"`` is Eq. (16) as printed (default);
        ``"span"`` multiplies it by ``g - y0`` in the dimensions that move (see the module
        docstring).
    span_tol : float
        A dimension is scaled by ``g - y0`` only when ``|g - y0| >= span_tol *`` its range
        of motion in every demonstration.
    regularization : float
        Ridge factor, relative to the mean diagonal of the normal equations.
    derivatives : {"gradient", "spline"}
        How :meth:`fit` gets the velocities and accelerations of the target forcing term.
        ``"gradient"`` (default): second-order finite differences (``numpy.gradient``) at
        the samples. ``"spline"``: the analytic derivatives of a quintic interpolating
        spline through the samples (``scipy.interpolate.make_interp_spline``), evaluated
        on a grid ``oversample`` times finer. The finite differences of a motion sampled
        at a mocap rate (30 Hz) miss its accelerations by ``(omega dt)^2 / 3`` (the
        gradient of the gradient; 3 % at 1.5 Hz), and the integrated rollout then misses
        by ~1.3e-2 rad at worst however many basis functions it has; with the spline a
        20 s, 30 Hz clip is reproduced to 3e-4-8e-4 rad at worst (400-800 basis functions;
        ``bench/bench_dmp_long_clips.py``, docs/dmp-forms.md). Not in the paper, which does not say how it differentiates.
    oversample : int
        Grid refinement of ``derivatives="spline"`` (1 = the samples themselves).
    auto_tol : float
        With ``n_basis="auto"``: :meth:`fit` tries :data:`AUTO_N_BASIS` (up to the
        fit's rows / 2) and keeps the smallest count whose rollouts reproduce every
        demonstration to ``auto_tol`` (largest deviation, the demonstrations' unit: rad
        for joints), or the most accurate one (a count that reproduces a 3 s letter
        over-fits a 20 s clip's gaps, too few blur its waves: measured, not guessed from
        the duration). The choice and the errors are in ``n_basis_report_``.

    Attributes
    ----------
    weights_ : numpy.ndarray
        ``(N, d)`` weights ``w_id`` (normalised by the span in scaled dimensions).
    start_, goal_ : numpy.ndarray
        ``(d,)`` mean start and goal of the demonstrations (rollout defaults).
    duration_ : float
        Mean duration ``tau`` of the demonstrations, seconds.
    dt_ : float
        Sampling period of the (first) demonstration, the rollout default.
    scaled_ : numpy.ndarray
        ``(d,)`` bool: which dimensions scale the forcing term by ``g - y0``.
    """

    def __init__(
        self,
        n_basis: int = 50,
        alpha_z: float = 25.0,
        beta_z: float | None = None,
        alpha_x: float = 4.6,
        *,
        scaling: str = "none",
        span_tol: float = 0.05,
        regularization: float = 1e-8,
        derivatives: str = "gradient",
        oversample: int = 1,
        auto_tol: float = AUTO_TOL,
    ) -> None:
        auto = isinstance(n_basis, str) and n_basis == "auto"
        if not auto:
            check_positive(n_basis, "n_basis", integer=True)
            # bounded before the basis (and later the (samples x n_basis) features) is made
            check_size(n_basis, "n_basis", maximum=MAX_N_BASIS)
        check_positive(alpha_z, "alpha_z")
        if beta_z is None:
            beta_z = alpha_z / 4.0
        check_positive(beta_z, "beta_z")
        check_positive(alpha_x, "alpha_x")
        if scaling not in _SCALINGS:
            raise ConfigError(f"scaling must be one of {_SCALINGS}, got {scaling!r}")
        check_positive(span_tol, "span_tol", allow_zero=True)
        check_positive(regularization, "regularization", allow_zero=True)
        if derivatives not in DERIVATIVES:
            raise ConfigError(f"derivatives must be one of {DERIVATIVES}, got {derivatives!r}")
        check_positive(oversample, "oversample", integer=True)
        check_size(oversample, "oversample", maximum=MAX_OVERSAMPLE)
        self.derivatives = derivatives
        self.oversample = int(oversample)
        self.auto_tol = float(check_positive(auto_tol, "auto_tol"))
        self.n_basis: int | str = "auto" if auto else int(n_basis)
        self.alpha_z = float(alpha_z)
        self.beta_z = float(beta_z)
        self.alpha_x = float(alpha_x)
        self.scaling = scaling
        self.span_tol = float(span_tol)
        self.regularization = float(regularization)
        if not auto:
            self.centers, self.widths = self._basis(int(self.n_basis), self.alpha_x)

    # ------------------------------------------------------------------ basis
    @staticmethod
    def _basis(n_basis: int, alpha_x: float) -> tuple[NDArray[np.float64], NDArray[np.float64]]:
        """Centres equally spaced in *time* (so exponentially in phase), widths from spacing."""
        c = np.exp(-alpha_x * np.linspace(0.0, 1.0, n_basis))
        if n_basis == 1:
            return c, np.ones(1)
        # h_i = 1 / (c_{i+1} - c_i)^2: a basis function falls to exp(-1) at its neighbour's
        # centre, enough overlap for a smooth forcing term without ill-conditioning.
        h = np.empty(n_basis)
        h[:-1] = 1.0 / np.diff(c) ** 2
        h[-1] = h[-2]
        return c, h

    def _features(self, x: NDArray[np.float64]) -> NDArray[np.float64]:
        """``(T, N)`` normalised basis activations times the phase (Eq. 16 without w)."""
        psi = np.exp(-self.widths * (x[:, None] - self.centers) ** 2)
        # The floor keeps the normalisation finite far outside all centres.
        return psi / np.maximum(psi.sum(axis=1, keepdims=True), 1e-300) * x[:, None]

    def _chunk_rows(self, width: int = 0) -> int:
        """Rows per chunk so that a (rows, max(n_basis, width)) temporary stays small."""
        return max(1, _CHUNK_ELEMENTS // max(self.n_basis, width, 1))

    def _forcing_at(
        self, x: NDArray[np.float64], scale: NDArray[np.float64]
    ) -> NDArray[np.float64]:
        """``(M, d)`` forcing term at the phases ``x`` (M,), in row chunks (bounded memory)."""
        out = np.empty((x.size, self.weights_.shape[1]))
        rows = self._chunk_rows()
        for i in range(0, x.size, rows):
            out[i : i + rows] = self._features(x[i : i + rows]) @ self.weights_ * scale
        return out

    # -------------------------------------------------------------------- fit
    @property
    def is_fitted(self) -> bool:
        """Whether :meth:`fit` (or :meth:`from_dict`) has set the weights."""
        return hasattr(self, "weights_")

    @property
    def n_dims(self) -> int:
        """Number of dimensions ``d`` of the fitted movement."""
        self._check_fitted()
        return int(self.weights_.shape[1])

    def _check_fitted(self) -> None:
        if not self.is_fitted:
            raise NotFittedError("this DMP is not fitted yet: call fit(trajectories, dt) first")

    def fit(
        self, trajectories: ArrayLike | Sequence[ArrayLike], dt: float | Sequence[float]
    ) -> DMP:
        """Learn the weights from one or several demonstrations.

        Parameters
        ----------
        trajectories : array_like or sequence of array_like
            One ``(T, d)`` demonstration (a ``(T,)`` array is one dimension), or a list of
            ``(T_k, d)`` demonstrations of possibly different lengths.
        dt : float or sequence of float
            Sampling period (seconds), common or one per demonstration.

        Returns
        -------
        DMP
            ``self``.

        Notes
        -----
        Each demonstration ``k`` uses its own ``tau_k = (T_k - 1) dt_k``, start ``y0_k``
        and goal ``g_k`` (its first and last samples) to compute its target forcing term
        ``f = tau^2 ydd - alpha_z (beta_z (g - y) - tau yd)`` (velocities and accelerations
        by ``np.gradient``); the targets, divided by the span ``s_k`` in scaled
        dimensions, are stacked and one set of weights is fitted by ridge regression.
        """
        demos = self._as_demos(trajectories)
        dts = self._as_dts(dt, len(demos))
        # errstate: see _fit_derived (an overflow is reported there, naming the demo)
        with np.errstate(over="ignore", invalid="ignore", divide="ignore"):
            derived = [self._derivatives(y, s) for y, s in zip(demos, dts, strict=True)]
        if self.n_basis == "auto":
            return self._fit_auto(demos, dts, derived)
        return self._fit_derived(demos, dts, derived)

    def _fit_derived(
        self,
        demos: list[NDArray[np.float64]],
        dts: list[float],
        derived: list[tuple[NDArray[np.float64], NDArray[np.float64], NDArray[np.float64], float]],
    ) -> DMP:
        """:meth:`fit` on the demonstrations' derivatives (:meth:`_derivatives`), which do
        not depend on the basis: ``n_basis="auto"`` computes them once for every count."""
        d = demos[0].shape[1]

        starts = np.array([y[0] for y in demos])
        goals = np.array([y[-1] for y in demos])
        spans = goals - starts
        ranges = np.array([np.ptp(y, axis=0) for y in demos])
        if self.scaling == "span":
            # Scaled only where every demonstration has a clear net displacement.
            scaled = np.all(
                (np.abs(spans) >= self.span_tol * ranges) & (np.abs(spans) > 1e-12), axis=0
            )
        else:
            scaled = np.zeros(d, dtype=bool)

        phases, targets = [], []
        # errstate: an overflow (a period of 1e298 s, values of 1e300) becomes inf, which
        # is reported below naming the demonstration, instead of a RuntimeWarning and NaN
        # weights (or an OverflowError from a Python float).
        with np.errstate(over="ignore", invalid="ignore", divide="ignore"):
            for k, (y_k, step_k, g, s) in enumerate(zip(demos, dts, goals, spans, strict=True)):
                tau = (len(y_k) - 1) * step_k
                y, yd, ydd, step = derived[k]
                f = tau * tau * ydd - self.alpha_z * (self.beta_z * (g - y) - tau * yd)
                f = np.where(scaled, f / np.where(scaled, s, 1.0), f)
                if not np.all(np.isfinite(f)):
                    name = "trajectories" if len(demos) == 1 else f"trajectories[{k}]"
                    raise DataError(
                        f"{name}: the DMP's target forcing term is not finite (dt = {step:g} s, "
                        f"duration {tau:g} s, values up to {float(np.abs(y).max()):g}): give "
                        "times in seconds and values in radians or metres"
                    )
                phases.append(np.exp(-self.alpha_x * np.arange(len(y)) * step / tau))
                targets.append(f)
            x_all = np.concatenate(phases)
            b = np.concatenate(targets)

            # Ridge regression by the normal equations. The Gram matrix is only n_basis x
            # n_basis and the ridge keeps it well conditioned; an SVD/QR-based lstsq of the
            # tall (sum T_k x n_basis) matrix was measured 1000x slower with the OpenBLAS
            # builds we run on (0.3 s a fit). The features are built in row chunks (one
            # chunk, hence the same numbers, for any usual size) to bound the memory.
            gram = np.zeros((self.n_basis, self.n_basis))
            rhs = np.zeros((self.n_basis, d))
            rows = self._chunk_rows()
            for i in range(0, x_all.size, rows):
                a = self._features(x_all[i : i + rows])
                gram += a.T @ a
                rhs += a.T @ b[i : i + rows]
            gram_scale = float(np.mean(np.diag(gram)))
            lam = self.regularization * max(gram_scale, 1e-300)
            gram[np.diag_indices_from(gram)] += lam
            try:
                w = np.linalg.solve(gram, rhs)
            except np.linalg.LinAlgError:
                # exactly singular: only with regularization=0 and fewer samples than basis
                # functions; the minimum-norm solution is the natural answer
                w = np.linalg.lstsq(gram, rhs, rcond=None)[0]
        if not np.all(np.isfinite(w)):
            raise DataError(
                "the DMP's fitted weights are not finite (the demonstrations' timing or "
                f"values are out of range: dt = {min(dts):g} s to {max(dts):g} s); give times "
                "in seconds and values in radians or metres"
            )

        self.weights_ = w
        self.scaled_ = scaled
        self.start_ = starts.mean(axis=0)
        self.goal_ = goals.mean(axis=0)
        self.duration_ = float(np.mean([(len(y) - 1) * s for y, s in zip(demos, dts, strict=True)]))
        self.dt_ = float(dts[0])
        self.n_demos_ = len(demos)
        self.start_velocity_ = np.mean([yd[0] for _, yd, _, _ in derived], axis=0)
        return self

    def reproduction_error(
        self, trajectories: ArrayLike | Sequence[ArrayLike], dt: float | Sequence[float]
    ) -> NDArray[np.float64]:
        """Largest deviation (per demonstration) of the rollout from each demonstration.

        Each demonstration is rolled out from its own start, to its own goal, over its own
        duration, starting with its own first velocity (the spline's or the gradient's,
        as the fit saw it), and compared at its samples (max over samples and dimensions).
        """
        self._check_fitted()
        demos = self._as_demos(trajectories)
        dts = self._as_dts(dt, len(demos))
        v0s = [self._derivatives(y, s)[1][0] for y, s in zip(demos, dts, strict=True)]
        return self._reproduction_error(demos, dts, v0s)

    def _reproduction_error(
        self,
        demos: list[NDArray[np.float64]],
        dts: list[float],
        v0s: list[NDArray[np.float64]],
    ) -> NDArray[np.float64]:
        out = np.empty(len(demos))
        for k, (y, step, v0) in enumerate(zip(demos, dts, v0s, strict=True)):
            tau = (len(y) - 1) * step
            r = self.rollout(start=y[0], goal=y[-1], duration=tau, dt=step, start_velocity=v0)
            n = min(len(y), len(r.y))
            out[k] = float(np.max(np.abs(r.y[:n] - y[:n])))
        return out

    def _fit_auto(
        self,
        demos: list[NDArray[np.float64]],
        dts: list[float],
        derived: list[tuple[NDArray[np.float64], NDArray[np.float64], NDArray[np.float64], float]],
    ) -> DMP:
        """``n_basis="auto"``: the smallest tried count reproducing to ``auto_tol``."""
        v0s = [yd[0] for _, yd, _, _ in derived]
        rows = sum((len(y) - 1) * (self.oversample if self.derivatives == "spline" else 1) + 1
                   for y in demos)  # fmt: skip
        # more basis functions than half the fit's rows only over-fit between samples
        counts = [n for n in AUTO_N_BASIS if n <= max(rows // 2, AUTO_N_BASIS[0])]
        report: list[tuple[int, float]] = []
        best: tuple[float, DMP] | None = None
        for n in counts:
            trial = DMP(**(self._params() | {"n_basis": n}))._fit_derived(demos, dts, derived)
            err = float(trial._reproduction_error(demos, dts, v0s).max())
            report.append((n, err))
            if best is None or err < best[0]:
                best = (err, trial)
            if err <= self.auto_tol:
                break
            # two counts in a row no better than the best: more will not help
            if len(report) >= 3 and min(e for _, e in report[-2:]) > best[0]:
                break
        assert best is not None
        # the chosen trial is this DMP with its count: its parameters, basis and fitted state
        vars(self).update(vars(best[1]))
        self.n_basis_report_ = report
        return self

    def _params(self) -> dict[str, Any]:
        """The constructor's parameters (as :meth:`to_dict` writes them)."""
        return {key: getattr(self, key) for key in PARAMS}

    def _derivatives(
        self, y: NDArray[np.float64], step: float
    ) -> tuple[NDArray[np.float64], NDArray[np.float64], NDArray[np.float64], float]:
        """Positions, velocities and accelerations on the fit's grid, and its period."""
        if self.derivatives == "gradient" or len(y) < 6:
            # (a quintic spline needs 6 samples; shorter demonstrations keep the gradient)
            yd = np.gradient(y, step, axis=0)
            return y, yd, np.gradient(yd, step, axis=0), step
        from scipy.interpolate import make_interp_spline

        t = np.arange(len(y)) * step
        spline = make_interp_spline(t, y, k=5)
        fine = np.linspace(0.0, t[-1], (len(y) - 1) * self.oversample + 1)
        return spline(fine), spline(fine, 1), spline(fine, 2), step / self.oversample

    @staticmethod
    def _as_demos(trajectories: ArrayLike | Sequence[ArrayLike]) -> list[NDArray[np.float64]]:
        """Validate one ``(T, d)`` trajectory or a list of them; always return a list."""
        # A list/tuple whose items are arrays (or nested lists) is several demonstrations;
        # an array, or a list of numbers / of rows, is one.
        if isinstance(trajectories, np.ndarray):
            raw = list(trajectories) if trajectories.ndim == 3 else [trajectories]
        elif isinstance(trajectories, list | tuple):
            if len(trajectories) == 0:
                raise DataError("trajectories must hold at least one demonstration, got none")
            first = trajectories[0]
            several = isinstance(first, np.ndarray) or (
                isinstance(first, list | tuple)
                and len(first) > 0
                and isinstance(first[0], list | tuple | np.ndarray)
            )
            raw = list(trajectories) if several else [trajectories]
        else:
            raise DataError(
                "trajectories must be a (T, d) array or a list of them, "
                f"got {type(trajectories).__name__}"
            )
        demos = []
        for k, y in enumerate(raw):
            name = "trajectories" if len(raw) == 1 else f"trajectories[{k}]"
            arr = as_float_array(y, name, min_rows=2)
            if arr.ndim == 1:
                arr = arr[:, None]
            arr = as_float_array(arr, name, ndim=2, min_rows=2)
            if arr.shape[1] == 0:
                raise DataError(f"{name} must have at least one dimension, got shape {arr.shape}")
            if demos and arr.shape[1] != demos[0].shape[1]:
                raise DataError(
                    f"{name} has {arr.shape[1]} dimensions but trajectories[0] has "
                    f"{demos[0].shape[1]}: all demonstrations must have the same dimensions"
                )
            demos.append(arr)
        return demos

    @staticmethod
    def _as_dts(dt: float | Sequence[float], n: int) -> list[float]:
        if not isinstance(dt, str) and isinstance(dt, Sequence | np.ndarray):
            if np.asarray(dt).dtype == bool or any(isinstance(v, bool | np.bool_) for v in dt):
                raise DataError(f"dt must be a number or a list of numbers (s), got {dt!r}")
            try:
                dts = list(np.asarray(dt, dtype=float).ravel())
            except (TypeError, ValueError):
                raise DataError(f"dt must be a number or a list of numbers, got {dt!r}") from None
            if len(dts) != n:
                raise DataError(
                    f"dt must be one number or {n} (one per demonstration), got {len(dts)}"
                )
        else:
            dts = [dt] * n
        for k, step in enumerate(dts):
            name = "dt" if n == 1 else f"dt[{k}]"
            check_positive(step, name)
            if step < MIN_DT:
                raise DataError(
                    f"{name} = {step:g} s is below {MIN_DT:g} s: the sampling period must be "
                    "in seconds"
                )
        return [float(s) for s in dts]

    # ---------------------------------------------------------------- rollout
    def forcing(
        self, x: ArrayLike, start: ArrayLike | None = None, goal: ArrayLike | None = None
    ) -> NDArray[np.float64]:
        """Forcing term ``f(x)`` (Eq. 16, including the span scaling), ``(T, d)``.

        Parameters
        ----------
        x : array_like
            ``(T,)`` phase values.
        start, goal : array_like, optional
            ``(d,)``; default the fitted mean start and goal.
        """
        self._check_fitted()
        x = as_float_array(x, "x").reshape(-1)
        y0 = (
            self.start_
            if start is None
            else as_float_array(start, "start", ndim=1, n_cols=self.n_dims)
        )
        g = self.goal_ if goal is None else as_float_array(goal, "goal", ndim=1, n_cols=self.n_dims)
        return self._forcing_at(x, self._scale(y0, g))

    def _scale(self, y0: NDArray[np.float64], g: NDArray[np.float64]) -> NDArray[np.float64]:
        return np.where(self.scaled_, g - y0, 1.0)

    def rollout(
        self,
        start: ArrayLike | None = None,
        goal: ArrayLike | None = None,
        duration: float | None = None,
        dt: float | None = None,
        *,
        start_velocity: ArrayLike | None = None,
        max_substep: float | None = None,
        phase_modulation: Callable[[float, NDArray[np.float64]], float] | None = None,
    ) -> DMPRollout:
        """Integrate the DMP from ``start`` towards ``goal`` in ``duration`` seconds.

        Parameters
        ----------
        start, goal : array_like, optional
            ``(d,)`` new start and goal; default the fitted means.
        duration : float, optional
            New time constant ``tau`` (seconds); default the mean demonstration duration.
        dt : float, optional
            Output sampling period; default the demonstrations' ``dt``.
        start_velocity : array_like, optional
            ``(d,)`` initial velocity ``dy/dt``; default 0 (a DMP normally starts at rest;
            pass the demonstration's first velocity to reproduce a moving start).
        max_substep : float, optional
            Largest internal RK4 step; default ``duration / 1000``. Output samples are
            taken every ``dt``, the integration uses ``ceil(dt / max_substep)`` substeps.
        phase_modulation : callable, optional
            ``phase_modulation(t, y) -> factor >= 0`` multiplying the phase velocity
            (Eq. 15), held constant over one output step. A factor 0 stops the phase
            ("phase stopping", e.g. ``1 / (1 + k * |y_actual - y|^2)``).

        Returns
        -------
        DMPRollout
            ``t`` (T,), ``y``, ``yd``, ``ydd`` (T, d) and phase ``x`` (T,), with
            ``T = round(duration / dt) + 1``; iterating it gives ``(t, y)``.
        """
        self._check_fitted()
        d = self.n_dims
        # bounded before any (duration / dt)-sized array is allocated
        y0, g, tau, step, n_out = rollout_arguments(self, start, goal, duration, dt)
        h_max = (
            tau / 1000.0
            if max_substep is None
            else float(check_positive(max_substep, "max_substep"))
        )
        ratio = step / h_max
        check_size(
            (n_out - 1) * max(ratio, 1.0),
            "the integration steps duration / max_substep",
            maximum=MAX_ROLLOUT_SAMPLES,
            unit="steps",
        )
        n_sub = max(1, math.ceil(ratio - 1e-9))
        h = step / n_sub
        if phase_modulation is not None and not callable(phase_modulation):
            raise ConfigError(
                "phase_modulation must be a function (t, y) -> factor, got "
                f"{type(phase_modulation).__name__}"
            )
        z0 = (
            np.zeros(d)
            if start_velocity is None
            else tau * as_float_array(start_velocity, "start_velocity", ndim=1, n_cols=d)
        )
        # errstate: a divergence (weights or goals far out of range) is reported once, as
        # a DataError below, not as RuntimeWarnings and NaN samples
        with np.errstate(over="ignore", invalid="ignore", divide="ignore"):
            res = self._integrate(y0.astype(float), z0, g, tau, step, h, n_sub, n_out,
                                  phase_modulation)  # fmt: skip
        bad = ~(
            np.isfinite(res.y).all(axis=1)
            & np.isfinite(res.yd).all(axis=1)
            & np.isfinite(res.ydd).all(axis=1)
            & np.isfinite(res.x)
        )
        if bad.any():
            k = int(np.argmax(bad))
            raise DataError(
                f"the DMP rollout is not finite (NaN/inf from t = {k * step:g} s): its weights, "
                "start, goal or start_velocity are out of range"
            )
        return res

    def _integrate(
        self,
        y0: NDArray[np.float64],
        z0: NDArray[np.float64],
        g: NDArray[np.float64],
        tau: float,
        step: float,
        h: float,
        n_sub: int,
        n_out: int,
        phase_modulation: Callable[[float, NDArray[np.float64]], float] | None,
    ) -> DMPRollout:
        """The RK4 integration of :meth:`rollout` on checked arguments."""
        d = y0.shape[0]
        scale = self._scale(y0, g)
        w = self.weights_
        az, bz, ax = self.alpha_z, self.beta_z, self.alpha_x
        # tau * tau, not tau**2: a Python float's ** raises OverflowError where * gives inf
        tau2 = tau * tau

        if phase_modulation is None:
            xs, ys, zs = self._rk4_linear(y0, z0, g, scale, tau, h, n_sub, n_out)
        else:

            def deriv(
                x: float, y: NDArray, z: NDArray, rate: float
            ) -> tuple[float, NDArray, NDArray]:
                f = (self._features(np.array([x])) @ w)[0] * scale
                return -ax * x * rate / tau, z / tau, (az * (bz * (g - y) - z) + f) / tau

            ys = np.empty((n_out, d))
            zs = np.empty((n_out, d))
            xs = np.empty(n_out)
            x, y, z = 1.0, y0.copy(), z0
            for k in range(n_out):
                xs[k], ys[k], zs[k] = x, y, z
                if k == n_out - 1:
                    break
                value = phase_modulation(k * step, y.copy())
                try:
                    rate = float(value)
                except (TypeError, ValueError):
                    rate = math.nan
                if not math.isfinite(rate) or rate < 0:
                    raise ConfigError(
                        f"phase_modulation must return a finite factor >= 0, got {shown(value)}"
                    )
                for _ in range(n_sub):  # classic RK4 on (x, y, z)
                    k1 = deriv(x, y, z, rate)
                    k2 = deriv(x + h / 2 * k1[0], y + h / 2 * k1[1], z + h / 2 * k1[2], rate)
                    k3 = deriv(x + h / 2 * k2[0], y + h / 2 * k2[1], z + h / 2 * k2[2], rate)
                    k4 = deriv(x + h * k3[0], y + h * k3[1], z + h * k3[2], rate)
                    x = x + h / 6 * (k1[0] + 2 * k2[0] + 2 * k3[0] + k4[0])
                    y = y + h / 6 * (k1[1] + 2 * k2[1] + 2 * k3[1] + k4[1])
                    z = z + h / 6 * (k1[2] + 2 * k2[2] + 2 * k3[2] + k4[2])

        yd = zs / tau
        f = self._forcing_at(xs, scale)
        ydd = (az * (bz * (g - ys) - zs) + f) / tau2
        return DMPRollout(t=np.arange(n_out) * step, y=ys, yd=yd, ydd=ydd, x=xs)

    def _rk4_linear(
        self,
        y0: NDArray[np.float64],
        z0: NDArray[np.float64],
        g: NDArray[np.float64],
        scale: NDArray[np.float64],
        tau: float,
        h: float,
        n_sub: int,
        n_out: int,
    ) -> tuple[NDArray[np.float64], NDArray[np.float64], NDArray[np.float64]]:
        """The classic RK4 of :meth:`rollout` without phase modulation, vectorised.

        Without modulation the phase does not depend on ``(y, z)``, so the phase at
        every RK4 stage, hence the forcing term, is known in advance (one batched
        feature evaluation instead of four per substep); and the transformation system
        is linear, ``s' = A s + u(t)`` with the same 2 x 2 ``A`` in every dimension, so
        one RK4 step is ``s+ = P s + c`` with ``P = I + H + H^2/2 + H^3/6 + H^4/24``
        (``H = h A``) and ``c`` from the stage inputs. The same numbers as the stepwise
        loop (to round-off, 1e-15 relative), 10-20x faster. The stage inputs are built
        in chunks of steps, so the memory stays bounded for a million-sample rollout.
        """
        az, bz, ax = self.alpha_z, self.beta_z, self.alpha_x
        n_steps = (n_out - 1) * n_sub
        # Phase stages, by the same RK4 (x' = -ax x / tau).
        c = -ax / tau
        x_st = np.empty((n_steps, 4))
        x_after = np.empty(n_steps)
        x = 1.0
        for i in range(n_steps):
            k1 = c * x
            x2 = x + h / 2 * k1
            k2 = c * x2
            x3 = x + h / 2 * k2
            k3 = c * x3
            x4 = x + h * k3
            x_st[i] = (x, x2, x3, x4)
            x = x + h / 6 * (k1 + 2 * k2 + 2 * k3 + c * x4)
            x_after[i] = x
        xs = np.ones(n_out)
        xs[1:] = x_after[n_sub - 1 :: n_sub]
        d = y0.shape[0]
        a = np.array([[0.0, 1.0 / tau], [-az * bz / tau, -az / tau]])
        hm = h * a
        hm2 = hm @ hm
        prop = np.eye(2) + hm + hm2 / 2 + hm2 @ hm / 6 + hm2 @ hm2 / 24
        states = np.empty((n_out, 2, d))
        st = np.stack([y0, z0])
        states[0] = st
        # Steps per chunk: the features are (4 rows, n_basis) and the inputs (4, 2, d)
        # per step.
        rows = max(1, self._chunk_rows(2 * d) // 4)
        for s0 in range(0, n_steps, rows):
            s1 = min(n_steps, s0 + rows)
            m = s1 - s0
            # Stage inputs u = (0, (az bz g + f) / tau), (m, 4, 2, d).
            f = self._forcing_at(x_st[s0:s1].reshape(-1), scale).reshape(m, 4, d)
            u = np.zeros((m, 4, 2, d))
            u[:, :, 1] = (az * bz * g + f) / tau
            c1 = u[:, 0]
            c2 = h / 2 * np.einsum("ij,sjd->sid", a, c1) + u[:, 1]
            c3 = h / 2 * np.einsum("ij,sjd->sid", a, c2) + u[:, 2]
            c4 = h * np.einsum("ij,sjd->sid", a, c3) + u[:, 3]
            cst = h / 6 * (c1 + 2 * c2 + 2 * c3 + c4)
            for i in range(s0, s1):
                st = prop @ st + cst[i - s0]
                if (i + 1) % n_sub == 0:
                    states[(i + 1) // n_sub] = st
        return xs, states[:, 0], states[:, 1]

    # ------------------------------------------------------------ persistence
    def to_dict(self) -> dict[str, Any]:
        """JSON-serialisable description (parameters and, when fitted, the learned state)."""
        out: dict[str, Any] = {
            "format": _FORMAT,
            "version": _FORMAT_VERSION,
            "params": self._params(),
        }
        if self.is_fitted:
            out["fitted"] = {
                "weights": self.weights_.tolist(),
                "scaled": [bool(v) for v in self.scaled_],
                "start": self.start_.tolist(),
                "goal": self.goal_.tolist(),
                "duration": self.duration_,
                "dt": self.dt_,
                "n_demos": self.n_demos_,
                "start_velocity": self.start_velocity_.tolist(),
            }
        return out

    @classmethod
    def from_dict(cls, data: dict[str, Any], where: str = "") -> DMP:
        """Rebuild a DMP written by :meth:`to_dict` (exact round trip).

        Parameters
        ----------
        data : dict
            The document (parsed JSON).
        where : str
            What it is called in messages (a file name); prefixes them.

        Raises
        ------
        FileFormatError
            One line naming the entry for anything :meth:`to_dict` would not have written:
            another format or version, an unknown parameter, ``n_basis`` above
            :data:`~lpalfd.io.limits.MAX_N_BASIS`, weights of the wrong shape, NaN/inf.
        """
        try:
            return cls._from_dict(data)
        except LpalfdError as exc:
            msg = " ".join(str(exc).split())
            raise FileFormatError(f"{where}: {msg}" if where else msg) from None

    @classmethod
    def _from_dict(cls, data: Any) -> DMP:
        from lpalfd.io.values import get_float, get_int

        if not isinstance(data, dict) or data.get("format") != _FORMAT:
            raise FileFormatError(f"not a serialised DMP (expected format {_FORMAT!r})")
        version = data.get("version")
        if isinstance(version, bool) or version != _FORMAT_VERSION:
            raise FileFormatError(f"unsupported DMP format version {version!r}")
        raw = data.get("params")
        if not isinstance(raw, dict):
            raise FileFormatError(f"the DMP 'params' must be an object, got {raw!r:.60}")
        unknown = sorted(set(raw) - set(PARAMS))
        if unknown:
            raise FileFormatError(
                f"unknown DMP parameter(s) {unknown} in 'params' (known: {list(PARAMS)})"
            )
        if "n_basis" in raw and raw["n_basis"] != "auto":  # bounded before the basis is made
            get_int(raw, "n_basis", "DMP params", minimum=1, maximum=MAX_N_BASIS)
        if "oversample" in raw:
            get_int(raw, "oversample", "DMP params", minimum=1, maximum=MAX_OVERSAMPLE)
        # A file without "scaling" predates the option: it had the span scaling.
        dmp = cls(**({"scaling": "span"} | raw))
        fitted = data.get("fitted")
        if fitted is None:
            return dmp
        where = "DMP fitted"
        if not isinstance(fitted, dict):
            raise FileFormatError(f"the DMP 'fitted' state must be an object, got {fitted!r:.60}")
        missing = [k for k in _FITTED if k not in fitted]
        if missing:
            raise FileFormatError(f"the DMP 'fitted' state is missing the entries {missing}")
        w = as_float_array(fitted["weights"], f"{where} weights", ndim=2)
        if w.shape[0] != dmp.n_basis or w.shape[1] == 0:
            raise FileFormatError(
                f"{where} weights have shape {w.shape}, expected ({dmp.n_basis}, d >= 1) "
                f"(n_basis = {dmp.n_basis})"
            )
        d = w.shape[1]
        scaled = fitted["scaled"]
        if (
            not isinstance(scaled, list)
            or len(scaled) != d
            or not all(isinstance(v, bool) for v in scaled)
        ):
            raise FileFormatError(f"{where} scaled must be a list of {d} true/false values")
        dmp.weights_ = w
        dmp.scaled_ = np.array(scaled, dtype=bool)
        dmp.start_ = as_float_array(fitted["start"], f"{where} start", ndim=1, n_cols=d)
        dmp.goal_ = as_float_array(fitted["goal"], f"{where} goal", ndim=1, n_cols=d)
        dmp.duration_ = get_float(fitted, "duration", where, minimum=0.0, min_inclusive=False)
        dmp.dt_ = get_float(fitted, "dt", where, minimum=0.0, min_inclusive=False)
        dmp.n_demos_ = get_int(fitted, "n_demos", where, minimum=1)
        # written since lpalfd 0.3; older files: a start at rest
        sv = fitted.get("start_velocity")
        dmp.start_velocity_ = (
            np.zeros(d)
            if sv is None
            else as_float_array(sv, f"{where} start_velocity", ndim=1, n_cols=d)
        )
        return dmp

    def save(self, path: str | PathLike[str]) -> None:
        """Write :meth:`to_dict` as strict JSON to ``path``, atomically (a failure or a
        kill never leaves a half-written file; NaN/inf are refused, naming the entry)."""
        from lpalfd.io.jsonsafe import write_json

        write_json(path, self.to_dict())

    @classmethod
    def load(cls, path: str | PathLike[str]) -> DMP:
        """Read a DMP saved by :meth:`save`.

        The JSON is read strictly (:func:`lpalfd.io.jsonsafe.read_json`: no NaN/Infinity,
        no duplicated keys, bounded size and depth) and checked by :meth:`from_dict`.

        Raises
        ------
        FileNotFoundError
            If there is no file at ``path``.
        FileFormatError
            One line naming the file and the entry.
        """
        from lpalfd.io.jsonsafe import read_json

        shown = f"DMP file {str(path)!r}"
        data = read_json(path, "DMP file")
        return cls.from_dict(data, shown)

    def __repr__(self) -> str:
        state = f", fitted on {self.n_demos_} demo(s), d={self.n_dims}" if self.is_fitted else ""
        return (
            f"DMP(n_basis={self.n_basis}, alpha_z={self.alpha_z}, beta_z={self.beta_z}, "
            f"alpha_x={self.alpha_x}, scaling={self.scaling!r}{state})"
        )
