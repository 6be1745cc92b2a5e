"""A drive's rosbag2 localizes exactly as its dataset folder: `minesim export` (writer) and
`localizer run` (reader) agree bit for bit, through the standard messages only."""

from __future__ import annotations

import json
from pathlib import Path

import pytest

from localizer.cli import main as localizer_main
from localizer.pipeline.methods import ABLATIONS, METHODS
from minesim.app.cli import main as minesim_main
from minesim.runner import record_drive
from minesim.scenario import load_scenario


@pytest.fixture(scope="module")
def drive(tmp_path_factory: pytest.TempPathFactory) -> Path:
    """40 s of the short route with the camera (signs read, turns begun), localized from
    its folder with every method and ablation, as `minesim localize` does."""
    root = tmp_path_factory.mktemp("roundtrip")
    record_drive(load_scenario("short"), root / "ds", max_sim_time_s=40.0)
    assert minesim_main(["localize", str(root / "ds"), "-o", str(root / "folder"),
                         "--ablations", "--quiet"]) == 0
    return root


@pytest.mark.parametrize("storage", ["mcap", "sqlite3"])
def test_every_estimate_of_the_bag_equals_the_folders(drive: Path, storage: str) -> None:
    ds, bag, out = drive / "ds", drive / f"bag_{storage}", drive / f"from_bag_{storage}"
    assert minesim_main(["export", str(ds), "--rosbag2", str(bag), "--storage", storage,
                         "--quiet"]) == 0
    # No --ground-truth and no --start: the start comes from /initialpose and the metrics
    # from the bag's ground-truth topic, as a user replaying the bag gets them.
    assert localizer_main(["run", str(bag), "--map", str(ds / "map"), "-o", str(out),
                           "--ablations", "--quiet"]) == 0
    names = sorted(p.name for p in (drive / "folder" / "estimates").glob("*.tum"))
    assert len(names) == len(METHODS) + len(ABLATIONS) + 1  # and groundtruth.tum
    assert names == sorted(p.name for p in (out / "estimates").glob("*.tum"))
    for name in names:
        a = (drive / "folder" / "estimates" / name).read_bytes()
        assert a == (out / "estimates" / name).read_bytes(), name
    folder = json.loads((drive / "folder" / "metrics.json").read_text())["methods"]
    from_bag = json.loads((out / "metrics.json").read_text())["methods"]
    assert folder["ours"]["fixes_used"] > 0  # the camera path was exercised
    for name, m in folder.items():
        for key in ("fixes_offered", "fixes_used", "mean_ae_m", "max_ae_m", "p95_m"):
            assert from_bag[name][key] == m[key], (name, key)
