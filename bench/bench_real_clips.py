"""Issue 23 measured: real motion-capture clips of people taught to simulated public arms.

For each clip x arm (Panda, UR5, xArm7 from ``bench/public_arms.py``), in a fresh
directory, the user's workflow on the public API:

1. the clip read as a user reads it: :func:`lpalfd.data.mocap.read_bvh` /
   :func:`~lpalfd.data.mocap.read_c3d` / :func:`lpalfd.data.skeleton.read_skeleton`
   with ``arm=`` the moving arm (and ``joints=`` / ``keypoints=`` where the file's names
   are not the defaults). A keypoint CSV the reader refuses as it is (a ``time`` column,
   ``<name>_pos.x`` or ``<name>[0]`` columns) is rewritten the way a user would (renamed
   header, same numbers) and the row says so (``conv``). The WHOLE clip, never a crop;
   ``pclip`` counts the human-model joint samples the projection clipped to the model's
   limits;
2. babbling of N samples simulated from the URDF by
   :func:`lpalfd.teach.workflow.simulate_babbling` around the robot home ``f_post`` of
   the human home (``--home clip``: the clip's median posture, i.e. the user babbles
   around the posture the demonstration works in, docs/teach-your-robot.md; ``--home
   fixed``: ``public_arms.HUMAN_HOME``), written to ``babble.csv``;
3. a ``robot.toml`` with the hand mapping of ``public_arms.py``, then
   :func:`~lpalfd.teach.workflow.fit_model` -> :func:`~lpalfd.teach.workflow.transfer`
   (refined, the default) -> :func:`~lpalfd.teach.workflow.rollout`;
4. checked by the oracle, pinocchio FK on the URDF (``ArmSpec.pin_fk``):

   * ``map``: mean |FK(transferred joints) - target_path| (mm), the target being the
     demonstration located by ``T_R^H``; ``roll`` / ``rmax``: mean / max of FK(rollout)
     against the target resampled over normalised time;
   * ``shape``: mean residual (mm, teacher frame) of the best similarity fit of the
     rolled-out oracle path onto the demonstration (``bench_user_chain._shape_mm``);
   * ``est`` / ``e/t``: the chain's printed estimate of the transfer (``estimated_error_m``)
     and its ratio to ``map``; ``!`` when it misses the truth by more than 30 % and 1 mm;
   * ``ws%`` / ``ws``: share of the demonstration's samples outside the babbled workspace
     (the chain's own coverage warning, :func:`lpalfd.transfer.chain.check_coverage`) and
     how far (mm, teacher frame) it leaves it (``outside_workspace_m``); ``out%``: share
     of the transferred joint samples outside the babbled region (the estimate's
     ``fraction_outside_babbled_region``; 0 when the LPA's output was clipped back into
     the babbled ranges, see ``lclip``);
     ``unr%``: share of samples whose estimated error stays above 1 mm (not reached by
     the refinement, as ``refine_trajectory`` reports them); ``bad%``: share whose TRUE
     error is above 2 mm; ``lclip``: LPA samples clipped to the babbled joint ranges;
   * ``N`` babbled samples fitted (with ``--plan M``: a second row per clip x arm after a
     planned round of M postures, ``lpalfd plan-babbling``'s API, fitted with the first
     round), ``size`` the skill's size relative to the arms' (``T_aux``'s), ``in%`` the
     share of the demonstration inside the babbled region at full size;
   * issue 23's "Done means" per row: ``map <= 1``, ``roll <= 2``, ``rmax <= 10``,
     ``shape <= 2`` mm, estimate within 30 % (or 1 mm); ``ok`` when all hold.

``--joints all``: every joint of the arm's chain (Panda 7, UR5 6, xArm7 7) is babbled,
fitted, planned and checked (:class:`FullRobot`: the spec's hand mapping on its 4 joints,
the others held by the mapping at the spec's ``fixed_positions``, so the home posture is
the 4-joint rows'; the babbled and planned positions and the oracle by pinocchio FK of
the whole chain). ``--joints spec`` (default) is the 4-joint rows, unchanged. Note that
the last joint of each chain (Panda joint 7, xArm7 joint 7, UR5 wrist 3), and the UR5's
wrist 2 as well, turn about axes through the tool point (``tip_link``'s origin): they do
not move it, so for a position task the extra joints that matter are 2 on the Panda and
the xArm7 and none on the UR5.

Clips: ``--clips DIR`` (default ``/work/realclips``; ``SOURCES.md`` there and in
``bench/data/real/SOURCES.md`` give repository, path, commit and licence of each file)
and ``--realdata DIR`` (default ``/work/shared/realdata``, the Bandai Namco take, never
copied). ``--json OUT`` writes the rows; ``--compare A.json B.json ...`` prints one table
of several runs (before / after), clip x arm per line.

Usage::

    python bench/bench_real_clips.py                       # 6 clips x 3 arms, N = 5000
    python bench/bench_real_clips.py --quick               # 2 clips x 1 arm
    python bench/bench_real_clips.py --arms panda --clips-only tennis_c3d cmu_05_06
    python bench/bench_real_clips.py --json before.json
    python bench/bench_real_clips.py --plan 5000 --json after.json   # + a planned round
    python bench/bench_real_clips.py --compare before.json after.json
    python bench/bench_real_clips.py --joints all --plan 5000 --arms panda --clips-only bandai_bvh
"""

