"""Suite-wide setup: tests that import mujoco before minesim still get the GL backend
minesim would choose (it must be chosen before mujoco loads)."""

from minesim._gl import choose_gl_backend

choose_gl_backend()
