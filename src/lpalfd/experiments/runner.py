"""Shared driver of the Section 5 experiments (Fig. 14, Table 2 / Fig. 17, Figs. 15-18).

The protocol (paper Section 5):

* the letters (all 26 of 2Dletters, 5 demonstrations each, 0.2 m tall: README "Where we
  deviate" 9) are placed in the human workspace and traced by the human IK **once**
  (:func:`make_teacher`); that teacher is shared by every run, size and robot (deviation
  22; ``draw_letters``: one per run);
* a *run* differs only in its babbling seed (``seed * 1000 + run``, see
  :meth:`ExperimentConfig.babble_seed`), which also seeds LPA;
* one work item is one (robot, run, sample size): babbling + alignment +
  correspondences (:func:`~lpalfd.experiments.setup.robot_setup`), PA, LPA and the IK
  baseline (:func:`fig14_task`). Items are independent and run in parallel with joblib
  (``jobs``); every item rebuilds its arms with :func:`~lpalfd.kinematics.load_arm`.

Parallel backends (``backend``): ``"loky"`` (default, local processes), ``"dask"`` (the
workers of the current ``dask.distributed`` Client, e.g. a lab's cluster; a local
Client is started when there is none) and ``"ray"`` (the connected Ray cluster), all
through joblib's own :func:`joblib.parallel_config`, so a sweep runs unchanged on a
cluster and gives the same numbers (every item is seeded by its own parameters).
"""

from __future__ import annotations

import contextlib
import functools
import os
import sys
import time
import warnings
from collections.abc import Callable, Sequence
from dataclasses import asdict, dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

from lpalfd.exceptions import LpalfdError
from lpalfd.experiments.pipeline import RouteResult
from lpalfd.experiments.setup import Letters, TeacherDemos
from lpalfd.taskspace import POSITION

#: Label of every output made from the LASA shapes.
LASA_LABEL = "LASA handwriting data, not the paper's 2Dletters"
#: Label of every output made from the paper's data.
PAPER_LABEL = "2Dletters (pbdlib-matlab), the paper's data set"
#: Environment variable holding the default ``--letters`` path.
LETTERS_ENV = "LPALFD_2DLETTERS"
#: Where the 2Dletters data comes from (the paper's footnote 8).
LETTERS_URL = "https://gitlab.idiap.ch/rli/pbdlib-matlab/tree/master/data/2Dletters"

DEFAULT_SIZES = (1000, 2500, 5000, 7500, 10000)
QUICK_SIZES = (1000, 3000)
QUICK_RUNS = 2
QUICK_LETTERS = ("A", "C", "L", "O", "S", "W")
QUICK_LASA = ("Angle", "CShape", "GShape", "NShape", "Sshape", "WShape")
#: LPA parameters of the paper (Section 5.1): c_min = 0.005, N_min 15 (PR2) / 12 (Meka).
PAPER_N_MIN = {"pr2": 15, "meka": 12}
PAPER_C_MIN = 0.005
#: LASA demonstrations have 1,000 samples; every 5th is kept (200, like 2Dletters).
LASA_STRIDE = 5
#: Offset of the babbling seeds of the PR2 -> Meka set-ups (independent of human -> Meka).
TABLE2_SEED_OFFSET = 500
ROBOTS = ("pr2", "meka")
#: Protocols of ``reproduce`` by default (see :mod:`lpalfd.experiments.protocols`).
DEFAULT_PROTOCOLS = ("paper", "ours")
#: Parallel backends of :func:`run_tasks` (joblib's names).
BACKENDS = ("loky", "dask", "ray")
#: What the encoding error is measured against (:attr:`ExperimentConfig.encoding_reference`).
ENCODING_REFERENCES = ("letter", "ik-dmp")
#: Offset of the seeds of the letters a run draws (``draw_letters``).
LETTERS_SEED_OFFSET = 700


class DataNotFoundError(LpalfdError):
    """The 2Dletters data was neither passed nor found (a user error, exit code 2)."""


