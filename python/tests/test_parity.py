"""Transitions equal the Rust environments': the wrapper against the `trajectory` example's JSON and the in-extension reference rollout."""

import numpy as np
import pytest

from l2e import _l2e, envs
from conftest import SCENARIOS

CLASSES = {"push-basic": envs.PushBasicEnv, "push-obstacle": envs.PushObstacleEnv, "maze": envs.MazeEnv}


def bits(a):
    return np.asarray(a, dtype=np.float32).view(np.uint32)


def from_bits(v, cols):
    return np.array(v, dtype=np.uint32).view(np.float32).reshape(-1, cols)


def test_the_reference_covers_every_scenario(reference_trajectories):
    assert sorted({c["scenario"] for c in reference_trajectories}) == sorted(SCENARIOS)
    assert all(c["steps"] >= 50 for c in reference_trajectories)


def test_wrapper_transitions_equal_the_rust_example_bit_for_bit(reference_trajectories):
    for case in reference_trajectories:
        scenario, seed = case["scenario"], case["seed"]
        env = CLASSES[scenario]()
        sd = case["state_dim"]
        actions = from_bits(case["actions_bits"], case["action_dim"])
        want_obs = from_bits(case["observations_bits"], case["obs_dim"])
        want_ach = from_bits(case["achieved_bits"], sd)
        obs, info = env.reset(seed=seed)
        assert info["env_seed"] == seed, "the planner redrew the reference start"
        got_obs, got_ach, got_success = [obs["observation"]], [env.session.achieved_state()], []
        goal_part = slice(3, 6) if sd == 6 else slice(0, 2)
        for a in actions:
            obs, _, _, _, info = env.step(a)
            got_obs.append(obs["observation"])
            got_ach.append(env.session.achieved_state())
            got_success.append(info["is_success"])
            np.testing.assert_array_equal(bits(obs["achieved_goal"]), bits(got_ach[-1][goal_part]))
        np.testing.assert_array_equal(bits(np.array(got_obs)), bits(want_obs), err_msg=f"{scenario} seed {seed}")
        np.testing.assert_array_equal(bits(np.array(got_ach)), bits(want_ach))
        assert got_success == case["success"]
        assert not np.array_equal(want_obs[0], want_obs[-1]), "the reference trajectory moved"


@pytest.mark.parametrize(
    "scenario,overrides",
    [
        ("push-basic", {}),
        ("push-obstacle", {"env.action_noise": 0.3, "env.random_finger_start": True}),
        ("maze", {"env.maze_obstacles": 5}),
    ],
)
def test_wrapper_transitions_equal_the_reference_rollout(scenario, overrides):
    env = CLASSES[scenario](overrides=overrides)
    pairs = [(k, str(v).lower() if isinstance(v, bool) else str(v)) for k, v in overrides.items()]
    for seed in (0, 77):
        actions = _l2e.reference_actions(scenario, seed, 120)
        obs0, info = env.reset(seed=seed)
        ref_obs, ref_ach, ref_success = _l2e.reference_rollout(scenario, info["env_seed"], actions, None, pairs)
        got = [obs0["observation"]]
        success = []
        for a in actions:
            obs, _, _, _, info = env.step(a)
            got.append(obs["observation"])
            success.append(info["is_success"])
        np.testing.assert_array_equal(bits(np.array(got)), bits(ref_obs))
        np.testing.assert_array_equal(success, ref_success)
        # and not by accident: another seed gives another trajectory
        other, _, _ = _l2e.reference_rollout(scenario, env.env_seed + 1, actions, None, pairs)
        assert not np.array_equal(other, ref_obs)
