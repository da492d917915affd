"""A base's status in a batch: reachable, unreachable, collides or joint limit, as the one-base evaluation says."""

from __future__ import annotations

import dataclasses
from pathlib import Path

import numpy as np
import pytest

from robot_placement import evaluate, evaluate_many, load_task
from robot_placement.exceptions import UnreachableError
from robot_placement.poses import pose_from_vector, vector_from_pose
from robot_placement.task import task_from_dict

from .cobra_tasks import COBRA, cobra_spec

TASKS = Path(__file__).resolve().parents[2] / "robot_placement" / "tasks"
REASON = {"unreachable": "out of reach", "joint limit": "outside joint limits", "collides": "collides"}


def _reason(task, x: np.ndarray, branch: str) -> str:
    try:
        evaluate(dataclasses.replace(task, branch=branch), pose_from_vector(x))
    except UnreachableError as e:
        return e.reason
    return "reachable"


def _check(task, X: np.ndarray, branch: str, at_most: int = 8) -> set:
    status = evaluate_many(task, X, branch=branch).status
    for s in set(status):
        for m in np.nonzero(status == s)[0][:at_most]:
            assert _reason(task, X[m], branch) == REASON.get(s, s), (branch, s, m)
    return set(status)


@pytest.mark.parametrize("branch", ["auto", "mixed", "sp-ep-wp"])
def test_joint_limit_apart_from_unreachable(branch):
    task = load_task(TASKS / "abb_irb2400_floor.yaml")
    rng = np.random.default_rng(0)
    X = vector_from_pose(task.base) + rng.uniform(-0.8, 0.8, (300, 6)) * [1, 1, 1, 0.5, 0.5, 0.5]
    assert {"joint limit", "unreachable"} <= _check(task, X, branch)


def test_collides_apart_from_joint_limit():
    task = task_from_dict(cobra_spec(COBRA / "bpo24_edge_oven_hard_6.json"))
    g = np.linspace(-1, 1, 7)
    X = np.zeros((len(g) ** 3, 6))
    X[:, :3] = np.stack(np.meshgrid(g, g, g, indexing="ij"), -1).reshape(-1, 3)
    assert "collides" in _check(task, X, "auto", at_most=3)
