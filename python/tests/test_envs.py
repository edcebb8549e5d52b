"""The Gymnasium environments: the checker, episodes, plans, rewards, configs and the registry."""

import math
import warnings

import gymnasium as gym
import numpy as np
import pytest
from gymnasium.utils.env_checker import check_env

import l2e
from l2e import _l2e, envs, layout
from conftest import REPO, SCENARIOS

CLASSES = {"push-basic": envs.PushBasicEnv, "push-obstacle": envs.PushObstacleEnv, "maze": envs.MazeEnv}
IDS = {"push-basic": "l2e/PushBasic-v0", "push-obstacle": "l2e/PushObstacle-v0", "maze": "l2e/Maze-v0"}


@pytest.mark.parametrize("scenario", SCENARIOS)
def test_check_env_passes_without_warnings(scenario):
    env = CLASSES[scenario]()
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always")
        check_env(env, skip_render_check=True)
    # gymnasium's checker reports its findings as "WARN: ..." warnings
    messages = [str(w.message) for w in caught if "WARN" in str(w.message)]
    assert messages == [], messages


@pytest.mark.parametrize("scenario", SCENARIOS)
def test_registered_ids_make_the_environments(scenario):
    env = gym.make(IDS[scenario])
    obs, info = env.reset(seed=5)
    assert env.observation_space.contains(obs)
    assert env.unwrapped.scenario == scenario
    assert obs["observation"].shape == (layout.OBS_DIM[scenario],)
    assert obs["desired_goal"].shape == (layout.GOAL_DIM[scenario],)
    assert env.action_space.shape == (layout.ACTION_DIM[scenario],)
    obs2, *_ = env.step(env.action_space.sample())
    assert env.observation_space.contains(obs2)


def test_a_basic_pushing_episode_runs_to_its_truncation():
    env = envs.PushBasicEnv()
    obs, info = env.reset(seed=0)
    plan = info["plan"]
    assert plan.shape == (50, 6) and plan.dtype == np.float32
    # the plan starts at the episode's start: finger (0, 0, 0.14), the box where it rests
    start = env.session.achieved_state()
    np.testing.assert_allclose(plan[0], start, atol=1e-6)
    np.testing.assert_array_equal(obs["achieved_goal"], start[3:6])
    np.testing.assert_array_equal(obs["desired_goal"], plan[-1, 3:6])
    # the analytical encoding: box start x, y, box goal x, y; the policy sees it after the observation
    np.testing.assert_allclose(info["plan_encoding"], [*plan[0, 3:5], *plan[-1, 3:5]], atol=1e-6)
    np.testing.assert_array_equal(info["policy_obs"], np.concatenate([obs["observation"], info["plan_encoding"]]))
    assert info["policy_obs"].shape == (env.policy_input_dim,) == (14,)
    rng = np.random.default_rng(0)
    moved = False
    for t in range(1, 251):
        obs, reward, terminated, truncated, info = env.step(rng.uniform(-1, 1, 3).astype(np.float32))
        assert reward in (0.0, 1.0)
        assert not terminated
        assert truncated == (t == 250)
        assert 0.0 <= info["plan_reward"] <= 1.0
        moved |= not np.allclose(obs["observation"][:2], 0.0)
    assert moved, "the finger never left its start"


def _fvrs_relaxed(plan, achieved, c, w, o):
    """The published FV-RS relaxed bonus, written out independently of the Rust code."""
    d2 = ((plan.astype(np.float64) - achieved.astype(np.float64)) ** 2).sum(axis=1)
    k = int(np.argmin(d2))
    return c * math.exp(-d2[k] / (2 * w * w)) * (o + k / len(plan))


@pytest.mark.parametrize("scenario", ["push-basic", "maze"])
def test_plan_reward_is_the_fvrs_reward(scenario):
    env = CLASSES[scenario]()
    _, info = env.reset(seed=11)
    c, w, o = (0.5, 0.5, 0.0) if scenario == "push-basic" else (0.5, 0.05, 0.9)
    rng = np.random.default_rng(1)
    for _ in range(40):
        _, reward, _, _, info = env.step(rng.uniform(-1, 1, env.action_dim).astype(np.float32))
        want = 1.0 if reward == 1.0 else _fvrs_relaxed(env.plan, env.session.achieved_state(), c, w, o)
        assert info["plan_reward"] == pytest.approx(want, rel=1e-5, abs=1e-7)


def _follow_plan(env, seed):
    """Steers the maze point along its RRT* plan; returns the step rewards and infos."""
    obs, info = env.reset(seed=seed)
    waypoints = list(env.plan[1:])
    out = []
    for _ in range(env.episode_len):
        pos = obs["observation"]
        while len(waypoints) > 1 and np.linalg.norm(waypoints[0] - pos) < 0.02:
            waypoints.pop(0)
        a = np.clip((waypoints[0] - pos) / 0.1, -1, 1).astype(np.float32)
        obs, reward, terminated, truncated, info = env.step(a)
        out.append((obs, reward, terminated, truncated, info))
        if terminated or truncated:
            break
    return out


