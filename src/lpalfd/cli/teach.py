"""``lpalfd fit | transfer | rollout | plot | simulate-babbling``: teach your own robot."""

from __future__ import annotations

import argparse
import json
import math
import os
import sys
import textwrap
import warnings
from collections.abc import Iterator, Sequence
from contextlib import contextmanager
from pathlib import Path
from typing import Any

import numpy as np

from lpalfd.cli._types import add_setting_flags, integer, number
from lpalfd.exceptions import ConfigError as CLIError
from lpalfd.transfer import defaults


def _fixed_joints(text: str) -> dict[str, float]:
    out = {}
    for item in text.split(","):
        name, sep, value = item.partition("=")
        try:
            if not sep or not name.strip():
                raise ValueError
            out[name.strip()] = float(value)
        except ValueError:
            raise argparse.ArgumentTypeError(
                f"expected name=value,... (e.g. joint_5=0.52), got {text!r}"
            ) from None
    return out


def _floats(text: str) -> list[float]:
    try:
        return [number(v) for v in text.replace(",", " ").split()]
    except argparse.ArgumentTypeError:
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


#: What each name flag names, and an example (the flags themselves and their robot.toml
#: keys: lpalfd.data.skeleton.NAME_OVERRIDES, which the readers' messages name too).
_NAME_HELP = {
    "keypoint": ("skeleton CSV keypoint (<name>_x, ...)", "wrist=LWRA+LWRB"),
    "joint": ("BVH joint", "shoulder=UpperArm_R"),
    "marker": ("C3D marker", "elbow=LELB"),
}


def _role_names(text: str) -> dict[str, str | list[str]]:
    """``role=name`` or ``role=name+name`` (averaged), comma-separated pairs allowed."""
    from lpalfd.teach.config import check_names_table

    out: dict[str, str | list[str]] = {}
    for item in text.split(","):
        role, sep, names = item.partition("=")
        parts = [n.strip() for n in names.split("+")]
        if not sep or not role.strip() or not all(parts):
            raise argparse.ArgumentTypeError(
                f"expected role=name or role=name+name (e.g. wrist=LWRA+LWRB), got {text!r}"
            )
        out[role.strip()] = parts[0] if len(parts) == 1 else parts
    try:
        return check_names_table(out, "")
    except CLIError as exc:
        raise argparse.ArgumentTypeError(str(exc).lstrip(": ")) from None


def _people(options: dict[str, Any], args: argparse.Namespace) -> dict[str, Any]:
    """Options for people's motion: robot.toml's [demonstrations] (or the model's), then
    the command line (a name flag replaces the name of its roles only)."""
    out = dict(options)
    for key in ("arm", "units", "lowpass_hz", "missing"):
        v = getattr(args, key, None)
        if v is not None:
            out[key] = v
    if out.get("units") is not None and isinstance(out["units"], str):
        out["units"] = _units(out["units"])
    from lpalfd.data.skeleton import NAME_OVERRIDES

    for key, _flag in NAME_OVERRIDES.values():
        given = getattr(args, key, None)
        if given:
            table = dict(out.get(key) or {})
            for item in given:
                table |= item
            out[key] = table
    return out


def _units(text: str) -> str | float:
    """``--units``: a unit name or a factor to metres (checked as robot.toml's units)."""
    from lpalfd.data.skeleton import UNITS

    if text in UNITS:
        return text
    try:
        factor = float(text)
    except ValueError:
        factor = math.nan
    if not (math.isfinite(factor) and factor > 0):
        raise CLIError(f"--units must be one of {sorted(UNITS)} or a factor > 0, got {text!r}")
    return factor


