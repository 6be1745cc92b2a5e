"""`minesim` CLI: bad input exits 2 and writes nothing; output appears atomically."""

from __future__ import annotations

from pathlib import Path

import pytest

from minesim.app.cli import main

ROOT = Path(__file__).resolve().parents[3]
SHORT = ROOT / "scenarios" / "short.yaml"


@pytest.mark.parametrize(
    ("body", "field"),
    [
        ("name: x\nroute: {segments: [{type: straight, length_m: 50}]}\nbogus: 1\n", "bogus"),
        ("name: x\nroute: {segments: [{type: straight, length_m: abc}]}\n", "length_m"),
        ("name: x\nroute: {segments: [{type: arc, radius_m: 2.0, angle_deg: 90}]}\n", "radius_m"),
        ("name: x\nroute: {file: {path: nowhere.csv, format: csv}}\n", "route.file.path"),
        ("- just\n- a list\n", "(top level)"),
    ],
)
def test_bad_scenario_exits_2_names_the_field_and_writes_nothing(
    tmp_path: Path, capsys: pytest.CaptureFixture[str], body: str, field: str
) -> None:
    scenario = tmp_path / "bad.yaml"
    scenario.write_text(body)
    out = tmp_path / "out"
    assert main(["build", str(scenario), "-o", str(out)]) == 2
    err = capsys.readouterr().err
    assert str(scenario) in err and field in err
    assert not out.exists()
    assert sorted(p.name for p in tmp_path.iterdir()) == ["bad.yaml"]  # no temp leftovers


def test_existing_output_is_kept_without_force(
    tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    out = tmp_path / "out"
    out.mkdir()
    (out / "keep.txt").write_text("mine")
    assert main(["build", str(SHORT), "-o", str(out)]) == 2
    assert "--force" in capsys.readouterr().err
    assert (out / "keep.txt").read_text() == "mine"


def test_missing_scenario_file_exits_2(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    assert main(["build", str(tmp_path / "none.yaml"), "-o", str(tmp_path / "o")]) == 2
    assert "no such file" in capsys.readouterr().err
