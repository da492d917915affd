"""The compiled core's block loop, its frame change and its singular test, each against an independent reference.

- The blocks of bases (one ``_block`` call each, the kernel's parallel unit): the same numbers bit for bit
  whatever the number of blocks, and the numpy path's to 1e-12 s.
- ``_frame`` (the frame change the OPW and UR kernels share): E = Rb^T Re Rf^T and the wrist point
  Rb^T (p - tb) - E tf - dz E[:, 2], written here with numpy.
- The singular test reads only the options the numpy path can use: with a threshold every solution fails,
  exactly the bases with an option of finite time (the numpy path's ``branch_times``) are handed back,
  and none whose options all leave the limits, although some of their solutions are within them (the
  numpy path's own candidates, counted here).
"""

import dataclasses

import numpy as np
import pytest

import robot_placement as rp
from robot_placement.evaluation.compiled import kernel_inputs, use_compiled
from robot_placement.evaluation.evaluator import Evaluator
from robot_placement.evaluation.wraps import candidates
from robot_placement.paper import task_path
from robot_placement.poses import targets_in_base

from .bases import random_bases


def _kernel(ev, X, searched, n_blocks: int, **override):
    """evaluate_bases over X for the options ``searched`` with ``n_blocks`` blocks: (times, move, lim, pick, flag,
    reach)."""
    from robot_placement.evaluation.compiled_kernel import evaluate_bases

    inputs = {**kernel_inputs(ev), **override}
    names = ev.task.robot.branch_names
    slots = np.array([int(np.nonzero(inputs["label_map"] == names.index(b))[0][0]) for b in searched])
    M, nm = len(X), len(inputs["starts"])
    out = (
        np.empty((M, len(searched))),
        np.empty((M, nm)),
        np.empty((M, nm), dtype=np.int64),
        np.empty(M, dtype=np.int64),
        np.empty(M, dtype=np.int64),
        np.empty(M, dtype=np.int64),
    )
    evaluate_bases(
        X=np.ascontiguousarray(X, dtype=float), option_slots=slots, **inputs,
        out_times=out[0], out_move=out[1], out_lim=out[2], out_pick=out[3], out_flag=out[4], out_reach=out[5],
        out_q=np.empty((0, 0, 0, 0)), n_blocks=n_blocks,
    )  # fmt: skip
    return out


@pytest.mark.parametrize("name", ["s800_paper", "ur5_cycle", "planar2_paper"])
def test_the_blocks_do_not_change_a_number(name):
    """1, 4, 7 blocks and one block per base (37 bases: uneven blocks): bit for bit; the numpy path's to 1e-12 s."""
    task = rp.load_task(task_path(name))
    ev = Evaluator(task)
    X = random_bases(task, 37, 1, 0.15 if task.planar else 0.4)
    names = task.robot.branch_names
    for searched in (names, names[:1]):
        runs = [_kernel(ev, X, searched, n) for n in (1, 4, 7, len(X))]
        for other in runs[1:]:
            for a, b in zip(runs[0], other, strict=True):
                np.testing.assert_array_equal(a, b)
        times, _, _, pick, flag, reach = runs[0]
        branch = "auto" if len(searched) > 1 else searched[0]
        ref = ev.evaluate_many(X, branch=branch, compiled=False)
        keep = flag == 0
        assert keep.sum() >= 20  # most bases are the kernel's own
        np.testing.assert_array_equal(pick[keep] >= 0, ref.reachable[keep])
        np.testing.assert_array_equal(reach[keep] == 1, ref.status[keep] == "joint limit")
        fin = np.isfinite(ref.branch_times[keep])
        np.testing.assert_array_equal(np.isfinite(times[keep]), fin)
        scale = max(float(np.max(ref.time[ref.reachable], initial=1.0)), 1.0)
        assert np.all(np.abs(times[keep][fin] - ref.branch_times[keep][fin]) <= 1e-12 * scale)


