# The paper's point-to-point move, planned in task space: a straight line with a quintic time
# scaling, the cable lengths by IK at every instant, so they always fit a rigid pose.
# (The paper's own cable-space cubics: examples/waypoints_paper_cable_space.yaml.)
space: task
waypoints:
  - {name: P0, xyz: [-0.10, -0.06, 0.12], rpy_deg: [0, 0, 0], time: 0.0}
  - {name: P1, xyz: [0.10, 0.06, 0.18], rpy_deg: [0, 0, 0], time: 3.0}
