"""Robustness over an installation tolerance: the certificate against brute force, distances against bisection."""

from itertools import product

import numpy as np
import pytest

import robot_placement as rp
from robot_placement.evaluation.evaluator import Evaluator
from robot_placement.exceptions import InfeasibleError, TaskError, UnreachableError
from robot_placement.paper import task_path
from robot_placement.poses import DEG, MM, pose_from_mm_deg, pose_from_vector
from robot_placement.robustness import (
    Program,
    default_tolerance,
    parse_tolerance_option,
    program_time,
    robustness,
    tolerance_vector,
)
from robot_placement.task import task_from_dict

from .conftest import assert_jacobian


def _grid_and_random(x, delta, n_random=300, seed=0, levels=5):
    """The levels^k grid of the box x +- delta over its spanned DOFs, plus random points in it, shape (M, 6)."""
    dofs = np.nonzero(delta > 0)[0]
    levels = np.linspace(-1.0, 1.0, levels)
    G = np.array(list(product(levels, repeat=dofs.size)))
    R = np.random.default_rng(seed).uniform(-1.0, 1.0, (n_random, dofs.size))
    U = np.vstack([G, R])
    X = np.tile(x, (len(U), 1))
    X[:, dofs] += U * delta[dofs]
    return X


def _s800_base():
    """Near the S-800 paper task's optimum (mm): a base well inside the workspace."""
    return pose_from_mm_deg([357.06, -423.16, 754.74], [0.0, 0.0, 0.0])


def test_tolerance_parsing_and_default():
    d = default_tolerance(planar=False)
    assert np.allclose(d, [5 * MM] * 3 + [0.5 * DEG] * 3)
    assert np.allclose(default_tolerance(planar=True), [5 * MM, 5 * MM, 0, 0, 0, 0.5 * DEG])
    assert np.allclose(parse_tolerance_option("2,0.1", False), [2 * MM] * 3 + [0.1 * DEG] * 3)
    assert np.allclose(
        parse_tolerance_option("1,2,3,0.1,0.2,0.3", False), [1e-3, 2e-3, 3e-3, *np.deg2rad([0.1, 0.2, 0.3])]
    )
    for bad in ("-1,0.5", "a,0.5", "1,2,3"):
        with pytest.raises(TaskError, match="tolerance"):
            parse_tolerance_option(bad, False)
    with pytest.raises(TaskError, match="base.tolerance.wpr_deg"):
        tolerance_vector([5, 5, 5], [0.5, -1, 0.5], False)


def test_program_jacobians_match_finite_differences(s800_task):
    """Program.at's d q_c / d x_b (eq. 12, batched) against central differences of its own IK."""
    ev = rp.evaluate(s800_task, _s800_base())
    prog = Program(s800_task, ev)
    x = ev.base_vector
    S = prog.at(x[None]).S[0]  # (N, nv, 6)

    def q(xx):
        return prog.at(np.asarray(xx)[None], jacobians=False).q_controller[0].ravel()

    assert_jacobian(q, S.transpose(0, 1, 2).reshape(-1, 6), x, step=1e-7, rel=1e-5)
    assert np.isclose(program_time(prog, prog.at(x[None]))[0], ev.time, rtol=1e-12)


