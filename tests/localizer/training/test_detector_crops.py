"""The detector-crops folder: written whole or not at all, read back as the trainer reads a
sign-image set's crops."""

from __future__ import annotations

from collections.abc import Iterator
from pathlib import Path

import numpy as np
import pytest

from localizer.errors import DatasetError
from localizer.io.signs import read_crop_samples
from localizer.training.detector_crops import (
    DetectorCrop,
    write_crop_folder,
    write_detector_crops,
)


def _crops(n: int) -> list[DetectorCrop]:
    rng = np.random.default_rng(0)
    return [DetectorCrop(f"{k:06d}_0", f"K{k}+050",
                         rng.integers(0, 256, size=(24, 80, 3), dtype=np.uint8))
            for k in range(n)]


def test_a_written_folder_reads_back_as_the_same_crops_in_the_same_order(
        tmp_path: Path) -> None:
    crops = _crops(3)
    assert write_crop_folder(crops, tmp_path / "out", "train") == 3
    samples = read_crop_samples(tmp_path / "out", "train")
    assert [s.path for s in samples] == [f"crops/train/{c.name}.png" for c in crops]
    assert [s.text for s in samples] == [c.text for c in crops]
    for sample, crop in zip(samples, crops, strict=True):
        np.testing.assert_array_equal(sample.image, crop.image)  # PNG: lossless, RGB
    assert sorted(p.name for p in tmp_path.iterdir()) == ["out"]  # no temporary left


def test_a_failed_write_names_the_file_and_leaves_no_folder(tmp_path: Path) -> None:
    crops = _crops(2)
    crops.append(DetectorCrop("000009_0", "K9+050", np.zeros((0, 0, 3), np.uint8)))
    with pytest.raises(DatasetError, match=r"crops/train/000009_0\.png: cannot write"):
        write_crop_folder(crops, tmp_path / "out", "train")
    assert list(tmp_path.iterdir()) == []


def test_an_error_while_crops_are_made_leaves_the_old_folder_as_it_was(
        tmp_path: Path) -> None:
    write_crop_folder(_crops(1), tmp_path / "out", "train")
    before = (tmp_path / "out" / "rec_train.txt").read_text()

    def failing() -> Iterator[DetectorCrop]:
        yield from _crops(2)
        raise DatasetError("frame 2: cannot read the image")

    with pytest.raises(DatasetError, match="frame 2"):
        write_crop_folder(failing(), tmp_path / "out", "train", force=True)
    assert (tmp_path / "out" / "rec_train.txt").read_text() == before
    assert sorted(p.name for p in tmp_path.iterdir()) == ["out"]


def test_an_existing_folder_is_replaced_only_with_force(tmp_path: Path) -> None:
    write_crop_folder(_crops(1), tmp_path / "out", "train")
    with pytest.raises(FileExistsError, match="out exists"):
        write_crop_folder(_crops(2), tmp_path / "out", "train")
    assert write_crop_folder(_crops(2), tmp_path / "out", "train", force=True) == 2
    assert len(read_crop_samples(tmp_path / "out", "train")) == 2


def test_the_held_out_split_is_refused(tmp_path: Path) -> None:
    with pytest.raises(ValueError, match="test split"):
        write_detector_crops(tmp_path, tmp_path / "out", "test")
    assert not (tmp_path / "out").exists()