def _add_people_options(p: argparse.ArgumentParser) -> None:
    g = p.add_argument_group(
        "demonstrations of people (skeleton CSV, BVH, C3D)",
        textwrap.fill(
            "These replace robot.toml's [demonstrations] (and, for transfer, the model's). "
            "Roles: shoulder, elbow, wrist, other_shoulder, hips (or left_hip and right_hip), "
            "hand.",
            width=78,
        ),
    )
    g.add_argument("--arm", choices=("left", "right"), help="the demonstrator's arm")
    g.add_argument(
        "--units", help="length unit of skeleton CSV / BVH positions (m, cm, mm, in, ft, or a "
        "factor to metres)",
    )  # fmt: skip
    g.add_argument(
        "--lowpass", dest="lowpass_hz", type=number, help="low-pass cut-off (Hz) against jitter"
    )
    g.add_argument(
        "--missing", choices=("error", "interpolate"),
        help="empty keypoint cells of a skeleton CSV: refuse (default) or interpolate",
    )  # fmt: skip
    from lpalfd.data.skeleton import NAME_OVERRIDES

    for kind, (key, flag) in NAME_OVERRIDES.items():
        what, eg = _NAME_HELP[kind]
        g.add_argument(
            flag, dest=key, metavar="ROLE=NAME[+NAME]", type=_role_names, action="append",
            help=f"the {what} of a role, e.g. {eg} (+: the mean of several); repeatable; "
            f"robot.toml [demonstrations] {key}",
        )  # fmt: skip


def _config_keys_epilog() -> str:
    """The robot.toml [babbling] and [demonstrations] keys (one list with the parser's)."""
    from lpalfd.teach.config import BABBLING_KEYS, DEMONSTRATION_KEYS

    lines = []
    for section, keys in (("babbling", BABBLING_KEYS), ("demonstrations", DEMONSTRATION_KEYS)):
        lines.append(f"robot.toml [{section}] keys:")
        for k, v in keys.items():
            lines += textwrap.wrap(
                v, width=88, initial_indent=f"  {k:<12} ", subsequent_indent=" " * 15
            )
    lines.append("(docs/demonstrations.md; the other sections: docs/teach-your-robot.md)")
    return "\n".join(lines)


def _add_crop_options(p: argparse.ArgumentParser) -> None:
    g = p.add_argument_group("cropping the demonstrations (each one alike)")
    g.add_argument(
        "--start", dest="crop_start", metavar="TIME",
        help="keep from here: seconds from the clip's first sample ('2.5' or '2.5s') or a "
        "frame ('75f', from 0)",
    )  # fmt: skip
    g.add_argument(
        "--end", dest="crop_end", metavar="TIME", help="keep up to here (same forms as --start)"
    )


def _crop(demos: list[Any], args: argparse.Namespace) -> list[Any]:
    from lpalfd.io.tables import crop_demo

    start, end = getattr(args, "crop_start", None), getattr(args, "crop_end", None)
    if start is None and end is None:
        return demos
    return [crop_demo(d, start, end) for d in demos]


