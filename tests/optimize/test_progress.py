"""The minimax progress bar: shown on a terminal once a run is estimated above 2 s, never otherwise."""

import importlib
import io
import sys

optimize_module = importlib.import_module("robot_placement.optimize.progress")


class _Terminal(io.StringIO):
    def isatty(self):
        return True


def test_bar_appears_on_a_terminal_for_a_slow_run(monkeypatch):
    clock = iter(range(0, 1000, 1))  # each step takes 1 s: 30 steps are estimated at 30 s
    monkeypatch.setattr(optimize_module._time, "perf_counter", lambda: float(next(clock)))
    err = _Terminal()
    monkeypatch.setattr(sys, "stderr", err)
    bar = optimize_module.IterationProgress(30, "minimax, 999 moves")
    for _ in range(3):
        bar.step()
    assert bar.bar is not None
    bar.close()
    assert "minimax, 999 moves" in err.getvalue() and "at most" in err.getvalue()


def test_no_bar_when_fast_or_not_a_terminal(monkeypatch):
    clock = iter(x * 0.001 for x in range(1000))  # 1 ms a step: 30 ms in all
    monkeypatch.setattr(optimize_module._time, "perf_counter", lambda: next(clock))
    monkeypatch.setattr(sys, "stderr", _Terminal())
    fast = optimize_module.IterationProgress(30, "fast")
    for _ in range(5):
        fast.step()
    assert fast.bar is None
    clock2 = iter(range(1000))
    monkeypatch.setattr(optimize_module._time, "perf_counter", lambda: float(next(clock2)))
    monkeypatch.setattr(sys, "stderr", io.StringIO())  # a pipe or a file: never a bar
    slow = optimize_module.IterationProgress(30, "slow")
    for _ in range(5):
        slow.step()
    assert slow.bar is None
