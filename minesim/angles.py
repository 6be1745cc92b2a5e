"""Planar angles: the one angle wrap of minesim."""

from __future__ import annotations

import numpy as np
from numpy.typing import ArrayLike, NDArray


def wrap_angle(angle_rad: ArrayLike) -> float | NDArray[np.float64]:
    """``angle_rad`` wrapped to [-pi, pi) [rad]: (a + pi) mod 2 pi - pi with the floor-mod
    of IEEE doubles (Python's ``%``). A scalar gives a float, an array an array of the same
    shape."""
    wrapped = (np.asarray(angle_rad, dtype=float) + np.pi) % (2.0 * np.pi) - np.pi
    return wrapped if wrapped.ndim else float(wrapped)
