"""The `localizer` command line (an edge: argument parsing, messages, exit codes).

``localizer run INPUT --map MAPDIR -o OUT``: localize a recording, a dataset folder
(meta.yaml) or a rosbag2 (a folder with metadata.yaml, or one .mcap / .db3 file), with
every method, and write estimates, metrics and the report (docs/ros2.md). Imports nothing
of ``minesim``. A package, not a top-level module: the localizer's top-level modules are
its shared vocabulary (tests/test_architecture.py), and a command line is an edge.

Exit status: 0 success, 2 bad input (one line ``localizer: error: ...``; nothing written),
1 unexpected failure.
"""

from __future__ import annotations

import argparse
import math
import sys
from pathlib import Path
from typing import TYPE_CHECKING, Any

from localizer.errors import LocalizerError

if TYPE_CHECKING:
    from localizer.evaluation.metrics import PlanarTrajectory
    from localizer.pipeline.offline import Recording

EXIT_BAD_INPUT = 2
EXIT_UNEXPECTED = 1


class UsageError(LocalizerError):
    """A command-line argument is malformed, contradictory or would overwrite output."""


def input_kind(path: Path) -> str:
    """"dataset" (a folder with meta.yaml) or "rosbag2" (a folder with metadata.yaml, or a
    .mcap / .db3 file); UsageError otherwise."""
    if path.is_dir():
        if (path / "meta.yaml").is_file():
            return "dataset"
        if (path / "metadata.yaml").is_file():
            return "rosbag2"
        raise UsageError(f"{path}: neither a dataset folder (meta.yaml) nor a rosbag2 folder"
                         " (metadata.yaml)")
    if path.is_file() and path.suffix in (".mcap", ".db3"):
        return "rosbag2"
    if not path.exists():
        raise UsageError(f"{path}: no such input")
    raise UsageError(f"{path}: not a dataset folder, rosbag2 folder, .mcap or .db3 file")


def parse_start(text: str) -> tuple[float, float, float]:
    """--start X,Y,YAW_DEG as (x [m], y [m], yaw [rad])."""
    parts = text.split(",")
    try:
        x, y, yaw_deg = (float(p) for p in parts)
    except ValueError:
        raise UsageError(f"--start: expected X,Y,YAW_DEG (metres, metres, degrees), got"
                         f" {text!r}") from None
    if not all(math.isfinite(v) for v in (x, y, yaw_deg)):
        raise UsageError(f"--start: values must be finite, got {text!r}")
    return x, y, math.radians(yaw_deg)


def truth_from_file(path: Path, origin_ns: int, first_t_s: float) -> PlanarTrajectory:
    """A TUM file in the input's clock: stamps parsed exactly to ns, ``origin_ns``
    subtracted (0 for a dataset folder, the bag's time origin for a rosbag2)."""
    import numpy as np

    from localizer.evaluation.metrics import PlanarTrajectory
    from localizer.io.trajectory import read_tum_stamped

    t_ns, traj = read_tum_stamped(path)
    rel = [int(t) - origin_ns for t in t_ns.tolist()]
    t_s = [t / 1_000_000_000 for t in rel]
    if t_s[-1] < first_t_s:
        clock = ("ROS time [s] (header stamps)" if origin_ns else "the dataset's time [s]")
        raise UsageError(
            f"{path}: its stamps ({t_s[0]:.3f} .. {t_s[-1]:.3f} s after the input's origin)"
            f" all precede the input (first message at {first_t_s:.3f} s): a clock mismatch?"
            f" --ground-truth must be in {clock}")
    return PlanarTrajectory(np.asarray(t_s), traj.x_m, traj.y_m, traj.theta_rad)


def _load(args: argparse.Namespace) -> tuple[Recording, int, int, list[str]]:
    """The recording, the origin [ns] of --ground-truth stamps (0 for a dataset folder),
    the ROS stamp [ns] of its t = 0 (for --bag-out) and the lines to print about it."""
    path = Path(args.input)
    kind = input_kind(path)
    if kind == "dataset":
        if args.topics:
            raise UsageError("--topics applies to a rosbag2 input, not a dataset folder")
        if args.ground_truth == "topic":
            raise UsageError("--ground-truth topic needs a rosbag2 input; give a TUM file")
        from localizer.io.dataset import load_dataset
        from localizer.io.ros2.conventions import EPOCH_NS
        from localizer.pipeline.offline import DatasetRecording

        recording = DatasetRecording(load_dataset(path), str(args.input))
        return recording, 0, EPOCH_NS, []
    from localizer.io.ros2.reader import load_rosbag
    from localizer.io.ros2.topics import DEFAULT_TOPICS, load_topic_map

    topics = load_topic_map(args.topics) if args.topics else DEFAULT_TOPICS
    if args.ground_truth == "topic" and topics.ground_truth is None:
        raise UsageError(f"--ground-truth topic: the topic map {topics.source} names no"
                         " ground_truth topic")
    bag = load_rosbag(path, topics)
    lines = [f"info: {note}" for note in bag.notes]
    if args.start:
        lines.append("info: start pose from --start")
    elif bag.start_pose is not None:
        lines.append(f"info: start pose from the {bag.start_source}")
    return bag, bag.time_origin_ns, bag.time_origin_ns, lines


def _first_t_s(recording: Any) -> float:
    for msg in recording.messages(with_frames=False):
        return float(msg.t_s)
    raise UsageError("the recording has no IMU or odometry messages")


