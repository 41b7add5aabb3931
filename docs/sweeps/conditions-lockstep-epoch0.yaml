# The epoch-0 part of conditions-lockstep.yaml: 4 seasons x 3 times of day x {clear, haze}, 24 runs
# (issue 12's aim: >= 23/24 reach the goal). The job ids are those of the full sweep: run
# conditions-lockstep.yaml into the same folder afterwards and these 24 are resumed, not flown again.
#   uasnav sweep docs/sweeps/conditions-lockstep-epoch0.yaml --workers 2 --out results/sweep-lockstep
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
scenes: [flat]  # flown flat when published (missions default to 3d on procedural worlds since issue 14)
