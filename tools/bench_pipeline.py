"""Benchmark: the main job end to end — drive the paper route, localize online with every
method, write the report — with the wall-time breakdown and the Table 2 figures.

    .venv/bin/python tools/bench_pipeline.py [SCENARIO] [--ablations] [--out DIR]

SCENARIO is a scenario YAML file or a built-in scenario's name (default ``paper_route``;
:func:`minesim.scenario.load_scenario`). Runs
:func:`minesim.app.online.drive_and_localize` with the default front end and methods (and
the ablations with ``--ablations``) into ``--out`` (kept) or a temporary folder, and prints
the distance and simulated time, the end-to-end wall time, the run's own timings by part
(its ``metrics.json``) and, per method, MinAE, MeanAE, MaxAE, heading MeanAE, RMSE and p95
(seed Table 2's columns; metres and degrees).

Exit status 0, or 1 with one ``error:`` line for an invalid scenario or route.
"""

from __future__ import annotations

import argparse
import json
import sys
import tempfile
import time
from pathlib import Path

from localizer.perception.frontend import build_front_end
from localizer.pipeline.methods import select_methods
from minesim.app.online import drive_and_localize
from minesim.errors import MinesimError
from minesim.scenario import load_scenario


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("scenario", nargs="?", default="paper_route",
                        help="a scenario YAML file or a built-in scenario's name")
    parser.add_argument("--ablations", action="store_true")
    parser.add_argument("--out", default=None, help="keep the outputs here")
    args = parser.parse_args(argv)
    try:
        scenario = load_scenario(args.scenario)
    except MinesimError as err:
        print(f"error: {err}", file=sys.stderr)
        return 1
    with tempfile.TemporaryDirectory() as tmp:
        out = Path(args.out) if args.out else Path(tmp) / "out"
        t0 = time.perf_counter()
        summary, result = drive_and_localize(
            scenario,
            out,
            select_methods(ablations=args.ablations),
            build_front_end,
            force=True,
        )
        wall = time.perf_counter() - t0
        timings = json.loads((out / "metrics.json").read_text())["timings_s"]
    print(
        f"scenario {scenario.name}: {summary.distance_m:.0f} m,"
        f" {summary.sim_time_s:.0f} s simulated"
    )
    print(f"end-to-end wall time: {wall:.1f} s ({wall / 60:.2f} min)")
    for part, sec in timings.items():
        print(f"  {part:<40s} {sec:7.1f} s")
    print(
        f"{'method':<20s} {'MinAE':>7s} {'MeanAE':>7s} {'MaxAE':>7s} {'angle':>7s}"
        f" {'RMSE':>7s} {'p95':>7s}"
    )
    for name, m in result.metrics.items():
        print(
            f"{name:<20s} {m.min_ae_m:7.3f} {m.mean_ae_m:7.3f} {m.max_ae_m:7.3f}"
            f" {m.angle_mean_ae_deg:7.3f} {m.rmse_m:7.3f} {m.p95_m:7.3f}"
        )
    return 0


if __name__ == "__main__":
    sys.exit(main())
