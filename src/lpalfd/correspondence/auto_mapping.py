"""The posture mapping ``f_post`` found from the robot's babbling alone (Section 4.2, automated).

The paper has the teacher pair the joints by eye (Fig. 7: the robot takes T- and
U-postures, the teacher mimics them and reads off the order, direction and offset of the
joints). That needs the robot and a teacher who can read its chains; for arms built
unlike the human (no upper-arm roll, offset shoulders) it is easy to get wrong, and a
wrong mapping goes unnoticed (the LPA's held-out error stays small while the robot draws
something else). This module searches the mappings instead.

Deviation from the paper (README "Where we deviate" 7): the mapping is chosen by a
score computed from the data, not by the teacher's eye; a hand-written mapping stays usable (and can be checked with
:func:`diagnose_mapping`).

What is searched. Each robot joint ``i`` is paired with a teacher joint ``p[i]`` (or none:
held at its home value), with a sign ``s[i]`` and an offset ``o[i]``,
``robot[i] = s[i] * teacher[p[i]] + o[i]``. All injective pairings and all signs are
enumerated; with more robot than teacher joints the unpaired robot joints are held, then
each is tried on the teacher joint that suits it best ("given to the nearest one"); with
fewer, the unpaired teacher joints are held at the teacher's home. Offsets start where
the teacher's home posture maps to the robot's home (the centre of the babbling, as in
Fig. 9 where the robot babbles around ``f_post(teacher home)``), are optionally refined by
a local search, and are snapped to multiples of ``offset_step`` (pi/2) when that costs
no score; both stay within ``max_offset_shift`` of the anchor. That bound matters: the teacher
postures that mimic the babbling must surround the teacher's demonstrations (near its
home), or the learnt map extrapolates (an offset moved by pi/2 fitted the workspaces of a
Panda well and mapped its letters 0.2 m off).

The score of a mapping: map the babbled robot postures to the teacher
(``f_post^-1``), put them through the teacher's forward kinematics, fit the workspace
alignment ``T_aux`` (a similarity by default) from the robot's measured points to these,
and take its RMS residual relative to the RMS spread of the teacher points (0: the robot's
babbling and the teacher's mimicry of it have the same shape), plus ``reach_weight``
times the share of babbled postures the teacher cannot take (outside its joint limits),
plus ``tilt_weight * (1 - cos tilt)`` where tilt is the angle by which ``T_aux`` turns the
robot's up direction away from the teacher's (both frames have z up; without this term a
mapping that lays the robot on its side fits about as well, and the skill is then drawn
on a table instead of a wall). All pairings are ranked by this; the best ``n_keep`` are
then re-ranked adding ``consistency_weight`` times their *consistency*: on a few hundred
samples the teacher's IK, started at ``f_post^-1(robot)``, reaches the robot's point
located by ``T_aux`` (what the correspondence generation does), and the residual of one
affine joint map over these pairs, relative to the robot joints' spread, says how
consistently the teacher resolves its redundancy like the robot (and the share of failed
solves is added with ``reach_weight``). Without that term the workspace residual alone
preferred, on a Panda and a UR5, mappings that then mapped the letters 0.1-0.4 m off.
The weights are heuristics set on the six arms of ``bench/bench_auto_mapping.py``: of
their 36 best and hand-written candidates, the 8 with consistency above 0.4 gave rollout
errors of 32-450 mm, 21 of the 22 below 0.3 gave 2-45 mm (one 146 mm), whatever their
workspace residual; hence the weight 4 (2 left a tie on the xArm7, broken the wrong way).

Close scores (issue 23). The score is measured on subsamples of the babbling; redrawn,
the same mapping's score moves by 1.1-4.4 % (standard deviation over 8 subsamples, Panda,
UR5, xArm7, ``bench/bench_mapping_choice.py``), so candidates within
:data:`CLOSE_MARGIN` of the best are not told apart by it. Among those the search prefers
one that keeps the chain order of a human arm (the teacher's shoulder joints paired with
robot joints before the one the elbow is paired with, along the robot's chain:
:func:`chain_breaks`); a person reading the mapping expects it, and on a Panda babbled
around a walking person's posture the best-scoring pairings put the elbow on joint 2 and
the shoulder pitch on joint 4. With the user's demonstrations at hand,
:func:`lpalfd.transfer.mapping_choice.choose_mapping` (one layer up: it needs the chain)
then decides among them by the estimated transfer error and the posture distance. The
result says what decided (:attr:`AutoMappingResult.decided_by`, :meth:`~AutoMappingResult.report`).
"""

from __future__ import annotations

import itertools
import time
import warnings
from collections.abc import Sequence
from dataclasses import dataclass, field, replace
from typing import TYPE_CHECKING, Any

import numpy as np
from numpy.typing import ArrayLike, NDArray

from lpalfd._checks import as_float_array, check_random_state
from lpalfd.alignment.rough import similarity_linear
from lpalfd.correspondence.posture import PostureMapping
from lpalfd.correspondence.workspace import (
    AUX_TRANSFORMS,
    DEFAULT_MAX_RELATIVE_RESIDUAL,
    AuxTransform,
)
from lpalfd.exceptions import ConfigError, DataError, LpalfdWarning, ResourceLimitError

if TYPE_CHECKING:
    from lpalfd.kinematics.arm import Arm

__all__ = [
    "CLOSE_MARGIN",
    "AutoMappingResult",
    "MappingCandidate",
    "MappingDiagnosis",
    "auto_mapping",
    "chain_breaks",
    "chain_segments",
    "diagnose_mapping",
    "mapping_to_toml",
    "score_mapping",
]

#: Above this many pairings x signs the exhaustive search refuses (ResourceLimitError).
MAX_CANDIDATES = 200_000
#: Candidates whose score is within this share of the best one's are "close": the score
#: cannot tell them apart. Why 5 %: the score of one mapping, recomputed on other random
#: subsamples of the same babbling, has a standard deviation of 1.1-4.4 % of its value
#: (8 subsamples, the best three mappings of a Panda, UR5 and xArm7 babbled around a
#: letter's and a walk's home, bench/bench_mapping_choice.py); the difference of two such
#: scores spreads by sqrt(2) times that, 1.6-6.2 %, so a 5 % lead is at most about three
#: standard deviations and often less than one: not evidence. Among close candidates the
#: chain order (and, with demonstrations, the estimated transfer error) decides.
CLOSE_MARGIN = 0.05
#: At least this many chain-ordered pairings reach the final ranking: the ``n_keep`` best
#: of the exhaustive ranking are topped up with the next chain-ordered ones. The first
#: ranking has no consistency term: on a Panda babbled around a walk
#: (bench/bench_mapping_choice.py) none of its best 12 kept the chain order, and the
#: chain-ordered pairing that then scores best of all (1.75 against 3.23, estimated
#: transfer error 1.1 mm against 34 mm) was 5th-8th of the chain-ordered ones below them.
#: On the six arms of bench/bench_auto_mapping.py it changes no choice.
N_ORDERED_KEPT = 8
#: Words that place a teacher joint on a segment of a human arm, proximal first (the
#: shipped human model's ``shoulder_pitch``, ``shoulder_yaw``, ``upper_arm_roll``,
#: ``elbow_flex``, and the usual spellings of other arm models).
CHAIN_SEGMENT_WORDS: tuple[tuple[str, ...], ...] = (
    ("clavicle", "scapula", "shoulder", "upper_arm", "upperarm", "humer"),
    ("elbow",),
    ("forearm", "wrist", "hand", "radio", "ulna"),
)
_CHUNK_POINTS = 200_000  # teacher FK points per batched evaluation


