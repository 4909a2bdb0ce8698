"""Reading the user's tables (CSV / NPZ / TOML) with line-numbered errors; writing CSV.

Every reader raises ``ValueError`` with the file name and, for tables, the line numbers
of the offending rows, so a user can fix the file. Writers go through
:func:`atomic_write`: the data are written to a temporary file in the destination's
directory and renamed over the destination only when complete, so a failure never
leaves a half-written output.
"""

from __future__ import annotations

import csv
import io
import os
import tomllib
from collections.abc import Callable, Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, Literal, overload

import numpy as np
from numpy.typing import NDArray

from lpalfd._checks import read_npz
from lpalfd.exceptions import DataError
from lpalfd.io.atomic import atomic_write
from lpalfd.io.limits import (
    MAX_BABBLING_SAMPLES,
    MAX_COLUMNS,
    MAX_CONFIG_BYTES,
    MAX_CONFIG_DEPTH,
    MAX_ROLLOUT_SAMPLES,
    MAX_TEXT_FILE_BYTES,
    check_depth,
    check_file_size,
    check_npz,
    check_size,
    depth_guard,
)
from lpalfd.taskspace import POSITION
from lpalfd.taskspace.rotations import QUAT_COLUMNS, from_quaternions

__all__ = [
    "Table",
    "read_babbling",
    "read_demo",
    "read_table",
    "read_toml",
    "write_csv",
]

#: The end-effector columns of babbling and demonstration tables: the position space's.
XYZ = POSITION.columns
#: The end-effector orientation columns: a unit quaternion, scalar last (scipy, ROS).
QUAT = QUAT_COLUMNS
#: How many bad rows an error message lists before "...".
_MAX_LISTED = 8
#: Largest magnitude of a table value (metres, radians, seconds): beyond it a value is a
#: unit mistake or a corrupt file, and the fits' linear algebra overflows.
MAX_ABS_VALUE = 1e6
#: A babbled joint whose range is narrower than this (radians) does not move.
MIN_JOINT_RANGE = 1e-6
#: Sampling period bounds of a demonstration (seconds): 1 MHz to 1 Hz. A recording in
#: milliseconds (dt = 10 "s" for 100 Hz) was read as a skill 1000x too slow.
DT_RANGE = (1e-6, 1.0)


@dataclass
class Table:
    """A numeric table read from a file.

    Attributes
    ----------
    columns : list of str
        Column names (header row).
    data : ndarray of shape (N, len(columns))
    lines : ndarray of int, shape (N,)
        The 1-based line number of every row in the file (0 for NPZ input).
    dropped : list of (line, reason)
        Rows skipped by ``drop_invalid``.
    """

    columns: list[str]
    data: NDArray[np.float64]
    lines: NDArray[np.int64]
    path: str = ""
    dropped: list[tuple[int, str]] = field(default_factory=list)

    def column(self, name: str) -> NDArray[np.float64]:
        """One column by name."""
        return self.data[:, self.columns.index(name)]

    def select(self, names: Sequence[str]) -> NDArray[np.float64]:
        """The named columns, in the given order."""
        idx = [self.columns.index(n) for n in names]
        return self.data[:, idx]


def _listing(items: Sequence[str]) -> str:
    shown = "; ".join(items[:_MAX_LISTED])
    more = f"; ... ({len(items) - _MAX_LISTED} more)" if len(items) > _MAX_LISTED else ""
    return shown + more


def _check_file(path: str | os.PathLike[str], what: str) -> Path:
    p = Path(path)
    if not p.is_file():
        raise FileNotFoundError(f"{what} file not found: {p}")
    return p


