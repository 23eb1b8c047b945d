# A scenario: everything a run needs in one typed file (cdpr-drake simulate --scenario FILE).
# Fields: robot, waypoints, mode, space, settings (any SimulationConfig key), faults, controller, hardware,
# t_final; file names are relative to this file's folder. See docs/simulation.md.
robot: seed
waypoints: waypoints_paper.yaml
settings:
  encoders: {noise: 1.0e-4}     # rad RMS on every encoder sample
faults:
  - {kind: encoder_noise, cable: top_pp, time: 3.0, value: 3.0e-3}
