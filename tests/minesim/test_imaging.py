"""The one image codec of minesim: deterministic JPEGs, RGB order, clear decode errors."""

from __future__ import annotations

import cv2
import numpy as np
import pytest

from minesim.errors import ImageCodecError, MinesimError
from minesim.imaging import decode_jpeg, encode_jpeg, encode_png


@pytest.fixture(scope="module")
def rgb() -> np.ndarray:
    y, x = np.mgrid[0:48, 0:64]
    image = np.stack([4 * x, 5 * y, np.full_like(x, 40)], axis=-1)  # red right, green down
    return image.astype(np.uint8)


def test_the_same_pixels_and_quality_give_the_same_bytes(rgb: np.ndarray) -> None:
    assert encode_jpeg(rgb, 92) == encode_jpeg(rgb.copy(), 92)
    assert encode_jpeg(rgb, 92) != encode_jpeg(rgb, 60)


def test_jpeg_bytes_are_opencvs_of_the_bgr_image(rgb: np.ndarray) -> None:
    ok, buf = cv2.imencode(".jpg", cv2.cvtColor(rgb, cv2.COLOR_RGB2BGR),
                           [cv2.IMWRITE_JPEG_QUALITY, 92])
    assert ok and encode_jpeg(rgb, 92) == buf.tobytes()


def test_decoding_gives_back_rgb_pixels(rgb: np.ndarray) -> None:
    decoded = decode_jpeg(encode_jpeg(rgb, 100))
    assert decoded.shape == rgb.shape and decoded.dtype == np.uint8
    assert decoded.flags.c_contiguous
    assert np.abs(decoded.astype(int) - rgb).max() <= 3  # channels not swapped


def test_png_is_lossless(rgb: np.ndarray) -> None:
    bgr = cv2.imdecode(np.frombuffer(encode_png(rgb), np.uint8), cv2.IMREAD_COLOR)
    np.testing.assert_array_equal(bgr[:, :, ::-1], rgb)


def test_bytes_that_are_not_a_jpeg_raise_an_error_naming_what_failed(rgb: np.ndarray) -> None:
    with pytest.raises(ImageCodecError, match="start-of-image marker") as err:
        decode_jpeg(encode_png(rgb))
    assert isinstance(err.value, MinesimError)
    with pytest.raises(ImageCodecError, match="0 bytes"):
        decode_jpeg(b"")
    with pytest.raises(ImageCodecError, match="cannot decode these 10 bytes"):
        decode_jpeg(b"\xff\xd8" + bytes(8))


def test_an_image_that_is_not_rgb_uint8_is_refused(rgb: np.ndarray) -> None:
    with pytest.raises(ImageCodecError, match=r"\(H, W, 3\) uint8"):
        encode_jpeg(rgb.astype(np.float32), 92)
    with pytest.raises(ImageCodecError, match=r"\(H, W, 3\) uint8"):
        encode_png(rgb[:, :, 0])
    with pytest.raises(ImageCodecError, match="quality"):
        encode_jpeg(rgb, 101)
