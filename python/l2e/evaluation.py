"""The evaluator's protocol in Python: the test episodes of an evaluation seeded with ``seed``, as a run's evaluator and ``l2e eval --seed SEED`` run them.

Episode ``i`` of an evaluation seeded with ``seed`` is
``env.reset(seed=episode_seed(seed, i))`` in an environment built from the
run's configuration with ``terminate_on_success=True`` (:func:`make_env`); the
deterministic policy acts on ``info["policy_obs"]`` until the goal or
``env.episode_len`` steps. The reset draws, plans (in process, with the
planner service's code) and redraws the start exactly as the evaluator does
(``l2e_actor::evaluation``), so a policy that acts as the actor's pure-Rust
forward pass (``l2e._l2e.RustPolicy``) gives the evaluator's episodes bit for
bit, and ``l2e.policy.load`` (PyTorch, equal to 1e-5) the same successes but
for an episode that ends within float32 rounding of the success tolerance.
A run's ``curve.csv`` records each evaluation's seed (``eval_seed``)::

    from l2e import evaluation, policy
    env = evaluation.make_env("runs/maze-smoke/config.toml")   # the run's configuration
    pi = policy.load("runs/maze-smoke/checkpoints/policy.safetensors")
    episodes = evaluation.evaluate(pi.act, env, seed=EVAL_SEED, episodes=30)
    sum(e["success"] for e in episodes) / len(episodes)

Evaluating in ``gymnasium.make("l2e/Maze-v0")`` instead evaluates in the
published maze (3 obstacles, 250 steps), a different task from a run
configured otherwise (the maze smoke run: no obstacles, 50 steps), and
without ``terminate_on_success`` an episode's last ``is_success`` is not
whether it reached the goal.
"""

from __future__ import annotations

from typing import Callable, List, Optional

import numpy as np

from l2e import envs

MASK64 = (1 << 64) - 1


def splitmix64(x: int) -> int:
    """One round of splitmix64 (the Rust ``l2e_actor::env::seed::splitmix64``)."""
    z = (x + 0x9E3779B97F4A7C15) & MASK64
    z = ((z ^ (z >> 30)) * 0xBF58476D1CE4E5B9) & MASK64
    z = ((z ^ (z >> 27)) * 0x94D049BB133111EB) & MASK64
    return z ^ (z >> 31)


def episode_seed(seed: int, index: int) -> int:
    """The episode seed of episode ``index`` of an evaluation seeded with ``seed``."""
    return splitmix64((seed & MASK64) ^ splitmix64((index + 0xD1B54A32D192ED03) & MASK64))


def make_env(config=None, overrides=None) -> envs.L2EEnv:
    """The environment of a run's configuration (a TOML path; ``RUN/config.toml``) under the evaluator's protocol."""
    return envs.make_env(config, overrides, terminate_on_success=True)


def _xy_distance(env: envs.L2EEnv) -> float:
    a = np.asarray(env.session.achieved_goal(), dtype=np.float32)
    d = np.asarray(env.session.desired_goal(), dtype=np.float32)
    return float(np.linalg.norm((a[:2] - d[:2]).astype(np.float32)))


def evaluate(
    act: Callable[[np.ndarray], np.ndarray],
    env: envs.L2EEnv,
    seed: int = 0,
    episodes: int = 30,
    first: int = 0,
) -> List[dict]:
    """Runs episodes ``first .. first + episodes`` of the evaluation seeded with ``seed``.

    ``act(policy_obs)`` gives the policy's action in [-1, 1]^A for one input row
    (``l2e.policy.load(path).act``). Returns one dict per episode: ``index``,
    ``seed`` (its episode seed), ``env_seed`` (after redraws), ``steps``,
    ``success``, ``episode_return`` (the FV-RS rewards under its plan, summed)
    and ``final_distance`` (x, y to the plan's goal).
    """
    if not env.terminate_on_success:
        raise ValueError("the evaluator's protocol ends an episode at the goal: make the environment with "
                         "terminate_on_success=True (evaluation.make_env)")
    out = []
    for index in range(first, first + episodes):
        s = episode_seed(seed, index)
        _, info = env.reset(seed=s)
        policy_obs, ret, steps = info["policy_obs"], 0.0, 0
        while True:
            action = np.asarray(act(policy_obs), dtype=np.float32).reshape(env.action_dim)
            _, _, terminated, truncated, info = env.step(action)
            ret += info["plan_reward"]
            steps += 1
            policy_obs = info["policy_obs"]
            if terminated or truncated:
                break
        out.append(
            {
                "index": index,
                "seed": s,
                "env_seed": env.env_seed,
                "steps": steps,
                "success": bool(info["is_success"]),
                "episode_return": ret,
                "final_distance": _xy_distance(env),
            }
        )
    return out


def success_rate(episodes: List[dict], exclude: Optional[List[bool]] = None) -> float:
    """The fraction of ``episodes`` that reached the goal (those marked in ``exclude`` left out)."""
    kept = [e for k, e in enumerate(episodes) if not (exclude and exclude[k])]
    return float("nan") if not kept else sum(e["success"] for e in kept) / len(kept)
