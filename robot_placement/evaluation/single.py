"""One base with ``branch: auto``, fast: the reference stages' floats with a fraction of their numpy calls.

:meth:`.Evaluator.evaluate` at one base spends its time on the per-call overhead of numpy on arrays of a few
entries (hundreds of calls for a 2-pose task), not on arithmetic. :class:`SingleBase` evaluates the common case
in far fewer calls and hands every other case back to the reference path (:meth:`.Evaluator._options`), so that
what it returns is the reference's answer bit for bit (tests/evaluation/test_single_fast.py):

1. the targets (eq. 4-5) and every IK solution, checked (eq. 3), exactly as the reference computes them;
2. the wrap candidates of :func:`.wraps.candidates` without its batch pruning (the shifts it prunes are never
   valid at this base, so the valid ones, their order and their values are the same);
3. per branch, its one allowed slot at each pose, and the shifts of every lane from one call of
   :func:`.dp.lane_dp` over all (branch, lane) rows (the rows are independent: the same answer as the
   reference's per-lane calls), then the configurations and the task time with the reference's expressions;
4. ``mixed`` first as a lower bound (the least over every slot sequence, a min-plus chain, of a lane bound that
   takes each lane's motion to the nearest turn, :meth:`SingleBase._mixed_bound`): when it
   is not faster than the fastest branch by the evaluator's ``MIXED_NOTE_GAIN``, ``auto``'s answer has no mixed
   note and the mixed option is not needed; otherwise the reference's candidates and selection
   (:func:`.wraps.candidates`, :meth:`.Evaluator._option`) compute it.

Handed back (``None``): a pose without any solution (an unreachable base: the reference writes the error), two
slots of one branch at a pose (a singularity: the reference's full dynamic programme), a singular chosen
configuration (the reference settles it), and a lane that cannot reach its least motion in every move (the
reference's product programme). Tasks the class does not model at all (a damped or
redundant solver, obstacles, a free visiting order, lanes coupled by the controller map) never use it
(:attr:`SingleBase.applies`).

Cached state only: the constant arrays (:class:`SingleBaseArrays`, built once per task and kept on it by
:func:`arrays_of`, read-only); it reads the task at every call. Thread safe: a call writes only its own arrays.
"""

from __future__ import annotations

import numpy as np

from ..ik import ClosedFormSolver
from ..kinematics import wrap_angles
from ..poses import targets_in_base
from .arrays import reduce_short
from .dp import is_cycle, lane_dp
from .results import MIXED, Option
from .wraps import TOL, candidates, to_controller

BOUND_MARGIN = 1e-9  # [-] relative: the mixed bound must clear the note's threshold by this much (rounding)
# [-] of a lane's angles: the rounding of its shifted controller angles (a few eps of angles up to a few pi)
LANE_SLACK = 1e-12


