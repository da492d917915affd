"""Plots (matplotlib, imported on use): time maps with the optimizer's path, and convergence.

Lengths are shown in mm and angles in degrees; darker is faster, as in the
paper's figures, unreachable points are dark red, and in a cell (docs/collisions.md) the points where every
pose is reached but every choice of solutions collides are amber, with a legend for both.
"""

from __future__ import annotations

import numpy as np

from ..evaluation import evaluate_many
from ..maps import TimeMap, branch_label
from ..poses import BASE_DOFS, dof_unit, dof_unit_name, vector_from_pose

UNREACHABLE_COLOR = "#5a0000"
COLLIDES_COLOR = "#f0a000"
COLLIDES_GID = "collides"  # the gid of a map's colliding cells (a QuadMesh), for tests and tools that read it back


def _figure(ax, figsize: tuple[float, float]):
    """(figure, axes): a new figure of ``figsize`` inches when ax is None, else ax's own."""
    import matplotlib.pyplot as plt

    if ax is None:
        return plt.subplots(figsize=figsize)
    return ax.figure, ax


def plot_time_map(tmap: TimeMap, result=None, ax=None, levels: int = 30):
    """Filled contours of a :class:`TimeMap`, with an optimization's iterates on top.

    Args:
        tmap: from :func:`robot_placement.maps.time_map`.
        result: an ``OptimizationResult`` whose ``history`` is drawn (optional).
        ax: matplotlib axes to draw in; a new figure when None.
        levels: number of contour levels.

    Returns:
        the matplotlib figure.
    """

    fig, ax = _figure(ax, (6, 5))
    a, b = tmap.axes
    U, V = np.meshgrid(tmap.u / dof_unit(a), tmap.v / dof_unit(b))
    ax.set_facecolor(UNREACHABLE_COLOR)
    masked = np.ma.masked_where(~tmap.reachable, tmap.times)
    cs = ax.contourf(U, V, masked, levels=levels, cmap="gray")
    fig.colorbar(cs, ax=ax, label="task time [s]")
    handles = _mark_cell(ax, tmap)
    if result is not None and len(result.history):
        ia, ib = BASE_DOFS.index(a), BASE_DOFS.index(b)
        h = np.asarray(result.history)
        ax.plot(h[:, ia] / dof_unit(a), h[:, ib] / dof_unit(b), "o-", color="tab:blue", ms=3, lw=1,
                label=f"{result.method} iterates")  # fmt: skip
        opt = result.optimal.base_vector
        ax.plot(opt[ia] / dof_unit(a), opt[ib] / dof_unit(b), "*", color="tab:red", ms=12,
                label=f"optimum {result.optimal.time:.4f} s")  # fmt: skip
    _mark_initial(ax, tmap, result)
    _legend(ax, handles)
    ax.set_xlabel(f"base {a} [{dof_unit_name(a)}]")
    ax.set_ylabel(f"base {b} [{dof_unit_name(b)}]")
    ax.set_title(
        f"task time over the base {a}-{b}, branch {branch_label(tmap.branch)}\n"
        f"{100 * tmap.reachable.mean():.0f} % reachable{_collides_words(tmap)} ({_colour_words(tmap)})",
        fontsize=9,
    )
    return fig


def _colliding(tmap: TimeMap) -> np.ndarray | None:
    """Where every pose is reached but every choice collides, shape (nv, nu); None outside a cell or if nowhere."""
    if tmap.collides is None:
        return None
    hit = tmap.collides & ~tmap.reachable
    return hit if hit.any() else None


def _collides_words(tmap: TimeMap) -> str:
    hit = _colliding(tmap)
    return "" if hit is None else f", {100 * hit.mean():.0f} % collide"


def _colour_words(tmap: TimeMap) -> str:
    return "dark red: unreachable" + ("" if _colliding(tmap) is None else ", amber: collides")


