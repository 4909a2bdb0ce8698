"""The skill's size and place on the robot (correspondence/sizing.py)."""

from __future__ import annotations

import numpy as np
import pytest

from lpalfd.alignment.rough import AffineTransform
from lpalfd.correspondence.sizing import choose_size, inside_fraction, resize_alignment
from lpalfd.exceptions import ConfigError

RNG = np.random.default_rng(0)
# a babbled cloud: a 0.2 m cube, 6,000 samples (spacing ~4 mm)
CLOUD = RNG.uniform(-0.1, 0.1, (6000, 3))
HALF = AffineTransform.from_parts(0.5 * np.eye(3), np.zeros(3))  # robot -> teacher


def _circle(radius: float, n: int = 200) -> np.ndarray:
    s = np.linspace(0, 2 * np.pi, n)
    return np.column_stack([radius * np.cos(s), radius * np.sin(s), 0 * s])


def test_fit_keeps_the_size_of_a_demonstration_the_region_holds() -> None:
    assert choose_size(_circle(0.05), CLOUD, HALF, size="fit", tol=0.01) == 1.0


def test_fit_shrinks_just_enough_to_bring_every_sample_inside() -> None:
    demo = _circle(0.16)  # beyond the cube's 0.1 m half-width
    before, _ = inside_fraction(demo, CLOUD, 0.01)
    factor = choose_size(demo, CLOUD, HALF, size="fit", tol=0.01)
    assert before < 0.6 and 0.5 <= factor < 0.75
    t = resize_alignment(AffineTransform.identity(), demo, factor)
    after, _ = inside_fraction(t(demo), CLOUD, 0.01)
    assert after == 1.0
    # the previous step of the ladder did not bring every sample in
    from lpalfd.correspondence.sizing import SHRINK_STEPS

    i = SHRINK_STEPS.index(factor)
    t_prev = resize_alignment(AffineTransform.identity(), demo, SHRINK_STEPS[i - 1])
    assert inside_fraction(t_prev(demo), CLOUD, 0.01)[0] < 1.0


def test_fit_shrinks_at_most_by_half() -> None:
    """Far beyond: half the size, the most "fit" shrinks (the rest is reported)."""
    assert choose_size(_circle(0.25), CLOUD, HALF, size="fit", tol=0.01) == pytest.approx(0.5)


def test_named_and_given_sizes() -> None:
    # T_R^H's scale is 2 (robot metres per teacher metre): "human" is 1/2 of it
    assert choose_size(_circle(0.3), CLOUD, HALF, size="arms", tol=0.01) == 1.0
    assert choose_size(_circle(0.3), CLOUD, HALF, size="human", tol=0.01) == pytest.approx(0.5)
    assert choose_size(_circle(0.3), CLOUD, HALF, size=3.0, tol=0.01) == pytest.approx(1.5)
    for bad in ("big", 0.0, -1.0, float("nan"), True):
        with pytest.raises(ConfigError, match="size must be one of"):
            choose_size(_circle(0.3), CLOUD, HALF, size=bad, tol=0.01)


def test_resize_keeps_the_shape_and_moves_the_centre() -> None:
    rot = AffineTransform.from_parts(
        1.7 * np.array([[0, -1, 0], [1, 0, 0], [0, 0, 1.0]]), [0.3, 0.1, 0.5]
    )
    demo = _circle(0.1) + np.array([0.2, 0.1, 0.0])
    out = resize_alignment(rot, demo, 0.5, centre=[1.0, 2.0, 3.0])
    np.testing.assert_allclose(out(demo).mean(axis=0), [1.0, 2.0, 3.0], atol=1e-12)
    assert out.scale() == pytest.approx(0.85)
    assert out.describe()["anisotropy"] == pytest.approx(1.0)
    # without a centre, the demonstrations' centre stays where T_R^H put it
    same = resize_alignment(rot, demo, 0.5)
    np.testing.assert_allclose(same(demo).mean(axis=0), rot(demo).mean(axis=0), atol=1e-12)


def test_fit_keeps_the_skill_within_reach() -> None:
    """Inside the region is not enough where the babbling shows the arm cannot reach:
    with a reach check, "fit" shrinks until every (sub)sample is within reach too."""
    demo = _circle(0.05)  # inside the cube at full size
    radius = 0.03  # the arm reaches only this far from the centre (teacher frame)

    def reach(p):
        return np.linalg.norm(p, axis=1) <= radius + 1e-12

    assert choose_size(demo, CLOUD, HALF, size="fit", tol=0.01) == 1.0
    factor = choose_size(demo, CLOUD, HALF, size="fit", tol=0.01, reach=reach)
    assert 0.5 <= factor <= 0.6 and factor * 0.05 <= radius + 1e-12
    # a reach check that says yes changes nothing
    assert choose_size(demo, CLOUD, HALF, size="fit", tol=0.01, reach=lambda p: p[:, 0] < 9) == 1.0


