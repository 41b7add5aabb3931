# The issue's sweep: 4 seasons x 3 times of day x {clear, haze} on the default world, sitl.
#   uasnav sweep docs/sweeps/conditions-sitl.yaml --workers 1 --out results/sweep-sitl
mission: residential-block
mode: sitl
conditions:
  seasons: [spring, summer, autumn, winter-snow]
  times_of_day: [morning, noon, evening]
  weather: [clear, haze]
pairs:
  - [r9c0, r0c9]
seeds: [0]
backend: local
workers: 1
scenes: [flat]  # flown flat when published (missions default to 3d on procedural worlds since issue 14)