def register(subparsers: Any) -> None:
    """Add the teach-your-robot commands."""
    p = subparsers.add_parser(
        "fit",
        help="learn the workspace alignment and LPA mapping from robot babbling data",
        description="Learn a model of how the teacher's motions map to your robot, from the "
        "robot's motor babbling (no robot model needed).",
        epilog=_config_keys_epilog(),
        formatter_class=argparse.RawDescriptionHelpFormatter,
    )
    p.add_argument(
        "--robot-data", required=True, nargs="+",
        help="the robot's babbling: CSV/NPZ tables (robot joints and x,y,z) or ROS 1/2 "
        "bags (.bag, .db3, .mcap or a bag directory; topics from robot.toml [babbling]); "
        "several files (babbling rounds, e.g. one planned by 'lpalfd plan-babbling') are "
        "fitted together",
    )  # fmt: skip
    p.add_argument(
        "--config", required=True, help="robot.toml (joints, posture mapping, home, lpa)"
    )
    p.add_argument(
        "--demos", nargs="+", required=True,
        help="demonstration files: CSV (t,x,y,z or t + teacher joints, or a skeleton's "
        "keypoints), BVH or C3D",
    )  # fmt: skip
    p.add_argument("-o", "--output", required=True, help="model file to write (.npz)")
    p.add_argument(
        "--tune", action="store_true", help="choose n_min (and c_min) by cross-validation"
    )
    p.add_argument("--drop-invalid", action="store_true", help="skip invalid/duplicated rows")
    p.add_argument("--quiet", action="store_true", help="no progress bars")
    _add_people_options(p)
    _add_crop_options(p)
    p.set_defaults(func=_cmd_fit)

    p = subparsers.add_parser(
        "transfer",
        help="map demonstrations to the robot and fit a DMP skill",
        description="Map demonstrations to the robot with a fitted model and fit a DMP skill. "
        "People's motion is read with the model's [demonstrations] settings, the flags "
        "below replacing them (no refit needed).",
        epilog=_config_keys_epilog(),
        formatter_class=argparse.RawDescriptionHelpFormatter,
    )
    p.add_argument("model", help="model.npz written by 'lpalfd fit'")
    add_setting_flags(p, "refine", "error_threshold")
    p.add_argument("demos", nargs="+", help="demonstration files (CSV, skeleton CSV, BVH, C3D)")
    p.add_argument("-o", "--output", required=True, help="skill file to write (.json)")
    p.add_argument("--drop-invalid", action="store_true", help="skip invalid rows")
    p.add_argument("--quiet", action="store_true", help="no progress bars")
    _add_people_options(p)
    _add_crop_options(p)
    p.set_defaults(func=_cmd_transfer)

    p = subparsers.add_parser("rollout", help="play a skill: a joint trajectory CSV")
    p.add_argument("skill", help="skill.json written by 'lpalfd transfer'")
    p.add_argument("--start", type=_floats, help="start posture (one value per robot joint)")
    p.add_argument("--goal", type=_floats, help="goal posture (one value per robot joint)")
    p.add_argument("--duration", type=number, help="duration in seconds")
    p.add_argument("--dt", type=number, help="sampling period in seconds")
    p.add_argument(
        "--model",
        help="model.npz, for the error estimate (default: the model the skill was made with)",
    )
    p.add_argument(
        "--goal-xyz",
        type=_floats,
        help="a goal position x,y,z (m) instead of --goal, turned into joints by the forward "
        "model learned from the babbling",
    )
    p.add_argument(
        "--goal-frame",
        choices=("teacher", "robot"),
        default="teacher",
        help="frame of --goal-xyz: the demonstrations' (default) or the robot's base",
    )
    p.add_argument(
        "--derivatives", action="store_true", help="also write joint velocities and accelerations"
    )
    p.add_argument(
        "--respect-limits",
        action="store_true",
        help="stretch the duration to respect the skill's joint velocity/acceleration limits "
        "([robot] velocity_limits, acceleration_limits); default: warn with the factor needed",
    )
    p.add_argument(
        "-o", "--output", required=True, help="trajectory CSV (t + one column per joint)"
    )
    p.set_defaults(func=_cmd_rollout)

    p = subparsers.add_parser(
        "plot", help="plot the demonstrations, the robot's estimated paths and joints"
    )
    p.add_argument("skill", help="skill.json")
    p.add_argument(
        "--model", help="model.npz for the rollout's estimate (default: the skill's model)"
    )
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
        "--fixed",
        type=_fixed_joints,
        help="joints held still, name=value,... (rad; default: [robot] fixed of --config)",
    )
    p.add_argument(
        "-n", "--samples", type=integer, default=defaults.BABBLE_SAMPLES, help="number of samples"
    )
    p.add_argument("--home", type=_floats, help="home posture (default: [home] of --config)")
    p.add_argument("--config", help="robot.toml, for the home posture and joint order")
    p.add_argument(
        "--spread", type=number, default=defaults.BABBLE_SPREAD, help="half-width (rad) around home"
    )
    p.add_argument("--noise", type=number, default=0.0, help="position noise std (m)")
    p.add_argument(
        "--orientation",
        action="store_true",
        help="also write the tool frame's orientation (qx, qy, qz, qw columns, scalar last): "
        "the babbling of a pose task ([fit] task)",
    )
    p.add_argument(
        "--postures",
        help="record these postures instead of random ones: a CSV with one column per "
        "joint (e.g. the plan of 'lpalfd plan-babbling'); -n, --spread, --home unused",
    )
    p.add_argument("--seed", type=integer, default=0)
    p.add_argument("-o", "--output", required=True, help="babbling CSV or NPZ")
    p.set_defaults(func=_cmd_simulate)


