"""The gymnasium env ids of minesim, registered by ``import minesim``.

Each id is registered with a *string* entry point (``"module:Class"``), so registering
imports nothing: gymnasium imports the env's module (and with it mujoco) only when
``gymnasium.make`` builds the env. After ``import minesim``,
``gymnasium.make("minesim/MineDrive-v0", scenario=...)`` works; registering again (e.g.
``import minesim.env`` later, or a second :func:`register_envs` call) is a no-op.
"""

from __future__ import annotations

ENV_ID = "minesim/MineDrive-v0"
# id -> (entry point, max_episode_steps: the TimeLimit of the registration)
ENV_ENTRY_POINTS: dict[str, tuple[str, int]] = {
    ENV_ID: ("minesim.env:MineDriveEnv", 200_000),  # 2000 s of control periods at 100 Hz
}


def register_envs() -> None:
    """Register every id of :data:`ENV_ENTRY_POINTS` not yet in gymnasium's registry
    (idempotent: never re-registers, so never warns)."""
    import gymnasium as gym

    for env_id, (entry_point, max_steps) in ENV_ENTRY_POINTS.items():
        if env_id not in gym.registry:
            gym.register(id=env_id, entry_point=entry_point, max_episode_steps=max_steps)
