# 3 tasks x 2 robots x 2 mounts, global with few seeds (tests/test_study.py).
tasks: [tasks/*.yaml]
robots:
  - s800
  - {robot: ur5, accel: [120, 120, 150, 200, 200, 200]}
mounts: [floor, ceiling]
methods: [global]
seed: 0
n_seeds: 32
