"""Tests for lpalfd.skills.dmp (paper Section 4.4, Eqs. 13-17)."""

from __future__ import annotations

import json
import warnings

import numpy as np
import pytest

from lpalfd import DMP
from lpalfd.exceptions import (
    ConfigError,
    DataError,
    FileFormatError,
    LpalfdError,
    ResourceLimitError,
)
from lpalfd.skills.dmp import DMPRollout, NotFittedError

DT = 0.01


def smooth_demo(T: int = 200) -> np.ndarray:
    """A 4-D curve at rest at both ends (minimum-jerk time law with bumps)."""
    s = np.linspace(0.0, 1.0, T)
    mj = 10 * s**3 - 15 * s**4 + 6 * s**5
    return np.stack(
        [
            mj,
            0.3 * mj + 0.5 * np.sin(np.pi * mj),
            -2.0 * mj + 0.3 * np.sin(2 * np.pi * mj),
            0.2 + 0.1 * np.sin(np.pi * mj) ** 2,  # starts and ends at 0.2: zero span
        ],
        axis=1,
    )


@pytest.fixture
def demo() -> np.ndarray:
    return smooth_demo()


@pytest.fixture
def fitted(demo: np.ndarray) -> DMP:
    return DMP(n_basis=50).fit(demo, DT)


@pytest.fixture
def fitted_span(demo: np.ndarray) -> DMP:
    return DMP(n_basis=50, scaling="span").fit(demo, DT)


def test_default_is_eq16_as_printed(demo: np.ndarray, fitted: DMP) -> None:
    # Eq. (16) has no (g - y0) factor: the forcing term does not depend on start or goal
    assert fitted.scaling == "none" and not fitted.scaled_.any()
    x = np.linspace(1.0, 0.01, 50)
    np.testing.assert_array_equal(
        fitted.forcing(x), fitted.forcing(x, start=np.zeros(4), goal=np.full(4, 3.0))
    )
    np.testing.assert_allclose(fitted.forcing(x), fitted._features(x) @ fitted.weights_)


def test_defaults_follow_paper() -> None:
    dmp = DMP()
    assert dmp.beta_z == pytest.approx(dmp.alpha_z / 4)
    assert np.all(np.diff(dmp.centers) < 0)  # along the decaying phase: 1 -> x(tau)
    assert dmp.centers[0] == 1.0
    assert np.all(dmp.widths > 0)


def test_reproduces_single_demo(demo: np.ndarray, fitted: DMP) -> None:
    res = fitted.rollout()
    assert isinstance(res, DMPRollout)
    assert res.y.shape == demo.shape and res.t.shape == (len(demo),)
    assert res.t[-1] == pytest.approx((len(demo) - 1) * DT)
    rel = np.abs(res.y - demo).max(axis=0) / np.ptp(demo, axis=0)
    assert np.all(rel < 1e-2), rel
    # velocities come from the integrated system and match the demonstration's
    vel = np.gradient(demo, DT, axis=0)
    assert np.abs(res.yd - vel).max() < 0.05 * np.abs(vel).max()


def test_tuple_unpacking(fitted: DMP) -> None:
    t, y = fitted.rollout()
    assert t.ndim == 1 and y.shape == (len(t), 4)


def test_zero_span_dimension_is_not_scaled(fitted_span: DMP) -> None:
    fitted = fitted_span
    assert fitted.scaled_.tolist() == [True, True, True, False]
    # moving that dimension's goal off the start must not blow up the shape
    goal = fitted.goal_.copy()
    goal[3] += 0.05
    res = fitted.rollout(goal=goal, duration=3 * fitted.duration_)
    assert np.all(np.isfinite(res.y))
    assert np.abs(res.y[:, 3]).max() < 1.0