@dataclass(frozen=True)
class MappingCandidate:
    """One posture mapping and its score.

    Attributes
    ----------
    permutation : tuple of int
        Teacher joint of each robot joint (-1: none, the robot joint is held at its
        offset).
    signs, offsets : tuple of float
        ``robot[i] = signs[i] * teacher[permutation[i]] + offsets[i]``.
    relative_residual : float
        RMS residual of ``T_aux`` / RMS spread of the teacher points (0 is perfect).
    residual_m : float
        The same residual in metres (teacher frame).
    reach : float
        Share of the babbled postures the teacher can take (within its joint limits).
    tilt_deg : float
        Angle (degrees) by which ``T_aux`` tilts the robot's up direction away from the
        teacher's (0: both frames keep z up).
    score : float
        ``relative_residual + reach_weight * (1 - reach) + tilt_weight * (1 - cos tilt)``;
        lower is better.
    teacher_rest : tuple of float
        Values of the teacher joints no robot joint is paired with.
    consistency : float
        (Final ranking only.) How far the correspondences the chain would build with this
        mapping are from one affine joint map: the teacher's IK, started at
        ``f_post^-1(robot)``, reaches the robot's point located by ``T_aux``; the RMS
        residual of the best affine fit teacher joints -> robot joints over these pairs,
        relative to the robot joints' RMS spread. Large values mean the teacher resolves
        its redundancy unlike the robot (its IK wanders off the mimicked posture), and the
        learnt map is then unreliable away from the babbled samples.
    ik_kept : float
        (Final ranking only.) Share of those IK solves that converged.
    """

    permutation: tuple[int, ...]
    signs: tuple[float, ...]
    offsets: tuple[float, ...]
    relative_residual: float
    residual_m: float
    reach: float
    score: float
    tilt_deg: float = 0.0
    teacher_rest: tuple[float, ...] = ()
    consistency: float = float("nan")
    ik_kept: float = float("nan")
    #: teacher joint pairs ``(proximal, distal)`` whose robot joints come in the other order
    #: along the robot's chain (:func:`chain_breaks`); None when the teacher's segments are
    #: not known (joint names that say no arm segment)
    chain_breaks: tuple[tuple[int, int], ...] | None = None

    @property
    def keeps_chain_order(self) -> bool | None:
        """True if no teacher joint pair is out of the chain order (None: not known)."""
        return None if self.chain_breaks is None else not self.chain_breaks

    @property
    def key(self) -> tuple[tuple[int, ...], tuple[float, ...]]:
        """Pairing and signs (two candidates with the same key differ only by offsets)."""
        return self.permutation, self.signs

    def mapping(self, n_teacher: int, name: str = "auto") -> PostureMapping:
        """The :class:`PostureMapping` (teacher -> robot)."""
        unpaired = set(range(n_teacher)) - set(self.permutation)
        rest = self.teacher_rest if unpaired and self.teacher_rest else None
        return PostureMapping.from_permutation(
            self.permutation,
            self.signs,
            self.offsets,
            n_source=n_teacher,
            name=name,
            source_rest=rest,
        )

    def describe(self, teacher_names: Sequence[str], robot_names: Sequence[str]) -> str:
        """One line per robot joint, e.g. ``j2 = -shoulder_yaw + 1.5708``."""
        parts = []
        for i, (p, s, o) in enumerate(zip(self.permutation, self.signs, self.offsets, strict=True)):
            if p < 0:
                parts.append(f"{robot_names[i]} = {o:.4f} (held)")
                continue
            sign = "-" if s < 0 else ""
            off = f" {'+' if o >= 0 else '-'} {abs(o):.4f}" if abs(o) > 1e-12 else ""
            parts.append(f"{robot_names[i]} = {sign}{teacher_names[p]}{off}")
        return "; ".join(parts)

    def to_dict(self) -> dict[str, Any]:
        """JSON-compatible representation."""
        return {
            "permutation": list(self.permutation),
            "signs": list(self.signs),
            "offsets": list(self.offsets),
            "relative_residual": self.relative_residual,
            "residual_m": self.residual_m,
            "reach": self.reach,
            "tilt_deg": self.tilt_deg,
            "consistency": self.consistency,
            "ik_kept": self.ik_kept,
            "score": self.score,
            "teacher_rest": list(self.teacher_rest),
            "keeps_chain_order": self.keeps_chain_order,
            "chain_breaks": None
            if self.chain_breaks is None
            else [list(b) for b in self.chain_breaks],
        }