@pytest.mark.parametrize(
    ("xyz", "wpr", "levels"),
    [([5, 5, 5], [0, 0, 0.5], 5), ([5, 5, 5], [0.5, 0.5, 0.5], 3)],  # 5^4 grid; all six DOFs: 3^6 (its corners)
)
def test_worst_case_is_never_below_a_dense_sample_s800(s800_task, xyz, wpr, levels):
    """S-800: the certificate against a grid of the box plus random points."""
    ev = rp.evaluate(s800_task, _s800_base())
    rb = robustness(s800_task, ev, tolerance_vector(xyz, wpr, False))
    assert rb.feasible
    X = _grid_and_random(ev.base_vector, rb.tolerance, levels=levels)
    prog = Program(s800_task, ev)
    t_program = program_time(prog, prog.at(X, jacobians=False))  # the program kept, at every base
    assert np.all(np.isfinite(t_program))
    assert rb.worst_time >= t_program.max()
    # the evaluator on the program's branch (its own wraps: never slower than the program's) agrees
    sub = X[:: max(1, len(X) // 100)]
    many = Evaluator(s800_task).evaluate_many(sub, branch=ev.branch)
    assert many.reachable.all() and rb.worst_time >= many.time.max()
    # and the certificate is informative: within 0.5 % of the sampled maximum
    assert rb.worst_time <= t_program.max() * 1.005


@pytest.mark.parametrize("branch", ["auto"])  # mixed: benchmarks/bench_robust.py (check_claims)
def test_worst_case_is_never_below_a_dense_sample_ur5(ur5, branch):
    from .conftest import ur5_task

    task = ur5_task(ur5, cycle=True)
    task = rp.Task(robot=task.robot, poses=task.poses, time_model=task.time_model, cycle=True, branch=branch)
    ev = rp.evaluate(task, pin_identity())
    delta = tolerance_vector([5, 5, 5], [0, 0, 0.5], False)  # k = 4: 625 grid points
    rb = robustness(task, ev, delta)
    assert rb.feasible
    X = _grid_and_random(ev.base_vector, delta)
    prog = Program(task, ev)
    t = program_time(prog, prog.at(X, jacobians=False))
    assert np.all(np.isfinite(t)) and rb.worst_time >= t.max()
    assert rb.worst_time <= t.max() * 1.005


def pin_identity():
    return pose_from_mm_deg([0, 0, 0], [0, 0, 0])


def test_planar_nominal_optimum_is_not_robust_and_says_why(planar_task):
    """The planar optimum lies on the edge of reach: the box is infeasible, the note names the edge."""
    r = rp.optimize(planar_task, "minimax")
    rb = r.robustness
    assert rb is not None and not rb.feasible and rb.worst_time == np.inf
    c = rb.certificate
    assert c.witness is not None
    with pytest.raises(UnreachableError):
        rp.evaluate(planar_task, pose_from_vector(c.witness))
    assert any("edge of reach of pose" in n for n in rb.notes)
    d = rb.to_dict()
    assert d["feasible"] is False and d["worst_time_s"] is None and d["witness"]["event"] == "reach"


def _bisect_edge(task, x, dof, sign, t_max, branch):
    """The distance along dof (sign) from x to the first base where evaluate fails, by plain bisection."""
    k = "xyzwpr".index(dof)

    def ok(t):
        y = np.array(x, float)
        y[k] += sign * t
        try:
            rp.evaluate(task, pose_from_vector(y))
            return True
        except UnreachableError:
            return False

    assert ok(0.0) and not ok(t_max)
    lo, hi = 0.0, t_max
    for _ in range(40):
        mid = 0.5 * (lo + hi)
        lo, hi = (mid, hi) if ok(mid) else (lo, mid)
    return hi


def test_event_distances_agree_with_bisection(planar_task):
    """Near the planar arm's edge of reach: each free DOF's distance to the edge, against a bisection with evaluate."""
    x = np.array([178.0 * MM, -64.0 * MM, 0, 0, 0, 0])
    ev = rp.evaluate(planar_task, pose_from_vector(x))
    rb = robustness(planar_task, ev)
    checked = 0
    for e in rb.events:
        if e.kind != "reach":
            continue
        ref = _bisect_edge(planar_task, x, e.dof, e.direction, e.distance * 1.5 + 1e-4, "down")
        assert abs(e.distance - ref) <= 1e-3 * rb.tolerance["xyzwpr".index(e.dof)], (e, ref)
        checked += 1
    assert checked >= 2
    # the bounds of the base region: distances exact (x 10 mm inside the upper bound, y 12 mm inside the lower)
    spec = _planar_spec()
    spec["base"]["bounds"] = {"x": [-250, 60], "y": [-12, 250]}
    narrow = task_from_dict(spec)
    rb_far = robustness(narrow, rp.evaluate(narrow, pose_from_vector([0.05, 0.0, 0, 0, 0, 0])))
    bounds = {(e.dof, e.direction): e.distance for e in rb_far.events if e.kind == "bound"}
    assert np.isclose(bounds[("x", 1)], 0.010, rtol=1e-9) and np.isclose(bounds[("y", -1)], 0.012, rtol=1e-9)


def _robust(task, nominal):
    """The robust search from a nominal result (what optimize(robust=True) runs after the method)."""
    from robot_placement.optimize.problem import Problem
    from robot_placement.optimize.robust import robust_search

    prob = Problem(task, nominal.optimal.base_vector, None)
    _, ev, rb, _, _ = robust_search(prob, [nominal.optimal], nominal.robustness.tolerance)
    return ev, rb


def test_planar_robust_optimum_reaches_both_poses_from_every_base(planar_task):
    nominal = rp.optimize(planar_task, "minimax")
    optimal, rb = _robust(planar_task, nominal)
    assert rb.feasible and np.isfinite(rb.worst_time) and rb.worst_time < nominal.robustness.worst_time
    X = _grid_and_random(rb.base, rb.tolerance)
    many = Evaluator(planar_task).evaluate_many(X)
    assert many.reachable.all()
    assert rb.worst_time >= many.time.max()
    assert optimal.time >= nominal.optimal.time - 1e-9  # robustness costs nominal time here


def _planar_spec(**base):
    return {
        "robot": "planar2",
        "poses": [{"xy": [70, 100]}, {"xy": [20, 50]}],
        "time_model": {"kind": "paper", "accel": [100, 100]},
        "branch": "down",
        "base": {"initial": {"xy": [0, 0]}, "free": ["x", "y"], "bounds": {"x": [-250, 250], "y": [-250, 250]}, **base},
    }


def test_task_file_tolerance_and_bad_input():
    t = task_from_dict(_planar_spec(tolerance={"xyz_mm": [2, 2, 0], "wpr_deg": [0, 0, 0.2]}, robust=True))
    assert np.allclose(t.tolerance, [2 * MM, 2 * MM, 0, 0, 0, 0.2 * DEG]) and t.robust
    with pytest.raises(TaskError, match=r"base.tolerance.xyz_mm must be non-negative"):
        task_from_dict(_planar_spec(tolerance={"xyz_mm": [-1, 2, 0]}))
    with pytest.raises(TaskError, match=r"base.tolerance.xyz_mm must be non-negative numbers, got 'a'"):
        task_from_dict(_planar_spec(tolerance={"xyz_mm": ["a", 2, 0]}))
    with pytest.raises(TaskError, match=r"base.tolerance has unknown key"):
        task_from_dict(_planar_spec(tolerance={"xyz": [1, 2, 0]}))
    with pytest.raises(TaskError, match=r"base.robust must be true or false"):
        task_from_dict(_planar_spec(robust="yes"))
    wide = task_from_dict(_planar_spec(tolerance={"xyz_mm": [300, 300, 0]}))
    with pytest.raises(TaskError, match=r"wider than base.bounds.x"):
        rp.optimize(wide, "minimax")
    fixed = task_from_dict({**_planar_spec(), "base": {"initial": {"xy": [0, 0]}, "free": []}})
    with pytest.raises(TaskError, match=r"--robust \(base.robust\) needs free DOFs"):
        rp.optimize(fixed, "minimax", robust=True)


def test_a_box_no_base_satisfies_says_so(planar_task):
    with pytest.raises(InfeasibleError, match=r"no base keeps every pose reachable over \+-120 mm.*the tightest is"):
        rp.optimize(planar_task, "minimax", robust=True, tolerance=tolerance_vector([120, 120, 0], [0, 0, 0], True))


def test_cli_reports_robustness(capsys):
    from robot_placement.cli import main

    path = str(task_path("planar2_paper"))
    assert main(["optimize", path, "--method", "minimax", "--json", "--tolerance", "2,0.1"]) == 0
    import json

    d = json.loads(capsys.readouterr().out)["robustness"]
    assert d["tolerance"]["xyz_mm"] == [2, 2, 0] and d["feasible"] is False
    assert main(["optimize", path, "--method", "minimax"]) == 0
    out = capsys.readouterr().out
    assert "robustness over +-5 mm / +-0.5 deg" in out and "from the edge of reach of pose" in out
    assert main(["optimize", path, "--tolerance", "-1,0.5"]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and "--tolerance.xyz_mm must be non-negative" in err[0]


def test_branch_switch_distance_agrees_with_bisection():
    """UR5 cycle (branch auto): where the evaluator's own choice leaves the kept branch, against a bisection."""
    task = rp.load_task(task_path("ur5_cycle"))
    r = rp.optimize(task, "minimax")
    rb = r.robustness
    switches = [e for e in rb.events if e.kind == "branch_switch"]
    assert switches
    x = rb.base
    ev = Evaluator(task)
    for e in switches:
        k = "xyzwpr".index(e.dof)

        def same(t, e=e, k=k):
            y = np.array(x, float)
            y[k] += e.direction * t
            return ev.evaluate(y).branch == r.optimal.branch

        lo, hi = 0.0, 1.5 * e.distance
        assert same(lo) and not same(hi)
        while hi - lo > 1e-4 * rb.tolerance[k]:
            mid = 0.5 * (lo + hi)
            lo, hi = (mid, hi) if same(mid) else (lo, mid)
        assert abs(e.distance - hi) <= 1e-3 * rb.tolerance[k], (e, hi)


def test_study_rows_carry_the_robustness_and_robust_items():
    """A study item with ``robust: true``: its row has the certified worst case, its key differs from the nominal's."""
    from robot_placement.study import run_item, study_from_dict

    path = task_path("planar2_paper")
    nominal = study_from_dict({"tasks": [str(path)], "methods": ["minimax"]}).items()[0]
    robust = study_from_dict({"tasks": [str(path)], "methods": ["minimax"], "robust": True}).items()[0]
    assert robust.robust and not nominal.robust and robust.key != nominal.key
    row, _ = run_item(nominal)
    assert row["status"] == "ok" and row["robust_feasible"] is False and row["worst_time_s"] is None
    row, _ = run_item(robust)
    assert row["status"] == "ok" and row["robust_feasible"] is True
    assert row["worst_time_s"] > row["time_s"] > 0.7382
    with pytest.raises(TaskError, match="robust must be true or false"):
        study_from_dict({"tasks": [str(path)], "robust": "yes"})


# -- the proven bound (robot_placement/validated.py, robustness.prove_box) --------------------------------------


def _cell_points(x, h, n=300, seed=1):
    """n random bases of the cell x +- h plus its 2^k vertices (k: the DOFs h spans), shape (M, 6)."""
    dofs = np.nonzero(h > 0)[0]
    corners = np.array(list(product((-1.0, 1.0), repeat=dofs.size)))
    U = np.vstack([np.random.default_rng(seed).uniform(-1, 1, (n, dofs.size)), corners])
    X = np.tile(x, (len(U), 1))
    X[:, dofs] += U * h[dofs]
    return X


def test_interval_kinematics_encloses_the_jacobians_over_a_cell(s800_task):
    """S-800: the enclosure of d q_c / d x and of the joints over a small cell contains them at sampled bases."""
    from robot_placement.validated import jacobian_enclosure, tip_enclosure

    ev = rp.evaluate(s800_task, _s800_base())
    prog, x, robot = Program(s800_task, ev), ev.base_vector, s800_task.robot
    P = prog.at(x[None])
    # zero radius: the interval forward kinematics is the chain's own (midpoints exact)
    (Jm, Jr), (pm, pr) = tip_enclosure(robot.chain, P.q[0], np.zeros_like(P.q[0]))
    f = robot.chain.frames(P.q[0])
    assert np.allclose(Jm, robot.chain.jacobians(f), atol=1e-12) and np.allclose(pm, f.tip_p, atol=1e-12)
    assert np.all(Jr == 0) and np.all(pr == 0)
    h = tolerance_vector([0.2] * 3, [0.02] * 3, False)  # one cell (the whole box closes in cells like it)
    du = np.einsum("ab,mnbk->mnak", robot.C_inv, P.S)
    E = jacobian_enclosure(robot, P.q, du, x[None], h[None])
    assert E.proven[0]
    Q = prog.at(_cell_points(x, h))
    assert np.all(np.abs(Q.S - E.G_mid) <= E.G_rad)
    assert np.all(np.abs(Q.q - P.q) <= E.u_rad)
    assert np.all(Q.manipulability >= E.w_low)
    # a first-order enclosure: half the cell, about half the radius (it is wider than the variation sampled, about
    # 100x here: the wrapping of the interval products; the branch and bound of prove_box splits cells for that)
    E2 = jacobian_enclosure(robot, P.q, du, x[None], h[None] / 2)
    assert E2.proven[0] and np.max(E2.G_rad) <= 0.6 * np.max(E.G_rad)


def test_a_cell_reaching_a_singularity_is_not_proven(planar_task):
    """Planar arm at its nominal optimum (0.005 mm from the edge of reach, the elbow straight): no enclosure."""
    from robot_placement.validated import jacobian_enclosure

    x = np.array([180.56 * MM, -66.66 * MM, 0, 0, 0, 0])
    ev = rp.evaluate(planar_task, pose_from_vector(x))
    prog, robot = Program(planar_task, ev), planar_task.robot
    P = prog.at(x[None])
    du = np.einsum("ab,mnbk->mnak", robot.C_inv, P.S)
    h = default_tolerance(True)
    assert not jacobian_enclosure(robot, P.q, du, x[None], h[None]).proven[0]


def test_proven_worst_case_is_never_below_a_dense_sample(planar_task, s800_task):
    """The proven bound against a grid plus random points: planar +-5 mm / +-0.5 deg, S-800 +-0.5 mm / 0.05 deg
    (Taylor models of its closed form, and the interval kinematics alone)."""
    from robot_placement.robustness import certify_box, prove_box

    x = np.array([144.0 * MM, -65.0 * MM, 0, 0, 0, 0])  # near the planar robust optimum: every base reaches
    cases = [(planar_task, x, default_tolerance(True), 5), (s800_task, None, None, 3)]
    for task, x, h, levels in cases:
        if x is None:
            x = rp.evaluate(task, _s800_base()).base_vector
            h = tolerance_vector([0.5] * 3, [0.05] * 3, False)
        ev = rp.evaluate(task, pose_from_vector(x))
        prog = Program(task, ev)
        c = certify_box(prog, x, h)
        assert c.feasible and c.proven, task.robot.name
        X = _grid_and_random(x, h, levels=levels)
        t = program_time(prog, prog.at(X, jacobians=False))
        assert np.all(np.isfinite(t)) and c.worst_time >= t.max()
        assert c.worst_time <= t.max() * 1.005
        pb = prove_box(prog, x, h)
        assert pb.proven and pb.worst_time >= t.max()
        pb = prove_box(prog, x, h, affine=False)  # the interval kinematics alone (the S-800: not the proof used)
        assert pb.proven and pb.worst_time >= t.max()
