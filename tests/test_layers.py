"""The package's layers: a module imports only from lower layers (or its own subpackage).

Parsed from the source (every ``import`` statement, also those inside functions), so a
layering inversion fails here before anyone has to find it by reading.
"""

from __future__ import annotations

import ast
from pathlib import Path

SRC = Path(__file__).resolve().parents[1] / "src" / "lpalfd"

#: Lower number = lower layer. Subpackages of one rank must not import each other.
RANKS = {
    "exceptions": 0,
    "_checks": 1,
    "_lazy": 1,
    "taskspace": 1.5,  # lpalfd/taskspace/: above _checks, below every other subpackage
    "io": 2,
    "kinematics": 3,
    "alignment": 3,
    "skills": 3,
    "correspondence": 4,
    "data": 4,
    "transfer": 5,
    "teach": 6,
    "experiments": 6,
    "cli": 7,
    "": 8,  # lpalfd/__init__.py: the lazy top-level names
}


def _part(module: str) -> str:
    parts = module.split(".")
    return parts[1] if len(parts) > 1 else ""


def _imports(path: Path) -> list[tuple[int, str]]:
    out = []
    for node in ast.walk(ast.parse(path.read_text(encoding="utf-8"))):
        if isinstance(node, ast.ImportFrom) and node.level == 0 and node.module:
            names = [node.module]
            if node.module == "lpalfd":  # from lpalfd import transfer
                names = [f"lpalfd.{a.name}" for a in node.names]
            out += [(node.lineno, n) for n in names]
        elif isinstance(node, ast.Import):
            out += [(node.lineno, a.name) for a in node.names]
    return [(ln, n) for ln, n in out if n == "lpalfd" or n.startswith("lpalfd.")]


def _violations() -> list[str]:
    bad = []
    for f in sorted(SRC.rglob("*.py")):
        rel = f.relative_to(SRC.parent).with_suffix("")
        module = ".".join(rel.parts).removesuffix(".__init__")
        own = _part(module)
        assert own in RANKS, f"{module}: add its subpackage {own!r} to RANKS"
        for line, target in _imports(f):
            tgt = _part(target)
            if tgt == own or tgt not in RANKS:
                continue
            if RANKS[tgt] >= RANKS[own]:
                bad.append(
                    f"{f.relative_to(SRC.parent)}:{line}: {own or 'lpalfd'} imports {target}"
                )
    return bad


def test_no_layer_imports_a_higher_one() -> None:
    assert _violations() == []


def test_the_check_can_fail(tmp_path, monkeypatch) -> None:
    """An inversion planted in a copy of a module is reported."""
    pkg = tmp_path / "lpalfd"
    (pkg / "kinematics").mkdir(parents=True)
    (pkg / "kinematics" / "bad.py").write_text("from lpalfd.transfer.chain import trace\n")
    monkeypatch.setattr(__import__(__name__), "SRC", pkg)
    assert _violations() == ["lpalfd/kinematics/bad.py:1: kinematics imports lpalfd.transfer.chain"]
