"""Benchmark: start-up as whole processes, ``import robot_placement`` and the CLI's ``evaluate --json``.

Run ``python benchmarks/bench_startup.py`` (``--docs`` also writes the printed lines into docs/evaluation.md,
between its ``bench_startup`` markers). Each command runs ``RUNS`` times in turn with the others (A B C A B C ...,
after one warm-up each); it prints the median CPU seconds (user + system, from the OS's accounting of the
finished child) and wall seconds, with the load average, and the ratios to a floor run in the same loop:
``python -c "import numpy, pinocchio"`` (what any use of the package imports anyway; Pinocchio loads coal).
``python -c pass`` (the interpreter's own start, with this environment's ``.pth`` files) is run in the loop too:
``import robot_placement`` loads its public names on first access, so the import itself costs about that.

Two cases of Python's bytecode cache: "bytecode" runs with every module's compiled bytecode present (what an
installed package has after its first import); "sources compiled" runs a copy of the package without bytecode and
with ``PYTHONDONTWRITEBYTECODE=1`` (every import compiles the package's sources again, as in a checkout where
bytecode is never written). numpy's and Pinocchio's bytecode is present in both.

``--before DIR`` also runs ``import robot_placement`` and ``evaluate --json`` of another checkout (e.g. the main
checkout before a change) in the same loop, with its own bytecode: before and after under the same load.
"""

from __future__ import annotations

import os
import shutil
import subprocess
import sys
import tempfile
import time
from pathlib import Path

import numpy as np
from docs_block import write_block

ROOT = Path(__file__).resolve().parents[1]
RUNS = 7
TASK = "robot_placement/tasks/s800_paper.yaml"


def load() -> str:
    return f"load {os.getloadavg()[0]:.2f}"


def run(argv: list[str], env: dict) -> tuple[float, float]:
    """One child process: (CPU seconds user + system, wall seconds), run in the checkout its PYTHONPATH names."""
    before = os.times()
    t0 = time.perf_counter()
    cwd = env.get("BENCH_CWD", ROOT)
    subprocess.run(argv, env=env, cwd=cwd, check=True, stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)
    wall = time.perf_counter() - t0
    after = os.times()
    return (after.children_user - before.children_user) + (after.children_system - before.children_system), wall


def measure(cases: dict[str, tuple[list[str], dict]]) -> dict[str, np.ndarray]:
    """Per case, its (RUNS, 2) CPU and wall seconds, the cases run in turn after one warm-up each."""
    for argv, env in cases.values():
        run(argv, env)
    out = {name: [] for name in cases}
    for _ in range(RUNS):
        for name, (argv, env) in cases.items():
            out[name].append(run(argv, env))
    return {name: np.array(v) for name, v in out.items()}


def main() -> None:
    py = sys.executable
    with tempfile.TemporaryDirectory() as tmp:
        prefix = Path(tmp) / "pycache"  # every module's bytecode, written by the priming runs
        copy = Path(tmp) / "copy"
        skip = shutil.ignore_patterns("__pycache__")
        shutil.copytree(ROOT / "robot_placement", copy / "robot_placement", ignore=skip)
        base = {k: v for k, v in os.environ.items() if k not in ("PYTHONDONTWRITEBYTECODE", "PYTHONPATH")}
        write = {**base, "PYTHONPYCACHEPREFIX": str(prefix), "PYTHONPATH": str(ROOT)}
        for code in ("import robot_placement.cli", "import numpy, pinocchio"):  # prime the bytecode
            subprocess.run([py, "-c", code], env=write, cwd=ROOT, check=True)
        # and of the modules the CLI's evaluate imports on first use (the package's names load lazily)
        subprocess.run([py, "-m", "robot_placement.cli", "evaluate", TASK, "--json"], env=write, cwd=ROOT, check=True,
                       stdout=subprocess.DEVNULL)  # fmt: skip
        cached = {**write, "PYTHONDONTWRITEBYTECODE": "1"}
        compiled = {**cached, "PYTHONPATH": str(copy)}
        cases = {
            "floor": ([py, "-c", "import numpy, pinocchio"], cached),
            "python -c pass": ([py, "-c", "pass"], cached),
            "import": ([py, "-c", "import robot_placement"], cached),
            "import, sources compiled": ([py, "-c", "import robot_placement"], compiled),
            "evaluate --json": ([py, "-m", "robot_placement.cli", "evaluate", TASK, "--json"], cached),
        }
        if "--before" in sys.argv[1:]:
            other = Path(sys.argv[sys.argv.index("--before") + 1]).resolve()
            old = {**cached, "PYTHONPATH": str(other), "BENCH_CWD": str(other)}
            prime = {**write, "PYTHONPATH": str(other)}  # its bytecode, under the same prefix (by source path)
            subprocess.run([py, "-c", "import robot_placement.cli"], env=prime, cwd=other, check=True)
            subprocess.run([py, "-m", "robot_placement.cli", "evaluate", TASK, "--json"], env=prime, cwd=other,
                           check=True, stdout=subprocess.DEVNULL)  # fmt: skip
            cases["import, before"] = ([py, "-c", "import robot_placement"], old)
            cases["evaluate --json, before"] = ([py, "-m", "robot_placement.cli", "evaluate", TASK, "--json"], old)
        lines = [f"machine: {os.cpu_count()} cores; {RUNS} runs of each, medians; {load()}"]
        print(lines[0])
        res = measure(cases)
    cpu0, wall0 = np.median(res["floor"], axis=0)
    for name, r in res.items():
        cpu, wall = np.median(r, axis=0)
        ratio = "" if name == "floor" else f" ({cpu / cpu0:.2f}x the floor's CPU, {wall / wall0:.2f}x its wall)"
        label = 'python -c "import numpy, pinocchio"' if name == "floor" else name
        lines.append(f"{label}: {cpu:.3f} s CPU, {wall:.3f} s wall{ratio}; {load()}")
        print(lines[-1])
    if "--docs" in sys.argv[1:]:
        write_docs(lines)


DOCS = ROOT / "docs" / "evaluation.md"


def write_docs(lines: list[str]) -> None:
    """Replace the figures between this benchmark's markers in docs/evaluation.md with the printed lines."""
    write_block(DOCS, "bench_startup", lines)


if __name__ == "__main__":
    main()
