# A task file with a typo (speed is no task key): one error row in a study, the rest complete.
robot: s800
speed: 2
poses:
  - {xyz: [1040, 0, 634], wpr: [160, -90, 19]}
  - {xyz: [1616, 0, 789], wpr: [160, -90, 19]}
