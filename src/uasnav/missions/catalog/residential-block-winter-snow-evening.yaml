# Variant of residential-block flown in winter-snow at evening (clear sky).
name: residential-block-winter-snow-evening
description: residential-block flown in winter-snow, evening, clear sky.
world: residential-block
reference_condition: reference
condition: winter-snow-evening-clear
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
time_limit_s: 900.0
success_radius_m: 3.0
failsafe: land
seed: 0
