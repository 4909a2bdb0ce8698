"""The babbling box of the paper protocol: what the babbling covers and what it loses.

The paper gives no babbling range ("random robot poses ... generated around" the robot
home, "in the vicinity of the tasks to be performed"). For each robot and half-width
(0.6 / 0.8 / 1.0 rad) at N = 10,000 (the 26 letters, 0.2 m, placement seed 0, babbling
seed 0) this prints:

- the babbled samples whose teacher (human) IK does not converge: they give no
  correspondence and are dropped (Fig. 14's N counts babbled samples, not
  correspondences; README "Where we deviate" 23);
- the demonstrations lying wholly inside the babbled region (the policy of
  :func:`lpalfd.transfer.chain.coverage`) and the largest gap between a demonstration point
  and its nearest babbled sample (teacher frame).

``--write-docs`` writes the table into docs/reproducing-the-paper.md (block
``bench_babbling_box``) and README deviation 23's range; ``--check-docs`` compares
(about 15 s on 2 cores).
"""

from __future__ import annotations

import argparse
import os
import warnings
from pathlib import Path

import numpy as np

from _docblock import DocBlock, add_doc_args, publish
from lpalfd.correspondence.posture import PostureMapping
from lpalfd.experiments import runner
from lpalfd.experiments.setup import robot_setup
from lpalfd.kinematics import load_arm
from lpalfd.transfer.chain import coverage

DEFAULT_LETTERS = Path(__file__).resolve().parents[2] / "shared/data/2Dletters/2Dletters.npz"
SPREADS = (0.6, 0.8, 1.0)
N = 10_000


def measure(letters: str) -> list[dict]:
    """One row per (robot, half-width)."""
    cfg = runner.ExperimentConfig(letters_path=str(letters), progress=False)
    teacher = runner.make_teacher(runner.load_demos(cfg), cfg)
    demos = {f"{k} #{i}": p for k, v in teacher.points.items() for i, p in enumerate(v)}
    rows = []
    for robot in ("pr2", "meka"):
        for spread in SPREADS:
            s = robot_setup(teacher, load_arm(robot), PostureMapping.for_robot(robot), N,
                            spread=spread, random_state=cfg.babble_seed(0))  # fmt: skip
            with warnings.catch_warnings():
                warnings.simplefilter("ignore")
                rep = coverage(demos, s.correspondences.source[:, -3:], warn=False)
            inside = np.array([i for _, i in rep.values()])
            rows.append({
                "robot": robot,
                "spread": spread,
                "dropped": s.correspondences.n_dropped,
                "inside": float(np.mean(inside >= 1.0)),
                "gap_mm": 1000 * max(f for f, _ in rep.values()),
            })  # fmt: skip
    return rows


def table(rows: list[dict]) -> str:
    lines = [
        "| robot | half-width (rad) | babbled samples dropped (no teacher IK) "
        "| demonstrations wholly inside the babbled region | largest gap (mm) |",
        "|---|---|---|---|---|",
    ]
    for r in rows:
        lines.append(
            f"| {'PR2' if r['robot'] == 'pr2' else 'Meka'} | ±{r['spread']} "
            f"| {r['dropped']:,} of {N:,} ({r['dropped'] / N:.0%}) "
            f"| {r['inside']:.0%} | {r['gap_mm']:.1f} |"
        )
    return "\n".join(lines)


def dropped_range(rows: list[dict]) -> str:
    """README deviation 23: the share dropped at the chosen half-width and at the widest."""

    def share(spread: float) -> str:
        v = [r["dropped"] / N for r in rows if r["spread"] == spread]
        return f"{min(v):.0%}-{max(v):.0%}" if f"{min(v):.0%}" != f"{max(v):.0%}" else f"{v[0]:.0%}"

    return f"{share(SPREADS[0])} at ±{SPREADS[0]} rad, {share(SPREADS[-1])} at ±{SPREADS[-1]} rad"


def main(argv: list[str] | None = None) -> None:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--letters", default=os.environ.get("LPALFD_2DLETTERS", DEFAULT_LETTERS))
    add_doc_args(p)
    args = p.parse_args(argv)
    rows = measure(args.letters)
    bs = [
        DocBlock("docs/reproducing-the-paper.md", "bench_babbling_box", table(rows)),
        DocBlock("README.md", "bench_babbling_box:dropped", dropped_range(rows)),
    ]
    for b in bs:
        print(f"\n[{b.path}: {b.name}]\n{b.text}")
    raise SystemExit(publish(args, bs))


if __name__ == "__main__":
    main()
