"""The vectorised environment equals N single environments, across episode boundaries."""

import gymnasium as gym
import numpy as np
import pytest

from l2e import envs

SINGLE = {"push-basic": envs.PushBasicEnv, "maze": envs.MazeEnv}
VECTOR = {"push-basic": envs.PushBasicVectorEnv, "maze": envs.MazeVectorEnv}


def _singles_step(singles, done, actions):
    """N single environments driven as a NEXT_STEP-autoreset vector environment."""
    out = []
    for i, env in enumerate(singles):
        if done[i]:
            obs, info = env.reset()
            out.append((obs, 0.0, False, False, info))
            done[i] = False
        else:
            obs, r, term, trunc, info = env.step(actions[i])
            out.append((obs, r, term, trunc, info))
            done[i] = term or trunc
    return out


@pytest.mark.parametrize("scenario", ["push-basic", "maze"])
def test_vector_env_equals_n_single_envs(scenario):
    n, overrides = 3, {"env.episode_len": 25}
    venv = VECTOR[scenario](n, overrides=overrides)
    singles = [SINGLE[scenario](overrides=overrides) for _ in range(n)]
    vobs, vinfo = venv.reset(seed=100)
    for i, env in enumerate(singles):
        obs, info = env.reset(seed=100 + i)
        for k in obs:
            np.testing.assert_array_equal(vobs[k][i], obs[k])
        np.testing.assert_array_equal(vinfo["plan"][i], info["plan"])
        np.testing.assert_array_equal(vinfo["policy_obs"][i], info["policy_obs"])
    assert venv.observation_space.contains(vobs)
    done = [False] * n
    rng = np.random.default_rng(3)
    boundaries = 0
    for t in range(60):
        actions = rng.uniform(-1, 1, (n, venv.action_dim)).astype(np.float32)
        vobs, vrew, vterm, vtrunc, vinfo = venv.step(actions)
        ref = _singles_step(singles, done, actions)
        for i, (obs, r, term, trunc, info) in enumerate(ref):
            for k in obs:
                np.testing.assert_array_equal(vobs[k][i], obs[k], err_msg=f"step {t} env {i} {k}")
            assert (vrew[i], vterm[i], vtrunc[i]) == (r, term, trunc)
            np.testing.assert_array_equal(vinfo["policy_obs"][i], info["policy_obs"])
            np.testing.assert_array_equal(venv.plans[i], singles[i].plan)
        boundaries += int(vtrunc.sum())
    assert boundaries == 2 * n, "each environment truncated at steps 25 and 51"


def test_make_vec_uses_the_rust_batch():
    venv = gym.make_vec("l2e/Maze-v0", num_envs=4, vectorization_mode="vector_entry_point")
    assert isinstance(venv.unwrapped, envs.L2EVectorEnv)
    obs, info = venv.reset(seed=0)
    assert obs["observation"].shape == (4, 2) and info["plan"].shape == (4, 20, 2)
    obs, rew, term, trunc, info = venv.step(venv.action_space.sample())
    assert rew.shape == (4,) and rew.dtype == np.float32
    assert venv.unwrapped.compute_reward(obs["achieved_goal"], obs["achieved_goal"]).tolist() == [1.0] * 4
    with pytest.raises(ValueError):
        venv.step(np.zeros((3, 2), dtype=np.float32))
