"""Input checks: whether an array can be read as a frame, and whether the scene is usable.

:func:`check_frame` rejects what is not an (H, W, 3) uint8 RGB frame (of the calibrated
camera's size, when given); :func:`unusable_reason` rejects frames that are, but hold no
scene (black, saturated, noise), on the half-resolution copy of :class:`FramePlanes`.
"""

from __future__ import annotations

from dataclasses import dataclass

import cv2
import numpy as np
from numpy.typing import NDArray

from localizer.perception.detect.params import DetectorParams

UInt8Image = NDArray[np.uint8]

def check_frame(image: object, expected_size: tuple[int, int] | None = None) -> str:
    """Why ``image`` cannot be read as an RGB frame ("" when it can).

    ``expected_size`` is (width, height) [px], the calibrated camera's: the corners of a
    frame of another size would not match the intrinsics K.
    """
    if not isinstance(image, np.ndarray):
        return f"frame must be a numpy array, got {type(image).__name__}"
    if image.dtype != np.uint8:
        return f"frame must be uint8, got dtype {image.dtype}"
    if image.ndim != 3 or image.shape[2] != 3:
        return f"frame must have shape (H, W, 3), got {image.shape}"
    height, width = image.shape[:2]
    if height < 16 or width < 16:
        return f"frame is too small: {width}x{height} px"
    if expected_size is not None and (width, height) != tuple(expected_size):
        return (
            f"frame is {width}x{height} px but the camera is calibrated for "
            f"{expected_size[0]}x{expected_size[1]} px"
        )
    return ""


@dataclass(frozen=True, slots=True)
class FramePlanes:
    """A frame that passed :func:`check_frame`, as the stages read it.

    ``rgb``: the (H, W, 3) uint8 RGB frame, C-contiguous (edge refinement, the text
    tests and the border model sample it at full resolution; pixel centres at integer
    coordinates, OpenCV's convention). ``small``: its (H // 2, W // 2, 3) copy by 2x2
    area averaging (4x fewer pixels, half the sensor noise): half-resolution pixel
    centre i sits at full-resolution 2i + 0.5.
    """

    rgb: UInt8Image
    small: UInt8Image

    @classmethod
    def of(cls, image: UInt8Image) -> FramePlanes:
        """The planes of a checked ``image``."""
        rgb = np.ascontiguousarray(image)
        small = cv2.resize(
            rgb, (rgb.shape[1] // 2, rgb.shape[0] // 2), interpolation=cv2.INTER_AREA
        )
        return cls(rgb, small)


def unusable_reason(small: UInt8Image, p: DetectorParams) -> str:
    """Why the half-resolution frame ``small`` holds no scene to look at ("" when it
    does): black (its brightest pixels below ``dark_max_level``), saturated (a share of
    ``saturated_fraction`` at ``saturated_level`` or above) or noise (neighbouring pixels
    differ by more than ``noise_neighbour_diff`` on average). Read on a sparse grid
    (``unusable_grid_step``) and on every ``noise_row_step``-th row."""
    grey = cv2.cvtColor(small, cv2.COLOR_RGB2GRAY)
    sparse = grey[::p.unusable_grid_step, ::p.unusable_grid_step]
    _, brightest, _, _ = cv2.minMaxLoc(sparse)
    if brightest < p.dark_max_level:
        return f"frame is black (brightest level {brightest:.0f})"
    at_full_scale = cv2.compare(sparse, p.saturated_level, cv2.CMP_GE)
    near_white = cv2.countNonZero(at_full_scale) / sparse.size
    if near_white >= p.saturated_fraction:
        return f"frame is saturated ({100 * near_white:.0f}% of pixels at full scale)"
    rows = grey[::p.noise_row_step]
    neighbour = float(cv2.absdiff(rows[:, 1:], rows[:, :-1]).mean())
    if neighbour > p.noise_neighbour_diff:
        return f"frame is noise (mean neighbour difference {neighbour:.0f} levels)"
    return ""
