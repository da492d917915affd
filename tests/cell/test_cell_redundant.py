"""A redundant (7-axis) arm in a cell: the arm angles are polished off the redundancy grid, so the configurations
finally chosen are checked again (before, mixed skipped that check and returned a colliding configuration)."""

from __future__ import annotations

import dataclasses

import numpy as np
import pytest

import robot_placement as rp
from robot_placement.collision import CollisionError
from robot_placement.obstacles import parse_obstacles
from robot_placement.poses import pose_from_vector

from ..evaluation.test_redundancy import _cycle
from .test_collision import _direct


@pytest.mark.parametrize("branch", ["auto", "mixed"])
def test_no_colliding_configuration_after_the_arm_angle_polish(branch):
    """A ball at the elbow of pose 2 at the obstacle-free optimum: whatever is returned is free (coal directly),
    never faster than without the ball; auto finds a free branch there."""
    task = _cycle("kuka_lbr_iiwa_14_r820")
    x_b = np.array([0.01, -0.005, 0.0, 0.0, 0.0, 0.02])
    free = rp.evaluate(task, pose_from_vector(x_b))
    elbow = pose_from_vector(x_b).act(task.robot.chain.frames(free.q[1]).p[3])  # joint 4's origin, world [m]
    ball = {"name": "ball", "sphere": {"radius": 40, "xyz": (1000 * elbow).tolist()}}
    cell_task = dataclasses.replace(task, obstacles=tuple(parse_obstacles([ball])), branch=branch)
    assert _direct(cell_task, x_b, free.q[1])  # the obstacle-free choice collides
    batch = rp.evaluate_many(cell_task, x_b[None])
    try:
        ev = rp.evaluate(cell_task, pose_from_vector(x_b))
    except CollisionError:
        assert branch != "auto" and batch.collides[0] and batch.status[0] == "collides"
        return
    assert ev.collision.free and ev.time >= free.time * (1 - 1e-12)
    assert not any(_direct(cell_task, x_b, q) for q in ev.q)
    assert batch.reachable[0] and batch.time[0] == pytest.approx(ev.time, rel=1e-9)
