"""One base's ``mixed`` option of a long program, its choice taken from the compiled mixed kernel.

:meth:`.Evaluator.evaluate` at one base (minimax's iterations, ``auto``'s polishes) selects the mixed option
on the numpy path (:meth:`.Evaluator._option` with ``label=None``). On a long program where several lanes
wind, that is its programme over every combination (:func:`.dp.select_wraps` through ``_fallback``) at every
call: about 0.9 s per base on a 100-pose UR10 task, against 60 ms for the same programme in the kernel of
:mod:`.compiled_mixed_kernel`. For such programs (:class:`LongMixed`: at least ``LONG_MIXED_POSES`` poses,
where :func:`.compiled_mixed.use_compiled_mixed` holds) the kernel makes the choice, each pose's solution
slot and 2-pi turns (:func:`.long_mixed_kernel.mixed_choice`), and the option is built from it with the
numpy path's own arrays and expressions:

- the configurations ``q = u[slot] + 2 pi k`` from the numpy path's solutions (wrapped into (-pi, pi] with
  the lanes' fixed turns, as :func:`.wraps.candidates` does; its lane shifts are the same sums), so that q is
  the numpy path's bit for bit where the choice is the same;
- the task time from q as :func:`.wraps.along_path` computes it (eq. 1-2 summed over the moves): the numpy
  path's bit for bit where its choice ends there, to rounding (1e-15 s) where it ends in ``select_wraps``;
- each pose's branch and singular flag from the numpy path's IK at the chosen slots.

:meth:`.Evaluator.evaluate` then computes the moves and the gradient (eq. 9-14) from q as for any option. A
base the kernel flags (every flag of :mod:`.compiled_mixed_kernel`: a decision of the numpy path that
rounding could turn, a singular pose, an FK check at its tolerance, an unreachable base), and one where the
two paths' arrays disagree (the slot unusable on the numpy path, a joint outside its limits, times apart by
more than ``AGREE`` relative), is evaluated on the numpy path. So the answers are the numpy path's: the same
choice, the time to 1e-12 s (tests/evaluation/test_long_mixed.py).

Short programs (every shipped task) never take it, so they never import numba; ``ROBOT_PLACEMENT_COMPILED=0``
switches it off with the compiled core. The decision reads the task alone, so a Dask worker makes the same.

Cached state only (:class:`LongMixed`, one per evaluator: the kernel's constant inputs, never written).
Not thread safe beyond the evaluator's own rules: each call allocates its own arrays.
"""

from __future__ import annotations

import os
from contextlib import nullcontext

import numpy as np

from ..jit import compile_note
from ..kinematics import wrap_angles
from .arrays import at_slots, reduce_short
from .compiled import kernel_inputs
from .compiled_mixed import full_programme_applies, use_compiled_mixed
from .results import Option
from .wraps import TOL, to_controller

LONG_MIXED_POSES = 32  # a mixed program of at least this many poses takes its one-base choice from the kernel
AGREE = 1e-12  # [-] relative: the kernel's time and the one computed here from q must agree this well
_UNUSED = ("Rw", "pw", "starts", "ends")  # kernel_inputs' entries mixed_choice does not take


