# An ABB IRB 2400-12/1.55 on the floor (base.mount: floor: x, y and the yaw R free), from ROS-Industrial's URDF
# (urdf/abb_irb2400.urdf, Apache-2.0; its meshes are not shipped: visual: false says the task is kinematics-only,
# so loading it does not warn; the 3D view draws simple shapes).
# The URDF has no data file: the accelerations are given here (assumed, not ABB's), and the J2/J3 interaction
# of this arm's controller (abb_driver's J23_coupled, true for the IRB 2400) is one line.
# The tool0 poses are those of the joint configurations noted, with the base at the origin.
name: abb_irb2400_floor
robot: abb_irb2400                     # urdf/abb_irb2400.urdf, shipped (no data file)
tip: tool0
visual: false                          # kinematics only: ROS-Industrial's meshes are not shipped
poses:
  - {xyz: [1111.525, 0.000, 1062.408], wpr: [180.000, 10.000, 180.000]}    # q = [0, 20, 0, 0, 60, 0] deg
  - {xyz: [776.288, 680.455, 1383.103], wpr: [170.938, 43.202, -130.938]}  # q = [40, 10, -10, 20, 50, -20] deg
  - {xyz: [913.741, -658.799, 760.552], wpr: [-169.380, 5.859, 145.720]}   # q = [-35, 30, 10, -15, 45, 10] deg
  - {xyz: [148.580, -842.642, 1103.633], wpr: [180.000, 0.000, 100.000]}   # q = [-80, 0, 20, 0, 70, 0] deg
cycle: true
time_model: {kind: paper, accel: [100, 100, 100, 200, 200, 250]}   # deg/s^2
controller: {j2_j3_interaction: true}   # the controller's J3 is the forearm angle from the horizontal
branch: auto
base:
  mount: floor                          # free: [x, y, r]
  bounds: {x: [-300, 300], y: [-300, 300], r: [-45, 45]}
