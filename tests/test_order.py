"""The order solver (robot_placement.order) against brute force over every order, on random move costs."""

import itertools

import numpy as np
import pytest

from robot_placement.exceptions import TaskError
from robot_placement.order import OrderOptions, VisitOrder, one_tree_bound, parse_visit_order, solve_order


def keeps(order, start, end, groups) -> bool:
    """The rules, written again for the test: start first, end last, each group consecutive and in order."""
    if start is not None and order[0] != start:
        return False
    if end is not None and order[-1] != end:
        return False
    pos = {k: i for i, k in enumerate(order)}
    return all(pos[g[j]] == pos[g[0]] + j for g in groups for j in range(len(g)))


def brute_force(cost, usable, start, end, groups, cycle):
    """Least cost over every order (itertools.permutations) and every slot of every pose."""
    N, S = usable.shape
    slot_sets = [np.nonzero(usable[k])[0] for k in range(N)]
    best = np.inf
    for order in itertools.permutations(range(N)):
        if not keeps(order, start, end, groups):
            continue
        arcs = list(zip(order[:-1], order[1:], strict=False)) + ([(order[-1], order[0])] if cycle else [])
        for slots in itertools.product(*slot_sets):
            t = sum(cost[a, b, slots[a], slots[b]] for a, b in arcs)
            best = min(best, t)
    return best


def random_costs(rng, N, S, asymmetric=False):
    """Move times between slots of N poses as a robot's: a max over joints of sqrt(|dq|), from points."""
    q = rng.uniform(-3, 3, (N, S, 4))
    d = np.abs(q[None, :, None, :, :] - q[:, None, :, None, :])
    cost = 2 * np.sqrt(d / 2.0).max(axis=-1)
    if asymmetric:
        cost = cost * rng.uniform(0.9, 1.1, cost.shape)
    return cost


CASES = [
    # N, S, start, end, groups, cycle
    (6, 1, None, None, (), False),
    (7, 1, 2, None, ((0, 4),), False),
    (7, 1, None, 6, ((1, 2, 3),), True),
    (6, 1, 5, 0, ((2, 1),), True),
    (5, 3, None, None, (), False),
    (5, 3, 1, 4, (), False),
    (5, 2, None, None, ((3, 0),), True),
    (5, 2, None, 2, (), True),
]


@pytest.mark.parametrize(("N", "S", "start", "end", "groups", "cycle"), CASES)
def test_held_karp_equals_brute_force(N, S, start, end, groups, cycle):
    rng = np.random.default_rng(N * 100 + S * 10 + int(cycle))
    for trial in range(3):
        cost = random_costs(rng, N, S, asymmetric=trial == 2)
        usable = rng.uniform(size=(N, S)) < 0.8
        usable[:, 0] = True
        rule = VisitOrder(start, end, groups)
        sol = solve_order(cost, usable, rule, cycle)
        ref = brute_force(cost, usable, start, end, groups, cycle)
        assert sol.solver == "held-karp" and sol.gap == 0.0
        assert sol.cost == pytest.approx(ref, rel=1e-12)
        assert keeps(sol.order, start, end, groups) and sorted(sol.order) == list(range(N))
        # the cost reported is that of the order and slots returned
        arcs = list(zip(sol.order[:-1], sol.order[1:], strict=False)) + (
            [(sol.order[-1], sol.order[0])] if cycle else []
        )
        assert sum(cost[a, b, sol.slots[a], sol.slots[b]] for a, b in arcs) == pytest.approx(sol.cost, rel=1e-12)
        assert all(usable[k, sol.slots[k]] for k in range(N))


@pytest.mark.parametrize(("N", "S", "start", "end", "groups", "cycle"), CASES[:6])
def test_heuristic_finds_the_optimum_and_a_valid_bound(N, S, start, end, groups, cycle):
    """LKH-3 (forced by exact_max_poses) on small problems: the optimum, and a bound below it."""
    rng = np.random.default_rng(7 + N + S)
    cost = random_costs(rng, N, S)
    usable = np.ones((N, S), dtype=bool)
    rule = VisitOrder(start, end, groups)
    sol = solve_order(cost, usable, rule, cycle, OrderOptions(exact_max_poses=2))
    ref = brute_force(cost, usable, start, end, groups, cycle)
    assert sol.solver == "lkh"
    assert keeps(sol.order, start, end, groups)
    assert sol.cost >= ref * (1 - 1e-12)
    assert sol.cost <= ref * 1.02  # LKH on a handful of poses finds the optimum (to its 10 us cost unit)
    assert sol.bound <= ref * (1 + 1e-12)
    assert sol.gap == pytest.approx((sol.cost - sol.bound) / sol.cost)


