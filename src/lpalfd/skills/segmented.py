"""A long movement as several DMPs in a row, joined at velocity minima.

One DMP of Eqs. (13)-(17) scales its whole transformation system with the duration
``tau``: the spring-damper's time constant is ``tau / alpha_z`` (0.9 s for a 21.8 s
clip with ``alpha_z = 25``), so whatever the forcing term does not fit is integrated
into a drift that the attractor corrects only over about a second, and the basis that
would fit a fast 20 s motion (800-1600 functions) makes the regression ill-conditioned.
Measured on a real 21.8 s tennis clip transferred to a simulated Panda (1092 samples at
50 Hz, issue 23): one DMP of 800 basis functions left the transferred path by 2.13 mm
on average (1.32 mm away from the clip's one IK-branch jump, 7.2 mm at worst there);
1600 diverged (290 mm); segments of 0.5-4 s (25-100 basis functions each, chosen per
segment by ``n_basis="auto"``) by 0.08-0.24 mm (:data:`SEGMENT_CHOICES`).

:class:`SegmentedDMP` cuts the demonstrations into segments of about
:data:`SEGMENT_S` seconds at the samples where the joints move slowest (a velocity
minimum near each nominal cut: the segments join where the motion is slow), fits one
:class:`~lpalfd.skills.dmp.DMP` per segment, and rolls them out one after the other,
each from the previous one's end (position and velocity), so the joined trajectory is
continuous in position and velocity. A new start or goal is spread over the joints'
waypoints linearly in time; a new duration scales every segment alike.

Not in the paper, which encodes each (3 s) letter by one DMP: :func:`fit_long` keeps
one DMP whenever it reproduces the demonstrations to its tolerance (every letter) and
segments only a movement that one DMP cannot reproduce (README "Where we deviate").
"""

from __future__ import annotations

from collections.abc import Sequence
from typing import Any

import numpy as np
from numpy.typing import ArrayLike, NDArray

from lpalfd._checks import as_float_array, check_positive
from lpalfd.exceptions import FileFormatError, LpalfdError
from lpalfd.skills.dmp import DMP, DMPRollout, NotFittedError, rollout_arguments

__all__ = [
    "SEGMENT_CHOICES",
    "SEGMENT_S",
    "SegmentedDMP",
    "fit_long",
    "rollout_deviation",
    "segment_cuts",
]

_FORMAT = "lpalfd.SegmentedDMP"
_FORMAT_VERSION = 1
#: Nominal segment duration (s) of a :class:`SegmentedDMP` made directly;
#: :func:`fit_long` measures each of :data:`SEGMENT_CHOICES` instead.
SEGMENT_S = 1.0
#: Shortest segment (samples): a DMP needs a few samples to fit its derivatives.
MIN_SEGMENT_SAMPLES = 8

FloatArray = NDArray[np.float64]


def segment_cuts(y: ArrayLike, dt: float, segment_s: float = SEGMENT_S) -> list[int]:
    """Sample indices ``[0, c_1, ..., T - 1]`` cutting ``y`` (T, d) into segments of about
    ``segment_s`` seconds, each inner cut at the slowest sample (smallest joint speed,
    the largest of the joints') within a quarter segment of its nominal place."""
    ya = as_float_array(y, "y", ndim=2, min_rows=2)
    check_positive(dt, "dt")
    check_positive(segment_s, "segment_s")
    n = ya.shape[0]
    length = max(round(segment_s / dt), MIN_SEGMENT_SAMPLES)
    k = max(1, round((n - 1) / length))
    if k == 1:
        return [0, n - 1]
    speed = np.abs(np.gradient(ya, axis=0)).max(axis=1)
    cuts = [0]
    half = length // 4
    for i in range(1, k):
        nominal = round(i * (n - 1) / k)
        lo = max(cuts[-1] + MIN_SEGMENT_SAMPLES, nominal - half)
        hi = min(n - 1 - MIN_SEGMENT_SAMPLES, nominal + half)
        if hi < lo:
            continue
        cuts.append(lo + int(np.argmin(speed[lo : hi + 1])))
    cuts.append(n - 1)
    return cuts


