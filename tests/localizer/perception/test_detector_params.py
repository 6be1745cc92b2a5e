"""DetectorParams: every tuned number of the plate detector, validated on construction."""

from __future__ import annotations

import dataclasses

import pytest

from localizer.perception.detect import DetectorParams
from localizer.perception.detect.verify import first_pass_params


def test_the_defaults_are_valid_and_frozen() -> None:
    params = DetectorParams()
    with pytest.raises(dataclasses.FrozenInstanceError):
        params.min_chroma = 20  # type: ignore[misc]


@pytest.mark.parametrize(
    ("field", "value"),
    [
        # ranges of single fields
        ("saturated_level", 300),
        ("ink_dark_ratio", 1.5),
        ("same_object_iou", 0.0),
        ("suppress_iou", -0.1),
        ("first_pass_rms", 0.0),
        ("border_max_amplitude", float("inf")),
        ("rise_attempts", 0),
        ("min_mask_px", 2.5),
        ("white_window_px", 30),
        ("max_detections", 0),
        ("split_max_deg", 90.0),
        ("border_sigma_fine", 1.0),
        ("border_inset_slack", -0.1),
        ("same_object_fill_power", -1.0),
        ("white_close_px", 0),
        ("ink_shrink", 1.0),  # would shrink the quad to its centre
        ("profile_end_margin", 0.5),  # an edge's profiles would all cross its middle
        ("resegment_max_growth", 0.9),  # the outline may at least keep its area
        # shapes the algorithm relies on
        ("hue_step", 7),  # must divide 180
        ("hue_window", 15),  # must be whole steps
        ("mark_patch_w", 63),  # the middle rows' median is of an even count
        ("border_profiles", 11),  # likewise
        ("border_spans", ((0.5, 0.15), (0.5, 0.85))),
        ("border_sigmas_px", (0.35, -0.6, 1.0)),
        ("quad_simplify_eps", (0.05, 0.02)),  # tried loosest last
        ("side_fit_span", (0.85, 0.15)),
        ("mark_percentiles", (90.0, 25.0)),  # (plain, marked)
        # pairs that must stay in order
        ("climb_max_px", 1.0),  # below climb_min_px
        ("min_profiles", 30),  # above max_profiles
        ("rough_score", 0.6),  # rough detections must rank below truncated ones
        ("stroke_max_height", 0.3),  # below stroke_min_height
    ],
)
def test_a_value_out_of_range_is_refused_naming_its_field(field: str, value: object) -> None:
    with pytest.raises(ValueError, match=field):
        DetectorParams(**{field: value})


def test_the_first_refinement_pass_relaxes_the_edge_thresholds() -> None:
    params = DetectorParams(min_edge_support=0.4, first_pass_support=0.5, first_pass_rms=3.0)
    relaxed = first_pass_params(params)
    assert relaxed.min_edge_support == pytest.approx(0.2)
    assert relaxed.max_edge_rms_px == pytest.approx(3.0 * params.max_edge_rms_px)
    assert dataclasses.replace(relaxed, min_edge_support=0.4,
                               max_edge_rms_px=params.max_edge_rms_px) == params
