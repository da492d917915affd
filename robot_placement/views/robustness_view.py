"""The report's robustness section: the certified worst case, the events, and a small map with the tolerance box."""

from __future__ import annotations

import html

import numpy as np

from ..poses import BASE_DOFS, dof_unit, dof_unit_name
from ..robustness import SCAN_RANGE, Program, base_status, event_words, program_time, tolerance_text

MAP_N = 41  # grid points per axis of the small map


def robustness_grid(task, result, axes: tuple[str, str], n: int = MAP_N):
    """The program's time on an n x n grid of two DOFs around the optimum, ``SCAN_RANGE`` tolerances each way.

    Returns:
        (u (n,), v (n,) [m or rad], times (n, n) [s], inf where a pose is not usable with the program).
    """
    rb = result.robustness
    prog = Program(task, result.optimal)
    x = np.asarray(rb.base, float)
    ia, ib = (BASE_DOFS.index(a) for a in axes)
    half = [
        SCAN_RANGE * (rb.tolerance[i] if rb.tolerance[i] > 0 else dof_unit(a))
        for i, a in zip((ia, ib), axes, strict=True)
    ]
    u = x[ia] + np.linspace(-half[0], half[0], n)
    v = x[ib] + np.linspace(-half[1], half[1], n)
    U, V = np.meshgrid(u, v)
    X = np.tile(x, (U.size, 1))
    X[:, ia], X[:, ib] = U.ravel(), V.ravel()
    P = prog.at(X, jacobians=False)
    code, _, _ = base_status(prog, P)
    t = np.where(code == 0, program_time(prog, P), np.inf)
    return u, v, t.reshape(n, n)


def plot_robustness_map(task, result, axes: tuple[str, str], n: int = MAP_N):
    """The small map: the program's time around the optimum, the tolerance box drawn, unusable bases dark."""
    from matplotlib.patches import Rectangle

    from .plots import UNREACHABLE_COLOR, _figure

    rb = result.robustness
    u, v, t = robustness_grid(task, result, axes, n)
    fig, ax = _figure(None, (4.6, 3.8))
    a, b = axes
    ua, ub = dof_unit(a), dof_unit(b)
    ax.set_facecolor(UNREACHABLE_COLOR)
    ok = np.isfinite(t)
    if ok.any():
        cs = ax.contourf(u / ua, v / ub, np.ma.masked_where(~ok, t), levels=20, cmap="viridis")
        fig.colorbar(cs, ax=ax, label="task time, program kept [s]")
    ia, ib = BASE_DOFS.index(a), BASE_DOFS.index(b)
    x = rb.base
    da, db = rb.tolerance[ia], rb.tolerance[ib]
    ax.add_patch(
        Rectangle(((x[ia] - da) / ua, (x[ib] - db) / ub), 2 * da / ua, 2 * db / ub, fill=False, ec="white", lw=1.5)
    )
    ax.plot(x[ia] / ua, x[ib] / ub, "*", color="tab:red", ms=10)
    ax.set_xlabel(f"base {a} [{dof_unit_name(a)}]")
    ax.set_ylabel(f"base {b} [{dof_unit_name(b)}]")
    ax.set_title(f"around the optimum, the box {tolerance_text(rb.tolerance)} in white", fontsize=9)
    return fig


def robustness_section(task, result, img) -> str:
    """The report's HTML section (``img(fig, alt)`` embeds a figure), or "" without a robustness."""
    rb = getattr(result, "robustness", None)
    if rb is None:
        return ""
    c = rb.certificate
    box = html.escape(tolerance_text(rb.tolerance))
    if c.feasible:
        head = (
            f"Over the installation tolerance {box}: worst case <b>{c.worst_time:.4f} s</b> (certified upper bound; "
            f"nominal {rb.nominal_time:.4f} s), every base of the box reaches every pose with the program kept."
        )
    else:
        head = f"Over the installation tolerance {box}: <b>not every base of the box reaches every pose</b>."
    rows = "".join(
        f"<tr><td class='l'>{'+' if e.direction > 0 else '-'}{e.dof}</td>"
        f"<td>{'&gt; ' + _len(e.dof, e.reach) if e.distance is None else _len(e.dof, e.distance)}</td>"
        f"<td class='l'>{html.escape(event_words(e) or 'none within the search')}</td></tr>"
        for e in rb.events
    )
    table = f"<table><tr><th class='l'>along</th><th>distance</th><th class='l'>nearest event</th></tr>{rows}</table>"
    notes = "".join(f"<li>{html.escape(n)}</li>" for n in rb.notes)
    parts = ["<h2>Robustness</h2>", f"<p>{head}</p>", table]
    if notes:
        parts.append(f"<ul>{notes}</ul>")
    axes = [d for d in task.free][:2]
    if len(axes) == 1:
        axes.append(next(d for d in BASE_DOFS if d != axes[0] and rb.tolerance[BASE_DOFS.index(d)] > 0))
    if len(axes) == 2:
        parts.append(f"<div class='figs'>{img(plot_robustness_map(task, result, tuple(axes)), 'robustness map')}</div>")
    return "".join(parts)


def _len(dof: str, v: float) -> str:
    return f"{v / dof_unit(dof):.3g} {dof_unit_name(dof)}"
