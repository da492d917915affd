"""Random bases about a task's own, shared by the compiled-core tests (test_compiled, test_compiled_mixed,
test_compiled_blocks)."""

import numpy as np

from robot_placement.poses import vector_from_pose


def random_bases(task, M: int, seed: int, span: float) -> np.ndarray:
    """M random base vectors about the task's base (x, y, z within +-span [m], a small rotation; planar: x, y, r)."""
    rng = np.random.default_rng(seed)
    X = np.tile(vector_from_pose(task.base), (M, 1))
    if task.planar:
        X[:, :2] += rng.uniform(-span, span, (M, 2))
        X[:, 5] += rng.uniform(-0.5, 0.5, M)
    else:
        X[:, :3] += rng.uniform(-span, span, (M, 3))
        X[:, 3:] += rng.uniform(-0.2, 0.2, (M, 3))
    return X
