"""The Ackermann-steered mining vehicle: MjSpec building, Ackermann kinematics, commands.

* :mod:`~minesim.vehicle.handles` — what a scenario does not set (VehicleDynamics) and
  what a build leaves in the spec (VehicleHandles, VehicleIds);
* :mod:`~minesim.vehicle.kinematics` — Ackermann angles and the electronic differential;
* :mod:`~minesim.vehicle.parts` — chassis, wheels, actuators, sensors, camera, headlamps;
* :mod:`~minesim.vehicle.build` — :func:`add_vehicle`, the parts in order;
* :mod:`~minesim.vehicle.control` — commands and the controller that ramps them;
* :mod:`~minesim.vehicle.proving_ground` — a flat test floor for the vehicle alone.

Body frame (docs/simulator.md#frames): x forward, y left, z up, origin at the **rear-axle
centre on the floor**. That is the point the bicycle model describes (x' = v cos phi,
y' = v sin phi, phi' = v tan(delta) / L with the wheelbase L: the nonholonomic motion
model of the seed paper's section 2.1, Eq. 2), the point whose speed the ECU reports (the
mean of the two rear wheels), and the pose the ground truth gives.

Build (:func:`add_vehicle`): a free-joint chassis (mass and inertia explicit; its visual
boxes do not collide), four wheels in frictional contact with the floor (drawn as
cylinders; by default each touches the floor through a sphere of the wheel radius, one
contact point under the axle, because MuJoCo's two rim-edge contacts of a collision
cylinder scrub in every turn: see VehicleDynamics.wheel_collision), a steering hinge on
each front wheel driven by a POSITION actuator to its own Ackermann angle, and VELOCITY
actuators on the two **rear** wheels only (rear-wheel drive with an electronic
differential: each rear wheel is driven at the speed of its own path radius). The front
wheels roll freely.

Known limit: while a wheel *spins* (full throttle on a wet floor), MuJoCo's soft sliding
contact makes it hop, so the IMU shows vibration during violent wheel spin (the mean
acceleration stays right).

The floor decides friction: the world's floor geoms have ``priority=1`` and the wheels 0, so
MuJoCo takes the floor's friction and condim for every wheel contact. A floor patch of
friction 0.3 therefore makes the wheels really slip under hard acceleration.
"""

from minesim.vehicle.build import add_vehicle
from minesim.vehicle.control import VehicleController, apply_command
from minesim.vehicle.handles import WHEELS, VehicleDynamics, VehicleHandles, VehicleIds
from minesim.vehicle.kinematics import (
    ackermann_angles,
    bicycle_steering_from_wheels,
    rear_wheel_rates,
)
from minesim.vehicle.proving_ground import (
    add_proving_ground,
    build_proving_ground,
    place_vehicle,
    settle,
)

__all__ = [
    "WHEELS",
    "VehicleController",
    "VehicleDynamics",
    "VehicleHandles",
    "VehicleIds",
    "ackermann_angles",
    "add_proving_ground",
    "add_vehicle",
    "apply_command",
    "bicycle_steering_from_wheels",
    "build_proving_ground",
    "place_vehicle",
    "rear_wheel_rates",
    "settle",
]
