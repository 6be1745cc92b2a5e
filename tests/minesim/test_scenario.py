"""Scenario validation: every kind of bad file gives one ScenarioError naming the file,
the field and what is allowed."""

from __future__ import annotations

import math
from pathlib import Path

import pytest

from minesim.errors import ScenarioError
from minesim.roadway.build import build_route
from minesim.scenario import (
    BUILTIN_SCENARIO_DIR,
    Scenario,
    builtin_scenario_names,
    load_scenario,
)

REPO = Path(__file__).parents[2]

GOOD_ROUTE = "route:\n  segments:\n    - {type: straight, length_m: 50}\n"


def _load_error(tmp_path: Path, text: str, name: str = "bad.yaml") -> ScenarioError:
    path = tmp_path / name
    path.write_text(text, encoding="utf-8")
    with pytest.raises(ScenarioError) as info:
        load_scenario(path)
    err = info.value
    assert err.path == str(path)
    assert str(err) == f"{path}: {err.field}: {err.problem}"
    return err


@pytest.mark.parametrize("name", ["paper_route.yaml", "short.yaml"])
def test_shipped_scenarios_load(name: str) -> None:
    scenario = load_scenario(REPO / "scenarios" / name)
    assert isinstance(scenario, Scenario)
    assert scenario.source_path == str(REPO / "scenarios" / name)


def test_the_top_level_scenarios_folder_is_the_builtin_one() -> None:
    assert (REPO / "scenarios").resolve() == BUILTIN_SCENARIO_DIR.resolve()
    assert builtin_scenario_names() == [
        "paper_route",
        "short",
        "faults/paper_route_blackout",
        "faults/paper_route_imu_wheel",
        "faults/paper_route_stale_map",
        "faults/paper_route_time",
        "faults/short_everything",
    ]


@pytest.mark.parametrize("name", ["paper_route", "short"])
def test_a_builtin_scenario_loads_by_name_from_anywhere(
    name: str, tmp_path: Path, monkeypatch: pytest.MonkeyPatch
) -> None:
    monkeypatch.chdir(tmp_path)
    scenario = load_scenario(name)
    assert scenario.source_path == str(BUILTIN_SCENARIO_DIR / f"{name}.yaml")
    assert scenario.model_dump() == load_scenario(REPO / "scenarios" / f"{name}.yaml").model_dump()


def test_a_file_of_the_builtin_name_is_loaded_instead(
    tmp_path: Path, monkeypatch: pytest.MonkeyPatch
) -> None:
    monkeypatch.chdir(tmp_path)
    Path("short").write_text("name: mine\n" + GOOD_ROUTE, encoding="utf-8")
    assert load_scenario("short").name == "mine"


def test_an_unknown_name_lists_the_builtins(
    tmp_path: Path, monkeypatch: pytest.MonkeyPatch
) -> None:
    monkeypatch.chdir(tmp_path)
    with pytest.raises(ScenarioError) as info:
        load_scenario("shrot")
    assert info.value.path == "shrot"
    assert "built-ins: paper_route, short" in info.value.problem


@pytest.mark.parametrize("path", ["short.yaml", "scenarios/nothing.yaml", "sub/short"])
def test_a_missing_path_is_no_builtin_name(
    path: str, tmp_path: Path, monkeypatch: pytest.MonkeyPatch
) -> None:
    monkeypatch.chdir(tmp_path)
    with pytest.raises(ScenarioError) as info:
        load_scenario(path)
    assert (info.value.path, info.value.problem) == (str(Path(path)), "no such file")


def test_unknown_key_lists_the_allowed_keys(tmp_path: Path) -> None:
    err = _load_error(
        tmp_path, "name: x\nroute:\n  segments:\n    - {type: straight, length_m: 5, lenght: 3}\n"
    )
    assert err.field == "route.segments[0].lenght"
    assert err.problem.startswith("unknown key")
    assert "length_m" in err.problem and "label" in err.problem


def test_unknown_top_level_key(tmp_path: Path) -> None:
    err = _load_error(tmp_path, "name: x\nvehicel: {}\n" + GOOD_ROUTE)
    assert err.field == "vehicel"
    assert "allowed keys: name, description, seed, vehicle, route" in err.problem


def test_unknown_segment_type_lists_the_types(tmp_path: Path) -> None:
    err = _load_error(tmp_path, "name: x\nroute:\n  segments:\n    - {type: spiral}\n")
    assert err.field == "route.segments[0]"
    assert "'lane_change'" in err.problem and "'head_to'" in err.problem


def test_wrong_type(tmp_path: Path) -> None:
    err = _load_error(
        tmp_path, "name: x\nroute:\n  segments:\n    - {type: straight, length_m: long}\n"
    )
    assert err.field == "route.segments[0].length_m"
    assert "valid number" in err.problem and "'long'" in err.problem


def test_out_of_range_value(tmp_path: Path) -> None:
    err = _load_error(tmp_path, "name: x\nvehicle: {max_steer_deg: 75}\n" + GOOD_ROUTE)
    assert err.field == "vehicle.max_steer_deg"
    assert "less than 60" in err.problem and "75" in err.problem


def test_missing_required_field(tmp_path: Path) -> None:
    err = _load_error(tmp_path, "name: x\nroute:\n  segments:\n    - {type: arc, radius_m: 20}\n")
    assert (err.field, err.problem) == ("route.segments[0].angle_deg", "Field required")


