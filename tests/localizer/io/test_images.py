"""The localizer's image codec: round trips, and clear errors for what it cannot take."""

from __future__ import annotations

from pathlib import Path

import cv2
import numpy as np
import pytest

from localizer.errors import DatasetError
from localizer.io.images import decode_jpeg, encode_jpeg, read_rgb


def _image() -> np.ndarray:
    rng = np.random.default_rng(0)
    small = rng.integers(0, 256, (12, 16, 3), dtype=np.uint8)
    return cv2.resize(small, (64, 48), interpolation=cv2.INTER_LINEAR)


def test_a_png_file_reads_back_as_the_same_rgb_pixels(tmp_path: Path) -> None:
    rgb = _image()
    assert cv2.imwrite(str(tmp_path / "a.png"), rgb[:, :, ::-1])
    back = read_rgb(tmp_path / "a.png")
    assert back.flags.c_contiguous and np.array_equal(back, rgb)


def test_a_jpeg_round_trip_keeps_the_colours_and_is_deterministic() -> None:
    rgb = _image()
    data = encode_jpeg(rgb, 95)
    assert data == encode_jpeg(rgb, 95)
    back = decode_jpeg(data)
    assert back.shape == rgb.shape and np.abs(back.astype(int) - rgb).mean() < 10.0
    red = np.zeros((16, 16, 3), np.uint8)
    red[..., 0] = 220
    r, g, b = decode_jpeg(encode_jpeg(red, 90)).reshape(-1, 3).mean(axis=0)
    assert r > 200 and g < 20 and b < 20  # the channels are not swapped on the way


@pytest.mark.parametrize("image, quality, message", [
    (np.zeros((4, 4), np.uint8), 80, r"\(H, W, 3\) uint8"),
    (np.zeros((4, 4, 3), np.float64), 80, "float64"),
    (np.zeros((0, 4, 3), np.uint8), 80, "non-empty"),
    (np.zeros((4, 4, 3), np.uint8), 500, "quality"),
])
def test_what_cannot_be_encoded_is_named(image: np.ndarray, quality: int, message: str) -> None:
    with pytest.raises(DatasetError, match=message):
        encode_jpeg(image, quality)


def test_bytes_that_are_no_image_and_missing_files_are_named(tmp_path: Path) -> None:
    with pytest.raises(DatasetError, match="7 bytes"):
        decode_jpeg(b"not jpg")
    with pytest.raises(DatasetError, match=r"nowhere\.jpg"):
        read_rgb(tmp_path / "nowhere.jpg")
