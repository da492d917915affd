"""Every shipped task's 3D view (issue 21): a page of at most 2.5 MB, its first frame in seconds.

The pages are those of ``export_html`` for the task animated between two bases: the initial one
(the ghost) and one moved inside ``base.bounds`` (the robot), with the glide between them, as an
optimization result draws it (:func:`_result`; an optimizer's run would take minutes for the
Panda's damped IK). Their size is mostly the meshes (robot and ghost) and the task's animation.

Measured at a load average of 1 on 2 cores (chromium's start included, a screenshot at 600 ms of
virtual time, pages of ``optimize(task, "minimax")``): UR10 4.9 s (2.12 MB), S-800 2.8 s (1.23 MB),
UR5 3.8 s (2.12 MB), ABB 4.6 s (1.65 MB), planar 3.1 s (1.06 MB); the Panda took 13.4 s for 3.31 MB
before its meshes were thinned to the view's triangle budget (views/mesh_lod.py), 1.9 MB after. On a
loaded machine (load average 12-18 on the same 2 cores) the times grow three- to fourfold: the bound
on the first frame is generous, the size's is not (bytes do not depend on the load).
"""

import os
import time

import numpy as np
import pytest

import robot_placement as rp
from robot_placement.optimize.problem import OptimizationResult
from robot_placement.paper import task_path
from robot_placement.poses import BASE_DOFS, pose_from_vector

from .. import browser

SHIPPED = sorted(p.stem for p in (task_path("s800_paper").parent).glob("*.yaml"))
MAX_BYTES = 2.5e6
FIRST_FRAME_S = 60.0  # 10 s on an idle machine (issue 21), times the slowdown of a loaded CI runner
GLIDE = 5  # bases on the path from the initial base to the other one


def _moved(task) -> np.ndarray:
    """A base vector inside ``base.bounds``: each bounded free DOF a quarter of the way to its upper bound."""
    x = rp.evaluate(task).base_vector.copy()
    for dof, (_, hi) in task.bounds.items():
        i = BASE_DOFS.index(dof)
        x[i] += 0.25 * (hi - x[i])
    return x


def _result(task) -> OptimizationResult:
    """The initial base and the moved one as an optimization result (the glide: GLIDE bases between them)."""
    initial = rp.evaluate(task)
    x1 = _moved(task)
    try:
        optimal = rp.evaluate(task, pose_from_vector(x1))
    except rp.UnreachableError:
        optimal, x1 = initial, initial.base_vector
    history = initial.base_vector + np.linspace(0.0, 1.0, GLIDE)[:, None] * (x1 - initial.base_vector)
    return OptimizationResult(
        method="minimax",
        initial=initial,
        optimal=optimal,
        base=optimal.base,
        improvement_pct=100.0 * (initial.time - optimal.time) / initial.time,
        branch=optimal.branch,
        iterations=GLIDE,
        evaluations=GLIDE,
        gradient_evaluations=0,
        wall_time_s=0.0,
        history=history,
        history_times=np.full(GLIDE, optimal.time),
        local_optima=(optimal,),
        message="two bases",
        task=task,
    )


@pytest.fixture(scope="module")
def pages(tmp_path_factory):
    from robot_placement.viz import export_html

    out = tmp_path_factory.mktemp("pages")
    return {name: export_html(_result(rp.load_task(task_path(name))), out / f"{name}.html") for name in SHIPPED}


@pytest.mark.parametrize("name", SHIPPED)
def test_page_size(pages, name):
    size = os.path.getsize(pages[name])
    assert size <= MAX_BYTES, f"{name}: {size / 1e6:.2f} MB"


def test_panda_view_draws_its_first_frame(pages, tmp_path):
    # the Panda's page is the heaviest of the shipped tasks' (the UR10's: test_ur10_first_frame.py)
    browser.chromium()
    t0 = time.perf_counter()
    img = browser.screenshot(pages["panda_floor"], tmp_path / "panda.png", 600)
    seconds = time.perf_counter() - t0
    assert seconds < FIRST_FRAME_S, f"{seconds:.1f} s to the first frame (load {os.getloadavg()[0]:.1f})"
    assert browser.ghost_blue(img).sum() > 500, "the ghost is not in the picture"
