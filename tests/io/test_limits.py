"""Resource bounds: sizes, memory, npz headers read without the data, nesting depth."""

from __future__ import annotations

import io
import sys
import tomllib
import zipfile
from pathlib import Path

import numpy as np
import pytest

import lpalfd.io.limits as limits
from lpalfd.exceptions import FileFormatError, LpalfdError, ResourceLimitError
from lpalfd.io.limits import (
    check_depth,
    check_file_size,
    check_memory,
    check_npz,
    check_size,
    depth_guard,
    npz_headers,
    rollout_samples,
)


def test_check_size_names_value_and_bound() -> None:
    assert check_size(10, "-n", maximum=10) == 10
    with pytest.raises(
        ResourceLimitError, match=r"^-n = 11 samples exceeds the limit of 10 samples$"
    ):
        check_size(11, "-n", maximum=10, unit="samples")
    with pytest.raises(ResourceLimitError, match="1_000_000_000"):
        check_size(10**9, "--n-samples", maximum=limits.MAX_BABBLING_SAMPLES)
    for bad in (float("nan"), float("inf")):
        with pytest.raises(ResourceLimitError):
            check_size(bad, "x", maximum=1e300)
    assert issubclass(ResourceLimitError, LpalfdError) and issubclass(
        ResourceLimitError, ValueError
    )


def test_rollout_samples() -> None:
    assert rollout_samples(1.0, 0.01) == 101
    with pytest.raises(ResourceLimitError, match="duration / dt"):
        rollout_samples(1e9, 0.001)


def test_available_memory_is_plausible() -> None:
    free = limits.available_memory_bytes()
    if free is None:
        pytest.skip("free memory cannot be told here")
    assert 2**20 < free < 2**50


def test_available_memory_fallback(monkeypatch: pytest.MonkeyPatch) -> None:
    real_open = open

    def no_meminfo(path, *a, **k):
        if str(path) == "/proc/meminfo":
            raise OSError("no procfs")
        return real_open(path, *a, **k)

    monkeypatch.setattr("builtins.open", no_meminfo)
    monkeypatch.setattr(limits, "_cgroup_free", lambda: None)
    free = limits.available_memory_bytes()
    try:
        import os

        expected = os.sysconf("SC_AVPHYS_PAGES") * os.sysconf("SC_PAGE_SIZE")
    except (ValueError, OSError):  # pragma: no cover
        expected = None
    assert free == expected


def test_check_memory(monkeypatch: pytest.MonkeyPatch) -> None:
    monkeypatch.setattr(limits, "available_memory_bytes", lambda: 1000 * 2**20)
    assert check_memory(100 * 2**20, "babbling") == 100 * 2**20
    with pytest.raises(ResourceLimitError, match="babbling needs 900 MiB but only 1,000 MiB"):
        check_memory(900 * 2**20, "babbling")
    monkeypatch.setattr(limits, "available_memory_bytes", lambda: None)
    assert check_memory(10**18, "anything") == 10**18


def test_check_file_size(tmp_path: Path) -> None:
    f = tmp_path / "big.csv"
    f.write_bytes(b"x" * 100)
    assert check_file_size(f, "babbling file", maximum=100) == 100
    with pytest.raises(ResourceLimitError, match=r"babbling file .*big.csv.* 100 bytes"):
        check_file_size(f, "babbling file", maximum=99)


def _bomb(path: Path, shape: tuple[int, ...], dtype: str = "<f8") -> None:
    """An .npz whose header claims ``shape`` but that holds almost no data."""
    buf = io.BytesIO()
    np.lib.format.write_array_header_1_0(
        buf, {"descr": dtype, "fortran_order": False, "shape": shape}
    )
    with zipfile.ZipFile(path, "w", zipfile.ZIP_DEFLATED) as zf:
        zf.writestr("huge.npy", buf.getvalue() + b"\0" * 64)


def test_npz_headers_read_without_data(tmp_path: Path) -> None:
    f = tmp_path / "m.npz"
    np.savez_compressed(f, q=np.zeros((7, 3)), name=np.array("ur5"), i=np.arange(4, dtype=np.int32))
    h = npz_headers(f)
    assert h["q"].shape == (7, 3) and h["q"].dtype == np.float64 and h["q"].nbytes == 168
    assert h["name"].shape == () and h["i"].dtype == np.int32
    assert set(check_npz(f)) == {"q", "name", "i"}


def test_npz_claiming_a_huge_array_refused_before_loading(tmp_path: Path) -> None:
    f = tmp_path / "bomb.npz"
    _bomb(f, (10**6, 10**6))
    assert f.stat().st_size < 1000
    with pytest.raises(ResourceLimitError, match=r"array 'huge' of shape \(1000000, 1000000\)"):
        check_npz(f, "model")
    _bomb(f, (10**7, 10))  # under the element bound, over a small byte bound
    with pytest.raises(ResourceLimitError, match="total size"):
        check_npz(f, "model", max_total_bytes=10**8)


def test_npz_memory_bound(tmp_path: Path, monkeypatch: pytest.MonkeyPatch) -> None:
    f = tmp_path / "m.npz"
    _bomb(f, (10**7,))
    monkeypatch.setattr(limits, "available_memory_bytes", lambda: 10**6)
    with pytest.raises(ResourceLimitError, match="MiB of memory"):
        check_npz(f, "model")
    assert check_npz(f, "model", memory=False)["huge"].size == 10**7


def test_npz_object_array_refused(tmp_path: Path) -> None:
    f = tmp_path / "pickle.npz"
    np.savez(f, obj=np.array([{"a": 1}], dtype=object))
    with pytest.raises(FileFormatError, match="Python objects"):
        check_npz(f, "model")


def test_npz_not_a_zip_or_bad_member(tmp_path: Path) -> None:
    f = tmp_path / "x.npz"
    f.write_text("not a zip")
    with pytest.raises(FileFormatError, match=r"not an .npz archive"):
        npz_headers(f, "model")
    with zipfile.ZipFile(f, "w") as zf:
        zf.writestr("a.npy", b"garbage bytes here")
    with pytest.raises(FileFormatError, match=r"'a.npy' is not a valid .npy"):
        npz_headers(f, "model")


def test_npz_version_2_header(tmp_path: Path) -> None:
    f = tmp_path / "v2.npz"
    buf = io.BytesIO()
    np.lib.format.write_array(buf, np.ones(3), version=(2, 0))
    with zipfile.ZipFile(f, "w") as zf:
        zf.writestr("a.npy", buf.getvalue())
    assert npz_headers(f)["a"].shape == (3,)


def test_check_depth() -> None:
    assert check_depth(1, "x") == 0
    assert check_depth({"a": [1, [2]]}, "x") == 3
    deep: list = []
    node = deep
    for _ in range(100_000):  # iterative: no RecursionError
        node.append([])
        node = node[0]
    with pytest.raises(
        ResourceLimitError, match=r"robot.toml is nested deeper than the limit of 16"
    ):
        check_depth(deep, "robot.toml")


def test_depth_guard_turns_recursion_error_into_one_line() -> None:
    text = "a = " + "[" * (sys.getrecursionlimit() + 10) + "]" * (sys.getrecursionlimit() + 10)
    with pytest.raises(ResourceLimitError, match=r"robot.toml is nested deeper"):
        with depth_guard("robot.toml"):
            tomllib.loads(text)
