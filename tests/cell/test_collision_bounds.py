"""The collision pre-test is conservative: it never proves free a configuration coal finds colliding or too close."""

from __future__ import annotations

import dataclasses

import numpy as np
import pytest

from robot_placement.collision import cell_of
from robot_placement.collision_bounds import link_bounds, proven_free
from robot_placement.task import task_from_dict

from .cobra_tasks import COBRA, cobra_spec

pytest.importorskip("numba")


@pytest.mark.parametrize("clearance_mm", [0.0, 30.0])
def test_proven_free_configurations_are_free_in_coal(clearance_mm):
    task = task_from_dict(
        cobra_spec(COBRA / "bpo24_whitman2020_3g3o_72.json", {"self": True, "clearance_mm": clearance_mm})
    )
    cell = cell_of(task)
    bounds = link_bounds(cell)
    rng = np.random.default_rng(3)
    K = 3000
    X = np.zeros((K, 6))
    X[:, :3] = rng.uniform(-1.0, 1.0, (K, 3))
    U = rng.uniform(-np.pi, np.pi, (K, 6))
    every = dataclasses.replace(bounds, pair_tight=bounds.pair_tight[:0])  # the bounds' own pairs only
    proven = proven_free(cell, every, X, U)
    cell.pretest = False
    hit = cell.collides(X, U)
    assert 0.1 < proven.mean() and hit.mean() > 0.1  # the test sees both kinds
    tight = {tuple(p) for p in bounds.pair_tight.tolist()}
    decided = np.array([tuple(p) not in tight for p in cell.pairs])  # the pairs the bounds decide
    d = np.array([cell.distances(X[k], U[k])[0][decided] for k in np.nonzero(proven)[0][:300]])
    assert d.min() >= cell.options.clearance  # coal's distance of each pair, directly
    # the cell's answer with the pre-test equals coal's
    cell.pretest = True
    np.testing.assert_array_equal(cell.collides(X, U), hit)
