"""The documentation site (mkdocs.yml) builds strictly, and its generated pages say what the code does.

The site is built once per test session into a temporary folder with ``mkdocs build --strict``:
a warning (a dead link or anchor, a page outside the nav, a griffe warning such as a public
name without a docstring) fails the build. The tests then read the built HTML: the API reference
names every public name, the reproduction table holds the numbers of ``robot-placement
reproduce --json``, and the command-line reference lists every subcommand and option of
``robot_placement.cli.build_parser()``.
"""

from __future__ import annotations

import argparse
import ast
import json
import logging
import os
import re
import shutil
import subprocess
import sys
from html.parser import HTMLParser
from pathlib import Path

import pytest
import yaml

from .conftest import ROOT

pytest.importorskip("mkdocs", reason="the docs extra is not installed: pip install -e '.[docs]'")
pytest.importorskip("mkdocstrings_handlers.python")
pytest.importorskip("mkdocs_jupyter")

MKDOCS_YML = ROOT / "mkdocs.yml"
EXTENSION = ROOT / "docs" / "hooks" / "griffe_docstrings.py"


def _env() -> dict:
    env = dict(os.environ)
    env["NO_MKDOCS_2_WARNING"] = "1"  # mkdocs-material's banner about MkDocs 2.0 (not a log warning)
    env.setdefault("MPLBACKEND", "Agg")
    return env


@pytest.fixture(scope="session")
def site(tmp_path_factory) -> Path:
    out = tmp_path_factory.mktemp("site")
    proc = subprocess.run(
        [sys.executable, "-m", "mkdocs", "build", "--strict", "--config-file", str(MKDOCS_YML), "--site-dir", str(out)],
        cwd=ROOT,
        env=_env(),
        capture_output=True,
        text=True,
        timeout=600,
    )
    log = proc.stdout + proc.stderr
    assert proc.returncode == 0, f"mkdocs build --strict failed:\n{log[-6000:]}"
    warnings = [line for line in log.splitlines() if line.startswith(("WARNING", "ERROR"))]
    assert not warnings, "the site built with warnings:\n" + "\n".join(warnings)
    return out


def _config() -> dict:
    class Loader(yaml.SafeLoader):
        pass

    # mkdocs.yml may hold !!python/name tags (e.g. for emoji); this test needs none of them
    Loader.add_multi_constructor("tag:yaml.org,2002:python/", lambda loader, suffix, node: None)
    Loader.add_constructor("!ENV", lambda loader, node: None)  # `execute: !ENV [DOCS_EXECUTE_NOTEBOOKS, false]`
    return yaml.load(MKDOCS_YML.read_text(encoding="utf-8"), Loader=Loader)


def _page(site: Path, url: str) -> str:
    path = site / url / "index.html"
    assert path.is_file(), f"{url} is not in the built site"
    return path.read_text(encoding="utf-8")


class _Tables(HTMLParser):
    """The text of every table cell, table by table, row by row."""

    def __init__(self):
        super().__init__()
        self.tables: list[list[list[str]]] = []
        self._cell: list[str] | None = None

    def handle_starttag(self, tag, attrs):
        if tag == "table":
            self.tables.append([])
        elif tag == "tr" and self.tables:
            self.tables[-1].append([])
        elif tag in ("td", "th"):
            self._cell = []

    def handle_endtag(self, tag):
        if tag in ("td", "th") and self._cell is not None and self.tables and self.tables[-1]:
            self.tables[-1][-1].append(" ".join("".join(self._cell).split()))
            self._cell = None

    def handle_data(self, data):
        if self._cell is not None:
            self._cell.append(data)


def _tables(html: str) -> list[list[list[str]]]:
    parser = _Tables()
    parser.feed(html)
    return parser.tables


class _Text(HTMLParser):
    def __init__(self):
        super().__init__()
        self.parts: list[str] = []

    def handle_data(self, data):
        self.parts.append(data)


def _text(html: str) -> str:
    parser = _Text()
    parser.feed(html)
    return "".join(parser.parts)


def _numbers(cell: str) -> list[float]:
    return [float(v) for v in re.findall(r"-?\d+(?:\.\d+)?(?:e[-+]?\d+)?", cell)]


# --------------------------------------------------------------------------- the build


def test_site_builds_strictly(site):
    for url in ("", "theory", "conventions", "task-format", "generated/cli", "generated/reproduction", "api"):
        assert (site / url / "index.html").is_file(), url
    theory = _page(site, "theory")
    for eq in range(1, 15):  # the paper's equations 1-14, in its numbering
        assert f"({eq})" in theory or f"\\tag{{{eq}}}" in theory, f"eq. {eq} is not on the theory page"
    assert "-\\frac34" in theory or "-\\tfrac34" in theory  # eq. 9's exponent, corrected