from __future__ import annotations

import argparse
import json
import os
import re
import shutil
import sys
import tempfile
import time
import warnings
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

sys.path.insert(0, os.path.dirname(os.path.abspath(__file__)))

from bench_user_chain import Robot, _est_ok, _resample, _shape_mm, _toml
from lpalfd.exceptions import DataError
from lpalfd.io.tables import write_csv
from lpalfd.teach import workflow as tw
from lpalfd.transfer.skill import rollout_estimate
from public_arms import ARMS, HUMAN_HOME

DEFAULT_CLIPS = "/work/realclips"
DEFAULT_REALDATA = "/work/shared/realdata"
#: CMU ASF length unit: 1/0.45 inch (the Hahne BVH conversions keep it)
CMU_UNIT_M = 0.0254 / 0.45
#: a sample counts as not reached when its estimated error stays above this (m): the
#: refinement's own reach tolerance (lpalfd.transfer.refine.DEFAULT_REACH_TOL)
try:
    from lpalfd.transfer.refine import DEFAULT_REACH_TOL as REACH_TOL
except ImportError:  # the chain moved it: the value it had when this benchmark was written
    REACH_TOL = 1e-3
TRUE_BAD_M = 2e-3


@dataclass(frozen=True)
class Clip:
    """One real recording and how a user reads it."""

    key: str
    source: str  # who recorded it (the table's "src")
    what: str
    file: str
    where: str  # "clips" (--clips) or "realdata" (--realdata)
    kind: str  # "bvh", "c3d", "csv"
    arm: str
    options: dict[str, Any] = field(default_factory=dict)


_BANDAI_R = {
    "shoulder": "UpperArm_R",
    "elbow": "LowerArm_R",
    "wrist": "Hand_R",
    "other_shoulder": "UpperArm_L",
    "left_hip": "UpperLeg_L",
    "right_hip": "UpperLeg_R",
}

CLIPS: dict[str, Clip] = {
    c.key: c
    for c in (
        Clip("bandai_bvh", "Bandai", "bye (wave)", "dataset-1_bye_normal_001.bvh", "realdata",
             "bvh", "right", {"joints": _BANDAI_R, "units": "cm"}),
        Clip("bandai_csv", "Bandai", "bye, keypoints", "dataset-1_bye_normal_001_pos.csv",
             "realdata", "csv", "right", {"keypoints": _BANDAI_R, "units": "cm"}),
        Clip("cmu_02_01", "CMU", "walk", "cmu_02_01.bvh", "clips", "bvh", "left",
             {"units": CMU_UNIT_M}),
        Clip("cmu_05_06", "CMU", "dance", "cmu_05_06.bvh", "clips", "bvh", "left",
             {"units": CMU_UNIT_M}),
        Clip("tennis_c3d", "KTK", "tennis serve", "ktk_tennis_serve.c3d", "clips", "c3d",
             "right", {}),
        Clip("tennis_csv", "KTK", "serve, toss arm, CSV", "ktk_tennis_serve.csv", "clips", "csv",
             "left", {"keypoints": {"wrist": ["LWRA", "LWRB"], "left_hip": ["LASI", "LPSI"],
                                    "right_hip": ["RASI", "RPSI"]}, "units": "m"}),
    )
}  # fmt: skip
QUICK = (("bandai_bvh", "tennis_c3d"), ("panda",))
ARM_NAMES = ("panda", "ur5", "xarm7")


