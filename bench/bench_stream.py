"""Issue 28 measured: live retargeting against the offline transfer, on simulated public arms.

For each clip x arm (Panda, UR5, xArm7 of ``bench/public_arms.py``; pinocchio FK on the
URDF is the oracle), in a fresh directory:

1. the clip read as ``bench/bench_real_clips.py`` reads it (the real recordings of
   ``/work/realclips`` and the Bandai take), or a synthetic letter (LASA ``GShape``, 0.15 m,
   in the human's frontal plane around the hand at home, 3 s at 120 Hz: a position
   stream);
2. babbling simulated from the URDF around the clip's median posture, a ``robot.toml``
   with ``velocity_limits`` / ``acceleration_limits`` (``--vel`` / ``--acc``), fit and the
   OFFLINE transfer (``lpalfd.teach.workflow``: refined, the default);
3. the same frames replayed causally through :class:`lpalfd.transfer.retarget.Retargeter`
   (the API) on one core (``os.sched_setaffinity``), at the clip's own time stamps:

   * ``lat`` median / p99 / max per frame (ms, the API's own ``latency_s``, wall clock)
     and ``cpu`` median / p99 (ms, the thread's CPU time: what the frame costs when the
     machine is shared); ``evals`` mean / p99: the refinement's learned-model
     evaluations per frame (``Command.info["model_evals"]``: the cost independent of the
     machine's load; terminal table only);
   * ``e_s`` / ``e_o``: mean TRUE task-space error (mm) of the stream and of the offline
     transfer after the first second, against the offline target path; ``|de|`` the
     largest per-frame difference of the two (issue 28: <= 1 mm) and ``de`` their mean
     difference ``e_s - e_o`` (signed: below 0 the stream is the closer); ``reach%`` the
     share of those frames whose target the offline transfer reaches (its own estimate
     <= 1 mm, the refinement's ``reach_tol``) and ``|de| r`` the largest per-frame
     difference over them; ``worse``: frames where the stream misses by more than 1 mm
     more than the offline transfer; ``dq``: the largest joint difference (rad) to the
     offline trajectory after the first second;
   * ``v/vmax``, ``a/amax``: the stream's largest velocity and acceleration over the
     limits (<= 1 by construction); ``off v``, ``off a``: the offline trajectory's
     (above 1: the offline transfer is not executable at these limits, and the stream,
     which is, must differ); ``lim%``: share of frames the limits held back;
   * ``unrel%``: frames flagged outside the babbled region;
4. ``lpalfd stream model.npz --replay clip`` as a subprocess, frames at 120 Hz
   (``--speed`` = 120 x the clip's period): ``drop`` frames dropped, ``cli lat`` median /
   p99 / max (ms, from a frame's due time to its command written), and ``=api`` whether
   its commands equal the API's.

With ``--plan M`` the model is fitted on the first round and a planned round of M postures
(``lpalfd plan-babbling``'s API, the robot's positions there by the URDF's FK), as
``bench_real_clips.py --plan`` does: the clip's postures are then babbled, and the
comparison is not dominated by targets neither transfer can reach.

Usage::

    python bench/bench_stream.py                  # letter + 4 real clips x 3 arms
    python bench/bench_stream.py --quick          # letter + cmu_02_01 on the Panda
    python bench/bench_stream.py --clips-only letter tennis_c3d --arms ur5
    python bench/bench_stream.py --long 60 --arms panda   # 60 s at 120 Hz through the CLI
    python bench/bench_stream.py --no-limits --no-cli   # no limits
    python bench/bench_stream.py --no-limits --no-cli --plan 5000   # + a planned round
    python bench/bench_stream.py --from run.json --write-docs   # a kept run's docs table

The docs tables (docs/benchmarks.md, blocks ``bench_stream:limits``, ``:nolimits``,
``:plan``, ``:long``) are written by ``--write-docs`` (or ``--from JSON --write-docs``);
``--check-docs`` compares all but the latency columns, which differ on every run.
"""

