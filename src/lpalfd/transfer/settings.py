"""The transfer chain's settings, each declared once.

A setting is one field of :class:`TransferSettings` whose ``metadata`` says everything
else about it: its type and bounds (or choices), where ``robot.toml`` has it
(``[section] key``), its help text, its command-line flag where there is one, its name in
a saved model and what a model saved before it existed had. The three readers derive from
these declarations, so they cannot drift apart:

* ``robot.toml`` (:func:`read_toml_settings`, used by :func:`lpalfd.teach.config.parse_config`;
  the known keys of each section: :func:`toml_keys`),
* the command line (:func:`cli_flags`: ``lpalfd transfer``/``stream`` add these flags),
* the Python API (:class:`TransferSettings` checks its values when it is made) and a saved
  model's settings (:meth:`TransferSettings.from_dict`).

Every value is checked by one idiom, :mod:`lpalfd.io.values` (types checked, never
coerced), so a wrong value is one line naming the file, ``[section] key`` (or the API
field) and what is valid, in the manner of scikit-learn's ``_parameter_constraints``.
Every default is :mod:`lpalfd.transfer.defaults`'s.
"""

from __future__ import annotations

import dataclasses
from collections.abc import Callable, Mapping
from dataclasses import dataclass, field
from typing import Any

from lpalfd.correspondence.sizing import SIZES, check_centre, check_rotation, check_size
from lpalfd.exceptions import ConfigError, FileFormatError
from lpalfd.io.limits import MAX_N_BASIS
from lpalfd.io.values import MISSING, get_bool, get_float, get_int, get_list_of, get_str
from lpalfd.skills.dmp import DERIVATIVES, MAX_OVERSAMPLE
from lpalfd.transfer import defaults

__all__ = [
    "SETTINGS",
    "Setting",
    "TransferSettings",
    "cli_flags",
    "read_toml_settings",
    "read_toml_table",
    "toml_keys",
]

#: [fit] ik_tol above this (m) is refused: the correspondences would be anything.
MAX_IK_TOL = 0.01
#: [lpa] memory_limit_gb above this is refused (a petabyte; 1e300 overflowed).
MAX_MEMORY_GB = 1e6
#: [dmp] alpha_z / beta_z / alpha_x above this are refused.
MAX_DMP_GAIN = 1e4
#: Largest cross-validation fold count and grid size of ``[tune]`` (each grid point is a
#: full LPA fit per fold).
MAX_TUNE_CV = 50
MAX_TUNE_GRID = 100
#: Workspace alignment's rough-alignment modes, T_aux's forms and scales, re-timings.
ALIGN_MODES = ("translation", "rotation", "full")
AUX_TRANSFORMS = ("similarity", "rigid", "affine")
AUX_SCALES = ("spread", "lsq")
TIME_ALIGNMENTS = ("dtw", "none")
#: What the skill reproduces (issue 27): the hand's position, or its pose (position and
#: orientation); "auto": the pose where the babbling and every demonstration have it.
TASKS = ("auto", "position", "pose")


