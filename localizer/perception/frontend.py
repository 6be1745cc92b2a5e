"""The sign front end of a localization run: camera frames → readings → pose fixes.

Implements ``localizer.pipeline.run.SignFrontEnd``: :meth:`read` (detection, recognition,
dictionary; independent of any pose) runs once per frame and is shared by every method;
:meth:`fixes` (joint likelihood matching and PnP against a prior) runs per method with
that method's own estimate. Frames come with their pixels (online, or a raw bag image), as
a JPEG path (a dataset folder) or as compressed bytes (a bag's CompressedImage), decoded
here. A frame that cannot be read yields no fixes, and says so in the
counts (``outcomes``), never an exception.
"""

from __future__ import annotations

from collections import Counter

from localizer.errors import DatasetError
from localizer.io.images import decode_jpeg, read_rgb
from localizer.map import PriorMap
from localizer.perception.dictionary import SignDictionary
from localizer.perception.fix import SignFixer
from localizer.perception.matching import PlanarPose
from localizer.perception.reader import ReaderParams, SignReader
from localizer.perception.types import FrameReading
from localizer.types import CameraFrame, CameraInfo, PoseEstimate, PoseFix


class SignFrontEnd:
    def __init__(
        self, prior_map: PriorMap, camera: CameraInfo, reader: ReaderParams | None = None
    ) -> None:
        self.reader = SignReader(SignDictionary.from_map(prior_map), camera, reader)
        self.fixer = SignFixer(prior_map, camera)
        self.outcomes: Counter[str] = Counter()  # reading statuses and fix outcomes

    def read(self, frame: CameraFrame) -> FrameReading:
        image = frame.image
        if image is None:
            try:
                image = decode_jpeg(frame.encoded) if frame.encoded else read_rgb(frame.image_path)
            except DatasetError:
                self.outcomes["frame unreadable"] += 1
                what = f"{len(frame.encoded)} encoded bytes" if frame.encoded else frame.image_path
                return FrameReading("bad_input", detail=f"cannot read {what}", t_s=frame.t_s)
        reading = self.reader.read(image, t_s=frame.t_s)
        self.outcomes[f"frame {reading.status}"] += 1
        return reading

    def fixes(self, reading: FrameReading, prior: PoseEstimate) -> list[PoseFix]:
        if reading.status != "ok" or not reading.observations:
            return []
        outcomes = self.fixer.fix_frame(reading, PlanarPose(prior.x_m, prior.y_m, prior.theta_rad))
        for o in outcomes:
            self.outcomes[o.reason.split(":")[0] if o.reason else "fix"] += 1
        return [o.fix for o in outcomes if o.fix is not None]


def build_front_end(
    prior_map: PriorMap, camera: CameraInfo, recognizer: str | None = None
) -> SignFrontEnd:
    """The default front end, with the ``recognizer`` backend (default: ReaderParams')."""
    params = ReaderParams() if recognizer is None else ReaderParams(recognizer=recognizer)
    return SignFrontEnd(prior_map, camera, params)
