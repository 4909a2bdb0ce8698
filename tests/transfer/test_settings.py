"""The transfer settings exist once: robot.toml, the command line, the API and a saved
model agree on every setting's name, default, bounds and choices (issue 27, step 1)."""

from __future__ import annotations

import argparse
import inspect

import pytest

from lpalfd.alignment.lpa import LocalProcrustesAnalysis
from lpalfd.cli.main import build_parser
from lpalfd.exceptions import ConfigError
from lpalfd.skills.dmp import PARAMS as DMP_PARAMS
from lpalfd.teach.config import _SECTIONS
from lpalfd.transfer import defaults
from lpalfd.transfer.settings import (
    SETTINGS,
    TransferSettings,
    read_toml_settings,
    toml_keys,
)

#: A valid value other than the default, per setting (robot.toml form).
OTHER = {
    "refine": False,
    "error_threshold": 0.02,
    "time_alignment": "none",
    "alignment_mode": "full",
    "aux_transform": "affine",
    "aux_scale": "lsq",
    "size": "human",
    "centre": [0.1, 0.2, 0.3],
    "rotation": [0.0, 0.0, 30.0],
    "holdout": 0.2,
    "refit": False,
    "seed": 7,
    "outside_tolerance": 0.05,
    "ik_tol": 1e-4,
    "tune_n_min": [10, 20],
    "tune_c_min": [0.01],
    "tune_cv": 4,
}
#: A value robot.toml refuses, per bounded setting.
BAD = {
    "error_threshold": 0.0,
    "holdout": 0.5,
    "seed": -1,
    "ik_tol": 0.02,
    "outside_tolerance": -0.01,
    "time_alignment": "slow",
    "alignment_mode": "any",
    "aux_scale": "max",
    "tune_cv": 1,
}


def _toml(name: str, value: object) -> dict:
    s = SETTINGS[name]
    return {s.section: {s.key: value}}


def test_every_field_is_declared_with_the_defaults_module() -> None:
    st = TransferSettings()
    assert set(SETTINGS) == set(vars(st))
    assert st.lpa == defaults.LPA_PARAMS and st.dmp == defaults.DMP_PARAMS
    assert (st.holdout, st.ik_tol, st.outside_tolerance) == (
        defaults.HOLDOUT, defaults.CORRESPONDENCE_IK_TOL, defaults.OUTSIDE_TOLERANCE,
    )  # fmt: skip


def test_robot_toml_knows_exactly_the_declared_keys() -> None:
    for section, keys in toml_keys().items():
        assert _SECTIONS[section] == keys
    assert toml_keys()["dmp"] == set(DMP_PARAMS)
    lpa_params = set(inspect.signature(LocalProcrustesAnalysis).parameters)
    stored = {k.stored_as[0] if k.stored_as else k.key for k in SETTINGS["lpa"].keys}
    assert stored <= lpa_params


@pytest.mark.parametrize("name", sorted(OTHER))
def test_a_toml_key_sets_its_field_and_survives_a_saved_model(name: str) -> None:
    st = read_toml_settings(_toml(name, OTHER[name]), "robot.toml")
    assert getattr(st, name) == OTHER[name] != getattr(TransferSettings(), name)
    if SETTINGS[name].saved:
        assert getattr(TransferSettings.from_dict(st.to_dict()), name) == OTHER[name]


@pytest.mark.parametrize("name", sorted(BAD))
def test_one_bound_for_toml_api_and_saved_models(name: str) -> None:
    """A value robot.toml refuses, the API and a saved model refuse too, each in one
    line naming where (holdout was < 0.5 in robot.toml and <= 1 in a saved model)."""
    s = SETTINGS[name]
    with pytest.raises(ConfigError, match=rf"robot.toml \[{s.section}\] {s.key} must be"):
        read_toml_settings(_toml(name, BAD[name]), "robot.toml")
    with pytest.raises(ConfigError, match=rf"TransferSettings {name} must be"):
        TransferSettings(**{name: BAD[name]})
    if s.saved:
        with pytest.raises(ConfigError, match=rf"model.npz: settings {name} must be"):
            TransferSettings.from_dict({name: BAD[name]}, "model.npz: settings")


