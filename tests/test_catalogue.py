"""The catalogue of hostile and odd inputs (issue "Robustness").

Each case is one input through the command line (exit 2, one line on stderr
``robot-placement: error: ...`` naming the problem) or the Python API (a
specific :class:`RobotPlacementError`), or an exact relation the result must
keep. ``scripts/what_happens_when.py`` turns :data:`CASES` into the "What
happens when" table of docs/task-format.md; ``test_doc_table_is_current``
keeps the two equal.
"""

from __future__ import annotations

import dataclasses
import importlib.util
import itertools
import os
import subprocess
import sys
import time
from collections.abc import Callable
from pathlib import Path

import numpy as np
import pytest

import robot_placement as rp
from robot_placement import cli
from robot_placement.cli import main
from robot_placement.exceptions import RobotNotFoundError, TaskError
from robot_placement.optimize import optimize
from robot_placement.paper import task_path
from robot_placement.poses import pose_to_mm_deg
from robot_placement.task import load_task, task_from_dict

ROOT = Path(__file__).resolve().parents[1]
CONSOLE = str(Path(sys.executable).with_name("robot-placement"))
S800 = str(task_path("s800_paper"))
PLANAR = str(task_path("planar2_paper"))
POSES = "poses:\n  - {xyz: [1040, 0, 634], wpr: [160, -90, 19]}\n  - {xyz: [1616, 0, 789], wpr: [160, -90, 19]}\n"
GOOD = "robot: s800\n" + POSES
PLANAR_GOOD = "robot: planar2\nposes: [{xy: [70, 100]}, {xy: [20, 50]}]\n"
BOMB = "".join(
    f"{a}: &{a} [{', '.join([f'*{p}'] * 9) if p else ', '.join(['lol'] * 9)}]\n"
    for p, a in zip([None, *"abcdefgh"], "abcdefghi", strict=True)
)


@dataclasses.dataclass(frozen=True)
class Case:
    """One catalogue entry: ``given`` -> ``outcome`` (the doc table's columns), checked by ``check(ctx)``."""

    id: str
    given: str
    outcome: str
    check: Callable


@dataclasses.dataclass
class Ctx:
    tmp: Path
    capsys: pytest.CaptureFixture
    monkeypatch: pytest.MonkeyPatch

    def write(self, name: str, content: str | bytes) -> str:
        path = self.tmp / name
        if isinstance(content, bytes):
            path.write_bytes(content)
        else:
            path.write_text(content)
        return str(path)


def run_cli(ctx: Ctx, *argv) -> tuple[int, str, str]:
    code = main([str(a) for a in argv])
    out = ctx.capsys.readouterr()
    return code, out.out, out.err


def expect_error(ctx: Ctx, argv, *words, code: int = 2) -> str:
    """Exit ``code``, exactly one line on stderr, in the contract's form, holding every word."""
    status, _, err = run_cli(ctx, *argv)
    assert status == code, (status, err)
    assert err.count("\n") == 1 and err.startswith("robot-placement: error: "), err
    assert "Traceback" not in err
    for w in words:
        assert w in err, (w, err)
    return err


def run_console(*argv, timeout=60) -> subprocess.CompletedProcess:
    env = {k: v for k, v in os.environ.items() if k != "ROBOT_PLACEMENT_DEBUG"}
    return subprocess.run([CONSOLE, *map(str, argv)], capture_output=True, text=True, env=env, timeout=timeout)


# -- builders of cases ----------------------------------------------------------------------


def task_error(id, given, outcome, content, *words, command="evaluate", extra=()) -> Case:
    """A task file through the command line: exit 2 and one line holding ``words``."""

    def check(ctx):
        path = ctx.write("task.yaml", content)
        expect_error(ctx, [command, path, *extra], *words)

    return Case(id, given, outcome, check)


def cli_error(id, given, outcome, argv, *words, code=2) -> Case:
    def check(ctx):
        ctx.monkeypatch.chdir(ctx.tmp)
        expect_error(ctx, argv, *words, code=code)

    return Case(id, given, outcome, check)


def urdf_text(joints=None, extra_joint: str = "") -> str:
    """A planar 2R arm (links of 100 mm, joints j1, j2 about z, tip frame ``tip``); joints: name -> overrides."""
    spec = {
        "j1": {"type": "revolute", "parent": "base_link", "child": "l1", "xyz": "0 0 0", "axis": "0 0 1"},
        "j2": {"type": "revolute", "parent": "l1", "child": "l2", "xyz": "0.1 0 0", "axis": "0 0 1"},
    }
    for name, over in (joints or {}).items():
        spec[name] = {**spec.get(name, {}), **over}
    body = []
    links = {"base_link", "tip"}
    for name, j in spec.items():
        links |= {j["parent"], j["child"]}
        lim = j.get("limit", "-3.14159 3.14159").split()
        body.append(
            f'<joint name="{j.get("name", name)}" type="{j["type"]}"><parent link="{j["parent"]}"/>'
            f'<child link="{j["child"]}"/><origin xyz="{j["xyz"]}" rpy="0 0 0"/><axis xyz="{j["axis"]}"/>'
            f'<limit effort="10" velocity="1" lower="{lim[0]}" upper="{lim[1]}"/>{j.get("more", "")}</joint>'
        )
    body.append(
        '<joint name="tip_joint" type="fixed"><parent link="l2"/><child link="tip"/>'
        '<origin xyz="0.1 0 0" rpy="0 0 0"/></joint>'
    )
    links_xml = "".join(f'<link name="{name}"/>' for name in sorted(links))
    return f'<?xml version="1.0"?><robot name="arm">{links_xml}{"".join(body)}{extra_joint}</robot>'


