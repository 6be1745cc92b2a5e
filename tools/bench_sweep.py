"""Benchmark: the same sweep on 1 local worker, then on 2, side by side in one call.

    .venv/bin/python tools/bench_sweep.py [--scenario short] [--seeds 8]
        [--max-sim-time S] [--keep DIR]

Runs ``--seeds`` seeds of ``--scenario`` (the whole route unless ``--max-sim-time``; the
five methods, sign front end on) with ``LocalPool(1)`` and then ``LocalPool(2)`` into
temporary folders (or DIR/w1 and DIR/w2, replaced), and prints each sweep's wall time, the
ratio 2 workers / 1 worker (the target is at most ``TARGET_RATIO``), CPU seconds per run
and the peak RSS of a worker per run (median and max), and whether the two summaries agree
(they must: the executor never changes a result).

Exit status 0; 1 with one ``error:`` line for a bad argument or a run that failed.
"""

from __future__ import annotations

import argparse
import shutil
import statistics
import sys
import tempfile
import time
from pathlib import Path

import yaml

from minesim.app.sweep.aggregate import EXECUTION_COLUMNS, read_summary
from minesim.app.sweep.executors import LocalPool
from minesim.app.sweep.runner import run_sweep
from minesim.errors import MinesimError

TARGET_RATIO = 0.6


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--scenario", default="short", help="built-in name or file (short)")
    parser.add_argument("--seeds", type=int, default=8, help="number of seeds (default 8)")
    parser.add_argument("--max-sim-time", type=float, default=None, help="cut each drive [s]")
    parser.add_argument("--keep", default=None, help="keep the sweeps in DIR/w1 and DIR/w2")
    args = parser.parse_args(argv)
    if args.seeds < 1:
        print(f"error: --seeds must be at least 1, got {args.seeds}", file=sys.stderr)
        return 1
    spec = {"name": "bench", "scenarios": [str(Path(args.scenario).resolve())
                                           if Path(args.scenario).is_file() else args.scenario],
            "seeds": {"start": 0, "stop": args.seeds}}
    if args.max_sim_time is not None:
        spec["max_sim_time_s"] = args.max_sim_time
    with tempfile.TemporaryDirectory() as tmp:
        root = Path(args.keep) if args.keep else Path(tmp)
        root.mkdir(parents=True, exist_ok=True)
        spec_path = root / "bench_sweep.yaml"
        spec_path.write_text(yaml.safe_dump(spec), encoding="utf-8")
        walls, rows = {}, {}
        for workers in (1, 2):
            out = root / f"w{workers}"
            shutil.rmtree(out, ignore_errors=True)
            t0 = time.perf_counter()
            try:
                result = run_sweep(spec_path, out, LocalPool(workers), quiet=True,
                                   echo=lambda line: print(line, file=sys.stderr))
            except MinesimError as err:
                print(f"error: {err}", file=sys.stderr)
                return 1
            walls[workers] = time.perf_counter() - t0
            if result.failed:
                print(f"error: {result.failed} runs failed, see {out / 'report.md'}",
                      file=sys.stderr)
                return 1
            rows[workers] = read_summary(out)
    ratio = walls[2] / walls[1]
    print(f"{args.seeds} seeds of {args.scenario}"
          f"{f' ({args.max_sim_time:g} s drives)' if args.max_sim_time else ' (whole route)'}")
    for workers in (1, 2):
        per_run = {r["run_id"]: r for r in rows[workers]}.values()
        cpu = [float(r["cpu_s"]) for r in per_run]
        wall = [float(r["wall_s"]) for r in per_run]
        rss = [float(r["peak_rss_mb"]) for r in per_run]
        plural = "s" if workers > 1 else " "
        print(f"  {workers} worker{plural}: sweep {walls[workers]:7.1f} s wall;"
              f" per run {statistics.median(wall):5.1f} s wall, {statistics.median(cpu):5.1f} s"
              f" CPU (median); worker peak RSS {statistics.median(rss):4.0f} MB median,"
              f" {max(rss):4.0f} MB max")
    print(f"  ratio 2 workers / 1 worker: {ratio:.2f} (target <= {TARGET_RATIO})")

    def strip(rs: list[dict[str, str]]) -> list[dict[str, str]]:
        return [{k: v for k, v in r.items() if k not in EXECUTION_COLUMNS} for r in rs]

    print(f"  summaries agree (execution columns aside): {strip(rows[1]) == strip(rows[2])}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
