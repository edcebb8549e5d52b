"""What the single and the vectorised environments share: configuration arguments, spaces and seed draws."""

from __future__ import annotations

import os
from typing import Mapping, Optional, Sequence, Tuple, Union

import numpy as np
from gymnasium import spaces

Overrides = Union[None, Mapping[str, object], Sequence[Tuple[str, object]]]

#: Largest episode seed drawn when ``reset`` is given none (the Rust side takes u64).
SEED_BOUND = 2**63


def toml_value(v: object) -> str:
    """A Python value written as ``--set key=value`` takes it."""
    if isinstance(v, bool):
        return "true" if v else "false"
    if isinstance(v, (list, tuple)):
        return "[" + ", ".join(toml_value(x) for x in v) + "]"
    return str(v)


def override_pairs(overrides: Overrides) -> list:
    """``{"env.action_noise": 0.2}`` or ``[("env.action_noise", 0.2)]`` as ``(key, value)`` strings."""
    if overrides is None:
        return []
    items = overrides.items() if isinstance(overrides, Mapping) else overrides
    return [(str(k), toml_value(v)) for k, v in items]


def config_path(config: Union[None, str, os.PathLike]) -> Optional[str]:
    return None if config is None else os.fspath(config)


#: Bounds of every observation and goal entry: pushing positions stay on the
#: 10 x 10 floor under the table (the finger within |x|, |y| < 1.7) and the
#: quaternion within [-1, 1]; the maze world is [0, 1]^2.
BOUNDS = {"push-basic": (-10.0, 10.0), "push-obstacle": (-10.0, 10.0), "maze": (0.0, 1.0)}


def goal_space(scenario: str, obs_dim: int, goal_dim: int) -> spaces.Dict:
    """Gymnasium's goal-based observation space: ``observation``, ``achieved_goal``, ``desired_goal``."""
    low, high = BOUNDS[scenario]

    def box(n: int) -> spaces.Box:
        return spaces.Box(low, high, shape=(n,), dtype=np.float32)

    return spaces.Dict(
        {"observation": box(obs_dim), "achieved_goal": box(goal_dim), "desired_goal": box(goal_dim)}
    )


def action_space(action_dim: int) -> spaces.Box:
    """The policy's action space [-1, 1]^A (the environment receives 0.1 * a)."""
    return spaces.Box(-1.0, 1.0, shape=(action_dim,), dtype=np.float32)


def draw_seed(rng: np.random.Generator) -> int:
    """The next episode seed from an environment's generator (``reset()`` without a seed)."""
    return int(rng.integers(0, SEED_BOUND, dtype=np.int64))


def her_reward(scenario: str, goal_dim: int, achieved_goal, desired_goal) -> np.ndarray:
    """The HER reward over any leading shape (the replay server's success test, in Rust)."""
    from l2e import _l2e

    a = np.asarray(achieved_goal, dtype=np.float32)
    d = np.asarray(desired_goal, dtype=np.float32)
    shape = np.broadcast_shapes(a.shape, d.shape)
    if not shape or shape[-1] != goal_dim:
        raise ValueError(f"goals of {scenario} have {goal_dim} numbers, got shape {shape}")
    lead = shape[:-1]
    a2 = np.ascontiguousarray(np.broadcast_to(a, shape).reshape(-1, goal_dim))
    d2 = np.ascontiguousarray(np.broadcast_to(d, shape).reshape(-1, goal_dim))
    return _l2e.her_rewards(scenario, a2, d2).reshape(lead)