class SingleBaseArrays:
    """The constant arrays of the fast path for one task and solver (cached state, read-only; see :func:`arrays_of`).

    Args:
        task: the task.
        solver: the evaluator's IK solver.
        lanes: the robot's lanes (:func:`.wraps.lanes_of`).
        cell: the evaluator's collision cell, or None.
        free_order: whether the task's visiting order is free.
    """

    def __init__(self, task, solver, lanes, cell, free_order: bool):
        robot = task.robot
        self.applies = bool(
            isinstance(solver, ClosedFormSolver)  # a closed form with FK-checked solutions (not damped)
            and not getattr(solver, "redundant", False)
            and cell is None
            and not free_order
            and lanes.separable
            and len(task.poses) >= 2
        )
        nv = robot.nv
        self.lane_joint, self.lane_ctrl = lanes.joint, lanes.ctrl
        self.shift = 2 * np.pi * lanes.k  # (L, K) [rad], the bits the reference adds
        self.sshift = lanes.sign[:, None] * self.shift
        self.k_ok = lanes.k_ok
        lo_u, hi_u = robot.urdf_lower - TOL, robot.urdf_upper + TOL
        lo_c, hi_c = robot.lower - TOL, robot.upper + TOL
        self.other_joint = np.array(sorted(set(range(nv)) - set(lanes.joint.tolist())), dtype=int)
        self.other_ctrl = np.array(sorted(set(range(nv)) - set(lanes.ctrl.tolist())), dtype=int)
        self.lo_u, self.hi_u = lo_u[self.other_joint], hi_u[self.other_joint]
        self.lo_c, self.hi_c = lo_c[self.other_ctrl], hi_c[self.other_ctrl]
        self.lo_uj, self.hi_uj = lo_u[lanes.joint][:, None], hi_u[lanes.joint][:, None]
        self.lo_cj, self.hi_cj = lo_c[lanes.ctrl][:, None], hi_c[lanes.ctrl][:, None]
        self.revolute_all = bool(robot.revolute.all())
        self.fixed = 2 * np.pi * lanes.fixed_k if lanes.fixed_k.any() else None
        self.moves = task.moves
        self.starts = np.array([i for i, _ in task.moves], dtype=int)
        self.ends = np.array([j for _, j in task.moves], dtype=int)
        self.cycle = is_cycle(task.moves, len(task.poses))
        # read-only arrays every call's options share: an unreachable option's fields, each branch's labels (B, 1, N)
        N, B = len(task.poses), len(robot.branch_names)
        self.unreachable = Option(
            np.full(1, np.inf), np.zeros((1, N, nv)), None, np.zeros((1, N), bool), np.zeros(1, bool)
        )
        self.labels = np.repeat(np.arange(B)[:, None, None], N, axis=2)
        for arr in vars(self).values():
            if isinstance(arr, np.ndarray):
                arr.flags.writeable = False
        for arr in (self.unreachable.time, self.unreachable.q, self.unreachable.singular, self.unreachable.suspect):
            arr.flags.writeable = False


def arrays_of(evaluator) -> SingleBaseArrays:
    """The evaluator's :class:`SingleBaseArrays`, kept on its task for the robot's own solver.

    ``rp.evaluate`` builds an evaluator per call: the arrays depend only on the task, the solver and the
    robot's lanes, none of which changes, so they are built once per task (another solver, e.g. a forced
    damped one, gets its own each time).
    """
    task = evaluator.task
    own = evaluator.solver is task.robot.ik
    arrays = task.__dict__.get("_single_base_arrays") if own else None
    if arrays is None:
        arrays = SingleBaseArrays(
            task, evaluator.solver, evaluator.lanes, evaluator.cell, evaluator.free_order is not None
        )
        if own:
            object.__setattr__(task, "_single_base_arrays", arrays)  # a frozen dataclass: its cache slot
    return arrays


