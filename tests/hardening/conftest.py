"""Shared fixtures of the hardening tests: a tiny teach-your-robot set-up made once.

``teach_files`` simulates 400 babbling samples of the lanky test arm, fits a model and
transfers one short demonstration (a few seconds in all). Each test copies the files it
needs into its own folder (``workdir``) so it can check that a failing command leaves
every existing file byte for byte unchanged.
"""

from __future__ import annotations

import shutil
from collections.abc import Callable
from pathlib import Path

import numpy as np
import pytest

from lpalfd.cli.main import main

FIXTURES = Path(__file__).parents[1] / "fixtures"
LANKY_URDF = FIXTURES / "lanky_arm.urdf"
LANKY_TOML = FIXTURES / "lanky.toml"


def demo_points(n: int = 40) -> np.ndarray:
    """A short S-shaped letter around the human arm's hand at home (human frame)."""
    from lpalfd.kinematics.registry import load_arm

    human = load_arm("human")
    centre = human.fk(human.home[None, :])[0]
    s = np.linspace(0, 1, n)
    return centre + np.column_stack([np.zeros_like(s), 0.06 * np.sin(2 * np.pi * s), 0.1 - 0.2 * s])


def write_demo(path: Path, pts: np.ndarray, dt: float = 0.01) -> Path:
    t = np.arange(len(pts)) * dt
    np.savetxt(path, np.column_stack([t, pts]), delimiter=",", header="t,x,y,z", comments="")
    return path


@pytest.fixture(scope="session")
def teach_files(tmp_path_factory: pytest.TempPathFactory) -> Path:
    """babble.csv, demo.csv, robot.toml, arm.urdf, model.npz, skill.json, traj.csv."""
    d = tmp_path_factory.mktemp("teach")
    shutil.copy(LANKY_TOML, d / "robot.toml")
    shutil.copy(LANKY_URDF, d / "arm.urdf")
    write_demo(d / "demo.csv", demo_points())
    run = [
        ["simulate-babbling", "--urdf", d / "arm.urdf", "--base", "base", "--tip", "tool",
         "--config", d / "robot.toml", "-n", "400", "-o", d / "babble.csv"],
        ["fit", "--robot-data", d / "babble.csv", "--config", d / "robot.toml",
         "--demos", d / "demo.csv", "-o", d / "model.npz", "--quiet"],
        ["transfer", d / "model.npz", d / "demo.csv", "-o", d / "skill.json", "--quiet"],
        ["rollout", d / "skill.json", "-o", d / "traj.csv"],
    ]  # fmt: skip
    for args in run:
        assert main([str(a) for a in args]) == 0, args
    return d


@pytest.fixture
def workdir(teach_files: Path, tmp_path: Path) -> Path:
    """A private copy of the teach files."""
    for p in teach_files.iterdir():
        shutil.copy(p, tmp_path / p.name)
    return tmp_path


def snapshot(folder: Path) -> dict[str, bytes]:
    """Every file under ``folder`` (relative name -> bytes)."""
    return {
        str(p.relative_to(folder)): p.read_bytes()
        for p in sorted(folder.rglob("*"))
        if p.is_file() and not p.is_symlink()
    }


@pytest.fixture
def cli(capsys: pytest.CaptureFixture[str]) -> Callable[..., tuple[int, str, str]]:
    """Run ``lpalfd ARGS`` in-process: (exit code, stdout, stderr)."""

    def run(*args: object) -> tuple[int, str, str]:
        capsys.readouterr()
        try:
            rc = main([str(a) for a in args])
        except SystemExit as exc:  # argparse
            rc = int(exc.code or 0)
        out, err = capsys.readouterr()
        return rc, out, err

    return run


def assert_user_error(result: tuple[int, str, str], *needles: str) -> str:
    """Exit code 2, one line on stderr (no traceback) containing every needle."""
    rc, _out, err = result
    lines = [ln for ln in err.splitlines() if ln.strip() and "warning:" not in ln]
    assert rc == 2, err
    assert "Traceback" not in err, err
    assert len(lines) == 1, err
    for n in needles:
        assert n in lines[0], (n, lines[0])
    return lines[0]
