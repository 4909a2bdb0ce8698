"""Reading and writing files: one archive format, tables, atomic writes."""

from lpalfd._lazy import attach

__getattr__, __dir__, __all__ = attach(
    __name__,
    {
        "Archive": "archive",
        "read_archive": "archive",
        "write_archive": "archive",
        "atomic_write": "atomic",
        "Demo": "tables",
        "read_babbling": "tables",
        "read_demo": "tables",
        "read_table": "tables",
        "write_csv": "tables",
    },
)
