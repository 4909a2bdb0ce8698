"""Choosing among close posture mappings by the transfer of the user's demonstrations.

:func:`lpalfd.correspondence.auto_mapping.auto_mapping` ranks the posture mappings by a
score computed from the babbling alone; candidates within
:data:`~lpalfd.correspondence.auto_mapping.CLOSE_MARGIN` of the best score are not told
apart by it (the score moves by a few per cent with the babbled samples it is computed
on). What matters to the user is the skill: :func:`choose_mapping` runs each close
candidate through the chain on the user's demonstrations (workspace alignment and
placement, correspondences, LPA, the transfer and its refinement, the learned forward
model's error estimate: the steps of :func:`~lpalfd.transfer.model.fit_transfer_model`
and :func:`~lpalfd.transfer.skill.make_skill`, without the held-out fit and the DMP) and
keeps the candidate

1. with the lowest estimated transfer error, unless the errors tie (within
   :data:`ERROR_TIE_M` or the estimates' own uncertainty); among ties
2. one that keeps the human arm's chain order (shoulder joints before the elbow, as the
   search prefers too); then
3. the one whose transferred joints stay closest to the posture-mapped demonstration
   (mean ``|q - f_post(q_h)|``, the posture similarity the method is for), when that is
   more than :data:`POSTURE_TIE_RAD` closer than the search's choice.

It lives here, not in ``correspondence/``, because it needs the chain (a layer above).
Deviation from the paper (which sets the posture mapping by hand, Fig. 7): README "Where
we deviate", 7.
"""

from __future__ import annotations

import warnings
from collections.abc import Sequence
from dataclasses import dataclass, field
from typing import Any

import numpy as np
from numpy.typing import ArrayLike, NDArray

from lpalfd.correspondence.auto_mapping import AutoMappingResult
from lpalfd.correspondence.posture import PostureMapping
from lpalfd.exceptions import LpalfdError
from lpalfd.io.tables import Demo
from lpalfd.kinematics.learned import BabbledArm, learn_forward_model
from lpalfd.transfer.chain import align_and_correspond, make_mapping, map_trajectories

__all__ = [
    "ERROR_TIE_M",
    "MAX_CONTENDERS",
    "POSTURE_TIE_RAD",
    "MappingTrial",
    "choose_mapping",
    "evaluate_mapping",
]

FloatArray = NDArray[np.float64]

#: At most this many close candidates are run through the chain (each costs one
#: alignment, one correspondence generation, one LPA fit and the refinement: about 2 s at
#: N = 5,000 on a shared 2-core machine, bench/bench_mapping_choice.py).
MAX_CONTENDERS = 3
#: Estimated transfer errors closer than this (m), or than the two estimates'
#: uncertainties added, tie. 0.1 mm: the repeatability of a Franka Panda (its datasheet,
#: ISO 9283) and of most arms of its class; a difference below it is not seen on the robot.
ERROR_TIE_M = 1e-4
#: Among candidates whose errors tie, one whose joints are this much (rad, mean over
#: samples and joints) closer to the posture-mapped demonstration replaces the search's
#: choice; smaller differences keep it (0.01 rad: half a degree per joint).
POSTURE_TIE_RAD = 0.01


@dataclass(frozen=True)
class MappingTrial:
    """One candidate mapping run through the chain on the demonstrations.

    Attributes
    ----------
    error_m : float
        Estimated transfer error (m): the mean over the demonstrations of the estimated
        mean distance between where the robot goes and the target path (refined when the
        settings refine, as ``make_skill``); inf when the chain fails with this mapping.
    uncertainty_m : float
        The estimates' own uncertainty (mean of :attr:`ErrorEstimate.uncertainty_m`).
    lpa_error_m : float
        The same before the refinement (the LPA's transfer alone).
    posture_rad : float
        Mean ``|q - f_post(q_h)|`` of the transferred joints (rad).
    n_correspondences : int
    failed : str
        Why the chain failed ('' when it did not).
    joints, targets : list of ndarray
        Per demonstration, the transferred robot joints and the target path (robot
        frame): what a benchmark checks against the robot's true kinematics.
    """

    error_m: float
    uncertainty_m: float
    lpa_error_m: float
    posture_rad: float
    n_correspondences: int = 0
    failed: str = ""
    joints: list[FloatArray] = field(default_factory=list, repr=False)
    targets: list[FloatArray] = field(default_factory=list, repr=False)

    def to_dict(self) -> dict[str, Any]:
        """JSON-compatible summary (without the trajectories; None where the chain failed)."""

        def num(v: float) -> float | None:
            return float(v) if np.isfinite(v) else None

        return {
            "estimated_error_m": num(self.error_m),
            "uncertainty_m": num(self.uncertainty_m),
            "lpa_estimated_error_m": num(self.lpa_error_m),
            "posture_distance_rad": num(self.posture_rad),
            "n_correspondences": self.n_correspondences,
            "failed": self.failed,
        }


