"""What a task-space sample is: :class:`TaskSpace` (issue 27, step 1).

The paper's demonstration is joint angles plus the hand's "position and orientation
(pose) vector x^H" (Section 3); its experiments use the position only. Every layer of
lpalfd that holds a task-space sample (the kinematic models' forward kinematics and
Jacobians, the correspondences ``[joints, task]`` and the LPA's split of them, the
workspace alignment ``T_R^H``, refinement, the error estimate, skills, the readers)
asks one :class:`TaskSpace` what the sample is, instead of assuming three columns:

* ``columns`` / ``dim``: its features (``x, y, z`` for a position);
* :meth:`~TaskSpace.check`: validation of ``(N, dim)`` samples;
* :meth:`~TaskSpace.split` / :meth:`~TaskSpace.join`: ``[joints, task]`` domain vectors;
* :meth:`~TaskSpace.distance`: the error between two samples (metres);
* :meth:`~TaskSpace.interpolate`: a sample between two (resampling, tours);
* :meth:`~TaskSpace.transform`: how an alignment transform (a homogeneous matrix, e.g.
  ``T_R^H``) acts on samples.

:data:`POSITION` is the default and the paper's; :class:`lpalfd.taskspace.pose.PoseSpace`
(position plus orientation features) is the second subclass (issue 27, step 2).
"""

from __future__ import annotations

from abc import ABC, abstractmethod
from typing import Any

import numpy as np
from numpy.typing import ArrayLike, NDArray

from lpalfd._checks import as_float_array, as_points
from lpalfd.exceptions import DataError

__all__ = ["POSITION", "PositionSpace", "TaskSpace"]

FloatArray = NDArray[np.float64]


class TaskSpace(ABC):
    """A kind of task-space sample: its features, distance, interpolation and transform.

    Subclasses set ``name`` and ``columns`` and implement :meth:`distance`,
    :meth:`interpolate` and :meth:`transform`; validation and the joint/task split are
    shared.
    """

    #: Short name, as written in saved models and configuration (``"position"``).
    name: str
    #: Feature columns of one sample, as named in CSV files (``("x", "y", "z")``).
    columns: tuple[str, ...]

    @property
    def dim(self) -> int:
        """Number of features of one sample."""
        return len(self.columns)

    def __repr__(self) -> str:
        return f"{type(self).__name__}()"

    # --------------------------------------------------------------- validation
    def check(self, x: ArrayLike, name: str, *, min_rows: int = 1) -> FloatArray:
        """``x`` as a finite ``(N, dim)`` float array (``DataError`` naming ``name``)."""
        return as_float_array(x, name, ndim=2, n_cols=self.dim, min_rows=min_rows)

    def points(self, x: ArrayLike, name: str, *, min_rows: int = 1) -> FloatArray:
        """Like :meth:`check`, and one sample ``(dim,)`` is accepted as ``(1, dim)``."""
        return as_points(x, name, self.dim, min_rows=min_rows)

    def check_one(self, x: ArrayLike, name: str) -> FloatArray:
        """One sample ``(dim,)``."""
        return as_float_array(x, name, ndim=1, n_cols=self.dim)

    # ------------------------------------------------- [joints, task] vectors
    def n_joints(self, d: int) -> int:
        """Joint columns of ``d``-column domain vectors ``[joints, task]``."""
        if d < self.dim:
            raise DataError(
                f"domain vectors of {d} columns cannot hold a {self.name} sample of "
                f"{self.dim} ({', '.join(self.columns)})"
            )
        return d - self.dim

    def split(self, z: ArrayLike) -> tuple[FloatArray, FloatArray]:
        """``[joints, task]`` domain vectors ``(N, n + dim)`` -> ``(N, n)``, ``(N, dim)``
        (views)."""
        za = np.asarray(z, dtype=float)
        k = self.n_joints(za.shape[-1])
        return za[..., :k], za[..., k:]

    def task_part(self, z: ArrayLike) -> FloatArray:
        """The task columns of ``[joints, task]`` domain vectors (a view)."""
        return self.split(z)[1]

    def join(self, q: ArrayLike, x: ArrayLike) -> FloatArray:
        """Domain vectors ``[q, x]``: ``(N, n)`` and ``(N, dim)`` -> ``(N, n + dim)``."""
        return np.hstack([q, x])

    def width(self, n_joints: int) -> int:
        """Columns of the domain vectors of an ``n_joints`` arm."""
        return int(n_joints) + self.dim

    # ------------------------------------------------------ least squares
    def residual_weights(self, orientation_weight: float) -> FloatArray:
        """Per-feature weights ``(dim,)`` of a least-squares residual in this space.

        Weighted feature differences cost metres: a position's features already are
        (all ones); :meth:`lpalfd.taskspace.pose.PoseSpace.residual_weights` scales the
        orientation features so one radian costs ``orientation_weight`` metres.
        """
        return np.ones(self.dim)

    # --------------------------------------------------------- geometry
    @abstractmethod
    def distance(self, a: ArrayLike, b: ArrayLike) -> FloatArray:
        """Error between corresponding samples ``(N, dim)``: ``(N,)`` metres."""

    @abstractmethod
    def interpolate(self, a: ArrayLike, b: ArrayLike, s: ArrayLike) -> FloatArray:
        """Samples a fraction ``s`` of the way from ``a`` to ``b``."""

    @abstractmethod
    def transform(self, matrix: Any, x: ArrayLike) -> FloatArray:
        """Samples ``(N, dim)`` moved by a homogeneous transform (``(4, 4)`` array, or an
        object with a ``matrix`` attribute such as
        :class:`lpalfd.alignment.rough.AffineTransform`)."""


class PositionSpace(TaskSpace):
    """The tool point's position ``(x, y, z)`` in metres: the paper's experiments."""

    name = "position"
    columns = ("x", "y", "z")

    def distance(self, a: ArrayLike, b: ArrayLike) -> FloatArray:
        return np.linalg.norm(np.asarray(a, float) - np.asarray(b, float), axis=-1)

    def interpolate(self, a: ArrayLike, b: ArrayLike, s: ArrayLike) -> FloatArray:
        aa, ba = np.asarray(a, float), np.asarray(b, float)
        sa = np.asarray(s, float)
        if sa.ndim and aa.ndim > 1:
            sa = sa.reshape(-1, *([1] * (aa.ndim - 1)))
        return aa + sa * (ba - aa)

    def transform(self, matrix: Any, x: ArrayLike) -> FloatArray:
        """Points ``(N, 3)`` (or one ``(3,)``) moved by a ``(4, 4)`` homogeneous matrix:
        ``x @ A.T + b``, the same arithmetic as
        :meth:`lpalfd.alignment.rough.AffineTransform.apply`."""
        m = np.asarray(getattr(matrix, "matrix", matrix), float)
        if m.shape != (4, 4):
            raise DataError(f"a position transform is a (4, 4) matrix, got shape {m.shape}")
        xa = as_float_array(x, "points")
        single = xa.ndim == 1
        x2 = as_float_array(np.atleast_2d(xa), "points", ndim=2, n_cols=3)
        out = x2 @ m[:3, :3].T + m[:3, 3]
        return out[0] if single else out


#: The position space (``x, y, z``): the default, and the only one the paper evaluates.
POSITION: TaskSpace = PositionSpace()