def read_table(
    path: str | os.PathLike[str],
    *,
    what: str = "data",
    drop_invalid: bool = False,
    min_rows: int = 1,
) -> Table:
    """Read a CSV (header row, then numbers) or an NPZ file of named columns.

    CSV: blank lines and lines starting with ``#`` are ignored; cells are separated by
    commas. A row with the wrong number of cells, a non-numeric cell, or an empty /
    NaN / inf cell makes the row invalid: all invalid rows are reported with their line
    numbers (``ValueError``), or skipped when ``drop_invalid`` is set.

    NPZ: one 1-D array per column (the array names are the column names).
    """
    p = _check_file(path, what)
    if p.suffix.lower() == ".npz":
        return _read_npz_table(p, what, min_rows)
    check_file_size(p, f"{what} file", maximum=MAX_TEXT_FILE_BYTES)
    try:
        text = p.read_text(encoding="utf-8-sig")
    except UnicodeDecodeError as exc:
        raise DataError(
            f"{what} file {p} is not a UTF-8 text (CSV) file (byte {exc.start})"
        ) from None
    header: list[str] | None = None
    header_line = 0
    rows: list[list[float]] = []
    lines: list[int] = []
    bad: list[tuple[int, str]] = []
    for lineno, raw in enumerate(text.splitlines(), start=1):
        stripped = raw.strip()
        if not stripped or stripped.startswith("#"):
            continue
        cells = [c.strip() for c in next(csv.reader([raw]))]
        if header is None:
            seps = [c for c in (";", "\t", "|") if len(cells) == 1 and c in cells[0]]
            if seps:
                shown = {"\t": "tabs"}.get(seps[0], repr(seps[0]))
                raise DataError(
                    f"{p}: line {lineno}: the header {cells[0][:60]!r} is one column separated "
                    f"by {shown}; lpalfd reads comma-separated values (t,x,y,z)"
                )
            header, header_line = cells, lineno
            check_size(
                len(cells), f"{p}: line {lineno}: the number of columns", maximum=MAX_COLUMNS
            )
            dup = sorted({c for c in cells if cells.count(c) > 1})
            if dup:
                raise DataError(f"{p}: line {lineno}: duplicated column names {dup}")
            if any(not c for c in cells):
                raise DataError(f"{p}: line {lineno}: empty column name in the header")
            if _all_numeric(cells):
                raise DataError(
                    f"{p}: line {lineno}: the first row must be a header naming the "
                    f"columns, got numbers {cells[:6]}"
                )
            continue
        if len(cells) != len(header):
            bad.append((lineno, f"{len(cells)} cells, the header has {len(header)}"))
            continue
        values, reason = _parse_row(cells, header)
        if reason:
            bad.append((lineno, reason))
            continue
        rows.append(values)
        lines.append(lineno)
        if len(rows) > MAX_BABBLING_SAMPLES:
            check_size(len(rows), f"{p}: the number of rows", maximum=MAX_BABBLING_SAMPLES)
    if header is None:
        raise DataError(f"{what} file {p} is empty (no header row)")
    if bad and not drop_invalid:
        listed = _listing([f"line {ln}: {why}" for ln, why in bad])
        raise DataError(
            f"{p}: {len(bad)} invalid row(s): {listed} (fix them or pass --drop-invalid "
            "to skip them)"
        )
    data = np.asarray(rows, dtype=np.float64).reshape(len(rows), len(header))
    if data.shape[0] < min_rows:
        raise DataError(
            f"{p}: {data.shape[0]} valid data row(s) after the header (line {header_line}), "
            f"need at least {min_rows}"
        )
    return Table(header, data, np.asarray(lines, dtype=np.int64), str(p), bad)


def _all_numeric(cells: Sequence[str]) -> bool:
    try:
        [float(c) for c in cells]
    except ValueError:
        return False
    return True


def _parse_row(cells: Sequence[str], header: Sequence[str]) -> tuple[list[float], str]:
    values = []
    for name, cell in zip(header, cells, strict=True):
        if cell == "":
            return [], f"column {name!r} is empty"
        # Python's float() reads "1_0" as 10 and Arabic-Indic / fullwidth digits as
        # numbers: a CSV number is ASCII without "_"
        if "_" in cell or not cell.isascii():
            return [], f"column {name!r}: {cell!r} is not a number"
        try:
            v = float(cell)
        except ValueError:
            return [], f"column {name!r}: {cell!r} is not a number"
        if not np.isfinite(v):
            return [], f"column {name!r} is {cell}"
        if abs(v) > MAX_ABS_VALUE:
            return [], f"column {name!r}: {cell} is beyond +-{MAX_ABS_VALUE:g} (wrong units?)"
        values.append(v)
    return values, ""