@dataclass
class AutoMappingResult:
    """The outcome of :func:`auto_mapping`.

    Attributes
    ----------
    best : MappingCandidate
        The chosen mapping (``ranking[0]``): the best-scoring one, or a close one
        preferred for its chain order (:attr:`decided_by`).
    ranking : list of MappingCandidate
        The best few distinct pairings, the chosen first, then by score (scored on the
        same points).
    mapping : PostureMapping
        ``best`` as a posture mapping.
    n_evaluated : int
        Mappings scored.
    seconds : float
        Wall-clock time of the search.
    teacher_names, robot_names : tuple of str
    decided_by : str
        What chose ``best`` among the candidates within ``close_margin`` of the best
        score: ``"score"`` (no close candidate, or none better by the criteria below),
        ``"chain order"``, ``"estimated transfer error"`` or ``"posture distance"`` (the
        last two by :func:`lpalfd.transfer.mapping_choice.choose_mapping`).
    decision : list of str
        The reasons in plain words, one line each (printed by :meth:`report`).
    close_margin : float
        :data:`CLOSE_MARGIN` as used.
    chain_segments : tuple of int or None
        Segment of each teacher joint along the arm (0 shoulder, 1 elbow, 2 wrist;
        :func:`chain_segments`), None when not known.
    """

    best: MappingCandidate
    ranking: list[MappingCandidate]
    mapping: PostureMapping
    n_evaluated: int
    seconds: float
    teacher_names: tuple[str, ...]
    robot_names: tuple[str, ...]
    transform: str = "similarity"
    params: dict[str, Any] = field(default_factory=dict)
    decided_by: str = "score"
    decision: list[str] = field(default_factory=list)
    close_margin: float = CLOSE_MARGIN
    chain_segments: tuple[int, ...] | None = None

    @property
    def runner_up(self) -> MappingCandidate | None:
        """The next mapping with a different pairing or signs (None if there is none)."""
        return self.ranking[1] if len(self.ranking) > 1 else None

    @property
    def top(self) -> MappingCandidate:
        """The best-scoring candidate (``best`` unless something else decided)."""
        return min(self.ranking, key=lambda c: c.score)

    @property
    def margin(self) -> float:
        """Runner-up's score minus the best's, relative to the best's (inf if no runner-up).

        Small margins (below :attr:`close_margin`) mean the babbling hardly tells the two
        mappings apart: :attr:`decided_by` says what chose then. Negative when the chosen
        mapping was preferred over a better-scoring one (chain order, transfer error).
        """
        ru = self.runner_up
        if ru is None:
            return float("inf")
        return (ru.score - self.best.score) / max(self.best.score, 1e-12)

    def relative_score(self, cand: MappingCandidate) -> float:
        """How much worse ``cand`` scores than the best-scoring candidate (a share)."""
        top = self.top.score
        return (cand.score - top) / max(top, 1e-12)

    @property
    def contenders(self) -> list[MappingCandidate]:
        """The candidates within :attr:`close_margin` of the best score, ``best`` first."""
        return [c for c in self.ranking if self.relative_score(c) <= self.close_margin]

    def chosen(
        self, index: int, decided_by: str, decision: Sequence[str] = ()
    ) -> AutoMappingResult:
        """This result with ``ranking[index]`` chosen (moved first), and why."""
        pick = self.ranking[index]
        ranking = [pick] + [c for k, c in enumerate(self.ranking) if k != index]
        return replace(
            self,
            best=pick,
            ranking=ranking,
            mapping=pick.mapping(len(self.teacher_names), name="auto"),
            decided_by=decided_by,
            decision=list(decision),
        )

    def describe_breaks(self, cand: MappingCandidate) -> str:
        """The chain-order breaks of ``cand`` in words ('' if it keeps the order)."""
        if not cand.chain_breaks:
            return ""
        where = {}
        for i, p in enumerate(cand.permutation):
            if p >= 0 and p not in where:
                where[p] = self.robot_names[i]
        return "; ".join(
            f"{self.teacher_names[b]} on {where[b]} comes before {self.teacher_names[a]} on "
            f"{where[a]}"
            for a, b in cand.chain_breaks
        )

    def _order_words(self, cand: MappingCandidate) -> str:
        if cand.keeps_chain_order is None:
            return ""
        return ", keeps the chain order" if cand.keeps_chain_order else ", breaks the chain order"

    def report(self, n: int = 3) -> str:
        """A few lines for the user: the mappings, the margin and what decided."""
        lines = [
            f"posture mapping found from the babbling ({self.n_evaluated} mappings scored in "
            f"{self.seconds:.1f} s; score = relative {self.transform} residual + "
            f"{self.params.get('reach_weight', 0.5):g} x share out of the teacher's reach + "
            f"{self.params.get('tilt_weight', 1.0):g} x (1 - cos tilt) + "
            f"{self.params.get('consistency_weight', 4.0):g} x consistency; lower is better):"
        ]
        for rank, c in enumerate(self.ranking[:n], 1):
            lines.append(
                f"  #{rank}{' (chosen)' if rank == 1 else ''}: score {c.score:.3f} (residual "
                f"{c.residual_m * 1000:.1f} mm = {c.relative_residual:.1%} of the spread, "
                f"teacher reaches {c.reach:.0%}, tilt {c.tilt_deg:.0f} deg, consistency "
                f"{c.consistency:.2f}{self._order_words(c)}): "
                + c.describe(self.teacher_names, self.robot_names)
            )
        ru = self.runner_up
        if ru is not None:
            pct = abs(self.margin)
            word = "worse" if self.margin >= 0 else "better"
            n_close = len(self.contenders)
            close = (
                f"{n_close} mappings score within {self.close_margin:.0%} of the best, where "
                "the score cannot tell them apart (it varies by a few per cent with the "
                "babbled samples it is computed on)"
                if n_close > 1
                else f"no other mapping scores within {self.close_margin:.0%} of the best"
            )
            lines.append(
                f"  margin: the runner-up scores {pct:.1%} {word} than the chosen; {close}"
            )
        lines.append(f"  decided by: {self.decided_by}")
        lines += [f"    {d}" for d in self.decision]
        return "\n".join(lines)

    def to_toml(self) -> str:
        """The best mapping as a ``[posture_mapping]`` section to paste into robot.toml."""
        comment = (
            f"found from the babbling: residual {self.best.relative_residual:.1%} of the "
            f"spread, teacher reaches {self.best.reach:.0%}"
            + (f"; runner-up {self.margin:.0%} worse" if self.runner_up is not None else "")
            + (f"; decided by {self.decided_by}" if self.decided_by != "score" else "")
        )
        return mapping_to_toml(self.mapping, comment=comment)

    def summary(self) -> dict[str, Any]:
        """JSON-compatible diagnostics."""
        return {
            "best": self.best.to_dict(),
            "ranking": [c.to_dict() for c in self.ranking],
            "margin": self.margin,
            "n_evaluated": self.n_evaluated,
            "seconds": self.seconds,
            "transform": self.transform,
            "params": dict(self.params),
            "decided_by": self.decided_by,
            "decision": list(self.decision),
            "close_margin": self.close_margin,
            "n_close": len(self.contenders),
        }


def chain_segments(names: Sequence[str]) -> tuple[int, ...] | None:
    """The arm segment of each teacher joint from its name (0 shoulder, 1 elbow, 2 wrist).

    None when a name says no segment (:data:`CHAIN_SEGMENT_WORDS`) or all joints are on
    one segment: the chain order is then not known, and not used.
    """
    out = []
    for name in names:
        low = str(name).lower()
        seg = next(
            (k for k, words in enumerate(CHAIN_SEGMENT_WORDS) if any(w in low for w in words)), None
        )
        if seg is None:
            return None
        out.append(seg)
    return tuple(out) if len(set(out)) > 1 else None


def chain_breaks(
    permutation: Sequence[int], segments: Sequence[int] | None
) -> tuple[tuple[int, int], ...] | None:
    """Teacher joint pairs whose robot joints are out of the human arm's chain order.

    A pair ``(a, b)`` with ``a`` on an earlier segment than ``b`` (e.g. a shoulder joint
    and the elbow) breaks the order when ``a``'s robot joint comes after ``b``'s along the
    robot's chain (the robot joints' order; a teacher joint paired with several robot
    joints counts at the first). Unpaired teacher joints break nothing. None when
    ``segments`` is None.
    """
    if segments is None:
        return None
    first: dict[int, int] = {}
    for i, p in enumerate(permutation):
        if p >= 0 and p not in first:
            first[p] = i
    out = [
        (a, b) for a in first for b in first if segments[a] < segments[b] and first[a] > first[b]
    ]
    return tuple(sorted(out))


