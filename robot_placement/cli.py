"""Command line: ``robot-placement evaluate|optimize|map|reproduce|show|report|import-cobra``.

Input and output are in mm and degrees. Bad input prints one line on stderr
naming the problem and the fix, and exits with status 2. Anything else (a bug)
prints one line saying so and exits with status 1; ``robot-placement --debug``
or ``ROBOT_PLACEMENT_DEBUG=1`` shows its traceback instead.
"""

from __future__ import annotations

import argparse
import io
import json
import os
import sys
import traceback
import warnings

import numpy as np

from .exceptions import RobotPlacementError, TaskError, one_line
from .files import write_durable
from .poses import dof_unit, pose_from_mm_deg

# the optimizers (optimize.METHODS, a test keeps them equal), named here without importing scipy at start-up
METHODS = ("paper", "minimax", "global", "auto")
METHOD_HELP = (
    "auto (default): the best base found in about a second, global (with fewer seeds) when every free DOF "
    "has base.bounds, else minimax from the initial base on every IK branch; minimax: local from the initial "
    "base on its branch (a note names a faster branch); global: Sobol seeds over base.bounds, then minimax from "
    "the best of every branch; paper: the paper's steepest descent (eq. 7)"
)

EXIT_BAD_INPUT = 2
EXIT_BUG = 1
MAX_MAP_N = 1001  # map --n: grid points per axis (1e6 cells); the same cap as maps.MAX_N


class _Parser(argparse.ArgumentParser):
    def error(self, message):  # one line, no usage dump
        self.exit(EXIT_BAD_INPUT, f"robot-placement: error: {message}; see robot-placement --help\n")


def parse_base(text: str, planar: bool = False) -> np.ndarray:
    """``X,Y,Z,W,P,R`` or ``X,Y`` (mm, deg) -> six numbers [mm, deg].

    ``X,Y`` is short for ``X,Y,0,0,0,0``; for the planar arm ``X,Y,R`` is also accepted.
    """
    try:
        values = [float(v) for v in text.split(",")]
    except ValueError:
        raise TaskError(f"--base {text!r} is not a comma-separated list of numbers; use X,Y,Z,W,P,R or X,Y") from None
    if not all(np.isfinite(values)):
        raise TaskError(f"--base {text!r} contains a non-finite number; give finite mm and deg values")
    if len(values) == 2:
        values += [0.0] * 4
    elif len(values) == 3 and planar:
        values = values[:2] + [0.0, 0.0, 0.0, values[2]]
    if len(values) != 6:
        raise TaskError(f"--base takes 6 values X,Y,Z,W,P,R (mm, deg) or 2 values X,Y; got {len(values)}")
    from .task import MAX_MAGNITUDE

    for dof, v in zip("xyzwpr", values, strict=True):
        if abs(v) > MAX_MAGNITUDE:
            what = "puts the base out of reach of any pose" if dof in "xyz" else "is about 28,000 turns or more"
            unit = "mm" if dof in "xyz" else "deg"
            raise TaskError(
                f"--base {text!r}: {dof} = {v:g} {unit} {what}; values must be within +-{MAX_MAGNITUDE:g} "
                "(mm, deg), as in a task file"
            )
    return np.array(values)


def _task_and_base(args):
    """The task file and the ``--base`` override of a command (None: the task's initial base)."""
    from .task import load_task

    task = load_task(args.task)
    if args.base is None:
        return task, None
    b = parse_base(args.base, task.planar)
    base = pose_from_mm_deg(b[:3], b[3:])
    if task.planar:
        from .task import check_planar_base

        try:
            check_planar_base(base)
        except TaskError as e:
            raise TaskError(f"--base {args.base!r}: {e}") from None
    return task, base


def _cmd_evaluate(args) -> int:
    from .evaluation import evaluate
    from .views.report import evaluation_to_dict, format_evaluation

    task, base = _task_and_base(args)
    ev = evaluate(task, base, gradient=args.gradient, ik=args.ik)
    if args.json:
        print(json.dumps(evaluation_to_dict(ev)))
    else:
        print(format_evaluation(ev, title=f"task {task.name or args.task}: {task.robot.name}", free=task.free))
    return 0


