"""The localizer's one image codec: camera frames and crops from files, JPEG in memory.

Images inside the localizer are RGB ``uint8`` arrays of shape (H, W, 3), C-contiguous.
Every failure raises :class:`~localizer.errors.DatasetError` naming what was wrong.
"""

from __future__ import annotations

from pathlib import Path

import cv2
import numpy as np
from numpy.typing import NDArray

from localizer.errors import DatasetError

UInt8Image = NDArray[np.uint8]


def read_rgb(path: str | Path) -> UInt8Image:
    """The image file at ``path`` (any format OpenCV reads: JPEG, PNG) as RGB."""
    bgr = cv2.imread(str(path), cv2.IMREAD_COLOR)
    if bgr is None:
        raise DatasetError(f"{path}: cannot read the image (missing, or not a decodable image)")
    return cv2.cvtColor(bgr, cv2.COLOR_BGR2RGB)  # the same pixels as bgr[..., ::-1]


def encode_jpeg(rgb: UInt8Image, quality: int = 80) -> bytes:
    """JPEG bytes of an RGB image at ``quality`` (an integer 0-100); the same pixels and
    quality give the same bytes."""
    image = np.asarray(rgb)
    if image.dtype != np.uint8 or image.ndim != 3 or image.shape[2] != 3 or not image.size:
        raise DatasetError(
            f"JPEG encoding needs a non-empty (H, W, 3) uint8 RGB image, got {image.dtype}"
            f" {image.shape}")
    q = int(quality)
    if q != quality or not 0 <= q <= 100:
        raise DatasetError(f"JPEG quality must be an integer 0-100, got {quality!r}")
    ok, buf = cv2.imencode(".jpg", image[:, :, ::-1], [cv2.IMWRITE_JPEG_QUALITY, q])
    if not ok:
        raise DatasetError(f"JPEG encoding of a {image.shape} image failed in OpenCV")
    return buf.tobytes()


def decode_jpeg(data: bytes) -> UInt8Image:
    """The RGB pixels of JPEG (or any OpenCV-readable) bytes."""
    bgr = cv2.imdecode(np.frombuffer(data, np.uint8), cv2.IMREAD_COLOR)
    if bgr is None:
        raise DatasetError(f"cannot decode these {len(data)} bytes as an image")
    return cv2.cvtColor(bgr, cv2.COLOR_BGR2RGB)
