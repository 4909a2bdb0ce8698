"""Benchmark of the two DMP forms: Eq. (16) as printed vs. the span-scaled forcing term.

``scaling="none"`` is the paper's Eq. (16) (no factor on the forcing term);
``scaling="span"`` multiplies it by ``g - y0`` in every dimension whose span is at least
5 % of its range (Ijspeert et al. 2013). Measured, for both forms:

1. **reproduction** on the 2Dletters (26 letters x 5 demos, scaled to 0.2 m tall): a DMP
   fitted on a letter's demo 1 reproduces it (its own start, goal, duration);
2. **leave-one-out** (a new goal the data itself gives): fit on 4 demos, roll out with the
   5th's start, goal and duration, compare with the 5th (5 folds per letter);
3. **goal moved by 5 cm** (8 directions): the DMP fitted on demo 1 is rolled out
   with demo 1's goal moved by 5 cm. The reference is demo 1 with the move blended in
   by a minimum-jerk ramp (the same shape, ending at the new goal); also the goal error
   and the path-length ratio (how much the shape is blown up or shrunk);
4. **rest-to-rest curve** (minimum jerk, 0.3 m, 2-D with a 0.1 m side bump), goal moved
   by 5 cm in 8 directions: reference the minimum-jerk curve with the same bump to the
   new goal (the case the span scaling is designed for), and a new duration (x2);
5. **encoding error on the paper's routes**: ``run_pipeline`` (LPA and the IK baseline)
   on the Meka and the PR2 at N = 5,000 (``--skip-pipeline`` to leave it out).

Usage::

    python bench/bench_dmp_forms.py [--letters PATH] [--n 5000] [--seeds 0] [--skip-pipeline]
    python bench/bench_dmp_forms.py --write-docs | --check-docs

``--write-docs`` writes the three tables into docs/dmp-forms.md (blocks
``bench_dmp_forms:letters``, ``:rest``, ``:routes``; with ``--skip-pipeline`` the first
two), ``--check-docs`` fails when one differs (bench/_docblock.py). The rest-to-rest
table takes a second: ``tests/test_docs_generated.py`` checks it in the test suite.
"""

from __future__ import annotations

import argparse
import os
import time
import warnings
from pathlib import Path

import numpy as np

from _docblock import DocBlock, add_doc_args, publish
from lpalfd.data.letters import load_2dletters
from lpalfd.skills.dmp import DMP

DEFAULT_LETTERS = Path(__file__).resolve().parents[2] / "shared/data/2Dletters/2Dletters.npz"
FORMS = ("none", "span")
DT = 0.01
SIZE = 0.2
MOVE = 0.05
N_DIRS = 8
DOC = "docs/dmp-forms.md"
FORM_TITLES = {"none": "Eq. (16) (`none`)", "span": "span"}


def _bold_min(values: dict[str, float], text: dict[str, str]) -> dict[str, str]:
    """``text`` with the form of the lower value in bold (the docs mark the better form)."""
    best = min(values, key=values.__getitem__)
    return {k: f"**{t}**" if k == best else t for k, t in text.items()}


def letters_block(rows: dict[str, dict[str, float]]) -> DocBlock:
    loo = _bold_min({f: r["loo"] for f, r in rows.items()},
                    {f: f"{r['loo'] * 1e3:.2f}" for f, r in rows.items()})  # fmt: skip
    mv = _bold_min({f: r["move"] for f, r in rows.items()},
                   {f: f"{r['move'] * 1e3:.2f}" for f, r in rows.items()})  # fmt: skip
    lines = [
        "| form | reproduction [mm] | leave-one-out [mm] | goal + 5 cm: shape error [mm] (max) "
        "| goal error [mm] | path-length ratio |",
        "|---|---|---|---|---|---|",
    ]
    for f, r in rows.items():
        lines.append(
            f"| {FORM_TITLES[f]} | {r['repro'] * 1e3:.3f} | {loo[f]} | {mv[f]} "
            f"({r['move_max'] * 1e3:.1f}) | {r['goal'] * 1e3:.3f} "
            f"| {r['len_lo']:.2f}-{r['len_hi']:.2f} |"
        )
    return DocBlock(DOC, "bench_dmp_forms:letters", "\n".join(lines))


def rest_block(rows: dict[str, dict[str, float]]) -> DocBlock:
    mv = _bold_min({f: r["move"] for f, r in rows.items()},
                   {f: f"{r['move'] * 1e3:.2f}" for f, r in rows.items()})  # fmt: skip
    lines = [
        "| form | reproduction [mm] | goal + 5 cm error [mm] (max) | duration x2 error [mm] |",
        "|---|---|---|---|",
    ]
    for f, r in rows.items():
        lines.append(
            f"| {FORM_TITLES[f]} | {r['repro'] * 1e3:.3f} | {mv[f]} ({r['move_max'] * 1e3:.2f}) "
            f"| {r['slow'] * 1e3:.3f} |"
        )
    return DocBlock(DOC, "bench_dmp_forms:rest", "\n".join(lines))


