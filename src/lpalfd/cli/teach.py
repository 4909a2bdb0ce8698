"""``lpalfd fit | transfer | rollout | plot | simulate-babbling``: teach your own robot."""

from __future__ import annotations

import argparse
import json
import math
import os
import sys
import warnings
from collections.abc import Iterator, Sequence
from contextlib import contextmanager
from pathlib import Path
from typing import Any

import numpy as np

from lpalfd.exceptions import ConfigError as CLIError
from lpalfd.transfer import defaults


def _floats(text: str) -> list[float]:
    try:
        return [float(v) for v in text.replace(",", " ").split()]
    except ValueError:
        raise argparse.ArgumentTypeError(
            f"expected comma-separated numbers, got {text!r}"
        ) from None


@contextmanager
def _user_warnings(command: str) -> Iterator[None]:
    """Print lpalfd warnings as one-line messages on stderr."""
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always")
        try:
            yield
        finally:
            for w in caught:
                if issubclass(w.category, (UserWarning, RuntimeWarning)):
                    print(f"lpalfd {command}: warning: {w.message}", file=sys.stderr)


def _check_output(path: str, inputs: Sequence[Any] = ()) -> Path:
    """Refuse, before any work, an output that cannot be written or is one of the inputs
    (see :func:`lpalfd.io.atomic.check_output_path`)."""
    from lpalfd.io.atomic import check_output_path

    return check_output_path(path, inputs=[os.fspath(i) for i in inputs if i], what="-o/--output")


def _finite(value: float | None, name: str, *, positive: bool = False) -> None:
    """A command-line number must be finite (and > 0, or >= 0): argparse takes 'nan'."""
    if value is None:
        return
    ok = math.isfinite(value) and (value > 0 if positive else value >= 0)
    if not ok:
        bound = "> 0" if positive else ">= 0"
        raise CLIError(f"{name} must be a finite number {bound}, got {value!r}")


def _finite_list(values: list[float] | None, name: str) -> None:
    if values is not None and not all(math.isfinite(v) for v in values):
        raise CLIError(f"{name} must be finite numbers, got {values}")


def _warn_still(demos: Sequence[Any], command: str) -> None:
    """A demonstration whose samples are all the same teaches a skill that does not move."""
    for d in demos:
        values = d.points if d.points is not None else d.joints
        if values is not None and float(np.ptp(values, axis=0).max()) < 1e-9:
            print(
                f"lpalfd {command}: warning: demonstration {d.name!r} does not move (all "
                f"{values.shape[0]} samples are the same): the skill will stand still",
                file=sys.stderr,
            )


def _warn_clipped(demos: Sequence[Any], teacher: Any) -> None:
    """``fit`` uses joint demonstrations clipped to the teacher's limits (for the workspace
    alignment), as ``transfer`` does: say so, with the same count ``transfer`` gives."""
    for d in demos:
        if d.joints is None:
            continue
        n_bad = int(np.sum(np.any(np.abs(teacher.clip(d.joints) - d.joints) > 1e-9, axis=1)))
        if n_bad:
            print(
                f"lpalfd fit: warning: demonstration {d.name!r}: {n_bad} of "
                f"{d.joints.shape[0]} samples are outside the teacher's joint limits; clipped",
                file=sys.stderr,
            )


