# The default handover_drake scenario: a UR5e with a parallel gripper beside a
# 50 x 50 cm table of 9 household objects (seeded randomizer), the wrist camera
# looking down at the table from the observation pose. Every field is optional;
# handover_drake/scenario.py documents each and holds the defaults.
robot:
  base_xyz: [0.0, 0.0, 0.0]
  base_yaw_deg: 0.0
table:
  center_xyz: [0.45, 0.0, 0.0]
  size_m: [0.5, 0.5]
scene:
  seed: 0
  count: 9
  copies: 0
gripper:
  force_limit_n: 60.0
camera:
  width: 640
  height: 480
  fx: 615.0
  fy: 615.0