# ------------------------------------------------------------------------ reading
def _user_csv(src: Path, dst: Path) -> Path:
    """The rewrite a user makes when the reader refuses a keypoint CSV's header.

    ``time`` -> ``t``; ``<name>_pos.x`` / ``<name>[0]`` -> ``<name>_x`` (``[3]``, a
    homogeneous 1, dropped). The numbers are copied as they are.
    """
    lines = src.read_text(encoding="utf-8-sig").splitlines()
    head = [c.strip() for c in lines[0].split(",")]
    new, keep = [], []
    for i, c in enumerate(head):
        pos = re.fullmatch(r"(.+)_pos\.([xyz])", c)
        idx = re.fullmatch(r"(.+)\[([0-3])\]", c)
        if c.lower() == "time":
            new.append("t")
        elif pos:
            new.append(f"{pos.group(1)}_{pos.group(2)}")
        elif idx and idx.group(2) == "3":
            continue  # the homogeneous coordinate (always 1)
        elif idx:
            new.append(f"{idx.group(1)}_{'xyz'[int(idx.group(2))]}")
        else:
            new.append(c)
        keep.append(i)
    out = [",".join(new)]
    for line in lines[1:]:
        cells = line.split(",")
        out.append(",".join(cells[i] for i in keep))
    dst.write_text("\n".join(out) + "\n", encoding="utf-8")
    return dst


def read_clip(clip: Clip, path: Path, work: Path) -> tuple[Any, bool, list[str]]:
    """The projection of the clip (``SkeletonProjection``), whether the file had to be
    rewritten, and the warnings the reader gave."""
    from lpalfd.data.mocap import read_bvh, read_c3d
    from lpalfd.data.skeleton import read_skeleton

    opts = dict(clip.options)
    converted = False
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always")
        if clip.kind == "bvh":
            proj = read_bvh(path, arm=clip.arm, **opts)
        elif clip.kind == "c3d":
            proj = read_c3d(path, arm=clip.arm, **opts)
        else:
            try:
                proj = read_skeleton(path, arm=clip.arm, **opts)
            except DataError:
                converted = True
                proj = read_skeleton(_user_csv(path, work / path.name), arm=clip.arm, **opts)
    return proj, converted, [str(w.message) for w in caught]


# ------------------------------------------------------------------------ all joints
class FullRobot:
    """``--joints all``: every joint of the arm's chain (Panda 7, UR5 6, xArm7 7) babbled.

    The same tool point and base as the spec's 4-joint arm; the mapping is the spec's
    hand mapping on its 4 joints and holds the others at their ``fixed_positions`` (0
    unless given), so the robot home ``f_post(h_home)`` is today's posture: the extra
    joints are free in the babbling and in the transfer, the posture similarity keeps
    them near home. The oracle is pinocchio FK of the whole chain.
    """

    def __init__(self, name: str) -> None:
        from lpalfd.correspondence.posture import PostureMapping
        from lpalfd.kinematics.registry import load_arm

        spec = ARMS[name]
        self.name = name
        self.arm = load_arm(spec.path, base_link=spec.base_link, tip_link=spec.tip_link,
                            name=name)  # fmt: skip
        self.joints = list(self.arm.joint_names)
        n = len(self.joints)
        perm, signs = [-1] * n, [0.0] * n
        offs = [float(spec.fixed_positions.get(j, 0.0)) for j in self.joints]
        for i, j in enumerate(spec.active_joints):
            c = self.joints.index(j)
            perm[c], signs[c], offs[c] = spec.permutation[i], spec.signs[i], spec.offsets[i]
        self.mapping = PostureMapping.from_permutation(perm, signs, offs, n_source=4,
                                                       name=f"human->{name} (all joints)")  # fmt: skip
        self.fixed: dict[str, float] = {}
        self._pin = None
        self.spec = spec

    def oracle(self, q: np.ndarray) -> np.ndarray:
        """Tool point (N, 3) in the base frame by pinocchio FK of the whole chain."""
        import pinocchio as pin

        if self._pin is None:
            model = pin.buildModelFromUrdf(self.spec.path)
            ids = [model.getJointId(j) for j in self.joints]
            self._pin = (model, model.createData(), model.getFrameId(self.spec.base_link),
                         model.getFrameId(self.spec.tip_link), ids)  # fmt: skip
        model, data, base, tip, ids = self._pin
        q = np.atleast_2d(np.asarray(q, float))
        out = np.empty((q.shape[0], 3))
        cfg = pin.neutral(model)
        for i, qi in enumerate(q):
            for c, jid in enumerate(ids):
                j = model.joints[jid]
                if j.nq == 1:
                    cfg[j.idx_q] = qi[c]
                else:  # continuous joint: (cos, sin)
                    cfg[j.idx_q], cfg[j.idx_q + 1] = np.cos(qi[c]), np.sin(qi[c])
            pin.framesForwardKinematics(model, data, cfg)
            b, t = data.oMf[base], data.oMf[tip]
            out[i] = b.rotation.T @ (t.translation - b.translation)
        return out