class SingleBase:
    """The fast one-base ``auto`` evaluation of one evaluator's task (cached constant arrays, :func:`arrays_of`).

    Args:
        evaluator: the :class:`.Evaluator` whose task, solver, lanes and singular threshold are used.
        note_gain: ``auto`` notes a mixed solution faster than the chosen branch by more than this fraction [-].
    """

    def __init__(self, evaluator, note_gain: float):
        self.evaluator = evaluator
        self.note_gain = note_gain
        self.arrays = arrays_of(evaluator)
        self.applies = self.arrays.applies

    def options(self, x_b: np.ndarray):
        """``(options, sols)`` as :meth:`.Evaluator._options` returns them for ``auto`` at base x_b, or None.

        Args:
            x_b: the base (x, y, z, w, p, r) [m, rad], shape (6,).

        Returns:
            None where the reference path must evaluate (see the module); else every branch's
            :class:`.Option` (M = 1; time inf where the branch does not reach every pose) and the IK solutions.
            ``mixed`` is absent: it cannot be faster by ``note_gain`` than the fastest branch.
        """
        cst = self.arrays
        if not self.applies:
            return None
        ev = self.evaluator
        task, robot = ev.task, ev.task.robot
        R, p = targets_in_base(task, x_b[None])
        sols = ev._solve(R, p, None, checked=True)
        valid, labels = sols.valid[0], sols.branch[0]  # (N, S)
        if not valid.any(axis=1).all():
            return None  # a pose without a solution: the reference's error
        u, Q, ok, V, V_ok = self._candidates(sols.u[0], valid)
        names = robot.branch_names
        B, N = len(names), valid.shape[0]
        allowed = ok[None] & (labels[None] == np.arange(B)[:, None, None])  # (B, N, S)
        count = allowed.sum(axis=2)
        reach = (count >= 1).all(axis=1)
        if (count[reach] > 1).any():
            return None  # two slots of one branch (a singularity): the reference's full programme
        rows = np.nonzero(reach)[0]
        if not len(rows):
            return None  # no branch reaches every pose: the reference's error
        slots = np.argmax(allowed[rows], axis=2)  # (Br, N)
        w = sols.manipulability[0]
        if (w[np.arange(N), slots] < ev._w_singular).any():
            return None  # a singular configuration: the reference settles it
        q, fine = self._wraps(u, V, V_ok, slots)
        if not fine:
            return None  # a lane that winds: the reference's product programme
        tm = task.time_model
        times = np.full(B, np.inf)
        qc = to_controller(q, robot.C)
        total = reduce_short(np.maximum, tm.joint_times(qc[:, cst.ends] - qc[:, cst.starts]), -1).sum(axis=-1)
        total += len(cst.moves) * tm.move_overhead_s
        times[rows] = total
        t_min = times.min()
        # the reference's pick (Evaluator._pick): the first branch within 1e-9 of the fastest
        best = times[int(np.argmax(times <= t_min * (1 + 1e-9)))]
        at = {int(b): i for i, b in enumerate(rows)}
        none, labels_of = cst.unreachable, cst.labels
        options = {}
        for b, name in enumerate(names):  # views: evaluate() reads them, and q is this call's own
            qb = q[at[b] : at[b] + 1] if b in at else none.q
            options[name] = Option(times[b : b + 1], qb, labels_of[b], none.singular, none.suspect)
        if self._mixed_bound(u, Q, ok, V, V_ok) * (1 - BOUND_MARGIN) < best * (1 - self.note_gain):
            # mixed may be noted: the reference's candidates and selection, as its _select runs them (its
            # fallback and settling read the candidates' folded values, which these unpruned ones do not fold)
            c = candidates(robot, ev.lanes, sols.u, sols.valid)
            options[MIXED] = ev._option(c, sols, None, R, p, kernel=True)
        return options, sols

    def _candidates(self, u: np.ndarray, valid: np.ndarray):
        """:func:`.wraps.candidates` of one base, unpruned: u (N, S, nv) [rad] -> u, Q, ok (N, S), V, V_ok (N, S, L, K).

        The values are the reference's (the same elementwise expressions); the shifts it prunes (inside no
        limit at this base) are here with ``V_ok`` False.
        """
        cst = self.arrays
        u = wrap_angles(u) if cst.revolute_all else np.where(self.evaluator.task.robot.revolute, wrap_angles(u), u)
        if cst.fixed is not None:
            u = u + cst.fixed
        Q = to_controller(u, self.evaluator.task.robot.C)
        ok = valid.copy()
        if len(cst.other_joint):
            x = u[..., cst.other_joint]
            ok &= ((x >= cst.lo_u) & (x <= cst.hi_u)).all(axis=-1)
        if len(cst.other_ctrl):
            x = Q[..., cst.other_ctrl]
            ok &= ((x >= cst.lo_c) & (x <= cst.hi_c)).all(axis=-1)
        x = u[..., cst.lane_joint, None] + cst.shift  # (N, S, L, K)
        V = Q[..., cst.lane_ctrl, None] + cst.sshift
        V_ok = cst.k_ok & (x >= cst.lo_uj) & (x <= cst.hi_uj) & (V >= cst.lo_cj) & (V <= cst.hi_cj)
        ok &= V_ok.any(axis=-1).all(axis=-1)
        return u, Q, ok, V, V_ok

    def _wraps(self, u, V, V_ok, slots: np.ndarray):
        """The configurations of each reachable branch's slots with the lanes' shifts of least motion.

        Args:
            slots: slot of each pose per branch row, shape (Br, N).

        Returns:
            q (Br, N, nv) URDF [rad], and False when a lane cannot reach its least motion in every move.
        """
        cst = self.arrays
        Br, N = slots.shape
        n = np.arange(N)
        q = u[n, slots]  # (Br, N, nv), a copy
        L = len(cst.lane_joint)
        if not Br or not L:
            return q, True
        Vs = V[n, slots].transpose(0, 2, 1, 3)  # (Br, L, N, K)
        oks = V_ok[n, slots].transpose(0, 2, 1, 3)
        K = Vs.shape[-1]
        Vr, okr = Vs.reshape(Br * L, N, K), oks.reshape(Br * L, N, K)
        a, b = cst.starts, cst.ends  # the least motion of every row and move, as wraps.move_bound
        Vt, okt = Vr.transpose(2, 0, 1), okr.transpose(2, 0, 1)  # (K, rows, N): the shifts first, a fast reduction
        D = np.abs(Vt[None, :, :, b] - Vt[:, None, :, a])  # (Ka, Kb, rows, moves)
        D = np.where(okt[:, None, :, a] & okt[None, :, :, b], D, np.inf)
        cap = D.reshape(K * K, -1).min(axis=0) * (1.0 + 1e-12) + 1e-300  # the reference's strict cap
        caps = list(cap.reshape(Br * L, -1).T)  # per move, (rows,)
        feasible, shifts = lane_dp(Vr, okr, caps, cst.moves, cst.cycle)
        if not feasible.all():
            return q, False
        k = self.evaluator.lanes.k  # (L, K) integers
        shifts = shifts.reshape(Br, L, N)
        # one addition per lane joint, as the reference's (a lane's joint is its own)
        q[:, :, cst.lane_joint] += 2 * np.pi * k[np.arange(L)[None, :, None], shifts].transpose(0, 2, 1)
        return q, True

    def _mixed_bound(self, u, Q, ok, V, V_ok) -> float:
        """A lower bound of the ``mixed`` task time [s]: the least lane bound over every slot sequence.

        A lane's motion in a move between two slots is at least the distance of its unshifted motion ``dQ`` to
        the nearest multiple of 2 pi (its shifts are multiples of 2 pi; those outside the limits only make the
        least motion larger), less ``LANE_SLACK`` of the angles for the rounding of the shifted values; every
        other joint's motion is ``|dQ|``. The move's time at those motions (eq. 1-2, monotone) is at most its
        time with any wraps, so the least over slot sequences of the bound summed over the moves (a min-plus
        chain over the slots; a cycle keeps its start slot) is at most the task time of any choice: the quantity
        the reference's Viterbi minimizes. Only compared with the note's threshold (never returned), so it may be
        weaker than the exact lane bound (:func:`.wraps.move_bound`): the price of a weaker one is the
        reference's mixed selection run where it was not needed, never a different answer.
        """
        cst = self.arrays
        task = self.evaluator.task
        tm = task.time_model
        a, b = cst.starts, cst.ends  # every move at once: (moves, Sa, Sb, ...)
        d = np.abs(Q[b][:, None, :, :] - Q[a][:, :, None, :])  # (moves, Sa, Sb, nv)
        if len(cst.lane_ctrl):
            x = d[..., cst.lane_ctrl]
            turn = 2.0 * np.pi
            near = np.abs(x - turn * np.round(x / turn))  # to the nearest multiple of 2 pi
            d[..., cst.lane_ctrl] = np.maximum(near - LANE_SLACK * (x + turn), 0.0)
        t = tm.joint_times(d).max(axis=-1)
        costs = np.where(ok[a][:, :, None] & ok[b][:, None, :], t, np.inf)  # (moves, Sa, Sb) [s]
        S = ok.shape[1]
        # least bound from each start slot (rows) to each slot of the current pose (columns)
        f = np.where(np.eye(S, dtype=bool) & ok[0][:, None], 0.0, np.inf)
        chain = costs[:-1] if cst.cycle else costs
        for c in chain:
            f = (f[:, :, None] + c[None, :, :]).min(axis=1)
        if cst.cycle:
            f = f + costs[-1].T  # close on the start slot
        return float(f.min()) + len(cst.moves) * tm.move_overhead_s