def _cmd_fit(args: argparse.Namespace) -> int:
    from lpalfd.teach import workflow as tw

    inputs = [*args.robot_data, args.config, *args.demos]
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
    seen = [Path(p).resolve() for p in args.robot_data]
    if len(set(seen)) < len(seen):
        raise CLIError(
            f"--robot-data names a file twice ({args.robot_data}): each round once, or its "
            "samples would count double"
        )
    qs, xs, ts, rots, n_dropped = [], [], [], [], 0
    # a pose task reads the tool's orientation too (a table's qx, qy, qz, qw, a bag's
    # pose / TF orientation): "auto" where every file has it
    want_rot = cfg.settings().task != "position" and all(
        tw.babbling_has_orientation(p, cfg.bag) for p in args.robot_data
    )
    for path in args.robot_data:
        with _user_warnings("fit"):  # a bag's pairing, unit checks: one line each
            q, x, *rot, table = tw.read_robot_babbling(
                path, cfg.joints, position=cfg.babbling_position, bag=cfg.bag,
                drop_invalid=args.drop_invalid, orientation=want_rot,
            )  # fmt: skip
        rots.append(rot[0] if rot else None)
        dropped = table.dropped if table is not None else []
        if dropped:
            print(
                f"lpalfd fit: skipped {len(dropped)} invalid row(s) of {path} "
                f"(first: line {dropped[0][0]}: {dropped[0][1]})",
                file=sys.stderr,
            )
        qs.append(q)
        xs.append(x)
        ts.append(tw.babbling_times(table))
        n_dropped += len(dropped)
    q, x = np.vstack(qs), np.vstack(xs)
    if len(args.robot_data) > 1:
        counts = ", ".join(
            f"{a.shape[0]} from {p}" for a, p in zip(qs, args.robot_data, strict=True)
        )
        print(f"babbling: {q.shape[0]} samples ({counts})")
    # the flags over robot.toml, kept in the model: transfer reads people the same way
    cfg.people = _people(cfg.people, args)
    with _user_warnings("fit"):
        demos = tw.read_demos(
            args.demos, teacher.joint_names, drop_invalid=args.drop_invalid, people=cfg.people
        )
    demos = _crop(demos, args)
    _warn_still(demos, "fit")
    _warn_clipped(demos, teacher)
    with _user_warnings("fit"):
        model = tw.fit_model(
            q, x, cfg, demos, tune=args.tune, progress=not args.quiet,
            babble_info={"dropped": n_dropped}, times=_joined_times(ts),
            babble_rotations=np.concatenate(rots) if want_rot else None,
        )  # fmt: skip
    model.save(out)
    s = model.summary
    ho = s.get("held_out") or {}
    print(f"samples: {s['n_babbled']} babbled, {s['n_used']} used "
          f"({s['n_unreachable_by_teacher']} unreachable by the teacher)")  # fmt: skip
    if rec := s.get("recording"):
        print(f"recording: {rec['duration_s']:.1f} s at {1 / rec['period_s']:.1f} Hz; positions "
              f"{rec['lag_s'] * 1000:.1f} ms behind the joints"
              + (" (re-paired)" if rec["lag_measured"] else " (not measurable: kept)"))  # fmt: skip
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
    _print_alignment_and_mapping(s)
    print(f"model written to {out}")
    return 0


def _joined_times(ts: list[Any]) -> Any:
    """The babbling rounds' time stamps as one recording: each round after the last one's
    end and a gap (a round is its own gap-free segment for the lag estimate); None when
    a round has none (the rows are then independent postures)."""
    if not ts or any(t is None for t in ts):
        return None
    out, end = [], None
    for t in ts:
        t = np.asarray(t, float)
        if end is not None and t.size:
            t = t - t[0] + end + 1.0 + 100 * float(np.median(np.diff(t)) if t.size > 1 else 1.0)
        out.append(t)
        end = float(t[-1]) if t.size else end
    return np.concatenate(out)


