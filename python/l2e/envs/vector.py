"""N L2E environments stepped by one Rust call per step, as a ``gymnasium.vector.VectorEnv``.

Equal to N single environments: ``reset(seed=s)`` resets environment i with
``s + i`` (as ``SyncVectorEnv``), each environment draws its later episode seeds
from its own generator seeded like a single environment's, and finished
environments reset on the next ``step`` (``AutoresetMode.NEXT_STEP``: that step
returns the new episode's first observation, reward 0, not terminated or truncated).
"""

from __future__ import annotations

from typing import List, Optional, Sequence, Union

import numpy as np
from gymnasium.utils import seeding
from gymnasium.vector import AutoresetMode, VectorEnv
from gymnasium.vector.utils import batch_space

from l2e import _l2e
from l2e.envs import _common


class L2EVectorEnv(VectorEnv):
    """``num_envs`` L2E environments of one configuration (arguments as :class:`l2e.envs.L2EEnv`).

    Infos are dicts of arrays: ``is_success``, ``plan_reward``, ``policy_obs``
    (N x policy input), ``env_seed``; ``reset`` adds ``plan`` (N x L x D) and
    ``plan_encoding``. ``self.plans`` always holds every environment's current plan.
    """

    metadata = {"render_modes": [], "autoreset_mode": AutoresetMode.NEXT_STEP}
    scenario_name: Optional[str] = None

    def __init__(
        self,
        num_envs: int,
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
        self._batch = _l2e.Batch(
            int(num_envs), scenario, _common.config_path(config), _common.override_pairs(overrides)
        )
        probe = _l2e.Session(scenario, _common.config_path(config), _common.override_pairs(overrides))
        self.scenario = probe.scenario
        self.obs_dim, self.goal_dim, self.action_dim = probe.obs_dim, probe.goal_dim, probe.action_dim
        self.state_dim, self.policy_input_dim = probe.state_dim, probe.policy_input_dim
        self.plan_length, self.episode_len = probe.plan_length, probe.episode_len
        self.num_envs = int(num_envs)
        self.terminate_on_success = bool(terminate_on_success)
        self.render_mode = None
        self.single_observation_space = _common.goal_space(self.scenario, self.obs_dim, self.goal_dim)
        self.single_action_space = _common.action_space(self.action_dim)
        self.observation_space = batch_space(self.single_observation_space, self.num_envs)
        self.action_space = batch_space(self.single_action_space, self.num_envs)
        self._rngs: List[np.random.Generator] = [seeding.np_random(None)[0] for _ in range(self.num_envs)]
        self._autoreset = np.zeros(self.num_envs, dtype=bool)
        self.plans: Optional[np.ndarray] = None
        self.env_seeds: List[int] = [0] * self.num_envs

    def _seeds(self, seed: Union[None, int, Sequence[Optional[int]]]) -> List[int]:
        n = self.num_envs
        if seed is None:
            seeds: List[Optional[int]] = [None] * n
        elif isinstance(seed, (int, np.integer)):
            seeds = [int(seed) + i for i in range(n)]
        else:
            seeds = list(seed)
            if len(seeds) != n:
                raise ValueError(f"{len(seeds)} seeds for {n} environments")
        out = []
        for i, s in enumerate(seeds):
            if s is not None:
                self._rngs[i] = seeding.np_random(int(s))[0]
                out.append(int(s))
            else:
                out.append(_common.draw_seed(self._rngs[i]))
        return out

    def _refresh(self, indices) -> None:
        b = self._batch
        for i in indices:
            self.plans[i] = b.plan(i)
            self.env_seeds[i] = b.env_seed(i)

    @staticmethod
    def _obs(rows: dict) -> dict:
        return {k: rows[k] for k in ("observation", "achieved_goal", "desired_goal")}

    def reset(self, *, seed=None, options: Optional[dict] = None):
        super().reset(seed=seed if isinstance(seed, (int, np.integer)) else None)
        seeds = self._seeds(seed)
        rows = self._batch.reset(seeds)
        self.plans = np.stack([self._batch.plan(i) for i in range(self.num_envs)])
        self._refresh(range(self.num_envs))
        self._autoreset[:] = False
        info = {
            "plan": self.plans.copy(),
            "plan_encoding": np.stack([self._batch.plan_encoding(i) for i in range(self.num_envs)]),
            "policy_obs": rows["policy_obs"],
            "env_seed": np.array(self.env_seeds, dtype=np.uint64),
            "is_success": np.zeros(self.num_envs, dtype=bool),
        }
        return self._obs(rows), info

    def step(self, actions):
        a = np.ascontiguousarray(actions, dtype=np.float32).reshape(self.num_envs, self.action_dim)
        restart = np.flatnonzero(self._autoreset)
        if restart.size:
            seeds: List[Optional[int]] = [None] * self.num_envs
            for i in restart:
                seeds[i] = _common.draw_seed(self._rngs[i])
            self._batch.reset(seeds)
            self._refresh(restart)
        active = ~self._autoreset
        rows = self._batch.step(a, active.tolist())
        success = rows["success"]
        terminated = success & active & self.terminate_on_success
        truncated = (rows["steps"] >= self.episode_len) & active & ~terminated
        self._autoreset = terminated | truncated
        info = {
            "is_success": success & active,
            "plan_reward": rows["plan_reward"],
            "policy_obs": rows["policy_obs"],
            "env_seed": np.array(self.env_seeds, dtype=np.uint64),
        }
        return self._obs(rows), rows["reward"], terminated, truncated, info

    def compute_reward(self, achieved_goal, desired_goal, info=None):
        """The HER reward, vectorised over leading axes (as :meth:`l2e.envs.L2EEnv.compute_reward`)."""
        return _common.her_reward(self.scenario, self.goal_dim, achieved_goal, desired_goal)


class PushBasicVectorEnv(L2EVectorEnv):
    """Vectorised basic pushing."""

    scenario_name = "push-basic"


class PushObstacleVectorEnv(L2EVectorEnv):
    """Vectorised obstacle pushing."""

    scenario_name = "push-obstacle"


class MazeVectorEnv(L2EVectorEnv):
    """Vectorised maze."""

    scenario_name = "maze"
