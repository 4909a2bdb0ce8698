"""The exceptions and warnings of lpalfd, in one place.

Every problem with what a user gave (arrays, files, configuration, command-line values)
raises an :class:`LpalfdError` (a ``ValueError``, so ``except ValueError`` still works)
with a one-line message that names the argument, file, key or column and says what is
valid. The command line prints those as one line with exit code 2; any other exception
is a bug in lpalfd and is shown with its traceback (exit code 1).
"""

from __future__ import annotations

__all__ = [
    "ConfigError",
    "DataError",
    "FileFormatError",
    "LpalfdError",
    "LpalfdWarning",
    "MissingFileError",
    "ResourceLimitError",
]


class LpalfdError(ValueError):
    """A problem with the user's input: printed as one line, exit code 2 on the CLI."""


class DataError(LpalfdError):
    """Input arrays or their files hold something unusable (shape, NaN, units, columns)."""


class ConfigError(LpalfdError):
    """A configuration value (TOML, command-line option, constructor argument) is invalid."""


class FileFormatError(LpalfdError):
    """A file is not what it claims to be (foreign, corrupt, tampered or too new)."""


class MissingFileError(FileNotFoundError, LpalfdError):
    """An input file does not exist (both a ``FileNotFoundError`` and an ``LpalfdError``)."""


class ResourceLimitError(LpalfdError):
    """A request would need more memory or time than allowed (the bound is in the message)."""


class LpalfdWarning(UserWarning):
    """Something in the user's data or set-up worth a look (never a numerical accident)."""