@dataclass(frozen=True)
class Setting:
    """One setting: how a value is checked and where each reader finds it.

    ``kind`` is ``bool``, ``int``, ``float``, ``str``, ``list[int]`` / ``list[float]``
    (``"ints"``, ``"floats"``), ``"table"`` (a sub-table of settings: ``keys``) or
    ``"custom"`` (``check(value, where)`` returns the checked value).
    """

    kind: Any
    help: str = ""
    #: robot.toml ``[section] key`` (None: not in robot.toml)
    section: str | None = None
    key: str | None = None
    minimum: float | None = None
    maximum: float | None = None
    min_inclusive: bool = True
    max_inclusive: bool = True
    choices: tuple[str, ...] | None = None
    check: Callable[[Any, str], Any] | None = None
    max_len: int | None = None
    unique: bool = False
    #: a table's keys (``kind="table"``), each a Setting with ``key``
    keys: tuple[Setting, ...] = ()
    #: the command-line flag (a bool's flag turns it off: ``--no-refine``)
    flag: str | None = None
    #: kept in a saved model's settings (under the field's name)
    saved: bool = True
    #: the value of a model saved before the setting existed (default: ``default``)
    legacy: Any = MISSING
    #: a table key whose value is stored in another form: (stored key, conversion)
    stored_as: tuple[str, Callable[[Any], Any]] | None = None
    #: filled in from the TransferSettings field
    name: str = ""
    default: Any = None

    def read(self, section: Mapping[str, Any], where: str, key: str | None = None) -> Any:
        """``section[key]`` checked (``where``: the file and ``[section]``, for errors)."""
        k = key or self.key or self.name
        bounds = {"minimum": self.minimum, "maximum": self.maximum}
        floats = bounds | {
            "min_inclusive": self.min_inclusive,
            "max_inclusive": self.max_inclusive,
        }
        if self.kind is bool:
            return get_bool(section, k, where)
        if self.kind is int:
            return get_int(section, k, where, **bounds)  # type: ignore[arg-type]
        if self.kind is float:
            return get_float(section, k, where, **floats)
        if self.kind is str:
            return get_str(section, k, where, choices=self.choices)
        if self.kind in ("ints", "floats"):
            item = int if self.kind == "ints" else float
            extra = bounds if item is int else floats
            return get_list_of(
                section, k, where, item, max_len=self.max_len, unique=self.unique,
                **{n: v for n, v in extra.items() if v is not None},
            )  # fmt: skip
        if self.kind == "custom":
            assert self.check is not None
            if not isinstance(section, Mapping) or k not in section:
                raise ConfigError(f"{where} {k} is required")
            return self.check(section[k], f"{where} {k}")
        raise TypeError(f"setting {self.name!r}: unknown kind {self.kind!r}")

    def describe(self) -> str:
        """What is valid, for a help text (``one of [...]``, ``in [a, b]``, ...)."""
        if self.choices:
            return f"one of {list(self.choices)}"
        lo, hi = self.minimum, self.maximum
        if lo is None and hi is None:
            return ""
        if lo is not None and hi is not None:
            a = "[" if self.min_inclusive else "("
            b = "]" if self.max_inclusive else ")"
            return f"in {a}{lo:g}, {hi:g}{b}"
        if lo is not None:
            return f"{'>=' if self.min_inclusive else '>'} {lo:g}"
        return f"{'<=' if self.max_inclusive else '<'} {hi:g}"


def _n_basis(value: Any, where: str) -> Any:
    if value == "auto":
        return "auto"
    return get_int({"n_basis": value}, "n_basis", where.removesuffix(" n_basis"),
                   minimum=1, maximum=MAX_N_BASIS)  # fmt: skip


def _size(value: Any, where: str) -> Any:
    return check_size(value, where)


def _optional(check: Callable[[Any, str], Any]) -> Callable[[Any, str], Any]:
    """A setting whose default is None (unset): None passes, any other value is checked."""

    def run(value: Any, where: str) -> Any:
        return None if value is None else check(value, where)

    return run


def _gb_to_bytes(gb: float) -> int:
    return int(gb * 2**30)