PLANAR_DATA = "task_space: planar\naccel_deg_s2: [100, 100]\n"


def robot_error(id, given, outcome, exc, match, urdf=None, data: str | bytes | None = PLANAR_DATA) -> Case:
    """A URDF (and its data file) loaded through load_robot: ``exc`` whose message matches."""

    def check(ctx):
        path = ctx.write("arm.urdf", urdf or urdf_text())
        if data is not None:
            ctx.write("arm.yaml", data)
        with pytest.raises(exc, match=match) as err:
            rp.load_robot(path)
        assert "\n" not in str(err.value)

    return Case(id, given, outcome, check)


def branch_error(id, given, outcome, test: str, match: str) -> Case:
    return robot_error(id, given, outcome, RobotNotFoundError, match, data=PLANAR_DATA + f"branches:\n  - {test}\n")


# -- checks that are not a one-line error ------------------------------------------------------


def scaled_s800(k: float):
    task = load_task(S800)
    return dataclasses.replace(task, time_model=rp.PaperTimeModel(task.time_model.accel * k))


_REFERENCE: dict = {}


def s800_minimax_reference():
    """minimax on the S-800 paper task at the paper's 80 deg/s^2 (computed once)."""
    if not _REFERENCE:
        r = optimize(load_task(S800), "minimax")
        _REFERENCE.update(time=r.optimal.time, initial=r.initial.time, base=pose_to_mm_deg(r.base)[0])
    return _REFERENCE


def scale_case(k: float) -> Case:
    def check(ctx):
        ref = s800_minimax_reference()
        # the README's figure, independent of this code: 0.9877 s at (357.1, -423.2, 754.7) mm
        assert ref["time"] == pytest.approx(0.9877, abs=6e-5)
        np.testing.assert_allclose(ref["base"], [357.1, -423.2, 754.7], atol=0.06)
        r = optimize(scaled_s800(k), "minimax")
        # eq. 1: t = 2 sqrt(|dq| / a), so a -> k a gives t -> t / sqrt(k) at every base
        assert r.initial.time * np.sqrt(k) == pytest.approx(ref["initial"], rel=1e-6)
        assert r.optimal.time * np.sqrt(k) == pytest.approx(ref["time"], rel=1e-6)
        np.testing.assert_allclose(pose_to_mm_deg(r.base)[0], ref["base"], atol=1e-3)

    return Case(
        f"scale-accel-x{k:g}",
        f"the S-800 paper task with every acceleration x {k:g}, `optimize --method minimax`",
        f"every time / sqrt({k:g}) within 1e-6 and the same base within 1e-3 mm (0.9877 s at k = 1)",
        check,
    )


def identical_poses_case(method: str) -> Case:
    def check(ctx):
        task = task_from_dict(
            {
                "robot": "s800",
                "poses": [{"xyz": [1040, 0, 634], "wpr": [160, -90, 19]}] * 2,
                "base": {"bounds": {"x": [-1000, 1000], "y": [-1000, 1000], "z": [0, 1000]}},
            }
        )
        r = optimize(task, method, n_seeds=4) if method == "global" else optimize(task, method)
        assert r.initial.time == 0.0 and r.optimal.time == 0.0
        assert r.improvement_pct == 0.0

    return Case(
        f"identical-poses-{method}",
        f"a task whose poses are all identical (time 0 s), `optimize --method {method}`",
        "time 0 s, `improvement_pct` 0.0 (the gain of a 0 s task is 0 %), no ZeroDivisionError",
        check,
    )


def check_map_plain_name(ctx):
    ctx.monkeypatch.chdir(ctx.tmp)
    code, out, err = run_cli(ctx, "map", PLANAR, "--n", "3", "--out", "plainname")
    assert code == 0, err
    assert (ctx.tmp / "plainname.png").read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
    assert not (ctx.tmp / "plainname").exists()
    assert out.startswith("wrote plainname.png:")


def check_map_dev_full(ctx):
    if not os.path.exists("/dev/full"):
        pytest.skip("no /dev/full")
    expect_error(ctx, ["map", PLANAR, "--n", "3", "--out", "/dev/full"], "cannot write /dev/full", "No space")


def check_map_cap_matches_maps(ctx):
    from robot_placement.maps import MAX_N

    assert cli.MAX_MAP_N == MAX_N == 1001
    expect_error(ctx, ["map", PLANAR, "--n", "100000"], "--n 100000", "2..1001")


def _bug(args):
    raise ZeroDivisionError("division by zero")


