"""Place 2-D handwriting letters in the 3-D human task space (paper Section 5).

"The letters are distributed, scaled and rotated such that they span the 3D task
space." Each letter gets one similarity transform (scale, rotation, offset) shared by
all its demonstrations, so that the demonstrations stay comparable with each other:

1. centre the letter on the middle of the bounding box of all its demonstrations;
2. scale it so that it is ``letter_size`` metres tall: the vertical (2nd) coordinate's
   extent over *all* its demonstrations (not only the first: then every demonstration
   fits within ``letter_size``, and the scale does not hinge on one sample);
3. map the letter plane into 3-D facing the human (frame x forward, y left, z up): the
   letter's right is the human's right (-y), its up is +z, its normal points back at the
   human (-x);
4. tilt that plane by a random rotation of at most ``max_tilt`` radians about a random
   axis, so that the set of letters spans 3-D rather than one plane;
5. move it to ``centre`` plus a random offset within ``spread``.

This module is pure geometry: the caller passes the centre (e.g. the human hand at the
home posture), which keeps it independent of the kinematics.
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from dataclasses import dataclass
from typing import Any

import numpy as np
from numpy.typing import ArrayLike, NDArray

from lpalfd._checks import as_float_array, check_positive, check_random_state
from lpalfd.exceptions import DataError

__all__ = ["LetterPlacement", "letter_extent", "place_letters"]

# Letter plane -> human frame before the tilt: columns are the images of the letter's
# right (u), up (v) and the plane normal u x v, which points back at the human (-x), as a
# sheet of paper held in front of the writer.
_FACING_HUMAN = np.array(
    [
        [0.0, 0.0, -1.0],
        [-1.0, 0.0, 0.0],
        [0.0, 1.0, 0.0],
    ]
)


@dataclass(frozen=True)
class LetterPlacement:
    """The transform of one letter: ``p3 = offset + scale * rotation[:, :2] @ (p2 - origin)``.

    Attributes
    ----------
    origin : numpy.ndarray
        ``(2,)`` letter point mapped to ``offset`` (centre of its bounding box).
    scale : float
        Metres per letter unit.
    rotation : numpy.ndarray
        ``(3, 3)`` rotation; columns: letter right, letter up, plane normal (human frame).
    offset : numpy.ndarray
        ``(3,)`` position of the letter's centre, metres.
    """

    origin: NDArray[np.float64]
    scale: float
    rotation: NDArray[np.float64]
    offset: NDArray[np.float64]

    @property
    def up(self) -> NDArray[np.float64]:
        """``(3,)`` the letter's vertical direction in the human frame."""
        return self.rotation[:, 1]

    @property
    def normal(self) -> NDArray[np.float64]:
        """``(3,)`` normal of the letter plane."""
        return self.rotation[:, 2]

    def apply(self, traj: ArrayLike) -> NDArray[np.float64]:
        """Map a ``(T, 2)`` letter trajectory to ``(T, 3)`` metres in the human frame."""
        p = as_float_array(traj, "traj", ndim=2, n_cols=2)
        return self.offset + self.scale * (p - self.origin) @ self.rotation[:, :2].T


def letter_extent(traj: ArrayLike, up: ArrayLike | None = None) -> float:
    """Size of a letter trajectory, to express errors relative to the letter size.

    Parameters
    ----------
    traj : array_like
        ``(T, d)`` points (2-D letter or 3-D placed letter).
    up : array_like, optional
        ``(d,)`` direction along which to measure the height (e.g.
        :attr:`LetterPlacement.up`). Default: for 2-D input the letter's vertical axis
        (column 1), so it is the height that :func:`place_letters` scales to
        ``letter_size``; for other dimensions the diameter (largest distance between two
        points), which is rotation invariant.

    Returns
    -------
    float
        The extent, in the units of ``traj``.
    """
    p = as_float_array(traj, "traj", ndim=2, min_rows=1)
    if up is not None:
        u = as_float_array(up, "up", ndim=1, n_cols=p.shape[1])
        norm = np.linalg.norm(u)
        if norm == 0:
            raise DataError("up must be a non-zero vector")
        return float(np.ptp(p @ (u / norm)))
    if p.shape[1] == 2:
        return float(np.ptp(p[:, 1]))
    # Diameter by pairwise distances in chunks (T is at most a few thousand samples).
    best = 0.0
    for i in range(0, len(p), 512):
        dist = np.linalg.norm(p[i : i + 512, None, :] - p[None, :, :], axis=-1)
        best = max(best, float(dist.max()))
    return best