def test_infeasible_curvature_names_the_segment_and_the_limit(tmp_path: Path) -> None:
    err = _load_error(
        tmp_path,
        "name: x\nroute:\n  segments:\n"
        "    - {type: straight, length_m: 10}\n"
        "    - {type: straight, length_m: 10}\n"
        "    - {type: straight, length_m: 10}\n"
        "    - {type: arc, radius_m: 3.0, angle_deg: 90}\n",
    )
    assert err.field == "route.segments[3].radius_m"
    assert err.problem.startswith(
        "radius 3.0 m is below the vehicle's minimum turning radius 4.28 m"
    )


def test_curvature_limit_follows_the_vehicle(tmp_path: Path) -> None:
    turn = "route:\n  segments:\n    - {type: right_angle_turn, direction: left, radius_m: 6}\n"
    load_scenario_ok = tmp_path / "ok.yaml"
    load_scenario_ok.write_text("name: x\n" + turn)
    load_scenario(load_scenario_ok)  # 6 m is fine for the default vehicle (4.28 m)
    err = _load_error(tmp_path, "name: x\nvehicle: {max_steer_deg: 25}\n" + turn)
    r_min = 3.0 / math.tan(math.radians(25.0))
    assert err.field == "route.segments[0].radius_m"
    assert f"minimum turning radius {r_min:.2f} m" in err.problem


def test_missing_route_file(tmp_path: Path) -> None:
    err = _load_error(tmp_path, "name: x\nroute: {file: {path: nowhere.tum, format: tum}}\n")
    assert err.field == "route.file.path"
    assert "no such file" in err.problem and "nowhere.tum" in err.problem


def test_route_file_resolves_next_to_the_scenario(tmp_path: Path) -> None:
    (tmp_path / "r.csv").write_text("x,y\n0,0\n50,0\n100,0\n")
    path = tmp_path / "s.yaml"
    path.write_text("name: x\nroute: {file: {path: r.csv, format: csv}}\n")
    assert build_route(load_scenario(path)).centerline.length_m == pytest.approx(100.0)


@pytest.mark.parametrize(
    ("text", "field"),
    [
        ("- a\n- b\n", "(top level)"),
        ("just words\n", "(top level)"),
        ("", "(top level)"),
        ("name: x\nroute: 5\n", "route"),
        ("name: x\nroute:\n  segments: {type: straight}\n", "route.segments"),
    ],
)
def test_not_a_mapping(tmp_path: Path, text: str, field: str) -> None:
    err = _load_error(tmp_path, text)
    assert err.field == field
    assert "mapping" in err.problem or "dictionary" in err.problem or "list" in err.problem


def test_bad_yaml(tmp_path: Path) -> None:
    err = _load_error(tmp_path, "name: x\nroute: {segments: [\n")
    assert err.field == "(file)"
    assert err.problem.startswith("not valid YAML")


def test_missing_scenario_file(tmp_path: Path) -> None:
    with pytest.raises(ScenarioError) as info:
        load_scenario(tmp_path / "absent.yaml")
    assert (info.value.field, info.value.problem) == ("(file)", "no such file")


def test_exactly_one_route_source(tmp_path: Path) -> None:
    err = _load_error(
        tmp_path,
        "name: x\nroute: {waypoints: [[0, 0], [9, 9]], segments: [{type: straight, "
        "length_m: 3}]}\n",
    )
    assert err.field == "route"
    assert "exactly one of segments, waypoints, file" in err.problem


def test_start_pose_only_with_segments(tmp_path: Path) -> None:
    err = _load_error(tmp_path, "name: x\nroute: {start: [1, 2], waypoints: [[0, 0], [9, 9]]}\n")
    assert err.field == "route"
    assert "start only apply to segments" in err.problem


def test_errors_found_while_building_name_the_file_and_field(tmp_path: Path) -> None:
    path = tmp_path / "lc.yaml"
    path.write_text(
        "name: x\nroute:\n  segments:\n    - {type: lane_change, offset_m: 10, length_m: 12}\n"
    )
    scenario = load_scenario(path)  # shape errors surface when the geometry is built
    with pytest.raises(ScenarioError) as info:
        build_route(scenario)
    assert (info.value.path, info.value.field) == (str(path), "route.segments[0].length_m")
    assert "1/5.14 m" in info.value.problem


def test_a_scenario_extends_a_builtin_and_overrides_it_mapping_by_mapping(
    tmp_path: Path,
) -> None:
    (tmp_path / "base.yaml").write_text("extends: short\nsensors:\n  imu: {grade: adis16448}\n")
    f = tmp_path / "child.yaml"
    f.write_text("extends: base.yaml\nname: child\nsigns: {mileage_spacing_m: 25.0}\n")
    child, short = load_scenario(f), load_scenario("short")
    assert child.name == "child" and child.signs.mileage_spacing_m == 25.0
    assert child.sensors.imu.grade == "adis16448"  # from the file it extends
    assert child.sensors.camera == short.sensors.camera  # merged, not replaced
    assert child.route == short.route and child.seed == short.seed
    assert child.signs.location_prefix == short.signs.location_prefix


def test_a_missing_or_cyclic_base_is_one_scenario_error(tmp_path: Path) -> None:
    f = tmp_path / "a.yaml"
    f.write_text("extends: no_such_base\n")
    with pytest.raises(ScenarioError, match=r"extends.*no_such_base.*built-ins: "):
        load_scenario(f)
    (tmp_path / "b.yaml").write_text("extends: a.yaml\n")
    f.write_text("extends: b.yaml\n")
    with pytest.raises(ScenarioError, match=r"extends.*a cycle"):
        load_scenario(f)
