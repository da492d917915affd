"""The ``robot-placement`` console command: Ctrl-C at any moment is one line and exit status 130.

The command imports the package (Pinocchio, NumPy, SciPy: about a second) before
:func:`robot_placement.cli.main` can catch anything, and a Ctrl-C in that second raised
KeyboardInterrupt inside the import machinery, which printed its traceback (issue 21). This module
sits outside the package, so that importing it imports nothing heavy, and it catches the interrupt
from its first instruction on. pyproject.toml names :func:`main` as the console script.
"""

import sys

INTERRUPTED = 130  # 128 + SIGINT: what a shell reports for a command ended by Ctrl-C


def main() -> int:
    """Run :func:`robot_placement.cli.main` on ``sys.argv``; 130 with one stderr line when interrupted."""
    try:
        from robot_placement.cli import main as run

        return run()
    except KeyboardInterrupt:
        sys.stderr.write("robot-placement: interrupted\n")
        return INTERRUPTED


if __name__ == "__main__":  # pragma: no cover
    sys.exit(main())
