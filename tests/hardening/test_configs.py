"""Malformed robot.toml values: types checked, never coerced; one line naming the file
and the key; exit code 2; no file touched (issue 14, "configs" class)."""

from __future__ import annotations

import pytest

from conftest import LANKY_TOML, assert_user_error, snapshot

BASE = LANKY_TOML.read_text()
MAPPING = BASE[BASE.index("[posture_mapping]") : BASE.index("[home]")]

CASES = [
    ("[fit]\nseed = [1]\n", "[fit] seed", "a list"),
    ("[fit]\nseed = 1.7\n", "[fit] seed", "an integer"),
    ('[fit]\nrefit = "false"\n', "[fit] refit", "true or false"),
    ('[fit]\nik_tol = "1e-5"\n', "[fit] ik_tol", "a number"),
    ("[fit]\nworkspace_tolerance = nan\n", "[fit] workspace_tolerance", "finite"),
    ("[fit]\nworkspace_tolerance = -0.01\n", "[fit] workspace_tolerance", ">= 0"),
    ('[fit]\nholdout = "x"\n', "[fit] holdout", "a number"),
    ("[fit]\nholdout = 0.7\n", "[fit] holdout", "0.5"),
    ("[tune]\ncv = 2.9\n", "[tune] cv", "an integer"),
    ('[tune]\nn_min = ["a", 3]\n', "[tune] n_min", "n_min[0]"),
    ("[tune]\nn_min = [1.5, 3]\n", "[tune] n_min", "an integer"),
    ("[tune]\nc_min = [-1.0]\n", "[tune] c_min", ">= 0"),
    ("[dmp]\nn_basis = 10000000\n", "[dmp] n_basis", "[1, 10000]"),
    ("[dmp]\nn_basis = 5.0\n", "[dmp] n_basis", "write 5"),
    ("[dmp]\nalpha_z = inf\n", "[dmp] alpha_z", "finite"),
    ("[lpa]\nn_init = true\n", "[lpa] n_init", "an integer"),
    ('[teacher]\nurdf = 5\nbase = "base"\ntip = "tool"\n', "[teacher] urdf", "a string"),
    ('[teacher]\nbabbling = ["x"]\njoints = ["a"]\n', "[teacher] babbling", "a string"),
    ("[alignment]\nmode = 3\n", "[alignment] mode", "a string"),
    ("[robot2]\nx = 1\n", "unknown section", "[robot2]"),
]


def _toml(extra: str) -> str:
    # [lpa] is the last table of the base file: a repeated [lpa] would be a TOML error
    if extra.startswith("[lpa]"):
        return BASE.replace("[lpa]\n", extra.rstrip("\n") + "\n", 1)
    return BASE + "\n" + extra


@pytest.mark.parametrize(("extra", "key", "needle"), CASES, ids=[c[1] + ":" + c[2] for c in CASES])
def test_bad_value_is_named(workdir, cli, extra, key, needle):
    cfg = workdir / "bad.toml"
    cfg.write_text(_toml(extra))
    before = snapshot(workdir)
    res = cli("fit", "--robot-data", workdir / "babble.csv", "--config", cfg,
              "--demos", workdir / "demo.csv", "-o", workdir / "m2.npz", "--quiet", "--tune")  # fmt: skip
    assert_user_error(res, "bad.toml", key, needle)
    assert snapshot(workdir) == before


@pytest.mark.parametrize(
    ("mapping", "needle"),
    [
        ("permutation = [1.5, 0, 2, 3]\n", "permutation[0]"),
        ('permutation = [1, 0, 2, 3]\nsigns = [1, 1, "x", 1]\n', "signs[2]"),
        ("matrix = [[0, nan, 0, 0, 0]]\n", "matrix[0]"),
        ("robot = 7\n", "robot"),
    ],
)
def test_bad_posture_mapping(workdir, cli, mapping, needle):
    cfg = workdir / "bad.toml"
    cfg.write_text(BASE.replace(MAPPING, "[posture_mapping]\n" + mapping + "\n"))
    before = snapshot(workdir)
    res = cli("fit", "--robot-data", workdir / "babble.csv", "--config", cfg,
              "--demos", workdir / "demo.csv", "-o", workdir / "m2.npz", "--quiet")  # fmt: skip
    assert_user_error(res, "bad.toml", "[posture_mapping]", needle)
    assert snapshot(workdir) == before


@pytest.mark.parametrize("depth", [20, 100_000], ids=["nested-20", "nested-100000"])
def test_deeply_nested_arrays(workdir, cli, depth):
    cfg = workdir / "deep.toml"
    cfg.write_text(BASE + "\n[fit]\nseed = " + "[" * depth + "1" + "]" * depth + "\n")
    before = snapshot(workdir)
    res = cli("fit", "--robot-data", workdir / "babble.csv", "--config", cfg,
              "--demos", workdir / "demo.csv", "-o", workdir / "m2.npz", "--quiet")  # fmt: skip
    assert_user_error(res, "deep.toml", "nested deeper")
    assert snapshot(workdir) == before


def test_huge_and_binary_config(workdir, cli):
    cfg = workdir / "bin.toml"
    cfg.write_bytes(b'[robot]\nname = "\xe9"\n')
    res = cli("fit", "--robot-data", workdir / "babble.csv", "--config", cfg,
              "--demos", workdir / "demo.csv", "-o", workdir / "m2.npz", "--quiet")  # fmt: skip
    assert_user_error(res, "bin.toml", "UTF-8")