def register(subparsers: Any) -> None:
    """Add the teach-your-robot commands."""
    p = subparsers.add_parser(
        "fit",
        help="learn the workspace alignment and LPA mapping from robot babbling data",
        description="Learn a model of how the teacher's motions map to your robot, from the "
        "robot's motor babbling (no robot model needed).",
    )
    p.add_argument("--robot-data", required=True, help="babbling CSV/NPZ: robot joints then x,y,z")
    p.add_argument(
        "--config", required=True, help="robot.toml (joints, posture mapping, home, lpa)"
    )
    p.add_argument(
        "--demos", nargs="+", required=True,
        help="demonstration CSV files (t,x,y,z or t + teacher joints)",
    )  # fmt: skip
    p.add_argument("-o", "--output", required=True, help="model file to write (.npz)")
    p.add_argument(
        "--tune", action="store_true", help="choose n_min (and c_min) by cross-validation"
    )
    p.add_argument("--drop-invalid", action="store_true", help="skip invalid/duplicated rows")
    p.add_argument("--quiet", action="store_true", help="no progress bars")
    p.set_defaults(func=_cmd_fit)

    p = subparsers.add_parser(
        "transfer", help="map demonstrations to the robot and fit a DMP skill"
    )
    p.add_argument("model", help="model.npz written by 'lpalfd fit'")
    p.add_argument("demos", nargs="+", help="demonstration CSV files")
    p.add_argument("-o", "--output", required=True, help="skill file to write (.json)")
    p.add_argument("--drop-invalid", action="store_true", help="skip invalid rows")
    p.add_argument("--quiet", action="store_true", help="no progress bars")
    p.set_defaults(func=_cmd_transfer)

    p = subparsers.add_parser("rollout", help="play a skill: a joint trajectory CSV")
    p.add_argument("skill", help="skill.json written by 'lpalfd transfer'")
    p.add_argument("--start", type=_floats, help="start posture (one value per robot joint)")
    p.add_argument("--goal", type=_floats, help="goal posture (one value per robot joint)")
    p.add_argument("--duration", type=float, help="duration in seconds")
    p.add_argument("--dt", type=float, help="sampling period in seconds")
    p.add_argument(
        "-o", "--output", required=True, help="trajectory CSV (t + one column per joint)"
    )
    p.set_defaults(func=_cmd_rollout)

    p = subparsers.add_parser("plot", help="plot demonstrations and predicted robot paths (3-D)")
    p.add_argument("skill", help="skill.json")
    p.add_argument("-o", "--output", required=True, help="image file (.png, .pdf, .svg)")
    p.set_defaults(func=_cmd_plot)

    p = subparsers.add_parser(
        "simulate-babbling", help="simulate motor babbling of a URDF arm (to test a set-up)"
    )
    p.add_argument("--urdf", required=True, help="URDF file (or a shipped arm: human, pr2, meka)")
    p.add_argument("--base", help="base link of the chain")
    p.add_argument("--tip", help="tip link (its origin is the end-effector)")
    p.add_argument("--joints", nargs="+", help="active joints (default: every movable joint)")
    p.add_argument(
        "-n", "--samples", type=int, default=defaults.BABBLE_SAMPLES, help="number of samples"
    )
    p.add_argument("--home", type=_floats, help="home posture (default: [home] of --config)")
    p.add_argument("--config", help="robot.toml, for the home posture and joint order")
    p.add_argument(
        "--spread", type=float, default=defaults.BABBLE_SPREAD, help="half-width (rad) around home"
    )
    p.add_argument("--noise", type=float, default=0.0, help="position noise std (m)")
    p.add_argument("--seed", type=int, default=0)
    p.add_argument("-o", "--output", required=True, help="babbling CSV or NPZ")
    p.set_defaults(func=_cmd_simulate)


