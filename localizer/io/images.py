"""The localizer's one image codec: camera frames and crops from files, JPEG for viewers.

Images inside the localizer are RGB ``uint8`` arrays of shape (H, W, 3), C-contiguous.
"""

from __future__ import annotations

from pathlib import Path

import cv2
import numpy as np
from numpy.typing import NDArray

from localizer.errors import DatasetError

UInt8Image = NDArray[np.uint8]


def read_rgb(path: str | Path) -> UInt8Image:
    """The image file at ``path`` (any format OpenCV reads: JPEG, PNG) as RGB; raises
    ``DatasetError`` naming the file when it is missing or does not decode."""
    bgr = cv2.imread(str(path), cv2.IMREAD_COLOR)
    if bgr is None:
        raise DatasetError(f"{path}: cannot read the image (missing, or not a decodable image)")
    return cv2.cvtColor(bgr, cv2.COLOR_BGR2RGB)  # the same pixels as bgr[..., ::-1]


def encode_jpeg(rgb: UInt8Image, quality: int = 80) -> bytes:
    """JPEG bytes of an RGB image at ``quality`` (1-100); raises ``ValueError`` if OpenCV
    cannot encode it (not an (H, W, 3) uint8 array)."""
    ok, buf = cv2.imencode(".jpg", rgb[:, :, ::-1], [cv2.IMWRITE_JPEG_QUALITY, int(quality)])
    if not ok:
        raise ValueError(f"cannot JPEG-encode an array of shape {rgb.shape}, {rgb.dtype}")
    return buf.tobytes()
