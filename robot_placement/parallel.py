"""Parallel evaluation on Dask (``dask.distributed``): a local cluster, and many bases on its workers.

``import robot_placement`` does not import Dask: this module imports it inside its functions,
and :mod:`robot_placement.maps` and :mod:`robot_placement.study` import this module only when a
client is used.

A :class:`~robot_placement.task.Task` pickles (Pinocchio models pickle exactly), but a robot from
example-robot-data carries its visual meshes (176 MB for the UR5); :func:`portable_task` drops
them, which leaves about 200 kB. The task is scattered once to every worker and the bases are
sent in pieces of whole ``evaluation.evaluator.CHUNK`` batches. The evaluation's numbers do not depend on how
the bases are batched (``tests/evaluation/test_fast_core.py::test_batching_does_not_change_the_numbers``), so
the times are bit for bit those of one process.
"""

from __future__ import annotations

import contextlib
import io
import os
import pickle
import signal
import sys
import threading
import weakref

import numpy as np

from .evaluation.evaluator import CHUNK, Evaluator, default_compiled
from .exceptions import TaskError
from .task import Task

PIECES_PER_WORKER = 4  # pieces of a grid per worker: enough to balance, few enough to keep overhead small


def default_workers() -> int:
    """Worker processes of a local cluster by default: the cores this process may use."""
    try:
        return max(1, len(os.sched_getaffinity(0)))
    except AttributeError:  # pragma: no cover - not on Linux
        return max(1, os.cpu_count() or 1)


@contextlib.contextmanager
def local_client(workers: int | None, scheduler: str | None = None):
    """A ``distributed.Client``: on a new ``LocalCluster`` of ``workers`` processes, or on ``scheduler``.

    Yields None when neither is given (single-process work). The local cluster has one thread per
    worker process (the evaluation holds the GIL) and no dashboard; it is closed on exit, also on
    an error or an interrupt. Its nannies restart a worker process that dies.

    Args:
        workers: worker processes of a local cluster (>= 1); 0 for the cores; None for no cluster.
        scheduler: address of a running scheduler (``tcp://host:8786``); its workers are used.

    Raises:
        TaskError: both given, a bad number of workers, or no scheduler at the address.
    """
    if scheduler is not None and workers is not None:
        raise TaskError("give --workers (a local cluster) or --scheduler (a running cluster and its workers), not both")
    if scheduler is None and workers is None:
        yield None
        return
    from distributed import Client

    if scheduler is not None:
        try:
            client = Client(scheduler, timeout="10s")
        except (OSError, TimeoutError, ValueError) as e:
            raise TaskError(
                f"cannot connect to the Dask scheduler at {scheduler!r} ({type(e).__name__}: {e}); check the "
                "address (tcp://host:8786) and that `dask scheduler` runs there"
            ) from None
        with client:
            yield client
        return
    if isinstance(workers, bool) or not isinstance(workers, int) or workers < 0:
        raise TaskError(f"--workers must be a whole number of worker processes >= 1, got {workers!r}")
    with interrupt_held():  # a Ctrl-C while the cluster starts is raised once it is up (then closed below)
        cluster = new_local_cluster(workers or default_workers())
        try:
            client = Client(cluster)
        except BaseException:
            cluster.close()
            raise
    try:
        yield client
    finally:
        with interrupt_held():  # a second Ctrl-C must not cut the close short (half-closed workers print tracebacks)
            client.close()
            cluster.close()


@contextlib.contextmanager
def interrupt_held():
    """A context in which SIGINT (Ctrl-C) waits: blocked in this thread, delivered (``KeyboardInterrupt``) on exit.

    Threads started inside (a cluster's event loop, its process starters) keep the blocked mask,
    so the worker processes they spawn start with SIGINT blocked: a terminal's Ctrl-C, sent to the
    whole process group, then reaches only this process, which closes the cluster itself (workers
    interrupted on their own print tracebacks, and multiprocessing's "leaked semaphore" lines).
    A no-op outside the main thread or without ``pthread_sigmask`` (Windows).
    """
    if not hasattr(signal, "pthread_sigmask") or threading.current_thread() is not threading.main_thread():
        yield
        return
    before = signal.pthread_sigmask(signal.SIG_BLOCK, {signal.SIGINT})
    try:
        yield
    finally:
        signal.pthread_sigmask(signal.SIG_SETMASK, before)  # a pending SIGINT is handled here