def _cmd_fit(args: argparse.Namespace) -> int:
    from lpalfd.teach import workflow as tw

    inputs = [args.robot_data, args.config, *args.demos]
    out = _check_output(args.output, inputs)
    cfg = tw.load_config(args.config, drop_invalid=args.drop_invalid)
    # the teacher's own files (read by the config) must not be overwritten either
    _check_output(args.output, [cfg.teacher.urdf_path, cfg.teacher.babbling_path])
    teacher = cfg.teacher.load()
    if cfg.teacher.dropped:
        ln, why = cfg.teacher.dropped[0]
        print(
            f"lpalfd fit: skipped {len(cfg.teacher.dropped)} invalid row(s) of the teacher "
            f"babbling {cfg.teacher.babbling_path} (first: line {ln}: {why})",
            file=sys.stderr,
        )
    q, x, table = tw.read_babbling(args.robot_data, cfg.joints, drop_invalid=args.drop_invalid)
    if table.dropped:
        print(
            f"lpalfd fit: skipped {len(table.dropped)} invalid row(s) of {args.robot_data} "
            f"(first: line {table.dropped[0][0]}: {table.dropped[0][1]})",
            file=sys.stderr,
        )
    demos = tw.read_demos(args.demos, teacher.joint_names, drop_invalid=args.drop_invalid)
    _warn_still(demos, "fit")
    _warn_clipped(demos, teacher)
    with _user_warnings("fit"):
        model = tw.fit_model(
            q, x, cfg, demos, tune=args.tune, progress=not args.quiet,
            babble_info={"dropped": len(table.dropped)},
        )  # fmt: skip
    model.save(out)
    s = model.summary
    ho = s.get("held_out") or {}
    print(f"samples: {s['n_babbled']} babbled, {s['n_used']} used "
          f"({s['n_unreachable_by_teacher']} unreachable by the teacher)")  # fmt: skip
    tm = s.get("teacher_model") or {}
    if tm.get("kind") == "babbling":
        print(f"teacher: {s['teacher']!r} known by its babbling ({tm['n_samples']} samples, "
              f"local fits of degree {tm['degree']} on k = {tm['k']} neighbours; teacher IK "
              f"tolerance {tm['ik_tol_m'] * 1000:.2f} mm)")  # fmt: skip
    print(f"clusters: {s['n_clusters']} (n_min = {s['lpa']['n_min']}, c_min = {s['lpa']['c_min']})")
    if ho:
        print(f"held-out error ({ho['n_test']} samples): task-space RMS "
              f"{ho['ee_rmse_m'] * 1000:.2f} mm, joints RMS {ho['joint_rmse_rad']:.4f} rad")  # fmt: skip
    if "tuning" in s:
        t = s["tuning"]
        print(f"tuning ({t['cv']}-fold CV): chose n_min = {t['n_min']}, c_min = {t['c_min']} "
              f"(CV end-effector RMS {t['cv_rmse_m'] * 1000:.2f} mm)")  # fmt: skip
    print(f"model written to {out}")
    return 0


def _cmd_transfer(args: argparse.Namespace) -> int:
    from lpalfd.teach import workflow as tw
    from lpalfd.transfer.model import TransferModel

    out = _check_output(args.output, [args.model, *args.demos])
    model = TransferModel.load(args.model)
    teacher = model.teacher.load()
    demos = tw.read_demos(args.demos, teacher.joint_names, drop_invalid=args.drop_invalid)
    _warn_still(demos, "transfer")
    with _user_warnings("transfer"):
        skill = tw.transfer(model, demos, progress=not args.quiet, model_path=str(args.model))
    skill.save(out)
    for d in skill.demonstrations:
        dev = np.linalg.norm(d.robot_path - d.target_path, axis=1).mean() * 1000
        print(f"{d.name}: {d.t.size} samples, mapped end-effector columns vs T_R^H demonstration "
              f"{dev:.1f} mm mean"
              + (f", {d.n_clipped} samples clipped to the babbled ranges" if d.n_clipped else ""))  # fmt: skip
    print(f"skill written to {out}")
    return 0


def _cmd_rollout(args: argparse.Namespace) -> int:
    from lpalfd.exceptions import DataError
    from lpalfd.io.limits import rollout_samples
    from lpalfd.io.tables import write_csv
    from lpalfd.teach import workflow as tw

    out = _check_output(args.output, [args.skill])
    _finite(args.duration, "--duration", positive=True)
    _finite(args.dt, "--dt", positive=True)
    _finite_list(args.start, "--start")
    _finite_list(args.goal, "--goal")
    skill = tw.load_skill(args.skill)
    duration = skill.dmp.duration_ if args.duration is None else args.duration
    dt = skill.dmp.dt_ if args.dt is None else args.dt
    if dt > duration:
        raise CLIError(
            f"--dt {dt:g} s is longer than the duration {duration:g} s: the trajectory would "
            "have a single sample; give a smaller --dt or a longer --duration"
        )
    # bounded before the DMP allocates (duration, dt) arrays: 1e9 s or 1e-12 s is a typo
    rollout_samples(duration, dt, name="--duration / --dt")
    t, q = tw.rollout(skill, start=args.start, goal=args.goal, duration=args.duration, dt=args.dt)
    if not (np.isfinite(t).all() and np.isfinite(q).all()):
        raise DataError(
            f"the rollout of {args.skill} is not finite (NaN/inf): the skill file is damaged; "
            "nothing was written"
        )
    write_csv(out, ["t", *skill.joints], np.column_stack([t, q]))
    print(f"{t.size} samples over {t[-1]:.3f} s written to {out}")
    return 0


