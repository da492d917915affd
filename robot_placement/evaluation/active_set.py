"""The exact finish of a redundant arm's arm angles at one base: the active set solved, joint limits included.

The compiled polish (``srs_kernel.polish``: a pattern search on a product lattice of the arm angles and a step
along the valley of F's kinks) can stop short of a point where F is not stationary: where the optimum has a
pose on a joint limit at the edge of its in-limit window of psi and the other poses move with it (the Panda's
narrow q7 windows, 0.5 deg short and +0.09 % in ``tests/evaluation/test_redundancy_panda.py``). This finish
solves the epigraph form of F over the arm angles of one candidate (its families fixed) with SLSQP,

    minimize sum_m tau_m  s.t.  d_i(tau_m) -+ (q_i(b; psi_b) - q_i(a; psi_a)) >= 0,  lower <= u(psi_k) <= upper,

every row smooth in psi with its exact derivative ``du/dpsi`` from ``[J; g] du = [0; dpsi]`` (J the tip's
Jacobian, g = d psi / d u: joint 7's row for the Panda, the arm angle's for an SRS arm), so a joint limit met at
the optimum is an active row and the solution lies on it. It is taken only where it lowers F by more than
``GAIN`` of itself, every pose solved, FK checked and inside the limits without tolerance: the kernel's answer
stays otherwise. It runs once per base, on the fastest candidate (an upper bound of the other options' times
stays one).
"""

from __future__ import annotations

import numpy as np
import pinocchio as pin

from ..ik import POSITION_TOL, ROTATION_TOL

GAIN = 1e-12  # [-] the finish is taken where it lowers F by more than this fraction
LIMIT_MARGIN = 1e-11  # [rad] the limit rows hold the joints this far inside (SLSQP keeps rows to ~1e-12)
MAX_ITERATIONS = 8  # SLSQP iterations of one finish (4 on the Panda's narrow window; its answer is taken if faster)
RESTARTS = 2  # finishes in a row, from the last one's answer while it stopped at MAX_ITERATIONS and lowered F by more
# than RESTART_GAIN (8 iterations once: +0.16 % above a brute force on the Panda; 30 at once can end where a pose is
# not solved; 4 restarts: evaluate_many +43 % CPU on panda_floor, 2: +22 %)
RESTART_GAIN = 1e-4  # [-]
SWITCH_GAIN = 1e-3  # [-] a family is tried at a pose where it gives F within this fraction of the current one ...
JUNCTION = 0.01  # [turns] ... and its solution is within this of the current one in every joint (near a fold)
SAME_TOL = 1e-9  # [rad] two families' solutions closer than this in every joint are one configuration
SWITCH_ROUNDS = 3  # family switches tried after a finish, at most
TIME_UNIT = 0.7  # the move-time variables in units of this times the start's time (minimax's scaling)


def kernel_solve(arrays, R, p, psi, fam):
    """Solutions of families fam (N,) at arm angles psi (N,) of targets R (N, 3, 3), p (N, 3) [m] by the compiled
    closed forms (``srs_kernel.setup``, ``solve`` and, for a near-SRS arm, ``newton`` on the real chain), the limits
    not applied: u (N, 7) [rad], ok (N,). ``arrays``: ``redundancy._compiled_arrays`` (geo, chain, ...)."""
    from ..ik import srs_kernel as K  # numba: compiled already where the arrays are (the evaluation ran)

    geo, chain = arrays[0], arrays[1]
    Z, P, R0, sc = geo
    N = len(psi)
    u, ok = np.zeros((N, 7)), np.zeros(N, dtype=bool)
    pre, work = np.zeros(K.PRE_SIZE), np.zeros((4, 7, 7))
    for n in range(N):
        Rn, pn = np.ascontiguousarray(R[n], dtype=float), np.ascontiguousarray(p[n], dtype=float)
        K.setup(Z, P, R0, sc, Rn, pn, pre)
        ok[n] = K.solve(Z, P, sc, pre, float(psi[n]), int(fam[n]), u[n])
        if ok[n] and len(sc) <= 5 and sc[4] > 0:  # near-SRS: Newton steps on the real chain
            ok[n] = K.newton(*chain, P, Rn, pn, pre, float(psi[n]), u[n], work)
    ok &= np.all(np.isfinite(u), axis=1)
    return np.where(ok[:, None], u, 0.0), ok


