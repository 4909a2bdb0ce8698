"""Every command of docs/teach-your-robot.md runs as written, from the examples/ folder
its code block starts in (``cd examples/...``)."""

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


def _blocks() -> list[tuple[str, list[str]]]:
    """(example folder, its `lpalfd ...` lines) of every sh block that runs commands."""
    out = []
    for block in re.findall(r"```sh\n(.*?)```", DOC.read_text(encoding="utf-8"), flags=re.S):
        lines = [ln.strip() for ln in block.splitlines()]
        cmds = [ln for ln in lines if ln.startswith("lpalfd ")]
        if cmds:
            assert lines[0].startswith("cd examples/"), (
                f"commands must say where they run: {lines[0]}"
            )
            out.append((lines[0].removeprefix("cd "), cmds))
    return out


def _commands() -> list[str]:
    return [c for _, cmds in _blocks() for c in cmds]


def test_every_command_of_the_guide_runs(tmp_path, monkeypatch, capsys) -> None:
    blocks = _blocks()
    assert len(_commands()) >= 24 and len(blocks) >= 3
    for folder, commands in blocks:
        work = tmp_path / Path(folder).name
        shutil.copytree(ROOT / folder, work)
        monkeypatch.chdir(work)
        for cmd in commands:
            argv = shlex.split(cmd)[1:]
            if argv[0] in ("fit", "transfer"):
                argv.append("--quiet")
            code = main(argv)
            out = capsys.readouterr()
            assert code == 0, f"{folder}: {cmd}\n{out.err}"
            outputs = [argv[i + 1] for i, a in enumerate(argv) if a in ("-o", "--output")]
            for o in outputs:
                assert (work / o).is_file(), f"{cmd}: wrote no {o}"
            if argv[0] == "suggest-mapping":
                assert out.out.startswith("[posture_mapping]")
            if argv[0] == "rollout" and folder.endswith("ur5"):
                header = (work / outputs[0]).read_text().splitlines()[0]
                assert header.endswith("wrist_2_joint,wrist_3_joint"), header  # held joints


@pytest.mark.parametrize(("folder", "cmd"), [(f, c) for f, cs in _blocks() for c in cs])
def test_commands_name_only_files_of_the_example(folder, cmd) -> None:
    """The inputs a command names are in its example folder (or made by an earlier one)."""
    made = {"babble.csv", "model.npz", "skill.json", "teacher_babble.csv", "meka_babble.csv",
            "plan.csv", "planned.csv"}  # fmt: skip
    toks = shlex.split(cmd)
    for i, tok in enumerate(toks):
        if re.fullmatch(r"[\w.-]+\.(csv|toml|urdf|npz|json|bvh)", tok) and tok not in made:
            if toks[i - 1] not in ("-o", "--output", "--trajectory"):
                assert (ROOT / folder / tok).is_file(), f"{cmd}: {tok} is not in {folder}"


def test_the_guides_python_example_runs(tmp_path, monkeypatch, capsys) -> None:
    """The guide's Python API block, from examples/lanky after step 0 (the babbling)."""
    work = tmp_path / "lanky"
    shutil.copytree(EXAMPLE, work)
    monkeypatch.chdir(work)
    first = next(c for f, cs in _blocks() if f.endswith("lanky") for c in cs)
    assert main(shlex.split(first)[1:]) == 0  # simulate-babbling -> babble.csv
    code = re.findall(r"```python\n(.*?)```", DOC.read_text(encoding="utf-8"), flags=re.S)
    assert len(code) == 1
    exec(compile(code[0], "docs/teach-your-robot.md", "exec"), {"__name__": "guide"})
    assert (work / "skill.png").is_file() and (work / "model.npz").is_file()
    assert "mm (estimated)" in capsys.readouterr().out