def test_choices_are_named_in_the_error() -> None:
    with pytest.raises(ConfigError, match=r"\[fit\] time_alignment must be one of \['dtw', "):
        read_toml_settings({"fit": {"time_alignment": "x"}}, "robot.toml")


def _flags() -> dict[str, tuple[argparse.ArgumentParser, argparse.Action]]:
    """Every command's option whose dest is a setting."""
    out = {}
    sub = next(a for a in build_parser()._actions if isinstance(a, argparse._SubParsersAction))
    for cmd, p in sub.choices.items():
        for a in p._actions:
            if a.dest in SETTINGS and a.option_strings:
                out[f"{cmd} {a.option_strings[0]}"] = (p, a)
    return out


#: Options named like a setting that are another thing: the seeds of the demo, of the
#: simulated babbling and of the plan; the plan's size (the setting's check, the plan's
#: default "arms"). A new option named like a setting must be declared or listed here.
OTHER_THINGS = {"demo --seed", "simulate-babbling --seed", "plan-babbling --seed",
                "plan-babbling --size"}  # fmt: skip


def test_cli_flags_are_the_declared_ones() -> None:
    flags = _flags()
    declared = {f"{c} {s.flag}" for s in SETTINGS.values() if s.flag for c in ("transfer",)}
    assert declared | {"stream --no-refine"} <= set(flags)
    for where, (_, action) in flags.items():
        if where in OTHER_THINGS:
            continue
        s = SETTINGS[action.dest]
        assert action.option_strings[0] == s.flag, where
        assert action.help == s.help, where
        assert action.default is None, where  # not given: the model's / robot.toml's value


def test_a_flag_takes_what_its_toml_key_takes() -> None:
    p = build_parser()
    ok = p.parse_args(["transfer", "m.npz", "d.csv", "-o", "s.json", "--error-threshold", "0.02"])
    assert (
        ok.error_threshold
        == read_toml_settings(_toml("error_threshold", 0.02), "r").error_threshold
    )
    assert p.parse_args(["transfer", "m", "d", "-o", "s", "--no-refine"]).refine is False
    for bad in ("0", "nan", "-1"):
        with pytest.raises(SystemExit):
            p.parse_args(["transfer", "m", "d", "-o", "s", "--error-threshold", bad])


def test_old_models_read_with_the_legacy_values() -> None:
    """A saved model before a setting existed had these (lpalfd 0.1: affine T_aux, no
    re-timing; before the placement option: the arms' size)."""
    st = TransferSettings.from_dict({})
    assert (st.time_alignment, st.aux_transform, st.size) == ("none", "affine", "arms")
    assert st.holdout == defaults.HOLDOUT


def test_the_guides_robot_toml_names_every_key_and_parses() -> None:
    """docs/teach-your-robot.md's robot.toml: every declared key is in it (set or in a
    comment), and the keys it sets are read as the declarations say."""
    import re
    import tomllib
    from pathlib import Path

    doc = (Path(__file__).resolve().parents[2] / "docs" / "teach-your-robot.md").read_text()
    block = next(b for b in re.findall(r"```toml\n(.*?)```", doc, flags=re.S) if "[fit]" in b)
    sections = {m.group(1): m.start() for m in re.finditer(r"^\[(\w+)\]", block, flags=re.M)}
    for section, keys in toml_keys().items():
        start = sections[section]
        end = min([p for p in sections.values() if p > start] or [len(block)])
        text = block[start:end]
        missing = sorted(k for k in keys if not re.search(rf"\b{k}\b", text))
        assert not missing, f"[{section}] of the guide's robot.toml does not name {missing}"
    raw = tomllib.loads(block)
    read_toml_settings({s: raw[s] for s in toml_keys() if s in raw}, "guide")


def test_teach_config_reads_and_sets_the_settings_by_their_old_names() -> None:
    from pathlib import Path

    from lpalfd.teach.config import load_config

    cfg = load_config(Path(__file__).resolve().parents[2] / "examples" / "lanky" / "robot.toml")
    cfg.refine, cfg.workspace_tolerance = False, 0.03  # TeachConfig's names before issue 27
    st = cfg.settings()
    assert (st.refine, st.outside_tolerance, cfg.seed) == (False, 0.03, st.seed)
    assert "refine" not in vars(cfg)  # no shadow attribute that settings() would ignore
