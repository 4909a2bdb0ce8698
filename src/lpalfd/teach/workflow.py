"""Teach your own robot, the Python API: babbling data in, a skill out (no robot model).

>>> from lpalfd.teach import workflow as tw
>>> cfg = tw.load_config("robot.toml")                      # doctest: +SKIP
>>> q, x, _ = tw.read_babbling("babble.csv", cfg.joints)    # doctest: +SKIP
>>> demos = [tw.read_demo("demo1.csv", cfg.teacher.load().joint_names)]  # doctest: +SKIP
>>> model = tw.fit_model(q, x, cfg, demos)                  # doctest: +SKIP
>>> model.save("model.npz")                                 # doctest: +SKIP
>>> skill = tw.transfer(model, demos)                       # doctest: +SKIP
>>> t, traj = tw.rollout(skill)                             # doctest: +SKIP

The steps are those of the paper's Section 4.2-4.4 with the robot replaced by its data:
the teacher model (human arm, a teacher robot given by its URDF, or a teacher robot
known only by its own babbling, Section 4.3.3's robot-to-robot transfer, modelled by
:class:`~lpalfd.kinematics.learned.BabbledArm`) is the only kinematic model used.
"""

from __future__ import annotations

import json
import os
import sys
import warnings
from collections.abc import Sequence
from pathlib import Path
from typing import Any

import numpy as np
from numpy.typing import ArrayLike, NDArray
from scipy.spatial import cKDTree
from tqdm.auto import tqdm

from lpalfd._checks import as_float_array, check_random_state
from lpalfd.alignment.lpa import LocalProcrustesAnalysis
from lpalfd.correspondence.coverage import distance_to_babbling
from lpalfd.correspondence.generate import generate_correspondences
from lpalfd.correspondence.workspace import WorkspaceAlignment
from lpalfd.experiments.setup import trace
from lpalfd.kinematics.learned import local_linear_fits
from lpalfd.teach.config import TeachConfig, load_config
from lpalfd.teach.io import Demo, atomic_write, read_babbling, read_demo
from lpalfd.teach.model import TeachModel

__all__ = [
    "SKILL_FORMAT",
    "TeachWarning",
    "fit_model",
    "load_config",
    "load_skill",
    "plot_skill",
    "read_babbling",
    "read_demo",
    "rollout",
    "save_skill",
    "simulate_babbling",
    "transfer",
    "tune_lpa",
]

SKILL_FORMAT = "lpalfd.teach.skill"
SKILL_VERSION = 1
_WORKSPACE_POINTS = 4000


class TeachWarning(UserWarning):
    """Something the user should look at (e.g. a demonstration outside the workspace)."""


# ---------------------------------------------------------------------------- helpers
def _make_lpa(params: dict[str, Any], n_joints: int, seed: int) -> LocalProcrustesAnalysis:
    kw = {"n_init": 1, "random_state": seed} | dict(params)
    return LocalProcrustesAnalysis(n_joints=n_joints, **kw)


def demo_points(demo: Demo, teacher: Any) -> NDArray[np.float64]:
    """Task-space points of a demonstration in the teacher frame (FK for joint demos)."""
    if demo.points is not None:
        return demo.points
    assert demo.joints is not None
    return teacher.fk(teacher.clip(demo.joints))


def _outside_distance(points: NDArray[np.float64], workspace: NDArray[np.float64]) -> float:
    """Largest distance (m) of ``points`` to the nearest babbled end-effector position."""
    return float(np.max(distance_to_babbling(points, workspace)))


def _warn_outside(demos: Sequence[Demo], pts_robot: Sequence[NDArray[np.float64]],
                  workspace: NDArray[np.float64], tol: float) -> list[float]:  # fmt: skip
    out = []
    for demo, pts in zip(demos, pts_robot, strict=True):
        dist = _outside_distance(pts, workspace)
        out.append(dist)
        if dist > tol:
            warnings.warn(
                f"demonstration {demo.name!r} lies up to {dist * 1000:.0f} mm outside the "
                f"babbled workspace (tolerance {tol * 1000:.0f} mm): the robot may not reach "
                "it; babble around it or move the demonstration",
                TeachWarning,
                stacklevel=3,
            )
    return out