def test_converges_to_goal(fitted: DMP) -> None:
    res = fitted.rollout(duration=4 * fitted.duration_)
    np.testing.assert_allclose(res.y[-1], fitted.goal_, atol=1e-3)
    assert np.abs(res.yd[-1]).max() < 1e-2
    assert res.x[0] == 1.0
    assert res.x[-1] == pytest.approx(np.exp(-fitted.alpha_x), rel=1e-6)  # x(tau)


def test_new_goal_start_and_duration(demo: np.ndarray, fitted: DMP) -> None:
    goal = demo[-1] + np.array([0.5, -0.3, 0.4, 0.1])
    start = demo[0] + np.array([-0.1, 0.2, 0.0, 0.0])
    res = fitted.rollout(start=start, goal=goal, duration=2 * fitted.duration_, dt=0.02)
    np.testing.assert_allclose(res.y[0], start)
    np.testing.assert_allclose(res.y[-1], goal, atol=5e-3 * np.ptp(demo, axis=0).max())
    assert len(res.t) == len(demo)  # twice as long at twice the step


def test_span_scaling_scales_the_shape(demo: np.ndarray, fitted_span: DMP) -> None:
    fitted = fitted_span
    # doubling the span of dimension 0 doubles that dimension's trajectory
    goal = fitted.goal_.copy()
    goal[0] = demo[0, 0] + 2 * (demo[-1, 0] - demo[0, 0])
    res = fitted.rollout(goal=goal)
    ref = fitted.rollout()
    np.testing.assert_allclose(res.y[:, 0] - demo[0, 0], 2 * (ref.y[:, 0] - demo[0, 0]), atol=1e-9)


def test_several_demos_of_different_lengths(demo: np.ndarray) -> None:
    rng = np.random.default_rng(0)
    demos = [smooth_demo(T) * (1 + 0.05 * rng.standard_normal()) for T in (180, 200, 220)]
    dmp = DMP(n_basis=40).fit(demos, DT)
    assert dmp.n_demos_ == 3
    assert dmp.duration_ == pytest.approx(np.mean([(len(d) - 1) * DT for d in demos]))
    np.testing.assert_allclose(dmp.start_, np.mean([d[0] for d in demos], axis=0))
    np.testing.assert_allclose(dmp.goal_, np.mean([d[-1] for d in demos], axis=0))
    res = dmp.rollout(start=demos[1][0], goal=demos[1][-1], duration=(len(demos[1]) - 1) * DT)
    rel = np.abs(res.y - demos[1]).max(axis=0) / np.ptp(demos[1], axis=0)
    assert np.all(rel < 0.05), rel
    # one dt per demonstration
    DMP(10).fit(demos, [DT, DT, 2 * DT])


def test_forcing_matches_fit_target(demo: np.ndarray, fitted: DMP) -> None:
    # the learned forcing term approximates the demonstration's target (Eq. 16)
    tau = fitted.duration_
    x = np.exp(-fitted.alpha_x * np.arange(len(demo)) * DT / tau)
    yd = np.gradient(demo, DT, axis=0)
    ydd = np.gradient(yd, DT, axis=0)
    target = tau**2 * ydd - fitted.alpha_z * (fitted.beta_z * (demo[-1] - demo) - tau * yd)
    f = fitted.forcing(x)
    assert f.shape == demo.shape
    assert np.abs(f - target)[5:-5].max() < 0.05 * np.abs(target).max()


def test_one_dimensional_input() -> None:
    s = np.linspace(0, 1, 100)
    y = 10 * s**3 - 15 * s**4 + 6 * s**5
    res = DMP(20).fit(y, DT).rollout()
    assert res.y.shape == (100, 1)
    assert np.abs(res.y[:, 0] - y).max() < 1e-2


def test_scaling_none(demo: np.ndarray) -> None:
    dmp = DMP(50, scaling="none").fit(demo, DT)
    assert not dmp.scaled_.any()
    rel = np.abs(dmp.rollout().y - demo).max(axis=0) / np.ptp(demo, axis=0)
    assert np.all(rel < 1e-2)