def _print_alignment_and_mapping(s: dict[str, Any]) -> None:
    """What fit found about the workspace alignment and the posture mapping."""
    al = s.get("alignment") or {}
    shape = al.get("teacher_to_robot_shape") or {}
    if shape:
        print(
            f"workspace alignment T_R^H ({al.get('transform', 'affine')} T_aux): rotation "
            f"{shape['rotation_deg']:.1f} deg, scale {shape['scale']:.3f}, anisotropy "
            f"{shape['anisotropy']:.2f} (1 = the demonstration keeps its shape); T_aux "
            f"residual {al['aux_residual_m'] * 1000:.1f} mm "
            f"({al['aux_relative_residual']:.0%} of the workspace's spread)"
        )
    size = al.get("size")
    if size:
        from lpalfd.correspondence.sizing import SkillSize

        print(SkillSize.from_dict(size).message())
    for name, d in (s.get("demos") or {}).items():
        if "inside_babbled" in d:
            print(f"demonstration {name!r}: {d['inside_babbled']:.0%} of its samples inside the "
                  "babbled region")  # fmt: skip
    pm = s.get("posture_mapping") or {}
    if pm.get("auto"):
        print(pm["report"])
        print("the mapping as a robot.toml section (paste it to fix the mapping):")
        print(pm["toml"])
    # a hand-written mapping that the babbling disagrees with is a warning of
    # diagnose_mapping (printed with the other warnings)


def _model_and_demos(args: argparse.Namespace, command: str) -> tuple[Any, list[Any]]:
    """``args.model`` and ``args.demos`` read as the model says people's motion is read
    (its [demonstrations] settings, the flags replacing them), cropped by --start/--end."""
    from lpalfd.teach import workflow as tw
    from lpalfd.transfer.model import TransferModel

    model = TransferModel.load(args.model)
    teacher = model.teacher.load()
    with _user_warnings(command):
        demos = tw.read_demos(
            args.demos, teacher.joint_names, drop_invalid=args.drop_invalid,
            people=_people(model.summary.get("demonstration_options") or {}, args),
        )  # fmt: skip
        # transfer and plan-babbling call the chain directly: say what it does not use
        tw.warn_position_only(demos, model.task)
    return model, _crop(demos, args)


def _cmd_transfer(args: argparse.Namespace) -> int:
    from lpalfd.transfer.skill import make_skill

    out = _check_output(args.output, [args.model, *args.demos])
    model, demos = _model_and_demos(args, "transfer")
    with _user_warnings("transfer"):
        skill = make_skill(
            model, demos, progress=not args.quiet, model_path=_relative_to(args.model, out),
            refine=args.refine, error_threshold=args.error_threshold,
        )  # fmt: skip
    skill.save(out)
    for d in skill.demonstrations:
        print(_demo_headline(d))
    print(f"skill written to {out}")
    return 0


def _mm(metres: float) -> str:
    """Millimetres with 3 significant digits (an estimate of 0.004 mm is not "0.00")."""
    return np.format_float_positional(metres * 1000, precision=3, fractional=False, trim="-")


def _demo_headline(d: Any) -> str:
    """One line per transferred demonstration: the estimated real error first."""
    e = d.extra
    if "estimated_error_m" not in e:
        return f"{d.name}: {d.t.size} samples (no error estimate: the model has no babbled joints)"
    line = (
        f"{d.name}: {d.t.size} samples, estimated error {_mm(e['estimated_error_m'])} mm "
        f"mean, {_mm(e['estimated_error_max_m'])} mm max "
        f"(+- {_mm(e['estimated_error_uncertainty_m'])} mm; from the babbling)"
    )
    if "estimated_error_deg" in e:  # a pose task: the tool's orientation too
        line += (
            f"; orientation {e['estimated_error_deg']:.3g} deg mean, "
            f"{e['estimated_error_max_deg']:.3g} deg max "
            f"(+- {e['estimated_error_uncertainty_deg']:.3g} deg)"
        )
    if e.get("refined"):
        line += f"; LPA alone {_mm(e['lpa_estimated_error_m'])} mm before refinement"
    if not e.get("estimate_reliable", True):
        line += "; UNRELIABLE: the path leaves the babbled region"
    if d.n_clipped:
        line += f"; {d.n_clipped} samples clipped to the babbled ranges"
    return line