class LocalForwardModel:
    """Data-driven forward kinematics from babbling: local linear fits on nearest neighbours.

    ``predict(q)`` fits ``x = a + J (q - q_query)`` by (unweighted) least squares on the
    ``k`` babbled samples nearest to each query (joint distances scaled by the babbled
    ranges), all queries at once (:func:`lpalfd.kinematics.learned.local_linear_fits`).
    It is what the babbling data say about where the robot goes; no robot model is used.
    """

    def __init__(self, q: NDArray[np.float64], x: NDArray[np.float64], k: int = 24) -> None:
        self.q, self.x = np.asarray(q, float), np.asarray(x, float)
        self.scale = np.maximum(np.ptp(self.q, axis=0), 1e-9)
        self.k = int(min(k, self.q.shape[0]))
        self.tree = cKDTree(self.q / self.scale)

    def _fits(self, qs: NDArray[np.float64]) -> tuple[NDArray[np.float64], NDArray[np.float64]]:
        qs = np.atleast_2d(np.asarray(qs, float))
        return local_linear_fits(
            self.tree, self.q, self.x, self.scale, qs, self.k, kernel="uniform", ridge=1e-10
        )

    def predict(self, qs: ArrayLike) -> NDArray[np.float64]:
        """Estimated end-effector positions ``(M, 3)`` at joint postures ``(M, n)``."""
        return self._fits(np.asarray(qs, float))[0]

    def jacobian(self, qs: ArrayLike) -> NDArray[np.float64]:
        """Estimated positional Jacobians ``(M, 3, n)``."""
        return self._fits(np.asarray(qs, float))[1]


def task_error_estimate(
    forward: LocalForwardModel, q_true: NDArray[np.float64], q_pred: NDArray[np.float64]
) -> NDArray[np.float64]:
    """Task-space distance (m) between the robot at ``q_pred`` and at ``q_true`` (estimated).

    The LPA's own end-effector columns are a near-linear function of the teacher's, so
    they say little about the robot; what matters is where the predicted joints take
    the robot, estimated with the babbling data's local Jacobian at ``q_true``.
    """
    jac = forward.jacobian(q_true)
    return np.linalg.norm(np.einsum("mij,mj->mi", jac, q_pred - q_true), axis=1)


class _TaskScorer:
    """scikit-learn scorer: minus the RMS estimated task-space error of the predicted joints."""

    def __init__(self, forward: LocalForwardModel, n_joints: int) -> None:
        self.forward, self.n = forward, n_joints

    def __call__(self, estimator: Any, x: NDArray[np.float64], y: NDArray[np.float64]) -> float:
        pred = estimator.predict(x)
        err = task_error_estimate(self.forward, y[:, : self.n], pred[:, : self.n])
        return -float(np.sqrt(np.mean(err**2)))


# ---------------------------------------------------------------------------- tuning
def tune_lpa(
    source: NDArray[np.float64],
    target: NDArray[np.float64],
    n_joints: int,
    forward: LocalForwardModel,
    *,
    n_min_grid: Sequence[int],
    c_min_grid: Sequence[float],
    cv: int = 3,
    seed: int = 0,
    base_params: dict[str, Any] | None = None,
    progress: bool = True,
) -> dict[str, Any]:
    """Choose ``n_min`` and ``c_min`` by K-fold cross-validation (scikit-learn).

    Every grid point is scored with :func:`sklearn.model_selection.cross_val_score` on
    the LPA estimator, the score being the RMS task-space error (robot frame) of the
    held-out correspondences' predicted robot joints (:func:`task_error_estimate`).

    Returns
    -------
    dict with ``n_min``, ``c_min``, ``cv_rmse_m`` (of the choice) and ``grid`` (every
    grid point's mean and std RMS error).
    """
    from sklearn.model_selection import KFold, ParameterGrid, cross_val_score

    n = source.shape[0]
    fold_n = n - n // cv
    grid_n = sorted({int(v) for v in n_min_grid if 2 * int(v) <= fold_n})
    if not grid_n:
        raise ValueError(
            f"too few correspondences ({n}) to tune n_min over {list(n_min_grid)} with "
            f"{cv}-fold cross-validation"
        )
    grid = list(ParameterGrid({"n_min": grid_n, "c_min": [float(c) for c in c_min_grid]}))
    folds = KFold(n_splits=cv, shuffle=True, random_state=seed)
    results = []
    for params in tqdm(grid, desc="tuning LPA", disable=not progress, file=sys.stderr):
        est = _make_lpa((base_params or {}) | params, n_joints, seed)
        with warnings.catch_warnings():
            warnings.simplefilter("ignore")
            scores = -cross_val_score(
                est, source, target, cv=folds, scoring=_TaskScorer(forward, target.shape[1] - 3)
            )
        results.append(
            {**params, "cv_rmse_m": float(scores.mean()), "cv_rmse_std_m": float(scores.std())}
        )
    best = min(results, key=lambda r: r["cv_rmse_m"])
    return {
        "n_min": int(best["n_min"]),
        "c_min": float(best["c_min"]),
        "cv_rmse_m": best["cv_rmse_m"],
        "cv": cv,
        "grid": results,
    }


