# Missions where the map is older than the flight and of another season (issue 19): the summer
# orthophoto (reference) against flights 2 to 6 years later in spring, autumn and winter, on the
# default world, lockstep, the mission defaults (the `dense` preset, fused evidence), in the flat
# and the 3D scene: 7 cells x 2 scenes = 14 runs. The baseline that recognition must raise.
#   nice -n 10 uasnav sweep docs/sweeps/map-older-lockstep.yaml --workers 2 --out results/sweep-map-older
mission: residential-block
mode: lockstep
conditions:
  - autumn-noon-clear+2y
  - autumn-morning-haze+2y
  - autumn-evening-clear+6y
  - spring-morning-clear+2y
  - spring-noon-clear+4y
  - winter-bare-noon-clear+2y
  - winter-snow-noon-clear+2y
pairs:
  - [r9c0, r0c9]
seeds: [0]
scenes: [flat, 3d]
backend: local
workers: 2
