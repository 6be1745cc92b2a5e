"""Sweep files: YAML validated once, before any run, into a frozen :class:`SweepSpec`.

A sweep names scenarios (built-in names or scenario files, relative to the sweep file),
seeds (a list, or a range ``{start, stop[, step]}``), a grid of overrides (dotted scenario
field paths, each with a list of values; the runs are their cartesian product) and the
localization methods. Every override value is applied to every scenario and the result
validated against the scenario model here, so a field that does not exist or a value it
does not take is a :class:`SweepSpecError` naming the sweep file and the field path before
anything runs.
"""

from __future__ import annotations

import copy
import itertools
import re
from collections.abc import Iterator, Mapping
from pathlib import Path
from typing import Any

import yaml
from pydantic import BaseModel, ConfigDict, Field, ValidationError, field_validator

from minesim.errors import MinesimError, ScenarioError
from minesim.scenario import Scenario, load_scenario, scenario_from_dict

_PATH_PART = re.compile(r"^([A-Za-z_][A-Za-z0-9_]*)((?:\[\d+\])*)$")


class SweepSpecError(MinesimError, ValueError):
    """A sweep file is invalid; the message names the file and the field."""

    def __init__(self, source: str, field: str, problem: str) -> None:
        self.source, self.field, self.problem = source, field, problem
        super().__init__(f"{source}: {field}: {problem}")


class SeedRange(BaseModel):
    """``range(start, stop, step)``: stop excluded, as Python's range."""

    model_config = ConfigDict(frozen=True, extra="forbid")
    start: int = Field(ge=0, le=2**32 - 1)
    stop: int = Field(ge=0, le=2**32)
    step: int = Field(1, ge=1)

    def seeds(self) -> tuple[int, ...]:
        return tuple(range(self.start, self.stop, self.step))


class Resources(BaseModel):
    """What one run needs: declared to Ray for each task (the local pool runs one run per
    worker process)."""

    model_config = ConfigDict(frozen=True, extra="forbid")
    cpus: float = Field(1.0, gt=0.0, le=64.0)
    memory_mb: int = Field(1500, ge=100, le=1_000_000)


class SweepSpec(BaseModel):
    """A validated sweep (see the module docstring and docs/sweeps.md)."""

    model_config = ConfigDict(frozen=True, extra="forbid")
    name: str = Field("sweep", min_length=1, max_length=64, pattern=r"^[A-Za-z0-9_.-]+$")
    scenarios: list[str] = Field(min_length=1)
    seeds: list[int] | SeedRange
    overrides: dict[str, list[Any]] = {}
    methods: list[str] | None = None  # None: the five of localizer.pipeline.methods.METHODS
    ablations: bool = False
    signs: bool = True  # the camera and the sign front end; False: no sign fixes, no camera
    recognizer: str | None = None  # the sign-text recognizer (default: the front end's)
    max_sim_time_s: float | None = Field(None, gt=0.0)  # stop each drive after this long
    keep_datasets: bool = False  # keep each run's recorded dataset (runs/<id>/dataset)
    resources: Resources = Resources()

    @field_validator("seeds")
    @classmethod
    def _some_seeds(cls, v: list[int] | SeedRange) -> list[int] | SeedRange:
        seeds = v.seeds() if isinstance(v, SeedRange) else tuple(v)
        if not seeds:
            what = f"range({v.start}, {v.stop}, {v.step})" if isinstance(v, SeedRange) else "[]"
            raise ValueError(f"no seeds: {what} is empty")
        if len(set(seeds)) != len(seeds):
            raise ValueError(f"seeds repeat: {list(seeds)}")
        if any(not 0 <= s <= 2**32 - 1 for s in seeds):
            raise ValueError("seeds must be in [0, 2**32 - 1]")
        return v

    @field_validator("overrides")
    @classmethod
    def _grid(cls, v: dict[str, list[Any]]) -> dict[str, list[Any]]:
        for path, values in v.items():
            parse_path(path)  # raises ValueError naming the path
            if path == "seed" or path == "name":
                raise ValueError(f"{path}: not overridable (seeds come from `seeds`)")
            if not values:
                raise ValueError(f"{path}: give at least one value")
        return v

    def seed_list(self) -> tuple[int, ...]:
        return self.seeds.seeds() if isinstance(self.seeds, SeedRange) else tuple(self.seeds)

    def grid(self) -> Iterator[tuple[tuple[str, Any], ...]]:
        """Every combination of override values, in file order (paths) and value order."""
        paths = list(self.overrides)
        for values in itertools.product(*(self.overrides[p] for p in paths)):
            yield tuple(zip(paths, values, strict=True))


def parse_path(path: str) -> list[str | int]:
    """``sensors.imu.grade`` -> ['sensors', 'imu', 'grade']; ``route.segments[3].length_m``
    -> ['route', 'segments', 3, 'length_m']. ValueError for a malformed path."""
    out: list[str | int] = []
    for part in path.split("."):
        m = _PATH_PART.match(part)
        if m is None:
            raise ValueError(f"{path!r} is not a dotted field path (e.g. sensors.imu.grade)")
        out.append(m.group(1))
        out += [int(i) for i in re.findall(r"\[(\d+)\]", m.group(2))]
    return out


