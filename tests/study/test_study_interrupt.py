"""Ctrl-C in a study (issue 21): one line, exit 130, no worker tracebacks and no "leaked semaphore" lines.

A terminal's Ctrl-C sends SIGINT to the whole foreground process group: the command and every Dask
worker process it spawned. The test does the same (a new session, ``os.killpg``), once while the
cluster starts and once while items run.
"""

import os
import signal
import subprocess
import sys
import time
from pathlib import Path

import pytest

from ..conftest import sigint_default

pytest.importorskip("distributed")

TASKS = Path(__file__).resolve().parents[1] / "data" / "study" / "tasks"
ROOT = Path(__file__).resolve().parents[2]


def _interrupted_study(tmp_path: Path, ready) -> subprocess.CompletedProcess:
    """Start ``robot-placement study`` on 2 workers, SIGINT its process group once ``ready(out, pid)``."""
    study = tmp_path / "s.yaml"
    study.write_text(f"tasks: [{TASKS}/*.yaml]\nmounts: [floor, ceiling, free]\nmethods: [global]\nn_seeds: 64\n")
    out = tmp_path / "out"
    env = dict(os.environ, PYTHONPATH=os.pathsep.join([str(ROOT), os.environ.get("PYTHONPATH", "")]))
    cmd = [sys.executable, "-m", "robot_placement.cli", "study", str(study), "--out", str(out), "--workers", "2"]
    pipe = subprocess.PIPE
    p = subprocess.Popen(
        cmd, stdout=pipe, stderr=pipe, text=True, env=env, start_new_session=True, preexec_fn=sigint_default
    )
    try:
        deadline = time.monotonic() + 120
        while not ready(out, p.pid) and p.poll() is None and time.monotonic() < deadline:
            time.sleep(0.05)
        assert p.poll() is None, "the study ended before it could be interrupted"
        os.killpg(p.pid, signal.SIGINT)
        stdout, stderr = p.communicate(timeout=120)
    finally:
        if p.poll() is None:  # pragma: no cover - a hang: leave nothing behind
            os.killpg(p.pid, signal.SIGKILL)
            p.communicate()
    return subprocess.CompletedProcess(cmd, p.returncode, stdout, stderr)


def _assert_clean(result):
    assert "leaked semaphore" not in result.stderr, result.stderr
    assert "Traceback" not in result.stderr and "Exception ignored" not in result.stderr, result.stderr
    assert result.returncode in (130, 2), result.stderr
    lines = result.stderr.strip().splitlines()
    assert len(lines) == 1 and lines[0].startswith("robot-placement: "), result.stderr


def test_ctrl_c_while_items_run(tmp_path):
    result = _interrupted_study(tmp_path, lambda out, pid: any((out / "items").glob("*.json")))
    _assert_clean(result)
    assert (tmp_path / "out" / "results.csv").is_file()  # what was done is kept


def _workers_spawned(out: Path, pid: int) -> bool:
    """The resource tracker and both worker processes exist (the workers still import; no item is done)."""
    import psutil  # a dependency of distributed

    try:
        return len(psutil.Process(pid).children()) >= 3
    except psutil.NoSuchProcess:
        return False


def test_ctrl_c_while_the_cluster_starts(tmp_path):
    result = _interrupted_study(tmp_path, _workers_spawned)
    _assert_clean(result)
    assert not any((tmp_path / "out" / "items").glob("*.json"))  # it was interrupted before any item was done
