"""Reports: evaluations as JSON-ready dicts and as text, in vendor units (mm, deg, s).

Joints are numbered from 1, as on the controller.
"""

from __future__ import annotations

import numpy as np

from ..evaluation.results import Evaluation
from ..poses import DEG, MM, pose_to_mm_deg

GRADIENT_UNITS = ("s/mm", "s/mm", "s/mm", "s/deg", "s/deg", "s/deg")


def _r(x, nd=6):
    return [round(float(v), nd) + 0.0 for v in np.atleast_1d(x)]  # + 0.0 turns -0.0 into 0.0


def gradient_mm_deg(gradient: np.ndarray) -> np.ndarray:
    """A base gradient from [s/m, s/rad] to [s/mm, s/deg]."""
    return np.asarray(gradient) * np.array([MM] * 3 + [DEG] * 3)


def evaluation_notes(ev: Evaluation) -> tuple[str, ...]:
    """The warnings of an evaluation, as sentences for the user (:attr:`Evaluation.notes`)."""
    return ev.notes


def evaluation_to_dict(ev: Evaluation) -> dict:
    """The JSON object of ``robot-placement evaluate --json``.

    ``{"time": s, "branch": name, "base": {"xyz": mm, "wpr": deg}, "moves": [{"from": pose,
    "to": pose, "dq": deg, "joint_times": s, "limiting_joint": j, "time": s}], "gradient": {...}}``,
    poses and joints numbered from 1; ``gradient`` (s/mm, s/deg) only when computed;
    ``ik`` names the IK solver (planar2r, opw, ur, srs, damped);
    ``arm_angles_deg``: the arm angle of each pose [deg] for an ``srs`` arm (optimized with the base);
    ``pose_branches`` for ``branch: mixed``; ``singular_poses`` (from 1) and ``notes``
    only when there is something to say; with ``order: free`` (:func:`order_to_dict`) ``order`` (poses
    from 1, in visiting order), ``order_solver``, ``order_gap`` and ``listed_time`` (s); ``poses``
    (:func:`poses_to_list`) always, and ``collision`` for a task with a cell (:func:`collision_to_dict`).
    """
    xyz, wpr = pose_to_mm_deg(ev.base)
    out = {
        "time": round(ev.time, 9),
        "branch": ev.branch,
        "ik": ev.ik,
        "base": {"xyz": _r(xyz), "wpr": _r(wpr)},
        "moves": [
            {
                "from": m.start + 1,
                "to": m.end + 1,
                "dq": _r(np.rad2deg(m.dq)),
                "joint_times": _r(m.joint_times, 9),
                "limiting_joint": m.limiting_joint + 1,
                "time": round(m.time, 9),
            }
            for m in ev.moves
        ],
    }
    if ev.gradient is not None:
        g = gradient_mm_deg(ev.gradient)
        out["gradient"] = {k: float(f"{v:.9g}") for k, v in zip("xyzwpr", g, strict=True)}
    if ev.branch == "mixed":
        out["pose_branches"] = list(ev.pose_branches)
    if ev.arm_angles is not None:
        out["arm_angles_deg"] = _r(np.rad2deg(ev.arm_angles))
    if ev.singular_poses:
        out["singular_poses"] = [k + 1 for k in ev.singular_poses]
    if ev.notes:
        out["notes"] = list(ev.notes)
    if ev.collision is not None:  # a task with obstacles or self-collision on (docs/collisions.md)
        out.update(collision_to_dict(ev))
    else:  # every evaluation: the configurations the robot is driven to (clearance_mm null without a cell)
        out["poses"] = poses_to_list(ev)
    if ev.order is not None:
        out.update(order_to_dict(ev))
    return out


def order_to_dict(ev: Evaluation) -> dict:
    """The free-order fields of an evaluation's JSON: poses from 1 in visiting order, solver, gap, listed time."""
    return {
        "order": [k + 1 for k in ev.order],
        "order_solver": ev.order_solver,
        "order_gap": round(float(ev.order_gap), 9),
        "listed_time": None if ev.listed_time is None else round(ev.listed_time, 9),
    }


