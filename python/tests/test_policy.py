"""l2e.policy.load gives the actor's pure-Rust forward pass (1e-5 relative), for gSDE and diagonal exports."""

import numpy as np
import pytest
import torch

from safetensors.numpy import save_file

from l2e import _l2e, envs, policy


def export(path, input_dim, action_dim, net_arch, use_sde, seed=0):
    """A policy file in the learner's l2e-policy-v1 format with random weights."""
    rng = np.random.default_rng(seed)
    t = {}
    widths = [input_dim] + net_arch
    for i, (a, b) in enumerate(zip(widths[:-1], widths[1:])):
        t[f"latent.{i}.weight"] = rng.normal(0, 1 / np.sqrt(a), (b, a))
        t[f"latent.{i}.bias"] = rng.normal(0, 0.1, b)
    last = widths[-1]
    t["mu.weight"] = rng.normal(0, 1 / np.sqrt(last), (action_dim, last))
    t["mu.bias"] = rng.normal(0, 0.1, action_dim)
    if use_sde:
        t["log_std"] = rng.normal(-1, 0.3, (last, action_dim))
    else:
        t["log_std.weight"] = rng.normal(0, 0.1, (action_dim, last))
        t["log_std.bias"] = rng.normal(-1, 0.1, action_dim)
    meta = {
        "format": "l2e-policy-v1",
        "version": "1234",
        "input_dim": str(input_dim),
        "action_dim": str(action_dim),
        "net_arch": ",".join(map(str, net_arch)),
        "use_sde": "true" if use_sde else "false",
        "clip_mean": "2",
        "activation": "relu",
    }
    write(path, t, meta)
    return path


def write(path, tensors, meta):
    """A policy file as the learner writes it: float32 tensors, string metadata."""
    save_file({k: np.ascontiguousarray(v, dtype=np.float32) for k, v in tensors.items()}, str(path), metadata=meta)


def close(a, b):
    np.testing.assert_allclose(a, b, rtol=1e-5, atol=1e-6)


@pytest.mark.parametrize("use_sde", [True, False])
def test_torch_module_equals_the_rust_policy(tmp_path, use_sde):
    path = export(tmp_path / "policy.safetensors", 14, 3, [64, 32, 16], use_sde)
    module = policy.load(path)
    rust = _l2e.RustPolicy(str(path))
    assert isinstance(module, torch.nn.Module)
    assert (module.input_dim, module.action_dim, module.net_arch, module.version) == (14, 3, [64, 32, 16], 1234)
    assert rust.use_sde == module.use_sde == use_sde
    rng = np.random.default_rng(1)
    obs = rng.normal(0, 1.5, (256, 14)).astype(np.float32)
    with torch.no_grad():
        det = module(torch.from_numpy(obs)).numpy()
    close(det, rust.deterministic(obs))
    assert det.std() > 0.05, "outputs vary with the input"
    if use_sde:
        eps = rng.normal(0, 1, (16, 3)).astype(np.float32)
        with torch.no_grad():
            got = module.explore(torch.from_numpy(obs), torch.from_numpy(eps)).numpy()
        close(got, rust.explore(obs, eps))
    else:
        eps = rng.normal(0, 1, (256, 3)).astype(np.float32)
        with torch.no_grad():
            got = module.explore(torch.from_numpy(obs), torch.from_numpy(eps)).numpy()
        close(got, rust.explore_diag(obs, eps))
    assert not np.allclose(got, det), "exploration changes the action"


def test_the_policy_acts_on_the_environments_policy_obs(tmp_path):
    env = envs.PushObstacleEnv()
    path = export(tmp_path / "p.safetensors", env.policy_input_dim, env.action_dim, [32, 32], True, seed=4)
    module, rust = policy.load(path), _l2e.RustPolicy(str(path))
    obs, info = env.reset(seed=0)
    for _ in range(20):
        x = info["policy_obs"][None, :]
        a = module.act(x)
        close(a, rust.deterministic(x))
        obs, _, _, _, info = env.step(a[0])


def test_bad_exports_are_refused(tmp_path):
    path = export(tmp_path / "p.safetensors", 4, 2, [8], False)
    tensors, meta = policy.read(path)
    bad = dict(meta, format="something-else")
    write(tmp_path / "bad.safetensors", tensors, bad)
    with pytest.raises(ValueError, match="format"):
        policy.load(tmp_path / "bad.safetensors")
    with pytest.raises(ValueError):
        _l2e.RustPolicy(str(tmp_path / "bad.safetensors"))
    short = dict(tensors)
    del short["mu.bias"]
    write(tmp_path / "short.safetensors", short, meta)
    with pytest.raises(ValueError, match="mu.bias"):
        policy.load(tmp_path / "short.safetensors")
    with pytest.raises(ValueError, match="columns"):
        _l2e.RustPolicy(str(path)).deterministic(np.zeros((2, 5), dtype=np.float32))
