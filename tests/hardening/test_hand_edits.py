"""Hand-edited skill files and a skill moved with its model (issue 26).

A skill.json edited by hand must not give a wrong trajectory with exit code 0: a held
joint that is also moving, an ``all_joints`` order that drops or repeats a column,
values of the wrong type. A skill's model is found beside the skill, not in the
current folder. The rollout's line says "stretched" only when it was.
"""

from __future__ import annotations

import json
import os
import shutil

import pytest

from conftest import assert_user_error, snapshot

JOINTS = ["turn", "lift", "twist", "bend"]


def _edit(key, value):
    def edit(doc):
        doc[key] = value

    return edit


def _demo(key, value):
    def edit(doc):
        doc["demonstrations"][0][key] = value

    return edit


CASES = [
    # silently wrong before (exit 0)
    ("fixed-is-moving", _edit("fixed_joints", {"turn": 0.5}), "fixed_joints 'turn' is a moving"),
    ("all-joints-one-name", _edit("all_joints", ["turn"]), "leaves out ['lift', 'twist', 'bend']"),
    ("all-joints-repeat", _edit("all_joints", [*JOINTS, "turn"]), "repeats ['turn']"),
    ("fixed-string-value", _edit("fixed_joints", {"grip": "0.5"}), "fixed_joints grip must be a number"),
    ("fixed-bool", _edit("fixed_joints", {"grip": True}), "fixed_joints grip must be a number"),
    ("version-true", _edit("version", True), "unsupported skill version True"),
    ("alignment-zero", _edit("alignment", [[0.0] * 4] * 4), "'alignment' must be an invertible"),
    # tracebacks before
    ("fixed-list", _edit("fixed_joints", ["grip", 0.5]), "'fixed_joints' must be an object"),
    ("fixed-text", _edit("fixed_joints", "grip=0.5"), "'fixed_joints' must be an object"),
    ("all-joints-unknown", _edit("all_joints", [*JOINTS, "grip"]), "names ['grip']"),
    ("all-joints-string", _edit("all_joints", "turn lift"), "'all_joints' must be a list"),
    ("limits-number", _edit("limits", 3), "'limits' must be an object"),
    ("limits-text", _edit("limits", "fast"), "'limits' must be an object"),
    ("limits-kind", _edit("limits", {"jerk": {"turn": 1}}), "unknown limits kind 'jerk'"),
    ("limits-joint", _edit("limits", {"velocity": {"grip": 1}}), "limits.velocity names 'grip'"),
    ("limits-zero", _edit("limits", {"velocity": {"turn": 0}}), "limits.velocity turn must be > 0"),
    ("limits-text-value", _edit("limits", {"velocity": {"turn": "1"}}), "must be a number"),
    ("no-demonstrations", _edit("demonstrations", []), "at least one demonstration"),
    ("error-text", _demo("estimated_error_m", "abc"), "estimated_error_m must be a number"),
    ("error-negative", _demo("estimated_error_max_m", -1.0), "estimated_error_max_m must be >= 0"),
]  # fmt: skip


@pytest.mark.parametrize(("edit", "needle"), [c[1:] for c in CASES], ids=[c[0] for c in CASES])
@pytest.mark.parametrize("command", ["rollout", "plot"])
def test_hand_edited_skill(workdir, cli, edit, needle, command):
    doc = json.loads((workdir / "skill.json").read_text())
    edit(doc)
    (workdir / "bad.json").write_text(json.dumps(doc))
    before = snapshot(workdir)
    out = workdir / ("traj.csv" if command == "rollout" else "fig.png")
    assert_user_error(cli(command, workdir / "bad.json", "-o", out), "bad.json", needle)
    assert snapshot(workdir) == before


def test_legal_order_and_held_joint_still_read(workdir, cli):
    doc = json.loads((workdir / "skill.json").read_text())
    doc["fixed_joints"] = {"grip": 0.25}
    doc["all_joints"] = ["grip", *reversed(JOINTS)]
    (workdir / "ok.json").write_text(json.dumps(doc))
    rc, _out, err = cli("rollout", workdir / "ok.json", "-o", workdir / "ok.csv")
    assert rc == 0, err
    header = (workdir / "ok.csv").read_text().splitlines()[0].split(",")
    assert header == ["t", "grip", *reversed(JOINTS)]


def test_model_is_found_beside_the_skill_not_in_the_current_folder(
    workdir, tmp_path_factory, cli, monkeypatch
):
    """cd B && lpalfd rollout ../A/skill.json --goal-xyz ... used B/model.npz."""
    a = workdir
    doc = json.loads((a / "skill.json").read_text())
    assert not os.path.isabs(doc["model"])  # written relative to the skill's folder
    assert (a / doc["model"]).resolve() == (a / "model.npz").resolve()
    b = tmp_path_factory.mktemp("B")
    (b / "model.npz").write_bytes(b"not a model: reading it is the bug")
    monkeypatch.chdir(b)
    rel = os.path.relpath(a / "skill.json", b)
    rc, out, err = cli("rollout", rel, "-o", b / "traj.csv")
    assert rc == 0, err
    assert "estimated" in out  # the estimate came from A's model
    # the skill moved without its model: said, not another model used
    shutil.move(a / "model.npz", a / "moved.npz")
    res = cli("rollout", rel, "--goal-xyz", "0.1,0,0.3", "-o", b / "t2.csv")
    assert_user_error(res, "model.npz not found", "--model")
    assert not (b / "t2.csv").exists()


def test_rollout_says_stretched_only_when_it_stretched(workdir, cli):
    doc = json.loads((workdir / "skill.json").read_text())
    doc["limits"] = {"velocity": dict.fromkeys(JOINTS, 0.05)}  # slow: every rollout exceeds it
    (workdir / "slow.json").write_text(json.dumps(doc))
    rc, out, _err = cli("rollout", workdir / "slow.json", "-o", workdir / "a.csv")
    assert rc == 0
    assert "(stretched x" not in out and "--respect-limits applies it" in out, out
    rc, out, _err = cli(
        "rollout", workdir / "slow.json", "--respect-limits", "-o", workdir / "b.csv"
    )
    assert rc == 0 and "stretched x" in out, out
