# The paper's point-to-point move: two poses, one cable-space cubic per cable (eqs. 5-7).
space: cable
waypoints:
  - {name: P0, xyz: [-0.10, -0.06, 0.12], rpy_deg: [0, 0, 0], time: 0.0}
  - {name: P1, xyz: [0.10, 0.06, 0.18], rpy_deg: [0, 0, 0], time: 3.0}
