"""Benchmark: export a recorded dataset as a rosbag2 bag (``minesim export``) and report
its time and size.

    .venv/bin/python tools/bench_export.py DATASET [--storage mcap|sqlite3]
        [--distro humble|jazzy] [--raw-images] [--out BAG]

Runs :func:`minesim.app.export.export_rosbag2` on the dataset folder DATASET into ``--out``
(kept; replaced if it exists) or a temporary folder (removed), and prints the export's wall
time against the target (``TARGET_S`` for the paper route), the drive time it covers, the
bag's size [MB = 1e6 bytes], MB per minute of drive, messages per second of wall time, and
the message count of every topic.

Exit status 0, or 1 with one ``error:`` line for a folder that is not a dataset (the line
names the missing file), a malformed one, or an unknown storage or distro.
"""

from __future__ import annotations

import argparse
import sys
import tempfile
from pathlib import Path

from localizer.errors import LocalizerError
from minesim.app.export import export_rosbag2

TARGET_S = 60.0  # the paper route's drive (~520 s of data) should export within a minute


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("dataset", help="dataset folder (minesim drive --record)")
    parser.add_argument("--storage", default="mcap", help="mcap (default) or sqlite3")
    parser.add_argument("--distro", default="humble", help="humble (default) or jazzy")
    parser.add_argument("--raw-images", action="store_true", help="also write rgb8 images")
    parser.add_argument("--out", default=None, help="keep the bag here (replaced if present)")
    args = parser.parse_args(argv)
    with tempfile.TemporaryDirectory() as tmp:
        out = Path(args.out) if args.out else Path(tmp) / "bag"
        try:
            s = export_rosbag2(
                args.dataset,
                out,
                storage=args.storage,
                distro=args.distro,
                raw_images=args.raw_images,
                force=args.out is not None,
            )
        except LocalizerError as err:
            print(f"error: {err}", file=sys.stderr)
            return 1
    print(
        f"{Path(args.dataset).name}: {s.duration_s:.1f} s of drive, {s.storage}, {s.distro}"
        f"{', raw images' if args.raw_images else ''}"
    )
    print(f"export wall time: {s.seconds:.1f} s (target for the paper route <= {TARGET_S:.0f} s)")
    print(
        f"bag size: {s.bag_bytes / 1e6:.1f} MB, {s.mb_per_minute:.1f} MB per minute of drive;"
        f" {s.messages} messages, {s.messages / s.seconds:.0f} messages/s"
    )
    for topic, count in s.counts.items():
        print(f"  {topic:<30s} {count:8d}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
