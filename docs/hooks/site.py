"""MkDocs hook: the pages that are generated when the site is built, so that they cannot drift.

* ``generated/cli.md``: the command-line reference, from ``robot_placement.cli.build_parser()``
  (every subcommand, its arguments, defaults, choices and help).
* ``generated/reproduction.md``: the paper's figures beside ours, from the output of
  ``robot-placement reproduce --json`` run at build time.
* ``notebooks/<name>.ipynb``: every notebook in ``notebooks/`` (rendered by mkdocs-jupyter
  from its stored outputs; they are executed by tests/test_notebooks.py, not here).
* ``api/<module>.md`` for every module of ``extra.api_modules`` that exists and has no page
  of its own in docs/api/ (e.g. ``study``).
* The nav: the notebooks under "Examples", the API pages under "API", and every page of docs/
  that mkdocs.yml does not list under "Guides", so that a page another engineer adds is
  reachable without editing mkdocs.yml.

Generated Markdown goes to docs/generated/ (ignored by git), rewritten only when it changes
(``mkdocs serve`` would otherwise rebuild forever).
"""

from __future__ import annotations

import argparse
import json
import os
import subprocess
import sys
import tempfile
from pathlib import Path

from mkdocs.plugins import event_priority, get_plugin_logger
from mkdocs.structure.files import File

log = get_plugin_logger("robot_placement_docs")

GENERATED = "generated"  # folder of docs/ that holds the generated pages (in .gitignore)
EXAMPLES = "notebooks"  # URL folder of the notebooks: notebooks/<name>/, as in the repository
PACKAGE = "robot_placement"
NOT_PAGES = ("README.md",)  # docs/README.md describes the site's sources; it is no page


def _root(config) -> Path:
    return Path(config.config_file_path).resolve().parent


def _docs(config) -> Path:
    return Path(config.docs_dir).resolve()


def notebooks(root: Path) -> list[Path]:
    """The notebooks the site shows: notebooks/*.ipynb, sorted by name (01_..., 02_..., quickstart)."""
    return sorted((root / "notebooks").glob("*.ipynb"))


def module_exists(root: Path, name: str) -> bool:
    """Whether ``robot_placement.<name>`` is a module or package of the source tree."""
    base = root / PACKAGE / Path(*name.split("."))  # a dotted name is a submodule of a subpackage
    return base.with_suffix(".py").is_file() or (base / "__init__.py").is_file()


def api_modules(config) -> list[str]:
    """The API modules of ``extra.api_modules`` that exist in the source tree."""
    root = _root(config)
    return [m for m in config.extra.get("api_modules", []) if module_exists(root, m)]


# --------------------------------------------------------------------------- the nav


def _nav_paths(nav) -> set[str]:
    paths = set()
    for item in nav or []:
        value = next(iter(item.values())) if isinstance(item, dict) else item
        if isinstance(value, list):
            paths |= _nav_paths(value)
        elif isinstance(value, str):
            paths.add(value)
    return paths


def _section(nav: list, title: str) -> list:
    for item in nav:
        if isinstance(item, dict) and title in item and isinstance(item[title], list):
            return item[title]
    section: list = []
    nav.append({title: section})
    return section


def _title(path: Path) -> str | None:
    for line in path.read_text(encoding="utf-8").splitlines():
        if line.startswith("# "):
            return line[2:].strip()
    return None


def on_config(config):
    root, docs = _root(config), _docs(config)
    nav = config.nav
    if nav is None:
        return config
    listed = _nav_paths(nav)

    examples = _section(nav, "Examples")
    for nb in notebooks(root):
        uri = f"{EXAMPLES}/{nb.name}"
        if uri not in listed:
            examples.append(uri)

    api = _section(nav, "API")
    for mod in api_modules(config):
        uri = f"api/{mod}.md"
        if uri not in listed:
            api.append({f"{PACKAGE}.{mod}": uri})
            listed.add(uri)

    guides = _section(nav, "Guides")
    for page in sorted(docs.rglob("*.md")):
        rel = page.relative_to(docs).as_posix()
        if rel in listed or rel in NOT_PAGES or rel.split("/")[0] in (GENERATED, "hooks"):
            continue
        if rel.startswith("api/"):  # an API page written by hand for a module not in extra.api_modules
            api.append({f"{PACKAGE}.{page.stem}": rel})
            continue
        title = _title(page)
        guides.append({title: rel} if title else rel)
    config.nav = nav
    return config


