"""Regenerate the mesh-free vendor URDFs of ``tests/data/vendor/`` from checkouts of the vendors' repositories.

The copies are the vendors' xacro files expanded as a user expands them (``xacro FILE.xacro``
with the top-level file's default arguments), then stripped of what the kinematics does not
read, to keep them small: ``<visual>``, ``<collision>`` and ``<inertial>`` of every link,
``<transmission>``, ``<gazebo>`` and ``<ros2_control>`` elements, and comments. Links, joints,
origins, axes, limits and ``<mimic>`` are kept verbatim (the number strings as xacro writes
them, e.g. UR's ``1.570796327``). Each file starts with a comment naming its source.

Steps (dev-only tools, not dependencies of the package):

1. ``pip install xacro`` (PyPI; version 2.x). It resolves ``$(find PKG)`` through ROS 2's
   ``ament_index_python``; this script replaces that look-up by a scan of the checkouts for
   ``package.xml`` files (the package name is their ``<name>``), so no ROS install is needed.
2. Check out the repositories (any commit; the copies name the one they came from when the
   checkout is a git work tree or the commit is passed with ``--commit REPO=SHA``)::

       git clone https://github.com/ros-industrial/universal_robot      # branch noetic-devel
       git clone https://github.com/ros-industrial/fanuc
       git clone https://github.com/ros-industrial/kuka_experimental
       git clone https://github.com/ros-industrial/motoman

   (meshes are not needed: ``git archive HEAD -- . ':(exclude)*/meshes/*'`` of a bare clone works).
3. ``python scripts/vendor_models.py --checkout universal_robot=PATH --checkout fanuc=PATH
   --checkout kuka_experimental=PATH --checkout motoman=PATH [--out tests/data/vendor]``.

Models whose repository was not given are skipped. The table ``MODELS`` below says which file
of which package each copy comes from and with which xacro arguments.
"""

from __future__ import annotations

import argparse
import re
import subprocess
import sys
import xml.dom.minidom
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]

# repository key -> GitHub repository
REPOS = {
    "universal_robot": "ros-industrial/universal_robot",
    "fanuc": "ros-industrial/fanuc",
    "kuka_experimental": "ros-industrial/kuka_experimental",
    "motoman": "ros-industrial/motoman",
}

# output name -> (repository key, package, xacro file in the package, xacro args)
MODELS = {
    "ur3": ("universal_robot", "ur_description", "urdf/ur3.xacro", {}),
    "ur5": ("universal_robot", "ur_description", "urdf/ur5.xacro", {}),
    "ur10": ("universal_robot", "ur_description", "urdf/ur10.xacro", {}),
    "ur3e": ("universal_robot", "ur_description", "urdf/ur3e.xacro", {}),
    "ur5e": ("universal_robot", "ur_description", "urdf/ur5e.xacro", {}),
    "ur10e": ("universal_robot", "ur_description", "urdf/ur10e.xacro", {}),
    "ur16e": ("universal_robot", "ur_description", "urdf/ur16e.xacro", {}),
    "fanuc_m10ia": ("fanuc", "fanuc_m10ia_support", "urdf/m10ia.xacro", {}),
    "fanuc_m20ia": ("fanuc", "fanuc_m20ia_support", "urdf/m20ia.xacro", {}),
    "fanuc_lrmate200id": ("fanuc", "fanuc_lrmate200id_support", "urdf/lrmate200id.xacro", {}),
    "kuka_kr6r900sixx": ("kuka_experimental", "kuka_kr6_support", "urdf/kr6r900sixx.xacro", {}),
    "kuka_kr10r1100sixx": ("kuka_experimental", "kuka_kr10_support", "urdf/kr10r1100sixx.xacro", {}),
    "kuka_kr16_2": ("kuka_experimental", "kuka_kr16_support", "urdf/kr16_2.xacro", {}),
    "kuka_lbr_iiwa_14_r820": ("kuka_experimental", "kuka_lbr_iiwa_support", "urdf/lbr_iiwa_14_r820.xacro", {}),
    "motoman_gp7": ("motoman", "motoman_gp7_support", "urdf/gp7.xacro", {}),
    "motoman_mh5": ("motoman", "motoman_mh5_support", "urdf/mh5.xacro", {}),
    "motoman_sia20d": ("motoman", "motoman_sia20d_support", "urdf/sia20d.xacro", {}),
}

DROP = {"visual", "collision", "inertial", "transmission", "gazebo", "ros2_control"}


def find_packages(roots: list[Path]) -> dict[str, Path]:
    """Package name -> folder, from every ``package.xml`` under the given folders."""
    out = {}
    for root in roots:
        for manifest in sorted(root.rglob("package.xml")):
            name = xml.dom.minidom.parse(str(manifest)).getElementsByTagName("name")[0].firstChild.data.strip()
            out.setdefault(name, manifest.parent)
    return out


