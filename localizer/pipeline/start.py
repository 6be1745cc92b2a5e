"""The start pose every method is reset to, and the one quaternion-to-heading formula.

Shared by the dataset folder, the rosbag2 reader and the online runner, so a start pose
read from any of them is the same floats.
"""

from __future__ import annotations

from typing import Any

import numpy as np

from localizer.types import PoseFix

# The surveyed start pose's uncertainty (1 cm, 0.1 deg): how the vehicle is put on the map.
START_COVARIANCE = np.diag([0.01**2, 0.01**2, np.radians(0.1) ** 2])


def yaw_from_quaternion(qx: Any, qy: Any, qz: Any, qw: Any) -> np.ndarray:
    """Heading (rotation about z) of body->map quaternions; one formula for every path."""
    qx, qy, qz, qw = (np.asarray(v, dtype=float) for v in (qx, qy, qz, qw))
    return np.arctan2(2.0 * (qw * qz + qx * qy), 1.0 - 2.0 * (qy * qy + qz * qz))


def start_fix(
    t_s: float, x_m: float, y_m: float, yaw_rad: float, covariance: np.ndarray | None = None
) -> PoseFix:
    """The initial pose every method starts from (default uncertainty: START_COVARIANCE,
    the surveyed start); ``covariance`` is 3×3 over (x [m], y [m], yaw [rad])."""
    cov = START_COVARIANCE.copy() if covariance is None else np.array(covariance, dtype=float)
    return PoseFix(t_s, float(x_m), float(y_m), float(yaw_rad), cov, "start")
