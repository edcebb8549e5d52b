#!/usr/bin/env python3
"""Fingerprints of this machine's numerics, to tell whether two machines would give the
same seeded run (issue 15: the SB3 side by side repeated exactly on one Intel Xeon model
across sessions, and not on an AMD EPYC).

    # in the venv of scripts/python-tests.sh (l2e, stable-baselines3, torch)
    python scripts/numerics-fingerprint.py [--steps 300] [--updates 200]

Prints one line per layer, each a 12-hex-digit SHA-256 of the raw float bytes:
- `env:<scenario>`: `l2e.envs` (the Rust physics) stepped with seeded random actions;
- `torch:mlp-adam`: a [64, 64] MLP trained with Adam on fixed data, one thread (the BLAS
  and ATen kernels the CPU selects);
- `sb3:sac-her`: Stable-Baselines3's SAC + HerReplayBuffer (future 1) on basic pushing,
  the side by side's settings, for a short run (both layers together).
Equal `env:` lines and different `torch:` lines on two machines put a difference between
their seeded runs on the kernels, not on the physics.
"""

from __future__ import annotations

import argparse
import hashlib
import importlib.util
import platform
from pathlib import Path

import numpy as np
import torch


def digest(*arrays) -> str:
    h = hashlib.sha256()
    for a in arrays:
        h.update(np.ascontiguousarray(a, dtype=np.float32).tobytes())
    return h.hexdigest()[:12]


def cpu_model() -> str:
    try:
        with open("/proc/cpuinfo") as f:
            for line in f:
                if line.startswith("model name"):
                    return line.split(":", 1)[1].strip()
    except OSError:
        pass
    return platform.processor() or "unknown"


def env_fingerprint(cls, steps: int, seed: int = 7) -> str:
    """Observations and rewards of `steps` seeded random actions (reset when an episode ends)."""
    env = cls()
    rng = np.random.default_rng(seed)
    obs, _ = env.reset(seed=seed)
    low, high = env.action_space.low, env.action_space.high
    seen = [obs["observation"]]
    for _ in range(steps):
        obs, reward, terminated, truncated, info = env.step(rng.uniform(low, high).astype(np.float32))
        seen += [obs["observation"], np.array([reward, info["plan_reward"]])]
        if terminated or truncated:
            obs, _ = env.reset(seed=int(rng.integers(1 << 31)))
            seen.append(obs["observation"])
    return digest(*seen)


def torch_fingerprint(updates: int) -> str:
    """A [64, 64] MLP after `updates` Adam steps on one fixed batch of 256."""
    torch.manual_seed(0)
    net = torch.nn.Sequential(
        torch.nn.Linear(20, 64), torch.nn.ReLU(), torch.nn.Linear(64, 64), torch.nn.ReLU(), torch.nn.Linear(64, 4)
    )
    opt = torch.optim.Adam(net.parameters(), lr=3e-4)
    x, y = torch.randn(256, 20), torch.randn(256, 4)
    for _ in range(updates):
        opt.zero_grad()
        loss = torch.nn.functional.mse_loss(torch.tanh(net(x)), y)
        loss.backward()
        opt.step()
    return digest(*[p.detach().numpy() for p in net.parameters()])


def sb3_fingerprint(updates: int) -> str:
    """SB3 SAC + HER (the side by side's model, scripts/sb3-side-by-side.py) after 1,000 random steps and `updates` updates."""
    from l2e import envs

    spec = importlib.util.spec_from_file_location("sb3_side_by_side", Path(__file__).with_name("sb3-side-by-side.py"))
    side_by_side = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(side_by_side)
    model = side_by_side.sb3_her_sac(envs.PushBasicEnv(), seed=0, net_arch=[64, 64], learning_starts=1000)
    model.learn(total_timesteps=1000 + updates)
    return digest(*[p.detach().numpy() for p in model.policy.parameters()])


def main() -> None:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--steps", type=int, default=300, help="environment steps per scenario")
    p.add_argument("--updates", type=int, default=200, help="gradient steps of the torch and SB3 layers")
    args = p.parse_args()
    if args.steps <= 0 or args.updates <= 0:
        p.error("--steps and --updates: need positive values")
    torch.set_num_threads(1)
    from l2e import envs

    print(f"cpu: {cpu_model()}; torch {torch.__version__}, capability {torch.backends.cpu.get_cpu_capability()}")
    for name, cls in [("push-basic", envs.PushBasicEnv), ("push-obstacle", envs.PushObstacleEnv), ("maze", envs.MazeEnv)]:
        print(f"env:{name} {env_fingerprint(cls, args.steps)}")
    print(f"torch:mlp-adam {torch_fingerprint(args.updates)}")
    print(f"sb3:sac-her {sb3_fingerprint(args.updates)}")


if __name__ == "__main__":
    main()