def expand(path: Path, packages: dict[str, Path], args: dict[str, str]) -> str:
    """The xacro file expanded (``xacro path name:=value ...``), ``$(find PKG)`` resolved from ``packages``."""
    import xacro
    import xacro.substitution_args as sa

    def find(pkg: str) -> str:
        if pkg not in packages:
            raise KeyError(f"package {pkg!r} is not in the checkouts given")
        return str(packages[pkg])

    sa._eval_find = find  # replaces the ament_index_python look-up
    doc = xacro.process_file(str(path), mappings=dict(args))
    return doc.toxml()


def strip(text: str) -> str:
    """The URDF without meshes, inertias, transmissions, simulator tags and comments, one element a line."""
    dom = xml.dom.minidom.parseString(text)
    robot = dom.documentElement

    def clean(node) -> None:
        for child in list(node.childNodes):
            if child.nodeType == child.COMMENT_NODE or (child.nodeType == child.TEXT_NODE and not child.data.strip()):
                node.removeChild(child)
            elif child.nodeType == child.ELEMENT_NODE:
                if child.tagName in DROP:
                    node.removeChild(child)
                else:
                    clean(child)

    clean(robot)
    lines = []
    for el in robot.childNodes:
        if el.nodeType == el.ELEMENT_NODE and el.tagName not in ("link", "joint"):
            continue  # materials and other top-level tags
        lines.append("  " + el.toxml())
    attrs = " ".join(f'{k}="{v}"' for k, v in robot.attributes.items() if not k.startswith("xmlns"))
    return "\n".join([f"<robot {attrs}>", *lines, "</robot>"]) + "\n"


def license_of(folder: Path) -> str:
    """The first ``<license>`` of a package's ``package.xml`` (the code's license; meshes may have others)."""
    dom = xml.dom.minidom.parse(str(folder / "package.xml"))
    return dom.getElementsByTagName("license")[0].firstChild.data.strip()


def commit_of(path: Path) -> str:
    """The git commit of a work tree, or "" when it is not one."""
    try:
        out = subprocess.run(["git", "-C", str(path), "rev-parse", "HEAD"], capture_output=True, text=True, check=True)
    except (OSError, subprocess.CalledProcessError):
        return ""
    return out.stdout.strip()


def header(name: str, repo_key: str, package: str, file: str, args: dict, commit: str, license_: str) -> str:
    """The comment at the top of a copy: source repository, package, file, license, commit, xacro args."""
    repo = REPOS[repo_key]
    arg_text = " ".join(f"{k}:={v}" for k, v in args.items()) or "(none: the file's defaults)"
    lines = [
        f"Mesh-free copy of {name} for the tests of robot_placement (kinematics only).",
        f"Source: https://github.com/{repo}, package {package}, file {file}" + (f", commit {commit}" if commit else ""),
        f"License: {license_} (the <license> of the package's package.xml).",
        f"Expanded with xacro {arg_text}; <visual>, <collision>, <inertial>, <transmission>, <gazebo>,",
        "<ros2_control>, materials and comments removed by scripts/vendor_models.py; the rest is verbatim.",
    ]
    return '<?xml version="1.0"?>\n<!--\n' + "\n".join("  " + s for s in lines) + "\n-->\n"


def main(argv: list[str] | None = None) -> int:
    """Command line: see the module docstring."""
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--checkout", action="append", default=[], metavar="REPO=PATH", help=f"one of {list(REPOS)}")
    parser.add_argument("--commit", action="append", default=[], metavar="REPO=SHA", help="commit to name in headers")
    parser.add_argument("--out", type=Path, default=ROOT / "tests" / "data" / "vendor")
    parser.add_argument("--only", nargs="*", help="output names (default: all of MODELS)")
    ns = parser.parse_args(argv)
    checkouts = dict(item.split("=", 1) for item in ns.checkout)
    commits = dict(item.split("=", 1) for item in ns.commit)
    unknown = set(checkouts) - set(REPOS)
    if unknown:
        parser.error(f"unknown repositories {sorted(unknown)}; known: {list(REPOS)}")
    packages = find_packages([Path(p) for p in checkouts.values()])
    ns.out.mkdir(parents=True, exist_ok=True)
    for name, (repo_key, package, file, args) in MODELS.items():
        if repo_key not in checkouts or (ns.only and name not in ns.only):
            continue
        text = strip(expand(packages[package] / file, packages, args))
        text = re.sub(r"\n\s*\n", "\n", text)
        commit = commits.get(repo_key) or commit_of(Path(checkouts[repo_key]))
        out = ns.out / f"{name}.urdf"
        out.write_text(header(name, repo_key, package, file, args, commit, license_of(packages[package])) + text)
        print(f"wrote {out.relative_to(ROOT) if out.is_relative_to(ROOT) else out} ({out.stat().st_size} bytes)")
    return 0


if __name__ == "__main__":
    sys.exit(main())
