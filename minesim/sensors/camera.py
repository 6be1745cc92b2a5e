"""Camera geometry: intrinsics K (OpenCV), extrinsic T_body_cam, MuJoCo camera orientation.

Pure numpy/scipy, no MuJoCo. Frames (docs/simulator.md#frames):

* body: x forward, y left, z up (REP-103), origin at the rear-axle centre on the floor;
* camera (OpenCV): x right, y down, z forward (optical axis);
* MuJoCo camera: looks along -z with y up and x right, i.e. R_mj = R_cv diag(1, -1, -1).

``T_body_cam`` maps camera coordinates to body coordinates: p_body = T_body_cam @ p_cam.
Pixel convention: OpenCV's, pixel (0, 0) is the *centre* of the top-left pixel, so a
symmetric frustum (MuJoCo's) has its principal point at ((W - 1)/2, (H - 1)/2).
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
from numpy.typing import ArrayLike, NDArray
from scipy.spatial.transform import Rotation

from minesim.scenario import CameraConfig, VehicleConfig

FloatArray = NDArray[np.float64]

# Camera axes (x right, y down, z forward) expressed in the body frame, no yaw or pitch.
_R_BODY_CAM_LEVEL = np.array([[0.0, 0.0, 1.0], [-1.0, 0.0, 0.0], [0.0, -1.0, 0.0]])
# OpenCV camera axes -> MuJoCo camera axes (y and z flipped).
_CV_TO_MUJOCO = np.diag([1.0, -1.0, -1.0])
CAMERA_HEIGHT_DEFAULT_M = 2.0  # default mount height above the floor
CAMERA_AHEAD_OF_CHASSIS_M = 0.05  # default gap between the chassis front face and the lens


def camera_intrinsics(width_px: int, height_px: int, fovy_deg: float) -> FloatArray:
    """K of a pinhole with square pixels, vertical field of view ``fovy_deg`` spanning the
    full image height (MuJoCo's ``fovy``), principal point at the image centre."""
    if width_px < 1 or height_px < 1:
        raise ValueError(f"image size must be positive, got {width_px}x{height_px}")
    if not (0.0 < fovy_deg < 180.0):
        raise ValueError(f"fovy_deg must be in (0, 180), got {fovy_deg}")
    f = 0.5 * height_px / math.tan(math.radians(fovy_deg) / 2.0)
    return np.array(
        [[f, 0.0, (width_px - 1) / 2.0], [0.0, f, (height_px - 1) / 2.0], [0.0, 0.0, 1.0]]
    )


def rotation_body_cam(yaw_rad: float, pitch_rad: float) -> FloatArray:
    """R_body_cam of a camera looking forward, turned left by ``yaw_rad`` and down by
    ``pitch_rad``: R = Rz(yaw) Ry(pitch) R_level."""
    turn = Rotation.from_euler("ZY", [yaw_rad, pitch_rad]).as_matrix()
    return turn @ _R_BODY_CAM_LEVEL


def vehicle_front_x_m(vehicle: VehicleConfig) -> float:
    """x of the chassis front face in the body frame (equal overhangs front and rear)."""
    return vehicle.wheelbase_m + 0.5 * (vehicle.length_m - vehicle.wheelbase_m)


def camera_position_body_m(camera: CameraConfig, vehicle: VehicleConfig) -> FloatArray:
    """Optical centre in the body frame: the configured one, or centred just ahead of the
    chassis front at the default height."""
    if camera.position_body_m is not None:
        return np.array(camera.position_body_m, dtype=float)
    x = vehicle_front_x_m(vehicle) + CAMERA_AHEAD_OF_CHASSIS_M
    return np.array([x, 0.0, CAMERA_HEIGHT_DEFAULT_M])


def mujoco_camera_quat_wxyz(R_body_cam: ArrayLike) -> FloatArray:
    """Orientation (w, x, y, z) to give a MuJoCo camera on the body so that it looks along
    the OpenCV camera's +z with the OpenCV camera's -y up."""
    R_mj = np.asarray(R_body_cam, dtype=float) @ _CV_TO_MUJOCO
    return Rotation.from_matrix(R_mj).as_quat(scalar_first=True)


@dataclass(frozen=True, slots=True)
class PinholeCamera:
    """A calibrated camera on the vehicle: image size, K and T_body_cam."""

    width_px: int
    height_px: int
    fovy_deg: float  # vertical field of view [deg] (MuJoCo's fovy)
    K: FloatArray  # 3x3 intrinsics, OpenCV convention [px]
    T_body_cam: FloatArray  # 4x4, camera (OpenCV) -> body [m]

    def __post_init__(self) -> None:
        if np.shape(self.K) != (3, 3) or np.shape(self.T_body_cam) != (4, 4):
            raise ValueError("K must be 3x3 and T_body_cam 4x4")
        R = np.asarray(self.T_body_cam)[:3, :3]
        if not np.allclose(R @ R.T, np.eye(3), atol=1e-9) or np.linalg.det(R) < 0.0:
            raise ValueError("T_body_cam's rotation must be a proper rotation matrix")

    @property
    def T_cam_body(self) -> FloatArray:
        """Inverse extrinsic: body -> camera."""
        R = self.T_body_cam[:3, :3]
        t = self.T_body_cam[:3, 3]
        out = np.eye(4)
        out[:3, :3] = R.T
        out[:3, 3] = -R.T @ t
        return out

    @property
    def mujoco_quat_wxyz(self) -> FloatArray:
        """Orientation of the matching MuJoCo camera in the body frame."""
        return mujoco_camera_quat_wxyz(self.T_body_cam[:3, :3])

    def project_body_points(self, points_body_m: ArrayLike) -> tuple[FloatArray, FloatArray]:
        """Pixels (u, v) and depths z_cam [m] of body-frame points (shape (n, 3) or (3,)).

        Points behind the camera get depth <= 0 and meaningless pixels: check the depth.
        """
        p = np.atleast_2d(np.asarray(points_body_m, dtype=float))
        if p.shape[1] != 3:
            raise ValueError(f"points_body_m must have shape (n, 3), got {p.shape}")
        T = self.T_cam_body
        p_cam = p @ T[:3, :3].T + T[:3, 3]
        depth = p_cam[:, 2]
        with np.errstate(divide="ignore", invalid="ignore"):
            uvw = p_cam @ self.K.T
            uv = uvw[:, :2] / uvw[:, 2:3]
        return uv, depth


def camera_from_config(camera: CameraConfig, vehicle: VehicleConfig) -> PinholeCamera:
    """The vehicle's camera as configured in a scenario's ``sensors.camera`` section."""
    T = np.eye(4)
    T[:3, :3] = rotation_body_cam(math.radians(camera.yaw_deg), math.radians(camera.pitch_deg))
    T[:3, 3] = camera_position_body_m(camera, vehicle)
    return PinholeCamera(
        width_px=camera.width_px,
        height_px=camera.height_px,
        fovy_deg=camera.fovy_deg,
        K=camera_intrinsics(camera.width_px, camera.height_px, camera.fovy_deg),
        T_body_cam=T,
    )
