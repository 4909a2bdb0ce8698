"""The user's robot description (``robot.toml``): joints, posture mapping, homes, teacher,
LPA hyper-parameters.

Example::

    [robot]
    joints = ["j0", "j1", "j2", "j3"]      # columns of babble.csv, in order
    [posture_mapping]                      # robot = matrix @ [teacher; 1]
    matrix = [[0,1,0,0,0],[1,0,0,0,0],[0,0,1,0,1.5708],[0,0,0,1,0],[0,0,0,0,1]]
    # or: permutation = [1, 0, 2, 3], signs = [1, 1, 1, 1], offsets = [0, 0, 1.5708, 0]
    # or: robot = "meka"   (a shipped matrix)
    [home]
    human = [0.3, 0.2, 0.0, 1.2]           # or robot = [...]  (teacher = ... for a robot teacher)
    [lpa]
    n_min = 15
    c_min = 0.005

Optional sections: ``[teacher]`` (``urdf``, ``base``, ``tip``, ``joints``: a teacher robot
whose model is known; or ``babbling`` and ``joints``: a teacher robot known only by its
own babbling, modelled by :class:`~lpalfd.kinematics.learned.BabbledArm`; default the
shipped human arm), ``[alignment]`` (``mode``),
``[fit]`` (``holdout``, ``refit``, ``seed``, ``workspace_tolerance``, ``ik_tol``),
``[tune]`` (``n_min``, ``c_min`` grids, ``cv``), ``[transfer]`` (``refine``,
``error_threshold``), ``[dmp]`` (DMP parameters), ``[babbling]`` (:data:`BABBLING_KEYS`:
babbling table columns, ROS bag topics and pairing) and ``[demonstrations]``
(:data:`DEMONSTRATION_KEYS`: how people's motion is read).
"""

from __future__ import annotations

import copy
import os
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np
from numpy.typing import NDArray

from lpalfd.correspondence.posture import PostureMapping
from lpalfd.exceptions import ConfigError
from lpalfd.io.tables import read_toml
from lpalfd.io.values import get_bool, get_float, get_int, get_list_of, get_str
from lpalfd.transfer.settings import SETTINGS, TransferSettings, read_toml_settings, toml_keys
from lpalfd.transfer.teacher import TEACHER_MAX_SAMPLES, TeacherSpec

__all__ = [
    "BABBLING_KEYS",
    "DEMONSTRATION_KEYS",
    "TeachConfig",
    "TeacherSpec",
    "check_names_table",
    "load_config",
]

#: ``[babbling]`` keys and what each one is: the one list that the parser, ``lpalfd
#: fit --help`` and docs/demonstrations.md (checked by a test) follow.
BABBLING_KEYS = {
    "position": "babbling table: the 3 measured position columns (default x, y, z)",
    "joint_topic": "ROS bag: the sensor_msgs/JointState topic (default /joint_states)",
    "pose_topic": "ROS bag: the end-effector topic (required): geometry_msgs PoseStamped, "
    "PoseWithCovarianceStamped, TransformStamped, PointStamped, tf2_msgs/TFMessage, or "
    "unstamped Pose, Transform, Point (paired by the bag's receive time)",
    "child_frame": "ROS bag: the end-effector frame of a tf2_msgs/TFMessage topic",
    "tolerance": "ROS bag: largest time gap (s) of a joint/pose pair (default 0.01)",
    "time_source": '"header" (default: header stamps) or "log" (the bag\'s receive times)',
    "pairing": '"nearest" (default) or "previous": a pose takes the latest joint message '
    "at or before it (a pose a node computes from the joint states it received)",
    "typestore": "ROS 2 sqlite3 bags without message definitions: a rosbags type store "
    '(default "ros2_humble")',
}
#: ``[demonstrations]`` keys (people's motion: skeleton CSV, BVH, C3D) and what each is.
DEMONSTRATION_KEYS = {
    "arm": '"left" (default) or "right": the demonstrator\'s arm (--arm)',
    "units": 'length unit of skeleton CSV and BVH positions: "m", "cm", "mm", "in", "ft" or '
    "a factor to metres (default m for CSV, cm for BVH; C3D files state theirs) (--units)",
    "lowpass_hz": "low-pass cut-off (Hz) of the keypoints against jitter (--lowpass)",
    "missing": '"error" (default) or "interpolate": empty keypoint cells of a skeleton '
    "CSV (--missing)",
    "keypoints": 'skeleton CSV column names per role, e.g. { elbow = "LELB", wrist = '
    '["LWRA", "LWRB"] } (a list is averaged) (--keypoint elbow=LELB)',
    "joints": 'BVH joint names per role, e.g. { shoulder = "UpperArm_R" } '
    "(--bvh-joint shoulder=UpperArm_R)",
    "markers": 'C3D marker names per role, e.g. { wrist = ["LWRA", "LWRB"] } '
    "(--marker wrist=LWRA+LWRB)",
    "orientation": "true: also the hand's orientation of BVH and C3D demonstrations (the "
    "BVH hand joint's frame; the C3D wrist bar and hand markers), for a pose task "
    "([fit] task); default false (the wrist path only)",
}