def _cmd_rollout(args: argparse.Namespace) -> int:
    """``lpalfd rollout``: :func:`lpalfd.teach.controller.play_skill`, written to a file."""
    from lpalfd.io.limits import rollout_samples
    from lpalfd.teach import workflow as tw
    from lpalfd.teach.controller import play_skill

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
    with _user_warnings("rollout"):
        played = play_skill(
            skill, model=_skill_model_path(args, skill), start=args.start, goal=args.goal,
            goal_xyz=args.goal_xyz, goal_frame=args.goal_frame, duration=args.duration,
            dt=args.dt, respect_limits=args.respect_limits,
            names={"model": "--model", "goal": "--goal", "goal_xyz": "--goal-xyz"},
        )  # fmt: skip
    traj = played.trajectory
    if out.suffix.lower() in (".json", ".yaml", ".yml"):
        from lpalfd.skills.joint_trajectory import write_joint_trajectory

        write_joint_trajectory(
            out, traj.t, traj.positions, traj.joint_names,
            velocities=traj.velocities, accelerations=traj.accelerations,
        )  # fmt: skip
        kind = "JointTrajectory"
    else:
        from lpalfd.io.tables import write_csv

        names, data = traj.columns(args.derivatives)
        # every robot joint, held ones at their value, so a controller can play it as it is
        write_csv(out, names, data)
        kind = "samples"
    # only a stretch that was applied is said to be (a controller may be fed the file on
    # the strength of this line); otherwise the factor needed and the flag that applies it
    stretched = (
        ""
        if traj.check is None or traj.check.factor <= 1
        else f" (stretched x{traj.check.factor:.2f} to respect the joint limits)"
        if args.respect_limits
        else f" (NOT within the joint limits: x{traj.check.factor:.2f} slower would be; "
        "--respect-limits applies it)"
    )
    print(f"{played.t.size} {kind} over {traj.t[-1]:.3f} s written to {out}{stretched}")
    _print_rollout_estimate(played, skill)
    return 0


def _relative_to(model: str | Path, skill_file: Path) -> str:
    """The model's path as the skill file records it: relative to the skill's folder
    (where :func:`lpalfd.teach.controller.skill_model_path` looks), so the pair can be
    moved together."""
    try:
        return os.path.relpath(os.path.abspath(model), os.path.abspath(skill_file.parent))
    except ValueError:  # another drive (Windows): no relative path
        return os.path.abspath(model)


def _skill_model_path(args: argparse.Namespace, skill: Any) -> Path | None:
    """--model as given, else the skill's ``model`` entry beside the skill file."""
    from lpalfd.teach.controller import skill_model_path

    return skill_model_path(skill, args.skill, args.model)


def _print_rollout_estimate(played: Any, skill: Any) -> None:
    """The rollout's estimated real error (from the babbling in the skill's model)."""
    from lpalfd.teach.controller import MODEL_NOT_FOUND
    from lpalfd.transfer.estimate import error_warnings

    if played.no_estimate:
        hint = " (pass --model model.npz)" if played.no_estimate == MODEL_NOT_FOUND else ""
        print(f"no error estimate: {played.no_estimate}{hint}")
        return
    if played.end_point is not None:
        print(
            f"estimated end point (robot frame): {np.round(played.end_point, 4).tolist()} m "
            f"(+- {_mm(played.end_uncertainty)} mm; a new start/goal has no demonstrated path "
            "to compare)"
        )
        return
    est = played.estimate
    if est is None:
        return
    print(
        f"estimated error of the rollout vs demonstration {skill.demonstrations[0].name!r}: "
        f"{_mm(est.mean_m)} mm mean, {_mm(est.max_m)} mm max "
        f"(+- {_mm(est.uncertainty_m)} mm; from the babbling)"
        + (
            f"; orientation {np.rad2deg(est.mean_rad):.3g} deg mean, "
            f"{np.rad2deg(est.max_rad):.3g} deg max (+- {np.rad2deg(est.uncertainty_rad):.3g} deg)"
            if getattr(est, "mean_rad", None) is not None
            else ""
        )
    )
    threshold = played.model.settings.error_threshold
    for line in error_warnings(est, name="rollout", threshold_m=threshold):
        print(f"lpalfd rollout: warning: {line}", file=sys.stderr)


def _cmd_plot(args: argparse.Namespace) -> int:
    from lpalfd.teach import workflow as tw

    out = _check_output(args.output, [args.skill])
    _check_image_format(out)
    from lpalfd.teach.controller import skill_model

    skill = tw.load_skill(args.skill)
    model = skill_model(skill, args.skill, args.model)
    tw.plot_skill(skill, out, model=model)
    print(f"plot written to {out}" + ("" if model else " (no model found: no rollout estimate)"))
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


