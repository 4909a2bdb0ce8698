"""Tampered model and skill files: one line naming the file and what is wrong, exit 2,
nothing written; strict JSON out (issue 14, "model/skill files" class)."""

from __future__ import annotations

import io
import json
import zipfile

import numpy as np
import pytest

from conftest import assert_user_error, snapshot
from lpalfd.exceptions import LpalfdError

# ------------------------------------------------------------------------- skill.json


def _edit_skill(d, edit):
    doc = json.loads((d / "skill.json").read_text())
    edit(doc)
    (d / "bad.json").write_text(json.dumps(doc))


def _set(path, value):
    def edit(doc):
        target = doc
        for key in path[:-1]:
            target = target[key]
        target[path[-1]] = value

    return edit


SKILL_CASES = [
    ("header-list", lambda doc: doc.clear() or doc.update({"x": [1]}), "not an lpalfd skill"),
    ("joints-string", _set(["joints"], "turn"), "'joints' must be a list"),
    ("joints-short", _set(["joints"], ["turn", "lift"]), "joint"),
    ("joint-ranges-string", _set(["joint_ranges"], "wide"), "joint_ranges"),
    ("joint-ranges-lower-gt-upper", _set(["joint_ranges", "lower"], [9.0, 9.0, 9.0, 9.0]),
     "lower"),
    ("dmp-unknown-key", _set(["dmp", "params", "colour"], 1), "colour"),
    ("dmp-n-basis-huge", _set(["dmp", "params", "n_basis"], 10_000_000), "n_basis"),
    ("demo-path-1d", lambda doc: doc["demonstrations"][0].update(demo_path=[1.0, 2.0, 3.0]),
     "demo_path"),
    ("robot-path-2-cols",
     lambda doc: doc["demonstrations"][0].update(
         robot_path=[r[:2] for r in doc["demonstrations"][0]["robot_path"]]),
     "robot_path"),
    ("dt-string", _set(["dt"], "fast"), "dt"),
    ("n-clipped-string", lambda doc: doc["demonstrations"][0].update(n_clipped="many"),
     "n_clipped"),
]  # fmt: skip


@pytest.mark.parametrize(("edit", "needle"), [c[1:] for c in SKILL_CASES],
                         ids=[c[0] for c in SKILL_CASES])  # fmt: skip
def test_tampered_skill(workdir, cli, edit, needle):
    _edit_skill(workdir, edit)
    before = snapshot(workdir)
    res = cli("rollout", workdir / "bad.json", "-o", workdir / "traj.csv")
    assert_user_error(res, "bad.json", needle)
    assert snapshot(workdir) == before


