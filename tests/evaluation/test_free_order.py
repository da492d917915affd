"""order: free at one base: the time equals brute force over every order (and every solution for mixed)."""

import dataclasses
import itertools
import json

import numpy as np
import pytest

import robot_placement as rp
from robot_placement.cli import main
from robot_placement.order import VisitOrder
from robot_placement.paper import task_path

from ..chain_urdf import IRB2400_JOINTS, IRB2400_TOOL, chain_urdf
from ..conftest import central_differences

TM = rp.PaperTimeModel(np.deg2rad([100.0, 90.0, 110.0, 200.0, 180.0, 250.0]))


@pytest.fixture(scope="module")
def irb(tmp_path_factory):
    """The IRB2400 chain with every joint at +-180 deg: one representation per IK solution (no 2-pi wraps)."""
    path = tmp_path_factory.mktemp("order_urdf") / "irb2400.urdf"
    path.write_text(chain_urdf(IRB2400_JOINTS, IRB2400_TOOL, name="irb2400"))
    return rp.load_robot(path)


def random_poses(robot, rng, n):
    q = rng.uniform(-1, 1, (n, 6)) * np.array([2.6, 0.8, 0.6, 2.6, 1.4, 2.6]) + np.array([0, 0, 0, 0, 0.4, 0])
    return tuple(robot.tip_pose(u) for u in q)


def solutions(robot, poses):
    """Every IK solution of every pose at the identity base: controller angles [rad] and branch, per pose."""
    R = np.array([P.rotation for P in poses])
    p = np.array([P.translation for P in poses])
    s = robot.ik.solve_many(R, p)
    out = []
    for k in range(len(poses)):
        rows = []
        for j in np.nonzero(s.valid[k])[0]:
            for u in robot.wrap_candidates(s.u[k, j]):
                rows.append((robot.to_controller(u), int(s.branch[k, j])))
        out.append(rows)
    return out


def permutations(n, rule: VisitOrder, cycle):
    """Every order keeping the rules (start first, end last, groups consecutive in order), shape (P, n)."""
    P = np.array(list(itertools.permutations(range(n))))
    keep = np.ones(len(P), dtype=bool)
    if rule.start is not None:
        keep &= P[:, 0] == rule.start
    if rule.end is not None:
        keep &= P[:, -1] == rule.end
    pos = np.argsort(P, axis=1)  # the place of each pose in each order
    for g in rule.groups:
        for j, k in enumerate(g):
            keep &= pos[:, k] == pos[:, g[0]] + j
    return P[keep]


def brute_force(robot, poses, rule, cycle, branch):
    """Least task time over every order, and every solution of every pose for mixed [s]."""
    sols = solutions(robot, poses)
    N = len(poses)
    perms = permutations(N, rule, cycle)
    arcs = [(i, i + 1) for i in range(N - 1)] + ([(N - 1, 0)] if cycle else [])

    def best_for(choice):  # choice: one solution per pose -> least over the orders
        q = np.array([sols[k][c][0] for k, c in enumerate(choice)])
        T = TM.move_times(q[None, :, :] - q[:, None, :])  # (N, N) exact move times
        return min(sum(T[perms[:, a], perms[:, b]] for a, b in arcs))

    if branch == "mixed":
        return min(best_for(ch) for ch in itertools.product(*[range(len(s)) for s in sols]))
    best = np.inf
    for b in range(len(robot.branch_names)):
        idx = [[i for i, (_, lab) in enumerate(s) if lab == b] for s in sols]
        if all(len(i) == 1 for i in idx):
            best = min(best, best_for([i[0] for i in idx]))
    return best


CASES = [
    # poses, cycle, branch, rule
    (9, False, "auto", VisitOrder()),
    (8, True, "auto", VisitOrder()),
    (9, False, "auto", VisitOrder(start=3, groups=((0, 5, 1),))),
    (8, True, "auto", VisitOrder(end=2, groups=((6, 7),))),
    (8, False, "auto", VisitOrder(start=0, end=7)),
    (5, False, "mixed", VisitOrder()),
    (5, True, "mixed", VisitOrder(groups=((4, 1),))),
    (5, False, "mixed", VisitOrder(start=2, end=4)),
]


