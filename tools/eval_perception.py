"""Evaluate sign perception on a held-out sign-image set (``minesim signs``): a table.

    .venv/bin/python tools/eval_perception.py DIR [--split test] [--limit N]
        [--max-range-m 12] [--no-ocr] [--recognizer crnn|rapidocr] [--full-frame-limit N]
        [--floor-noise-px 0.1,0.25] [--json OUT]

DIR is a ``minesim signs`` output folder (the format: :mod:`localizer.io.signs`). Runs
:func:`localizer.evaluation.perception.evaluate_perception` (its rows and ground-truth
rules; defaults :class:`~localizer.evaluation.perception_rows.PerceptionEvalParams`') and
prints its table (:func:`~localizer.evaluation.perception_table.format_table`); ``--json``
also writes the figures (``report_to_dict``), replacing OUT whole.

Exit status 0; 2 for refused arguments; 1 with one ``error:`` line for a malformed set.
"""

from __future__ import annotations

import argparse
import json
import math
import sys
from dataclasses import replace
from pathlib import Path

from localizer.errors import DatasetError
from localizer.evaluation.perception import evaluate_perception
from localizer.evaluation.perception_rows import PerceptionEvalParams
from localizer.evaluation.perception_table import format_table, report_to_dict
from localizer.perception.pnp import PnPParams
from localizer.perception.reader import ReaderParams


def _noise_levels(text: str) -> tuple[float, ...]:
    try:
        levels = tuple(float(v) for v in text.split(",") if v.strip())
    except ValueError as err:
        raise argparse.ArgumentTypeError(
            f"not a comma-separated list of numbers: {text!r}") from err
    if not all(math.isfinite(v) and v > 0 for v in levels):
        raise argparse.ArgumentTypeError(f"noise levels must be finite and > 0: {text!r}")
    return levels


def main(argv: list[str] | None = None) -> int:
    defaults = PerceptionEvalParams()
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("dir", type=Path, help="a 'minesim signs' output folder")
    parser.add_argument("--split", default="test")
    parser.add_argument("--limit", type=int, default=None, help="first N frames only")
    parser.add_argument("--max-range-m", type=float, default=defaults.max_range_m)
    parser.add_argument("--no-ocr", action="store_true", help="detection and latency only")
    parser.add_argument("--recognizer", default=None,
                        help="recognizer backend (default: ReaderParams', the CRNN)")
    parser.add_argument("--full-frame-limit", type=int, default=defaults.full_frame_limit,
                        help="frames (with readable plates) for full-frame OCR; 0: none")
    parser.add_argument("--prior-sigma-m", type=float, default=defaults.prior_sigma_m,
                        help="prior pose error for matching and PnP, per axis [m]")
    parser.add_argument("--prior-sigma-deg", type=float, default=defaults.prior_sigma_deg,
                        help="prior heading error [deg]")
    parser.add_argument("--corner-sigma-px", type=float, default=PnPParams().corner_sigma_px,
                        help="corner noise PnP assumes (covariance and gates) where the "
                        "detector states none, and for the true corners [px]")
    parser.add_argument("--floor-noise-px", type=_noise_levels,
                        default=defaults.floor_noise_px,
                        help="comma-separated corner noise levels [px] of PnP's precision "
                        "floor rows; '' for none")
    parser.add_argument("--json", type=Path, default=None, help="also write the figures")
    args = parser.parse_args(argv)
    if not args.dir.is_dir():
        parser.error(f"{args.dir} is not a folder")
    try:
        params = replace(defaults, max_range_m=args.max_range_m,
                         full_frame_limit=args.full_frame_limit,
                         prior_sigma_m=args.prior_sigma_m, prior_sigma_deg=args.prior_sigma_deg,
                         floor_noise_px=args.floor_noise_px)
    except ValueError as err:
        parser.error(str(err))
    reader = ReaderParams(recognizer=args.recognizer) if args.recognizer else ReaderParams()
    try:
        report = evaluate_perception(args.dir, args.split, limit=args.limit, params=params,
                                     reader=reader,
                                     pnp=PnPParams(corner_sigma_px=args.corner_sigma_px),
                                     read_text=not args.no_ocr)
    except DatasetError as err:
        print(f"error: {err}", file=sys.stderr)
        return 1
    print(format_table(report), end="")
    if args.json is not None:
        tmp = args.json.with_name(args.json.name + ".tmp")
        tmp.write_text(json.dumps(report_to_dict(report), indent=1, default=float),
                       encoding="utf-8")
        tmp.replace(args.json)
    return 0


if __name__ == "__main__":
    sys.exit(main())
