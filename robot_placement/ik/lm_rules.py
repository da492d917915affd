"""The Levenberg-Marquardt rules of the damped IK, one set for both of its loops.

The Pinocchio loop (:func:`robot_placement.ik.damped.solve_ik`) and the compiled one
(:func:`robot_placement.ik.lm_kernel.lm_runs`) read these constants, so that they take the
same steps and stop at the same iterate.
"""

POSITION_TOL = 1e-9  # [m] a solution reaches its target within this
ROTATION_TOL = 1e-9  # [rad]
COST_DONE = 1e-26  # |r|^2 below this: converged
STALL_FRACTION = 1e-3  # an accepted step lowering |r|^2 by less than this fraction of it ...
STALL_FLOOR = 1e-18  # ... while |r|^2 is above this: a non-zero local minimum, stop
LAMBDA_DOWN, LAMBDA_MIN = 5.0, 1e-12  # lambda /= 5 after an accepted step, not below 1e-12
LAMBDA_UP, LAMBDA_MAX = 8.0, 1e8  # lambda *= 8 after a rejected step, stop above 1e8
MU_FLOOR = 1e-14  # added to lambda (1 + |r|^2) on the diagonal
