"""Chapter 4: the training loop, read top to bottom: act, step, store, update, evaluate, log."""
from __future__ import annotations

import csv
import json
import math
import time
from dataclasses import asdict
from pathlib import Path

import gymnasium as gym
import numpy as np
import torch
from tqdm.auto import tqdm

from softac.buffer import ReplayBuffer
from softac.sac import SAC, SACConfig

TRAIN_STATS = ("critic_loss", "policy_loss", "temperature_loss", "alpha", "entropy", "q_mean")


class NonFiniteError(ValueError):
    """The environment returned nan or inf."""


def check_finite(step: int, **values):
    for name, value in values.items():
        if not np.all(np.isfinite(value)):
            raise NonFiniteError(f"environment step {step}: {name} contains nan or inf ({value})")


def evaluate(agent: SAC, env, episodes: int = 10, seed: int | None = None) -> np.ndarray:
    """Returns of ``episodes`` episodes with the deterministic action center + scale * tanh(mean)."""
    returns = []
    for episode in range(episodes):
        obs, _ = env.reset(seed=None if seed is None else seed + episode)
        done, total = False, 0.0
        while not done:
            obs, reward, terminated, truncated, _ = env.step(agent.act(obs, deterministic=True))
            total += float(reward)
            done = terminated or truncated
        returns.append(total)
    return np.array(returns)


def _write_row(path: Path, row: dict):
    new = not path.exists()
    with path.open("a", newline="") as f:
        writer = csv.DictWriter(f, fieldnames=list(row))
        if new:
            writer.writeheader()
        writer.writerow(row)


def train(env_id: str = "Pendulum-v1", steps: int = 20_000, seed: int = 0, out: str | Path | None = "runs/sac",
          config: SACConfig = SACConfig(), eval_every: int = 2_000, eval_episodes: int = 10,
          log_every: int = 1_000, device: str = "cpu", progress: bool = True, env_kwargs: dict | None = None):
    """Train SAC on a Gymnasium environment and write logs to ``out`` (None: write nothing).

    Files: eval.csv (step, return_mean, ...), train.csv (losses, alpha, entropy), learning_curve.png,
    checkpoint.pt, config.json. Returns a dict with the agent and the evaluation history.
    """
    if steps < 1 or eval_every < 1 or eval_episodes < 1 or log_every < 1:
        raise ValueError("steps, eval_every, eval_episodes and log_every must all be >= 1")
    env = gym.make(env_id, **(env_kwargs or {}))
    eval_env = gym.make(env_id, **(env_kwargs or {}))
    agent = SAC.for_env(env, config, seed=seed, device=device)  # checks the spaces before any work
    buffer = ReplayBuffer(agent.obs_dim, agent.act_dim, min(config.buffer_size, steps), device=device)
    out = Path(out) if out is not None else None
    if out is not None:
        out.mkdir(parents=True, exist_ok=True)
        for name in ("eval.csv", "train.csv"):
            (out / name).unlink(missing_ok=True)
        (out / "config.json").write_text(json.dumps(
            {"env_id": env_id, "steps": steps, "seed": seed, "sac": asdict(config)}, indent=2))

    env.action_space.seed(seed)
    obs, _ = env.reset(seed=seed)
    check_finite(0, observation=obs)
    episode_return, episode_returns, history = 0.0, [], []
    start, learning_start_time, stats = time.perf_counter(), None, None
    bar = tqdm(range(1, steps + 1), desc=f"SAC {env_id}", disable=not progress, unit="step", mininterval=1.0)
    for step in bar:
        # 1. act: uniform random actions first, then the stochastic policy
        if step <= config.random_steps:
            action = env.action_space.sample()
        else:
            action = agent.act(obs)
        # 2. step the environment and check what comes back
        next_obs, reward, terminated, truncated, _ = env.step(action)
        try:
            check_finite(step, observation=next_obs, reward=reward)
        except NonFiniteError as err:
            if out is not None:  # keep the training progress before stopping
                agent.save(out / "checkpoint_before_error.pt")
                raise NonFiniteError(f"{err}; the agent so far is saved in {out / 'checkpoint_before_error.pt'}") from None
            raise
        # 3. store: next_obs is the true final observation even when the episode was truncated
        buffer.add(obs, action, reward, next_obs, terminated, truncated)
        episode_return += float(reward)
        obs = next_obs
        if terminated or truncated:
            episode_returns.append(episode_return)
            episode_return = 0.0
            obs, _ = env.reset()
            check_finite(step, observation=obs)
        # 4. learn: one gradient step per environment step once the random phase is over
        if step > config.random_steps and len(buffer) >= config.batch_size:
            if learning_start_time is None:
                learning_start_time, learning_start_step = time.perf_counter(), step
            for _ in range(config.updates_per_step):
                stats = agent.update(buffer.sample(config.batch_size))
        if stats is not None and step % log_every == 0 and out is not None:
            row = {"step": step, **{k: float(stats[k]) for k in TRAIN_STATS},
                   "train_episode_return": episode_returns[-1] if episode_returns else math.nan}
            _write_row(out / "train.csv", row)
        # 5. evaluate with the deterministic action
        if step % eval_every == 0 or step == steps:
            returns = evaluate(agent, eval_env, eval_episodes, seed=seed + 10_000 + step)
            elapsed = time.perf_counter() - start
            row = {"step": step, "return_mean": returns.mean(), "return_std": returns.std(),
                   "return_min": returns.min(), "return_max": returns.max(), "wall_time_s": round(elapsed, 2),
                   "alpha": agent.alpha}
            history.append(row)
            bar.set_postfix(eval_return=f"{returns.mean():.1f}", alpha=f"{agent.alpha:.3f}")
            if out is not None:
                _write_row(out / "eval.csv", row)
    bar.close()
    wall = time.perf_counter() - start
    learning_sps = None
    if learning_start_time is not None and steps > learning_start_step:
        learning_sps = (steps - learning_start_step) / (time.perf_counter() - learning_start_time)
    result = {"agent": agent, "eval": history, "episode_returns": episode_returns, "wall_time_s": wall,
              "steps_per_s": steps / wall, "learning_steps_per_s": learning_sps}
    if out is not None:
        agent.save(out / "checkpoint.pt")
        _plot_run(out, env_id)
    return result


def _plot_run(out: Path, env_id: str):
    from matplotlib.figure import Figure  # no pyplot: leaves the caller's backend (e.g. a notebook's) alone

    from softac.plotting import read_csv

    ev, tr = read_csv(out / "eval.csv"), read_csv(out / "train.csv")
    fig = Figure(figsize=(13, 3.5))
    ax = fig.subplots(1, 3)
    if ev:
        ax[0].plot(ev["step"], ev["return_mean"], marker="o")
        ax[0].fill_between(ev["step"], ev["return_min"], ev["return_max"], alpha=0.2)
    ax[0].set(xlabel="environment step", ylabel="return (deterministic eval)", title=f"SAC on {env_id}")
    if tr:
        ax[1].plot(tr["step"], tr["alpha"])
        ax[2].plot(tr["step"], tr["entropy"])
    ax[1].set(xlabel="environment step", ylabel=r"$\alpha$", yscale="log", title="temperature")
    ax[2].set(xlabel="environment step", ylabel=r"$-\log\pi$ (batch mean)", title="policy entropy")
    fig.tight_layout()
    fig.savefig(out / "learning_curve.png", dpi=110)