def _cmd_optimize(args) -> int:
    from .optimize import optimize
    from .views.report import format_optimization, optimization_to_dict

    task, base = _task_and_base(args)
    result = optimize(
        task,
        args.method,
        base=base,
        seed=args.seed,
        min_manipulability=args.min_manipulability,
        **_robust_options(args, task),
    )
    if args.json:
        print(json.dumps(optimization_to_dict(result)))
    else:
        print(format_optimization(result, title=f"task {task.name or args.task}: {task.robot.name}"))
    return 0


def _map_out_path(out: str) -> tuple[str, str]:
    """The file ``map --out`` writes and its format; checked before the map is computed.

    A name without a suffix is a PNG and gets ``.png``, as matplotlib names it, unless it
    names an existing file that is not a regular file (``/dev/stdout``, a pipe).
    """
    import stat

    from matplotlib.backend_bases import FigureCanvasBase

    suffix = os.path.splitext(out)[1]
    fmt = suffix[1:].lower() if suffix else "png"
    try:
        special = not stat.S_ISREG(os.stat(out).st_mode) and not os.path.isdir(out)
    except OSError:
        special = False
    path = out if suffix or special else out + ".png"
    supported = FigureCanvasBase.get_supported_filetypes()
    if fmt not in supported:
        raise TaskError(f"cannot write {out}: unknown image format {fmt!r}; use a .png, .pdf or .svg file name")
    folder = os.path.dirname(path) or "."
    if not os.path.isdir(folder):
        raise TaskError(f"cannot write {path}: the folder {folder} does not exist; give a writable --out path")
    return path, fmt


def _cmd_map(args) -> int:
    import matplotlib

    matplotlib.use("Agg")  # files only: no display is needed
    from .maps import branch_label, time_map
    from .optimize import optimize
    from .views.plots import plot_time_map

    if isinstance(args.n, bool) or not 2 <= args.n <= MAX_MAP_N:
        raise TaskError(f"--n {args.n} is outside 2..{MAX_MAP_N} grid points per axis; give a smaller --n")
    out, fmt = _map_out_path(args.out)
    task, base = _task_and_base(args)
    axes = tuple(a.strip() for a in args.axes.split(","))
    result = None
    if args.optimize:
        result = optimize(task, args.optimize, base=base, seed=args.seed)
        base = result.base  # slice the map through the optimum
    if args.workers is not None and args.workers < 1:
        raise TaskError(f"--workers {args.workers} must be >= 1 worker processes; leave it out for this process")
    if len(axes) == 3:  # a 3-D map: .npz beside the image of its slices (robot_placement.maps3d)
        from .maps3d import cli_map_3d

        return cli_map_3d(task, axes, args.n, base, args.ik, args.workers, out, fmt)
    from .maps import map_branch_option
    from .parallel import local_client

    branch = map_branch_option(task, args.branch)
    with local_client(args.workers) as client:  # None: in this process
        tmap = time_map(task, axes, n=args.n, base=base, branch=branch, ik=args.ik, client=client)
    fig = plot_time_map(tmap, result)
    image = io.BytesIO()
    fig.savefig(image, format=fmt, dpi=110, bbox_inches="tight")
    try:  # written here, so that a full disk (or /dev/full) is an error, not a silent success
        write_durable(out, image.getvalue())
    except OSError as e:
        raise TaskError(f"cannot write {out}: {e.strerror or e}; give a writable --out path") from None
    t, u, v = tmap.best
    print(
        f"wrote {out}: {args.n}x{args.n} grid over {axes[0]}-{axes[1]}, branch {branch_label(tmap.branch)}, "
        f"{100 * tmap.reachable.mean():.0f} % reachable, "
        + (f"{100 * tmap.collides.mean():.0f} % collide, " if tmap.collides is not None and tmap.collides.any() else "")
        + f"best grid point {t:.4f} s at "
        f"{axes[0]} = {u / dof_unit(axes[0]):.1f}, {axes[1]} = {v / dof_unit(axes[1]):.1f}"
    )
    return 0


REPRODUCE_NOTES = (
    "How to read these tables",
    "  J5's sign: on the S-800 our dq of J5 has the paper's size and the other sign. The paper's configuration",
    "    is on the other wrist branch (J5 -> -J5, J4 and J6 turned by 180 deg); eq. 1 depends on |dq_i| only,",
    "    so the time is the same on both (the % beside 'ours' compares our time with the paper's).",
    "  The paper method's gap: ours (eq. 7) stops, as the paper's does, on a kink of eq. 2 where two joints take",
    "    equally long, but at another point of it: the paper gives no step schedule beyond 'decreased'. Neither",
    "    point is a local minimum; minimax and global go on from there to the times in their rows.",
    "  error %: the last table's measured column is the S-800's time on its controller (the paper's measurement);",
    "    error % is 100 (fanuc - measured) / measured, the fanuc model's prediction against it. Eq. 1-2 leaves",
    "    out the controller's velocity limits and filter.",
)


