"""Localize a recorded dataset with every method and write the evaluation (an edge).

``minesim localize DATASET -o OUT`` calls :func:`localize_dataset`; the online path
(``minesim drive SCENARIO -o OUT``) feeds the very same :class:`LocalizationRun` with the
same messages as they are simulated, so both give the same estimates for the same data.
"""

from __future__ import annotations

import time
from collections.abc import Callable, Iterable, Sequence
from pathlib import Path
from typing import Any

import numpy as np

from localizer.evaluation.metrics import PlanarTrajectory
from localizer.evaluation.report import RunResult, write_results
from localizer.io.dataset import Dataset, load_dataset
from localizer.io.prior_map import load_prior_map
from localizer.map import PriorMap
from localizer.pipeline.methods import MethodSpec
from localizer.pipeline.run import LocalizationRun, Message, SignFrontEnd
from localizer.types import CameraInfo, PoseFix

# The surveyed start pose's uncertainty (1 cm, 0.1 deg): how the vehicle is put on the map.
START_COVARIANCE = np.diag([0.01**2, 0.01**2, np.radians(0.1) ** 2])

FrontEndFactory = Callable[[PriorMap, CameraInfo], SignFrontEnd]


def yaw_from_quaternion(qx: Any, qy: Any, qz: Any, qw: Any) -> np.ndarray:
    """Heading (rotation about z) of body->map quaternions; one formula for every path."""
    qx, qy, qz, qw = (np.asarray(v, dtype=float) for v in (qx, qy, qz, qw))
    return np.arctan2(2.0 * (qw * qz + qx * qy), 1.0 - 2.0 * (qy * qy + qz * qz))


def start_fix(t_s: float, x_m: float, y_m: float, yaw_rad: float) -> PoseFix:
    """The initial pose every method starts from (the surveyed start)."""
    return PoseFix(t_s, float(x_m), float(y_m), float(yaw_rad), START_COVARIANCE.copy(), "start")


def truth_of(dataset: Dataset) -> PlanarTrajectory:
    gt = dataset.gt
    yaw = yaw_from_quaternion(gt[:, 3], gt[:, 4], gt[:, 5], gt[:, 6])
    return PlanarTrajectory(dataset.gt_t_s, gt[:, 0].copy(), gt[:, 1].copy(), yaw)


def run_messages(
    run: LocalizationRun,
    messages: Iterable[Message],
    on_progress: Callable[[float], None] | None = None,
) -> None:
    """Feed a message stream (progress callback with the message time about once a second)."""
    next_report = -np.inf
    for msg in messages:
        run.on_message(msg)
        if on_progress is not None and msg.t_s >= next_report:
            on_progress(msg.t_s)
            next_report = msg.t_s + 1.0
    run.finish()


def localize_dataset(
    dataset_dir: str | Path,
    out_dir: str | Path,
    methods: Sequence[MethodSpec],
    front_end_factory: FrontEndFactory | None,
    *,
    on_progress: Callable[[float], None] | None = None,
    rerun_path: str | Path | None = None,
) -> RunResult:
    """Run ``methods`` on a recorded dataset and write estimates, metrics, plots, report
    (and a rerun recording to ``rerun_path``)."""
    t0 = time.perf_counter()
    dataset = load_dataset(dataset_dir)
    prior = load_prior_map(dataset.map_dir)
    truth = truth_of(dataset)
    camera = dataset.meta.camera
    front_end = (
        front_end_factory(prior, camera)
        if front_end_factory is not None and camera is not None
        else None
    )
    recorder = None
    if rerun_path is not None:
        from localizer.viz.rerun_log import RerunRecorder

        recorder = RerunRecorder(rerun_path, prior)
    run = LocalizationRun(
        prior,
        methods,
        start_fix(truth.t_s[0], truth.x_m[0], truth.y_m[0], truth.theta_rad[0]),
        front_end,
        recorder,
    )
    t_load = time.perf_counter() - t0
    run_messages(run, dataset.messages(with_frames=front_end is not None), on_progress)
    meta = dataset.meta.raw
    info = {
        "mode": "offline (recorded dataset)",
        "dataset": str(dataset_dir),
        "scenario": dataset.meta.scenario,
        "seed": dataset.meta.seed,
        "route_length_m": meta.get("route_length_m"),
        "duration_s": round(float(truth.t_s[-1] - truth.t_s[0]), 2),
        "dataset_complete": dataset.meta.complete,
    }
    if recorder is not None:
        recorder.finish(truth, {n: t.trajectory() for n, t in run.traces.items()})
    return write_results(
        run,
        truth,
        prior,
        Path(out_dir),
        info=info,
        maneuvers=meta.get("route_maneuvers", []),
        timings_s={"load": t_load},
    )