def missing_data_message() -> str:
    """How to get and pass the paper's data."""
    return (
        "the paper's 2Dletters data set is not shipped with lpalfd. Get it from "
        f"{LETTERS_URL} (the <LETTER>.mat files) or as the plain 2Dletters.npz, then pass "
        f"--letters PATH (the .npz file or the folder of .mat files) or set {LETTERS_ENV}=PATH. "
        "Or run the same protocol on the embedded LASA shapes with --dataset lasa "
        "(labelled as not the paper's data)."
    )


@dataclass
class ExperimentConfig:
    """Settings of a Section 5 reproduction (defaults: the paper's protocol)."""

    dataset: str = "2dletters"
    letters_path: str | None = None
    letters: tuple[str, ...] | None = None
    n_demos: int = 5
    #: letter height in the human frame (m); the paper gives none (README "Where we
    #: deviate" 9; ``lpalfd reproduce sensitivity`` measures 0.1 / 0.14 / 0.2)
    letter_size: float = 0.2
    #: half-width (rad) of the babbling box around the robot home; the paper gives none
    #: (deviation 20)
    babble_spread: float = 0.6
    #: what the encoding error compares the DMP reproduction with: ``"letter"`` (the
    #: letter located in the robot frame, Section 5.1's "original demonstrations") or
    #: ``"ik-dmp"`` (the IK baseline's DMP reproduction, Section 5's "ground truth");
    #: deviation 21
    encoding_reference: str = "letter"
    #: each run draws its own ``n_demos`` demonstrations per letter and its own placement
    #: (seeded by the run); False: one set of letters, placed once, shared by every run
    #: (deviation 22)
    draw_letters: bool = False
    sizes: tuple[int, ...] = DEFAULT_SIZES
    runs: int = 5
    seed: int = 0
    robots: tuple[str, ...] = ROBOTS
    c_min: float = PAPER_C_MIN
    n_min: dict[str, int] = field(default_factory=lambda: dict(PAPER_N_MIN))
    jobs: int = 1
    backend: str = "loky"
    #: protocols run side by side (see :mod:`lpalfd.experiments.protocols`)
    protocols: tuple[str, ...] = DEFAULT_PROTOCOLS
    #: LPA + refinement on the first this many runs (largest size only): ~0.1-0.3 s a
    #: trajectory, 130 a route, it was 45 % of a reproduction on every run
    refine_runs: int = 1
    quick: bool = False
    progress: bool = True

    def __post_init__(self) -> None:
        if self.dataset not in ("2dletters", "lasa"):
            raise LpalfdError(f"dataset must be '2dletters' or 'lasa', got {self.dataset!r}")
        self.sizes = tuple(sorted({int(s) for s in self.sizes}))
        if not self.sizes or min(self.sizes) < 100:
            raise LpalfdError(f"sizes must be sample sizes >= 100, got {list(self.sizes)}")
        if int(self.runs) < 1:
            raise LpalfdError(f"runs must be >= 1, got {self.runs}")
        unknown = [r for r in self.robots if r not in ROBOTS]
        if unknown or not self.robots:
            raise LpalfdError(f"robots must be among {list(ROBOTS)}, got {list(self.robots)}")
        if int(self.jobs) < 1:
            raise LpalfdError(f"jobs must be >= 1, got {self.jobs}")
        if int(self.refine_runs) < 0:
            raise LpalfdError(f"refine_runs must be >= 0, got {self.refine_runs}")
        check_backend(self.backend)
        if self.encoding_reference not in ENCODING_REFERENCES:
            raise LpalfdError(
                f"encoding_reference must be one of {list(ENCODING_REFERENCES)}, "
                f"got {self.encoding_reference!r}"
            )
        if not (float(self.letter_size) > 0 and float(self.babble_spread) > 0):
            raise LpalfdError(
                f"letter_size (m) and babble_spread (rad) must be > 0, got "
                f"{self.letter_size} and {self.babble_spread}"
            )
        from lpalfd.experiments.protocols import get_protocols

        self.protocols = tuple(p.name for p in get_protocols(tuple(self.protocols)))

    @property
    def label(self) -> str:
        """What data the outputs come from."""
        return LASA_LABEL if self.dataset == "lasa" else PAPER_LABEL

    @property
    def is_paper_data(self) -> bool:
        return self.dataset == "2dletters"

    def babble_seed(self, run: int, offset: int = 0) -> int:
        """Seed of the babbling (and LPA) of one run."""
        return int(self.seed) * 1000 + offset + int(run)

    def lpa_params(self, robot: str) -> dict[str, Any]:
        return {"n_min": int(self.n_min[robot]), "c_min": float(self.c_min)}

    def to_dict(self) -> dict[str, Any]:
        d = asdict(self)
        d["sizes"], d["robots"] = list(self.sizes), list(self.robots)
        d["letters"] = None if self.letters is None else list(self.letters)
        d["protocols"] = list(self.protocols)
        d["label"] = self.label
        d.pop("progress")
        d.pop("backend")  # how the items ran, not what was computed
        return d


