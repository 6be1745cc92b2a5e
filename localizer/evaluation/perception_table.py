"""A :class:`~localizer.evaluation.perception_rows.PerceptionReport` as a text table and
as a JSON-ready dict (pure).

:func:`format_table` gives the rows of :mod:`localizer.evaluation.perception` in order:
detection, recognition, association and PnP, latency; NaN prints as "—". Rows with
nothing to show (text not read, no crops file, full-frame OCR not run) are left out.
:func:`report_to_dict` gives the same figures keyed by name (latencies in ms, headings
in degrees), NaN kept as NaN.
"""

from __future__ import annotations

import math
from dataclasses import asdict
from typing import Any

from localizer.evaluation.perception_rows import (
    AssociationCounts,
    DetectionRow,
    PerceptionReport,
    PoseErrorRow,
    RecognitionRow,
)


def _fmt(value: float | None, digits: int = 3) -> str:
    return "—" if value is None or (isinstance(value, float) and math.isnan(value)) else (
        f"{value:.{digits}f}")


def _degrees(value: float) -> str:
    return "—" if math.isnan(value) else f"{value:.2f}°"


def _pnp_line(name: str, row: PoseErrorRow) -> str:
    return (f"  {name:29s} {row.n:5d}  {_fmt(row.position_median_m):>9} m "
            f"{_fmt(row.position_p95_m):>7} m  {_degrees(row.heading_median_deg):>10}"
            f"  {_degrees(row.heading_p95_deg):>6}")


def _bin_name(row: PoseErrorRow) -> str:
    assert row.bin_m is not None
    lo, hi = row.bin_m
    return f"  range {lo:g}-{hi:g} m"


def format_detection(report: PerceptionReport) -> list[str]:
    d = report.detection
    o = d.overall
    lines = [
        f"Detection (IoU >= {d.iou_match}), range <= {d.max_range_m} m",
        f"  precision {_fmt(o.precision)}  recall {_fmt(o.recall)}  "
        f"F1 {_fmt(o.f1)}  (TP {o.tp}, FP {o.fp}, FN {o.fn})",
        f"  max corner error of matches [px]: median {_fmt(o.corner_err_px_median, 2)}"
        f"  p95 {_fmt(o.corner_err_px_p95, 2)}",
        "  by range   precision  recall     F1   TP   FP   FN  corner err median/p95 [px]",
    ]
    for row in d.by_range:
        assert row.bin_m is not None
        lo, hi = row.bin_m
        lines.append(
            f"  {lo:4.0f}-{hi:<4.0f}  {_fmt(row.precision):>8}  {_fmt(row.recall):>6} "
            f"{_fmt(row.f1):>6} {row.tp:4d} {row.fp:4d} {row.fn:4d}  "
            f"{_fmt(row.corner_err_px_median, 2)}/{_fmt(row.corner_err_px_p95, 2)}")
    lines.append(
        f"  plates cut by the border: {d.truncated_plates}, given a non-truncated "
        f"detection: {d.truncated_with_untruncated_detection}; detections of part of a "
        f"plate (not counted): {d.partial_plate_detections}")
    return lines


def format_recognition(report: PerceptionReport) -> list[str]:
    rec = report.recognition
    if rec is None:
        return []
    lines = ["Recognition on readable plates            plates   CER raw  exact raw  "
             "CER dict  exact dict  wrong accepts  rejected"]
    name = rec.recognizer
    rows: list[tuple[str, RecognitionRow | None]] = [
        (f"plate path (detect+rectify+{name})", rec.plate_path),
        ("  of them detected", rec.plate_path_detected),
        (f"{name} on the generator's crops", rec.crops.row if rec.crops else None),
        ("full-frame rapidocr det+rec", rec.full_frame.row if rec.full_frame else None),
    ]
    for label, row in rows:
        if row is None or not row.plates:
            continue
        lines.append(f"  {label:40s} {row.plates:6d}  {_fmt(row.cer_raw):>7}  "
                     f"{_fmt(row.exact_raw):>9}  {_fmt(row.cer_dict):>8}  "
                     f"{_fmt(row.exact_dict):>10}  {row.wrong_accepts:13d}  "
                     f"{row.rejected:8d}")
    return lines