def test_following_the_maze_plan_reaches_the_goal_and_is_rewarded():
    env = envs.MazeEnv(terminate_on_success=True)
    reached = 0
    for seed in range(5):
        steps = _follow_plan(env, seed)
        obs, reward, terminated, truncated, info = steps[-1]
        if terminated:
            reached += 1
            assert reward == 1.0 and info["is_success"]
            assert env.compute_reward(obs["achieved_goal"], obs["desired_goal"], info) == 1.0
        assert all(r == 0.0 for _, r, *_ in steps[:-1]), "reward 1 only at the goal"
    assert reached >= 4, f"the plan led to the goal in {reached} of 5 mazes"


@pytest.mark.parametrize("scenario", SCENARIOS)
def test_compute_reward_agrees_with_step_rewards(scenario):
    env = CLASSES[scenario]()
    obs, _ = env.reset(seed=3)
    rng = np.random.default_rng(2)
    achieved, desired, rewards, infos = [], [], [], []
    for _ in range(60):
        obs, r, _, _, info = env.step(rng.uniform(-1, 1, env.action_dim).astype(np.float32))
        achieved.append(obs["achieved_goal"])
        desired.append(obs["desired_goal"])
        rewards.append(r)
        infos.append(info)
    achieved, desired = np.array(achieved), np.array(desired)
    got = env.compute_reward(achieved, desired, infos)
    assert got.shape == (60,)
    np.testing.assert_array_equal(got, np.array(rewards, dtype=np.float32))
    # HER relabelling: the goal the episode reached later; tolerance 0.1 (pushing) or 0.05 (maze), x and y only
    tol = 0.1 if scenario != "maze" else 0.05
    later = achieved[-1]
    relabelled = env.compute_reward(achieved, np.broadcast_to(later, achieved.shape), None)
    want = (np.linalg.norm(achieved[:, :2] - later[:2], axis=1) < tol).astype(np.float32)
    np.testing.assert_array_equal(relabelled, want)
    assert relabelled[-1] == 1.0
    near = achieved[0].copy()
    near[0] += tol * 0.9
    far = achieved[0].copy()
    far[1] += tol * 1.1
    assert env.compute_reward(achieved[0], near, None) == 1.0
    assert env.compute_reward(achieved[0], far, None) == 0.0
    with pytest.raises(ValueError):
        env.compute_reward(achieved[:, :1], desired[:, :1], None)


def test_same_seed_same_episode_and_seedless_resets_follow_the_generator():
    a, b = envs.PushObstacleEnv(), envs.PushObstacleEnv()
    oa, ia = a.reset(seed=42)
    ob, ib = b.reset(seed=42)
    np.testing.assert_array_equal(ia["plan"], ib["plan"])
    # the obstacle plan carries one intermediate keyframe: the encoding is 6 numbers
    assert ia["plan_encoding"].shape == (6,) and ia["plan"].shape == (100, 6)
    for k in range(30):
        act = np.array([0.5, -0.5, 0.1 * (k % 3)], dtype=np.float32)
        sa, sb = a.step(act), b.step(act)
        np.testing.assert_array_equal(sa[0]["observation"], sb[0]["observation"])
        assert sa[1:4] == sb[1:4]
    _, ia2 = a.reset()
    _, ib2 = b.reset()
    assert ia2["env_seed"] == ib2["env_seed"] != 42
    _, ic = b.reset(seed=43)
    assert not np.array_equal(ic["plan"], ia["plan"])


def test_config_files_and_overrides(tmp_path):
    her = REPO / "deploy" / "configs" / "push-basic-her.toml"
    env = envs.PushBasicEnv(config=her)
    obs, info = env.reset(seed=1)
    # a goal-conditioned (HER) agent sees the goal, not the plan
    np.testing.assert_array_equal(info["policy_obs"], np.concatenate([obs["observation"], obs["desired_goal"]]))
    maze = envs.make_env(REPO / "deploy" / "configs" / "maze.toml", {"plan.length": 12, "env.episode_len": 30})
    assert maze.scenario == "maze" and maze.episode_len == 30
    _, info = maze.reset(seed=2)
    assert info["plan"].shape == (12, 2) and info["policy_obs"].shape == (2 + 24,)
    with pytest.raises(ValueError, match="maze"):
        envs.PushBasicEnv(config=REPO / "deploy" / "configs" / "maze.toml")
    with pytest.raises(ValueError):
        envs.PushBasicEnv(overrides={"env.no_such_key": 1})
    noisy = envs.PushBasicEnv(overrides={"env.action_noise": 0.0, "env.random_finger_start": True})
    assert "random_finger_start = true" in noisy.config_toml
    _, info = noisy.reset(seed=9)
    # with a random finger start the analytical encoding begins with the finger's start
    assert info["plan_encoding"].shape == (6,)
    np.testing.assert_allclose(info["plan_encoding"][:2], info["plan"][0, :2], atol=1e-6)


def test_the_package_imports_and_reports_its_version():
    assert l2e.__version__ == _l2e.__version__ == "0.1.0"
    assert set(envs.ENV_IDS) <= set(gym.registry)


@pytest.mark.parametrize("scenario,width", [("push-basic", 14), ("push-obstacle", 16), ("maze", 42)])
def test_policy_input_widths_are_the_documented_ones(scenario, width):
    env = CLASSES[scenario]()
    _, info = env.reset(seed=0)
    assert env.policy_input_dim == width == info["policy_obs"].shape[0]
    assert f"{width}" in layout.__doc__
    assert env.plan.shape == (env.plan_length, layout.STATE_DIM[scenario])