_SECTIONS = {
    "robot": {
        "joints",
        "name",
        "fixed",
        "order",
        "velocity_limits",
        "acceleration_limits",
        "position_limits",
    },
    "babbling": set(BABBLING_KEYS),
    "demonstrations": set(DEMONSTRATION_KEYS),
    "posture_mapping": {
        "matrix",
        "permutation",
        "signs",
        "offsets",
        "robot",
        "auto",
        "teacher_rest",
    },
    "home": {"human", "teacher", "robot"},
    "teacher": {
        "model",
        "urdf",
        "base",
        "tip",
        "joints",
        "name",
        "babbling",
        "k",
        "degree",
        "drop_invalid",
    },
    # the transfer settings' sections and keys: their declarations
    # (lpalfd.transfer.settings), the one list the API, the CLI and saved models follow
    **toml_keys(),
}


#: TeachConfig's old attribute names of settings whose field is named otherwise.
_SETTING_ALIASES = {"workspace_tolerance": "outside_tolerance"}


@dataclass
class TeachConfig:
    """Parsed ``robot.toml``."""

    joints: list[str]
    mapping: PostureMapping
    teacher: TeacherSpec = field(default_factory=TeacherSpec)
    teacher_home: NDArray[np.float64] | None = None
    robot_home: NDArray[np.float64] | None = None
    #: the posture mapping is searched from the babbling at fit time
    auto_mapping: bool = False
    #: robot joints held at constant values (not in the babbling), name -> value
    fixed: dict[str, float] = field(default_factory=dict)
    #: every robot joint in the controller's order (moving and held ones)
    order: list[str] = field(default_factory=list)
    #: joint velocity / acceleration limits (rad/s, rad/s^2), name -> value
    velocity_limits: dict[str, float] | None = None
    acceleration_limits: dict[str, float] | None = None
    #: joint position limits (rad), name -> (lower, upper): how far a planned babbling
    #: round (lpalfd plan-babbling) may go beyond the babbled ranges
    position_limits: dict[str, tuple[float, float]] | None = None
    #: babbling: measured position columns, and a ROS recording's topics
    babbling_position: list[str] = field(default_factory=lambda: ["x", "y", "z"])
    bag: dict[str, Any] = field(default_factory=dict)
    #: options for people's motion (skeleton CSV, BVH, C3D)
    people: dict[str, Any] = field(default_factory=dict)
    #: how the transfer chain runs: robot.toml's [lpa], [dmp], [alignment], [placement],
    #: [fit], [tune] and [transfer] (lpalfd.transfer.settings)
    transfer_settings: TransferSettings = field(default_factory=TransferSettings)
    robot_name: str = "robot"
    source: str = ""

    def settings(self) -> TransferSettings:
        """How the transfer chain runs for this configuration (a copy)."""
        return copy.deepcopy(self.transfer_settings)

    def __getattr__(self, name: str) -> Any:
        # the settings read as the configuration's attributes (cfg.seed, cfg.refine; and
        # cfg.workspace_tolerance, robot.toml's name of outside_tolerance)
        fields = self.__dict__.get("transfer_settings")
        name = _SETTING_ALIASES.get(name, name)
        if fields is not None and name in SETTINGS:
            return getattr(fields, name)
        raise AttributeError(f"{type(self).__name__!r} object has no attribute {name!r}")

    def __setattr__(self, name: str, value: Any) -> None:
        # cfg.refine = False sets the setting (not a shadow attribute settings() ignores)
        name = _SETTING_ALIASES.get(name, name)
        if name in SETTINGS:
            setattr(self.transfer_settings, name, value)
        else:
            object.__setattr__(self, name, value)

    def to_dict(self) -> dict[str, Any]:
        """JSON-compatible form."""
        return {
            "joints": self.joints,
            "mapping": self.mapping.matrix.tolist(),
            **self.transfer_settings.to_dict(),
            "robot_name": self.robot_name,
            "source": self.source,
        }


