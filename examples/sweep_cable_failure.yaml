# Study 3: the single-cable-failure table: every cable of the seed and crossed robots broken at four
# moments of the default move (64 runs). Is the break detected, how fast, can the seven others hold
# the platform where it broke (static_hold_feasible), and does the supervisor bring it to rest?
# Run: cdpr-drake sweep examples/sweep_cable_failure.yaml --out results/sweep_cable_failure
name: cable_failure
job: simulate
seed: 0
vary:
  robot: [seed, seed_crossed]
  fault_cable: [0, 1, 2, 3, 4, 5, 6, 7]
  fault_time: [0.5, 1.5, 2.5, 3.5]           # s into the 4 s move
fixed:
  fault_kind: cable_break
metrics:
  - fault_detected
  - fault_detection_delay_s
  - static_hold_feasible
  - static_hold_margin_n
  - supervisor_stopped_at_s
  - final_at_rest
  - final_speed_mps
  - max_position_error_m
  - slack_events