def test_frame_change_is_the_rotation_product():
    """_frame against numpy: E = Rb^T Re Rf^T and the wrist point, for random frames (to 1e-14 m)."""
    from robot_placement.evaluation.compiled_kernel import _frame

    rng = np.random.default_rng(3)

    def rotation():
        q, r = np.linalg.qr(rng.normal(size=(3, 3)))
        return q * np.sign(np.diag(r))

    for _ in range(20):
        Rb, Rf, Re = rotation(), rotation(), rotation()
        tb, tf, p = rng.normal(size=3), rng.normal(size=3), rng.normal(size=3)
        dz = float(rng.uniform(0.05, 0.3))
        g = np.concatenate([rng.normal(size=19), Rb.ravel(), tb, Rf.ravel(), tf])
        w = np.full(36, np.nan)
        _frame(g, Re, p, dz, w)
        E = Rb.T @ Re @ Rf.T
        wrist = Rb.T @ (p - tb) - E @ tf - dz * E[:, 2]
        np.testing.assert_allclose(w[9:18].reshape(3, 3), E, rtol=0, atol=1e-14)
        np.testing.assert_allclose(w[18:21], wrist, rtol=0, atol=1e-14 * (1 + np.abs(wrist).max()))
        np.testing.assert_allclose(w[0:9].reshape(3, 3), Re @ Rf.T, rtol=0, atol=1e-14)


@pytest.mark.parametrize("branch", ["auto", "front-up-noflip"])
def test_singular_test_reads_only_the_usable_options(branch):
    """Every solution singular (threshold 1e300): handed back exactly where the numpy path has an option."""
    task = rp.load_task(task_path("s800_paper"))
    task = dataclasses.replace(task, cycle=False)
    ev = Evaluator(task)
    assert use_compiled(ev, branch)
    X = random_bases(task, 150, 8, 0.6)
    names = task.robot.branch_names
    searched = names if branch == "auto" else (branch,)
    base_flag = _kernel(ev, X, searched, 4, w_singular=0.0)[4].astype(bool)  # no solution singular
    flag = _kernel(ev, X, searched, 4, w_singular=1e300)[4].astype(bool)  # every solution singular
    ref = ev.evaluate_many(X, branch=branch, compiled=False)
    usable = np.isfinite(ref.branch_times).any(axis=1)  # an option the numpy path can use
    keep = ~base_flag
    np.testing.assert_array_equal(flag[keep], usable[keep])
    # the numpy path's candidates within the limits, per base, pose and slot of the searched branches
    R, p = targets_in_base(task, X)
    sols = ev._solve(R, p, None)
    c = candidates(task.robot, ev.lanes, sols.u, sols.valid)
    codes = [names.index(b) for b in searched]
    some_ok = (c.ok & np.isin(sols.branch, codes)).any(axis=(1, 2))
    # bases with a solution within the limits but no usable option: a test of every solution would hand
    # them back; this one does not
    assert (keep & some_ok & ~usable).sum() >= 5
    assert not flag[keep & some_ok & ~usable].any()
    assert (keep & usable).sum() >= 5


def test_wrap_is_the_floored_modulo_bit_for_bit():
    """_wrap's shortcuts against Python's float % (CPython's float_divmod), bit for bit, edges included."""
    import math

    from robot_placement.evaluation.compiled_kernel import _wrap

    def reference(a):
        w = math.pi - ((math.pi - a) % (2.0 * math.pi))
        return w + 2.0 * math.pi if w <= -math.pi else w

    rng = np.random.default_rng(12)
    tp = 2.0 * math.pi
    edges = [0.0, -0.0, math.pi, -math.pi, tp, -tp, 3 * math.pi, -3 * math.pi, 1e-300, -1e-300, 50.0, -50.0]
    edges += [np.nextafter(v, d) for v in (math.pi, -math.pi, 3 * math.pi, -math.pi + tp) for d in (-10, 10)]
    values = np.concatenate([edges, rng.uniform(-4 * math.pi, 4 * math.pi, 2000), rng.normal(0, 1e3, 200)])
    got = np.array([_wrap(float(a)) for a in values])
    want = np.array([reference(float(a)) for a in values])
    np.testing.assert_array_equal(got.view(np.int64), want.view(np.int64))