#: [lpa] keys (LocalProcrustesAnalysis's parameters).
LPA_KEYS = (
    Setting(int, "clusters' smallest size (the paper's n_min)", key="n_min", minimum=2),
    Setting(float, "smallest cluster weight (the paper's c_min)", key="c_min", minimum=0.0),
    Setting(int, "EM initialisations", key="n_init", minimum=1, maximum=100),
    Setting(int, "most clusters", key="max_components", minimum=1, maximum=100_000),
    Setting(str, "the mapping error reported", key="mapping_error", choices=("rms", "paper")),
    Setting(int, "the LPA's random seed", key="random_state", minimum=0, maximum=2**32 - 1),
    Setting(str, "sparse or dense responsibilities", key="algorithm",
            choices=("auto", "sparse", "dense")),
    Setting(float, "responsibilities below this are dropped (sparse)", key="resp_tol",
            minimum=0.0, maximum=0.1, min_inclusive=False),
    # the fit refuses (one line) when it estimates needing more than this
    Setting(float, "the fit's memory limit (GB)", key="memory_limit_gb", minimum=0.0,
            maximum=MAX_MEMORY_GB, min_inclusive=False,
            stored_as=("memory_limit", _gb_to_bytes)),
)  # fmt: skip
_GAIN = {"minimum": 0.0, "min_inclusive": False, "maximum": MAX_DMP_GAIN}
#: [dmp] keys (the DMP's parameters, :data:`lpalfd.skills.dmp.PARAMS`).
DMP_KEYS = (
    Setting("custom", '"auto" or a basis count per joint', key="n_basis", check=_n_basis),
    Setting(float, 'the largest rollout deviation of n_basis = "auto" (rad)', key="auto_tol",
            minimum=0.0, min_inclusive=False),
    Setting(str, "how the fit's derivatives are taken", key="derivatives", choices=DERIVATIVES),
    Setting(int, "the spline fit's oversampling", key="oversample", minimum=1,
            maximum=MAX_OVERSAMPLE),
    # gains (1/s); the paper's are 25, 6.25 and 1: 1e300 failed as "give times in
    # seconds", far from the key
    Setting(float, "spring-damper gain of Eq. (13)", key="alpha_z", **_GAIN),
    Setting(float, "stiffness (default alpha_z / 4)", key="beta_z", **_GAIN),
    Setting(float, "decay rate of the phase, Eq. (15)", key="alpha_x", **_GAIN),
    Setting(float, 'scaling = "span": a joint moving less than this fraction of its range '
            "is not scaled", key="span_tol", minimum=0.0),
    Setting(float, "ridge factor of the weights' fit", key="regularization", minimum=0.0),
    Setting(str, "spatial scaling of the forcing term", key="scaling", choices=("span", "none")),
)  # fmt: skip


def _setting(default: Any = MISSING, *, factory: Any = None, **decl: Any) -> Any:
    """A TransferSettings field and its declaration (:class:`Setting`'s arguments)."""
    meta = {"setting": decl}
    if factory is not None:
        return field(default_factory=factory, metadata=meta)
    return field(default=default, metadata=meta)


