"""Pictures of a skill: where the robot is estimated to go, and its joints over time.

:func:`plot_skill` draws (1) the demonstrations in the teacher frame, (2) in the robot
frame the target paths (the demonstrations located by ``T_R^H``), the paths the robot is
estimated to follow (the forward model learned from its babbling), the rollout's
estimated path when the model is at hand, and the samples clipped to the babbled joint
ranges, all with equal axis scales, and (3) each robot joint over time with its babbled
range. :func:`animate_skill` makes a GIF of a simulated arm (its URDF) drawing the skill
beside the human model drawing the demonstration.
"""

from __future__ import annotations

import os
from pathlib import Path
from typing import Any

import numpy as np
from numpy.typing import NDArray

from lpalfd.io.atomic import atomic_write
from lpalfd.transfer.model import TransferModel
from lpalfd.transfer.skill import Skill, rollout_estimate

__all__ = ["animate_skill", "plot_skill"]


def _equal_axes(ax: Any, pts: NDArray[np.float64]) -> None:
    """Equal scales on the three axes of a 3-D plot (a letter keeps its shape)."""
    lo, hi = pts.min(axis=0), pts.max(axis=0)
    centre, half = (lo + hi) / 2, max(float(np.max(hi - lo)) / 2, 1e-3) * 1.1
    ax.set_xlim(centre[0] - half, centre[0] + half)
    ax.set_ylim(centre[1] - half, centre[1] + half)
    ax.set_zlim(centre[2] - half, centre[2] + half)
    ax.set_box_aspect((1, 1, 1))


def _save(fig: Any, path: str | os.PathLike[str], **kw: Any) -> Path:
    dest = Path(path)
    fmt = dest.suffix.lstrip(".").lower() or "png"
    with atomic_write(dest, "wb") as fh:
        fig.savefig(fh, format=fmt, **kw)
    return dest


