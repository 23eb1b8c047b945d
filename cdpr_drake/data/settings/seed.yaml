# The station's settings for the `seed` robot, the paper's 8-cable robot (used when no --config is given).
# It runs at the paper's 1 kHz, the rate every figure of the project's docs and benchmarks was measured at.
# On control_period: auto the design would take 2 kHz, the slowest rate whose loop meets the damping and
# margin targets (platform damping 0.320 against 0.007 at 1 kHz, gain margin 2.18 against 2.07), at about
# 1.7 times the wall time: `cdpr-drake tune --robot seed` says so, and a settings file with
# `control_period: auto` (or 0.0005) runs it.
control_period: 0.001
