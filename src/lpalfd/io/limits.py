"""Sane bounds on every size a user or a file gives, checked before memory is allocated.

A typo (``--duration 1e9``, ``-n 10**12``, an ``.npz`` header claiming a terabyte) must
end in one line that says the bound, not in a ``MemoryError`` traceback, an OOM kill, or
an hour of swapping. Every bound raises :class:`~lpalfd.exceptions.ResourceLimitError`
(an :class:`~lpalfd.exceptions.LpalfdError`, so the command line prints one line and
exits with code 2).

The constants are far above anything the method needs (the paper uses a few thousand
babbling samples, 50 DMP basis functions and trajectories of a few hundred samples) and
far below what breaks a workstation; callers pass them as ``maximum=`` and may pass a
smaller one.
"""

from __future__ import annotations

import math
import os
import zipfile
from collections.abc import Iterator
from contextlib import contextmanager
from pathlib import Path
from typing import Any, NamedTuple

from lpalfd.exceptions import FileFormatError, ResourceLimitError

__all__ = [
    "MAX_ARCHIVE_BYTES",
    "MAX_ARCHIVE_MEMBERS",
    "MAX_ARRAY_ELEMENTS",
    "MAX_BABBLING_SAMPLES",
    "MAX_BAG_MESSAGES",
    "MAX_BVH_DEPTH",
    "MAX_BVH_JOINTS",
    "MAX_BVH_VALUES",
    "MAX_C3D_BYTES",
    "MAX_COLUMNS",
    "MAX_CONFIG_BYTES",
    "MAX_CONFIG_DEPTH",
    "MAX_DEMONSTRATIONS",
    "MAX_JSON_DEPTH",
    "MAX_N_BASIS",
    "MAX_ROLLOUT_SAMPLES",
    "MAX_TEXT_FILE_BYTES",
    "MAX_TRAJECTORY_SECONDS",
    "NpyHeader",
    "available_memory_bytes",
    "check_depth",
    "check_file_size",
    "check_memory",
    "check_npz",
    "check_size",
    "depth_guard",
    "npz_headers",
    "rollout_samples",
]

#: Samples of one rollout / reproduced trajectory (``duration / dt``): 1000 s at 1 kHz.
MAX_ROLLOUT_SAMPLES = 1_000_000
#: Duration (s) of a trajectory stretched to respect joint limits (a day).
MAX_TRAJECTORY_SECONDS = 86_400
#: Babbling samples (``babble -n``, rows of a babbling file).
MAX_BABBLING_SAMPLES = 2_000_000
#: Messages read from one topic of a ROS recording (83 minutes at 1 kHz); each is kept
#: until the pairing (~150 bytes).
MAX_BAG_MESSAGES = 5_000_000
#: Motion values of one BVH file (frames x channels; 10 minutes of a 60-joint skeleton at
#: 90 Hz): bvhio keeps about 100 bytes per value (measured: 1.26M values -> 124 MB), so
#: this bounds a BVH read to about 1 GB.
MAX_BVH_VALUES = 10_000_000
#: Joints of a BVH hierarchy, and how deep it nests (bvhio parses it recursively).
MAX_BVH_JOINTS = 10_000
MAX_BVH_DEPTH = 200
#: Bytes of a C3D file: ezc3d and the float64 copies hold about 9x the file in memory
#: (measured: a 64 MB file of 40 markers x 100,000 frames -> 620 MB), so this bounds a
#: C3D read to about 2.3 GB (40 markers for 70 minutes at 100 Hz).
MAX_C3D_BYTES = 256 * 1024**2
#: DMP basis functions per joint (the paper uses 50).
MAX_N_BASIS = 10_000
#: Demonstrations in one file.
MAX_DEMONSTRATIONS = 100_000
#: Columns of a table (joints + x, y, z, t).
MAX_COLUMNS = 10_000
#: Elements of one array in an ``.npz`` file (800 MB as float64).
MAX_ARRAY_ELEMENTS = 100_000_000
#: Bytes of all arrays of one ``.npz`` file once loaded (uncompressed).
MAX_ARCHIVE_BYTES = 2 * 1024**3
#: Arrays in one ``.npz`` file.
MAX_ARCHIVE_MEMBERS = 10_000
#: Bytes of a CSV / JSON data file read as text.
MAX_TEXT_FILE_BYTES = 1024**3
#: Bytes of a configuration file (TOML).
MAX_CONFIG_BYTES = 16 * 1024**2
#: Nesting depth of a configuration (tables in tables, arrays in arrays).
MAX_CONFIG_DEPTH = 16
#: Nesting depth of a JSON document read or written by lpalfd.
MAX_JSON_DEPTH = 64
#: Share of the available memory a single request may claim.
MEMORY_FRACTION = 0.8


def _fmt(value: float) -> str:
    if isinstance(value, float) and value.is_integer() and abs(value) < 1e16:
        value = int(value)
    return f"{value:,}".replace(",", "_") if isinstance(value, int) else f"{value:g}"