def _mark_cell(ax, tmap: TimeMap) -> list:
    """Paint a map's colliding points (amber cells centred on the grid points) and return the legend's patches.

    Unreachable points show the axes' dark red background; a colliding point is reachable without the cell, so it
    gets its own colour: a user moves an obstacle for it, not the base.
    """
    from matplotlib.colors import ListedColormap
    from matplotlib.patches import Patch

    a, b = tmap.axes
    handles = []
    if not tmap.reachable.all():
        handles.append(Patch(color=UNREACHABLE_COLOR, label="unreachable"))
    hit = _colliding(tmap)
    if hit is not None:
        U, V = np.meshgrid(tmap.u / dof_unit(a), tmap.v / dof_unit(b))
        ax.pcolormesh(U, V, np.ma.masked_where(~hit, np.ones(hit.shape)), shading="nearest",
                      cmap=ListedColormap([COLLIDES_COLOR]), vmin=0.0, vmax=1.0, gid=COLLIDES_GID)  # fmt: skip
        handles.append(Patch(color=COLLIDES_COLOR, label="collides (every solution hits the cell)"))
    return handles


def _legend(ax, extra: list) -> None:
    """The axes' legend: its labelled artists, then the patches of :func:`_mark_cell`."""
    handles, _ = ax.get_legend_handles_labels()
    ax.legend(handles=handles + extra, loc="best", fontsize=8)


def plot_search_convergence(result, ax=None):
    """The global method's best time against evaluations: after the seeds, then after each polish.

    The last step reaches ``result.evaluations`` (the count the report's text gives) and the title
    gives ``result.iterations`` (SLSQP iterations summed over the polishes), as the text does.
    """
    fig, ax = _figure(ax, (6, 4))
    c = np.asarray(result.convergence, dtype=float)
    x = np.append(c[:, 0], result.evaluations)
    y = np.append(c[:, 1], c[-1, 1])
    ax.step(x, y, where="post", color="tab:blue", label="best so far")
    ax.plot(c[:1, 0], c[:1, 1], "s", color="tab:green", label="best seed")
    ax.plot(c[1:, 0], c[1:, 1], "o", ms=4, color="tab:blue", label="after a polish")
    if result.initial is not None:
        ax.axhline(result.initial.time, color="0.5", ls="--", lw=1, label=f"initial {result.initial.time:.4f} s")
    ax.set_xlabel("evaluations")
    ax.set_ylabel("best task time [s]")
    ax.set_title(f"{result.method}: {result.evaluations} evaluations, {result.iterations} iterations", fontsize=9)
    ax.legend(fontsize=8)
    ax.grid(True, alpha=0.3)
    return fig


def _mark_initial(ax, tmap: TimeMap, result) -> None:
    """The initial base on a map: the optimization's (global's iterates start at a seed), else the map's slice base."""
    a, b = tmap.axes
    ia, ib = BASE_DOFS.index(a), BASE_DOFS.index(b)
    if result is not None and result.initial is not None:
        x0, t0 = result.initial.base_vector, result.initial.time
    elif result is not None:
        return  # the initial base reaches no solution: nothing to mark
    else:
        x0, t0 = vector_from_pose(tmap.base), None
    label = "initial base" + (f" {t0:.4f} s" if t0 is not None else "")
    ax.plot(x0[ia] / dof_unit(a), x0[ib] / dof_unit(b), "s", mfc="white", mec="black", ms=8, label=label)


def plot_convergence(*results, ax=None):
    """Task time against iterate number for one or more optimizations; returns the figure.

    A global result (one with ``convergence``) alone is drawn as its best time against evaluations
    over the seeds and the polishes (:func:`plot_search_convergence`).
    """
    if len(results) == 1 and getattr(results[0], "convergence", None) is not None:
        return plot_search_convergence(results[0], ax=ax)
    fig, ax = _figure(ax, (6, 4))
    for r in results:
        ax.plot(np.arange(len(r.history_times)), r.history_times, "o-", ms=3, label=r.method)
    ax.xaxis.get_major_locator().set_params(integer=True)  # iterates are whole
    ax.set_xlabel("iterate")
    ax.set_ylabel("task time [s]")
    ax.legend()
    ax.grid(True, alpha=0.3)
    return fig


