"""[lpa] memory_limit_gb reaches the estimator (issue 15: refuse cleanly)."""

from __future__ import annotations

import pytest

from lpalfd.exceptions import ConfigError
from lpalfd.transfer.settings import read_toml_table


def test_memory_limit_gb_becomes_bytes() -> None:
    assert read_toml_table("lpa", {"memory_limit_gb": 1.5}, "robot.toml") == {
        "memory_limit": 3 * 2**29
    }


@pytest.mark.parametrize("bad", [0, -1.0, "8GB"])
def test_memory_limit_gb_must_be_a_positive_number(bad) -> None:
    with pytest.raises(ConfigError, match="memory_limit_gb"):
        read_toml_table("lpa", {"memory_limit_gb": bad}, "robot.toml")