@dataclass
class TransferSettings:
    """How the chain is run: one field per setting, each declared once (its type, bounds,
    ``robot.toml`` key, help, flag; :data:`SETTINGS`), every default from
    :mod:`lpalfd.transfer.defaults`. Values are checked when it is made (ConfigError)."""

    refine: bool = _setting(
        defaults.REFINE, kind=bool, section="transfer", key="refine", flag="--no-refine",
        help="keep the LPA's joints as they are (the paper's method; default: refine them "
        "on the robot's babbling, as [transfer] refine in robot.toml says)",
    )  # fmt: skip
    error_threshold: float = _setting(
        defaults.ERROR_THRESHOLD, kind=float, section="transfer", key="error_threshold",
        minimum=0.0, min_inclusive=False, flag="--error-threshold",
        help=f"warn when the estimated mean error exceeds this (m; default "
        f"{defaults.ERROR_THRESHOLD:g})",
    )  # fmt: skip
    lpa: dict[str, Any] = _setting(
        factory=lambda: dict(defaults.LPA_PARAMS), kind="table", section="lpa", keys=LPA_KEYS,
        help="LPA hyper-parameters",
    )  # fmt: skip
    dmp: dict[str, Any] = _setting(
        factory=lambda: dict(defaults.DMP_PARAMS), kind="table", section="dmp", keys=DMP_KEYS,
        help="DMP hyper-parameters",
    )  # fmt: skip
    # lpalfd 0.1 fitted teach models without re-timing (and with n_init 1)
    task: str = _setting(
        defaults.TASK, kind=str, section="fit", key="task", choices=TASKS, legacy="position",
        help="what the skill reproduces: the hand's position, or its pose (position and "
        "orientation); auto: the pose where the babbling and every demonstration have an "
        "orientation",
    )  # fmt: skip
    time_alignment: str = _setting(
        defaults.TIME_ALIGNMENT, kind=str, section="fit", key="time_alignment",
        choices=TIME_ALIGNMENTS, legacy="none",
        help="re-time the demonstrations onto the first before the DMP fit",
    )  # fmt: skip
    alignment_mode: str = _setting(
        defaults.ALIGNMENT_MODE, kind=str, section="alignment", key="mode",
        choices=ALIGN_MODES, help="the workspace alignment's rough-alignment mode",
    )  # fmt: skip
    # lpalfd 0.1 fitted the paper's affine T_aux
    aux_transform: str = _setting(
        defaults.AUX_TRANSFORM, kind=str, section="alignment", key="transform",
        choices=AUX_TRANSFORMS, legacy="affine", help="the form of T_aux",
    )  # fmt: skip
    aux_scale: str = _setting(
        defaults.AUX_SCALE, kind=str, section="alignment", key="scale", choices=AUX_SCALES,
        help="T_aux's scale: the spreads' ratio or least squares",
    )  # fmt: skip
    # models before the placement option had the arms' size
    size: str | float = _setting(
        defaults.SKILL_SIZE, kind="custom", check=_size, section="placement", key="size",
        legacy="arms", choices=None, help=f"the skill's size on the robot: one of {SIZES} or "
        "a scale (robot m per teacher m)",
    )  # fmt: skip
    centre: list[float] | None = _setting(
        None, kind="custom", check=_optional(check_centre), section="placement", key="centre",
        help="the skill's centre (x, y, z in the robot frame, m)",
    )  # fmt: skip
    #: the skill turned about its centre (degrees about the robot frame's x, y, z)
    rotation: list[float] | None = _setting(
        None, kind="custom", check=_optional(check_rotation), section="placement",
        key="rotation", help="the skill turned about its centre (degrees about x, y, z)",
    )  # fmt: skip
    holdout: float = _setting(
        defaults.HOLDOUT, kind=float, section="fit", key="holdout", minimum=0.0, maximum=0.5,
        max_inclusive=False, help="fraction of correspondences held out for the error",
    )  # fmt: skip
    refit: bool = _setting(
        defaults.REFIT, kind=bool, section="fit", key="refit",
        help="refit the final model on every correspondence",
    )  # fmt: skip
    seed: int = _setting(
        0, kind=int, section="fit", key="seed", minimum=0, maximum=2**32 - 1,
        help="random seed of the fit",
    )  # fmt: skip
    # robot.toml calls it [fit] workspace_tolerance
    outside_tolerance: float = _setting(
        defaults.OUTSIDE_TOLERANCE, kind=float, section="fit", key="workspace_tolerance",
        minimum=0.0, help="a demonstration point this far (m) from the babbling is outside",
    )  # fmt: skip
    # metres: above a centimetre the correspondences are not a posture's (1e300 passed
    # every held-out check with "0.00 mm")
    ik_tol: float = _setting(
        defaults.CORRESPONDENCE_IK_TOL, kind=float, section="fit", key="ik_tol", minimum=0.0,
        min_inclusive=False, maximum=MAX_IK_TOL, help="the teacher IK's tolerance (m)",
    )  # fmt: skip
    drop_outliers: bool = _setting(
        defaults.DROP_OUTLIERS, kind=bool, help="drop the babbling's gross outliers"
    )
    tune_n_min: list[int] = _setting(
        factory=lambda: list(defaults.TUNE_N_MIN), kind="ints", section="tune", key="n_min",
        minimum=2, max_len=MAX_TUNE_GRID, unique=True, saved=False,
        help="n_min grid of fit --tune",
    )  # fmt: skip
    tune_c_min: list[float] | None = _setting(
        None, kind="floats", section="tune", key="c_min", minimum=0.0, max_len=MAX_TUNE_GRID,
        unique=True, saved=False, help="c_min grid of fit --tune (default: [lpa] c_min)",
    )  # fmt: skip
    tune_cv: int = _setting(
        defaults.TUNE_CV, kind=int, section="tune", key="cv", minimum=2, maximum=MAX_TUNE_CV,
        saved=False, help="cross-validation folds of fit --tune",
    )  # fmt: skip

    def __post_init__(self) -> None:
        where = "TransferSettings"
        for s in SETTINGS.values():
            value = getattr(self, s.name)
            if s.kind == "table":
                _check_table(s, value, f"{where} {s.name}", stored=True)
            elif value is not None or s.default is not None:
                s.read({s.name: value}, where, key=s.name)

    def to_dict(self) -> dict[str, Any]:
        """JSON form (stored in the model): the saved settings, tables copied."""
        return {
            s.name: dict(getattr(self, s.name)) if s.kind == "table" else getattr(self, s.name)
            for s in SETTINGS.values()
            if s.saved
        }

    @classmethod
    def from_dict(cls, d: dict[str, Any], where: str = "settings") -> TransferSettings:
        """Inverse of :meth:`to_dict`; also reads an lpalfd 0.1 model's ``config``.

        Every value is type-checked (a saved model is read as untrusted input: a
        ``"false"`` string is not ``True``, ``n_basis`` is bounded before a DMP allocates);
        a key a model saved before the setting existed takes the setting's ``legacy``
        value.
        """
        if not isinstance(d, dict):
            raise FileFormatError(f"{where} must be an object, got {type(d).__name__}")
        values: dict[str, Any] = {}
        for s in SETTINGS.values():
            if not s.saved:
                continue
            if s.kind == "table":
                given = d.get(s.name, {})
                if not isinstance(given, dict):
                    raise FileFormatError(f"{where} {s.name} must be an object")
                _check_table(s, given, f"{where} {s.name}", stored=True)
                values[s.name] = s.default | dict(given)
            elif s.name in d:
                unset = d[s.name] is None and s.default is None
                values[s.name] = None if unset else s.read(d, where, key=s.name)
            elif s.legacy is not MISSING:
                values[s.name] = s.legacy
        return cls(**values)


