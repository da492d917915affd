"""CoBRA base-pose tasks (../shared/benchmarks/cobra-bpo24) as task dicts with the UR10, for the cell tests.

A small reader of its own (goals xyz_m + quat_xyzw, box obstacles with centre, size and quaternion), independent of
the ``import-cobra`` converter, so that the tests check the collision code against the benchmark's own data.
"""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import pinocchio as pin

from robot_placement.poses import pose_to_mm_deg

COBRA = Path(__file__).resolve().parents[1] / "data" / "cobra"  # copies of ../shared/benchmarks/cobra-bpo24
UR10_ACCEL = [90, 90, 120, 180, 180, 180]  # deg/s^2, as robot_placement/tasks/ur10_ceiling.yaml


BOX_TASKS = ("bpo24_edge_oven_hard_6", "bpo24_whitman2020_3g3o_72", "bpo24_whitman2020_5g5o_25")  # the meshes are LFS


def _pose(xyz_m, quat_xyzw) -> dict:
    x, y, z, w = quat_xyzw
    T = pin.SE3(pin.Quaternion(w, x, y, z).normalized().matrix(), np.asarray(xyz_m, dtype=float))
    xyz, wpr = pose_to_mm_deg(T)
    return {"xyz": xyz.tolist(), "wpr": wpr.tolist()}


def cobra_spec(path: Path, collision: dict | None = None, drop_missing_meshes: bool = False) -> dict:
    """A task dict (mm, deg) of a CoBRA JSON with the UR10; the base free in x y z inside the task's region.

    Args:
        drop_missing_meshes: leave out the mesh obstacles the digest marks ``available: false`` (the machine tools'
            STL files are Git-LFS objects not in the copies; ``import-cobra`` does the same), else such a task
            raises ValueError.
    """
    d = json.loads(Path(path).read_text())
    obstacles = []
    for o in d["obstacles"]:
        if drop_missing_meshes and o["type"] == "mesh" and o.get("available") is False:
            continue
        if o["type"] != "box":
            raise ValueError(f"{path}: obstacle {o['id']!r} is a {o['type']}; the box tasks are BOX_TASKS")
        pose = _pose(o["center_xyz"], o["quat_xyzw"])
        obstacles.append({"name": o["id"], "box": {"size": [1000 * s for s in o["size_xyz"]], **pose}})
    region = d["base_region"]
    return {
        "name": d["name"],
        "robot": "ur10",
        "poses": [_pose(g["xyz_m"], g["quat_xyzw"]) for g in d["goals"]],
        "time_model": {"kind": "paper", "accel": UR10_ACCEL},
        "base": {
            "free": ["x", "y", "z"],
            "bounds": {k: [1000 * region[k][0], 1000 * region[k][1]] for k in ("x", "y", "z")},
        },
        "obstacles": obstacles,
        "collision": collision or {},
    }