def test_start_velocity(demo: np.ndarray, fitted: DMP) -> None:
    res = fitted.rollout(start_velocity=np.ones(4))
    np.testing.assert_allclose(res.yd[0], np.ones(4))


def test_phase_stopping(fitted: DMP) -> None:
    # stop the phase for the second half: the system settles where the phase stopped
    half = fitted.duration_ / 2
    res = fitted.rollout(phase_modulation=lambda t, y: 1.0 if t < half else 0.0)
    free = fitted.rollout()
    n = len(res.t) // 2
    assert np.all(res.x[n + 2 :] == res.x[n + 2])
    assert res.x[-1] > free.x[-1]


def test_json_round_trip(tmp_path, fitted: DMP) -> None:
    path = tmp_path / "dmp.json"
    fitted.save(path)
    json.loads(path.read_text())  # plain JSON
    loaded = DMP.load(path)
    np.testing.assert_array_equal(loaded.weights_, fitted.weights_)
    np.testing.assert_array_equal(loaded.start_, fitted.start_)
    np.testing.assert_array_equal(loaded.goal_, fitted.goal_)
    np.testing.assert_array_equal(loaded.scaled_, fitted.scaled_)
    assert loaded.duration_ == fitted.duration_ and loaded.dt_ == fitted.dt_
    assert loaded.to_dict() == fitted.to_dict()
    np.testing.assert_array_equal(loaded.rollout().y, fitted.rollout().y)
    # an unfitted DMP round-trips too
    assert DMP.from_dict(DMP(7).to_dict()).n_basis == 7


def test_span_form_round_trips_and_old_files_load_as_span(fitted_span: DMP) -> None:
    goal = fitted_span.goal_ + 0.3
    ref = fitted_span.rollout(goal=goal).y
    data = json.loads(json.dumps(fitted_span.to_dict()))
    assert data["params"]["scaling"] == "span"
    np.testing.assert_array_equal(DMP.from_dict(data).rollout(goal=goal).y, ref)
    # a file written before the option existed has no "scaling": it is the span form
    del data["params"]["scaling"]
    old = DMP.from_dict(data)
    assert old.scaling == "span"
    np.testing.assert_array_equal(old.rollout(goal=goal).y, ref)
    # and refitting it gives the span form again, not the new default
    assert old.fit(smooth_demo(), DT).scaled_.tolist() == [True, True, True, False]


def test_forms_differ_only_on_new_goals(demo: np.ndarray, fitted: DMP, fitted_span: DMP) -> None:
    # same reproduction of the demonstration; a moved goal rescales only the span form
    np.testing.assert_allclose(fitted.rollout().y, fitted_span.rollout().y, atol=1e-6)
    goal = fitted.goal_ + np.array([0.2, 0.0, 0.0, 0.0])
    a, b = fitted.rollout(goal=goal).y, fitted_span.rollout(goal=goal).y
    assert np.abs(a[:, 0] - b[:, 0]).max() > 1e-3
    np.testing.assert_allclose(a[-1], goal, atol=5e-3)


def test_from_dict_rejects_garbage(tmp_path) -> None:
    with pytest.raises(ValueError, match="not a serialised DMP"):
        DMP.from_dict({"format": "other"})
    bad = DMP(5).to_dict()
    bad["version"] = 99
    with pytest.raises(ValueError, match="version"):
        DMP.from_dict(bad)
    p = tmp_path / "bad.json"
    p.write_text("{not json")
    with pytest.raises(FileFormatError, match=r"bad\.json.*invalid JSON"):
        DMP.load(p)
    with pytest.raises(FileNotFoundError):
        DMP.load(tmp_path / "missing.json")


def test_rollout_before_fit() -> None:
    with pytest.raises(NotFittedError, match="fit"):
        DMP().rollout()
    assert issubclass(NotFittedError, ValueError)