def solve_family(solver, R, p, psi, fam, arrays=None):
    """Solutions of families fam (N,) at arm angles psi (N,) of targets R (N, 3, 3), p (N, 3) [m] on the real
    chain: u (N, 7) [rad], ok (N,) (FK checked to the IK's tolerance); by the compiled closed forms where
    ``arrays`` are given (:func:`kernel_solve`)."""
    if arrays is not None:
        u, ok = kernel_solve(arrays, R, p, psi, fam)
        robot = solver.robot
        dp, dR = robot.space.frame_errors(robot.chain.frames(u), R, p)
        return u, ok & (dp <= POSITION_TOL) & (dR <= ROTATION_TOL)
    own = getattr(solver, "solve_parameter", None)  # the Panda's closed form at q7 = psi
    if own is not None:
        u, ok = own(R, p, psi, fam)
    else:
        from ..ik.srs import solve_srs_at

        chain = solver.robot.chain if solver.params.polish else None
        u, ok = solve_srs_at(solver.params, R, p, psi, chain, fam, newton=solver.params.polish)
    ok = np.asarray(ok, dtype=bool) & np.all(np.isfinite(u), axis=-1)
    u = np.where(ok[:, None], u, 0.0)
    robot = solver.robot
    dp, dR = robot.space.frame_errors(robot.chain.frames(u), R, p)
    return u, ok & (dp <= POSITION_TOL) & (dR <= ROTATION_TOL)


ROW_STEP = 1e-6  # [rad] central differences of an SRS arm's arm angle in the joints


def parameter_row(solver, u: np.ndarray) -> np.ndarray:
    """g = d psi / d u at u (7,) [rad]: joint 7's row for the Panda; for an SRS arm the arm angle's full gradient
    (central differences of :func:`~robot_placement.ik.srs.arm_angles`, one batched FK: the wrist point moves with
    the joints when the base does, so the row of the Newton steps, which holds it, is not the one needed)."""
    if getattr(solver, "name", None) == "panda":
        g = np.zeros(7)
        g[6] = 1.0
        return g
    from ..ik.srs import arm_angles

    U = np.repeat(np.asarray(u, float)[None], 14, axis=0)
    U[np.arange(7), np.arange(7)] += ROW_STEP
    U[7 + np.arange(7), np.arange(7)] -= ROW_STEP
    psi = arm_angles(solver.params, solver.robot.chain, U)
    return np.angle(np.exp(1j * (psi[:7] - psi[7:]))) / (2.0 * ROW_STEP)


def sensitivities(solver, u: np.ndarray, p_tip: np.ndarray, M: np.ndarray | None):
    """du / dx_b (7, 6) at a fixed arm angle (None without M) and du / dpsi (7,) at a fixed base, of the solution
    u [rad] of a tip at p_tip (base frame [m]); M: :func:`~robot_placement.poses.base_twist_jacobian` of the base.

    ``[J; g] du = [-A M dx_b; dpsi]``, J the tip's LOCAL_WORLD_ALIGNED Jacobian and ``A M`` the tip's twist per
    base DOF (as :func:`~robot_placement.sensitivity.joint_sensitivity`).
    """
    robot = solver.robot
    model, data = robot.model, robot.data
    pin.computeJointJacobians(model, data, u)
    J = pin.getFrameJacobian(model, data, robot.tip_id, pin.LOCAL_WORLD_ALIGNED)[robot.space.rows]
    K = np.vstack([J, parameter_row(solver, u)[None]])
    B = np.zeros((7, 7))  # columns: the six base DOFs (tip held, psi fixed), then psi (base fixed)
    B[-1, 6] = 1.0
    if M is not None:
        A = np.eye(6)
        A[:3, 3:] = -pin.skew(p_tip)
        B[:-1, :6] = -(A @ M)[robot.space.rows]
    sol = np.linalg.solve(K, B)
    return (sol[:, :6] if M is not None else None), sol[:, 6]


def _sequence_time(tm, Q: np.ndarray, moves) -> float:
    """F of controller angles Q (N, nv) over the moves [s] (eq. 1-2 summed)."""
    return float(sum(tm.move_time(Q[j] - Q[i])[0] for i, j in moves))


def finish(task, solver, R, p, psi0: np.ndarray, fam: np.ndarray, u0: np.ndarray, cycle: bool, arrays=None):
    """:func:`finish_run` without its iteration flag: (psi, u, F) or None."""
    got, _ = finish_run(task, solver, R, p, psi0, fam, u0, cycle, arrays)
    return got