# ---------------------------------------------------------------------------- fit
def fit_model(
    babble_q: ArrayLike,
    babble_x: ArrayLike,
    config: TeachConfig,
    demos: Sequence[Demo],
    *,
    tune: bool = False,
    progress: bool = True,
    babble_info: dict[str, Any] | None = None,
) -> TeachModel:
    """Learn the workspace alignment and the LPA mapping from babbling data.

    Parameters
    ----------
    babble_q : array_like (N, n_robot_joints)
        Babbled robot joint angles (radians), columns in ``config.joints`` order.
    babble_x : array_like (N, 3)
        The measured end-effector positions (robot frame, metres).
    config : TeachConfig
    demos : sequence of Demo
        The teacher's demonstrations (their points drive the rough alignment).
    tune : bool
        Choose ``n_min``/``c_min`` by cross-validation (see :func:`tune_lpa`).

    Returns
    -------
    TeachModel
    """
    n_r = len(config.joints)
    q = as_float_array(babble_q, "babble_q", ndim=2, n_cols=n_r)
    x = as_float_array(babble_x, "babble_x", ndim=2, n_cols=3)
    if q.shape[0] != x.shape[0]:
        raise ValueError(f"babble_q has {q.shape[0]} rows but babble_x has {x.shape[0]}")
    if not demos:
        raise ValueError("at least one demonstration is needed (for the workspace alignment)")
    n_min = int(config.lpa["n_min"])
    need = max(2 * n_min, 20)
    if q.shape[0] < need:
        raise ValueError(
            f"too few babbling samples: {q.shape[0]}, need at least {need} for n_min = "
            f"{n_min} (and thousands for an accurate mapping)"
        )
    teacher = config.teacher.load()
    mapping = config.mapping
    pts = [demo_points(d, teacher) for d in demos]
    alignment = WorkspaceAlignment(teacher, mapping, mode=config.alignment_mode)  # type: ignore[arg-type]
    alignment.fit(q, x, np.vstack(pts))
    outside = _warn_outside(
        demos, [alignment.to_robot(p) for p in pts], x, config.workspace_tolerance
    )
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always")
        corr = generate_correspondences(teacher, q, x, mapping, alignment, tol=config.ik_tol)
    for w in caught:
        warnings.warn(str(w.message), TeachWarning, stacklevel=2)
    if corr.n_samples < need:
        raise ValueError(
            f"only {corr.n_samples} of {q.shape[0]} babbled samples could be reached by the "
            f"teacher {teacher.name!r} (need {need} for n_min = {n_min}): check the posture "
            "mapping, the home posture and the demonstrations"
        )
    rng = check_random_state(config.seed)
    forward = LocalForwardModel(q, x)
    lpa_params = dict(config.lpa)
    tuning = None
    if tune:
        c_grid = config.tune_c_min or [float(lpa_params["c_min"])]
        tuning = tune_lpa(
            corr.source,
            corr.target,
            teacher.n_joints,
            forward,
            n_min_grid=config.tune_n_min,
            c_min_grid=c_grid,
            cv=config.tune_cv,
            seed=config.seed,
            base_params={k: v for k, v in lpa_params.items() if k not in ("n_min", "c_min")},
            progress=progress,
        )
        lpa_params["n_min"], lpa_params["c_min"] = tuning["n_min"], tuning["c_min"]
    holdout: dict[str, Any] = {}
    n = corr.n_samples
    n_test = round(config.holdout * n)
    steps = (["held-out fit"] if n_test else []) + (
        ["final fit"] if config.refit or not n_test else []
    )
    bar = tqdm(total=len(steps), desc="fitting LPA", disable=not progress, file=sys.stderr)
    lpa = None
    if n_test:
        perm = rng.permutation(n)
        test, train = perm[:n_test], perm[n_test:]
        lpa = _make_lpa(lpa_params, teacher.n_joints, config.seed)
        lpa.fit(corr.source[train], corr.target[train])
        pred = lpa.predict(corr.source[test])
        err = task_error_estimate(forward, corr.target[test, :n_r], pred[:, :n_r])
        jerr = pred[:, :n_r] - corr.target[test, :n_r]
        holdout = {
            "n_test": int(n_test),
            "fraction": config.holdout,
            "ee_rmse_m": float(np.sqrt(np.mean(err**2))),
            "ee_mean_m": float(err.mean()),
            "ee_p95_m": float(np.percentile(err, 95)),
            "joint_rmse_rad": float(np.sqrt(np.mean(jerr**2))),
            "refit_on_all": bool(config.refit),
        }
        bar.update()
    if lpa is None or config.refit:
        lpa = _make_lpa(lpa_params, teacher.n_joints, config.seed)
        lpa.fit(corr.source, corr.target)
        bar.update()
    bar.close()
    lower, upper = q.min(axis=0), q.max(axis=0)
    ws_idx = rng.permutation(x.shape[0])[:_WORKSPACE_POINTS]
    summary = {
        "robot": config.robot_name,
        "teacher": teacher.name,
        "teacher_model": _teacher_summary(config, teacher),
        "n_babbled": int(q.shape[0]),
        **({"babbling_rows_dropped": babble_info.get("dropped", 0)} if babble_info else {}),
        "n_used": int(corr.n_samples),
        "n_unreachable_by_teacher": int(corr.n_dropped),
        "n_clusters": int(lpa.n_components_),
        "lpa": {k: v for k, v in lpa_params.items()},
        "held_out": holdout,
        "alignment": {
            "mode": config.alignment_mode,
            "aux_residual_m": float(alignment.aux_residual_),
            "T_R_H": alignment.teacher_to_robot_.to_list(),
        },
        "demos": {d.name: {"outside_workspace_m": o} for d, o in zip(demos, outside, strict=True)},
    }
    if tuning is not None:
        summary["tuning"] = tuning
    return TeachModel(
        joints=list(config.joints),
        lower=lower,
        upper=upper,
        mapping=mapping,
        teacher=config.teacher,
        teacher_home=np.asarray(config.teacher_home, float),
        robot_home=np.asarray(config.robot_home, float),
        alignment=alignment.teacher_to_robot_,
        lpa=lpa,
        workspace=x[ws_idx],
        babble_q=q[ws_idx],
        summary=summary,
        config=config.to_dict() | {"lpa": lpa_params},
    )


