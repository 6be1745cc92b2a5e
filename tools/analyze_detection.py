"""Why the plate detector misses plates, and how far its corners are off: tables.

    .venv/bin/python tools/analyze_detection.py DIR [--split test] [--limit N]
        [--max-range-m 12] [--crops OUT_DIR] [--max-crops 40] [--list] [--no-border]

DIR is a ``minesim signs`` output folder. The analysis is
:func:`localizer.evaluation.detection_analysis.analyze_detection`, with the ground-truth
rules of :mod:`localizer.evaluation.perception`, so the counts are the eval's. Prints the
false negatives within ``--max-range-m`` by reason (the last detector stage a region on
the plate reached), recall and reasons by plate attribute, the matches' signed corner
errors by group, and the largest corner error and the false positives by corner
placement. ``--list`` first prints one line per false negative; ``--no-border`` detects
with the silhouette's corners (``DetectorParams.use_border`` off); ``--crops`` writes the
first ``--max-crops`` misses' pictures
(:func:`~localizer.evaluation.detection_analysis.miss_panel`) as
``OUT_DIR/<frame>_<sign>_<reason>.png``.

Exit status 0, or 1 with one ``error:`` line for a malformed or missing set or a PNG that
cannot be written.
"""

from __future__ import annotations

import argparse
import sys
from collections.abc import Sequence
from pathlib import Path

import cv2
import numpy as np

from localizer.errors import DatasetError
from localizer.evaluation.detection_analysis import (
    DetectionAnalysis,
    analyze_detection,
    miss_panel,
    value_bin,
)
from localizer.evaluation.perception_rows import PerceptionEvalParams
from localizer.io.signs import GroundTruthPlate, SignFrame
from localizer.perception.detect import DetectionTrace, DetectorParams
from localizer.perception.types import PlateDetection


def _write_png(path: Path, rgb: np.ndarray) -> None:
    if not cv2.imwrite(str(path), cv2.cvtColor(rgb, cv2.COLOR_RGB2BGR)):
        raise OSError(f"{path}: cannot write the PNG")


def print_analysis(a: DetectionAnalysis) -> None:
    reasons = a.reasons
    total_fn = sum(reasons.values())
    print(f"False negatives within {a.max_range_m:g} m: {total_fn}")
    print("  by reason (the last detector stage a region on the plate reached)")
    for reason, n in reasons.most_common():
        print(f"    {reason:34s} {n:5d}")
    families = [r for r, _ in reasons.most_common()]
    print()
    print("Recall by attribute (TP / TP+FN) and the FN by reason")
    header = "".join(f"{r[:11]:>12s}" for r in families)
    print(f"  {'attribute':26s} {'TP':>5s} {'FN':>5s} {'recall':>7s}{header}")
    for key, values in a.by_attribute.items():
        for value in sorted(values):
            tp, fn = values[value]
            row = "".join(f"{a.reasons_by_attribute[(key, value)][r]:12d}" for r in families)
            print(f"  {key + ' ' + value:26s} {tp:5d} {fn:5d} {tp / max(tp + fn, 1):7.3f}{row}")
    if not a.matched:
        return
    print()
    print("Corner errors of the matches, signed along the outward normal [px] "
          "(> 0: outside the plate); median (p90 of |e|)")
    names = ("TL", "TR", "BR", "BL")
    groups: dict[str, list[np.ndarray]] = {}
    for m in a.matched:
        for group in ("all", f"kind {m.kind}",
                      f"bearing {'+' if m.bearing_deg >= 0 else '-'}"
                      f"{value_bin(abs(m.bearing_deg), (0, 20, 35, 50, 65), '°')}"):
            groups.setdefault(group, []).append(m.signed_errors_px)
    print(f"  {'group':24s} {'n':>4s}  " + "  ".join(
        f"{n}-vert      {n}-horiz    " for n in names))
    for name in sorted(groups, key=lambda g: (g != "all", g)):
        e = np.array(groups[name])
        cells = []
        for k in range(4):
            for j in range(2):
                v = e[:, k, j]
                cells.append(f"{np.median(v):+5.2f} ({np.percentile(np.abs(v), 90):4.1f})")
        print(f"  {name:24s} {len(e):4d}  " + " ".join(cells))
    print("Largest corner error per matched plate [px] (tools/eval_perception.py's), "
          "median (p90), by how the corners were placed")
    for name, worst in sorted(a.worst_corner_error_by_placement.items()):
        print(f"  {name:24s} {len(worst):4d}  {np.median(worst):5.2f} "
              f"({np.percentile(worst, 90):5.2f})  false positives "
              f"{a.false_positives_by_placement[name]}")


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("dir", type=Path)
    parser.add_argument("--split", default="test")
    parser.add_argument("--limit", type=int, default=None)
    parser.add_argument("--max-range-m", type=float,
                        default=PerceptionEvalParams().max_range_m)
    parser.add_argument("--crops", type=Path, default=None, help="write missed-plate PNGs")
    parser.add_argument("--max-crops", type=int, default=40)
    parser.add_argument("--list", action="store_true", help="print every false negative")
    parser.add_argument("--no-border", action="store_true",
                        help="silhouette corners only (DetectorParams.use_border off)")
    args = parser.parse_args(argv)

    written = 0
    if args.crops is not None:
        args.crops.mkdir(parents=True, exist_ok=True)

    def write_crop(frame: SignFrame, plate: GroundTruthPlate, family: str,
                   trace: DetectionTrace, detections: Sequence[PlateDetection]) -> None:
        nonlocal written
        if args.crops is None or written >= args.max_crops:
            return
        name = f"{frame.frame_id}_{plate.sign_id}_{family.replace('/', '-')}"
        name = "".join(ch if ch.isalnum() or ch in "_-" else "_" for ch in name)
        _write_png(args.crops / f"{name}.png", miss_panel(frame.image, plate, trace, detections))
        written += 1

    try:
        analysis = analyze_detection(
            args.dir, args.split, limit=args.limit, max_range_m=args.max_range_m,
            detector=DetectorParams(use_border=not args.no_border), on_miss=write_crop)
    except (DatasetError, OSError) as err:
        print(f"error: {err}", file=sys.stderr)
        return 1
    if args.list:
        for miss in analysis.misses:
            print(f"FN {miss.frame_id} sign {miss.sign_id} {miss.reason:28s} "
                  + " ".join(f"{k}={v}" for k, v in miss.attributes.items())
                  + f" bearing={miss.bearing_deg:.0f}")
    print_analysis(analysis)
    return 0


if __name__ == "__main__":
    sys.exit(main())
