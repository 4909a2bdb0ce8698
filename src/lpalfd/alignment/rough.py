"""Affine transforms between task spaces and the rough alignment of two point clouds.

The rough alignment (paper Section 4.2, Eqs. 1-2, from Makondo et al.'s ref. [30])
aligns two data sets *without* pairwise correspondences by modelling each as a
Gaussian and minimising the Kullback-Leibler divergence between them. The minimiser
maps the source mean to the target mean and whitens/re-colours the covariance:

    x_t = mu_t + A (x_s - mu_s),   A = U_t Lambda_t^(1/2) Lambda_s^(-1/2) U_s^T   (Eq. 2)

Eigenvectors are defined only up to sign, and every sign choice gives the same
(zero) KL divergence, so Eq. (2) alone does not fix the alignment. The paper leaves
this open; we pick, for each eigen-direction, the sign that keeps the target
eigenvector on the same side as the source one (the smallest rotation). This is the
right choice when the two clouds are already roughly oriented alike, which is the
case in the workspace alignment, where the auxiliary alignment ``T_aux`` precedes it.
"""

from __future__ import annotations

import warnings
from dataclasses import dataclass
from typing import Any, Literal

import numpy as np
from numpy.typing import ArrayLike, NDArray

from lpalfd._checks import LpalfdWarning, as_float_array
from lpalfd.exceptions import LpalfdError

RoughMode = Literal["full", "rotation", "translation"]
_MODES = ("full", "rotation", "translation")


@dataclass(frozen=True, eq=False)
class AffineTransform:
    """An affine map ``x -> linear @ x + translation`` stored as a homogeneous matrix.

    Parameters
    ----------
    matrix : array_like of shape (d + 1, d + 1)
        Homogeneous matrix whose last row is ``[0, ..., 0, 1]``.
    """

    matrix: NDArray[np.float64]

    def __post_init__(self) -> None:
        m = as_float_array(self.matrix, "matrix", ndim=2)
        if m.shape[0] != m.shape[1] or m.shape[0] < 2:
            raise LpalfdError(f"matrix must be square (d+1, d+1), got shape {m.shape}")
        expected = np.zeros(m.shape[0])
        expected[-1] = 1.0
        if not np.allclose(m[-1], expected, atol=1e-12):
            raise LpalfdError(
                f"the last row of an affine matrix must be [0, ..., 0, 1], got {m[-1]}"
            )
        m = m.copy()
        m[-1] = expected
        m.setflags(write=False)
        object.__setattr__(self, "matrix", m)

    @classmethod
    def identity(cls, dim: int = 3) -> AffineTransform:
        """The identity transform in ``dim`` dimensions."""
        return cls(np.eye(dim + 1))

    @classmethod
    def from_parts(cls, linear: ArrayLike, translation: ArrayLike) -> AffineTransform:
        """Build from a ``(d, d)`` linear part and a ``(d,)`` translation."""
        a = as_float_array(linear, "linear", ndim=2)
        b = as_float_array(translation, "translation", ndim=1)
        if a.shape != (b.size, b.size):
            raise LpalfdError(f"linear {a.shape} and translation {b.shape} do not match")
        m = np.eye(b.size + 1)
        m[:-1, :-1] = a
        m[:-1, -1] = b
        return cls(m)

    @property
    def dim(self) -> int:
        """Dimension of the points the transform acts on."""
        return self.matrix.shape[0] - 1

    @property
    def linear(self) -> NDArray[np.float64]:
        """The ``(d, d)`` linear part."""
        return self.matrix[:-1, :-1]

    @property
    def translation(self) -> NDArray[np.float64]:
        """The ``(d,)`` translation."""
        return self.matrix[:-1, -1]

    def apply(self, points: ArrayLike) -> NDArray[np.float64]:
        """Transform ``(N, d)`` points (a single ``(d,)`` point is accepted)."""
        p = as_float_array(points, "points")
        single = p.ndim == 1
        p2 = as_float_array(np.atleast_2d(p), "points", ndim=2, n_cols=self.dim)
        out = p2 @ self.linear.T + self.translation
        return out[0] if single else out

    __call__ = apply

    def inverse(self) -> AffineTransform:
        """The inverse transform; ``ValueError`` if the linear part is singular."""
        cond = np.linalg.cond(self.linear)
        if not np.isfinite(cond) or cond > 1e12:
            raise LpalfdError(
                f"the affine transform is not invertible (condition number {cond:.3g})"
            )
        return AffineTransform(np.linalg.inv(self.matrix))

    def compose(self, first: AffineTransform) -> AffineTransform:
        """``self ∘ first``: apply ``first``, then ``self``."""
        if first.dim != self.dim:
            raise LpalfdError(f"cannot compose a {self.dim}-D with a {first.dim}-D transform")
        return AffineTransform(self.matrix @ first.matrix)

    def scale(self) -> float:
        """Geometric-mean scale factor ``|det(linear)|^(1/d)``."""
        return float(abs(np.linalg.det(self.linear)) ** (1.0 / self.dim))

    def describe(self) -> dict[str, Any]:
        """Rotation, scales and anisotropy of the linear part (polar decomposition).

        ``linear = R @ S`` with ``R`` the nearest rotation (a reflection if ``det < 0``)
        and ``S`` symmetric positive: ``singular_values`` are the scalings along S's
        axes, ``anisotropy`` their ratio (1 for a similarity: the shape is kept).

        Returns
        -------
        dict
            ``rotation`` (d x d nested list), ``rotation_deg`` (angle of the rotation),
            ``scale`` (geometric mean, as :meth:`scale`), ``singular_values``
            (decreasing), ``anisotropy`` (largest / smallest singular value),
            ``reflection`` (bool).
        """
        u, sv, vt = np.linalg.svd(self.linear)
        rot = u @ vt
        cos = np.clip((np.trace(rot) - 1.0) / 2.0, -1.0, 1.0) if self.dim == 3 else rot[0, 0]
        if self.dim == 2:
            angle = float(np.degrees(np.arctan2(rot[1, 0], rot[0, 0])))
        else:
            angle = float(np.degrees(np.arccos(cos)))
        return {
            "rotation": rot.tolist(),
            "rotation_deg": angle,
            "scale": self.scale(),
            "singular_values": sv.tolist(),
            "anisotropy": float(sv[0] / sv[-1]) if sv[-1] > 0 else float("inf"),
            "reflection": bool(np.linalg.det(rot) < 0),
        }

    def to_list(self) -> list[list[float]]:
        """The homogeneous matrix as nested lists (for JSON)."""
        return self.matrix.tolist()

    @classmethod
    def from_list(cls, rows: ArrayLike) -> AffineTransform:
        """Inverse of :meth:`to_list`."""
        return cls(np.asarray(rows, dtype=float))


