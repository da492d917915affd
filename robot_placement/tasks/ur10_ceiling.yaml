# A UR10 hanging from a ceiling 2 m up (base.mount: ceiling, W = 180 deg), a closed 4-pose cycle below it.
# The tool0 poses are those of the joint configurations noted, with the base at (0, 0, 2000) mm, W = 180 deg.
# Accelerations are assumed (example-robot-data arms have no data file); the optimizer moves x, y and the yaw R.
name: ur10_ceiling
robot: ur10
tip: tool0
poses:
  - {xyz: [805.934, -467.798, 1721.042], wpr: [0.000, 0.000, 70.000]}       # q = [20, -60, 90, -120, -90, 0] deg
  - {xyz: [-43.490, -697.453, 1452.279], wpr: [0.000, 0.000, 40.000]}       # q = [80, -90, 100, -100, -90, 30] deg
  - {xyz: [786.103, 445.609, 1489.187], wpr: [0.000, 0.000, 110.000]}       # q = [-40, -70, 80, -100, -90, -20] deg
  - {xyz: [179.951, 555.508, 1478.887], wpr: [-10.151, -9.847, -178.246]}   # q = [-90, -100, 110, -90, -80, 0] deg
cycle: true
time_model: {kind: paper, accel: [90, 90, 120, 180, 180, 180]}   # deg/s^2
branch: auto
base:
  mount: ceiling                        # W = 180 deg, free: [x, y, r]
  initial: {xyz: [0, 0, 2000]}          # the ceiling's height; the preset gives wpr [180, 0, 0]
  bounds: {x: [-400, 400], y: [-400, 400], r: [-90, 90]}
