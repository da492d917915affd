# An example study (docs/study.md): the shipped S-800 and UR5 tasks, each on both robots,
# on the floor, on a wall, under the ceiling and free, optimized with the global method.
#   robot-placement study robot_placement/studies/example.yaml --out study_out
name: example study
tasks: [../tasks/s800_paper.yaml, ../tasks/ur5_cycle.yaml]
robots:
  - s800                                                  # accelerations from urdf/fanuc_s800.yaml
  - {robot: ur5, accel: [120, 120, 150, 200, 200, 200]}   # example-robot-data has none: deg/s^2 here
mounts:
  - floor
  - wall
  - ceiling
  - free
  - {name: pedestal, initial: {xyz: [0, 0, 300]}, free: [x, y], bounds: {x: [-800, 800], y: [-800, 800]}}
methods: [global]
seed: 0
