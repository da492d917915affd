# The paper's 6-DOF example (s800_paper.yaml) timed like the FANUC controller (docs/time-models.md):
# trapezoidal joint moves with maximum velocities, a minimum acceleration time and a 0.1 s filter.
# ASSUMPTIONS: the S-800's own limits are not published. The accelerations are the paper's 80 deg/s^2;
# the velocities are typical of FANUC arms of the S-800's class (J1 ~ 90-100 deg/s, J2/J3 ~ 90 deg/s,
# wrist 180-240 deg/s), not the URDF's 180 deg/s on every joint. No minimum acceleration time is
# given: at 80 deg/s^2 reaching 90 deg/s already takes 1.125 s, so a minimum below that has no effect.
name: s800_fanuc
robot: s800
tip: tool0
poses:
  - {xyz: [1040, 0, 634], wpr: [160, -90, 19]}
  - {xyz: [1616, 0, 789], wpr: [160, -90, 19]}
cycle: false
time_model:
  kind: fanuc
  accel: 80                              # deg/s^2, the paper's
  velocity: [100, 90, 90, 200, 200, 240]  # deg/s, J1..J6 (assumed, see above)
  filter_s: 0.1                          # s, "this filter adds approximately 0.1 seconds"
  min_accel_time_s: 0                    # s, none (see above)
branch: auto
base:
  initial: {xyz: [0, 0, 0], wpr: [0, 0, 0]}
  free: [x, y, z]
  bounds: {x: [-1000, 1000], y: [-1000, 1000], z: [0, 1000]}