def make_robot(arm: str, joints: str) -> Any:
    """The spec's 4-joint arm (``Robot``) or the whole chain (:class:`FullRobot`)."""
    return FullRobot(arm) if joints == "all" else Robot(arm)


# ------------------------------------------------------------------------ one row
def _position_limits(robot: Robot) -> str:
    """``[robot] position_limits`` from the URDF's limits (a user's datasheet)."""
    table = ", ".join(f'"{j}" = [{float(lo)!r}, {float(hi)!r}]' for j, lo, hi in
                      zip(robot.joints, robot.arm.lower, robot.arm.upper, strict=True))  # fmt: skip
    return f"position_limits = {{ {table} }}\n"


def _with_limits(toml: str, robot: Robot) -> str:
    return toml.replace("[robot]\n", "[robot]\n" + _position_limits(robot), 1)


def _chain(
    robot: Robot, demo: Any, cfg: Any, q: np.ndarray, x: np.ndarray, row: dict[str, Any]
) -> Any:
    """fit -> transfer -> rollout on babbling (q, x), scored by the oracle into ``row``;
    returns the model."""  # fmt: skip
    t0 = time.perf_counter()
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always")
        model = tw.fit_model(q, x, cfg, [demo], progress=False)
        row["t_fit_s"] = time.perf_counter() - t0
        t1 = time.perf_counter()
        skill = tw.transfer(model, [demo], progress=False)
        row["t_transfer_s"] = time.perf_counter() - t1
        _, qr = tw.rollout(skill)
    row["chain_warnings"] = [str(w.message) for w in caught]
    # the chain's own coverage report (check_coverage's warning): samples of the
    # demonstration farther from the babbled workspace than its limit
    far = [re.search(rf"'{re.escape(demo.name)}': (\d+) of (\d+) samples", m)
           for m in row["chain_warnings"]]  # fmt: skip
    far = [m for m in far if m]
    row["ws_out_frac"] = int(far[-1].group(1)) / int(far[-1].group(2)) if far else 0.0
    # 4. the oracle
    d = skill.demonstrations[0]
    target = d.target_path
    true = np.linalg.norm(robot.oracle(d.joints) - target, axis=1)
    x_roll = robot.oracle(qr)
    true_r = np.linalg.norm(x_roll - _resample(target, qr.shape[0]), axis=1)
    est_resid = np.linalg.norm(d.robot_path - target, axis=1)
    e = d.extra
    roll_est = rollout_estimate(skill, model, qr)
    size = (model.summary.get("alignment") or {}).get("size") or {}
    row.update(
        n_babbled=int(q.shape[0]),
        size_factor=float(size.get("factor", np.nan)),
        # the placement "fit" chose (its reach shares, and a move: sizing.choose_placement)
        placement={
            k: size.get(k)
            for k in ("inside_before", "inside_after", "reach_before", "reach_after", "moved")
        },
        inside_full=float(size.get("inside_before", np.nan)),
        map_mm=1000 * float(true.mean()),
        map_max_mm=1000 * float(true.max()),
        est_mm=1000 * float(e.get("estimated_error_m", np.nan)),
        est_max_mm=1000 * float(e.get("estimated_error_max_m", np.nan)),
        reliable=bool(e.get("estimate_reliable", True)),
        roll_mm=1000 * float(true_r.mean()),
        roll_max_mm=1000 * float(true_r.max()),
        roll_est_mm=1000 * float(roll_est.mean_m) if roll_est is not None else np.nan,
        shape_mm=_shape_mm(x_roll, _resample(d.demo_path, qr.shape[0])),
        out_frac=float(e.get("fraction_outside_babbled_region", np.nan)),
        ws_mm=1000 * float(d.outside_workspace_m),
        unreached_frac=float(np.mean(est_resid > REACH_TOL)),
        true_bad_frac=float(np.mean(true > TRUE_BAD_M)),
        lpa_clipped=int(d.n_clipped),
        demo_span_mm=(1000 * np.ptp(d.demo_path, axis=0)).tolist(),
        dmp_n_basis=int(e.get("dmp_n_basis", 0) or 0),
        # DMPs joined (lpalfd.skills.segmented: a clip one DMP cannot reproduce)
        dmp_segments=int(e.get("dmp_segments", 1) or 1),
        # IK-branch jumps left in the transferred joints (refine.continuity_repair's count)
        # and how many it repaired
        joint_jumps=int(e.get("joint_jumps", 0) or 0),
        continuity_repaired=int(e.get("continuity_repaired", 0) or 0),
    )
    return model


