# ---
# jupyter:
#   jupytext:
#     formats: ipynb,py:percent
#     text_representation:
#       extension: .py
#       format_name: percent
#   kernelspec:
#     display_name: Python 3
#     language: python
#     name: python3
# ---

# %% [markdown]
# # Chapter 5. SAC on MuJoCo robots
#
# The claim of the SAC papers is that one set of hyperparameters learns hard locomotion tasks sample-efficiently and
# reliably, well even in its worst seed. This chapter runs chapter 4's SAC, unchanged, on Gymnasium's MuJoCo robots,
# shows the learning curves as the sources do (mean over seeds, band from the worst to the best seed), and sets them
# beside the published record, with each figure's conditions.
#
# ## The robots
#
# All are simulated in MuJoCo, run for at most 1000 steps an episode, and pay for moving forward:
#
# * **HalfCheetah**: a planar two-legged "cat"; it observes joint angles and velocities (not its x position), drives
#   6 joints (thigh, shin, foot of each leg), and is paid forward velocity minus a small control cost. It never falls
#   over, so episodes are never terminated, only truncated at 1000 steps.
# * **Hopper**: a planar one-legged hopper with 3 actuated joints; paid forward velocity plus a bonus of 1 per step
#   for staying healthy (torso high enough and upright enough), minus a control cost. An unhealthy state *terminates*
#   the episode: a real end, which must not be bootstrapped (chapter 4's contract).
# * **Walker2d**: a planar biped, 6 actuated joints, the same reward structure and termination as Hopper.
# * **Ant**: a four-legged robot in 3-D, 8 actuated joints; observations include contact forces.
# * **Humanoid**: a 3-D humanoid, 17 actuated joints, 348 observations; paid forward velocity and a healthy bonus.
#
# The sizes, as Gymnasium reports them:

# %%
import os
from pathlib import Path

import gymnasium as gym
import matplotlib.pyplot as plt
import numpy as np

from softac import quick_mode
from softac.plotting import plot_learning_curves
from softac.results import comparison_table, filmstrip, load_runs
from softac.sac import SAC, SACConfig
from softac.train import train

os.environ.setdefault("MUJOCO_GL", "egl")
QUICK = quick_mode()
ROBOTS = ["HalfCheetah-v5", "Hopper-v5", "Walker2d-v5", "Ant-v5", "Humanoid-v5"]
for env_id in ROBOTS:
    env = gym.make(env_id)
    print(f"{env_id:>15}: observes {env.observation_space.shape[0]:>3} numbers, actuates {env.action_space.shape[0]:>2} "
          f"joints in [{env.action_space.low.min():g}, {env.action_space.high.max():g}], {env.spec.max_episode_steps} steps at most")

# %% [markdown]
# ## One hyperparameter set
#
# Every run below uses `SACConfig()` as it is, the SAC paper's set: Adam with learning rate $3\cdot10^{-4}$, batch 256,
# replay buffer $10^6$, $\gamma = 0.99$, $\tau = 0.005$, two hidden layers of 256, one gradient step per environment
# step, target entropy $-|A|$, and 5000 uniformly random steps before learning starts. Nothing is tuned per robot.

# %%
print(SACConfig())

# %% [markdown]
# ## A short run
#
# In quick mode this trains HalfCheetah for a few hundred steps on small networks: it checks that the loop runs on a
# MuJoCo robot, not that it learns. Without quick mode it trains HalfCheetah for 20k steps (about 6 minutes on 2 cores).

# %%
if QUICK:
    steps, config = 300, SACConfig(hidden=(32, 32), random_steps=150, batch_size=32)
else:
    steps, config = 20_000, SACConfig()
short = train("HalfCheetah-v5", steps=steps, seed=0, out=None, config=config, eval_every=steps,
              eval_episodes=1 if QUICK else 5, progress=not QUICK)
print(f"return after {steps} steps: {short['eval'][-1]['return_mean']:.1f}")

# %% [markdown]
# ## The learning curves
#
# `python benchmarks/returns.py --envs HalfCheetah-v5 Hopper-v5 Walker2d-v5 Ant-v5 --seeds 0 1 2 --steps 100000`
# trains each robot from several seeds, evaluates the deterministic policy for 10 episodes every 5k steps, and writes
# `book/results/mujoco/<env>_seed<k>.csv` with a metadata file beside it (configuration, versions, CPU, steps per
# second, the command). The runs are resumable; the set takes many hours on 2 cores. Whatever has been committed is
# plotted here; where seeds have reached different steps, each point uses the seeds that have reached it (the
# band narrows to a line where only one has).

# %%
runs = load_runs(Path("results/mujoco")) if Path("results/mujoco").exists() else {}
if runs:
    fig, axes = plt.subplots(1, len(runs), figsize=(4.5 * len(runs), 3.5), squeeze=False)
    for ax, (env_id, run) in zip(axes[0], sorted(runs.items())):
        plot_learning_curves(ax, run["steps"], run["returns"], label=f"softac SAC, seeds {run['seeds']}")
        ax.set(title=env_id, xlabel="environment step", ylabel="deterministic return")
        ax.legend(fontsize=8)
    plt.tight_layout()
    plt.show()
else:
    print("no results under book/results/mujoco yet")

# %% [markdown]
# ## Beside the published record
#
# Each published figure is quoted with its source and conditions. The Spinning Up and SAC-paper figures were read off
# plots (marked ~); Spinning Up used a fixed $\alpha = 0.2$, a learning rate of $10^{-3}$ and batch 100, and Gymnasium's v5
# robots differ slightly from the v1-v4 ones of the sources, so only large gaps mean anything.

# %%
print(comparison_table(runs))
print()
for env_id, run in sorted(runs.items()):
    reached = np.isfinite(run["returns"]).sum(axis=1)
    print(f"{env_id}: seeds {run['seeds']} have reached steps {[int(run['steps'][n - 1]) for n in reached]}")

# %% [markdown]
# ## A filmstrip
#
# MuJoCo renders offscreen through EGL (`MUJOCO_GL=egl`), no display needed. If a trained policy has been exported
# (`python benchmarks/returns.py --envs HalfCheetah-v5 --seeds 0 --export-policy`), these frames show it; otherwise they
# show an untrained policy, which is labelled as such.

# %%
policy_file = Path("results/mujoco/HalfCheetah-v5_seed0_actor.pt")
if policy_file.exists():
    agent, label = SAC.load_actor(policy_file), "trained policy (seed 0)"
else:
    agent, label = SAC.for_env(gym.make("HalfCheetah-v5"), SACConfig(buffer_size=1000)), "untrained policy"
frames = filmstrip(agent, "HalfCheetah-v5", n_frames=3 if QUICK else 6, every=4)  # the fixed camera loses a fast cheetah
fig, axes = plt.subplots(1, len(frames), figsize=(3 * len(frames), 2.4))
for i, (ax, frame) in enumerate(zip(np.atleast_1d(axes), frames)):
    ax.imshow(frame)
    ax.set(xticks=[], yticks=[], title=f"t = {4 * i}")
fig.suptitle(f"HalfCheetah-v5, {label}")
plt.tight_layout()
plt.show()
assert all(frame.shape == (240, 320, 3) and frame.std() > 0 for frame in frames)

# %% [markdown]
# ## What the measurements support
#
# * The same `SACConfig()` runs on every robot without change (the quick run above, and `tests/test_mujoco.py`, which
#   trains each robot for a few hundred steps).
# * The curves and the table show exactly what has been run and committed: where the table says "not run yet", no
#   claim is made. Read the closing notes of the project's issues for what remains to be run.
