"""Ground truth of a rendered frame: where each plate is, how much of it shows, whether it
is readable; PaddleOCR label entries and rectified crops. numpy + OpenCV, no files.

Geometry is exact for the pinhole: corners are the plate's front-face corners
(:func:`minesim.signs.plate.plate_corners_world`, top-left, top-right, bottom-right,
bottom-left as read) projected with K; pixel (0, 0) is the centre of the top-left pixel
(OpenCV; MuJoCo's symmetric frustum agrees, see :mod:`minesim.sensors.camera`).

Visibility comes from the renderer's depth buffer: a pixel inside the projected plate
shows the plate unless the rendered depth is nearer than the plate's plane there by more
than a tolerance (a wall in a bend, a cable, another plate). The plate box's edges and
the wall behind lie *behind* its front plane, so they never count as occluders.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass
from functools import lru_cache

import cv2
import numpy as np
from numpy.typing import NDArray

from minesim.signs.model import Sign
from minesim.signs.plate import plate_corners_world, plate_frame
from minesim.signs.synth.params import SignSetParams
from minesim.signs.synth.views import CameraIntrinsics
from minesim.signs.synth.world import CameraView
from minesim.signs.texture import CAP_HEIGHT_FRACTION, text_width_m

FloatArray = NDArray[np.float64]
BoolArray = NDArray[np.bool_]

NEAR_M = 0.05  # plate parts nearer the camera plane than this are clipped away [m]
DEPTH_TOLERANCE_M = 0.01  # an occluder is this much nearer than the plate, at least [m]
DEPTH_TOLERANCE_PER_M = 4e-4  # ... plus this per metre of depth (depth-buffer precision)
MAX_RANGE_M = 80.0  # plates farther than this are not considered (beyond any fog end)
_COORD_LIMIT = 1e6  # projected coordinates are clamped to this before rasterizing [px]


@dataclass(frozen=True, slots=True, eq=False)
class PlateInView:
    """One plate's ground truth in one frame.

    ``corners_px`` are the projected corners (they may lie outside the image; they are
    meaningless when ``crosses_camera_plane``). ``in_frame_fraction`` is the share of the
    projected plate inside the image, ``unoccluded_fraction`` the share of its in-frame
    pixels that show it; ``region``/``visible`` are masks over ``bbox`` = (x0, y0, x1, y1)
    (end-exclusive) of those pixels.
    """

    sign: Sign
    corners_px: FloatArray
    corner_depth_m: FloatArray
    crosses_camera_plane: bool
    range_m: float
    bearing_deg: float  # horizontal angle of the camera off the plate normal, + to its right
    elevation_deg: float  # camera above (+) or below the plate centre, seen from the plate
    area_px: float  # projected plate area (inf when it crosses the camera plane)
    in_frame_fraction: float
    unoccluded_fraction: float
    visible_px: int
    height_px: float  # shorter of the two vertical edges
    width_px: float  # shorter of the two horizontal edges
    char_px: float  # inked text width per character
    bbox: tuple[int, int, int, int]
    region: BoolArray
    visible: BoolArray

    @property
    def visible_fraction(self) -> float:
        return self.in_frame_fraction * self.unoccluded_fraction

    @property
    def truncated(self) -> bool:
        return self.crosses_camera_plane or self.in_frame_fraction < 0.999

    @property
    def occluded(self) -> bool:
        return self.unoccluded_fraction < 0.98


@lru_cache(maxsize=4096)
def ink_fraction(text: str, width_m: float, height_m: float) -> float:
    """Share of the plate width the text's ink takes (the texture's layout)."""
    return min(1.0, text_width_m(text, CAP_HEIGHT_FRACTION * height_m) / width_m)


def _clip_near(points_cam: FloatArray, near: float) -> FloatArray:
    """The polygon cut to z >= near (Sutherland-Hodgman against one plane)."""
    out = []
    n = len(points_cam)
    for i in range(n):
        a, b = points_cam[i], points_cam[(i + 1) % n]
        a_in, b_in = a[2] >= near, b[2] >= near
        if a_in:
            out.append(a)
        if a_in != b_in:
            t = (near - a[2]) / (b[2] - a[2])
            out.append(a + t * (b - a))
    return np.array(out, dtype=float).reshape(-1, 3)


def _project(points_cam: FloatArray, K: FloatArray) -> FloatArray:
    uvw = points_cam @ K.T
    return uvw[:, :2] / uvw[:, 2:3]


def _inside_convex(poly: FloatArray, x0: int, y0: int, x1: int, y1: int) -> BoolArray:
    """Pixels of the box [x0, x1) x [y0, y1) whose centres lie inside the convex polygon
    (the rasterizer's rule: a pixel is drawn where its centre is covered)."""
    uu, vv = np.meshgrid(np.arange(x0, x1, dtype=float), np.arange(y0, y1, dtype=float))
    orientation = 1.0 if _signed_area(poly) >= 0.0 else -1.0
    inside = np.ones(uu.shape, dtype=bool)
    for a, b in zip(poly, np.roll(poly, -1, axis=0), strict=True):
        inside &= orientation * ((b[0] - a[0]) * (vv - a[1]) - (b[1] - a[1]) * (uu - a[0])) >= 0
    return inside


def _signed_area(poly: FloatArray) -> float:
    x, y = poly[:, 0], poly[:, 1]
    return 0.5 * float(np.dot(x, np.roll(y, -1)) - np.dot(np.roll(x, -1), y))


def _polygon_area(poly: FloatArray) -> float:
    x, y = poly[:, 0], poly[:, 1]
    return 0.5 * abs(float(np.dot(x, np.roll(y, -1)) - np.dot(np.roll(x, -1), y)))


def _area_in_image(poly: FloatArray, width: int, height: int) -> float:
    rect = np.array(
        [[-0.5, -0.5], [width - 0.5, -0.5], [width - 0.5, height - 0.5], [-0.5, height - 0.5]],
        dtype=np.float32,
    )
    clipped = np.clip(poly, -_COORD_LIMIT, _COORD_LIMIT).astype(np.float32)
    area, _ = cv2.intersectConvexConvex(clipped, rect)
    return max(float(area), 0.0)


def observe_plates(
    signs: Sequence[Sign],
    view: CameraView,
    camera: CameraIntrinsics,
    depth_m: NDArray[np.float32],
    max_range_m: float = MAX_RANGE_M,
) -> list[PlateInView]:
    """Every plate whose front face shows at least one pixel, in sign-id order."""
    K = camera.K
    w, h = camera.width_px, camera.height_px
    out = []
    if not signs:
        return out
    centres = np.array([s.center_m for s in signs], dtype=float)
    near = np.linalg.norm(centres - view.eye_m, axis=1) <= max_range_m
    for sign in sorted((s for s, ok in zip(signs, near, strict=True) if ok),
                       key=lambda s: s.id):
        centre = np.asarray(sign.center_m, dtype=float)
        to_eye = view.eye_m - centre
        right, up, normal = plate_frame(sign.normal)
        if float(to_eye @ normal) <= 0.0:
            continue  # the camera is behind the plate's face
        corners_cam = view.to_camera(plate_corners_world(sign))
        if np.all(corners_cam[:, 2] < NEAR_M):
            continue
        crosses = bool(np.any(corners_cam[:, 2] < NEAR_M))
        clipped = _clip_near(corners_cam, NEAR_M) if crosses else corners_cam
        if len(clipped) < 3:
            continue
        poly = np.clip(_project(clipped, K), -_COORD_LIMIT, _COORD_LIMIT)
        in_frame_area = _area_in_image(poly, w, h)
        if in_frame_area <= 0.0:
            continue
        # Rasterize only over the polygon's box within the image.
        x0 = max(0, math.floor(float(poly[:, 0].min())))
        y0 = max(0, math.floor(float(poly[:, 1].min())))
        x1 = min(w, math.ceil(float(poly[:, 0].max())) + 1)
        y1 = min(h, math.ceil(float(poly[:, 1].max())) + 1)
        if x1 <= x0 or y1 <= y0:
            continue
        region = _inside_convex(poly, x0, y0, x1, y1)
        if not region.any():
            continue
        # Depth of the plate's plane along each pixel's ray: n . X = n . c in camera frame.
        n_cam = view.R_world_cam.T @ normal
        d_cam = float(n_cam @ view.to_camera(centre[None, :])[0])
        uu, vv = np.meshgrid(np.arange(x0, x1, dtype=float), np.arange(y0, y1, dtype=float))
        rays_dot = (
            n_cam[0] * (uu - K[0, 2]) / K[0, 0] + n_cam[1] * (vv - K[1, 2]) / K[1, 1] + n_cam[2]
        )
        with np.errstate(divide="ignore", invalid="ignore"):
            plane_z = d_cam / rays_dot
        rendered = depth_m[y0:y1, x0:x1].astype(float)
        tolerance = DEPTH_TOLERANCE_M + DEPTH_TOLERANCE_PER_M * np.abs(plane_z)
        visible = region & np.isfinite(plane_z) & (rendered >= plane_z - tolerance)
        visible_px = int(visible.sum())
        if visible_px == 0:
            continue
        region_px = int(region.sum())
        corners_px = _project(corners_cam, K) if not crosses else np.full((4, 2), np.nan)
        area = _polygon_area(poly) if not crosses else math.inf
        in_frame = min(1.0, in_frame_area / area) if not crosses else 0.0
        if crosses:
            height_px = width_px = char_px = 0.0
        else:
            c = corners_px
            height_px = float(min(np.linalg.norm(c[0] - c[3]), np.linalg.norm(c[1] - c[2])))
            width_px = float(min(np.linalg.norm(c[0] - c[1]), np.linalg.norm(c[3] - c[2])))
            chars = max(len(sign.text), 1)
            char_px = width_px * ink_fraction(sign.text, sign.width_m, sign.height_m) / chars
        horizontal = math.hypot(float(to_eye @ right), float(to_eye @ normal))
        out.append(
            PlateInView(
                sign=sign,
                corners_px=corners_px,
                corner_depth_m=corners_cam[:, 2].copy(),
                crosses_camera_plane=crosses,
                range_m=float(np.linalg.norm(to_eye)),
                bearing_deg=math.degrees(math.atan2(float(to_eye @ right), float(to_eye @ normal))),
                elevation_deg=math.degrees(math.atan2(float(to_eye @ up), horizontal)),
                area_px=area,
                in_frame_fraction=in_frame,
                unoccluded_fraction=visible_px / max(region_px, 1),
                visible_px=visible_px,
                height_px=height_px,
                width_px=width_px,
                char_px=char_px,
                bbox=(x0, y0, x1, y1),
                region=region,
                visible=visible,
            )
        )
    return out


@lru_cache(maxsize=2048)
def _ink_masks(sign: Sign, height_px: int) -> tuple[NDArray[np.float32], NDArray[np.float32]]:
    """(ink, background) masks of the plate texture at ``height_px`` rows: pixels printed in
    the text colour (text and border line) and in the background colour."""
    from minesim.signs.texture import SIGN_STYLES, render_sign_texture

    texture = render_sign_texture(sign, px_per_m=height_px / sign.height_m).astype(np.float32)
    style = SIGN_STYLES[sign.kind]
    to_ink = np.linalg.norm(texture - np.array(style.text_rgb, np.float32), axis=-1)
    to_bg = np.linalg.norm(texture - np.array(style.background_rgb, np.float32), axis=-1)
    ink = (to_ink < 0.25 * (to_ink + to_bg)).astype(np.float32)
    background = (to_bg < 0.25 * (to_ink + to_bg)).astype(np.float32)
    return ink, background


TEXT_CONTRAST_TEXTURE_PX = 96  # plate-texture rows used to locate ink and background
_MIN_INK_PX = 6  # fewer pure-ink pixels in the image: strokes too thin, contrast 0
_MIN_BACKGROUND_PX = 12


def plate_contrast_dn(image: NDArray[np.floating], plate: PlateInView) -> float:
    """Text contrast [DN]: |median luminance of background - of ink| over the plate's
    visible pixels that are purely ink or purely background once warped into the image
    (an (H, W, 3) RGB image in 0-255). Blur, dust and darkness shrink it; strokes thinner
    than a pixel leave no pure-ink pixels (0)."""
    if plate.crosses_camera_plane:
        return 0.0
    ink, background = _ink_masks(plate.sign, TEXT_CONTRAST_TEXTURE_PX)
    h_tex, w_tex = ink.shape
    H = plate_homography(plate, w_tex, h_tex)
    x0, y0, x1, y1 = plate.bbox
    shift = np.array([[1.0, 0.0, -x0], [0.0, 1.0, -y0], [0.0, 0.0, 1.0]])
    size = (x1 - x0, y1 - y0)
    ink_img = cv2.warpPerspective(ink, shift @ H, size, flags=cv2.INTER_AREA)
    bg_img = cv2.warpPerspective(background, shift @ H, size, flags=cv2.INTER_AREA)
    inner = cv2.erode(plate.visible.astype(np.uint8), np.ones((3, 3), np.uint8)).astype(bool)
    ink_px = inner & (ink_img > 0.9)
    bg_px = inner & (bg_img > 0.9)
    if int(ink_px.sum()) < _MIN_INK_PX or int(bg_px.sum()) < _MIN_BACKGROUND_PX:
        return 0.0
    patch = image[y0:y1, x0:x1].astype(np.float32)
    luminance = patch @ np.array([0.299, 0.587, 0.114], dtype=np.float32)
    return float(abs(np.median(luminance[bg_px]) - np.median(luminance[ink_px])))


def unreadable_reasons(
    plate: PlateInView, contrast_dn: float, blur_px: float, params: SignSetParams
) -> list[str]:
    """Why the plate cannot be read (empty: it can): the rules of :class:`SignSetParams`."""
    reasons = []
    if plate.truncated:
        reasons.append("truncated")
    if plate.unoccluded_fraction < params.min_readable_unoccluded:
        reasons.append("occluded")
    if plate.height_px < params.min_readable_height_px:
        reasons.append("small")
    if plate.char_px < params.min_readable_char_px:
        reasons.append("foreshortened" if plate.height_px >= params.min_readable_height_px
                       else "small")
    if contrast_dn < params.min_readable_contrast_dn:
        reasons.append("low_contrast")
    if plate.char_px > 0 and blur_px > params.max_blur_per_char * plate.char_px:
        reasons.append("blurred")
    return sorted(set(reasons))


def plate_homography(plate: PlateInView, width_px: int, height_px: int) -> FloatArray:
    """3x3 map from plate-texture pixels ((0, 0) the top-left texel's centre, size
    width_px x height_px) to image pixels."""
    src = np.array(
        [[-0.5, -0.5], [width_px - 0.5, -0.5], [width_px - 0.5, height_px - 0.5],
         [-0.5, height_px - 0.5]],
        dtype=np.float32,
    )
    return cv2.getPerspectiveTransform(src, plate.corners_px.astype(np.float32))


def rectify(image: NDArray[np.uint8], corners_px: FloatArray, width_px: int, height_px: int
            ) -> NDArray[np.uint8]:
    """The plate's quad warped to a ``width_px`` x ``height_px`` upright crop."""
    dst = np.array(
        [[-0.5, -0.5], [width_px - 0.5, -0.5], [width_px - 0.5, height_px - 0.5],
         [-0.5, height_px - 0.5]],
        dtype=np.float32,
    )
    M = cv2.getPerspectiveTransform(np.asarray(corners_px, dtype=np.float32), dst)
    return cv2.warpPerspective(
        image, M, (width_px, height_px), flags=cv2.INTER_LINEAR, borderMode=cv2.BORDER_REPLICATE
    )


def det_points(plate: PlateInView) -> list[list[float]]:
    """The four label points TL, TR, BR, BL: the projected corners, or for a plate cut by
    the camera plane the box around its visible pixels (a don't-care region)."""
    if not plate.crosses_camera_plane:
        return [[round(float(u), 2), round(float(v), 2)] for u, v in plate.corners_px]
    ys, xs = np.nonzero(plate.visible)
    x0, y0 = plate.bbox[0] + float(xs.min()) - 0.5, plate.bbox[1] + float(ys.min()) - 0.5
    x1, y1 = plate.bbox[0] + float(xs.max()) + 0.5, plate.bbox[1] + float(ys.max()) + 0.5
    return [[x0, y0], [x1, y0], [x1, y1], [x0, y1]]