def test_reach_decides_once_nearly_every_sample_is_inside() -> None:
    demo = _circle(0.05)
    demo[0] = [0.0, 0.13, 0.0]  # one sample 3 cm beyond the cube
    assert choose_size(demo, CLOUD, HALF, size="fit", tol=0.01) < 1.0
    # the babbling reaches it: one sample of 200 just beyond the region does not shrink
    assert choose_size(demo, CLOUD, HALF, size="fit", tol=0.01, reach=lambda p: p[:, 0] < 9) == 1.0


def test_rotation_turns_the_skill_about_its_centre() -> None:
    """[placement] rotation: the placed skill is the unrotated one turned about its
    centre (robot frame), before it is sized; bad values are one line."""
    from lpalfd.correspondence.babbling import babble
    from lpalfd.correspondence.posture import PostureMapping
    from lpalfd.correspondence.sizing import check_rotation
    from lpalfd.correspondence.workspace import WorkspaceAlignment
    from lpalfd.kinematics.registry import load_arm

    human, meka = load_arm("human"), load_arm("meka")
    mapping = PostureMapping.for_robot("meka")
    q, x = babble(meka, mapping.forward(human.home)[0], 1500, random_state=0)
    demo = human.fk(human.home[None])[0] + _circle(0.03) + [0, 0, 0]
    demo[:, 2] += np.linspace(0, 0.02, demo.shape[0])  # not flat: every axis matters
    plain = WorkspaceAlignment(human, mapping).fit(q, x, demo)
    plain.place(x, demo, size="arms", tol=0.02)
    turned = WorkspaceAlignment(human, mapping).fit(q, x, demo)
    turned.place(x, demo, size="arms", tol=0.02, rotation=[0, 0, 90])
    a, b = plain.to_robot(demo), turned.to_robot(demo)
    c = a.mean(axis=0)
    np.testing.assert_allclose(b.mean(axis=0), c, atol=1e-12)
    rz = np.array([[0, -1, 0], [1, 0, 0], [0, 0, 1.0]])
    np.testing.assert_allclose(b - c, (a - c) @ rz.T, atol=1e-12)
    assert turned.size_.rotation == [0.0, 0.0, 90.0]
    assert "turned [0.0, 0.0, 90.0] deg" in turned.size_.message()
    for bad in ([0, 0], [0, 0, float("nan")], [0, 0, 400], "z90", [True, 0, 0]):
        with pytest.raises(ConfigError, match="3 angles in degrees"):
            check_rotation(bad)


def _dense_walk(n: int = 6000, step: float = 0.0015) -> np.ndarray:
    """A continuous walk through the cube (a recording): consecutive samples ``step``
    apart, its passes centimetres apart."""
    rng = np.random.default_rng(3)
    v = rng.normal(size=3)
    p = np.zeros((n, 3))
    for i in range(1, n):
        v = 0.97 * v + 0.25 * rng.normal(size=3)
        nxt = p[i - 1] + step * v / np.linalg.norm(v)
        v = np.where(np.abs(nxt) > 0.1, -v, v)  # turn back at the cube's faces
        p[i] = np.clip(nxt, -0.1, 0.1)
    return p


def test_fit_measures_a_recording_in_the_gap_between_its_passes() -> None:
    """Issue 24: in the unit of one time step a dense walk's region ends a few
    millimetres from each pass, so a demonstration between the passes is "outside" and
    "fit" shrinks it for nothing; in the recording's unit it is inside at full size."""
    walk = _dense_walk()
    demo = _circle(0.05)
    tol = 0.002
    plain, _ = inside_fraction(demo, walk, tol)
    rec, _ = inside_fraction(demo, walk, tol, recording=True)
    assert plain < 0.9 and rec == 1.0
    assert choose_size(demo, walk, HALF, size="fit", tol=tol) < 1.0
    assert choose_size(demo, walk, HALF, size="fit", tol=tol, recording=True) == 1.0


def test_the_message_of_a_fit_that_could_not_bring_the_skill_within_reach() -> None:
    from lpalfd.correspondence.sizing import SkillSize

    size = SkillSize("fit", 1.0, 1.2, 1.2, 1.0, 1.0, reach_before=0.64, reach_after=0.64)
    msg = size.message()
    assert "64% within reach" in msg and "[placement] centre" in msg
    assert 'size = "fit"' not in msg  # it is "fit" already
    arms = SkillSize("arms", 1.0, 1.2, 1.2, 0.9, 0.9)
    assert 'size = "fit"' in arms.message()


