"""Choosing LPA's ``n_min`` and ``c_min`` by cross-validation (``lpalfd fit --tune``)."""

from __future__ import annotations

import sys
import warnings
from collections.abc import Sequence
from typing import Any

import numpy as np
from numpy.typing import NDArray
from tqdm.auto import tqdm

from lpalfd.exceptions import DataError
from lpalfd.kinematics.learned import BabbledArm
from lpalfd.transfer.chain import make_mapping

__all__ = ["tune_lpa"]


class _TaskScorer:
    """scikit-learn scorer: minus the RMS estimated task-space error of the predicted joints."""

    def __init__(self, forward: BabbledArm, n_joints: int) -> None:
        self.forward, self.n = forward, n_joints

    def __call__(self, estimator: Any, x: NDArray[np.float64], y: NDArray[np.float64]) -> float:
        pred = estimator.predict(x)
        # where the learned model puts the predicted joints vs the measured position
        q = np.clip(pred[:, : self.n], self.forward.lower, self.forward.upper)
        err = self.forward.task_space.distance(self.forward.fk(q), y[:, self.n :])
        return -float(np.sqrt(np.mean(err**2)))


def tune_lpa(
    source: NDArray[np.float64],
    target: NDArray[np.float64],
    n_joints: int,
    forward: BabbledArm,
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
    held-out correspondences' predicted robot joints (by the learned forward model).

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
        raise DataError(
            f"too few correspondences ({n}) to tune n_min over {list(n_min_grid)} with "
            f"{cv}-fold cross-validation"
        )
    grid = list(ParameterGrid({"n_min": grid_n, "c_min": [float(c) for c in c_min_grid]}))
    folds = KFold(n_splits=cv, shuffle=True, random_state=seed)
    results = []
    for params in tqdm(grid, desc="tuning LPA", disable=not progress, file=sys.stderr):
        est = make_mapping(
            "lpa", random_state=seed, n_joints=n_joints, **((base_params or {}) | params)
        )
        with warnings.catch_warnings():
            warnings.simplefilter("ignore")
            scores = -cross_val_score(
                est,
                source,
                target,
                cv=folds,
                scoring=_TaskScorer(forward, forward.task_space.n_joints(target.shape[1])),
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