class SegmentedDMP:
    """Several DMPs in a row (see the module docstring); the interface of
    :class:`~lpalfd.skills.dmp.DMP` that a skill uses (``fit``, ``rollout``,
    ``to_dict``/``from_dict``, ``start_``, ``goal_``, ``duration_``, ``dt_``,
    ``start_velocity_``, ``n_dims``, ``n_basis``).

    Parameters
    ----------
    segment_s : float
        Nominal segment duration (s), :data:`SEGMENT_S`.
    **dmp_params
        Parameters of every segment's :class:`DMP` (``n_basis="auto"`` chooses per
        segment).
    """

    def __init__(self, segment_s: float = SEGMENT_S, **dmp_params: Any) -> None:
        self.segment_s = float(check_positive(segment_s, "segment_s"))
        DMP(**dmp_params)  # the parameters checked as a DMP's
        self.dmp_params = dict(dmp_params)
        self.segments: list[DMP] = []

    # ------------------------------------------------------------------ fit
    @property
    def is_fitted(self) -> bool:
        """Whether :meth:`fit` (or :meth:`from_dict`) has set the segments."""
        return bool(self.segments)

    @property
    def n_dims(self) -> int:
        """Number of dimensions of the fitted movement."""
        return self.segments[0].n_dims

    @property
    def n_segments(self) -> int:
        """Number of DMPs joined."""
        return len(self.segments)

    @property
    def n_basis(self) -> int:
        """The largest basis count of the segments."""
        return max(int(s.n_basis) for s in self.segments)

    @property
    def fractions(self) -> FloatArray:
        """``(K + 1,)`` the joins as fractions of the duration (0 ... 1)."""
        d = np.array([s.duration_ for s in self.segments])
        return np.concatenate([[0.0], np.cumsum(d) / d.sum()])

    def fit(
        self, trajectories: ArrayLike | Sequence[ArrayLike], dt: float | Sequence[float]
    ) -> SegmentedDMP:
        """Cut the demonstrations at the first one's slow samples (the others at the same
        fractions of their duration) and fit one DMP per segment."""
        demos = DMP._as_demos(trajectories)
        dts = DMP._as_dts(dt, len(demos))
        cuts0 = segment_cuts(demos[0], dts[0], self.segment_s)
        frac = np.asarray(cuts0, float) / (demos[0].shape[0] - 1)
        per_demo = [np.round(frac * (y.shape[0] - 1)).astype(int) for y in demos]
        segments = []
        for i in range(len(cuts0) - 1):
            pieces = [y[c[i] : c[i + 1] + 1] for y, c in zip(demos, per_demo, strict=True)]
            segments.append(DMP(**self.dmp_params).fit(pieces, dts))
        self.segments = segments
        self.dt_ = float(dts[0])
        self.n_demos_ = len(demos)
        return self

    # ---------------------------------------------------------- rollout defaults
    @property
    def start_(self) -> FloatArray:
        return self.segments[0].start_

    @property
    def goal_(self) -> FloatArray:
        return self.segments[-1].goal_

    @property
    def duration_(self) -> float:
        return float(sum(s.duration_ for s in self.segments))

    @property
    def start_velocity_(self) -> FloatArray:
        return self.segments[0].start_velocity_

    # -------------------------------------------------------------- rollout
    def rollout(
        self,
        start: ArrayLike | None = None,
        goal: ArrayLike | None = None,
        duration: float | None = None,
        dt: float | None = None,
        *,
        start_velocity: ArrayLike | None = None,
        max_substep: float | None = None,
    ) -> DMPRollout:
        """Roll the segments out one after the other, as :meth:`DMP.rollout`.

        Segment ``i`` starts where segment ``i - 1`` ended, with its velocity; it goes to
        its fitted goal moved by the new start's and goal's offsets, blended linearly over
        the movement's time (the start's offset at the start, the goal's at the end).
        ``duration`` scales every segment; ``max_substep`` defaults to each segment's
        duration / 1000 or a quarter of its sampling period, whichever is longer. The
        phase ``x`` of the result is each segment's own.
        """
        if not self.is_fitted:
            raise NotFittedError("this SegmentedDMP is not fitted yet: call fit first")
        d = self.n_dims
        y0, g, tau, step, n_out = rollout_arguments(self, start, goal, duration, dt)
        scale = tau / self.duration_
        frac = self.fractions
        d_start, d_goal = y0 - self.start_, g - self.goal_
        v = (
            None
            if start_velocity is None
            else as_float_array(start_velocity, "start_velocity", ndim=1, n_cols=d)
        )
        # each segment on its own sample grid (its demonstration's, scaled), then joined
        ts, ys, yds, ydds, xs = [], [], [], [], []
        y_at, t_at = y0.astype(float), 0.0
        for i, seg in enumerate(self.segments):
            goal_i = seg.goal_ + (1 - frac[i + 1]) * d_start + frac[i + 1] * d_goal
            if i == len(self.segments) - 1:
                goal_i = g
            tau_i = seg.duration_ * scale
            m = max(1, round(seg.duration_ / seg.dt_))
            # a DMP's default substep is duration / 1000: 40 per sample in a 0.5 s segment.
            # Four per sample reproduce as well (measured on the 21.8 s tennis clip: the
            # same deviation to 3e-5 rad; one per sample missed by 0.14 rad) at 1/10 the cost
            h = max(tau_i / 1000.0, tau_i / m / 4.0) if max_substep is None else max_substep
            r = seg.rollout(start=y_at, goal=goal_i, duration=tau_i, dt=tau_i / m,
                            start_velocity=v, max_substep=h)  # fmt: skip
            keep = slice(0 if i == 0 else 1, None)  # the join is the previous one's last
            ts.append(r.t[keep] + t_at)
            ys.append(r.y[keep])
            yds.append(r.yd[keep])
            ydds.append(r.ydd[keep])
            xs.append(r.x[keep])
            # the next segment starts where this one ended, with the velocity it was fitted
            # with (the demonstration's at the cut): carrying this rollout's end velocity
            # over was measured worse (3.2 rad at worst on the tennis clip: a DMP's end
            # velocity is not fitted, its forcing term vanishes there)
            y_at, t_at = r.y[-1], t_at + float(r.t[-1])
            if i + 1 < len(self.segments):
                v = self.segments[i + 1].start_velocity_ / scale
        t_all, y_all = np.concatenate(ts), np.concatenate(ys)
        yd_all, ydd_all, x_all = np.concatenate(yds), np.concatenate(ydds), np.concatenate(xs)
        t_new = np.arange(n_out) * step
        if t_all.size == n_out and np.allclose(t_all, t_new, rtol=0, atol=1e-9 * max(tau, 1)):
            return DMPRollout(t=t_new, y=y_all, yd=yd_all, ydd=ydd_all, x=x_all)
        # another sampling period: Hermite interpolation of positions and velocities
        from scipy.interpolate import CubicHermiteSpline

        t_new = np.minimum(t_new, t_all[-1])
        spline = CubicHermiteSpline(t_all, y_all, yd_all, axis=0)
        return DMPRollout(
            t=np.arange(n_out) * step,
            y=spline(t_new),
            yd=spline(t_new, 1),
            ydd=np.column_stack([np.interp(t_new, t_all, ydd_all[:, j]) for j in range(d)]),
            x=np.interp(t_new, t_all, x_all),
        )

    def reproduction_error(
        self, trajectories: ArrayLike | Sequence[ArrayLike], dt: float | Sequence[float]
    ) -> FloatArray:
        """Largest deviation (per demonstration) of the rollout from each demonstration
        (its start, goal, duration and first velocity), as :meth:`DMP.reproduction_error`."""
        demos = DMP._as_demos(trajectories)
        dts = DMP._as_dts(dt, len(demos))
        return np.array(
            [rollout_deviation(self, [y], [step]).max() for y, step in zip(demos, dts, strict=True)]
        )

    # ---------------------------------------------------------- persistence
    def to_dict(self) -> dict[str, Any]:
        """JSON form: the segments' :meth:`DMP.to_dict`."""
        return {
            "format": _FORMAT,
            "version": _FORMAT_VERSION,
            "segment_s": self.segment_s,
            "params": dict(self.dmp_params),
            "dt": getattr(self, "dt_", None),
            "n_demos": getattr(self, "n_demos_", None),
            "segments": [s.to_dict() for s in self.segments],
        }

    @classmethod
    def from_dict(cls, data: Any, where: str = "") -> SegmentedDMP:
        """Inverse of :meth:`to_dict` (checked; one-line :class:`FileFormatError`)."""
        pre = f"{where}: " if where else ""
        if not isinstance(data, dict) or data.get("format") != _FORMAT:
            raise FileFormatError(f"{pre}not a serialised SegmentedDMP")
        if data.get("version") != _FORMAT_VERSION or isinstance(data.get("version"), bool):
            raise FileFormatError(f"{pre}unsupported SegmentedDMP version {data.get('version')!r}")
        raw = data.get("segments")
        if not isinstance(raw, list) or not raw:
            raise FileFormatError(f"{pre}'segments' must be a non-empty list of DMPs")
        try:
            out = cls(segment_s=data.get("segment_s", SEGMENT_S), **dict(data.get("params") or {}))
        except (LpalfdError, TypeError) as exc:
            raise FileFormatError(f"{pre}{' '.join(str(exc).split())}") from None
        segs = [DMP.from_dict(s, f"{pre}segment {i}") for i, s in enumerate(raw)]
        if not all(s.is_fitted for s in segs) or len({s.n_dims for s in segs}) != 1:
            raise FileFormatError(f"{pre}every segment must be a fitted DMP of the same joints")
        for i in range(1, len(segs)):
            if not np.allclose(segs[i].start_, segs[i - 1].goal_, atol=1e-9):
                raise FileFormatError(f"{pre}segment {i} does not start where segment {i - 1} ends")
        out.segments = segs
        dt = data.get("dt")
        out.dt_ = (
            float(dt)
            if isinstance(dt, int | float) and not isinstance(dt, bool) and dt > 0
            else segs[0].dt_
        )
        n_demos = data.get("n_demos")
        out.n_demos_ = (
            int(n_demos) if isinstance(n_demos, int) and n_demos > 0 else segs[0].n_demos_
        )
        return out

    def __repr__(self) -> str:
        state = f", {self.n_segments} segments, d={self.n_dims}" if self.is_fitted else ""
        return f"SegmentedDMP(segment_s={self.segment_s}{state})"


