"""Benchmark: plate detection + rectification CPU time per frame, this tree's detector
against another revision's, on the same frames in one process, alternating frame by frame.

    .venv/bin/python tools/bench_detector.py SIGNS_DIR [--ref REV] [--split test] [--limit N]

Both revisions' detectors run on every frame of SIGNS_DIR's split, one after the other,
the order swapped every frame, each timed in CPU time (``time.process_time``: detection,
then the reader's rectification of each whole detection tall enough to read); a latency
is comparable only to the other revision's from the same run. Prints the frame count and
the load average, then per revision mean and p95 ms per frame, and over the frames without
a labelled plate (false detections included) mean, max and the worst four; last, how many
frames' detections (corners, precise, truncated) differ. ``REV`` (default ``HEAD``) is
any git revision: its whole ``localizer`` package is exported (``git archive``) and
imported beside this tree's as ``ref_localizer`` (its own imports renamed to match), so
a revision whose detector is a module and one whose detector is a package both load.

Exit status 0, or 1 with one ``error:`` line for a malformed or missing set.
"""

from __future__ import annotations

import argparse
import atexit
import importlib.util
import os
import re
import shutil
import statistics
import subprocess
import sys
import tempfile
import time
from pathlib import Path
from types import ModuleType

import numpy as np

import localizer.perception.detect as current_detect
import localizer.perception.rectify as current_rectify
from localizer.errors import DatasetError
from localizer.io.signs import read_sign_set
from localizer.perception.reader import ReaderParams

ROOT = Path(__file__).resolve().parents[1]
MIN_READ_HEIGHT_PX = ReaderParams().min_read_height_px  # what the reader rectifies


def _localizer_at(rev: str, workdir: Path) -> ModuleType:
    """The ``localizer`` package as it is at git revision ``rev``, imported as
    ``ref_localizer`` (every ``localizer`` import in it renamed to that)."""
    archive = subprocess.run(["git", "-C", str(ROOT), "archive", rev, "localizer"],
                             check=True, capture_output=True).stdout
    subprocess.run(["tar", "-x", "-C", str(workdir)], input=archive, check=True)
    package = workdir / "ref_localizer"
    (workdir / "localizer").rename(package)
    for path in package.rglob("*.py"):
        source = path.read_text(encoding="utf-8")
        path.write_text(_RENAME.sub("ref_localizer", source), encoding="utf-8")
    spec = importlib.util.spec_from_file_location(
        "ref_localizer", package / "__init__.py", submodule_search_locations=[str(package)])
    if spec is None or spec.loader is None:
        raise SystemExit(f"cannot load localizer at {rev}")
    module = importlib.util.module_from_spec(spec)
    sys.modules["ref_localizer"] = module  # submodules and dataclasses look it up
    spec.loader.exec_module(module)
    return module


_RENAME = re.compile(r"(?<![\w.])localizer(?=\.|\s+import\b|$)", re.MULTILINE)


def _time_frame(detect: ModuleType, rectify: ModuleType, detector: object, image: np.ndarray,
                K: np.ndarray) -> tuple[float, list[tuple[bytes, bool, bool]]]:
    t0 = time.process_time()
    result = detector.detect(image, (image.shape[1], image.shape[0]))  # type: ignore[attr-defined]
    for det in result.detections:
        if not det.truncated and det.height_px >= MIN_READ_HEIGHT_PX:
            rectify.rectify_plate(image, det.corners_px, K)
    elapsed = (time.process_time() - t0) * 1e3
    return elapsed, [(d.corners_px.tobytes(), d.precise, d.truncated) for d in result.detections]


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("dir", type=Path, help="a 'minesim signs' output folder")
    parser.add_argument("--ref", default="HEAD", help="git revision to compare with")
    parser.add_argument("--split", default="test")
    parser.add_argument("--limit", type=int, default=None, help="first N frames only")
    args = parser.parse_args(argv)
    if not args.dir.is_dir():
        parser.error(f"{args.dir} is not a folder")
    tmp = tempfile.mkdtemp(prefix="bench_detector_")
    atexit.register(shutil.rmtree, tmp, True)  # the reference's lazy imports read it
    _localizer_at(args.ref, Path(tmp))
    ref_detect = importlib.import_module("ref_localizer.perception.detect")
    ref_rectify = importlib.import_module("ref_localizer.perception.rectify")
    runs = {"this tree": (current_detect, current_rectify, current_detect.PlateDetector()),
            f"ref {args.ref}": (ref_detect, ref_rectify, ref_detect.PlateDetector())}
    times: dict[str, list[float]] = {name: [] for name in runs}
    no_plate: dict[str, list[tuple[float, str]]] = {name: [] for name in runs}
    differing = 0
    order = list(runs)
    try:
        for k, frame in enumerate(read_sign_set(args.dir, args.split, args.limit).frames()):
            outputs = {}
            for name in (order if k % 2 == 0 else order[::-1]):
                detect, rectify, detector = runs[name]
                ms, outputs[name] = _time_frame(detect, rectify, detector, frame.image,
                                                frame.camera.K)
                times[name].append(ms)
                if not any(p.labelled for p in frame.plates):  # ground truth: same frames
                    no_plate[name].append((ms, frame.frame_id))
            differing += outputs[order[0]] != outputs[order[1]]
    except DatasetError as err:
        print(f"error: {err}", file=sys.stderr)
        return 1
    print(f"{len(times[order[0]])} frames, load average {os.getloadavg()}")
    for name in order:
        t = times[name]
        quiet = no_plate[name]
        worst = sorted(quiet, reverse=True)[:4]
        print(f"  {name:16s} mean {statistics.fmean(t):6.2f} ms  p95 {np.percentile(t, 95):6.2f}"
              f"  no plate ({len(quiet)}): mean "
              f"{statistics.fmean(m for m, _ in quiet) if quiet else float('nan'):5.2f} max "
              f"{max((m for m, _ in quiet), default=float('nan')):5.2f}  worst "
              + ", ".join(f"{fid} {m:.1f}" for m, fid in worst))
    print(f"  frames whose detections differ: {differing}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
