# Issue 21: the snow runs flown 2 and 6 years after the map (season and years against the summer
# reference), which all failed with the fixed-threshold rule (docs/sweep-results.md, "The sweep over
# conditions and epochs": 0/12), flown again with the default preset's calibrated decision and the
# fused evidence of refused frames. 12 runs, flat scene, lockstep.
#   uasnav sweep docs/sweeps/snow-epochs-calibrated.yaml --workers 1 --out results/sweep-snow-epochs-calibrated
mission: residential-block
mode: lockstep
conditions:
  seasons: [winter-snow]
  times_of_day: [morning, noon, evening]
  weather: [clear, haze]
  epochs: [2, 6]
pairs:
  - [r9c0, r0c9]
seeds: [0]
backend: local
workers: 1
scenes: [flat]