# --------------------------------------------------------------------------- data
def load_demos(cfg: ExperimentConfig, *, every_demo: bool = False) -> Letters:
    """The 2-D demonstrations of the configured data set (LASA resampled to 200 points).

    ``cfg.n_demos`` per letter (the first ones), or all of them with ``every_demo`` (for
    runs that draw their own, :func:`draw_demos`).
    """
    from lpalfd.data.letters import load_2dletters, load_lasa

    n_demos = None if every_demo else cfg.n_demos
    if cfg.dataset == "lasa":
        raw = load_lasa(list(cfg.letters) if cfg.letters else None, n_demos=n_demos)
        return {k: [np.ascontiguousarray(d[::LASA_STRIDE]) for d in v] for k, v in raw.items()}
    path = cfg.letters_path or os.environ.get(LETTERS_ENV)
    if not path:
        raise DataNotFoundError(missing_data_message())
    if not Path(path).exists():
        raise DataNotFoundError(f"{path} does not exist: " + missing_data_message())
    return load_2dletters(path, letters=list(cfg.letters) if cfg.letters else None, n_demos=n_demos)


def draw_demos(every: Letters, cfg: ExperimentConfig, run: int) -> Letters:
    """``cfg.n_demos`` demonstrations of each letter drawn at random for one run.

    Seeded by the run (``cfg.babble_seed(run, LETTERS_SEED_OFFSET)``); the first drawn is
    the one reproduced and scored.
    """
    from lpalfd.exceptions import DataError

    rng = np.random.default_rng(cfg.babble_seed(run, LETTERS_SEED_OFFSET))
    out: Letters = {}
    for k, demos in every.items():
        if len(demos) < cfg.n_demos:
            raise DataError(
                f"letter {k!r} has {len(demos)} demonstrations, fewer than --demos {cfg.n_demos}"
            )
        out[k] = [demos[i] for i in rng.choice(len(demos), size=cfg.n_demos, replace=False)]
    return out


def make_teacher(letters2d: Letters, cfg: ExperimentConfig, run: int | None = None) -> TeacherDemos:
    """Human demonstrations, DTW warps precomputed.

    Placed with ``cfg.seed`` (the shared teacher), or for one ``run`` with the run's own
    seed (``draw_letters``: ``letters2d`` then holds every demonstration and the run
    draws its own, :func:`draw_demos`).
    """
    from lpalfd.experiments.pipeline import place_and_trace
    from lpalfd.kinematics import load_arm

    seed = cfg.seed
    if run is not None:
        letters2d = draw_demos(letters2d, cfg, run)
        seed = cfg.babble_seed(run, LETTERS_SEED_OFFSET)
    teacher = place_and_trace(letters2d, load_arm("human"), letter_size=cfg.letter_size, seed=seed)
    teacher.time_warps()  # cached in teacher.info and shipped to the workers
    return teacher