def fit_affine(source: ArrayLike, target: ArrayLike) -> AffineTransform:
    """Least-squares affine map from paired ``source`` to ``target`` points.

    This is the auxiliary alignment ``T_aux`` of Fig. 9 (pairs are known there). It is
    the same solution Procrustes Analysis gives on these points (Eq. 9 is the
    least-squares regression written in whitened coordinates); it is written out here
    because the workspace alignment needs it as a homogeneous matrix.

    Parameters
    ----------
    source, target : array_like of shape (N, d)
        Corresponding points, ``N >= d + 1`` and not all on a hyperplane.

    Returns
    -------
    AffineTransform
    """
    s = as_float_array(source, "source", ndim=2, min_rows=2)
    t = as_float_array(target, "target", ndim=2, n_cols=s.shape[1])
    if t.shape[0] != s.shape[0]:
        raise LpalfdError(f"source has {s.shape[0]} points but target has {t.shape[0]}")
    d = s.shape[1]
    if s.shape[0] < d + 1:
        raise LpalfdError(f"an affine fit in {d}-D needs at least {d + 1} points, got {s.shape[0]}")
    mu_s, mu_t = s.mean(axis=0), t.mean(axis=0)
    sc = s - mu_s
    if np.linalg.matrix_rank(sc) < d:
        raise LpalfdError("source points are degenerate (they lie on a plane or line)")
    sol, *_ = np.linalg.lstsq(sc, t - mu_t, rcond=None)
    a = sol.T
    return AffineTransform.from_parts(a, mu_t - a @ mu_s)