def order_lines(ev: Evaluation) -> list[str]:
    """The free order of an evaluation as text: the order, its solver and gap, the time saved on the listed one."""
    solver = "exact" if ev.order_gap == 0.0 else f"gap to the lower bound {100 * ev.order_gap:.2f} %"
    lines = [f"visiting order: {' '.join(str(k + 1) for k in ev.order)}  ({ev.order_solver}, {solver})"]
    if ev.listed_time is None:
        lines.append("listed order: does not reach every pose at this base")
    else:
        saved = ev.listed_time - ev.time
        pct = 100.0 * saved / ev.listed_time if ev.listed_time > 0 else 0.0
        lines.append(f"listed order {ev.listed_time:.4f} s: {saved:.4f} s saved ({pct:.1f} %)")
    return lines


def poses_to_list(ev: Evaluation) -> list[dict]:
    """``poses`` of an evaluation's JSON: per pose (from 1, as listed) ``q`` (URDF values [deg]), ``branch``,
    ``singular`` and ``clearance_mm`` (the least distance to the cell there [mm]; None without a cell)."""
    c = ev.collision
    q = np.rad2deg(ev.q)  # every joint supported is revolute (robot/loaders.py rejects prismatic ones)
    singular = set(ev.singular_poses)
    return [
        {
            "q": _r(q[k]),
            "branch": ev.pose_branches[k] if ev.pose_branches else ev.branch,
            "singular": k in singular,
            "clearance_mm": None if c is None else round(c.pose_clearance[k] * 1000.0, 6),
        }
        for k in range(len(ev.q))
    ]


def collision_to_dict(ev: Evaluation) -> dict:
    """``poses`` (:func:`poses_to_list`) and ``collision`` of an evaluation."""
    c = ev.collision
    return {
        "poses": poses_to_list(ev),
        "collision": {
            "free": c.free,
            "min_clearance_mm": round(c.min_clearance * 1000.0, 6),
            "closest": list(c.closest),
            "checked": c.checked,
            **({"note": c.note} if c.note else {}),
        },
    }


def collision_text(ev: Evaluation) -> str:
    """The collision checks in words, one line."""
    c = ev.collision
    what = "poses and the moves between them" if c.checked == "paths" else "poses"
    return (
        f"collision-free at the {what}: least clearance {c.min_clearance * 1000:.1f} mm between "
        f"{c.closest[0]!r} and {c.closest[1]!r}"
        + (f" (the task asks for {c.clearance * 1000:.1f} mm)" if c.clearance else "")
        + (f"\nnote: {c.note}" if c.note else "")
    )


def format_evaluation(ev: Evaluation, title: str = "", free: tuple[str, ...] | None = None) -> str:
    """Human-readable summary of an evaluation: dq [deg] and t_i [s] per move, the gradient [s/mm, s/deg].

    Args:
        free: the base DOFs the gradient is printed for (the task's free ones); None for all six.
    """
    xyz, wpr = (np.asarray(_r(v, 4)) for v in pose_to_mm_deg(ev.base))
    nv = ev.q.shape[1]
    lines = []
    if title:
        lines.append(title)
    lines.append(
        f"base  xyz = ({', '.join(f'{v:.2f}' for v in xyz)}) mm   "
        f"wpr = ({', '.join(f'{v:.2f}' for v in wpr)}) deg   branch {ev.branch}"
    )
    head = "move          " + "".join(f"{'J' + str(i + 1):>9}" for i in range(nv)) + "   time [s]  limit"
    head += "   (dq [deg], t_i [s])"
    lines.append(head)
    for m in ev.moves:
        dq = "".join(f"{v:9.2f}" for v in np.rad2deg(m.dq))
        lines.append(f"{m.start + 1:>3}->{m.end + 1:<3}  dq " + dq + f"   {m.time:8.4f}  J{m.limiting_joint + 1}")
        ts = "".join(f"{v:9.4f}" for v in m.joint_times)
        lines.append("        t_i " + ts)
    lines.append(f"task time {ev.time:.4f} s")
    overhead = getattr(ev.time_model, "move_overhead_s", 0.0) if ev.time_model is not None else 0.0
    if overhead:
        lines.append(f"(each move time is the slowest t_i plus the {ev.time_model.kind} filter's {overhead:.3f} s)")
    if ev.branch == "mixed":
        lines.append("pose branches: " + ", ".join(f"{k + 1}: {b}" for k, b in enumerate(ev.pose_branches)))
    if ev.arm_angles is not None:
        angles = ", ".join(f"{k + 1}: {v:.2f}" for k, v in enumerate(np.rad2deg(ev.arm_angles)))
        lines.append(f"arm angles [deg] (optimized): {angles}")
    if ev.order is not None:
        lines += order_lines(ev)
    lines += [f"note: {n}" for n in ev.notes]
    if ev.collision is not None:
        lines.append(collision_text(ev))
    if ev.gradient is not None:
        g = gradient_mm_deg(ev.gradient)
        parts = [
            f"{k}: {v:.4g} {u}"
            for k, v, u in zip("xyzwpr", g, GRADIENT_UNITS, strict=True)
            if free is None or k in free
        ]
        lines.append("gradient  " + "  ".join(parts))
    return "\n".join(lines)