# ------------------------------------------------------------------------ scoring
class _Scorer:
    """Scores many candidate mappings on one subsample of the babbling, batched."""

    def __init__(
        self,
        teacher: Arm,
        q: NDArray[np.float64],
        x: NDArray[np.float64],
        rest: NDArray[np.float64],
        transform: str,
        reach_weight: float,
        up: NDArray[np.float64] | None,
        tilt_weight: float,
    ) -> None:
        self.teacher, self.q, self.rest = teacher, q, rest
        self.up, self.tilt_weight = up, tilt_weight
        self.xc = x - x.mean(axis=0)
        self.transform = transform
        self.reach_weight = reach_weight
        self.n_t = teacher.n_joints
        self.lo = np.asarray(teacher.lower, float)
        self.hi = np.asarray(teacher.upper, float)
        self.pinv_x = np.linalg.pinv(self.xc)  # for the affine variant
        self.n_evaluated = 0

    def teacher_postures(
        self, perms: NDArray[np.int_], signs: NDArray[np.float64], offsets: NDArray[np.float64]
    ) -> NDArray[np.float64]:
        """``f_post^-1`` of the babbled postures for K candidates: ``(K, n, n_teacher)``.

        For a signed pairing the least-squares inverse is the mean, over the robot joints
        paired with a teacher joint, of ``s * (robot - o)``; unpaired teacher joints are
        held at ``rest`` (as :meth:`PostureMapping.inverse` with ``source_rest``).
        """
        k = perms.shape[0]
        n = self.q.shape[0]
        out = np.zeros((k, n, self.n_t))
        count = np.zeros((k, self.n_t))
        vals = signs[:, None, :] * (self.q[None, :, :] - offsets[:, None, :])  # (K, n, n_r)
        for i in range(perms.shape[1]):
            p = perms[:, i]
            ok = p >= 0
            if not ok.any():
                continue
            kk = np.nonzero(ok)[0]
            out[kk, :, p[kk]] += vals[kk, :, i]
            count[kk, p[kk]] += 1
        held = count == 0
        out = out / np.maximum(count, 1)[:, None, :]
        out = np.where(held[:, None, :], self.rest[None, None, :], out)
        return out

    def score(
        self, perms: NDArray[np.int_], signs: NDArray[np.float64], offsets: NDArray[np.float64]
    ) -> tuple[NDArray[np.float64], NDArray[np.float64], NDArray[np.float64]]:
        """``(relative_residual, residual_m, reach)`` of K candidates (tilt in ``last_cos``)."""
        perms = np.atleast_2d(perms)
        signs = np.atleast_2d(np.asarray(signs, float))
        offsets = np.atleast_2d(np.asarray(offsets, float))
        n = self.q.shape[0]
        step = max(1, _CHUNK_POINTS // n)
        rel, res, reach, cos = [], [], [], []
        for a in range(0, perms.shape[0], step):
            b = a + step
            qt = self.teacher_postures(perms[a:b], signs[a:b], offsets[a:b])
            inside = np.all((qt >= self.lo - 1e-9) & (qt <= self.hi + 1e-9), axis=2)
            reach.append(inside.mean(axis=1))
            qt = np.clip(qt, self.lo, self.hi)
            kk = qt.shape[0]
            y = self.teacher.fk(qt.reshape(kk * n, self.n_t)).reshape(kk, n, 3)
            yc = y - y.mean(axis=1, keepdims=True)
            if self.transform == "affine":
                lin = np.swapaxes(self.pinv_x @ yc, -1, -2)  # (K, 3, 3): yc ~ xc @ lin.T
            else:
                lin = similarity_linear(
                    self.xc[None], yc, with_scale=self.transform == "similarity"
                )
            pred = self.xc @ np.swapaxes(lin, -1, -2)
            cos.append(_up_cos(lin, self.up))
            r = np.sqrt(np.mean(np.sum((pred - yc) ** 2, axis=2), axis=1))
            spread = np.sqrt(np.mean(np.sum(yc**2, axis=2), axis=1))
            res.append(r)
            # a teacher that does not move (every posture clipped alike) explains nothing
            rel.append(np.where(spread > 1e-9, r / np.maximum(spread, 1e-300), 1.0))
            self.n_evaluated += kk
        self.last_cos = np.concatenate(cos)
        return np.concatenate(rel), np.concatenate(res), np.concatenate(reach)

    def total(self, rel: NDArray[np.float64], reach: NDArray[np.float64]) -> NDArray[np.float64]:
        """Scores of the candidates of the last :meth:`score` call."""
        return rel + self.reach_weight * (1.0 - reach) + self.tilt_weight * (1.0 - self.last_cos)

    def candidate(
        self, perm: Sequence[int], sign: Sequence[float], offset: Sequence[float]
    ) -> MappingCandidate:
        p = np.asarray(perm, int)[None]
        rel, res, reach = self.score(p, np.asarray(sign, float)[None], np.asarray(offset)[None])
        return MappingCandidate(
            permutation=tuple(int(v) for v in perm),
            signs=tuple(float(v) for v in sign),
            offsets=tuple(float(v) for v in offset),
            relative_residual=float(rel[0]),
            residual_m=float(res[0]),
            reach=float(reach[0]),
            score=float(self.total(rel, reach)[0]),
            tilt_deg=float(np.degrees(np.arccos(np.clip(self.last_cos[0], -1, 1)))),
            teacher_rest=tuple(float(v) for v in self.rest),
        )


def _up_cos(lin: NDArray[np.float64], up: NDArray[np.float64] | None) -> NDArray[np.float64]:
    """Cosine of the angle between ``up`` and its image under ``lin`` (robot -> teacher)."""
    if up is None:
        return np.ones(lin.shape[:-2])
    img = lin @ up
    return (img @ up) / np.maximum(np.linalg.norm(img, axis=-1), 1e-300)


def _as_up(up: ArrayLike | None) -> NDArray[np.float64] | None:
    if up is None:
        return None
    u = as_float_array(up, "up", ndim=1)
    if u.size != 3 or np.linalg.norm(u) == 0:
        raise ConfigError(f"up must be a non-zero 3-vector (or None), got {u.tolist()}")
    return u / np.linalg.norm(u)


def _check_inputs(
    teacher: Arm, robot_q: ArrayLike, robot_x: ArrayLike
) -> tuple[NDArray[np.float64], NDArray[np.float64]]:
    q = as_float_array(robot_q, "robot_q", ndim=2, min_rows=10)
    x = teacher.task_space.check(robot_x, "robot_x", min_rows=10)
    if q.shape[0] != x.shape[0]:
        raise DataError(f"robot_q has {q.shape[0]} rows but robot_x has {x.shape[0]}")
    return q, x


def _teacher_rest(teacher: Arm, teacher_home: ArrayLike | None) -> NDArray[np.float64]:
    if teacher_home is not None:
        h = as_float_array(teacher_home, "teacher_home", ndim=1)
        if h.size != teacher.n_joints:
            raise DataError(
                f"teacher_home needs {teacher.n_joints} values (teacher {teacher.name!r}), "
                f"got {h.size}"
            )
        return h
    home = getattr(teacher, "home", None)
    if home is not None:
        return np.asarray(home, float)
    return (np.asarray(teacher.lower, float) + np.asarray(teacher.upper, float)) / 2


def _subsample(n: int, m: int, rng: np.random.Generator) -> NDArray[np.int_]:
    return np.sort(rng.permutation(n)[: min(n, m)])


def score_mapping(
    teacher: Arm,
    mapping: PostureMapping,
    robot_q: ArrayLike,
    robot_x: ArrayLike,
    *,
    transform: AuxTransform = "similarity",
    reach_weight: float = 0.5,
    up: ArrayLike | None = (0.0, 0.0, 1.0),
    tilt_weight: float = 1.0,
    consistency_weight: float = 4.0,
    n_points: int = 2000,
    n_check: int = 300,
    random_state: Any = 0,
) -> MappingCandidate:
    """Score any posture mapping (also a general matrix) as :func:`auto_mapping` does.

    The score is comparable with :attr:`AutoMappingResult.best`'s when the same weights
    are used (the consistency term included unless ``consistency_weight=0``).
    Returns a :class:`MappingCandidate` whose ``permutation``/``signs``/``offsets`` are
    empty when ``mapping`` is not a signed pairing (only the scores are meaningful then).
    """
    q, x = _check_inputs(teacher, robot_q, robot_x)
    if mapping.n_target != q.shape[1] or mapping.n_source != teacher.n_joints:
        raise DataError(
            f"the posture mapping maps {mapping.n_source} teacher joints to "
            f"{mapping.n_target} robot joints; the teacher has {teacher.n_joints} and "
            f"robot_q has {q.shape[1]} columns"
        )
    idx = _subsample(q.shape[0], n_points, check_random_state(random_state))
    q, x = q[idx], x[idx]
    qt = mapping.inverse(q)
    lo, hi = np.asarray(teacher.lower, float), np.asarray(teacher.upper, float)
    reach = float(np.mean(np.all((qt >= lo - 1e-9) & (qt <= hi + 1e-9), axis=1)))
    y = teacher.fk(np.clip(qt, lo, hi))
    yc, xc = y - y.mean(axis=0), x - x.mean(axis=0)
    if transform == "affine":
        lin = (np.linalg.pinv(xc) @ yc).T
    elif transform in AUX_TRANSFORMS:
        lin = similarity_linear(xc, yc, with_scale=transform == "similarity")
    else:
        raise ConfigError(f"transform must be one of {AUX_TRANSFORMS}, got {transform!r}")
    pred = xc @ lin.T
    cos = float(_up_cos(lin, _as_up(up)))
    res = float(np.sqrt(np.mean(np.sum((pred - yc) ** 2, axis=1))))
    spread = float(np.sqrt(np.mean(np.sum(yc**2, axis=1))))
    rel = res / spread if spread > 1e-9 else 1.0
    pairing = _as_pairing(mapping)
    perm, sg, off = pairing if pairing is not None else ((), (), ())
    cand = MappingCandidate(
        permutation=perm,
        signs=sg,
        offsets=off,
        relative_residual=rel,
        residual_m=res,
        reach=reach,
        score=rel + reach_weight * (1.0 - reach) + tilt_weight * (1.0 - cos),
        tilt_deg=float(np.degrees(np.arccos(np.clip(cos, -1.0, 1.0)))),
    )
    if consistency_weight > 0:
        cand = _with_consistency(
            cand,
            teacher,
            q[:n_check],
            x[:n_check],
            transform,
            consistency_weight,
            reach_weight,
            mapping=mapping,
        )
    return cand


def _as_pairing(
    mapping: PostureMapping,
) -> tuple[tuple[int, ...], tuple[float, ...], tuple[float, ...]] | None:
    """``(permutation, signs, offsets)`` if every row has at most one +-1 entry, else None."""
    a, b = mapping.matrix[:-1, :-1], mapping.matrix[:-1, -1]
    perm, signs = [], []
    for row in a:
        nz = np.nonzero(np.abs(row) > 1e-12)[0]
        if nz.size == 0:
            perm.append(-1)
            signs.append(1.0)
        elif nz.size == 1 and abs(abs(row[nz[0]]) - 1.0) < 1e-12:
            perm.append(int(nz[0]))
            signs.append(float(np.sign(row[nz[0]])))
        else:
            return None
    return tuple(perm), tuple(signs), tuple(float(v) for v in b)


# ------------------------------------------------------------------------ search
def _pairings(n_r: int, n_t: int) -> list[tuple[int, ...]]:
    """All injective pairings robot joint -> teacher joint (-1: none) of maximal size."""
    out = []
    if n_r >= n_t:
        for robots in itertools.permutations(range(n_r), n_t):
            perm = [-1] * n_r
            for j, i in enumerate(robots):
                perm[i] = j
            out.append(tuple(perm))
    else:
        out = [tuple(p) for p in itertools.permutations(range(n_t), n_r)]
    return out


def _anchored_offsets(
    perms: NDArray[np.int_],
    signs: NDArray[np.float64],
    robot_home: NDArray[np.float64],
    teacher_home: NDArray[np.float64],
) -> NDArray[np.float64]:
    """Offsets that map the teacher's home onto the robot's: ``o = h_r - s * h_t[p]``."""
    ht = np.where(perms >= 0, teacher_home[np.maximum(perms, 0)], 0.0)
    return robot_home[None, :] - np.where(perms >= 0, signs * ht, 0.0)


def auto_mapping(
    teacher: Arm,
    robot_q: ArrayLike,
    robot_x: ArrayLike,
    *,
    teacher_home: ArrayLike | None = None,
    robot_home: ArrayLike | None = None,
    transform: AuxTransform = "similarity",
    reach_weight: float = 0.5,
    up: ArrayLike | None = (0.0, 0.0, 1.0),
    tilt_weight: float = 1.0,
    offset_step: float | None = np.pi / 2,
    refine: bool = False,
    max_offset_shift: float = 0.25,
    n_search: int = 300,
    n_final: int = 2000,
    n_keep: int = 12,
    consistency_weight: float = 4.0,
    n_check: int = 300,
    robot_names: Sequence[str] | None = None,
    random_state: Any = 0,
    close_margin: float | None = None,
) -> AutoMappingResult:
    """Find the posture mapping teacher -> robot that makes the babbling look most alike.

    Parameters
    ----------
    teacher : Arm
        The teacher's model (the shipped human arm, a URDF teacher or a BabbledArm).
    robot_q : array_like (N, n_robot_joints)
        Babbled robot postures (radians).
    robot_x : array_like (N, 3)
        Their measured end-effector positions (robot frame, metres).
    teacher_home : array_like (n_teacher_joints,), optional
        The teacher posture that corresponds to the robot's home (default: the
        teacher's ``home``, else the middle of its limits). Unpaired teacher joints are
        held there.
    robot_home : array_like (n_robot_joints,), optional
        The robot's home posture (default: the median of the babbled postures).
    transform : {"similarity", "rigid", "affine"}
        Form of ``T_aux`` in the score (as in the workspace alignment).
    reach_weight : float
        Weight of the share of babbled postures outside the teacher's limits.
    up : array_like (3,) or None
        The up direction, the same in both frames (z: the human model's and the URDF
        convention). Without it the search happily lays the robot on its side (a mapping
        whose ``T_aux`` rotates the workspace by 90 degrees fits the babbling about as well,
        and the skill is then drawn on a table instead of a wall); None allows any
        rotation (e.g. a wall-mounted arm).
    tilt_weight : float
        Weight of ``1 - cos(tilt)`` in the score (tilt: angle between the robot's up
        direction mapped by ``T_aux`` and the teacher's).
    offset_step : float or None
        Offsets are snapped to multiples of this (radians) when that does not worsen the
        score by more than 2% (None: no snapping).
    refine : bool
        Refine the offsets of the best pairings by a local search (Powell) before
        snapping; kept only when it improves the score by more than 5%. Off by default:
        it lowers the workspace residual (Meka: 5.2% -> 3.7%) but not the transfer error
        (Meka rollout 2.1 -> 2.5 mm), and it moves away from the paper's matrices.
    max_offset_shift : float
        Largest change (radians) of an offset from its home-anchored value by refinement
        or snapping (see the module docstring).
    n_search, n_final : int
        Babbled samples used to rank all pairings, and to score the final few.
    n_keep : int
        Pairings carried from the exhaustive ranking to the refinement.
    consistency_weight : float
        Weight of :attr:`MappingCandidate.consistency` in the final ranking (0: skip
        it); the share of failed IK solves is added with ``reach_weight``. Without it
        the workspace residual alone preferred, on a Panda and a UR5, mappings whose
        correspondences mapped the letters 0.1-0.4 m off.
    n_check : int
        Babbled samples solved by the teacher's IK for the consistency term.
    robot_names : sequence of str, optional
        Robot joint names for the report (default ``q0, q1, ...``).
    random_state : None, int or Generator
        Seed of the subsamples.
    close_margin : float, optional
        Candidates scoring within this share of the best are close (default
        :data:`CLOSE_MARGIN`): among them one that keeps the human arm's chain order is
        preferred (:func:`chain_breaks`); ``AutoMappingResult.decided_by`` says what chose.

    Returns
    -------
    AutoMappingResult

    Raises
    ------
    ResourceLimitError
        If the robot and teacher have so many joints that the exhaustive search would
        score more than ``MAX_CANDIDATES`` pairings.
    """
    t0 = time.perf_counter()
    q, x = _check_inputs(teacher, robot_q, robot_x)
    if transform not in AUX_TRANSFORMS:
        raise ConfigError(f"transform must be one of {AUX_TRANSFORMS}, got {transform!r}")
    n_r, n_t = q.shape[1], teacher.n_joints
    rest = _teacher_rest(teacher, teacher_home)
    if robot_home is None:
        h_r = np.median(q, axis=0)
    else:
        h_r = as_float_array(robot_home, "robot_home", ndim=1)
        if h_r.size != n_r:
            raise DataError(f"robot_home needs {n_r} values (robot_q columns), got {h_r.size}")
    names_r = tuple(robot_names) if robot_names is not None else tuple(f"q{i}" for i in range(n_r))
    if len(names_r) != n_r:
        raise DataError(f"robot_names needs {n_r} names, got {len(names_r)}")
    pairings = _pairings(n_r, n_t)
    m = min(n_r, n_t)
    n_cand = len(pairings) * 2**m
    if n_cand > MAX_CANDIDATES:
        raise ResourceLimitError(
            f"auto_mapping: {n_r} robot x {n_t} teacher joints give {n_cand} pairings, more "
            f"than {MAX_CANDIDATES}: give fewer active joints"
        )
    rng = check_random_state(random_state)
    idx_s = _subsample(q.shape[0], n_search, rng)
    up_v = _as_up(up)
    search = _Scorer(teacher, q[idx_s], x[idx_s], rest, transform, reach_weight, up_v, tilt_weight)

    # 1. every pairing x signs, offsets anchored at the homes
    perms, signs = [], []
    for p in pairings:
        paired = [i for i in range(n_r) if p[i] >= 0]
        for sg in itertools.product((1.0, -1.0), repeat=len(paired)):
            s = np.ones(n_r)
            s[paired] = sg
            perms.append(p)
            signs.append(s)
    perm_a = np.asarray(perms, int)
    sign_a = np.asarray(signs, float)
    off_a = _anchored_offsets(perm_a, sign_a, h_r, rest)
    rel, _, reach = search.score(perm_a, sign_a, off_a)
    ranked = np.argsort(search.total(rel, reach), kind="stable")
    order = list(ranked[: max(n_keep, 2)])
    teacher_names = tuple(getattr(teacher, "joint_names", [f"t{j}" for j in range(n_t)]))
    segments = chain_segments(teacher_names)
    if segments is not None:
        # the best chain-ordered pairings too, so that a close one can be preferred
        ordered = {p: not chain_breaks(p, segments) for p in pairings}
        is_ordered = [ordered[tuple(int(v) for v in perm_a[i])] for i in ranked]
        missing = max(0, N_ORDERED_KEPT - sum(is_ordered[: len(order)]))
        extra = [ranked[k] for k in range(len(order), ranked.size) if is_ordered[k]]
        order += extra[:missing]
    top = [(perm_a[i].copy(), sign_a[i].copy(), off_a[i].copy()) for i in order]

    # 2. robot joints left unpaired: try each on every teacher joint (and sign)
    if n_r > n_t:
        top = [_share_unpaired(search, p, s, o, h_r, rest) for p, s, o in top]

    # 3. offsets: local refinement, then snapping to multiples of offset_step
    top = [_tune_offsets(search, p, s, o, offset_step, refine, max_offset_shift) for p, s, o in top]

    # 4. final scores on a larger subsample; one entry per pairing+signs
    idx_f = _subsample(q.shape[0], n_final, rng)
    final = _Scorer(teacher, q[idx_f], x[idx_f], rest, transform, reach_weight, up_v, tilt_weight)
    cands = [final.candidate(p, s, o) for p, s, o in top]
    if consistency_weight > 0:
        idx_c = idx_f[: min(idx_f.size, n_check)]
        cands = [
            _with_consistency(
                c, teacher, q[idx_c], x[idx_c], transform, consistency_weight, reach_weight
            )
            for c in cands
        ]
    ranking: list[MappingCandidate] = []
    for c in sorted(cands, key=lambda c: c.score):
        if all(c.key != r.key for r in ranking):
            ranking.append(replace(c, chain_breaks=chain_breaks(c.permutation, segments)))
    best = ranking[0]
    result = AutoMappingResult(
        best=best,
        ranking=ranking,
        mapping=best.mapping(n_t, name="auto"),
        n_evaluated=search.n_evaluated + final.n_evaluated,
        seconds=time.perf_counter() - t0,
        teacher_names=teacher_names,
        robot_names=names_r,
        transform=transform,
        params={
            "reach_weight": reach_weight,
            "up": None if up_v is None else up_v.tolist(),
            "tilt_weight": tilt_weight,
            "offset_step": offset_step,
            "refine": refine,
            "max_offset_shift": max_offset_shift,
            "consistency_weight": consistency_weight,
            "n_search": int(idx_s.size),
            "n_final": int(idx_f.size),
            "robot_home": h_r.tolist(),
            "teacher_home": rest.tolist(),
        },
        close_margin=CLOSE_MARGIN if close_margin is None else float(close_margin),
        chain_segments=segments,
    )
    return _prefer_chain_order(result)


def _prefer_chain_order(result: AutoMappingResult) -> AutoMappingResult:
    """Choose, among the close candidates, one that keeps the chain order if the
    best-scoring one does not (the decision in words in the result)."""
    best = result.best
    if best.keeps_chain_order is not False:
        return result
    close = result.contenders
    keep = [c for c in close if c.keeps_chain_order]
    if not keep:
        if len(close) > 1:
            result.decision.append(
                f"none of the {len(close)} close mappings keeps the chain order of a human "
                "arm; the best-scoring is kept"
            )
        return result
    pick = keep[0]
    # after the choice the chosen is #1 and the best-scoring #2
    why = [
        "#1 keeps the human arm's chain order (the shoulder joints on robot joints before "
        f"the elbow's) and scores {result.relative_score(pick):.1%} worse than #2, within "
        f"the {result.close_margin:.0%} where the score cannot tell them apart; #2 breaks "
        "it: " + result.describe_breaks(best)
    ]
    return result.chosen(result.ranking.index(pick), "chain order", why)


def _with_consistency(
    cand: MappingCandidate,
    teacher: Arm,
    q: NDArray[np.float64],
    x: NDArray[np.float64],
    transform: str,
    weight: float,
    reach_weight: float,
    mapping: PostureMapping | None = None,
) -> MappingCandidate:
    """``cand`` with its consistency and IK share measured and added to its score."""
    from lpalfd.correspondence.workspace import fit_aux

    if mapping is None:
        mapping = cand.mapping(teacher.n_joints)
    q0 = teacher.clip(mapping.inverse(q))
    y = teacher.fk(q0)
    xs = fit_aux(x, y, transform)(x)  # type: ignore[arg-type]
    res = teacher.ik(xs, q0, tol=1e-4, max_iter=100)
    kept = np.asarray(res.converged, bool)
    share = float(kept.mean())
    if kept.sum() < q.shape[1] + 2:
        cons = 1.0
    else:
        qh, qr = res.q[kept], q[kept]
        a = np.c_[qh, np.ones(qh.shape[0])]
        sol, *_ = np.linalg.lstsq(a, qr, rcond=None)
        resid = float(np.sqrt(np.mean(np.sum((a @ sol - qr) ** 2, axis=1))))
        spread = float(np.sqrt(np.mean(np.sum((qr - qr.mean(axis=0)) ** 2, axis=1))))
        cons = resid / max(spread, 1e-12)
    return replace(
        cand,
        consistency=cons,
        ik_kept=share,
        score=cand.score + weight * cons + reach_weight * (1.0 - share),
    )


def _share_unpaired(
    scorer: _Scorer,
    perm: NDArray[np.int_],
    sign: NDArray[np.float64],
    off: NDArray[np.float64],
    h_r: NDArray[np.float64],
    h_t: NDArray[np.float64],
) -> tuple[NDArray[np.int_], NDArray[np.float64], NDArray[np.float64]]:
    """Give each held robot joint to the teacher joint (and sign) that scores best, if any."""
    perm, sign, off = perm.copy(), sign.copy(), off.copy()
    rel, _, reach = scorer.score(perm[None], sign[None], off[None])
    best = float(scorer.total(rel, reach)[0])
    for i in np.nonzero(perm < 0)[0]:
        trials = [(j, s) for j in range(scorer.n_t) for s in (1.0, -1.0)]
        p_k = np.repeat(perm[None], len(trials), axis=0)
        s_k = np.repeat(sign[None], len(trials), axis=0)
        o_k = np.repeat(off[None], len(trials), axis=0)
        for k, (j, s) in enumerate(trials):
            p_k[k, i], s_k[k, i] = j, s
            o_k[k, i] = h_r[i] - s * h_t[j]
        rel, _, reach = scorer.score(p_k, s_k, o_k)
        tot = scorer.total(rel, reach)
        k = int(np.argmin(tot))
        if tot[k] < best:
            best = float(tot[k])
            perm, sign, off = p_k[k], s_k[k], o_k[k]
    return perm, sign, off


def _tune_offsets(
    scorer: _Scorer,
    perm: NDArray[np.int_],
    sign: NDArray[np.float64],
    off: NDArray[np.float64],
    step: float | None,
    refine: bool,
    max_shift: float,
) -> tuple[NDArray[np.int_], NDArray[np.float64], NDArray[np.float64]]:
    """Refine the offsets locally (kept if > 5% better), then snap them where it is free."""

    def total(o: NDArray[np.float64]) -> NDArray[np.float64]:
        o2 = np.atleast_2d(o)
        rel, _, reach = scorer.score(
            np.repeat(perm[None], o2.shape[0], 0), np.repeat(sign[None], o2.shape[0], 0), o2
        )
        return scorer.total(rel, reach)

    base = float(total(off)[0])
    cur = off.copy()
    if refine:
        from scipy.optimize import minimize

        free = perm >= 0
        if free.any():

            def fun(v: NDArray[np.float64]) -> float:
                o = cur.copy()
                o[free] = v
                return float(total(o)[0])

            res = minimize(
                fun,
                off[free],
                method="Powell",
                bounds=[(v - max_shift, v + max_shift) for v in off[free]],
                options={"maxfev": 60 * int(free.sum()), "xtol": 1e-3, "ftol": 1e-4},
            )
            if res.fun < 0.95 * base:
                cur[free] = res.x
                base = float(res.fun)
    if step:
        # snap one joint at a time (the one that costs least), as long as it is free
        tol = 1.02 * base + 1e-4
        todo = [
            i
            for i in range(perm.size)
            if perm[i] >= 0 and abs(step * np.round(cur[i] / step) - off[i]) <= max_shift
        ]
        while todo:
            trials = []
            for i in todo:
                o = cur.copy()
                o[i] = step * np.round(o[i] / step)
                trials.append(o)
            tot = total(np.asarray(trials))
            k = int(np.argmin(tot))
            if tot[k] > tol:
                break
            cur = trials[k]
            todo.pop(k)
    return perm, sign, cur


# ------------------------------------------------------------------------ diagnosis
@dataclass(frozen=True)
class MappingDiagnosis:
    """Verdict on a (hand-written) posture mapping, from the babbling.

    Attributes
    ----------
    ok : bool
        False when the mapping looks wrong.
    message : str
        One paragraph for the user (what is wrong, what the search found, how to use it).
    score : MappingCandidate
        The given mapping's scores.
    auto : AutoMappingResult or None
        The search's result (None if it was not run).
    """

    ok: bool
    message: str
    score: MappingCandidate
    auto: AutoMappingResult | None

    def to_dict(self) -> dict[str, Any]:
        """JSON-compatible summary."""
        return {
            "ok": self.ok,
            "message": self.message,
            "score": self.score.to_dict(),
            "auto": None if self.auto is None else self.auto.summary(),
        }


def diagnose_mapping(
    teacher: Arm,
    mapping: PostureMapping,
    robot_q: ArrayLike,
    robot_x: ArrayLike,
    *,
    auto: AutoMappingResult | None = None,
    search: bool = True,
    transform: AuxTransform = "similarity",
    max_relative_residual: float = DEFAULT_MAX_RELATIVE_RESIDUAL,
    min_reach: float = 0.8,
    worse_factor: float = 1.5,
    up: ArrayLike | None = (0.0, 0.0, 1.0),
    warn: bool = True,
    **auto_kwargs: Any,
) -> MappingDiagnosis:
    """Say whether a posture mapping suits the babbling, and point to the found one.

    The mapping is flagged when the teacher can take fewer than ``min_reach`` of the
    babbled postures, or when the searched mapping (``auto``, run here unless
    ``search=False``) scores ``worse_factor`` times better (plus 0.02); without a search,
    when its ``T_aux`` residual exceeds ``max_relative_residual`` of the spread.

    ``auto_kwargs`` go to :func:`auto_mapping` (e.g. ``teacher_home``, ``robot_home``).
    A flagged mapping also raises an :class:`~lpalfd.exceptions.LpalfdWarning` (one
    line, pointing to ``[posture_mapping] auto = true``; ``warn=False`` for silence),
    so that ``fit`` says it where the user looks; the message with the TOML to paste is
    in the result.
    """
    given = score_mapping(teacher, mapping, robot_q, robot_x, transform=transform, up=up)
    if auto is None and search:
        auto = auto_mapping(teacher, robot_q, robot_x, transform=transform, up=up, **auto_kwargs)
    problems = []
    # Arms built unlike the human leave a large residual under any mapping (a Panda's
    # best: ~55% of the spread), so with a search the verdict is relative to its best.
    if auto is None and given.relative_residual > max_relative_residual:
        problems.append(
            f"its workspace fit leaves {given.residual_m * 1000:.0f} mm RMS "
            f"({given.relative_residual:.0%} of the babbling's spread, limit "
            f"{max_relative_residual:.0%})"
        )
    if given.reach < min_reach:
        problems.append(f"the teacher can take only {given.reach:.0%} of the babbled postures")
    better = auto is not None and given.score > worse_factor * auto.best.score + 0.02
    if better and auto is not None:
        problems.append(
            f"a mapping found from the babbling scores {auto.best.score:.3f} against its "
            f"{given.score:.3f}"
        )
    head = f"posture mapping {mapping.name or ''}".rstrip()
    if not problems:
        msg = (
            f"{head}: fits the babbling (residual {given.relative_residual:.1%} of the "
            f"spread, teacher reaches {given.reach:.0%})"
        )
        if auto is not None:
            msg += f"; the best found mapping scores {auto.best.score:.3f} (this one {given.score:.3f})"
        return MappingDiagnosis(True, msg, given, auto)
    msg = f"{head} looks wrong: " + "; ".join(problems) + "."
    if warn:
        hint = (
            " Found from the babbling: "
            + auto.best.describe(auto.teacher_names, auto.robot_names)
            + ". Use it with [posture_mapping] auto = true (or paste its TOML, printed by "
            "lpalfd.correspondence.auto_mapping.diagnose_mapping)"
            if auto is not None
            else " Try [posture_mapping] auto = true (the mapping searched from the babbling)"
        )
        warnings.warn(msg + hint, LpalfdWarning, stacklevel=2)
    if auto is not None:
        msg += (
            " Found from the babbling: "
            + auto.best.describe(auto.teacher_names, auto.robot_names)
            + f" (residual {auto.best.relative_residual:.1%}, reach {auto.best.reach:.0%}). "
            "Use it with [posture_mapping] auto = true, or paste:\n" + auto.to_toml()
        )
    else:
        msg += " Run lpalfd.correspondence.auto_mapping.auto_mapping to find a better one."
    return MappingDiagnosis(False, msg, given, auto)


# ------------------------------------------------------------------------ TOML
def _fmt(v: float) -> str:
    r = round(float(v))
    if abs(v - r) < 1e-12:
        return str(int(r))
    return repr(float(v))  # full precision: the pasted mapping is the found one exactly


def mapping_to_toml(mapping: PostureMapping, *, comment: str = "") -> str:
    """A ``[posture_mapping]`` section for robot.toml (keys of :mod:`lpalfd.teach.config`).

    Signed pairings with every robot joint paired are written as ``permutation`` /
    ``signs`` / ``offsets``; anything else as ``matrix``. A mapping with held teacher
    joints also gets ``teacher_rest`` (the values the inverse holds them at).
    """
    lines = ["[posture_mapping]" + (f"  # {comment}" if comment else "")]
    pairing = _as_pairing(mapping)
    if pairing is not None and all(p >= 0 for p in pairing[0]):
        perm, sg, off = pairing
        lines.append("permutation = [" + ", ".join(str(p) for p in perm) + "]")
        lines.append("signs = [" + ", ".join(_fmt(s) for s in sg) + "]")
        lines.append("offsets = [" + ", ".join(_fmt(o) for o in off) + "]")
    else:
        rows = ["  [" + ", ".join(_fmt(v) for v in row) + "]," for row in mapping.matrix]
        lines += ["matrix = [", *rows, "]"]
    if mapping.source_rest is not None:
        lines.append("teacher_rest = [" + ", ".join(_fmt(v) for v in mapping.source_rest) + "]")
    return "\n".join(lines) + "\n"
