# Variant of residential-block flown in spring at morning (clear sky).
name: residential-block-spring-morning
description: residential-block flown in spring, morning, clear sky.
world: residential-block
reference_condition: reference
condition: spring-morning-clear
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