@pytest.mark.parametrize(
    ("text_edit", "needle"),
    [
        (lambda t: t.replace('"lower": [', '"lower": [NaN, ', 1).replace("-0.79", "", 0), "NaN"),
        (lambda t: t[: len(t) // 2], "invalid JSON"),
        (lambda t: t.replace('"dt":', '"dt": 1, "dt":', 1), "appears twice"),
        (lambda t: "[" * 100_000 + "]" * 100_000, "nested deeper"),
    ],
    ids=["nan-token", "truncated", "duplicate-key", "deep"],
)
def test_skill_json_is_read_strictly(workdir, cli, text_edit, needle):
    (workdir / "bad.json").write_text(text_edit((workdir / "skill.json").read_text()))
    before = snapshot(workdir)
    res = cli("rollout", workdir / "bad.json", "-o", workdir / "traj.csv")
    assert_user_error(res, "bad.json", needle)
    assert snapshot(workdir) == before


def test_skill_with_nan_is_never_saved(workdir):
    from lpalfd.transfer.skill import Skill

    skill = Skill.load(workdir / "skill.json")
    skill.dmp.weights_[3, 1] = np.nan
    before = snapshot(workdir)
    with pytest.raises(LpalfdError, match=r"weights\[3\]\[1\].*NaN"):
        skill.save(workdir / "skill.json")
    assert snapshot(workdir) == before


# ------------------------------------------------------------------------- model.npz


def _npz_arrays(path):
    with np.load(path, allow_pickle=False) as z:
        return {k: z[k] for k in z.files}


def _edit_model(d, edit):
    arrays = _npz_arrays(d / "model.npz")
    edit(arrays)
    np.savez_compressed(d / "bad.npz", **arrays)


def _edit_lpa(edit):
    def outer(arrays):
        inner = dict(np.load(io.BytesIO(arrays["lpa"].tobytes()), allow_pickle=False))
        edit(inner)
        buf = io.BytesIO()
        np.savez(buf, **inner)
        arrays["lpa"] = np.frombuffer(buf.getvalue(), dtype=np.uint8)

    return outer


def _header(edit):
    def f(arrays):
        h = json.loads(str(arrays["__lpalfd__"][()]))
        arrays["__lpalfd__"] = np.array(json.dumps(edit(h)))

    return f


def _nan_at(name, value=np.nan):
    def f(arrays):
        a = arrays[name].astype(float).copy()
        a.flat[0] = value
        arrays[name] = a

    return f


def _swap_limits(arrays):
    arrays["lower"], arrays["upper"] = arrays["upper"] + 1.0, arrays["lower"]


MODEL_CASES = [
    ("header-is-list", _header(lambda h: [h]), "not a JSON object"),
    ("header-nan", lambda a: a.update(__lpalfd__=np.array('{"format": NaN}')), "NaN"),
    ("settings-refit-string", _header(lambda h: h["meta"]["settings"].update(refit="false") or h),
     "refit"),
    ("settings-n-basis-huge",
     _header(lambda h: h["meta"]["settings"]["dmp"].update(n_basis=10_000_000) or h), "n_basis"),
    ("lower-gt-upper", _swap_limits, "lower > upper"),
    ("inf-workspace", _nan_at("workspace", np.inf), "'workspace'"),
    ("nan-mapping", _nan_at("mapping"), "posture mapping"),
    ("lpa-inf-means", _edit_lpa(_nan_at("means_", np.inf)), "means_"),
    ("lpa-nan-coefs", _edit_lpa(_nan_at("coefs_")), "coefs_"),
    ("object-array", lambda a: a.update(lower=np.array([{"a": 1}], dtype=object)), "objects"),
]  # fmt: skip


@pytest.mark.parametrize(("edit", "needle"), [c[1:] for c in MODEL_CASES],
                         ids=[c[0] for c in MODEL_CASES])  # fmt: skip
def test_tampered_model(workdir, cli, edit, needle):
    if needle == "objects":
        arrays = _npz_arrays(workdir / "model.npz")
        edit(arrays)
        np.savez(workdir / "bad.npz", allow_pickle=True, **arrays)
    else:
        _edit_model(workdir, edit)
    before = snapshot(workdir)
    res = cli("transfer", workdir / "bad.npz", workdir / "demo.csv", "-o", workdir / "s.json",
              "--quiet")  # fmt: skip
    assert_user_error(res, "bad.npz", needle)
    assert snapshot(workdir) == before


def test_array_header_claiming_1e12_elements(workdir, cli):
    """A few hundred bytes that claim a 8 TB array: refused from the .npy header."""
    from numpy.lib import format as npformat

    buf = io.BytesIO()
    npformat.write_array_header_1_0(
        buf, {"descr": "<f8", "fortran_order": False, "shape": (10**12,)}
    )
    with zipfile.ZipFile(workdir / "bad.npz", "w") as zf:
        zf.writestr("lower.npy", buf.getvalue())
        for k, v in _npz_arrays(workdir / "model.npz").items():
            if k != "lower":
                b = io.BytesIO()
                np.save(b, v)
                zf.writestr(k + ".npy", b.getvalue())
    before = snapshot(workdir)
    res = cli("transfer", workdir / "bad.npz", workdir / "demo.csv", "-o", workdir / "s.json",
              "--quiet")  # fmt: skip
    assert_user_error(res, "bad.npz", "'lower'", "exceeds the limit")
    assert snapshot(workdir) == before


@pytest.mark.parametrize("cls_name", ["LocalProcrustesAnalysis", "ProcrustesAnalysis"])
def test_estimator_load_refuses_nan_coefficients(tmp_path, cls_name):
    import lpalfd.alignment as al

    cls = getattr(al, cls_name)
    rng = np.random.default_rng(0)
    x = rng.uniform(size=(200, 3))
    est = cls().fit(x, x @ rng.normal(size=(3, 3)))
    path = est.save(tmp_path / "est.npz") or tmp_path / "est.npz"
    arrays = _npz_arrays(path)
    name = "coefs_" if "coefs_" in arrays else "coef_"
    arrays[name] = arrays[name].copy()
    arrays[name].flat[0] = np.nan
    np.savez(path, **arrays)
    with pytest.raises(LpalfdError, match=rf"'{name}'.*NaN"):
        cls.load(path)