def _failed(why: str) -> MappingTrial:
    return MappingTrial(np.inf, np.inf, np.inf, np.inf, failed=why)


def evaluate_mapping(
    teacher: Any,
    babble_q: ArrayLike,
    babble_x: ArrayLike,
    mapping: PostureMapping,
    demos: Sequence[Demo],
    *,
    settings: Any = None,
    forward: BabbledArm | None = None,
    teacher_home: ArrayLike | None = None,
    robot_home: ArrayLike | None = None,
    teacher_paths: Sequence[FloatArray] | None = None,
) -> MappingTrial:
    """Run one posture mapping through the chain on ``demos`` and estimate the transfer error.

    The steps and settings of ``fit_transfer_model`` + ``make_skill`` (``settings``: a
    :class:`~lpalfd.transfer.model.TransferSettings`, default ones if None), with the LPA
    fitted once on all correspondences (no held-out fit) and no DMP. ``forward`` is the
    robot's forward model learned from the babbling (learned here if None; it does not
    depend on the mapping, so :func:`choose_mapping` learns it once). Warnings of the
    chain are silenced (the fit repeats them for the mapping it keeps); a chain that
    fails (too few correspondences, a demonstration the teacher cannot reach) gives a
    trial with ``error_m = inf`` and the reason. ``teacher_paths``: the teacher's joint
    trajectory of each demonstration when already traced from the same home (they do not
    depend on the mapping then).
    """
    from lpalfd.transfer.estimate import estimate_error, posture_distance
    from lpalfd.transfer.model import TransferSettings, demo_points, teacher_trajectory
    from lpalfd.transfer.refine import DEFAULT_REACH_TOL, refine_trajectory

    st = settings if settings is not None else TransferSettings()
    q = np.asarray(babble_q, float)
    x = np.asarray(babble_x, float)
    if forward is None:
        forward = learn_forward_model(q, x, random_state=st.seed)
    n_r = q.shape[1]
    if teacher_home is None and robot_home is not None:  # as fit_transfer_model
        teacher_home = teacher.clip(mapping.inverse(np.asarray(robot_home, float)))[0]
    h_home = np.asarray(teacher.home if teacher_home is None else teacher_home, float)
    lower, upper = q.min(axis=0), q.max(axis=0)
    try:
        with warnings.catch_warnings():
            warnings.simplefilter("ignore")
            pts = [demo_points(d, teacher) for d in demos]
            alignment, corr = align_and_correspond(
                teacher, q, x, mapping, np.vstack(pts), alignment_mode=st.alignment_mode,
                aux_transform=st.aux_transform, aux_scale=st.aux_scale, ik_tol=st.ik_tol,
                size=st.size, centre=st.centre, outside_tol=st.outside_tolerance,
                reach=lambda p: forward.reachable(p, tol=DEFAULT_REACH_TOL),
                reach_miss=lambda p: forward.reach_miss(p, tol=DEFAULT_REACH_TOL),
                rotation=st.rotation, recording=forward.recording,
            )  # fmt: skip
            need = max(2 * int(st.lpa["n_min"]), 20)
            if corr.n_samples < need:
                return _failed(
                    f"only {corr.n_samples} babbled samples reached by the teacher (need {need})"
                )
            lpa = make_mapping("lpa", random_state=st.seed, n_joints=teacher.n_joints, **st.lpa)
            lpa.fit(corr.source, corr.target)
            to_robot = alignment.teacher_to_robot_
            errs, uncs, lpa_errs, posts, joints, targets = [], [], [], [], [], []
            for i, (demo, p) in enumerate(zip(demos, pts, strict=True)):
                q_h = (
                    teacher_trajectory(demo, teacher, h_home)
                    if teacher_paths is None
                    else np.asarray(teacher_paths[i], float)
                )
                (q_r,), _, _ = map_trajectories(
                    lpa, [np.hstack([q_h, teacher.fk(q_h)])], n_r, lower=lower, upper=upper
                )
                target = to_robot(p)
                if st.refine:
                    res = refine_trajectory(forward, q_r, target, lower=lower, upper=upper)
                    est, before, q_r = res.after, res.before, res.q
                else:
                    est = before = estimate_error(forward, q_r, target)
                errs.append(est.mean_m)
                uncs.append(est.uncertainty_m)
                lpa_errs.append(before.mean_m)
                posts.append(posture_distance(q_r, mapping.forward(q_h))["mean_rad"])
                joints.append(q_r)
                targets.append(target)
    except (LpalfdError, ValueError, np.linalg.LinAlgError) as exc:
        return _failed(f"{type(exc).__name__}: {exc}")
    return MappingTrial(
        error_m=float(np.mean(errs)),
        uncertainty_m=float(np.mean(uncs)),
        lpa_error_m=float(np.mean(lpa_errs)),
        posture_rad=float(np.mean(posts)),
        n_correspondences=int(corr.n_samples),
        joints=joints,
        targets=targets,
    )


