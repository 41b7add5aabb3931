# The issue's sweep over the 3D scene (issue 14): 4 seasons x 3 times of day x {clear, haze} on the
# default world, lockstep, the camera seeing houses, trees and cars as geometry (EGL).
#   uasnav sweep docs/sweeps/conditions-3d-lockstep.yaml --workers 2 --out results/sweep-3d-lockstep
# scenes: [flat, 3d] flies every cell in both scenes (48 runs) for a same-code comparison.
mission: residential-block
mode: lockstep
conditions:
  seasons: [spring, summer, autumn, winter-snow]
  times_of_day: [morning, noon, evening]
  weather: [clear, haze]
pairs:
  - [r9c0, r0c9]
seeds: [0]
scenes: [3d]
backend: local
workers: 2
