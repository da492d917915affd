"""Make the README's pictures: docs/images/view.png (the 3D view) and docs/images/map.png (a time map).

The view is the exported HTML of the S-800 paper task (``robot_placement.viz.export_html``)
in headless Debian chromium, taken during the task (both robots moving); the map is
``robot-placement map`` of the same task through the minimax optimum, with the iterates.

Run ``python scripts/make_screenshots.py`` (or ``make screenshots``); needs chromium.
"""

from __future__ import annotations

import shutil
import subprocess
import sys
import tempfile
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
IMAGES = ROOT / "docs" / "images"
VIEW_AT_MS = 4300  # virtual time of the screenshot: the task is playing at both bases
FLAGS = ["--headless", "--no-sandbox", "--disable-gpu", "--no-first-run", "--disable-background-networking",
         "--disable-component-update", "--disable-sync", "--use-gl=swiftshader", "--enable-unsafe-swiftshader",
         "--hide-scrollbars", "--window-size=900,600"]  # fmt: skip


def main() -> int:
    import matplotlib

    matplotlib.use("Agg")
    import robot_placement as rp
    from robot_placement.paper import task_path
    from robot_placement.plots import plot_time_map
    from robot_placement.viz import export_html

    chromium = shutil.which("chromium")
    if chromium is None:
        print("needs Debian's chromium: apt-get install -y chromium (or make browser)", file=sys.stderr)
        return 1
    IMAGES.mkdir(parents=True, exist_ok=True)
    task = rp.load_task(task_path("s800_paper"))
    result = rp.optimize(task, "minimax")
    with tempfile.TemporaryDirectory() as tmp:
        page = export_html(result, Path(tmp) / "view.html", task=task)
        out = IMAGES / "view.png"
        subprocess.run([chromium, *FLAGS, f"--user-data-dir={Path(tmp) / 'profile'}",
                        f"--virtual-time-budget={VIEW_AT_MS}", f"--screenshot={out}", page.as_uri()],
                       check=True, capture_output=True, timeout=120)  # fmt: skip
    print(f"wrote {out}")
    tmap = rp.time_map(task, ("x", "y"), n=121, base=result.base, branch=result.branch)
    fig = plot_time_map(tmap, result)
    out = IMAGES / "map.png"
    fig.savefig(out, dpi=90, bbox_inches="tight")
    print(f"wrote {out}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