def check_bug_line(ctx):
    ctx.monkeypatch.delenv("ROBOT_PLACEMENT_DEBUG", raising=False)
    ctx.monkeypatch.setattr(cli, "_cmd_evaluate", _bug)
    expect_error(
        ctx, ["evaluate", S800], "this is a bug", "ZeroDivisionError", "--debug", "ROBOT_PLACEMENT_DEBUG=1", code=1
    )


def check_debug_flag(ctx):
    ctx.monkeypatch.delenv("ROBOT_PLACEMENT_DEBUG", raising=False)
    ctx.monkeypatch.setattr(cli, "_cmd_evaluate", _bug)
    with pytest.raises(ZeroDivisionError):
        main(["--debug", "evaluate", S800])


def check_debug_env(ctx):
    ctx.monkeypatch.setenv("ROBOT_PLACEMENT_DEBUG", "1")
    ctx.monkeypatch.setattr(cli, "_cmd_evaluate", _bug)
    with pytest.raises(ZeroDivisionError):
        main(["evaluate", S800])


BUG_SCRIPT = (
    "import sys, robot_placement.cli as c\n"
    "def bug(args): raise RuntimeError('boom')\n"
    "c._cmd_evaluate = bug\n"
    "sys.exit(c.main(sys.argv[1:]))\n"
)


def check_console_bug(ctx):
    env = {k: v for k, v in os.environ.items() if k != "ROBOT_PLACEMENT_DEBUG"}
    p = subprocess.run([sys.executable, "-c", BUG_SCRIPT, "evaluate", S800], capture_output=True, text=True, env=env)
    assert p.returncode == 1 and p.stderr.count("\n") == 1 and "Traceback" not in p.stderr, p.stderr
    assert "this is a bug" in p.stderr and "RuntimeError: boom" in p.stderr
    p = subprocess.run([sys.executable, "-c", BUG_SCRIPT, "--debug", "evaluate", S800], capture_output=True, text=True)
    assert p.returncode == 1 and "Traceback (most recent call last)" in p.stderr and "RuntimeError: boom" in p.stderr


def console_case(id, given, outcome, content: str | bytes, *words, max_seconds: float = 30.0) -> Case:
    """Through the installed console script: exit 2, one line, no traceback text at all."""

    def check(ctx):
        path = ctx.write("task.yaml", content)
        t0 = time.perf_counter()
        p = run_console("evaluate", path)
        assert time.perf_counter() - t0 < max_seconds
        assert p.returncode == 2 and p.stderr.count("\n") == 1, p.stderr
        assert "Traceback" not in p.stderr and p.stderr.startswith("robot-placement: error: ")
        for w in words:
            assert w in p.stderr, (w, p.stderr)

    return Case(id, given, outcome, check)


def check_bomb_is_fast(ctx):
    path = ctx.write("bomb.yaml", BOMB + GOOD)
    t0 = time.perf_counter()
    with pytest.raises(TaskError, match="more than 100000 values"):
        load_task(path)
    assert time.perf_counter() - t0 < 0.1  # refused while parsing, long before 9^9 strings exist


def check_bomb_in_poses(ctx):
    path = ctx.write("bomb.yaml", BOMB + "robot: s800\nposes: *i\n")
    t0 = time.perf_counter()
    with pytest.raises(TaskError, match="billion laughs"):
        load_task(path)
    assert time.perf_counter() - t0 < 0.1


def check_big_file(ctx):
    path = ctx.tmp / "big.yaml"
    with open(path, "w") as f:
        f.write(GOOD)
        line = "# " + "x" * 1021 + "\n"
        f.write(line * (10 * 1024 + 1))
    assert path.stat().st_size > 10 * 2**20
    with pytest.raises(TaskError, match="larger than 10 MiB"):
        load_task(path)


def check_csafe_loader(ctx):
    import yaml

    from robot_placement import strict_yaml

    if not yaml.__with_libyaml__:
        pytest.skip("PyYAML without libyaml")
    assert issubclass(strict_yaml.StrictLoader, yaml.CSafeLoader)


def check_mixed_keys_api(ctx):
    spec = {1: "a", "speed": 2, "robot": "s800", "poses": [{"xyz": [1040, 0, 634]}] * 2}
    with pytest.raises(TaskError, match=r"unknown task key\(s\) \['1', 'speed'\]"):
        task_from_dict(spec)


def check_wide_limits(ctx):
    urdf = urdf_text({"j1": {"limit": "-1e5 1e5"}, "j2": {"limit": "-1e5 1e5"}})
    robot = rp.load_robot(ctx.write("arm.urdf", urdf))
    u = np.array([0.3, -2.0])
    t0 = time.perf_counter()
    cand = robot.wrap_candidates(u)
    assert time.perf_counter() - t0 < 0.05
    # a 2-pi-equivalent of u within 2 turns of its principal value: 5 per joint, 25 in all
    k = (cand - u) / (2 * np.pi)
    np.testing.assert_allclose(k, np.round(k), atol=1e-9)
    assert sorted(map(tuple, np.round(k).astype(int))) == sorted(itertools.product(range(-2, 3), repeat=2))


