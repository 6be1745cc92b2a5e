"""Shared test scenes for perception and the localizers: the vehicle camera, wall plates
in a straight roadway, their projection, synthetic frames with plates drawn in, a
scripted recognizer, and a constant-motion drive fed to a localizer.

Conventions as everywhere: map frame ENU, body x forward / y left / z up, camera frame
OpenCV (x right, y down, z forward); plate corners TL, TR, BR, BL as seen from the front.
Every random draw comes from the ``numpy.random.Generator`` passed in.
"""

from __future__ import annotations

import math
from collections.abc import Iterable, Sequence

import cv2
import numpy as np
from scipy.spatial.transform import Rotation

from localizer.map import Landmark, PriorMap
from localizer.perception.matching import PlanarPose, camera_pose_in_map
from localizer.perception.types import TextRead
from localizer.protocol import Localizer
from localizer.types import (
    CameraInfo,
    DrivableBoundary,
    FloatArray,
    ImuSample,
    OdometrySample,
    PoseEstimate,
    PoseFix,
)

WIDTH_PX, HEIGHT_PX = 640, 480
FOCAL_PX = 240.0 / math.tan(math.radians(22.5))  # 45 deg vertical field of view over 480 rows
K = np.array([[FOCAL_PX, 0.0, 319.5], [0.0, FOCAL_PX, 239.5], [0.0, 0.0, 1.0]])
# Camera axes in the body frame, level: z (optical axis) forward, x right, y down.
LEVEL_CAMERA_AXES = np.array([[0.0, 0.0, 1.0], [-1.0, 0.0, 0.0], [0.0, -1.0, 0.0]])


def _vehicle_T_body_cam() -> FloatArray:
    T = np.eye(4)
    T[:3, :3] = Rotation.from_euler("ZY", [0.0, math.radians(3.0)]).as_matrix() @ (
        LEVEL_CAMERA_AXES)
    T[:3, 3] = [4.05, 0.0, 2.0]
    return T


T_BODY_CAM = _vehicle_T_body_cam()  # 4.05 m ahead of the rear axle, 2 m up, 3 deg down
VEHICLE_CAMERA = CameraInfo(WIDTH_PX, HEIGHT_PX, K, T_BODY_CAM)
PLATE_HEIGHT_M = 0.3
ROADWAY_HALF_WIDTH_M = 2.6

YELLOW, BLUE, GREEN, WHITE = (235, 190, 25), (25, 70, 175), (0, 130, 70), (240, 240, 235)
BLACK = (15, 15, 15)
SUPERSAMPLE = 4


# ---------------------------------------------------------------------- plates and maps
def wall_plate(landmark_id: int, label: str, x_m: float, side: str, width_m: float = 1.14,
               height_m: float = 1.8, half_width_m: float = ROADWAY_HALF_WIDTH_M) -> Landmark:
    """A plate on the left (y > 0) or right wall of a roadway along +x, at ``x_m``, its
    centre ``height_m`` above the floor, facing into the roadway."""
    y = half_width_m if side == "left" else -half_width_m
    normal = [0.0, -1.0, 0.0] if side == "left" else [0.0, 1.0, 0.0]
    return Landmark(landmark_id, label, [x_m, y, height_m], normal, height_m, width_m,
                    PLATE_HEIGHT_M)


def straight_roadway_map(landmarks: Sequence[Landmark], length_m: float = 400.0,
                         half_width_m: float = ROADWAY_HALF_WIDTH_M,
                         extra_labels: Iterable[str] = ()) -> PriorMap:
    """The prior map of a straight roadway from x = 0 to ``length_m``: its landmarks, walls
    at y = +-``half_width_m`` and the dictionary of their labels (plus ``extra_labels``)."""
    xs = np.array([0.0, length_m])
    boundary = DrivableBoundary(np.column_stack([xs, [half_width_m] * 2]),
                                np.column_stack([xs, [-half_width_m] * 2]))
    labels = sorted({lm.label for lm in landmarks} | set(extra_labels))
    return PriorMap(tuple(landmarks), boundary, tuple(labels))


def project(landmark: Landmark, body: PlanarPose,
            camera: CameraInfo = VEHICLE_CAMERA) -> FloatArray:
    """(4, 2) pixels of the landmark's corners seen from a level body on the floor; NaN
    for a corner less than 0.1 m in front of the camera."""
    T_wc = camera_pose_in_map(body, camera)
    p_cam = (landmark.corners_m() - T_wc[:3, 3]) @ T_wc[:3, :3]
    uvw = p_cam @ camera.K.T
    uv = uvw[:, :2] / uvw[:, 2:3]
    uv[p_cam[:, 2] <= 0.1] = np.nan
    return uv