def _teacher_summary(config: TeachConfig, teacher: Any) -> dict[str, Any]:
    out: dict[str, Any] = {"kind": config.teacher.kind}
    if config.teacher.kind == "babbling":
        out |= {
            "n_babbled": config.teacher.n_babbled,
            "n_samples": int(teacher.q_.shape[0]),
            "k": teacher.k,
            "degree": teacher.degree,
            "ik_tol_m": teacher.effective_tol(config.ik_tol),
        }
    return out


# ---------------------------------------------------------------------------- transfer
def teacher_joints_of(demo: Demo, teacher: Any, home: NDArray[np.float64], tol: float = 1e-6):
    """Teacher joint trajectory of a demonstration (IK from ``home`` for task-space demos)."""
    if demo.joints is not None:
        q = demo.joints
        bad = (q < teacher.lower - 1e-9) | (q > teacher.upper + 1e-9)
        if bad.any():
            i, j = np.argwhere(bad)[0]
            what = (
                "the teacher's babbled range (a teacher known by its babbling is only "
                "known there: babble around the demonstration)"
                if hasattr(teacher, "q_")
                else "the teacher's limits"
            )
            raise ValueError(
                f"demonstration {demo.name!r}: sample {i}: joint {teacher.joint_names[j]} = "
                f"{q[i, j]:.4f} is outside {what} [{teacher.lower[j]:.4f}, "
                f"{teacher.upper[j]:.4f}]"
            )
        return q
    res = trace(teacher, demo.points[None], home, tol=tol)  # type: ignore[index]
    if not res.converged.all():
        t_i = int(np.argmax(~res.converged[0]))
        raise ValueError(
            f"the teacher {teacher.name!r} cannot reach demonstration {demo.name!r} at "
            f"sample {t_i} (IK residual {res.residual[0, t_i] * 1000:.1f} mm): the "
            "demonstration must be in the teacher's frame and reach"
        )
    return res.q[0]


