"""What each fault of a recording does to the localizer's input streams (docs/faults.md,
the simulator/localizer contract), applied to a synthetic drive's event stream.

Each effect maps a delivery-ordered list of ``ImuSample`` / ``OdometrySample`` /
``PoseFix`` events to the faulty list, exactly as the contract says the recorded data
changes: a dropout removes that stream's samples inside the window, a stuck reading repeats
the last value, a jittered stamp may go backwards while the order stays as written, and so
on. Camera faults reach the methods only as fixes that are missing (blackout, glare, dust,
mud: no plate read) or wrong (a moved sign: a fix off by the move; swapped or duplicated
texts: a fix from another sign's mapped pose). Random choices come from the generator
passed in.
"""

from __future__ import annotations

import dataclasses
import math
from collections.abc import Callable, Sequence

import numpy as np

from localizer.types import ImuSample, OdometrySample, PoseFix

Event = ImuSample | OdometrySample | PoseFix
Events = list[Event]


def _inside(t: float, window: tuple[float, float]) -> bool:
    return window[0] <= t <= window[1]


# ---------------------------------------------------------------------- IMU
def imu_dropout(events: Sequence[Event], window: tuple[float, float]) -> Events:
    """No IMU samples inside the window."""
    return [e for e in events if not (isinstance(e, ImuSample) and _inside(e.t_s, window))]


def imu_spikes(events: Sequence[Event], window: tuple[float, float], rng: np.random.Generator,
               rate: float, gyro_rad_s: float, accel_m_s2: float) -> Events:
    """Isolated samples (each with probability ``rate``) with a large value added: the
    gyro z by +-``gyro_rad_s``, the accelerometer x by +-``accel_m_s2``."""
    out: Events = []
    for e in events:
        if isinstance(e, ImuSample) and _inside(e.t_s, window) and rng.random() < rate:
            sign = rng.choice((-1.0, 1.0))
            g, a = e.gyro_rad_s, e.accel_m_s2
            e = ImuSample(e.t_s, (g[0], g[1], g[2] + sign * gyro_rad_s),
                          (a[0] + sign * accel_m_s2, a[1], a[2]))
        out.append(e)
    return out


def imu_saturation(events: Sequence[Event], window: tuple[float, float], gyro_limit: float,
                   accel_limit: float) -> Events:
    """Readings clipped at +-limits (every axis)."""
    def clip(v: tuple[float, ...], lim: float) -> tuple[float, float, float]:
        a, b, c = (min(max(x, -lim), lim) for x in v)
        return (a, b, c)

    return [ImuSample(e.t_s, clip(e.gyro_rad_s, gyro_limit), clip(e.accel_m_s2, accel_limit))
            if isinstance(e, ImuSample) and _inside(e.t_s, window) else e for e in events]


def imu_stuck_axis(events: Sequence[Event], window: tuple[float, float], axis: int = 2,
                   gyro: bool = True) -> Events:
    """One axis (of the gyro, else the accelerometer) repeats its last value before the
    window for the whole window."""
    out: Events = []
    held: float | None = None
    for e in events:
        if isinstance(e, ImuSample):
            vec = list(e.gyro_rad_s if gyro else e.accel_m_s2)
            if _inside(e.t_s, window):
                if held is None:
                    held = vec[axis]
                vec[axis] = held
                v3 = (vec[0], vec[1], vec[2])
                e = ImuSample(e.t_s, v3, e.accel_m_s2) if gyro else ImuSample(
                    e.t_s, e.gyro_rad_s, v3)
            elif e.t_s < window[0]:
                held = vec[axis]
        out.append(e)
    return out


def imu_bias_step(events: Sequence[Event], t_start: float, gyro_z_rad_s: float,
                  accel_x_m_s2: float = 0.0) -> Events:
    """A constant added to gyro z (and accelerometer x) from ``t_start`` on."""
    return [ImuSample(e.t_s, (e.gyro_rad_s[0], e.gyro_rad_s[1], e.gyro_rad_s[2] + gyro_z_rad_s),
                      (e.accel_m_s2[0] + accel_x_m_s2, e.accel_m_s2[1], e.accel_m_s2[2]))
            if isinstance(e, ImuSample) and e.t_s >= t_start else e for e in events]


# ---------------------------------------------------------------------- odometry
def _map_odometry(events: Sequence[Event], fn: Callable[[OdometrySample], OdometrySample | None]
                  ) -> Events:
    out: Events = []
    for e in events:
        if isinstance(e, OdometrySample):
            mapped = fn(e)
            if mapped is not None:
                out.append(mapped)
        else:
            out.append(e)
    return out


def odometry_locked_wheel(events: Sequence[Event], window: tuple[float, float]) -> Events:
    """The wheels locked, skidding: the wheel speed reads 0 inside the window while the
    vehicle moves (the steering reading is unchanged)."""
    return _map_odometry(events, lambda e: dataclasses.replace(e, speed_m_s=0.0)
                         if _inside(e.t_s, window) else e)


def odometry_dropout(events: Sequence[Event], window: tuple[float, float]) -> Events:
    """No odometry samples inside the window."""
    return _map_odometry(events, lambda e: None if _inside(e.t_s, window) else e)


