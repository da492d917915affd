"""A progress bar for long optimizations, shown on a terminal only."""

from __future__ import annotations

import sys
import time as _time


class IterationProgress:
    """A tqdm bar over a solver's iterations, on a terminal, once the run is estimated above 2 s.

    SLSQP's cost per iteration grows with the number of moves (its subproblem is dense in the
    move times): 100 moves take about 0.1 s per iteration on 2 cores, 200 about 0.5 s. The bar
    shows the estimate of the worst case (every iteration used) as it goes.
    """

    def __init__(self, total: int, what: str):
        self.total, self.what = total, what
        self.n = 0
        self.bar = None
        self.start = _time.perf_counter()

    def step(self) -> None:
        self.n += 1
        if self.bar is not None:
            self.bar.update(1)
            return
        per = (_time.perf_counter() - self.start) / self.n
        if self.n >= 2 and per * self.total > 2.0 and sys.stderr.isatty():
            from tqdm import tqdm

            self.bar = tqdm(total=self.total, initial=self.n, desc=self.what, unit="it", leave=False)
            self.bar.set_postfix_str(f"at most {per * self.total:.0f} s")

    def close(self) -> None:
        if self.bar is not None:
            self.bar.close()