#: One teacher shared by every run, or one per run (``draw_letters``).
Teachers = TeacherDemos | dict[int, TeacherDemos]


def make_teachers(letters2d: Letters, cfg: ExperimentConfig) -> Teachers:
    """The teacher of the experiment: one shared, or one per run when ``cfg.draw_letters``
    (then ``letters2d`` holds every demonstration, :func:`load_demos` ``every_demo``)."""
    if not cfg.draw_letters:
        return make_teacher(letters2d, cfg)
    tasks = [(letters2d, cfg, r) for r in range(cfg.runs)]
    got = run_tasks(make_teacher, tasks, jobs=cfg.jobs, desc="human demonstrations per run",
                    progress=cfg.progress, backend=cfg.backend)  # fmt: skip
    return dict(enumerate(got))


def teacher_of(teachers: Teachers, run: int) -> TeacherDemos:
    """The teacher of one run."""
    return teachers[run] if isinstance(teachers, dict) else teachers


# --------------------------------------------------------------------------- scores
def scores(result: RouteResult) -> dict[str, Any]:
    """The numbers of one route that the experiments aggregate."""
    out = {
        "mapping_error_m": result.mapping_error_mean,
        "encoding_error_m": result.encoding_error_mean,
        "mapping_error_rel": result.relative("mapping"),
        "encoding_error_rel": result.relative("encoding"),
        "letter_size_m": float(np.mean(list(result.letter_size.values()))),
    }
    if "n_components" in result.info:
        out["n_components"] = result.info["n_components"]
    return out


def _encodings(protocols: Sequence[Any], teacher: TeacherDemos) -> dict[Any, Any]:
    """The distinct DMP encodings of these protocols (``Protocol.encoding`` -> args)."""
    encs: dict[Any, Any] = {}
    for p in protocols:
        warps = teacher.time_warps() if p.time_alignment == "dtw" else None
        encs.setdefault(p.encoding, (dict(p.dmp_params), warps))
    return encs


def _forward_model(setup: Any) -> Any:
    """The robot's forward model learned from this set-up's babbling (for refinement): the
    same learned model as the user's transfer (:func:`learn_forward_model`)."""
    from lpalfd.kinematics.learned import learn_forward_model

    r = setup.robot
    return learn_forward_model(
        setup.babble_q, setup.babble_x, joint_names=r.joint_names, name=r.name
    )


def babble_setups(
    teachers: dict[str, TeacherDemos],
    robot: Any,
    mapping: Any,
    size: int,
    seed: int,
    spread: float = 0.6,
) -> dict[str, Any]:
    """One set-up per ``T_aux`` form (``aux -> teacher``), all on one babbling.

    The teachers share their home posture (they are the same demonstrations located by
    different alignments), so the babbling (seeded by ``seed``, ``home +- spread`` rad)
    is the same for all.
    """
    from lpalfd.experiments.setup import robot_setup

    out: dict[str, Any] = {}
    babbling = None
    for aux, teacher in teachers.items():
        out[aux] = robot_setup(
            teacher, robot, mapping, size, spread=spread, aux_transform=aux, random_state=seed,
            babbling=babbling,
        )  # fmt: skip
        babbling = (out[aux].babble_q, out[aux].babble_x)
    return out


