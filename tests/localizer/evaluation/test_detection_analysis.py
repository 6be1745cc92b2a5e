"""The detection analysis: why a plate was missed, read off hand-made traces; the picture of
a miss; a missing set is a DatasetError."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

from localizer.errors import DatasetError
from localizer.evaluation.detection_analysis import (
    DetectionAnalysisParams,
    analyze_detection,
    miss_panel,
    miss_reason,
)
from localizer.io.signs import GroundTruthPlate
from localizer.perception.detect import DetectionTrace
from localizer.perception.types import PlateDetection

# A 60 x 20 px plate in a 320 x 240 frame; the masks are at half resolution.
CORNERS = np.array([[100.0, 100.0], [160.0, 100.0], [160.0, 120.0], [100.0, 120.0]])
FRAME_HW = (240, 320)


def _plate() -> GroundTruthPlate:
    return GroundTruthPlate(
        sign_id=1, text="K0+050", corners_px=CORNERS, corners_world_m=np.zeros((4, 3)),
        range_m=6.0, bearing_deg=10.0, height_px=20.0, truncated=False, occluded=False,
        unoccluded_fraction=1.0, readable=True, labelled=True, contrast_dn=50.0)


def _masks(fill: int) -> dict[str, np.ndarray]:
    half = (FRAME_HW[0] // 2, FRAME_HW[1] // 2)
    return {"coloured": np.full(half, fill, np.uint8), "white": np.zeros(half, np.uint8)}


def _shifted(dx: float) -> np.ndarray:
    return CORNERS + np.array([dx, 0.0])


def test_a_plate_absent_from_the_masks_is_a_mask_miss_named_by_its_threshold() -> None:
    trace = DetectionTrace(masks=_masks(0))
    assert miss_reason(_plate(), trace, []) == "mask <30%"
    assert miss_reason(_plate(), trace, [], DetectionAnalysisParams(mask_empty=0.5)) \
        == "mask <50%"


def test_a_plate_in_the_masks_that_no_region_reached_was_lost() -> None:
    trace = DetectionTrace(masks=_masks(255))
    assert miss_reason(_plate(), trace, []) == "region lost (small/fragmented)"


def test_the_latest_stage_a_region_on_the_plate_reached_is_the_reason() -> None:
    trace = DetectionTrace(masks=_masks(255))
    trace.add("elongation", _shifted(1.0))
    trace.add("refine1", _shifted(2.0))
    trace.add("ink", _shifted(200.0))  # elsewhere in the frame: not this plate's
    assert miss_reason(_plate(), trace, []) == "refine1"


def test_a_plate_inside_a_much_larger_region_was_merged() -> None:
    trace = DetectionTrace(masks=_masks(255))
    trace.add("solidity", np.array([[60.0, 80.0], [200.0, 80.0], [200.0, 140.0],
                                    [60.0, 140.0]]))
    assert miss_reason(_plate(), trace, []) == "merged/solidity"


def test_a_detection_near_the_plate_is_off_or_truncated() -> None:
    trace = DetectionTrace(masks=_masks(255))
    off = PlateDetection(_shifted(30.0), 0.9)  # IoU 1/3
    assert miss_reason(_plate(), trace, [off]) == "iou<0.5 (0.3)"
    cut = PlateDetection(_shifted(30.0), 0.9, truncated=True)
    assert miss_reason(_plate(), trace, [cut]) == "truncated"
    far = PlateDetection(_shifted(200.0), 0.9)
    assert miss_reason(_plate(), trace, [far]) == "region lost (small/fragmented)"


def test_the_picture_of_a_miss_shows_the_cut_the_quads_and_the_masks() -> None:
    image = np.full((*FRAME_HW, 3), 40, np.uint8)
    trace = DetectionTrace(masks=_masks(255))
    panel = miss_panel(image, _plate(), trace, [PlateDetection(_shifted(5.0), 0.9)])
    # the cut: 12 px (0.6 plate heights) around the plate, 84 x 44 px, enlarged 5x
    rows, cols = 44 * 5, 84 * 5
    assert panel.shape == (2 * rows, 2 * cols, 3) and panel.dtype == np.uint8
    assert np.all(panel[:rows, :cols] == 40)  # as it is
    r, g, b = panel[:rows, cols:].reshape(-1, 3).astype(int).T  # anti-aliased lines
    assert np.any((g > 200) & (r < 100) & (b < 100))  # the true quad, green
    assert np.any((r > 200) & (g < 100) & (b < 100))  # the detection, red
    assert np.all(panel[rows:, :cols] == 255) and np.all(panel[rows:, cols:] == 0)
    bare = miss_panel(image, _plate(), DetectionTrace(), [])
    assert np.all(bare[rows:] == 0)


def test_params_refuse_nonsense() -> None:
    with pytest.raises(ValueError, match="mask_empty"):
        DetectionAnalysisParams(mask_empty=0.0)
    with pytest.raises(ValueError, match="merged_area_ratio"):
        DetectionAnalysisParams(merged_area_ratio=0.5)


def test_a_missing_set_is_a_dataset_error(tmp_path: Path) -> None:
    with pytest.raises(DatasetError, match=r"frames_test\.jsonl"):
        analyze_detection(tmp_path / "none")
