# The default uasnav world: the paper's 400 m x 300 m residential block (UASNAV environment),
# procedurally generated near the paper's area (Columbus, Ohio), 10 x 10 landmarks at 40 m x 30 m.
# The 60 m margin keeps every raw landmark tile (128 m x 72 m) and heading-rotated or jittered
# camera views of edge landmarks on the mosaic: 520 m x 420 m at 0.1 m/px = 5200 x 4200 px.
# Conditions: the reference ('satellite') epoch plus the ground conditions of the sweep
# (spring/summer/autumn/winter-snow x morning/noon/evening) and winter-bare, each clear and hazy;
# the hazy variants differ only in image space and share the clear variant's ground mosaic.
name: residential-block
seed: 0
origin_latitude_deg: 40.0
origin_longitude_deg: -83.02
origin_altitude_m: 220.0  # the ground there, m AMSL (DEFAULT_ORIGIN_ALTITUDE_M): the simulator's default home
area_width_m: 400.0
area_height_m: 300.0
margin_m: 60.0
gsd_m: 0.1
grid:
  rows: 10
  cols: 10
  spacing_east_m: 40.0
  spacing_north_m: 30.0
tiles:
  raw_size_px: [1280, 720]
  raw_footprint_m: [128.0, 72.0]
  match_size_px: [640, 480]
  match_footprint_m: [96.0, 72.0]
source:
  kind: procedural
mosaic_format: jpg
tile_format: jpg
jpeg_quality: 95
reference_condition: reference
conditions:
  - reference
  - spring-morning-clear
  - spring-morning-haze
  - spring-noon-clear
  - spring-noon-haze
  - spring-evening-clear
  - spring-evening-haze
  - summer-morning-clear
  - summer-morning-haze
  - summer-noon-clear
  - summer-noon-haze
  - summer-evening-clear
  - summer-evening-haze
  - autumn-morning-clear
  - autumn-morning-haze
  - autumn-noon-clear
  - autumn-noon-haze
  - autumn-evening-clear
  - autumn-evening-haze
  - winter-snow-morning-clear
  - winter-snow-morning-haze
  - winter-snow-noon-clear
  - winter-snow-noon-haze
  - winter-snow-evening-clear
  - winter-snow-evening-haze
  - winter-bare-morning-clear
  - winter-bare-morning-haze
  - winter-bare-noon-clear
  - winter-bare-noon-haze
  - winter-bare-evening-clear
  - winter-bare-evening-haze