def fig14_task(
    teacher: TeacherDemos,
    robot: str,
    run: int,
    size: int,
    cfg: ExperimentConfig,
    methods: Sequence[str] = ("pa", "lpa", "ik"),
    keep_routes: bool = False,
    keep_teacher: bool = False,
) -> dict[str, Any]:
    """One (robot, run, size) of Fig. 14 under every protocol of ``cfg.protocols``.

    One babbling; per distinct ``T_aux`` one alignment, one set of correspondences, one
    PA and one LPA fit, one IK trace; per distinct DMP encoding one DMP fit per letter;
    LPA + refinement (``"lpa+refine"``) for the protocols that refine. Scores are under
    ``out["protocols"][name][method]``.

    ``keep_routes`` returns the :class:`RouteResult` objects (``out["routes"][name]``,
    for the letter figures); ``keep_teacher`` also returns this robot as a refined
    teacher per ``T_aux`` (``out["robot_teacher"][aux]``: its own IK traces the letters)
    and what it received from the human (``out["mapped"][aux]``: ``"lpa"``, and
    ``"lpa+refine"`` when a protocol refines), for Table 2. Refinement runs at the
    largest size only, on the first ``cfg.refine_runs`` runs.
    """
    from lpalfd.correspondence.posture import PostureMapping
    from lpalfd.experiments.pipeline import (
        _robot_up,
        ik_joints,
        map_letters,
        refine_letters,
        score_routes,
    )
    from lpalfd.experiments.protocols import get_protocols
    from lpalfd.kinematics import load_arm
    from lpalfd.transfer.chain import check_coverage, make_mapping

    t0 = time.perf_counter()
    seed = cfg.babble_seed(run)
    protos = get_protocols(cfg.protocols)
    arm = load_arm(robot)
    setups = babble_setups(
        {p.aux_transform: teacher for p in protos}, arm, PostureMapping.for_robot(robot), size,
        seed, spread=cfg.babble_spread,
    )  # fmt: skip
    need_lpa = "lpa" in methods or keep_teacher
    forward = None
    # LPA + refinement at the largest size only: ~0.1 s a trajectory (13 s an item on
    # the 26 letters), too slow for every size of a 3-minute reproduction
    if (
        need_lpa
        and size == max(cfg.sizes)
        and run < cfg.refine_runs
        and any(p.refine for p in protos)
    ):
        forward = _forward_model(next(iter(setups.values())))
    out: dict[str, Any] = {"robot": robot, "run": run, "size": size, "protocols": {}}
    kept: dict[str, Any] = {}
    for aux, setup in setups.items():
        mine = [p for p in protos if p.aux_transform == aux]
        encs = _encodings(mine, teacher)
        corr = setup.correspondences
        check_coverage(
            {f"{k} #{i}": p for k, v in teacher.points.items() for i, p in enumerate(v)},
            POSITION.task_part(corr.source),
        )
        targets = setup.targets(teacher.points)
        up = _robot_up(setup, teacher)
        src = teacher.source_vectors()
        info = {"n_samples": corr.n_samples, "n_dropped": corr.n_dropped}
        res: dict[str, dict[Any, RouteResult]] = {}
        score = functools.partial(
            score_routes, robot=arm, targets=targets, dt=teacher.dt, encodings=encs, up=up
        )
        mapped: dict[str, Letters] = {}
        for kind in ("pa", "lpa"):
            if kind not in methods and not (kind == "lpa" and need_lpa):
                continue
            params = cfg.lpa_params(robot) if kind == "lpa" else {}
            model = make_mapping(kind, random_state=seed, **params)
            model.fit(corr.source, corr.target)
            joints, mapped[kind] = map_letters(model, src, arm.n_joints)
            inf = dict(info)
            if hasattr(model, "n_components_"):
                inf["n_components"] = int(model.n_components_)
            res[kind] = score(kind, joints=joints, info=inf)
            if kind == "lpa" and forward is not None and any(p.refine for p in mine):
                ref, rinfo = refine_letters(forward, arm, res[kind][next(iter(encs))].joints,
                                            targets)  # fmt: skip
                res["lpa+refine"] = score("lpa+refine", joints=ref, info=inf | rinfo)
                mapped["lpa+refine"] = {
                    k: [np.hstack([q, forward.fk(q)]) for q in v] for k, v in ref.items()
                }
        iks = None
        if "ik" in methods or keep_teacher or cfg.encoding_reference == "ik-dmp":
            iks, n_unreached = ik_joints(setup, teacher)
            res["ik"] = score("ik", joints=iks, info={"n_unreached_points": n_unreached})
        if cfg.encoding_reference == "ik-dmp":
            res = reference_ik_dmp(res)
        for p in mine:
            pr = {m: r[p.encoding] for m, r in res.items() if m in methods or m == "lpa+refine"}
            if not p.refine:
                pr.pop("lpa+refine", None)
            out["protocols"][p.name] = {m: scores(r) for m, r in pr.items()}
            kept[p.name] = pr
        if keep_teacher:
            assert iks is not None
            rt = TeacherDemos(
                arm=setup.robot,
                points=targets,
                joints=next(iter(res["ik"].values())).joints,  # clipped to the limits
                dt=teacher.dt,
                home=setup.home,
                info={"teacher": setup.robot.name, "up": up},
            )
            if any(p.time_alignment == "dtw" for p in protos):
                rt.time_warps()
            out.setdefault("robot_teacher", {})[aux] = rt
            out.setdefault("mapped", {})[aux] = {
                k: v for k, v in mapped.items() if k in ("lpa", "lpa+refine")
            }
    if keep_routes:
        out["routes"] = kept
    out["time_s"] = time.perf_counter() - t0
    return out


