"""The OpenGL backend of MuJoCo's offscreen rendering, chosen before mujoco is imported.

MuJoCo reads ``MUJOCO_GL`` once, when ``mujoco`` is first imported, and without it uses
GLFW, which needs a display: on a headless machine the first render then fails. So
``import minesim`` calls :func:`choose_gl_backend`, which sets ``MUJOCO_GL`` by this rule,
the first that applies:

1. ``MUJOCO_GL`` is in the environment (even empty): the user's choice, left as it is.
2. ``mujoco`` is already imported: too late to choose; nothing is set.
3. Not Linux: nothing is set (MuJoCo's own default: GLFW, or CGL on macOS).
4. A display (``DISPLAY`` or ``WAYLAND_DISPLAY``): ``glfw``.
5. ``PYOPENGL_PLATFORM`` is set: ``egl`` or ``osmesa`` if it names one, else nothing
   (MuJoCo's EGL and OSMesa contexts refuse a different PyOpenGL platform).
6. An EGL library loads (``libEGL.so.1``, e.g. Mesa's or NVIDIA's): ``egl``.
7. An OSMesa library loads (``libOSMesa.so.8`` / ``.6``): ``osmesa``.
8. Otherwise nothing is set; the first render reports MuJoCo's own error.

The choice goes into ``os.environ``, so processes started later (vector envs, the online
localizer) inherit it. This module imports only the standard library.
"""

from __future__ import annotations

import ctypes
import os
import sys
from collections.abc import Mapping

_EGL_LIBRARIES = ("libEGL.so.1",)
_OSMESA_LIBRARIES = ("libOSMesa.so.8", "libOSMesa.so.6", "libOSMesa.so")


def _loads(names: tuple[str, ...]) -> bool:
    for name in names:
        try:
            ctypes.CDLL(name)
        except OSError:
            continue
        return True
    return False


def gl_backend_for(environ: Mapping[str, str], platform: str) -> str | None:
    """The backend rule 3-8 of the module docstring picks for this environment and
    ``sys.platform`` value; None where it leaves MuJoCo's default."""
    if not platform.startswith("linux"):
        return None
    if environ.get("DISPLAY") or environ.get("WAYLAND_DISPLAY"):
        return "glfw"
    pyopengl = environ.get("PYOPENGL_PLATFORM", "").strip().lower()
    if pyopengl:
        return pyopengl if pyopengl in ("egl", "osmesa") else None
    if _loads(_EGL_LIBRARIES):
        return "egl"
    if _loads(_OSMESA_LIBRARIES):
        return "osmesa"
    return None


def choose_gl_backend() -> str | None:
    """Set ``MUJOCO_GL`` by the module docstring's rule unless the user set it or mujoco is
    already imported. Returns the value in effect afterwards (None when unset)."""
    if "MUJOCO_GL" in os.environ or "mujoco" in sys.modules:
        return os.environ.get("MUJOCO_GL")
    backend = gl_backend_for(os.environ, sys.platform)
    if backend is not None:
        os.environ["MUJOCO_GL"] = backend
    return backend