def _numeric(v: NDArray[Any], p: Path, name: str) -> NDArray[np.float64]:
    # complex and bool columns would be cast silently (the imaginary part dropped)
    if v.dtype.kind not in "iuf":
        raise DataError(f"{p}: array {name!r} must be real numbers, got dtype {v.dtype}")
    return v.astype(float)


def _read_npz_table(p: Path, what: str, min_rows: int) -> Table:
    headers = check_npz(p, f"{what} file")
    # the CSV reader's bound, from the headers before any array is loaded
    rows = max((h.shape[0] for h in headers.values() if h.shape), default=0)
    check_size(rows, f"{p}: the number of rows", maximum=MAX_BABBLING_SAMPLES)
    arrays = read_npz(p, f"{what} file")
    cols: list[str] = []
    data: list[NDArray[np.float64]] = []
    # conveniences: q (N, n) + joints names, x (N, 3)
    if "q" in arrays and "joints" in arrays:
        names = [str(n) for n in np.atleast_1d(arrays.pop("joints"))]
        q = np.atleast_2d(_numeric(arrays.pop("q"), p, "q"))
        if q.shape[1] != len(names):
            raise DataError(f"{p}: 'q' has {q.shape[1]} columns but {len(names)} joint names")
        cols += names
        data += list(q.T)
    if "x" in arrays and arrays["x"].ndim == 2:
        x = _numeric(arrays.pop("x"), p, "x")
        if x.shape[1] != POSITION.dim:
            raise DataError(
                f"{p}: 'x' must have {POSITION.dim} columns ({', '.join(XYZ)}), got {x.shape}"
            )
        cols += list(XYZ)
        data += list(x.T)
    if "quat" in arrays and arrays["quat"].ndim == 2:
        quat = _numeric(arrays.pop("quat"), p, "quat")
        if quat.shape[1] != len(QUAT):
            raise DataError(
                f"{p}: 'quat' must have {len(QUAT)} columns ({', '.join(QUAT)}, scalar last), "
                f"got {quat.shape}"
            )
        cols += list(QUAT)
        data += list(quat.T)
    for k, v in arrays.items():
        if v.ndim != 1 or not np.issubdtype(v.dtype, np.number):
            raise DataError(
                f"{p}: array {k!r} must be a 1-D numeric column, got {v.shape} {v.dtype}"
            )
        cols.append(k)
        data.append(_numeric(v, p, k))
    lengths = {d.size for d in data}
    if not data or len(lengths) != 1:
        raise DataError(f"{p}: the NPZ columns must be non-empty and of equal length")
    table = np.column_stack(data)
    finite = np.isfinite(table).all(axis=1)
    if not finite.all():
        rows = np.flatnonzero(~finite)
        raise DataError(
            f"{p}: {rows.size} row(s) with NaN/inf (rows {rows[:_MAX_LISTED].tolist()})"
        )
    big = np.abs(table) > MAX_ABS_VALUE
    if big.any():
        r, c = np.argwhere(big)[0]
        raise DataError(
            f"{p}: column {cols[c]!r} row {r}: {table[r, c]:g} is beyond +-{MAX_ABS_VALUE:g} "
            "(wrong units?)"
        )
    if len(set(cols)) != len(cols):
        raise DataError(
            f"{p}: duplicated column names {sorted({c for c in cols if cols.count(c) > 1})}"
        )
    if table.shape[0] < min_rows:
        raise DataError(f"{p}: {table.shape[0]} rows, need at least {min_rows}")
    return Table(cols, table, np.zeros(table.shape[0], dtype=np.int64), str(p))


def _check_columns(table: Table, expected: Sequence[str], what: str) -> None:
    missing = [c for c in expected if c not in table.columns]
    extra = [c for c in table.columns if c not in expected]
    if missing or extra:
        parts = []
        if missing:
            parts.append(f"missing column(s) {missing}")
        if extra:
            parts.append(f"unexpected column(s) {extra}")
        raise DataError(
            f"{table.path}: {' and '.join(parts)}; a {what} file needs the columns {list(expected)}"
        )