def _cmd_reproduce(args) -> int:
    # Long on purpose: the reproduction table, one block per figure of the paper beside the paper's numbers.
    from .optimize import optimize
    from .paper import CASES, OPTIMIZATIONS, evaluate_case, measured_predictions, optimization_task
    from .poses import pose_to_mm_deg

    rows = []
    for case in CASES:
        ev = evaluate_case(case)
        dq = np.rad2deg(ev.moves[0].dq)
        rows.append(
            {
                "case": case.label,
                "paper": {"dq": list(case.dq_deg), "time": case.time_s},
                "ours": {"dq": [round(float(v), 3) for v in dq], "time": round(ev.time, 5), "branch": ev.branch},
                "time_error_pct": round(100 * (ev.time - case.time_s) / case.time_s, 3),
            }
        )
    opt_rows = []
    for case in OPTIMIZATIONS:
        task = optimization_task(case)
        row = {"case": case.label, "reported": {"time": case.time_s, "base_mm": list(case.base_mm)}}
        for method in ("paper", "minimax", "global"):
            r = optimize(task, method, seed=args.seed)
            row[method] = {
                "time": round(r.optimal.time, 5),
                "base_mm": [round(float(v), 2) + 0.0 for v in pose_to_mm_deg(r.base)[0]],
                "improvement_pct": round(r.improvement_pct, 2),
                "evaluations": r.evaluations,
                "wall_time_s": round(r.wall_time_s, 3),
            }
        opt_rows.append(row)
    measured = [
        {
            "case": m["case"],
            "measured": m["measured"],
            "paper_model": round(m["paper_model"], 5),
            "model": round(m["model"], 5),
            "model_kind": m["model_kind"],
            "model_error_pct": round(m["model_error_pct"], 3),
        }
        for m in measured_predictions()
    ]
    if args.json:
        print(json.dumps({"evaluations": rows, "optimizations": opt_rows, "measured": measured}))
        return 0
    print("The paper's examples: its figures and ours (paper time model, eq. 1-2)\n")

    def dq_text(dq):
        return "(" + ", ".join(f"{v:7.2f}" for v in dq) + ")"

    for r in rows:
        print(r["case"])
        print(f"  paper  dq = {dq_text(r['paper']['dq'])}  t = {r['paper']['time']:.4f} s")
        print(
            f"  ours   dq = {dq_text(r['ours']['dq'])}  t = {r['ours']['time']:.4f} s"
            f"  ({r['time_error_pct']:+.3f} %, branch {r['ours']['branch']})"
        )
    print("\nOptimized base: the paper's result, ours with its method (eq. 7), minimax and global\n")
    print(f"{'case':<24}{'method':<9}{'time [s]':>9}{'gain %':>8}  {'base [mm]':<26}{'evals':>6}{'wall [s]':>9}")
    for r in opt_rows:
        rep = r["reported"]
        base = ", ".join(f"{v:.1f}" for v in rep["base_mm"])
        print(f"{r['case']:<24}{'reported':<9}{rep['time']:>9.4f}{'':>8}  ({base})")
        for method in ("paper", "minimax", "global"):
            m = r[method]
            base = ", ".join(f"{v:.1f}" for v in m["base_mm"])
            print(
                f"{'':<24}{method:<9}{m['time']:>9.4f}{m['improvement_pct']:>8.1f}  {'(' + base + ')':<26}"
                f"{m['evaluations']:>6}{m['wall_time_s']:>9.3f}"
            )
    print(
        "\nMeasured on the S-800 (the paper) and predicted: eq. 1-2 and the fanuc model of "
        "tasks/s800_fanuc.yaml (assumed velocities, 0.1 s filter)\n"
    )
    print(f"{'case':<32}{'measured':>9}{'eq. 1-2':>9}{'fanuc':>9}{'error %':>9}")
    for m in measured:
        print(
            f"{m['case']:<32}{m['measured']:>9.3f}{m['paper_model']:>9.3f}{m['model']:>9.3f}"
            f"{m['model_error_pct']:>+9.1f}"
        )
    print("\n" + "\n".join(REPRODUCE_NOTES))
    return 0


