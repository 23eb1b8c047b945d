# Study 2: calibration robustness (the study of benchmarks/calibration_study.py, as a sweep): three
# robots, anchor errors of 2, 5 and 10 mm, the built-in three-laser rig and random rigs, 30 to 60 poses,
# reading noise 0.01 to 0.1 mm; 4 draws per grid point (72 runs). A local minimum is a fit whose anchors
# end more than 0.5 mm off the truth; fit_ok_wrong counts the fits whose flag says otherwise.
# Run: cdpr-drake sweep examples/sweep_calibration.yaml --out results/sweep_calibration
name: calibration_robustness
job: calibrate
seed: 0
runs: 4
vary:
  robot: [seed, seed_crossed, ipanema2]
  anchor_error: [0.002, 0.005, 0.010]      # m, sigma per axis
  rig: [three, random]
  poses: {integers: [30, 60]}
  noise: {uniform: [1.0e-5, 1.0e-4]}       # m, sigma of the laser readings
metrics: [anchor_error_rms_m, local_minimum, fit_ok, fit_ok_wrong, residual_rms_after_m, condition_number, evaluations]
