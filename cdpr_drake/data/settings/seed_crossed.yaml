# The station's settings for the `seed_crossed` robot (used when no --config is given).
# Its crossed cables make a stiffer platform than the seed's: the highest mode is at 339 Hz (189 Hz on the
# seed; cdpr_drake.diagrams.stability.loop_stability's open_loop_hz). Semi-explicit Euler is stable for
# omega h < 2; at the default 1 ms cable step omega h = 2.13 and the run diverges (found by the cable-failure
# sweep, examples/sweep_cable_failure.yaml). At 0.5 ms omega h = 1.07; the control period stays 1 ms.
control_period: 0.001   # the seed's 1 kHz (seed.yaml); auto (with time_step: auto) would take 4 kHz, where the targets are met
time_step: 0.0005
