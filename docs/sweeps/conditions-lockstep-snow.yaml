# The winter-snow part of conditions-lockstep.yaml: 3 times of day x {clear, haze} x epochs {0, 2, 6},
# 18 runs (snow is where recognition was weakest). The job ids are those of the full sweep: run
# conditions-lockstep.yaml into the same folder afterwards and these 18 are resumed, not flown again.
#   uasnav sweep docs/sweeps/conditions-lockstep-snow.yaml --workers 2 --out results/sweep-lockstep
mission: residential-block
mode: lockstep
conditions:
  seasons: [winter-snow]
  times_of_day: [morning, noon, evening]
  weather: [clear, haze]
  epochs: [0, 2, 6]
pairs:
  - [r9c0, r0c9]
seeds: [0]
backend: local
workers: 2
scenes: [flat]  # flown flat when published (missions default to 3d on procedural worlds since issue 14)
