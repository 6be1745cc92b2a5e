"""Benchmark: the CAN localizer on a synthetic 2 km corridor drive, on one CPU core.

    .venv/bin/python tools/bench_can.py [--seed S] [--seeds N] [--length M]

Prints the grid and the network update rate, ms per network update (isolated, median), the
whole localizer's real-time factor for 100 Hz IMU + odometry with fixes every 50 m, and the
accuracy (MaxAE, MeanAE, heading MeanAE) against ground truth.
"""

from __future__ import annotations

import os
import sys

# One core: no BLAS/OpenMP threads (and pinned to a single CPU in main()).
os.environ.setdefault("OMP_NUM_THREADS", "1")
os.environ.setdefault("OPENBLAS_NUM_THREADS", "1")
os.environ.setdefault("MKL_NUM_THREADS", "1")

import argparse
import math
import statistics
import time

import numpy as np

from localizer.core.can_localizer import CanLocalizer
from localizer.core.hd_cells import preferred_directions
from localizer.core.params import PoseCellParams
from localizer.core.pose_cells import PoseCellNetwork
from localizer.testing.synthetic import (
    SyntheticDrive,
    SyntheticDriveParams,
    generate_corridor_drive,
)
from localizer.types import ImuSample, OdometrySample, wrap_angle


def _pin_to_one_core() -> str:
    if hasattr(os, "sched_setaffinity"):
        cpu = min(os.sched_getaffinity(0))
        os.sched_setaffinity(0, {cpu})
        return f"pinned to CPU {cpu}"
    return "not pinned (no sched_setaffinity)"


def _network_step_ms(drive: SyntheticDrive, repeats: int = 2000) -> float:
    net = PoseCellNetwork(PoseCellParams(), drive.boundary)
    net.reset(float(drive.xy_m[0, 0]), float(drive.xy_m[0, 1]), float(drive.heading_rad[0]))
    hd = np.cos(drive.heading_rad[0] - preferred_directions(64))
    samples = []
    for _ in range(5):
        t0 = time.perf_counter()
        for _ in range(repeats // 5):
            net.translate(0.02, 0.01, 1e-4)  # moving, so the window and raster really shift
            net.step(hd)
        samples.append((time.perf_counter() - t0) / (repeats // 5) * 1e3)
    return statistics.median(samples)


def _run(drive: SyntheticDrive) -> tuple[float, np.ndarray, CanLocalizer]:
    loc = CanLocalizer(boundary=drive.boundary, roadway=drive.roadway)
    loc.reset(drive.initial_fix())
    out = np.empty((drive.t_s.shape[0], 3))
    i = 0
    t0 = time.perf_counter()
    for event in drive.events():
        if isinstance(event, ImuSample):
            loc.on_imu(event)
        elif isinstance(event, OdometrySample):
            loc.on_odometry(event)
            e = loc.estimate()
            out[i] = e.x_m, e.y_m, e.theta_rad
            i += 1
        else:
            loc.on_fix(event)
    return time.perf_counter() - t0, out, loc


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--seed", type=int, default=1, help="first drive seed")
    parser.add_argument("--seeds", type=int, default=1, help="number of drives (seed, seed+1..)")
    parser.add_argument("--length", type=float, default=2000.0, help="drive length [m]")
    args = parser.parse_args(argv)
    print(_pin_to_one_core())
    pc = PoseCellParams()
    print(f"grid: {pc.n_xy} x {pc.n_xy} x {pc.n_theta} cells = {pc.n_xy**2 * pc.n_theta}"
          f" ({pc.cell_size_m} m, {math.degrees(pc.theta_cell_rad):.1f} deg per cell;"
          f" window {pc.n_xy * pc.cell_size_m:.1f} m)")
    print(f"network update rate: {1.0 / pc.tau_s:.0f} Hz (tau = {pc.tau_s} s);"
          " input rate: 100 Hz IMU + 100 Hz odometry")
    params = SyntheticDriveParams(length_m=args.length)
    for seed in range(args.seed, args.seed + args.seeds):
        drive = generate_corridor_drive(params, np.random.default_rng(seed))
        step_ms = _network_step_ms(drive)
        wall, est, loc = _run(drive)
        duration = float(drive.t_s[-1] - drive.t_s[0])
        err = np.hypot(*(est[:, :2] - drive.xy_m).T)
        heading = np.degrees(np.abs(wrap_angle(est[:, 2] - drive.heading_rad)))
        print(f"seed {seed}: {drive.distance_m[-1]:.0f} m in {duration:.1f} s of data,"
              f" {len(drive.fixes)} fixes, slipping {100 * drive.slipping.mean():.1f} % of samples")
        print(f"  network update: {step_ms:.3f} ms (isolated, median)")
        print(f"  localizer: {wall:.2f} s wall = {wall / duration * 1e3:.2f} ms per second of"
              f" data -> {duration / wall:.1f}x real time")
        print(f"  MaxAE {err.max():.3f} m  MeanAE {err.mean():.3f} m  heading MeanAE"
              f" {heading.mean():.3f} deg  learned odometry scale {loc.odometry_scale:.5f}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