def _get_list(sec: dict[str, Any], key: str, where: str, kind: type = float) -> list[Any]:
    """A non-empty list of ``kind`` (checked, never coerced: see :mod:`lpalfd.io.values`).

    Floats must be finite; strings non-empty.
    """
    return get_list_of(sec, key, where, kind)


def load_config(path: str | os.PathLike[str], *, drop_invalid: bool = False) -> TeachConfig:
    """Read and validate ``robot.toml`` (``ValueError`` naming the file and the key).

    ``drop_invalid`` skips invalid rows of a ``[teacher] babbling`` file (as
    ``[teacher] drop_invalid = true`` does) instead of failing.
    """
    raw = read_toml(path)
    return parse_config(
        raw, base_dir=Path(path).resolve().parent, source=str(path), drop_invalid=drop_invalid
    )


def parse_config(
    raw: dict[str, Any],
    *,
    base_dir: str | os.PathLike[str] = ".",
    source: str = "config",
    drop_invalid: bool = False,
) -> TeachConfig:
    """Validate a configuration dictionary (the parsed TOML)."""
    where = source
    for sec, val in raw.items():
        if sec not in _SECTIONS:
            raise ConfigError(f"{where}: unknown section [{sec}]; known: {sorted(_SECTIONS)}")
        if not isinstance(val, dict):
            raise ConfigError(f"{where}: {sec} must be a [section]")
        unknown = set(val) - _SECTIONS[sec]
        if unknown:
            raise ConfigError(
                f"{where}: unknown key(s) {sorted(unknown)} in [{sec}]; known: "
                f"{sorted(_SECTIONS[sec])}"
            )
    robot = raw.get("robot")
    if not robot or "joints" not in robot:
        raise ConfigError(
            f"{where}: [robot] joints = [...] (the babbling joint columns) is required"
        )
    joints = _get_list(robot, "joints", f"{where} [robot]", str)
    if len(set(joints)) != len(joints) or {"x", "y", "z", "t"} & set(joints):
        raise ConfigError(f"{where}: [robot] joints must be unique and not x/y/z/t, got {joints}")
    robot_name = get_str(robot, "name", f"{where} [robot]", default="robot")

    fixed, order = _parse_fixed(robot, joints, where)
    teacher = _parse_teacher(raw.get("teacher", {}), Path(base_dir), where, drop_invalid)
    arm = teacher.load()
    pm = raw.get("posture_mapping") or {}
    auto = pm.get("auto", False)
    if not isinstance(auto, bool):
        raise ConfigError(f"{where}: [posture_mapping] auto must be true or false, got {auto!r}")
    if auto and set(pm) - {"auto"}:
        raise ConfigError(
            f"{where}: [posture_mapping] auto = true searches the mapping from the babbling; "
            f"remove {sorted(set(pm) - {'auto'})} (or set auto = false)"
        )
    # with auto = true the mapping is found at fit time; a placeholder until then
    mapping = (
        _identity_mapping(len(joints), arm.n_joints)
        if auto
        else _parse_mapping(pm, arm.n_joints, where)
    )
    if mapping.n_target != len(joints):
        raise ConfigError(
            f"{where}: the posture mapping gives {mapping.n_target} robot joints but [robot] "
            f"lists {len(joints)} ({joints}); the matrix must be "
            f"{len(joints) + 1}x{arm.n_joints + 1}"
        )
    if mapping.n_source != arm.n_joints:
        raise ConfigError(
            f"{where}: the posture mapping expects {mapping.n_source} teacher joints but the "
            f"teacher {arm.name!r} has {arm.n_joints} ({list(arm.joint_names)}); the matrix "
            f"must be {len(joints) + 1}x{arm.n_joints + 1}"
        )
    cfg = TeachConfig(joints=joints, mapping=mapping, teacher=teacher, source=source)
    cfg.robot_name = robot_name
    cfg.auto_mapping, cfg.fixed, cfg.order = auto, fixed, order
    cfg.velocity_limits = _parse_limits(robot, "velocity_limits", order, where)
    cfg.acceleration_limits = _parse_limits(robot, "acceleration_limits", order, where)
    cfg.position_limits = _parse_position_limits(robot, joints, where)
    cfg.babbling_position, cfg.bag = _parse_babbling(raw.get("babbling", {}), where)
    cfg.people = _parse_people(raw.get("demonstrations", {}), where)

    home = raw.get("home", {})
    teacher_key = [k for k in ("human", "teacher") if k in home]
    if teacher_key and "robot" in home:
        raise ConfigError(
            f"{where}: give either the teacher (human) home or the robot home, not both"
        )
    if len(teacher_key) > 1:
        raise ConfigError(f"{where}: [home] human and teacher are the same key; give one")
    if teacher_key:
        h = np.asarray(_get_list(home, teacher_key[0], f"{where} [home]"), float)
        if h.size != arm.n_joints:
            raise ConfigError(
                f"{where}: [home] {teacher_key[0]} has {h.size} values, the teacher has "
                f"{arm.n_joints} joints"
            )
        outside = (h < arm.lower - 1e-9) | (h > arm.upper + 1e-9)
        if outside.any():
            j = int(np.argmax(outside))
            raise ConfigError(
                f"{where}: [home] {teacher_key[0]}[{j}] ({arm.joint_names[j]}) = {h[j]:g} rad is "
                f"outside the teacher's range [{arm.lower[j]:.4g}, {arm.upper[j]:.4g}] "
                "(radians)"
            )
        cfg.teacher_home = h
        cfg.robot_home = None if auto else mapping.forward(h)[0]
    elif "robot" in home:
        r = np.asarray(_get_list(home, "robot", f"{where} [home]"), float)
        if r.size != len(joints):
            raise ConfigError(
                f"{where}: [home] robot has {r.size} values, [robot] has {len(joints)} joints"
            )
        cfg.robot_home = r
        # with auto = true the teacher home is found with the mapping at fit time
        cfg.teacher_home = None if auto else arm.clip(mapping.inverse(r))[0]
    elif arm.home is not None:
        cfg.teacher_home = np.asarray(arm.home, float)
        cfg.robot_home = None if auto else mapping.forward(cfg.teacher_home)[0]
    else:
        raise ConfigError(f"{where}: [home] human = [...] or robot = [...] is required")
    if teacher.kind == "babbling" and cfg.teacher_home is not None:
        out = (cfg.teacher_home < arm.lower - 1e-9) | (cfg.teacher_home > arm.upper + 1e-9)
        if out.any():
            j = int(np.argmax(out))
            raise ConfigError(
                f"{where}: [home] the teacher home {cfg.teacher_home.tolist()} is outside "
                f"the teacher's babbled range: joint {arm.joint_names[j]} = "
                f"{cfg.teacher_home[j]:.4f} not in [{arm.lower[j]:.4f}, {arm.upper[j]:.4f}]"
            )

    cfg.transfer_settings = read_toml_settings(raw, where)
    try:
        from lpalfd.skills.dmp import DMP

        DMP(**cfg.transfer_settings.dmp)
    except (TypeError, ValueError) as exc:
        raise ConfigError(f"{where}: [dmp]: {exc}") from None
    return cfg


