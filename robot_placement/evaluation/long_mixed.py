"""A long program's ``mixed`` option, its choice made by the compiled mixed kernel on the numpy path's candidates.

The numpy path selects the mixed option with :meth:`.Evaluator._option` (``label=None``); on a long program where
several lanes wind that is its programme over every combination (:func:`.dp.select_wraps` through ``_fallback``)
at every base: about 0.8-1.6 s per base on a 100-pose UR10 task, against 60-140 ms for the same programme in the
kernel of :mod:`.compiled_mixed_kernel`. For such programs (:class:`LongMixed`: at least ``LONG_MIXED_POSES``
poses, where :func:`.compiled_mixed.use_compiled_mixed` holds) the kernel makes the choice, each pose's solution
slot and 2-pi turns (:func:`.long_mixed_kernel.choice_given`), from the numpy path's own candidates
(:func:`.wraps.candidates`: its IK, limits and wraps), so its inputs are the numpy path's bit for bit and its
Viterbi and programme over every combination (the same elementwise operations in the same order) break ties as
the numpy path does: no near tie is handed back there (where the controller map is the identity, for the latter;
see :class:`LongMixed`). The option is built from that choice with the numpy path's own arrays and expressions:

- the configurations ``q = u[slot] + 2 pi k`` from the candidates' u (the lanes' shifts added as
  :func:`.wraps.along_path` adds them), so that q is the numpy path's bit for bit;
- the task time from q as :func:`.wraps.along_path` computes it (eq. 1-2 summed over the moves): the numpy
  path's bit for bit where its choice ends there, to rounding (1e-13 s) where it ends in ``select_wraps``, whose
  sum runs in move order;
- each pose's branch from the numpy path's IK at the chosen slots.

:meth:`.Evaluator.evaluate` then computes the moves and the gradient (eq. 9-14) from q as for any option, and
:meth:`.Evaluator.evaluate_many` its fields. A base where the kernel cannot vouch for the numpy path's answer (a
tie on the time of the chosen slots, which the two paths sum in different orders; a programme too big; a chosen
slot near a singularity; no choice reaching every pose) or where the two times disagree by more than ``AGREE``
relative is evaluated on the numpy path, alone (the other bases of a batch keep the kernel's choice). So the
answers are the numpy path's: the same configurations, the time to 1e-12 s (tests/evaluation/test_long_mixed.py,
test_mixed_choice.py).

Short programs (every shipped task) never take it, so they never import numba; ``ROBOT_PLACEMENT_COMPILED=0``
switches it off with the compiled core (the pure numpy reference). The decision reads the task alone, so a Dask
worker makes the same.

Cached state only (:class:`LongMixed`, one per evaluator: the kernel's constant inputs, never written).
Not thread safe beyond the evaluator's own rules: each call allocates its own arrays.
"""

from __future__ import annotations

import os
from contextlib import nullcontext

import numpy as np

from ..jit import compile_note
from .arrays import reduce_short
from .compiled_mixed import full_programme_applies, use_compiled_mixed
from .results import Option
from .wraps import to_controller

LONG_MIXED_POSES = 32  # a mixed program of at least this many poses takes its one-base choice from the kernel
AGREE = 1e-12  # [-] relative: the kernel's time and the one computed here from q must agree this well