def reference_ik_dmp(res: dict[str, dict[Any, RouteResult]]) -> dict[str, dict[Any, RouteResult]]:
    """The routes' encoding errors measured against the IK baseline's DMP reproduction.

    Section 5 calls the robot's IK trace, encoded by DMPs and reproduced, the "ground
    truth" (``encoding_reference="ik-dmp"``); Section 5.1 compares the reproductions with
    "their corresponding original demonstrations" (``"letter"``, the default). Per DMP
    encoding, each route's reproduction is compared with the IK's under the same
    encoding; the IK baseline keeps its error against the letter (against itself it is 0).
    The mapping errors are unchanged (the IK traces the letter).
    """
    import dataclasses

    ik = res["ik"]
    out = {"ik": ik}
    for m, by_enc in res.items():
        if m == "ik":
            continue
        out[m] = {}
        for key, r in by_enc.items():
            ref = ik[key].reproduction
            enc = {}
            for k, rep in r.reproduction.items():
                n = min(rep.shape[0], ref[k].shape[0])
                enc[k] = float(np.mean(np.linalg.norm(rep[:n] - ref[k][:n], axis=-1)))
            out[m][key] = dataclasses.replace(r, encoding_error=enc)
    return out


# --------------------------------------------------------------------------- parallel
def _call(i: int, fn: Callable[..., Any], args: tuple[Any, ...]) -> tuple[int, Any, list[str]]:
    """Run one task, collecting its ``LpalfdWarning`` messages instead of printing them."""
    from lpalfd._checks import LpalfdWarning

    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always", LpalfdWarning)
        res = fn(*args)
    msgs = [str(w.message) for w in caught if issubclass(w.category, LpalfdWarning)]
    for w in caught:  # re-issue anything else
        if not issubclass(w.category, LpalfdWarning):
            warnings.warn_explicit(w.message, w.category, w.filename, w.lineno)
    if isinstance(res, dict) and msgs:
        res["warnings"] = msgs
    return i, res, msgs


def check_backend(backend: str) -> str:
    """Validate a parallel backend name and that its package is installed.

    Raises
    ------
    lpalfd.exceptions.ConfigError
        Unknown name, or ``"dask"`` / ``"ray"`` without its package.
    """
    from lpalfd.exceptions import ConfigError

    if backend not in BACKENDS:
        raise ConfigError(f"backend must be one of {list(BACKENDS)}, got {backend!r}")
    need = {"dask": ("distributed", "dask[distributed]"), "ray": ("ray", "ray")}
    if backend in need:
        import importlib.util

        module, pip_name = need[backend]
        if importlib.util.find_spec(module) is None:
            raise ConfigError(
                f"backend {backend!r} needs the {pip_name!r} package: pip install '{pip_name}'"
            )
    return backend


