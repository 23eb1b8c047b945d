# The tour of waypoints_tour.yaml, timed as fast as the seed robot's winches (0.5 m/s, 5 m/s^2 of cable,
# their torque) and tensions 1 N inside their limits allow: no times, `timing: optimal` (docs/trajectories.md).
space: task
mode: through
timing: optimal
limits: {winch_speed: 0.5, winch_acceleration: 5.0, tension_margin: 1.0}
waypoints:
  - {name: home, xyz: [0.00, 0.00, 0.15]}
  - {name: A, xyz: [0.12, 0.08, 0.13]}
  - {name: B, xyz: [-0.12, 0.08, 0.17]}
  - {name: C, xyz: [-0.12, -0.08, 0.13], mode: stop}
  - {name: D, xyz: [0.12, -0.08, 0.17], rpy_deg: [1.5, -1.5, 0]}
  - {name: home again, xyz: [0.00, 0.00, 0.15]}