def test_every_notebook_is_a_page(site):
    notebooks = sorted((ROOT / "notebooks").glob("*.ipynb"))
    assert notebooks
    nav = _page(site, "")
    for nb in notebooks:
        _page(site, f"notebooks/{nb.stem}")
        assert f"notebooks/{nb.stem}/" in nav, f"{nb.name} is not in the nav"


def test_every_docs_page_is_in_the_site(site):
    for page in sorted((ROOT / "docs").rglob("*.md")):
        rel = page.relative_to(ROOT / "docs")
        if rel.parts[0] in ("hooks", "generated") or rel.as_posix() == "README.md":
            continue
        url = rel.with_suffix("").as_posix()
        url = "" if url == "index" else url.removesuffix("/index")
        _page(site, url)


# --------------------------------------------------------------------------- the API reference


def test_every_public_name_is_in_the_api_reference(site):
    import robot_placement

    html = _page(site, "api")

    def anchor(name):
        obj = getattr(robot_placement, name)
        module = getattr(obj, "__module__", "") or ""
        if name in module.split(".")[1:]:  # `optimize`: the function of the package of that name
            return f"robot_placement.{name}.{obj.__qualname__}"
        return f"robot_placement.{name}"

    missing = [name for name in robot_placement.__all__ if f'id="{anchor(name)}"' not in html]
    assert not missing, f"not in the API reference (api/index.html): {missing}"


def test_every_api_module_has_a_page(site):
    modules = _config()["extra"]["api_modules"]
    assert {"ik", "maps", "optimize", "views.plots", "views.viz", "views.report", "evaluation", "robot"} <= set(modules)
    for mod in modules:
        path = ROOT / "robot_placement" / mod.replace(".", "/")
        exists = path.with_suffix(".py").is_file() or path.is_dir()
        if not exists:
            continue
        html = _page(site, f"api/{mod}")
        assert f'id="robot_placement.{mod}"' in html, f"api/{mod} does not document robot_placement.{mod}"


def _strip_docstring(path: Path, name: str) -> None:
    """Remove the docstring of the top-level function or class ``name`` of a source file."""
    source = path.read_text(encoding="utf-8")
    tree = ast.parse(source)
    node = next(n for n in tree.body if isinstance(n, ast.FunctionDef | ast.ClassDef) and n.name == name)
    doc = node.body[0]
    assert isinstance(doc, ast.Expr) and isinstance(doc.value, ast.Constant), f"{name} has no docstring to remove"
    lines = source.splitlines(keepends=True)
    indent = " " * doc.col_offset
    lines[doc.lineno - 1 : doc.end_lineno] = [f"{indent}pass\n"]
    path.write_text("".join(lines), encoding="utf-8")


@pytest.mark.parametrize(
    ("module", "name", "expected"),
    [
        ("maps.py", "time_map", "robot_placement.time_map"),  # a name of robot_placement.__all__
        ("views/plots.py", "plot_time_map", "robot_placement.views.plots.plot_time_map"),  # a name of an API module
    ],
)
def test_a_missing_docstring_is_a_griffe_warning(tmp_path, caplog, module, name, expected):
    """The griffe extension of mkdocs.yml warns about it (a scratch copy of the package, not the tree)."""
    import griffe

    scratch = tmp_path / "robot_placement"
    shutil.copytree(ROOT / "robot_placement", scratch, ignore=shutil.ignore_patterns("__pycache__"))
    options = _config()["plugins"]
    ext = next(p["mkdocstrings"] for p in options if isinstance(p, dict) and "mkdocstrings" in p)
    ext_options = ext["handlers"]["python"]["options"]["extensions"][0]["docs/hooks/griffe_docstrings.py"]

    def warnings(search_path):
        caplog.clear()
        with caplog.at_level(logging.WARNING):
            extensions = griffe.load_extensions({str(EXTENSION): dict(ext_options)})
            griffe.load(
                "robot_placement", search_paths=[str(search_path)], extensions=extensions, try_relative_path=False
            )
        return [r.getMessage() for r in caplog.records if "no docstring" in r.getMessage()]

    assert warnings(tmp_path) == [], "the untouched copy already has a public name without a docstring"
    _strip_docstring(scratch / module, name)
    found = warnings(tmp_path)
    assert any(expected in w for w in found), found


# --------------------------------------------------------------------------- the reproduction table


def _reproduce_json() -> dict:
    script = Path(sys.executable).with_name("robot-placement")
    cmd = [str(script)] if script.is_file() else [sys.executable, "-m", "robot_placement.cli"]
    proc = subprocess.run([*cmd, "reproduce", "--json"], cwd=ROOT, env=_env(), capture_output=True, text=True)
    assert proc.returncode == 0, proc.stderr
    return json.loads(proc.stdout)


