"""Compatibility names: the readers moved to :mod:`lpalfd.io.tables`, atomic writes to
:mod:`lpalfd.io.atomic`."""

from lpalfd.io.atomic import atomic_write
from lpalfd.io.tables import (
    XYZ,
    Demo,
    Table,
    read_babbling,
    read_demo,
    read_table,
    read_toml,
    write_csv,
)

__all__ = [
    "XYZ",
    "Demo",
    "Table",
    "atomic_write",
    "read_babbling",
    "read_demo",
    "read_table",
    "read_toml",
    "write_csv",
]