def _parse_teacher(
    sec: dict[str, Any], base_dir: Path, where: str, drop_invalid: bool = False
) -> TeacherSpec:
    if "urdf" in sec and "babbling" in sec:
        raise ConfigError(
            f"{where}: [teacher] give either urdf (a known model) or babbling (a teacher "
            "robot known by its babbling data), not both"
        )
    if "babbling" in sec:
        return _parse_babbling_teacher(sec, base_dir, where, drop_invalid)
    extra = sorted({"k", "degree", "drop_invalid"} & set(sec))
    if extra:
        raise ConfigError(f"{where}: [teacher] {extra} only apply with babbling = '...'")
    w = f"{where} [teacher]"
    model = get_str(sec, "model", w, default="human")
    if not sec or (model == "human" and "urdf" not in sec):
        return TeacherSpec()
    if "urdf" not in sec:
        raise ConfigError(
            f"{where}: [teacher] model = {sec.get('model')!r} is not supported; use the "
            "default human model, urdf = 'teacher.urdf' with base and tip links, or "
            "babbling = 'teacher_babble.csv' with joints"
        )
    for k in ("base", "tip"):
        if k not in sec:
            raise ConfigError(f"{where}: [teacher] {k} = '<link name>' is required with urdf")
    urdf = get_str(sec, "urdf", w)
    base, tip = get_str(sec, "base", w), get_str(sec, "tip", w)
    name = get_str(sec, "name", w, default="")
    p = Path(urdf)
    if not p.is_absolute():
        p = base_dir / p
    if not p.is_file():
        raise FileNotFoundError(f"{where}: [teacher] urdf file not found: {p}")
    joints = _get_list(sec, "joints", f"{where} [teacher]", str) if "joints" in sec else None
    from lpalfd.io.limits import MAX_TEXT_FILE_BYTES, check_file_size

    check_file_size(p, f"{w} urdf", maximum=MAX_TEXT_FILE_BYTES)
    try:
        text = p.read_text(encoding="utf-8")
    except UnicodeDecodeError as exc:
        raise ConfigError(
            f"{w} urdf {str(p)!r} is not UTF-8 text (byte {exc.start}); save it as UTF-8"
        ) from None
    spec = TeacherSpec(
        kind="urdf",
        urdf_text=text,
        urdf_path=str(p),
        base=base,
        tip=tip,
        joints=joints,
        name=name or p.stem,
    )
    spec.load()  # fail early on a bad chain
    return spec