def format_geometry(report: PerceptionReport) -> list[str]:
    a, p = report.association, report.pnp
    if a is None or p is None:
        return []
    lines = [f"Association (joint likelihood), prior error {a.prior_sigma_m:.2f} m per axis, "
             f"{a.prior_sigma_deg:.1f} deg",
             "  observations                 n   correct     wrong  rejected"]
    for name, row in (("all non-truncated", a.all),
                      (f"of plates <= {p.max_range_m:g} m", a.within_range)):
        lines.append(f"  {name:24s} {row.observations:6d}  {_fmt(row.rate(row.correct)):>8} "
                     f"{_fmt(row.rate(row.wrong), 4):>9} {_fmt(row.rate(row.rejected)):>9}")
    lines.append("  outcomes: " + ", ".join(f"{k} {v}" for k, v in a.reasons))
    lines += [f"  wrong: {case}" for case in a.wrong_cases]
    lines.append(f"PnP against ground truth, plates <= {p.max_range_m:g} m, correct "
                 f"association, corner sigma the detector's (else {p.corner_sigma_px:g} px)")
    lines.append("                                  n   pos median   pos p95  heading median"
                 "   p95")
    lines.append(_pnp_line("fixes (all gates)", p.fixes))
    lines += [_pnp_line(_bin_name(row), row) for row in p.fixes_by_range]
    for name, row in (
            (f"  of them stated σ <= {p.confident_sigma_m:g} m", p.confident_fixes),
            ("  all fixes, given true heading", p.fixes_given_true_heading),
            ("solved, before the info gate", p.solved_before_information_gate),
            ("fixes from the true corners", p.fixes_from_true_corners),
            ("error-free map: fixes", p.exact_map_fixes),
            ("  from the true corners", p.exact_map_fixes_from_true_corners)):
        lines.append(_pnp_line(name, row))
    if p.precision_floor:
        lines.append("  precision floor: error-free map, the true corners + N(0, σ²) px per "
                     "coordinate")
    for floor in p.precision_floor:
        lines.append(_pnp_line(f"σ = {floor.noise_px:g} px", floor.all))
        lines += [_pnp_line(_bin_name(row), row) for row in floor.by_range]
    return lines


def format_latency(report: PerceptionReport) -> list[str]:
    lat = report.latency
    lines = [
        "Latency [ms] (this machine)",
        f"  detection + rectification per frame: mean {_fmt(lat.detect_rectify_mean, 2)}"
        f"  p95 {_fmt(lat.detect_rectify_p95, 2)}",
        f"  frames with no plate ({lat.no_plate_frames}): mean "
        f"{_fmt(lat.no_plate_mean, 2)}  p95 {_fmt(lat.no_plate_p95, 2)}  max "
        f"{_fmt(lat.no_plate_max, 2)}",
    ]
    rec = report.recognition
    if lat.reading is not None:
        r = lat.reading
        lines += [
            f"  {report.recognizer} recognizer per crop (plate path): "
            f"{_fmt(r.recognizer_per_crop_mean, 1)}",
            f"  whole frame with a plate read ({r.read_frames} frames; detection, "
            f"rectification, recognition, dictionary): mean "
            f"{_fmt(r.read_frame_mean, 2)}  p95 {_fmt(r.read_frame_p95, 2)}",
        ]
        if rec is not None and rec.crops is not None and rec.crops.crops:
            lines.append(f"  {report.recognizer} recognizer per crop (ground-truth crops): "
                         f"{_fmt(rec.crops.ms_per_crop, 1)}")
    if rec is not None and rec.full_frame is not None:
        lines.append(f"  full-frame rapidocr det+rec per frame ({rec.full_frame.frames} "
                     f"frames): {_fmt(rec.full_frame.ms_per_frame_mean, 1)}")
    return lines


def format_table(report: PerceptionReport) -> str:
    """The whole report as printed by ``tools/eval_perception.py`` (ends with a newline)."""
    lines = [f"frames: {report.frames}  statuses: {dict(report.statuses)}",
             f"load average (1/5/15 min): {report.load_average}", ""]
    lines += [*format_detection(report), ""]
    if report.recognition is not None:
        lines += [*format_recognition(report), ""]
    if report.association is not None:
        lines += [*format_geometry(report), ""]
    lines += format_latency(report)
    return "\n".join(lines) + "\n"


