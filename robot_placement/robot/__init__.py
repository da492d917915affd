"""Robots: a Pinocchio model of a serial arm, its tip frame, and the data a URDF cannot hold.

A robot is loaded from a name or a URDF path with :func:`load_robot`. One module per job:

* :mod:`.model`: :class:`RobotModel`, the Pinocchio model with its tip, limits, controller map
  and branch tests (no solver);
* :mod:`.robot`: :class:`Robot`, the model with its IK solver (cached);
* :mod:`.branches`: the branch sign tests; :mod:`.urdf`: URDF checks, the chain, meshes;
* :mod:`.data_file`: robot data files and controller options; :mod:`.loaders`: :func:`load_robot`.
"""

from __future__ import annotations

from ..exceptions import MeshNotFoundWarning, RobotDataMissingError
from .branches import DEGENERATE_TEST, BranchTest, default_branch_tests
from .data_file import BUILTIN, data_dir, j2_j3_matrix
from .loaders import load_robot
from .model import RobotModel
from .robot import Robot
from .urdf import frame_names, package_search_dirs, resolve_mesh

__all__ = [
    "BUILTIN",
    "DEGENERATE_TEST",
    "BranchTest",
    "MeshNotFoundWarning",
    "Robot",
    "RobotDataMissingError",
    "RobotModel",
    "data_dir",
    "default_branch_tests",
    "frame_names",
    "j2_j3_matrix",
    "load_robot",
    "package_search_dirs",
    "resolve_mesh",
]
