"""``lpalfd plan-babbling``: the postures to babble next, for the given demonstrations."""

from __future__ import annotations

import argparse
import sys
from typing import Any

import numpy as np

from lpalfd.cli._types import integer, number, setting_type
from lpalfd.cli.teach import (
    _add_crop_options,
    _add_people_options,
    _check_output,
    _finite,
    _model_and_demos,
    _user_warnings,
)
from lpalfd.exceptions import ConfigError as CLIError

#: Without [robot] velocity/acceleration limits, the trajectory moves at these (rad/s,
#: rad/s^2): slow for any arm, so a plan without limits is safe to try.
FALLBACK_VELOCITY = 0.5
FALLBACK_ACCELERATION = 1.0


def register(subparsers: Any) -> None:
    """Add ``plan-babbling``."""
    from lpalfd.transfer.planning import DEFAULT_PLAN_SAMPLES, DEFAULT_SPREAD

    p = subparsers.add_parser(
        "plan-babbling",
        help="plan the robot's next babbling round: postures around what the demonstrations need",
        description="Write the joint postures for the robot to babble next so that the "
        "given demonstrations are covered at full size: the postures the transfer will "
        "need (the LPA's, corrected on the learned forward model, within the robot's joint "
        "limits) and their neighbourhood. Record the robot's end-effector positions at "
        "them (or along --trajectory), then fit on every round: lpalfd fit --robot-data "
        "first.csv planned.csv ...",
    )
    p.add_argument("model", help="model.npz written by 'lpalfd fit' on the babbling so far")
    p.add_argument("demos", nargs="+", help="demonstration files (CSV, skeleton CSV, BVH, C3D)")
    p.add_argument(
        "-n", "--samples", type=integer, default=DEFAULT_PLAN_SAMPLES,
        help=f"number of postures (default {DEFAULT_PLAN_SAMPLES})",
    )  # fmt: skip
    p.add_argument(
        "-o", "--output", required=True,
        help="postures CSV (one column per babbled joint, radians)",
    )  # fmt: skip
    p.add_argument(
        "--trajectory",
        help="also write the postures as one smooth, velocity- and acceleration-limited "
        "JointTrajectory (.json or .yaml, every robot joint) to execute while recording",
    )
    p.add_argument(
        "--size", type=setting_type("size", "--size"), default="arms",
        help="the skill's size to plan for: 'arms' (the arms' relative size, default), "
        "'human' (the demonstration's own) or a scale (robot m per teacher m)",
    )  # fmt: skip
    p.add_argument(
        "--spread", type=number, default=DEFAULT_SPREAD,
        help=f"neighbourhood of each posture (rad, standard deviation; default "
        f"{DEFAULT_SPREAD}; wider where the guess is extrapolated)",
    )  # fmt: skip
    p.add_argument(
        "--speed", type=number, default=0.5,
        help="fraction of [robot] velocity/acceleration limits the trajectory uses "
        f"(default 0.5; without limits {FALLBACK_VELOCITY} rad/s, "
        f"{FALLBACK_ACCELERATION} rad/s^2)",
    )  # fmt: skip
    p.add_argument("--seed", type=integer, default=0)
    p.add_argument("--drop-invalid", action="store_true", help="skip invalid rows")
    _add_people_options(p)
    _add_crop_options(p)
    p.set_defaults(func=_cmd_plan)


def _cmd_plan(args: argparse.Namespace) -> int:
    from lpalfd.io.tables import write_csv
    from lpalfd.transfer.planning import plan_babbling

    inputs = [args.model, *args.demos]
    out = _check_output(args.output, inputs)
    traj_out = None
    if args.trajectory:
        from lpalfd.io.atomic import check_output_path

        traj_out = check_output_path(
            args.trajectory, inputs=[*inputs, args.output], what="--trajectory"
        )
        if traj_out.suffix.lower() not in (".json", ".yaml", ".yml"):
            raise CLIError(
                f"--trajectory {args.trajectory!r}: a JointTrajectory is written as .json or .yaml"
            )
    if args.samples < 1:
        raise CLIError(f"-n must be >= 1, got {args.samples}")
    from lpalfd.io.limits import MAX_BABBLING_SAMPLES, check_size

    check_size(args.samples, "-n/--samples", maximum=MAX_BABBLING_SAMPLES, unit="samples")
    _finite(args.spread, "--spread", positive=True)
    _finite(args.speed, "--speed", positive=True)
    if args.speed > 1:
        raise CLIError(f"--speed is a fraction of the robot's limits: at most 1, got {args.speed}")
    if args.seed < 0:
        raise CLIError(f"--seed must be >= 0, got {args.seed}")
    model, demos = _model_and_demos(args, "plan-babbling")
    with _user_warnings("plan-babbling"):
        plan = plan_babbling(
            model, demos, args.samples, size=args.size, spread=args.spread,
            random_state=args.seed,
        )  # fmt: skip
    if traj_out is not None:
        _write_trajectory(traj_out, plan, model, args.speed)  # checked before the CSV
    write_csv(out, list(plan.joints), plan.q)
    print(plan.summary())
    print(f"{plan.q.shape[0]} postures ({', '.join(plan.joints)}) written to {out}")
    print(
        "next: record the robot's end-effector position at each posture (or along the "
        "trajectory), then fit on every round: lpalfd fit --robot-data <first round> "
        "<this round> --config robot.toml --demos ..."
    )
    return 0


def _write_trajectory(path: Any, plan: Any, model: Any, speed: float) -> None:
    from lpalfd.skills.joint_trajectory import write_joint_trajectory
    from lpalfd.skills.tour import through_postures, tour
    from lpalfd.teach.controller import limits_vector
    from lpalfd.transfer.skill import full_joint_columns

    names = list(model.joints)
    lim = model.limits
    vel = limits_vector(lim.get("velocity") or None, names, "[robot] velocity_limits")
    acc = limits_vector(lim.get("acceleration") or None, names, "[robot] acceleration_limits")
    how = f"at {speed:g} x the robot's limits"
    # without the robot's limits: the fallback as it is (not scaled by --speed)
    if vel is None:
        vel = np.full(len(names), FALLBACK_VELOCITY)
        how = f"at {FALLBACK_VELOCITY:g} rad/s: no [robot] velocity_limits"
    else:
        vel = speed * vel
    if acc is None:
        acc = np.full(len(names), FALLBACK_ACCELERATION)
        how += f", {FALLBACK_ACCELERATION:g} rad/s^2: no [robot] acceleration_limits"
    else:
        acc = speed * acc
    home = np.clip(model.robot_home, plan.lower, plan.upper)
    order = tour(plan.q, home, vel)
    # from the home posture, through every planned posture, back home
    q = np.vstack([home, plan.q[order], home])
    t, q, qd = through_postures(q, velocity_limits=vel, acceleration_limits=acc)
    # every robot joint, held ones at their value (at rest), as the rollout writes them
    full = list(model.order) or [*names, *model.fixed]
    cols = full_joint_columns(q, names, model.fixed, full)
    vcols = full_joint_columns(qd, names, dict.fromkeys(model.fixed, 0.0), full)
    write_joint_trajectory(path, t, cols, full, velocities=vcols, derivatives=False)
    print(
        f"JointTrajectory through {plan.q.shape[0]} postures over {t[-1]:.0f} s "
        f"({t[-1] / 60:.1f} min, {how}; from and back to the home posture) written to "
        f"{path}",
        file=sys.stdout,
    )