def _mm(v: float) -> str:
    return "fails" if not np.isfinite(v) else f"{v * 1000:.2f} mm"


def choose_mapping(
    found: AutoMappingResult,
    teacher: Any,
    babble_q: ArrayLike,
    babble_x: ArrayLike,
    demos: Sequence[Demo],
    *,
    settings: Any = None,
    forward: BabbledArm | None = None,
    teacher_home: ArrayLike | None = None,
    robot_home: ArrayLike | None = None,
    max_contenders: int = MAX_CONTENDERS,
) -> tuple[AutoMappingResult, list[MappingTrial]]:
    """Decide among the close candidates of ``found`` by the transfer of ``demos``.

    The candidates within ``found.close_margin`` of the best score (at most
    ``max_contenders``, in the search's order) are each run through the chain
    (:func:`evaluate_mapping`) and the choice is made as the module docstring says. With
    one close candidate nothing is run.

    Returns
    -------
    result : AutoMappingResult
        ``found`` with the chosen mapping first, ``decided_by`` and ``decision`` (plain
        words: the errors, the posture distances, why) set.
    trials : list of MappingTrial
        One per evaluated candidate, in the order of ``found.ranking`` (empty if nothing
        was run).
    """
    contenders = found.contenders[: max(1, int(max_contenders))]
    if len(contenders) < 2 or not demos:
        return found, []
    st = settings
    if forward is None:
        from lpalfd.transfer.model import TransferSettings

        seed = (st or TransferSettings()).seed
        q = np.asarray(babble_q, float)
        forward = learn_forward_model(q, np.asarray(babble_x, float), random_state=seed)
    n_t = len(found.teacher_names)
    paths = None
    if teacher_home is not None or robot_home is None:
        # the same teacher home for every candidate: its trajectories are traced once
        from lpalfd.transfer.model import teacher_trajectory

        h = np.asarray(teacher.home if teacher_home is None else teacher_home, float)
        try:
            with warnings.catch_warnings():
                warnings.simplefilter("ignore")
                paths = [teacher_trajectory(d, teacher, h) for d in demos]
        except (LpalfdError, ValueError):
            paths = None  # each trial then fails with the reason
    trials = [
        evaluate_mapping(
            teacher,
            babble_q,
            babble_x,
            c.mapping(n_t),
            demos,
            settings=st,
            forward=forward,
            teacher_home=teacher_home,
            robot_home=robot_home,
            teacher_paths=paths,
        )
        for c in contenders
    ]
    idx = [found.ranking.index(c) for c in contenders]
    pick, decided, case = _decide(found, contenders, trials)
    k = idx[pick]
    # the decision in the numbering of the result (the chosen becomes #1)
    new_pos = {i: (0 if i == k else i + 1 if i < k else i) for i in range(len(found.ranking))}
    num = [f"#{new_pos[i] + 1}" for i in idx]
    order = sorted(range(len(contenders)), key=lambda j: new_pos[idx[j]])
    chain = {True: ", keeps the chain order", False: ", breaks the chain order", None: ""}
    lines = [
        "the close mappings run through the chain on the demonstrations (alignment, "
        "correspondences, LPA, "
        + ("refinement, " if (st is None or st.refine) else "")
        + "error estimated by the forward model learned from the babbling):"
    ]
    for j in order:
        t = trials[j]
        body = (
            f" ({t.failed})"
            if t.failed
            else f" (+- {t.uncertainty_m * 1000:.2f}; LPA alone {_mm(t.lpa_error_m)}), "
            f"posture distance {t.posture_rad:.3f} rad"
        )
        lines.append(
            f"  {num[j]}: estimated transfer error {_mm(t.error_m)}{body}"
            + chain[contenders[j].keeps_chain_order]
        )
    lines.append(_explain(case, pick, trials, num, found.decided_by))
    kept = [j for j in range(len(contenders)) if contenders[j].keeps_chain_order]
    if contenders[pick].keeps_chain_order is False and kept:
        # the user sees what the lower error costs in human-likeness, and the alternative
        alt = min(kept, key=lambda j: trials[j].error_m)
        lines.append(
            f"{num[pick]} breaks the human arm's chain order "
            f"({found.describe_breaks(contenders[pick])}); {num[alt]} keeps it at "
            f"{_mm(trials[alt].error_m)} estimated: write its pairing (listed above) in "
            "[posture_mapping] if you prefer the human-like order"
        )
    return found.chosen(k, decided, lines), trials


