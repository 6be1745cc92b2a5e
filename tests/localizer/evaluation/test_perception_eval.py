"""The perception evaluation: its ground-truth rules and rows by hand, and end to end on a
small generated sign-image set (its oracle rows: PnP is exact on true geometry)."""

from __future__ import annotations

import json
import math
from dataclasses import replace
from pathlib import Path

import numpy as np
import pytest

from localizer.evaluation.perception import evaluate_perception, inside_some_plate, match_frame
from localizer.evaluation.perception_rows import (
    FrameDetections,
    PerceptionEvalParams,
    PlateFinding,
    detection_report,
    heading_conditioned_error,
    is_care_plate,
    is_readable_plate,
    range_bin,
    recognition_row,
)
from localizer.evaluation.perception_table import format_table, report_to_dict
from localizer.io.signs import GroundTruthPlate
from localizer.perception.matching import PlanarPose
from localizer.types import PoseFix

PARAMS = PerceptionEvalParams()


def _plate(corners: list[list[float]] | None = None, **changes: object) -> GroundTruthPlate:
    corners = corners or [[100.0, 100.0], [160.0, 100.0], [160.0, 120.0], [100.0, 120.0]]
    fields = {
        "sign_id": 1, "text": "K0+050", "corners_px": np.array(corners),
        "corners_world_m": np.zeros((4, 3)), "range_m": 6.0, "bearing_deg": 10.0,
        "height_px": 20.0, "truncated": False, "occluded": False, "unoccluded_fraction": 1.0,
        "readable": True, "labelled": True, "contrast_dn": 50.0,
    }
    fields.update(changes)
    return GroundTruthPlate(**fields)  # type: ignore[arg-type]


class _Quad:
    def __init__(self, corners: list[list[float]]) -> None:
        self.corners_px = np.array(corners, dtype=float)


# --------------------------------------------------------------------------- rules


def test_a_plate_counts_only_when_whole_visible_tall_frontal_and_contrasted() -> None:
    assert is_care_plate(_plate(), PARAMS, min_height_px=12.0)
    for change in ({"labelled": False}, {"truncated": True}, {"unoccluded_fraction": 0.79},
                   {"height_px": 11.9}, {"bearing_deg": -65.1}, {"contrast_dn": 9.9}):
        assert not is_care_plate(_plate(**change), PARAMS, min_height_px=12.0), change
    assert is_care_plate(_plate(unoccluded_fraction=0.8, bearing_deg=-65.0,
                                contrast_dn=10.0, height_px=12.0), PARAMS, 12.0)


def test_a_plate_is_read_when_marked_readable_labelled_and_within_range() -> None:
    assert is_readable_plate(_plate(range_m=12.0), PARAMS)
    for change in ({"readable": False}, {"labelled": False}, {"range_m": 12.01}):
        assert not is_readable_plate(_plate(**change), PARAMS), change


def test_range_bins_are_half_open() -> None:
    bins = PARAMS.range_bins_m
    assert range_bin(0.0, bins) == 0 and range_bin(4.999, bins) == 0
    assert range_bin(5.0, bins) == 1 and range_bin(12.0, bins) == 3
    assert range_bin(25.0, bins) is None and range_bin(-1.0, bins) is None


def test_matching_is_one_to_one_and_prefers_the_higher_iou() -> None:
    plate = _plate()
    near = _Quad([[101.0, 100.0], [161.0, 100.0], [161.0, 120.0], [101.0, 120.0]])
    off = _Quad([[110.0, 100.0], [170.0, 100.0], [170.0, 120.0], [110.0, 120.0]])
    far = _Quad([[300.0, 100.0], [360.0, 100.0], [360.0, 120.0], [300.0, 120.0]])
    matching = match_frame([plate], [off, near, far], PARAMS.iou_match)
    assert matching.plate_of_observation == (None, 0, None)
    assert dict(matching.observation_of_plate) == {0: 1}


def test_a_detection_mostly_on_a_plate_is_a_piece_of_it() -> None:
    plate = _plate()
    piece = np.array([[100.0, 100.0], [120.0, 100.0], [120.0, 120.0], [100.0, 120.0]])
    straddling = piece + np.array([50.0, 0.0])
    assert inside_some_plate(piece, [plate], PARAMS.partial_overlap)
    assert not inside_some_plate(straddling, [plate], PARAMS.partial_overlap)


