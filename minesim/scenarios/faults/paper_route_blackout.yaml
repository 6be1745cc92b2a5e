# A 200 m camera blackout on the paper route (dust on the lens, a failed camera): frames
# from s = 800 m to 1000 m are written black. Tests that every method survives without
# camera fixes and that ours is back within 1 m of truth within two signs after it.
extends: paper_route
name: paper_route_blackout
description: >
  Paper route with the camera black from s = 800 m to 1000 m.
faults:
  camera:
    blackout: [{from_m: 800.0, to_m: 1000.0}]
