"""The plate detector: the stages of the package docstring, in order."""

from __future__ import annotations

from dataclasses import dataclass

from localizer.perception.detect.border import place_by_border
from localizer.perception.detect.frame import FramePlanes, UInt8Image, check_frame, unusable_reason
from localizer.perception.detect.geometry import suppress_overlaps
from localizer.perception.detect.mask_proposer import MaskProposer
from localizer.perception.detect.params import DetectorParams
from localizer.perception.detect.proposal import PlateProposer
from localizer.perception.detect.trace import DetectionTrace
from localizer.perception.detect.verify import first_pass_params, verify_candidate
from localizer.perception.types import FrameStatus, PlateDetection


@dataclass(frozen=True, slots=True)
class DetectionResult:
    """Plates found in one frame, best first, and why there are (not) any."""

    status: FrameStatus
    detections: tuple[PlateDetection, ...] = ()
    detail: str = ""


class PlateDetector:
    """Finds sign plates in RGB frames (see the package docstring). Stateless per frame.

    ``proposer`` proposes the candidate regions
    (:class:`~localizer.perception.detect.proposal.PlateProposer`; default: the
    hand-written :class:`~localizer.perception.detect.mask_proposer.MaskProposer`)."""

    def __init__(self, params: DetectorParams | None = None,
                 proposer: PlateProposer | None = None) -> None:
        self.params = params or DetectorParams()
        self.proposer: PlateProposer = proposer if proposer is not None else MaskProposer()
        self._first_pass = first_pass_params(self.params)

    def detect(
        self,
        image: UInt8Image,
        expected_size: tuple[int, int] | None = None,
        trace: DetectionTrace | None = None,
    ) -> DetectionResult:
        """Plates in ``image`` ((H, W, 3) uint8 RGB), best first, with a status.
        ``expected_size``: the calibrated camera's (width, height) [px], checked when
        given. ``trace`` (optional) collects what each stage did (:class:`DetectionTrace`)."""
        problem = check_frame(image, expected_size)
        if problem:
            return DetectionResult("bad_input", detail=problem)
        p = self.params
        frame = FramePlanes.of(image)
        unusable = unusable_reason(frame.small, p)
        if unusable:
            return DetectionResult("unusable", detail=unusable)
        proposal = self.proposer.propose(frame, p, trace)
        if proposal.unusable:
            return DetectionResult("unusable", detail=proposal.unusable)
        found: list[PlateDetection] = []
        for candidate in proposal.candidates:
            det = verify_candidate(frame.rgb, candidate, p, self._first_pass, trace)
            if det is not None:
                found.append(det)
        if not found:
            return DetectionResult("no_plate", detail="no plate-shaped region")
        kept = suppress_overlaps(found, p)[: p.max_detections]
        if trace is not None:
            for det in found:
                kept_it = any(det is k for k in kept)
                stage = ("truncated" if det.truncated else "detected") if kept_it else "suppressed"
                trace.add(stage, det.corners_px, f"score {det.score:.2f}")
        kept = [place_by_border(frame.rgb, det, p) for det in kept]
        return DetectionResult("ok", tuple(kept))
