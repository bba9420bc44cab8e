"""Chapter 4: the training loop, read top to bottom: act, step, store, update, evaluate, log.

The same loop trains every off-policy agent of ``softac.baselines.AGENTS`` (SAC, DDPG, TD3, SAC v1): the config's
type picks the agent, e.g. ``Trainer("Pendulum-v1", config=TD3Config())``."""
from __future__ import annotations

import csv
import json
import math
import os
import sys
import time
from contextlib import contextmanager
from dataclasses import asdict, replace
from pathlib import Path

import numpy as np
import torch
from tqdm.auto import tqdm

from softac.baselines import agent_class, algorithm_name
from softac.buffer import ReplayBuffer
from softac.envs import make_env
from softac.envs.checks import BadEnvironmentOutput, NonFiniteError, check_finite, check_shape  # noqa: F401
from softac.checkpoint import atomic_save, capture_env, load_verified, restore_env
from softac.sac import SAC, SACConfig

TRAIN_STATS = ("critic_loss", "policy_loss", "temperature_loss", "alpha", "entropy", "q_mean")
EVAL_COLUMNS = ("step", "return_mean", "return_std", "return_min", "return_max", "wall_time_s", "alpha")  # eval.csv's


def evaluate(agent: SAC, env, episodes: int = 10, seed: int | None = None, successes: list | None = None) -> np.ndarray:
    """Returns of ``episodes`` episodes with the deterministic action center + scale * tanh(mean).
    ``successes``: a list that gets each episode's final ``info["success"]``, for an env that reports one."""
    returns = []
    for episode in range(episodes):
        obs, _ = env.reset(seed=None if seed is None else seed + episode)
        done, total, info = False, 0.0, {}
        while not done:
            obs, reward, terminated, truncated, info = env.step(agent.act(obs, deterministic=True))
            total += float(reward)
            done = terminated or truncated
        returns.append(total)
        if successes is not None and "success" in info:
            successes.append(bool(info["success"]))
    return np.array(returns)


def _write_row(path: Path, row: dict):
    new = not path.exists()
    with path.open("a", newline="") as f:
        writer = csv.DictWriter(f, fieldnames=list(row))
        if new:
            writer.writeheader()
        writer.writerow(row)


