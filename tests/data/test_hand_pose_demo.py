"""A skeleton demonstration with the hand's orientation (issue 27): the recording's hand
frames, in any camera frame and any hand-frame convention, become the model's hand frames
(lpalfd.data.skeleton.hand_pose_demo)."""

from __future__ import annotations

import warnings

import numpy as np
import pytest
from scipy.spatial.transform import Rotation

from lpalfd.data.skeleton import hand_pose_demo, project_skeleton, synthetic_skeleton
from lpalfd.exceptions import DataError
from lpalfd.kinematics.registry import full_chain
from lpalfd.taskspace.rotations import angle_between


def _clip(arm: str, wrist: np.ndarray):
    """The model's arm moving, its hand turned by ``wrist`` (T, 3), seen by a camera."""
    full = full_chain("human")
    s = np.linspace(0.0, 1.0, 80)
    q7 = np.tile(full.home, (s.size, 1))
    q7[:, 0] += 0.3 * np.sin(2 * np.pi * s)
    q7[:, 3] -= 0.4 * s
    q7[:, 4:] = wrist
    _, r_model = full.fk_pose(q7)
    pts = synthetic_skeleton(q7[:, :4], arm=arm)
    if arm == "right":  # the recording's right hand: the model's left one mirrored
        m = np.diag([1.0, -1.0, 1.0])
        r_model_rec = m @ r_model @ m
    else:
        r_model_rec = r_model
    cam = Rotation.from_euler("xyz", [20, -70, 130], degrees=True).as_matrix()
    convention = Rotation.from_euler("zyx", [90, 10, -45], degrees=True).as_matrix()
    world = {k: v @ cam.T + 1.5 for k, v in pts.items()}
    frames = cam @ r_model_rec @ convention  # the recording's own hand-frame convention
    proj = project_skeleton(0.01 * np.arange(s.size), world, arm=arm)
    return proj, world, frames, r_model


@pytest.mark.parametrize("arm", ["left", "right"])
def test_a_straight_wrist_gives_back_the_models_hand_frames(arm):
    proj, world, frames, r_model = _clip(arm, np.zeros((80, 3)))
    demo = hand_pose_demo(proj, world, frames)
    assert demo.points is not None and demo.orientations is not None
    np.testing.assert_allclose(demo.points, proj.wrist)
    assert np.rad2deg(angle_between(demo.orientations, r_model)).max() < 1e-6


def test_the_wrists_turn_is_kept_about_its_mean():
    s = np.linspace(-1.0, 1.0, 80)
    wrist = np.column_stack([0.6 * s, 0.4 * np.sin(np.pi * s), 0 * s])  # zero mean
    proj, world, frames, r_model = _clip("left", wrist)
    demo = hand_pose_demo(proj, world, frames)
    err = np.rad2deg(angle_between(demo.orientations, r_model))
    turn = np.rad2deg(angle_between(r_model[:1].repeat(80, 0), r_model)).max()
    # the constant is a mean over the clip, so a turning wrist leaves a small error: the
    # turn itself (tens of degrees) is kept
    assert turn > 30 and err.max() < 0.1 * turn, (turn, err.max())


def test_wrong_rotation_count_is_one_line():
    proj, world, frames, _ = _clip("left", np.zeros((80, 3)))
    with pytest.raises(DataError, match=r"hand_rotations must be \(80, 3, 3\)"):
        hand_pose_demo(proj, world, frames[:10])


def test_a_bvh_demonstration_with_orientation_through_the_reader():
    """``[demonstrations] orientation = true``: the BVH reader gives the wrist path the
    joint-space reading gives, with the hand's frames (proper rotations) beside it."""
    from pathlib import Path

    from lpalfd.kinematics.registry import load_arm
    from lpalfd.teach import workflow as tw

    bvh = Path(__file__).parents[2] / "examples" / "lanky" / "demo.bvh"
    human = load_arm("human")
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        plain = tw.read_demos([bvh], human.joint_names, people={})[0]
        posed = tw.read_demos([bvh], human.joint_names, people={"orientation": True})[0]
    assert plain.orientations is None and plain.kind == "joint"
    assert posed.kind == "task" and posed.orientations.shape == (len(posed.t), 3, 3)
    np.testing.assert_allclose(posed.points, human.fk(plain.joints), atol=1e-12)
    r = posed.orientations
    assert np.abs(r @ np.swapaxes(r, 1, 2) - np.eye(3)).max() < 1e-9
    assert np.linalg.det(r).min() > 0.999
