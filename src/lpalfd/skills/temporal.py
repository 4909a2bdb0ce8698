"""Temporal alignment of demonstrations before a DMP is learned from several of them.

The paper learns one DMP per letter from its five transferred demonstrations as they
are. Demonstrations of one letter differ in timing as much as in shape, so a DMP fitted
on them reproduces a time-averaged letter, and most of the paper's encoding error on
letters like A, B, H and K comes from there (Section 5.1). Re-timing every
demonstration onto a reference one with dynamic time warping (DTW) before the fit is a
common remedy and our default in the experiments (``time_alignment="dtw"``); the
paper's variant (``"none"``) stays available.

The warps are computed from the *teacher's* task-space demonstrations, which a user
has, and applied to the robot joint trajectories transferred from them.
"""

from __future__ import annotations

from collections.abc import Sequence

import numpy as np
from numpy.typing import ArrayLike, NDArray

from lpalfd._checks import as_float_array
from lpalfd.exceptions import LpalfdError


def dtw_path(a: ArrayLike, b: ArrayLike) -> NDArray[np.int64]:
    """Optimal DTW alignment between sequences ``a`` (n, d) and ``b`` (m, d).

    Returns
    -------
    ndarray of shape (L, 2)
        Index pairs ``(i, j)`` from ``(0, 0)`` to ``(n - 1, m - 1)``.
    """
    x = as_float_array(a, "a", ndim=2)
    y = as_float_array(b, "b", ndim=2, n_cols=x.shape[1])
    n, m = x.shape[0], y.shape[0]
    cost = np.linalg.norm(x[:, None, :] - y[None, :, :], axis=2)
    acc = np.full((n + 1, m + 1), np.inf)
    acc[0, 0] = 0.0
    # anti-diagonals s = i + j only depend on the two previous ones: one numpy step each
    for s in range(2, n + m + 1):
        i = np.arange(max(1, s - m), min(n, s - 1) + 1)
        j = s - i
        best = np.minimum(np.minimum(acc[i - 1, j - 1], acc[i - 1, j]), acc[i, j - 1])
        acc[i, j] = cost[i - 1, j - 1] + best
    path = [(n - 1, m - 1)]
    i, j = n, m
    while (i, j) != (1, 1):
        steps = ((i - 1, j - 1), (i - 1, j), (i, j - 1))
        i, j = min(steps, key=lambda ij: acc[ij] if ij[0] >= 1 and ij[1] >= 1 else np.inf)
        path.append((i - 1, j - 1))
    return np.asarray(path[::-1], dtype=np.int64)


def warp_indices(reference: ArrayLike, other: ArrayLike) -> NDArray[np.float64]:
    """For each sample of ``reference``, the (fractional) matching index in ``other``."""
    ref = as_float_array(reference, "reference", ndim=2)
    path = dtw_path(ref, other)
    sums = np.bincount(path[:, 0], weights=path[:, 1], minlength=ref.shape[0])
    counts = np.bincount(path[:, 0], minlength=ref.shape[0])
    return sums / counts


def apply_warp(trajectory: ArrayLike, indices: ArrayLike) -> NDArray[np.float64]:
    """Resample ``trajectory`` (T, d) at fractional ``indices`` by linear interpolation."""
    traj = as_float_array(trajectory, "trajectory", ndim=2)
    idx = np.clip(as_float_array(indices, "indices", ndim=1), 0, traj.shape[0] - 1)
    base = np.arange(traj.shape[0])
    return np.column_stack([np.interp(idx, base, traj[:, k]) for k in range(traj.shape[1])])


def align_to_first(
    trajectories: Sequence[ArrayLike], warps: Sequence[NDArray[np.float64]] | None = None
) -> list[NDArray[np.float64]]:
    """Re-time trajectories ``1..K-1`` onto trajectory 0.

    Parameters
    ----------
    trajectories : sequence of (T_k, d)
        The demonstrations; the first one is the time reference.
    warps : sequence of index arrays, optional
        Precomputed ``warp_indices(reference_signal, signal_k)`` for ``k >= 1`` (e.g.
        computed on the teacher's task-space demonstrations). Computed from
        ``trajectories`` themselves when omitted.
    """
    trajs = [as_float_array(t, f"trajectories[{k}]", ndim=2) for k, t in enumerate(trajectories)]
    if warps is None:
        warps = [warp_indices(trajs[0], t) for t in trajs[1:]]
    if len(warps) != len(trajs) - 1:
        raise LpalfdError(f"need {len(trajs) - 1} warps, got {len(warps)}")
    return [trajs[0]] + [apply_warp(t, w) for t, w in zip(trajs[1:], warps, strict=True)]
