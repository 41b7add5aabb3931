# The six winter-snow, epoch-0 runs of conditions-lockstep.yaml with the former default preset, `sift` (fusion on):
# what the `dense` preset contributes.
#   uasnav sweep docs/sweeps/snow-lockstep-sift.yaml --workers 2 --out results/sweep-snow-sift
mission: residential-block
mode: lockstep
conditions:
  seasons: [winter-snow]
  times_of_day: [morning, noon, evening]
  weather: [clear, haze]
pairs:
  - [r9c0, r0c9]
seeds: [0]
overrides: [vision.preset=sift]
backend: local
workers: 2
scenes: [flat]  # flown flat when published (missions default to 3d on procedural worlds since issue 14)
