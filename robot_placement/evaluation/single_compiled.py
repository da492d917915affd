"""One base through the compiled core: ``rp.evaluate(..., compiled=True)`` for programs that evaluate many times.

The numpy path of :meth:`.Evaluator.evaluate` costs about a millisecond per base (the per-call overhead of numpy
on arrays of a few entries); :func:`.single_kernel.evaluate_one` does the same work in one numba call (IK, FK
check, branches, wraps, selection, time, gradient of eq. 9-14) and this module builds the :class:`.Evaluation`
from its arrays. Where ``auto`` may note a faster mixed solution, its time comes from the compiled mixed kernel
(:func:`.long_mixed_kernel.mixed_choice`, the numpy path's exact mixed selection). It is never the default:
numba's import and the kernel's load from the disk cache cost about 0.6 s of CPU (its first compilation tens of
seconds), which one evaluation (the command line's ``evaluate``, a report) would not repay, and its answers are
the numpy path's to rounding (the two paths' libm differ by an ulp), not bit for bit. A caller that evaluates one
task at many single bases (its own descent, a sweep of bases one at a time) passes ``compiled=True``.

What it returns is the numpy path's answer to rounding: the same branch, branch times and limiting joints, the
times to 1e-12 s, the motions, joint Jacobians and gradient to 1e-12 relative, the configurations to 1e-12 rad
but for a whole turn of a lane where the two shift sequences have the same motions in every move and rounding
decides between them on either path (:func:`.single_kernel._wraps_unsure`;
tests/evaluation/test_single_compiled.py). Where the kernel cannot vouch for that (see :mod:`.single_kernel`:
a flagged base, an unreachable one, a near tie), or the task is outside the core
(:func:`.compiled.use_compiled`: obstacles, a free order, another IK family or time model, ``mixed``),
:meth:`CompiledSingle.evaluate` returns None and the numpy path answers, bit for bit as without the option.

Cached state only (:class:`CompiledSingle`, one per task, branch option and solver: the kernel's constant
inputs, read-only). Thread safe: each call allocates its own output arrays.
"""

from __future__ import annotations

from contextlib import nullcontext

import numpy as np

from ..jit import compile_note
from ..poses import pose_from_vector
from .compiled import kernel_inputs, use_compiled
from .compiled_mixed import full_programme_applies, use_compiled_mixed
from .results import Evaluation, moves_of
from .single import BOUND_MARGIN, LANE_SLACK

PICK_EDGE = 1e-12  # [-] relative: a mixed time this close to the note's threshold is handed back

# the order of evaluate_one's constant arguments (kernel_inputs' keys), passed positionally: numba folds
# keyword arguments in Python at every call
_ARGS = (
    "Rw", "pw", "geo", "chain_R", "chain_p", "axes", "K", "K2", "revolute", "tip_joint", "tip_R", "tip_p",
    "reach", "tests", "label_map",
)  # fmt: skip
_ARGS_AFTER_SLOTS = (
    "C", "fixed_k", "lane_joint", "lane_ctrl", "lane_sign", "lane_k", "lane_k_ok", "lo_u", "hi_u", "lo_c",
    "hi_c", "accel", "overhead", "starts", "ends", "cycle", "w_singular", "ik_kind", "planar",
)  # fmt: skip


