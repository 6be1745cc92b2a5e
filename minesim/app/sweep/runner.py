"""Run a sweep: validate, plan, connect the executor, run what is missing, aggregate.

Order matters for bad input: the sweep file (every override on every scenario), the
output folder and the executor (a Ray address that does not answer) are all checked
before the output folder is created or any run starts, so a bad sweep writes nothing.

Resume: ``OUT/sweep.json`` records the sweep (its spec and the run ids); starting the
same sweep on the same OUT again skips every run whose folder exists (ok or failed;
``retry_failed`` redoes the failed ones) and removes the temporary folders of runs that
were interrupted, then runs the rest. A different sweep into the same OUT is an error.
"""

from __future__ import annotations

import json
import shutil
import sys
import time
from collections.abc import Callable
from dataclasses import dataclass
from pathlib import Path

from minesim.app.sweep.aggregate import write_aggregate
from minesim.app.sweep.executors import Executor, LocalPool, RayExecutor
from minesim.app.sweep.jobs import STATUS_OK, RunOutcome, execute_run, read_outcome
from minesim.app.sweep.plan import plan_runs
from minesim.app.sweep.spec import SweepSpecError, load_sweep
from minesim.errors import MinesimError

SWEEP_JSON = "sweep.json"


class SweepOutputError(MinesimError):
    """OUT holds something that is not this sweep."""


@dataclass(frozen=True)
class SweepResult:
    out_dir: Path
    planned: int
    skipped: int  # finished before this call
    ran: int
    failed: int  # failed runs among all finished ones
    wall_s: float


def _sweep_record(spec_json: dict, run_ids: list[str]) -> str:
    return json.dumps({"spec": spec_json, "runs": run_ids}, indent=2, sort_keys=True) + "\n"


def run_sweep(
    spec_path: str | Path,
    out_dir: str | Path,
    executor: Executor | None = None,
    *,
    quiet: bool = False,
    retry_failed: bool = False,
    echo: Callable[[str], None] | None = None,
) -> SweepResult:
    """Run the sweep of ``spec_path`` into ``out_dir`` with ``executor`` (default a
    one-worker :class:`LocalPool`); see the module docstring. Raises SweepSpecError,
    SweepOutputError or ExecutorError before anything is written."""
    from tqdm import tqdm

    t0 = time.perf_counter()
    spec, scenarios = load_sweep(spec_path)
    out = Path(out_dir)
    jobs = plan_runs(spec, scenarios, out)
    # what the results depend on (resources only tell Ray what a run needs)
    record = _sweep_record(
        spec.model_dump(mode="json", exclude={"resources"}), [j.run_id for j in jobs]
    )
    if out.exists():
        existing = out / SWEEP_JSON
        if not existing.is_file():
            raise SweepOutputError(f"{out} exists and is no sweep folder (no {SWEEP_JSON})")
        if existing.read_text(encoding="utf-8") != record:
            raise SweepOutputError(
                f"{out} holds another sweep ({SWEEP_JSON} differs); choose another -o"
            )
    executor = executor if executor is not None else LocalPool(1)
    if isinstance(executor, RayExecutor):
        executor.resources = spec.resources
        executor.connect()  # an address that does not answer fails here, nothing written
    runs_dir = out / "runs"
    runs_dir.mkdir(parents=True, exist_ok=True)
    if not (out / SWEEP_JSON).is_file():
        tmp = out / f".{SWEEP_JSON}.tmp"
        tmp.write_text(record, encoding="utf-8")
        tmp.replace(out / SWEEP_JSON)
    for stale in runs_dir.glob(".*.tmp-*"):  # runs interrupted mid-way
        shutil.rmtree(stale, ignore_errors=True)

    todo = []
    for job in jobs:
        outcome = read_outcome(job.run_dir)
        if outcome is None or (retry_failed and outcome.status != STATUS_OK):
            todo.append(job)
    skipped = len(jobs) - len(todo)
    write = echo or (lambda line: tqdm.write(line, file=sys.stderr))
    desc = getattr(executor, "describe", lambda: type(executor).__name__)()
    write(f"sweep {spec.name}: {len(jobs)} runs, {skipped} already done, {len(todo)} to run"
          f" ({desc})")
    bar = tqdm(total=len(jobs), initial=skipped, unit="run", desc=f"sweep {spec.name}",
               disable=quiet, file=sys.stderr, dynamic_ncols=True)
    ran = 0
    try:
        for outcome in executor.run(todo, execute_run):
            ran += 1
            write(_outcome_line(outcome))
            bar.update(1)
    finally:
        bar.close()
        if isinstance(executor, RayExecutor):
            executor.close()
    rows = write_aggregate(out, spec.name, jobs)
    failed = len({r["run_id"] for r in rows if r["status"] != STATUS_OK})
    return SweepResult(out, len(jobs), skipped, ran, failed, time.perf_counter() - t0)


def _outcome_line(o: RunOutcome) -> str:
    if o.status == STATUS_OK:
        return (f"  ok      {o.run_id}  {o.wall_s:6.1f} s wall, {o.cpu_s:6.1f} s CPU,"
                f" {o.peak_rss_mb:5.0f} MB")
    return f"  FAILED  {o.run_id}: {o.error}"


__all__ = ["SweepOutputError", "SweepResult", "SweepSpecError", "run_sweep"]
