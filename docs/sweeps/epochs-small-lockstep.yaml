# Epochs on the 3 x 3 block (4 steps, 140 m): summer noon, clear, today (epoch 0) and flown 6 years
# after the reference imagery (docs/world.md "Epochs"). Two runs: a quick check that an epoch flies.
#   uasnav sweep docs/sweeps/epochs-small-lockstep.yaml --out results/sweep-epochs-small
mission: residential-block
mode: lockstep
conditions:
  seasons: [summer]
  times_of_day: [noon]
  weather: [clear]
  epochs: [0, 6]
pairs:
  - [r2c0, r0c2]
seeds: [0]
overrides:
  - "world_overrides={area_width_m: 120.0, area_height_m: 90.0, grid: {rows: 3, cols: 3}}"
  - "time_limit_s=300"
backend: local
workers: 2
scenes: [flat]  # flown flat when published (missions default to 3d on procedural worlds since issue 14)
