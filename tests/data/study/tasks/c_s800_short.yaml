# A shorter S-800 move, tool pointing down, for the study tests.
robot: s800
poses:
  - {xyz: [700, -200, 400], wpr: [180, 0, 0]}
  - {xyz: [800, 250, 500], wpr: [180, 0, 30]}
  - {xyz: [600, 100, 300], wpr: [180, 0, -20]}
time_model: {kind: paper, accel: 80}
base:
  free: [x, y, z]
  bounds: {x: [-600, 600], y: [-600, 600], z: [0, 800]}
