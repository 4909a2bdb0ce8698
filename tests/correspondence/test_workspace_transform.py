"""The form of T_aux (similarity default, rigid, the paper's affine) and its diagnostics."""

from __future__ import annotations

import warnings

import numpy as np
import pytest

from lpalfd import PostureMapping, babble, load_arm
from lpalfd.alignment.rough import AffineTransform
from lpalfd.correspondence.workspace import WorkspaceAlignment, fit_aux
from lpalfd.exceptions import ConfigError, LpalfdWarning


@pytest.fixture(scope="module")
def human():
    return load_arm("human")


@pytest.fixture(scope="module")
def meka_babbling(human):
    robot = load_arm("meka")
    mapping = PostureMapping.for_robot("meka")
    q, x = babble(robot, mapping.forward(human.home)[0], 1500, spread=0.5, random_state=1)
    demos = human.fk(human.clip(human.home + np.random.default_rng(0).uniform(-0.2, 0.2, (500, 4))))
    return mapping, q, x, demos


def test_similarity_default_keeps_shape_affine_stretches(human, meka_babbling) -> None:
    mapping, q, x, demos = meka_babbling
    sim = WorkspaceAlignment(human, mapping).fit(q, x, demos)
    aff = WorkspaceAlignment(human, mapping, transform="affine").fit(q, x, demos)
    with pytest.warns(LpalfdWarning, match="differ in size"):  # the Meka is 1.2x the human
        rig = WorkspaceAlignment(human, mapping, transform="rigid").fit(q, x, demos)
    assert sim.transform == "similarity"
    s = sim.summary()
    assert s["teacher_to_robot_shape"]["anisotropy"] == pytest.approx(1.0, abs=1e-9)
    assert aff.summary()["teacher_to_robot_shape"]["anisotropy"] > 1.01
    assert rig.summary()["teacher_to_robot_shape"]["scale"] == pytest.approx(1.0, abs=1e-9)
    # the affine fit is the least-squares optimum: it never fits worse than the others
    assert aff.aux_residual_ <= sim.aux_residual_ <= rig.aux_residual_ + 1e-12
    assert s["aux_affine_residual_m"] == pytest.approx(aff.aux_residual_)
    for key in ("transform", "aux_residual_m", "aux_relative_residual", "aux_shape"):
        assert key in s
    assert {"rotation_deg", "scale", "singular_values", "anisotropy"} <= set(
        s["teacher_to_robot_shape"]
    )
    # a letter mapped by the similarity T_R^H keeps its shape: distances scale uniformly
    d0 = np.linalg.norm(demos[:50, None] - demos[None, :50], axis=2)
    p = sim.to_robot(demos[:50])
    d1 = np.linalg.norm(p[:, None] - p[None], axis=2)
    ratio = d1[d0 > 0] / d0[d0 > 0]
    assert ratio.std() < 1e-9 * ratio.mean()


def test_the_paper_affine_variant_is_unchanged(human, meka_babbling) -> None:
    """transform='affine' is the least-squares affine fit of before (the paper's T_aux)."""
    from lpalfd.alignment.rough import fit_affine

    mapping, q, x, demos = meka_babbling
    aff = WorkspaceAlignment(human, mapping, transform="affine").fit(q, x, demos)
    x_aux = human.fk(human.clip(mapping.inverse(q)))
    np.testing.assert_allclose(aff.aux_.matrix, fit_affine(x, x_aux).matrix, atol=1e-12)


def test_a_wrong_mapping_is_warned_about(human, meka_babbling) -> None:
    mapping, q, x, demos = meka_babbling
    with warnings.catch_warnings():
        warnings.simplefilter("error", LpalfdWarning)
        WorkspaceAlignment(human, mapping).fit(q, x, demos)  # the right one: silent
    swapped = mapping.matrix.copy()
    swapped[[0, 1]] = swapped[[1, 0]]
    with pytest.warns(LpalfdWarning, match="suggest-mapping"):
        WorkspaceAlignment(human, PostureMapping(swapped)).fit(q, x, demos)


def test_transform_is_validated() -> None:
    with pytest.raises(ConfigError, match="transform"):
        WorkspaceAlignment(load_arm("human"), PostureMapping.identity(4), transform="bogus")  # type: ignore[arg-type]
    with pytest.raises(ConfigError, match="transform"):
        fit_aux(np.eye(3), np.eye(3), "shear")  # type: ignore[arg-type]
    with pytest.raises(ConfigError, match="scale"):
        WorkspaceAlignment(load_arm("human"), PostureMapping.identity(4), scale="max")  # type: ignore[arg-type]
    src = np.random.default_rng(0).normal(size=(10, 3))
    assert isinstance(fit_aux(src, src + 1.0), AffineTransform)
    for scale in ("spread", "lsq"):  # the two scales agree on exactly similar clouds
        np.testing.assert_allclose(
            fit_aux(src, 3 * src, scale=scale).linear, 3 * np.eye(3), atol=1e-12
        )