class CompiledSingle:
    """The compiled one-base evaluation of one evaluator's task for one branch option (cached constant inputs).

    Args:
        evaluator: the :class:`.Evaluator` (task, solver, lanes, singular threshold).
        branch: ``"auto"`` or a branch name.
        note_gain: ``auto`` notes a mixed solution faster by more than this fraction [-] (the evaluator's).
    """

    def __init__(self, evaluator, branch: str, note_gain: float):
        task, robot = evaluator.task, evaluator.task.robot
        known = branch == "auto" or branch in robot.branch_names  # else the numpy path's error
        self.applies = known and use_compiled(evaluator, branch)
        if not self.applies:
            return
        self.task, self.solver = task, evaluator.solver
        names = robot.branch_names
        self.searched = tuple(names) if branch == "auto" else (branch,)
        inputs = kernel_inputs(evaluator)
        slots = np.array(
            [int(np.nonzero(inputs["label_map"] == names.index(b))[0][0]) for b in self.searched], dtype=np.int64
        )
        rows = np.arange(6, dtype=np.int64)[robot.space.rows]
        self.applies = len(rows) == robot.nv  # a square task Jacobian (eq. 12): every closed form the core has
        self.args = (
            *(inputs[k] for k in _ARGS),
            slots,
            *(inputs[k] for k in _ARGS_AFTER_SLOTS),
            rows,
            branch == "auto",
            float(note_gain),
            BOUND_MARGIN,
            LANE_SLACK,
        )
        self.N, self.nv, self.nm = len(task.poses), robot.nv, len(task.moves)
        self.note_gain = float(note_gain)
        self.mixed_inputs = None  # auto's mixed note (_mixed_note): the mixed kernel's inputs, where it applies
        if branch == "auto" and use_compiled_mixed(evaluator):
            self.mixed_inputs = {k: v for k, v in inputs.items() if k not in ("Rw", "pw", "starts", "ends")}
            self.mixed_inputs["full_ok"] = full_programme_applies(evaluator)
        self.arm_angles = hasattr(evaluator.solver, "arm_angles")

    def evaluate(self, x_b: np.ndarray, gradient: bool) -> Evaluation | None:
        """The :class:`.Evaluation` at base x_b (x, y, z, w, p, r) [m, rad], or None: the numpy path's to answer."""
        if not self.applies:
            return None
        from .single_kernel import evaluate_one  # numba: imported (and compiled or loaded) on first use

        N, nv, nm, B = self.N, self.nv, self.nm, len(self.searched)
        times, q, qc = np.empty(B), np.empty((N, nv)), np.empty((N, nv))
        dq, T, lim = np.empty((nm, nv)), np.empty((nm, nv)), np.empty(nm, dtype=np.int64)
        S, grad = np.empty((N, nv, 6)), np.empty(6)
        R, p, mixed = np.empty((N, 3, 3)), np.empty((N, 3)), np.zeros(1, dtype=np.int64)
        x = np.array(x_b, dtype=float)
        first = getattr(evaluate_one, "signatures", None) == []
        with compile_note("the one-base kernel") if first else nullcontext():
            b = evaluate_one(x, *self.args, gradient, times, q, qc, dq, T, lim, S, grad, R, p, mixed)
        if b < 0:
            return None
        mixed_time = None
        if mixed[0]:
            found, mixed_time = self._mixed_note(R, p, float(times[b]))
            if not found:
                return None
        task = self.task
        moves = moves_of(task.moves, dq, T, lim.tolist(), task.time_model.move_overhead_s)
        pick = self.searched[b]
        return Evaluation(
            time=float(times[b]),
            branch=pick,
            base=pose_from_vector(x_b),
            base_vector=x_b.copy(),
            moves=moves,
            q=q,
            q_controller=qc,
            gradient=grad if gradient else None,
            joint_jacobians=S if gradient else None,
            branch_times={n: float(t) for n, t in zip(self.searched, times.tolist(), strict=True) if t != np.inf},
            pose_branches=(pick,) * N,
            singular_poses=(),  # a singular pose is handed back (the numpy path settles it)
            mixed_time=mixed_time,
            ik=self.solver.name,
            time_model=task.time_model,
            arm_angles=self.solver.arm_angles(q) if self.arm_angles else None,
            collision=None,  # a task with a cell is outside the core (use_compiled)
        )

    def _mixed_note(self, R: np.ndarray, p: np.ndarray, best: float) -> tuple[bool, float | None]:
        """``auto``'s mixed note where its bound did not clear the threshold: (answered, mixed time or None).

        The mixed time is the compiled mixed kernel's (:func:`.long_mixed_kernel.mixed_choice`: the numpy
        path's exact mixed selection, to 1e-12 s) at the targets R (N, 3, 3), p (N, 3) [m] in the base frame;
        noted when faster than ``best`` [s] by more than the gain, as :meth:`.Evaluator.evaluate` notes it.
        Not answered (the numpy path's) where the kernel flags the base, the task's moves are not the chain
        the mixed kernel runs along, or the mixed time is within 1e-12 of the threshold.
        """
        if self.mixed_inputs is None:
            return False, None
        from .long_mixed_kernel import mixed_choice  # numba: imported (and compiled or loaded) on first use

        slots, turns = np.empty(self.N, dtype=np.int64), np.empty((self.N, self.nv), dtype=np.int64)
        first = getattr(mixed_choice, "signatures", None) == []
        with compile_note("the mixed programme's kernel") if first else nullcontext():
            t, status = mixed_choice(R, p, **self.mixed_inputs, out_slots=slots, out_turns=turns)
        threshold = best * (1 - self.note_gain)
        if status != 0 or abs(t - threshold) <= PICK_EDGE * best:
            return False, None
        return True, (float(t) if t < threshold else None)


def compiled_single(evaluator, branch: str, note_gain: float) -> CompiledSingle:
    """The evaluator's :class:`CompiledSingle` for ``branch``, kept on its task for the robot's own solver.

    ``rp.evaluate`` builds an evaluator per call; the kernel's inputs depend only on the task, the solver and
    the branch option, so they are built once per task (another solver gets its own each time).
    """
    task = evaluator.task
    own = evaluator.solver is task.robot.ik
    cache = task.__dict__.get("_compiled_single") if own else None
    if cache is None:
        cache = {}
        if own:
            object.__setattr__(task, "_compiled_single", cache)  # a frozen dataclass: its cache slot
    if branch not in cache:
        cache[branch] = CompiledSingle(evaluator, branch, note_gain)
    return cache[branch]
