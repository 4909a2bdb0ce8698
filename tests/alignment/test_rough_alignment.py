"""Affine transforms and the rough alignment of Gaussians (Eqs. 1-2)."""

from __future__ import annotations

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from lpalfd.alignment.rough import (
    AffineTransform,
    RoughAlignment,
    fit_affine,
    fit_similarity,
    gaussian_kl,
    similarity_linear,
)


def _rotation(rng: np.random.Generator, max_angle: float) -> np.ndarray:
    axis = rng.normal(size=3)
    axis /= np.linalg.norm(axis)
    angle = rng.uniform(-max_angle, max_angle)
    k = np.array([[0, -axis[2], axis[1]], [axis[2], 0, -axis[0]], [-axis[1], axis[0], 0]])
    return np.eye(3) + np.sin(angle) * k + (1 - np.cos(angle)) * k @ k


def test_rough_alignment_recovers_known_affine_transform() -> None:
    """Gaussian source with distinct variances, target = R D x + b: Eq. (2) gives R D, b."""
    rng = np.random.default_rng(0)
    source = rng.normal(size=(20000, 3)) * np.array([0.3, 0.1, 0.03])
    r = _rotation(rng, 0.4)
    d = np.diag([1.5, 0.8, 1.2])
    b = np.array([0.4, -0.2, 1.0])
    true = AffineTransform.from_parts(r @ d, b)
    target = true(source)
    # fit on the distributions only: shuffle the target so no pairing is available
    target = target[rng.permutation(len(target))]
    fit = RoughAlignment("full").fit(source, target)
    np.testing.assert_allclose(fit.transform_.linear, r @ d, atol=2e-2)
    np.testing.assert_allclose(fit.transform_.translation, b, atol=1e-2)
    assert fit.kl_after_ < 1e-8 < fit.kl_before_


def test_rough_alignment_matches_moments_exactly() -> None:
    rng = np.random.default_rng(1)
    source = rng.normal(size=(500, 3)) @ rng.normal(size=(3, 3))
    target = rng.normal(size=(300, 3)) @ rng.normal(size=(3, 3)) + 5.0
    mapped = RoughAlignment().fit(source, target).transform(source)
    np.testing.assert_allclose(mapped.mean(axis=0), target.mean(axis=0), atol=1e-10)
    np.testing.assert_allclose(np.cov(mapped.T), np.cov(target.T), atol=1e-10)


def test_rotation_and_translation_modes_preserve_size() -> None:
    rng = np.random.default_rng(2)
    source = rng.normal(size=(1000, 3)) * [0.3, 0.2, 0.1]
    target = rng.normal(size=(1000, 3)) * [0.6, 0.4, 0.2] + 1.0
    for mode in ("rotation", "translation"):
        t = RoughAlignment(mode).fit(source, target).transform_
        assert abs(np.linalg.det(t.linear) - 1.0) < 1e-9
        np.testing.assert_allclose(t(source).mean(axis=0), target.mean(axis=0), atol=1e-10)


def test_rough_alignment_bad_input() -> None:
    with pytest.raises(ValueError, match="mode"):
        RoughAlignment("bogus").fit(np.eye(3), np.eye(3))
    with pytest.raises(ValueError, match="columns"):
        RoughAlignment().fit(np.ones((5, 3)), np.ones((5, 2)))
    with pytest.raises(ValueError, match="NaN"):
        RoughAlignment().fit(np.full((5, 3), np.nan), np.ones((5, 3)))
    with pytest.raises(ValueError, match="not fitted"):
        RoughAlignment().transform(np.ones((2, 3)))


@settings(max_examples=30, deadline=None)
@given(seed=st.integers(0, 2**31 - 1))
def test_fit_affine_recovers_random_affine_maps(seed: int) -> None:
    rng = np.random.default_rng(seed)
    a = rng.normal(size=(3, 3)) + 3 * np.eye(3)
    b = rng.normal(size=3)
    src = rng.normal(size=(50, 3))
    t = fit_affine(src, src @ a.T + b)
    np.testing.assert_allclose(t.linear, a, atol=1e-9)
    np.testing.assert_allclose(t.translation, b, atol=1e-9)
    # inverse and composition are consistent
    np.testing.assert_allclose(t.inverse().compose(t).matrix, np.eye(4), atol=1e-9)


def test_affine_transform_validation_and_roundtrip() -> None:
    t = AffineTransform.from_parts(np.diag([2.0, 1.0, 0.5]), [1.0, 2.0, 3.0])
    assert np.array_equal(AffineTransform.from_list(t.to_list()).matrix, t.matrix)
    np.testing.assert_allclose(t.apply([0.0, 0.0, 0.0]), [1.0, 2.0, 3.0])
    with pytest.raises(ValueError, match="last row"):
        AffineTransform(np.ones((4, 4)))
    with pytest.raises(ValueError, match="not invertible"):
        AffineTransform.from_parts(np.zeros((3, 3)), np.zeros(3)).inverse()
    with pytest.raises(ValueError, match="degenerate"):
        fit_affine(np.zeros((10, 3)), np.zeros((10, 3)))


