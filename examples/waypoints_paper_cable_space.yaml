# The paper's point-to-point move by the paper's own method: one cable-space cubic per cable
# (eqs. 5-7). Between the two poses the eight lengths fit no rigid pose, so the platform twists
# and cables go slack: this is the "very shaky" tracking the paper reports. `simulate` and
# `trajectory` say so and exit 1; add --allow-violations to keep the files for a study.
# The same move done right is examples/waypoints_paper.yaml (task space).
space: cable
waypoints:
  - {name: P0, xyz: [-0.10, -0.06, 0.12], rpy_deg: [0, 0, 0], time: 0.0}
  - {name: P1, xyz: [0.10, 0.06, 0.18], rpy_deg: [0, 0, 0], time: 3.0}
