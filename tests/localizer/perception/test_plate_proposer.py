"""The PlateProposer contract: the detector checks, refines and reports what a proposer
proposes, and nothing else. Frames are drawn as in ``test_detect.py`` (its helpers)."""

from __future__ import annotations

import numpy as np
from test_detect import BLUE, WHITE, frame_with, paste, plate_corners, wall, whole

from localizer.perception.detect import (
    DetectionTrace,
    DetectorParams,
    FramePlanes,
    MaskProposer,
    PlateCandidate,
    PlateDetector,
    Proposal,
    quad_iou,
)


class ScriptedProposer:
    """Proposes the given candidates (or calls the frame unusable) and records what it
    was handed."""

    def __init__(self, candidates: tuple[PlateCandidate, ...] = (), unusable: str = "") -> None:
        self.proposal = Proposal(candidates, unusable)
        self.calls: list[tuple[FramePlanes, DetectorParams]] = []

    def propose(self, frame: FramePlanes, params: DetectorParams,
                trace: DetectionTrace | None = None) -> Proposal:
        self.calls.append((frame, params))
        return self.proposal


TRUTH = plate_corners(7.0, 25.0, 0.9)
FRAME = frame_with([("S1-05", BLUE, WHITE, 0.9, TRUTH)], seed=9)


def test_the_hand_written_proposer_finds_the_plate() -> None:
    # (so that the scripted proposers below are what makes the difference)
    assert isinstance(PlateDetector().proposer, MaskProposer)
    (found,) = whole(PlateDetector().detect(FRAME))
    assert quad_iou(found.corners_px, TRUTH) > 0.9


def test_a_proposer_that_proposes_nothing_gives_no_detections() -> None:
    proposer = ScriptedProposer()
    result = PlateDetector(proposer=proposer).detect(FRAME)
    assert result.status == "no_plate" and result.detections == ()
    assert len(proposer.calls) == 1


def test_a_proposed_rough_quad_of_a_true_plate_gets_refined_corners() -> None:
    rough = TRUTH + np.random.default_rng(4).uniform(-1.5, 1.5, TRUTH.shape)
    candidate = PlateCandidate(rough, truncated=False, plate_rgb=np.array(BLUE, float),
                               white=False)
    proposer = ScriptedProposer((candidate,))
    params = DetectorParams()
    result = PlateDetector(params, proposer=proposer).detect(FRAME)
    (found,) = result.detections
    assert found.precise and not found.truncated
    assert np.linalg.norm(found.corners_px - TRUTH, axis=1).max() < 0.6
    assert np.linalg.norm(rough - TRUTH, axis=1).max() > 1.0  # it did move them
    # the proposer was handed the checked frame, its half-resolution copy and the params
    ((frame, handed),) = proposer.calls
    assert frame.rgb.shape == (480, 640, 3) and frame.small.shape == (240, 320, 3)
    assert handed is params


def test_a_proposed_region_without_text_is_still_rejected() -> None:
    frame = wall(np.random.default_rng(21), 90.0)
    box = plate_corners(6.0, 20.0, 1.0, lateral_m=-0.8)
    paste(frame, np.full((120, 400, 3), BLUE, np.uint8), box)
    proposer = ScriptedProposer((PlateCandidate(box, False, np.array(BLUE, float), False),))
    trace = DetectionTrace()
    result = PlateDetector(proposer=proposer).detect(frame, trace=trace)
    assert result.detections == ()
    assert [stage for stage, _, _ in trace.events] == ["candidate", "no_text"]


def test_a_proposer_can_call_the_frame_unusable() -> None:
    proposer = ScriptedProposer(unusable="a colour cast")
    result = PlateDetector(proposer=proposer).detect(FRAME)
    assert result.status == "unusable" and result.detail == "a colour cast"
    assert result.detections == ()


def test_frames_failing_the_input_checks_never_reach_the_proposer() -> None:
    proposer = ScriptedProposer()
    detector = PlateDetector(proposer=proposer)
    assert detector.detect(FRAME[:, :, :2]).status == "bad_input"
    assert detector.detect(np.zeros_like(FRAME)).status == "unusable"
    assert proposer.calls == []
