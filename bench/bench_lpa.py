"""Benchmark LPA against PA and peer regressors on human -> robot correspondences.

Run on demand (not a test)::

    python bench/bench_lpa.py                      # N = 1,000 / 5,000 / 10,000 / 50,000
    python bench/bench_lpa.py --sizes 1000 5000 --threads 2
    python bench/bench_lpa.py --write-docs | --check-docs   # the defaults only

``--write-docs`` writes the table into docs/benchmarks.md (block ``bench_lpa``; the fit
and predict columns are not compared by ``--check-docs``, bench/_docblock.py).

For every training size it reports fit time, predict throughput (points/s on
``--n-query`` tiled held-out queries) and held-out accuracy (RMSE over the full target
vector, joints [rad] + end-effector [m], and R^2) of LPA, PA and the regressors a user
might pick instead: ``KNeighborsRegressor``, ``GaussianProcessRegressor`` (only for
N <= ``--gpr-max``, it is cubic in N) and ``MLPRegressor``, all on the same samples.

Data: ``lpalfd.experiments.setup.human_robot_correspondences(robot=..., n=...,
random_state=...)`` (the real human -> robot pipeline), exactly N correspondences per
size plus ``--n-test`` held-out ones from the same babbling set (each babbling set has
its own workspace alignment, so train and test must share it). Besides the RMSE over the full 7-D vector, the table gives the task-space error
that matters to the robot: the robot's forward kinematics at the predicted joints
against the held-out robot end-effector position (mm; the robot model is used only
for this score).
"""

from __future__ import annotations

import argparse
import os
import time
from collections.abc import Callable
from dataclasses import dataclass

import numpy as np

from _docblock import DocBlock, add_doc_args, publish


@dataclass
class Data:
    source: np.ndarray
    target: np.ndarray
    origin: str


def load_correspondences(robot: str, n: int, seed: int) -> Data:
    """Exactly ``n`` paired human -> robot samples (7-D each) from the real pipeline.

    The pipeline drops babbled samples the human cannot reach, so it babbles more than
    ``n`` and keeps the first ``n`` pairs: N in the table is the number of
    correspondences the estimators are trained on.
    """
    from lpalfd.experiments.setup import human_robot_correspondences

    n_babble = int(n * 1.5) + 10
    while True:
        c = human_robot_correspondences(robot=robot, n=n_babble, random_state=seed)
        if c.n_samples >= n:
            return Data(np.asarray(c.source[:n]), np.asarray(c.target[:n]), f"human->{robot}")
        n_babble = int(n_babble * 1.5)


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
    add_doc_args(ap)
    args = ap.parse_args(argv)
    docs = (args.robot, args.sizes, args.n_test, args.n_query, args.gpr_max, args.seed, args.skip)
    docs_ok = docs == ("meka", [1000, 5000, 10000, 50000], 2000, 200_000, 5000, 0, [])
    if (args.write_docs or args.check_docs) and not docs_ok:
        raise SystemExit("--write-docs / --check-docs: the docs show the default settings")
    lines = [
        "| N | model | fit [s] | pred [pts/s] | RMSE | R2 | task [mm] | K |",
        "|---|---|---|---|---|---|---|---|",
    ]
    if args.threads:
        from threadpoolctl import threadpool_limits

        threadpool_limits(args.threads)

    from lpalfd import load_arm

    arm = load_arm(args.robot)
    print(f"data: human->{args.robot} correspondences; per size, {args.n_test} held-out samples "
          f"from the same babbling and alignment; cpus={os.cpu_count()}")  # fmt: skip
    header = f"{'N':>7} {'model':<11} {'fit [s]':>8} {'pred [pts/s]':>13} " \
             f"{'RMSE':>9} {'R2':>7} {'task [mm]':>10} {'K':>4}"  # fmt: skip
    print(header)
    print("-" * len(header))
    for n in args.sizes:
        # train and held-out samples from ONE babbling set: each set has its own
        # workspace alignment, so samples of different sets are not in the same frame
        data = load_correspondences(args.robot, n + args.n_test, args.seed + n)
        train = Data(data.source[:n], data.target[:n], data.origin)
        test = Data(data.source[n:], data.target[n:], data.origin)
        n_joints = test.source.shape[1] - 3
        reps = max(1, args.n_query // test.source.shape[0])
        query = np.tile(test.source, (reps, 1))
        x, y = train.source, train.target
        for name, make in _models(x.shape[0], args.gpr_max, args.seed, n_joints).items():
            if name in args.skip:
                continue
            model = make()
            t0 = time.perf_counter()
            model.fit(x, y)  # type: ignore[attr-defined]
            t_fit = time.perf_counter() - t0
            t0 = time.perf_counter()
            # in chunks, so that a kernel method's (queries x N) matrix fits in memory
            for i in range(0, query.shape[0], 20_000):
                model.predict(query[i : i + 20_000])  # type: ignore[attr-defined]
            rate = query.shape[0] / (time.perf_counter() - t0)
            pred = model.predict(test.source)  # type: ignore[attr-defined]
            rmse = float(np.sqrt(np.mean(np.sum((pred - test.target) ** 2, axis=1))))
            r2 = float(model.score(test.source, test.target))  # type: ignore[attr-defined]
            task = np.linalg.norm(
                arm.fk(arm.clip(pred[:, :n_joints])) - test.target[:, n_joints:], axis=1
            )
            k = getattr(model, "n_components_", "")
            print(f"{x.shape[0]:>7} {name:<11} {t_fit:>8.2f} {rate:>13.3g} "
                  f"{rmse:>9.5f} {r2:>7.4f} {task.mean() * 1e3:>10.2f} {k!s:>4}", flush=True)  # fmt: skip
            lines.append(f"| {x.shape[0]} | {name} | {t_fit:.2f} | {rate:.3g} | {rmse:.5f} "
                         f"| {r2:.4f} | {task.mean() * 1e3:.2f} | {k!s} |")  # fmt: skip
        print()
    if docs_ok:
        block = DocBlock("docs/benchmarks.md", "bench_lpa", "\n".join(lines),
                         volatile=("fit [s]", "pred [pts/s]"))  # fmt: skip
        raise SystemExit(publish(args, [block]))


if __name__ == "__main__":
    main()
