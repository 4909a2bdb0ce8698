"""Values of the right type but absurd size: refused by name, not run (issue 26).

``ik_tol = 1e300`` gave "held-out error 0.00 mm"; ``velocity_limits = 1e-300`` a
trajectory ending at 1.7e300 s; ``memory_limit_gb = 1e300`` an OverflowError; a zero
posture-mapping matrix a 1e16 mm error, each with exit 0.
"""

from __future__ import annotations

import pytest

from conftest import LANKY_TOML, assert_user_error, demo_points, snapshot, write_demo

BASE = LANKY_TOML.read_text()
MAPPING = BASE[BASE.index("[posture_mapping]") : BASE.index("[home]")]
ZERO = "[posture_mapping]\nmatrix = [[0,0,0,0,0],[0,0,0,0,0],[0,0,0,0,0],[0,0,0,0,0],[0,0,0,0,1]]\n"


def _in(section: str, line: str):
    return lambda text: text.replace(f"[{section}]\n", f"[{section}]\n{line}\n", 1)


def _append(extra: str):
    return lambda text: text + "\n" + extra


CASES = [
    ("ik_tol", _append("[fit]\nik_tol = 1e300\n"), "[fit] ik_tol must be in (0, 0.01]"),
    ("velocity-tiny", _in("robot", "velocity_limits = 1e-300"),
     "[robot] velocity_limits.turn must be a number in [0.001, 10000] rad/s"),
    ("acceleration-huge", _in("robot", "acceleration_limits = { turn = 1, lift = 1, twist = 1, bend = 1e300 }"),
     "acceleration_limits.bend"),
    ("memory", _in("lpa", "memory_limit_gb = 1e300"), "[lpa] memory_limit_gb must be in (0, 1e+06]"),
    ("zero-matrix", lambda t: t.replace(MAPPING, ZERO), "same robot posture"),
    ("huge-matrix", lambda t: t.replace("[0, -1, 0, 0, 0]", "[0, -1e300, 0, 0, 0]"),
     "matrix[0][1] must be in [-100, 100]"),
    ("perm-repeat", lambda t: t.replace(MAPPING, "[posture_mapping]\npermutation = [1, 1, 2, 3]\n"),
     "repeats a teacher joint"),
    ("perm-zero-sign", lambda t: t.replace(
        MAPPING, "[posture_mapping]\npermutation = [1, 0, 2, 3]\nsigns = [1, 0, 1, 1]\n"),
     "signs [1.0, 0.0, 1.0, 1.0] has a 0"),
    ("home-100-rad", lambda t: t.replace("human = [0.3, 0.2, -0.5, 1.2]", "human = [100, 0.2, -0.5, 1.2]"),
     "[home] human[0]"),
    ("alpha_z", _append("[dmp]\nalpha_z = 1e300\n"), "[dmp] alpha_z must be in (0, 10000]"),
]  # fmt: skip


@pytest.mark.parametrize(("edit", "needle"), [c[1:] for c in CASES], ids=[c[0] for c in CASES])
def test_absurd_value_is_named(workdir, cli, edit, needle):
    cfg = workdir / "bad.toml"
    cfg.write_text(edit(BASE))
    assert cfg.read_text() != BASE
    before = snapshot(workdir)
    res = cli("fit", "--robot-data", workdir / "babble.csv", "--config", cfg,
              "--demos", workdir / "demo.csv", "-o", workdir / "m2.npz", "--quiet")  # fmt: skip
    assert_user_error(res, "bad.toml", needle)
    assert snapshot(workdir) == before


def test_stretch_to_absurd_limits_is_refused(teach_files):
    from lpalfd.exceptions import ResourceLimitError
    from lpalfd.teach.controller import controller_trajectory
    from lpalfd.transfer.skill import Skill

    skill = Skill.load(teach_files / "skill.json")
    t, q = skill.rollout()
    ok = controller_trajectory(skill, t, q, velocity_limits=0.05, respect=True)
    assert ok.check.factor > 1 and ok.t[-1] > t[-1]
    with pytest.raises(ResourceLimitError, match=r"stretched x.*exceeds the limit of 86_400 s"):
        controller_trajectory(skill, t, q, velocity_limits=1e-300, respect=True)


def test_demo_in_milliseconds_refused(workdir, cli):
    """t in ms (dt = 10 "s") was a skill 1000x too slow, exit 0."""
    write_demo(workdir / "ms.csv", demo_points(), dt=10.0)
    before = snapshot(workdir)
    res = cli("transfer", workdir / "model.npz", workdir / "ms.csv", "-o", workdir / "s2.json")
    assert_user_error(res, "ms.csv", "sampling period of 10 s", "milliseconds?")
    assert snapshot(workdir) == before
