"""Stable-Baselines3 SAC gradient steps per second on the pushing shape (14-D input:
10-D state and 4-D plan encoding; 3-D action), batch 256, gSDE, the paper's SAC
settings, for l2e-bench-learner --sb3-python. Usage:
python sb3_sac_updates.py STEPS ARCH THREADS [DEVICE]   (ARCH comma-separated, e.g. 64,64; DEVICE cpu or cuda, default cpu)
Prints one line: {"updates_per_s": X}"""
import json
import sys
import time

import numpy as np
import torch
import gymnasium as gym
from stable_baselines3 import SAC


class Shape(gym.Env):
    """Random observations of the pushing task's widths."""

    observation_space = gym.spaces.Box(-2, 2, (14,), np.float32)
    action_space = gym.spaces.Box(-0.1, 0.1, (3,), np.float32)

    def reset(self, seed=None, options=None):
        return self.observation_space.sample(), {}

    def step(self, action):
        return self.observation_space.sample(), 0.0, False, False, {}


def main():
    steps = int(sys.argv[1])
    arch = [int(x) for x in sys.argv[2].split(",")]
    torch.set_num_threads(int(sys.argv[3]))
    device = sys.argv[4] if len(sys.argv) > 4 else "cpu"
    model = SAC("MlpPolicy", Shape(), batch_size=256, gamma=0.9, learning_rate=3e-4,
                buffer_size=5000, learning_starts=1000, use_sde=True, device=device,
                policy_kwargs=dict(net_arch=dict(pi=arch, qf=arch), log_std_init=-3), verbose=0)
    model.learn(1010)  # fills the buffer and takes a few warm-up steps
    start = time.perf_counter()
    model.train(gradient_steps=steps, batch_size=256)
    if device != "cpu":
        torch.cuda.synchronize()
    print(json.dumps({"updates_per_s": steps / (time.perf_counter() - start)}))


if __name__ == "__main__":
    main()
