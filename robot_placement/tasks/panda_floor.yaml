# A Franka Panda (7 joints, the panda closed form with q7 optimized per pose) on the floor (base.mount: floor: x, y and the yaw R free), 3 poses.
# The panda_hand_tcp poses are those of the joint configurations noted, with the base at the origin.
# Accelerations are assumed (example-robot-data arms have no data file).
name: panda_floor
robot: panda
poses:
  - {xyz: [385.447, 0.000, 520.014], wpr: [180.000, 0.000, 0.000]}      # q = [0, -30, 0, -120, 0, 90, 45] deg
  - {xyz: [431.277, 361.884, 453.166], wpr: [180.000, 0.000, 40.000]}   # q = [40, 0, 0, -100, 0, 100, 45] deg
  - {xyz: [472.352, -396.350, 434.039], wpr: [180.000, 0.000, -40.000]} # q = [-40, 10, 0, -90, 0, 100, 45] deg
cycle: false
time_model: {kind: paper, accel: [150, 75, 100, 125, 150, 200, 200]}   # deg/s^2
branch: auto
base:
  mount: floor
  bounds: {x: [-100, 100], y: [-100, 100], r: [-30, 30]}
