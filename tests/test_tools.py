"""The tools are thin scripts: each runs from the repo root with the installed packages
(``python tools/x.py``), a missing data set is one error line and exit status 1, and no
module anywhere touches the interpreter's module search path (``sys``'s ``path``) to find
another."""

from __future__ import annotations

import ast
import json
import subprocess
import sys
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]
TOOLS = sorted((ROOT / "tools").glob("*.py"))
SOURCES = sorted(p for folder in ("localizer", "minesim", "tools", "tests")
                 for p in (ROOT / folder).rglob("*.py"))


# One interpreter runs every tool in turn, as ``python tools/x.py ARGS`` would (run as
# ``__main__``, nothing added to the module search path), so the imports are paid once.
DRIVER = """
import contextlib, io, json, runpy, sys
out = []
for path, argv in json.loads(sys.argv[1]):
    stdout, stderr, code = io.StringIO(), io.StringIO(), 0
    sys.argv = [path, *argv]
    with contextlib.redirect_stdout(stdout), contextlib.redirect_stderr(stderr):
        try:
            runpy.run_path(path, run_name="__main__")
        except SystemExit as stop:
            code = stop.code if isinstance(stop.code, int) else (0 if stop.code is None else 1)
    out.append([code, stdout.getvalue(), stderr.getvalue()])
print(json.dumps(out))
"""

# Tools given an empty folder ("SET") where a data set belongs, and the missing file their
# error line names: a sign-image set's frames_*.jsonl or a recorded drive's meta.yaml.
ON_A_MISSING_SET = [
    ("analyze_detection.py", ["SET", "--limit", "1"], "frames_"),
    ("eval_perception.py", ["SET"], "frames_"),
    ("make_detector_crops.py", ["SET", "OUT"], "frames_"),
    ("train_crnn.py", ["eval", "SET", "--no-rapidocr"], "frames_"),
    ("bench_detector.py", ["SET", "--limit", "1"], "frames_"),
    ("bench_export.py", ["SET"], "meta.yaml"),
]


@pytest.fixture(scope="module")
def runs(tmp_path_factory: pytest.TempPathFactory) -> dict[tuple[str, ...], tuple[int, str, str]]:
    """(tool, *argv) -> (exit status, stdout, stderr) of every run the tests look at."""
    tmp = tmp_path_factory.mktemp("tools")
    (tmp / "empty").mkdir()
    jobs = [(f"tools/{tool.name}", ["--help"]) for tool in TOOLS]
    for tool, args, _ in ON_A_MISSING_SET:
        argv = [str(tmp / "empty") if a == "SET" else str(tmp / a) if a == "OUT" else a
                for a in args]
        jobs.append((f"tools/{tool}", argv))
    done = subprocess.run([sys.executable, "-c", DRIVER, json.dumps(jobs)], cwd=ROOT,
                          capture_output=True, text=True, timeout=600, check=False)
    assert done.returncode == 0, done.stderr
    results = json.loads(done.stdout.splitlines()[-1])
    out = {(path.removeprefix("tools/"), *argv): tuple(r) for (path, argv), r in
           zip(jobs, results, strict=True)}
    out[("OUT-exists",)] = (int((tmp / "OUT").exists()), "", "")
    return out


@pytest.mark.slow
@pytest.mark.parametrize("tool", TOOLS, ids=lambda p: p.name)
def test_a_tool_runs_as_a_script_and_parses_its_arguments(tool: Path, runs) -> None:
    code, stdout, stderr = runs[(tool.name, "--help")]
    assert code == 0, stderr
    assert stdout.startswith("usage:")


@pytest.mark.slow
@pytest.mark.parametrize(("tool", "args", "names"), ON_A_MISSING_SET, ids=lambda v: str(v))
def test_a_tool_given_no_data_set_prints_one_error_line_and_exits_1(
        tool: str, args: list[str], names: str, runs) -> None:
    (key,) = [k for k in runs if k[0] == tool and k[1:] != ("--help",)]
    code, _, stderr = runs[key]
    lines = [line for line in stderr.splitlines() if line.strip()]
    assert code == 1, stderr
    assert len(lines) == 1 and lines[0].startswith("error: "), stderr
    assert names in lines[0]  # names the missing file
    assert runs[("OUT-exists",)][0] == 0  # make_detector_crops left no output behind


def _touches_module_search_path(tree: ast.AST) -> bool:
    return any(isinstance(node, ast.Attribute) and node.attr == "path"
               and isinstance(node.value, ast.Name) and node.value.id == "sys"
               for node in ast.walk(tree))


@pytest.mark.parametrize("path", SOURCES, ids=lambda p: str(p.relative_to(ROOT)))
def test_no_module_touches_the_module_search_path(path: Path) -> None:
    assert not _touches_module_search_path(ast.parse(path.read_text(encoding="utf-8"))), path