def odometry_stuck(events: Sequence[Event], window: tuple[float, float]) -> Events:
    """The reading (speed and steering) repeats its last value before the window."""
    held: list[OdometrySample] = []

    def fn(e: OdometrySample) -> OdometrySample:
        if e.t_s < window[0]:
            held[:] = [e]
        elif _inside(e.t_s, window) and held:
            return OdometrySample(e.t_s, held[0].speed_m_s, held[0].steering_rad)
        return e

    return _map_odometry(events, fn)


def odometry_wheel_radius(events: Sequence[Event], t_start: float, scale: float) -> Events:
    """The wheel speed scaled by ``scale`` from ``t_start`` on (a tyre swap)."""
    return _map_odometry(events, lambda e: dataclasses.replace(e, speed_m_s=e.speed_m_s * scale)
                         if e.t_s >= t_start else e)


def odometry_steering_offset(events: Sequence[Event], t_start: float, offset_rad: float
                             ) -> Events:
    """A constant added to the steering angle from ``t_start`` on."""
    return _map_odometry(events, lambda e: dataclasses.replace(
        e, steering_rad=e.steering_rad + offset_rad) if e.t_s >= t_start else e)


# ---------------------------------------------------------------------- time
def _restamp(e: Event, t: float) -> Event:
    return dataclasses.replace(e, t_s=t)


def time_jitter(events: Sequence[Event], rng: np.random.Generator, sigma_s: float,
                window: tuple[float, float] = (-math.inf, math.inf)) -> Events:
    """Every IMU and odometry stamp perturbed by N(0, sigma) inside the window; the order
    stays as written, so a stamp may go backwards."""
    return [_restamp(e, e.t_s + float(rng.normal(0.0, sigma_s)))
            if not isinstance(e, PoseFix) and _inside(e.t_s, window) else e for e in events]


def time_duplicates(events: Sequence[Event], rng: np.random.Generator, rate: float,
                    window: tuple[float, float] = (-math.inf, math.inf)) -> Events:
    """Some IMU / odometry messages (each with probability ``rate``) delivered twice."""
    out: Events = []
    for e in events:
        out.append(e)
        if not isinstance(e, PoseFix) and _inside(e.t_s, window) and rng.random() < rate:
            out.append(e)
    return out


def time_out_of_order(events: Sequence[Event], rng: np.random.Generator, rate: float,
                      window: tuple[float, float] = (-math.inf, math.inf)) -> Events:
    """Some adjacent messages of one stream swapped (each pair with probability ``rate``):
    the later one is delivered first."""
    out = list(events)
    for kind in (ImuSample, OdometrySample):
        idx = [i for i, e in enumerate(out) if isinstance(e, kind) and _inside(e.t_s, window)]
        k = 0
        while k + 1 < len(idx):
            if rng.random() < rate:
                i, j = idx[k], idx[k + 1]
                out[i], out[j] = out[j], out[i]
                k += 2
            else:
                k += 1
    return out


def time_gap(events: Sequence[Event], window: tuple[float, float]) -> Events:
    """No message of any stream inside the window (fixes included: no frames)."""
    return [e for e in events if not _inside(e.t_s, window)]


# ---------------------------------------------------------------------- camera / map
def no_fixes(events: Sequence[Event], window: tuple[float, float]) -> Events:
    """No fix whose time is inside the window: a camera blackout, glare, dust, a plate
    unreadable under mud (nothing is read, so nothing is fixed)."""
    return [e for e in events if not (isinstance(e, PoseFix) and _inside(e.t_s, window))]


def moved_fix(events: Sequence[Event], index: int, along_m: float, across_m: float = 0.0
              ) -> Events:
    """Fix number ``index`` displaced by (along, across) in its own heading's frame: what
    a sign moved in the world but not in the map gives (the PnP pose is computed from the
    plate's mapped pose, so the vehicle appears displaced by the move)."""
    out: Events = []
    k = 0
    for e in events:
        if isinstance(e, PoseFix):
            if k == index:
                c, s = math.cos(e.theta_rad), math.sin(e.theta_rad)
                e = dataclasses.replace(e, x_m=e.x_m + c * along_m - s * across_m,
                                        y_m=e.y_m + s * along_m + c * across_m,
                                        source_id=f"{e.source_id} (moved)")
            k += 1
        out.append(e)
    return out


def swapped_fix(events: Sequence[Event], index: int, other: int) -> Events:
    """Fix number ``index`` carries fix ``other``'s pose (and it keeps its own time): what
    a swapped or duplicated text gives (the plate is taken for another mapped sign)."""
    fixes = [e for e in events if isinstance(e, PoseFix)]
    src = fixes[other]
    out: Events = []
    k = 0
    for e in events:
        if isinstance(e, PoseFix):
            if k == index:
                e = dataclasses.replace(e, x_m=src.x_m, y_m=src.y_m, theta_rad=src.theta_rad,
                                        source_id=f"{src.source_id} (swapped)")
            k += 1
        out.append(e)
    return out