class Trainer:
    """SAC's interaction loop as an object, so that it can be advanced in chunks (benchmarks interleave it
    with other learners; the robot chapter runs it beside a sampler). ``train`` below is the usual entry.
    The config's type chooses the agent (``softac.baselines.agent_class``): SACConfig trains SAC, TD3Config TD3."""

    def __init__(self, env_id: str, seed: int = 0, config=SACConfig(), device: str = "cpu",
                 env_kwargs: dict | None = None, capacity: int | None = None, info_keys=()):
        """``info_keys``: values of the environment's info that the buffer keeps per transition, so that the
        stored rewards can be recomputed for a changed reward (``softac.robot.relabel``); none by default."""
        self.env_id, self.seed, self.config = env_id, seed, config
        self.env = make_env(env_id, **(env_kwargs or {}))
        # checks the spaces before any work
        self.agent = agent_class(config).for_env(self.env, config, seed=seed, device=device)
        capacity = config.buffer_size if capacity is None else min(config.buffer_size, capacity)
        self.buffer = ReplayBuffer(self.agent.obs_dim, self.agent.act_dim, capacity, device=device, info_keys=info_keys)
        self.env.action_space.seed(seed)
        self.obs, _ = self.env.reset(seed=seed)
        check_finite(0, observation=self.obs)
        self.step_count, self.episode_return, self.episode_returns, self.stats = 0, 0.0, [], None
        # every finished training episode: end step, return, length, terminated, and the env's info["success"] if any
        self.episode_length, self.episodes = 0, []
        self.exact_resume = True  # False once resumed from a checkpoint without the environment's state
        self.env_broken = False  # True once the environment returned nan or a wrong shape (state_dict leaves it out)
        if isinstance(config, SACConfig):  # the fused gradient step exists for SAC only
            self._use_update("fused" if config.fused_update and self.agent.device.type == "cpu" else "reference")
        else:
            self.update_name, self.update = "reference", self.agent.update
        # an agent with stateful exploration noise (DDPG's OU process) restarts it when an episode ends
        self._end_episode = getattr(self.agent, "end_episode", None)

    def _use_update(self, name: str):
        """The gradient step: "fused" (softac.fused, hand-derived gradients) or "reference" (SAC.update)."""
        from softac.fused import FusedUpdate

        self.update_name = name
        self.update = FusedUpdate(self.agent, self.config.batch_size) if name == "fused" else self.agent.update

    def step(self):
        """One environment step, then (after the random phase) ``updates_per_step`` gradient steps."""
        config, self.step_count = self.config, self.step_count + 1
        step = self.step_count
        # 1. act: uniform random actions first, then the stochastic policy
        action = self.env.action_space.sample() if step <= config.random_steps else self.agent.act(self.obs)
        # 2. step the environment and check what comes back
        next_obs, reward, terminated, truncated, info = self.env.step(action)
        with self._kept_out_if_bad(undo_step=True):
            check_shape(step, next_obs, self.agent.obs_dim)
            check_finite(step, observation=next_obs, reward=reward)
        # 3. store: next_obs is the true final observation even when the episode was truncated
        self.buffer.add(self.obs, action, reward, next_obs, terminated, truncated, info)
        self.episode_return += float(reward)
        self.episode_length += 1
        self.obs = next_obs
        if terminated or truncated:
            self.episode_returns.append(self.episode_return)
            self.episodes.append({"step": step, "return": self.episode_return, "length": self.episode_length,
                                  "terminated": bool(terminated),
                                  **({"success": bool(info["success"])} if "success" in info else {})})
            self.episode_return, self.episode_length = 0.0, 0
            self.obs, _ = self.env.reset()
            with self._kept_out_if_bad(undo_step=False):  # the step itself is stored: it counts
                check_finite(step, observation=self.obs)
            if self._end_episode is not None:
                self._end_episode()
        # 4. learn: one gradient step per environment step once the random phase is over
        if step > config.random_steps and len(self.buffer) >= config.batch_size:
            for _ in range(config.updates_per_step):
                self.stats = self.update(self.buffer.sample(config.batch_size))  # agent.update (or SAC's fused twin)

    @contextmanager
    def _kept_out_if_bad(self, undo_step: bool):
        """Around the checks of what the environment returned. On bad output nothing of it is stored, the step
        count goes back to the last step stored (``undo_step``), and the environment is marked broken, so that
        ``state_dict()`` is the last good step's state without the environment's (resuming that would meet the same
        output again): a run resumes from there in a fresh episode."""
        try:
            yield
        except BadEnvironmentOutput:
            self.env_broken = True
            if undo_step:
                self.step_count -= 1
            raise

    @property
    def learning(self) -> bool:
        return self.stats is not None

    def state_dict(self) -> dict:
        """Everything this run's future depends on: agent, replay buffer, counters, the current episode, every
        random generator, and the environment's own state where it can be captured (``softac.checkpoint``) and
        it has not returned nan (``env_broken``)."""
        env_state = None if self.env_broken else capture_env(self.env)
        return {"agent": self.agent.state_dict(), "buffer": self.buffer.state_dict(),
                "step_count": self.step_count, "episode_return": self.episode_return,
                "episode_returns": torch.tensor(self.episode_returns, dtype=torch.float64),
                "episodes": json.dumps(self.episodes), "episode_length": self.episode_length,
                "obs": torch.from_numpy(np.array(self.obs)), "learning": self.learning,
                "torch_rng": torch.get_rng_state(), "action_space_rng": json.dumps(
                    self.env.action_space.np_random.bit_generator.state),
                "env_exact": env_state is not None, **({"env": env_state} if env_state is not None else {}),
                "update": self.update_name}

    def load_state_dict(self, state: dict):
        """Continue from ``state_dict()``: exactly if the environment's state was captured; otherwise from a
        fresh episode (``self.exact_resume`` is then False, and a run's metadata says so)."""
        self.agent.load_state_dict(state["agent"])
        started_with = state.get("update", "reference")  # checkpoints from before the fused update had only that
        if started_with != self.update_name:  # the two agree only up to rounding: an exact resume keeps the run's own
            print(f"softac: this run was started with the {started_with} update and continues with it "
                  f"(the config asks for {self.update_name})", file=sys.stderr)
            self.config = replace(self.config, fused_update=started_with == "fused")
            self._use_update(started_with)
        self.buffer.load_state_dict(state["buffer"])
        self.step_count = int(state["step_count"])
        self.episode_returns = state["episode_returns"].tolist()
        # checkpoints from before the episode log: the returns only
        self.episodes = json.loads(state["episodes"]) if "episodes" in state else [
            {"return": value} for value in self.episode_returns]
        torch.set_rng_state(state["torch_rng"])
        self.stats = {} if state.get("learning", self.step_count > self.config.random_steps) else None
        self.exact_resume = bool(state.get("env_exact", False))
        if self.exact_resume:
            self.env.action_space.np_random.bit_generator.state = json.loads(state["action_space_rng"])
            restore_env(self.env, state["env"])
            self.obs, self.episode_return = state["obs"].numpy().copy(), float(state["episode_return"])
            self.episode_length = int(state.get("episode_length", 0))
        else:  # approximate: a fresh, differently seeded episode
            self.env.action_space.seed(self.seed + self.step_count)
            self.obs, _ = self.env.reset(seed=self.seed + self.step_count)
            self.episode_return, self.episode_length = 0.0, 0
            if self._end_episode is not None:
                self._end_episode()
        self.env_broken = False  # its environment is in the loaded state or a fresh episode

    def save(self, path):
        atomic_save(self.state_dict(), path)

    def load(self, path):
        self.load_state_dict(load_verified(path))