def routes_block(rows: dict[tuple[str, str], list[float]]) -> DocBlock:
    lines = [
        "| robot | form | LPA encoding [mm] | IK-baseline encoding [mm] |",
        "|---|---|---|---|",
    ]
    for robot in dict.fromkeys(r for r, _ in rows):
        per = {f: rows[(robot, f)] for f in FORMS}
        lpa = _bold_min({f: v[0] for f, v in per.items()},
                        {f: f"{v[0] * 1e3:.2f}" for f, v in per.items()})  # fmt: skip
        ik = _bold_min({f: v[1] for f, v in per.items()},
                       {f: f"{v[1] * 1e3:.2f}" for f, v in per.items()})  # fmt: skip
        name = {"pr2": "PR2", "meka": "Meka"}[robot]
        for f in FORMS:
            lines.append(f"| {name} | {FORM_TITLES[f]} | {lpa[f]} | {ik[f]} |")
    return DocBlock(DOC, "bench_dmp_forms:routes", "\n".join(lines))


def _scaled_letters(path: str) -> dict[str, list[np.ndarray]]:
    """Letters in metres, 0.2 m tall (as the pipeline places them), centred per letter."""
    raw = load_2dletters(path, n_demos=5)
    out = {}
    for k, demos in raw.items():
        allp = np.vstack(demos)
        s = SIZE / max(np.ptp(allp[:, 1]), 1e-12)
        c = allp.mean(axis=0)
        out[k] = [(d - c) * s for d in demos]
    return out


def _mj(n: int) -> np.ndarray:
    s = np.linspace(0.0, 1.0, n)
    return 10 * s**3 - 15 * s**4 + 6 * s**5


def _dist(a: np.ndarray, b: np.ndarray) -> float:
    n = min(len(a), len(b))
    return float(np.mean(np.linalg.norm(a[:n] - b[:n], axis=1)))


def _path_len(y: np.ndarray) -> float:
    return float(np.sum(np.linalg.norm(np.diff(y, axis=0), axis=1)))


def _roll(dmp: DMP, y0: np.ndarray, g: np.ndarray, tau: float) -> np.ndarray:
    return dmp.rollout(start=y0, goal=g, duration=tau, dt=DT, max_substep=DT).y


def letters_table(letters: dict[str, list[np.ndarray]], form: str) -> dict[str, float]:
    repro, loo, mv, mv_goal, mv_len = [], [], [], [], []
    dirs = [np.array([np.cos(a), np.sin(a)]) for a in np.arange(N_DIRS) * 2 * np.pi / N_DIRS]
    for demos in letters.values():
        d0 = demos[0]
        dmp = DMP(50, scaling=form).fit(d0, DT)
        tau = (len(d0) - 1) * DT
        repro.append(_dist(_roll(dmp, d0[0], d0[-1], tau), d0))
        for i in range(len(demos)):
            rest = [d for j, d in enumerate(demos) if j != i]
            m = DMP(50, scaling=form).fit(rest, DT)
            di = demos[i]
            loo.append(_dist(_roll(m, di[0], di[-1], (len(di) - 1) * DT), di))
        ramp = _mj(len(d0))[:, None]
        for u in dirs:
            g = d0[-1] + MOVE * u
            y = _roll(dmp, d0[0], g, tau)
            mv.append(_dist(y, d0 + ramp * MOVE * u))
            mv_goal.append(float(np.linalg.norm(y[-1] - g)))
            mv_len.append(_path_len(y) / _path_len(d0))
    return {
        "repro": float(np.mean(repro)),
        "loo": float(np.mean(loo)),
        "move": float(np.mean(mv)),
        "move_max": float(np.max(mv)),
        "goal": float(np.mean(mv_goal)),
        "len_lo": float(np.min(mv_len)),
        "len_hi": float(np.max(mv_len)),
    }


def rest_to_rest_table(form: str) -> dict[str, float]:
    n = 200
    s = _mj(n)
    y0 = np.zeros(2)

    def curve(g: np.ndarray) -> np.ndarray:
        # straight minimum-jerk line to g plus a 0.1 m bump normal to it
        d = g - y0
        normal = np.array([-d[1], d[0]]) / np.linalg.norm(d)
        return y0 + s[:, None] * d + 0.1 * np.sin(np.pi * s)[:, None] * normal

    g0 = np.array([0.3, 0.0])
    demo = curve(g0)
    dmp = DMP(50, scaling=form).fit(demo, DT)
    tau = (n - 1) * DT
    repro = _dist(_roll(dmp, y0, g0, tau), demo)
    mv = []
    for a in np.arange(N_DIRS) * 2 * np.pi / N_DIRS:
        g = g0 + MOVE * np.array([np.cos(a), np.sin(a)])
        mv.append(_dist(_roll(dmp, y0, g, tau), curve(g)))
    slow = dmp.rollout(start=y0, goal=g0, duration=2 * tau, dt=2 * DT, max_substep=DT).y
    return {
        "repro": repro,
        "move": float(np.mean(mv)),
        "move_max": float(np.max(mv)),
        "slow": _dist(slow, demo),
    }