@overload
def read_babbling(
    path: str | os.PathLike[str],
    joints: Sequence[str],
    *,
    drop_invalid: bool = ...,
    position: Sequence[str] = ...,
    orientation: Literal[False] = ...,
) -> tuple[NDArray[np.float64], NDArray[np.float64], Table]: ...


@overload
def read_babbling(
    path: str | os.PathLike[str],
    joints: Sequence[str],
    *,
    drop_invalid: bool = ...,
    position: Sequence[str] = ...,
    orientation: Literal[True],
) -> tuple[NDArray[np.float64], NDArray[np.float64], NDArray[np.float64], Table]: ...


def read_babbling(
    path: str | os.PathLike[str],
    joints: Sequence[str],
    *,
    drop_invalid: bool = False,
    position: Sequence[str] = XYZ,
    orientation: bool = False,
) -> Any:
    """Read motor babbling: the robot joints (``joints``, in that order) and the measured
    end-effector position columns ``position`` (default ``x, y, z``). Other columns (time
    stamps, joints that are not babbled) are ignored.

    ``orientation``: also read the end-effector's orientation from the quaternion columns
    ``qx, qy, qz, qw`` (scalar last, as scipy and ROS; an NPZ file may hold them as one
    ``quat`` (N, 4) array). Each is normalised and its sign does not matter; a zero one or
    one whose norm is off 1 by more than
    :data:`~lpalfd.taskspace.rotations.QUAT_TOLERANCE` is an error naming its line.
    Without it (the default) quaternion columns are ignored like any other.

    Duplicated samples (identical joint values) are an error listing their lines, or are
    dropped (the first one kept) with ``drop_invalid``.

    Returns
    -------
    q : ndarray (N, n_joints), x : ndarray (N, 3)
    rotations : ndarray (N, 3, 3)
        Only with ``orientation``: the end-effector frames' rotation matrices (columns:
        its axes in the babbling's frame).
    table : Table
    """
    table = read_table(path, what="babbling", drop_invalid=drop_invalid)
    pos = list(position)
    if len(pos) != POSITION.dim:
        raise DataError(f"position must name {POSITION.dim} columns ({', '.join(XYZ)}), got {pos}")
    quat = list(QUAT) if orientation else []
    expected = [*joints, *pos, *quat]
    missing = [c for c in expected if c not in table.columns]
    if missing:
        also = f" and the orientation columns {quat} (scalar last)" if quat else ""
        raise DataError(
            f"{table.path}: missing column(s) {missing}; a babbling file needs the joint "
            f"columns {list(joints)} and the position columns {pos}{also} (found {table.columns})"
        )
    q = table.select(joints)
    x = table.select(pos)
    rot = _rotations(table, table.select(quat)) if orientation else None
    _check_moving(q, joints, table.path)
    _, first, inverse = np.unique(q, axis=0, return_index=True, return_inverse=True)
    inverse = np.asarray(inverse).ravel()
    dup = np.ones(q.shape[0], dtype=bool)
    dup[first] = False
    if dup.any():
        idx = np.flatnonzero(dup)
        where = [
            f"line {table.lines[i]} repeats line {table.lines[first[inverse[i]]]}" for i in idx
        ]
        if not drop_invalid:
            raise DataError(
                f"{table.path}: {idx.size} duplicated sample(s) (same joint values): "
                f"{_listing(where)} (remove them or pass --drop-invalid)"
            )
        keep = ~dup
        table.dropped += [(int(table.lines[i]), "duplicated sample") for i in idx]
        q, x = q[keep], x[keep]
        rot = None if rot is None else rot[keep]
        table.data, table.lines = table.data[keep], table.lines[keep]
    return (q, x, rot, table) if orientation else (q, x, table)


def _rotations(table: Table, quat: NDArray[np.float64]) -> NDArray[np.float64]:
    """The quaternion columns' rotation matrices; a bad row named by its line (NPZ: row)."""

    def where(i: int) -> str:
        line = int(table.lines[i])
        return f"{table.path}: line {line}" if line else f"{table.path}: row {i}"

    return from_quaternions(quat, where=where)


