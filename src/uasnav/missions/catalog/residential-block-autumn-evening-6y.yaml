# Variant of residential-block where the map is older than the flight and another season: the summer
# orthophoto (reference) against a flight in autumn, evening, clear sky, six years after the summer map.
name: residential-block-autumn-evening-6y
description: residential-block flown in autumn, evening, clear sky, six years after the summer map.
world: residential-block
reference_condition: reference
condition: autumn-evening-clear+6y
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
