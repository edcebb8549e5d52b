"""Basic pushing, obstacle pushing and the maze as goal-based Gymnasium environments, on the Rust environments the actors step.

``import l2e`` registers ``l2e/PushBasic-v0``, ``l2e/PushObstacle-v0`` and
``l2e/Maze-v0`` (``gymnasium.make``, and ``gymnasium.make_vec`` with
``vectorization_mode="vector_entry_point"`` for the Rust-batched variant).
Observation layout: :mod:`l2e.layout`.
"""

import gymnasium as gym

from l2e.envs.single import L2EEnv, MazeEnv, PushBasicEnv, PushObstacleEnv
from l2e.envs.vector import (
    L2EVectorEnv,
    MazeVectorEnv,
    PushBasicVectorEnv,
    PushObstacleVectorEnv,
)

#: Registered ids and their classes.
ENV_IDS = {
    "l2e/PushBasic-v0": ("PushBasicEnv", "PushBasicVectorEnv"),
    "l2e/PushObstacle-v0": ("PushObstacleEnv", "PushObstacleVectorEnv"),
    "l2e/Maze-v0": ("MazeEnv", "MazeVectorEnv"),
}


def register_envs() -> None:
    """Registers the three ids (idempotent)."""
    for env_id, (single, vector) in ENV_IDS.items():
        if env_id in gym.registry:
            continue
        gym.register(
            id=env_id,
            entry_point=f"l2e.envs:{single}",
            vector_entry_point=f"l2e.envs:{vector}",
            disable_env_checker=False,
        )


def make_env(config=None, overrides=None, **kwargs) -> L2EEnv:
    """An environment of whatever scenario ``config`` (a TOML path) names."""
    return L2EEnv(config, overrides, **kwargs)


register_envs()

__all__ = [
    "ENV_IDS",
    "L2EEnv",
    "L2EVectorEnv",
    "MazeEnv",
    "MazeVectorEnv",
    "PushBasicEnv",
    "PushBasicVectorEnv",
    "PushObstacleEnv",
    "PushObstacleVectorEnv",
    "make_env",
    "register_envs",
]