def _cmd_plot(args: argparse.Namespace) -> int:
    from lpalfd.teach import workflow as tw

    out = _check_output(args.output, [args.skill])
    _check_image_format(out)
    skill = tw.load_skill(args.skill)
    tw.plot_skill(skill, out)
    print(f"plot written to {out}")
    return 0


def _check_image_format(out: Path) -> None:
    """The plot's format comes from the suffix: refuse an unknown one before the work."""
    from matplotlib.backends.backend_agg import FigureCanvasAgg
    from matplotlib.figure import Figure

    fmt = out.suffix.lstrip(".").lower() or "png"
    known = FigureCanvasAgg(Figure()).get_supported_filetypes()
    if fmt not in known:
        raise CLIError(
            f"-o/--output {str(out)!r}: unknown image format {fmt!r}; use one of "
            f"{', '.join(sorted(known))}"
        )


def _cmd_simulate(args: argparse.Namespace) -> int:
    from lpalfd.io.limits import MAX_BABBLING_SAMPLES, check_memory, check_size
    from lpalfd.io.tables import write_csv
    from lpalfd.kinematics.registry import KNOWN_ARMS, load_arm
    from lpalfd.teach import workflow as tw

    urdf_file = args.urdf if os.path.isfile(args.urdf) else None
    out = _check_output(args.output, [urdf_file, args.config])
    if args.samples < 1:
        raise CLIError(f"-n must be >= 1, got {args.samples}")
    check_size(args.samples, "-n/--samples", maximum=MAX_BABBLING_SAMPLES, unit="samples")
    _finite(args.spread, "--spread", positive=True)
    _finite(args.noise, "--noise")
    _finite_list(args.home, "--home")
    if args.seed < 0:
        raise CLIError(f"--seed must be >= 0, got {args.seed}")
    if args.urdf.lower() not in KNOWN_ARMS and (args.base is None or args.tip is None):
        raise CLIError("--base and --tip are required with a URDF file")
    arm = load_arm(args.urdf, base_link=args.base, tip_link=args.tip, active_joints=args.joints)
    home = args.home
    names = list(arm.joint_names)
    if args.config:
        cfg = tw.load_config(args.config)
        if sorted(cfg.joints) != sorted(names):
            raise CLIError(f"the config's joints {cfg.joints} are not the arm's joints {names}")
        if home is None:
            home = [float(cfg.robot_home[cfg.joints.index(n)]) for n in names]
        order = [names.index(j) for j in cfg.joints]
    else:
        order = list(range(len(names)))
    if home is not None and len(home) != arm.n_joints:
        raise CLIError(f"--home needs {arm.n_joints} values ({names}), got {len(home)}")
    # q, x and the CSV text: about 200 bytes per sample and joint
    check_memory(200.0 * args.samples * (arm.n_joints + 3), f"-n {args.samples} samples")
    q, x = tw.simulate_babbling(
        arm, args.samples, home=home, spread=args.spread, noise=args.noise, random_state=args.seed
    )
    cols = [names[i] for i in order]
    if out.suffix.lower() == ".npz":
        from lpalfd.io.atomic import atomic_write

        with atomic_write(out, "wb") as fh:
            np.savez(fh, q=q[:, order], x=x, joints=np.array(cols))
    else:
        write_csv(out, [*cols, "x", "y", "z"], np.column_stack([q[:, order], x]))
    print(f"{args.samples} babbling samples of {arm.name!r} ({', '.join(cols)}) written to {out}")
    print(
        json.dumps(
            {"joint_lower": q.min(0).round(4).tolist(), "joint_upper": q.max(0).round(4).tolist()}
        )
    )
    return 0
