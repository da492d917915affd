# The UR5 cycle of robot_placement/tasks/ur5_cycle.yaml for the study tests.
robot: ur5
poses:
  - {xyz: [597.831, 216.248, 338.115], wpr: [-180.000, 0.000, -100.000]}
  - {xyz: [99.647, 419.475, 426.653], wpr: [-180.000, 10.000, -30.000]}
  - {xyz: [662.610, -264.805, 324.801], wpr: [-169.141, 2.629, -160.188]}
  - {xyz: [318.284, -332.985, 282.516], wpr: [171.318, 4.981, -120.378]}
cycle: true
time_model: {kind: paper, accel: [120, 120, 150, 200, 200, 200]}
base:
  free: [x, y]
  bounds: {x: [-300, 300], y: [-300, 300]}
