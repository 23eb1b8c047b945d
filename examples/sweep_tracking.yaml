# Study 1: Monte Carlo of the default move's tracking under model mismatch (200 runs).
# The plant's cable stiffness is off from the controller's by plant.ea_error, its spools have Coulomb
# friction of a random size (the controller does not model it), and the encoders are noisy.
# Run: cdpr-drake sweep examples/sweep_tracking.yaml --out results/sweep_tracking
name: tracking_mc
description: the seed robot's default move under EA mismatch, spool friction and encoder noise
job: simulate
robot: seed
seed: 0
runs: 200
vary:
  plant.ea_error: {uniform: [-0.2, 0.2]}               # plant EA = (1 + ea_error) x the controller's
  encoders.noise: {uniform: [0.0, 2.0e-4]}             # rad RMS on every encoder sample
  robot.spool_coulomb_friction: {uniform: [0.0, 6.0e-3]}  # N m (the seed robot's nominal: 2e-3)
fixed:
  plant.coulomb_friction: true
metrics:
  - rms_position_error_m
  - max_position_error_m
  - rms_orientation_error_rad
  - rms_estimator_error_m
  - min_tension_n
  - max_tension_n
  - slack_events
