# The issue's sweep: 4 seasons x 3 times of day x {clear, haze} on the default world, lockstep.
#   uasnav sweep docs/sweeps/conditions-lockstep.yaml --workers 2 --out results/sweep-lockstep
mission: residential-block
mode: lockstep
conditions:
  seasons: [spring, summer, autumn, winter-snow]
  times_of_day: [morning, noon, evening]
  weather: [clear, haze]
pairs:
  - [r9c0, r0c9]
seeds: [0]
backend: local
workers: 2