def _check_table(s: Setting, table: Any, where: str, *, stored: bool) -> dict[str, Any]:
    """A table's keys checked: ``stored`` (the API's and a saved model's form: a key kept
    in another form, e.g. ``memory_limit`` bytes, is passed as it is) or robot.toml's
    (converted to the stored form). Unknown keys pass (robot.toml refuses them first)."""
    if not isinstance(table, Mapping):
        raise ConfigError(f"{where} must be a table of key = value, got {table!r}")
    out: dict[str, Any] = {}
    for k in s.keys:
        assert k.key is not None
        if k.key not in table:
            continue
        if k.kind != "custom" and table[k.key] is None:
            out[k.key] = None
            continue
        value = k.read(table, where)
        if k.stored_as is not None and not stored:
            name, convert = k.stored_as
            out[name] = convert(value)
        else:
            out[k.key] = value
    return out


def _declare() -> dict[str, Setting]:
    out = {}
    for f in dataclasses.fields(TransferSettings):
        default = f.default if f.default is not dataclasses.MISSING else f.default_factory()  # type: ignore[misc]
        out[f.name] = Setting(**f.metadata["setting"], name=f.name, default=default)
    return out


#: Every setting, by its TransferSettings field name: the one declaration.
SETTINGS: dict[str, Setting] = _declare()


def toml_keys() -> dict[str, set[str]]:
    """The robot.toml sections and keys that the settings read (tables: their keys)."""
    out: dict[str, set[str]] = {}
    for s in SETTINGS.values():
        if s.section is None:
            continue
        keys = {k.key for k in s.keys if k.key} if s.kind == "table" else {s.key or s.name}
        out.setdefault(s.section, set()).update(keys)
    return out


def read_toml_settings(raw: Mapping[str, Any], where: str) -> TransferSettings:
    """The settings of a parsed robot.toml (``where``: its path, for errors): each given
    key checked by its declaration, the rest at their defaults."""
    values: dict[str, Any] = {}
    for s in SETTINGS.values():
        if s.section is None or s.section not in raw:
            continue
        sec = raw[s.section]
        w = f"{where} [{s.section}]"
        if s.kind == "table":
            values[s.name] = s.default | read_toml_table(s.name, sec, w)
        elif (s.key or s.name) in sec:
            values[s.name] = s.read(sec, w)
    return TransferSettings(**values)


def read_toml_table(name: str, section: Mapping[str, Any], where: str) -> dict[str, Any]:
    """The keys given in a table setting's robot.toml section (``"lpa"``, ``"dmp"``),
    each checked, in the stored form (``memory_limit_gb`` -> ``memory_limit`` bytes)."""
    return _check_table(SETTINGS[name], section, where, stored=False)


def cli_flags() -> dict[str, Setting]:
    """The settings that have a command-line flag, by flag."""
    return {s.flag: s for s in SETTINGS.values() if s.flag}
