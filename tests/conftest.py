"""Suite-wide setup and fixtures.

Tests that import mujoco before minesim still get the GL backend minesim would choose (it
must be chosen before mujoco loads). The sign-image set that several modules read is
generated once per session.
"""

from __future__ import annotations

from pathlib import Path

import pytest

from minesim._gl import choose_gl_backend

choose_gl_backend()


@pytest.fixture(scope="session")
def sign_set_recipe() -> dict[str, int]:
    """What the shared sign set is generated with: ``n_frames`` over both splits, ``seed``."""
    return {"n_frames": 30, "seed": 11}


@pytest.fixture(scope="session")
def sign_set(sign_set_recipe: dict[str, int], tmp_path_factory: pytest.TempPathFactory
             ) -> Path:
    """A small sign-image set as `minesim signs` writes it (both splits, the generator's
    default routes and parameters), rendered once for the session. Tests read it and
    never write into it."""
    from minesim.signs.synth.generate import generate_sign_dataset

    out = tmp_path_factory.mktemp("signs") / "set"
    generate_sign_dataset(out, sign_set_recipe["n_frames"], seed=sign_set_recipe["seed"])
    return out
