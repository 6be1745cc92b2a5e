"""Benchmark: time `minesim build` of a scenario (default: the paper route), by stage.

    .venv/bin/python tools/bench_build.py [scenario.yaml] [--repeat N]

Prints wall seconds per stage and in total (median over repeats).
"""

from __future__ import annotations

import argparse
import statistics
import sys
import tempfile
import time
from pathlib import Path

from minesim.build import build_world_files
from minesim.scenario import load_scenario

ROOT = Path(__file__).resolve().parents[1]


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("scenario", nargs="?", default=str(ROOT / "scenarios/paper_route.yaml"))
    parser.add_argument("--repeat", type=int, default=3)
    args = parser.parse_args(argv)

    totals: list[float] = []
    stages: dict[str, list[float]] = {}
    for _ in range(args.repeat):
        with tempfile.TemporaryDirectory() as tmp:
            t0 = time.perf_counter()
            scenario = load_scenario(args.scenario)
            result = build_world_files(scenario, Path(tmp) / "out")
            totals.append(time.perf_counter() - t0)
            for name, sec in result.timings.items():
                stages.setdefault(name, []).append(sec)
    print(f"scenario: {args.scenario}")
    print(f"route length: {result.route_length_m:.1f} m, signs: {result.n_signs}")
    for name, secs in stages.items():
        print(f"  {name:<12s} {statistics.median(secs):7.3f} s")
    print(f"total build (median of {args.repeat}): {statistics.median(totals):.3f} s")
    return 0


if __name__ == "__main__":
    sys.exit(main())