def train(env_id: str = "Pendulum-v1", steps: int = 20_000, seed: int = 0, out: str | Path | None = "runs/sac",
          config=SACConfig(), eval_every: int = 2_000, eval_episodes: int = 10,
          log_every: int = 1_000, device: str = "cpu", progress: bool = True, env_kwargs: dict | None = None,
          threads: int | None = None, diagnostics=None):
    """Train SAC (or the agent of another config in ``softac.baselines.AGENTS``) on a Gymnasium environment and
    write logs to ``out`` (None: write nothing).

    ``diagnostics``: called once with the Trainer before the first step, it returns a function (step, eval_env) ->
    dict of extra columns for every evaluation row (chapter 9's ``softac.lab.dashboard.Dashboard`` is one); its
    time counts as evaluation, not training.

    ``threads``: torch's CPU thread count; None measures it while training (``softac.threads.ThreadTuner``: two
    threads on a busy two-core machine can make an update many times slower than one), unless OMP_NUM_THREADS
    fixes it (then torch's count stays as it is).

    Files: eval.csv (step, return_mean, ...), train.csv (losses, alpha, entropy), learning_curve.png,
    checkpoint.pt, config.json. Returns a dict with the agent and the evaluation history.
    """
    if steps < 1 or eval_every < 1 or eval_episodes < 1 or log_every < 1:
        raise ValueError("steps, eval_every, eval_episodes and log_every must all be >= 1")
    make_trainer = getattr(config, "make_trainer", None)  # a learner with a loop of its own (PPO: rollouts)
    if make_trainer is not None:
        trainer = make_trainer(env_id, seed, device=device, env_kwargs=env_kwargs)
        algo, stat_names = config.algorithm, None  # None: whatever its update reports
    else:
        trainer = Trainer(env_id, seed, config, device, env_kwargs, capacity=steps)
        algo = algorithm_name(config)
        stat_names = getattr(trainer.agent, "TRAIN_STATS", TRAIN_STATS)  # SAC's, or the baseline's own
    agent = trainer.agent
    eval_env = make_env(env_id, **(env_kwargs or {}))
    out = Path(out) if out is not None else None
    if out is not None:
        out.mkdir(parents=True, exist_ok=True)
        for name in ("eval.csv", "train.csv"):
            (out / name).unlink(missing_ok=True)
        (out / "config.json").write_text(json.dumps(
            {"env_id": env_id, "steps": steps, "seed": seed, algo: asdict(config)}, indent=2))

    tuner = _thread_tuner(threads, device, trainer)
    extra_columns = diagnostics(trainer) if diagnostics is not None else None
    history, start, learning_start, eval_seconds = [], time.perf_counter(), None, 0.0
    bar = tqdm(range(1, steps + 1), desc=f"{algo.upper()} {env_id}", disable=not progress, unit="step", mininterval=1.0)
    for step in bar:
        try:
            trainer.step() if tuner is None else tuner.run(trainer.step, learning=trainer.learning)
        except BadEnvironmentOutput as err:  # nan, inf or a wrong shape from the environment
            if out is None:
                raise
            raise type(err)(f"{err}; {_keep_before_error(out, trainer)}") from None
        if learning_start is None and trainer.learning:
            learning_start = (step, time.perf_counter())
        if trainer.learning and step % log_every == 0 and out is not None:
            returns_so_far = trainer.episode_returns
            _write_row(out / "train.csv", {"step": step, **{k: float(trainer.stats[k]) for k in stat_names or trainer.stats},
                                           "train_episode_return": returns_so_far[-1] if returns_so_far else math.nan})
        # 5. evaluate with the deterministic action
        if step % eval_every == 0 or step == steps:
            eval_start = time.perf_counter()
            returns = evaluate(agent, eval_env, eval_episodes, seed=seed + 10_000 + step)
            extra = extra_columns(step, eval_env) if extra_columns is not None else {}
            if learning_start is not None:  # the learning rate below counts training, not evaluation
                eval_seconds += time.perf_counter() - eval_start
            row = {"step": step, "return_mean": returns.mean(), "return_std": returns.std(),
                   "return_min": returns.min(), "return_max": returns.max(),
                   "wall_time_s": round(time.perf_counter() - start, 2), "alpha": getattr(agent, "alpha", math.nan),
                   **extra}
            history.append(row)
            bar.set_postfix(eval_return=f"{returns.mean():.1f}",
                            **({"alpha": f"{row['alpha']:.3f}"} if hasattr(agent, "alpha") else {}))
            if out is not None:
                _write_row(out / "eval.csv", row)
    bar.close()
    wall = time.perf_counter() - start
    learning_sps = None
    if learning_start is not None and steps > learning_start[0]:
        learning_sps = (steps - learning_start[0]) / (time.perf_counter() - learning_start[1] - eval_seconds)
    result = {"agent": agent, "eval": history, "episode_returns": trainer.episode_returns, "wall_time_s": wall,
              "steps_per_s": steps / wall, "learning_steps_per_s": learning_sps, "eval_seconds": eval_seconds,
              "threads": tuner.chosen if tuner is not None else torch.get_num_threads()}
    if out is not None:
        agent.save(out / "checkpoint.pt")
        _plot_run(out, env_id, algo.upper())
    return result


