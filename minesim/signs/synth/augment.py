"""Image-space nuisances of the sign-image generator: coal dust on plates, dust in the air,
exposure, motion blur, defocus, sensor noise, and the JPEG quality (encoded by
:mod:`minesim.imaging`). numpy + OpenCV, no files.

None of these moves a plate: blur kernels are centred, dirt is drawn in the plate's own
texture coordinates and warped onto exactly its visible pixels, and dust in the air is
the Koschmieder model I = J t + A (1 - t), t = exp(-sigma d), with d the distance along
each pixel's ray from the renderer's depth buffer. So the labels stay exact.
"""

from __future__ import annotations

import math
from dataclasses import asdict, dataclass
from functools import lru_cache

import cv2
import numpy as np
from numpy.typing import NDArray

from minesim.signs.synth.params import SignSetParams

FloatImage = NDArray[np.float32]


@dataclass(frozen=True, slots=True)
class ImageAugmentation:
    """The camera-side draws of one frame (recorded in frames_*.jsonl)."""

    dust_density_1_m: float  # extinction sigma [1/m]; 0 = clear air
    dust_airlight_rgb: tuple[float, float, float]  # colour of lit dust [0-255]
    exposure_gain: float
    gamma: float
    motion_blur_px: float  # streak length; 0 = none
    motion_blur_angle_deg: float  # streak direction in the image, from +u towards +v
    defocus_sigma_px: float
    read_noise_dn: float
    shot_noise: float
    jpeg_quality: int
    noise_seed: int

    def as_dict(self) -> dict[str, object]:
        out = asdict(self)
        out["dust_airlight_rgb"] = list(self.dust_airlight_rgb)
        return out


@dataclass(frozen=True, slots=True)
class PlateDirt:
    """Coal dust on one plate: how much of it is covered and how dark the dust is."""

    coverage: float  # share of the plate under dust [0-1]
    strength: float  # darkening at full dust [0-1]
    seed: int

    def as_dict(self) -> dict[str, object]:
        return asdict(self)


def draw_image_augmentation(
    rng: np.random.Generator, params: SignSetParams, headlamp_level: float
) -> ImageAugmentation:
    """One frame's camera-side draws. ``headlamp_level`` (mean lamp power) lights the dust."""
    clear = rng.random() < params.dust_free_share
    density = 0.0 if clear else float(rng.uniform(*params.dust_density_1_m))
    level = float(rng.uniform(*params.dust_airlight_dn)) * (0.4 + 0.6 * min(headlamp_level, 1.5))
    tint = np.array([1.0, 0.95, 0.86]) * rng.uniform(0.95, 1.05, 3)
    airlight = tuple(float(c) for c in np.clip(level * tint, 0.0, 255.0))
    blur = rng.random() < params.motion_blur_probability
    return ImageAugmentation(
        dust_density_1_m=density,
        dust_airlight_rgb=(airlight[0], airlight[1], airlight[2]),
        exposure_gain=float(rng.uniform(*params.exposure_gain)),
        gamma=float(rng.uniform(*params.gamma)),
        motion_blur_px=float(rng.uniform(*params.motion_blur_px)) if blur else 0.0,
        # Mostly sideways streaks (the vehicle moves along the roadway, the wall slides by).
        motion_blur_angle_deg=float(rng.normal(0.0, 20.0) if rng.random() < 0.7
                                    else rng.uniform(-90.0, 90.0)),
        defocus_sigma_px=float(rng.uniform(*params.defocus_sigma_px)),
        read_noise_dn=float(rng.uniform(*params.read_noise_dn)),
        shot_noise=float(rng.uniform(*params.shot_noise)),
        jpeg_quality=int(rng.integers(params.jpeg_quality[0], params.jpeg_quality[1] + 1)),
        noise_seed=int(rng.integers(0, 2**31 - 1)),
    )


