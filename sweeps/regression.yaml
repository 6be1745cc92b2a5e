# The CI-size regression sweep: the short route (about 300 m, 85 s of drive), 3 seeds x two
# IMU grades x (no fault, a fault pair) = 12 runs, the five methods. About 10 CPU-minutes
# (docs/sweeps.md has the sizing); on 2 workers about 6 minutes.
#   minesim sweep sweeps/regression.yaml -o out/regression --workers 2
#   minesim sweep sweeps/regression.yaml -o out/regression_new --workers 2 \
#       --baseline out/regression --tolerance 0.10
name: regression
scenarios: [short]
seeds: {start: 0, stop: 3}
overrides:
  sensors.imu.grade: [industrial_mems, automotive_mems]
  # A scenario's faults section (docs/simulator.md#faults), whole: none, or a 3 s IMU
  # dropout in the right-angle turn and a 10 m locked-wheel skid on the lane change.
  faults:
    - {}
    - imu: {dropout: [{from_s: 14.0, to_s: 17.0}]}
      odometry: {locked_wheel: [{from_m: 75.0, to_m: 85.0}]}
