"""Benchmark the drive: real-time factors and the camera frame cost.

    .venv/bin/python tools/bench_drive.py [--scenario S] [--sim-seconds T] [--record-full]

S is a scenario YAML file or a built-in scenario's name (default ``paper_route``;
:func:`minesim.scenario.load_scenario`). Prints:

* physics + IMU + odometry (+ ground truth), camera off: real-time factor of the
  simulation core (MineSimulation.step) and of the whole scripted drive loop (env,
  driver, roadway bookkeeping), over T simulated seconds of the scripted drive;
* one camera frame at 640x480: mean / median ms over 100 frames along the route;
* with --record-full: wall time of `minesim drive SCENARIO --record` (camera on) over
  the whole route, with its stage breakdown.

Exit status 0, or 1 with one ``error:`` line for an invalid scenario or route.
"""

from __future__ import annotations

import argparse
import statistics
import sys
import tempfile
import time
from pathlib import Path

import numpy as np

from minesim.driver import PurePursuitDriver
from minesim.errors import MinesimError
from minesim.runner import record_drive, run_drive
from minesim.scenario import load_scenario
from minesim.sim import MineSimulation


def bench_core(scenario, sim_seconds: float) -> None:
    sim = MineSimulation(scenario, camera=False)
    sim.reset(np.random.default_rng(0))
    driver = PurePursuitDriver(sim.centerline, scenario.vehicle.wheelbase_m, sim.ids.max_steer_rad)
    n = round(sim_seconds * 100)
    t0 = time.perf_counter()
    for _ in range(n):
        gt = sim.last_ground_truth
        v = gt.velocity_body_m_s[0]
        speed, steer = driver.command(gt.position_m[0], gt.position_m[1], gt.yaw_rad, v)
        sim.step(speed, steer)
    wall = time.perf_counter() - t0
    print(f"core (physics + IMU + odometry + GT, camera off): {sim_seconds / wall:6.1f}x real time")
    summary, _ = run_drive(scenario, camera=False, max_sim_time_s=sim_seconds)
    print(
        f"scripted drive loop via the env, camera off: {summary.real_time_factor:6.1f}x"
        " real time"
    )


def bench_camera(scenario) -> None:
    sim = MineSimulation(scenario, camera=True)
    sim.reset(np.random.default_rng(0))
    sim.render_camera()  # create the renderer
    times = []
    for i in range(100):
        sim.step(3.0, 0.05 * np.sin(i / 7))
        t0 = time.perf_counter()
        sim.render_camera()
        times.append(time.perf_counter() - t0)
    ms = [t * 1e3 for t in times]
    print(
        f"camera frame 640x480: mean {statistics.mean(ms):.1f} ms,"
        f" median {statistics.median(ms):.1f} ms"
    )


def bench_record(scenario) -> None:
    with tempfile.TemporaryDirectory() as tmp:
        t0 = time.perf_counter()
        summary = record_drive(scenario, Path(tmp) / "ds", camera=True)
        wall = time.perf_counter() - t0
    print(
        f"record whole route with camera: {wall:.1f} s wall for {summary.sim_time_s:.1f} s"
        f" simulated ({summary.distance_m:.0f} m, {summary.frames} frames),"
        f" drive loop {summary.wall_time_s:.1f} s, build {wall - summary.wall_time_s:.1f} s"
    )
    print(
        f"  min wall clearance {summary.min_wall_clearance_m:.3f} m at s = "
        f"{summary.min_wall_clearance_s_m:.0f} m;"
        f" steering violations {summary.steering_limit_violations}"
    )


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--scenario", default="paper_route",
                        help="a scenario YAML file or a built-in scenario's name")
    parser.add_argument("--sim-seconds", type=float, default=60.0)
    parser.add_argument("--record-full", action="store_true")
    args = parser.parse_args(argv)
    try:
        scenario = load_scenario(args.scenario)
    except MinesimError as err:
        print(f"error: {err}", file=sys.stderr)
        return 1
    print(f"scenario: {args.scenario}")
    bench_core(scenario, args.sim_seconds)
    bench_camera(scenario)
    if args.record_full:
        bench_record(scenario)
    return 0


if __name__ == "__main__":
    sys.exit(main())
