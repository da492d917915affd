"""The HTML report of an optimization: one self-contained page (``robot-placement report``).

:func:`write_report` writes ``index.html`` with the task, the initial and the
optimal base side by side (times, gain, per move the joint motions and the
per-joint times with the limiting joint marked), the time map through the
optimum with the optimizer's path, the map of the joint limiting the longest
move, per-joint time bars, the convergence, the animated 3D view and the cost
of the search. Images are embedded as base64 PNG and the 3D view as an iframe
``srcdoc``: the page needs no other file and no network. Values are shown in
mm, deg and s.
"""

from __future__ import annotations

import base64
import html
import io
import sys
from pathlib import Path

import numpy as np

from ..maps import branch_label, time_map
from ..poses import BASE_DOFS, DEG, dof_unit, dof_unit_name, pose_from_mm_deg, pose_to_mm_deg
from ..task import Task
from .cell_view import cell_section
from .plots import plot_convergence, plot_joint_time_heatmap, plot_limiting_joint_map, plot_time_map
from .report import faster, order_lines
from .robustness_view import robustness_section
from .viz import iframe_srcdoc, scene_html

MAP_N = 61  # grid points per axis of the report's maps
STYLE = """
body { font-family: system-ui, sans-serif; max-width: 1100px; margin: 1.5em auto; padding: 0 1em; color: #222; }
h1 { font-size: 1.5em; } h2 { font-size: 1.2em; margin-top: 1.8em; border-bottom: 1px solid #ddd; }
table { border-collapse: collapse; margin: 0.5em 0; font-size: 0.9em; }
th, td { border: 1px solid #ccc; padding: 0.25em 0.6em; text-align: right; }
th { background: #f2f2f2; } td.l, th.l { text-align: left; }
td.limit { background: #ffd27f; font-weight: bold; }
.headline { font-size: 1.25em; margin: 0.6em 0; } .gain { color: #0a7d28; font-weight: bold; }
img { max-width: 100%; } .figs { display: flex; flex-wrap: wrap; gap: 1em; } .figs img { max-width: 520px; }
code { background: #f4f4f4; padding: 0.1em 0.3em; } .muted { color: #666; font-size: 0.9em; }
"""


def _png(fig) -> str:
    """A matplotlib figure as a data URI (the figure is closed)."""
    import matplotlib.pyplot as plt

    buf = io.BytesIO()
    fig.savefig(buf, format="png", dpi=100, bbox_inches="tight")
    plt.close(fig)
    return "data:image/png;base64," + base64.b64encode(buf.getvalue()).decode("ascii")


def _img(fig, alt: str) -> str:
    return f'<img src="{_png(fig)}" alt="{html.escape(alt)}">'


def _f(v, nd: int = 2) -> str:
    return f"{float(v) + 0.0:.{nd}f}"


def _table(head: list[str], rows: list[list[str]], left: int = 1) -> str:
    """An HTML table; cells are already escaped HTML; the first ``left`` columns are left-aligned."""
    th = "".join(f'<th class="l">{h}</th>' if i < left else f"<th>{h}</th>" for i, h in enumerate(head))
    body = []
    for row in rows:
        cells = []
        for i, c in enumerate(row):
            cls = ' class="l"' if i < left else ""
            if c.startswith("<td"):
                cells.append(c)
            else:
                cells.append(f"<td{cls}>{c}</td>")
        body.append("<tr>" + "".join(cells) + "</tr>")
    return f"<table><tr>{th}</tr>" + "".join(body) + "</table>"


