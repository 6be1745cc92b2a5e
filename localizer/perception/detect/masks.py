"""Candidate masks on the half-resolution copy: pixels that may be a plate's.

Coloured plates (mileage yellow, location blue, refuge green) are pixels of strong
chroma and saturation, split into windows of hue (:func:`hue_windows`) so that a cable
or pipe of another colour across a plate does not merge with it; white plates are pixels
of low chroma much brighter than their local background (:func:`white_pixels`). All
masks are uint8, 255 where set.
"""

from __future__ import annotations

import functools

import cv2
import numpy as np

from localizer.perception.detect.frame import UInt8Image
from localizer.perception.detect.params import DetectorParams


@functools.cache
def square(side_px: int) -> UInt8Image:
    """The square structuring element of side ``side_px`` (all ones, uint8), cached and
    read-only: the mask morphology's sizes are ``DetectorParams`` fields."""
    kernel = np.ones((side_px, side_px), np.uint8)
    kernel.setflags(write=False)
    return kernel


def hue_windows(coloured: UInt8Image, hue: UInt8Image, p: DetectorParams
                ) -> list[UInt8Image]:
    """``coloured`` split by hue (``hue``: OpenCV's 0-179): overlapping windows of
    ``hue_window`` OpenCV hue units (2° each) every ``hue_step``, those holding
    ``min_mask_px`` pixels or more. An object whose hue differs from another's by more
    than a window lies alone in one of them."""
    hue = np.ascontiguousarray(hue)  # once: OpenCV would copy a channel view per call
    values = hue[coloured > 0]
    quanta = 180 // p.hue_step
    counts = np.bincount(values // p.hue_step, minlength=quanta)[:quanta]
    span = p.hue_window // p.hue_step
    # Windows holding enough pixels, fullest first; one whose occupied hues another
    # chosen window already holds adds nothing (a single plate's hue lies in two).
    options = []
    counts = counts.tolist()
    for k in range(quanta):
        members = [(k + i) % quanta for i in range(span)]
        total = sum(counts[m] for m in members)
        if total >= p.min_mask_px:
            options.append((total, k, frozenset(m for m in members if counts[m] > 0)))
    chosen: list[tuple[int, frozenset[int]]] = []
    for _, k, occupied in sorted(options, reverse=True):
        if not any(occupied <= other for _, other in chosen):
            chosen.append((k, occupied))
    windows = []
    for k, _ in chosen:
        lo_hue, hi_hue = k * p.hue_step, k * p.hue_step + p.hue_window
        band = cv2.inRange(hue, lo_hue, min(hi_hue, 180) - 1)
        if hi_hue > 180:  # the window wraps around red
            band = cv2.bitwise_or(band, cv2.inRange(hue, 0, hi_hue - 180 - 1))
        windows.append(cv2.bitwise_and(coloured, band))
    return windows


def coloured_pixels(chroma: UInt8Image, high: UInt8Image, p: DetectorParams) -> UInt8Image:
    """Coloured plate pixels: chroma >= ``min_chroma`` and chroma / max(R, G, B) >=
    ``min_saturation``, from the planes chroma = max − min and ``high`` = max(R, G, B)."""
    strong = cv2.compare(chroma, p.min_chroma, cv2.CMP_GE)
    # chroma >= s * max, saturation without a division
    saturated = cv2.compare(chroma, cv2.convertScaleAbs(high, alpha=p.min_saturation),
                            cv2.CMP_GE)
    return cv2.bitwise_and(strong, saturated)


def white_pixels(
    chroma: UInt8Image, high: UInt8Image, low: UInt8Image, p: DetectorParams
) -> UInt8Image:
    """White plate pixels: chroma / max(R, G, B) <= ``white_max_saturation``, min(R, G, B)
    (``low``) at least ``white_min_level`` and ``white_contrast`` × its local background
    (:func:`local_background`)."""
    grey = cv2.compare(chroma, cv2.convertScaleAbs(high, alpha=p.white_max_saturation),
                       cv2.CMP_LE)
    background = local_background(low, p)
    bright = cv2.compare(low, cv2.convertScaleAbs(background, alpha=p.white_contrast),
                         cv2.CMP_GE)
    lit = cv2.compare(low, p.white_min_level, cv2.CMP_GE)
    return cv2.bitwise_and(cv2.bitwise_and(grey, bright), lit)


def local_background(level: UInt8Image, p: DetectorParams) -> UInt8Image:
    """Local background brightness of ``level``: a morphological opening (a square of
    ``white_background_open_px``) on a copy ``white_background_scale`` times smaller per
    side (small bright things — plates, lamps, bolts — removed, so that they do not
    raise their own background), a box blur over ``white_window_px`` of ``level``'s
    pixels (odd, at least 3 of the copy's), back at ``level``'s scale."""
    height, width = level.shape
    scale = p.white_background_scale
    small = cv2.resize(level, (max(1, width // scale), max(1, height // scale)),
                       interpolation=cv2.INTER_AREA)
    opened = cv2.morphologyEx(small, cv2.MORPH_OPEN, square(p.white_background_open_px))
    window = max(3, p.white_window_px // scale) | 1
    smooth = cv2.blur(opened, (window, window))
    return cv2.resize(smooth, (width, height), interpolation=cv2.INTER_LINEAR)
