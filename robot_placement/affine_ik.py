"""The program's joints over a cell of bases, enclosed through the closed-form IK in Taylor-model arithmetic.

For a cell of base vectors ``x = c + h * eps`` (``eps in [-1, 1]^K`` over the K DOFs the tolerance spans,
x = (x, y, z, w, p, r) [m, rad], ``R_b = Rz(r) Ry(p) Rx(w)``), each pose's target in the base frame is eq. 4-5,
``R = R_b^T R_w``, ``p = R_b^T (p_w - x_b)``, and the program's joints are the closed form of its IK slot
(:mod:`robot_placement.ik.opw`, :mod:`robot_placement.ik.ur`) evaluated on these, step for step, in the
first-order Taylor models of :mod:`robot_placement.affine`: every joint is ``u_c + g . eps`` within a proven
remainder over the whole cell. What the enclosure proves where it closes:

* **reach**: every square root, arcsine and arccosine of the closed form has its argument strictly inside its
  domain over the cell (OPW: the shoulder's ``cx0^2 + cy0^2 - b^2 > 0`` and the elbow's
  ``(c2 + k)^2 - s^2 > 0``, ``s^2 - (c2 - k)^2 > 0``; UR: ``|d4 / r| < 1`` and ``|c3| < 1``), so the slot's solution
  exists at every base of the cell (the solver's own tests are these, with a tolerance that only admits more);
* **no singularity**: ``|det J|`` factors into the closed form's quantities (OPW, the 6x6 tip Jacobian's
  determinant does not depend on the reference point or frame: ``|cx1| sqrt(f_out f_in) / 2 |sin th5|``; UR:
  ``|a2 a3 sin t3 sin t5| sqrt(r^2 - d4^2)``), each enclosed, so its lower bound over the cell is proven
  (tests/test_affine_ik.py checks both identities against the computed manipulability);
* **branch and wrap**: each atan2 is taken relative to its centre's angle and must keep its operands away from
  the origin (:func:`robot_placement.affine.atan2`), so every joint is continuous over the cell and equal modulo
  2 pi to the slot's value; the program takes the 2 pi wrap nearest its taught configuration, which is this
  continuous value shifted by the one multiple of 2 pi fixed at the centre wherever the enclosed range stays
  within pi of the taught joint (checked). The slot's sign choices (shoulder ``+-sqrt``, elbow ``+-sin beta``,
  wrist ``sigma``) are fixed by the formula, and the robot's branch tests, evaluated on the enclosed joints by
  forward kinematics in the same arithmetic (:func:`branch_tests_kept`), keep the program's label's signs over
  the cell: the held path's check (the slot's label equal to the pose's) passes at every base of it, so the
  program is this slot there (up to the forward kinematics' 1e-9 check, which exact arithmetic passes).

Floating point: the constants (arm parameters, task poses) are the doubles the evaluator uses; the arithmetic
is not directed-rounded, every operation's remainder is inflated instead (:data:`robot_placement.affine.ROUND_REL`).

SI inside: m, rad.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from . import affine as af
from .affine import Affine
from .box_cells import ProvenBound, _halve, _tangent_bound

WRIST_TOL = 1e-12  # as ik.ur.WRIST_TOL: below this |sin t5| the UR closed form takes theta6 as free


def _linear(terms, coefs) -> Affine:
    """sum_i coefs[i] * terms[i] (constants, floats or arrays broadcast over the batch)."""
    out = None
    for t, a in zip(terms, coefs, strict=True):
        if np.all(np.asarray(a) == 0.0):
            continue
        v = t * a
        out = v if out is None else out + v
    if out is None:
        return terms[0] * 0.0
    return out


def targets(center: np.ndarray, h: np.ndarray, dofs: np.ndarray, Rw: np.ndarray, pw: np.ndarray):
    """Eq. 4-5 over cells: the targets in the base frame as Taylor models, rotations R[i][j] and positions p[i].

    Args:
        center, h: cells' centres and half-widths (C, 6) [m, rad]; dofs: the K DOFs with h > 0.
        Rw, pw: the poses in the world frame (N, 3, 3), (N, 3) [m].

    Returns:
        (R, p): nested lists of :class:`Affine` of shape (C, N) (coefficients per eps of ``dofs``).
    """
    C, K = len(center), len(dofs)
    x = []
    for j in range(6):
        g = np.zeros((K, C, 1))
        if j in dofs:
            g[list(dofs).index(j), :, 0] = h[:, j]
        x.append(Affine(center[:, j, None], g, np.zeros((C, 1))))
    cw, sw = af.cos(x[3]), af.sin(x[3])
    cp, sp = af.cos(x[4]), af.sin(x[4])
    cr, sr = af.cos(x[5]), af.sin(x[5])
    crsp, srsp = cr * sp, sr * sp
    E = [
        [cr * cp, crsp * sw - sr * cw, crsp * cw + sr * sw],
        [sr * cp, srsp * sw + cr * cw, srsp * cw - cr * sw],
        [-sp, cp * sw, cp * cw],
    ]  # R_b = E (poses.rotation_entries)
    R = [[_linear([E[a][i] for a in range(3)], [Rw[:, a, j] for a in range(3)]) for j in range(3)] for i in range(3)]
    d = [-x[a] + pw[:, a] for a in range(3)]
    p = [_sum([E[a][i] * d[a] for a in range(3)]) for i in range(3)]
    return R, p


def _sum(terms) -> Affine:
    out = terms[0]
    for t in terms[1:]:
        out = out + t
    return out


def _flange(R, p, Rb: np.ndarray, tb: np.ndarray, Rf: np.ndarray, tf: np.ndarray):
    """``T = T_b^-1 [R p] T_f^-1`` (constant T_b = (Rb, tb), T_f = (Rf, tf)): rotation E[i][j], position q[i]."""
    RRf = [[_linear([R[a][b] for b in range(3)], [Rf[j, b] for b in range(3)]) for j in range(3)] for a in range(3)]
    E = [[_linear([RRf[a][j] for a in range(3)], [Rb[a, i] for a in range(3)]) for j in range(3)] for i in range(3)]
    pt = [p[a] - tb[a] for a in range(3)]
    q = [_linear(pt, [Rb[a, i] for a in range(3)]) - _linear(E[i], list(tf)) for i in range(3)]
    return E, q


def opw_joints(params, R, p, slot: np.ndarray):
    """The OPW closed form (:func:`robot_placement.ik.opw.solve_opw`) of slots ``slot`` (N,), enclosed.

    Returns:
        (u, w): the six URDF joints before the 2 pi wrap (Affine (C, N) each) and |det J| (Affine (C, N)).
    """
    P = params
    sh = np.where(slot // 4 == 0, 1.0, -1.0)
    el = np.where((slot // 2) % 2 == 0, 1.0, -1.0)
    wr = np.where(slot % 2 == 0, 1.0, -1.0)
    Rb, tb = P.T_base_opw[:3, :3], P.T_base_opw[:3, 3]
    Rf, tf = P.T_flange_tip[:3, :3], P.T_flange_tip[:3, 3]
    # 1. flange and wrist centre in the OPW base frame
    E, pe = _flange(R, p, Rb, tb, Rf, tf)
    c = [pe[i] - E[i][2] * P.c4 for i in range(3)]
    # 2. shoulder: cx1 = +-sqrt(cx0^2 + cy0^2 - b^2), th1 = atan2(cy0, cx0) - atan2(b, cx1)
    m = af.sqrt(af.square(c[0]) + af.square(c[1]) - P.b * P.b)
    cx1 = m * sh
    b_const = cx1 * 0.0 + P.b
    th1 = af.atan2(c[1], c[0]) - af.atan2(b_const, cx1)
    # 3. elbow
    k = float(np.hypot(P.a2, P.c3))
    psi3 = float(np.arctan2(P.a2, P.c3))
    x = cx1 - P.a1
    zz = c[2] - P.c1
    s2 = af.square(x) + af.square(zz)
    f_out = -s2 + (P.c2 + k) ** 2
    f_in = s2 - (P.c2 - k) ** 2
    inside = (f_out.lo() > 0.0) & (f_in.lo() > 0.0)
    root = af.sqrt(f_out * f_in)
    cos_b = (s2 - (P.c2 * P.c2 + k * k)) * (1.0 / (2.0 * P.c2 * k))
    sin_b = root * (el / (2.0 * P.c2 * k))
    beta = af.atan2(sin_b, cos_b)
    th3 = beta - psi3
    th2 = af.atan2(x, zz) - af.atan2(sin_b * k, cos_b * k + P.c2)
    # 4. wrist: R_ce = Ry(th2 + th3)^T Rz(th1)^T R_0e, ZYZ angles
    c1_, s1_ = af.cos(th1), af.sin(th1)
    th23 = th2 + th3
    c23, s23 = af.cos(th23), af.sin(th23)
    A0 = [c1_ * E[0][j] + s1_ * E[1][j] for j in range(3)]
    A1 = [c1_ * E[1][j] - s1_ * E[0][j] for j in range(3)]
    A2 = E[2]
    Rce0 = [c23 * A0[j] - s23 * A2[j] for j in range(3)]
    Rce1 = A1
    Rce22 = s23 * A0[2] + c23 * A2[2]
    th4 = af.atan2(Rce1[2] * wr, Rce0[2] * wr)
    c4_, s4_ = af.cos(th4), af.sin(th4)
    m02 = c4_ * Rce0[2] + s4_ * Rce1[2]
    m10 = c4_ * Rce1[0] - s4_ * Rce0[0]
    m11 = c4_ * Rce1[1] - s4_ * Rce0[1]
    th5 = af.atan2(m02, Rce22)
    th6 = af.atan2(m10, m11)
    th = [th1, th2, th3, th4, th5, th6]
    u = [th[j] * float(P.signs[j]) + float(P.offsets[j]) for j in range(6)]
    w = m * root * 0.5 * af.hypot(Rce0[2], Rce1[2])
    w = Affine(w.c, w.g, np.where(inside, w.r, np.inf), w._norm)
    return u, w


def ur_joints(params, R, p, slot: np.ndarray):
    """The UR closed form (:func:`robot_placement.ik.ur.solve_ur`) of slots ``slot`` (N,), enclosed.

    Returns:
        (u, w) as :func:`opw_joints`.
    """
    P = params
    s_sign = slot // 4  # 0 or 1
    w_sgn = np.where((slot // 2) % 2 == 0, 1.0, -1.0)
    e_sgn = np.where(slot % 2 == 0, 1.0, -1.0)
    Tb, Tf = P.T_base_ur, P.T_flange_tip
    E, p06 = _flange(R, p, Tb[:3, :3], Tb[:3, 3], Tf[:3, :3], Tf[:3, 3])
    p5 = [p06[i] - E[i][2] * P.d6 for i in range(3)]
    # shoulder: theta1 = phi + asin(d4 / r) or phi + pi - asin(d4 / r)
    rr = af.square(p5[0]) + af.square(p5[1])
    r = af.sqrt(rr)
    phi = af.atan2(p5[1], p5[0])
    asn = af.asin(af.reciprocal(r) * P.d4)
    t1 = phi + asn * np.where(s_sign == 0, 1.0, -1.0) + np.where(s_sign == 0, 0.0, np.pi)
    c1, s1 = af.cos(t1), af.sin(t1)

    def dot_z1(col):
        return E[0][col] * s1 - E[1][col] * c1

    vx, vy = dot_z1(0), dot_z1(1)
    s5_abs = af.hypot(vx, vy)
    t5 = af.atan2(s5_abs, dot_z1(2)) * w_sgn
    t6 = af.atan2(vy * (-w_sgn), vx * w_sgn)
    c5, s5, c6, s6 = af.cos(t5), af.sin(t5), af.cos(t6), af.sin(t6)
    z4 = [-(E[i][0] * s6) - E[i][1] * c6 for i in range(3)]
    c5c6, c5s6 = c5 * c6, c5 * s6
    x4 = [E[i][0] * c5c6 - E[i][1] * c5s6 - E[i][2] * s5 for i in range(3)]
    p4 = [p5[i] - z4[i] * P.d5 for i in range(3)]
    px = c1 * p4[0] + s1 * p4[1]
    py = p4[2] - P.d1
    c3 = (af.square(px) + af.square(py) - (P.a2 * P.a2 + P.a3 * P.a3)) * (1.0 / (2.0 * P.a2 * P.a3))
    t3 = af.acos(c3) * e_sgn
    s3 = af.sin(t3)
    t2 = af.atan2(py, px) - af.atan2(s3 * P.a3, c3 * P.a3 + P.a2)
    t234 = af.atan2(x4[2], c1 * x4[0] + s1 * x4[1])
    t4 = t234 - t2 - t3
    theta = [t1, t2, t3, t4, t5, t6]
    u = [(theta[j] - float(P.offsets[j])) * float(P.signs[j]) for j in range(6)]
    shoulder = af.sqrt(rr - P.d4 * P.d4)
    w = s3 * s5_abs * shoulder * abs(P.a2 * P.a3)
    w = Affine(w.c, w.g, np.where(s5_abs.lo() > WRIST_TOL, w.r, np.inf), w._norm)
    return u, w


def branch_tests_kept(robot, u, labels: np.ndarray) -> np.ndarray:
    """Whether every base of the cell keeps each pose's branch label, proven, shape (C, N).

    The robot's branch tests (:func:`robot_placement.robot.branches.branch_value`: ``sin(u_j)``, or the shoulder
    and elbow tests' triple products of joint origins and axes) are evaluated on the enclosed joints ``u`` (six
    :class:`Affine` of shape (C, N)) by the chain's forward kinematics in the same arithmetic (``R Rot(u) = R +
    sin(u) R K + (1 - cos u) R K^2``, as ``Chain.frames``); a label is kept where each test's range stays on the
    side of 0 its bit in ``labels`` (N,) says (``branch_index``: bit 1 for a negative value).
    """
    tests = robot.branch_tests
    chain = robot.chain
    ok = np.ones(np.broadcast_shapes(*(a.c.shape for a in u)), bool)
    if not tests:
        return ok
    need = max([t.point or 0 for t in tests] + [max(t.joints) for t in tests])
    ps, zs = [], []
    if any(t.type != "joint_sign" for t in tests):
        like = u[0] * 0.0
        R = af.constant(np.eye(3), like)
        p = af.constant(np.zeros(3), like)
        for j in range(need):
            p = p + af.matmul_const(R, chain.place_p[j])
            R = af.matmul_const(R, chain.place_R[j])
            z = af.matmul_const(R, chain.axes[j])
            ps.append(p)
            zs.append(z)
            if j + 1 < need:
                s_, v_ = af.expand(af.sin(u[j])), af.expand(-af.cos(u[j]) + 1.0)
                R = R + af.mul(s_, af.matmul_const(R, chain._K[j])) + af.mul(v_, af.matmul_const(R, chain._K2[j]))
    T = len(tests)
    for i, t in enumerate(tests):
        if t.type == "joint_sign":
            value = af.sin(u[t.joints[0] - 1])
        else:
            a, b = t.joints[0] - 1, t.joints[1] - 1
            c = ps[t.point - 1]
            if t.type == "shoulder":
                v1, v2, v3 = c - ps[a], zs[a], zs[b]
            else:
                v1, v2, v3 = ps[b] - ps[a], c - ps[b], zs[a]
            value = af.dot(af.cross(v1, v2), v3)
        negative = ((labels >> (T - 1 - i)) & 1) == 1
        ok &= value.ok() & np.where(negative, value.hi() < 0.0, value.lo() > 0.0)
    return ok


@dataclass(frozen=True, eq=False)
class JointEnclosure:
    """:func:`joint_enclosure` of C cells and N poses.

    Attributes:
        u: the program's URDF joints over each cell: within ``u_rem`` of ``u_c + u_g . eps`` (the wrap applied),
            shapes (C, N, nv), (C, N, nv, K), (C, N, nv) [rad].
        q_c, q_g, q_rem: the controller joints ``C u`` the same way.
        w_low: a lower bound of the manipulability |det J| over the cell, (C, N) (0 where not closed).
        closed: every pose of the cell enclosed (reach, no singularity, continuous branch and wrap, the branch
            label kept), (C,).
        labels: the branch label of each pose proven kept over the cell (:func:`branch_tests_kept`), (C, N).
    """

    u_c: np.ndarray
    u_g: np.ndarray
    u_rem: np.ndarray
    q_c: np.ndarray
    q_g: np.ndarray
    q_rem: np.ndarray
    w_low: np.ndarray
    closed: np.ndarray
    labels: np.ndarray


def applies(prog) -> bool:
    """The program's solver is an OPW or UR closed form with one slot per branch (the held slots), 6 task rows."""
    from .held import held_slots

    name = getattr(prog.solver, "name", "")
    rows = np.arange(6)[prog.robot.space.rows]
    return name in ("opw", "ur") and len(rows) == 6 and prog.robot.nv == 6 and held_slots(prog) is not None