def check_size(value: Any, name: str, *, maximum: float, unit: str = "") -> Any:
    """Raise ResourceLimitError if the size ``value`` exceeds ``maximum``.

    Parameters
    ----------
    value : int or float
        A size (a count, a number of bytes, ``duration / dt``). NaN and inf exceed every
        bound. The value's type is not checked here (see :mod:`lpalfd.io.values`).
    name : str
        What the value is, as the user named it (``"--n-samples"``, ``"[dmp] n_basis"``).
    maximum : number
        The largest accepted value.
    unit : str
        Unit in the message (``"samples"``, ``"bytes"``).

    Returns
    -------
    The value, unchanged.
    """
    v = float(value)
    if math.isnan(v) or v > maximum:
        u = f" {unit}" if unit else ""
        raise ResourceLimitError(
            f"{name} = {_fmt(value)}{u} exceeds the limit of {_fmt(maximum)}{u}"
        )
    return value


def rollout_samples(
    duration: float, dt: float, *, name: str = "duration / dt", maximum: int = MAX_ROLLOUT_SAMPLES
) -> int:
    """The number of samples ``round(duration / dt) + 1`` of a rollout, bounded.

    ``duration`` and ``dt`` must already be finite and positive (their own checks name
    them); this only bounds their ratio.
    """
    ratio = float(duration) / float(dt)
    check_size(ratio, name, maximum=maximum, unit="samples")
    return round(ratio) + 1


# ------------------------------------------------------------------------- memory
def _cgroup_free() -> int | None:
    # A container's limit is often far below the machine's free memory.
    candidates = (
        ("/sys/fs/cgroup/memory.max", "/sys/fs/cgroup/memory.current"),  # cgroup v2
        (
            "/sys/fs/cgroup/memory/memory.limit_in_bytes",
            "/sys/fs/cgroup/memory/memory.usage_in_bytes",
        ),  # cgroup v1
    )
    for limit_file, usage_file in candidates:
        try:
            limit = Path(limit_file).read_text().strip()
            usage = int(Path(usage_file).read_text().strip())
        except (OSError, ValueError):
            continue
        if limit == "max" or not limit.isdigit() or int(limit) >= 2**60:
            return None
        return max(int(limit) - usage, 0)
    return None


def available_memory_bytes() -> int | None:
    """Memory available to this process now, in bytes (None if it cannot be told).

    ``MemAvailable`` of ``/proc/meminfo`` (what can be allocated without swapping),
    else ``os.sysconf`` free pages; the smaller of that and the cgroup (container) limit.
    """
    free: int | None = None
    try:
        with open("/proc/meminfo", encoding="ascii") as fh:
            for line in fh:
                if line.startswith("MemAvailable:"):
                    free = int(line.split()[1]) * 1024
                    break
    except (OSError, ValueError, IndexError):
        free = None
    if free is None:
        try:
            free = os.sysconf("SC_AVPHYS_PAGES") * os.sysconf("SC_PAGE_SIZE")
        except (ValueError, OSError, AttributeError):
            free = None
    group = _cgroup_free()
    if group is not None:
        free = group if free is None else min(free, group)
    return free


def check_memory(n_bytes: float, what: str, *, fraction: float = MEMORY_FRACTION) -> float:
    """Raise ResourceLimitError if ``what`` needs more than ``fraction`` of the free memory.

    Does nothing when the free memory cannot be told.
    """
    free = available_memory_bytes()
    if free is not None and (math.isnan(float(n_bytes)) or n_bytes > fraction * free):
        raise ResourceLimitError(
            f"{what} needs {n_bytes / 2**20:,.0f} MiB but only {free / 2**20:,.0f} MiB of "
            f"memory are available (limit: {fraction:.0%} of it)"
        )
    return n_bytes


# --------------------------------------------------------------------------- files
def check_file_size(path: str | os.PathLike[str], what: str, *, maximum: int) -> int:
    """The size of the file ``path`` in bytes, refused above ``maximum`` (before reading)."""
    size = os.stat(path).st_size
    if size > maximum:
        raise ResourceLimitError(
            f"{what} {os.fspath(path)!r} is {_fmt(size)} bytes, more than the limit of "
            f"{_fmt(maximum)} bytes"
        )
    return size


class NpyHeader(NamedTuple):
    """Shape and dtype of one array of an ``.npz`` archive, read from its header."""

    shape: tuple[int, ...]
    dtype: Any

    @property
    def size(self) -> int:
        """Number of elements."""
        return math.prod(self.shape)

    @property
    def nbytes(self) -> int:
        """Bytes once loaded."""
        return self.size * self.dtype.itemsize