def _cmd_run(args: argparse.Namespace) -> int:
    from localizer.io.output import atomic_output_dir
    from localizer.io.prior_map import load_prior_map
    from localizer.pipeline.cli_options import front_end_factory_from_args, methods_from_args
    from localizer.pipeline.offline import localize_recording
    from localizer.pipeline.start import start_fix

    out = Path(args.output)
    if out.exists() and not args.force:
        raise UsageError(f"{out} exists; pass --force to replace it")
    bag_out = Path(args.bag_out) if args.bag_out else None
    if bag_out is not None and bag_out.exists() and not args.force:
        raise UsageError(f"{bag_out} exists; pass --force to replace it")
    if bag_out is not None and bag_out.resolve().is_relative_to(out.resolve()):
        raise UsageError(f"--bag-out {bag_out} is inside -o {out}, which is replaced whole;"
                         " give a path beside it")
    try:
        methods = methods_from_args(args)
    except ValueError as err:
        raise UsageError(str(err)) from None
    front_end_factory = front_end_factory_from_args(args)
    start_xy_yaw = parse_start(args.start) if args.start else None
    prior = load_prior_map(args.map)
    recording, origin_ns, ros_origin_ns, lines = _load(args)
    for line in lines:
        print(f"localizer: {line}", file=sys.stderr)
    for warning in recording.warnings:
        print(f"localizer: warning: {warning}", file=sys.stderr)
    first = _first_t_s(recording)
    start = start_fix(first, *start_xy_yaw) if start_xy_yaw is not None else None
    truth = None
    if args.ground_truth not in (None, "topic"):
        truth = truth_from_file(Path(args.ground_truth), origin_ns, first)
    elif args.ground_truth == "topic" and recording.ground_truth is None:
        raise UsageError("--ground-truth topic: the bag's ground-truth topic has no poses")

    from tqdm import tqdm

    bar = tqdm(total=None, unit=" s", desc=f"localize {Path(args.input).name}",
               disable=args.quiet)
    try:
        with atomic_output_dir(out, args.force) as tmp:
            result = localize_recording(
                recording, prior, tmp, methods, front_end_factory, start=start,
                ground_truth=truth, on_progress=lambda t: bar.update(1))
            if bag_out is not None:  # inside: a failed bag leaves no output folder either
                from localizer.io.ros2.writer import write_pose_estimates

                write_pose_estimates(bag_out, result.estimates, time_origin_ns=ros_origin_ns,
                                     force=args.force)
    finally:
        bar.close()
    import json

    summary = json.loads((out / "metrics.json").read_text(encoding="utf-8"))["methods"]
    if result.metrics:
        print(f"  {'method':<22s} {'MeanAE':>8s} {'MaxAE':>8s} {'angle':>7s} status")
        for name, m in result.metrics.items():
            print(f"  {name:<22s} {m.mean_ae_m:8.3f} {m.max_ae_m:8.3f}"
                  f" {m.angle_mean_ae_deg:7.3f} {summary[name]['final_status']}")
    else:
        print("  no ground truth: no error metrics")
        for name, entry in summary.items():
            print(f"  {name:<22s} {entry['final_status']}  fixes used"
                  f" {entry['fixes_used']} / {entry['fixes_offered']}")
    print(f"  report: {out / 'report.md'}")
    if bag_out is not None:
        print(f"  estimates bag: {bag_out}")
    return 0


def build_parser() -> argparse.ArgumentParser:
    from localizer.pipeline.cli_options import add_method_options

    parser = argparse.ArgumentParser(prog="localizer", description=__doc__.splitlines()[0])
    sub = parser.add_subparsers(dest="command", required=True)
    r = sub.add_parser("run", help="localize a dataset folder or a rosbag2 with every method")
    r.add_argument("input", help="dataset folder (meta.yaml), rosbag2 folder, .mcap or .db3")
    r.add_argument("--map", required=True, metavar="MAPDIR",
                   help="prior map folder (landmarks.json, boundary.geojson, dictionary.txt)")
    r.add_argument("-o", "--output", required=True, help="output folder (written atomically)")
    add_method_options(r)
    r.add_argument("--topics", metavar="FILE",
                   help="topic map YAML for a rosbag2 (default: the topics minesim export"
                        " writes)")
    r.add_argument("--ground-truth", metavar="FILE.tum|topic",
                   help="evaluate against a TUM file in the input's clock (a bag: ROS time"
                        " [s]), or 'topic': the topic map's ground-truth topic")
    r.add_argument("--start", metavar="X,Y,YAW_DEG",
                   help="start pose (x [m], y [m], yaw [deg] in the map frame); overrides the"
                        " input's initial pose topic or first ground-truth pose")
    r.add_argument("--bag-out", metavar="PATH",
                   help="also write the estimates as a rosbag2 (PoseWithCovarianceStamped)")
    r.add_argument("--force", action="store_true", help="replace existing outputs")
    r.add_argument("--quiet", action="store_true", help="no progress bar")
    r.set_defaults(func=_cmd_run)
    return parser


def main(argv: list[str] | None = None) -> int:
    args = build_parser().parse_args(argv)
    try:
        return int(args.func(args))
    except LocalizerError as err:
        print(f"localizer: error: {err}", file=sys.stderr)
        return EXIT_BAD_INPUT
    except KeyboardInterrupt:
        print("localizer: interrupted", file=sys.stderr)
        return 130
    except Exception:
        import traceback

        traceback.print_exc()
        print("localizer: unexpected error (a bug: please report it with the above)",
              file=sys.stderr)
        return EXIT_UNEXPECTED