def _parse_babbling_teacher(
    sec: dict[str, Any], base_dir: Path, where: str, drop_invalid: bool
) -> TeacherSpec:
    """A teacher robot known only by its babbling: read it now (line-numbered errors)."""
    from lpalfd.io.tables import read_babbling

    if "joints" not in sec:
        raise ConfigError(
            f"{where}: [teacher] joints = [...] (the teacher babbling's joint columns) is "
            "required with babbling"
        )
    joints = _get_list(sec, "joints", f"{where} [teacher]", str)
    if len(set(joints)) != len(joints) or {"x", "y", "z", "t"} & set(joints):
        raise ConfigError(f"{where}: [teacher] joints must be unique and not x/y/z/t, got {joints}")
    for key in ("base", "tip", "model"):
        if key in sec:
            raise ConfigError(f"{where}: [teacher] {key} does not apply with babbling")
    w = f"{where} [teacher]"
    p = Path(get_str(sec, "babbling", w))
    name = get_str(sec, "name", w, default="")
    if not p.is_absolute():
        p = base_dir / p
    if not p.is_file():
        raise FileNotFoundError(f"{where}: [teacher] babbling file not found: {p}")
    params: dict[str, Any] = {}
    for key in ("k", "degree"):
        if key in sec:
            params[key] = get_int(sec, key, w, minimum=0 if key == "degree" else 1)
    drop = get_bool(sec, "drop_invalid", w, default=False)
    q, x, table = read_babbling(p, joints, drop_invalid=drop or drop_invalid)
    n_babbled = int(q.shape[0])
    if n_babbled > TEACHER_MAX_SAMPLES:
        keep = np.sort(np.random.default_rng(0).permutation(n_babbled)[:TEACHER_MAX_SAMPLES])
        q, x = q[keep], x[keep]
    spec = TeacherSpec(
        kind="babbling",
        joints=joints,
        name=name or p.stem,
        babbling_path=str(p),
        params=params,
        n_babbled=n_babbled,
        dropped=[(int(ln), str(why)) for ln, why in table.dropped],
        babble_q=q,
        babble_x=x,
    )
    try:
        spec.load()  # fail early: too few samples, a joint that does not move, bad k
    except ValueError as exc:
        raise ConfigError(f"{where}: [teacher] babbling {p}: {exc}") from None
    return spec


