# The paper's S-800 move (robot_placement/tasks/s800_paper.yaml) for the study tests.
robot: s800
poses:
  - {xyz: [1040, 0, 634], wpr: [160, -90, 19]}
  - {xyz: [1616, 0, 789], wpr: [160, -90, 19]}
time_model: {kind: paper, accel: 80}
base:
  free: [x, y, z]
  bounds: {x: [-1000, 1000], y: [-1000, 1000], z: [0, 1000]}
