"""Posture mapping ``f_post`` between a teacher's and a robot's joint spaces (Section 4.2).

A posture mapping pairs each robot joint with a teacher joint and says how they are
converted (order, direction of rotation, offset), so that a teacher posture can be
turned into a *similar-looking* robot posture and back. It is an affine map in
homogeneous joint coordinates, ``robot = M @ [teacher; 1]`` (Section 5).

The two matrices printed in Section 5 are shipped. With the public PR2 and Meka
descriptions they cannot both hold for one human model: both leave the elbow angle
unchanged, but the PR2 elbow flexes with negative angles (limits [-2.32, 0]) and the
Meka elbow with positive ones ([0, 2.32]) about the same upper-arm roll. Our human
model follows the Meka's structure, so the Meka matrix is used exactly as printed and
the PR2's default flips the elbow sign (one entry, row 4). ``variant="paper"`` gives
the matrices exactly as printed.
"""

from __future__ import annotations

from collections.abc import Sequence
from typing import Any, Literal

import numpy as np
from numpy.typing import ArrayLike, NDArray

from lpalfd._checks import as_float_array
from lpalfd.exceptions import LpalfdError

_HALF_PI = np.pi / 2

#: The posture mappings as printed in Section 5 (robot = M @ [human; 1]).
PAPER_MATRICES: dict[str, NDArray[np.float64]] = {
    "pr2": np.array(
        [
            [0, 1, 0, 0, 0],
            [1, 0, 0, 0, 0],
            [0, 0, 1, 0, _HALF_PI],
            [0, 0, 0, 1, 0],
            [0, 0, 0, 0, 1],
        ],
        dtype=float,
    ),
    "meka": np.array(
        [
            [-1, 0, 0, 0, _HALF_PI],
            [0, -1, 0, 0, 0],
            [0, 0, 1, 0, _HALF_PI],
            [0, 0, 0, 1, 0],
            [0, 0, 0, 0, 1],
        ],
        dtype=float,
    ),
}

#: Defaults consistent with the shipped human model and the public robot descriptions.
DEFAULT_MATRICES: dict[str, NDArray[np.float64]] = {
    "pr2": PAPER_MATRICES["pr2"] * np.array([1, 1, 1, -1, 1])[:, None],
    "meka": PAPER_MATRICES["meka"].copy(),
}


