"""The image codec of minesim: JPEG and PNG bytes of RGB images, through OpenCV.

Every JPEG minesim writes or reads goes through here: the dataset recorder's camera
frames (:mod:`minesim.dataset`), the sign-image generator's frames and crops
(:mod:`minesim.signs.synth.generate`) and the frames handed to the online localizer
(:mod:`minesim.app.online`). So the same pixels and quality always give the same bytes,
and a frame decoded online equals the frame a reader of the recorded file gets.

Images are (H, W, 3) uint8 arrays in RGB order; OpenCV's BGR order stays inside this
module. JPEGs are baseline OpenCV/libjpeg encodes at the given quality (0-100), with
OpenCV's defaults for everything else; PNGs use OpenCV's default compression.
"""

from __future__ import annotations

import cv2
import numpy as np
from numpy.typing import NDArray

from minesim.errors import ImageCodecError

RgbImage = NDArray[np.uint8]
_JPEG_SOI = b"\xff\xd8"  # every JPEG stream starts with the start-of-image marker


def _bgr(rgb: RgbImage, what: str) -> NDArray[np.uint8]:
    rgb = np.asarray(rgb)
    if rgb.dtype != np.uint8 or rgb.ndim != 3 or rgb.shape[2] != 3:
        raise ImageCodecError(
            f"{what} encoding needs an (H, W, 3) uint8 RGB image, got {rgb.dtype} {rgb.shape}"
        )
    return rgb[:, :, ::-1]


def encode_jpeg(rgb: RgbImage, quality: int) -> bytes:
    """JPEG bytes of ``rgb`` at ``quality`` (an integer 0-100). Deterministic: the same
    pixels and quality give the same bytes. Raises ImageCodecError on a bad image,
    quality, or a failed encode."""
    q = int(quality)
    if q != quality or not 0 <= q <= 100:
        raise ImageCodecError(f"JPEG quality must be an integer 0-100, got {quality!r}")
    ok, buf = cv2.imencode(".jpg", _bgr(rgb, "JPEG"), [cv2.IMWRITE_JPEG_QUALITY, q])
    if not ok:
        raise ImageCodecError(f"JPEG encoding of a {np.shape(rgb)} image failed in OpenCV")
    return buf.tobytes()


def decode_jpeg(data: bytes) -> RgbImage:
    """The (H, W, 3) uint8 RGB pixels (C-contiguous) of JPEG bytes, as OpenCV's
    ``IMREAD_COLOR`` reads them. Raises ImageCodecError, naming the byte count and what
    was wrong, when ``data`` is not a JPEG or does not decode."""
    if len(data) < len(_JPEG_SOI) or data[: len(_JPEG_SOI)] != _JPEG_SOI:
        raise ImageCodecError(
            f"JPEG decoding failed: {len(data)} bytes do not start with the JPEG"
            f" start-of-image marker FF D8 (first bytes: {bytes(data[:8]).hex(' ')})"
        )
    bgr = cv2.imdecode(np.frombuffer(data, np.uint8), cv2.IMREAD_COLOR)
    if bgr is None:
        raise ImageCodecError(f"JPEG decoding failed: OpenCV cannot decode these {len(data)} bytes")
    return np.ascontiguousarray(bgr[:, :, ::-1])


def encode_png(rgb: RgbImage) -> bytes:
    """Lossless PNG bytes of ``rgb``. Raises ImageCodecError on a bad image or a failed
    encode."""
    ok, buf = cv2.imencode(".png", _bgr(rgb, "PNG"))
    if not ok:
        raise ImageCodecError(f"PNG encoding of a {np.shape(rgb)} image failed in OpenCV")
    return buf.tobytes()
