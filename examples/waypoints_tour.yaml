# A tour of the seed robot's workspace in task space: the platform carries velocity through the
# interior waypoints (the paper's future work: splines through many points).
space: task
mode: through
waypoints:
  - {name: home, xyz: [0.00, 0.00, 0.15], time: 0.0}
  - {name: A, xyz: [0.12, 0.08, 0.13], duration: 1.5}
  - {name: B, xyz: [-0.12, 0.08, 0.17], duration: 2.0}
  - {name: C, xyz: [-0.12, -0.08, 0.13], duration: 1.5, mode: stop}
  - {name: D, xyz: [0.12, -0.08, 0.17], rpy_deg: [1.5, -1.5, 0], duration: 2.0}
  - {name: home again, xyz: [0.00, 0.00, 0.15], duration: 1.5}
