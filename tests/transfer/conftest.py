"""A Meka known by its babbling and a transferred trajectory that misses (for the error
estimate and the refinement tests)."""

from __future__ import annotations

from types import SimpleNamespace

import numpy as np
import pytest

from lpalfd.correspondence.babbling import babble
from lpalfd.correspondence.posture import PostureMapping
from lpalfd.kinematics.learned import learn_forward_model
from lpalfd.kinematics.registry import load_arm


@pytest.fixture(scope="module")
def case():
    arm = load_arm("meka")
    home = PostureMapping.for_robot("meka").forward([0.3, 0.2, -0.5, 1.2])[0]
    q, x = babble(arm, home, 4000, spread=0.6, random_state=0)
    model = learn_forward_model(q, x)
    t = np.linspace(0.0, 1.0, 200)[:, None]
    q_path = home + 0.25 * np.hstack(
        [np.sin(2 * np.pi * t), np.cos(2 * np.pi * t) - 1, 0.5 * np.sin(4 * np.pi * t), t]
    )
    target = arm.fk(q_path)
    # a transferred trajectory that misses: a smooth joint offset of ~0.02 rad
    q_lpa = q_path + 0.02 * np.sin(3 * np.pi * t + np.arange(4))
    return SimpleNamespace(
        arm=arm, model=model, home=home, q_path=q_path, target=target, q_lpa=q_lpa
    )