def in_image(uv: FloatArray, margin_px: float = 1.0, camera: CameraInfo = VEHICLE_CAMERA
             ) -> bool:
    """Whether every point lies ``margin_px`` or more inside the image (False for NaN)."""
    lo = margin_px
    hi = np.array([camera.width_px - 1.0 - margin_px, camera.height_px - 1.0 - margin_px])
    return bool(np.all((uv >= lo) & (uv <= hi)))


def plate_corners(distance_m: float, yaw_deg: float, width_m: float, lateral_m: float = 0.0,
                  roll_deg: float = 0.0, pitch_deg: float = 4.0, up_m: float = 0.05,
                  K_px: FloatArray = K) -> FloatArray:
    """(4, 2) image corners (TL, TR, BR, BL) of a plate ``distance_m`` ahead of the camera,
    turned ``yaw_deg`` about the vertical, seen through ``K_px``."""
    rot = Rotation.from_euler("zyx", [roll_deg, yaw_deg, pitch_deg], degrees=True).as_matrix()
    half = np.array([[-1, -1, 0], [1, -1, 0], [1, 1, 0], [-1, 1, 0]], float) * [
        width_m / 2, PLATE_HEIGHT_M / 2, 0.0]
    cam = half @ rot.T + [lateral_m, -up_m, distance_m]
    uv = cam @ K_px.T
    return uv[:, :2] / uv[:, 2:]


