"""The UR10's 3D view in headless chromium (issue 21): its first frame in seconds, not minutes.

Measured 12 s to a screenshot at 600 ms of virtual time (13.6 s at 4200 ms; the S-800's 9.6 s) with
the machine's load average near 12 on 2 cores, chromium's start included. The bound is generous
(a loaded CI machine); a heavier page once took over 8 minutes.
"""

import os
import time

import robot_placement as rp
from robot_placement.optimize import optimize
from robot_placement.paper import task_path

from .. import browser

BOUND_S = 90.0


def test_ur10_view_draws_its_first_frame_quickly(tmp_path):
    from robot_placement.viz import export_html

    browser.chromium()
    task = rp.load_task(task_path("ur10_ceiling"))
    page = export_html(optimize(task, "minimax"), tmp_path / "ur10.html")
    t0 = time.perf_counter()
    img = browser.screenshot(page, tmp_path / "ur10.png", 600)
    seconds = time.perf_counter() - t0
    load = os.getloadavg()[0]
    assert seconds < BOUND_S, f"{seconds:.1f} s to the first frame (load {load:.1f})"
    assert browser.ghost_blue(img).sum() > 500, "the ghost is not in the picture"
    grey = (abs(img[..., 0] - img[..., 1]) < 0.03) & (abs(img[..., 1] - img[..., 2]) < 0.03)
    grey &= (img[..., 0] > 0.55) & (img[..., 0] < 0.85)  # the UR10's grey links: lighter above, the floor grid below
    top = grey[: int(0.45 * len(grey))]  # the robot hangs from the ceiling: above the floor's grid
    assert top.sum() > 1500, f"the robot is not in the picture ({top.sum()} grey pixels)"
