"""Stable-Baselines3's SAC with its HerReplayBuffer trains on basic pushing unchanged."""

import numpy as np
import torch

from l2e import envs


def test_sac_with_her_replay_trains_on_push_basic():
    from stable_baselines3 import SAC, HerReplayBuffer

    torch.set_num_threads(1)
    env = envs.PushBasicEnv()
    model = SAC(
        "MultiInputPolicy",
        env,
        replay_buffer_class=HerReplayBuffer,
        replay_buffer_kwargs=dict(n_sampled_goal=4, goal_selection_strategy="future"),
        learning_starts=500,
        batch_size=64,
        gamma=0.9,
        policy_kwargs=dict(net_arch=[32, 32]),
        seed=0,
        verbose=0,
    )
    model.learn(total_timesteps=2000)
    assert model.num_timesteps == 2000
    buf = model.replay_buffer
    # 2000 steps of 250-step episodes: 8 finished episodes in the buffer
    assert buf.size() == 2000 and int(buf.ep_length[:2000, 0].max()) == 250
    assert np.isfinite(model.logger.name_to_value["train/critic_loss"])
    assert model._n_updates >= 1400
    # every sampled reward, real or relabelled, is the environment's compute_reward
    batch = buf.sample(512, env=model.get_vec_normalize_env())
    got = batch.rewards.cpu().numpy().ravel()
    want = env.compute_reward(
        batch.next_observations["achieved_goal"].cpu().numpy(),
        batch.observations["desired_goal"].cpu().numpy(),
        None,
    )
    np.testing.assert_array_equal(got, want)
    # HER made some successes out of failures (the random policy reaches no goal by itself)
    assert got.sum() > 0
    action, _ = model.predict(env.reset(seed=1)[0], deterministic=True)
    assert action.shape == (3,) and np.all(np.abs(action) <= 1.0)