def new_local_cluster(workers: int):
    """A ``distributed.LocalCluster`` of ``workers`` processes, one thread each, for this package's work.

    No dashboard (a free port for the scheduler's HTTP server), logs below errors silenced, and
    the workers spawned without Dask's ``MALLOC_TRIM_THRESHOLD_=65536``: that setting turns off
    glibc's dynamic mmap threshold, so every large numpy temporary of an evaluation is mapped and
    unmapped again (measured: 3-4 times the system time of one process on a 3-D map). BLAS stays
    on one thread per worker.
    """
    import logging  # here, as Dask: `import robot_placement` does not need it

    import dask
    from distributed import LocalCluster

    env = dict(dask.config.get("distributed.nanny.pre-spawn-environ", default={}) or {})
    env.pop("MALLOC_TRIM_THRESHOLD_", None)
    # Ctrl-C stops the process that owns the cluster, which closes it; the workers never see it: spawned with
    # SIGINT blocked (interrupt_held) and ignoring it once up (worker_setup, also for workers restarted later).
    # multiprocessing's resource tracker unblocks SIGINT in the thread that first starts it: start it here first.
    from multiprocessing import resource_tracker

    resource_tracker.ensure_running()
    cluster = None
    try:
        with dask.config.set({"distributed.nanny.pre-spawn-environ": env}), interrupt_held():  # read as nannies start
            cluster = LocalCluster(
                n_workers=workers,
                threads_per_worker=1,
                processes=True,
                dashboard_address=":0",
                silence_logs=logging.ERROR,
                preload=["robot_placement.worker_setup"],
            )
    except KeyboardInterrupt:  # pressed while it started: closed before the interrupt goes on
        if cluster is not None:
            with interrupt_held():
                cluster.close()
        raise
    return cluster


def single_blas_thread():
    """A context in which BLAS (OpenBLAS, MKL) runs on one thread (threadpoolctl; a no-op without it).

    :func:`robot_placement.optimize.optimize` runs every method inside it: SLSQP's LAPACK calls
    round differently with 1 and 2 BLAS threads, its iterates then differ in their last bits, and
    where the optimum is degenerate (a free yaw that changes no joint time, the S-800's flat valley)
    that ends at another point. On one thread a serial run, a run with ``OPENBLAS_NUM_THREADS=1``
    and a Dask worker give the same bits (``tests/optimize/test_optimize_reproducible.py``). The evaluation
    itself (:meth:`~robot_placement.objective.Evaluator.evaluate_many`) does not depend on the
    thread count. Machines whose OpenBLAS picks another kernel (another CPU family) may still
    round differently.
    """
    try:
        from threadpoolctl import threadpool_limits
    except ImportError:  # pragma: no cover - a dependency of the package
        return contextlib.nullcontext()
    # threadpoolctl limits the BLAS libraries loaded when the context starts: scipy's own OpenBLAS
    # (SLSQP, linprog) is loaded here, since ``import robot_placement`` no longer imports scipy
    import scipy.optimize  # noqa: F401

    return threadpool_limits(limits=1, user_api="blas")


def portable_task(task: Task) -> Task:
    """A copy of the task without its robot's visual meshes, for sending to workers.

    The evaluation never uses the meshes. The robot's IK solver is set up first, so that the
    workers receive it ready; the copy is made by pickling with the meshes left out, so every
    reference inside (the solver's robot) points to the light robot.
    """
    robot = task.robot
    _ = robot.ik  # the solver choice (and its checks) travels with the robot
    heavy = getattr(robot, "visual_model", None)
    if heavy is None:
        return task

    class _Pickler(pickle.Pickler):
        def persistent_id(self, obj):
            return "dropped" if obj is heavy else None

    class _Unpickler(pickle.Unpickler):
        def persistent_load(self, pid):
            return None

    buf = io.BytesIO()
    _Pickler(buf, protocol=pickle.HIGHEST_PROTOCOL).dump(task)
    buf.seek(0)
    return _Unpickler(buf).load()


def _worker_evaluators() -> weakref.WeakKeyDictionary:
    """The evaluators of this Dask worker (task -> {ik: Evaluator}), kept on the worker object itself.

    Outside a worker (a plain call) there is no cache: a fresh dictionary each time.
    """
    try:
        from distributed import get_worker

        worker = get_worker()
    except (ImportError, ValueError):
        return weakref.WeakKeyDictionary()
    cache = getattr(worker, "_robot_placement_evaluators", None)
    if cache is None:
        cache = weakref.WeakKeyDictionary()
        worker._robot_placement_evaluators = cache
    return cache


