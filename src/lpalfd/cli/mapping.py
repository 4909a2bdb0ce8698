"""``lpalfd suggest-mapping``: the posture mapping found from the babbling, as TOML to paste."""

from __future__ import annotations

import argparse
import sys
from typing import Any


def register(subparsers: Any) -> None:
    """Add the ``suggest-mapping`` command."""
    p = subparsers.add_parser(
        "suggest-mapping",
        help="search the posture mapping teacher -> robot from the babbling (prints TOML)",
        description="Search the joint correspondences (which teacher joint, sign, offset) that "
        "make the robot's babbling and the teacher's kinematics most alike, and print the best "
        "as a [posture_mapping] section to paste into robot.toml (the report, with the "
        "runner-ups, goes to stderr).",
    )
    p.add_argument("--robot-data", required=True, help="babbling CSV/NPZ: robot joints, x, y, z")
    p.add_argument(
        "--config",
        required=True,
        help="robot.toml ([robot] joints, [home], [teacher]; its [posture_mapping] is ignored)",
    )
    p.add_argument(
        "--demos",
        nargs="+",
        default=[],
        help="demonstration files (as for fit): mappings within a few %% of the best score "
        "are then decided by the estimated transfer error of these demonstrations, as fit "
        "does",
    )
    p.add_argument("--drop-invalid", action="store_true", help="skip invalid/duplicated rows")
    p.set_defaults(func=_cmd_suggest)


def _cmd_suggest(args: argparse.Namespace) -> int:
    from lpalfd.correspondence.auto_mapping import auto_mapping
    from lpalfd.teach import workflow as tw

    cfg = tw.load_config(args.config, drop_invalid=args.drop_invalid)
    q, x, _ = tw.read_robot_babbling(args.robot_data, cfg.joints, drop_invalid=args.drop_invalid)
    teacher = cfg.teacher.load()
    res = auto_mapping(
        teacher,
        q,
        x,
        # homes as given in [home]; a robot home derived from a hand-written mapping would
        # bias the search toward that mapping, so the babbling's median is used then
        teacher_home=cfg.teacher_home,
        robot_home=cfg.robot_home if cfg.auto_mapping else None,
        transform=cfg.transfer_settings.aux_transform,
        robot_names=cfg.joints,
        random_state=cfg.transfer_settings.seed,
    )
    if args.demos:
        from lpalfd.transfer.mapping_choice import choose_mapping

        demos = tw.read_demos(
            args.demos, teacher.joint_names, drop_invalid=args.drop_invalid, people=cfg.people
        )
        from lpalfd.cli.teach import _user_warnings

        with _user_warnings("suggest-mapping"):
            tw.warn_position_only(demos, "position")
        res, _ = choose_mapping(
            res, teacher, q, x, demos, settings=cfg.settings(), teacher_home=cfg.teacher_home,
            robot_home=cfg.robot_home if cfg.auto_mapping else None,
        )  # fmt: skip
    print(res.report(), file=sys.stderr)
    print(res.to_toml())
    return 0
