# The paper's set-up: a 400 m x 300 m residential block, 10 x 10 landmarks (40 m x 30 m spacing),
# start and goal at opposite corners (270 m north and 360 m east apart: 18 grid steps, 630 m).
name: residential-block
description: Paper set-up; summer noon, start south-west corner, goal north-east corner.
world: residential-block
reference_condition: reference
condition: summer-noon-clear
start: r9c0
goal: r0c9
altitude_m: 60.0
cruise_speed_m_s: 5.0
policy:
  kind: dcqn
  checkpoint: null
  train_if_missing: true
vision:
  preset: dense
  frame_rate_hz: 5.0
time_limit_s: 900.0
success_radius_m: 3.0
failsafe: land
seed: 0
