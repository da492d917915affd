"""A golden file of the toolkit's numbers, to keep a refactoring bit for bit.

``python scripts/golden.py write FILE`` records, for every shipped task: the JSON of
``evaluate``, ``optimize`` (default method, minimax, global, paper) and ``reproduce``, as the
command line prints it; a 31 x 31 time map; and ``evaluate_many`` at 200 random bases with
``auto``, ``mixed`` and every single branch (times, branches, move times); and the API's
``optimize`` with each method (time, base, branches, evaluations, iterates' times). ``python
scripts/golden.py check FILE`` computes the same and lists every difference (exit 1 if any).

Floats are written with ``repr`` (exact round trip), so equal means bit for bit. The file is a
snapshot of one machine's numbers: compare on the machine that wrote it.
"""

from __future__ import annotations

import contextlib
import io
import json
import sys
import warnings
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parents[1]
TASKS = sorted((ROOT / "robot_placement" / "tasks").glob("*.yaml"))
SLOW = {"panda_floor"}  # damped IK: the evaluations only


def _cli(argv: list[str]):
    from robot_placement.cli import main

    out = io.StringIO()
    with contextlib.redirect_stdout(out), contextlib.redirect_stderr(io.StringIO()):
        code = main(argv)
    text = out.getvalue()
    try:
        return {"exit": code, "json": json.loads(text)}
    except json.JSONDecodeError:
        return {"exit": code, "text": text}


def _arrays(task, name: str) -> dict:
    import robot_placement as rp
    from robot_placement.objective import Evaluator
    from robot_placement.poses import vector_from_pose

    rng = np.random.default_rng(1)
    X = np.tile(vector_from_pose(task.base), (200, 1))
    span = 0.09 if task.planar else 0.3
    X[:, 0] += rng.uniform(-span, span, 200)
    X[:, 1] += rng.uniform(-span, span, 200)
    if not task.planar:
        X[:, 5] += rng.uniform(-0.5, 0.5, 200)
    out = {}
    ev = Evaluator(task)
    for b in ("auto", "mixed", *task.robot.branch_names):
        r = ev.evaluate_many(X, branch=b)
        out[f"many/{b}"] = {
            "time": r.time.tolist(),
            "pose_branches": r.pose_branches.tolist(),
            "move_times": r.move_times.tolist(),
        }
    if name not in SLOW:
        m = rp.time_map(task, n=31, progress=False)
        out["map31"] = {"times": m.times.tolist(), "reachable": m.reachable.tolist()}
        for method in ("minimax", "global", "paper"):
            r = rp.optimize(task, method, seed=0)
            out[f"api/{method}"] = {
                "time": r.optimal.time,
                "base": r.optimal.base_vector.tolist(),
                "pose_branches": list(r.optimal.pose_branches),
                "evaluations": r.evaluations,
                "history_times": r.history_times.tolist(),
            }
    return out


def collect() -> dict:
    from robot_placement.task import load_task

    warnings.simplefilter("ignore")
    data = {"reproduce": _cli(["reproduce", "--json"])}
    for path in TASKS:
        name = path.stem
        rel = str(path.relative_to(ROOT))
        d = {"evaluate": _cli(["evaluate", rel, "--json"])}
        if name not in SLOW:
            d["optimize"] = _cli(["optimize", rel, "--json"])
            for method in ("minimax", "global", "paper"):
                d[f"optimize/{method}"] = _cli(["optimize", rel, "--method", method, "--seed", "0", "--json"])
        d.update(_arrays(load_task(path), name))
        data[name] = d
    return data


VOLATILE = {"wall_time_s", "wall_s", "elapsed_s"}  # clock readings, not numbers of the method


def _diff(a, b, where: str, out: list[str]) -> None:
    if where.rsplit("/", 1)[-1] in VOLATILE:
        return
    if isinstance(a, dict) and isinstance(b, dict):
        for k in sorted(set(a) | set(b)):
            if k not in a or k not in b:
                out.append(f"{where}/{k}: only in {'new' if k not in a else 'golden'}")
            else:
                _diff(a[k], b[k], f"{where}/{k}", out)
    elif isinstance(a, list) and isinstance(b, list) and len(a) == len(b):
        for i, (x, y) in enumerate(zip(a, b, strict=True)):
            _diff(x, y, f"{where}[{i}]", out)
    elif a != b and not (isinstance(a, float) and isinstance(b, float) and np.isnan(a) and np.isnan(b)):
        out.append(f"{where}: golden {a!r}, now {b!r}")


def main(argv: list[str]) -> int:
    if len(argv) != 2 or argv[0] not in ("write", "check"):
        print(__doc__)
        return 2
    sys.path.insert(0, str(ROOT))
    import os

    os.chdir(ROOT)
    data = json.loads(json.dumps(collect()))  # the same float round trip as the file
    if argv[0] == "write":
        Path(argv[1]).write_text(json.dumps(data))
        print(f"wrote {argv[1]}")
        return 0
    diffs: list[str] = []
    _diff(json.loads(Path(argv[1]).read_text()), data, "", diffs)
    for line in diffs[:50]:
        print(line)
    print(f"{len(diffs)} difference(s)")
    return 1 if diffs else 0


if __name__ == "__main__":
    sys.exit(main(sys.argv[1:]))
