"""minesim sweep / compare: executors agree byte for byte, a killed sweep resumes, a failed
run is recorded, bad input is one error before anything is written, and the gate.

The drives are tiny (max_sim_time_s: 11 s, the driver stands for the first 10 s) so the
whole module stays a few CPU-minutes; the camera and the sign front end stay on, so the
renderer and OCR threads are under the executors' pinning.
"""

from __future__ import annotations

import csv
import os
import signal
import subprocess
import sys
import time
from pathlib import Path

import pytest
import yaml

from minesim.app.cli import main
from minesim.app.sweep.aggregate import EXECUTION_COLUMNS, read_summary
from minesim.app.sweep.plan import plan_runs, run_id
from minesim.app.sweep.spec import SweepSpecError, apply_overrides, load_sweep

ROOT = Path(__file__).resolve().parents[3]
SEEDS = 6
SPEC = {
    "name": "tiny",
    "scenarios": ["short"],
    "seeds": {"start": 0, "stop": SEEDS},
    "methods": ["ours", "dead_reckoning"],
    "max_sim_time_s": 11.0,
}


def _write_spec(folder: Path, data: dict, name: str = "sweep.yaml") -> Path:
    folder.mkdir(parents=True, exist_ok=True)
    path = folder / name
    path.write_text(yaml.safe_dump(data), encoding="utf-8")
    return path


def _env() -> dict[str, str]:
    return {**os.environ, "PYTHONPATH": str(ROOT), "MUJOCO_GL": os.environ.get("MUJOCO_GL", "egl")}


def _cli(*args: str) -> subprocess.CompletedProcess:
    return subprocess.run([sys.executable, "-m", "minesim.app.cli", *args], cwd=ROOT,
                          env=_env(), capture_output=True, text=True, timeout=900, check=False)


def _result_rows(out: Path) -> list[dict[str, str]]:
    return [{k: v for k, v in r.items() if k not in EXECUTION_COLUMNS} for r in read_summary(out)]


def _estimates(out: Path) -> dict[str, bytes]:
    return {p.relative_to(out).as_posix(): p.read_bytes()
            for p in sorted((out / "runs").glob("*/estimates/*.tum"))}


@pytest.fixture(scope="module")
def sweeps(tmp_path_factory: pytest.TempPathFactory) -> dict[str, Path]:
    """The same sweep with --workers 1 and --workers 2."""
    tmp = tmp_path_factory.mktemp("sweeps")
    spec = _write_spec(tmp, SPEC)
    out = {"spec": spec}
    for name, extra in (("w1", ["--workers", "1"]), ("w2", ["--workers", "2"])):
        assert main(["sweep", str(spec), "-o", str(tmp / name), "--quiet", *extra]) == 0
        out[name] = tmp / name
    return out


def test_the_local_pool_gives_the_same_results_with_1_and_2_workers(sweeps) -> None:
    w1, w2 = sweeps["w1"], sweeps["w2"]
    estimates = _estimates(w1)
    assert len(estimates) == SEEDS * 3  # ours, dead_reckoning, groundtruth
    assert _estimates(w2) == estimates
    rows = _result_rows(w1)
    assert len(rows) == SEEDS * 2 and all(r["status"] == "ok" for r in rows)
    assert [r["seed"] for r in rows][::2] == sorted(str(s) for s in range(SEEDS))  # by run id
    assert _result_rows(w2) == rows
    # the execution columns are there and plausible
    for r in read_summary(w2):
        assert float(r["wall_s"]) > 0 and float(r["cpu_s"]) > 0 and float(r["peak_rss_mb"]) > 50
    # seeds differ: the noise is the seed's
    assert len({r["max_ae_m"] for r in rows if r["method"] == "dead_reckoning"}) == SEEDS
    report = (w1 / "report.md").read_text()
    assert "| ours (" in report and "worst run" in report and "box_methods.png" in report
    assert (w1 / "box_methods.png").stat().st_size > 1000
    assert not list((w1 / "runs").glob("*/dataset"))  # datasets removed after localization


