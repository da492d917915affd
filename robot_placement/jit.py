"""First calls of numba kernels: a note on stderr when compiling (or loading from the disk cache) is slow.

Every kernel of the package is compiled on first use and cached on disk (numba's ``cache=True``), so the
note appears once per machine and source version; ``import robot_placement`` imports no numba.
"""

from __future__ import annotations

import functools
import sys
import threading
import time
from contextlib import contextmanager

NOTE_AFTER = 1.0  # [s] a first call taking longer than this is announced


@contextmanager
def compile_note(what: str, after_s: float = NOTE_AFTER):
    """Print one line to stderr when the block (a first call that compiles) lasts longer than ``after_s`` [s]."""
    t0 = time.perf_counter()

    def note():
        print(f"robot_placement: compiling {what} (numba, once; cached on disk) ...", file=sys.stderr, flush=True)

    timer = threading.Timer(after_s, note)
    timer.daemon = True
    timer.start()
    try:
        yield
    finally:
        timer.cancel()
        if time.perf_counter() - t0 > after_s:
            print(f"robot_placement: {what} ready after {time.perf_counter() - t0:.1f} s", file=sys.stderr, flush=True)


class Noting:
    """A kernel module whose not-yet-compiled kernels announce a slow first call (:func:`compile_note`)."""

    def __init__(self, module, what: str):
        self._module, self._what = module, what

    def __getattr__(self, name: str):
        f = getattr(self._module, name)
        if getattr(f, "signatures", None) != []:  # not a numba dispatcher, or compiled already
            return f

        @functools.wraps(f)
        def first_call(*args, **kwargs):
            with compile_note(self._what):
                return f(*args, **kwargs)

        return first_call
