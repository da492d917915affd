"""Headless Debian chromium for the tests of the 3D view and the HTML report (skips without it)."""

from __future__ import annotations

import shutil
import subprocess
from pathlib import Path

import pytest

FLAGS = ["--headless", "--no-sandbox", "--disable-gpu", "--disable-quic", "--no-first-run",
         "--disable-background-networking", "--disable-component-update", "--disable-sync",
         "--use-gl=swiftshader", "--enable-unsafe-swiftshader", "--hide-scrollbars"]  # fmt: skip


def chromium() -> str:
    """The chromium executable; skips the test when it is not installed."""
    exe = shutil.which("chromium")
    if exe is None:
        pytest.skip("needs Debian's chromium (.ci/run and `make browser` install it)")
    return exe


def run(page: Path, profile: Path, *extra: str, budget_ms: int = 4000, timeout: float = 120):
    """Run headless chromium on a file; returns the CompletedProcess (stdout, stderr as text)."""
    args = [chromium(), *FLAGS, f"--user-data-dir={profile}", f"--virtual-time-budget={budget_ms}", *extra,
            page.resolve().as_uri()]  # fmt: skip
    return subprocess.run(args, capture_output=True, text=True, timeout=timeout, check=True)


def screenshot(page: Path, out: Path, budget_ms: int, size=(800, 600)):
    """A screenshot of ``page`` after ``budget_ms`` of virtual time, as an (H, W, 3) float array."""
    import matplotlib.image as mpimg

    run(page, out.with_suffix(".profile"), f"--window-size={size[0]},{size[1]}", f"--screenshot={out}",
        budget_ms=budget_ms)  # fmt: skip
    return mpimg.imread(out)[:, :, :3]


def yellow(img):
    """Pixels of the S-800's yellow links."""
    r, g, b = img[..., 0], img[..., 1], img[..., 2]
    return (r > 0.6) & (g > 0.45) & (b < 0.3) & (r - b > 0.4)


def ghost_blue(img):
    """Pixels of the translucent blue ghost (viz.GHOST_COLOR over the light background)."""
    r, g, b = img[..., 0], img[..., 1], img[..., 2]
    return (b > 0.6) & (b - r > 0.2) & (b - g > 0.08)