#: Segment durations :func:`fit_long` tries (s); it keeps the one that reproduces best.
#: Measured (RMS joint deviation of the rollout, task-space mean / max through the URDF,
#: issue 23's planned rows on a simulated Panda): a 21.8 s tennis clip at 50 Hz,
#: one DMP 0.0267 rad (2.13 / 191 mm), 0.5 s 0.0017 (0.09 / 2.0), 1 s 0.0052 (0.24 / 11),
#: 2 s 0.0007 (0.10 / 1.6), 4 s 0.00024 (0.08 / 0.6); a 7.4 s CMU clip at 120 Hz, one
#: DMP 0.0159 (3.2 / 17), 0.5 s 0.0025 (0.16 / 2.2), 1 s 0.0092 (0.60 / 9.3), 2 s 0.023
#: (0.92 / 21), 4 s 0.0094 (1.46 / 5.8). No one length is best: each is tried.
SEGMENT_CHOICES = (0.5, 1.0, 2.0, 4.0)


def rollout_deviation(
    model: DMP | SegmentedDMP,
    demos: Sequence[FloatArray],
    dts: Sequence[float],
) -> FloatArray:
    """Per sample of every demonstration (concatenated), the largest joint deviation of
    the model's rollout from it (its start, goal, duration and first velocity)."""
    first = model.segments[0] if isinstance(model, SegmentedDMP) else model
    out = []
    for y, step in zip(demos, dts, strict=True):
        v0 = first._derivatives(y, step)[1][0]
        r = model.rollout(start=y[0], goal=y[-1], duration=(len(y) - 1) * step, dt=step,
                          start_velocity=v0)  # fmt: skip
        n = min(len(y), len(r.y))
        out.append(np.abs(r.y[:n] - y[:n]).max(axis=1))
    return np.concatenate(out)