class LongMixed:
    """Whether one evaluator's task takes the kernel's mixed choice, and the kernel's constant inputs.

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
        if self.applies:
            robot = task.robot
            self.full_ok = full_programme_applies(evaluator)
            # the programme over every combination sees the numpy path's controller angles bit for bit where the
            # map is the identity (x @ I = x; otherwise wrap_candidates' product may round another way than Q's)
            self.exact_full = bool(np.array_equal(robot.C, np.eye(robot.nv)))
            self.label_map = np.ascontiguousarray(evaluator.solver.label_map, dtype=np.int64)
            self.C = np.ascontiguousarray(robot.C, dtype=float)
            self.accel = np.ascontiguousarray(task.time_model.accel, dtype=float) * np.ones(robot.nv)
            self.overhead = float(task.time_model.move_overhead_s)
            self.starts = np.array([i for i, _ in task.moves], dtype=int)
            self.ends = np.array([j for _, j in task.moves], dtype=int)

    def options(self, sols, c) -> tuple[Option, np.ndarray]:
        """The mixed :class:`.Option` of M bases from the kernel's choice on the numpy path's own candidates.

        Per base, :func:`.long_mixed_kernel.choice_given` on the rows of ``c`` (the numpy path's IK, limits and
        wraps: the kernel's inputs are the numpy path's bit for bit, so its choice is the numpy path's, ties
        included); the configurations ``q = u[slot] + 2 pi k`` from ``c.u`` as :func:`.wraps.along_path` adds them,
        the time from q as it sums it. A base the kernel cannot vouch for (a tie on the time of the chosen slots,
        a singular pose, a label other than its slot's, no choice reaching every pose) is left to the numpy path.

        Args:
            sols: the numpy path's IK solutions (checked), shapes (M, N, S, ...).
            c: their candidates (:func:`.wraps.candidates`), shapes (M, N, S, ...).

        Returns:
            (option, done): the option (M rows; meaningful where ``done``), done (M,) bool.
        """
        ev = self.evaluator
        task, robot = ev.task, ev.task.robot
        M, N, S, nv = c.u.shape
        done = np.zeros(M, dtype=bool)
        opt = Option(
            np.full(M, np.inf), np.zeros((M, N, nv)), np.full((M, N), -1), np.zeros((M, N), bool), np.zeros(M, bool)
        )
        if not sols.checked or sols.manipulability is None:
            return opt, done
        from .compiled_kernel import SINGULAR_MARGIN
        from .long_mixed_kernel import choice_given  # numba: imported and compiled on first use

        first = getattr(choice_given, "signatures", None) == []
        lanes = c.lanes
        lane_joint = np.ascontiguousarray(lanes.joint, dtype=np.int64)
        lane_ctrl = np.ascontiguousarray(lanes.ctrl, dtype=np.int64)
        lane_k = np.ascontiguousarray(lanes.k, dtype=np.int64)  # (L, K), (0, 1) when every lane is folded
        # the slots' labels must be the slot map's (the kernel breaks ties by it, the numpy path by sols.branch)
        same_labels = ((sols.branch == self.label_map) | ~c.ok).all(axis=(1, 2))
        singular_slots = sols.manipulability < SINGULAR_MARGIN * ev._w_singular
        tm = task.time_model
        slots = np.empty(N, dtype=np.int64)
        turns = np.empty((N, nv), dtype=np.int64)
        n = np.arange(N)
        with compile_note("the long mixed programme's kernel") if first else nullcontext():
            for m in range(M):
                if not same_labels[m]:
                    continue
                # C-contiguous copies (the candidates' V are cut by fancy indexing: a strided kernel is 3x slower)
                V, V_ok = np.ascontiguousarray(c.V[m]), np.ascontiguousarray(c.V_ok[m])
                T, status = choice_given(
                    np.ascontiguousarray(c.ok[m]), np.ascontiguousarray(c.u[m]), np.ascontiguousarray(c.Q[m]), V, V_ok,
                    self.label_map, self.C, lane_joint, lane_ctrl, lane_k, self.accel, self.overhead, bool(task.cycle),
                    self.full_ok, self.exact_full, slots, turns,
                )  # fmt: skip
                if status != 0 or singular_slots[m, n, slots].any():
                    continue  # the numpy path settles a singular pose (and a tie it cannot vouch for)
                q = c.u[m, n, slots]  # (N, nv), a copy
                for j in lane_joint:  # one addition per lane joint, the numpy path's sum (along_path)
                    q[:, j] += 2 * np.pi * turns[:, j]
                qc = to_controller(q, robot.C)
                # the task time from q, as wraps.along_path computes it
                total = reduce_short(np.maximum, tm.joint_times(qc[None, self.ends] - qc[None, self.starts]), -1)
                total = total.sum(axis=-1) + len(task.moves) * tm.move_overhead_s
                if not abs(float(total[0]) - T) <= AGREE * T:
                    continue
                opt.time[m], opt.q[m] = total[0], q
                opt.labels[m] = sols.branch[m, n, slots]
                done[m] = True
        return opt, done
