# Missions where the map is older than the flight and of another season (issue 19): the summer
# orthophoto (reference) against flights 2 and 6 years later in autumn, spring and winter (the
# four catalog missions residential-block-{autumn-noon-2y, autumn-evening-6y, spring-morning-2y,
# winter-bare-noon-2y}), on the default world, lockstep, the mission defaults (the `dense` preset,
# its calibrated decision, fused evidence), in the flat and the 3D scene: 4 cells x 2 scenes x
# 2 seeds = 16 runs. The baseline that recognition must raise.
#   nice -n 10 uasnav sweep docs/sweeps/map-older-lockstep.yaml --workers 1 --out results/sweep-map-older
mission: residential-block
mode: lockstep
conditions:
  - autumn-noon-clear+2y
  - autumn-evening-clear+6y
  - spring-morning-clear+2y
  - winter-bare-noon-clear+2y
pairs:
  - [r9c0, r0c9]
seeds: [0, 1]
scenes: [flat, 3d]
backend: local
workers: 1