@pytest.mark.parametrize(
    ("trajs", "dt", "match"),
    [
        (np.zeros((0, 2)), DT, "at least 2 row"),
        (np.zeros((1, 2)), DT, "at least 2 row"),
        (np.array([[0.0, 1.0], [np.nan, 2.0], [1.0, 1.0]]), DT, "NaN"),
        ([np.zeros((10, 2)), np.zeros((10, 3))], DT, "same dimensions"),
        (np.zeros((10, 2)), 0.0, "dt"),
        (np.zeros((10, 2)), -1.0, "dt"),
        ([], DT, "at least one"),
        ("abc", DT, "trajectories"),
        ([np.zeros((10, 2))] * 2, [DT], "one per demonstration"),
    ],
)
def test_bad_fit_input(trajs, dt, match) -> None:
    with pytest.raises(ValueError, match=match):
        DMP(5).fit(trajs, dt)


def test_bad_parameters_and_rollout_args(fitted: DMP) -> None:
    with pytest.raises(ValueError, match="n_basis"):
        DMP(0)
    with pytest.raises(ValueError, match="scaling"):
        DMP(scaling="bogus")
    with pytest.raises(ValueError, match="goal"):
        fitted.rollout(goal=np.zeros(3))
    with pytest.raises(ValueError, match="start"):
        fitted.rollout(start=[np.nan, 0, 0, 0])
    with pytest.raises(ValueError, match="duration"):
        fitted.rollout(duration=0)
    with pytest.raises(ValueError, match="dt"):
        fitted.rollout(dt=-0.1)


def test_letters_multi_demo(letters_npz) -> None:
    # the paper's use: one DMP per letter from 5 demonstrations, reproduce the first
    data = np.load(letters_npz)
    demos = [data[f"S/{i}"] for i in range(5)]
    dmp = DMP(50).fit(demos, DT)
    res = dmp.rollout(start=demos[0][0], goal=demos[0][-1], duration=(len(demos[0]) - 1) * DT)
    err = np.linalg.norm(res.y - demos[0], axis=1).mean()
    assert err < 0.1 * np.ptp(demos[0][:, 1])
    np.testing.assert_allclose(res.y[-1], demos[0][-1], atol=0.02)


@pytest.mark.parametrize("form", ["none", "span"])
def test_vectorised_rollout_equals_stepwise_rk4(demo: np.ndarray, form: str) -> None:
    # Without phase modulation the rollout is vectorised; a constant factor 1 takes the
    # stepwise RK4 loop: the same numbers to round-off, for new goals/durations too.
    dmp = DMP(30, scaling=form).fit(demo, DT)
    for kw in (
        {},
        {"max_substep": DT},
        {"goal": dmp.goal_ + 0.3, "duration": 3.0, "dt": 0.02},
        {"start_velocity": np.ones(4), "start": dmp.start_ - 0.1},
    ):
        a = dmp.rollout(**kw)
        b = dmp.rollout(phase_modulation=lambda t, y: 1.0, **kw)
        for name in ("y", "yd", "ydd", "x"):
            np.testing.assert_allclose(getattr(a, name), getattr(b, name), rtol=1e-11, atol=1e-11)


# ------------------------------------------------------------------ hardening (issue 14)
def test_fit_refuses_a_period_below_a_nanosecond(demo: np.ndarray) -> None:
    # 1e-300 s gave NaN weights without an error
    for dt in (1e-300, 1e-12):
        with pytest.raises(DataError, match=r"^dt = .* s is below 1e-09 s"):
            DMP(10).fit(demo, dt)
    with pytest.raises(DataError, match=r"dt\[1\] = "):
        DMP(10).fit([demo, demo], [DT, 1e-10])
    assert np.isfinite(DMP(10).fit(demo, 1e-9).weights_).all()