def _command_line(args) -> str:
    """The command as typed (for a report's footer)."""
    import shlex

    return "robot-placement " + " ".join(shlex.quote(str(a)) for a in getattr(args, "argv", sys.argv[1:]))


def _cmd_show(args) -> int:
    from .optimize import optimize
    from .views.viz import PlacementViewer

    task, base = _task_and_base(args)
    result = optimize(task, args.method, base=base, seed=args.seed)
    print(f"{result.method}: {result.initial.time:.4f} s -> {result.optimal.time:.4f} s" if result.initial else
          f"{result.method}: the initial base reaches no solution -> {result.optimal.time:.4f} s")  # fmt: skip
    if args.html:
        folder = os.path.dirname(args.html) or "."
        if not os.path.isdir(folder):
            raise TaskError(
                f"cannot write {args.html}: the folder {folder} does not exist; give a writable --html path"
            )
    with PlacementViewer(task) as viewer:  # the meshcat server stops on leaving, also on Ctrl-C
        viewer.animate(result)
        if args.html:
            try:
                viewer.export_html(args.html)
            except OSError as e:
                raise TaskError(f"cannot write {args.html}: {e.strerror or e}; give a writable --html path") from None
            print(f"wrote {args.html}")
            if args.open:
                import webbrowser

                webbrowser.open("file://" + os.path.abspath(args.html))
            return 0
        print(f"open {viewer.url} (Ctrl-C to stop)", flush=True)
        if args.open:
            import webbrowser

            webbrowser.open(viewer.url)
        try:
            import time

            while True:
                time.sleep(3600)
        except KeyboardInterrupt:
            print("stopped", file=sys.stderr)
    return 0


def _cmd_report(args) -> int:
    from .optimize import optimize
    from .views.html_report import write_report
    from .views.report import change_text

    if isinstance(args.n, bool) or not 2 <= args.n <= 201:
        raise TaskError(f"--n {args.n} is outside 2..201 grid points per axis of the report's maps")
    task, base = _task_and_base(args)
    result = optimize(task, args.method, base=base, seed=args.seed, **_robust_options(args, task))
    try:
        path = write_report(task, result, args.out, command=_command_line(args), n=args.n)
    except OSError as e:
        raise TaskError(f"cannot write the report into {args.out}: {e.strerror or e}; give a writable --out") from None
    print(f"wrote {path}: {task.name or args.task} ({task.robot.name}), {result.method}: {change_text(result)}")
    return 0


def _cmd_study(args) -> int:
    from .study import run_cli

    return run_cli(args.study, args.out, workers=args.workers, scheduler=args.scheduler)


def _robust_options(args, task) -> dict:
    """optimize()'s ``tolerance`` and ``robust`` from ``--tolerance MM,DEG`` and ``--robust`` (None: the task's)."""
    from .robustness import parse_tolerance_option

    tol = getattr(args, "tolerance", None)
    return {
        "tolerance": None if tol is None else parse_tolerance_option(tol, task.planar),
        "robust": True if getattr(args, "robust", False) else None,
    }


def _robust_arguments(p: argparse.ArgumentParser) -> None:
    """--tolerance and --robust of optimize and report (docs/robustness.md)."""
    p.add_argument(
        "--tolerance",
        help="installation tolerance MM,DEG (e.g. 5,0.5) or x,y,z,w,p,r: the box the robustness is computed over "
        "(default: base.tolerance of the task, else +-5 mm, +-0.5 deg)",
    )
    p.add_argument(
        "--robust",
        action="store_true",
        help="minimize the certified worst-case time over the tolerance box, every base of it usable",
    )


def _cmd_import_cobra(args) -> int:
    from .cobra import cli_import_cobra

    return cli_import_cobra(args)


def _optimizing(p: argparse.ArgumentParser) -> None:
    """The task and the optimizer's options, as optimize, show and report take them (one declaration)."""
    p.add_argument("task", help="task file (YAML, mm and deg)")
    p.add_argument(
        "--method",
        choices=METHODS,
        default="auto",
        help=METHOD_HELP,
    )
    p.add_argument("--seed", type=int, default=0, help="seed of the global method's Sobol sequence")
    p.add_argument("--base", help="initial base X,Y,Z,W,P,R or X,Y (mm, deg); default: the task's")


