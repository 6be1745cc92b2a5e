"""Seeded sweeps: many record + localize runs (scenarios x seeds x override grid), on a
local process pool or a Ray cluster, aggregated into summary.csv and report.md, with a
regression gate against a baseline sweep (docs/sweeps.md).

Modules: ``spec`` (the sweep file), ``plan`` (runs and their ids), ``jobs`` (one run),
``executors`` (LocalPool, RayExecutor), ``aggregate`` (summary.csv, report.md),
``compare`` (the gate), ``runner`` (run_sweep).
"""
