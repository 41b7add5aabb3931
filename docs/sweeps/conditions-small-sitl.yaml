# The issue's condition sweep (4 seasons x 3 times of day x {clear, haze}) through the real path:
# the simulator as its own process, the agent through MAVSDK over UDP and the MJPEG camera
# stream, on a 3 x 3 block (4 steps, 140 m) in real time; two missions at once on 2 cores.
#   uasnav sweep docs/sweeps/conditions-small-sitl.yaml --out results/sweep-small-sitl
mission: residential-block
mode: sitl
conditions:
  seasons: [spring, summer, autumn, winter-snow]
  times_of_day: [morning, noon, evening]
  weather: [clear, haze]
pairs:
  - [r2c0, r0c2]
seeds: [0]
overrides:
  - "world_overrides={area_width_m: 120.0, area_height_m: 90.0, grid: {rows: 3, cols: 3}}"
  - "time_limit_s=300"
backend: local
workers: 2
scenes: [flat]  # flown flat when published (missions default to 3d on procedural worlds since issue 14)
