"""Benchmark: time `minesim build` of a scenario (default: the paper route), by stage.

    .venv/bin/python tools/bench_build.py [SCENARIO] [--repeat N]

SCENARIO is a scenario YAML file or a built-in scenario's name (default ``paper_route``;
:func:`minesim.scenario.load_scenario`). Builds it ``--repeat`` times into a temporary
folder (loading the scenario included) and prints the scenario, the route length and sign
count, the median wall seconds of each stage and of the whole build.

Exit status 0, or 1 with one ``error:`` line for an invalid scenario or route.
"""

from __future__ import annotations

import argparse
import statistics
import sys
import tempfile
import time
from pathlib import Path

from minesim.build import build_world_files
from minesim.errors import MinesimError
from minesim.scenario import load_scenario


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("scenario", nargs="?", default="paper_route",
                        help="a scenario YAML file or a built-in scenario's name")
    parser.add_argument("--repeat", type=int, default=3)
    args = parser.parse_args(argv)
    if args.repeat < 1:
        parser.error("--repeat must be >= 1")

    totals: list[float] = []
    stages: dict[str, list[float]] = {}
    try:
        for _ in range(args.repeat):
            with tempfile.TemporaryDirectory() as tmp:
                t0 = time.perf_counter()
                scenario = load_scenario(args.scenario)
                result = build_world_files(scenario, Path(tmp) / "out")
                totals.append(time.perf_counter() - t0)
                for name, sec in result.timings.items():
                    stages.setdefault(name, []).append(sec)
    except MinesimError as err:
        print(f"error: {err}", file=sys.stderr)
        return 1
    print(f"scenario: {args.scenario}")
    print(f"route length: {result.route_length_m:.1f} m, signs: {result.n_signs}")
    for name, secs in stages.items():
        print(f"  {name:<12s} {statistics.median(secs):7.3f} s")
    print(f"total build (median of {args.repeat}): {statistics.median(totals):.3f} s")
    return 0


if __name__ == "__main__":
    sys.exit(main())