def run(
    clip: Clip,
    arm: str,
    path: Path,
    *,
    n: int = 5000,
    seed: int = 0,
    home: str = "clip",
    plan: int = 0,
    joints: str = "spec",
) -> list[dict[str, Any]]:
    """One clip on one arm: the row of the table, and with ``plan`` > 0 the row after a
    planned round of ``plan`` postures (``lpalfd plan-babbling``'s API, the robot's
    positions there by the URDF's FK, a fit on both rounds). ``joints``: ``"spec"`` (the
    4 joints of ``public_arms``) or ``"all"`` (every joint of the chain, :class:`FullRobot`;
    the babbled positions by pinocchio FK)."""
    t_row = time.perf_counter()
    robot = make_robot(arm, joints)
    work = Path(tempfile.mkdtemp(prefix=f"rc_{clip.key}_{arm}_"))
    row: dict[str, Any] = {"clip": clip.key, "source": clip.source, "what": clip.what,
                           "kind": clip.kind, "arm": arm, "n": n, "seed": seed, "home": home,
                           "round": 1, "joints": joints, "n_joints": len(robot.joints)}  # fmt: skip
    rows = [row]
    try:
        proj, converted, read_warn = read_clip(clip, path, work)
        demo = proj.to_demo(clip.key)
        row.update(frames=int(proj.t.size), duration_s=float(proj.t[-1] - proj.t[0]),
                   converted=converted, proj_clipped=int(proj.n_clipped),
                   read_warnings=read_warn)  # fmt: skip
        h_home = np.median(proj.joints, axis=0) if home == "clip" else HUMAN_HOME.copy()
        r_home = robot.arm.clip(robot.mapping.forward(h_home[None]))[0]
        row["h_home"] = h_home.tolist()
        # 2. babbling (the API behind ``lpalfd simulate-babbling``)
        q, x = tw.simulate_babbling(robot.arm, n, home=r_home, random_state=seed)
        if joints == "all":  # the robot's measured positions: pinocchio FK of the chain
            x = robot.oracle(q)
        bab = work / "babble.csv"
        write_csv(bab, [*robot.joints, "x", "y", "z"], np.column_stack([q, x]))
        # the arm's joint limits in robot.toml: how far a planned round may go (they do
        # not change the first round's fit)
        (work / "robot.toml").write_text(_with_limits(_toml(robot, robot.mapping, h_home), robot))
        # 3. fit -> transfer -> rollout
        cfg = tw.load_config(work / "robot.toml")
        qb, xb, _ = tw.read_babbling(bab, cfg.joints)
        model = _chain(robot, demo, cfg, qb, xb, row)
        if plan:
            from lpalfd.transfer.planning import plan_babbling

            row2 = {k: v for k, v in row.items() if k in (
                "clip", "source", "what", "kind", "arm", "n", "seed", "home", "frames",
                "duration_s", "converted", "proj_clipped", "h_home", "joints", "n_joints")} | {
                "round": 2}  # fmt: skip
            rows.append(row2)
            try:
                t0 = time.perf_counter()
                planned = plan_babbling(model, [demo], plan, random_state=seed)
                row2["t_plan_s"] = time.perf_counter() - t0
                row2["plan"] = planned.summary()
                # the robot records them (the whole chain: by pinocchio)
                fk = robot.oracle if joints == "all" else robot.arm.fk
                q2, x2 = planned.q, fk(planned.q)
                _chain(robot, demo, cfg, np.vstack([qb, q2]), np.vstack([xb, x2]), row2)
            except Exception as exc:
                row2["error"] = f"{type(exc).__name__}: {exc}"
    except Exception as exc:  # a row that fails is a result too (the chain refused the clip)
        row["error"] = f"{type(exc).__name__}: {exc}"
    finally:
        shutil.rmtree(work, ignore_errors=True)
    for r in rows:
        r["t_row_s"] = time.perf_counter() - t_row
    return rows