def transfer(
    model: TeachModel,
    demos: Sequence[Demo],
    *,
    progress: bool = True,
    model_path: str = "",
) -> dict[str, Any]:
    """Map every demonstration to the robot and fit one DMP on the robot joint trajectories.

    Returns
    -------
    dict
        The skill (JSON-compatible): ``joints``, ``joint_ranges``, ``alignment`` (4x4
        ``T_R^H``), ``dmp``, ``dt`` and ``demonstrations`` (per demo: ``t``, ``joints``
        (robot joint trajectory), ``robot_path`` (the predicted end-effector path, robot
        frame), ``target_path`` (the demonstration located by ``T_R^H``), ``demo_path``
        (teacher frame), ``outside_workspace_m``).
    """
    from lpalfd.skills.dmp import DMP

    if not demos:
        raise ValueError("no demonstrations given")
    teacher = model.teacher.load()
    tol = float(model.config.get("workspace_tolerance", 0.03))
    out_demos, trajs, dts = [], [], []
    forward = None
    if model.babble_q is not None and model.babble_q.shape[0] == model.workspace.shape[0]:
        forward = LocalForwardModel(model.babble_q, model.workspace)
    pts_all = [demo_points(d, teacher) for d in demos]
    outside = _warn_outside(demos, [model.alignment(p) for p in pts_all], model.workspace, tol)
    for demo, pts, dist in tqdm(
        list(zip(demos, pts_all, outside, strict=True)),
        desc="transferring",
        disable=not progress,
        file=sys.stderr,
    ):
        q_h = teacher_joints_of(demo, teacher, model.teacher_home)
        x_h = teacher.fk(q_h)
        pred = model.lpa.predict(np.hstack([q_h, x_h]))
        n = model.n_joints
        q_r = np.clip(pred[:, :n], model.lower, model.upper)
        out_demos.append(
            {
                "name": demo.name,
                "kind": demo.kind,
                "t": demo.t.tolist(),
                "joints": q_r.tolist(),
                "robot_path": pred[:, n:].tolist(),
                "target_path": model.alignment(pts).tolist(),
                "demo_path": pts.tolist(),
                "outside_workspace_m": dist,
                "n_clipped": int(np.sum(np.any(q_r != pred[:, :n], axis=1))),
                # where the babbling data say the robot goes at these joints (a check)
                "babbling_check_m": None
                if forward is None
                else float(np.linalg.norm(forward.predict(q_r) - pred[:, n:], axis=1).mean()),
            }
        )
        trajs.append(q_r)
        dts.append(demo.dt)
    dmp = DMP(**model.config.get("dmp", {"n_basis": 50})).fit(trajs, dts)
    return {
        "format": SKILL_FORMAT,
        "version": SKILL_VERSION,
        "model": model_path,
        "joints": list(model.joints),
        "joint_ranges": {"lower": model.lower.tolist(), "upper": model.upper.tolist()},
        "alignment": model.alignment.to_list(),
        "alignment_inverse": model.alignment.inverse().to_list(),
        "dt": float(dts[0]),
        "dmp": dmp.to_dict(),
        "demonstrations": out_demos,
        "model_summary": {
            k: model.summary.get(k) for k in ("n_used", "n_clusters", "held_out", "lpa")
        },
    }


def save_skill(skill: dict[str, Any], path: str | os.PathLike[str]) -> Path:
    """Write ``skill.json`` atomically."""
    text = json.dumps(skill, indent=1)
    with atomic_write(path) as fh:
        fh.write(text)
    return Path(path)


def load_skill(path: str | os.PathLike[str]) -> dict[str, Any]:
    """Read and check a ``skill.json`` written by :func:`transfer` / :func:`save_skill`."""
    p = Path(path)
    if not p.is_file():
        raise FileNotFoundError(f"skill file not found: {p}")
    try:
        skill = json.loads(p.read_text(encoding="utf-8"))
    except (json.JSONDecodeError, UnicodeDecodeError) as exc:
        raise ValueError(f"{p} is not a skill file (invalid JSON: {exc})") from None
    if not isinstance(skill, dict) or skill.get("format") != SKILL_FORMAT:
        raise ValueError(f"{p} is not an lpalfd skill file (written by 'lpalfd transfer')")
    if skill.get("version") != SKILL_VERSION:
        raise ValueError(f"{p}: unsupported skill version {skill.get('version')!r}")
    for key in ("joints", "joint_ranges", "dmp", "demonstrations", "alignment"):
        if key not in skill:
            raise ValueError(f"{p}: the skill file has no {key!r} entry")
    return skill


