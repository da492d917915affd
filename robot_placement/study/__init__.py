"""Placement studies: many tasks x robots x mounts x methods in one run, on Dask.

A study file (YAML, see docs/study.md) names task files, and optionally robots that replace
each task's robot, mounts (presets of :data:`robot_placement.mounts.MOUNTS` or explicit bases)
and optimization methods. Every combination is an *item*: one Dask task that builds the task,
optimizes the base (:func:`robot_placement.optimize.optimize`) and returns one result row.

:func:`run` starts a ``LocalCluster`` (one process per core, one thread each) unless given a
``distributed.Client`` (e.g. ``Client("tcp://scheduler:8786")`` for a real cluster). With an
output folder every finished item is written at once to ``items/<key>.json`` (a temporary file
and ``os.replace``), and ``results.csv`` and ``index.html`` are rebuilt from the item files at
the end; a re-run with the same folder computes only the items without a file. An item that
fails (a bad task file, an unreachable mount, any :class:`RobotPlacementError`) is a row with
status ``error`` and a one-line message; a worker that dies is replaced by its nanny and its
items run again elsewhere (up to ``distributed.scheduler.allowed-failures`` times).

Units: the rows are in mm, deg and s, as the task files; SI inside.
"""

from __future__ import annotations

from .item import item_task, mounted_task, run_item
from .runner import StudyResult, run, run_cli
from .spec import COLUMNS, Item, MountChoice, RobotChoice, Study, item_key, load_study, study_from_dict
from .store import index_html, results_csv

__all__ = [
    "COLUMNS",
    "Item",
    "MountChoice",
    "RobotChoice",
    "Study",
    "StudyResult",
    "index_html",
    "item_key",
    "item_task",
    "load_study",
    "mounted_task",
    "results_csv",
    "run",
    "run_cli",
    "run_item",
    "study_from_dict",
]
