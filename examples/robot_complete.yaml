# Every field a robot file can hold, with its unit and what happens when it is left out (docs/robots.md,
# "The robot file", has the table with each field's range). SI units; n = the number of cables (here 8).
# This is examples/robot_minimal.yaml (a 3.3 x 2.4 x 1.5 m frame, a 5 kg platform) with every optional
# field written out at the value the toolkit would give it: load either and you get the same robot.
name: my_robot_complete            # a name for reports and plots (default "robot")

# ---- geometry (required) --------------------------------------------------------------------------
frame_anchors:                     # (n, 3) U_i in W (m): where each cable leaves the frame (a pulley's swivel point)
  - [1.55, 1.1, 1.45]
  - [-1.55, 1.1, 1.45]
  - [-1.55, -1.1, 1.45]
  - [1.55, -1.1, 1.45]
  - [1.55, 1.1, 0.05]
  - [-1.55, 1.1, 0.05]
  - [-1.55, -1.1, 0.05]
  - [1.55, -1.1, 0.05]
platform_anchors:                  # (n, 3) S_i in P (m): where each cable is tied to the platform
  - [0.15, 0.115, 0.1025]
  - [-0.15, 0.115, 0.1025]
  - [-0.15, -0.115, 0.1025]
  - [0.15, -0.115, 0.1025]
  - [0.15, 0.115, -0.1025]
  - [-0.15, 0.115, -0.1025]
  - [-0.15, -0.115, -0.1025]
  - [0.15, -0.115, -0.1025]
cable_names: [top_pp, top_mp, top_mm, top_pm, bottom_pp, bottom_mp, bottom_mm, bottom_pm]  # default cable_0 ...
pulley_radii: 0.0                  # (n,) or one number (m); 0: a point anchor (default 0)
pulley_axes: [[0, 0, 1], [0, 0, 1], [0, 0, 1], [0, 0, 1], [0, 0, 1], [0, 0, 1], [0, 0, 1], [0, 0, 1]]  # (n, 3) swivel axes in W (default z)

# ---- platform ---------------------------------------------------------------------------------------
mass: 5.0                          # kg (default 1)
p_PoPcm_P: [0.0, 0.0, 0.0]         # (3,) centre of mass from Po, in P (m) (default: at Po)
I_PPcm_P:                          # (3, 3) inertia about the centre of mass, in P (kg m^2); default: the platform box's, solid
  - [0.03955208333, 0.0, 0.0]
  - [0.0, 0.05501041667, 0.0]
  - [0.0, 0.0, 0.05954166667]
home_pose: {xyz: [0.0, 0.0, 0.75], rpy_deg: [0.0, 0.0, 0.0]}  # m and degrees; default: the anchors' centre, level

# ---- limits -----------------------------------------------------------------------------------------
f_min: 5.0                         # (n,) or one number (N): the least tension that keeps a cable taut (default 1)
f_max: 500.0                       # (n,) or one number (N): the most a cable and its winch may pull (default 100)
length_min: 0.0                    # (n,) or one number (m) (default 0)
length_max: 1000.0                 # (n,) or one number (m) (default 1000)

# ---- drawing boxes (only for pictures and the "inside the frame" checks) ----------------------------
frame_box: [[-1.55, -1.1, 0.05], [1.55, 1.1, 1.45]]          # (2, 3) lower, upper corner in W (m); default: the anchors' box
platform_box: [[-0.15, -0.115, -0.1025], [0.15, 0.115, 0.1025]]  # (2, 3) in P (m); default: the platform anchors' box

# ---- cables and winches: each (n,) or one number; left out, they are sized from f_max and the mass
# (docs/robots.md, "Winches and cables sized from the robot"); these are the sized values ---------------
cable_EA: 166666.6667              # N: axial stiffness E A (a 1.5 mm Dyneema line: 1.67e5 N)
cable_damping: 41.66666667         # N s: axial damping per unit length (damper c = cable_damping / l0)
spool_radius: 0.01456731241        # m: winch drum radius
rotor_inertia: 6.631455962e-05     # kg m^2: motor rotor and drum about the drum axis
spool_viscous_friction: 2.60218332e-05   # N m s/rad
spool_coulomb_friction: 0.001786316684   # N m
torque_max: 10.92548431            # N m: the winch's torque limit
cable_weight: 0.0                  # N/m of unstretched cable; 0 (default): massless, > 0: the cables sag