from __future__ import annotations

import argparse
import json
import os
import shutil
import subprocess
import sys
import tempfile
import time
import warnings
from pathlib import Path
from typing import Any

import numpy as np

sys.path.insert(0, os.path.dirname(os.path.abspath(__file__)))

from _docblock import DocBlock, add_doc_args, publish
from bench_real_clips import CLIPS, _clip_path, _with_limits, read_clip
from bench_user_chain import Robot, _toml
from lpalfd.io.tables import Demo, write_csv
from lpalfd.teach import workflow as tw
from lpalfd.transfer.refine import DEFAULT_REACH_TOL as REACH_TOL
from lpalfd.transfer.retarget import Retargeter

ARM_NAMES = ("panda", "ur5", "xarm7")
DEFAULT_CLIPS = ("letter", "bandai_bvh", "cmu_02_01", "cmu_05_06", "tennis_c3d")
CLI_RATE = 120.0


def _letter() -> Demo:
    from lpalfd.data.letters import load_lasa
    from lpalfd.kinematics.registry import load_arm

    d = load_lasa(["GShape"], n_demos=1)["GShape"][0]
    n = 360  # 3 s at 120 Hz
    d = d[np.linspace(0, d.shape[0] - 1, n).round().astype(int)]
    d = (d - d.mean(axis=0)) / np.ptp(d, axis=0).max() * 0.15
    human = load_arm("human")
    centre = human.fk(human.home[None])[0]
    pts = centre + np.column_stack([np.zeros(n), d[:, 0], d[:, 1]])
    return Demo("letter", np.arange(n) / 120.0, points=pts)


def _limits_toml(vel: float, acc: float) -> str:
    """robot.toml's [robot] header with the limits (none when ``vel`` is inf: --no-limits;
    the config refuses limits above 1e4)."""
    if not np.isfinite(vel):
        return "[robot]\n"
    return f"[robot]\nvelocity_limits = {vel}\nacceleration_limits = {acc}\n"


def _one_core() -> None:
    try:
        os.sched_setaffinity(0, {min(os.sched_getaffinity(0))})
    except (AttributeError, OSError):
        pass