def plot_skill(
    skill: Skill, path: str | os.PathLike[str], *, model: TransferModel | None = None
) -> Path:
    """Write the skill's figure to ``path`` (.png, .pdf, .svg), atomically."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig = plt.figure(figsize=(15, 5))
    ax1 = fig.add_subplot(1, 3, 1, projection="3d")
    ax2 = fig.add_subplot(1, 3, 2, projection="3d")
    ax3 = fig.add_subplot(1, 3, 3)
    robot_pts = []
    for i, d in enumerate(skill.demonstrations):
        c = f"C{i % 10}"
        p, r, t = d.demo_path, d.robot_path, d.target_path
        ax1.plot(p[:, 0], p[:, 1], p[:, 2], color=c, label=d.name)
        est = d.extra.get("estimated_error_m")
        lab = f"{d.name} estimated" + ("" if est is None else f" ({est * 1000:.2f} mm)")
        ax2.plot(t[:, 0], t[:, 1], t[:, 2], "--", color=c, alpha=0.5, label=f"{d.name} target")
        ax2.plot(r[:, 0], r[:, 1], r[:, 2], color=c, label=lab)
        at_bound = np.any(
            (d.joints <= skill.lower + 1e-9) | (d.joints >= skill.upper - 1e-9), axis=1
        )
        if at_bound.any():
            ax2.scatter(*r[at_bound].T, color="red", s=12, label=f"{d.name}: clipped to range")
        robot_pts += [r, t]
    t_roll, q_roll = skill.rollout()
    if model is not None:
        est = rollout_estimate(skill, model, q_roll)
        if est is not None:
            pr = est.predicted
            ax2.plot(
                *pr.T, color="k", lw=1, label=f"rollout estimated ({est.mean_m * 1000:.2f} mm)"
            )
            robot_pts.append(pr)
    _equal_axes(ax1, np.vstack([d.demo_path for d in skill.demonstrations]))
    _equal_axes(ax2, np.vstack(robot_pts))
    ax1.set_title("demonstrations (teacher frame)")
    ax2.set_title("robot frame: target and estimated paths")
    for ax in (ax1, ax2):
        ax.set_xlabel("x (m)")
        ax.set_ylabel("y (m)")
        ax.set_zlabel("z (m)")
        ax.legend(fontsize=7)
    for j, name in enumerate(skill.joints):
        c = f"C{j % 10}"
        ax3.plot(t_roll, q_roll[:, j], color=c, label=name)
        ax3.axhspan(skill.lower[j], skill.upper[j], color=c, alpha=0.06)
        ax3.axhline(skill.lower[j], color=c, lw=0.5, ls=":")
        ax3.axhline(skill.upper[j], color=c, lw=0.5, ls=":")
    ax3.set_xlabel("t (s)")
    ax3.set_ylabel("joint (rad)")
    ax3.set_title("rollout joints; bands: babbled ranges")
    ax3.legend(fontsize=7)
    fig.tight_layout()
    dest = _save(fig, path, dpi=100)
    plt.close(fig)
    return dest


def animate_skill(
    skill: Skill,
    robot: Any,
    path: str | os.PathLike[str],
    *,
    teacher: Any | None = None,
    demo: int = 0,
    fps: int = 20,
    max_frames: int = 60,
) -> Path:
    """An animated GIF: the robot (links as lines, from its model) drawing the skill's
    rollout, beside the teacher drawing the demonstration.

    Parameters
    ----------
    skill : Skill
    robot : Arm
        The simulated robot (e.g. ``load_arm(urdf, ...)``), joints in ``skill.joints``
        order: only used to draw it.
    teacher : Arm, optional
        Default: the shipped human arm (for a task-space demonstration, its IK traces the
        demonstration from its home posture).
    """
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    from matplotlib.animation import PillowWriter

    from lpalfd.kinematics.registry import load_arm
    from lpalfd.transfer.chain import trace

    if list(robot.joint_names) != list(skill.joints):
        from lpalfd.exceptions import ConfigError

        raise ConfigError(
            f"the arm's joints {list(robot.joint_names)} are not the skill's {skill.joints}"
        )
    teacher = teacher or load_arm("human")
    d = skill.demonstrations[demo]
    _, q_r = skill.rollout()
    q_h = trace(teacher, d.demo_path[None], teacher.home).q[0]
    n = max(len(q_r), len(q_h))
    frames = np.linspace(0, n - 1, min(n, max_frames)).round().astype(int)
    links_r = robot.link_positions(q_r[np.minimum(frames, len(q_r) - 1)])
    links_h = teacher.link_positions(q_h[np.minimum(frames, len(q_h) - 1)])
    fig = plt.figure(figsize=(10, 5))
    axes = [fig.add_subplot(1, 2, k, projection="3d") for k in (1, 2)]
    titles = ("teacher: demonstration", f"robot: skill ({len(skill.joints)} joints)")
    drawn = []
    for ax, links, title, path_pts in (
        (axes[0], links_h, titles[0], d.demo_path),
        (axes[1], links_r, titles[1], d.target_path),
    ):
        ax.plot(*path_pts.T, "--", color="grey", lw=1)
        _equal_axes(ax, np.vstack([links.reshape(-1, 3), path_pts]))
        ax.set_title(title)
        (arm_line,) = ax.plot([], [], [], "o-", color="C0", lw=3)
        (trail,) = ax.plot([], [], [], color="C3", lw=1.5)
        drawn.append((arm_line, trail, links))

    def update(i: int) -> list[Any]:
        out = []
        for arm_line, trail, links in drawn:
            pts = links[i]
            arm_line.set_data_3d(pts[:, 0], pts[:, 1], pts[:, 2])
            tr = links[: i + 1, -1]
            trail.set_data_3d(tr[:, 0], tr[:, 1], tr[:, 2])
            out += [arm_line, trail]
        return out

    dest = Path(path)
    import tempfile

    # PillowWriter writes to a file name: render next to the destination, then rename.
    # The frames go straight to the writer, not through FuncAnimation.save: that draws
    # every frame twice on a non-interactive canvas (its draw_idle after each update, then
    # the writer's savefig), the same GIF in twice the time.
    with tempfile.TemporaryDirectory(dir=dest.parent if str(dest.parent) else ".") as tmp:
        tmp_gif = Path(tmp) / "anim.gif"
        writer = PillowWriter(fps=fps)
        with writer.saving(fig, tmp_gif, dpi=72):
            for i in range(len(frames)):
                update(i)
                writer.grab_frame()
        plt.close(fig)
        with atomic_write(dest, "wb") as fh:
            fh.write(tmp_gif.read_bytes())
    return dest
