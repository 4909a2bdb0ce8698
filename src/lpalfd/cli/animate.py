"""``lpalfd animate``: a GIF of a simulated arm drawing a skill, beside the human model."""

from __future__ import annotations

import argparse
from typing import Any

from lpalfd.cli._types import integer


def register(subparsers: Any) -> None:
    """Add the ``animate`` command."""
    p = subparsers.add_parser(
        "animate",
        help="animated GIF of a simulated arm (URDF) drawing the skill, beside the human model",
        description="Draw the skill's rollout on a simulated robot (its URDF, links as lines) "
        "beside the human model drawing the demonstration. The URDF is only used to draw.",
    )
    p.add_argument("skill", help="skill.json written by 'lpalfd transfer'")
    p.add_argument("--urdf", required=True, help="the robot's URDF (or a shipped arm: pr2, meka)")
    p.add_argument("--base", help="base link of the chain")
    p.add_argument("--tip", help="tip link")
    p.add_argument("--demo", type=integer, default=0, help="which demonstration (index)")
    p.add_argument("--fps", type=integer, default=20, help="frames per second")
    p.add_argument(
        "--frames",
        type=integer,
        default=60,
        help="frames drawn (default 60; each takes ~0.1-0.3 s)",
    )
    p.add_argument("-o", "--output", required=True, help="GIF file to write")
    p.set_defaults(func=_cmd_animate)


def _cmd_animate(args: argparse.Namespace) -> int:
    from lpalfd.exceptions import ConfigError
    from lpalfd.io.atomic import check_output_path
    from lpalfd.kinematics.registry import KNOWN_ARMS, load_arm
    from lpalfd.teach.plots import animate_skill
    from lpalfd.transfer.skill import Skill

    out = check_output_path(args.output, inputs=[args.skill, args.urdf], what="animation")
    skill = Skill.load(args.skill)
    if not 0 <= args.demo < len(skill.demonstrations):
        raise ConfigError(
            f"--demo must be in [0, {len(skill.demonstrations) - 1}], got {args.demo}"
        )
    if not 1 <= args.fps <= 100:
        raise ConfigError(f"--fps must be in [1, 100], got {args.fps}")
    if not 2 <= args.frames <= 1000:
        raise ConfigError(f"--frames must be in [2, 1000], got {args.frames}")
    known = args.urdf.lower() in KNOWN_ARMS
    if not known and (args.base is None or args.tip is None):
        raise ConfigError("--base and --tip are required with a URDF file")
    arm = load_arm(
        args.urdf,
        base_link=args.base,
        tip_link=args.tip,
        active_joints=None if known else skill.joints,
        fixed_positions=None if known else skill.fixed or None,
    )
    animate_skill(skill, arm, out, demo=args.demo, fps=args.fps, max_frames=args.frames)
    print(f"animation written to {out}")
    return 0
