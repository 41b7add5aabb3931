# The issue's sweep: 4 seasons x 3 times of day x {clear, haze} x epochs {0, 2, 6} on the default
# world, lockstep: 72 runs. An epoch of N years is the condition flown N years after the reference
# imagery (years of content change and another acquisition, docs/world.md "Epochs"); epoch 0 is
# the plain condition. Epoch mosaics are rendered on first use and cached in the world folder.
#   uasnav sweep docs/sweeps/conditions-lockstep.yaml --workers 2 --out results/sweep-lockstep
mission: residential-block
mode: lockstep
conditions:
  seasons: [spring, summer, autumn, winter-snow]
  times_of_day: [morning, noon, evening]
  weather: [clear, haze]
  epochs: [0, 2, 6]
pairs:
  - [r9c0, r0c9]
seeds: [0]
backend: local
workers: 2
scenes: [flat]  # flown flat when published (missions default to 3d on procedural worlds since issue 14)
