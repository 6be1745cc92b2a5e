"""A rerun recording (``.rrd``) of a localization run: the roadway and signs, truth and
estimates, camera frames with detections and reads, and the CAN activity (x-y slice).

An edge (rerun, OpenCV). Attach with ``LocalizationRun(..., observer=RerunRecorder(...))``;
:meth:`finish` adds the whole trajectories. Open with ``rerun FILE.rrd``.

rerun (``rerun-sdk``) is the package's ``viz`` extra: without it, importing this module
raises :class:`~localizer.errors.MissingExtraError` saying how to install it.
"""

from __future__ import annotations

from collections.abc import Mapping
from pathlib import Path
from typing import Any

import numpy as np

from localizer.errors import MissingExtraError
from localizer.evaluation.metrics import PlanarTrajectory
from localizer.io.images import encode_jpeg
from localizer.map import PriorMap
from localizer.types import CameraFrame

try:
    import rerun as rr
except ModuleNotFoundError as err:
    raise MissingExtraError(
        "a rerun recording (--rerun) needs rerun-sdk, the viz extra:"
        " pip install 'minesim-localizer[viz]'"
    ) from err

_TIMELINE = "sim_time"


class RerunRecorder:
    """Logs frames (every ``frame_every``-th, and every frame with a plate) as they come."""

    def __init__(self, path: str | Path, prior: PriorMap, *, frame_every: int = 10) -> None:
        self.path = Path(path)
        self.rec = rr.RecordingStream("minesim_localizer")
        self.rec.save(str(self.path))
        self.frame_every = max(int(frame_every), 1)
        self._frames = 0
        b = prior.boundary
        self.rec.log(
            "map/walls",
            rr.LineStrips2D([b.left_xy_m, b.right_xy_m], colors=[(120, 120, 120)]),
            static=True,
        )
        xy = np.array([lm.position_m[:2] for lm in prior.landmarks])
        if len(xy):
            self.rec.log(
                "map/signs",
                rr.Points2D(
                    xy,
                    labels=[lm.label for lm in prior.landmarks],
                    radii=0.6,
                    colors=[(230, 180, 30)],
                ),
                static=True,
            )

    def on_frame(self, frame: CameraFrame, reading: Any, traces: Mapping[str, Any]) -> None:
        self._frames += 1
        observations = getattr(reading, "observations", ())
        if not observations and self._frames % self.frame_every:
            return
        rec = self.rec
        rec.set_time(_TIMELINE, duration=frame.t_s)
        if frame.image is not None:
            data = encode_jpeg(frame.image, quality=80)
        else:
            data = Path(frame.image_path).read_bytes()
        if data:
            rec.log("camera/image", rr.EncodedImage(contents=data, media_type="image/jpeg"))
        quads = [np.vstack([o.corners_px, o.corners_px[:1]]) for o in observations]
        labels = [o.text or f"({o.text_raw})" for o in observations]
        rec.log(
            "camera/image/plates", rr.LineStrips2D(quads, labels=labels, colors=[(60, 220, 60)])
        )
        for name, trace in traces.items():
            if trace.x_m:
                rec.log(
                    f"estimates/{name}/now",
                    rr.Points2D([[trace.x_m[-1], trace.y_m[-1]]], radii=0.8),
                )
        ours = traces.get("ours")
        network = getattr(getattr(ours, "localizer", None), "network", None)
        activity = getattr(network, "activity", None)
        if activity is not None:
            xy = np.asarray(activity).max(axis=2)
            rec.log("can/activity_xy", rr.Image(np.ascontiguousarray(xy.T[::-1])))

    def finish(self, truth: PlanarTrajectory, estimates: Mapping[str, PlanarTrajectory]) -> None:
        self.rec.log(
            "trajectories/truth",
            rr.LineStrips2D([np.column_stack([truth.x_m, truth.y_m])], colors=[(20, 20, 20)]),
            static=True,
        )
        for name, est in estimates.items():
            self.rec.log(
                f"trajectories/{name}",
                rr.LineStrips2D([np.column_stack([est.x_m, est.y_m])]),
                static=True,
            )
        self.rec.flush()
