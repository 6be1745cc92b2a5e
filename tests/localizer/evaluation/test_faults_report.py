"""The report's faults section: a run with injected faults and dropped messages writes
per-fault figures, the drop counts and each method's rejections to metrics.json and
report.md; a run without either has no faults section."""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np

from localizer.evaluation.faults import parse_injected
from localizer.evaluation.metrics import PlanarTrajectory
from localizer.evaluation.report import write_results
from localizer.map import PriorMap
from localizer.pipeline.methods import select_methods
from localizer.pipeline.run import LocalizationRun
from localizer.testing import fault_effects as fx
from localizer.testing.synthetic import SyntheticDriveParams, generate_corridor_drive
from localizer.types import PoseFix


def _run(tmp_path: Path, faults: list, dropped: dict) -> tuple[dict, str]:
    drive = generate_corridor_drive(SyntheticDriveParams(length_m=60.0), np.random.default_rng(2))
    prior = PriorMap((), drive.boundary, (), drive.roadway)
    run = LocalizationRun(prior, select_methods(["dead_reckoning", "ours_no_fixes"]),
                          drive.initial_fix())
    events = fx.time_duplicates(list(drive.events(False)), np.random.default_rng(0), 0.05)
    for e in fx.imu_dropout(events, (8.0, 10.0)):
        if not isinstance(e, PoseFix):
            run.on_message(e)  # online: the duplicates reach the localizers
    run.finish()
    truth = PlanarTrajectory(drive.t_s, drive.xy_m[:, 0].copy(), drive.xy_m[:, 1].copy(),
                             drive.heading_rad.copy())
    write_results(run, truth, prior, tmp_path, info={"scenario": "unit"},
                  faults=parse_injected(faults), dropped=dropped)
    return (json.loads((tmp_path / "metrics.json").read_text()),
            (tmp_path / "report.md").read_text())


def test_faults_section_in_metrics_and_report(tmp_path: Path) -> None:
    injected = [{"kind": "imu.dropout", "t_start_s": 8.0, "t_end_s": 10.0, "s_start_m": 5.0,
                 "s_end_m": 12.0, "sign_id": None, "detail": {"duration_s": 2.0}}]
    metrics, report = _run(tmp_path, injected, {"imu0": {"duplicated stamp": 3}})
    section = metrics["faults"]
    [window] = section["injected"]
    assert window["kind"] == "imu.dropout" and window["detail"] == {"duration_s": 2.0}
    assert set(window["methods"]) == {"dead_reckoning", "ours_no_fixes"}
    figs = window["methods"]["dead_reckoning"]
    assert figs["inside_max_m"] >= figs["inside_mean_m"] >= 0.0
    assert section["dropped_messages"] == {"imu0": {"duplicated stamp": 3}}
    for name in ("dead_reckoning", "ours_no_fixes"):
        rejected = section["rejected_inputs"][name]
        assert rejected["imu duplicated stamp"] > 0 and rejected["odometry duplicated stamp"] > 0
    assert "## Faults" in report
    assert "### 1. imu.dropout (s = 5-12 m, t = 8.0-10.0 s): duration_s=2.0" in report
    assert "| imu0 | duplicated stamp | 3 |" in report
    assert "imu duplicated stamp x" in report
    # the estimates stayed time-ordered although duplicated odometry reached the run
    tum = np.loadtxt(tmp_path / "estimates" / "dead_reckoning.tum")
    assert np.all(np.diff(tum[:, 0]) > 0)


def test_no_faults_no_section(tmp_path: Path) -> None:
    metrics, report = _run(tmp_path, [], {})
    assert "faults" not in metrics
    assert "## Faults" not in report