def _task_section(task: Task) -> str:
    robot = task.robot
    rows = []
    given = getattr(task, "given_wpr", None)
    for k, pose in enumerate(task.poses):
        xyz, wpr = pose_to_mm_deg(pose)
        if given is not None and len(given) == len(task.poses):
            # the user's angles, not an equivalent triple (at p = +-90 deg there are many), while they
            # still give this pose's rotation (a task copied with other poses keeps the old angles)
            R = pose_from_mm_deg([0.0, 0.0, 0.0], given[k]).rotation
            if np.allclose(R, pose.rotation, atol=1e-9):
                wpr = given[k]
        rows.append([str(k + 1)] + [_f(v) for v in xyz] + [_f(v) for v in wpr])
    poses = _table(["pose", "x [mm]", "y [mm]", "z [mm]", "w [deg]", "p [deg]", "r [deg]"], rows)
    tm = task.time_model
    accel = ", ".join(f"J{i + 1} {_f(a / DEG, 1)}" for i, a in enumerate(tm.accel))
    bounds = ", ".join(
        f"{d}: {_f(lo / dof_unit(d), 1)} .. {_f(hi / dof_unit(d), 1)} {dof_unit_name(d)}"
        for d, (lo, hi) in task.bounds.items()
    )
    items = [
        ("robot", f"{robot.name} ({robot.nv} joints, tip {robot.tip}, IK {robot.ik_name})"),
        ("time model", _time_model_text(tm, accel)),
        ("moves", f"{len(task.poses) - (0 if task.cycle else 1)} ({'a cycle' if task.cycle else 'open'})"),
        ("IK branch", task.branch),
        ("free base DOFs", " ".join(task.free)),
        ("base bounds", bounds or "none"),
    ]
    li = "".join(f"<li><b>{html.escape(k)}</b>: {html.escape(v)}</li>" for k, v in items)
    return f"<h2>Task</h2><ul>{li}</ul>{poses}"


def _base_rows(result) -> str:
    head = ["", "x [mm]", "y [mm]", "z [mm]", "w [deg]", "p [deg]", "r [deg]", "branch", "task time [s]", "gain"]
    rows = []
    for label, ev in (("initial", result.initial), ("optimal", result.optimal)):
        if ev is None:
            rows.append([label] + ["-"] * 6 + ["-", "unreachable", ""])
            continue
        xyz, wpr = pose_to_mm_deg(ev.base)
        gain = "" if label == "initial" or result.improvement_pct is None else f"{result.improvement_pct:.1f} %"
        rows.append([label] + [_f(v) for v in xyz] + [_f(v) for v in wpr] + [html.escape(ev.branch), _f(ev.time, 4),
                    gain])  # fmt: skip
    return _table(head, rows)


def _moves_table(ev, label: str) -> str:
    nv = ev.q.shape[1]
    head = ["move", "", *[f"J{i + 1}" for i in range(nv)], "time [s]", "limit"]
    rows = []
    for m in ev.moves:
        name = f"{m.start + 1} &rarr; {m.end + 1}"
        dq = [
            f'<td class="limit">{_f(v)}</td>' if i == m.limiting_joint else _f(v)
            for i, v in enumerate(np.rad2deg(m.dq))
        ]
        ts = [
            f'<td class="limit">{_f(v, 4)}</td>' if i == m.limiting_joint else _f(v, 4)
            for i, v in enumerate(m.joint_times)
        ]
        rows.append([name, "dq [deg]", *dq, _f(m.time, 4), f"J{m.limiting_joint + 1}"])
        rows.append(["", "t<sub>i</sub> [s]", *ts, "", ""])
    return f"<h3>{html.escape(label)}</h3>" + _table(head, rows, left=2)


def _map_axes(task: Task) -> tuple[str, str] | None:
    """The two DOFs of the report's maps: the first two free DOFs with bounds, else None."""
    dofs = [d for d in task.free if d in task.bounds]
    if len(dofs) < 2:
        dofs += [d for d in BASE_DOFS if d in task.bounds and d not in dofs]
    return (dofs[0], dofs[1]) if len(dofs) >= 2 else None


def _figures(task: Task, result, n: int) -> str:
    import matplotlib

    if "matplotlib.pyplot" not in sys.modules:
        matplotlib.use("Agg")  # files only: no display is needed
    parts = []
    axes = _map_axes(task)
    if axes is None:
        parts.append("<p class='muted'>No map: the task bounds fewer than two base DOFs.</p>")
    else:
        tmap = time_map(task, axes, n=n, base=result.base, progress=False)  # the task's branch, as `map` draws
        parts.append("<h2>Time map through the optimum</h2><div class='figs'>")
        parts.append(_img(plot_time_map(tmap, result), "time map"))
        parts.append(_img(plot_limiting_joint_map(task, tmap, result), "limiting joint map"))
        parts.append(
            f"</div><p class='muted'>{n} x {n} grid over base {axes[0]}-{axes[1]}, the other DOFs at the optimum, "
            f"branch {html.escape(branch_label(tmap.branch))}; {100 * tmap.reachable.mean():.0f} % of it reachable.</p>"
        )
    parts.append("<h2>Joint times and convergence</h2><div class='figs'>")
    parts.append(_img(plot_joint_time_heatmap(result.initial, result.optimal), "joint times"))
    parts.append(_img(plot_convergence(result), "convergence"))
    parts.append("</div>")
    return "".join(parts)


