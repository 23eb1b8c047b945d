# A robot of your own with only what a robot file needs: geometry, mass and tension limits.
# Everything else is derived: the winches and cables from f_max and the mass (docs/robots.md,
# "Winches and cables sized from the robot"), the gains and the cable step from the robot's model
# when it is simulated (docs/simulation.md). SI units; home_pose takes xyz in m and rpy_deg in degrees.
# This one is the seed robot five times larger: a 3.3 x 2.4 x 1.5 m frame, a 5 kg platform.
name: my_robot
frame_anchors:            # U_i in W (m): a pulley at the top and the bottom of each corner post
  - [1.55, 1.1, 1.45]
  - [-1.55, 1.1, 1.45]
  - [-1.55, -1.1, 1.45]
  - [1.55, -1.1, 1.45]
  - [1.55, 1.1, 0.05]
  - [-1.55, 1.1, 0.05]
  - [-1.55, -1.1, 0.05]
  - [1.55, -1.1, 0.05]
platform_anchors:         # S_i in P (m): the nearest corner of a 0.3 x 0.23 x 0.205 m platform
  - [0.15, 0.115, 0.1025]
  - [-0.15, 0.115, 0.1025]
  - [-0.15, -0.115, 0.1025]
  - [0.15, -0.115, 0.1025]
  - [0.15, 0.115, -0.1025]
  - [-0.15, 0.115, -0.1025]
  - [-0.15, -0.115, -0.1025]
  - [0.15, -0.115, -0.1025]
mass: 5.0                 # kg
f_min: 5.0                # N, one number for every cable or a list of n
f_max: 500.0              # N
home_pose: {xyz: [0.0, 0.0, 0.75], rpy_deg: [0.0, 0.0, 0.0]}
