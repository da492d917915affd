"""The paper's worked examples, as task files shipped with the package and reference figures.

Used by ``robot-placement reproduce`` (``make demo``) to print our figures beside the paper's.
"""

from __future__ import annotations

import dataclasses
from dataclasses import dataclass
from importlib import resources
from pathlib import Path

import numpy as np

from .evaluation import Evaluation, evaluate
from .poses import pose_from_mm_deg
from .task import Task, load_task
from .timing import PaperTimeModel


def task_path(name: str) -> Path:
    """Path of a task file shipped in ``robot_placement/tasks`` (e.g. ``"s800_paper"``)."""
    return Path(str(resources.files("robot_placement") / "tasks" / f"{name}.yaml"))


@dataclass(frozen=True)
class PaperCase:
    """One evaluation reported in the paper.

    Attributes:
        label: what the paper calls it.
        task: the task file name in robot_placement/tasks.
        base_mm_deg: base pose (x, y, z, w, p, r) [mm, deg].
        accel_deg_s2: joint accelerations [deg/s^2], or None for the task's.
        poses_mm_deg: tip poses overriding the task's (the S-800 optimum is
            given as poses in the base frame), or None.
        dq_deg: the paper's joint changes [deg].
        time_s: the paper's move time [s].
    """

    label: str
    task: str
    base_mm_deg: tuple[float, ...]
    accel_deg_s2: tuple[float, ...] | None
    poses_mm_deg: tuple[tuple[float, ...], ...] | None
    dq_deg: tuple[float, ...]
    time_s: float


CASES = (
    PaperCase("2-link, amax (100,100), base (0,0)", "planar2_paper", (0, 0, 0, 0, 0, 0), None, None,
              (-8.80, 43.99), 1.3264),
    PaperCase("2-link, amax (100,100), optimum", "planar2_paper", (44.56, 5.23, 0, 0, 0, 0), None, None,
              (29.18, 29.18), 1.0804),
    PaperCase("2-link, amax (50,100), optimum", "planar2_paper", (31.87, 1.36, 0, 0, 0, 0), (50, 100), None,
              (17.42, 34.85), 1.1807),
    PaperCase("S-800, base at origin", "s800_paper", (0, 0, 0, 0, 0, 0), None, None,
              (-0.10, 47.89, 6.30, -2.09, 6.28, 2.17), 1.547),
    PaperCase("S-800, optimum (poses in base)", "s800_paper", (0, 0, 0, 0, 0, 0), None,
              ((1042, 153, -102, 8, -90, 170), (1619, 149, 50, 8, -90, 170)),
              (-4.42, 24.28, 24.28, 2.72, 24.20, 3.33), 1.102),
)  # fmt: skip


def case_task(case: PaperCase) -> Task:
    """The task of a paper case, with its accelerations and poses applied."""
    task = load_task(task_path(case.task))
    changes = {}
    if case.accel_deg_s2 is not None:
        changes["time_model"] = PaperTimeModel(np.deg2rad(case.accel_deg_s2))
    if case.poses_mm_deg is not None:
        changes["poses"] = tuple(pose_from_mm_deg(p[:3], p[3:]) for p in case.poses_mm_deg)
    return dataclasses.replace(task, **changes) if changes else task


def evaluate_case(case: PaperCase) -> Evaluation:
    """Our evaluation of a paper case."""
    b = case.base_mm_deg
    return evaluate(case_task(case), pose_from_mm_deg(b[:3], b[3:]))


@dataclass(frozen=True)
class PaperOptimization:
    """One optimization reported in the paper.

    Attributes:
        label: what the paper calls it.
        task: the task file name in robot_placement/tasks.
        accel_deg_s2: joint accelerations [deg/s^2], or None for the task's.
        initial_time_s: the paper's time at the initial base [s].
        time_s: the paper's optimized time [s].
        base_mm: the paper's optimized base position [mm].
    """

    label: str
    task: str
    accel_deg_s2: tuple[float, ...] | None
    initial_time_s: float
    time_s: float
    base_mm: tuple[float, ...]


OPTIMIZATIONS = (
    PaperOptimization("2-link, amax (100,100)", "planar2_paper", None, 1.3264, 1.0804, (44.56, 5.23, 0)),
    PaperOptimization("2-link, amax (50,100)", "planar2_paper", (50, 100), 1.3264, 1.1807, (31.87, 1.36, 0)),
    PaperOptimization("S-800, free x y z", "s800_paper", None, 1.547, 1.102, (-1, -160, 730)),
)


def optimization_task(case: PaperOptimization) -> Task:
    """The task of a paper optimization, with its accelerations applied."""
    return case_task(PaperCase(case.label, case.task, (0,) * 6, case.accel_deg_s2, None, (), 0.0))


@dataclass(frozen=True)
class MeasuredCase:
    """A move the paper timed on the FANUC S-800 itself.

    Attributes:
        label: the paper case (a label of ``CASES``) at whose base the move was run.
        measured_s: the time measured on the robot [s].
    """

    label: str
    measured_s: float


MEASURED = (
    MeasuredCase("S-800, base at origin", 1.456),
    MeasuredCase("S-800, optimum (poses in base)", 1.176),
)
FANUC_TASK = "s800_fanuc"  # the paper task timed like the FANUC controller (assumed limits in the file)


def measured_predictions(model_task: str = FANUC_TASK) -> list[dict]:
    """What the paper model and the task ``model_task``'s model predict at the bases the paper measured.

    Returns:
        one dict per :data:`MEASURED` case: ``case``, ``measured`` [s], ``paper_model`` [s]
        (eq. 1-2), ``model`` [s] and ``model_kind``, ``model_error_pct`` against the measurement.
    """
    timed = load_task(task_path(model_task))
    out = []
    for m in MEASURED:
        case = next(c for c in CASES if c.label == m.label)
        paper_ev = evaluate_case(case)
        task = dataclasses.replace(case_task(case), time_model=timed.time_model)
        b = case.base_mm_deg
        ev = evaluate(task, pose_from_mm_deg(b[:3], b[3:]))
        out.append(
            {
                "case": m.label,
                "measured": m.measured_s,
                "paper_model": paper_ev.time,
                "model": ev.time,
                "model_kind": timed.time_model.kind,
                "model_error_pct": 100.0 * (ev.time - m.measured_s) / m.measured_s,
            }
        )
    return out