# ---------------------------------------------------------------------------- rollout
def rollout(
    skill: dict[str, Any],
    *,
    start: ArrayLike | None = None,
    goal: ArrayLike | None = None,
    duration: float | None = None,
    dt: float | None = None,
) -> tuple[NDArray[np.float64], NDArray[np.float64]]:
    """Integrate the skill's DMP: times ``(T,)`` and joints ``(T, n)`` within the babbled ranges.

    ``start``/``goal`` default to the DMP's (mean demonstrated) start and goal; values
    outside the babbled joint ranges are rejected.
    """
    from lpalfd.skills.dmp import DMP

    dmp = DMP.from_dict(skill["dmp"])
    names = skill["joints"]
    lo = np.asarray(skill["joint_ranges"]["lower"], float)
    hi = np.asarray(skill["joint_ranges"]["upper"], float)
    for label, v in (("start", start), ("goal", goal)):
        if v is None:
            continue
        a = as_float_array(v, label, ndim=1)
        if a.size != len(names):
            raise ValueError(f"{label} needs {len(names)} joint values ({names}), got {a.size}")
        bad = (a < lo - 1e-9) | (a > hi + 1e-9)
        if bad.any():
            j = int(np.argmax(bad))
            raise ValueError(
                f"{label}: joint {names[j]} = {a[j]:.4f} is outside the babbled range "
                f"[{lo[j]:.4f}, {hi[j]:.4f}]"
            )
    if duration is not None and not (np.isfinite(duration) and duration > 0):
        raise ValueError(f"duration must be > 0 seconds, got {duration}")
    if dt is not None and not (np.isfinite(dt) and dt > 0):
        raise ValueError(f"dt must be > 0 seconds, got {dt}")
    res = dmp.rollout(start=start, goal=goal, duration=duration, dt=dt)
    return np.asarray(res.t, float), np.clip(np.asarray(res.y, float), lo, hi)


# ---------------------------------------------------------------------------- plot
def plot_skill(skill: dict[str, Any], path: str | os.PathLike[str]) -> Path:
    """The demonstrations (teacher frame) and the robot's predicted paths side by side in 3-D."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig = plt.figure(figsize=(11, 5))
    ax1 = fig.add_subplot(1, 2, 1, projection="3d")
    ax2 = fig.add_subplot(1, 2, 2, projection="3d")
    for d in skill["demonstrations"]:
        p = np.asarray(d["demo_path"])
        ax1.plot(p[:, 0], p[:, 1], p[:, 2], label=d["name"])
        r = np.asarray(d["robot_path"])
        t = np.asarray(d["target_path"])
        ax2.plot(r[:, 0], r[:, 1], r[:, 2], label=f"{d['name']} predicted")
        ax2.plot(t[:, 0], t[:, 1], t[:, 2], "--", alpha=0.6, label=f"{d['name']} T_R^H demo")
    ax1.set_title("demonstration (teacher frame)")
    ax2.set_title("robot: predicted end-effector path")
    for ax in (ax1, ax2):
        ax.set_xlabel("x (m)")
        ax.set_ylabel("y (m)")
        ax.set_zlabel("z (m)")
        ax.legend(fontsize=7)
    fig.tight_layout()
    dest = Path(path)
    fmt = dest.suffix.lstrip(".").lower() or "png"
    with atomic_write(dest, "wb") as fh:
        fig.savefig(fh, format=fmt, dpi=100)
    plt.close(fig)
    return dest


# ---------------------------------------------------------------------------- simulate
def simulate_babbling(
    arm: Any,
    n: int,
    *,
    home: ArrayLike | None = None,
    spread: float = 0.6,
    noise: float = 0.0,
    random_state: Any = None,
) -> tuple[NDArray[np.float64], NDArray[np.float64]]:
    """Simulated motor babbling around ``home`` (default: the middle of the joint limits)."""
    from lpalfd.correspondence.babbling import babble

    h = (arm.lower + arm.upper) / 2 if home is None else as_float_array(home, "home", ndim=1)
    rng = check_random_state(random_state)
    q, x = babble(arm, h, n, spread=spread, random_state=rng)
    if noise > 0:
        x = x + rng.normal(scale=noise, size=x.shape)
    return q, x


def read_demos(paths: Sequence[str | os.PathLike[str]], teacher_joints: Sequence[str],
               *, drop_invalid: bool = False) -> list[Demo]:  # fmt: skip
    """Read several demonstration files (names made unique)."""
    demos = [read_demo(p, teacher_joints, drop_invalid=drop_invalid) for p in paths]
    seen: dict[str, int] = {}
    for d in demos:
        if d.name in seen:
            seen[d.name] += 1
            d.name = f"{d.name}#{seen[d.name]}"
        else:
            seen[d.name] = 0
    return demos