# --------------------------------------------------------------------------- dict


def _detection_row(row: DetectionRow) -> dict[str, Any]:
    return {"precision": row.precision, "recall": row.recall, "f1": row.f1, "tp": row.tp,
            "fp": row.fp, "fn": row.fn, "corner_err_px_median": row.corner_err_px_median,
            "corner_err_px_p95": row.corner_err_px_p95}


def _pose_row(row: PoseErrorRow) -> dict[str, Any]:
    out: dict[str, Any] = {} if row.bin_m is None else {"bin_m": list(row.bin_m)}
    return {**out, "n": row.n, "position_median_m": row.position_median_m,
            "position_p95_m": row.position_p95_m,
            "heading_median_deg": row.heading_median_deg,
            "heading_p95_deg": row.heading_p95_deg}


def _rates(counts: AssociationCounts) -> dict[str, Any]:
    raw = {"correct": counts.correct, "wrong": counts.wrong, "rejected": counts.rejected}
    return {"observations": counts.observations, **raw,
            **{f"{k}_rate": counts.rate(v) for k, v in raw.items()}}


def report_to_dict(report: PerceptionReport) -> dict[str, Any]:
    """The report's figures as nested dicts and lists (``json.dumps``-ready)."""
    d = report.detection
    out: dict[str, Any] = {
        "frames": report.frames, "statuses": dict(report.statuses),
        "recognizer": report.recognizer,
        "detection": {
            "max_range_m": d.max_range_m, **_detection_row(d.overall),
            "by_range": [{"bin_m": list(row.bin_m or ()), **_detection_row(row)}
                         for row in d.by_range],
            "partial_plate_detections": d.partial_plate_detections,
            "truncated_plates": d.truncated_plates,
            "truncated_with_untruncated_detection": d.truncated_with_untruncated_detection,
        },
    }
    lat = report.latency
    out["latency_ms"] = {k: v for k, v in asdict(lat).items() if k != "reading"}
    if lat.reading is not None:
        out["latency_ms"].update(asdict(lat.reading))
    rec = report.recognition
    if rec is not None:
        out["recognition_plate_path"] = asdict(rec.plate_path)
        out["recognition_plate_path_detected"] = asdict(rec.plate_path_detected)
        out["recognition_gt_crops"] = {"crops": 0} if rec.crops is None else {
            "crops": rec.crops.crops, **asdict(rec.crops.row),
            "ms_per_crop": rec.crops.ms_per_crop}
        if rec.full_frame is not None:
            out["recognition_full_frame"] = {
                "frames": rec.full_frame.frames, **asdict(rec.full_frame.row),
                "ms_per_frame_mean": rec.full_frame.ms_per_frame_mean}
    a, p = report.association, report.pnp
    if a is not None:
        out["association"] = {
            "prior_sigma_m": a.prior_sigma_m, "prior_sigma_deg": a.prior_sigma_deg,
            "all": _rates(a.all), "within_range": _rates(a.within_range),
            "reasons": dict(a.reasons), "wrong_cases": list(a.wrong_cases)}
    if p is not None:
        out["pnp"] = {
            "max_range_m": p.max_range_m, "corner_sigma_px": p.corner_sigma_px,
            "fixes": _pose_row(p.fixes),
            "fixes_by_range": [_pose_row(row) for row in p.fixes_by_range],
            "confident_sigma_m": p.confident_sigma_m,
            "confident_fixes": _pose_row(p.confident_fixes),
            "solved_before_information_gate": _pose_row(p.solved_before_information_gate),
            "fixes_given_true_heading": _pose_row(p.fixes_given_true_heading),
            "fixes_from_true_corners": _pose_row(p.fixes_from_true_corners),
            "exact_map_fixes": _pose_row(p.exact_map_fixes),
            "exact_map_fixes_from_true_corners":
                _pose_row(p.exact_map_fixes_from_true_corners),
            "precision_floor": [
                {"noise_px": f.noise_px, "all": _pose_row(f.all),
                 "by_range": [_pose_row(row) for row in f.by_range]}
                for f in p.precision_floor],
        }
    return out