def build_parser() -> argparse.ArgumentParser:
    # Long on purpose: the command line's whole grammar in one place (it is the documented contract).
    parser = _Parser(
        prog="robot-placement", description="Where to mount a robot so that its moves take the least time."
    )
    parser.add_argument(
        "--debug", action="store_true", help="show the traceback of an error (also ROBOT_PLACEMENT_DEBUG=1)"
    )
    sub = parser.add_subparsers(dest="command", required=True, parser_class=_Parser)
    p = sub.add_parser("evaluate", help="move time, joint motion and gradient at one base pose")
    p.add_argument("task", help="task file (YAML, mm and deg)")
    p.add_argument("--base", help="base pose X,Y,Z,W,P,R or X,Y (mm, deg); default: the task's initial base")
    p.add_argument("--gradient", action="store_true", help="also print d time / d base of the free DOFs (s/mm, s/deg)")
    p.add_argument("--json", action="store_true", help="print one JSON object")
    p.add_argument("--ik", choices=("damped",), help="force the damped IK instead of the robot's closed form")
    p.set_defaults(func=_cmd_evaluate)
    p = sub.add_parser("optimize", help="find the base pose with the least task time")
    _optimizing(p)
    p.add_argument(
        "--min-manipulability",
        type=float,
        help="singularity margin: least manipulability sqrt(det(J J^T)) at every pose (SI units)",
    )
    _robust_arguments(p)
    p.add_argument("--json", action="store_true", help="print one JSON object")
    p.set_defaults(func=_cmd_optimize)
    p = sub.add_parser("map", help="plot the task time over a grid of base positions (PNG)")
    p.add_argument("task", help="task file (YAML, mm and deg); base.bounds give the map's extent")
    p.add_argument("--out", default="time_map.png", help="image file to write (default time_map.png)")
    p.add_argument("--axes", default="x,y", help="two base DOFs, e.g. x,y or y,z, or three (x,y,z: a 3-D map)")
    p.add_argument("--n", type=int, default=41, help=f"grid points per axis, 2..{MAX_MAP_N} (default 41)")
    p.add_argument("--ik", choices=("damped",), help="force the damped IK (to compare with the closed form)")
    p.add_argument("--base", help="pose of the other DOFs X,Y,Z,W,P,R (mm, deg); default: the task's")
    p.add_argument(
        "--branch",
        help="IK branch of the map: auto (the fastest at each point), mixed (each pose on its own) or a branch "
        "name; default the task's branch",
    )
    p.add_argument("--optimize", choices=METHODS, help="also optimize and draw the path (" + METHOD_HELP + ")")
    p.add_argument("--seed", type=int, default=0, help="seed of the global method")
    p.add_argument("--workers", type=int, help="evaluate the grid on a local Dask cluster of N worker processes")
    p.set_defaults(func=_cmd_map)
    p = sub.add_parser("study", help="many tasks x robots x mounts x methods on Dask: DIR/results.csv, index.html")
    p.add_argument("study", help="study file (YAML, see docs/study.md)")
    p.add_argument("--out", required=True, help="output folder; a re-run computes only the items not yet in it")
    p.add_argument("--workers", type=int, help="worker processes of the local Dask cluster (default: the cores)")
    p.add_argument("--scheduler", help="address of a running Dask scheduler (tcp://host:8786) instead")
    p.set_defaults(func=_cmd_study)
    p = sub.add_parser("reproduce", help="the paper's examples and optimizations: its figures beside ours")
    p.add_argument("--seed", type=int, default=0, help="seed of the global method")
    p.add_argument("--json", action="store_true", help="print one JSON object")
    p.set_defaults(func=_cmd_reproduce)
    p = sub.add_parser("show", help="optimize, then the 3D view: a self-contained HTML file or a live meshcat page")
    _optimizing(p)
    p.add_argument("--html", help="write the animated view to this HTML file (plays offline) instead of serving it")
    p.add_argument("--open", action="store_true", help="open the view in a web browser")
    p.set_defaults(func=_cmd_show)
    p = sub.add_parser("report", help="optimize, then write an HTML report (DIR/index.html, self-contained)")
    _optimizing(p)
    p.add_argument("--out", required=True, help="folder to write index.html into (created if missing)")
    p.add_argument("--n", type=int, default=61, help="grid points per axis of the maps, 2..201 (default 61)")
    _robust_arguments(p)
    p.set_defaults(func=_cmd_report)
    p = sub.add_parser("import-cobra", help="convert a CoBRA base-pose task (JSON) into a task file (YAML)")
    p.add_argument("task", help="CoBRA task file (JSON: a BPO24 digest or a Timor task)")
    p.add_argument("--robot", required=True, help="the robot of the task file: ur10, a robot name or a .urdf path")
    p.add_argument("--out", help="task file to write (default: print it)")
    p.add_argument("--tip", help="tip frame the goals prescribe (default: the robot's own, tool0 for the UR10)")
    p.add_argument("--accel", help="joint accelerations A or A1,...,A6 (deg/s^2); default: the robot's")
    p.add_argument(
        "--rotation",
        choices=("task", "free", "fixed", "yaw"),
        default="task",
        help="base rotation DOFs: the CoBRA task's (w, p, r when it is free), all three, none or r only",
    )
    p.add_argument(
        "--order", choices=("listed", "free"), default="listed", help="goal order: as listed, or free where allowed"
    )
    p.add_argument("--meshes", action="append", help="folder with the mesh obstacles' files (repeatable)")
    p.add_argument(
        "--no-obstacles", action="store_true", help="write the obstacles and collision block as comments only"
    )
    p.set_defaults(func=_cmd_import_cobra)
    return parser


