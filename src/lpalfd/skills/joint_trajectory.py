"""Export a joint trajectory shaped like ROS ``trajectory_msgs/JointTrajectory`` (JSON/YAML).

The file is the message itself, so ROS tools take it as is (e.g.
``ros2 topic pub --once /arm_controller/joint_trajectory
trajectory_msgs/msg/JointTrajectory "$(cat traj.yaml)"``, or ``json.load`` +
``rosidl_runtime_py.set_message_fields``)::

    {"header": {"stamp": {"sec": 0, "nanosec": 0}, "frame_id": ""},
     "joint_names": ["j1", ...],
     "points": [{"positions": [...], "velocities": [...], "accelerations": [...],
                 "effort": [], "time_from_start": {"sec": 0, "nanosec": 0}}, ...]}

``time_from_start`` is relative to the first sample. Because the content must stay a
valid message it carries no lpalfd format tag (an exception to the project's
saved-file convention). YAML needs PyYAML (``pip install pyyaml``); JSON is the default.
"""

from __future__ import annotations

import json
import os
from collections.abc import Sequence
from pathlib import Path
from typing import Any, Literal

import numpy as np
from numpy.typing import ArrayLike, NDArray

from lpalfd._checks import as_float_array
from lpalfd.exceptions import ConfigError, FileFormatError

__all__ = ["joint_trajectory_message", "read_joint_trajectory", "write_joint_trajectory"]

FloatArray = NDArray[np.float64]


def _duration(seconds: float) -> dict[str, int]:
    """builtin_interfaces/Duration of a non-negative time (nanosecond rounding, carried)."""
    ns = round(seconds * 1e9)
    return {"sec": ns // 1_000_000_000, "nanosec": ns % 1_000_000_000}


def joint_trajectory_message(
    t: ArrayLike,
    q: ArrayLike,
    joint_names: Sequence[str],
    *,
    velocities: ArrayLike | None = None,
    accelerations: ArrayLike | None = None,
    derivatives: bool = True,
    frame_id: str = "",
) -> dict[str, Any]:
    """A JointTrajectory-shaped dict of plain Python lists and ints.

    Parameters
    ----------
    t : array_like (T,)
        Strictly increasing times (s); ``time_from_start = t - t[0]``.
    q : array_like (T, n)
        Joint positions.
    joint_names : sequence of n str
    velocities, accelerations : array_like (T, n), optional
        Given derivatives; when absent and ``derivatives`` is True they are computed with
        :func:`lpalfd.skills.timing.joint_derivatives`; otherwise left empty (``[]``,
        as ROS does for unspecified fields).
    frame_id : str
        ``header.frame_id``.
    """
    from lpalfd.skills.timing import joint_derivatives

    tt = as_float_array(t, "t", ndim=1, min_rows=1)
    qq = as_float_array(q, "q", ndim=2)
    names = [str(n) for n in joint_names]
    if qq.shape != (tt.size, len(names)):
        raise ConfigError(
            f"q must have shape (len(t), len(joint_names)) = ({tt.size}, {len(names)}), "
            f"got {qq.shape}"
        )
    if len(set(names)) != len(names):
        raise ConfigError(f"joint_names must be unique, got {names}")
    if tt.size > 1 and np.any(np.diff(tt) <= 0):
        raise ConfigError("t must increase strictly")
    qd = qdd = None
    if derivatives and tt.size > 1 and (velocities is None or accelerations is None):
        qd, qdd = joint_derivatives(tt, qq)
    if velocities is not None:
        qd = as_float_array(velocities, "velocities", ndim=2, n_cols=len(names))
    if accelerations is not None:
        qdd = as_float_array(accelerations, "accelerations", ndim=2, n_cols=len(names))
    for arr, what in ((qd, "velocities"), (qdd, "accelerations")):
        if arr is not None and arr.shape[0] != tt.size:
            raise ConfigError(f"{what} has {arr.shape[0]} rows, t has {tt.size}")
    points = []
    for i in range(tt.size):
        points.append(
            {
                "positions": qq[i].tolist(),
                "velocities": [] if qd is None else qd[i].tolist(),
                "accelerations": [] if qdd is None else qdd[i].tolist(),
                "effort": [],
                "time_from_start": _duration(float(tt[i] - tt[0])),
            }
        )
    return {
        "header": {"stamp": {"sec": 0, "nanosec": 0}, "frame_id": frame_id},
        "joint_names": names,
        "points": points,
    }


def _format(path: Path, fmt: str | None) -> str:
    if fmt is None:
        fmt = "yaml" if path.suffix.lower() in (".yaml", ".yml") else "json"
    if fmt not in ("json", "yaml"):
        raise ConfigError(f"format must be 'json' or 'yaml', got {fmt!r}")
    return fmt


def _yaml():
    try:
        import yaml
    except ImportError:
        raise ConfigError(
            "YAML needs PyYAML (pip install pyyaml); or write JSON (a .json file name)"
        ) from None
    return yaml


def write_joint_trajectory(
    path: str | os.PathLike[str],
    t: ArrayLike,
    q: ArrayLike,
    joint_names: Sequence[str],
    *,
    format: Literal["json", "yaml"] | None = None,
    **kw: Any,
) -> Path:
    """Write :func:`joint_trajectory_message` atomically as JSON (default) or YAML.

    ``format`` defaults to YAML for a ``.yaml``/``.yml`` name, JSON otherwise; other
    keywords go to :func:`joint_trajectory_message`.
    """
    from lpalfd.io.atomic import atomic_write

    p = Path(path)
    fmt = _format(p, format)
    msg = joint_trajectory_message(t, q, joint_names, **kw)
    if fmt == "yaml":
        text = _yaml().safe_dump(msg, sort_keys=False, default_flow_style=None)
    else:
        text = json.dumps(msg, indent=1) + "\n"
    with atomic_write(p) as fh:
        fh.write(text)
    return p


def read_joint_trajectory(
    path: str | os.PathLike[str],
) -> tuple[FloatArray, FloatArray, list[str], FloatArray | None, FloatArray | None]:
    """Read a JointTrajectory-shaped JSON/YAML file.

    Returns
    -------
    t (T,), positions (T, n), joint_names, velocities (T, n) or None, accelerations or None
    """
    p = Path(path)
    if not p.is_file():
        raise FileNotFoundError(f"trajectory file not found: {p}")
    text = p.read_text(encoding="utf-8")
    try:
        msg = _yaml().safe_load(text) if _format(p, None) == "yaml" else json.loads(text)
    except ConfigError:
        raise
    except Exception as exc:  # the parsers' own errors, one line
        raise FileFormatError(f"{p}: not valid {_format(p, None).upper()}: {exc}") from None
    try:
        names = [str(n) for n in msg["joint_names"]]
        pts = msg["points"]
        t = np.array(
            [pt["time_from_start"]["sec"] + 1e-9 * pt["time_from_start"]["nanosec"] for pt in pts]
        )
        q = np.array([pt["positions"] for pt in pts], dtype=float).reshape(len(pts), len(names))

        def field(key: str) -> FloatArray | None:
            rows = [pt.get(key, []) for pt in pts]
            if not rows or all(len(r) == 0 for r in rows):
                return None
            return np.array(rows, dtype=float).reshape(len(pts), len(names))

        return t, q, names, field("velocities"), field("accelerations")
    except (KeyError, TypeError, ValueError) as exc:
        raise FileFormatError(
            f"{p}: not a JointTrajectory (joint_names, points[positions, time_from_start]): "
            f"{type(exc).__name__}: {exc}"
        ) from None
