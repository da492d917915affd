"""The optimizers give the same bits with any number of BLAS threads and in a Dask worker.

SLSQP's LAPACK calls round differently with 1 and 2 OpenBLAS threads; :func:`optimize` runs on
one BLAS thread (``parallel.single_blas_thread``), so a laptop, a CI runner and a Dask worker
(one thread per item) agree exactly. These tests compare bases and times with ``==``.
"""

import json
import os
import subprocess
import sys
from pathlib import Path

import pytest
from threadpoolctl import threadpool_limits

import robot_placement as rp
from robot_placement.optimize import optimize
from robot_placement.paper import task_path

ROOT = Path(__file__).resolve().parents[2]
RUNS = [("ur5_cycle", "minimax"), ("ur5_cycle", "global"), ("s800_paper", "paper"), ("s800_paper", "minimax")]
ELSEWHERE = [("s800_paper", "minimax"), ("s800_paper", "global")]  # in another process (the S-800 loads fast)
TASKS: dict[str, rp.Task] = {}


def _bits(r) -> tuple[float, tuple[float, ...], int]:
    """Time, base (16 numbers of the homogeneous matrix) and evaluations of a result."""
    return r.optimal.time, tuple(r.base.homogeneous.ravel().tolist()), r.evaluations


def _run(name: str, method: str):
    if name not in TASKS:
        TASKS[name] = rp.load_task(task_path(name))
    return optimize(TASKS[name], method, seed=0)


@pytest.fixture(scope="module")
def one_thread():
    with threadpool_limits(limits=1, user_api="blas"):
        return {run: _bits(_run(*run)) for run in dict.fromkeys(RUNS + ELSEWHERE)}


@pytest.mark.parametrize("run", RUNS, ids=[f"{n}-{m}" for n, m in RUNS])
def test_two_blas_threads_give_the_same_bits(one_thread, run):
    with threadpool_limits(limits=2, user_api="blas"):
        assert _bits(_run(*run)) == one_thread[run]


SCRIPT = """
import json, sys
from robot_placement.optimize import optimize
from robot_placement.paper import task_path
import robot_placement as rp
out = []
for name, method in json.loads(sys.argv[1]):
    r = optimize(rp.load_task(task_path(name)), method, seed=0)
    out.append([r.optimal.time.hex(), [float(v).hex() for v in r.base.homogeneous.ravel()], r.evaluations])
print(json.dumps(out))
"""


def test_openblas_num_threads_in_a_fresh_process(one_thread):
    """OPENBLAS_NUM_THREADS=1 (as a Dask worker or a CI runner may set) in a fresh process."""
    env = dict(os.environ, OPENBLAS_NUM_THREADS="1", OMP_NUM_THREADS="1", PYTHONPATH=str(ROOT))
    out = subprocess.run(
        [sys.executable, "-c", SCRIPT, json.dumps(ELSEWHERE)], env=env, capture_output=True, text=True, check=True
    )
    for run, (t, base, evals) in zip(ELSEWHERE, json.loads(out.stdout), strict=True):
        assert (float.fromhex(t), tuple(float.fromhex(v) for v in base), evals) == one_thread[run]


def test_a_dask_worker_gives_the_same_bits(one_thread):
    distributed = pytest.importorskip("distributed")
    from robot_placement.parallel import new_local_cluster, portable_task

    with new_local_cluster(1) as cluster, distributed.Client(cluster) as client:
        client.wait_for_workers(1, timeout=60)
        for run in ELSEWHERE:
            task = portable_task(rp.load_task(task_path(run[0])))
            r = client.submit(optimize, task, run[1], seed=0, pure=False).result()
            assert _bits(r) == one_thread[run]