# ------------------------------------------------------------------------ printing
def _verdict(r: dict[str, Any]) -> dict[str, bool]:
    return {
        "map": r["map_mm"] <= 1.0,
        "roll": r["roll_mm"] <= 2.0,
        "rmax": r["roll_max_mm"] <= 10.0,
        "shape": r["shape_mm"] <= 2.0,
        "est": _est_ok(r["est_mm"], r["map_mm"]),
    }


def _f(v: float, ok: bool | None = None, nd: int = 2) -> str:
    s = "nan" if not np.isfinite(v) else f"{v:.{nd}f}"
    return s + ("" if ok is None or ok else " !")


def print_table(rows: list[dict[str, Any]]) -> None:
    """A markdown table ('!' marks a missed issue-23 target)."""
    head = ("| clip | src | s | frames | arm | N | size | in% | map | roll | rmax | shape | est "
            "| e/t | ws% | ws | out% | unr% | bad% | pclip | lclip | ok | fit s | row s |")  # fmt: skip
    print(head)
    print("|" + "---|" * (head.count("|") - 1))
    for r in rows:
        base = (f"| {r['clip']}{' (conv)' if r.get('converted') else ''} | {r['source']} "
                f"| {r.get('duration_s', np.nan):.1f} | {r.get('frames', 0)} | {r['arm']} "
                f"| {r.get('n_babbled', r['n'])} | {r.get('size_factor', np.nan):.2f} "
                f"| {100 * r.get('inside_full', np.nan):.0f} ")  # fmt: skip
        if "error" in r:
            print(base + f"| failed: {r['error'][:120]} |" + " |" * 15)
            continue
        v = _verdict(r)
        ratio = r["est_mm"] / r["map_mm"] if r["map_mm"] > 0 else np.nan
        print(
            base + f"| {_f(r['map_mm'], v['map'])} | {_f(r['roll_mm'], v['roll'])} "
            f"| {_f(r['roll_max_mm'], v['rmax'], 1)} | {_f(r['shape_mm'], v['shape'])} "
            f"| {_f(r['est_mm'], v['est'])} | {_f(ratio)} | {100 * r['ws_out_frac']:.0f} "
            f"| {r['ws_mm']:.0f} | {100 * r['out_frac']:.0f} | {100 * r['unreached_frac']:.0f} "
            f"| {100 * r['true_bad_frac']:.0f} | {r['proj_clipped']} | {r['lpa_clipped']} "
            f"| {'yes' if all(v.values()) else 'no'} | {r['t_fit_s']:.1f} | {r['t_row_s']:.0f} |"
        )
    ok = [r for r in rows if "error" not in r and all(_verdict(r).values())]
    print(f"\n{len(ok)} of {len(rows)} rows meet issue 23's targets "
          "(map <= 1, roll <= 2, rmax <= 10, shape <= 2 mm, estimate within 30 % or 1 mm)")  # fmt: skip


def print_compare(runs: list[tuple[str, list[dict[str, Any]]]]) -> None:
    """Clip x arm per line, ``map / roll / rmax / shape / est`` of each run side by side."""
    keys: list[tuple[str, str]] = []
    for _, rows in runs:
        for r in rows:
            if (r["clip"], r["arm"]) not in keys:
                keys.append((r["clip"], r["arm"]))
    cols = " | ".join(f"{label}: map / roll / rmax / shape / est" for label, _ in runs)
    print(f"| clip | arm | {cols} |")
    print("|---|---|" + "---|" * len(runs))
    for clip, arm in keys:
        cells = []
        for _, rows in runs:
            r = next((r for r in rows if r["clip"] == clip and r["arm"] == arm), None)
            if r is None:
                cells.append("-")
            elif "error" in r:
                cells.append("failed")
            else:
                v = _verdict(r)
                cells.append(" / ".join(_f(r[k], v[t], 1) for k, t in (
                    ("map_mm", "map"), ("roll_mm", "roll"), ("roll_max_mm", "rmax"),
                    ("shape_mm", "shape"), ("est_mm", "est"))))  # fmt: skip
        print(f"| {clip} | {arm} | " + " | ".join(cells) + " |")


