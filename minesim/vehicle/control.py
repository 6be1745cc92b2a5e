"""Commands: a (speed, steering) command turned into actuator targets, and a controller
that ramps them."""

from __future__ import annotations

import math

import mujoco

from minesim.vehicle.handles import VehicleDynamics, VehicleHandles, VehicleIds
from minesim.vehicle.kinematics import ackermann_angles, rear_wheel_rates


def apply_command(
    model: mujoco.MjModel,
    data: mujoco.MjData,
    vehicle: VehicleHandles | VehicleIds,
    speed_m_s: float,
    steer_rad: float,
) -> tuple[float, float]:
    """Set the actuator targets for a bicycle command: rear-axle speed [m/s] (negative =
    reverse) and steering angle [rad] (positive = left). Both are clipped to the vehicle's
    limits; returns the (speed, steering) actually commanded. No rate limits (see
    VehicleController). Raises ValueError on a non-finite command."""
    if not (math.isfinite(speed_m_s) and math.isfinite(steer_rad)):
        raise ValueError(f"command must be finite, got speed {speed_m_s}, steering {steer_rad}")
    ids = vehicle.resolve(model) if isinstance(vehicle, VehicleHandles) else vehicle
    speed = min(max(speed_m_s, -ids.max_speed_m_s), ids.max_speed_m_s)
    steer = min(max(steer_rad, -ids.max_steer_rad), ids.max_steer_rad)
    left, right = ackermann_angles(steer, ids.wheelbase_m, ids.track_m)
    rate_left, rate_right = rear_wheel_rates(
        speed, steer, ids.wheelbase_m, ids.track_m, ids.wheel_radius_m
    )
    ctrl = data.ctrl
    ctrl[ids.steer_actuators[0]] = left
    ctrl[ids.steer_actuators[1]] = right
    ctrl[ids.drive_actuators[0]] = rate_left
    ctrl[ids.drive_actuators[1]] = rate_right
    return speed, steer


class VehicleController:
    """apply_command with the driver's command rates limited, like a real drive ECU:
    commanded speed changes at most ``max_accel_m_s2``, steering at most
    ``max_steer_rate_rad_s`` (None = unlimited). Holds the last command; reset() forgets it.
    """

    def __init__(
        self,
        model: mujoco.MjModel,
        handles: VehicleHandles,
        dynamics: VehicleDynamics | None = None,
        *,
        limit_rates: bool = True,
    ) -> None:
        dyn = VehicleDynamics() if dynamics is None else dynamics
        self.ids = handles.resolve(model)
        self._model = model
        self.max_accel_m_s2 = dyn.max_accel_m_s2 if limit_rates else math.inf
        self.max_steer_rate_rad_s = dyn.max_steer_rate_rad_s if limit_rates else math.inf
        self.speed_m_s = 0.0
        self.steer_rad = 0.0

    def reset(self, speed_m_s: float = 0.0, steer_rad: float = 0.0) -> None:
        """Forget the command history (at an env reset)."""
        self.speed_m_s = float(speed_m_s)
        self.steer_rad = float(steer_rad)

    def apply(
        self, data: mujoco.MjData, speed_m_s: float, steer_rad: float, dt_s: float
    ) -> tuple[float, float]:
        """Move the command towards (speed, steering) by at most the rate limits over
        ``dt_s`` seconds and apply it. Returns the (speed, steering) applied."""
        if not (math.isfinite(dt_s) and dt_s >= 0.0):
            raise ValueError(f"dt_s must be >= 0, got {dt_s}")
        if not (math.isfinite(speed_m_s) and math.isfinite(steer_rad)):
            raise ValueError(f"command must be finite, got speed {speed_m_s}, steering {steer_rad}")
        dv = self.max_accel_m_s2 * dt_s
        ds = self.max_steer_rate_rad_s * dt_s
        # Plain float clamps, not numpy: this runs every control period.
        speed = self.speed_m_s + min(max(speed_m_s - self.speed_m_s, -dv), dv)
        steer = self.steer_rad + min(max(steer_rad - self.steer_rad, -ds), ds)
        self.speed_m_s, self.steer_rad = apply_command(self._model, data, self.ids, speed, steer)
        return self.speed_m_s, self.steer_rad


