# The six winter-snow, epoch-0 runs of conditions-lockstep.yaml with per-frame decisions (fusion off):
# what the fused evidence contributes where per-frame recognition is weakest.
#   uasnav sweep docs/sweeps/snow-lockstep-per-frame.yaml --workers 2 --out results/sweep-snow-per-frame
mission: residential-block
mode: lockstep
conditions:
  seasons: [winter-snow]
  times_of_day: [morning, noon, evening]
  weather: [clear, haze]
pairs:
  - [r9c0, r0c9]
seeds: [0]
overrides: [vision.fusion=false]
backend: local
workers: 2
scenes: [flat]  # flown flat when published (missions default to 3d on procedural worlds since issue 14)