class PostureMapping:
    """Affine map between joint spaces in homogeneous coordinates.

    Parameters
    ----------
    matrix : array_like of shape (n_target + 1, n_source + 1)
        ``target = matrix @ [source; 1]``; the last row must be ``[0, ..., 0, 1]``.
    name : str, optional
        A label used in messages and saved files.
    source_rest : array_like of shape (n_source,), optional
        Teacher joint values the inverse uses where the robot postures say nothing (a
        teacher joint with no robot counterpart, a zero column of ``matrix``): such a
        joint is held there (e.g. at the teacher's home). Default 0, the minimum-norm
        least-squares inverse.

    Examples
    --------
    >>> m = PostureMapping.for_robot("meka")
    >>> m.forward([[0.3, 0.2, -0.5, 1.2]]).round(3)
    array([[ 1.271, -0.2  ,  1.071,  1.2  ]])
    """

    def __init__(
        self, matrix: ArrayLike, name: str | None = None, source_rest: ArrayLike | None = None
    ) -> None:
        m = as_float_array(matrix, "posture mapping matrix", ndim=2)
        if m.shape[0] < 2 or m.shape[1] < 2:
            raise LpalfdError(f"posture mapping matrix must be at least 2x2, got {m.shape}")
        last = np.zeros(m.shape[1])
        last[-1] = 1.0
        if not np.allclose(m[-1], last):
            raise LpalfdError(
                "the last row of a posture mapping matrix must be [0, ..., 0, 1] "
                f"(homogeneous coordinates), got {m[-1].tolist()}"
            )
        self.matrix = m
        self.name = name
        if source_rest is None:
            self.source_rest = None
        else:
            rest = as_float_array(source_rest, "source_rest", ndim=1)
            if rest.size != m.shape[1] - 1:
                raise LpalfdError(
                    f"source_rest needs one value per teacher joint ({m.shape[1] - 1}), "
                    f"got {rest.size}"
                )
            self.source_rest = rest

    # -- construction -------------------------------------------------------------
    @classmethod
    def for_robot(
        cls, robot: str, variant: Literal["default", "paper"] = "default"
    ) -> PostureMapping:
        """Human -> robot mapping for ``"pr2"`` or ``"meka"``.

        ``variant="paper"`` returns the matrix exactly as printed in Section 5; the
        default differs for the PR2 (elbow sign, see the module docstring).
        """
        key = robot.lower()
        table = {"default": DEFAULT_MATRICES, "paper": PAPER_MATRICES}.get(variant)
        if table is None:
            raise LpalfdError(f"variant must be 'default' or 'paper', got {variant!r}")
        if key not in table:
            raise LpalfdError(f"no posture mapping for robot {robot!r}; known: {sorted(table)}")
        return cls(table[key], name=f"human->{key}" + ("" if variant == "default" else " (paper)"))

    @classmethod
    def from_permutation(
        cls,
        permutation: Sequence[int],
        signs: Sequence[float] | None = None,
        offsets: Sequence[float] | None = None,
        n_source: int | None = None,
        name: str | None = None,
        source_rest: ArrayLike | None = None,
    ) -> PostureMapping:
        """``target[i] = signs[i] * source[permutation[i]] + offsets[i]``.

        ``permutation[i] = -1`` holds robot joint ``i`` at ``offsets[i]`` (no teacher
        counterpart); ``source_rest`` as in the class docstring.
        """
        perm = [int(p) for p in permutation]
        n_t = len(perm)
        n_s = n_source if n_source is not None else n_t
        if any(p < -1 or p >= n_s for p in perm):
            raise LpalfdError(
                f"permutation entries must be in [0, {n_s}) (or -1: no counterpart), got {perm}"
            )
        sg = np.ones(n_t) if signs is None else as_float_array(signs, "signs", ndim=1)
        off = np.zeros(n_t) if offsets is None else as_float_array(offsets, "offsets", ndim=1)
        if sg.size != n_t or off.size != n_t:
            raise LpalfdError(
                f"signs ({sg.size}) and offsets ({off.size}) must have one entry per "
                f"robot joint ({n_t})"
            )
        m = np.zeros((n_t + 1, n_s + 1))
        rows = np.arange(n_t)
        held = np.asarray(perm) < 0
        m[rows[~held], np.asarray(perm)[~held]] = sg[~held]
        m[:n_t, -1] = off
        m[-1, -1] = 1.0
        return cls(m, name=name, source_rest=source_rest)

    @classmethod
    def identity(cls, n: int) -> PostureMapping:
        """The identity mapping on ``n`` joints."""
        return cls(np.eye(n + 1), name="identity")

    # -- properties -----------------------------------------------------------------
    @property
    def n_source(self) -> int:
        """Number of teacher (source) joints."""
        return self.matrix.shape[1] - 1

    @property
    def n_target(self) -> int:
        """Number of robot (target) joints."""
        return self.matrix.shape[0] - 1

    @property
    def held(self) -> NDArray[np.bool_]:
        """Robot joints no teacher joint moves (a zero row: held at their offset), e.g. the
        wrist of a 7-joint arm mapped from the 4-joint human arm; shape ``(n_target,)``."""
        return ~np.any(self.matrix[:-1, :-1] != 0.0, axis=1)

    # -- mapping ----------------------------------------------------------------------
    def forward(self, q_source: ArrayLike) -> NDArray[np.float64]:
        """Teacher postures ``(N, n_source)`` -> similar robot postures ``(N, n_target)``."""
        q = _as_postures(q_source, "q_source", self.n_source)
        return q @ self.matrix[:-1, :-1].T + self.matrix[:-1, -1]

    def inverse(self, q_target: ArrayLike) -> NDArray[np.float64]:
        """Robot postures -> similar teacher postures (least-squares inverse if not square)."""
        q = _as_postures(q_target, "q_target", self.n_target)
        ai, c = self._inverse_parts()
        return q @ ai.T + c

    def _inverse_parts(self) -> tuple[NDArray[np.float64], NDArray[np.float64]]:
        """``teacher = ai @ robot + c`` (least squares; ``source_rest`` in the null space)."""
        a, b = self.matrix[:-1, :-1], self.matrix[:-1, -1]
        ai = np.linalg.pinv(a)
        c = -ai @ b
        if self.source_rest is not None:
            c = c + (np.eye(self.n_source) - ai @ a) @ self.source_rest
        return ai, c

    def inverse_mapping(self) -> PostureMapping:
        """The mapping in the other direction (robot -> teacher)."""
        ai, c = self._inverse_parts()
        m = np.zeros((self.n_source + 1, self.n_target + 1))
        m[:-1, :-1] = ai
        m[:-1, -1] = c
        m[-1, -1] = 1.0
        return PostureMapping(m, name=None if self.name is None else f"inverse({self.name})")

    def compose(self, first: PostureMapping) -> PostureMapping:
        """``self ∘ first``: e.g. ``human->meka ∘ pr2->human`` gives ``pr2->meka``."""
        if first.n_target != self.n_source:
            raise LpalfdError(
                f"cannot compose: the first mapping gives {first.n_target} joints, "
                f"this one expects {self.n_source}"
            )
        return PostureMapping(self.matrix @ first.matrix, source_rest=first.source_rest)

    # -- persistence ----------------------------------------------------------------
    def to_dict(self) -> dict[str, Any]:
        """JSON-compatible representation."""
        out: dict[str, Any] = {"matrix": self.matrix.tolist(), "name": self.name}
        if self.source_rest is not None:
            out["source_rest"] = self.source_rest.tolist()
        return out

    @classmethod
    def from_dict(cls, data: dict[str, Any]) -> PostureMapping:
        """Inverse of :meth:`to_dict`."""
        if "matrix" not in data:
            raise LpalfdError("a posture mapping needs a 'matrix' entry")
        return cls(
            np.asarray(data["matrix"], dtype=float),
            name=data.get("name"),
            source_rest=data.get("source_rest"),
        )

    def __repr__(self) -> str:
        label = f" {self.name!r}" if self.name else ""
        return f"PostureMapping({self.n_source} -> {self.n_target} joints{label})"


def _as_postures(q: ArrayLike, name: str, n: int) -> NDArray[np.float64]:
    arr = as_float_array(q, name)
    if arr.ndim == 1:
        arr = arr[None, :]
    return as_float_array(arr, name, ndim=2, n_cols=n)