def _check_moving(q: NDArray[np.float64], joints: Sequence[str], path: str) -> None:
    """Every babbled joint must move: a constant one gives a mapping that claims an accuracy
    it cannot have (nothing is learned about that joint)."""
    span = np.ptp(q, axis=0) if q.shape[0] else np.zeros(len(joints))
    still = np.flatnonzero(span < MIN_JOINT_RANGE)
    if still.size:
        j = int(still[0])
        raise DataError(
            f"{path}: joint column {joints[j]!r} does not move (range {span[j]:.3g} rad, "
            f"need at least {MIN_JOINT_RANGE:g}): babble every joint listed in [robot] "
            "joints, or remove the joint from the list"
        )


@dataclass
class Demo:
    """One demonstration: times ``t`` (T,), and task-space points or teacher joints.

    ``orientations`` (T, 3, 3): the hand's orientation along a task-space demonstration
    (a ``t, x, y, z, qx, qy, qz, qw`` file), or None (position only: the default, and
    every joint-space demonstration).
    """

    name: str
    t: NDArray[np.float64]
    points: NDArray[np.float64] | None = None
    joints: NDArray[np.float64] | None = None
    orientations: NDArray[np.float64] | None = None

    @property
    def kind(self) -> str:
        """``"task"`` (t, x, y, z) or ``"joint"`` (t + teacher joints)."""
        return "task" if self.points is not None else "joint"

    @property
    def has_orientation(self) -> bool:
        """Whether the hand's orientation was demonstrated (a pose demonstration)."""
        return self.orientations is not None

    @property
    def dt(self) -> float:
        """Mean sampling period (s)."""
        return float(np.mean(np.diff(self.t)))


def parse_clip_time(text: str) -> tuple[float, str]:
    """``"2.5"`` / ``"2.5s"`` -> ``(2.5, "s")`` (seconds); ``"75f"`` -> ``(75, "f")`` (frame)."""
    raw = str(text).strip().lower()
    unit = "f" if raw.endswith("f") else "s"
    number = raw[:-1] if raw.endswith(("f", "s")) else raw
    try:
        value = float(number)
    except ValueError:
        raise DataError(
            f"a crop time must be seconds ('2.5' or '2.5s') or a frame ('75f'), got {text!r}"
        ) from None
    if not np.isfinite(value) or value < 0 or (unit == "f" and value != int(value)):
        raise DataError(f"a crop time must be >= 0 seconds or a whole frame number, got {text!r}")
    return value, unit


def crop_demo(demo: Demo, start: str | None = None, end: str | None = None) -> Demo:
    """The part of ``demo`` between ``start`` and ``end`` (both kept; see :func:`parse_clip_time`).

    Seconds count from the demonstration's first sample (as a player shows a clip), frames
    from 0. A crop that keeps fewer than 4 samples, or starts after it ends, is a
    :class:`DataError` naming the demonstration and its length.
    """
    n = demo.t.size
    rel = demo.t - demo.t[0]

    def index(text: str | None, default: int, side: str) -> int:
        if text is None:
            return default
        value, unit = parse_clip_time(text)
        if unit == "f":
            return int(value)
        # the first sample at or after start; the last at or before end (1 us of slack)
        if side == "start":
            return int(np.searchsorted(rel, value - 1e-6, side="left"))
        return int(np.searchsorted(rel, value + 1e-6, side="right")) - 1

    i0, i1 = index(start, 0, "start"), min(index(end, n - 1, "end"), n - 1)
    if i1 - i0 + 1 < 4:
        raise DataError(
            f"demonstration {demo.name!r}: --start {start} / --end {end} keep "
            f"{max(i1 - i0 + 1, 0)} sample(s); it has {n} frames over {rel[-1]:.3f} s "
            "(seconds count from its first sample, frames from 0; 4 samples at least)"
        )
    keep = slice(i0, i1 + 1)
    return Demo(
        demo.name,
        demo.t[keep].copy(),
        points=None if demo.points is None else demo.points[keep].copy(),
        joints=None if demo.joints is None else demo.joints[keep].copy(),
        orientations=None if demo.orientations is None else demo.orientations[keep].copy(),
    )


