#!/usr/bin/env python3
"""Side by side with the published pipeline (issue 15): Stable-Baselines3's SAC with
its HerReplayBuffer (future, k = 1: figure 1b's HER arm) trained on `l2e.envs`
basic pushing (the same Rust physics the actors step), evaluated with this
system's protocol, next to this system's HER and L2E arms of figure 1b for the
same budget, in two figures (success rate and return under the plan).

    # in the venv of scripts/python-tests.sh (l2e, stable-baselines3, torch)
    python scripts/sb3-side-by-side.py --out OUT [--seeds 3] [--budget 200000] \
        [--eval-interval 25000] [--net-arch 64,64] [--ours docs/results/fig1b-cpu/runs]

SAC settings are the paper's (deploy/configs/push-basic.toml: learning rate 3e-4,
batch 256, gamma 0.9, tau 0.005, 5,000 learning starts, one gradient step per
environment step, automatic entropy with initial coefficient 1, gSDE with
log std init -3, Gaussian action noise 0.1, a 1e6 buffer) apart from the network
widths (`--net-arch`, [64, 64] at CPU scale as figure 1b's CPU runs). Evaluation
as this system's evaluator: every `--eval-interval` transitions, 30 fresh
episodes with the deterministic policy, ending at the goal; success rate and the
mean return under the plan (the FV-RS reward an L2E actor gets). Each seed writes
`OUT/sb3-her/seed-<s>/curve.csv` in this system's curve format and
`finished.json` when done (a finished seed is skipped: the script resumes per
seed). The figures are drawn by `l2e plot` (`--l2e`, default `l2e` on PATH or
target/release/l2e): the success rate in `OUT/figure.png`, the return under the
plan in `OUT/figure-return.png`.
"""

from __future__ import annotations

import argparse
import csv
import json
import os
import shutil
import subprocess
import sys
import time
from pathlib import Path

import numpy as np
import torch

REPO = Path(__file__).resolve().parent.parent
CURVE_HEADER = ["env_steps", "success_rate", "mean_return", "weight_version", "wall_time_s"]


def evaluate(model, episodes: int, seed: int):
    """Success rate and mean return under the plan of `episodes` fresh episodes, deterministic."""
    from l2e import envs

    env = envs.PushBasicEnv(terminate_on_success=True)
    successes, returns = 0, []
    for e in range(episodes):
        obs, _ = env.reset(seed=seed + e)
        ret, done, info = 0.0, False, {}
        while not done:
            action, _ = model.predict(obs, deterministic=True)
            obs, _, terminated, truncated, info = env.step(action)
            ret += info["plan_reward"]
            done = terminated or truncated
        successes += bool(info.get("is_success"))
        returns.append(ret)
    return successes / episodes, float(np.mean(returns))


def sb3_her_sac(env, seed: int, net_arch, learning_starts: int = 5000):
    """SB3's SAC + HerReplayBuffer (future, k = 1) on `env` with the paper's settings apart from `net_arch`."""
    from stable_baselines3 import SAC, HerReplayBuffer
    from stable_baselines3.common.noise import NormalActionNoise

    action_dim = env.action_space.shape[0]
    return SAC(
        "MultiInputPolicy",
        env,
        replay_buffer_class=HerReplayBuffer,
        replay_buffer_kwargs=dict(n_sampled_goal=1, goal_selection_strategy="future"),
        learning_rate=3e-4,
        buffer_size=1_000_000,
        learning_starts=learning_starts,
        batch_size=256,
        tau=0.005,
        gamma=0.9,
        train_freq=1,
        gradient_steps=1,
        ent_coef="auto_1.0",
        target_entropy="auto",
        use_sde=True,
        sde_sample_freq=-1,
        action_noise=NormalActionNoise(np.zeros(action_dim), 0.1 * np.ones(action_dim)),
        policy_kwargs=dict(net_arch=net_arch, log_std_init=-3.0),
        seed=seed,
        device="cpu",
        verbose=0,
    )