def limiting_joint_grid(task, tmap: TimeMap) -> np.ndarray:
    """The joint (1-based) limiting the longest move at each point of a map, shape (nv, nu); 0 where unreachable.

    Evaluates the map's grid again (:func:`robot_placement.evaluation.evaluate_many` on the map's branch).
    """
    a, b = tmap.axes
    ia, ib = BASE_DOFS.index(a), BASE_DOFS.index(b)
    nu, nv = len(tmap.u), len(tmap.v)
    X = np.tile(vector_from_pose(tmap.base), (nu * nv, 1))
    X[:, ia] = np.tile(tmap.u, nv)
    X[:, ib] = np.repeat(tmap.v, nu)
    ev = evaluate_many(task, X, branch=tmap.branch)
    longest = np.argmax(np.where(np.isfinite(ev.move_times), ev.move_times, -np.inf), axis=1)
    joint = ev.limiting_joint[np.arange(len(X)), longest] + 1
    return np.where(ev.reachable, joint, 0).reshape(nv, nu)


def plot_limiting_joint_map(task, tmap: TimeMap, result=None, ax=None):
    """Which joint limits the task's longest move over a map's grid (one colour per joint).

    Args:
        task: the task of the map.
        tmap: from :func:`robot_placement.maps.time_map`.
        result: an ``OptimizationResult`` whose iterates are drawn (optional).
        ax: matplotlib axes; a new figure when None.

    Returns:
        the matplotlib figure.
    """
    import matplotlib.pyplot as plt
    from matplotlib.colors import BoundaryNorm, ListedColormap

    fig, ax = _figure(ax, (6, 5))
    a, b = tmap.axes
    joints = limiting_joint_grid(task, tmap)
    nj = task.robot.nv
    colors = [UNREACHABLE_COLOR] + [plt.get_cmap("tab10")(i % 10) for i in range(nj)]
    cmap, norm = ListedColormap(colors), BoundaryNorm(np.arange(-0.5, nj + 1.5), nj + 1)
    extent = [tmap.u[0] / dof_unit(a), tmap.u[-1] / dof_unit(a), tmap.v[0] / dof_unit(b), tmap.v[-1] / dof_unit(b)]
    im = ax.imshow(joints, origin="lower", extent=extent, aspect="auto", cmap=cmap, norm=norm, interpolation="nearest")
    cb = fig.colorbar(im, ax=ax, ticks=np.arange(nj + 1))
    cb.ax.set_yticklabels(["none"] + [f"J{i + 1}" for i in range(nj)])
    cb.set_label("joint limiting the longest move")
    handles = _mark_cell(ax, tmap)
    if result is not None and len(result.history):
        ia, ib = BASE_DOFS.index(a), BASE_DOFS.index(b)
        h = np.asarray(result.history)
        ax.plot(h[:, ia] / dof_unit(a), h[:, ib] / dof_unit(b), "o-", color="white", ms=3, lw=1, mec="black",
                label=f"{result.method} iterates")  # fmt: skip
        opt = result.optimal.base_vector
        ax.plot(opt[ia] / dof_unit(a), opt[ib] / dof_unit(b), "*", color="white", mec="black", ms=14, label="optimum")
    _mark_initial(ax, tmap, result)
    _legend(ax, handles)
    ax.set_xlabel(f"base {a} [{dof_unit_name(a)}]")
    ax.set_ylabel(f"base {b} [{dof_unit_name(b)}]")
    ax.set_title(
        f"limiting joint of the longest move, branch {branch_label(tmap.branch)} ({_colour_words(tmap)})", fontsize=9
    )
    return fig


