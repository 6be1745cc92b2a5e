"""Benchmark: physics + IMU + odometry + ground truth, camera off, on a flat floor.

    .venv/bin/python tools/bench_physics.py [--seconds 120] [--strips 1] [--repeat 3]
    .venv/bin/python tools/bench_physics.py --fidelity

Drives the vehicle through a fixed pattern (accelerate, cruise at 5 m/s, weave through
left and right curves) with a SensorSuite polled at 100 Hz, exactly as an env would
(apply_command, then SensorSuite.advance: 5 physics steps, mj_forward, poll). Prints the
real-time factor (against ``RTF_TARGET``) and where a 10 ms tick goes. ``--strips N`` cuts
the floor into N boxes along the drive, as a long roadway's floor is, to show what
broad-phase collision with many floor geoms costs.

``--fidelity`` instead prints the physical figures the tests check: wheel-speed error on a
dry floor and under a full-throttle launch on dry and wet (friction 0.3) floor, the
turning radius at full lock against R_min, and the IMU chatter in a 20 m curve with sphere
(default) and cylinder wheel contacts.
"""

from __future__ import annotations

import argparse
import itertools
import math
import statistics
import sys
import time
from collections.abc import Callable

import mujoco
import numpy as np

from minesim.scenario import CameraConfig, OdometryConfig, SensorConfig, VehicleConfig
from minesim.sensors.messages import GroundTruthMessage, ImuMessage, OdometryMessage
from minesim.sensors.suite import SensorSuite
from minesim.vehicle import (
    VehicleDynamics,
    add_vehicle,
    apply_command,
    build_proving_ground,
    settle,
)

RTF_TARGET = 50.0  # the real-time factor the simulation core is to reach, camera off


def _command(t_s: float) -> tuple[float, float]:
    """Speed ramps to 5 m/s over 5 s, then the steering weaves +-8 deg with a 20 s period."""
    speed = min(5.0, t_s)
    steer = math.radians(8.0) * math.sin(2.0 * math.pi * t_s / 20.0) if t_s > 5.0 else 0.0
    return speed, steer


def _build(strips: int, length_m: float) -> tuple[mujoco.MjModel, mujoco.MjData, SensorSuite]:
    spec = mujoco.MjSpec()
    # Floor strips (priority 1, like the world's) along x; the weave stays within +-60 m.
    edges = np.linspace(-50.0, length_m, strips + 1)
    for i, (a, b) in enumerate(itertools.pairwise(edges)):
        spec.worldbody.add_geom(
            name=f"floor_{i}",
            type=mujoco.mjtGeom.mjGEOM_BOX,
            size=[0.5 * (b - a), 60.0, 0.5],
            pos=[0.5 * (a + b), 0.0, -0.5],
            priority=1,
            friction=[1.0, 0.005, 0.0001],
        )
    sensors = SensorConfig(camera=CameraConfig(enabled=False))
    vehicle = VehicleConfig()
    handles = add_vehicle(spec, vehicle, (0.0, 0.0), 0.0, sensors)
    model = spec.compile()
    data = mujoco.MjData(model)
    settle(model, data, handles)
    suite = SensorSuite(model, handles, vehicle, sensors, np.random.default_rng(0))
    suite.poll(model, data)
    return model, data, suite


def _run(strips: int, seconds: float) -> tuple[float, int, float, float]:
    model, data, suite = _build(strips, length_m=6.0 * seconds + 100.0)
    n_messages = 0
    contacts = 0
    iterations = 0
    ticks = 0
    t0 = time.perf_counter()
    while data.time < seconds:
        speed, steer = _command(data.time)
        apply_command(model, data, suite.ids, speed, steer)
        n_messages += len(suite.advance(model, data))
        contacts += data.ncon
        iterations += int(data.solver_niter[0])
        ticks += 1
    wall = time.perf_counter() - t0
    return data.time / wall, n_messages, contacts / ticks, iterations / ticks


def _breakdown(strips: int, n: int = 2000) -> dict[str, float]:
    """Microseconds per 10 ms tick spent in each part, measured in isolation."""
    model, data, suite = _build(strips, length_m=500.0)
    for _ in range(500):  # get moving first
        apply_command(model, data, suite.ids, 5.0, 0.05)
        suite.advance(model, data)

    def per_call(fn: Callable[[], object]) -> float:
        t0 = time.perf_counter()
        for _ in range(n):
            fn()
        return (time.perf_counter() - t0) / n * 1e6

    steps = suite.tick_steps

    def poll_all() -> None:
        suite._next = dict.fromkeys(suite._next, 0)  # force every stream due
        suite.poll(model, data)

    return {
        f"physics ({steps} steps)": per_call(lambda: mujoco.mj_step(model, data, steps)),
        "mj_forward": per_call(lambda: mujoco.mj_forward(model, data)),
        "sensors (poll: GT + IMU + odometry)": per_call(poll_all),
        "apply_command": per_call(lambda: apply_command(model, data, suite.ids, 5.0, 0.05)),
    }


# --------------------------------------------------------------------------- fidelity

_EXACT = SensorConfig(
    odometry=OdometryConfig(
        radius_scale_error_sigma=0.0,
        speed_noise_m_s=0.0,
        speed_quantum_m_s=0.0,
        steering_bias_sigma_rad=0.0,
        steering_noise_rad=0.0,
        steering_quantum_rad=0.0,
    ),
    camera=CameraConfig(enabled=False),
)