def test_a_local_ray_cluster_gives_the_same_results(sweeps, tmp_path: Path) -> None:
    """A Ray cluster started here (two CPUs, no dashboard); the CLI, in its own process,
    connects to it by address and runs the sweep as Ray tasks."""
    ray = pytest.importorskip("ray")
    # the workers inherit this process's environment (PYTHONPATH: this checkout)
    ray.init(num_cpus=2, include_dashboard=False, logging_level="ERROR")
    try:
        address = ray.get_runtime_context().gcs_address
        done = _cli("sweep", str(sweeps["spec"]), "-o", str(tmp_path / "ray"), "--ray",
                    address, "--quiet")
    finally:
        ray.shutdown()
    assert done.returncode == 0, done.stderr
    assert f"Ray cluster at {address}" in done.stderr
    assert _estimates(tmp_path / "ray") == _estimates(sweeps["w1"])
    assert _result_rows(tmp_path / "ray") == _result_rows(sweeps["w1"])


def test_a_killed_sweep_resumes_with_only_the_missing_runs(sweeps, tmp_path: Path) -> None:
    out = tmp_path / "resumed"
    proc = subprocess.Popen(
        [sys.executable, "-m", "minesim.app.cli", "sweep", str(sweeps["spec"]), "-o", str(out),
         "--workers", "1", "--quiet"],
        cwd=ROOT, env=_env(), stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL,
        start_new_session=True,
    )
    deadline = time.monotonic() + 600
    try:
        while not list((out / "runs").glob("*/run.json")):
            assert proc.poll() is None, "the sweep ended before it could be killed"
            assert time.monotonic() < deadline
            time.sleep(0.2)
    finally:
        os.killpg(proc.pid, signal.SIGKILL)  # the CLI and its pool worker
        proc.wait()
    finished = {p.parent.name: p.stat().st_mtime_ns for p in (out / "runs").glob("*/run.json")}
    assert 1 <= len(finished) < SEEDS
    assert not (out / "summary.csv").exists()
    lines: list[str] = []
    from minesim.app.sweep.executors import LocalPool
    from minesim.app.sweep.runner import run_sweep

    result = run_sweep(sweeps["spec"], out, LocalPool(1), quiet=True, echo=lines.append)
    assert result.skipped == len(finished) and result.ran == SEEDS - len(finished)
    assert f"{len(finished)} already done, {SEEDS - len(finished)} to run" in lines[0]
    assert {k: (out / "runs" / k / "run.json").stat().st_mtime_ns for k in finished} == finished
    assert not list((out / "runs").glob(".*"))  # the killed run's temporary folder is gone
    assert _result_rows(out) == _result_rows(sweeps["w1"])
    assert _estimates(out) == _estimates(sweeps["w1"])


def test_a_failed_run_is_recorded_and_the_sweep_goes_on(tmp_path: Path, capsys) -> None:
    # validates (a positive length), but the route cannot be built: the 3 m lane change
    # needs at least 11.3 m
    spec = _write_spec(tmp_path, {
        "scenarios": ["short"], "seeds": [1], "methods": ["dead_reckoning"], "signs": False,
        "max_sim_time_s": 11.0, "overrides": {"route.segments[3].length_m": [1.0, 30.0]},
    })
    out = tmp_path / "out"
    assert main(["sweep", str(spec), "-o", str(out), "--quiet"]) == 0
    rows = read_summary(out)
    by_status = {r["status"]: r for r in rows}
    assert set(by_status) == {"ok", "failed"} and len(rows) == 2
    failed = by_status["failed"]
    assert failed["route.segments[3].length_m"] == "1.0" and failed["method"] == ""
    assert "ScenarioError" in failed["error"] and "11.3 m" in failed["error"]
    run_dir = out / "runs" / failed["run_id"]
    assert sorted(p.name for p in run_dir.iterdir()) == ["run.json"]
    assert "## Failed runs" in (out / "report.md").read_text()
    assert "1 failed" in capsys.readouterr().out
    # not redone on a second start, redone with --retry-failed
    before = (run_dir / "run.json").stat().st_mtime_ns
    assert main(["sweep", str(spec), "-o", str(out), "--quiet"]) == 0
    assert (run_dir / "run.json").stat().st_mtime_ns == before
    assert main(["sweep", str(spec), "-o", str(out), "--quiet", "--retry-failed"]) == 0
    assert (run_dir / "run.json").stat().st_mtime_ns != before


