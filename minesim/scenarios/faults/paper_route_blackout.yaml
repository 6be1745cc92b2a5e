# A 200 m camera blackout on the paper route (dust on the lens, a failed camera): frames
# from s = 800 m to 1000 m are written black. Tests that every method survives without
# camera fixes and that ours is back within 1 m of truth within two signs after it.
# The route, roadway and signs below are copied from ../paper_route.yaml (YAML has no
# include); only name, description and faults differ.
name: paper_route_blackout
description: >
  Paper route with the camera black from s = 800 m to 1000 m.
seed: 20260528
route:
  start: [61.0, 29.0]
  start_heading_deg: 72.84   # towards (170, 382)
  sample_spacing_m: 0.25
  segments:
    - {type: straight, length_m: 100.0}
    - {type: lane_change, offset_m: -3.5, length_m: 50.0, label: "Fig. 4 lateral lane change"}
    - {type: head_to, target: [170.0, 382.0], radius_m: 80.0, transition_m: 10.0}
    - {type: right_angle_turn, direction: right, angle_deg: 92.0, radius_m: 15.0,
       transition_m: 6.0, label: "Fig. 5 right-angle right turn"}
    - {type: straight, length_m: 150.0}
    - {type: segmented_turn, direction: left, total_angle_deg: 45.0, steps: 3, radius_m: 25.0,
       straight_m: 15.0, transition_m: 4.0, label: "Fig. 3 segmented left turn"}
    - {type: straight, length_m: 50.0}
    # Back to the line from (170, 382) to (1130, 40), 250 m before the double curve.
    - {type: head_to, target: [894.5, 123.9], radius_m: 60.0, transition_m: 10.0}
    - {type: head_to, target: [1130.0, 40.0], radius_m: 60.0, transition_m: 10.0}
    - {type: double_curve, direction: left, angle1_deg: 45.0, angle2_deg: 42.0, radius_m: 40.0,
       straight_m: 30.0, transition_m: 8.0}
    - {type: head_to, target: [1421.0, 722.0], radius_m: 80.0, transition_m: 10.0}
    - {type: reverse_curve, first_direction: left, angle1_deg: 30.0, angle2_deg: 14.0,
       radius_m: 60.0, straight_m: 10.0, transition_m: 8.0}
    - {type: head_to, target: [1425.0, 1003.0], radius_m: 80.0, transition_m: 10.0}
roadway:
  # Wet and muddy floor patches on straight stretches, where the wheels really slip.
  low_adhesion_zones:
    - {s_start_m: 460.0, s_end_m: 500.0, friction: 0.35}    # wet, after the right-angle turn
    - {s_start_m: 1900.0, s_end_m: 1960.0, friction: 0.45}  # mud on the long north-east leg
signs:
  # Besides the mileage markers and location codes placed every so often (signs section
  # defaults). All on straight stretches.
  extra:
    - {kind: junction, s_m: 345.0, text: "JUNCTION J1", side: right}
    - {kind: escape, s_m: 420.0, text: "ESCAPE EXIT 1", side: left}
    - {kind: equipment, s_m: 800.0, text: "PUMP P-03", side: right}
    - {kind: refuge, s_m: 1000.0, text: "REFUGE R1", side: left}
    - {kind: equipment, s_m: 1300.0, text: "TR-101", side: right}
    - {kind: junction, s_m: 1420.0, text: "JUNCTION J2", side: left}
    - {kind: escape, s_m: 1750.0, text: "ESCAPE EXIT 2", side: right}
    - {kind: refuge, s_m: 2050.0, text: "REFUGE R2", side: left}
    - {kind: equipment, s_m: 2150.0, text: "PUMP P-08", side: left}
    - {kind: location, s_m: 2400.0, text: "S1-06", side: right}
faults:
  camera:
    blackout: [{from_m: 800.0, to_m: 1000.0}]
