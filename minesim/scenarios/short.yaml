# A short roadway (about 300 m) with every maneuver type once: for tests and quick looks.
name: short
description: Every maneuver type once, about 300 m; for tests.
seed: 7
route:
  start: [0.0, 0.0]
  start_heading_deg: 0.0
  sample_spacing_m: 0.25
  segments:
    - {type: straight, length_m: 25.0}
    - {type: arc, radius_m: 30.0, angle_deg: 30.0, transition_m: 5.0}
    - {type: right_angle_turn, direction: right, radius_m: 12.0, transition_m: 4.0}
    - {type: lane_change, offset_m: 3.0, length_m: 30.0}
    - {type: segmented_turn, direction: left, total_angle_deg: 60.0, steps: 3, radius_m: 20.0,
       straight_m: 8.0, transition_m: 3.0}
    - {type: double_curve, direction: right, angle1_deg: 30.0, angle2_deg: 30.0, radius_m: 30.0,
       straight_m: 10.0, transition_m: 5.0}
    - {type: reverse_curve, first_direction: left, angle1_deg: 25.0, angle2_deg: 25.0,
       radius_m: 30.0, straight_m: 5.0, transition_m: 5.0}
    - {type: head_to, target: [250.0, -120.0], radius_m: 30.0, transition_m: 5.0}