def _record_postures(arm: Any, path: str, noise: float, seed: int) -> tuple[Any, Any]:
    """The simulated robot at given postures: the table's joint columns (any order), the
    arm's end-effector position there (plus ``noise``)."""
    from lpalfd.exceptions import DataError
    from lpalfd.io.tables import read_table

    table = read_table(path, what="postures")
    names = list(arm.joint_names)
    missing = [j for j in names if j not in table.columns]
    if missing:
        raise DataError(f"{path}: no column for joint(s) {missing} (columns: {table.columns})")
    q = table.select(names)
    outside = np.any((q < arm.lower - 1e-9) | (q > arm.upper + 1e-9), axis=1)
    if outside.any():
        raise DataError(
            f"{path}: {int(outside.sum())} postures (first row {int(np.argmax(outside)) + 1}) "
            "are outside the arm's joint limits"
        )
    x = arm.fk(q)
    if noise > 0:
        x = x + np.random.default_rng(seed).normal(scale=noise, size=x.shape)
    return q, x


def _cmd_simulate(args: argparse.Namespace) -> int:
    from lpalfd.io.limits import MAX_BABBLING_SAMPLES, check_memory, check_size
    from lpalfd.io.tables import write_csv
    from lpalfd.kinematics.registry import KNOWN_ARMS, load_arm
    from lpalfd.teach import workflow as tw

    urdf_file = args.urdf if os.path.isfile(args.urdf) else None
    out = _check_output(args.output, [urdf_file, args.config, args.postures])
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
    cfg = tw.load_config(args.config) if args.config else None
    fixed = args.fixed if args.fixed is not None else (cfg.fixed if cfg else None)
    active = args.joints
    if active is None and cfg is not None and fixed:
        active = list(cfg.joints)
    arm = load_arm(
        args.urdf, base_link=args.base, tip_link=args.tip, active_joints=active,
        fixed_positions=fixed or None,
    )  # fmt: skip
    home = args.home
    names = list(arm.joint_names)
    if cfg is not None:
        if sorted(cfg.joints) != sorted(names):
            raise CLIError(f"the config's joints {cfg.joints} are not the arm's joints {names}")
        if home is None and cfg.robot_home is not None:
            home = [float(cfg.robot_home[cfg.joints.index(n)]) for n in names]
        order = [names.index(j) for j in cfg.joints]
    else:
        order = list(range(len(names)))
    if home is not None and len(home) != arm.n_joints:
        raise CLIError(f"--home needs {arm.n_joints} values ({names}), got {len(home)}")
    if args.postures:
        q, x = _record_postures(arm, args.postures, args.noise, args.seed)
        args.samples = q.shape[0]
    else:
        # q, x and the CSV text: about 200 bytes per sample and joint
        check_memory(200.0 * args.samples * (arm.n_joints + 3), f"-n {args.samples} samples")
        q, x = tw.simulate_babbling(
            arm, args.samples, home=home, spread=args.spread, noise=args.noise,
            random_state=args.seed,
        )  # fmt: skip
    cols = [names[i] for i in order]
    quat = np.empty((q.shape[0], 0))
    if args.orientation:
        from scipy.spatial.transform import Rotation

        from lpalfd.taskspace.rotations import QUAT_COLUMNS

        quat = Rotation.from_matrix(arm.fk_pose(q)[1]).as_quat()  # x, y, z, w
    if out.suffix.lower() == ".npz":
        from lpalfd.io.atomic import atomic_write

        extra = {"quat": quat} if args.orientation else {}
        with atomic_write(out, "wb") as fh:
            np.savez(fh, q=q[:, order], x=x, joints=np.array(cols), **extra)
    else:
        qcols = list(QUAT_COLUMNS) if args.orientation else []
        write_csv(out, [*cols, "x", "y", "z", *qcols], np.column_stack([q[:, order], x, quat]))
    print(f"{args.samples} babbling samples of {arm.name!r} ({', '.join(cols)}) written to {out}")
    print(
        json.dumps(
            {"joint_lower": q.min(0).round(4).tolist(), "joint_upper": q.max(0).round(4).tolist()}
        )
    )
    return 0
