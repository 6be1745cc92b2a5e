# The CI-size regression sweep: the short route (about 300 m, 85 s of drive), 3 seeds x two
# IMU grades x two sign spacings = 12 runs, the five methods. About 10 CPU-minutes
# (48 s a run; docs/sweeps.md has the sizing): about 5 minutes on 2 free cores.
#   minesim sweep sweeps/regression.yaml -o out/regression --workers 2
#   minesim sweep sweeps/regression.yaml -o out/regression_new --workers 2 \
#       --baseline out/regression --tolerance 0.10
# Fault entries (`faults: [...]`) become overridable here when the scenario model has them.
name: regression
scenarios: [short]
seeds: {start: 0, stop: 3}
overrides:
  sensors.imu.grade: [industrial_mems, automotive_mems]
  signs.mileage_spacing_m: [50.0, 200.0]   # the default, and signs four times as scarce
