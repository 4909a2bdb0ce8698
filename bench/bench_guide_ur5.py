"""The numbers of docs/teach-your-robot.md's UR5 worked example, from the commands (issue 25).

Runs the guide's UR5 commands in a copy of ``examples/ur5`` with N = 3,000 babbling
samples (the guide's own block uses 1,500 to keep its test fast; the prose quotes
3,000), through the CLI in-process, and prints what the guide quotes: the chosen
mapping's margin over the runner-up and its residual (``fit``'s mapping search), and
the estimated error and the LPA's before refinement (``transfer``). About 10-20 s on
2 cores.

``--write-docs`` writes them into the guide's inline blocks ``ur5_example:*``,
``--check-docs`` fails when one differs (bench/_docblock.py).

Usage::

    python bench/bench_guide_ur5.py [--n 3000] [--write-docs | --check-docs]
"""

from __future__ import annotations

import argparse
import contextlib
import io
import os
import re
import shutil
import tempfile
from pathlib import Path

from _docblock import REPO, DocBlock, add_doc_args, publish
from lpalfd.cli.main import main as lpalfd

GUIDE = "docs/teach-your-robot.md"


def run(n: int) -> dict[str, str]:
    """The printed values the guide quotes, as printed."""
    with tempfile.TemporaryDirectory() as tmp:
        work = Path(tmp) / "ur5"
        shutil.copytree(REPO / "examples" / "ur5", work)
        old = Path.cwd()
        os.chdir(work)
        out = io.StringIO()
        try:
            with contextlib.redirect_stdout(out), contextlib.redirect_stderr(out):
                for cmd in (
                    "simulate-babbling --urdf arm.urdf --base base_link --tip wrist_3_link "
                    f"--config robot.toml -n {n} -o babble.csv",
                    "fit --robot-data babble.csv --config robot.toml --demos demo1.csv "
                    "-o model.npz --quiet",
                    "transfer model.npz demo1.csv -o skill.json --quiet",
                ):
                    if lpalfd(cmd.split()) != 0:
                        raise SystemExit(f"lpalfd {cmd} failed:\n{out.getvalue()}")
        finally:
            os.chdir(old)
    text = out.getvalue()

    def find(pattern: str) -> str:
        m = re.search(pattern, text)
        if m is None:
            raise SystemExit(f"not in the output: {pattern!r}\n{text}")
        return m.group(1)

    return {
        "margin": find(r"the runner-up scores ([\d.]+)% worse"),
        "residual": find(r"#1 \(chosen\): score [\d.]+ \(residual [\d.]+ mm = ([\d.]+)% of"),
        "estimate": find(r"estimated error ([\d.e-]+ mm) mean"),
        "lpa": find(r"LPA alone ([\d.]+ mm) before refinement"),
    }


def main(argv: list[str] | None = None) -> None:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--n", type=int, default=3000)
    add_doc_args(p)
    args = p.parse_args(argv)
    v = run(args.n)
    print(
        f"UR5, N = {args.n}: margin {v['margin']} %, residual {v['residual']} % of the "
        f"spread; estimated error {v['estimate']} (LPA alone {v['lpa']})"
    )
    blocks = [
        DocBlock(GUIDE, "ur5_example:margin", f"{float(v['margin']):.0f} %"),
        DocBlock(GUIDE, "ur5_example:residual", f"{float(v['residual']):.0f} %"),
        DocBlock(GUIDE, "ur5_example:transfer", f"{v['estimate']} (LPA alone: {v['lpa']})"),
    ]
    raise SystemExit(publish(args, blocks) if args.n == 3000 else 0)


if __name__ == "__main__":
    main()