def _drive(
    start_x: float,
    commands: list[tuple[float, float, float]],
    dynamics: VehicleDynamics | None = None,
) -> list[tuple[GroundTruthMessage, ImuMessage, OdometryMessage]]:
    """Drive (speed, steering, seconds) segments from rest on a floor with a wet strip at
    x in [20, 200] m; returns (truth, imu, odometry) per 10 ms sample of the last segment."""
    vehicle = VehicleConfig()
    model, data, handles = build_proving_ground(
        vehicle,
        _EXACT,
        low_adhesion=((20.0, 200.0, 0.3),),
        start_xy=(start_x, 0.0),
        dynamics=dynamics,
    )
    suite = SensorSuite(model, handles, vehicle, _EXACT, np.random.default_rng(0))
    rows: list[tuple[GroundTruthMessage, ImuMessage, OdometryMessage]] = []
    for speed, steer, seconds in commands:
        rows = []
        end = data.time + seconds
        while data.time < end - 1e-9:
            apply_command(model, data, suite.ids, speed, steer)
            truth, imu, odometry = suite.advance(model, data)  # camera off: these three
            assert isinstance(truth, GroundTruthMessage) and isinstance(imu, ImuMessage)
            assert isinstance(odometry, OdometryMessage)
            rows.append((truth, imu, odometry))
    return rows


def _fidelity() -> None:
    r_min = VehicleConfig().min_turn_radius_m
    ramp = [(0.1 * (k + 1), 0.0, 0.1) for k in range(40)]
    rows = _drive(-90.0, [*ramp, (4.0, 0.0, 5.0)])
    err = [o.speed_m_s - t.velocity_body_m_s[0] for t, _, o in rows]
    print(
        f"dry floor, 4 m/s cruise: wheel-speed error mean {np.mean(err):+.4f} m/s, "
        f"max |error| {np.max(np.abs(err)):.4f} m/s"
    )
    for label, x in (("dry (friction 1.0)", -90.0), ("wet (friction 0.3)", 30.0)):
        rows = _drive(x, [(5.0, 0.0, 1.5)])
        slip = [o.speed_m_s - t.velocity_body_m_s[0] for t, _, o in rows]
        print(
            f"full-throttle launch to 5 m/s, {label}: wheel-speed error mean {np.mean(slip):.3f}"
            f" m/s, max {np.max(slip):.3f} m/s;"
            f" speed after 1.5 s {rows[-1][0].velocity_body_m_s[0]:.2f} m/s"
        )
    for sign in (1.0, -1.0):
        rows = _drive(-90.0, [(1.0, sign * 0.7, 3.0), (1.0, sign * 0.7, 30.0)])
        xy = np.array([t.position_m[:2] for t, _, _ in rows])
        A = np.c_[2.0 * xy, np.ones(len(xy))]
        (a, b, c), *_ = np.linalg.lstsq(A, (xy**2).sum(axis=1), rcond=None)
        dist = np.linalg.norm(xy - (a, b), axis=1)
        print(
            f"full lock {'left' if sign > 0 else 'right'} at 1 m/s: fitted radius"
            f" {math.sqrt(c + a * a + b * b):.4f} m, smallest {dist.min():.4f} m,"
            f" R_min {r_min:.4f} m"
        )
    for collision in ("sphere", "cylinder"):
        delta = math.atan(3.0 / 20.0)
        rows = _drive(  # the circle stays on the dry floor, x in [-75, -25] m
            -60.0,
            [(min(4.0, 0.5 * (k + 1)), 0.0, 0.5) for k in range(8)]
            + [(4.0, delta, 10.0), (4.0, delta, 15.0)],
            VehicleDynamics(wheel_collision=collision),
        )
        acc = np.array([i.accel_m_s2 for _, i, _ in rows])
        xy = np.array([t.position_m[:2] for t, _, _ in rows])
        A = np.c_[2.0 * xy, np.ones(len(xy))]
        (a, b, c), *_ = np.linalg.lstsq(A, (xy**2).sum(axis=1), rcond=None)
        print(
            f"R = 20 m curve at 4 m/s, {collision} wheel contacts: true accel std x/y/z"
            f" {acc[:, 0].std():.3f}/{acc[:, 1].std():.3f}/{acc[:, 2].std():.3f} m/s^2,"
            f" driven radius {math.sqrt(c + a * a + b * b):.2f} m"
        )


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--seconds", type=float, default=120.0, help="simulated seconds")
    parser.add_argument("--strips", type=int, default=1, help="floor boxes along the drive")
    parser.add_argument("--repeat", type=int, default=3)
    parser.add_argument("--fidelity", action="store_true", help="print physical figures instead")
    args = parser.parse_args(argv)
    if args.fidelity:
        _fidelity()
        return 0
    if args.seconds <= 5.0 or args.strips < 1 or args.repeat < 1:
        parser.error("need --seconds > 5, --strips >= 1, --repeat >= 1")

    results = [_run(args.strips, args.seconds) for _ in range(args.repeat)]
    rtf = statistics.median(r[0] for r in results)
    _, n_messages, contacts, iterations = results[0]
    print(
        f"physics + IMU + odometry + ground truth, camera off, {args.strips} floor box(es):"
        f" {args.seconds:.0f} s simulated, real-time factor {rtf:.1f}x"
        f" (median of {args.repeat}; runs {', '.join(f'{r[0]:.1f}' for r in results)});"
        f" target >= {RTF_TARGET:g}x -> {'OK' if rtf >= RTF_TARGET else 'SHORT'}"
    )
    print(
        f"  {n_messages} messages, {contacts:.1f} contacts and {iterations:.1f} solver"
        " iterations per tick (mean)"
    )
    print("  per 10 ms tick, each part alone [us]:")
    for name, us in _breakdown(args.strips).items():
        print(f"    {name:<38s} {us:7.1f}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