def plot_joint_times(initial, optimal, ax=None):
    """Per-joint times of each move (eq. 1) at the initial and the optimal base, as grouped bars.

    Args:
        initial: the ``Evaluation`` at the initial base, or None.
        optimal: the ``Evaluation`` at the optimal base.
        ax: matplotlib axes; a new figure when None.

    Returns:
        the matplotlib figure.
    """

    evs = [(e, label, c) for e, label, c in ((initial, "initial", "tab:blue"), (optimal, "optimal", "tab:orange"))
           if e is not None]  # fmt: skip
    nv = optimal.q.shape[1]
    n_moves = len(optimal.moves)
    fig, ax = _figure(ax, (min(max(6.0, 1.1 * nv * n_moves), 12.0), 4))  # readable at report width
    width = 0.8 / len(evs)
    ticks, labels = [], []
    for j in range(n_moves):
        for i in range(nv):
            x = j * (nv + 1) + i
            ticks.append(x)
            labels.append(f"J{i + 1}")
            for k, (e, label, c) in enumerate(evs):
                m = e.moves[j]
                limiting = i == m.limiting_joint
                ax.bar(x - 0.4 + width * (k + 0.5), m.joint_times[i], width, color=c,
                       edgecolor="black" if limiting else c, linewidth=1.5 if limiting else 0.5,
                       hatch="//" if limiting else None,
                       label=label if (i == 0 and j == 0) else None)  # fmt: skip
        m = optimal.moves[j]
        ax.text(j * (nv + 1) + (nv - 1) / 2, 1.0, f"move {m.start + 1}->{m.end + 1}", ha="center", va="bottom",
                transform=ax.get_xaxis_transform(), fontsize=9)  # fmt: skip
    ax.set_xticks(ticks, labels, fontsize=8)
    ax.set_ylabel("joint time t_i [s] (hatched: limiting joint)")
    ax.legend(fontsize=8)
    ax.grid(True, axis="y", alpha=0.3)
    fig.tight_layout()
    return fig


def joint_time_table(evaluation) -> tuple[np.ndarray, np.ndarray]:
    """(t_i per move [s], shape (moves, joints); the limiting joint of each move, shape (moves,)) of an evaluation."""
    times = np.array([m.joint_times for m in evaluation.moves], dtype=float)
    return times, np.array([m.limiting_joint for m in evaluation.moves], dtype=int)