def fit_similarity(
    source: ArrayLike,
    target: ArrayLike,
    *,
    with_scale: bool = True,
    scale: Literal["lsq", "spread"] = "lsq",
) -> AffineTransform:
    """Least-squares similarity (rotation, one scale, translation) between paired points.

    The closed-form solution of Umeyama (1991): the rotation from the SVD of the
    cross-covariance (a proper rotation, never a reflection), the scale that minimises
    the squared residual given it. Unlike :func:`fit_affine` it cannot stretch one
    direction more than another, so shapes mapped through it stay the same shape.

    Parameters
    ----------
    source, target : array_like of shape (N, d)
        Corresponding points, ``N >= 2`` and the source not all one point.
    with_scale : bool
        ``False`` fixes the scale to 1 (a rigid map: sizes are kept too).
    scale : {"lsq", "spread"}
        ``"lsq"``: the least-squares scale (Umeyama). ``"spread"``: the ratio of the two
        clouds' RMS spreads, ``|target - mean| / |source - mean|``. When the points
        correspond only loosely the least-squares scale shrinks with the correlation
        (regression dilution: it is ``spread ratio x correlation``), so an alignment built
        from it makes things too small in one direction and too large in the other;
        the spread ratio is the size ratio whatever the fit's quality. Both agree on
        exact data.

    Returns
    -------
    AffineTransform
    """
    s = as_float_array(source, "source", ndim=2, min_rows=2)
    t = as_float_array(target, "target", ndim=2, n_cols=s.shape[1])
    if t.shape[0] != s.shape[0]:
        raise LpalfdError(f"source has {s.shape[0]} points but target has {t.shape[0]}")
    mu_s, mu_t = s.mean(axis=0), t.mean(axis=0)
    sc, tc = s - mu_s, t - mu_t
    var_s = float(np.sum(sc**2)) / s.shape[0]
    if var_s <= 0:
        raise LpalfdError("source points are degenerate (all the same point)")
    if scale not in ("lsq", "spread"):
        raise LpalfdError(f"scale must be 'lsq' or 'spread', got {scale!r}")
    if with_scale and scale == "spread":
        rot = similarity_linear(sc, tc, with_scale=False)
        a = rot * np.sqrt(np.sum(tc**2) / np.sum(sc**2))
    else:
        a = similarity_linear(sc, tc, with_scale=with_scale)
    return AffineTransform.from_parts(a, mu_t - a @ mu_s)


def similarity_linear(
    source_centred: NDArray[np.float64],
    target_centred: NDArray[np.float64],
    *,
    with_scale: bool = True,
) -> NDArray[np.float64]:
    """Linear part of :func:`fit_similarity` on centred points; batched over leading axes.

    ``source_centred``, ``target_centred`` : ``(..., N, d)``; returns ``(..., d, d)``
    (used by the posture-mapping search to score many candidates at once).
    """
    n = source_centred.shape[-2]
    cov = np.swapaxes(target_centred, -1, -2) @ source_centred / n
    u, sv, vt = np.linalg.svd(cov)
    d = np.ones(sv.shape)
    det = np.linalg.det(u) * np.linalg.det(vt)
    d[..., -1] = np.where(det < 0, -1.0, 1.0)
    rot = (u * d[..., None, :]) @ vt
    if not with_scale:
        return rot
    var_s = np.sum(source_centred**2, axis=(-2, -1)) / n
    scale = np.sum(sv * d, axis=-1) / np.maximum(var_s, 1e-300)
    return rot * np.asarray(scale)[..., None, None]


def gaussian_kl(mu_s: ArrayLike, cov_s: ArrayLike, mu_t: ArrayLike, cov_t: ArrayLike) -> float:
    """KL(p_s || p_t) between two Gaussians (Eq. 1 divided by 2)."""
    mu_s, mu_t = np.asarray(mu_s, float), np.asarray(mu_t, float)
    cov_s, cov_t = np.asarray(cov_s, float), np.asarray(cov_t, float)
    d = mu_s.size
    inv_t = np.linalg.inv(cov_t)
    diff = mu_s - mu_t
    m = cov_s @ inv_t
    sign, logdet = np.linalg.slogdet(m)
    if sign <= 0:
        raise LpalfdError("covariance matrices must be positive definite")
    return 0.5 * float(diff @ inv_t @ diff + np.trace(m) - d - logdet)


def _sorted_eigh(cov: NDArray[np.float64]) -> tuple[NDArray[np.float64], NDArray[np.float64]]:
    """Eigen-decomposition with eigenvalues in decreasing order (as in the paper)."""
    w, u = np.linalg.eigh(cov)
    order = np.argsort(w)[::-1]
    return w[order], u[:, order]


