# The 3D scene sweep reduced to one time of day (noon) per season: 4 seasons x {clear, haze},
# the first part of conditions-3d-lockstep.yaml (same job ids: run that one into the same folder
# afterwards and these 8 are resumed, not flown again).
#   uasnav sweep docs/sweeps/conditions-3d-noon-lockstep.yaml --workers 2 --out results/sweep-3d-lockstep
mission: residential-block
mode: lockstep
conditions:
  seasons: [spring, summer, autumn, winter-snow]
  times_of_day: [noon]
  weather: [clear, haze]
pairs:
  - [r9c0, r0c9]
seeds: [0]
scenes: [3d]
backend: local
workers: 2