def npz_headers(path: str | os.PathLike[str] | Any, what: str = "file") -> dict[str, NpyHeader]:
    """Shape and dtype of every array of an ``.npz`` archive, without reading the data.

    ``path`` may also be a binary file object (``io.BytesIO``), read from its start.
    Only each member's ``.npy`` header (a few hundred bytes) is decompressed, through
    ``zipfile`` and ``numpy.lib.format.read_magic`` / ``read_array_header_*``.

    Raises
    ------
    FileFormatError
        If the file is not a zip archive or a member is not a valid ``.npy`` array.
    ResourceLimitError
        If it has more than :data:`MAX_ARCHIVE_MEMBERS` members.
    """
    from numpy.lib import format as npformat

    # a path, or a binary file object (an archive embedded in another, read from memory)
    p: Any = path if hasattr(path, "read") else Path(path)
    try:
        zf = zipfile.ZipFile(p)
    except (zipfile.BadZipFile, OSError, ValueError) as exc:
        raise FileFormatError(f"{what} {str(p)!r} is not an .npz archive ({exc})") from None
    out: dict[str, NpyHeader] = {}
    with zf:
        infos = zf.infolist()
        check_size(
            len(infos), f"{what} {str(p)!r}: the number of arrays", maximum=MAX_ARCHIVE_MEMBERS
        )
        for info in infos:
            if info.is_dir():
                continue
            name = info.filename[:-4] if info.filename.endswith(".npy") else info.filename
            try:
                with zf.open(info) as fh:
                    version = npformat.read_magic(fh)
                    if version == (1, 0):
                        shape, _fortran, dtype = npformat.read_array_header_1_0(fh)
                    elif version in ((2, 0), (3, 0)):
                        # 3.0 is 2.0's layout with a UTF-8 header (only non-ASCII field
                        # names of structured dtypes differ, which lpalfd never reads).
                        shape, _fortran, dtype = npformat.read_array_header_2_0(fh)
                    else:  # pragma: no cover - read_magic already refuses others
                        raise ValueError(f"unknown .npy version {version}")
            except (ValueError, OSError, EOFError, zipfile.BadZipFile, RuntimeError) as exc:
                raise FileFormatError(
                    f"{what} {str(p)!r}: member {info.filename!r} is not a valid .npy array ({exc})"
                ) from None
            out[name] = NpyHeader(tuple(int(n) for n in shape), dtype)
    return out


def check_npz(
    path: str | os.PathLike[str] | Any,
    what: str = "file",
    *,
    max_elements: int = MAX_ARRAY_ELEMENTS,
    max_total_bytes: int = MAX_ARCHIVE_BYTES,
    memory: bool = True,
) -> dict[str, NpyHeader]:
    """Check an ``.npz`` archive's arrays before loading them; return their headers.

    Refused: a member holding Python objects (it would need pickle), an array with more
    than ``max_elements`` elements, arrays totalling more than ``max_total_bytes`` once
    loaded (a small compressed file can claim a huge array), or, with ``memory``, more
    than the available memory allows (:func:`check_memory`).
    """
    headers = npz_headers(path, what)
    shown = what if hasattr(path, "read") else f"{what} {os.fspath(path)!r}"
    total = 0
    for name, h in headers.items():
        if h.dtype.hasobject:
            raise FileFormatError(
                f"{shown}: array {name!r} holds Python objects (dtype {h.dtype}); lpalfd "
                "reads only numeric arrays and never unpickles"
            )
        check_size(
            h.size,
            f"{shown}: array {name!r} of shape {h.shape}",
            maximum=max_elements,
            unit="elements",
        )
        total += h.nbytes
    check_size(total, f"{shown}: the arrays' total size", maximum=max_total_bytes, unit="bytes")
    if memory:
        check_memory(total, f"loading {shown}")
    return headers


# -------------------------------------------------------------------------- nesting
def check_depth(obj: Any, name: str, *, maximum: int = MAX_CONFIG_DEPTH) -> int:
    """The nesting depth of dicts / lists / tuples in ``obj``; refused above ``maximum``.

    Iterative (a deeply nested value cannot overflow the stack here). A scalar has depth
    0, ``[1]`` depth 1, ``{"a": [1]}`` depth 2.
    """
    deepest = 0
    stack: list[tuple[Any, int]] = [(obj, 0)]
    while stack:
        item, depth = stack.pop()
        if isinstance(item, dict):
            children: Any = item.values()
        elif isinstance(item, (list, tuple)):
            children = item
        else:
            continue
        depth += 1
        if depth > maximum:
            raise ResourceLimitError(f"{name} is nested deeper than the limit of {maximum} levels")
        deepest = max(deepest, depth)
        stack.extend((c, depth) for c in children)
    return deepest


@contextmanager
def depth_guard(name: str, *, maximum: int = MAX_CONFIG_DEPTH) -> Iterator[None]:
    """Turn a ``RecursionError`` of a recursive parser (``tomllib``, ``json``) into a
    ResourceLimitError naming ``name``::

        with depth_guard(f"configuration {path}"):
            raw = tomllib.loads(text)
        check_depth(raw, f"configuration {path}")
    """
    try:
        yield
    except RecursionError:
        raise ResourceLimitError(
            f"{name} is nested deeper than the limit of {maximum} levels"
        ) from None