def draw_plate_dirt(rng: np.random.Generator, params: SignSetParams) -> PlateDirt | None:
    if rng.random() >= params.dirt_probability:
        return None
    return PlateDirt(
        coverage=float(rng.uniform(0.15, 0.7)),
        strength=float(rng.uniform(*params.dirt_strength)),
        seed=int(rng.integers(0, 2**31 - 1)),
    )


def dirt_alpha(dirt: PlateDirt, height_px: int, width_px: int) -> FloatImage:
    """(height_px, width_px) dust opacity in the plate's texture frame (row 0 = top).

    Smooth blotches (thresholded low-frequency noise, soft edges) heavier towards the
    bottom edge (splash from wheels), plus a few drip streaks from the top edge.
    """
    rng = np.random.default_rng(dirt.seed)
    coarse = rng.standard_normal((6, max(2, round(6 * width_px / height_px)))).astype(np.float32)
    field = cv2.resize(coarse, (width_px, height_px), interpolation=cv2.INTER_CUBIC)
    fine = cv2.resize(
        rng.standard_normal((24, max(4, round(24 * width_px / height_px)))).astype(np.float32),
        (width_px, height_px), interpolation=cv2.INTER_LINEAR,
    )
    rows = np.linspace(-0.5, 0.8, height_px, dtype=np.float32)[:, None]  # bottom heavier
    score = field + 0.35 * fine + rows * float(rng.uniform(0.5, 1.5))
    threshold = float(np.quantile(score, 1.0 - dirt.coverage))
    alpha = np.clip((score - threshold) / 1.2 + 0.5, 0.0, 1.0)  # soft-edged blotches
    for _ in range(int(rng.integers(0, 4))):  # drips: thin vertical streaks from the top
        col = int(rng.integers(0, width_px))
        length = int(rng.uniform(0.2, 0.8) * height_px)
        half = max(1, round(width_px * 0.004))
        streak = np.linspace(0.9, 0.1, length, dtype=np.float32)[:, None]
        lo, hi = max(0, col - half), min(width_px, col + half + 1)
        alpha[:length, lo:hi] = np.maximum(alpha[:length, lo:hi], streak)
    return (alpha * dirt.strength).astype(np.float32)


def apply_dirt(
    image: FloatImage,
    alpha_plate: FloatImage,
    homography: NDArray[np.float64],
    visible_mask: NDArray[np.bool_],
    bbox: tuple[int, int, int, int],
) -> None:
    """Darken ``image`` (float, in place) where the dust lies on the plate's visible pixels.

    Dust changes the plate's albedo, so it multiplies the lit colour (a slightly brown
    black): J' = J (1 - alpha * (1 - dust_albedo)).
    """
    h, w = image.shape[:2]
    warped = cv2.warpPerspective(
        alpha_plate, homography, (w, h), flags=cv2.INTER_LINEAR, borderValue=0.0
    )
    x0, y0, x1, y1 = bbox
    a = warped[y0:y1, x0:x1] * visible_mask
    dust_albedo = np.array([0.16, 0.14, 0.12], dtype=np.float32)
    image[y0:y1, x0:x1] *= 1.0 - a[..., None] * (1.0 - dust_albedo)


def apply_dust(
    image: FloatImage,
    depth_m: NDArray[np.float32],
    K: NDArray[np.float64],
    density_1_m: float,
    airlight_rgb: tuple[float, float, float],
) -> None:
    """Dust in the air (in place): I = J t + A (1 - t), t = exp(-sigma * ray length)."""
    if density_1_m <= 0.0:
        return
    h, w = depth_m.shape
    ray_scale = _ray_length_per_depth(h, w, tuple(K.ravel().tolist()))
    transmission = cv2.exp(depth_m * ray_scale * np.float32(-density_1_m))[..., None]
    airlight = np.array(airlight_rgb, dtype=np.float32)
    image *= transmission
    image += airlight * (1.0 - transmission)