def finish_run(task, solver, R, p, psi0: np.ndarray, fam: np.ndarray, u0: np.ndarray, cycle: bool, arrays=None):
    """The candidate's arm angles psi0 (N,) [rad] finished exactly (module docstring), or None where it does not
    lower F (the sequence time of its solutions u0 (N, 7), the kernel's) by more than ``GAIN``.

    Args:
        R, p: the targets in the base frame (N, 3, 3), (N, 3) [m]; fam: the families (N,); cycle: the moves close.
        arrays: the compiled kernels' arrays (:func:`kernel_solve`), or None for the numpy closed forms.

    Returns:
        (psi (N,), u (N, 7) in the limits, F [s]) or None, and whether SLSQP stopped at ``MAX_ITERATIONS`` (a restart
        from its answer may go on).
    """
    from scipy.optimize import minimize  # imported where a finish runs (import robot_placement does not load it)

    robot, tm = task.robot, task.time_model
    N = len(psi0)
    moves = [(k, k + 1) for k in range(N - 1)] + ([(N - 1, 0)] if cycle and N > 1 else [])
    if not moves:
        return None, False
    a = np.array([m[0] for m in moves])
    b = np.array([m[1] for m in moves])
    nm, nv = len(moves), robot.nv
    turn = np.where(robot.revolute, 2.0 * np.pi, 0.0)
    unit_model = tm.normalized()
    theta = np.max(unit_model.joint_times(np.abs(u0[b] @ robot.C.T - u0[a] @ robot.C.T)), axis=1)
    theta_u = TIME_UNIT * float(np.sum(theta))
    if not theta_u > 0.0:
        return None, False
    lo_u, hi_u = robot.urdf_lower + LIMIT_MARGIN, robot.urdf_upper - LIMIT_MARGIN
    lo_c, hi_c = robot.lower + LIMIT_MARGIN, robot.upper - LIMIT_MARGIN
    rows_u = np.isfinite(robot.urdf_lower), np.isfinite(robot.urdf_upper)
    rows_c = np.isfinite(robot.lower), np.isfinite(robot.upper)
    cache: dict[bytes, tuple | None] = {}

    def at(psi):
        key = psi.tobytes()
        if key not in cache:
            u, ok = solve_family(solver, R, p, psi, fam, arrays)
            if not ok.all():
                cache[key] = None
            else:
                k = np.round(np.divide(u0 - u, turn, out=np.zeros_like(u), where=turn > 0))
                u = u + k * turn  # the turn nearest the kernel's (in its limits)
                du = np.array([sensitivities(solver, u[n], p[n], None)[1] for n in range(N)])  # (N, 7)
                cache[key] = (u, du)
        return cache[key]

    n_rows = 2 * nm * nv + N * int(sum(r.sum() for r in rows_u + rows_c))

    done: dict[bytes, tuple] = {}

    def rows(v):
        key = v.tobytes()
        if key not in done:
            done.clear()  # SLSQP asks for the values and then the Jacobian at the same point
            done[key] = _rows(v)
        return done[key]

    def _rows(v):
        psi, s = v[:N], v[N:]
        got = at(np.array(psi))
        if got is None:
            return -np.ones(n_rows), np.zeros((n_rows, N + nm))
        u, du = got
        Q, dQ = u @ robot.C.T, du @ robot.C.T  # (N, nv)
        cap, dcap = unit_model.motion_caps(theta_u, s)  # (nm, nv)
        dq = Q[b] - Q[a]
        c = [(cap - dq).ravel(), (cap + dq).ravel()]
        Jt = np.zeros((nm, nv, N + nm))
        for m in range(nm):
            Jt[m, :, b[m]] += dQ[b[m]]
            Jt[m, :, a[m]] -= dQ[a[m]]
            Jt[m, :, N + m] = dcap[m]
        Jm = Jt.copy()
        Jm[:, :, :N] *= -1.0  # cap - dq: d/dpsi = -d dq/dpsi (cap + dq: + d dq/dpsi)
        J = [Jm.reshape(nm * nv, -1), Jt.reshape(nm * nv, -1)]
        for vals, dvals, (lo_ok, hi_ok), lo, hi in ((u, du, rows_u, lo_u, hi_u), (Q, dQ, rows_c, lo_c, hi_c)):
            for n in range(N):
                Jn = np.zeros((nv, N + nm))
                Jn[:, n] = dvals[n]
                c += [(vals[n] - lo)[lo_ok], (hi - vals[n])[hi_ok]]
                J += [Jn[lo_ok], -Jn[hi_ok]]
        return np.concatenate(c), np.concatenate(J)

    got = at(np.asarray(psi0, float))
    if got is None:
        return None, False
    Q0 = got[0] @ robot.C.T
    F0 = _sequence_time(tm, Q0, moves)
    s0 = np.max(unit_model.joint_times(np.abs(Q0[b] - Q0[a])), axis=1) / theta_u * (1 + 1e-9) + 1e-9
    res = minimize(
        lambda v: float(np.sum(v[N:])),
        np.concatenate([psi0, s0]),
        jac=lambda v: np.concatenate([np.zeros(N), np.ones(nm)]),
        method="SLSQP",
        bounds=[(None, None)] * N + [(0.0, None)] * nm,
        constraints=[{"type": "ineq", "fun": lambda v: rows(v)[0], "jac": lambda v: rows(v)[1]}],
        options={"maxiter": MAX_ITERATIONS, "ftol": 1e-13},
    )
    capped = res.status == 9  # SLSQP's "iteration limit reached"
    psi = np.array(res.x[:N])
    got = at(psi)
    if got is None:
        return None, False
    u = got[0]
    if not (np.all((u >= robot.urdf_lower) & (u <= robot.urdf_upper))):
        return None, False
    Q = u @ robot.C.T
    if not np.all((Q >= robot.lower) & (Q <= robot.upper)):
        return None, False
    F = _sequence_time(tm, Q, moves)
    if not F < F0 * (1.0 - GAIN):
        return None, False
    return (psi, u, F), capped