def test_reproduction_table_equals_reproduce_json(site):
    data = _reproduce_json()
    evaluations, optimizations = _tables(_page(site, "generated/reproduction"))[:2]

    rows = evaluations[1:]
    assert len(rows) == len(data["evaluations"])
    for row, r in zip(rows, data["evaluations"], strict=True):
        case, paper_dq, paper_t, our_dq, our_t, err, branch = row
        assert case == r["case"]
        assert _numbers(paper_dq) == r["paper"]["dq"]
        assert float(paper_t) == r["paper"]["time"]
        assert _numbers(our_dq) == r["ours"]["dq"]
        assert float(our_t) == r["ours"]["time"]
        assert float(err) == r["time_error_pct"]
        assert branch == r["ours"]["branch"]

    rows = optimizations[1:]
    expected = []
    for r in data["optimizations"]:
        rep = r["reported"]
        expected.append([r["case"], "reported", rep["time"], None, rep["base_mm"], None])
        for method in ("paper", "minimax", "global"):
            m = r[method]
            expected.append(["", method, m["time"], m["improvement_pct"], m["base_mm"], m["evaluations"]])
    assert len(rows) == len(expected)
    for row, want in zip(rows, expected, strict=True):
        case, method, t, gain, base, evals = row
        assert [case, method] == want[:2]
        assert float(t) == want[2]
        assert (float(gain) if gain else None) == want[3]
        assert _numbers(base) == [float(v) for v in want[4]]
        assert (int(evals) if evals else None) == want[5]


# --------------------------------------------------------------------------- the CLI reference


def _sections(html: str) -> dict[str, str]:
    """Section id -> its HTML, one per h2 of the page."""
    parts = re.split(r'<h2 id="([^"]+)"', html)
    return {parts[i]: parts[i + 1] for i in range(1, len(parts) - 1, 2)}


def test_cli_reference_lists_every_subcommand_and_option(site):
    from robot_placement.cli import build_parser

    parser = build_parser()
    sections = _sections(_page(site, "generated/cli"))
    subparsers = next(a for a in parser._actions if isinstance(a, argparse._SubParsersAction))
    helps = {a.dest: a.help for a in subparsers._choices_actions}
    assert set(subparsers.choices) <= set(sections), f"subcommands without a section: {set(subparsers.choices)}"

    def check(p: argparse.ArgumentParser, section_html: str, where: str):
        text = _text(section_html)
        for action in p._actions:
            if isinstance(action, argparse._SubParsersAction):
                continue
            names = action.option_strings or [action.metavar or action.dest]
            for name in names:
                assert name in text, f"{where}: {name} is not in the CLI reference"
            if action.choices:
                for choice in action.choices:
                    assert str(choice) in text, f"{where}: choice {choice} of {names[0]} is missing"
            if action.option_strings and action.nargs != 0 and action.default not in (None, argparse.SUPPRESS):
                assert str(action.default) in text, f"{where}: the default of {names[0]} is missing"
            if action.help and action.help != argparse.SUPPRESS:
                first_words = " ".join(p._get_formatter()._expand_help(action).split()[:4])
                assert first_words in " ".join(text.split()), f"{where}: the help of {names[0]} is missing"

    check(parser, sections["global-options"], "robot-placement")
    for name, sub in subparsers.choices.items():
        check(sub, sections[name], f"robot-placement {name}")
        if helps.get(name):
            assert " ".join(helps[name].split()[1:4]) in " ".join(_text(sections[name]).split())


def test_formulas_render_offline(site, tmp_path):
    """Issue 21: MathJax is bundled with the site; with the network off a page's formulas still render."""
    from . import browser

    page = site / "theory" / "index.html"
    assert (site / "assets" / "mathjax" / "tex-svg.js").is_file() and "cdn.jsdelivr" not in page.read_text()
    browser.chromium()
    # an unreachable proxy for everything but file:// pages: no network at all
    out = browser.run(page, tmp_path / "profile", "--proxy-server=127.0.0.1:9", "--dump-dom", budget_ms=5000).stdout
    formulas = out.count('class="arithmatex"')
    assert formulas > 10 and out.count("<mjx-container") >= formulas  # every formula typeset (SVG)


def test_notebook_formulas_render_offline(site, tmp_path):
    """Issue 21: a notebook page's $...$ formulas are typeset by the bundled MathJax, the network off."""
    from . import browser

    page = site / "notebooks" / "01_two_link_arm" / "index.html"
    source = json.loads((ROOT / "notebooks" / "01_two_link_arm.ipynb").read_text(encoding="utf-8"))
    markdown = "".join("".join(c["source"]) for c in source["cells"] if c["cell_type"] == "markdown")
    formulas = len(re.findall(r"(?<!\$)\$[^$\n]+\$(?!\$)", markdown))
    assert formulas >= 3  # the reference: the notebook's own inline formulas
    browser.chromium()
    out = browser.run(page, tmp_path / "profile", "--proxy-server=127.0.0.1:9", "--dump-dom", budget_ms=5000).stdout
    assert out.count("<mjx-container") >= formulas, "the notebook's formulas are not typeset"
    assert "$t_i = 2\\sqrt" not in out  # the first formula no longer shows as TeX source