def _identity_mapping(n_robot: int, n_teacher: int) -> PostureMapping:
    m = np.zeros((n_robot + 1, n_teacher + 1))
    m[np.arange(min(n_robot, n_teacher)), np.arange(min(n_robot, n_teacher))] = 1.0
    m[-1, -1] = 1.0
    return PostureMapping(m, name="placeholder (auto)")


#: [robot] velocity_limits / acceleration_limits (rad/s, rad/s^2) outside this are refused:
#: 1e-300 stretched a rollout to 1.7e300 s.
LIMIT_RANGE = (1e-3, 1e4)
#: |entries| of a [posture_mapping] matrix (a coefficient or an offset in rad).
MAX_MAPPING_VALUE = 100.0


def _parse_limits(
    robot: dict[str, Any], key: str, order: list[str], where: str
) -> dict[str, float] | None:
    """``[robot] velocity_limits = { j0 = 2.0, ... }`` (or one number for every joint)."""
    if key not in robot:
        return None
    v = robot[key]
    if isinstance(v, (int, float)) and not isinstance(v, bool):
        v = dict.fromkeys(order, v)
    if not isinstance(v, dict):
        raise ConfigError(f"{where}: [robot] {key} must be a table joint = limit or a number")
    _check_every_joint(v, order, f"{where}: [robot] {key} must give every joint {order}")
    out = {}
    for j, lim in v.items():
        lo, hi = LIMIT_RANGE
        if (
            isinstance(lim, bool)
            or not isinstance(lim, (int, float))
            or not (np.isfinite(lim) and lo <= lim <= hi)
        ):
            unit = "rad/s (or m/s)" if key.startswith("velocity") else "rad/s^2 (or m/s^2)"
            raise ConfigError(
                f"{where}: [robot] {key}.{j} must be a number in [{lo:g}, {hi:g}] {unit}, "
                f"got {lim!r}"
            )
        out[str(j)] = float(lim)
    return out


def _check_every_joint(table: dict[str, Any], joints: list[str], message: str) -> None:
    """A per-joint table names exactly ``joints``: ``message`` plus what is off."""
    missing = [j for j in joints if j not in table]
    unknown = [j for j in table if j not in joints]
    if missing or unknown:
        raise ConfigError(f"{message} (missing {missing}, unknown {unknown})")


def _parse_position_limits(
    robot: dict[str, Any], joints: list[str], where: str
) -> dict[str, tuple[float, float]] | None:
    """``[robot] position_limits = { j0 = [-2.9, 2.9], ... }`` for every babbled joint."""
    if "position_limits" not in robot:
        return None
    v = robot["position_limits"]
    if not isinstance(v, dict):
        raise ConfigError(
            f"{where}: [robot] position_limits must be a table joint = [lower, upper] (rad)"
        )
    _check_every_joint(
        v, joints, f"{where}: [robot] position_limits must give every joint of [robot] joints "
        f"{joints}",
    )  # fmt: skip
    out = {}
    for j, lim in v.items():
        ok = (
            isinstance(lim, list)
            and len(lim) == 2
            and all(isinstance(b, int | float) and not isinstance(b, bool) for b in lim)
            and all(np.isfinite(b) and abs(b) <= _MAX_POSITION_LIMIT for b in lim)
            and lim[0] < lim[1]
        )
        if not ok:
            raise ConfigError(
                f"{where}: [robot] position_limits.{j} must be [lower, upper] in radians "
                f"(finite, lower < upper, |value| <= {_MAX_POSITION_LIMIT:g}), got {lim!r}"
            )
        out[str(j)] = (float(lim[0]), float(lim[1]))
    return out


#: A joint limit beyond this many radians (10 turns) is a unit error (degrees), not a joint.
_MAX_POSITION_LIMIT = 20 * np.pi


