"""Expand a validated sweep into its runs: scenario x override combination x seed.

Each run has a stable id from its scenario name, seed and override values (readable,
sanitised for a folder name) plus a short hash of the same, so ids never collide however
the values sanitise: ``short__seed3__sensors.imu.grade=ideal__1a2b3c4d``.
"""

from __future__ import annotations

import hashlib
import json
import re
from pathlib import Path
from typing import Any

from minesim.app.sweep.jobs import RunJob
from minesim.app.sweep.spec import SweepSpec, apply_overrides, scenario_data
from minesim.scenario import Scenario

_UNSAFE = re.compile(r"[^A-Za-z0-9_.=+-]+")


def run_id(scenario: str, seed: int, overrides: tuple[tuple[str, Any], ...]) -> str:
    """The run's folder name (see the module docstring); the same inputs, the same id."""
    parts = [scenario, f"seed{seed}"]
    parts += [_UNSAFE.sub("-", f"{path}={json.dumps(value, sort_keys=True)}".replace('"', ""))
              for path, value in overrides]
    key = json.dumps([scenario, seed, [[p, v] for p, v in overrides]], sort_keys=True)
    digest = hashlib.sha1(key.encode()).hexdigest()[:8]
    readable = "__".join(parts)[:150]
    return f"{readable}__{digest}"


def plan_runs(spec: SweepSpec, scenarios: dict[str, Scenario], out_dir: Path) -> list[RunJob]:
    """Every run of the sweep, in plan order (scenario, override combination, seed); the
    run folders are ``out_dir/runs/<run id>``."""
    jobs = []
    runs_dir = Path(out_dir) / "runs"
    for name, scenario in scenarios.items():
        base = scenario_data(scenario)
        for combo in spec.grid():
            data = apply_overrides(base, combo)
            for seed in spec.seed_list():
                rid = run_id(name, seed, combo)
                jobs.append(
                    RunJob(
                        run_id=rid,
                        run_dir=str(runs_dir / rid),
                        scenario_name=name,
                        scenario_data={**data, "seed": seed},
                        scenario_source=scenario.source_path,
                        seed=seed,
                        overrides=combo,
                        methods=tuple(spec.methods) if spec.methods is not None else None,
                        ablations=spec.ablations,
                        signs=spec.signs,
                        recognizer=spec.recognizer,
                        max_sim_time_s=spec.max_sim_time_s,
                        keep_dataset=spec.keep_datasets,
                    )
                )
    ids = [j.run_id for j in jobs]
    assert len(set(ids)) == len(ids), "run ids collide"  # the hash makes this impossible
    return jobs
