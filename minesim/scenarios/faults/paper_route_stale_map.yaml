# Map out of date on the paper route: the survey (prior map) no longer matches the mine.
# Tests that no method's error jumps by more than 1 m at a stale sign and that ours keeps
# MaxAE <= 1.5 m: one plate moved 6 m along the wall, two plates gone that the map still
# has, and two neighbouring mileage plates swapped (each reads as the other, 50 m off).
extends: paper_route
name: paper_route_stale_map
description: >
  Paper route with a stale map: K0+600 moved 6 m, S1-09 and K1+350 removed, K1+650 and K1+700 swapped.
faults:
  map:
    moved_signs: [{sign: K0+600, along_m: 6.0, across_m: 0.0}]
    removed_signs: [{sign: S1-09}, {sign: K1+350}]
    swapped_texts: [{a: K1+650, b: K1+700}]