def _random_rotation(rng: np.random.Generator, max_angle: float) -> NDArray[np.float64]:
    """Rotation about a uniformly random axis by an angle uniform in [0, max_angle]."""
    axis = rng.standard_normal(3)
    axis /= np.linalg.norm(axis)
    angle = rng.uniform(0.0, max_angle)
    k = np.array([[0, -axis[2], axis[1]], [axis[2], 0, -axis[0]], [-axis[1], axis[0], 0]])
    return np.eye(3) + np.sin(angle) * k + (1 - np.cos(angle)) * (k @ k)  # Rodrigues


def place_letters(
    demos: Mapping[str, Sequence[ArrayLike]],
    centre: ArrayLike,
    *,
    letter_size: float = 0.2,
    spread: float | ArrayLike = 0.1,
    max_tilt: float = np.deg2rad(35.0),
    random_state: Any = None,
    return_placements: bool = False,
) -> dict[str, list[NDArray[np.float64]]] | tuple[dict, dict[str, LetterPlacement]]:
    """Distribute, scale and rotate 2-D letters in the 3-D task space (Section 5).

    Parameters
    ----------
    demos : mapping
        Letter -> list of ``(T, 2)`` demonstrations (as from
        :func:`lpalfd.data.letters.load_2dletters`).
    centre : array_like
        ``(3,)`` centre of the placement, metres, human frame (e.g. the hand at home).
    letter_size : float
        Height of each letter (over all its demonstrations), metres.
    spread : float or array_like
        Half-width (metres) of the box around ``centre`` in which letter centres are
        drawn uniformly; a number or one per axis ``(3,)``. 0 puts every letter at
        ``centre``.
    max_tilt : float
        Largest tilt (radians) of a letter plane away from facing the human.
    random_state : None, int or numpy.random.Generator
        Seed; letters are drawn in the order of ``demos``, so the same input order and
        seed give the same placement.
    return_placements : bool
        Also return the letter -> :class:`LetterPlacement` transforms.

    Returns
    -------
    dict[str, list[numpy.ndarray]]
        Letter -> list of ``(T, 3)`` trajectories, metres, human frame (x forward,
        y left, z up). With ``return_placements``: ``(placed, placements)``.
    """
    c = as_float_array(centre, "centre", ndim=1, n_cols=3)
    check_positive(letter_size, "letter_size")
    check_positive(max_tilt, "max_tilt", allow_zero=True)
    half = as_float_array(spread, "spread")
    if half.ndim == 0:
        half = np.full(3, float(half))
    half = as_float_array(half, "spread", ndim=1, n_cols=3)
    if np.any(half < 0):
        raise DataError(f"spread must be >= 0, got {half}")
    if not isinstance(demos, Mapping) or not demos:
        raise DataError("demos must be a non-empty mapping letter -> list of (T, 2) arrays")
    rng = check_random_state(random_state)

    placed: dict[str, list[NDArray[np.float64]]] = {}
    placements: dict[str, LetterPlacement] = {}
    for name, trajs in demos.items():
        if isinstance(trajs, np.ndarray) and trajs.ndim == 2:
            raise DataError(f"demos[{name!r}] must be a list of (T, 2) arrays, got one array")
        arrs = [
            as_float_array(t, f"demos[{name!r}][{k}]", ndim=2, n_cols=2, min_rows=2)
            for k, t in enumerate(trajs)
        ]
        if not arrs:
            raise DataError(f"demos[{name!r}] holds no demonstration")
        allp = np.concatenate(arrs)
        lo, hi = allp.min(axis=0), allp.max(axis=0)
        height = hi[1] - lo[1]
        if height <= 0:
            raise DataError(f"letter {name!r} has zero height: cannot scale it")
        rot = _random_rotation(rng, max_tilt) @ _FACING_HUMAN
        offset = c + rng.uniform(-half, half)
        pl = LetterPlacement(
            origin=(lo + hi) / 2, scale=letter_size / height, rotation=rot, offset=offset
        )
        placements[name] = pl
        placed[name] = [pl.apply(a) for a in arrs]
    return (placed, placements) if return_placements else placed