def _thread_tuner(threads: int | None, device: str, trainer):
    """None where the count is fixed: by ``threads``, by OMP_NUM_THREADS, on a GPU, with one core, or on a CPU whose
    products round differently at different counts (tuning would then make a seed's run depend on the load)."""
    from softac.threads import (ThreadTuner, available_cores, same_bits_at_every_count,
                                same_encoder_bits_at_every_count)

    if threads is not None:
        torch.set_num_threads(threads)
        return None
    if os.environ.get("OMP_NUM_THREADS") or torch.device(device).type != "cpu" or available_cores() < 2:
        return None
    tuner = ThreadTuner()
    hidden = tuple(getattr(trainer.config, "hidden", (256, 256)))
    sizes = (trainer.agent.obs_dim + trainer.agent.act_dim, *hidden, 1)
    batch = getattr(trainer.config, "batch_size", 256)
    encoder = getattr(trainer.agent, "encoder", None)  # SAC from pixels: its convolutions must round alike too
    if not (same_bits_at_every_count(sizes, batch, tuner.candidates) and
            (encoder is None or same_encoder_bits_at_every_count(encoder, trainer.agent.pixel_shape, batch,
                                                                  tuner.candidates))):
        print(f"softac: torch keeps {torch.get_num_threads()} threads: on this CPU {' and '.join(map(str, tuner.candidates))} "
              "threads round differently, so choosing by speed would make this seed's run depend on the machine's "
              "load (--threads N picks a count)", file=sys.stderr)
        return None
    return tuner


