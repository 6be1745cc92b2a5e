"""Import contract: the localizer never imports minesim; its cores import no edge libraries.

Walks the AST of every module, so a forbidden import fails here however it is spelled.
"""

from __future__ import annotations

import ast
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]
# Edge-only libraries: I/O formats, plotting, rendering, visualization, simulation.
EDGE_LIBS = {"cv2", "matplotlib", "yaml", "rerun", "mujoco", "PIL", "tqdm", "torch"}
# Modules of the localizer allowed to touch edge libraries (I/O, plotting, perception, CLI,
# the detector's diagnostics, training).
LOCALIZER_EDGES = ("io", "plots", "cli", "perception", "rerun_log", "report",
                   "detection_analysis", "training")


def _imports(path: Path) -> set[str]:
    tree = ast.parse(path.read_text(encoding="utf-8"))
    names: set[str] = set()
    for node in ast.walk(tree):
        if isinstance(node, ast.Import):
            names.update(a.name.split(".")[0] for a in node.names)
        elif isinstance(node, ast.ImportFrom) and node.module and node.level == 0:
            names.add(node.module.split(".")[0])
    return names


def _modules(package: str) -> list[Path]:
    return sorted((ROOT / package).rglob("*.py"))


@pytest.mark.parametrize("path", _modules("localizer"), ids=lambda p: str(p.relative_to(ROOT)))
def test_localizer_never_imports_minesim(path: Path) -> None:
    assert "minesim" not in _imports(path), f"{path} imports minesim"


@pytest.mark.parametrize("path", _modules("localizer"), ids=lambda p: str(p.relative_to(ROOT)))
def test_localizer_cores_import_no_edge_library(path: Path) -> None:
    rel = path.relative_to(ROOT / "localizer").with_suffix("")
    if any(part in LOCALIZER_EDGES for part in rel.parts):
        pytest.skip("edge module")
    bad = _imports(path) & EDGE_LIBS
    assert not bad, f"core module {rel} imports edge libraries {sorted(bad)}"


@pytest.mark.parametrize("path", _modules("localizer"), ids=lambda p: str(p.relative_to(ROOT)))
def test_only_the_training_package_imports_torch(path: Path) -> None:
    rel = path.relative_to(ROOT / "localizer")
    if rel.parts[0] == "training":
        pytest.skip("training module")
    assert "torch" not in _imports(path), f"{rel} imports torch"


def test_roadway_geometry_is_pure() -> None:
    for path in _modules("minesim/roadway"):
        bad = _imports(path) & EDGE_LIBS
        assert not bad, f"{path} imports {sorted(bad)}"
