"""MuJoCo simulator of procedurally generated coal-mine roadways.

``import minesim`` imports neither mujoco nor OpenCV. It does two things, in this order:

* chooses MuJoCo's OpenGL backend for offscreen rendering unless the user did
  (:mod:`minesim._gl`: sets ``MUJOCO_GL`` before mujoco is first imported, so rendering
  works on a headless machine with nothing set);
* registers the gymnasium env ids by string entry point (:mod:`minesim.registration`), so
  ``gymnasium.make("minesim/MineDrive-v0")`` works after ``import minesim`` alone.
"""

from minesim._gl import choose_gl_backend
from minesim.registration import register_envs

__version__ = "0.1.0"

choose_gl_backend()
register_envs()