def _parse_babbling(sec: dict[str, Any], where: str) -> tuple[list[str], dict[str, Any]]:
    """``[babbling] position = ["px", "py", "pz"]`` and a ROS recording's topics."""
    pos = ["x", "y", "z"]
    if "position" in sec:
        pos = _get_list(sec, "position", f"{where} [babbling]", str)
        if len(pos) != 3 or len(set(pos)) != 3:
            raise ConfigError(
                f"{where}: [babbling] position must name 3 distinct columns, got {pos}"
            )
    bag: dict[str, Any] = {}
    w = f"{where} [babbling]"
    from lpalfd.data.rosbag import PAIRINGS, TIME_SOURCES

    choices = {"time_source": TIME_SOURCES, "pairing": PAIRINGS}
    for key in ("joint_topic", "pose_topic", "child_frame", "time_source", "pairing", "typestore"):
        if key in sec:
            bag[key] = get_str(sec, key, w, choices=choices.get(key))
    if "tolerance" in sec:
        bag["tolerance"] = get_float(sec, "tolerance", w, minimum=0.0, min_inclusive=False)
    return pos, bag


def check_names_table(value: Any, where: str) -> dict[str, str | list[str]]:
    """A ``role = name`` (or ``role = [names]``, averaged) table of people's keypoints,
    BVH joints or C3D markers, checked: roles of :data:`lpalfd.data.skeleton.ROLES`,
    non-empty names."""
    from lpalfd.data.skeleton import ROLES

    if not isinstance(value, dict):
        raise ConfigError(
            f'{where} must be a table role = name (or [names]), e.g. {{ elbow = "LELB" }}, '
            f"got {value!r}"
        )
    out: dict[str, str | list[str]] = {}
    for role, names in value.items():
        if role not in ROLES:
            raise ConfigError(f"{where}: unknown role {role!r}; roles: {list(ROLES)}")
        if isinstance(names, str) and names.strip():
            out[role] = names.strip()
        elif (
            isinstance(names, list)
            and names
            and all(isinstance(n, str) and n.strip() for n in names)
        ):
            out[role] = [n.strip() for n in names]
        else:
            raise ConfigError(
                f"{where}.{role} must be a name or a non-empty list of names, got {names!r}"
            )
    return out


def _parse_people(sec: dict[str, Any], where: str) -> dict[str, Any]:
    """``[demonstrations]``: options for skeleton CSV, BVH and C3D demonstrations."""
    from lpalfd.data.skeleton import UNITS

    w = f"{where} [demonstrations]"
    out: dict[str, Any] = {}
    if "arm" in sec:
        out["arm"] = get_str(sec, "arm", w, choices=("left", "right"))
    if "units" in sec:
        u = sec["units"]
        if isinstance(u, str):
            out["units"] = get_str(sec, "units", w, choices=sorted(UNITS))
        else:
            out["units"] = get_float(sec, "units", w, minimum=0.0, min_inclusive=False)
    if "lowpass_hz" in sec:
        out["lowpass_hz"] = get_float(sec, "lowpass_hz", w, minimum=0.0, min_inclusive=False)
    if "missing" in sec:
        out["missing"] = get_str(sec, "missing", w, choices=("error", "interpolate"))
    if "orientation" in sec:
        out["orientation"] = get_bool(sec, "orientation", w)
    for key in ("keypoints", "joints", "markers"):
        if key in sec:
            out[key] = check_names_table(sec[key], f"{w} {key}")
    return out


def _parse_fixed(
    robot: dict[str, Any], joints: list[str], where: str
) -> tuple[dict[str, float], list[str]]:
    """``[robot] fixed = { name = value }`` and ``order = [...]`` (every joint)."""
    fixed_raw = robot.get("fixed", {})
    if not isinstance(fixed_raw, dict):
        raise ConfigError(
            f"{where}: [robot] fixed must be a table of joint = value, e.g. "
            f"fixed = {{ joint_5 = 0.52 }}, got {fixed_raw!r}"
        )
    fixed: dict[str, float] = {}
    for name, v in fixed_raw.items():
        if isinstance(v, bool) or not isinstance(v, (int, float)) or not np.isfinite(v):
            raise ConfigError(f"{where}: [robot] fixed.{name} must be a number (rad), got {v!r}")
        if name in joints:
            raise ConfigError(f"{where}: [robot] joint {name!r} is both babbled (joints) and fixed")
        fixed[str(name)] = float(v)
    order = robot.get("order")
    if order is None:
        return fixed, [*joints, *fixed]
    if not isinstance(order, list) or not all(isinstance(o, str) for o in order):
        raise ConfigError(f"{where}: [robot] order must be a list of joint names")
    if sorted(order) != sorted([*joints, *fixed]):
        raise ConfigError(
            f"{where}: [robot] order must list every joint once: the babbled "
            f"{joints} and the fixed {list(fixed)}, got {order}"
        )
    return fixed, list(order)


