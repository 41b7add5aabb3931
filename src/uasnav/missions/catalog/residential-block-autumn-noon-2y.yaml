# Variant of residential-block where the map is older than the flight and another season: the summer
# orthophoto (reference) against a flight in autumn, noon, clear sky, two years after the summer map (the real drone pair's season and years).
name: residential-block-autumn-noon-2y
description: residential-block flown in autumn, noon, clear sky, two years after the summer map (the real drone pair's season and years).
world: residential-block
reference_condition: reference
condition: autumn-noon-clear+2y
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
