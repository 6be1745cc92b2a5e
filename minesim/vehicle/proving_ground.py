"""A flat test floor with the vehicle on it, for tests and benchmarks of the vehicle alone."""

from __future__ import annotations

import math

import mujoco

from minesim.scenario import SensorConfig, VehicleConfig
from minesim.vehicle.build import add_vehicle
from minesim.vehicle.control import apply_command
from minesim.vehicle.handles import VehicleDynamics, VehicleHandles, VehicleIds


def add_proving_ground(
    spec: mujoco.MjSpec,
    friction: float = 1.0,
    low_adhesion: tuple[tuple[float, float, float], ...] = (),
    *,
    x_range_m: tuple[float, float] = (-100.0, 400.0),
    half_width_m: float = 100.0,
) -> None:
    """A flat floor (top at z = 0) for vehicle tests and benchmarks, built like the world's
    floor: boxes with ``priority=1`` so their friction governs the wheel contacts.

    ``low_adhesion`` lists (x_start, x_end, friction) strips across the whole width; the
    floor between them has ``friction``. Strips must lie inside ``x_range_m`` and not overlap.
    """
    x0, x1 = x_range_m
    cuts = sorted(low_adhesion)
    pieces: list[tuple[float, float, float]] = []
    x = x0
    for a, b, mu in cuts:
        if not (x <= a < b <= x1):
            raise ValueError(
                f"low-adhesion strip ({a}, {b}) must lie in {x_range_m}, sorted and apart"
            )
        if a > x:
            pieces.append((x, a, friction))
        pieces.append((a, b, mu))
        x = b
    if x < x1:
        pieces.append((x, x1, friction))
    for i, (a, b, mu) in enumerate(pieces):
        if not (mu > 0.0):
            raise ValueError(f"friction must be > 0, got {mu}")
        spec.worldbody.add_geom(
            name=f"proving_ground/floor_{i}",
            type=mujoco.mjtGeom.mjGEOM_BOX,
            size=[0.5 * (b - a), half_width_m, 0.5],
            pos=[0.5 * (a + b), 0.0, -0.5],
            priority=1,
            condim=3,
            friction=[mu, 0.005, 0.0001],
            rgba=[0.3, 0.3, 0.32, 1.0] if mu == friction else [0.2, 0.25, 0.35, 1.0],
        )


def build_proving_ground(
    vehicle_cfg: VehicleConfig | None = None,
    sensors_cfg: SensorConfig | None = None,
    *,
    friction: float = 1.0,
    low_adhesion: tuple[tuple[float, float, float], ...] = (),
    start_xy: tuple[float, float] = (0.0, 0.0),
    start_heading_rad: float = 0.0,
    dynamics: VehicleDynamics | None = None,
) -> tuple[mujoco.MjModel, mujoco.MjData, VehicleHandles]:
    """The vehicle alone on a flat floor (see add_proving_ground), compiled, settled and
    with the clock at 0: for vehicle tests, benchmarks and quick experiments."""
    spec = mujoco.MjSpec()
    add_proving_ground(spec, friction, low_adhesion)
    spec.worldbody.add_light(name="proving_ground/sun", pos=[0.0, 0.0, 50.0], dir=[0.0, 0.0, -1.0])
    handles = add_vehicle(
        spec,
        VehicleConfig() if vehicle_cfg is None else vehicle_cfg,
        start_xy,
        start_heading_rad,
        sensors_cfg,
        dynamics,
    )
    model = spec.compile()
    data = mujoco.MjData(model)
    settle(model, data, handles)
    return model, data, handles


def settle(
    model: mujoco.MjModel,
    data: mujoco.MjData,
    vehicle: VehicleHandles | VehicleIds,
    duration_s: float = 0.5,
) -> None:
    """Hold the vehicle still (zero command) for ``duration_s`` so the tyres take their
    static load, then restart the clock at t = 0 and run mj_forward. Call after placing
    the vehicle, before the first sensor sample (else the first IMU samples show the
    landing)."""
    if not (math.isfinite(duration_s) and duration_s >= 0.0):
        raise ValueError(f"duration_s must be >= 0, got {duration_s}")
    apply_command(model, data, vehicle, 0.0, 0.0)
    mujoco.mj_forward(model, data)
    n_steps = round(duration_s / model.opt.timestep)
    if n_steps:
        mujoco.mj_step(model, data, n_steps)
    data.time = 0.0
    mujoco.mj_forward(model, data)


def place_vehicle(
    model: mujoco.MjModel,
    data: mujoco.MjData,
    handles: VehicleHandles,
    start_xy: tuple[float, float],
    start_heading_rad: float,
    *,
    start_z_m: float = 0.0,
) -> None:
    """Move the vehicle (at rest, wheels straight) to a new start pose in an existing
    model, e.g. at an env reset; follow with :func:`settle`. Clears the solver warm start
    too, so the same placement always gives the same state, bit for bit (other bodies'
    state is the caller's: ``mujoco.mj_resetData`` first for a full reset)."""
    if not all(math.isfinite(v) for v in (*start_xy, start_heading_rad, start_z_m)):
        raise ValueError(f"start pose must be finite, got {start_xy}, {start_heading_rad}")
    joint = mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_JOINT, handles.free_joint)
    if joint < 0:
        raise KeyError(f"model has no joint {handles.free_joint!r}")
    qadr, vadr = model.jnt_qposadr[joint], model.jnt_dofadr[joint]
    half = 0.5 * start_heading_rad
    data.qpos[qadr : qadr + 7] = [*start_xy, start_z_m, math.cos(half), 0.0, 0.0, math.sin(half)]
    data.qvel[vadr : vadr + 6] = 0.0
    for name in (*handles.steer_joints, *handles.wheel_joints):
        j = mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_JOINT, name)
        data.qpos[model.jnt_qposadr[j]] = 0.0
        data.qvel[model.jnt_dofadr[j]] = 0.0
    data.qacc_warmstart[:] = 0.0
    mujoco.mj_forward(model, data)
