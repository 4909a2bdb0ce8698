"""Every command of docs/teach-your-robot.md runs as written, from examples/lanky/."""

from __future__ import annotations

import re
import shlex
import shutil
from pathlib import Path

import pytest

from lpalfd.cli.main import main

ROOT = Path(__file__).resolve().parents[1]
DOC = ROOT / "docs" / "teach-your-robot.md"
EXAMPLE = ROOT / "examples" / "lanky"


def _commands() -> list[str]:
    """The `lpalfd ...` lines of the guide's first sh block (after `cd examples/lanky`)."""
    block = re.findall(r"```sh\n(.*?)```", DOC.read_text(encoding="utf-8"), flags=re.S)[0]
    lines = [ln.strip() for ln in block.splitlines()]
    assert lines[0] == "cd examples/lanky", "the guide's commands run from the example folder"
    return [ln for ln in lines if ln.startswith("lpalfd ")]


def test_every_command_of_the_guide_runs(tmp_path, monkeypatch, capsys) -> None:
    work = tmp_path / "lanky"
    shutil.copytree(EXAMPLE, work)
    monkeypatch.chdir(work)
    commands = _commands()
    assert len(commands) >= 15
    for cmd in commands:
        argv = shlex.split(cmd)[1:]
        if argv[0] in ("fit", "transfer"):
            argv.append("--quiet")
        code = main(argv)
        out = capsys.readouterr()
        assert code == 0, f"{cmd}\n{out.err}"
        outputs = [argv[i + 1] for i, a in enumerate(argv) if a in ("-o", "--output")]
        for o in outputs:
            assert (work / o).is_file(), f"{cmd}: wrote no {o}"
        if argv[0] == "suggest-mapping":
            assert out.out.startswith("[posture_mapping]")


@pytest.mark.parametrize("cmd", _commands())
def test_commands_name_only_files_of_the_example(cmd) -> None:
    """The inputs a command names are in examples/lanky (or made by an earlier command)."""
    made = {"babble.csv", "model.npz", "skill.json"}
    for tok in shlex.split(cmd):
        if re.fullmatch(r"[\w.-]+\.(csv|toml|urdf|npz|json)", tok) and tok not in made:
            prev = shlex.split(cmd)[shlex.split(cmd).index(tok) - 1]
            if prev not in ("-o", "--output"):
                assert (EXAMPLE / tok).is_file(), f"{cmd}: {tok} is not in examples/lanky"
