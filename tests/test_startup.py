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


def test_import_loads_neither_numpy_nor_pinocchio():
    """The public names load their modules on first access (PEP 562): the import alone is the interpreter's."""
    assert _loaded_after("import robot_placement", ("numpy", "pinocchio", "robot_placement.evaluation")) == []
    assert _loaded_after("import robot_placement as rp\nrp.Task", ("numpy", "pinocchio")) == ["numpy", "pinocchio"]


def test_public_names_resolve_as_before():
    """Every name of ``__all__`` is in ``dir`` and is its module's object; ``rp.optimize`` stays the function."""
    code = (
        "import robot_placement as rp, robot_placement.optimize, inspect\n"
        "import robot_placement.evaluation as ev\nfrom robot_placement.optimize import api\n"
        "assert set(rp.__all__) <= set(dir(rp))\n"
        "assert rp.evaluate is ev.evaluate and rp.optimize is api.optimize and inspect.isfunction(rp.optimize)\n"
        "assert all(getattr(rp, n) is not None for n in rp.__all__)\n"
        "assert rp.evaluation is ev\n"
        "try:\n    rp.no_such_name\nexcept AttributeError as e:\n    print(e)\n"
    )
    env = {**os.environ, "PYTHONPATH": str(ROOT)}
    out = subprocess.run([sys.executable, "-c", code], check=True, capture_output=True, text=True, env=env)
    assert out.stdout.strip() == "module 'robot_placement' has no attribute 'no_such_name'"