def optimization_to_dict(result) -> dict:
    """The JSON object of ``robot-placement optimize --json`` (``order``: the optimum's, with ``order: free``).

    ``requested_method`` (``auto``) only when it differs from ``method`` (the method run);
    ``notes`` only when there is something to say.
    """
    out = {
        "method": result.method,
        "initial": None if result.initial is None else evaluation_to_dict(result.initial),
        "optimal": evaluation_to_dict(result.optimal),
        "improvement_pct": None if result.improvement_pct is None else round(result.improvement_pct, 6),
        "branch": result.branch,
        "iterations": result.iterations,
        "evaluations": result.evaluations,
        "gradient_evaluations": result.gradient_evaluations,
        "wall_time_s": round(result.wall_time_s, 6),
        "message": result.message,
        "local_optima": [evaluation_to_dict(e) for e in result.local_optima],
        **({} if getattr(result, "robustness", None) is None else {"robustness": result.robustness.to_dict()}),
    }
    requested = getattr(result, "requested_method", None)
    if requested and requested != result.method:
        out["requested_method"] = requested
    if getattr(result, "notes", ()):
        out["notes"] = list(result.notes)
    if result.optimal.order is not None:
        out["order"] = [k + 1 for k in result.optimal.order]
    return out


def faster(pct: float) -> str:
    """The gain of an optimization in words, e.g. ``36.2 % faster`` (pct: 100 (t0 - t) / t0)."""
    return f"{pct:.1f} % faster"


def change_text(result) -> str:
    """The optimization's effect in one phrase: ``1.5475 s -> 0.9877 s (36.2 % faster)``."""
    if result.initial is None:
        return f"the initial base reaches no solution -> {result.optimal.time:.4f} s"
    return f"{result.initial.time:.4f} s -> {result.optimal.time:.4f} s ({faster(result.improvement_pct)})"


def format_optimization(result, title: str = "") -> str:
    """Human-readable summary of an optimization."""
    lines = [title] if title else []
    change = change_text(result)
    requested = getattr(result, "requested_method", None)
    method = f"{requested} ({result.method})" if requested and requested != result.method else result.method
    lines.append(
        f"method {method}: {change}, {result.iterations} iterations, "
        f"{result.evaluations} evaluations, {result.wall_time_s:.3f} s ({result.message})"
    )
    free = None if getattr(result, "task", None) is None else result.task.free
    if result.initial is not None:
        lines.append(format_evaluation(result.initial, "initial", free))
    lines.append(format_evaluation(result.optimal, "optimal", free))
    if len(result.local_optima) > 1:
        lines.append("local optima:")
        for e in result.local_optima:
            xyz, wpr = pose_to_mm_deg(e.base)
            lines.append(
                f"  {e.time:.4f} s  xyz = ({', '.join(f'{v:.1f}' for v in xyz)}) mm  "
                f"wpr = ({', '.join(f'{v + 0.0:.1f}' for v in wpr)}) deg  {e.branch}"
            )
    lines += [f"note: {n}" for n in getattr(result, "notes", ())]
    if getattr(result, "robustness", None) is not None:
        lines.append(result.robustness.text())
    return "\n".join(lines)