def test_detection_rows_bin_plates_by_range_and_count_within_range_inclusively() -> None:
    frames = [
        FrameDetections((PlateFinding(4.0, True, 1.0), PlateFinding(12.0, False, math.nan)),
                        (7.0, 30.0), 1, 2, 0),
        FrameDetections((PlateFinding(9.0, True, 3.0),), (12.0,), 0, 0, 0),
    ]
    report = detection_report(frames, PARAMS)
    o = report.overall
    # the miss at 12 m is within range (<=) and in the [12, 16) bin; the 30 m FP in none
    assert (o.tp, o.fn, o.fp) == (2, 1, 2)
    assert o.precision == 0.5 and o.recall == pytest.approx(2 / 3)
    assert o.corner_err_px_median == 2.0
    by_bin = {row.bin_m: (row.tp, row.fp, row.fn) for row in report.by_range}
    assert by_bin[(0.0, 5.0)] == (1, 0, 0) and by_bin[(5.0, 8.0)] == (0, 1, 0)
    assert by_bin[(8.0, 12.0)] == (1, 0, 0) and by_bin[(12.0, 16.0)] == (0, 1, 1)
    assert report.partial_plate_detections == 1 and report.truncated_plates == 2
    assert math.isnan(report.by_range[-1].precision)


def test_a_recognition_row_counts_wrong_accepts_and_rejections() -> None:
    row = recognition_row([("K0+050", "K0+O50", "K0+050"), ("S1-05", "S1-06", "S1-06"),
                           ("K0+100", "", "")])
    assert row.plates == 3 and row.wrong_accepts == 1 and row.rejected == 1
    assert row.exact_raw == 0.0 and row.exact_dict == pytest.approx(1 / 3)
    assert row.cer_raw == pytest.approx((1 + 1 + 6) / (6 + 5 + 6))


def test_the_eval_conditions_a_fix_on_the_true_heading_by_its_own_covariance() -> None:
    # x moves 4 m per radian of heading error in this fix's covariance
    covariance = np.array([[0.04, 0.0, 0.01], [0.0, 0.01, 0.0], [0.01, 0.0, 0.0025]])
    truth = PlanarPose(10.0, 5.0, 0.3)
    explained = PoseFix(0.0, 10.04, 5.0, 0.31, covariance, "1")  # all from the heading
    assert heading_conditioned_error(explained, truth)[0] < 1e-9
    across = PoseFix(0.0, 10.0, 5.1, 0.3, covariance, "1")  # heading right, y off
    assert heading_conditioned_error(across, truth)[0] == pytest.approx(0.1)


@pytest.mark.parametrize("changes", [
    {"iou_match": 0.0}, {"max_range_m": -1.0}, {"range_bins_m": ((0.0, 5.0), (4.0, 8.0))},
    {"floor_noise_px": (0.1, 0.0)}, {"max_bearing_deg": 95.0}, {"full_frame_limit": -1},
])
def test_params_reject_nonsense(changes: dict) -> None:
    with pytest.raises(ValueError):
        PerceptionEvalParams(**changes)


# --------------------------------------------------------------------------- end to end


def test_perception_eval_runs_on_a_generated_set_and_pnp_is_exact_on_true_geometry(
    sign_set: Path,
) -> None:
    # The oracle row: the set's exact corners against the plates' true geometry must give
    # back the true pose, and against the surveyed map (1 cm survey error) must not.
    params = replace(PARAMS, full_frame_limit=0, floor_noise_px=(0.01, 1.0))
    report = evaluate_perception(sign_set, params=params)
    pnp = report.pnp
    assert pnp is not None and report.recognition is not None
    exact, surveyed = pnp.exact_map_fixes_from_true_corners, pnp.fixes_from_true_corners
    assert exact.n == surveyed.n > 0
    assert exact.position_p95_m < 1e-3 and exact.heading_p95_deg < 0.01
    assert surveyed.position_median_m > 1e-3
    # the precision floor adds the stated pixel noise to those corners, nothing else
    tiny, one_px = pnp.precision_floor
    assert tiny.all.n >= exact.n and tiny.all.position_p95_m < 0.05
    assert one_px.all.position_median_m > 2 * tiny.all.position_median_m > 0
    assert sum(row.n for row in one_px.by_range) == one_px.all.n
    assert sum(row.n for row in pnp.fixes_by_range) == pnp.fixes.n
    # the recognizer's row reads every crop the generator wrote for the split
    crops = (sign_set / "rec_test.txt").read_text().splitlines()
    assert report.recognition.crops is not None
    assert report.recognition.crops.row.plates == len(crops) > 0
    assert report.frames == sum(n for _, n in report.statuses) > 0
    # the table and the dict carry the same figures
    table = format_table(report)
    assert f"(TP {report.detection.overall.tp}, FP {report.detection.overall.fp}," in table
    figures = json.loads(json.dumps(report_to_dict(report), default=float))
    assert figures["pnp"]["fixes"]["n"] == pnp.fixes.n
    assert figures["recognition_gt_crops"]["plates"] == len(crops)


def test_a_detection_only_run_reads_no_text_and_fixes_nothing(sign_set: Path) -> None:
    report = evaluate_perception(sign_set, limit=5, read_text=False)
    assert report.frames == 5
    assert report.recognition is None and report.pnp is None and report.association is None
    assert report.latency.reading is None
    assert "Recognition" not in format_table(report) and "pnp" not in report_to_dict(report)