def apply_overrides(data: Mapping[str, Any], overrides: tuple[tuple[str, Any], ...]) -> dict:
    """A deep copy of scenario data with each ``(path, value)`` set; a missing mapping on
    the way is created (so the scenario model rejects an unknown field by its path), a list
    index beyond the list is a ValueError."""
    out = copy.deepcopy(dict(data))
    for path, value in overrides:
        keys = parse_path(path)
        node: Any = out
        for i, key in enumerate(keys[:-1]):
            nxt = keys[i + 1]
            if isinstance(key, int):
                if not isinstance(node, list) or key >= len(node):
                    raise ValueError(f"{path}: no item [{key}] there")
                node = node[key]
                continue
            if not isinstance(node, dict):
                raise ValueError(f"{path}: {key!r} is not a field there")
            if node.get(key) is None:
                node[key] = [] if isinstance(nxt, int) else {}
            node = node[key]
        last = keys[-1]
        if isinstance(last, int):
            if not isinstance(node, list) or last >= len(node):
                raise ValueError(f"{path}: no item [{last}] there")
            node[last] = copy.deepcopy(value)
        elif isinstance(node, dict):
            node[last] = copy.deepcopy(value)
        else:
            raise ValueError(f"{path}: {last!r} is not a field there")
    return out


def scenario_data(scenario: Scenario) -> dict[str, Any]:
    """The fields the scenario's file set, as plain data (:func:`scenario_from_dict` gives
    the same scenario back; defaults stay implicit, so a route keeps its one source)."""
    return scenario.model_dump(mode="json", exclude_unset=True)


def resolve_scenario(entry: str, spec_dir: Path) -> Scenario:
    """A scenario entry: a file relative to the sweep file's folder, else any path or
    built-in name :func:`~minesim.scenario.load_scenario` takes."""
    candidate = spec_dir / entry
    return load_scenario(candidate if candidate.is_file() else entry)


def load_sweep(path: str | Path) -> tuple[SweepSpec, dict[str, Scenario]]:
    """Read and validate a sweep file and its scenarios, every override combination
    included. Returns the spec and its scenarios by name. Raises SweepSpecError."""
    p = Path(path)
    if not p.is_file():
        raise SweepSpecError(str(p), "(file)", "no such file")
    try:
        data = yaml.safe_load(p.read_text(encoding="utf-8"))
    except yaml.YAMLError as err:
        raise SweepSpecError(str(p), "(file)", f"not valid YAML: {err}") from None
    return sweep_from_dict(data, str(p), p.parent)


def sweep_from_dict(
    data: Any, source: str = "<dict>", spec_dir: Path | None = None
) -> tuple[SweepSpec, dict[str, Scenario]]:
    """Validate parsed sweep data (see :func:`load_sweep`)."""
    from minesim.app.sweep.jobs import sweep_methods

    if not isinstance(data, dict):
        raise SweepSpecError(source, "(top level)", "expected a mapping of sweep fields")
    try:
        spec = SweepSpec.model_validate(data)
    except ValidationError as err:
        first = err.errors()[0]
        loc = ".".join(str(p) for p in first["loc"] if p not in ("list[int]", "SeedRange"))
        msg = str(first["msg"]).removeprefix("Value error, ")
        raise SweepSpecError(source, loc or "(top level)", msg) from None
    try:
        sweep_methods(spec.methods, spec.ablations)
    except ValueError as err:
        raise SweepSpecError(source, "methods", str(err)) from None
    if spec.recognizer is not None:
        from localizer.perception.recognize import recognizer_names

        if spec.recognizer not in recognizer_names():
            raise SweepSpecError(
                source, "recognizer", f"unknown {spec.recognizer!r}; known: {recognizer_names()}"
            )
    scenarios: dict[str, Scenario] = {}
    for i, entry in enumerate(spec.scenarios):
        try:
            scenario = resolve_scenario(entry, spec_dir or Path.cwd())
        except ScenarioError as err:
            raise SweepSpecError(source, f"scenarios[{i}]", str(err)) from None
        if scenario.name in scenarios:
            raise SweepSpecError(source, f"scenarios[{i}]", f"scenario {scenario.name!r} twice")
        scenarios[scenario.name] = scenario
        base = scenario_data(scenario)
        for combo in spec.grid():
            _check_combo(source, scenario, base, combo)
    return spec, scenarios


def _check_combo(
    source: str, scenario: Scenario, base: dict[str, Any], combo: tuple[tuple[str, Any], ...]
) -> None:
    """The scenario with these override values validates, or SweepSpecError naming the
    override path (and the scenario model's own field path and problem)."""
    for path, value in combo:  # first each alone: the error then names the path at fault
        try:
            changed = apply_overrides(base, ((path, value),))
            scenario_from_dict(changed, scenario.source_path)
        except (ValueError, ScenarioError) as err:
            problem = err.problem if isinstance(err, ScenarioError) else str(err)
            field = err.field if isinstance(err, ScenarioError) else path
            raise SweepSpecError(
                source,
                f"overrides.{path}",
                f"value {value!r} on scenario {scenario.name!r}: {field}: {problem}",
            ) from None
    try:
        scenario_from_dict(apply_overrides(base, combo), scenario.source_path)
    except ScenarioError as err:
        values = ", ".join(f"{p}={v!r}" for p, v in combo)
        raise SweepSpecError(
            source, "overrides", f"{values} on scenario {scenario.name!r}: {err.field}: "
            f"{err.problem}"
        ) from None
