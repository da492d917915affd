"""Draw the mount presets of robot_placement.mounts into docs/images/mounts.png (and one PNG per mount).

Each panel shows the mounting surface, the base frame of the preset (x red, y green, z blue),
a stick figure of an arm standing on its base (its joint-frame origins at a bent pose, a UR10-like
chain drawn in the base frame) and the free DOFs: arrows for translations, a circular arrow for the
rotation about the base's z axis.

Usage: ``python scripts/draw_mounts.py [OUT_DIR]`` (default docs/images).
"""

from __future__ import annotations

import sys
from pathlib import Path

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402

from robot_placement.mounts import MOUNTS  # noqa: E402
from robot_placement.poses import pose_from_mm_deg  # noqa: E402

ROOT = Path(__file__).resolve().parents[1]
# a stick arm in its base frame [m]: column, shoulder, elbow, wrist, tool
ARM = np.array([[0, 0, 0], [0, 0, 0.35], [0.25, 0, 0.75], [0.65, 0, 0.7], [0.75, 0, 0.55]])
HEIGHT = {"floor": 0.0, "wall": 0.7, "ceiling": 1.4, "free": 0.4}


def _surface(ax, name: str) -> None:
    s = np.linspace(-0.8, 0.8, 2)
    a, b = np.meshgrid(s, s)
    if name == "floor":
        ax.plot_surface(a, b, 0 * a, alpha=0.25, color="tan")
    elif name == "ceiling":
        ax.plot_surface(a, b, 0 * a + HEIGHT["ceiling"], alpha=0.25, color="lightgray")
    elif name == "wall":
        ax.plot_surface(a, 0 * a, b + 0.7, alpha=0.25, color="lightsteelblue")


def _frame(ax, R: np.ndarray, p: np.ndarray, size: float = 0.3) -> None:
    for k, colour in enumerate("rgb"):
        d = R[:, k] * size
        ax.quiver(*p, *d, color=colour, linewidth=2.5, arrow_length_ratio=0.2)


def _free_marks(ax, name: str, R: np.ndarray, p: np.ndarray) -> None:
    """Arrows along the free translations, a circle about the base z axis for a free turn."""
    world = {"x": np.array([1.0, 0, 0]), "y": np.array([0, 1.0, 0]), "z": np.array([0, 0, 1.0])}
    free = MOUNTS[name].free
    for dof in ("x", "y", "z"):
        if dof in free:
            d = world[dof] * 0.45
            for sign in (1, -1):
                ax.quiver(*p, *(sign * d), color="k", linewidth=1, arrow_length_ratio=0.15, linestyle="--")
            ax.text(*(p + 1.15 * d), dof, fontsize=10)
    turns = [d for d in free if d in "wpr"]
    if turns:
        t = np.linspace(0, 1.7 * np.pi, 60)
        ring = p[:, None] + 0.2 * (R[:, [0]] * np.cos(t) + R[:, [1]] * np.sin(t)) + R[:, [2]] * 0.05
        ax.plot(*ring, color="purple", linewidth=1.5)
        label = "all of w, p, r" if len(turns) == 3 else f"{turns[0]}: turn about base z"
        ax.text(*(p + R[:, 2] * 0.12 + R[:, 0] * 0.25), label, color="purple", fontsize=8)


def draw(ax, name: str) -> None:
    mount = MOUNTS[name]
    base = pose_from_mm_deg([0, 0, HEIGHT[name] * 1000], mount.wpr_deg)
    R, p = base.rotation, base.translation
    _surface(ax, name)
    arm = (R @ ARM.T).T + p
    ax.plot(*arm.T, "-o", color="darkorange", linewidth=4, markersize=4)
    _frame(ax, R, p)
    _free_marks(ax, name, R, p)
    w, pp, r = mount.wpr_deg
    ax.set_title(f"{name}: W, P, R = {w:g}, {pp:g}, {r:g} deg\nfree: {' '.join(mount.free)}", fontsize=10)
    ax.set_xlim(-0.8, 0.8)
    ax.set_ylim(-0.8, 0.8)
    ax.set_zlim(-0.1, 1.5)
    ax.set_box_aspect((1, 1, 1))
    ax.set_xlabel("x")
    ax.set_ylabel("y")
    ax.set_zlabel("z")
    ax.view_init(elev=18, azim=-60)
    ax.tick_params(labelsize=6)


def main(argv: list[str]) -> int:
    out = Path(argv[0]) if argv else ROOT / "docs" / "images"
    out.mkdir(parents=True, exist_ok=True)
    fig = plt.figure(figsize=(14, 4.2))
    for k, name in enumerate(MOUNTS):
        draw(fig.add_subplot(1, len(MOUNTS), k + 1, projection="3d"), name)
    fig.tight_layout()
    fig.savefig(out / "mounts.png", dpi=90)
    plt.close(fig)
    for name in MOUNTS:
        fig = plt.figure(figsize=(4.5, 4.5))
        draw(fig.add_subplot(projection="3d"), name)
        fig.tight_layout()
        fig.savefig(out / f"mounts_{name}.png", dpi=80)
        plt.close(fig)
    print(f"wrote {out / 'mounts.png'} and mounts_<name>.png for {', '.join(MOUNTS)}")
    return 0


if __name__ == "__main__":
    sys.exit(main(sys.argv[1:]))
