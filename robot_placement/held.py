"""The program held over many bases, fast: each pose's one IK slot solved and checked, not all of them.

:meth:`robot_placement.robustness.Program.at` continues the program taught at a base (each pose's branch
label and 2 pi wrap) to other bases. Its reference path solves every IK slot of every pose and checks each by
forward kinematics (``ClosedFormSolver.solve_many``), then keeps the slot on the pose's branch: on a 6-axis arm
8 FK per pose and base, of which one is used. The robustness of a long program (the tolerance box, the event
scan along each DOF) evaluates hundreds of bases this way and the FK of the unused slots dominated it.

A closed form whose slots carry fixed branches (``label_map``, one slot per branch) names the one slot of each
pose's branch in advance. :func:`held_at` solves the closed form unchecked, keeps that slot, and checks it as the
reference does (FK within ``POSITION_TOL`` / ``ROTATION_TOL``, its branch test equal to the pose's label). Where
that check passes, the reference path would have kept exactly this slot: its candidates are the checked slots
labelled with the pose's branch, and a slot whose label map differs can carry the label only as a duplicate of
ours, which the reference relabels by the map. Every base where some pose fails the check (out of reach, at a
singularity, a label that differs from the map, a solution polished by the reference) is evaluated by the
reference path instead. The result is therefore the reference's, value for value (tests/test_held.py).

SI inside (m, rad).
"""

from __future__ import annotations

from typing import TYPE_CHECKING

import numpy as np

from .evaluation import targets_in_base
from .ik import POSITION_TOL, ROTATION_TOL, manipulability_of_frames

if TYPE_CHECKING:
    from .robustness import Program, ProgramAt


def held_slots(prog: Program) -> np.ndarray | None:
    """The closed form's slot of each pose's branch, shape (N,), or None where the fast path does not apply.

    It applies to a batched closed form whose ``label_map`` gives each branch exactly one slot.
    """
    from .ik import ClosedFormSolver

    solver = prog.solver
    label_map = getattr(solver, "label_map", None)
    if not prog.batched or not isinstance(solver, ClosedFormSolver) or label_map is None:
        return None
    label_map = np.asarray(label_map)
    n_branches = len(prog.robot.branch_names)
    if sorted(label_map.tolist()) != list(range(n_branches)):
        return None
    slot_of = np.empty(n_branches, dtype=int)
    slot_of[label_map] = np.arange(len(label_map))
    labels = np.asarray(prog.labels)
    if labels.shape != (len(prog.task.poses),) or np.any((labels < 0) | (labels >= n_branches)):
        return None
    return slot_of[labels]


def held_at(prog: Program, X: np.ndarray, jacobians: bool, q_ref: np.ndarray | None) -> ProgramAt | None:
    """:meth:`Program.at` of bases X (M, 6) [m, rad] by the held slots (see the module); None: not applicable.

    Args:
        prog: the program.
        X: bases (M, 6) [m, rad].
        jacobians: also the sensitivities d q_c / d x_b (eq. 12).
        q_ref: taught configurations per base (M, N, nv) [rad], or None (the program's own).
    """
    from .robustness import ProgramAt

    slots = held_slots(prog)
    if slots is None:
        return None
    robot, task = prog.robot, prog.task
    M, N, nv = len(X), len(task.poses), robot.nv
    R, p = targets_in_base(task, X)
    sols = prog.solver.solve_many(R.reshape(-1, 3, 3), p.reshape(-1, 3), checked=False)
    S_ = sols.valid.shape[1]
    poses = np.arange(N)
    u = sols.u.reshape(M, N, S_, nv)[:, poses, slots]  # (M, N, nv): the one slot of each pose's branch
    valid = sols.valid.reshape(M, N, S_)[:, poses, slots]
    f = robot.chain.frames(u)
    dp, dR = robot.space.errors(f.tip_R, f.tip_p, R, p)
    ok = valid & (dp <= POSITION_TOL) & (dR <= ROTATION_TOL) & (robot.branch_index(u, f) == prog.labels[None, :])
    trusted = ok.all(axis=1)
    base_ref = np.broadcast_to(prog.q_ref[None], (M, N, nv)) if q_ref is None else q_ref
    # the wrap nearest the taught configuration, as the reference computes it for the kept slot
    k = np.round(np.divide(base_ref - u, prog.turn, out=np.zeros_like(u), where=prog.turn > 0))
    q = u + k * prog.turn
    solved = np.ones((M, N), bool)
    any_solution = np.ones((M, N), bool)
    bad = np.nonzero(~trusted)[0]
    if bad.size:
        # the reference path (every slot checked) where a pose's held slot did not pass
        ref = prog.at(X[bad], jacobians=False, solved=prog.solve(X[bad]), q_ref=None if q_ref is None else q_ref[bad])
        q[bad], solved[bad], any_solution[bad] = ref.q, ref.solved, ref.any_solution
    frames = robot.chain.frames(q)
    w = np.where(solved, manipulability_of_frames(robot, frames), 0.0)
    S = prog._sensitivities(X, frames, p) if jacobians else None
    return ProgramAt(q, robot.to_controller(q), solved, any_solution, w, S)
