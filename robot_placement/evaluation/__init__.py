"""Evaluation: the task time as a function of the base pose, and its gradient.

For a base pose ``x_b`` each world tip pose is expressed in the base frame
(eq. 4-5), solved by IK (eq. 3), and the moves are timed with the task's time
model (eq. 1-2); the task time is the sum of the move times. The gradient
follows the limiting joint of each move (eq. 9, 12).

One code path evaluates any number of base poses at once, in stages:

1. targets: the tip poses in each base frame (eq. 4-5), as arrays;
2. solve: every IK solution of every target (:mod:`robot_placement.ik`);
3. candidates: each solution's in-limit 2-pi wraps (:mod:`.wraps`);
4. select: per option (a branch for every pose, or ``mixed``) the slots and wraps of
   least time; singular poses settled next to their neighbours;
5. result: the fastest option per base.

:func:`evaluate_many` returns arrays for many bases, :func:`evaluate` one
:class:`Evaluation` (the same code with one base, plus the gradient);
:class:`Evaluator` keeps the damped IK's warm starts between calls.

One module per job: :mod:`.results` (what comes back), :mod:`.evaluator` (the stages),
:mod:`.wraps` (lanes and wrap candidates), :mod:`.selection` (the ``mixed`` choice),
:mod:`.dp` (the dynamic programmes), :mod:`.arrays` (short-axis reductions).
"""

from __future__ import annotations

from .evaluator import MIXED, Evaluator, evaluate, evaluate_many, targets_in_base
from .results import Evaluation, Evaluations, Move

__all__ = ["MIXED", "Evaluation", "Evaluations", "Evaluator", "Move", "evaluate", "evaluate_many", "targets_in_base"]