def _decide(
    found: AutoMappingResult, cands: Sequence[Any], trials: Sequence[MappingTrial]
) -> tuple[int, str, dict[str, Any]]:
    """Index (into ``cands``; 0 is the search's choice) of the choice, what decided it,
    and the case for :func:`_explain`."""
    ok = [j for j, t in enumerate(trials) if not t.failed]
    if not ok:
        return 0, found.decided_by, {"case": "all fail"}
    low = min(ok, key=lambda j: trials[j].error_m)

    def ties(j: int) -> bool:
        t, tl = trials[j], trials[low]
        return t.error_m - tl.error_m <= max(ERROR_TIE_M, t.uncertainty_m + tl.uncertainty_m)

    tied = [j for j in ok if ties(j)]
    others = [j for j in ok if j not in tied]
    if 0 not in tied or len(tied) == 1:
        # the error overrules (or confirms) the search; among equal errors the chain
        # order, then the lower error
        keep = [j for j in tied if cands[j].keeps_chain_order]
        pick = min(keep or tied, key=lambda j: trials[j].error_m)
        return pick, "estimated transfer error", {"case": "error", "tied": tied, "others": others}
    # the search's choice is among the lowest errors: the posture distance may still
    # prefer another (of the same chain-order status when the search's keeps the order)
    same = [j for j in tied if cands[j].keeps_chain_order or not cands[0].keeps_chain_order]
    closest = min(same, key=lambda j: trials[j].posture_rad)
    if trials[0].posture_rad - trials[closest].posture_rad > POSTURE_TIE_RAD:
        return closest, "posture distance", {"case": "posture", "tied": tied}
    return 0, found.decided_by, {"case": "kept", "tied": tied}


def _explain(
    case: dict[str, Any], pick: int, trials: Sequence[MappingTrial], num: Sequence[str], kept: str
) -> str:
    """The decision in words (``num``: each candidate's number in the result)."""
    tie = f"{ERROR_TIE_M * 1000:.1f} mm or the estimates' uncertainty"
    names = ", ".join(num[j] for j in case.get("tied", []))
    if case["case"] == "all fail":
        return "the chain fails with every close mapping: the search's choice is kept"
    if case["case"] == "error":
        worse = [j for j in case["others"] if np.isfinite(trials[j].error_m)]
        gap = (
            f"{(min(trials[j].error_m for j in worse) - trials[pick].error_m) * 1000:.2f} mm "
            "below the next"
            if worse
            else "the others fail"
        )
        tied = f" (tied with {names} within {tie})" if len(case["tied"]) > 1 else ""
        confirms = " (the search's choice)" if pick == 0 else ""
        return (
            f"{num[pick]}{confirms} has the lowest estimated transfer error{tied}, {gap}, "
            f"more than {tie}"
        )
    if case["case"] == "posture":
        return (
            f"the estimated errors of {names} tie (within {tie}); {num[pick]} stays closest "
            f"to the posture-mapped demonstration (posture distance {trials[pick].posture_rad:.3f} "
            f"rad against {trials[0].posture_rad:.3f} for the search's choice)"
        )
    return (
        f"the estimated errors of {names} tie (within {tie}) and their posture distances "
        f"differ by less than {POSTURE_TIE_RAD:g} rad: the search's choice ({kept}) is kept"
    )