def pipeline_table(path: str, n: int, seeds: list[int]) -> dict[tuple[str, str], list[float]]:
    from lpalfd.experiments.pipeline import PipelineConfig, run_pipeline

    letters = load_2dletters(path, n_demos=5)
    out: dict[tuple[str, str], list[float]] = {}
    n_min = {"pr2": 15, "meka": 12}
    for robot in ("meka", "pr2"):
        for form in FORMS:
            lpa, ik = [], []
            for seed in seeds:
                cfg = PipelineConfig(
                    robot=robot,
                    mapping="lpa",
                    n_samples=n,
                    seed=seed,
                    lpa_params={"n_min": n_min[robot]},
                    dmp_params={"scaling": form},
                )
                t0 = time.perf_counter()
                res = run_pipeline(letters, cfg)
                assert res.baseline is not None
                lpa.append(res.result.encoding_error_mean)
                ik.append(res.baseline.encoding_error_mean)
                print(
                    f"  {robot} {form:4s} seed {seed}: LPA enc {lpa[-1] * 1e3:.2f} mm, "
                    f"IK enc {ik[-1] * 1e3:.2f} mm ({time.perf_counter() - t0:.1f} s)",
                    flush=True,
                )
            out[(robot, form)] = [float(np.mean(lpa)), float(np.mean(ik))]
    return out


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--letters", default=os.environ.get("LPALFD_2DLETTERS", DEFAULT_LETTERS))
    parser.add_argument("--n", type=int, default=5000)
    parser.add_argument("--seeds", type=int, nargs="+", default=[0])
    parser.add_argument("--skip-pipeline", action="store_true")
    add_doc_args(parser)
    args = parser.parse_args()
    if (args.write_docs or args.check_docs) and (args.n != 5000 or args.seeds != [0]):
        raise SystemExit("--write-docs / --check-docs: the docs show N = 5000, seed 0")
    blocks = []
    warnings.simplefilter("ignore")
    letters = _scaled_letters(args.letters)

    print("2Dletters, 26 letters x 5 demos, 0.2 m tall; errors: mean distance, mm")
    hdr = (
        "form  reproduction  leave-one-out  goal+5cm: shape err (max)  goal err  path-length ratio"
    )
    print(hdr)
    print("-" * len(hdr))
    rows = {}
    for form in FORMS:
        r = rows[form] = letters_table(letters, form)
        print(
            f"{form:4s}  {r['repro'] * 1e3:12.3f}  {r['loo'] * 1e3:13.2f}  "
            f"{r['move'] * 1e3:14.2f} ({r['move_max'] * 1e3:6.1f})  {r['goal'] * 1e3:8.3f}  "
            f"{r['len_lo']:.2f}-{r['len_hi']:.2f}"
        )
    blocks.append(letters_block(rows))
    print()
    print("rest-to-rest minimum-jerk curve (0.3 m + 0.1 m bump); mm")
    hdr = "form  reproduction  goal+5cm err (max)  duration x2 err"
    print(hdr)
    print("-" * len(hdr))
    rest = {}
    for form in FORMS:
        r = rest[form] = rest_to_rest_table(form)
        print(
            f"{form:4s}  {r['repro'] * 1e3:12.3f}  {r['move'] * 1e3:9.2f} ({r['move_max'] * 1e3:5.2f})"
            f"  {r['slow'] * 1e3:15.3f}"
        )
    blocks.append(rest_block(rest))
    if args.skip_pipeline:
        raise SystemExit(publish(args, blocks))
    print()
    print(
        f"encoding error on the paper's routes (run_pipeline, LPA, N = {args.n}, seeds {args.seeds})"
    )
    rows = pipeline_table(args.letters, args.n, args.seeds)
    hdr = "robot  form  LPA enc [mm]  IK-baseline enc [mm]"
    print(hdr)
    print("-" * len(hdr))
    for (robot, form), (lpa, ik) in rows.items():
        print(f"{robot:5s}  {form:4s}  {lpa * 1e3:12.2f}  {ik * 1e3:20.2f}")
    blocks.append(routes_block(rows))
    raise SystemExit(publish(args, blocks))


if __name__ == "__main__":
    main()
