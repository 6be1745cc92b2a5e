# Timing faults on the paper route: IMU and odometry stamps jittered (2 ms), one message in
# a thousand written twice, one in a thousand swapped with its neighbour, and a 3 s gap of
# every sensor stream (camera included) from t = 300 s. Tests that stamps out of order are
# rejected and counted, never integrated backwards, and that nothing breaks on the gap.
extends: paper_route
name: paper_route_time
description: >
  Paper route with stamp jitter, duplicated and out-of-order messages, and a 3 s gap at 300 s.
faults:
  time:
    jitter: {sigma_ms: 2.0, streams: [imu, odometry]}
    duplicates: {rate: 0.001, streams: [imu, odometry]}
    out_of_order: {rate: 0.001, streams: [imu, odometry]}
    gap: [{from_s: 300.0, to_s: 303.0}]
