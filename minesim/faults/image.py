"""Image-space faults, pure numpy: soiled plates (mud, a hanging cable) and a faulty
camera (glare, lens dirt, dust). Every function is deterministic in its arguments."""

from __future__ import annotations

import math

import numpy as np
from numpy.typing import NDArray

MUD_RGB = (92, 74, 52)  # wet coal-mine mud
CABLE_RGB = (18, 18, 20)  # a black rubber-sheathed cable
LENS_DIRT_RGB = (60, 52, 42)

U8 = NDArray[np.uint8]


def mud_mask(height: int, width: int, fraction: float, seed: int) -> NDArray[np.bool_]:
    """Pixels a dirt layer covers: from the bottom edge up, a wavy top edge, exactly
    ``round(fraction * H * W)`` pixels (the layer's edge is ranked, not thresholded)."""
    rng = np.random.default_rng(seed)
    cols = np.arange(width)
    wave = np.zeros(width)
    for k in range(1, 4):  # a few smooth harmonics: a splash line, not a ruler edge
        wave += rng.normal(0.0, 0.06 / k) * np.sin(
            2 * math.pi * k * cols / width + rng.uniform(0, 6.3)
        )
    rows = np.arange(height)[:, None]
    # Height from the bottom (0 at the bottom row), shifted per column by the wave.
    level = (height - 1 - rows) / max(height - 1, 1) + wave[None, :]
    n = round(fraction * height * width)
    mask = np.zeros(height * width, dtype=bool)
    if n > 0:
        mask[np.argsort(level.ravel(), kind="stable")[:n]] = True
    return mask.reshape(height, width)


def cable_mask(height: int, width: int, fraction: float, seed: int) -> NDArray[np.bool_]:
    """Pixels a hanging cable covers: a sagging band across the plate whose thickness is
    set so it covers ``fraction`` of the face (rows ranked by distance to the sag line)."""
    rng = np.random.default_rng(seed)
    x = np.linspace(-1.0, 1.0, width)
    centre = rng.uniform(0.3, 0.6) * (height - 1)
    sag = rng.uniform(0.1, 0.3) * height
    line = centre + sag * (1.0 - x**2) + rng.uniform(-0.1, 0.1) * height * x
    dist = np.abs(np.arange(height)[:, None] - line[None, :])
    n = round(fraction * height * width)
    mask = np.zeros(height * width, dtype=bool)
    if n > 0:
        mask[np.argsort(dist.ravel(), kind="stable")[:n]] = True
    return mask.reshape(height, width)


def soil_plate(image: U8, mud_fraction: float, cable_fraction: float, seed: int) -> U8:
    """A plate texture with mud (mostly opaque, a little of the print shows through) and a
    cable (opaque) painted on."""
    out = image.astype(np.float32)
    h, w = image.shape[:2]
    if mud_fraction > 0:
        m = mud_mask(h, w, mud_fraction, seed)
        out[m] = 0.85 * np.asarray(MUD_RGB, np.float32) + 0.15 * out[m]
    if cable_fraction > 0:
        c = cable_mask(h, w, cable_fraction, seed + 1)
        out[c] = np.asarray(CABLE_RGB, np.float32)
    return np.clip(np.rint(out), 0, 255).astype(np.uint8)


def glare(image: U8, intensity: float, centre_px: tuple[float, float], radius_px: float) -> U8:
    """An oncoming lamp: a saturating core of ``radius_px`` plus a wide bloom (Gaussian,
    3x the radius), added to the image. ``intensity`` 1 saturates the core."""
    h, w = image.shape[:2]
    yy, xx = np.mgrid[0:h, 0:w].astype(np.float32)
    r2 = (xx - centre_px[0]) ** 2 + (yy - centre_px[1]) ** 2
    core = np.exp(-r2 / (2.0 * radius_px**2))
    bloom = 0.5 * np.exp(-r2 / (2.0 * (3.0 * radius_px) ** 2))
    add = 255.0 * 1.6 * intensity * (core + bloom)
    lamp = np.asarray((1.0, 0.97, 0.88), np.float32)  # warm white
    out = image.astype(np.float32) + add[..., None] * lamp
    return np.clip(np.rint(out), 0, 255).astype(np.uint8)


def lens_dirt_alpha(height: int, width: int, coverage: float, seed: int) -> NDArray[np.float32]:
    """A fixed dirt pattern: soft blotches; the ``coverage`` fraction of pixels with the
    most dirt get alpha 1, a 2 px soft edge around them."""
    rng = np.random.default_rng(seed)
    field = np.zeros((height, width), np.float32)
    yy, xx = np.mgrid[0:height, 0:width].astype(np.float32)
    for _ in range(24):
        cx, cy = rng.uniform(0, width), rng.uniform(0, height)
        r = rng.uniform(0.03, 0.12) * min(height, width)
        field += np.exp(-((xx - cx) ** 2 + (yy - cy) ** 2) / (2 * r * r)).astype(np.float32)
    flat = np.sort(field.ravel())
    n = round(coverage * field.size)
    if n <= 0:
        return np.zeros_like(field)
    thr = flat[max(field.size - n, 0)]
    alpha = (field >= thr).astype(np.float32)
    return alpha


def apply_lens_dirt(image: U8, alpha: NDArray[np.float32], opacity: float) -> U8:
    a = (opacity * alpha)[..., None]
    out = image.astype(np.float32) * (1.0 - a) + a * np.asarray(LENS_DIRT_RGB, np.float32)
    return np.clip(np.rint(out), 0, 255).astype(np.uint8)


def dust(
    image: U8, depth_m: NDArray[np.float32], density: float, rgb: tuple[float, float, float]
) -> U8:
    """Dust haze: each pixel toward the dust colour with transmission exp(-density * depth)
    (Beer-Lambert, ``depth_m`` the camera's depth buffer in metres)."""
    t = np.exp(-density * np.clip(depth_m, 0.0, 1e4)).astype(np.float32)[..., None]
    dust_rgb = 255.0 * np.asarray(rgb, np.float32)
    out = image.astype(np.float32) * t + (1.0 - t) * dust_rgb
    return np.clip(np.rint(out), 0, 255).astype(np.uint8)
