"""One L2E environment as a goal-based Gymnasium environment (``L2EEnv`` and its three scenarios)."""

from __future__ import annotations

from typing import Any, Optional

import gymnasium as gym
import numpy as np

from l2e import _l2e
from l2e.envs import _common


class L2EEnv(gym.Env):
    """An actor's environment, its plan and rewards; the layout is in :mod:`l2e.layout`.

    Args:
        config: a run config TOML file (``deploy/configs/*.toml``); without it the
            published configuration of the scenario.
        overrides: ``{"env.action_noise": 0.2, ...}``, as ``--set`` takes them.
        scenario: ``push-basic``, ``push-obstacle`` or ``maze`` (fixed by the subclasses;
            for ``L2EEnv`` itself, taken from ``config`` when not given).
        terminate_on_success: end the episode at the goal (the evaluator's
            protocol) instead of running all ``env.episode_len`` steps (training).

    ``reset(seed=s)`` resets the Rust environment with ``s`` itself (``Env::reset(s)``)
    and plans the start in process with the planner's own code; ``reset()`` draws the
    seed from the environment's generator. Episodes are truncated after
    ``env.episode_len`` steps (the environments have no terminal state). The step
    reward is the goal-conditioned (HER) reward, so ``compute_reward`` reproduces it;
    ``info["plan_reward"]`` is the FV-RS plan reward of an L2E actor.
    """

    metadata = {"render_modes": []}
    scenario_name: Optional[str] = None

    def __init__(
        self,
        config=None,
        overrides: _common.Overrides = None,
        *,
        scenario: Optional[str] = None,
        terminate_on_success: bool = False,
        render_mode: Optional[str] = None,
    ):
        if render_mode is not None:
            raise ValueError("L2E environments do not render")
        scenario = scenario or self.scenario_name
        self._session = _l2e.Session(
            scenario, _common.config_path(config), _common.override_pairs(overrides)
        )
        s = self._session
        self.scenario = s.scenario
        self.obs_dim, self.goal_dim, self.action_dim = s.obs_dim, s.goal_dim, s.action_dim
        self.state_dim, self.policy_input_dim = s.state_dim, s.policy_input_dim
        self.plan_length, self.episode_len = s.plan_length, s.episode_len
        self.terminate_on_success = bool(terminate_on_success)
        self.observation_space = _common.goal_space(self.scenario, self.obs_dim, self.goal_dim)
        self.action_space = _common.action_space(self.action_dim)
        self.render_mode = None
        #: The episode's plan (L x D), its encoding, and the seed the environment was reset with.
        self.plan: Optional[np.ndarray] = None
        self.plan_encoding: Optional[np.ndarray] = None
        self.env_seed: Optional[int] = None

    @property
    def config_toml(self) -> str:
        """The resolved run configuration (every key)."""
        return self._session.config_toml

    @property
    def session(self) -> "_l2e.Session":
        """The Rust session (plan reward of any state, state-wide achieved goal, ...)."""
        return self._session

    def _obs(self) -> dict:
        s = self._session
        return {
            "observation": s.observation(),
            "achieved_goal": s.achieved_goal(),
            "desired_goal": s.desired_goal(),
        }

    def policy_obs(self) -> np.ndarray:
        """What the actor's policy sees now (observation, then plan encoding or goal)."""
        return self._session.policy_obs()

    def reset(self, *, seed: Optional[int] = None, options: Optional[dict] = None):
        super().reset(seed=seed)
        episode_seed = int(seed) if seed is not None else _common.draw_seed(self.np_random)
        s = self._session
        s.reset(episode_seed)
        self.plan = s.plan()
        self.plan_encoding = s.plan_encoding()
        self.env_seed = s.env_seed()
        info = {
            "plan": self.plan,
            "plan_encoding": self.plan_encoding,
            "plan_keyframes": s.plan_keyframes(),
            "policy_obs": s.policy_obs(),
            "env_seed": self.env_seed,
            "is_success": False,
        }
        return self._obs(), info

    def step(self, action):
        a = np.ascontiguousarray(action, dtype=np.float32).reshape(self.action_dim)
        reward, plan_reward, success, steps = self._session.step(a)
        terminated = bool(success and self.terminate_on_success)
        truncated = bool(steps >= self.episode_len and not terminated)
        info = {
            "is_success": bool(success),
            "plan_reward": float(plan_reward),
            "policy_obs": self._session.policy_obs(),
        }
        return self._obs(), float(reward), terminated, truncated, info

    def compute_reward(self, achieved_goal, desired_goal, info: Any = None):
        """The HER reward (1.0 when the goals' x, y are within the success distance), vectorised over leading axes."""
        r = _common.her_reward(self.scenario, self.goal_dim, achieved_goal, desired_goal)
        return float(r) if r.ndim == 0 else r


class PushBasicEnv(L2EEnv):
    """Basic box pushing (``l2e/PushBasic-v0``)."""

    scenario_name = "push-basic"


class PushObstacleEnv(L2EEnv):
    """Box pushing around a fixed bar (``l2e/PushObstacle-v0``)."""

    scenario_name = "push-obstacle"


class MazeEnv(L2EEnv):
    """The 2D maze with obstacles redrawn every episode (``l2e/Maze-v0``)."""

    scenario_name = "maze"