def report_html(task: Task, result, command: str | None = None, n: int = MAP_N, view: bool = True) -> str:
    """The report page as a string (see :func:`write_report`)."""
    from .. import __version__

    opt, init = result.optimal, result.initial
    title = f"Robot placement: {task.name or task.robot.name}"
    if init is None:
        headline = f"The initial base reaches no solution; the optimum takes {opt.time:.4f} s."
    else:
        headline = (
            f"Task time {init.time:.4f} s &rarr; <b>{opt.time:.4f} s</b>: "
            f"<span class='gain'>{faster(result.improvement_pct)}</span> with the base moved."
        )
    out = [
        "<!DOCTYPE html><html lang='en'><head><meta charset='utf-8'>",
        f"<title>{html.escape(title)}</title><style>{STYLE}</style></head><body>",
        f"<h1>{html.escape(title)}</h1><p class='headline'>{headline}</p>",
        _task_section(task),
        "<h2>Initial and optimal base</h2>",
        _base_rows(result),
    ]
    if init is not None:
        out.append(_moves_table(init, "initial base: joint motion and per-joint times (limiting joint marked)"))
    out.append(_moves_table(opt, "optimal base: joint motion and per-joint times (limiting joint marked)"))
    if opt.order is not None:  # order: free (docs/order.md)
        out.append("<h2>Visiting order</h2><p>" + "<br>".join(html.escape(t) for t in order_lines(opt)) + "</p>")
    out.append(cell_section(task, result, lambda head, rows: _table(head, rows, left=3)))  # "" without a cell
    out.append(_figures(task, result, n))
    out.append(robustness_section(task, result, _img))
    if view:
        out.append(
            "<h2>3D view</h2><p class='muted'>The base glides along the optimizer's iterates, then the task plays "
            "in real time at the optimal base (colour) and the initial base (ghost). Drag to orbit; "
            "<i>Open Controls</i> &rarr; Animations to replay.</p>"
        )
        out.append(f"<div id='view'>{iframe_srcdoc(scene_html(task, result), 520)}</div>")
    search = (
        f"method <b>{html.escape(result.method)}</b>: {result.iterations} iterations, {result.evaluations} "
        f"evaluations ({result.gradient_evaluations} with the gradient), {result.wall_time_s:.3f} s wall time; "
        f"{html.escape(result.message)}"
    )
    out.append(f"<h2>Search</h2><p>{search}</p>")
    cmd = html.escape(command) if command else "(Python API)"
    out.append(f"<p class='muted'>robot_placement {__version__}; produced by <code>{cmd}</code></p>")
    out.append("</body></html>")
    return "\n".join(out)


def write_report(task: Task, result, out_dir, command: str | None = None, n: int = MAP_N, view: bool = True) -> Path:
    """Write the report of an optimization as ``out_dir/index.html`` (one self-contained file).

    Args:
        task: the task optimized.
        result: its ``OptimizationResult``.
        out_dir: the folder to write into (created if missing).
        command: the command that produced it, shown at the bottom.
        n: grid points per axis of the maps.
        view: embed the animated 3D view (starts and stops a meshcat server).

    Returns:
        the path of ``index.html``.
    """
    out = Path(out_dir)
    out.mkdir(parents=True, exist_ok=True)
    path = out / "index.html"
    path.write_text(report_html(task, result, command, n, view), encoding="utf-8")
    return path


def _time_model_text(tm, accel: str) -> str:
    """The time model and its parameters in vendor units (deg/s^2, deg/s, deg/s^3, s)."""
    parts = [f"joint accelerations [deg/s²]: {accel}"]
    for name, unit in (("velocity", "deg/s"), ("jerk", "deg/s³")):
        values = getattr(tm, name, None)
        if values is not None:
            parts.append(f"{name} [{unit}]: " + ", ".join(f"J{i + 1} {_f(v / DEG, 1)}" for i, v in enumerate(values)))
    for name in ("filter_s", "min_accel_time_s"):
        value = getattr(tm, name, None)
        if value:
            parts.append(f"{name}: {_f(value, 3)} s")
    what = {
        "paper": "eq. 1-2",
        "trapezoid": "accel and velocity limits",
        "fanuc": "trapezoid, min accel time, filter",
        "ruckig": "jerk-limited, ruckig",
    }.get(tm.kind, "")
    return f"{tm.kind} ({what}); " + "; ".join(parts)