def _parallel(backend: str, jobs: int) -> tuple[Any, Any]:
    """``(context manager, joblib.Parallel)`` for one backend."""
    from joblib import Parallel, parallel_config

    if backend == "loky":
        par = Parallel(n_jobs=jobs, backend="loky", return_as="generator_unordered")
        return contextlib.nullcontext(), par
    stack = contextlib.ExitStack()
    if backend == "dask":
        from distributed import Client, get_client

        try:
            get_client()  # the caller's (cluster) client
        except ValueError:
            # No client yet: a local cluster, closed when the sweep ends.
            stack.enter_context(Client(processes=True, n_workers=jobs, threads_per_worker=1))
    else:  # ray
        from ray.util.joblib import register_ray

        register_ray()
    # On a cluster jobs=1 means "all its workers" (n_jobs=-1): the cluster sizes itself.
    stack.enter_context(parallel_config(backend=backend, n_jobs=jobs if jobs > 1 else -1))
    return stack, Parallel(return_as="generator_unordered")


def run_tasks(
    fn: Callable[..., Any],
    tasks: Sequence[tuple[Any, ...]],
    *,
    jobs: int = 1,
    desc: str = "",
    progress: bool = True,
    backend: str = "loky",
) -> list[Any]:
    """``[fn(*t) for t in tasks]``, in parallel with joblib when ``jobs > 1`` or on a cluster.

    One tqdm bar (stderr) with an ETA; results come back in task order. The pipeline's
    ``LpalfdWarning`` (e.g. demonstrations outside the babbled region) is collected per
    task (``result["warnings"]``) and summarised in one line instead of one per task.

    Parameters
    ----------
    backend : {"loky", "dask", "ray"}
        joblib backend. ``"loky"`` (local processes) runs in-process when ``jobs <= 1``;
        ``"dask"`` uses the current ``dask.distributed`` Client (a local one with
        ``jobs`` workers when there is none) and ``"ray"`` the connected Ray cluster,
        with ``jobs`` workers, or all of the cluster's when ``jobs <= 1``. The results
        do not depend on the backend.
    """
    from tqdm.auto import tqdm

    check_backend(backend)
    results: list[Any] = [None] * len(tasks)
    warned: list[str] = []
    bar = tqdm(total=len(tasks), desc=desc, unit="task", file=sys.stderr, disable=not progress)
    try:
        serial = backend == "loky" and (jobs <= 1 or len(tasks) <= 1)
        ctx, par = (contextlib.nullcontext(), None) if serial else _parallel(backend, jobs)
        with ctx:
            if par is None:
                gen: Any = (_call(i, fn, t) for i, t in enumerate(tasks))
            else:
                from joblib import delayed

                gen = par(delayed(_call)(i, fn, t) for i, t in enumerate(tasks))
            for i, res, msgs in gen:
                results[i] = res
                if msgs:
                    warned.append(msgs[0].splitlines()[0].rstrip(": "))
                bar.update()
    finally:
        bar.close()
    if warned and progress:
        first = max(set(warned), key=warned.count)
        print(
            f"    note: {len(warned)} of {len(tasks)} tasks warned: {first} "
            "(details under 'warnings' in the results)",
            file=sys.stderr,
        )
    return results


def stage(msg: str, progress: bool = True) -> None:
    """A one-line stage message on stderr."""
    if progress:
        print(msg, file=sys.stderr, flush=True)


def mean_std(values: Any) -> tuple[float, float]:
    """Mean and population standard deviation (ddof=0) of finite values."""
    a = np.asarray(values, float).ravel()
    return float(np.mean(a)), float(np.std(a))


def fmt_mm(mean: float, std: float | None = None) -> str:
    """``"4.5 ± 0.8"`` in mm."""
    s = f"{mean * 1000:.2f}"
    return s if std is None else f"{s} ± {std * 1000:.2f}"