@pytest.mark.parametrize("dt", ["0.01", ["a", "b"]])
def test_fit_refuses_a_dt_that_is_not_a_number(demo: np.ndarray, dt) -> None:
    with pytest.raises(DataError, match="dt must be a number"):
        DMP(10).fit(demo, dt)


def test_fit_on_timestamps_times_1e300_is_one_error_not_an_overflow(demo: np.ndarray) -> None:
    t = np.arange(len(demo)) * DT * 1e300
    with warnings.catch_warnings():
        warnings.simplefilter("error")  # no RuntimeWarning on the way either
        with pytest.raises(DataError, match=r"trajectories: .*not finite.*seconds") as info:
            DMP(10).fit(demo, float(np.mean(np.diff(t))))
    assert "\n" not in str(info.value)
    with pytest.raises(DataError, match=r"trajectories\[1\]: "):
        DMP(10).fit([demo, demo], [DT, 1e298])


def test_fit_with_exactly_singular_normal_equations_is_finite() -> None:
    # regularization=0 and fewer samples than basis functions: min-norm weights, no LinAlgError
    dmp = DMP(20, regularization=0.0).fit(np.zeros((3, 2)), DT)
    assert np.isfinite(dmp.weights_).all()


def test_rollout_refuses_dt_longer_than_duration(fitted: DMP) -> None:
    with pytest.raises(ConfigError, match=r"dt = 5 s is longer than the duration 2 s"):
        fitted.rollout(duration=2.0, dt=5.0)
    assert len(fitted.rollout(duration=2.0, dt=2.0).t) == 2


@pytest.mark.parametrize(
    ("kw", "match"),
    [
        ({"duration": 1e9}, r"duration / dt = .* exceeds the limit"),
        ({"dt": 1e-12}, r"duration / dt = .* exceeds the limit"),
        ({"duration": 1e300, "dt": 1e-300}, r"duration / dt"),
        ({"max_substep": 1e-12}, r"duration / max_substep = .* exceeds the limit"),
        ({"max_substep": 1e-300, "dt": 1.0}, r"duration / max_substep"),
    ],
)
def test_rollout_is_bounded_before_allocating(fitted: DMP, kw, match) -> None:
    with pytest.raises(ResourceLimitError, match=match):
        fitted.rollout(**kw)


def test_rollout_never_returns_nan_or_inf(fitted: DMP) -> None:
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        with pytest.raises(DataError, match="rollout is not finite"):
            fitted.rollout(goal=np.full(4, 1e308))
        bad = DMP.from_dict(fitted.to_dict())
        bad.weights_ = bad.weights_ * 1e305
        with pytest.raises(DataError, match="rollout is not finite"):
            bad.rollout()
        with pytest.raises(DataError, match="rollout is not finite"):
            fitted.rollout(goal=np.full(4, 1e308), phase_modulation=lambda t, y: 1.0)
    # a huge but finite time scale is not an OverflowError (tau**2 of a Python float)
    res = fitted.rollout(duration=1e200, dt=1e197)
    assert np.isfinite(res.y).all()


@pytest.mark.parametrize(
    ("func", "match"),
    [
        (3, "phase_modulation must be a function"),
        (lambda t, y: "fast", "finite factor >= 0, got 'fast'"),
        (lambda t, y: -1.0, "finite factor >= 0, got -1.0"),
        (lambda t, y: float("nan"), "finite factor >= 0, got nan"),
    ],
)
def test_bad_phase_modulation(fitted: DMP, func, match) -> None:
    with pytest.raises(ConfigError, match=match):
        fitted.rollout(phase_modulation=func)


def test_n_basis_is_bounded() -> None:
    with pytest.raises(ResourceLimitError, match="n_basis = 1_000_000_000 exceeds the limit"):
        DMP(10**9)


