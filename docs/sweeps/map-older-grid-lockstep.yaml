# Issues 19 and 21: every season but the map's own (summer), every time of day, clear and haze,
# flown 2 and 6 years after the summer orthophoto (reference), on the default world, lockstep, the
# mission defaults (the `dense` preset, its calibrated decision, fused evidence, relocalising from
# higher up): 4 seasons x 3 times x 2 weathers x 2 epochs = 48 runs, flat scene, seed 0. With the 16
# runs of map-older-lockstep.yaml (flat and 3D, two seeds) the "map older than the flight" missions.
#   nice -n 5 uasnav sweep docs/sweeps/map-older-grid-lockstep.yaml --workers 2 --out results/sweep-map-older-grid
mission: residential-block
mode: lockstep
conditions:
  seasons: [autumn, spring, winter-bare, winter-snow]
  times_of_day: [morning, noon, evening]
  weather: [clear, haze]
  epochs: [2, 6]
pairs:
  - [r9c0, r0c9]
seeds: [0]
backend: local
workers: 2
scenes: [flat]