def switch_families(task, solver, R, p, psi, fam, u, F, cycle: bool, arrays=None):
    """A finished candidate continued across the junctions of its families: where, at one pose's arm angle, another
    family's solution is within ``JUNCTION`` turns of the current one and gives F within ``SWITCH_GAIN`` of it (two
    families meet where they are one double root, at the end of the interval of psi where they exist: the Panda's
    families 2 and 3 at joint 5 = pi/2, F continuous across them), that family is finished (:func:`finish_run`, up
    to ``RESTARTS`` times) and taken where it is faster; repeated up to ``SWITCH_ROUNDS`` times.

    The finish keeps the families fixed, so without this a descent of F that goes on through such a fold (psi turning
    back on the other family) stops on it (3-pose open Panda task, base 7 of
    ``tests/evaluation/test_redundancy_panda.py``: 2.1780 s on family 2 at pose 2's fold, 2.1476 s on family 3).

    Args:
        psi (N,) [rad], fam (N,), u (N, 7) [rad], F [s]: the finished candidate; the rest as :func:`finish`.

    Returns:
        (psi, fam, u, F) of a faster candidate, or None.
    """
    robot, tm = task.robot, task.time_model
    N = len(psi)
    moves = [(k, k + 1) for k in range(N - 1)] + ([(N - 1, 0)] if cycle and N > 1 else [])
    if not moves:
        return None
    n_fam = 8
    best = None
    for _ in range(SWITCH_ROUNDS):
        tried = None
        for k in range(N):
            others = np.array([f for f in range(n_fam) if f != fam[k]])
            uk, ok = solve_family(
                solver,
                np.repeat(R[k : k + 1], len(others), 0),
                np.repeat(p[k : k + 1], len(others), 0),
                np.full(len(others), psi[k]),
                others,
                arrays,
            )
            ok &= np.all((uk >= robot.urdf_lower) & (uk <= robot.urdf_upper), axis=1)
            # a family whose solution is the current one (the Panda's families 3 and 7 can coincide) adds nothing
            gap = np.max(np.abs(uk - u[k]), axis=1)
            for j in np.nonzero(ok & (gap > SAME_TOL) & (gap <= JUNCTION * 2.0 * np.pi))[0]:
                u1 = u.copy()
                u1[k] = uk[j]
                F1 = _sequence_time(tm, u1 @ robot.C.T, moves)
                if F1 <= F * (1.0 + SWITCH_GAIN):
                    fam1 = fam.copy()
                    fam1[k] = others[j]
                    got, start, F_start = None, (psi, u1), F1
                    for _ in range(RESTARTS):
                        step, capped = finish_run(task, solver, R, p, start[0], fam1, start[1], cycle, arrays)
                        if step is None:
                            break
                        got, start = step, (step[0], step[1])
                        if not (capped and step[2] < F_start * (1.0 - RESTART_GAIN)):
                            break
                        F_start = step[2]
                    if got is not None and got[2] < F * (1.0 - GAIN):
                        if tried is None or got[2] < tried[3]:
                            tried = (got[0], fam1, got[1], got[2])
        if tried is None:
            break
        psi, fam, u, F = tried
        best = tried
    return best