def replay(
    r: Retargeter, t: np.ndarray, frames: Any
) -> tuple[list[Any], np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
    """``r.step`` over every frame: the commands, the thread's CPU time per frame (ms),
    each command's latency (ms), its model evaluations, and the joints ``(T, n)``."""
    cmds, cpu = [], []
    for tt, f in zip(t, frames, strict=True):
        c0 = time.thread_time()
        cmds.append(r.step(f, tt))
        cpu.append(time.thread_time() - c0)
    cpu_ms = np.array(cpu) * 1000
    lat = np.array([c.latency_s for c in cmds]) * 1000
    evals = np.array([c.info.get("model_evals", 0) for c in cmds], float)
    qs = np.array([c.q for c in cmds])
    return cmds, cpu_ms, lat, evals, qs


def run(key: str, arm: str, *, n: int, vel: float, acc: float, clips: Path, realdata: Path,
        cli: bool, plan: int = 0) -> dict[str, Any]:  # fmt: skip
    robot = Robot(arm)
    work = Path(tempfile.mkdtemp(prefix=f"bs_{key}_{arm}_"))
    row: dict[str, Any] = {"clip": key, "arm": arm, "n": n, "vel": vel, "acc": acc,
                           "plan": plan}  # fmt: skip
    try:
        if key == "letter":
            demo = _letter()
            from public_arms import HUMAN_HOME

            h_home = HUMAN_HOME.copy()
            clip_file = work / "letter.csv"
            write_csv(clip_file, ["t", "x", "y", "z"], np.column_stack([demo.t, demo.points]))
        else:
            clip = CLIPS[key]
            clip_file = _clip_path(clip, clips, realdata)
            proj, _, _ = read_clip(clip, clip_file, work)
            demo = proj.to_demo(key)
            h_home = np.median(proj.joints, axis=0)
        r_home = robot.arm.clip(robot.mapping.forward(h_home[None]))[0]
        q, x = tw.simulate_babbling(robot.arm, n, home=r_home, random_state=0)
        bab = work / "babble.csv"
        write_csv(bab, [*robot.joints, "x", "y", "z"], np.column_stack([q, x]))
        toml = _with_limits(_toml(robot, robot.mapping, h_home), robot).replace(
            "[robot]\n", _limits_toml(vel, acc), 1
        )
        (work / "robot.toml").write_text(toml)
        cfg = tw.load_config(work / "robot.toml")
        qb, xb, _ = tw.read_babbling(bab, cfg.joints)
        with warnings.catch_warnings():
            warnings.simplefilter("ignore")
            t0 = time.perf_counter()
            model = tw.fit_model(qb, xb, cfg, [demo], progress=False)
            if plan:
                from lpalfd.transfer.planning import plan_babbling

                q2 = plan_babbling(model, [demo], plan, random_state=0).q
                model = tw.fit_model(np.vstack([qb, q2]), np.vstack([xb, robot.arm.fk(q2)]),
                                     cfg, [demo], progress=False)  # fmt: skip
            row["t_fit_s"] = time.perf_counter() - t0
            skill = tw.transfer(model, [demo], progress=False)
        model.save(work / "model.npz")
        off = skill.demonstrations[0]
        frames = demo.points if demo.points is not None else demo.joints
        kind = "position" if demo.points is not None else "joints"
        t = np.asarray(demo.t, float)
        # 3. the API, causally, on one core
        r = Retargeter(model, input=kind)
        cmds, cpu_ms, lat, evals, qs = replay(r, t, frames)
        late = t - t[0] >= 1.0
        target = off.target_path
        e_s = np.linalg.norm(robot.oracle(qs) - target, axis=1)
        e_o = np.linalg.norm(robot.oracle(off.joints) - target, axis=1)
        vmax, amax = r.v_max, r.a_max

        def rates(q: np.ndarray) -> tuple[float, float]:
            dt = np.diff(t)[:, None]
            v = np.diff(q, axis=0) / dt
            a = np.diff(v, axis=0) / dt[1:]
            return float((np.abs(v) / vmax).max()), float((np.abs(a) / amax).max())

        qd = np.array([c.qd for c in cmds])
        de = (e_s - e_o)[late]
        reached = (np.linalg.norm(off.robot_path - target, axis=1) <= REACH_TOL)[late]
        row.update(
            de_mean=1000 * float(de.mean()), worse=int(np.sum(de > 1e-3)),
            reach=float(reached.mean()),
            de_reach=1000 * float(np.abs(de[reached]).max()) if reached.any() else float("nan"),
        )  # fmt: skip
        row.update(
            frames=int(t.size), duration_s=float(t[-1] - t[0]), period_s=float(np.median(np.diff(t))),
            kind=kind, lat_med=float(np.median(lat)), lat_p99=float(np.percentile(lat, 99)),
            lat_max=float(lat.max()), cpu_med=float(np.median(cpu_ms)),
            evals_mean=float(evals.mean()), evals_p99=float(np.percentile(evals, 99)),
            cpu_p99=float(np.percentile(cpu_ms, 99)), e_s=1000 * float(e_s[late].mean()),
            e_s_max=1000 * float(e_s[late].max()), e_o=1000 * float(e_o[late].mean()),
            de_max=1000 * float(np.abs(e_s - e_o)[late].max()),
            dq_max=float(np.abs(qs - off.joints)[late].max()),
            v_ratio=float((np.abs(qd) / vmax).max()),
            a_ratio=float((np.abs(np.diff(qd, axis=0)) / (amax * np.diff(t)[:, None])).max()),
            off_v=rates(off.joints)[0], off_a=rates(off.joints)[1],
            limited=float(np.mean([c.limited for c in cmds])),
            unreliable=float(np.mean([not c.reliable for c in cmds])),
            est_vs_true=1000 * float(np.abs(np.array([c.estimated_error_m for c in cmds])
                                            - np.linalg.norm(robot.oracle(qs) - np.array(
                                                [c.target for c in cmds]), axis=1)).max()),
        )  # fmt: skip
        if cli:
            speed = CLI_RATE * row["period_s"]
            exe = shutil.which("lpalfd")
            base = [exe] if exe else [sys.executable, "-m", "lpalfd.cli.main"]
            cmd = [*base, "stream", str(work / "model.npz"), "--replay", str(clip_file),
                   "--speed", repr(speed)]  # fmt: skip
            if key != "letter":
                cmd += ["--arm", CLIPS[key].arm]
                u = CLIPS[key].options.get("units")
                if u is not None:
                    cmd += ["--units", str(u)]
                for role, name in (CLIPS[key].options.get("joints") or {}).items():
                    cmd += ["--bvh-joint", f"{role}={name}"]
            p = subprocess.run(cmd, capture_output=True, text=True, check=False)
            if p.returncode != 0:
                row["cli_error"] = p.stderr.strip().splitlines()[-1:]
            else:
                out = [json.loads(line) for line in p.stdout.splitlines() if line.strip()]
                cl = np.array([o["latency_ms"] for o in out])
                row.update(cli_frames=len(out), cli_drop=int(t.size - len(out)),
                           cli_lat_med=float(np.median(cl)), cli_lat_p99=float(np.percentile(cl, 99)),
                           cli_lat_max=float(cl.max()))  # fmt: skip
                if len(out) == t.size:
                    qc = np.array([[o["positions"][j] for j in model.joints] for o in out])
                    row["cli_equal"] = bool(np.allclose(qc, qs, atol=1e-7))
    except Exception as exc:
        row["error"] = f"{type(exc).__name__}: {exc}"
    finally:
        shutil.rmtree(work, ignore_errors=True)
    return row


def long_replay(arm: str, seconds: float, *, n: int, vel: float, acc: float) -> dict[str, Any]:
    """``lpalfd stream --replay`` of the letter played forth and back for ``seconds`` at
    120 Hz (issue 28: no frame dropped over 60 s): frames dropped and latency."""
    robot = Robot(arm)
    work = Path(tempfile.mkdtemp(prefix=f"bs_long_{arm}_"))
    try:
        from public_arms import HUMAN_HOME

        demo = _letter()
        q, x = tw.simulate_babbling(robot.arm, n, home=robot.arm.clip(
            robot.mapping.forward(HUMAN_HOME[None]))[0], random_state=0)  # fmt: skip
        write_csv(work / "b.csv", [*robot.joints, "x", "y", "z"], np.column_stack([q, x]))
        toml = _with_limits(_toml(robot, robot.mapping, HUMAN_HOME), robot).replace(
            "[robot]\n", _limits_toml(vel, acc), 1
        )
        (work / "robot.toml").write_text(toml)
        cfg = tw.load_config(work / "robot.toml")
        qb, xb, _ = tw.read_babbling(work / "b.csv", cfg.joints)
        with warnings.catch_warnings():
            warnings.simplefilter("ignore")
            tw.fit_model(qb, xb, cfg, [demo], progress=False).save(work / "model.npz")
        assert demo.points is not None
        loop = np.vstack([demo.points, demo.points[::-1]])
        k = int(np.ceil(seconds * CLI_RATE / loop.shape[0]))
        pts = np.tile(loop, (k, 1))[: int(seconds * CLI_RATE)]
        t = np.arange(pts.shape[0]) / CLI_RATE
        write_csv(work / "long.csv", ["t", "x", "y", "z"], np.column_stack([t, pts]))
        exe = shutil.which("lpalfd")
        base = [exe] if exe else [sys.executable, "-m", "lpalfd.cli.main"]
        t0 = time.perf_counter()
        p = subprocess.run([*base, "stream", str(work / "model.npz"), "--replay",
                            str(work / "long.csv")], capture_output=True, text=True, check=False)  # fmt: skip
        wall = time.perf_counter() - t0
        out = [json.loads(line) for line in p.stdout.splitlines() if line.strip()]
        lat = np.array([o["latency_ms"] for o in out])
        return {"arm": arm, "seconds": seconds, "frames": int(t.size), "commands": len(out),
                "dropped": int(t.size - len(out)), "lat_med": float(np.median(lat)),
                "lat_p99": float(np.percentile(lat, 99)), "lat_max": float(lat.max()),
                "wall_s": wall, "summary": p.stderr.strip().splitlines()[-1:]}  # fmt: skip
    finally:
        shutil.rmtree(work, ignore_errors=True)


def print_table(rows: list[dict[str, Any]]) -> None:
    head = ("| clip | arm | frames | s | Hz | in | lat med / p99 / max | cpu med / p99 | evals | e_s | e_o | \\|de\\| max "
            "| de | reach% | \\|de\\| r | worse | dq | v/vmax | a/amax | off v | off a | lim% | unrel% | est-true | cli drop "
            "| cli lat med / p99 / max | =api |")  # fmt: skip
    print(head)
    print("|" + "---|" * (head.count("|") - 1 - head.count("\\|")))
    for r in rows:
        if "error" in r:
            print(f"| {r['clip']} | {r['arm']} | failed: {r['error'][:150]} |")
            continue
        cli = (f"| {r.get('cli_drop', '-')} | {r['cli_lat_med']:.2f} / {r['cli_lat_p99']:.2f} / "
               f"{r['cli_lat_max']:.2f} | {'yes' if r.get('cli_equal') else 'no'} |"
               if "cli_lat_med" in r else f"| - | {r.get('cli_error', '-')} | - |")  # fmt: skip
        print(
            f"| {r['clip']} | {r['arm']} | {r['frames']} | {r['duration_s']:.1f} "
            f"| {1 / r['period_s']:.0f} | {r['kind'][:3]} | {r['lat_med']:.2f} / {r['lat_p99']:.2f} / "
            f"{r['lat_max']:.2f} | {r['cpu_med']:.2f} / {r['cpu_p99']:.2f} "
            f"| {r.get('evals_mean', float('nan')):.1f} / {r.get('evals_p99', float('nan')):.0f} "
            f"| {r['e_s']:.3f} | {r['e_o']:.3f} | {r['de_max']:.3f} "
            f"| {r['de_mean']:+.3f} | {100 * r['reach']:.0f} | {r['de_reach']:.3f} | {r['worse']} "
            f"| {r['dq_max']:.3f} | {r['v_ratio']:.2f} | {r['a_ratio']:.2f} | {r['off_v']:.2f} "
            f"| {r['off_a']:.2f} | {100 * r['limited']:.0f} | {100 * r['unreliable']:.0f} "
            f"| {r['est_vs_true']:.3f} " + cli
        )


#: The docs tables' columns measured anew on every run (not compared by --check-docs).
VOLATILE = ("lat med / p99 / max ms", "cpu med / p99 ms", "cli drop", "cli lat med / p99 / max ms",
            "lat med / p99 / max (ms)", "wall s")  # fmt: skip


def _mode(rows: list[dict[str, Any]]) -> str:
    """The docs block a run's rows go to: ``limits``, ``nolimits`` or ``plan``."""
    r = rows[0]
    if r.get("plan"):
        return "plan"
    return "nolimits" if not np.isfinite(r["vel"]) else "limits"


def doc_table(rows: list[dict[str, Any]]) -> list[str]:
    """The docs table of a run (docs/benchmarks.md, block ``bench_stream:<mode>``)."""
    limits = _mode(rows) == "limits"
    if limits:
        head = ["clip", "arm", "lat med / p99 / max ms", "cpu med / p99 ms", "e_s", "e_o",
                "\\|de\\| max", "de", "v/vmax", "a/amax", "off v", "off a", "lim%", "cli drop",
                "cli lat med / p99 / max ms", "=api"]  # fmt: skip
    else:
        head = ["clip", "arm", "frames", "Hz", "in", "lat med / p99 / max ms", "cpu med / p99 ms",
                "e_s", "e_o", "\\|de\\| max", "de", "reach%", "\\|de\\| r", "worse", "unrel%"]  # fmt: skip
    out = ["| " + " | ".join(head) + " |", "|" + "---|" * len(head)]
    for r in rows:
        if "error" in r:
            out.append(f"| {r['clip']} | {r['arm']} | failed: {r['error'][:100]} |")
            continue
        lat = f"{r['lat_med']:.2f} / {r['lat_p99']:.2f} / {r['lat_max']:.2f}"
        cpu = f"{r['cpu_med']:.2f} / {r['cpu_p99']:.2f}"
        acc = f"{r['e_s']:.3f} | {r['e_o']:.3f} | {r['de_max']:.3f} | {r['de_mean']:+.3f}"
        if limits:
            cli = (f"{r.get('cli_drop', '-')} | {r['cli_lat_med']:.2f} / {r['cli_lat_p99']:.2f} / "
                   f"{r['cli_lat_max']:.2f} | {'yes' if r.get('cli_equal') else 'no'}"
                   if "cli_lat_med" in r else "- | - | -")  # fmt: skip
            out.append(f"| {r['clip']} | {r['arm']} | {lat} | {cpu} | {acc} | {r['v_ratio']:.2f} "
                       f"| {r['a_ratio']:.2f} | {r['off_v']:.2f} | {r['off_a']:.2f} "
                       f"| {100 * r['limited']:.0f} | {cli} |")  # fmt: skip
        else:
            out.append(f"| {r['clip']} | {r['arm']} | {r['frames']} | {1 / r['period_s']:.0f} "
                       f"| {r['kind'][:3]} | {lat} | {cpu} | {acc} | {100 * r['reach']:.0f} "
                       f"| {r['de_reach']:.3f} | {r['worse']} | {100 * r['unreliable']:.0f} |")  # fmt: skip
    return out


def long_table(r: dict[str, Any]) -> list[str]:
    return [
        "| arm | s | frames | commands | dropped | lat med / p99 / max (ms) | wall s |",
        "|---|---|---|---|---|---|---|",
        f"| {r['arm']} | {r['seconds']:.0f} | {r['frames']} | {r['commands']} | {r['dropped']} "
        f"| {r['lat_med']:.2f} / {r['lat_p99']:.2f} / {r['lat_max']:.2f} | {r['wall_s']:.1f} |",
    ]


def _publish(args: argparse.Namespace, name: str, lines: list[str]) -> None:
    if args.write_docs or args.check_docs:
        block = DocBlock("docs/benchmarks.md", f"bench_stream:{name}", "\n".join(lines),
                         volatile=VOLATILE)  # fmt: skip
        code = publish(args, [block])
        if code:
            raise SystemExit(code)


def main(argv: list[str] | None = None) -> None:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--arms", nargs="+", default=list(ARM_NAMES), choices=ARM_NAMES)
    p.add_argument("--clips-only", nargs="+", choices=["letter", *CLIPS])
    p.add_argument("--clips", default="/work/realclips")
    p.add_argument("--realdata", default="/work/shared/realdata")
    p.add_argument("--n", type=int, default=5000, help="babbling samples")
    p.add_argument("--vel", type=float, default=3.0, help="velocity limit (rad/s), every joint")
    p.add_argument("--acc", type=float, default=30.0, help="acceleration limit (rad/s^2)")
    p.add_argument("--no-limits", action="store_true", help="no velocity / acceleration limits")
    p.add_argument("--no-cli", dest="cli", action="store_false", help="skip 'lpalfd stream'")
    p.add_argument("--quick", action="store_true", help="letter + cmu_02_01 on the Panda")
    p.add_argument("--plan", type=int, default=0, metavar="M",
                   help="fit on the first round and a planned round of M postures")  # fmt: skip
    p.add_argument("--json", help="write the rows to this file")
    p.add_argument("--from", dest="from_json", metavar="JSON",
                   help="no run: the tables of a run kept with --json (with --write-docs: "
                   "into docs/benchmarks.md)")  # fmt: skip
    add_doc_args(p)
    p.add_argument("--long", type=float, metavar="SECONDS",
                   help="only: 'lpalfd stream --replay' of the letter forth and back for this "
                   "long at 120 Hz on the first --arms arm (frames dropped, latency)")  # fmt: skip
    args = p.parse_args(argv)
    if args.no_limits:
        args.vel = args.acc = float("inf")
    if args.from_json:
        kept = json.loads(Path(args.from_json).read_text())
        if "long" in kept:
            lines = long_table(kept["long"])
            print("\n".join(lines))
            _publish(args, "long", lines)
        else:
            print_table(kept["rows"])
            lines = doc_table(kept["rows"])
            print("\n" + "\n".join(lines))
            _publish(args, _mode(kept["rows"]), lines)
        return
    if args.long:
        r = long_replay(args.arms[0], args.long, n=args.n, vel=args.vel, acc=args.acc)
        lines = long_table(r)
        print("\n".join(lines))
        if args.json:
            Path(args.json).write_text(json.dumps({"argv": sys.argv[1:], "long": r}, indent=1,
                                                  default=float))  # fmt: skip
        _publish(args, "long", lines)
        return
    keys = list(args.clips_only or DEFAULT_CLIPS)
    arms = list(args.arms)
    if args.quick:
        keys, arms = ["letter", "cmu_02_01"], ["panda"]
    _one_core()
    rows = []
    t0 = time.perf_counter()
    for k in keys:
        if k != "letter":
            f = _clip_path(CLIPS[k], Path(args.clips), Path(args.realdata))
            if not f.is_file():
                print(f"  [{k}: {f} not found, skipped]", file=sys.stderr)
                continue
        for arm in arms:
            t1 = time.perf_counter()
            rows.append(run(k, arm, n=args.n, vel=args.vel, acc=args.acc, clips=Path(args.clips),
                            realdata=Path(args.realdata), cli=args.cli,
                            plan=args.plan))  # fmt: skip
            print(f"  [{k} x {arm}: {time.perf_counter() - t1:.0f} s"
                  f"{'; ' + rows[-1]['error'] if 'error' in rows[-1] else ''}]", file=sys.stderr,
                  flush=True)  # fmt: skip
    plan = f" + a planned round of {args.plan}" if args.plan else ""
    load = " / ".join(f"{v:.1f}" for v in os.getloadavg())
    print(f"N = {args.n}{plan}, limits {args.vel} rad/s, {args.acc} rad/s^2 (every joint); API "
          f"on one core; 'lpalfd stream --replay' at {CLI_RATE:.0f} Hz; pinocchio FK is the "
          f"oracle; errors after the first second; total {time.perf_counter() - t0:.0f} s; "
          f"load average at the end {load}\n")  # fmt: skip
    print_table(rows)
    lines = doc_table(rows)
    print("\n" + "\n".join(lines))
    if args.json:
        Path(args.json).write_text(json.dumps({"argv": sys.argv[1:], "rows": rows}, indent=1,
                                              default=float))  # fmt: skip
    _publish(args, _mode(rows), lines)


if __name__ == "__main__":
    main()
