# The station's settings for the `building` robot (used when no --config is given; docs/simulation.md,
# "Building scale"). Gains from the linearised loop (cdpr_drake.diagrams.stability) at the home pose and
# at the house's corners: spectral radius 0.996-0.999, gain margin 2.86 at a 2 ms control period.
control_period: 0.002
time_step: 0.002
tension_margin: 80.0
nominal_cable_model: catenary
feedforward_rate_hz: 50.0
estimator_period: 0.05
pid: {kp: 1000.0, ki: 3000.0, kd: 15.0}
encoders: {counts: 16384, velocity_filter_hz: 100.0}
plant: {cable_model: catenary}
logging: {log_period: 0.02, visual_fps: 2.0}
