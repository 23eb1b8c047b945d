"""Jobs: what each ``cdpr-drake`` command does, and all their file output; the CLI only parses and prints.

| module       | job                                                              | command       |
|--------------|------------------------------------------------------------------|---------------|
| simulate     | a plan in the Drake station: metrics.json, recording, plots      | simulate      |
| build        | plan, check and simulate a building plan: bricks.csv, report     | build, demo   |
| calibrate    | fit the frame anchors to laser data (real or simulated)          | calibrate     |
| workspace    | the wrench-feasible workspace: JSON, plots, Meshcat point cloud  | workspace     |
| trajectory   | plan and check a trajectory: cable CSV, JSON, plots              | trajectory    |
| teleop       | Meshcat sliders drive the simulated robot in real time           | teleop        |
"""
