"""The tools are thin scripts: each runs from the repo root with the installed packages
(``python tools/x.py``), a missing data set is one error line and exit status 1, and no
module anywhere touches the interpreter's module search path (``sys``'s ``path``) to find
another."""

from __future__ import annotations

import ast
import subprocess
import sys
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]
TOOLS = sorted((ROOT / "tools").glob("*.py"))
SOURCES = sorted(p for folder in ("localizer", "minesim", "tools", "tests")
                 for p in (ROOT / folder).rglob("*.py"))


@pytest.mark.slow
@pytest.mark.parametrize("tool", TOOLS, ids=lambda p: p.name)
def test_a_tool_runs_as_a_script_and_parses_its_arguments(tool: Path) -> None:
    run = subprocess.run([sys.executable, str(tool.relative_to(ROOT)), "--help"], cwd=ROOT,
                         capture_output=True, text=True, timeout=300)
    assert run.returncode == 0, run.stderr
    assert run.stdout.startswith("usage:")


# Tools given a folder that is no sign-image set (the first argument is replaced by one).
ON_A_MISSING_SET = [
    ("analyze_detection.py", ["SET", "--limit", "1"]),
    ("eval_perception.py", ["SET"]),
    ("make_detector_crops.py", ["SET", "OUT"]),
    ("train_crnn.py", ["eval", "SET", "--no-rapidocr"]),
    ("bench_detector.py", ["SET", "--limit", "1"]),
]


@pytest.mark.slow
@pytest.mark.parametrize(("tool", "args"), ON_A_MISSING_SET, ids=lambda v: str(v))
def test_a_tool_given_no_sign_set_prints_one_error_line_and_exits_1(
        tool: str, args: list[str], tmp_path: Path) -> None:
    (tmp_path / "empty").mkdir()
    argv = [str(tmp_path / "empty") if a == "SET" else str(tmp_path / a) if a == "OUT" else a
            for a in args]
    run = subprocess.run([sys.executable, f"tools/{tool}", *argv], cwd=ROOT,
                         capture_output=True, text=True, timeout=300)
    lines = [line for line in run.stderr.splitlines() if line.strip()]
    assert run.returncode == 1, run.stderr
    assert len(lines) == 1 and lines[0].startswith("error: "), run.stderr
    assert "frames_" in lines[0]  # names the missing file
    assert not (tmp_path / "OUT").exists()


def _touches_module_search_path(tree: ast.AST) -> bool:
    return any(isinstance(node, ast.Attribute) and node.attr == "path"
               and isinstance(node.value, ast.Name) and node.value.id == "sys"
               for node in ast.walk(tree))


@pytest.mark.parametrize("path", SOURCES, ids=lambda p: str(p.relative_to(ROOT)))
def test_no_module_touches_the_module_search_path(path: Path) -> None:
    assert not _touches_module_search_path(ast.parse(path.read_text(encoding="utf-8"))), path