def _ball_reach(centre: np.ndarray, radius: float):
    """reach(points) -> (reached, miss) of an arm that reaches a ball: the miss points
    from each point beyond it to the ball's nearest point."""

    def reach(p):
        d = p - centre
        r = np.linalg.norm(d, axis=1)
        ok = r <= radius + 1e-12
        miss = np.zeros_like(p)
        miss[~ok] = -d[~ok] * (1 - radius / r[~ok])[:, None]
        return ok, miss

    return reach


def test_fit_moves_a_skill_that_no_shrink_brings_within_reach() -> None:
    """The reach is a ball beside the demonstration's centre: shrinking about the centre
    leaves part of it outside at every size, a move brings all of it in at full size
    (issue 23: a dance on a 4-joint UR5, 15 % beyond reach at every smaller size)."""
    from lpalfd.correspondence.sizing import choose_placement

    demo = _circle(0.03)
    ball, radius = np.array([0.05, 0.0, 0.0]), 0.04
    reach = _ball_reach(ball, radius)
    # without the misses (choose_size): the skill is shrunk, and still partly beyond
    factor_only = choose_size(demo, CLOUD, HALF, size="fit", tol=0.01,
                              reach=lambda p: reach(p)[0])  # fmt: skip
    assert not reach(factor_only * demo)[0].all()
    factor, shift = choose_placement(demo, CLOUD, HALF, size="fit", tol=0.01, reach=reach)
    assert factor == 1.0 and np.linalg.norm(shift) > 0.005
    assert reach(demo + shift)[0].all()  # every sample within reach, at full size
    # the named and given sizes are never moved
    for size in ("arms", "human", 3.0):
        assert np.all(choose_placement(demo, CLOUD, HALF, size=size, tol=0.01, reach=reach)[1] == 0)


def test_a_move_never_leaves_the_babbled_region() -> None:
    """The reach lies beyond the babbled cube: a move there would take the skill out of
    what the robot babbled, so none is made (and the skill is shrunk as before)."""
    from lpalfd.correspondence.sizing import choose_placement

    demo = _circle(0.03) + np.array([0.06, 0.0, 0.0])
    reach = _ball_reach(np.array([0.3, 0.0, 0.0]), 0.05)  # 0.2 m beyond the cube
    factor, shift = choose_placement(demo, CLOUD, HALF, size="fit", tol=0.01, reach=reach)
    inside, _ = inside_fraction(demo.mean(0) + factor * (demo - demo.mean(0)) + shift,
                                CLOUD, 0.01)  # fmt: skip
    assert inside >= 0.99


def test_place_reports_the_move() -> None:
    """WorkspaceAlignment.place with reach_miss: the skill's centre moved in the robot
    frame, the move in SkillSize (and its dict), named in the message."""
    from lpalfd.correspondence.babbling import babble
    from lpalfd.correspondence.posture import PostureMapping
    from lpalfd.correspondence.sizing import SkillSize
    from lpalfd.correspondence.workspace import WorkspaceAlignment
    from lpalfd.kinematics.registry import load_arm

    human, robot = load_arm("human"), load_arm("meka")
    mapping = PostureMapping.for_robot("meka")
    q, x = babble(robot, mapping.forward(human.home[None])[0], 3000, spread=0.6,
                  random_state=0)  # fmt: skip
    demo = human.fk(human.home + 0.15 * np.column_stack(
        [np.sin(np.linspace(0, 6, 80)), np.cos(np.linspace(0, 6, 80)), 0 * np.ones(80),
         0 * np.ones(80)]))  # fmt: skip
    al = WorkspaceAlignment(human, mapping).fit(q, x, demo)
    placed = al.to_robot(demo)
    centre = placed.mean(axis=0) + np.array([0.03, 0.0, 0.0])
    radius = np.linalg.norm(placed - placed.mean(axis=0), axis=1).max() + 0.005
    reach = _ball_reach(centre, radius)
    al.place(x, demo, size="fit", tol=0.02, reach=lambda p: reach(p)[0], reach_miss=reach)
    s = al.size_
    assert s.moved is not None and s.factor == 1.0 and s.reach_after == 1.0
    moved = al.to_robot(demo).mean(axis=0) - placed.mean(axis=0)
    np.testing.assert_allclose(moved, s.moved, atol=1e-9)
    assert np.linalg.norm(moved) > 1e-3
    assert "moved" in s.message() and "\n" not in s.message()
    assert SkillSize.from_dict(s.to_dict()) == s
