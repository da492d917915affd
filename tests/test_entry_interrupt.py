"""Ctrl-C in the first second of ``robot-placement`` (issue 21): one line, exit 130, no traceback.

The command runs as pip's console-script wrapper does (``from MODULE import FUNC; sys.exit(FUNC())``,
MODULE and FUNC read from pyproject.toml), in a subprocess that prints a line just before that
import; SIGINT follows a moment later, while Pinocchio, NumPy and SciPy are still loading (about a
second on an idle machine, more under load), and once later, while the command runs.
"""

import os
import signal
import subprocess
import sys
import time

import pytest

from .conftest import ROOT, sigint_default

if sys.platform == "win32":  # pragma: no cover - SIGINT to a child is a POSIX thing
    pytest.skip("POSIX signals", allow_module_level=True)


def _console_script() -> tuple[str, str]:
    tomllib = pytest.importorskip("tomllib")  # Python 3.11
    spec = tomllib.loads((ROOT / "pyproject.toml").read_text())["project"]["scripts"]["robot-placement"]
    module, func = spec.split(":")
    return module, func


def _interrupted(delay_s: float) -> subprocess.CompletedProcess:
    module, func = _console_script()
    wrapper = f"import sys; print('started', flush=True); from {module} import {func}; sys.exit({func}())"
    task = ROOT / "robot_placement" / "tasks" / "ur10_ceiling.yaml"
    cmd = [sys.executable, "-c", wrapper, "optimize", str(task), "--method", "global"]  # seconds of work
    env = dict(os.environ, PYTHONPATH=os.pathsep.join([str(ROOT), os.environ.get("PYTHONPATH", "")]))
    pipe = subprocess.PIPE
    p = subprocess.Popen(cmd, stdout=pipe, stderr=pipe, text=True, env=env, cwd=ROOT, preexec_fn=sigint_default)
    try:
        assert p.stdout.readline().strip() == "started"
        time.sleep(delay_s)
        assert p.poll() is None, "the command ended before it could be interrupted"
        p.send_signal(signal.SIGINT)
        stdout, stderr = p.communicate(timeout=60)
    finally:
        if p.poll() is None:  # pragma: no cover - a hang: leave nothing behind
            p.kill()
            p.communicate()
    return subprocess.CompletedProcess(cmd, p.returncode, stdout, stderr)


@pytest.mark.parametrize("delay_s", [0.05, 0.3])
def test_ctrl_c_while_the_package_imports(delay_s):
    result = _interrupted(delay_s)
    assert "Traceback" not in result.stderr, result.stderr
    assert result.stderr.splitlines() == ["robot-placement: interrupted"], result.stderr
    assert result.returncode == 130


def test_the_entry_module_imports_nothing_heavy():
    # the catch must be in place before the package's import starts: the entry module alone loads none of it
    module, _ = _console_script()
    heavy = ("robot_placement", "numpy", "pinocchio")
    code = f"import sys, {module}; print(sorted(m for m in sys.modules if m.split('.')[0] in {heavy!r}))"
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True, cwd=ROOT)
    assert out.stdout.strip() == "[]"