def test_one_tree_bound_is_below_the_optimum_and_tight_for_points_on_a_line():
    # poses on a line: the open path along it is optimal, and the 1-tree is that path
    x = np.sort(np.random.default_rng(0).uniform(0, 10, 9))
    D = np.abs(x[:, None] - x[None, :])
    assert one_tree_bound(D, cycle=False, upper=x[-1] - x[0]) == pytest.approx(x[-1] - x[0], rel=1e-6)
    assert one_tree_bound(D, cycle=True, upper=2 * (x[-1] - x[0])) == pytest.approx(2 * (x[-1] - x[0]), rel=1e-6)


def test_heuristic_on_many_poses_keeps_the_rules_and_reports_its_gap():
    rng = np.random.default_rng(5)
    N = 40
    cost = random_costs(rng, N, 1)
    rule = VisitOrder(3, 17, ((5, 6, 7), (20, 10)))
    sol = solve_order(cost, np.ones((N, 1), bool), rule, False)
    assert sol.solver == "lkh" and keeps(sol.order, 3, 17, rule.groups)
    assert 0 <= sol.gap < 0.2 and sol.bound <= sol.cost
    # never slower than the order that keeps the rules in listed order
    listed = [3] + [k for k in range(N) if k not in (3, 17, 5, 6, 7, 20, 10)] + [5, 6, 7, 20, 10, 17]
    assert sol.cost <= sum(cost[a, b, 0, 0] for a, b in zip(listed[:-1], listed[1:], strict=False)) + 1e-12


def test_a_heuristic_out_of_time_returns_a_checked_order_with_its_gap():
    rng = np.random.default_rng(6)
    N = 30
    cost = random_costs(rng, N, 2)
    sol = solve_order(cost, np.ones((N, 2), bool), VisitOrder(), True, OrderOptions(time_limit_s=0.0))
    assert sol.timed_out and sorted(sol.order) == list(range(N))
    arcs = list(zip(sol.order[:-1], sol.order[1:], strict=False)) + [(sol.order[-1], sol.order[0])]
    assert sum(cost[a, b, sol.slots[a], sol.slots[b]] for a, b in arcs) == pytest.approx(sol.cost)
    assert 0 < sol.gap < 1 and sol.bound <= sol.cost


@pytest.mark.parametrize(
    ("spec", "message"),
    [
        ({"order": "any"}, "order must be fixed or free"),
        ({"order": "free", "start": 9}, "start: 9 names no pose"),
        ({"order": "free", "end": 0}, "end: 0 names no pose"),
        ({"order": "free", "groups": [[1, 7]]}, "groups[0]: 7 names no pose"),
        ({"order": "free", "groups": [[1, 2], [3, 2]]}, "pose 2 is in groups[0] and groups[1]"),
        ({"order": "free", "groups": [[1, 2, 1]]}, "pose 1 is in groups[0] twice"),
        ({"order": "free", "start": 2, "groups": [[1, 2]]}, "start: 2 is inside groups[0] [1, 2] but not its first"),
        ({"order": "free", "end": 1, "groups": [[1, 2]]}, "end: 1 is inside groups[0] [1, 2] but not its last"),
        ({"order": "free", "start": 1, "end": 3, "groups": [[1, 2, 3]]}, "leaves the other poses no place"),
        ({"order": "free", "start": 2, "end": 2}, "start and end both name pose 2"),
        ({"order": "free", "groups": [[4]]}, "a group lists at least 2 poses"),
        ({"order": "free", "groups": [3]}, "groups must be a list of lists"),
        ({"start": 2}, "only apply with order: free"),
    ],
)
def test_bad_rules_are_one_line_errors(spec, message):
    with pytest.raises(TaskError) as e:
        parse_visit_order(spec, 5)
    assert message in str(e.value) and "\n" not in str(e.value)


def test_order_free_needs_three_poses():
    with pytest.raises(TaskError, match="order: free needs at least 3 poses"):
        parse_visit_order({"order": "free"}, 2)
    assert parse_visit_order({"order": "fixed"}, 2) is None
    assert parse_visit_order({}, 5) is None
    assert parse_visit_order({"order": "free", "start": 1, "groups": [[2, 3]]}, 4) == VisitOrder(0, None, ((1, 2),))
