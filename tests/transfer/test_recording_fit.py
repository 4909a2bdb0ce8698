"""``fit`` on a recording (issue 24) and its held-out error without a leak (issue 25)."""

from __future__ import annotations

import warnings
from pathlib import Path

import numpy as np
import pytest

from lpalfd.correspondence.babbling import babble
from lpalfd.exceptions import DataError, LpalfdWarning
from lpalfd.io.tables import Demo
from lpalfd.kinematics.registry import load_arm
from lpalfd.teach.config import load_config
from lpalfd.transfer import model as model_mod
from lpalfd.transfer.model import fit_transfer_model

FIXTURES = Path(__file__).resolve().parents[1] / "fixtures"


@pytest.fixture(scope="module")
def lanky():
    cfg = load_config(FIXTURES / "lanky.toml")
    arm = load_arm(str(FIXTURES / "lanky_arm.urdf"), base_link="base", tip_link="tool")
    return cfg, arm


def _demo() -> Demo:
    human = load_arm("human")
    c = human.fk(human.home[None])[0]
    s = np.linspace(0, 1, 80)
    pts = c + np.column_stack([np.zeros_like(s), 0.04 * np.sin(2 * np.pi * s), 0.05 - 0.1 * s])
    return Demo("a", np.arange(80) * 0.01, points=pts)


def _walk(arm, home, n: int, rate: float, lag: float, seed: int = 0):
    rng = np.random.default_rng(seed)
    w = 2.0 + rng.uniform(-0.5, 0.5, home.size)
    ph = rng.uniform(0, 2 * np.pi, home.size)

    def q_at(t):
        theta = ph + np.outer(t, w) + 0.3 * np.sin(np.outer(t, w / 7))
        return np.clip(home + 0.6 * (2 / np.pi) * np.arcsin(np.sin(theta)), arm.lower, arm.upper)

    t = np.arange(n) / rate
    return t, q_at(t), arm.fk(q_at(t - lag)) + rng.normal(0, 5e-4, (n, 3))


def test_fit_finds_the_lag_repairs_and_holds_out_blocks(lanky) -> None:
    cfg, arm = lanky
    t, q, x = _walk(arm, cfg.robot_home, 1500, 10.0, 0.020)
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always")
        m = fit_transfer_model(
            q, x, [_demo()], joints=cfg.joints, mapping=cfg.mapping,
            robot_home=cfg.robot_home, settings=cfg.settings(), progress=False, times=t,
        )  # fmt: skip
    rec = m.summary["recording"]
    assert rec["lag_measured"] and abs(rec["lag_s"] - 0.020) < 0.002
    assert rec["lag_residual_m"] < 0.5 * rec["residual_at_zero_lag_m"]
    assert any("behind its joints" in str(w.message) for w in caught)
    assert m.summary["held_out"]["split"] == "time blocks"
    fwd = m.forward_model()
    assert fwd.recording and "recording" in m.summary["forward_model"]["params"]
    # after re-pairing the model is right: the forward model matches the arm
    err = np.linalg.norm(fwd.fk(q[::7]) - arm.fk(q[::7]), axis=1).mean()
    assert err < 1e-3


def test_repeated_time_stamps_are_refused(lanky) -> None:
    cfg, arm = lanky
    t, q, x = _walk(arm, cfg.robot_home, 300, 10.0, 0.0)
    t[5] = t[4]
    with pytest.raises(DataError, match="time stamps repeat"):
        fit_transfer_model(
            q, x, [_demo()], joints=cfg.joints, mapping=cfg.mapping,
            robot_home=cfg.robot_home, settings=cfg.settings(), progress=False, times=t,
        )  # fmt: skip


def test_held_out_error_model_never_saw_the_held_out_samples(lanky, monkeypatch) -> None:
    cfg, arm = lanky
    q, x = babble(arm, cfg.robot_home, 800, spread=0.6, random_state=0)
    x = x + np.random.default_rng(0).normal(0, 2e-3, x.shape)
    built: list[np.ndarray] = []
    real = model_mod.BabbledArm

    class Spy(real):  # type: ignore[misc, valid-type]
        def __init__(self, q_, x_, **kw):
            built.append(np.asarray(q_))
            super().__init__(q_, x_, **kw)

    monkeypatch.setattr(model_mod, "BabbledArm", Spy)
    without = real.fk_without

    def spy_without(self, drop):  # the held-out model taken from the fit's own
        built.append(np.asarray(self.q_[~np.asarray(drop, bool)]))
        return without(self, drop)

    monkeypatch.setattr(real, "fk_without", spy_without)
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", LpalfdWarning)
        m = fit_transfer_model(
            q, x, [_demo()], joints=cfg.joints, mapping=cfg.mapping,
            robot_home=cfg.robot_home, settings=cfg.settings(), progress=False,
        )  # fmt: skip
    n_test = m.summary["held_out"]["n_test"]
    assert len(built) == 1 and built[0].shape[0] == q.shape[0] - n_test
    held = {tuple(r) for r in q} - {tuple(r) for r in built[0]}
    assert len(held) == n_test
    # with 2 mm of noise a leak-free held-out error cannot be far below the noise
    assert m.summary["held_out"]["ee_rmse_m"] > 1e-3


def test_fit_drops_and_reports_gross_outliers_only(lanky) -> None:
    cfg, arm = lanky
    q, x = babble(arm, cfg.robot_home, 800, spread=0.6, random_state=1)
    x = x + np.random.default_rng(1).normal(0, 1e-3, x.shape)
    kw = dict(joints=cfg.joints, mapping=cfg.mapping, robot_home=cfg.robot_home,
              settings=cfg.settings(), progress=False)  # fmt: skip
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", LpalfdWarning)
        clean = fit_transfer_model(q, x, [_demo()], **kw)
    assert "babbling_outliers" not in clean.summary  # Gaussian noise: nothing dropped
    bad = np.array([17, 250, 600])
    xo = x.copy()
    xo[bad] += [[0.08, 0, 0], [0, -0.15, 0], [0, 0, 0.06]]
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always")
        m = fit_transfer_model(q, xo, [_demo()], **kw)
    assert m.summary["babbling_outliers"]["rows"] == bad.tolist()
    assert any("3 of 800 babbling samples are gross outliers" in str(w.message) for w in caught)
    assert m.summary["n_babbled"] == 800 and m.workspace.shape[0] == 797