def joint_enclosure(prog, centers: np.ndarray, h: np.ndarray, dofs: np.ndarray, labels: bool = True) -> JointEnclosure:
    """The program's joints over cells ``centers +- h`` (C, 6) [m, rad], enclosed (module doc).

    Needs :func:`applies`. ``labels``: prove that the branch labels are kept (:func:`branch_tests_kept`); False
    where that is already proven over a larger cell containing these (``labels`` is then all True).
    """
    from .held import held_slots

    task, robot = prog.task, prog.robot
    Rw = np.array([P.rotation for P in task.poses])
    pw = np.array([P.translation for P in task.poses])
    slot = held_slots(prog)
    with np.errstate(all="ignore"):
        R, p = targets(np.asarray(centers, float), np.asarray(h, float), dofs, Rw, pw)
        joints = opw_joints if prog.solver.name == "opw" else ur_joints
        u, w = joints(prog.solver.params, R, p, slot)
    C, N, K = len(centers), len(task.poses), len(dofs)
    u_c = np.stack([np.broadcast_to(a.c, (C, N)) for a in u], axis=-1)
    u_g = np.stack([np.moveaxis(np.broadcast_to(a.g, (K, C, N)), 0, -1) for a in u], axis=-2)
    u_rem = np.stack([np.broadcast_to(a.r, (C, N)) for a in u], axis=-1)
    ok = np.all(np.isfinite(u_c) & np.isfinite(u_rem), axis=-1) & np.all(np.isfinite(u_g), axis=(-1, -2)) & w.ok()
    if labels:
        with np.errstate(all="ignore"):
            kept = np.broadcast_to(branch_tests_kept(robot, u, np.asarray(prog.labels)), (C, N))
        ok &= kept
    else:
        kept = np.ones((C, N), bool)
    # the wrap: the multiple of 2 pi the program adds at the centre, kept over the cell where the range stays
    # within pi of the taught joint (the program takes the representative nearest it)
    turn = prog.turn
    ref = prog.q_ref[None]
    k = np.round(np.divide(ref - u_c, turn, out=np.zeros_like(u_c), where=turn > 0))
    u_c = u_c + k * turn
    span = np.sum(np.abs(u_g), axis=-1) + u_rem
    ok &= np.all(np.where(turn > 0, np.abs(u_c - ref) + span < 0.5 * turn * (1.0 - 1e-9), True), axis=-1)
    Cm = robot.C
    with np.errstate(all="ignore"):  # inf remainders (cells not closed) give nan products: masked by ok
        q_c = u_c @ Cm.T
        q_g = np.einsum("ab,cnbk->cnak", Cm, u_g)
        # C u is linear: the remainders add with |C| (inflated for the rounding of the product)
        q_rem = (u_rem @ np.abs(Cm).T) * (1.0 + 1e-12) + af.ROUND_REL * (np.abs(u_c) @ np.abs(Cm).T)
    w_low = np.where(ok, np.maximum(np.abs(w.c) - w.width, 0.0), 0.0)  # |det J|: the factors carry signs
    w_low = np.broadcast_to(w_low, (C, N))
    ok &= np.isfinite(w_low)
    return JointEnclosure(u_c, u_g, u_rem, q_c, q_g, q_rem, w_low, ok.all(axis=1), kept)