def train_seed(seed: int, args, out: Path) -> None:
    from stable_baselines3.common.callbacks import BaseCallback

    from l2e import envs

    run = out / "sb3-her" / f"seed-{seed}"
    if (run / "finished.json").exists():
        print(f"sb3-her seed {seed}: finished before, skipped", file=sys.stderr)
        return
    run.mkdir(parents=True, exist_ok=True)
    model = sb3_her_sac(envs.PushBasicEnv(), seed, args.net_arch)
    started = time.monotonic()
    curve = run / "curve.csv"
    with open(curve, "w", newline="") as f:
        csv.writer(f).writerow(CURVE_HEADER)

    class Evaluate(BaseCallback):
        def _on_step(self) -> bool:
            if self.num_timesteps % args.eval_interval == 0:
                rate, ret = evaluate(self.model, args.eval_episodes, 1_000_000 + seed * 10_000)
                wall = time.monotonic() - started
                with open(curve, "a", newline="") as f:
                    csv.writer(f).writerow([self.num_timesteps, f"{rate:.6f}", f"{ret:.6f}", self.model._n_updates, f"{wall:.3f}"])
                print(
                    f"sb3-her seed {seed}: {self.num_timesteps} transitions, success {rate:.3f}, "
                    f"return under the plan {ret:.2f}, {wall:.0f} s",
                    file=sys.stderr,
                )
            return True

    model.learn(total_timesteps=args.budget, callback=Evaluate())
    (run / "finished.json").write_text(
        json.dumps({"env_steps": args.budget, "updates": model._n_updates, "wall_s": time.monotonic() - started})
    )


def l2e_binary(flag: str | None) -> str:
    for candidate in [flag, shutil.which("l2e"), os.environ.get("CARGO_TARGET_DIR", "") + "/release/l2e", str(REPO / "target/release/l2e")]:
        if candidate and Path(candidate).is_file():
            return candidate
    sys.exit("sb3-side-by-side: no l2e binary (give --l2e PATH)")


def figure(args, out: Path) -> list[Path]:
    """The arms' success rate (`OUT/figure.png`) and return under the plan (`OUT/figure-return.png`)."""
    groups = [("SB3 SAC + HER future 1", sorted((out / "sb3-her").glob("seed-*")))]
    for arm, label in [("her", "this system, HER future 1"), ("l2e", "this system, L2E")]:
        runs = sorted((Path(args.ours) / arm).glob("seed-*/curve.csv"))
        groups.append((label, [r.parent for r in runs]))
    written = []
    for metric, name in [("success", "figure.png"), ("return", "figure-return.png")]:
        cmd = [l2e_binary(args.l2e), "plot", "--metric", metric, "--title", "basic pushing: SB3 next to this system", "--out", str(out / name)]
        for label, runs in groups:
            runs = [r for r in runs if (r / "curve.csv").exists()]
            if runs:
                cmd += ["--group", f"{label}=" + ",".join(str(r) for r in runs)]
        subprocess.run(cmd, check=True)
        written.append(out / name)
    return written


def main() -> None:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--out", required=True)
    p.add_argument("--seeds", type=int, default=3)
    p.add_argument("--first-seed", type=int, default=0)
    p.add_argument("--budget", type=int, default=200_000)
    p.add_argument("--eval-interval", type=int, default=25_000)
    p.add_argument("--eval-episodes", type=int, default=30)
    p.add_argument("--net-arch", type=lambda s: [int(x) for x in s.split(",")], default=[64, 64])
    p.add_argument("--ours", default=str(REPO / "docs/results/fig1b-cpu/runs"), help="an experiment directory of experiments/fig1b.toml")
    p.add_argument("--threads", type=int, default=2)
    p.add_argument("--l2e", default=None, help="the l2e binary (for the figure)")
    args = p.parse_args()
    if args.budget <= 0 or args.eval_interval <= 0 or args.eval_interval > args.budget:
        p.error("--eval-interval: needs 0 < eval_interval <= budget")
    torch.set_num_threads(args.threads)
    out = Path(args.out)
    out.mkdir(parents=True, exist_ok=True)
    for seed in range(args.first_seed, args.first_seed + args.seeds):
        train_seed(seed, args, out)
    for path in figure(args, out):
        print(path)


if __name__ == "__main__":
    main()
