"""Dask worker preload of a local cluster (:func:`robot_placement.parallel.new_local_cluster`): quiet on Ctrl-C.

A terminal's Ctrl-C reaches every process of its group. The process that owns the cluster stops
and closes it; a worker interrupted on its own would print a traceback (asyncio cancels its
event loop) and, killed half-way, leave multiprocessing's "leaked semaphore" warnings. Workers
spawned while :func:`~robot_placement.parallel.interrupt_held` blocks SIGINT never see it; ignoring
it here covers the ones a nanny restarts later.
"""

from __future__ import annotations

import logging
import signal
import threading


def _not_a_closed_scheduler(record: logging.LogRecord) -> bool:
    # A local cluster's scheduler goes away only when the process owning it closes the cluster
    # (at the end, or on Ctrl-C) while a worker is still busy: its failed heartbeat is no news.
    return "during heartbeat" not in record.getMessage()


def dask_setup(worker) -> None:
    """Ignore SIGINT in this worker process, and its heartbeat's error once the scheduler has closed.

    Called by Dask when the worker starts, in the worker process's main thread.
    """
    if threading.current_thread() is threading.main_thread():
        signal.signal(signal.SIGINT, signal.SIG_IGN)
    logging.getLogger("distributed.worker").addFilter(_not_a_closed_scheduler)
