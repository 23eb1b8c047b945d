# Study 4: a design study of anchor layouts: the straight (seed) and crossed layouts, each as designed
# and with every frame anchor moved at random by 5 or 15 mm (sigma per axis), 8 draws each (48 runs),
# against workspace volume, Jacobian conditioning and stiffness at home.
# Run: cdpr-drake sweep examples/sweep_anchor_layouts.yaml --out results/sweep_anchor_layouts
name: anchor_layouts
job: workspace
seed: 0
runs: 8
vary:
  robot: [seed, seed_crossed]
  anchor_perturbation: [0.0, 0.005, 0.015]   # m; 0: the layout as designed (its 8 draws are the same)
fixed:
  resolution: 24
metrics:
  - volume_m3
  - wrench_feasible_volume_m3
  - condition_number_home
  - min_singular_value_home
  - capacity_margin_home_n
  - rotational_stiffness_min_nm_per_rad
  - max_yaw_held_deg