@pytest.mark.parametrize(("n", "cycle", "branch", "rule"), CASES)
def test_free_order_time_equals_brute_force(irb, n, cycle, branch, rule):
    rng = np.random.default_rng(n + 10 * cycle + len(rule.groups))
    poses = random_poses(irb, rng, n)
    task = rp.Task(robot=irb, poses=poses, time_model=TM, cycle=cycle, branch=branch, visit_order=rule)
    ev = rp.evaluate(task)
    ref = brute_force(irb, poses, rule, cycle, branch)
    assert ev.time == pytest.approx(ref, rel=1e-12)
    assert ev.order_solver == "held-karp" and ev.order_gap == 0.0
    assert rule.keeps(ev.order, cycle)
    # the moves follow the order, in the task's pose numbers
    visit = list(ev.order) + ([ev.order[0]] if cycle else [])
    assert [(m.start, m.end) for m in ev.moves] == list(zip(visit[:-1], visit[1:], strict=False))
    assert ev.time == pytest.approx(sum(m.time for m in ev.moves), rel=1e-12)
    for m in ev.moves:  # q is indexed by pose
        assert np.allclose(m.dq, ev.q_controller[m.end] - ev.q_controller[m.start])
    for k, P in enumerate(poses):
        assert irb.tip_pose(ev.q[k]).isApprox(P, 1e-8)
    # the listed order (when it keeps the rules) is never faster
    fixed = rp.evaluate(dataclasses.replace(task, visit_order=None))
    assert ev.listed_time == pytest.approx(fixed.time, rel=1e-12)
    assert ev.time <= fixed.time * (1 + 1e-12)


def test_free_order_with_wraps_equals_brute_force_over_fixed_orders():
    """The UR5 (every joint +-360 deg: two wraps each): brute force = the fixed-order evaluator on every order."""
    task0 = rp.load_task(task_path("ur5_cycle"))
    rng = np.random.default_rng(4)
    lo, hi = np.deg2rad([-170, -130, 30, -170, -130, -170]), np.deg2rad([170, -50, 130, 0, -50, 170])
    poses = tuple(task0.robot.tip_pose(q) for q in rng.uniform(lo, hi, (5, 6)))
    for cycle, rule in ((True, VisitOrder()), (False, VisitOrder(start=0))):
        task = dataclasses.replace(task0, poses=poses, cycle=cycle, visit_order=rule)
        ev = rp.evaluate(task)
        ref = np.inf
        for order in permutations(5, VisitOrder(start=0), cycle):
            fixed = dataclasses.replace(task, poses=tuple(poses[k] for k in order), visit_order=None)
            ref = min(ref, rp.evaluate(fixed).time)
        bound = ev.time * (1 - ev.order_gap)
        assert bound <= ref * (1 + 1e-12) and ref <= ev.time * (1 + 1e-12)  # what the gap claims
        if ev.order_gap == 0.0:
            assert ev.time == pytest.approx(ref, rel=1e-12)
        assert ev.order_gap == 0.0  # no joint winds past its range on these poses


def test_gradient_of_the_free_order_time_by_finite_differences(irb):
    """Where the fastest order does not change, the gradient is that of its fixed order (eq. 9)."""
    poses = random_poses(irb, np.random.default_rng(2), 7)
    task = rp.Task(robot=irb, poses=poses, time_model=TM, branch="auto", visit_order=VisitOrder())
    x0 = np.array([0.05, -0.03, 0.02, 0.01, -0.02, 0.03])
    evaluator = rp.Evaluator(task)
    ev = evaluator.evaluate(x0, gradient=True)

    def t(x):
        e = evaluator.evaluate(x)
        # the same order, or its mirror image (the move times are symmetric: an exact tie)
        assert e.order in (ev.order, ev.order[::-1]) and e.branch == ev.branch
        return e.time

    fd = central_differences(t, x0, h=1e-6)
    assert np.allclose(ev.gradient, fd, rtol=1e-5, atol=1e-6 * ev.time)


def test_evaluate_many_equals_evaluate_per_base(irb):
    poses = random_poses(irb, np.random.default_rng(3), 6)
    task = rp.Task(robot=irb, poses=poses, time_model=TM, branch="auto", cycle=True, visit_order=VisitOrder())
    X = np.array(
        [[0.0, 0.0, 0.0, 0, 0, 0], [0.1, -0.05, 0.0, 0, 0, 0.2], [0.2, 0.1, -0.1, 0, 0, -0.3], [9, 9, 9, 0, 0, 0]]
    )
    many = rp.evaluate_many(task, X)
    for m in range(3):
        one = rp.Evaluator(task).evaluate(X[m])
        assert many.time[m] == one.time and tuple(many.orders[m]) == one.order
        assert many.branch[m] == one.branch
        assert np.allclose(many.move_times[m], [mv.time for mv in one.moves], rtol=1e-12)
    assert not many.reachable[3] and np.isinf(many.time[3]) and (many.orders[3] == -1).all()