@lru_cache(maxsize=4)
def _ray_length_per_depth(height: int, width: int, K: tuple[float, ...]) -> FloatImage:
    """Length of each pixel's ray per unit depth along the optical axis."""
    u = (np.arange(width, dtype=np.float32) - np.float32(K[2])) / np.float32(K[0])
    v = (np.arange(height, dtype=np.float32) - np.float32(K[5])) / np.float32(K[4])
    return np.sqrt(1.0 + u[None, :] ** 2 + v[:, None] ** 2).astype(np.float32)


def apply_exposure(image: FloatImage, gain: float, gamma: float) -> FloatImage:
    """Gain then gamma on 0-255 values (a new array). The image is rounded to whole DN
    first (a 256-entry table; the sensor noise added later is larger than the rounding)."""
    levels = np.arange(256, dtype=np.float64)
    table = 255.0 * np.clip(levels * gain / 255.0, 0.0, 1.0) ** (1.0 / gamma)
    quantized = np.clip(np.rint(image), 0, 255).astype(np.uint8)
    return cv2.LUT(quantized, table.astype(np.float32))


def motion_blur_kernel(length_px: float, angle_deg: float) -> NDArray[np.float32]:
    """A centred line kernel of ``length_px`` (anti-aliased; sums to 1)."""
    size = 2 * math.ceil(length_px / 2) + 3
    scale = 8
    big = np.zeros((size * scale, size * scale), dtype=np.float32)
    c = (size * scale - 1) / 2.0
    dx = math.cos(math.radians(angle_deg)) * length_px * scale / 2
    dy = math.sin(math.radians(angle_deg)) * length_px * scale / 2
    p0 = (round((c - dx) * 16), round((c - dy) * 16))
    p1 = (round((c + dx) * 16), round((c + dy) * 16))
    cv2.line(big, p0, p1, 1.0, thickness=scale, lineType=cv2.LINE_AA, shift=4)
    kernel = cv2.resize(big, (size, size), interpolation=cv2.INTER_AREA)
    total = float(kernel.sum())
    if total <= 0.0:
        kernel[size // 2, size // 2] = 1.0
        return kernel
    return kernel / total


def apply_optics(image: FloatImage, aug: ImageAugmentation) -> FloatImage:
    """Motion blur then defocus (a new array; centred kernels move nothing)."""
    out = image
    if aug.motion_blur_px > 0.0:
        kernel = motion_blur_kernel(aug.motion_blur_px, aug.motion_blur_angle_deg)
        out = cv2.filter2D(out, -1, kernel, borderType=cv2.BORDER_REFLECT)
    if aug.defocus_sigma_px > 0.05:
        out = cv2.GaussianBlur(out, (0, 0), aug.defocus_sigma_px)
    return out


class NoiseBank:
    """Unit Gaussian noise for many frames from one draw: each frame takes a window of a
    (2H, 2W, 3) field at an offset, flipped and channel-permuted per its seed, so no frame
    draws a full-size field of its own."""

    def __init__(self, rng: np.random.Generator, height_px: int, width_px: int) -> None:
        self.height_px, self.width_px = height_px, width_px
        self._field = rng.standard_normal((2 * height_px, 2 * width_px, 3), dtype=np.float32)

    def window(self, seed: int) -> FloatImage:
        rng = np.random.default_rng(seed)
        dy = int(rng.integers(0, self.height_px + 1))
        dx = int(rng.integers(0, self.width_px + 1))
        out = self._field[dy : dy + self.height_px, dx : dx + self.width_px]
        if rng.random() < 0.5:
            out = out[::-1]
        if rng.random() < 0.5:
            out = out[:, ::-1]
        return out[..., rng.permutation(3)]


def add_sensor_noise(
    image: FloatImage, aug: ImageAugmentation, bank: NoiseBank
) -> NDArray[np.uint8]:
    """Shot and read noise, sigma^2 = read^2 + shot^2 * level; rounded to uint8."""
    sigma = np.sqrt(
        np.float32(aug.read_noise_dn**2) + np.float32(aug.shot_noise**2) * np.maximum(image, 0.0)
    )
    noisy = image + bank.window(aug.noise_seed) * sigma
    return np.clip(np.rint(noisy), 0, 255).astype(np.uint8)

