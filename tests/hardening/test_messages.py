"""Inputs that were read as something else, or errors that named nothing (issue 26,
"unclear" class): each is now one line naming the option, file or value."""

from __future__ import annotations

import subprocess
import sys
import textwrap
from pathlib import Path

import numpy as np
import pytest

from conftest import assert_user_error, demo_points, snapshot, write_demo

SRC = str(Path(__file__).parents[2] / "src")


@pytest.mark.parametrize(
    ("args", "needle"),
    [
        (["--duration", "1_0"], "--duration: expected a number"),
        (["--dt", "\u0660.\u0660\u0661"], "--dt: expected a number"),  # Arabic-Indic 0.01
        (["--duration", "\uff11"], "--duration: expected a number"),  # fullwidth 1
        (["--goal", "0.1,0_2,0,0"], "--goal: expected comma-separated numbers"),
    ],
    ids=["underscore", "arabic-indic", "fullwidth", "list-underscore"],
)
def test_cli_numbers_are_ascii(workdir, cli, args, needle):
    before = snapshot(workdir)
    rc, _out, err = cli("rollout", workdir / "skill.json", *args, "-o", workdir / "t.csv")
    assert rc == 2 and needle in err and "Traceback" not in err, err
    assert snapshot(workdir) == before


def test_integer_options_are_ascii(workdir, cli):
    rc, _out, err = cli("simulate-babbling", "--urdf", workdir / "arm.urdf", "--base", "base",
                        "--tip", "tool", "--config", workdir / "robot.toml", "-n", "4_00",
                        "-o", workdir / "b2.csv")  # fmt: skip
    assert rc == 2 and "expected an integer" in err, err
    assert not (workdir / "b2.csv").exists()


def test_output_with_a_trailing_slash(workdir, cli):
    """-o newdir/ wrote a file named newdir."""
    res = cli("rollout", workdir / "skill.json", "-o", f"{workdir / 'newdir'}/")
    assert_user_error(res, "newdir/", "ends with '/'")
    assert not (workdir / "newdir").exists()


@pytest.mark.parametrize(
    ("cell", "needle"),
    [("\u0661.5", "is not a number"), ("\uff10.5", "is not a number"), ("1_0", "is not a number")],
    ids=["arabic-indic", "fullwidth", "underscore"],
)
def test_csv_numbers_are_ascii(workdir, cli, cell, needle):
    pts = demo_points()
    write_demo(workdir / "d.csv", pts)
    lines = (workdir / "d.csv").read_text().splitlines()
    lines[5] = cell + lines[5][lines[5].index(",") :]
    (workdir / "d.csv").write_text("\n".join(lines) + "\n")
    res = cli("transfer", workdir / "model.npz", workdir / "d.csv", "-o", workdir / "s.json")
    assert_user_error(res, "d.csv", "line 6", needle)


@pytest.mark.parametrize("sep", [";", "\t"])
def test_other_separator_is_one_short_line(workdir, cli, sep):
    pts = demo_points()
    text = "t,x,y,z\n" + "".join(
        f"{i * 0.01:.2f},{p[0]:.5f},{p[1]:.5f},{p[2]:.5f}\n" for i, p in enumerate(pts)
    )
    (workdir / "semi.csv").write_text(text.replace(",", sep))
    res = cli("transfer", workdir / "model.npz", workdir / "semi.csv", "-o", workdir / "s.json")
    line = assert_user_error(res, "semi.csv", "line 1", "comma-separated")
    assert len(line) < 300, len(line)


def test_negative_random_state_names_it():
    from lpalfd.alignment import LocalProcrustesAnalysis
    from lpalfd.exceptions import DataError

    x = np.random.default_rng(0).random((40, 3))
    with pytest.raises(DataError, match="random_state must be a non-negative int"):
        LocalProcrustesAnalysis(random_state=-1).fit(x, x)


def test_warnings_of_the_process_are_one_line(tmp_path):
    """A warning no command wraps printed Python's two lines with a source path."""
    code = textwrap.dedent(
        """
        import argparse, sys, warnings
        import lpalfd.cli.main as m

        def build():
            p = argparse.ArgumentParser()
            p.set_defaults(command="x", func=lambda a: warnings.warn("two\\nlines", UserWarning))
            return p

        m.build_parser = build
        sys.argv = ["lpalfd"]
        sys.exit(m.run())
        """
    )
    env = {"PYTHONPATH": SRC, "PATH": "/usr/bin:/bin"}
    r = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, env=env)
    assert r.returncode == 0, r.stderr
    assert r.stderr == "lpalfd x: warning: two lines\n", r.stderr


@pytest.mark.parametrize("kind", ["mm", "degrees"])
def test_demo_units_hint(workdir, cli, kind):
    """A demo in mm failed as "cannot reach 403160 mm"; in degrees it was only "clipped"."""
    if kind == "mm":
        write_demo(workdir / "d.csv", demo_points() * 1000)
        needle = "look like millimetres"
    else:
        from lpalfd.kinematics.registry import load_arm

        human = load_arm("human")
        q = np.degrees(human.home + np.linspace(0, 0.3, 30)[:, None])
        t = np.arange(30) * 0.01
        cols = ",".join(["t", *human.joint_names])
        np.savetxt(workdir / "d.csv", np.column_stack([t, q]), delimiter=",", header=cols,
                   comments="")  # fmt: skip
        needle = "look like degrees"
    _rc, _out, err = cli("transfer", workdir / "model.npz", workdir / "d.csv", "-o",
                        workdir / "s.json")  # fmt: skip
    warning = [ln for ln in err.splitlines() if "warning:" in ln]
    assert warning and "d.csv" in warning[0] and needle in warning[0], err
    assert "Traceback" not in err


def test_constant_babbling_positions_name_the_file(workdir, cli):
    """Was "source points are degenerate (all the same point)", naming no file."""
    lines = (workdir / "babble.csv").read_text().splitlines()
    header = lines[0].split(",")
    ix = [header.index(c) for c in "xyz"]
    rows = []
    for ln in lines[1:]:
        cells = ln.split(",")
        for i in ix:
            cells[i] = "0.5"
        rows.append(",".join(cells))
    (workdir / "const.csv").write_text("\n".join([lines[0], *rows]) + "\n")
    res = cli("fit", "--robot-data", workdir / "const.csv", "--config", workdir / "robot.toml",
              "--demos", workdir / "demo.csv", "-o", workdir / "m2.npz", "--quiet")  # fmt: skip
    assert_user_error(res, "const.csv", "position columns ['x', 'y', 'z'] never change")
    assert not (workdir / "m2.npz").exists()