def write_task(path, extra: str) -> str:
    path.write_text(
        "robot: ur5\ntip: tool0\ncycle: false\n"
        "poses:\n"
        "  - {xyz: [597.831, 216.248, 338.115], wpr: [-180.0, 0.0, -100.0]}\n"
        "  - {xyz: [662.610, -264.805, 324.801], wpr: [-169.141, 2.629, -160.188]}\n"
        "  - {xyz: [99.647, 419.475, 426.653], wpr: [-180.0, 10.0, -30.0]}\n"
        "  - {xyz: [318.284, -332.985, 282.516], wpr: [171.318, 4.981, -120.378]}\n"
        "time_model: {kind: paper, accel: [120, 120, 150, 200, 200, 200]}\n" + extra
    )
    return str(path)


def test_cli_evaluate_json_and_text_show_the_order(tmp_path, capsys):
    path = write_task(tmp_path / "free.yaml", "order: free\nend: 4\n")
    assert main(["evaluate", path, "--json"]) == 0
    out = json.loads(capsys.readouterr().out)
    assert sorted(out["order"]) == [1, 2, 3, 4] and out["order"][-1] == 4
    assert [m["from"] for m in out["moves"]] == out["order"][:-1]
    assert out["order_solver"] == "held-karp" and out["order_gap"] == 0.0
    fixed = rp.evaluate(rp.load_task(write_task(tmp_path / "fixed.yaml", "")))
    assert out["listed_time"] == pytest.approx(fixed.time, abs=1e-9)
    assert out["time"] <= fixed.time + 1e-9
    assert main(["evaluate", path]) == 0
    text = capsys.readouterr().out
    assert "visiting order: " + " ".join(map(str, out["order"])) in text
    assert f"listed order {fixed.time:.4f} s" in text and "saved" in text


@pytest.mark.parametrize(
    ("extra", "message"),
    [
        ("order: free\nstart: 7\n", "start: 7 names no pose"),
        ("order: free\ngroups: [[1, 2], [2, 3]]\n", "pose 2 is in groups[0] and groups[1]"),
        ("order: free\nstart: 2\ngroups: [[1, 2]]\n", "start: 2 is inside groups[0]"),
        ("order: sometimes\n", "order must be fixed or free"),
    ],
)
def test_cli_bad_order_is_a_one_line_error(tmp_path, capsys, extra, message):
    path = write_task(tmp_path / "bad.yaml", extra)
    assert main(["evaluate", path]) == 2
    err = capsys.readouterr().err.strip()
    assert message in err and len(err.splitlines()) == 1


def test_order_free_with_a_single_pose_to_choose_is_an_error(irb):
    poses = random_poses(irb, np.random.default_rng(0), 2)
    with pytest.raises(rp.TaskError, match="order: free needs at least 3 poses"):
        rp.Task(robot=irb, poses=poses, time_model=TM, visit_order=VisitOrder())


def test_map_of_the_free_order_time(irb):
    from robot_placement.maps import time_map

    poses = random_poses(irb, np.random.default_rng(8), 6)
    task = rp.Task(robot=irb, poses=poses, time_model=TM, branch="auto", visit_order=VisitOrder(end=5))
    m = time_map(task, n=3, limits={"x": (-0.1, 0.1), "y": (-0.1, 0.1)}, branch="auto", progress=False)
    evaluator = rp.Evaluator(task)
    for i, y in enumerate(m.v):
        for j, x in enumerate(m.u):
            assert m.times[i, j] == evaluator.evaluate(np.array([x, y, 0, 0, 0, 0])).time


def test_text_and_html_reports_show_the_order_and_the_time_saved(tmp_path):
    from robot_placement.views.html_report import report_html
    from robot_placement.views.report import format_optimization, optimization_to_dict

    task = rp.load_task(write_task(tmp_path / "free.yaml", "order: free\nbase:\n  free: [x, y]\n"))
    result = rp.optimize(task, "minimax", max_iterations=5)
    ev = result.optimal
    line = "visiting order: " + " ".join(str(k + 1) for k in ev.order)
    saved = f"{ev.listed_time - ev.time:.4f} s saved"
    assert line in format_optimization(result) and saved in format_optimization(result)
    page = report_html(task, result, n=2, view=False)
    assert "Visiting order" in page and line in page and saved in page
    out = optimization_to_dict(result)
    assert out["order"] == [k + 1 for k in ev.order] == out["optimal"]["order"]
