"""l2e.evaluation runs the evaluator's episodes: the same seeds, starts, plans and successes as `l2e eval --policy` (the run's evaluator's protocol) on the same policy file."""

import json
import os
import pathlib
import shutil
import subprocess

import numpy as np
import pytest

from safetensors.numpy import save_file

from l2e import _l2e, evaluation, policy

REPO = pathlib.Path(__file__).resolve().parents[2]

#: A maze run with obstacles and 50-step episodes (the smoke run's length), its plans given whole.
MAZE = """
[run]
scenario = "maze"
name = "eval-test"
seed = 3
eval_episodes = 12

[env]
episode_len = 50
maze_obstacles = 3
"""


def l2e_binary():
    """The `l2e` binary with `eval --policy` ($L2E_BIN, the cargo target's release build, or PATH), or None."""
    candidates = [os.environ.get("L2E_BIN")]
    for target in (os.environ.get("CARGO_TARGET_DIR"), "/var/cache/l2e/target", str(REPO / "target")):
        if target:
            candidates.append(os.path.join(target, "release", "l2e"))
    candidates.append(shutil.which("l2e"))
    for c in candidates:
        if c and os.path.isfile(c) and os.access(c, os.X_OK):
            help_text = subprocess.run([c, "eval", "--help"], capture_output=True, text=True).stdout
            if "--policy" in help_text:
                return c
    return None


def goal_seeker(path, plan_len, gain=5.0, version=12):
    """The policy `l2e_actor::policy::maze_goal_seeker` writes: tanh(gain * (goal - position)) per axis."""
    input_dim = 2 + 2 * plan_len
    goal = 2 + 2 * (plan_len - 1)
    w = np.zeros((4, input_dim), dtype=np.float32)
    for axis in range(2):
        for row, sign in ((2 * axis, 1.0), (2 * axis + 1, -1.0)):
            w[row, goal + axis] = sign * gain
            w[row, axis] = -sign * gain
    tensors = {
        "latent.0.weight": w,
        "latent.0.bias": np.zeros(4, np.float32),
        "mu.weight": np.array([[1, -1, 0, 0], [0, 0, 1, -1]], np.float32),
        "mu.bias": np.zeros(2, np.float32),
        "log_std": np.full((4, 2), -3.0, np.float32),
    }
    meta = {
        "format": "l2e-policy-v1",
        "version": str(version),
        "input_dim": str(input_dim),
        "action_dim": "2",
        "net_arch": "4",
        "use_sde": "true",
        "clip_mean": "2",
        "activation": "relu",
    }
    save_file(tensors, str(path), metadata=meta)
    return path


def test_episode_seeds_are_the_rust_protocols():
    # splitmix64's published first output for state 0 (the Rust tests hold it too)
    assert evaluation.splitmix64(0) == 0xE220A8397B1DCDAF
    seeds = [evaluation.episode_seed(7, i) for i in range(64)]
    assert len(set(seeds)) == 64 and all(0 <= s < 2**64 for s in seeds)
    assert evaluation.episode_seed(7, 3) != evaluation.episode_seed(8, 3)


def test_an_evaluation_needs_an_environment_that_ends_at_the_goal():
    env = evaluation.envs.MazeEnv()
    with pytest.raises(ValueError, match="terminate_on_success"):
        evaluation.evaluate(lambda x: np.zeros(2, np.float32), env, seed=0, episodes=1)


def test_python_episodes_are_l2e_evals_episode_for_episode(tmp_path):
    binary = l2e_binary()
    if binary is None:
        pytest.skip("no l2e binary with `eval --policy` (cargo build --release -p l2e, or set L2E_BIN)")
    config = tmp_path / "config.toml"
    config.write_text(MAZE)
    env = evaluation.make_env(config)
    path = goal_seeker(tmp_path / "policy.safetensors", env.plan_length)
    seed = 0xDEC0DE0012345678
    out = subprocess.run(
        [binary, "eval", "--policy", str(path), "--config", str(config), "--seed", str(seed), "--episodes", "12"],
        capture_output=True,
        text=True,
        check=True,
    )
    want = json.loads(out.stdout)["test_episodes"]
    successes = sum(e["success"] for e in want)
    assert 0 < successes < 12, f"the goal seeker reaches some goals and stalls at others: {successes}"

    # the actor's own forward pass: the same episodes bit for bit
    rust = _l2e.RustPolicy(str(path))
    got = evaluation.evaluate(lambda x: rust.deterministic(np.asarray(x, np.float32)[None])[0], env, seed, 12)
    for g, w in zip(got, want):
        assert (g["seed"], g["env_seed"], g["steps"], g["success"]) == (
            w["seed"],
            w["env_seed"],
            w["steps"],
            w["success"],
        ), (g, w)
        assert g["episode_return"] == pytest.approx(w["episode_return"], rel=1e-9, abs=1e-9)
        assert g["final_distance"] == pytest.approx(w["final_distance"], abs=1e-5)

    # l2e.policy.load (PyTorch, equal to the actor's to 1e-5): the same successes
    module = policy.load(path)
    torch_episodes = evaluation.evaluate(module.act, env, seed, 12)
    assert [e["success"] for e in torch_episodes] == [e["success"] for e in want]
    assert evaluation.success_rate(torch_episodes) == successes / 12
