"""The wheel works outside the checkout: it holds the package data, installs with its
dependencies (and no torch) into a fresh virtual environment, and there builds a built-in
scenario by name and reads a rendered plate with the shipped CRNN.

One wheel and one virtual environment serve every test of the module; pip fetches the
dependencies from the configured package index (its cache makes that quick once the
project's own environment is installed).
"""

from __future__ import annotations

import importlib.util
import json
import os
import shutil
import subprocess
import sys
import zipfile
from dataclasses import dataclass
from pathlib import Path

import pytest

from minesim.app.cli import main

ROOT = Path(__file__).resolve().parents[1]
# What the wheel is built from: the build configuration, the readme it names, the packages.
SOURCES = ("pyproject.toml", "README.md", "minesim", "localizer")
PACKAGE_DATA = (
    "minesim/assets/fonts/DejaVuSans-Bold.ttf",
    "minesim/assets/fonts/LICENSE_DEJAVU",
    "minesim/scenarios/paper_route.yaml",
    "minesim/scenarios/short.yaml",
    "localizer/assets/models/crnn_signs.onnx",
    "localizer/assets/models/crnn_signs.md",
)
BUILD_FILES = ("world.xml", "map/landmarks.json", "map/boundary.geojson", "map/dictionary.txt")
PLATE_TEXT = "K7+350"

# Run in the installed environment: render a mileage plate, read it with the shipped model,
# and report where everything was imported from and which distributions are installed.
PROBE = f"""
import importlib.metadata, json
import localizer, minesim
from localizer.perception.crnn import DEFAULT_MODEL_PATH, CrnnRecognizer
from minesim.signs.model import Sign
from minesim.signs.texture import FONT_PATH, plate_width_for_text, render_sign_texture

text = {PLATE_TEXT!r}
sign = Sign(0, "mileage", text, 0.0, "left", (0.0, 0.0, 0.0), (1.0, 0.0, 0.0),
            plate_width_for_text(text, 0.3, 0.6), 0.3, 1.8)
read = CrnnRecognizer().recognize([render_sign_texture(sign, px_per_m=160.0)])[0]
try:
    import localizer.viz.rerun_log
    viz_error = ""
except ImportError as err:
    viz_error = str(err)
print(json.dumps({{
    "read": read.text,
    "files": [minesim.__file__, localizer.__file__, str(FONT_PATH), str(DEFAULT_MODEL_PATH)],
    "distributions": sorted(d.metadata["Name"].lower() for d in importlib.metadata.distributions()),
    "viz_error": viz_error,
}}))
"""

needs_venv = pytest.mark.skipif(
    importlib.util.find_spec("ensurepip") is None or importlib.util.find_spec("pip") is None,
    reason="this Python has no pip or ensurepip to build and install a wheel",
)
pytestmark = [pytest.mark.slow, needs_venv]


@dataclass(frozen=True)
class Installed:
    wheel: Path
    venv: Path
    workdir: Path  # outside the checkout, holding no scenarios/ folder
    env: dict[str, str]

    def run(self, *args: str) -> subprocess.CompletedProcess[str]:
        return _run([*args], cwd=self.workdir, env=self.env)

    def bin(self, name: str) -> str:
        return str(self.venv / "bin" / name)


def _run(args: list[str], cwd: Path, env: dict[str, str]) -> subprocess.CompletedProcess[str]:
    done = subprocess.run(args, cwd=cwd, env=env, capture_output=True, text=True, check=False)
    assert done.returncode == 0, f"{args} exited {done.returncode}:\n{done.stdout}\n{done.stderr}"
    return done


@pytest.fixture(scope="module")
def installed(tmp_path_factory: pytest.TempPathFactory) -> Installed:
    base = tmp_path_factory.mktemp("wheel")
    # No GL variable either: the installed minesim chooses its rendering backend itself.
    env = {k: v for k, v in os.environ.items()
           if k not in ("PYTHONPATH", "VIRTUAL_ENV", "MUJOCO_GL", "PYOPENGL_PLATFORM")}
    # A copy of the sources, so that the build leaves nothing (build/, egg-info) in the
    # checkout and no stale build folder of the checkout can slip into the wheel.
    src = base / "src"
    for name in SOURCES:
        if (ROOT / name).is_dir():
            shutil.copytree(ROOT / name, src / name,
                            ignore=shutil.ignore_patterns("__pycache__", "*.pyc", "*.egg-info"))
        else:
            src.mkdir(parents=True, exist_ok=True)
            shutil.copy2(ROOT / name, src / name)
    wheels = base / "wheels"
    _run([sys.executable, "-m", "pip", "wheel", "--no-deps", "-q", "-w", str(wheels), str(src)],
         cwd=base, env=env)
    (wheel,) = wheels.glob("*.whl")
    venv = base / "venv"
    _run([sys.executable, "-m", "venv", str(venv)], cwd=base, env=env)
    _run([str(venv / "bin" / "python"), "-m", "pip", "install", "-q", "--no-compile", str(wheel)],
         cwd=base, env=env)
    workdir = base / "work"
    workdir.mkdir()
    return Installed(wheel, venv, workdir, env)


@pytest.fixture(scope="module")
def probe(installed: Installed) -> dict[str, object]:
    return json.loads(installed.run(installed.bin("python"), "-c", PROBE).stdout)


def test_the_wheel_holds_the_font_the_model_and_the_builtin_scenarios(
    installed: Installed,
) -> None:
    names = set(zipfile.ZipFile(installed.wheel).namelist())
    missing = [path for path in PACKAGE_DATA if path not in names]
    assert not missing, f"the wheel lacks {missing}"


def test_installing_the_wheel_pulls_no_torch_and_no_rerun(probe: dict[str, object]) -> None:
    distributions = probe["distributions"]
    assert isinstance(distributions, list) and "minesim-localizer" in distributions
    assert "torch" not in distributions
    assert "rerun-sdk" not in distributions


def test_the_installed_packages_and_their_data_come_from_the_environment(
    installed: Installed, probe: dict[str, object]
) -> None:
    files = probe["files"]
    assert isinstance(files, list)
    for path in files:
        assert Path(path).is_relative_to(installed.venv), f"{path} is not in the environment"
        assert Path(path).is_file(), path


def test_the_installed_crnn_reads_a_rendered_plate(probe: dict[str, object]) -> None:
    assert probe["read"] == PLATE_TEXT


def test_a_rerun_recording_without_the_viz_extra_says_what_to_install(
    probe: dict[str, object],
) -> None:
    assert "pip install 'minesim-localizer[viz]'" in str(probe["viz_error"])


def test_the_installed_cli_builds_a_builtin_scenario_by_name_as_the_checkout_does(
    installed: Installed, tmp_path: Path
) -> None:
    assert not (installed.workdir / "short").exists()  # a name, not a file of the cwd
    out = installed.workdir / "short_build"
    installed.run(installed.bin("minesim"), "build", "short", "-o", str(out))
    here = tmp_path / "checkout_build"
    assert main(["build", str(ROOT / "scenarios" / "short.yaml"), "-o", str(here)]) == 0
    for rel in BUILD_FILES:
        assert (out / rel).read_bytes() == (here / rel).read_bytes(), rel