def test_chunked_fit_and_rollout_give_the_same_numbers(monkeypatch, demo: np.ndarray) -> None:
    # the features are built in row chunks to bound the memory: a tiny chunk changes
    # nothing but round-off
    import lpalfd.skills.dmp as dmp_module

    ref = DMP(30).fit([demo, demo[::2]], [DT, 2 * DT])
    ref_roll = ref.rollout(goal=ref.goal_ + 0.1)
    monkeypatch.setattr(dmp_module, "_CHUNK_ELEMENTS", 97)
    small = DMP(30).fit([demo, demo[::2]], [DT, 2 * DT])
    np.testing.assert_allclose(small.weights_, ref.weights_, rtol=1e-9, atol=1e-9)
    roll = ref.rollout(goal=ref.goal_ + 0.1)
    for name in ("y", "yd", "ydd", "x"):
        np.testing.assert_allclose(getattr(roll, name), getattr(ref_roll, name), atol=1e-12)
    np.testing.assert_allclose(
        ref.forcing(np.linspace(1, 0, 77)), ref._features(np.linspace(1, 0, 77)) @ ref.weights_
    )


def _edit(doc: dict, where: str, key: str, value) -> dict:
    out = json.loads(json.dumps(doc))
    (out if where == "" else out[where])[key] = value
    return out


TAMPERED = [
    ("params", "colour", "red", r"unknown DMP parameter\(s\) \['colour'\]"),
    ("params", "n_basis", 10**9, r"n_basis must be in \[1, 10000\]"),
    ("params", "n_basis", 50.0, "n_basis must be an integer"),
    ("params", "n_basis", True, "n_basis must be an integer"),
    ("params", "alpha_z", "25", "alpha_z must be a number"),
    ("params", "scaling", "wide", "scaling must be one of"),
    ("", "params", [1, 2], "'params' must be an object"),
    ("", "version", True, "unsupported DMP format version True"),
    ("", "fitted", "yes", "'fitted' state must be an object"),
    ("fitted", "weights", [[1.0, 2.0]], r"weights have shape \(1, 2\), expected \(50"),
    ("fitted", "weights", [[1.0], [1.0, 2.0]], "weights must be a numeric array"),
    ("fitted", "scaled", [1, 0, 0, 0], "scaled must be a list of 4 true/false"),
    ("fitted", "scaled", [False], "scaled must be a list of 4 true/false"),
    ("fitted", "start", [0.0], "start must have 4 columns"),
    ("fitted", "goal", "far", "goal must be a numeric array"),
    ("fitted", "duration", 0, "duration must be > 0"),
    ("fitted", "dt", "0.01", "dt must be a number"),
    ("fitted", "n_demos", 0, "n_demos must be >= 1"),
]


@pytest.mark.parametrize(("where", "key", "value", "match"), TAMPERED)
def test_from_dict_names_what_is_wrong_in_one_line(fitted: DMP, where, key, value, match) -> None:
    doc = _edit(fitted.to_dict(), where, key, value)
    with pytest.raises(FileFormatError, match=match) as info:
        DMP.from_dict(doc)
    assert "\n" not in str(info.value)
    with pytest.raises(FileFormatError, match=r"^skill\.json: "):
        DMP.from_dict(doc, "skill.json")


def test_from_dict_names_the_missing_fitted_entries(fitted: DMP) -> None:
    doc = fitted.to_dict()
    del doc["fitted"]["goal"], doc["fitted"]["dt"]
    with pytest.raises(FileFormatError, match=r"missing the entries \['goal', 'dt'\]"):
        DMP.from_dict(doc)


@pytest.mark.parametrize(
    ("text", "match"),
    [
        ('{"format": "lpalfd.DMP", "version": 1, "params": {"alpha_z": NaN}}', "NaN"),
        ('{"format": "lpalfd.DMP", "format": "x"}', "appears twice"),
        ('{"format": "lpalfd.DMP", "version": 1, "params": {"alpha_z": 1e999}}', "too large"),
        ("[" * 100 + "]" * 100, "deeper|nest"),
        ('{"format": "lpalfd.DMP", "version": 1, "params": {"n_basis": 99999999}}', "n_basis"),
    ],
)
def test_load_reads_strict_json(tmp_path, text: str, match: str) -> None:
    p = tmp_path / "dmp.json"
    p.write_text(text)
    with pytest.raises(LpalfdError, match=match) as info:
        DMP.load(p)
    assert "dmp.json" in str(info.value) and "\n" not in str(info.value)


