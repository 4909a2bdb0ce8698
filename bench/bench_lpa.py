"""Benchmark LPA against PA and peer regressors on human -> robot correspondences.

Run on demand (not a test)::

    python bench/bench_lpa.py                      # N = 1,000 / 5,000 / 10,000 / 50,000
    python bench/bench_lpa.py --sizes 1000 5000 --threads 2

For every training size it reports fit time, predict throughput (points/s on
``--n-query`` tiled held-out queries) and held-out accuracy (RMSE over the full target
vector, joints [rad] + end-effector [m], and R^2) of LPA, PA and the regressors a user
might pick instead: ``KNeighborsRegressor``, ``GaussianProcessRegressor`` (only for
N <= ``--gpr-max``, it is cubic in N) and ``MLPRegressor``, all on the same samples.

Data: ``lpalfd.experiments.setup.human_robot_correspondences(robot=..., n=...,
random_state=...)`` when it is importable (the real human -> Meka pipeline; it may
return fewer than ``n`` rows because unreachable postures are discarded), otherwise a
planar 3-link arm pair (3 joints + 2-D end-effector), with a printed note.
"""

from __future__ import annotations

import argparse
import os
import time
from collections.abc import Callable
from dataclasses import dataclass

import numpy as np


@dataclass
class Data:
    source: np.ndarray
    target: np.ndarray
    origin: str


def _planar(n: int, seed: int) -> Data:
    links_s, links_t = np.array([0.5, 0.3, 0.2]), np.array([0.3, 0.4, 0.35])

    def fk(q: np.ndarray, links: np.ndarray) -> np.ndarray:
        a = np.cumsum(q, axis=1)
        return np.stack([(links * np.cos(a)).sum(1), (links * np.sin(a)).sum(1)], axis=1)

    q = np.random.default_rng(seed).uniform(-1.2, 1.2, size=(n, 3))
    return Data(np.hstack([q, fk(q, links_s)]), np.hstack([q, fk(q, links_t)]), "planar")


def load_correspondences(robot: str, n: int, seed: int) -> Data:
    """Paired (n, d) human -> robot samples; planar-arm fallback if the pipeline is absent."""
    try:
        from lpalfd.experiments.setup import human_robot_correspondences
    except ImportError as exc:
        print(f"NOTE: human_robot_correspondences unavailable ({exc}); using planar arms")
        return _planar(n, seed)
    c = human_robot_correspondences(robot=robot, n=n, random_state=seed)
    return Data(np.asarray(c.source), np.asarray(c.target), f"human->{robot}")


def _models(n: int, gpr_max: int, seed: int, n_joints: int) -> dict[str, Callable[[], object]]:
    from sklearn.gaussian_process import GaussianProcessRegressor
    from sklearn.gaussian_process.kernels import RBF, ConstantKernel, WhiteKernel
    from sklearn.neighbors import KNeighborsRegressor
    from sklearn.neural_network import MLPRegressor
    from sklearn.pipeline import make_pipeline
    from sklearn.preprocessing import StandardScaler

    from lpalfd import LocalProcrustesAnalysis, ProcrustesAnalysis

    models: dict[str, Callable[[], object]] = {
        "LPA": lambda: LocalProcrustesAnalysis(n_joints=n_joints, random_state=seed),
        "PA": lambda: ProcrustesAnalysis(),
        "KNN(k=5)": lambda: make_pipeline(
            StandardScaler(), KNeighborsRegressor(n_neighbors=5, weights="distance")
        ),
        "MLP(64,64)": lambda: make_pipeline(
            StandardScaler(),
            MLPRegressor(
                hidden_layer_sizes=(64, 64), max_iter=300, early_stopping=True, random_state=seed
            ),
        ),
    }
    if n <= gpr_max:
        kernel = ConstantKernel() * RBF(np.ones(1)) + WhiteKernel(1e-4)
        models["GPR(RBF)"] = lambda: make_pipeline(
            StandardScaler(), GaussianProcessRegressor(kernel, normalize_y=True)
        )
    return models


def main(argv: list[str] | None = None) -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--robot", default="meka")
    ap.add_argument("--sizes", type=int, nargs="+", default=[1000, 5000, 10000, 50000])
    ap.add_argument("--n-test", type=int, default=2000)
    ap.add_argument("--n-query", type=int, default=200_000)
    ap.add_argument("--gpr-max", type=int, default=5000)
    ap.add_argument("--seed", type=int, default=0)
    ap.add_argument("--skip", nargs="*", default=[], help="model names to skip")
    ap.add_argument("--threads", type=int, default=None, help="cap BLAS/OpenMP threads")
    args = ap.parse_args(argv)
    if args.threads:
        from threadpoolctl import threadpool_limits

        threadpool_limits(args.threads)

    test = load_correspondences(args.robot, args.n_test, args.seed + 10_000)
    print(f"data: {test.origin}; held-out set: {test.source.shape[0]} samples, "
          f"d_s={test.source.shape[1]}, d_t={test.target.shape[1]}; cpus={os.cpu_count()}")  # fmt: skip
    n_joints = test.source.shape[1] - (2 if test.origin == "planar" else 3)
    reps = max(1, args.n_query // test.source.shape[0])
    query = np.tile(test.source, (reps, 1))
    header = f"{'N(req)':>7} {'N(got)':>7} {'model':<11} {'fit [s]':>8} {'pred [pts/s]':>13} " \
             f"{'RMSE':>9} {'R2':>7} {'K':>4}"  # fmt: skip
    print(header)
    print("-" * len(header))
    for n in args.sizes:
        train = load_correspondences(args.robot, n, args.seed + n)
        x, y = train.source, train.target
        for name, make in _models(x.shape[0], args.gpr_max, args.seed, n_joints).items():
            if name in args.skip:
                continue
            model = make()
            t0 = time.perf_counter()
            model.fit(x, y)  # type: ignore[attr-defined]
            t_fit = time.perf_counter() - t0
            t0 = time.perf_counter()
            model.predict(query)  # type: ignore[attr-defined]
            rate = query.shape[0] / (time.perf_counter() - t0)
            pred = model.predict(test.source)  # type: ignore[attr-defined]
            rmse = float(np.sqrt(np.mean(np.sum((pred - test.target) ** 2, axis=1))))
            r2 = float(model.score(test.source, test.target))  # type: ignore[attr-defined]
            k = getattr(model, "n_components_", "")
            print(f"{n:>7} {x.shape[0]:>7} {name:<11} {t_fit:>8.2f} {rate:>13.3g} "
                  f"{rmse:>9.5f} {r2:>7.4f} {k!s:>4}", flush=True)  # fmt: skip
        print()


if __name__ == "__main__":
    main()