def check_wrap_uncapped_within_720(ctx):
    robot = rp.load_robot("s800")
    rng = np.random.default_rng(3)
    for _ in range(20):
        u = rng.uniform(robot.urdf_lower, robot.urdf_upper)
        got = {tuple(np.round(c, 9)) for c in robot.wrap_candidates(u)}
        # brute force: every 2-pi shift of every joint within its limits and the controller's
        per = [
            [
                u[j] + 2 * np.pi * s
                for s in range(-4, 5)
                if robot.urdf_lower[j] - 1e-9 <= u[j] + 2 * np.pi * s <= robot.urdf_upper[j] + 1e-9
            ]
            for j in range(robot.nv)
        ]
        want = {tuple(np.round(c, 9)) for c in itertools.product(*per) if robot.within_limits(np.array(c))}
        assert got == want


def check_wide_limits_evaluate(ctx):
    urdf = urdf_text({"j1": {"limit": "-1e5 1e5"}, "j2": {"limit": "-1e5 1e5"}})
    ctx.write("arm.urdf", urdf)
    ctx.write("arm.yaml", PLANAR_DATA)
    path = ctx.write("task.yaml", "robot: arm.urdf\nposes: [{xy: [70, 100]}, {xy: [20, 50]}]\n")
    t0 = time.perf_counter()
    ev = rp.evaluate(load_task(path))
    assert time.perf_counter() - t0 < 10

    # the 2R arm's closed form (both elbow solutions), each joint's move taken the short way round
    def ik(x, y):
        q2 = np.arccos((x * x + y * y - 0.02) / 0.02)
        return [(np.arctan2(y, x) - np.arctan2(0.1 * np.sin(s), 0.1 + 0.1 * np.cos(s)), s) for s in (q2, -q2)]

    a = np.deg2rad(100)
    best = min(
        2 * np.sqrt(np.abs(np.angle(np.exp(1j * (np.array(q) - p)))) / a).max()
        for p, q in itertools.product(ik(0.07, 0.1), ik(0.02, 0.05))
        if np.sign(p[1]) == np.sign(q[1])  # one branch for the task
    )
    assert ev.time == pytest.approx(best, rel=1e-6)


def check_zero_axis_cli(ctx):
    ctx.write("arm.urdf", urdf_text({"j2": {"axis": "0 0 0"}}))
    ctx.write("arm.yaml", PLANAR_DATA)
    path = ctx.write("task.yaml", "robot: arm.urdf\nposes: [{xy: [70, 100]}, {xy: [20, 50]}]\n")
    err = expect_error(ctx, ["evaluate", path], "'j2'", "zero-length axis")
    assert "out of reach" not in err


def check_tip_5_cli(ctx):
    ctx.write("arm.urdf", urdf_text())
    ctx.write("arm.yaml", PLANAR_DATA + "tip: 5\n")
    path = ctx.write("task.yaml", "robot: arm.urdf\nposes: [{xy: [70, 100]}, {xy: [20, 50]}]\n")
    expect_error(ctx, ["evaluate", path], "tip must be a string", "5")


def check_base_1e308(ctx):
    err = expect_error(ctx, ["evaluate", S800, "--base", "1e308,0"], "x = 1e+308 mm", "+-1e+07")
    assert "inf" not in err