def read_demo(
    path: str | os.PathLike[str],
    teacher_joints: Sequence[str],
    *,
    drop_invalid: bool = False,
) -> Demo:
    """Read a demonstration: ``t,x,y,z`` (teacher frame, metres), ``t,x,y,z,qx,qy,qz,qw``
    (and the hand's orientation: a unit quaternion, scalar last, in the teacher frame) or
    ``t`` + teacher joints.

    The kind is detected from the header. ``t`` must increase strictly. A pose
    demonstration's quaternions are normalised (the sign does not matter); a zero or a
    non-unit one is an error naming its line (:func:`read_babbling`).
    """
    table = read_table(path, what="demonstration", drop_invalid=drop_invalid, min_rows=4)
    name = Path(path).stem
    cols = set(table.columns)
    if cols == {"t", *XYZ}:
        demo = Demo(name, table.column("t"), points=table.select(XYZ))
    elif cols == {"t", *XYZ, *QUAT}:
        rot = _rotations(table, table.select(QUAT))
        demo = Demo(name, table.column("t"), points=table.select(XYZ), orientations=rot)
    elif cols == {"t", *teacher_joints}:
        demo = Demo(name, table.column("t"), joints=table.select(teacher_joints))
    else:
        raise DataError(
            f"{table.path}: cannot tell the kind of demonstration from the columns "
            f"{table.columns}: expected {['t', *XYZ]} (end-effector positions in the "
            f"teacher frame), {['t', *XYZ, *QUAT]} (and the hand's orientation, a "
            f"quaternion, scalar last) or {['t', *teacher_joints]} (teacher joint angles)"
        )
    check_size(demo.t.size, f"{table.path}: the number of samples", maximum=MAX_ROLLOUT_SAMPLES)
    steps = np.diff(demo.t)
    if np.any(steps <= 0):
        i = int(np.argmax(steps <= 0))
        raise DataError(
            f"{table.path}: line {table.lines[i + 1]}: the time column t must increase "
            f"strictly (t = {demo.t[i + 1]:.10g} after {demo.t[i]:.10g})"
        )
    if np.ptp(steps) > 0.05 * np.mean(steps):
        raise DataError(
            f"{table.path}: the time column t must be evenly sampled (steps from "
            f"{steps.min():.4g} to {steps.max():.4g} s); resample the demonstration"
        )
    lo, hi = DT_RANGE
    if not lo <= demo.dt <= hi:
        raise DataError(
            f"{table.path}: the time column t has a sampling period of {demo.dt:.4g} s; it "
            f"must be between {lo:g} and {hi:g} s (t is in seconds{_ms_hint(demo.dt)})"
        )
    return demo


def _ms_hint(dt: float) -> str:
    return "; milliseconds? divide t by 1000" if dt > DT_RANGE[1] else ""


def read_toml(path: str | os.PathLike[str], what: str = "configuration") -> dict[str, Any]:
    """Parse a TOML file (``ValueError`` with the parser's line/column on syntax errors)."""
    p = _check_file(path, what)
    check_file_size(p, what, maximum=MAX_CONFIG_BYTES)
    try:
        with depth_guard(f"{what} {str(p)!r}", maximum=MAX_CONFIG_DEPTH):
            raw = tomllib.loads(p.read_text(encoding="utf-8"))
    except tomllib.TOMLDecodeError as exc:
        raise DataError(f"{p}: invalid TOML: {' '.join(str(exc).split())}") from None
    except UnicodeDecodeError as exc:
        raise DataError(f"{p}: not a UTF-8 text (TOML) file (byte {exc.start})") from None
    check_depth(raw, f"{what} {str(p)!r}", maximum=MAX_CONFIG_DEPTH)
    return raw


def write_csv(
    path: str | os.PathLike[str],
    columns: Sequence[str],
    data: NDArray[np.float64],
    *,
    fmt: Callable[[float], str] = repr,
) -> Path:
    """Write a header row and ``data`` atomically."""
    buf = io.StringIO()
    w = csv.writer(buf, lineterminator="\n")
    w.writerow(list(columns))
    for row in np.asarray(data, dtype=float):
        w.writerow([fmt(float(v)) for v in row])
    with atomic_write(path) as fh:
        fh.write(buf.getvalue())
    return Path(path)
