# The default move through the LCM hardware interface, answered by the driver simulator over in-process LCM.
robot: seed
hardware:
  enabled: true
  lcm_url: "memq://"