CASES: list[Case] = [
    # -- reading a task file --------------------------------------------------------------------
    task_error(
        "not-utf8",
        "a task file that is not UTF-8 (`printf '\\xff\\xfe' > t.yaml`)",
        "exit 2: `... is not UTF-8 text (byte 0xff at line 1); save it as UTF-8`",
        b"\xff\xfe",
        "not UTF-8",
        "0xff",
        "line 1",
    ),
    task_error(
        "not-utf8-line-2",
        "a Latin-1 byte on line 2 of a task file",
        "exit 2: not UTF-8, byte 0xe9 at line 2",
        GOOD.encode().replace(b"poses:", b"name: caf\xe9\nposes:"),
        "not UTF-8",
        "0xe9",
        "line 2",
    ),
    console_case(
        "not-utf8-console",
        "the same through the `robot-placement` console script",
        "exit 2, one line, no traceback text",
        b"\xff\xfe",
        "not UTF-8",
    ),
    task_error("empty-file", "an empty task file", "exit 2: must be a YAML mapping", "", "YAML mapping"),
    task_error(
        "top-level-list",
        "a task file that is a YAML list",
        "exit 2: must be a YAML mapping",
        "[1, 2]\n",
        "YAML mapping",
    ),
    task_error(
        "yaml-syntax",
        "a YAML syntax error (an unclosed `[`)",
        "exit 2: not valid YAML at line N",
        "robot: [s800\n" + POSES,
        "not valid YAML",
        "line",
    ),
    task_error(
        "control-char",
        "a control character (BEL) in a task file",
        "exit 2: not valid YAML",
        "robot: s800\a\n" + POSES,
        "not valid YAML",
    ),
    task_error(
        "two-documents",
        "two YAML documents (`---`) in one task file",
        "exit 2: not valid YAML, a single document",
        GOOD + "---\nrobot: s800\n",
        "not valid YAML",
        "single document",
    ),
    task_error(
        "python-tag",
        "a `!!python/object/apply` tag",
        "exit 2: not valid YAML (the safe loader has no constructor)",
        "robot: !!python/object/apply:os.system ['echo hi']\n" + POSES,
        "not valid YAML",
        "constructor",
    ),
    task_error(
        "bad-timestamp",
        "a value PyYAML reads as an impossible date (`name: 2001-13-45`)",
        "exit 2: not a valid timestamp, with its line",
        GOOD + "name: 2001-13-45\n",
        "line 5",
        "not a valid timestamp",
        "month must be in 1..12",
    ),
    task_error(
        "huge-int",
        "an integer of 5000 digits",
        "exit 2: not a valid int, with its line",
        GOOD + "name: " + "1" * 5000 + "\n",
        "line 5",
        "not a valid int",
    ),
    cli_error(
        "missing-file",
        "a task file that does not exist",
        "exit 2: cannot read task file ...; check the path",
        ["evaluate", "no/such/task.yaml"],
        "cannot read task file",
        "check the path",
    ),
    cli_error(
        "directory",
        "a folder given as the task file",
        "exit 2: cannot read task file",
        ["evaluate", "."],
        "cannot read task file",
    ),
    Case("file-too-big", "a task file over 10 MiB", "TaskError: larger than 10 MiB", check_big_file),
    Case(
        "csafe-loader",
        "PyYAML built with libyaml",
        "task and robot data files are parsed by `yaml.CSafeLoader`",
        check_csafe_loader,
    ),
    # -- resource exhaustion ----------------------------------------------------------------------
    Case(
        "alias-bomb",
        "a 'billion laughs' alias bomb (9 levels of 9 aliases)",
        "TaskError in < 0.1 s: expands to more than 100000 values",
        check_bomb_is_fast,
    ),
    Case(
        "alias-bomb-in-poses",
        "the bomb as the task's `poses`",
        "TaskError in < 0.1 s, before anything expands it",
        check_bomb_in_poses,
    ),
    console_case(
        "alias-bomb-console",
        "the bomb through the console script",
        "exit 2, one line: refused, 100000 values",
        BOMB + GOOD,
        "refused",
        "100000",
    ),
    task_error(
        "recursive-alias",
        "an alias inside the list it names (`a: &a [*a]`)",
        "exit 2: refused, a recursive structure",
        "a: &a [*a]\n" + GOOD,
        "recursive",
    ),
    task_error(
        "deep-nesting",
        "lists nested 40 deep",
        "exit 2: refused, nested more than 32 deep",
        "robot: s800\nposes: " + "[" * 40 + "]" * 40 + "\n",
        "nested more than 32",
    ),
    task_error(
        "very-deep-nesting",
        "lists nested 100,000 deep (RecursionError before)",
        "exit 2: one line (libyaml or the depth bound refuses it)",
        "robot: s800\nposes: " + "[" * 100000 + "]" * 100000 + "\n",
        "nest",
    ),
    console_case(
        "deep-nesting-console",
        "100,000 nested lists through the console script",
        "exit 2, one line",
        "poses: " + "[" * 100000 + "]" * 100000 + "\n",
        "nest",
    ),
    task_error(
        "duplicate-key",
        "`robot:` twice in a task file (the last silently won)",
        "exit 2: duplicate key 'robot' at line 5 (first at line 1)",
        GOOD + "robot: planar2\n",
        "duplicate key 'robot'",
        "line 5",
        "first at line 1",
    ),
    task_error(
        "duplicate-accel",
        "`time_model: {accel: 80, accel: 1000}`",
        "exit 2: duplicate key 'accel'",
        GOOD + "time_model: {accel: 80, accel: 1000}\n",
        "duplicate key 'accel'",
        "line 5",
    ),
    task_error(
        "duplicate-pose-key",
        "a pose with `xyz` twice",
        "exit 2: duplicate key 'xyz'",
        "robot: s800\nposes:\n  - {xyz: [1040, 0, 634], xyz: [0, 0, 0]}\n  - {xyz: [1616, 0, 789]}\n",
        "duplicate key 'xyz'",
        "line 3",
    ),
    task_error(
        "duplicate-bound",
        "`base.bounds` with `x` twice",
        "exit 2: duplicate key 'x'",
        GOOD + "base:\n  bounds:\n    x: [-1, 1]\n    x: [-1000, 1000]\n",
        "duplicate key 'x'",
        "line 8",
        "first at line 7",
    ),
    # -- keys and values of a task ----------------------------------------------------------------
    task_error(
        "mixed-type-keys",
        "unknown keys of mixed types (`{1: a, speed: 2, robot: s800, ...}`)",
        "exit 2: unknown task key(s) ['1', 'speed'] and the valid keys (no TypeError in sorted)",
        "{1: a, speed: 2, robot: s800, poses: [{xyz: [1040, 0, 634]}, {xyz: [1616, 0, 789]}]}\n",
        "unknown task key(s) ['1', 'speed']",
        "valid keys",
    ),
    Case(
        "mixed-type-keys-api",
        "the same mapping given to `task_from_dict`",
        "TaskError naming '1' and 'speed'",
        check_mixed_keys_api,
    ),
    task_error(
        "robot-not-a-name",
        "`robot: [s800]`",
        "exit 2: robot must be a robot name or a path to a .urdf file",
        "robot: [s800]\n" + POSES,
        "robot must be a robot name",
    ),
    task_error(
        "tip-not-a-name",
        "`tip: 5` in a task file",
        "exit 2: tip must be a frame name",
        GOOD + "tip: 5\n",
        "tip must be a frame name",
    ),
    task_error(
        "nan-coordinate",
        "a pose with `.nan`",
        "exit 2: give finite numbers",
        "robot: s800\nposes: [{xyz: [.nan, 0, 0]}, {xyz: [1616, 0, 789]}]\n",
        "poses[0].xyz",
        "finite",
    ),
    task_error(
        "zero-accel",
        "`time_model: {accel: 0}`",
        "exit 2: accelerations must be finite and > 0",
        GOOD + "time_model: {accel: 0}\n",
        "> 0",
    ),
    *[identical_poses_case(m) for m in ("paper", "minimax", "global")],
    # -- command-line options ----------------------------------------------------------------------
    Case(
        "base-1e308",
        "`evaluate --base 1e308,0`",
        "exit 2: x = 1e+308 mm puts the base out of reach; within +-1e+07 (it was echoed as `inf`)",
        check_base_1e308,
    ),
    cli_error(
        "base-huge-angle",
        "`--base 0,0,0,1e308,0,0`",
        "exit 2: w = 1e+308 deg, within +-1e+07",
        ["evaluate", S800, "--base", "0,0,0,1e308,0,0"],
        "w = 1e+308 deg",
        "+-1e+07",
    ),
    cli_error(
        "base-nan",
        "`--base nan,0`",
        "exit 2: contains a non-finite number",
        ["evaluate", S800, "--base", "nan,0"],
        "non-finite",
    ),
    cli_error(
        "base-3-values",
        "`--base 1,2,3` for a 6-D robot",
        "exit 2: takes 6 values or 2",
        ["evaluate", S800, "--base", "1,2,3"],
        "6 values",
    ),
    cli_error(
        "base-outside-bounds",
        "`optimize --base 1200,0,0,0,0,0` (bounds x in [-1000, 1000])",
        "exit 2: the initial base from --base has x = 1200 mm, outside base.bounds.x [-1000, 1000] mm; give a "
        "--base inside",
        ["optimize", S800, "--base", "1200,0,0,0,0,0"],
        "--base",
        "x = 1200 mm",
        "base.bounds.x [-1000, 1000] mm",
    ),
    task_error(
        "initial-outside-bounds",
        "`base.initial` with z = -5 mm, bounds z in [0, 1000]",
        "exit 2: the initial base from base.initial has z = -5 mm, outside base.bounds.z [0, 1000] mm",
        GOOD + "base:\n  initial: {xyz: [0, 0, -5]}\n  bounds: {z: [0, 1000]}\n",
        "base.initial",
        "z = -5 mm",
        "base.bounds.z [0, 1000] mm",
        "move base.initial",
        command="optimize",
    ),
    cli_error(
        "planar-base-z",
        "`optimize --base 10,10,5,0,0,0` for the planar arm (z was silently kept)",
        "exit 2: a planar robot's base must have z = 0 and W = P = 0",
        ["optimize", PLANAR, "--base", "10,10,5,0,0,0"],
        "--base '10,10,5,0,0,0'",
        "z = 0",
    ),
    Case(
        "map-n-cap",
        "`map --n 100000`",
        "exit 2: --n 100000 is outside 2..1001 (cli.MAX_MAP_N = maps.MAX_N)",
        check_map_cap_matches_maps,
    ),
    cli_error("map-n-1", "`map --n 1`", "exit 2: outside 2..1001", ["map", PLANAR, "--n", "1"], "2..1001"),
    Case(
        "map-plain-name",
        "`map --out plainname`",
        "writes plainname.png and says `wrote plainname.png`",
        check_map_plain_name,
    ),
    Case(
        "map-dev-full",
        "`map --out /dev/full`",
        "exit 2: cannot write /dev/full: No space left on device",
        check_map_dev_full,
    ),
    cli_error(
        "map-no-folder",
        "`map --out no/such/dir/m.png`",
        "exit 2 before the map is computed: the folder does not exist",
        ["map", PLANAR, "--n", "3", "--out", "no/such/dir/m.png"],
        "does not exist",
    ),
    cli_error(
        "map-bad-format",
        "`map --out m.gz`",
        "exit 2 before the map is computed: unknown image format 'gz'",
        ["map", PLANAR, "--n", "3", "--out", "m.gz"],
        "unknown image format 'gz'",
        "use a .png",
    ),
    cli_error(
        "unknown-option",
        "an unknown option (`evaluate --frobnicate`)",
        "exit 2: argparse's one line",
        ["evaluate", S800, "--frobnicate"],
        "unrecognized arguments",
    ),
    # -- bugs ----------------------------------------------------------------------------------------
    Case(
        "bug-one-line",
        "an unexpected exception inside a command (a bug)",
        "exit 1: internal error (ZeroDivisionError: ...); this is a bug, ... `--debug` or ROBOT_PLACEMENT_DEBUG=1",
        check_bug_line,
    ),
    Case(
        "bug-debug-flag",
        "the same with `robot-placement --debug`",
        "the exception propagates (traceback)",
        check_debug_flag,
    ),
    Case(
        "bug-debug-env",
        "the same with `ROBOT_PLACEMENT_DEBUG=1`",
        "the exception propagates (traceback)",
        check_debug_env,
    ),
    Case(
        "bug-console",
        "a bug through the console script, without and with `--debug`",
        "exit 1 and one line; with --debug exit 1 and the traceback",
        check_console_bug,
    ),
    # -- URDF files ------------------------------------------------------------------------------------
    robot_error(
        "urdf-two-parents",
        "a URDF link that is the child of two joints",
        "RobotNotFoundError: link 'l2' is the child of two joints, 'j2' and 'j3'",
        RobotNotFoundError,
        r"link 'l2' is the child of two joints, 'j2' and 'j3'",
        urdf=urdf_text(
            {"j3": {"type": "revolute", "parent": "base_link", "child": "l2", "xyz": "0 0 0", "axis": "0 0 1"}}
        ),
    ),
    robot_error(
        "urdf-zero-axis",
        'a joint with `<axis xyz="0 0 0"/>`',
        "RobotNotFoundError: joint 'j2' has a zero-length axis (was: pose 1 out of reach)",
        RobotNotFoundError,
        r"joint 'j2' has a zero-length axis",
        urdf=urdf_text({"j2": {"axis": "0 0 0"}}),
    ),
    Case(
        "urdf-zero-axis-cli",
        "a task on that URDF through the command line",
        "exit 2: zero-length axis, not `out of reach`",
        check_zero_axis_cli,
    ),
    robot_error(
        "urdf-axis-words",
        'a joint with `<axis xyz="a b c"/>`',
        "RobotNotFoundError: give three numbers",
        RobotNotFoundError,
        "three numbers",
        urdf=urdf_text({"j2": {"axis": "a b c"}}),
    ),
    robot_error(
        "urdf-duplicate-joint",
        "two URDF joints with the same name",
        "RobotNotFoundError: two joints are named",
        RobotNotFoundError,
        "two joints are named 'j1'",
        urdf=urdf_text({"j2": {"name": "j1"}}),
    ),
    robot_error(
        "urdf-prismatic",
        "a prismatic joint on the arm's chain",
        "RobotNotFoundError: joint 'j2' is prismatic; only revolute joints",
        RobotNotFoundError,
        r"joint 'j2' is prismatic",
        urdf=urdf_text({"j2": {"type": "prismatic", "axis": "1 0 0", "limit": "0 0.1"}}),
    ),
    robot_error(
        "urdf-continuous",
        "a `continuous` joint (no limits) on the arm's chain",
        "RobotNotFoundError: write it as type revolute with limits",
        RobotNotFoundError,
        r"joint 'j2' on the chain to 'tip' is a continuous joint .*type=\"revolute\"",
        urdf=urdf_text({"j2": {"type": "continuous"}}),
    ),
    robot_error(
        "urdf-mimic",
        "a `<mimic>` joint on the arm's chain",
        "RobotNotFoundError: joint 'j2' mimics joint 'j1'; coupled joints are not supported",
        RobotNotFoundError,
        r"joint 'j2' mimics joint 'j1'",
        urdf=urdf_text({"j2": {"more": '<mimic joint="j1" multiplier="1" offset="0"/>'}}),
    ),
    robot_error(
        "urdf-limits-swapped",
        "a URDF joint with lower > upper",
        "RobotNotFoundError: swap them in the URDF",
        RobotNotFoundError,
        r"joint 'j1' has lower limit 1 above",
        urdf=urdf_text({"j1": {"limit": "1 -1"}}),
    ),
    Case(
        "urdf-limits-1e5",
        "joint limits of +-1e5 rad (31,831 turns)",
        "`wrap_candidates` capped at 2 turns either side: 5 per joint, in microseconds",
        check_wide_limits,
    ),
    Case(
        "urdf-limits-1e5-evaluate",
        "a task on that arm",
        "the time of the closed-form 2R solution (moves taken the short way), within 10 s",
        check_wide_limits_evaluate,
    ),
    Case(
        "wrap-within-720",
        "the S-800 (J4, J6 at +-360 deg)",
        "`wrap_candidates` = every in-limit 2-pi shift (the cap never applies within +-720 deg)",
        check_wrap_uncapped_within_720,
    ),
    # -- robot data files ----------------------------------------------------------------------------------
    robot_error(
        "data-tip-5",
        "`tip: 5` in a robot data file",
        "RobotNotFoundError: tip must be a string",
        RobotNotFoundError,
        "tip must be a string",
        data=PLANAR_DATA + "tip: 5\n",
    ),
    Case("data-tip-5-cli", "the same through the command line", "exit 2: tip must be a string", check_tip_5_cli),
    robot_error(
        "data-duplicate-key",
        "`accel_deg_s2` twice in a robot data file",
        "RobotNotFoundError: duplicate key 'accel_deg_s2' (first at line 2)",
        RobotNotFoundError,
        r"duplicate key 'accel_deg_s2' \(first at line 2\)",
        data=PLANAR_DATA + "accel_deg_s2: [1, 1]\n",
    ),
    robot_error(
        "data-not-utf8",
        "a robot data file that is not UTF-8",
        "RobotNotFoundError: not UTF-8",
        RobotNotFoundError,
        "robot data file .* is not UTF-8",
        data=b"\xff\xfe",
    ),
    robot_error(
        "data-alias-bomb",
        "an alias bomb in a robot data file",
        "RobotNotFoundError: refused, 100000 values",
        RobotNotFoundError,
        "more than 100000 values",
        data=BOMB,
    ),
    robot_error(
        "data-int-key",
        "a key `1:` in a robot data file",
        "RobotNotFoundError: unknown key(s) ['1']",
        RobotNotFoundError,
        r"unknown key\(s\) \['1'\]",
        data=PLANAR_DATA + "1: x\n",
    ),
    robot_error(
        "data-accel-zero",
        "`accel_deg_s2: [0, 100]`",
        "RobotNotFoundError: must be > 0, joint 1",
        RobotNotFoundError,
        r"accel_deg_s2 must be > 0 .*joint 1",
        data="accel_deg_s2: [0, 100]\n",
    ),
    robot_error(
        "data-accel-huge-int",
        "`accel_deg_s2` with an integer of 400 digits",
        "RobotNotFoundError: a list of finite numbers",
        RobotNotFoundError,
        "finite numbers",
        data=f"accel_deg_s2: [{10**400}, 100]\n",
    ),
    robot_error(
        "data-limits-swapped",
        "`controller.lower_deg` above `upper_deg`",
        "RobotNotFoundError: swap them",
        RobotNotFoundError,
        "joint 2 has controller.lower_deg 90 above upper_deg -90",
        data="controller: {lower_deg: [-180, 90], upper_deg: [180, -90]}\n",
    ),
    robot_error(
        "data-matrix-huge",
        "a `controller.matrix` entry of 400 digits",
        "RobotNotFoundError: controller.matrix must be a 2x2 list of lists of finite numbers",
        RobotNotFoundError,
        "controller.matrix must be a 2x2",
        data=f"controller: {{matrix: [[{10**400}, 0], [0, 1]], lower_deg: [-1, -1], upper_deg: [1, 1]}}\n",
    ),
    branch_error(
        "branch-one-joint",
        "a shoulder test with `joints: [1]`",
        "RobotNotFoundError: a shoulder test takes joints: [a, b]",
        "{name: s, type: shoulder, joints: [1], point: 2, pos: a, neg: b}",
        r"takes joints: \[a, b\]",
    ),
    branch_error(
        "branch-same-joints",
        "an elbow test with `joints: [1, 1]`",
        "RobotNotFoundError: two different joints",
        "{name: e, type: elbow, joints: [1, 1], point: 2, pos: a, neg: b}",
        "two different joints",
    ),
    branch_error(
        "branch-joint-outside",
        "`joint: 9` on a 2-joint arm",
        "RobotNotFoundError: outside 1..2",
        "{name: w, type: joint_sign, joint: 9, pos: a, neg: b}",
        r"outside 1\.\.2",
    ),
    branch_error(
        "branch-point-0",
        "`point: 0`",
        "RobotNotFoundError: point must be a joint number",
        "{name: e, type: elbow, joints: [1, 2], point: 0, pos: a, neg: b}",
        "point must be a joint number",
    ),
    branch_error(
        "branch-joint-float",
        "`joint: 2.5`",
        "RobotNotFoundError: joint must be a joint number",
        "{name: w, type: joint_sign, joint: 2.5, pos: a, neg: b}",
        "joint must be a joint number",
    ),
    branch_error(
        "branch-same-labels",
        "`pos: up, neg: up`",
        "RobotNotFoundError: pos and neg must differ",
        "{name: w, type: joint_sign, joint: 2, pos: up, neg: up}",
        "pos and neg must differ",
    ),
    branch_error(
        "branch-missing-key",
        "a test without `neg`",
        "RobotNotFoundError: a joint_sign test has no neg",
        "{name: w, type: joint_sign, joint: 2, pos: up}",
        "has no neg",
    ),
    # -- scale invariance of minimax -------------------------------------------------------------------------
    *[scale_case(k) for k in (1e-2, 12.5, 1e4, 1e-300)],
]


@pytest.mark.parametrize("case", CASES, ids=[c.id for c in CASES])
def test_catalogue(case, tmp_path, capsys, monkeypatch):
    case.check(Ctx(tmp_path, capsys, monkeypatch))


def test_ids_are_unique_and_many():
    ids = [c.id for c in CASES]
    assert len(set(ids)) == len(ids) >= 60


def test_doc_table_is_current():
    spec = importlib.util.spec_from_file_location("what_happens_when", ROOT / "scripts" / "what_happens_when.py")
    module = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(module)
    doc = (ROOT / "docs" / "task-format.md").read_text()
    start, end = module.START, module.END
    assert start in doc and end in doc, "docs/task-format.md lacks the generated table's markers"
    current = doc.split(start, 1)[1].split(end, 1)[0].strip("\n")
    assert current == module.table(CASES).strip("\n"), "run: python scripts/what_happens_when.py --write"