def _free_port() -> int:
    import socket

    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]


@pytest.mark.parametrize(
    ("change", "args", "expected"),
    [
        ({"overrides": {"sensors.imu.grad": ["ideal"]}}, [],
         "overrides.sensors.imu.grad: value 'ideal' on scenario 'short': sensors.imu.grad:"
         " unknown key"),
        ({"overrides": {"sensors.imu.grade": ["ideal", "tactical"]}}, [],
         "overrides.sensors.imu.grade: value 'tactical'"),
        ({"overrides": {"faults.imu.dropout": [[{"from_s": 5.0}]]}}, [],
         "overrides.faults.imu.dropout: value [{'from_s': 5.0}] on scenario 'short'"),
        ({"seeds": {"start": 5, "stop": 5}}, [], "seeds: Value error, no seeds: range(5, 5, 1)"),
        ({"seeds": []}, [], "seeds: Value error, no seeds: [] is empty"),
        ({"methods": ["ours", "nope"]}, [], "methods: unknown methods ['nope']"),
        ({"scenarios": ["no_such_scenario"]}, [], "scenarios[0]: no_such_scenario"),
        ({}, ["--ray", "127.0.0.1:PORT"], "--ray 127.0.0.1:PORT: no Ray cluster answers there"),
        ({}, ["--workers", "0"], "--workers must be at least 1"),
        ({}, ["--baseline", "NOWHERE"], "--baseline NOWHERE: no summary.csv there"),
    ],
    ids=["unknown-field", "bad-value", "half-a-fault-window", "empty-range", "empty-list",
         "unknown-method", "unknown-scenario", "ray-not-answering", "no-workers",
         "no-baseline"],
)
def test_bad_input_is_one_error_before_anything_is_written(
        change: dict, args: list[str], expected: str, tmp_path: Path, capsys) -> None:
    port = str(_free_port())
    spec = _write_spec(tmp_path, {**SPEC, **change})
    out = tmp_path / "out"
    args = [a.replace("PORT", port).replace("NOWHERE", str(tmp_path / "nowhere")) for a in args]
    expected = expected.replace("NOWHERE", str(tmp_path / "nowhere"))
    assert main(["sweep", str(spec), "-o", str(out), *args]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1, err
    assert expected.replace("PORT", port).replace("Value error, ", "") in err[0], err[0]
    assert not out.exists()


def test_another_sweep_into_the_same_folder_is_refused(tmp_path: Path, capsys) -> None:
    out = tmp_path / "out"
    out.mkdir()
    (out / "sweep.json").write_text("{}")
    spec = _write_spec(tmp_path, SPEC)
    assert main(["sweep", str(spec), "-o", str(out)]) == 2
    assert "holds another sweep" in capsys.readouterr().err
    assert sorted(p.name for p in out.iterdir()) == ["sweep.json"]


def test_the_plan_is_the_grid_with_stable_ids(tmp_path: Path) -> None:
    spec_path = _write_spec(tmp_path, {
        **SPEC, "seeds": [3, 1],
        "overrides": {"sensors.imu.grade": ["ideal", "adis16448"],
                      "signs.mileage_spacing_m": [25.0, 100.0, 50.0]},
    })
    spec, scenarios = load_sweep(spec_path)
    jobs = plan_runs(spec, scenarios, tmp_path / "out")
    assert len(jobs) == 2 * 3 * 2
    assert len({j.run_id for j in jobs}) == len(jobs)
    again = plan_runs(*load_sweep(spec_path), tmp_path / "elsewhere")
    assert [j.run_id for j in again] == [j.run_id for j in jobs]
    first = jobs[0]
    assert first.run_id.startswith("short__seed3__sensors.imu.grade=ideal__"
                                   "signs.mileage_spacing_m=25.0__")
    assert first.scenario_data["seed"] == 3
    assert first.scenario_data["sensors"]["imu"]["grade"] == "ideal"
    assert first.scenario_data["signs"]["mileage_spacing_m"] == 25.0
    assert run_id("short", 3, (("a.b", 1),)) != run_id("short", 3, (("a.b", "1"),))
    # the override mechanism reaches any field path, creating the mappings on the way
    assert apply_overrides({"a": {}}, (("b.c.d", 1),)) == {"a": {}, "b": {"c": {"d": 1}}}
    with pytest.raises(SweepSpecError, match=r"seeds repeat"):
        load_sweep(_write_spec(tmp_path, {**SPEC, "seeds": [1, 1]}, "repeat.yaml"))


def _summary(folder: Path, values: dict[str, list[float]], failed: int = 0) -> Path:
    """A hand-made sweep folder: summary.csv with the given max_ae_m per method."""
    folder.mkdir(parents=True)
    with (folder / "summary.csv").open("w", newline="") as f:
        w = csv.DictWriter(f, ["run_id", "scenario", "seed", "status", "error", "method",
                               "max_ae_m"])
        w.writeheader()
        for method, vs in values.items():
            for i, v in enumerate(vs):
                w.writerow({"run_id": f"r{i}", "scenario": "short", "seed": i, "status": "ok",
                            "error": "", "method": method, "max_ae_m": repr(v)})
        for i in range(failed):
            w.writerow({"run_id": f"f{i}", "scenario": "short", "seed": 100 + i,
                        "status": "failed", "error": "boom", "method": "", "max_ae_m": ""})
    return folder


def test_the_gate(tmp_path: Path, capsys) -> None:
    base = _summary(tmp_path / "base", {"ours": [0.3, 0.31, 0.32, 0.5], "ekf": [1.0, 2.0]})
    same = _summary(tmp_path / "same", {"ours": [0.3, 0.31, 0.32, 0.5], "ekf": [1.0, 2.0]})
    assert main(["compare", str(base), str(same)]) == 0
    assert "gate on max_ae_m: PASS" in capsys.readouterr().out
    # ours' worst run degraded: p95 worse by far more than 10 %, the median not
    worse = _summary(tmp_path / "worse", {"ours": [0.3, 0.31, 0.32, 3.0], "ekf": [1.0, 2.0]})
    assert main(["compare", str(base), str(worse)]) == 1
    out = capsys.readouterr().out
    bad = [line for line in out.splitlines() if "WORSE" in line]
    assert len(bad) == 1 and bad[0].split()[:2] == ["ours", "p95"], out
    assert "FAIL (1 row worse)" in out
    # within the tolerance: 5 % worse passes at 10 %, fails at 1 %; an absolute floor wins
    slight = _summary(tmp_path / "slight",
                      {"ours": [v * 1.05 for v in (0.3, 0.31, 0.32, 0.5)], "ekf": [1.0, 2.0]})
    assert main(["compare", str(base), str(slight)]) == 0
    assert main(["compare", str(base), str(slight), "--tolerance", "0.01"]) == 1
    assert main(["compare", str(base), str(slight), "--tolerance", "0.01",
                 "--tolerance-m", "0.05"]) == 0
    # a method gone, or runs failed, fails the gate
    gone = _summary(tmp_path / "gone", {"ours": [0.3, 0.31, 0.32, 0.5]})
    assert main(["compare", str(base), str(gone)]) == 1
    assert "missing from the new sweep" in capsys.readouterr().out
    fewer = _summary(tmp_path / "fewer", {"ours": [0.3, 0.31, 0.32], "ekf": [1.0, 2.0]}, 1)
    assert main(["compare", str(base), str(fewer)]) == 1
    assert "fewer ok runs" in capsys.readouterr().out
    # bad input: one line, exit 2
    assert main(["compare", str(base), str(tmp_path / "nothing")]) == 2
    assert main(["compare", str(base), str(same), "--metric", "nope"]) == 2


class _InProcess:
    """An executor running every job in this process (so a monkeypatched method reaches
    the runs; the real executors spawn fresh interpreters)."""

    def describe(self) -> str:
        return "in process"

    def run(self, jobs, fn):
        for job in jobs:
            yield fn(job)


def test_the_gate_catches_a_degraded_localizer_parameter(sweeps, tmp_path: Path, capsys,
                                                         monkeypatch) -> None:
    """Unchanged code: the --workers 2 sweep against the --workers 1 one exits 0. Ours with
    one parameter degraded (the wheel-speed noise it assumes, 0.03 -> 3 m/s: it stops
    trusting the wheels) against the same runs unchanged: exit 1, the row names ours."""
    import dataclasses

    from localizer.core.can_localizer import CanLocalizer
    from localizer.core.params import CanLocalizerParams, VelocityFusionParams
    from localizer.pipeline import methods
    from minesim.app.sweep.runner import run_sweep

    assert main(["compare", str(sweeps["w1"]), str(sweeps["w2"])]) == 0
    assert "gate on max_ae_m: PASS" in capsys.readouterr().out
    # sweep --baseline: the finished sweep is not rerun, aggregated and gated
    assert main(["sweep", str(sweeps["spec"]), "-o", str(sweeps["w2"]), "--quiet",
                 "--baseline", str(sweeps["w1"])]) == 0
    out = capsys.readouterr()
    assert "0 run now" in out.out and "gate on max_ae_m: PASS" in out.out
    spec = _write_spec(tmp_path, {**SPEC, "seeds": [0, 1], "methods": ["ours"],
                                  "signs": False, "max_sim_time_s": 20.0})
    run_sweep(spec, tmp_path / "base", _InProcess(), quiet=True, echo=lambda _: None)

    def degraded(prior):
        velocity = dataclasses.replace(VelocityFusionParams(), wheel_speed_sigma=3.0)
        return CanLocalizer(CanLocalizerParams(velocity=velocity), boundary=prior.boundary,
                            roadway=prior.roadway)

    ours = dataclasses.replace(methods.METHODS[0], build=degraded)
    assert ours.name == "ours"
    monkeypatch.setattr(methods, "METHODS", (ours, *methods.METHODS[1:]))
    run_sweep(spec, tmp_path / "new", _InProcess(), quiet=True, echo=lambda _: None)
    assert main(["compare", str(tmp_path / "base"), str(tmp_path / "new")]) == 1
    out = capsys.readouterr().out
    bad = [line.split()[:2] for line in out.splitlines() if "WORSE" in line]
    assert bad == [["ours", "median"], ["ours", "p95"]], out


@pytest.mark.parametrize("name", ["regression.yaml", "paper_route_seeds.yaml"])
def test_the_shipped_sweeps_validate(name: str, tmp_path: Path) -> None:
    spec, scenarios = load_sweep(ROOT / "sweeps" / name)
    jobs = plan_runs(spec, scenarios, tmp_path)
    if name == "regression.yaml":  # short route, several seeds, two IMU grades
        assert list(scenarios) == ["short"] and len(spec.seed_list()) >= 3
        assert len(spec.overrides["sensors.imu.grade"]) == 2
        assert spec.overrides["faults"][0] == {} and spec.overrides["faults"][1]  # a fault set
        assert len(jobs) == 12 and spec.max_sim_time_s is None
    else:  # the paper route, 10 seeds, every method and the ablations
        assert list(scenarios) == ["paper_route"] and len(jobs) == 10 and spec.ablations