def test_gaussian_kl_zero_for_identical() -> None:
    cov = np.array([[2.0, 0.3], [0.3, 1.0]])
    assert gaussian_kl([0, 0], cov, [0, 0], cov) == pytest.approx(0.0, abs=1e-12)
    assert gaussian_kl([1, 0], cov, [0, 0], cov) > 0


@settings(max_examples=30, deadline=None)
@given(seed=st.integers(0, 2**31 - 1))
def test_fit_similarity_recovers_random_similarities(seed: int) -> None:
    """Exact similarity data: rotation, scale and translation come back; shape is kept."""
    rng = np.random.default_rng(seed)
    r = _rotation(rng, np.pi)
    scale = rng.uniform(0.2, 5.0)
    b = rng.normal(size=3)
    src = rng.normal(size=(40, 3))
    t = fit_similarity(src, scale * src @ r.T + b)
    np.testing.assert_allclose(t.linear, scale * r, atol=1e-9)
    np.testing.assert_allclose(t.translation, b, atol=1e-9)
    d = t.describe()
    assert d["anisotropy"] == pytest.approx(1.0, abs=1e-9)
    assert d["scale"] == pytest.approx(scale, rel=1e-9)
    assert not d["reflection"]
    rigid = fit_similarity(src, scale * src @ r.T + b, with_scale=False)
    np.testing.assert_allclose(rigid.linear, r, atol=1e-9)


def test_fit_similarity_never_reflects_and_is_least_squares() -> None:
    """Mirrored data: the best proper rotation, and no other similarity fits better."""
    rng = np.random.default_rng(3)
    src = rng.normal(size=(200, 3)) * [1.0, 0.5, 0.2]
    tgt = src * [1.0, 1.0, -1.0] + rng.normal(scale=0.01, size=src.shape)
    t = fit_similarity(src, tgt)
    assert np.linalg.det(t.linear) > 0
    best = np.sum((t(src) - tgt) ** 2)
    for _ in range(20):  # random perturbations of the fit do no better
        k = _rotation(rng, 0.05)
        lin = t.linear @ k * rng.uniform(0.95, 1.05)
        other = AffineTransform.from_parts(lin, tgt.mean(0) - lin @ src.mean(0))
        assert np.sum((other(src) - tgt) ** 2) >= best - 1e-12
    # the batched linear part gives the same answer for a stack of problems
    stack = similarity_linear(
        (src - src.mean(0))[None].repeat(2, 0), np.stack([tgt - tgt.mean(0), src - src.mean(0)])
    )
    np.testing.assert_allclose(stack[0], t.linear, atol=1e-12)
    np.testing.assert_allclose(stack[1], np.eye(3), atol=1e-12)


def test_describe_reports_the_anisotropy_of_an_affine_map() -> None:
    r = _rotation(np.random.default_rng(4), 1.0)
    t = AffineTransform.from_parts(r @ np.diag([3.0, 2.0, 1.5]), [0.0, 0.0, 0.0])
    d = t.describe()
    np.testing.assert_allclose(d["singular_values"], [3.0, 2.0, 1.5], atol=1e-12)
    assert d["anisotropy"] == pytest.approx(2.0)
    np.testing.assert_allclose(np.asarray(d["rotation"]) @ np.asarray(d["rotation"]).T, np.eye(3),
                               atol=1e-12)  # fmt: skip
    with pytest.raises(ValueError, match="degenerate"):
        fit_similarity(np.ones((5, 3)), np.zeros((5, 3)))


def test_spread_scale_is_free_of_regression_dilution() -> None:
    """Loosely paired points: the least-squares scale shrinks, the spread ratio does not."""
    rng = np.random.default_rng(5)
    src = rng.normal(size=(5000, 3))
    target = 2.0 * src
    loose = src + rng.normal(size=src.shape)  # source only loosely paired (correlation 0.7)
    lsq = fit_similarity(loose, target).scale()
    spread = fit_similarity(loose, target, scale="spread").scale()
    ratio = np.sqrt(np.sum((target - target.mean(0)) ** 2) / np.sum((loose - loose.mean(0)) ** 2))
    assert spread == pytest.approx(ratio, rel=1e-12)
    assert lsq == pytest.approx(ratio * 0.707, rel=0.05)  # diluted by the correlation
    exact = fit_similarity(src, target, scale="spread")
    np.testing.assert_allclose(exact.linear, 2.0 * np.eye(3), atol=1e-9)
    with pytest.raises(ValueError, match="scale"):
        fit_similarity(src, target, scale="median")  # type: ignore[arg-type]