class LongMixed:
    """Whether one evaluator's task takes the kernel's mixed choice at one base, and the kernel's inputs.

    Args:
        evaluator: the :class:`.Evaluator` (its task, solver, lanes, collision cell and order).
        env: the compiled core's switch variable (``ROBOT_PLACEMENT_COMPILED``; ``"0"``: never).
    """

    def __init__(self, evaluator, env: str):
        self.evaluator = evaluator
        task = evaluator.task
        # the cheap conditions first: a short task never builds the kernel's inputs (nor imports numba)
        self.applies = bool(
            len(task.poses) >= LONG_MIXED_POSES and os.environ.get(env, "1") != "0" and use_compiled_mixed(evaluator)
        )
        self.inputs = None
        if self.applies:
            # not marked read-only: some are the robot's own arrays (np.ascontiguousarray returns them)
            self.inputs = {k: v for k, v in kernel_inputs(evaluator).items() if k not in _UNUSED}
            self.full_ok = full_programme_applies(evaluator)
            robot = task.robot
            self.starts = np.array([i for i, _ in task.moves], dtype=int)
            self.ends = np.array([j for _, j in task.moves], dtype=int)
            self.lo_u, self.hi_u = robot.urdf_lower - TOL, robot.urdf_upper + TOL
            self.lo_c, self.hi_c = robot.lower - TOL, robot.upper + TOL

    def choice(self, R_b: np.ndarray, p_b: np.ndarray):
        """The kernel's mixed choice at one base from its targets in the base frame, or None (the numpy path).

        Args:
            R_b, p_b: the targets in the base frame, shapes (N, 3, 3), (N, 3) [m] (eq. 4-5).

        Returns:
            (time [s], slots (N,), turns (N, nv) integers), or None where the kernel flags the base.
        """
        N, nv = len(p_b), self.evaluator.task.robot.nv
        slots = np.empty(N, dtype=np.int64)
        turns = np.empty((N, nv), dtype=np.int64)
        from .long_mixed_kernel import mixed_choice  # numba: imported and compiled on first use

        first = getattr(mixed_choice, "signatures", None) == []
        with compile_note("the long mixed programme's kernel") if first else nullcontext():
            T, status = mixed_choice(
                np.ascontiguousarray(R_b, dtype=float),
                np.ascontiguousarray(p_b, dtype=float),
                **self.inputs,
                out_slots=slots,
                out_turns=turns,
                full_ok=self.full_ok,
            )
        return None if status != 0 else (float(T), slots, turns)

    def option(self, sols, R: np.ndarray, p: np.ndarray, ok: np.ndarray) -> Option | None:
        """The mixed :class:`.Option` of one base (M = 1) from the kernel's choice, or None (the numpy path).

        Args:
            sols: the numpy path's IK solutions of the base (checked), shapes (1, N, S, ...).
            R, p: its targets in the base frame, shapes (1, N, 3, 3), (1, N, 3) [m].
            ok: the numpy path's usable slots (:attr:`.wraps.Candidates.ok`), shape (1, N, S).
        """
        ev = self.evaluator
        task, robot = ev.task, ev.task.robot
        if not sols.checked or sols.manipulability is None:
            return None
        found = self.choice(R[0], p[0])
        if found is None:
            return None
        T, slots, turns = found
        N = len(slots)
        n = np.arange(N)
        lanes = ev.lanes
        lane = np.zeros(robot.nv, dtype=bool)
        lane[lanes.joint] = True
        if not ok[0, n, slots].all() or turns[:, ~lane].any():
            return None  # the numpy path cannot use this slot, or a turn of a joint that has one value: its own
        # u as wraps.candidates counts the shifts from it: (-pi, pi], with the lanes' fixed turns
        u = sols.u[0, n, slots]  # (N, nv), a copy
        u = wrap_angles(u) if robot.revolute.all() else np.where(robot.revolute, wrap_angles(u), u)
        if lanes.fixed_k.any():
            u = u + 2 * np.pi * lanes.fixed_k
        q = u
        for j in lanes.joint:  # one addition per lane joint, the numpy path's sum (along_path, wrap_candidates)
            q[:, j] += 2 * np.pi * turns[:, j]
        qc = to_controller(q, robot.C)
        inside = (q >= self.lo_u).all() and (q <= self.hi_u).all() and (qc >= self.lo_c).all()
        if not (inside and (qc <= self.hi_c).all()):
            return None
        tm = task.time_model
        # the task time from q, as wraps.along_path computes it
        total = reduce_short(np.maximum, tm.joint_times(qc[None, self.ends] - qc[None, self.starts]), -1).sum(axis=-1)
        total += len(task.moves) * tm.move_overhead_s
        if not abs(float(total[0]) - T) <= AGREE * T:
            return None
        singular = at_slots(sols.manipulability, slots[None]) < ev._w_singular
        if singular.any():
            return None  # the numpy path settles a singular pose (the kernel flags them: defensive)
        labels = at_slots(sols.branch, slots[None])
        return Option(total, q[None], labels, singular, np.zeros(1, dtype=bool))
