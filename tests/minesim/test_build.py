"""`minesim build` end to end: world, prior map and plots appear, load, and are reproducible."""

from __future__ import annotations

import json
from pathlib import Path

import mujoco
import numpy as np
import pytest

from localizer.io.prior_map import load_prior_map
from minesim.app.cli import main

ROOT = Path(__file__).resolve().parents[2]
SHORT = ROOT / "scenarios" / "short.yaml"
PAPER = ROOT / "scenarios" / "paper_route.yaml"
PAPER_POINTS = [(61, 29), (170, 382), (1130, 40), (1421, 722), (1425, 1003)]


@pytest.fixture(scope="module")
def short_build(tmp_path_factory: pytest.TempPathFactory) -> Path:
    out = tmp_path_factory.mktemp("build") / "short"
    assert main(["build", str(SHORT), "-o", str(out), "--preview-s", "20"]) == 0
    return out


def test_build_writes_every_output(short_build: Path) -> None:
    for rel in (
        "world.xml",
        "map/landmarks.json",
        "map/boundary.geojson",
        "map/dictionary.txt",
        "route.png",
        "preview.png",
        "summary.json",
    ):
        assert (short_build / rel).is_file(), rel
    assert not list(short_build.parent.glob(".short.*"))  # no temp folders left


def test_saved_world_loads_in_plain_mujoco(short_build: Path) -> None:
    model = mujoco.MjModel.from_xml_path(str(short_build / "world.xml"))
    assert model.ngeom > 10 and model.nlight <= 8


def test_prior_map_round_trips_through_the_localizer_loader(short_build: Path) -> None:
    prior = load_prior_map(short_build / "map")
    summary = json.loads((short_build / "summary.json").read_text())
    assert len(prior.landmarks) == summary["n_signs"] > 0
    assert all(lm.label in prior.dictionary for lm in prior.landmarks)


def test_same_seed_gives_identical_files(short_build: Path, tmp_path: Path) -> None:
    again = tmp_path / "again"
    assert main(["build", str(SHORT), "-o", str(again), "--preview-s", "20"]) == 0
    for rel in ("world.xml", "map/landmarks.json", "map/boundary.geojson", "map/dictionary.txt"):
        assert (again / rel).read_bytes() == (short_build / rel).read_bytes(), rel


def test_force_replaces_an_existing_build(short_build: Path, tmp_path: Path) -> None:
    out = tmp_path / "o"
    out.mkdir()
    (out / "stale.txt").write_text("old")
    assert main(["build", str(SHORT), "-o", str(out), "--force"]) == 0
    assert not (out / "stale.txt").exists() and (out / "world.xml").is_file()


def test_paper_route_build_meets_the_seed_route(tmp_path: Path) -> None:
    out = tmp_path / "paper"
    assert main(["build", str(PAPER), "-o", str(out)]) == 0
    summary = json.loads((out / "summary.json").read_text())
    assert abs(summary["route_length_m"] - 2500.0) <= 50.0
    assert summary["n_signs"] >= 50
    prior = load_prior_map(out / "map")
    centre = np.asarray(prior.roadway.xy_m) if prior.roadway is not None else None
    assert centre is not None
    assert np.hypot(*(centre[0] - PAPER_POINTS[0])) <= 1.0  # starts at the start
    assert np.hypot(*(centre[-1] - PAPER_POINTS[-1])) <= 1.0  # ends at the end
    for point in PAPER_POINTS[1:-1]:
        dist = np.hypot(*(centre - np.asarray(point, dtype=float)).T).min()
        assert dist <= 10.0, (point, dist)
    mujoco.MjModel.from_xml_path(str(out / "world.xml"))