AFFINE_GAP = 5e-4  # refine cells whose bound exceeds the largest time known (sampled or at a centre) by this fraction
AFFINE_WAYS = 2  # a refined cell is halved along its 2 widest sides at once (4 children: fewer batched rounds)


def prove_box_affine(
    prog,
    center: np.ndarray,
    delta: np.ndarray,
    max_cells: int,
    gap: float = AFFINE_GAP,
    floor: float = -np.inf,
    target: float = np.inf,
):
    """A proven upper bound of the program's task time over the box ``center +- delta`` [m, rad] (branch and bound).

    Each cell's joints come from :func:`joint_enclosure`: the joint motion of move j, joint i is
    ``dq_ij = a_ij + G_ij . eps`` within ``r_ij`` over the cell (the difference of the two poses' enclosures),
    so the tangent bound of ``box_cells._tangent_bound`` (step 2 of docs/robustness.md, with the enclosure's
    own linear part and remainder) bounds the task time over the cell; the joint ranges ``q_c +- (|q_g|_1 +
    q_rem)`` must lie strictly inside the controller and URDF limits and ``|det J|`` above the singular level.
    A cell that does not close, or whose bound exceeds both ``target`` (the validated estimate, when known) and
    the largest time known (``floor``, the certificate's sampled maximum, or a cell centre's) by more than
    ``gap``, is halved along its ``AFFINE_WAYS`` widest sides relative to ``delta`` while at most ``max_cells``
    cells are evaluated; past that the bound still holds if every cell closed. ``floor`` and ``target`` only
    decide where to refine: the bound is the largest cell bound whatever they are.

    Returns:
        :class:`robot_placement.box_cells.ProvenBound`.
    """

    robot, task = prog.robot, prog.task
    tm = task.time_model
    dofs = np.nonzero(delta > 0)[0]
    K = len(dofs)
    starts = np.array([i for i, _ in task.moves])
    ends = np.array([j for _, j in task.moves])
    pend_c, pend_h = np.asarray(center, float)[None], np.asarray(delta, float)[None]
    done_worst, lower, cells = -np.inf, float(floor), 0
    labels = True  # once proven over the whole box, the branch labels hold in every cell of it
    while len(pend_c):
        cells += len(pend_c)
        E = joint_enclosure(prog, pend_c, pend_h, dofs, labels)
        labels = labels and not (cells == 1 and E.labels.all())
        span_q = np.sum(np.abs(E.q_g), axis=-1) + E.q_rem
        span_u = np.sum(np.abs(E.u_g), axis=-1) + E.u_rem
        room = np.minimum(
            np.min(np.minimum(E.q_c - robot.lower, robot.upper - E.q_c) - span_q, axis=(1, 2)),
            np.min(np.minimum(E.u_c - robot.urdf_lower, robot.urdf_upper - E.u_c) - span_u, axis=(1, 2)),
        )
        closed = E.closed & (room > 0) & np.all(E.w_low > prog.w_singular, axis=1)
        a = E.q_c[:, ends] - E.q_c[:, starts]  # (C, nm, nv)
        G = E.q_g[:, ends] - E.q_g[:, starts]  # (C, nm, nv, K): per eps
        r = (E.q_rem[:, ends] + E.q_rem[:, starts]) * (1.0 + 1e-12) + 1e-15 * (np.abs(a) + np.abs(G).sum(-1))
        lin = np.sum(np.abs(G), axis=-1)
        ones = np.ones((len(pend_c), K))
        with np.errstate(invalid="ignore"):
            bound = np.where(closed, _tangent_bound(tm, a, G, r, ones, lin), np.inf)
        t_c = np.sum(tm.move_times(a), axis=-1)  # the task time at the centres (the enclosures' centres)
        lower = max(lower, float(np.max(np.where(closed, t_c, -np.inf))))
        loose = ~closed | (bound > max(lower * (1.0 + gap), target))
        if np.any(~loose):
            done_worst = max(done_worst, float(bound[~loose].max()))
        split = np.nonzero(loose)[0]
        if not split.size:
            break
        ways = next((m for m in range(min(AFFINE_WAYS, K), 0, -1) if cells + (split.size << m) <= max_cells), 0)
        if not ways:
            if np.all(closed[split]):  # stop refining: the cells' bounds hold as they are
                done_worst = max(done_worst, float(bound[split].max()))
                break
            return ProvenBound(np.inf, False, lower, cells)
        pend_c, pend_h = _halve(pend_c[split], pend_h[split], delta, ways)
    return ProvenBound(max(done_worst, lower), True, lower, cells)