def _join_negative_values(argv: list[str]) -> list[str]:
    """Let ``--base -10,5`` and ``--tolerance -1,0`` through (argparse would take -10,5 for an option)."""
    out, i = [], 0
    while i < len(argv):
        if argv[i] in ("--base", "--tolerance") and i + 1 < len(argv) and argv[i + 1].startswith("-"):
            out.append(f"{argv[i]}={argv[i + 1]}")
            i += 2
            continue
        out.append(argv[i])
        i += 1
    return out


def _warning_line(message, category, filename, lineno, file=None, line=None) -> None:
    """A warning the command line lets through (a URDF's meshes not found), as one stderr line."""
    print(f"robot-placement: warning: {one_line(str(message))}", file=sys.stderr)


def _debug_env() -> bool:
    return os.environ.get("ROBOT_PLACEMENT_DEBUG", "").strip().lower() not in ("", "0", "false", "no")


def main(argv: list[str] | None = None) -> int:
    """Run the command line; returns the exit status (0 ok, 2 bad input, 1 a bug, 130 interrupted).

    With ``--debug`` or ``ROBOT_PLACEMENT_DEBUG=1`` an error of the input also prints
    its traceback, and an unexpected error is raised (Python prints its traceback).
    """
    debug = _debug_env()
    try:
        argv = list(sys.argv[1:] if argv is None else argv)
        args = build_parser().parse_args(_join_negative_values(argv))
        args.argv = argv  # as typed, for a report's footer
    except SystemExit as e:  # argparse has printed its one line (or --help)
        return e.code if isinstance(e.code, int) else EXIT_BAD_INPUT
    debug = debug or args.debug
    try:
        with warnings.catch_warnings():
            # inputs are validated; numerical warnings (e.g. from a singular pose) must not
            # break the one-line error contract of the command line
            warnings.simplefilter("ignore")
            # a URDF without its meshes, poses that look like radians or metres: one stderr line, then on
            from .exceptions import MeshNotFoundWarning, UnitSlipWarning

            warnings.simplefilter("once", MeshNotFoundWarning)
            warnings.simplefilter("once", UnitSlipWarning)
            warnings.showwarning = _warning_line
            return args.func(args)
    except RobotPlacementError as e:
        if debug:
            traceback.print_exc()
        print(f"robot-placement: error: {one_line(str(e))}", file=sys.stderr)
        return EXIT_BAD_INPUT
    except BrokenPipeError:  # the reader (e.g. `head`) left early
        sys.stdout = open(os.devnull, "w")  # noqa: SIM115 - keeps the interpreter's final flush quiet
        return 0
    except KeyboardInterrupt:
        print("robot-placement: interrupted", file=sys.stderr)
        return 130
    except Exception as e:  # a bug: one line, and how to see the traceback
        if debug:
            raise
        what = one_line(f"{type(e).__name__}: {e}")
        print(
            f"robot-placement: error: internal error ({what}); this is a bug, please report it with the "
            "traceback that `robot-placement --debug ...` or ROBOT_PLACEMENT_DEBUG=1 shows",
            file=sys.stderr,
        )
        return EXIT_BUG


if __name__ == "__main__":  # pragma: no cover
    sys.exit(main())
