"""``make demo`` (issue 21): the runtime package only, quietly, one line per step; ``make test`` as it was."""

import shutil
import subprocess
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]


def _dry_run(target: str, venv: Path) -> list[str]:
    if shutil.which("make") is None:
        pytest.skip("needs make")
    out = subprocess.run(["make", "-n", "-C", str(ROOT), target, f"VENV={venv}"], capture_output=True, text=True,
                         check=True)  # fmt: skip
    return [line for line in out.stdout.splitlines() if line.strip() and not line.startswith("make")]


def test_demo_installs_the_runtime_only_quietly(tmp_path):
    lines = _dry_run("demo", tmp_path / "venv")
    installs = [s for s in lines if "pip install" in s]
    assert installs and all("--quiet" in s for s in installs)
    assert not any("[test" in s or "docs]" in s for s in installs)  # neither the test nor the docs tools
    assert any(s.rstrip().endswith("-e .") for s in installs)
    steps = [s for s in lines if s.startswith("echo")]
    commands = [s for s in lines if "robot-placement " in s and not s.startswith("echo")]
    assert len(commands) == 3 and len(steps) >= len(commands)  # a line saying what each step does


def test_make_test_still_installs_the_tools(tmp_path):
    lines = _dry_run("test", tmp_path / "venv")
    assert any("pip install -e '.[test,docs]'" in s for s in lines)
    assert any("pytest" in s for s in lines)