def plot_joint_time_heatmap(initial, optimal, ax=None):
    """The joint times t_i of every move (eq. 1) as a heat map, one panel per base; the limiting joint boxed.

    One cell per move and joint, its time written in it; the figure grows with the moves and the
    joints (about 0.65 in per joint and 0.4 in per move and panel), so that the labels keep their
    size for 4 moves x 6 joints as for 30 x 7.

    Args:
        initial: the ``Evaluation`` at the initial base, or None (one panel).
        optimal: the ``Evaluation`` at the optimal base.
        ax: a matplotlib axes for the optimal panel alone; new figure (both panels) when None.

    Returns:
        the matplotlib figure.
    """
    import matplotlib.pyplot as plt
    from matplotlib.patches import Rectangle

    evs = [(e, name) for e, name in ((initial, "initial base"), (optimal, "optimal base")) if e is not None]
    if ax is not None:
        evs, axes, fig = [(optimal, "optimal base")], [ax], ax.figure
    nv, n_moves = optimal.q.shape[1], len(optimal.moves)
    vmax = max(float(np.max(joint_time_table(e)[0])) for e, _ in evs) or 1.0
    if ax is None:
        width, height = 1.6 + 0.65 * nv, 0.9 + 0.4 * n_moves
        fig, axes = plt.subplots(1, len(evs), figsize=(min(width * len(evs), 16.0), min(height, 24.0)), squeeze=False)
        axes = list(axes[0])
    small = n_moves * nv <= 400  # the times are written in the cells up to 400 of them
    for a, (e, name) in zip(axes, evs, strict=True):
        times, limiting = joint_time_table(e)
        im = a.imshow(times, cmap="Greys", vmin=0.0, vmax=vmax, aspect="auto", interpolation="nearest")
        for j in range(n_moves):
            a.add_patch(Rectangle((limiting[j] - 0.5, j - 0.5), 1, 1, fill=False, ec="tab:red", lw=2))
            if small:
                for i in range(nv):
                    dark = times[j, i] > 0.55 * vmax
                    a.text(i, j, f"{times[j, i]:.2f}", ha="center", va="center", fontsize=8,
                           color="white" if dark else "black", weight="bold" if i == limiting[j] else None)  # fmt: skip
        a.set_xticks(range(nv), [f"J{i + 1}" for i in range(nv)], fontsize=8)
        labels = [f"{m.start + 1}->{m.end + 1}" for m in e.moves]
        step = max(1, n_moves // 30)  # at most 30 move labels
        a.set_yticks(range(0, n_moves, step), labels[::step], fontsize=8)
        a.set_title(f"{name}: {e.time:.4f} s", fontsize=9)
    axes[0].set_ylabel("move")
    fig.colorbar(im, ax=axes, label="joint time t_i [s] (red box: limiting joint)", shrink=0.9)
    return fig


def plot_joint_profiles(evaluation, time_model=None, samples: int = 200, axes=None):
    """Position and velocity of every controller joint over the task, the limiting joint of each move marked.

    Each move follows ``time_model.trajectory`` (all joints start and stop together) and
    lasts its move time, the moves one after the other.

    Args:
        evaluation: an ``Evaluation`` (:func:`robot_placement.evaluate`).
        time_model: the model to draw; None for the one the evaluation was timed with.
        samples: points per move.
        axes: two matplotlib axes (position, velocity); a new figure when None.

    Returns:
        the matplotlib figure.
    """
    import matplotlib.pyplot as plt

    tm = evaluation.time_model if time_model is None else time_model
    if tm is None:
        raise ValueError("the evaluation carries no time model; pass time_model")
    if axes is None:
        fig, axes = plt.subplots(2, 1, figsize=(7, 5), sharex=True)
    else:
        fig = axes[0].figure
    ax_q, ax_v = axes
    qc = evaluation.q_controller
    nv = qc.shape[1]
    colors = [f"C{i}" for i in range(nv)]
    t0 = 0.0
    for n, m in enumerate(evaluation.moves):
        tau = np.linspace(0.0, m.time, samples)
        q = np.rad2deg(tm.trajectory(qc[m.start], qc[m.end], tau))
        v = np.gradient(q, tau, axis=0) if m.time > 0 else np.zeros_like(q)
        for i in range(nv):
            lim = i == m.limiting_joint
            kw = {"color": colors[i], "lw": 2.5 if lim else 1.0, "label": f"J{i + 1}" if n == 0 else None}
            ax_q.plot(t0 + tau, q[:, i], **kw)
            ax_v.plot(t0 + tau, v[:, i], **kw)
        mid = t0 + 0.5 * m.time
        ax_v.annotate(f"J{m.limiting_joint + 1}", (mid, v[samples // 2, m.limiting_joint]), fontsize=8,
                      xytext=(0, 6), textcoords="offset points", ha="center")  # fmt: skip
        t0 += m.time
        ax_q.axvline(t0, color="0.7", lw=0.5)
        ax_v.axvline(t0, color="0.7", lw=0.5)
    ax_q.set_ylabel("joint [deg]")
    ax_v.set_ylabel("velocity [deg/s]")
    ax_v.set_xlabel("time [s]")
    ax_q.legend(loc="best", fontsize=7, ncol=min(nv, 6))
    ax_q.set_title(f"joint profiles ({tm.kind} model, {evaluation.time:.4f} s; thick: the limiting joint)", fontsize=9)
    for ax in axes:
        ax.grid(True, alpha=0.3)
    return fig
