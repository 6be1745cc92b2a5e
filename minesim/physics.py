"""The MuJoCo solver options of every minesim model, set in this one place.

:func:`set_physics_options` writes them into an ``MjSpec``. The vehicle
(:func:`minesim.vehicle.add_vehicle`) is tuned for them and sets them on whatever spec it
joins; the world (:func:`minesim.world.spec.build_spec`) sets them too, so a saved
``world.xml`` steps like the simulator's own model. The options:

* ``timestep`` = :data:`minesim.scenario.PHYSICS_TIMESTEP_S` (every sensor period is a
  whole number of physics steps; the scenario checks the sensor rates against it);
* ``integrator`` = implicitfast (implicit in the velocity-dependent forces: the drive
  servos' velocity gain and the joint damping);
* ``cone`` = elliptic (a tyre's sliding friction is the same in every direction of the
  contact plane).

Every other ``spec.option`` field keeps MuJoCo's default.
"""

from __future__ import annotations

import mujoco

from minesim.scenario import PHYSICS_TIMESTEP_S

INTEGRATOR = mujoco.mjtIntegrator.mjINT_IMPLICITFAST
FRICTION_CONE = mujoco.mjtCone.mjCONE_ELLIPTIC


def set_physics_options(spec: mujoco.MjSpec) -> None:
    """Set ``spec.option``'s timestep, integrator and friction cone to minesim's (see the
    module docstring). Idempotent; touches nothing else in the spec."""
    spec.option.timestep = PHYSICS_TIMESTEP_S
    spec.option.integrator = INTEGRATOR
    spec.option.cone = FRICTION_CONE