# --------------------------------------------------------------------------- generated pages


def _write_if_changed(path: Path, text: str) -> None:
    path.parent.mkdir(parents=True, exist_ok=True)
    if path.is_file() and path.read_text(encoding="utf-8") == text:
        return
    fd, tmp = tempfile.mkstemp(dir=path.parent, prefix=f".{path.name}.", suffix=".tmp")
    with os.fdopen(fd, "w", encoding="utf-8") as f:
        f.write(text)
    os.replace(tmp, path)  # atomic: two builds at once never read half a file


def _cell(text) -> str:
    """Text for a Markdown table cell: one line, ``|`` escaped."""
    return " ".join(str(text).split()).replace("|", "\\|")


def _code(text) -> str:
    return f"`{text}`" if "`" not in str(text) else f"``{text}``"


def _subparsers(parser: argparse.ArgumentParser):
    for action in parser._actions:
        if isinstance(action, argparse._SubParsersAction):
            helps = {a.dest: a.help for a in action._choices_actions}
            for name, sub in action.choices.items():
                yield name, sub, helps.get(name)


def _help(parser: argparse.ArgumentParser, action: argparse.Action) -> str:
    if not action.help or action.help == argparse.SUPPRESS:
        return ""
    return parser._get_formatter()._expand_help(action)


def _default(action: argparse.Action) -> str:
    if isinstance(action, argparse._HelpAction | argparse._VersionAction):
        return ""
    if isinstance(action, argparse._StoreTrueAction | argparse._StoreFalseAction):
        return "off" if action.default is False else "on"
    if action.required or action.default is None or action.default == argparse.SUPPRESS:
        return "required" if action.required and not action.option_strings else ""
    return _code(action.default)


def _arguments_table(parser: argparse.ArgumentParser) -> list[str]:
    rows = ["| argument | default | choices | help |", "|---|---|---|---|"]
    for action in parser._actions:
        if isinstance(action, argparse._SubParsersAction):
            continue
        invocation = parser._get_formatter()._format_action_invocation(action)  # `--ik {damped}`, `-h, --help`
        name = ", ".join(_code(part) for part in invocation.split(", ")) if action.option_strings else _code(invocation)
        choices = ", ".join(_code(c) for c in action.choices) if action.choices else ""
        rows.append(f"| {name} | {_default(action)} | {choices} | {_cell(_help(parser, action))} |")
    return rows


def cli_reference() -> str:
    """The command-line reference in Markdown, from ``robot_placement.cli.build_parser()``."""
    from robot_placement.cli import build_parser

    parser = build_parser()
    prog = parser.prog
    subs = list(_subparsers(parser))
    out = [
        "# Command line",
        "",
        "<!-- generated by docs/hooks/site.py from robot_placement.cli.build_parser(); do not edit -->",
        "",
        f"`{prog}` takes its input in mm and degrees and prints mm, degrees and seconds "
        "(see [Conventions](../conventions.md)); task files are described in "
        "[Task and data files](../task-format.md). Bad input prints one line on stderr and exits "
        "with status 2; a bug exits with status 1 (`--debug` shows its traceback).",
        "",
        "This page is generated from the argument parser when the site is built, so it lists "
        "exactly what the installed command accepts.",
        "",
        "| command | what it does |",
        "|---|---|",
    ]
    out += [f"| [`{name}`](#{name}) | {_cell(h or '')} |" for name, _, h in subs]
    out += ["", "## Global options", "", "```text", parser.format_usage().strip(), "```", ""]
    if parser.description:
        out += [_cell(parser.description), ""]
    out += _arguments_table(parser)
    for name, sub, h in subs:
        out += ["", f"## {name} {{#{name}}}", ""]
        if h:
            out += [_cell(h[0].upper() + h[1:]) + ".", ""]
        out += ["```text", sub.format_usage().strip(), "```", ""]
        if sub.description:
            out += [_cell(sub.description), ""]
        out += _arguments_table(sub)
    return "\n".join(out) + "\n"


def reproduce_json(root: Path) -> dict:
    """The output of ``robot-placement reproduce --json``, run now (about 3 s)."""
    script = Path(sys.executable).with_name("robot-placement")
    cmd = [str(script)] if script.is_file() else [sys.executable, "-m", "robot_placement.cli"]
    proc = subprocess.run([*cmd, "reproduce", "--json"], cwd=root, capture_output=True, text=True, check=False)
    if proc.returncode != 0:
        raise RuntimeError(f"robot-placement reproduce --json failed ({proc.returncode}): {proc.stderr.strip()}")
    return json.loads(proc.stdout)


