"""Fault injection: the scenario's ``faults:`` section (:mod:`minesim.faults.config`),
resolved on the built route (:mod:`minesim.faults.plan`), applied to the world
(:mod:`minesim.faults.world`), the camera images (:mod:`minesim.faults.image`) and the
sensor messages (:mod:`minesim.faults.inject`). See docs/simulator.md#faults."""