def _parse_mapping(sec: dict[str, Any] | None, n_teacher: int, where: str) -> PostureMapping:
    if not sec:
        raise ConfigError(
            f"{where}: [posture_mapping] is required (matrix = [[...]], or permutation / "
            "signs / offsets, or robot = 'meka')"
        )
    given = [k for k in ("matrix", "permutation", "robot") if k in sec]
    if len(given) != 1:
        raise ConfigError(
            f"{where}: [posture_mapping] needs exactly one of matrix, permutation, robot or "
            f"auto = true, got {given}"
        )
    rest = None
    if "teacher_rest" in sec:
        rest = _get_list(sec, "teacher_rest", f"{where} [posture_mapping]", float)
        if len(rest) != n_teacher:
            raise ConfigError(
                f"{where}: [posture_mapping] teacher_rest needs {n_teacher} values (one per "
                f"teacher joint), got {len(rest)}"
            )
    mapping = _parse_mapping_form(sec, n_teacher, where)
    if rest is not None:
        mapping = PostureMapping(mapping.matrix, name=mapping.name, source_rest=rest)
    return mapping


def _parse_mapping_form(sec: dict[str, Any], n_teacher: int, where: str) -> PostureMapping:
    try:
        w = f"{where} [posture_mapping]"
        if "matrix" in sec:
            m = sec["matrix"]
            if not isinstance(m, list) or not m or not all(isinstance(r, list) for r in m):
                raise ConfigError("matrix must be a non-empty list of rows")
            if len({len(r) for r in m}) != 1:
                raise ConfigError(f"matrix rows have different lengths {[len(r) for r in m]}")
            rows = [
                get_list_of(
                    {f"matrix[{i}]": r}, f"matrix[{i}]", w, float,
                    minimum=-MAX_MAPPING_VALUE, maximum=MAX_MAPPING_VALUE,
                )
                for i, r in enumerate(m)
            ]  # fmt: skip
            matrix = np.asarray(rows, dtype=float)
            if matrix.shape[0] > 1 and matrix.shape[1] > 1 and not np.any(matrix[:-1, :-1]):
                # every teacher posture -> one robot posture: nothing to learn from (a zero
                # matrix was fitted to a 1e14 scale and a 1e16 mm error, exit 0)
                raise ConfigError(
                    "matrix maps every teacher posture to the same robot posture (its "
                    "joint columns are all zero); hold joints with [robot] fixed instead"
                )
            return PostureMapping(matrix, name="config")
        if "robot" in sec:
            return PostureMapping.for_robot(get_str(sec, "robot", w))
        perm = get_list_of(sec, "permutation", w, int, minimum=-1)
        used = [p for p in perm if p >= 0]
        if len(set(used)) != len(used):
            raise ConfigError(
                f"permutation {perm} repeats a teacher joint; one teacher joint drives at "
                "most one robot joint here (write a matrix for more)"
            )
        signs = get_list_of(sec, "signs", w, float, default=None)
        if signs is not None and any(sg == 0 for sg in signs):
            raise ConfigError(
                f"signs {signs} has a 0 (a held joint): write permutation -1 for it and its "
                "value in offsets"
            )
        return PostureMapping.from_permutation(
            perm,
            signs,
            get_list_of(sec, "offsets", w, float, default=None),
            n_source=n_teacher,
            name="config",
        )
    except (TypeError, ValueError) as exc:
        raise ConfigError(f"{where}: [posture_mapping]: {exc}") from None