def _times(
    task: Task, segments: list[np.ndarray], branch: str | None, ik: str | None, compiled: list[bool] | None = None
) -> list[np.ndarray]:
    """On a worker: the task times [s] of each segment of bases (M_s, 6), one :meth:`Evaluator.evaluate_many` each.

    ``compiled``: per segment, whether its block takes the compiled core (decided for the whole block by the
    caller, :func:`~robot_placement.evaluation.evaluator.default_compiled`); None: each segment's default.

    The evaluator is cached per worker for the scattered task (setting one up takes ~50 ms, a
    slice of a map ~100 ms); a closed-form evaluation keeps no state between calls, so the cache
    does not change a number.
    """
    import warnings

    per_task = _worker_evaluators().setdefault(task, {})
    if ik not in per_task:
        per_task[ik] = Evaluator(task, ik=ik)
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        flags = [None] * len(segments) if compiled is None else compiled
        return [
            per_task[ik].evaluate_many(X, branch=branch, compiled=c).time for X, c in zip(segments, flags, strict=True)
        ]


def piece_size(n_bases: int, n_workers: int) -> int:
    """Bases per piece: whole batches of ``CHUNK``, about ``PIECES_PER_WORKER`` pieces per worker."""
    batches = -(-n_bases // CHUNK)
    per_piece = max(1, -(-batches // max(1, n_workers * PIECES_PER_WORKER)))
    return per_piece * CHUNK


def pieces(sizes: list[int], size: int) -> list[list[tuple[int, int, int]]]:
    """Work pieces of about ``size`` bases over blocks of ``sizes`` bases, as (block, start, stop) segments.

    A block larger than ``size`` is cut at multiples of ``size`` (whole ``CHUNK`` batches from its
    start); smaller blocks (the slices of a 3-D map) are grouped, each kept whole.
    """
    out: list[list[tuple[int, int, int]]] = []
    current: list[tuple[int, int, int]] = []
    filled = 0
    for k, m in enumerate(sizes):
        for a in range(0, m, size):
            b = min(a + size, m)
            if current and filled + (b - a) > size:
                out.append(current)
                current, filled = [], 0
            current.append((k, a, b))
            filled += b - a
    if current:
        out.append(current)
    return out


def evaluate_times(
    client,
    task: Task,
    blocks: list[np.ndarray],
    branch: str | None = None,
    ik: str | None = None,
    progress: bool | None = None,
    what: str = "map",
) -> list[np.ndarray]:
    """Task times at blocks of bases, evaluated on the workers of ``client``.

    A block is evaluated whole, or cut into segments of whole ``CHUNK`` batches from its start
    (:func:`pieces`); each block's times equal ``evaluate_many(task, block)`` in one process
    exactly (the numbers do not depend on the batching). With the
    damped IK the warm starts depend on the order a worker meets the bases, so the times agree to the
    IK's tolerance only.

    Args:
        client: a ``distributed.Client``.
        task: the task (sent once to every worker, without visual meshes).
        blocks: base vectors (x, y, z, w, p, r) [m, rad], each of shape (M_k, 6).
        branch: as for :meth:`Evaluator.evaluate_many`.
        ik: None for the robot's own IK solver, ``"damped"`` for the generic one.
        progress: a tqdm bar on stderr over the pieces; None shows one on a terminal.
        what: the bar's label.

    Returns:
        the times [s] of each block, shape (M_k,), inf where unreachable.
    """
    from distributed import as_completed

    n_workers = max(1, len(client.nthreads()))  # every worker (scheduler_info lists only a few)
    total = sum(len(b) for b in blocks)
    work = pieces([len(X) for X in blocks], piece_size(total, n_workers))
    [remote] = client.scatter([portable_task(task)], broadcast=True, hash=False)
    futures, where = [], {}
    for piece in work:
        segments = [blocks[k][a:b] for k, a, b in piece]
        flags = [default_compiled(len(blocks[k]), len(task.poses)) for k, _, _ in piece]
        f = client.submit(_times, remote, segments, branch, ik, flags, pure=False)
        futures.append(f)
        where[f.key] = piece
    out = [np.empty(len(X)) for X in blocks]
    show = sys.stderr.isatty() if progress is None else progress
    bar = None
    if show:
        from tqdm import tqdm

        bar = tqdm(total=total, desc=what, unit="base", leave=False)
    try:
        for f in as_completed(futures):
            for (k, a, b), t in zip(where[f.key], f.result(), strict=True):
                out[k][a:b] = t
                if bar is not None:
                    bar.update(b - a)
            f.release()
    finally:
        if bar is not None:
            bar.close()
        client.cancel(futures)
        remote.release()
    return out
