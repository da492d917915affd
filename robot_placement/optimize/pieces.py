"""The pieces of minimax shared by its two solvers (SLSQP, :mod:`.minimax`; the sequential LP, :mod:`.sequential_lp`).

* :class:`Continuation`: one smooth piece of the task time (every pose keeps the IK solution of a
  reference selection), the function both solvers descend;
* :func:`epigraph_of`: the epigraph form's set-up of one run (the initial time t0, the scaled move
  times ``s_j = tau_j / u`` with ``u = TIME_UNIT t0``, the constraint groups of
  :mod:`.constraints`), :class:`Epigraph`;
* the constants of the rounds and of the stationarity test.

The dispatch between the solvers (and the free visiting order's rounds) is :func:`.local.local_minimax`.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import pinocchio as pin

from ..evaluation import Evaluation, targets_in_base
from ..evaluation.redundancy import can_continue, continue_polish, families_of
from ..sensitivity import joint_sensitivity
from .constraints import Layout, groups_of
from .problem import Problem

STALL_ITERATIONS = 5
# minimax measures its time variables in units of TIME_UNIT x the initial time, which makes it
# scale-free. SLSQP's path depends on the unit (its first steps are relative to it); over random
# starts in the shipped tasks' bounds 0.7 did best (within 1 % of the optimum: S-800 38 of 44
# feasible starts, planar 26 of 33, where the former fixed 1 s unit got 31 and 21).
TIME_UNIT = 0.7
MAX_ROUNDS = 6  # minimax: pieces optimized one after the other (a new selection at the end of each)
MAX_TURNS = 3  # minimax's pieces: whole turns tried per joint when centring a selection in the limits
DESCENT_TOL = 1e-8  # minimax's stationarity check: a decrease of less than this fraction of t0 is none


@dataclass(frozen=True)
class Piece:
    """The task on one smooth piece at one base: each pose's solution continued from a reference.

    Attributes:
        time: task time of these configurations [s] (eq. 1-2 summed over the moves).
        q: URDF joint values at each pose [rad], shape (N, nv).
        q_controller: controller angles at each pose [rad], shape (N, nv).
        joint_jacobians: d q_c / d x_b at each pose (eq. 12), shape (N, nv, 6).
        base_vector: the base (x, y, z, w, p, r) [m, rad], shape (6,) (the clearance rows read it).
    """

    time: float
    q: np.ndarray
    q_controller: np.ndarray
    joint_jacobians: np.ndarray
    base_vector: np.ndarray | None = None


class Continuation:
    """One smooth piece of the task time: every pose keeps the IK solution of a reference selection.

    The task time is piecewise smooth in the base: the selection (each pose's branch, eq. 3, and the
    2 pi wraps of its joints) changes where a joint limit is met or another selection becomes faster.
    On one piece each pose keeps its reference's branch label and takes the wrap nearest the
    reference configuration (the continuation of that IK solution), so the time is a max-of-smooth
    function of the base, the epigraph form is smooth, and joint limits are constraints instead of
    switches. The IK is the exact closed form; the Jacobians are eq. 12 at the continued solution.
    A piece ignores the joint limits (the optimizer's constraints carry them).
    """

    def __init__(self, prob: Problem, ref: Evaluation):
        robot = prob.task.robot
        self.prob, self.robot = prob, robot
        self.labels = np.asarray(robot.branch_index(ref.q)).reshape(-1)
        self.turn = np.where(robot.revolute, 2.0 * np.pi, 0.0)
        self.ref = self._centred(ref.q)
        self._cache: dict[bytes, Piece | None] = {}
        # a redundant (SRS) arm: each pose keeps its family, its arm angle polished from the reference's
        self.redundant = getattr(prob.evaluator.solver, "redundant", False)
        if self.redundant:
            R, p = targets_in_base(prob.task, ref.base_vector[None])
            self.psi, self.fam = families_of(prob.evaluator.solver, R[0], p[0], ref.q)

    def _centred(self, q: np.ndarray) -> np.ndarray:
        """q with each revolute joint turned by the whole turns (the same at every pose) that keep it farthest inside.

        Turning one joint by 2 pi k at every pose changes no joint motion (q_c = C u is linear), so
        it is the same task time; of these equal selections the piece starts on the one whose
        nearest limit (URDF, and controller over q_c) is farthest away. Otherwise a selection the
        evaluator returned with a joint at its limit (J6 at -400 deg where -40 deg times the same)
        would end the optimization at a limit that an equal selection does not have.
        """
        robot = self.robot
        q = q.copy()

        def room(u: np.ndarray) -> float:
            qc = robot.to_controller(u)
            return float(
                min(
                    np.min(u - robot.urdf_lower),
                    np.min(robot.urdf_upper - u),
                    np.min(qc - robot.lower),
                    np.min(robot.upper - qc),
                )
            )

        for j in np.nonzero(self.turn > 0)[0]:
            best, best_room = q, room(q)
            for turns in range(-MAX_TURNS, MAX_TURNS + 1):
                if turns == 0:
                    continue
                u = q.copy()
                u[:, j] += turns * self.turn[j]
                r = room(u)
                if r > best_room + 1e-12:
                    best, best_room = u, r
            q = best
        return q

    def _nearest(self, u: np.ndarray, ref: np.ndarray) -> np.ndarray:
        """u with every revolute joint shifted by the whole turns that bring it nearest ``ref``."""
        k = np.round(np.divide(ref - u, self.turn, out=np.zeros_like(u), where=self.turn > 0))
        return u + k * self.turn

    def evaluate(self, z: np.ndarray) -> Piece | None:
        """The piece at free coordinates z; None where a pose has no solution on its branch."""
        zb = np.asarray(z, float).tobytes()
        if zb in self._cache:
            return self._cache[zb]
        prob, robot, task = self.prob, self.robot, self.prob.task
        prob.evaluator.evaluations += 1  # an IK of every pose, with the Jacobians
        prob.evaluator.gradient_evaluations += 1
        x = prob.full(z)
        R, p = targets_in_base(task, x[None])
        solver = prob.evaluator.solver
        if self.redundant:
            return self._store(zb, self._redundant(R[0], p[0], x))
        if solver.name == "damped":  # the search of each pose's branch, started at the reference
            names = robot.branch_names
            warm = [{names[b]: u} for b, u in zip(self.labels, self.ref, strict=True)]
            sols = solver.solve_many(R[0], p[0], warm=warm, wanted=tuple(sorted({names[b] for b in self.labels})))
        else:
            sols = solver.solve_many(R[0], p[0])
        q = np.empty_like(self.ref)
        out = None
        for k in range(len(task.poses)):
            slots = np.nonzero(sols.valid[k] & (sols.branch[k] == self.labels[k]))[0]
            if not slots.size:
                break
            near = [self._nearest(sols.u[k, s], self.ref[k]) for s in slots]
            q[k] = min(near, key=lambda v: float(np.max(np.abs(v - self.ref[k]))))
        else:
            q_c = robot.to_controller(q)
            targets = [pin.SE3(R[0, k], p[0, k]) for k in range(len(task.poses))]
            S = np.array([joint_sensitivity(robot, q[k], targets[k], x) for k in range(len(targets))])
            time = sum(task.time_model.move_time(q_c[j] - q_c[i])[0] for i, j in task.moves)
            out = Piece(float(time), q, q_c, S, x)
        return self._store(zb, out)

    def _store(self, zb: bytes, out: Piece | None) -> Piece | None:
        if len(self._cache) > 4096:
            self._cache.clear()
        self._cache[zb] = out
        return out

    def _redundant(self, R: np.ndarray, p: np.ndarray, x: np.ndarray) -> Piece | None:
        """The piece of a redundant arm at targets R, p (base pose x): every pose on its family, the arm angles
        polished from the reference's (:func:`robot_placement.evaluation.redundancy.continue_polish`), the wraps
        nearest the reference; the Jacobians are eq. 12's pseudo-inverse completion, exact for the time where F is
        stationary in the arm angles (the envelope theorem)."""
        robot, task = self.robot, self.prob.task
        out = continue_polish(self.prob.evaluator, R, p, self.psi, self.fam)
        if out is None:
            return None
        q = self._nearest(out[0], self.ref)
        q_c = robot.to_controller(q)
        S = np.array([joint_sensitivity(robot, q[k], pin.SE3(R[k], p[k]), x) for k in range(len(q))])
        time = sum(task.time_model.move_time(q_c[j] - q_c[i])[0] for i, j in task.moves)
        return Piece(float(time), q, q_c, S, x)


@dataclass(frozen=True)
class Epigraph:
    """The epigraph form of one minimax run, at its start (see :func:`.minimax.minimax` for the scaling).

    Attributes:
        ev0: the start's evaluation on its branch, with its gradient.
        t0: its task time [s].
        starts, ends: the poses each move leaves and reaches, shape (n_moves,).
        unit_model: the time model's ``normalized()`` form (paper: accelerations a / max(a)).
        theta_u: ``u sqrt(max a)``, ``u = TIME_UNIT t0`` without the moves' constant overhead [sqrt(rad)]:
            the unit of the scaled times s (``tau_j = u s_j``).
        layout: the variables' layout (:class:`.constraints.Layout`).
        groups: the constraint groups (:func:`.constraints.groups_of`), the time rows first.
        reselect: the branch rule of the selection made again after each piece (``auto`` or the branch).
        lazy: a redundant arm continued on its SRS families (iterates kept at their piece's time).
        use_pieces: the run goes piece by piece (every solution at a base is known: closed forms, or ``lazy``).
        idle: every move takes 0 s at the start (identical poses): nothing to optimize.
    """

    ev0: Evaluation
    t0: float
    starts: np.ndarray
    ends: np.ndarray
    unit_model: object
    theta_u: float
    layout: Layout
    groups: list
    reselect: str
    lazy: bool
    use_pieces: bool
    idle: bool

    def scaled_times(self, ev) -> np.ndarray:
        """The move times of ev (a piece or an evaluation) as the variables s (feasible for the time rows)."""
        dq = np.abs(ev.q_controller[self.ends] - ev.q_controller[self.starts])
        return np.max(self.unit_model.joint_times(dq), axis=1) / self.theta_u * (1 + 1e-9) + 1e-9

    def idle_result(self, z0: np.ndarray) -> tuple:
        """The run's answer where :attr:`idle` (the start, unchanged)."""
        return (
            z0.copy(),
            self.ev0,
            0,
            [z0.copy()],
            [self.t0],
            ("the task takes 0 s (its poses are identical): nothing to optimize"),
        )


def epigraph_of(prob: Problem, z0: np.ndarray, branch: str) -> Epigraph | None:
    """The epigraph form at the start z0 (free coordinates [m, rad]) on ``branch``; None where z0 is unreachable.

    The caps are computed from the joint motions and the model's ``normalized()`` form only (see
    :func:`.minimax.minimax`): the same numbers for a task whose accelerations are all scaled.
    """
    task, robot = prob.task, prob.task.robot
    ev0 = prob.evaluate(z0, branch, gradient=True)
    if ev0 is None:
        return None
    t0 = ev0.time
    starts = np.array([i for i, _ in task.moves])
    ends = np.array([j for _, j in task.moves])
    unit_model = task.time_model.normalized()  # paper: accelerations a / max(a), exactly 1 for equal ones
    dq0 = np.abs(ev0.q_controller[ends] - ev0.q_controller[starts])  # (nm, nv) [rad]
    theta = np.max(unit_model.joint_times(dq0), axis=1)  # move times x sqrt(max a) [sqrt(rad)]
    idle = not t0 > 0.0 or not np.sum(theta) > 0.0  # every move takes 0 s (identical poses), at every base
    theta_u = TIME_UNIT * float(np.sum(theta))  # u sqrt(max a), u = TIME_UNIT t0: tau_j = u s_j
    layout = Layout(prob.free, starts, ends, len(task.poses))
    groups = [] if idle else groups_of(layout, robot, unit_model, theta_u, prob.guard, prob.evaluator.cell)
    # pieces need every solution at a base (a closed form, or one per branch for a non-redundant arm);
    # a redundant arm's IK has a continuum of solutions: on the SRS closed form a piece keeps each pose's
    # family and polishes its arm angle (compiled time models), else the arm is optimized on the evaluator's choice
    lazy = robot.nv > robot.task_dim and can_continue(task, prob.evaluator.solver)
    use_pieces = robot.nv <= robot.task_dim or lazy
    reselect = "auto" if task.branch == "auto" else branch  # the choice made again after each piece
    return Epigraph(ev0, t0, starts, ends, unit_model, theta_u, layout, groups, reselect, lazy, use_pieces, idle)
