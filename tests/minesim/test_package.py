"""``import minesim``: light, registers the env ids, and makes headless rendering work."""

from __future__ import annotations

import os
import subprocess
import sys
import textwrap
from pathlib import Path

import pytest

from minesim import _gl

ROOT = Path(__file__).resolve().parents[2]
# Variables that steer the GL backend choice; a "bare" child process has none of them.
GL_VARIABLES = ("MUJOCO_GL", "PYOPENGL_PLATFORM", "DISPLAY", "WAYLAND_DISPLAY")


def _run_fresh(code: str, **env: str) -> str:
    """Run ``code`` in a fresh interpreter at the repository root, with no GL variable set
    but those given; return its stdout, failing with its stderr if it exits non-zero."""
    child_env = {k: v for k, v in os.environ.items() if k not in GL_VARIABLES}
    child_env.update(env)
    proc = subprocess.run(
        [sys.executable, "-W", "error", "-c", textwrap.dedent(code)],
        cwd=ROOT, env=child_env, capture_output=True, text=True, timeout=300,
    )
    assert proc.returncode == 0, f"child failed:\n{code}\n--- stderr ---\n{proc.stderr}"
    return proc.stdout.strip()


def test_import_minesim_loads_neither_mujoco_nor_opencv() -> None:
    out = _run_fresh("""
        import sys
        import minesim
        print(sorted(m for m in ("mujoco", "cv2", "torch") if m in sys.modules))
    """)
    assert out == "[]"


def test_import_minesim_alone_registers_the_env_by_a_string_entry_point() -> None:
    out = _run_fresh("""
        import sys
        import minesim
        import gymnasium as gym
        spec = gym.spec("minesim/MineDrive-v0")
        print(repr(spec.entry_point), "minesim.env" in sys.modules)
    """)
    assert out == "'minesim.env:MineDriveEnv' False"


def test_registering_again_neither_warns_nor_fails() -> None:
    # -W error turns gymnasium's "Overriding environment" warning into a failure.
    _run_fresh("""
        import minesim
        import minesim.env
        from minesim.registration import register_envs
        register_envs()
    """)


@pytest.mark.slow
def test_the_env_renders_camera_images_on_a_headless_machine_with_nothing_set() -> None:
    out = _run_fresh("""
        import minesim
        import gymnasium as gym
        env = gym.make("minesim/MineDrive-v0", scenario="scenarios/short.yaml",
                       include_image=True)
        env.reset(seed=0)
        for _ in range(10):
            obs, *_ = env.step([0.5, 0.0])
        env.close()
        print(obs["image"].shape, float(obs["image"].std()))
    """)
    shape, std = out.rsplit(" ", 1)
    assert shape == "(480, 640, 3)"
    assert float(std) > 1.0  # a rendered frame, not the blank placeholder


def test_a_backend_the_user_chose_is_kept() -> None:
    assert _run_fresh("import os, minesim; print(os.environ['MUJOCO_GL'])", MUJOCO_GL="osmesa") == (
        "osmesa"
    )


def test_a_machine_with_a_display_gets_glfw() -> None:
    assert _gl.gl_backend_for({"DISPLAY": ":0"}, "linux") == "glfw"
    assert _gl.gl_backend_for({"WAYLAND_DISPLAY": "wayland-0"}, "linux") == "glfw"


def test_other_systems_keep_mujocos_default() -> None:
    assert _gl.gl_backend_for({}, "darwin") is None
    assert _gl.gl_backend_for({}, "win32") is None


def test_the_pyopengl_platform_the_user_chose_is_followed() -> None:
    assert _gl.gl_backend_for({"PYOPENGL_PLATFORM": "osmesa"}, "linux") == "osmesa"
    assert _gl.gl_backend_for({"PYOPENGL_PLATFORM": "EGL"}, "linux") == "egl"
    # another platform (glx): neither of MuJoCo's headless contexts would accept it
    assert _gl.gl_backend_for({"PYOPENGL_PLATFORM": "glx"}, "linux") is None


def test_headless_linux_prefers_egl_then_osmesa_then_nothing(
    monkeypatch: pytest.MonkeyPatch,
) -> None:
    loadable: set[str] = {"libEGL.so.1", "libOSMesa.so.8"}
    monkeypatch.setattr(_gl, "_loads", lambda names: any(n in loadable for n in names))
    assert _gl.gl_backend_for({}, "linux") == "egl"
    loadable.discard("libEGL.so.1")
    assert _gl.gl_backend_for({}, "linux") == "osmesa"
    loadable.clear()
    assert _gl.gl_backend_for({}, "linux") is None


def test_nothing_is_chosen_once_mujoco_is_imported(monkeypatch: pytest.MonkeyPatch) -> None:
    monkeypatch.delenv("MUJOCO_GL", raising=False)
    monkeypatch.setitem(sys.modules, "mujoco", sys.modules.get("mujoco", object()))
    assert _gl.choose_gl_backend() is None
    assert "MUJOCO_GL" not in os.environ