# ---------------------------------------------------------------------- frames
def wall(rng: np.random.Generator, level: float = 95.0,
         size: tuple[int, int] = (HEIGHT_PX, WIDTH_PX)) -> np.ndarray:
    """A shotcrete-grey wall (RGB uint8): smooth blotches, sensor noise, a darker top,
    mortar lines every ~40 px, a few rock-bolt plates (light squares with a dark nut)."""
    h, w = size
    blotch = cv2.resize(rng.normal(0.0, 1.0, (h // 20, w // 20)).astype(np.float32), (w, h),
                        interpolation=cv2.INTER_CUBIC)
    grey = (level + 8.0 * blotch) * np.linspace(0.6, 1.1, h, dtype=np.float32)[:, None]
    img = np.repeat(grey[..., None], 3, axis=2) * np.array([1.03, 1.0, 0.95], np.float32)
    img += rng.normal(0.0, 2.0, img.shape).astype(np.float32)
    for x in range(int(rng.integers(0, 40)), w, 41):
        img[:, x:x + 2] *= 0.8
    for y in range(int(rng.integers(0, 40)), h, 43):
        img[y:y + 2] *= 0.8
    for _ in range(5):
        x, y, s = int(rng.integers(20, w - 40)), int(rng.integers(20, h - 40)), 14
        img[y:y + s, x:x + s] = (150, 142, 128)
        cv2.circle(img, (x + s // 2, y + s // 2), 3, (60, 55, 50), -1)
    return np.clip(img, 0, 255).astype(np.uint8)


def plate_texture(text: str, background: tuple[int, int, int], ink: tuple[int, int, int],
                  width_m: float, px_per_m: float = 400.0) -> np.ndarray:
    """A plate face: background, a border line 4-9 % of the height in, centred text."""
    h, w = round(PLATE_HEIGHT_M * px_per_m), round(width_m * px_per_m)
    tex = np.full((h, w, 3), background, np.uint8)
    inset, line = round(0.04 * h), max(1, round(0.05 * h))
    # drawn inwards from the inset, as the simulator's textures are (Pillow's outline)
    tex[inset:h - inset, inset:w - inset] = ink
    tex[inset + line:h - inset - line, inset + line:w - inset - line] = background
    scale = 2.6
    (tw, th), _ = cv2.getTextSize(text, cv2.FONT_HERSHEY_SIMPLEX, scale, 9)
    scale *= min(1.0, 0.8 * (w - 4 * inset) / tw)
    (tw, th), _ = cv2.getTextSize(text, cv2.FONT_HERSHEY_SIMPLEX, scale, 9)
    cv2.putText(tex, text, ((w - tw) // 2, (h + th) // 2), cv2.FONT_HERSHEY_SIMPLEX, scale,
                ink, 9, cv2.LINE_AA)
    return tex


def paste(frame: np.ndarray, texture: np.ndarray, corners: FloatArray) -> np.ndarray:
    """Draw ``texture`` into ``frame`` (in place) so that its outer edges land exactly on
    ``corners``: supersampled, with an anti-aliased outline (the texture's own edge
    interpolated against transparency), then averaged down."""
    corners = np.asarray(corners, float)
    x0 = max(math.floor(corners[:, 0].min()) - 3, 0)
    y0 = max(math.floor(corners[:, 1].min()) - 3, 0)
    x1 = min(math.ceil(corners[:, 0].max()) + 4, frame.shape[1])
    y1 = min(math.ceil(corners[:, 1].max()) + 4, frame.shape[0])
    if x1 <= x0 or y1 <= y0:
        return frame
    s = SUPERSAMPLE
    big = cv2.resize(frame[y0:y1, x0:x1], ((x1 - x0) * s, (y1 - y0) * s),
                     interpolation=cv2.INTER_NEAREST).astype(np.float32)
    th, tw = texture.shape[:2]
    src = np.array([[-0.5, -0.5], [tw - 0.5, -0.5], [tw - 0.5, th - 0.5], [-0.5, th - 0.5]],
                   np.float32)
    dst = (((corners - [x0, y0]) + 0.5) * s - 0.5).astype(np.float32)
    warp = cv2.getPerspectiveTransform(src, dst)
    size = (big.shape[1], big.shape[0])
    face = cv2.warpPerspective(texture, warp, size, flags=cv2.INTER_LINEAR,
                               borderMode=cv2.BORDER_REPLICATE).astype(np.float32)
    alpha = cv2.warpPerspective(np.ones((th, tw), np.float32), warp, size,
                                flags=cv2.INTER_LINEAR, borderMode=cv2.BORDER_CONSTANT)[..., None]
    big = alpha * face + (1.0 - alpha) * big
    frame[y0:y1, x0:x1] = cv2.resize(np.clip(big, 0, 255).astype(np.uint8), (x1 - x0, y1 - y0),
                                     interpolation=cv2.INTER_AREA)
    return frame


def frame_with(plates: Sequence[tuple[str, tuple, tuple, float, FloatArray]], seed: int = 0,
               level: float = 95.0) -> np.ndarray:
    """A wall with each (text, background, ink, width_m, corners) plate drawn on it."""
    frame = wall(np.random.default_rng(seed), level)
    for text, background, ink, width_m, corners in plates:
        paste(frame, plate_texture(text, background, ink, width_m), corners)
    return frame


# ---------------------------------------------------------------------- recognizers
class ScriptedRecognizer:
    """A recognizer that reads what it is told: each crop as the read scripted for its
    plate's colour, as a real recognizer would read the plate drawn in that colour. A
    crop is blue where its median blue exceeds its median red, else yellow; a colour
    with no scripted read reads as ``TextRead("", 0.0)``. ``crops`` counts the crops it
    was given, so a test can tell that a plate was never read."""

    name = "scripted"

    def __init__(self, *, yellow: TextRead | None = None, blue: TextRead | None = None
                 ) -> None:
        self.yellow, self.blue = yellow, blue
        self.crops = 0

    def recognize(self, crops: Sequence[np.ndarray]) -> list[TextRead]:
        self.crops += len(crops)
        out = []
        for crop in crops:
            r, _, b = np.median(crop.reshape(-1, 3), axis=0)
            read = self.blue if b > r else self.yellow
            out.append(read if read is not None else TextRead("", 0.0))
        return out


# ---------------------------------------------------------------------- localizers
def pose_fix(x: float, y: float, theta: float, t: float = 0.0, sigma_xy: float = 0.05,
             sigma_theta: float = 0.01, source: str = "") -> PoseFix:
    """A fix with a diagonal covariance (``sigma_xy`` [m] per axis, ``sigma_theta`` [rad])."""
    cov = np.diag([sigma_xy**2, sigma_xy**2, sigma_theta**2])
    return PoseFix(t, x, y, theta, covariance=cov, source_id=source)


def drive_constant(localizer: Localizer, t0: float, steps: int, speed: float,
                   yaw_rate: float = 0.0, *, rate_hz: float = 100.0, wheelbase_m: float = 3.0,
                   gyro_bias: float = 0.0) -> list[PoseEstimate]:
    """Noise-free constant ``speed`` [m/s] and ``yaw_rate`` [rad/s] from ``t0``, gyro and
    steering consistent (bicycle model with ``wheelbase_m``), IMU and odometry at
    ``rate_hz``; the gyro reads ``gyro_bias`` on top. Every sample must be accepted. The
    estimate after each odometry sample."""
    steering = math.atan(wheelbase_m * yaw_rate / speed) if speed else 0.0
    dt = 1.0 / rate_hz
    out = []
    for k in range(1, steps + 1):
        t = t0 + k * dt
        imu = ImuSample(t, (0.0, 0.0, yaw_rate + gyro_bias), (0.0, speed * yaw_rate, 9.81))
        assert localizer.on_imu(imu), f"IMU sample at t={t} rejected"
        assert localizer.on_odometry(OdometrySample(t, speed, steering))
        out.append(localizer.estimate())
    return out


def feed(localizer: Localizer,
         events: Iterable[ImuSample | OdometrySample | PoseFix]) -> list[PoseEstimate]:
    """Hand a time-ordered event stream to ``localizer`` through its protocol; the estimate
    after each odometry sample."""
    out = []
    for event in events:
        if isinstance(event, ImuSample):
            localizer.on_imu(event)
        elif isinstance(event, OdometrySample):
            localizer.on_odometry(event)
            out.append(localizer.estimate())
        else:
            localizer.on_fix(event)
    return out