def _vec(values) -> str:
    return "(" + ", ".join(repr(float(v)) for v in values) + ")"


METHODS = ("paper", "minimax", "global")


def reproduction_page(data: dict) -> str:
    """The reproduction tables in Markdown; every number as ``reproduce --json`` prints it."""
    out = [
        "# Reproduction of the paper",
        "",
        "<!-- generated by docs/hooks/site.py from `robot-placement reproduce --json`; do not edit -->",
        "",
        "The paper's worked examples (its 2-link planar arm and the FANUC S-800, see "
        "[Theory](../theory.md)) beside our figures, with the paper's time model (eq. 1-2). "
        "This page is produced by running `robot-placement reproduce --json` when the site is "
        "built (`make demo` prints the same as text), and `tests/test_docs.py` checks that its "
        "numbers equal that command's output.",
        "",
        "## Evaluations",
        "",
        "The joint motion `dq` [deg] (controller angles) and the move time [s] at the paper's base poses.",
        "",
        '<div class="reproduction-evaluations" markdown>',
        "",
        "| case | paper dq [deg] | paper time [s] | our dq [deg] | our time [s] | time error [%] | branch |",
        "|---|---|---|---|---|---|---|",
    ]
    for r in data["evaluations"]:
        p, o = r["paper"], r["ours"]
        out.append(
            f"| {_cell(r['case'])} | {_vec(p['dq'])} | {float(p['time'])!r} | {_vec(o['dq'])} | "
            f"{float(o['time'])!r} | {float(r['time_error_pct'])!r} | {_code(o['branch'])} |"
        )
    out += [
        "",
        "</div>",
        "",
        "## Optimizations",
        "",
        "The paper's optimized base (*reported*) and ours from the same initial base with each "
        "method: `paper` (the paper's steepest descent, eq. 7), `minimax` (the epigraph form, "
        "SLSQP) and `global` (Sobol seeds on every branch, then minimax; seed 0). The gain is "
        "relative to the time at the initial base; *evaluations* counts task evaluations. "
        "Wall times depend on the machine and are left out (see `make demo`).",
        "",
        '<div class="reproduction-optimizations" markdown>',
        "",
        "| case | method | time [s] | gain [%] | base [mm] | evaluations |",
        "|---|---|---|---|---|---|",
    ]
    for r in data["optimizations"]:
        rep = r["reported"]
        out.append(f"| {_cell(r['case'])} | reported | {float(rep['time'])!r} |  | {_vec(rep['base_mm'])} |  |")
        for m in METHODS:
            if m not in r:
                continue
            v = r[m]
            out.append(
                f"|  | {m} | {float(v['time'])!r} | {float(v['improvement_pct'])!r} | "
                f"{_vec(v['base_mm'])} | {int(v['evaluations'])} |"
            )
    out += ["", "</div>", ""]
    return "\n".join(out)


def on_pre_build(config):
    root, docs = _root(config), _docs(config)
    _write_if_changed(docs / GENERATED / "cli.md", cli_reference())
    _write_if_changed(docs / GENERATED / "reproduction.md", reproduction_page(reproduce_json(root)))


API_PAGE = """# `{package}.{module}`

<!-- generated by docs/hooks/site.py: docs/api/{module}.md does not exist -->

::: {package}.{module}
"""


@event_priority(100)  # before mkdocs-jupyter's on_files, which turns .ipynb files into pages
def on_files(files, config):
    root, docs = _root(config), _docs(config)
    for nb in notebooks(root):
        uri = f"{EXAMPLES}/{nb.name}"
        if files.get_file_from_path(uri) is None:
            # a file of the repository's notebooks/ folder, read in place (not copied into docs/)
            files.append(
                File(uri, src_dir=str(root), dest_dir=config.site_dir, use_directory_urls=config.use_directory_urls)
            )
    for mod in api_modules(config):
        uri = f"api/{mod}.md"
        if not (docs / uri).is_file() and files.get_file_from_path(uri) is None:
            files.append(File.generated(config, uri, content=API_PAGE.format(package=PACKAGE, module=mod)))
    return files