def fit_long(
    trajectories: ArrayLike | Sequence[ArrayLike],
    dt: float | Sequence[float],
    *,
    segment_choices: Sequence[float] = SEGMENT_CHOICES,
    **dmp_params: Any,
) -> DMP | SegmentedDMP:
    """One DMP where it reproduces the demonstrations, several joined where it cannot.

    With ``n_basis="auto"`` (the only case this decides: a fixed count is the user's or
    the paper's form, fitted as it is) one :class:`DMP` is fitted; when its best count
    still misses a demonstration by more than its ``auto_tol`` (a long or fast clip),
    :class:`SegmentedDMP` s of each of ``segment_choices`` seconds are fitted too and the
    one whose rollouts deviate least from the demonstrations (RMS over the samples of
    the largest joint deviation: the mean and the worst samples both count) is returned,
    the single DMP unless a segmented one does better. Its ``fit_report_`` lists
    ``(segment_s, rms deviation)`` (segment_s 0: the single DMP). A deviation from the
    paper (module docstring).
    """
    single = DMP(**dmp_params).fit(trajectories, dt)
    report = getattr(single, "n_basis_report_", None)
    if not report or min(e for _, e in report) <= single.auto_tol:
        return single
    demos = DMP._as_demos(trajectories)
    dts = DMP._as_dts(dt, len(demos))

    def rms(m: DMP | SegmentedDMP) -> float:
        return float(np.sqrt(np.mean(rollout_deviation(m, demos, dts) ** 2)))

    best: tuple[float, DMP | SegmentedDMP] = (rms(single), single)
    fit_report = [(0.0, best[0])]
    duration = (demos[0].shape[0] - 1) * dts[0]
    for seg_s in segment_choices:
        if duration < 2 * seg_s:
            continue
        seg = SegmentedDMP(seg_s, **dmp_params).fit(demos, dts)
        if seg.n_segments < 2:
            continue
        err = rms(seg)
        fit_report.append((float(seg_s), err))
        if err < best[0]:
            best = (err, seg)
    best[1].fit_report_ = fit_report
    return best[1]
