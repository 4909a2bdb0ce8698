"""The parallel backend of experiments.runner: loky by default, dask/ray on a cluster."""

from __future__ import annotations

import numpy as np
import pytest

from lpalfd.exceptions import ConfigError
from lpalfd.experiments import runner


def _task(seed: int, n: int) -> dict[str, float]:
    # A seeded, numpy-heavy item: its result depends only on its arguments.
    rng = np.random.default_rng(seed)
    a = rng.standard_normal((n, 3))
    return {"seed": seed, "value": float(np.linalg.norm(a.T @ a))}


TASKS = [(s, 50 + 10 * s) for s in range(6)]


@pytest.fixture(scope="module")
def dask_client():
    """One local dask cluster (2 worker processes) for the module's dask tests: starting
    one, and importing lpalfd in its workers, costs seconds each time; the tests only
    need a current Client whose workers are other processes."""
    pytest.importorskip("distributed")
    from distributed import Client, LocalCluster

    with (
        LocalCluster(
            n_workers=2, threads_per_worker=1, processes=True, dashboard_address=None
        ) as cluster,
        Client(cluster) as client,
    ):
        yield client


def test_unknown_backend_is_a_config_error() -> None:
    with pytest.raises(ConfigError, match="backend"):
        runner.run_tasks(_task, TASKS, backend="spark", progress=False)
    with pytest.raises(ConfigError, match="backend"):
        runner.ExperimentConfig(backend="spark")
    assert "backend" not in runner.ExperimentConfig().to_dict()


def test_loky_parallel_equals_serial() -> None:
    serial = runner.run_tasks(_task, TASKS, jobs=1, progress=False)
    par = runner.run_tasks(_task, TASKS, jobs=2, progress=False)
    assert par == serial
    assert [r["seed"] for r in par] == [t[0] for t in TASKS]  # task order


def test_dask_backend_gives_the_same_numbers(dask_client) -> None:
    serial = runner.run_tasks(_task, TASKS, jobs=1, progress=False)
    on_dask = runner.run_tasks(_task, TASKS, jobs=2, backend="dask", progress=False)
    assert on_dask == serial


def test_dask_backend_on_a_tiny_sweep(letters_npz, dask_client) -> None:
    # One real Fig. 14 item (babbling, PA, LPA, IK baseline) on a local dask Client
    # gives exactly the numbers of the default backend.
    cfg = runner.ExperimentConfig(
        letters_path=str(letters_npz), letters=("A", "L"), n_demos=2, sizes=(300,), runs=1
    )
    teacher = runner.make_teacher(runner.load_demos(cfg), cfg)
    tasks = [(teacher, robot, 0, 300, cfg) for robot in ("meka", "pr2")]
    ref = runner.run_tasks(runner.fig14_task, tasks, jobs=1, progress=False)
    got = runner.run_tasks(runner.fig14_task, tasks, jobs=2, backend="dask", progress=False)
    for a, b in zip(ref, got, strict=True):
        assert a["protocols"] == b["protocols"]


def test_reproduce_table2_on_dask_gives_the_default_numbers(
    letters_npz, tmp_path, dask_client
) -> None:
    # `lpalfd reproduce table2 --backend dask` (a local dask Client) writes exactly the
    # numbers of the default backend (both protocols, refinement rows included).
    import json

    from lpalfd.cli.main import main

    tiny = ["--letters", str(letters_npz), "--shapes", "A,L", "--demos", "2", "--sizes",
            "300", "--runs", "1", "--no-progress"]  # fmt: skip
    assert main(["reproduce", "table2", *tiny, "--out", str(tmp_path / "loky")]) == 0
    rc = main(["reproduce", "table2", *tiny, "--backend", "dask", "--jobs", "2",
               "--out", str(tmp_path / "dask")])  # fmt: skip
    assert rc == 0
    ref = json.loads((tmp_path / "loky" / "table2.json").read_text())
    got = json.loads((tmp_path / "dask" / "table2.json").read_text())
    assert got["protocols"] == ref["protocols"]
    assert "lpa+refine" not in ref["protocols"]["paper"]["routes"]
    assert "human-meka+refine" in ref["protocols"]["ours"]["routes"]
