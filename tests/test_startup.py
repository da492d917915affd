"""Start-up: importing the package loads none of the heavy optional modules."""

import os
import subprocess
import sys
from pathlib import Path

import pytest

HEAVY = ("scipy.stats", "matplotlib", "numba", "meshcat")
# loaded when a task or robot is read, a file written or a cluster started, not by the import (a third of its cost)
LATER = ("yaml", "xml.etree.ElementTree", "importlib.resources", "tempfile", "logging", "uuid")
ROOT = Path(__file__).resolve().parents[1]


def _loaded_after(code: str, modules: tuple[str, ...] = HEAVY) -> list[str]:
    """The ``modules`` in sys.modules of a fresh interpreter after running ``code``."""
    probe = f"{code}\nimport sys\nprint(' '.join(m for m in {modules!r} if m in sys.modules))"
    env = {**os.environ, "PYTHONPATH": str(ROOT)}
    out = subprocess.run([sys.executable, "-c", probe], check=True, capture_output=True, text=True, env=env)
    return out.stdout.split()


def test_import_loads_no_heavy_module():
    assert _loaded_after("import robot_placement") == []


def test_import_defers_file_modules():
    """PyYAML, ElementTree, importlib.resources, tempfile, logging and uuid wait for their first use."""
    assert _loaded_after("import robot_placement", HEAVY + LATER) == []


@pytest.mark.parametrize("name", ["s800_paper", "ur5_cycle"])
def test_one_evaluation_loads_no_heavy_module(name):
    """A single-base evaluation (what the CLI's evaluate does) stays on numpy: no numba compile or load."""
    path = str(ROOT / "robot_placement" / "tasks" / f"{name}.yaml")
    code = f"import robot_placement as rp\nrp.evaluate(rp.load_task({path!r}))"
    assert _loaded_after(code) == []


def test_halton_points_equal_scipy():
    """The damped IK's seed points are scipy's unscrambled Halton points, bit for bit (scipy imported here only)."""
    import numpy as np
    from scipy.stats import qmc

    from robot_placement.ik.damped import halton_points

    for d in (1, 2, 6, 7):
        np.testing.assert_array_equal(halton_points(d, 2049), qmc.Halton(d=d, scramble=False).random(2049))