class RoughAlignment:
    """Align two point clouds without correspondences by matching Gaussians (Eqs. 1-2).

    Parameters
    ----------
    mode : {"full", "rotation", "translation"}
        ``"full"`` is the paper's general solution (Eq. 2: translation, rotation and
        per-axis scaling; the aligned source has exactly the target's mean and
        covariance). ``"rotation"`` keeps the rotation ``U_t U_s^T`` but no scaling (a
        rigid map, it preserves sizes). ``"translation"`` only moves the mean (the
        simple case the paper mentions before Eq. 2).
    min_variance : float
        Eigenvalues below ``min_variance`` times the largest one are raised to that
        floor, so a flat cloud (e.g. points on one plane) does not make Eq. (2) blow up.

    Attributes
    ----------
    transform_ : AffineTransform
        The fitted source -> target map.
    kl_before_, kl_after_ : float
        KL divergence between the source and target Gaussians before and after alignment.
    """

    def __init__(self, mode: RoughMode = "full", min_variance: float = 1e-9) -> None:
        self.mode = mode
        self.min_variance = min_variance

    def fit(self, source: ArrayLike, target: ArrayLike) -> RoughAlignment:
        """Fit the alignment from ``source`` points to ``target`` points (no pairing).

        Parameters
        ----------
        source : array_like of shape (N, d)
        target : array_like of shape (M, d)
        """
        if self.mode not in _MODES:
            raise LpalfdError(f"mode must be one of {_MODES}, got {self.mode!r}")
        s = as_float_array(source, "source", ndim=2, min_rows=2)
        t = as_float_array(target, "target", ndim=2, n_cols=s.shape[1], min_rows=2)
        mu_s, mu_t = s.mean(axis=0), t.mean(axis=0)
        cov_s, cov_t = np.cov(s, rowvar=False), np.cov(t, rowvar=False)
        cov_s, cov_t = np.atleast_2d(cov_s), np.atleast_2d(cov_t)
        lam_s, u_s = _sorted_eigh(cov_s)
        lam_t, u_t = _sorted_eigh(cov_t)
        if lam_s[0] <= 0 or lam_t[0] <= 0:
            raise LpalfdError("source and target must not be single repeated points")
        if self.mode == "full" and min(lam_s[-1] / lam_s[0], lam_t[-1] / lam_t[0]) < 1e-4:
            warnings.warn(
                "rough alignment in 'full' mode on nearly flat points (e.g. demonstrations in "
                "one plane): Eq. (2) then stretches the flat direction arbitrarily; use "
                "mode='translation' or demonstrations that span 3-D",
                LpalfdWarning,
                stacklevel=2,
            )
        lam_s = np.maximum(lam_s, self.min_variance * lam_s[0])
        lam_t = np.maximum(lam_t, self.min_variance * lam_t[0])
        # Sign of each target eigenvector: the one closest to its source counterpart.
        signs = np.sign(np.sum(u_t * u_s, axis=0))
        signs[signs == 0] = 1.0
        u_t = u_t * signs
        if self.mode == "full":
            a = u_t @ np.diag(np.sqrt(lam_t / lam_s)) @ u_s.T
        elif self.mode == "rotation":
            a = u_t @ u_s.T
            if np.linalg.det(a) < 0:
                # keep it a proper rotation: flip the least aligned direction
                k = int(np.argmin(np.abs(np.sum(u_t * u_s, axis=0))))
                u_t[:, k] *= -1
                a = u_t @ u_s.T
        else:
            a = np.eye(s.shape[1])
        self.transform_ = AffineTransform.from_parts(a, mu_t - a @ mu_s)
        self.kl_before_ = gaussian_kl(mu_s, _reg(cov_s), mu_t, _reg(cov_t))
        mapped_cov = a @ cov_s @ a.T
        self.kl_after_ = gaussian_kl(mu_t, _reg(mapped_cov), mu_t, _reg(cov_t))
        return self

    def transform(self, points: ArrayLike) -> NDArray[np.float64]:
        """Map source-frame points into the target frame."""
        if not hasattr(self, "transform_"):
            raise LpalfdError("RoughAlignment is not fitted yet: call fit(source, target) first")
        return self.transform_.apply(points)


def _reg(cov: NDArray[np.float64]) -> NDArray[np.float64]:
    # a tiny ridge so that the KL diagnostic stays finite for flat clouds
    return cov + np.eye(cov.shape[0]) * 1e-12 * max(np.trace(cov), 1e-300)
