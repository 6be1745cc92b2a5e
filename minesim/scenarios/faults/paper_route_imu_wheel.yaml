# A 5 s IMU dropout and a 20 m locked-wheel skid on the paper route. Tests 0 NaN from
# every method and ours' MaxAE <= 2 m: no IMU rows from t = 200 s to 205 s; from s = 1500 m
# to 1520 m the wheel-speed signal reads 0 while the vehicle moves (the lock is modelled in
# the ECU signal, see docs/simulator.md#faults).
extends: paper_route
name: paper_route_imu_wheel
description: >
  Paper route with a 5 s IMU dropout (200-205 s) and a 20 m locked-wheel skid (1500-1520 m).
faults:
  imu:
    dropout: [{from_s: 200.0, to_s: 205.0}]
  odometry:
    locked_wheel: [{from_m: 1500.0, to_m: 1520.0}]