def _clip(duration: float, fps: float, seed: int = 0, velocity: bool = False):
    """A mocap-like joint clip: six sines of 0.1-1.5 Hz per joint (waving), 30 Hz."""
    rng = np.random.default_rng(seed)
    t = np.arange(0.0, duration, 1.0 / fps)
    q = np.zeros((t.size, 3))
    v0 = np.zeros(3)
    for j in range(3):
        for f in rng.uniform(0.1, 1.5, 6):
            phase = rng.uniform(0, 6)
            q[:, j] += 0.15 * np.sin(2 * np.pi * f * t + phase)
            v0[j] += 0.15 * 2 * np.pi * f * np.cos(phase)
    return (q, 1.0 / fps, v0) if velocity else (q, 1.0 / fps)


def test_spline_derivatives_remove_the_finite_difference_floor() -> None:
    """At 30 Hz the finite differences miss a wave's accelerations: ~3e-3 rad whatever the
    basis count; the spline's derivatives reproduce the same clip 10x closer."""
    q, dt, v0 = _clip(10.0, 30.0, velocity=True)
    grad = DMP(n_basis=400).fit(q, dt)
    spline = DMP(n_basis=400, derivatives="spline", oversample=4).fit(q, dt)
    e_grad = grad.reproduction_error(q, dt)[0]
    e_spline = spline.reproduction_error(q, dt)[0]
    assert e_grad > 5e-3 and e_spline < 0.1 * e_grad, (e_grad, e_spline)
    # the fitted start velocity is the clip's own (the spline's derivative at t = 0)
    np.testing.assert_allclose(spline.start_velocity_, v0, atol=0.02 * np.abs(v0).max())


def test_auto_basis_count_is_measured_per_clip() -> None:
    """'auto' keeps the smallest tried count that reproduces to auto_tol: a long clip gets
    more basis functions than a short one, and meets the tolerance."""
    short, dt = _clip(3.0, 30.0, seed=1)
    long_, _ = _clip(20.0, 30.0, seed=1)
    a = DMP(n_basis="auto", derivatives="spline", oversample=4).fit(short, dt)
    b = DMP(n_basis="auto", derivatives="spline", oversample=4).fit(long_, dt)
    assert isinstance(a.n_basis, int) and isinstance(b.n_basis, int)
    assert b.n_basis > a.n_basis
    assert b.reproduction_error(long_, dt)[0] <= b.auto_tol
    tried = [n for n, _ in b.n_basis_report_]
    assert tried == sorted(tried) and tried[-1] == b.n_basis
    # every count before the chosen one missed the tolerance
    assert all(e > b.auto_tol for _, e in b.n_basis_report_[:-1])
    # the file keeps the chosen count and the start velocity, exactly
    back = DMP.from_dict(json.loads(json.dumps(b.to_dict())))
    assert back.n_basis == b.n_basis
    np.testing.assert_array_equal(back.start_velocity_, b.start_velocity_)
    np.testing.assert_array_equal(back.rollout().y, b.rollout().y)


def test_old_files_without_start_velocity_load_at_rest() -> None:
    q, dt = _clip(3.0, 30.0)
    doc = DMP(n_basis=30).fit(q, dt).to_dict()
    del doc["fitted"]["start_velocity"]
    for key in ("derivatives", "oversample"):
        del doc["params"][key]
    back = DMP.from_dict(doc)
    np.testing.assert_array_equal(back.start_velocity_, np.zeros(3))
    assert back.derivatives == "gradient"