def _clip_path(clip: Clip, clips_dir: Path, realdata: Path) -> Path:
    return (realdata if clip.where == "realdata" else clips_dir) / clip.file


def main(argv: list[str] | None = None) -> None:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--arms", nargs="+", default=list(ARM_NAMES), choices=ARM_NAMES)
    p.add_argument("--clips", default=DEFAULT_CLIPS, help="folder of the fetched clips")
    p.add_argument("--realdata", default=DEFAULT_REALDATA, help="folder of the Bandai take")
    p.add_argument("--clips-only", nargs="+", choices=list(CLIPS), help="these clips only")
    p.add_argument("--n", type=int, default=5000, help="babbling samples")
    p.add_argument("--seed", type=int, default=0)
    p.add_argument("--home", choices=("clip", "fixed"), default="clip",
                   help="babble around the clip's median posture or public_arms.HUMAN_HOME")  # fmt: skip
    p.add_argument("--joints", choices=("spec", "all"), default="spec",
                   help="spec: the 4 joints of public_arms (today's rows); all: every joint "
                   "of the arm's chain babbled, fitted and checked (pinocchio FK)")  # fmt: skip
    p.add_argument("--quick", action="store_true", help="2 clips x 1 arm")
    p.add_argument("--plan", type=int, default=0, metavar="N",
                   help="also a planned round of N postures (lpalfd plan-babbling), then a "
                   "fit on both rounds: a second row per clip x arm")  # fmt: skip
    p.add_argument("--json", help="write the rows to this file")
    p.add_argument("--label", default="", help="the run's name in --compare")
    p.add_argument("--compare", nargs="+", help="print the rows of these --json files side by side")
    args = p.parse_args(argv)
    if args.compare:
        runs = []
        for f in args.compare:
            data = json.loads(Path(f).read_text())
            label = data.get("label") or Path(f).stem
            by_round: dict[int, list[dict[str, Any]]] = {}
            for r in data["rows"]:
                by_round.setdefault(int(r.get("round", 1)), []).append(r)
            for rnd, rows in sorted(by_round.items()):
                runs.append((label if rnd == 1 else f"{label}, planned round", rows))
        print_compare(runs)
        return
    keys = list(args.clips_only or CLIPS)
    arms = list(args.arms)
    if args.quick:
        keys, arms = list(QUICK[0]), list(QUICK[1])
    clips_dir, realdata = Path(args.clips), Path(args.realdata)
    missing = [str(_clip_path(CLIPS[k], clips_dir, realdata)) for k in keys
               if not _clip_path(CLIPS[k], clips_dir, realdata).is_file()]  # fmt: skip
    if missing:
        sys.exit(f"clip file(s) not found: {missing} (see bench/data/real/SOURCES.md)")
    rows = []
    t0 = time.perf_counter()
    for k in keys:
        for arm in arms:
            got = run(CLIPS[k], arm, _clip_path(CLIPS[k], clips_dir, realdata), n=args.n,
                      seed=args.seed, home=args.home, plan=args.plan,
                      joints=args.joints)  # fmt: skip
            rows += got
            for r in got:
                print(f"  [{k} x {arm}, round {r['round']}: {r['t_row_s']:.0f} s"
                      f"{'; ' + r['error'] if 'error' in r else ''}]", file=sys.stderr,
                      flush=True)  # fmt: skip
    print(f"N = {args.n}" + (f" + a planned round of {args.plan}" if args.plan else "")
          + f", seed {args.seed}, home = {args.home}, joints = {args.joints}; pinocchio FK is the oracle; "
          f"total {time.perf_counter() - t0:.0f} s\n")  # fmt: skip
    print_table(rows)
    if args.json:
        # the versions too: a fresh install moved 7 of 18 all-joint rows (IK branches
        # settle on float rounding), and the earlier runs had not kept them
        Path(args.json).write_text(json.dumps({"label": args.label, "argv": sys.argv[1:],
                                               "versions": _versions(), "rows": rows},
                                              indent=1, default=float))  # fmt: skip


def _versions() -> dict[str, str]:
    """The versions of the numerical packages a row's digits depend on."""
    import importlib.metadata as md

    return {p: md.version(p) for p in ("numpy", "scipy", "scikit-learn", "numba", "pin")}


if __name__ == "__main__":
    main()