def _keep_before_error(out: Path, trainer) -> str:
    """What a run stopped by bad environment output keeps, said in words: the agent (checkpoint_before_error.pt, as
    softac evaluate reads one), a Trainer's whole state (trainer_before_error.pt: agent and optimisers, replay buffer,
    counters, generators; Trainer.load resumes it), and eval.csv with the evaluations so far (none: its header)."""
    trainer.agent.save(out / "checkpoint_before_error.pt")
    kept = f"the agent so far is saved in {out / 'checkpoint_before_error.pt'}"
    if getattr(trainer, "env_broken", False):  # softac's Trainer, whose state is the last good step's
        trainer.save(out / "trainer_before_error.pt")
        kept += (f", and the whole training state after step {trainer.step_count:,} (agent, optimisers, replay "
                 f"buffer, counters) in {out / 'trainer_before_error.pt'}: Trainer.load resumes it, in a fresh episode")
    if not (out / "eval.csv").exists():
        (out / "eval.csv").write_text(",".join(EVAL_COLUMNS) + "\n")
    return kept


def _plot_run(out: Path, env_id: str, label: str = "SAC"):
    from matplotlib.figure import Figure  # no pyplot: leaves the caller's backend (e.g. a notebook's) alone

    from softac.plotting import read_csv

    ev, tr = read_csv(out / "eval.csv"), read_csv(out / "train.csv")
    fig = Figure(figsize=(13, 3.5))
    ax = fig.subplots(1, 3)
    if ev:
        ax[0].plot(ev["step"], ev["return_mean"], marker="o")
        ax[0].fill_between(ev["step"], ev["return_min"], ev["return_max"], alpha=0.2)
    ax[0].set(xlabel="environment step", ylabel="return (deterministic eval)", title=f"{label} on {env_id}")
    if not tr or "alpha" in tr:  # SAC's temperature and entropy
        if tr:
            ax[1].plot(tr["step"], tr["alpha"])
            ax[2].plot(tr["step"], tr["entropy"])
        ax[1].set(xlabel="environment step", ylabel=r"$\alpha$", yscale="log", title="temperature")
        ax[2].set(xlabel="environment step", ylabel=r"$-\log\pi$ (batch mean)", title="policy entropy")
    elif "value_loss" in tr:  # PPO: its value loss and its policy's entropy
        ax[1].plot(tr["step"], tr["value_loss"])
        ax[2].plot(tr["step"], tr["entropy"])
        ax[1].set(xlabel="environment step", ylabel="value loss", yscale="log", title="value loss")
        ax[2].set(xlabel="environment step", ylabel="entropy of the Gaussian", title="policy entropy")
    else:  # a deterministic actor (DDPG, TD3): the critic instead
        ax[1].plot(tr["step"], tr["critic_loss"])
        ax[2].plot(tr["step"], tr["q_mean"])
        ax[1].set(xlabel="environment step", ylabel="critic loss", yscale="log", title="critic loss")
        ax[2].set(xlabel="environment step", ylabel="Q (batch mean)", title="critic estimate")
    fig.tight_layout()
    fig.savefig(out / "learning_curve.png", dpi=110)
