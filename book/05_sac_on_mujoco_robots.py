# ---
# jupyter:
#   jupytext:
#     formats: ipynb,py:percent
#     text_representation:
#       extension: .py
#       format_name: percent
#       format_version: '1.3'
#       jupytext_version: 1.19.8
#   kernelspec:
#     display_name: Python 3
#     language: python
#     name: python3
# ---

# %% [markdown]
# # Chapter 5. SAC on MuJoCo robots
#
# This chapter runs chapter 4's SAC, with one set of hyperparameters and no tuning, on five simulated robots, and sets
# its learning curves beside Stable-Baselines3's SAC and the published record. Because two runs of one learner end in
# different places, it also explains, once for the whole book, what a handful of runs can tell you and what they
# cannot.
#
# ## The robots
#
# The second SAC paper (Haarnoja et al., "Soft Actor-Critic Algorithms and Applications", 2018) claims that one set of
# hyperparameters learns hard locomotion tasks, and learns them reliably. The usual test bed is Gymnasium's MuJoCo
# robots (Figure 5.1, Table 5.1). Each is a body of rigid links driven by torques at its joints. Each is paid, step by
# step, for moving forward.
#
# | robot | body | observes | joints (torque box) | paid for | ends early unless |
# |---|---|---|---|---|---|
# | HalfCheetah | a planar two-legged "cat" | 17 | 6, [-1, 1] | forward velocity, minus a small control cost | never ends early |
# | Hopper | a planar one-legged hopper | 11 | 3, [-1, 1] | forward velocity, +1 per step alive, minus a control cost | z > 0.7, -0.2 < angle < 0.2, every other state entry in (-100, 100) |
# | Walker2d | a planar biped | 17 | 6, [-1, 1] | as Hopper | 0.8 < z < 2 and -1 < angle < 1 |
# | Ant | four legs in 3-D | 105 | 8, [-1, 1] | forward velocity, +1 per step alive, minus control and contact costs | the state is finite and 0.2 <= z <= 1 |
# | Humanoid | a 3-D humanoid | 348 | 17, [-0.4, 0.4] | 1.25 x forward velocity, +5 per step alive, minus control and contact costs | 1 < z < 2 |
#
# **Table 5.1.** The five robots with Gymnasium's v5 defaults. z is the torso's height and "angle" its pitch; every
# bound is strict unless marked.
#
# MuJoCo keeps a robot's state in two vectors: `qpos`, the positions, and `qvel`, their velocities. A planar robot's
# `qpos` starts with its torso's forward position x, its height z and its pitch angle, then its joint angles. A 3-D
# robot's starts with x, y, z and a four-number quaternion for the torso's orientation. So z is `qpos[1]` on Hopper
# but `qpos[2]` on Ant. The observation is mostly `qpos` and `qvel` without x, because the reward pays velocity, not
# position: where the robot stands tells the policy nothing. Hopper's observation is
# `[z, angle, three joint angles, six velocities]`, with the velocities clipped to [-10, 10]. Its health rule reads the
# true velocities, so a velocity beyond 100 ends the episode although the observation shows only 10. The cell below
# checks the table's sizes against the environments.

# %%
import csv
import json
import os
import tempfile
from dataclasses import replace
from itertools import combinations
from math import comb
from pathlib import Path

import matplotlib.pyplot as plt
import numpy as np
from bookhelpers import ch05 as tables
from IPython.display import display
from scipy.stats import mannwhitneyu, trim_mean

import softac
from softac import quick_mode
from softac.envs import make_env
from softac.lab import stats
from softac.lab.pictures import filmstrip
from softac.lab.results import exported_actors, rerun_cost, statistics_at
from softac.lab.runs import load_plan, published_meta
from softac.lab.show import source
from softac.lab.site import policy_animation, show_animations
from softac.plotting import plot_learning_curves
from softac.sac import SAC, SACConfig
from softac.train import evaluate, train

# tables: this chapter's own tables and headlines (book/bookhelpers/ch05.py); the numbers come from softac.lab
os.environ.setdefault("MUJOCO_GL", "egl")
QUICK = quick_mode()
ROBOTS = ["HalfCheetah-v5", "Hopper-v5", "Walker2d-v5", "Ant-v5", "Humanoid-v5"]
# softac.envs.make_env is gymnasium.make without a deprecation notice that HalfCheetah's model file makes MuJoCo print
SIZES = {"HalfCheetah-v5": (17, 6, 1.0), "Hopper-v5": (11, 3, 1.0), "Walker2d-v5": (17, 6, 1.0),
          "Ant-v5": (105, 8, 1.0), "Humanoid-v5": (348, 17, 0.4)}  # the table above: observes, joints, box half-width
for env_id in ROBOTS:
    env = make_env(env_id)
    print(f"{env_id:>15}: observes {env.observation_space.shape[0]:>3} numbers, actuates "
          f"{env.action_space.shape[0]:>2} joints in [{env.action_space.low.min():g}, "
          f"{env.action_space.high.max():g}], "
          f"{env.spec.max_episode_steps} steps at most")
    observes, joints, half_width = SIZES[env_id]
    assert env.observation_space.shape == (observes,) and env.action_space.shape == (joints,)
    assert env.spec.max_episode_steps == 1000
    assert np.allclose(env.action_space.low, -half_width) and np.allclose(env.action_space.high, half_width)

# %%
fig, axes = plt.subplots(1, len(ROBOTS), figsize=(2.6 * len(ROBOTS), 2.3))
for ax, env_id in zip(axes, ROBOTS):
    env = make_env(env_id, render_mode="rgb_array", height=240, width=320)
    env.reset(seed=0)
    frame = env.render()
    env.close()
    assert frame.shape == (240, 320, 3) and frame.std() > 0
    ax.imshow(frame)
    ax.set(xticks=[], yticks=[], title=env_id)
plt.tight_layout()
plt.show()

# %% [markdown]
# **Figure 5.1.** The five robots in their starting states, rendered offscreen by MuJoCo (`MUJOCO_GL=egl`, no display
# needed).
#
# ## Two ways an episode ends
#
# An episode can end in two ways, and the critic must tell them apart: the factor $1 - d$ of chapter 4's
# eq. (soft-q-target) must see only one of them.
#
# * **Truncation.** Every robot is stopped after 1,000 steps. The time limit is not part of the task: the robot could
#   have gone on, so the critic's target still adds the value of the next state (Pardo et al., "Time Limits in
#   Reinforcement Learning", 2018).
# * **Termination.** Four of the five robots also end an episode when they are "unhealthy", for instance when Hopper
#   falls over. That is a real end with no future reward, so the target stops at the reward.
#
# HalfCheetah has no health rule: it may flip onto its back, and the episode goes on until the time limit. In the
# critic's target, only termination switches the future off:
#
# $$ y = r + \gamma\,(1 - d_{\text{terminated}})\Big(\min_{j} Q_{\bar\theta_j}(s', a') - \alpha \log \pi_\phi(\tilde a' \mid s')\Big),
# \qquad \tilde a' \sim \pi_\phi(\cdot \mid s'),\ a' = c + h \odot \tilde a'. $$
#
# As in chapter 4, $\tilde a' \in (-1, 1)^{\dim A}$ is the normalised action, $c$ and $h$ are the centre and
# half-width of the torque box, and $y$ is the critic target. This is softac's code for it. A transition that was
# truncated and not terminated keeps its future, because `batch.terminated` is 0 there:

# %%
source(SAC.soft_q_target)

# %% [markdown]
# **Hand check.** Each rule is checked on the environments themselves. First, each robot is put into a state that
# breaks its rule (HalfCheetah: upside down) and stepped once with zero torque; then each runs one episode of
# uniformly random actions. The claim that could fail: exactly the four robots with a health rule report
# `terminated`, and HalfCheetah's random episode ends only by truncation, at step 1,000.

# %%
UNHEALTHY = {  # robot: (index into qpos, value, what it breaks)
    "HalfCheetah-v5": (2, np.pi, "torso angle pi: upside down"),
    "Hopper-v5": (2, 0.5, "torso angle 0.5 (needs |angle| < 0.2)"),
    "Walker2d-v5": (1, 2.5, "torso height 2.5 (needs 0.8 < z < 2)"),
    "Ant-v5": (2, 1.5, "torso height 1.5 (needs 0.2 <= z <= 1)"),
    "Humanoid-v5": (2, 2.5, "torso height 2.5 (needs 1 < z < 2)"),
}
terminates = {}
for env_id, (index, value, what) in UNHEALTHY.items():
    env = make_env(env_id)
    env.reset(seed=0)
    qpos, qvel = env.unwrapped.data.qpos.copy(), env.unwrapped.data.qvel.copy()
    qpos[index] = value
    env.unwrapped.set_state(qpos, qvel)
    _, _, terminates[env_id], _, _ = env.step(np.zeros(env.action_space.shape))
    env.reset(seed=1)
    env.action_space.seed(1)
    for length in range(1, 1001):
        _, _, terminated, truncated, _ = env.step(env.action_space.sample())
        if terminated or truncated:
            break
    print(f"{env_id:>15}: {what:<40} -> terminated {terminates[env_id]!s:<5} | random episode: {length:>4} steps, "
          f"{'terminated' if terminated else 'truncated'}")
    if env_id == "HalfCheetah-v5":
        assert not terminated and truncated and length == 1000
assert terminates == {env_id: env_id != "HalfCheetah-v5" for env_id in ROBOTS}

# %% [markdown]
# Every bound in Table 5.1 is probed too, just inside it, on it and just outside it; that check is in the
# Reproducibility notes.
#
# ## One set of hyperparameters
#
# Every long run below uses `SACConfig()` as it is. Nothing is tuned per robot. Most of it is the hyperparameter
# table of that paper, SAC 2018b (Table 5.2):
#
# | setting | value | from |
# |---|---|---|
# | optimiser | Adam, learning rate $3\cdot10^{-4}$ (actor, critics, temperature) | the paper |
# | batch | 256 | the paper |
# | replay buffer | $10^6$ transitions | the paper |
# | discount $\gamma$ | 0.99 | the paper |
# | target smoothing $\tau$ | 0.005 | the paper |
# | networks | two hidden layers of 256 | the paper |
# | gradient steps per environment step | 1 | the paper |
# | target entropy | $-\dim(\mathcal A)$ | the paper |
# | uniformly random actions before learning | 5,000 | chosen to match CleanRL's default `learning_starts` |
# | initial temperature | $\alpha = 1$ ($\log\alpha = 0$) | softlearning, the authors' code |
#
# **Table 5.2.** `SACConfig()`, the one configuration of every long run, and where each value comes from.
#
# The warm-up differs from code to code. Softlearning takes 10 episodes' worth, 10,000 steps on these robots; Spinning
# Up takes 10,000; Stable-Baselines3's default `learning_starts` is 100. We take CleanRL's 5,000: it is a twentieth of
# a 100k-step run, where 10,000 would spend a tenth of it on random actions. The cell checks the table against
# `SACConfig()`.

# %%
print(SACConfig())
defaults = SACConfig()
assert (defaults.lr, defaults.batch_size, defaults.buffer_size) == (3e-4, 256, 10**6)
assert (defaults.gamma, defaults.tau) == (0.99, 0.005)
assert defaults.hidden == (256, 256) and defaults.updates_per_step == 1 and defaults.n_critics == 2
assert defaults.random_steps == 5000 and defaults.init_alpha == 1.0 and defaults.learn_temperature
assert defaults.target_entropy is None  # None: -dim(A), checked robot by robot below

# %% [markdown]
# **Units of the target entropy.** softac measures $\log\pi$ on the normalised action $\tilde a$, so the target
# entropy $-\dim(\mathcal A)$ is in those units too (chapter 4, "Which units"). In environment units the entropy would
# shift by the log-volume of the rescale,
#
# $$ \mathcal H_{\text{env}} = \mathcal H + \sum_i \log h_i, \tag{entropy-units} $$
#
# which is 0 on the four robots whose box is $[-1, 1]$, and $17 \log 0.4 \approx -15.6$ on Humanoid. The cell computes
# it from each robot's box.

# %%
for env_id in ROBOTS:
    env = make_env(env_id)
    scale = (env.action_space.high - env.action_space.low) / 2
    agent = SAC.for_env(env, SACConfig(hidden=(8, 8), buffer_size=1000))
    shift = float(np.log(scale.astype(np.float64)).sum())
    print(f"{env_id:>15}: target entropy {agent.target_entropy:>5.0f} (normalised units); "
          f"sum log h = {shift:+.2f}, so environment units would move it by that much")
    assert agent.target_entropy == -env.action_space.shape[0]
    assert (shift == 0.0) == (env_id != "Humanoid-v5")
assert np.isclose(shift, 17 * np.log(0.4), atol=1e-5)  # Humanoid, the last robot: -15.58

# %% [markdown]
# ## The experiment
#
# A learning curve is made the same way on every robot. Train, and every 5,000 steps stop to measure the policy without
# its exploration noise. Then repeat the whole run a few times, each from its own random start.
#
# ```text
# Algorithm 5.1  The learning curves (softac.train, as the run queue runs it)
#
# for each robot, for each seed k:
#     make the robot; seed the agent, the random actions and the robot's first reset with k
#     for t = 1, ..., N:
#         a_t <- a uniformly random action if t <= 5,000, else c + h * a~ with a~ ~ pi_phi(. | s_t)
#         step the robot; store (s_t, a_t, r_t, s_t+1, terminated, truncated)
#         if the episode ended (terminated or truncated): reset the robot
#         if t > 5,000: one SAC update on a batch of 256 (chapter 4's algorithm)
#         if t is a multiple of 5,000:
#             run 10 episodes with the deterministic action a = c + h * tanh(mu_phi(s)),
#             their resets seeded k + 10,000 + t, k + 10,001 + t, ...; record their mean return at t
# (c, h: the torque box's centre and half-width; mu_phi(s): the mean of the Gaussian before the tanh)
# a robot's curve: the mean over seeds at each t, in a band from the worst seed to the best
# ```
#
# The evaluation is softac's `evaluate`:

# %%
source(evaluate)

# %% [markdown]
# **A short run.** The loop on a robot, in seconds: HalfCheetah for 300 steps with a tiny configuration, not
# `SACConfig()`. It checks that the loop runs, not that it learns. The notebook runs in quick mode by default
# (`SOFTAC_QUICK=1`); full mode (`SOFTAC_QUICK=0`) also prints the first 20k steps of the published HalfCheetah run,
# whose first evaluation, after 5k random steps, is the untrained actor.

# %%
demo_steps, demo_config = 300, SACConfig(hidden=(32, 32), random_steps=150, batch_size=32)
short = train("HalfCheetah-v5", steps=demo_steps, seed=0, out=None, config=demo_config, eval_every=demo_steps,
              eval_episodes=1, progress=not QUICK)
print(f"tiny configuration, return after {demo_steps} steps (one episode): {short['eval'][-1]['return_mean']:.1f}")
if not QUICK:
    first_20k = [row for row in load_plan().rows("ch05-robots-100k")
                 if row["env_id"] == "HalfCheetah-v5" and row["seed"] == 0 and row["step"] <= 20_000]
    if not first_20k:  # never skipped silently
        raise FileNotFoundError("HalfCheetah-v5 seed 0 is not published: "
                                "softac runs work --only 'mujoco/HalfCheetah-v5_seed0'")
    print("SACConfig(), HalfCheetah-v5 seed 0 as published:",
          ", ".join(f"{row['step']:,} steps {row['return_mean']:.1f}" for row in first_20k))

# %% [markdown]
# **The long runs.** They are declared in the book's run plan, `book/runs.toml`, and trained by its run queue.
# Chapter 5 names four experiments there:
#
# * `ch05-robots-100k`: HalfCheetah, Hopper, Walker2d and Ant, three runs each to 100k steps;
# * `ch05-sb3-100k`: Stable-Baselines3's SAC on HalfCheetah and Hopper, three runs each to 100k steps;
# * `ch05-robots-300k`: HalfCheetah and Hopper continued from 100k to 300k steps;
# * `ch05-humanoid-100k`: Humanoid, one run.
#
# Each run publishes its evaluations as a CSV file under `book/results/`. The set takes many hours on two cores, so
# the chapter plots what has been published and trains none of it. Every published run used `SACConfig()`; the
# Reproducibility notes check that and list each run.

# %%
plan = load_plan()  # book/runs.toml
OWN_RESULTS = plan.results_root.resolve() == Path(softac.__file__).resolve().parents[1] / "book" / "results"
runs = {}  # softac: every robot, with the 300k experiment's longer rows where it has them
for experiment in ("ch05-robots-100k", "ch05-humanoid-100k", "ch05-robots-300k"):
    runs.update(plan.results(experiment))
sb3 = plan.results("ch05-sb3-100k")


def all_in(experiment, env_id, step):
    """Whether every seed the plan gives ``experiment`` on ``env_id`` has reached ``step``."""
    planned_seeds = {item.run.seed for item in plan.items_of(experiment) if item.run.env_id == env_id}
    results = plan.results(experiment).get(env_id)
    return results is not None and tables.at_step(results, step).size == len(planned_seeds)

# %% [markdown]
# ## The learning curves
#
# Two policies that learn nothing give the curves a floor: uniformly random actions, and zero torque in every joint.
# Random actions are the weakest baseline. Zero torque can be stronger on a robot paid for staying alive. Ant standing
# still collects its +1 per step for all 1,000 steps, about 1,000 in all, while random torques end its episodes early
# and pay control costs. So a policy that moves but falls can score less than one that stands still.
#
# The claim that could fail: every run, softac's or SB3's, that has reached 100k steps scores above the best of five
# random episodes on its robot. That is the weakest sign of learning. Table 5.3 also sets each run beside the best
# zero-torque episode. The curves' first point, at 5k steps, is the untrained actor, whose deterministic action is
# close to zero: on Ant it scores close to zero torque.

# %%
plotted = [env_id for env_id in ROBOTS if env_id in runs or env_id in sb3]


def episode_returns(env_id, policy, episodes=5):
    """Returns of ``episodes`` episodes (reset seeds 0, 1, ...) of ``policy(env) -> action``."""
    env = make_env(env_id)
    env.action_space.seed(0)
    returns = []
    for episode in range(episodes):
        env.reset(seed=episode)
        done, total = False, 0.0
        while not done:
            _, reward, terminated, truncated, _ = env.step(policy(env))
            total, done = total + float(reward), terminated or truncated
        returns.append(total)
    return returns


random_returns = {env_id: episode_returns(env_id, lambda env: env.action_space.sample()) for env_id in plotted}
zero_returns = {env_id: episode_returns(env_id, lambda env: np.zeros(env.action_space.shape)) for env_id in plotted}
below_standing = []  # (learner, robot, seeds at or below the best zero-torque episode at 100k, seeds there)
for env_id in plotted:
    for name, results in (("softac", runs), ("SB3", sb3)):
        values = tables.at_step(results.get(env_id), 100_000)
        if values.size:
            assert values.min() > max(random_returns[env_id]), (name, env_id)  # every seed beats random actions
            if values.min() <= max(zero_returns[env_id]):
                below_standing.append((name, env_id, int((values <= max(zero_returns[env_id])).sum()), values.size))
for name, env_id, below, n in below_standing:
    print(f"{name} on {env_id}: {below} of {n} seeds at 100k score no more than standing still with zero torque")
if plotted:
    columns = min(2, len(plotted))  # two robots a row: four in one row are too small to read on a page
    rows = -(-len(plotted) // columns)
    fig, axes = plt.subplots(rows, columns, figsize=(5.5 * columns, 3.8 * rows), squeeze=False)
    for ax in axes.flat[len(plotted):]:
        ax.set_visible(False)
    for ax, env_id in zip(axes.flat, plotted):
        for name, results, color in (("softac SAC", runs, "C0"), ("SB3 SAC", sb3, "C1")):
            if env_id in results:
                run = results[env_id]
                plot_learning_curves(ax, run["steps"], run["returns"], color=color,
                                     label=f"{name}, {tables.seed_label(run['seeds'])}")
        ax.axhline(np.mean(random_returns[env_id]), color="gray", ls=":", label="uniformly random actions")
        ax.axhline(np.mean(zero_returns[env_id]), color="gray", ls="-.", label="zero torque")
        ax.set(title=env_id, xlabel="environment step", ylabel="deterministic return")
        ax.legend(fontsize=8)
    fig.suptitle("mean over seeds, band from the worst to the best seed")
    plt.tight_layout()
    plt.show()
else:
    print("no results under book/results yet")
hopper_300k = tables.at_step(runs.get("Hopper-v5"), 300_000)
if hopper_300k.size == 3:
    assert hopper_300k.max() > 3 * hopper_300k.min()  # the caption: "three times the worst"

# %% [markdown]
# **Figure 5.2.** Deterministic return against environment steps for softac's SAC (blue) and SB3's (orange): the mean
# over runs, in a band from the worst run to the best. Grey lines: the mean of five episodes of uniformly random
# actions (dotted) and of zero torque (dash-dotted). Where runs have reached different steps, each point uses the
# runs that have reached it, and the mean is dashed there. Notice how wide the bands are: on Hopper at 300k the best
# run scores more than three times the worst. And notice Ant: its curve ends below the zero-torque line.

# %%
if plotted:
    display(tables.table(tables.baseline_rows(plotted, {"softac": runs, "SB3": sb3}, random_returns, zero_returns),
                         caption="**Table 5.3.** The two policies that learn nothing (best of five episodes each) "
                                 "beside the seeds at 100k steps: mean (worst to best), and how many seeds score "
                                 "above the best zero-torque episode."))

# %% [markdown]
# ## What n seeds can tell you
#
# *This box is the book's one account of what a handful of runs can tell you. Later chapters cite it instead of
# repeating it.*
#
# **A learner is a distribution.** Train SAC twice on one robot from two random starts, and the two runs end in
# different places. A run's random seed fixes the first weights, the warm-up's random actions and every sample after
# them, and small differences grow over 100k steps. So a learner on a robot is not one number but a distribution of
# returns, and n runs are a sample of n from it. The bands of Figure 5.2 show how wide it can be; the cell below
# prints the widest.
#
# **Three summaries.** Sort the n returns, $x_{(1)} \le \dots \le x_{(n)}$, and let $k = \lfloor n/4 \rfloor$. The
# median is the middle value. The range runs from the worst, $x_{(1)}$, to the best, $x_{(n)}$. The interquartile
# mean drops the $k$ lowest and the $k$ highest values and averages the rest:
#
# $$ \mathrm{IQM}(x) = \frac{1}{n - 2k} \sum_{i=k+1}^{n-k} x_{(i)}. \tag{interquartile-mean} $$
#
# From four runs up, this mean, like the median, shrugs off one lucky or one failed run, and it uses more of the runs
# than the median does. With fewer than four runs it trims nothing and is the plain mean. Agarwal et al.
# ("Deep Reinforcement Learning at the Edge of the Statistical Precipice", 2021) recommend it for deep RL, where a
# handful of runs is the norm.

# %%
widest = None
for env_id, run in sorted(runs.items()):
    final = run["returns"][:, -1]
    final = final[np.isfinite(final)]
    iqm = trim_mean(final, 0.25)
    print(f"{env_id}: {len(final)} seed(s) at {int(run['steps'][-1]):,} steps, {final.min():,.0f} to "
          f"{final.max():,.0f}: IQM {iqm:,.0f}, mean {final.mean():,.0f}")
    if len(final) < 4:  # floor(n/4) = 0: nothing is trimmed
        assert np.isclose(iqm, final.mean())
    if len(final) > 1 and (widest is None or final.max() - final.min() > widest[1]):
        widest = (env_id, final.max() - final.min())
if widest:
    print(f"the widest range: {widest[0]}, {widest[1]:,.0f} between its worst and best seed")
toy = np.array([3200.0, 2900.0, 3100.0, 400.0, 2500.0])  # five seeds, one of which failed
print(f"five seeds {toy}: mean {toy.mean():,.0f}, median {np.median(toy):,.0f}, IQM {trim_mean(toy, 0.25):,.0f}")
assert np.isclose(trim_mean(toy, 0.25), np.mean([2500.0, 2900.0, 3100.0]))  # one seed dropped at each end
assert len({round(toy.mean()), round(np.median(toy)), round(trim_mean(toy, 0.25))}) == 3

# %% [markdown]
# **Is A better than B?** Take n runs of learner A and m of learner B on one robot. The probability of improvement is
# the chance that a random run of A beats a random run of B:
#
# $$ \begin{aligned} P(A > B) &= \frac{1}{nm} \sum_{i=1}^{n} \sum_{j=1}^{m} \Big( [a_i > b_j]
# \\ &\qquad {}+ \tfrac12 [a_i = b_j] \Big). \end{aligned} \tag{probability-of-improvement} $$
#
# Here $[\cdot]$ is 1 when the statement inside holds and 0 otherwise, so a tie counts half. It is 1 when every run
# of A lies above every run of B, and 1/2 when the two interleave evenly. Could a value like 1 be
# luck? Suppose A and B were the same learner. Then the labels say nothing, and every way of choosing which n of the n +
# m returns are A's is equally likely. For the question "is A better?", the p-value is the share of these relabellings
# whose $P(A > B)$ is at least the one observed: the exact Mann-Whitney rank test. Figure 5.3 draws every relabelling
# for three runs a side.

# %%
ranks = np.arange(6.0)  # six different returns; only their order matters
splits = [ranks[list(chosen)] for chosen in combinations(range(6), 3)]
improvement = np.array([stats.probability_of_improvement(a, np.setdiff1d(ranks, a)) for a in splits])
values, counts = np.unique(improvement, return_counts=True)
fig, ax = plt.subplots(figsize=(7, 2.8))
ax.bar(values, counts, width=0.08, color=["C3" if v in (0.0, 1.0) else "C0" for v in values])
ax.set(xlabel="P(A > B) of the relabelling", ylabel="relabellings", xticks=values,
       xticklabels=[f"{round(9 * v)}/9" for v in values])
ax.set_title("the 20 ways to choose which three of six returns are A's", fontsize=10)
plt.tight_layout()
plt.show()
assert len(splits) == comb(6, 3) == 20 and counts.sum() == 20
assert counts[values == 1.0] == 1 and counts[values == 0.0] == 1  # one complete separation each way

# %% [markdown]
# **Figure 5.3.** The 20 equally likely relabellings of six returns into three A's and three B's, by the $P(A > B)$
# each gives. Only one puts all of A on top (red, right); one puts all of B on top (red, left).
#
# **The smallest p.** With six different returns, only one of the 20 relabellings puts all three runs of A on top. So
# the smallest p that a test of one direction ("A above B", a one-sided test) can give is 1/20 = 0.05. In general,
# with complete separation,
#
# $$ p_{\min} = 1 \Big/ \binom{n + m}{n}. \tag{smallest-p} $$
#
# A test that asks whether *either* learner ranks higher (two-sided) counts two relabellings as extreme as complete
# separation, all of A on top or all of B on top, so its smallest p is 2/20 = 0.10. The rule: three runs a side
# never get below 5% when both directions count, however far apart they lie. Ten runs a side, completely separated,
# give 1/184,756 in one direction.
#
# **Fix the direction first.** A test of one direction is honest only if that direction was chosen before the runs.
# Choosing it after seeing which learner came out ahead tests both directions in disguise: its true p is twice the one
# it reports.

# %%
separated = ([3.0, 4.0, 5.0], [0.0, 1.0, 2.0])  # every A seed above every B seed
one_sided = mannwhitneyu(*separated, alternative="greater", method="exact").pvalue
two_sided = mannwhitneyu(*separated, alternative="two-sided", method="exact").pvalue
print(f"three seeds a side, completely separated: one-sided p = {one_sided:.3f}, two-sided p = {two_sided:.2f} "
      f"(SciPy's exact Mann-Whitney); softac.lab.stats.smallest_p([(3, 3)]) = {stats.smallest_p([(3, 3)]):.3f}")
assert np.isclose(one_sided, 1 / 20) and np.isclose(one_sided, stats.smallest_p([(3, 3)]))
assert np.isclose(stats.one_sided_p([separated]), 1 / 20)  # the declared test (Algorithm 5.2, below) agrees
assert np.isclose(two_sided, 2 / comb(6, 3)) and f"{two_sided:.2f}" == "0.10"
ten_a_side = (np.arange(10.0, 20.0), np.arange(10.0))
print(f"ten seeds a side, completely separated: one-sided p = 1/{1 / stats.smallest_p([(10, 10)]):,.0f}")
assert comb(20, 10) == 184_756 and np.isclose(stats.smallest_p([(10, 10)]), 1 / 184_756)
assert np.isclose(mannwhitneyu(*ten_a_side, alternative="greater", method="exact").pvalue, 1 / 184_756)

# %% [markdown]
# **Intervals over seeds.** A bootstrap interval resamples the n runs with replacement many times, recomputes the
# IQM of each resample, and keeps the middle 95% of the results:
#
# $$ \begin{aligned} &\mathrm{CI}_{95\%} = \big[\,q_{0.025},\ q_{0.975}\,\big]
# \\ &\quad \text{ of } \{\mathrm{IQM}(x^{*b})\}_{b=1}^{B}, \end{aligned} \tag{iqm-bootstrap} $$
#
# where each $x^{*b}$ is n returns drawn from $x$ with replacement. It estimates how far that mean would move if as
# many runs were drawn again: narrow, and the runs pin the learner down; wide, and they do not.
#
# With few runs it says little. A resample of three runs is all the worst run with probability $1/27 \approx 3.7\%$,
# more than the 2.5% cut off at each end, so the "95%" bounds are the worst run and the best: the range. The same holds
# for two and for four runs; only from five runs are the bounds narrower than the range. And three runs from any
# continuous distribution all lie above its median, or all below, with probability $2 \cdot 2^{-3}$, so they straddle it
# only 75% of the time: a "95%" claim that holds 75% of the time. From five runs on, such a claim still holds less often
# than it says: about 89% of the time at five runs and 93% at eight, on normal returns, and about 95% only at ten. The
# book therefore shows "mean (worst to best)" below eight seeds a side and an interval only from eight up
# (`softac.lab.stats.seeds_cell`). Eight is a convention that the simulation supports, not a sharp threshold. The
# Reproducibility notes work out the four- and five-run cases, run the simulation and draw the three-run case
# (Figure 5.4).

# %%
for n in (2, 3, 4, 5, 10):
    print(f"{n:>2} seeds: P(a resample's IQM is the worst seed) = {stats.prob_resampled_iqm_is_the_worst(n):.4f}; "
          f"P(the seeds straddle the median) = {1 - 2 * 0.5 ** n:.3f}")
assert [n for n in range(2, 11) if stats.prob_resampled_iqm_is_the_worst(n) > 0.025] == [2, 3, 4]
assert np.isclose(stats.prob_resampled_iqm_is_the_worst(3), 1 / 27)
for name, results in (("softac", runs), ("SB3", sb3)):
    for env_id, run in sorted(results.items()):
        for step in (100_000, 300_000):
            at = statistics_at(run, step)
            if at is not None and at.n_seeds in (2, 3, 4):
                assert at.interval_is_the_range, (name, env_id, step, at)

# %% [markdown]
# **Across robots.** "A beats B on these robots" averages $P(A > B)$ over the robots (Agarwal et al. 2021). Its test
# relabels within each robot, and its resampling keeps every robot in every resample (see the Reproducibility notes).
# An average can hide a loss: a gain on one robot can offset a loss on the other, so a table of such a comparison
# gives each robot's own result beside the average.
#
# **Declaring a comparison.** The book's headline comparisons are written into the run plan, `book/runs.toml`, as
# `[[hypothesis]]` tables. Each names the claim, the two arms, the robots, the step, the direction and ten runs per
# arm; the significance level is 0.05 unless it says otherwise. Ideally it is written before any of its runs. Where
# some runs were already in, its note says which, and its p is worth less (the Reproducibility notes show chapter
# 5's declaration). `softac.lab.stats.read_hypothesis` reads a declaration on the published results. Until every
# declared run is in, it reports the comparison as pending and runs no test, so that nobody stops at a lucky moment.
#
# ```text
# Algorithm 5.2  A declared comparison (softac.lab.stats.read_hypothesis)
#
# declare: the claim, the arms A and B, the robots, the step, the direction
#          ("A above B" or "A below B"), the seeds per arm and the significance level (0.05)
# once every seed is in, on each robot r, with A's returns a_1..a_n and B's b_1..b_m at that step:
#     P_r = P(A > B)                                   eq. (probability-of-improvement)
#     the IQM difference IQM(a) - IQM(b), with its bootstrap interval
# P = the mean of P_r over the robots
# p = the share of relabellings (within each robot, every choice of which n of its n + m returns are A's)
#     whose P lies at least as far in the declared direction as the observed one
# decided if p <= the significance level
# ```
#
# The probability of improvement and the smallest p, as softac computes them:

# %%
source(stats.probability_of_improvement)

# %%
source(stats.smallest_p)

# %% [markdown]
# ## softac beside Stable-Baselines3
#
# softac's update is written to be read, and its fused update makes it fast: the same gradient step with gradients
# derived by hand (chapter 4). On HalfCheetah, with the same hyperparameters, softac learns about twice as many
# environment steps per second as Stable-Baselines3 (SB3) at two threads, and about 1.7 times as many per CPU-second
# in this chapter's one-thread runs (the cell prints both). The question here is plain: does that speed cost return?
# SB3's SAC is a second, widely used implementation of the same algorithm, so it makes a good yardstick. The test
# looks only for a loss; it does not ask whether softac is better.
#
# The plan's `sb3-sac` runs give SB3's SAC softac's hyperparameters and evaluate it with softac's own `evaluate`. The
# losses are the same; the code differs in three small places (Reproducibility notes).
#
# **Three runs a side are not enough.** On neither robot do chapter 5's own three runs a side say anything at 5%,
# although on Hopper all three of softac's lie above SB3's three (Table 5.4, in the Reproducibility notes).

# %%
speed_file = plan.results_root / "speed.json"
speed = json.loads(speed_file.read_text()) if speed_file.exists() else None
if speed is not None:
    print(f"{speed['env']}, learning at {speed['threads']} threads: softac (fused update) "
          f"{speed['softac_env_steps_per_s']} against SB3 {speed['sb3_env_steps_per_s']} environment steps per second, "
          f"{speed['ratio']:.2f} times as many (book/results/speed.json)")
    assert 1.8 <= speed["ratio"] <= 2.2  # "about twice ... at two threads"
per_cpu = {name: [meta["learning_steps_per_cpu_s"] for meta in results["HalfCheetah-v5"]["meta"]
                  if meta.get("learning_steps_per_cpu_s")]
           for name, results in (("softac", runs), ("SB3", sb3)) if "HalfCheetah-v5" in results}
if len(per_cpu) == 2 and all(len(values) == 3 for values in per_cpu.values()):
    cpu_ratio = np.median(per_cpu["softac"]) / np.median(per_cpu["SB3"])
    print(f"this chapter's HalfCheetah runs, one thread each: softac {', '.join(f'{x:.0f}' for x in per_cpu['softac'])}"
          f", SB3 {', '.join(f'{x:.0f}' for x in per_cpu['SB3'])} learning steps per CPU-second: "
          f"{cpu_ratio:.2f} times as many (medians)")
    assert 1.6 <= cpu_ratio <= 1.8  # "about 1.7 times as many per CPU-second"
    assert all(meta.get("threads", 1) == 1 for results in (runs, sb3) for meta in results["HalfCheetah-v5"]["meta"])

# %% [markdown]
# **The declared comparison.** `softac-below-sb3` asks the question with ten runs a side and a test for a loss only.
# Its softac arm is the book's ten-run SAC set on each robot, shared with chapters 4, 6 and 7; its SB3 arm adds seven
# runs to `ch05-sb3-100k`. It was declared after some of its runs were in, so its p counts for less than that of a
# test declared before any run (see the Reproducibility notes). Table 5.5 shows each robot's runs, and Table 5.6
# the test: its one p reads both robots at once, and each robot's own p and difference are beside it.

# %%
readings = {name: stats.read_hypothesis(plan, name) for name, h in plan.hypotheses.items() if h.chapter == 5}
reading = readings["softac-below-sb3"]
display(tables.table(tables.so_far_rows(reading), headline=tables.so_far_headline(reading),
                     caption="**Table 5.5.** softac's SAC and SB3's at 100k steps, the seeds of `softac-below-sb3` "
                             "in so far: mean (worst to best) while either side has fewer than eight, the IQM [95% "
                             "interval] from eight, and each robot's P(softac > SB3)."))
state = ("decided: softac ends below SB3 (a loss)." if reading.decided
         else "complete: no loss is shown." if reading.complete else "pending.")
display(tables.table(stats.verdict_rows(readings.values()),
                     headline=f"Does softac's speed cost return? The ten-seed test is {state}",
                     caption="**Table 5.6.** The declared comparison: seeds a side, each learner's median, and, once "
                             "every seed is in, the IQM difference with its interval, each robot's one-sided p, and "
                             "the test's p over both robots."))

# %% [markdown]
# **No loss is shown.** All twenty runs are in. The one-sided test for a loss, over both robots, gives $p = 0.51$, far
# above the 0.05 it needed (Algorithm 5.2), so it is not decided. A p near 0.5 means the runs lean neither way. On
# HalfCheetah the medians are close: softac's 4,759 against SB3's 4,870. On Hopper softac's is 777 against 723. A
# random softac run beats a random SB3 run with probability 0.44 on HalfCheetah and 0.56 on Hopper (P in Table 5.5), as
# when the two interleave evenly.
#
# Not shown is not the same as none. Table 5.6 gives, on each robot, the difference of the interquartile means,
# IQM(softac) - IQM(SB3), with its 95% bootstrap interval: -340 [-1,034, 554] on HalfCheetah and 37 [-546, 467] on
# Hopper. A loss beyond the interval's lower end is unlikely on these runs; a smaller one, or none, remains possible.
# On HalfCheetah that end is a fifth of SB3's IQM of 5,033. On Hopper it is three quarters of SB3's 736, so there ten
# runs a side say little.

# %%
if OWN_RESULTS and reading.complete:  # the figures the text quotes
    verdict = reading.comparison
    assert not reading.decided and round(verdict.p, 2) == 0.51
    assert {task: [round(float(np.median(side))) for side in tables.arm_values(reading, task)]
            for task in reading.hypothesis.tasks} == {"HalfCheetah-v5": [4759, 4870], "Hopper-v5": [777, 723]}
    assert [round(100 * stats.probability_of_improvement(*tables.arm_values(reading, task)))
            for task in reading.hypothesis.tasks] == [44, 56]
    assert [[round(verdict.difference[task])] + [round(x) for x in verdict.difference_interval[task]]
            for task in reading.hypothesis.tasks] == [[-340, -1034, 554], [37, -546, 467]]
    sb3_iqm = [stats.interquartile_mean(tables.arm_values(reading, task)[1]) for task in reading.hypothesis.tasks]
    assert [round(x) for x in sb3_iqm] == [5033, 736]
    shares = [-verdict.difference_interval[task][0] / iqm for task, iqm in zip(reading.hypothesis.tasks, sb3_iqm)]
    assert 0.19 <= shares[0] <= 0.21 and 0.70 <= shares[1] <= 0.80  # "a fifth", "three quarters"

# %% [markdown]
# ## Beside the published record
#
# Published figures come from other code under other conditions, so only large gaps mean anything. Table 5.7 sets the
# mean of softac's runs beside Spinning Up's SAC benchmark, which this book has read at 100k and 300k steps. That
# benchmark fixes $\alpha = 0.2$, uses a learning rate of $10^{-3}$ and batch 100, and runs the v3 robots (Ant's
# observation, contact cost and healthy reward have changed since). Its curve is smoothed over 11 epochs and read off a
# plot (~). The SAC paper's own Figure 1 could be read at these steps too, with softac's hyperparameters; this book
# has not read it there.

# %%
planned = {(item.run.env_id, item.steps) for item in plan.items
           if item.chapter == 5 and item.experiment in ("ch05-robots-100k", "ch05-robots-300k", "ch05-humanoid-100k")}
display(tables.table(tables.record_rows(ROBOTS, planned, runs, sb3), headline=tables.record_headline(ROBOTS, runs),
                     caption="**Table 5.7.** softac's and SB3's seeds (mean, worst to best) beside Spinning Up's SAC "
                             "at the same step (v3 robots, fixed alpha 0.2, lr 1e-3, batch 100, ten seeds, smoothed; "
                             "~ read off its figures), and how far the mean of softac's seeds lies from it."))

# %% [markdown]
# softac's mean lies a fifth to over a quarter below Spinning Up's figure in five of the six cells, and above it on
# Walker2d at 100k. The conditions differ too much to blame the code for the gaps. Ant is a warning about any such
# figure: 100k steps did not take any of its runs past standing still (Table 5.3).
#
# The rest of the published record is at 1M steps or more, which this chapter does not run to (Table 5.8). Read it
# for the scale: every figure there is at least about twice the best of this chapter's runs at 100k steps on its
# robot, so 100k steps are far from where SAC ends up. Its sources measure in different ways, listed under the
# table.

# %%
display(tables.table(tables.later_record_rows(ROBOTS),
                     caption="**Table 5.8.** The published record beyond this chapter's step counts, with each "
                             "source's conditions below."))
display(tables.Table(tables.sources_note()))
for (source_name, env_id, step), mark in tables.PUBLISHED.items():
    at_100k = tables.at_step(runs.get(env_id), 100_000)
    experiment = "ch05-humanoid-100k" if env_id == "Humanoid-v5" else "ch05-robots-100k"
    if step >= 1_000_000 and all_in(experiment, env_id, 100_000):
        assert tables.published_value(mark) > 1.9 * at_100k.max(), (source_name, env_id)  # "at least about twice"

# %% [markdown]
# ## What the policies do
#
# **The temperature.** Every run records $\alpha$ at each evaluation (Figure 5.5). The claim that could fail: on every
# robot it falls from 1 to under a tenth by 30k steps, as the temperature loss pulls the entropy down to its target.
# Then the robots part. HalfCheetah's climbs again, to more than ten times its low point by 100k steps. Hopper's
# settles between 0.05 and 0.08, and Ant's and Humanoid's stay near 0.01. One target entropy, $-\dim(\mathcal A)$,
# asks for a different temperature on each robot, and at each stage of learning: that is why SAC learns $\alpha$
# rather than fixing it.

# %%
def temperatures(run):
    """{seed: (steps, alpha)} of the seeds whose CSV records the temperature (older runs' CSVs have no alpha column)."""
    found = {}
    for meta in run["meta"]:
        with open(plan.results_root / f"{meta['run']}.csv") as file:
            rows = [row for row in csv.DictReader(file) if row.get("alpha")]
        if rows:
            found[meta["seed"]] = (np.array([float(row["step"]) for row in rows]),
                                   np.array([float(row["alpha"]) for row in rows]))
    return found


alphas = {env_id: temperatures(runs[env_id]) for env_id in ROBOTS if env_id in runs}
alphas = {env_id: found for env_id, found in alphas.items() if found}
if alphas:
    fig, ax = plt.subplots(figsize=(7, 3.4))
    for color, (env_id, found) in zip(("C0", "C1", "C2", "C3", "C4"), alphas.items()):
        for i, (seed, (steps, alpha)) in enumerate(sorted(found.items())):
            ax.plot(steps, alpha, color=color, lw=1, label=f"{env_id}, {tables.seed_label(found)}" if i == 0 else None)
    ax.set(yscale="log", xlabel="environment step", ylabel="temperature alpha")
    ax.legend(fontsize=8)
    plt.tight_layout()
    plt.show()
    for env_id, found in alphas.items():
        at = {seed: dict(zip(steps.astype(int), alpha)) for seed, (steps, alpha) in found.items()}
        print(f"{env_id:>15}: alpha at 30k " + ", ".join(f"{a.get(30_000, np.nan):.3f}" for a in at.values())
              + "; at 100k " + ", ".join(f"{a.get(100_000, np.nan):.3f}" for a in at.values()))
        for seed, by_step in at.items():
            if 30_000 in by_step:
                assert by_step[30_000] < 0.1, (env_id, seed)  # "under a tenth by 30k steps"
            if 100_000 in by_step:
                low_point = min(value for step, value in by_step.items() if step <= 100_000)
                if env_id == "HalfCheetah-v5":
                    assert by_step[100_000] > 10 * low_point, seed  # "more than ten times its low point"
                if env_id == "Hopper-v5":
                    assert 0.05 <= by_step[100_000] <= 0.08, seed
                if env_id in ("Ant-v5", "Humanoid-v5"):
                    assert 0.005 <= by_step[100_000] <= 0.02, (env_id, seed)  # "near 0.01"
    missing = [f"{env_id} seed {meta['seed']}" for env_id, run in runs.items() for meta in run["meta"]
               if meta["seed"] not in alphas.get(env_id, {})]
    if missing:
        print("no temperature recorded (a run from before the column existed): " + ", ".join(missing))
else:
    print("no published run records its temperature yet")

# %% [markdown]
# **Figure 5.5.** The temperature $\alpha$ against environment steps, one line per run that records it (log scale).
# It starts at 1, the initial temperature of Table 5.2, and is first recorded at the end of the 5k random steps.
#
# **The policies.** Figure 5.6 shows each robot's policy at five moments of one deterministic episode, 40 steps
# apart, and the animations below it play the same episodes. A policy is shown as trained only if its exported actor
# replays its run's published evaluation (the Reproducibility notes give the check). Only two exported files pass:
# Hopper's first run at 300k steps and Humanoid's at 100k. The others replay to other returns than their runs
# published (the cell prints both), so the figure shows untrained HalfCheetah, Walker2d and Ant, labelled so.

# %%
exported = {**exported_actors(plan, "ch05-robots-100k"), **exported_actors(plan, "ch05-humanoid-100k")}
chapter_steps = {}  # run key -> the step counts chapter 5's experiments train it to
for item in plan.items:
    if item.chapter == 5:
        chapter_steps.setdefault(item.run.key, set()).add(item.steps)


def step_reproduced(env_id, seed, actor_path):
    """The largest of the run's step counts at which the exported actor replays the published evaluation, or None."""
    run = next(item.run for item in plan.items_of("ch05-robots-100k") + plan.items_of("ch05-humanoid-100k")
               if (item.run.env_id, item.run.seed) == (env_id, seed))
    published = runs[env_id]["returns"][runs[env_id]["seeds"].index(seed)]
    agent = SAC.load_actor(actor_path)
    for step in sorted(chapter_steps[run.key], reverse=True):
        where = np.flatnonzero(runs[env_id]["steps"] == step)
        if len(where) and np.isfinite(published[where[0]]):
            replayed = evaluate(agent, make_env(env_id), run.eval_episodes, seed=seed + 10_000 + step).mean()
            if abs(replayed - published[where[0]]) <= 0.006:
                return step
            print(f"{env_id} seed {seed}: its exported actor gives {replayed:,.2f} on the evaluation at {step:,} "
                  f"steps, where the run committed {published[where[0]]:,.2f}: the file is not that run's policy there")
    return None


shown = {}  # env_id -> (seed, step, actor file): the policy each robot's row and animation show
for (env_id, seed), actor_path in exported.items():  # sorted by robot, then seed
    if env_id not in shown and env_id in runs and seed in runs[env_id]["seeds"]:
        step = step_reproduced(env_id, seed, actor_path)
        if step is not None:
            shown[env_id] = (seed, step, actor_path)
PASSING = {"Hopper-v5": (0, 300_000), "Humanoid-v5": (0, 100_000)}  # the text: "only two exported files pass"
if {env_id: (seed, step) for env_id, (seed, step, _) in shown.items()} != PASSING:
    print(f"note: the exported files that pass are now {sorted(shown)}; the text's 'only two' is out of date")
n_frames, every = (3, 8) if QUICK else (5, 40)
fig, axes = plt.subplots(len(ROBOTS), n_frames, figsize=(2.6 * n_frames, 2.3 * len(ROBOTS)), squeeze=False)
for row, env_id in enumerate(ROBOTS):
    if env_id in shown:
        seed, step, actor_path = shown[env_id]
        agent, label = SAC.load_actor(actor_path), f"trained, seed {seed}, {step:,} steps"
    else:
        agent = SAC.for_env(make_env(env_id), SACConfig(buffer_size=1000))
        label = "untrained (no checked exported actor)"
    frames = filmstrip(agent, env_id, n_frames=n_frames, every=every)
    dt = make_env(env_id).unwrapped.dt  # simulated seconds per environment step
    for i, ax in enumerate(axes[row]):
        ax.set(xticks=[], yticks=[])
        if i < len(frames):
            ax.imshow(frames[i])
            ax.set_title(f"step {every * i} ({every * i * dt:.2f} s)", fontsize=8)
    axes[row][0].set_ylabel(f"{env_id}\n{label}", fontsize=8)
    assert all(frame.shape == (240, 320, 3) and frame.std() > 0 for frame in frames)
    print(f"{env_id:>15}: {label}")
plt.tight_layout()
plt.show()

# %% [markdown]
# **Figure 5.6.** One deterministic episode of each robot's checked policy, a frame every 40 steps (in quick mode
# every 8), with the simulated time; an untrained policy where no exported actor passes the check. A strip ends early
# if the robot falls, and its camera is fixed, so a fast robot (Hopper) runs out of its last frame. The animations play each checked policy's first 5 simulated seconds (less if the robot falls),
# the camera following the robot, at the simulator's own speed (`softac.lab.site.policy_animation`).

# %%
animations = {}
ANIMATIONS = Path(tempfile.mkdtemp(prefix="softac_ch05_")) if QUICK else Path("runs/animations")  # quick: not the tree
for env_id, (seed, step, actor_path) in shown.items():
    gif = policy_animation(SAC.load_actor(actor_path), env_id, ANIMATIONS / f"{env_id}_seed{seed}.gif",
                           seconds=0.5 if QUICK else 5.0, size=(180, 240))
    assert gif.stat().st_size > 0
    animations[f"{env_id}, seed {seed}, {step:,} steps"] = gif
exports = {item.run.env_id for item in plan.items if item.chapter == 5 and item.run.export_actor}
for env_id in ROBOTS:
    if env_id not in shown:
        print(f"{env_id}: " + ("no exported actor that replays its run's evaluation yet" if env_id in exports
                               else "its experiment does not export an actor"))
show_animations(animations, width=320)

# %% [markdown]
# Figure 5.7 follows the torso of each checked policy through its episode. Hopper's, at 300k steps, hops forward at
# about 2.5 m/s: its height rises and falls with each hop. In this episode it falls after about 290 steps, some 2.3
# simulated seconds; its ten evaluation episodes average 1,095. Humanoid's, at 100k steps, stands nearly in place for
# about a second, then falls backward after about 120 steps. It collects the +5 per step of staying alive, not the
# pay for forward motion.

# %%
traces = {}  # env_id -> (time in s, torso x, torso z, terminated)
for env_id, (seed, step, actor_path) in shown.items():
    agent, env = SAC.load_actor(actor_path), make_env(env_id)
    obs, _ = env.reset(seed=0)  # the filmstrip's episode
    z_index = 1 if env_id in ("HalfCheetah-v5", "Hopper-v5", "Walker2d-v5") else 2  # planar: x, z; 3-D: x, y, z
    xs, zs, terminated = [], [], False
    for t in range(1000):
        obs, _, terminated, truncated, _ = env.step(agent.act(obs, deterministic=True))
        xs.append(env.unwrapped.data.qpos[0])
        zs.append(env.unwrapped.data.qpos[z_index])
        if terminated or truncated:
            break
    traces[env_id] = (env.unwrapped.dt * np.arange(1, len(xs) + 1), np.array(xs), np.array(zs), terminated)
if traces:
    fig, (ax_x, ax_z) = plt.subplots(1, 2, figsize=(10, 3.2))
    for env_id, (time, xs, zs, terminated) in traces.items():
        seed, step, _ = shown[env_id]
        ax_x.plot(time, xs, label=f"{env_id}, seed {seed}, {step // 1000}k")
        ax_z.plot(time, zs, label=env_id)
        speed_x = (xs[-1] - xs[0]) / (time[-1] - time[0])
        print(f"{env_id:>15}: {len(xs)} steps ({time[-1]:.2f} s), {'fell' if terminated else 'did not fall'}, "
              f"torso x {xs[0]:+.2f} -> {xs[-1]:+.2f} m ({speed_x:+.2f} m/s)")
        if shown[env_id][:2] == PASSING.get(env_id) == (0, 300_000):  # Hopper's sentences
            assert terminated and 250 <= len(xs) <= 330 and 2.0 <= speed_x <= 3.0
            assert zs.max() - zs.min() > 0.3  # its height rises and falls
            hopper = runs["Hopper-v5"]
            evaluation = hopper["returns"][hopper["seeds"].index(0)][np.flatnonzero(hopper["steps"] == 300_000)[0]]
            assert round(evaluation) == 1095  # "its ten evaluation episodes average 1,095"
        if shown[env_id][:2] == PASSING.get(env_id) == (0, 100_000):  # Humanoid's
            assert terminated and 90 <= len(xs) <= 150 and xs[-1] < xs[0]  # falls backward
            assert abs(xs[np.searchsorted(time, 1.0)] - xs[0]) < 0.1  # "nearly in place for about a second"
    ax_x.set(xlabel="simulated time (s)", ylabel="torso x (m)")
    ax_z.set(xlabel="simulated time (s)", ylabel="torso height z (m)")
    ax_x.legend(fontsize=8)
    plt.tight_layout()
    plt.show()
else:
    print("no checked trained policy to follow")


# %% [markdown]
# **Figure 5.7.** The torso's forward position x (left) and height z (right) against simulated time, in the episode of
# Figure 5.6, for each policy that passes the check. A line ends where the robot falls.

# %% [markdown]
# ## What we learned
#
# * **An episode ends in two ways.** Every robot is cut off at 1,000 steps, where the critic still bootstraps. Four of
#   the five also end an episode when they fall, where it must not. HalfCheetah never terminates.
# * **One configuration learns something everywhere, not everything.** The paper's hyperparameters, untuned, beat
#   random actions with every run on every robot within 100k steps, Humanoid's single run included. On Ant no run
#   beat standing still with zero torque.
# * **The temperature finds its own level on each robot.** It falls from 1 to under a tenth by 30k steps, then parts:
#   HalfCheetah's climbs again, Ant's and Humanoid's stay near 0.01. That is why SAC learns it.
# * **Other code, other numbers.** softac's means lie a fifth to over a quarter below Spinning Up's figures in five of
#   six cells, under other conditions. Against SB3 with the same hyperparameters, ten runs a side, softac is not
#   shown to lose return (`softac-below-sb3`, $p = 0.51$). A loss of up to a fifth on HalfCheetah, and of most of
#   Hopper's return, is not ruled out (Table 5.6).
# * **Seeds are a sample.** Summarise them by the mean and range below eight seeds, by the IQM with an interval from
#   eight, and compare two learners by $P(A > B)$. Three seeds a side cannot reach 5% two-sided (the smallest p is
#   0.10); a one-sided test fixed in advance can reach 0.05, and ten seeds a side 1/184,756.
#
# The Reproducibility notes check each bullet against the results.

# %% [markdown]
# ## Exercises
#
# `exercises/ch05_mujoco.py` has six functions to write, five exercises (the rescale and its inverse are graded as
# one). Grade them with
#
# ```
# softac grade ch05
# ```
#
# 1. `interquartile_mean(returns)`: the interquartile mean of a set of returns, one per run,
#    eq. (interquartile-mean). Drop the lowest and
#    the highest quarter, `floor(n/4)` values each, and average the rest. With fewer than four runs it *is* the mean,
#    and with exactly four it is the median of the four. The grader compares it with `scipy.stats.trim_mean(x, 0.25)`.
# 2. `hopper_terminated(next_obs)`: from the observation that Hopper-v5 returns, decide whether the episode
#    terminated. The observation is laid out as in "The robots": `obs[0]` is z, `obs[1]` the torso's angle, `obs[2:5]`
#    the joint angles and `obs[5:]` the velocities. The grader replays random-action episodes of the real environment
#    and compares with its `terminated` flag. It leaves out the steps where a true velocity passed 100, which the
#    clipped observation cannot show, then probes the bounds, exactly on them (every bound is strict) and near them.
# 3. `hopper_target(reward, next_obs, next_value, gamma, truncated)`: the critic's target $y$ for one Hopper
#    transition. `next_value` is the soft value of `next_obs`, already $\min_j Q_{\bar\theta_j}(s', a') - \alpha \log
#    \pi_\phi(\tilde a' \mid s')$. Decide termination with your `hopper_terminated(next_obs)`. `truncated` says whether
#    the time limit also ended the episode at that step: work out whether it should change the target.
# 4. `to_env_action(a_tilde, low, high)` and `to_normalised_action(a, low, high)`: the rescale $a = c + h \odot
#    \tilde a$ between $\tilde a \in (-1, 1)^d$ and a box $[\text{low}, \text{high}]$ that need not be symmetric, and
#    its inverse.
# 5. `env_log_prob(log_prob_normalised, low, high)`: $\log\pi_{\text{env}}(a \mid s)$, the log-density of the
#    environment action, from $\log\pi_\phi(\tilde a \mid s)$ of the normalised one, for a batch; chapter 4's
#    eq. (env-unit-log-prob). It is checked against `torch.distributions` on an asymmetric box and on Humanoid's.

# %% [markdown]
# ## Reproducibility notes
#
# Everything a careful reader may want to audit, out of the student's way.
#
# **The health rules' bounds.** Every bound in Table 5.1 is probed from each robot's healthy starting state: just
# inside it, exactly on it and just outside it, through the environment's own `is_healthy`. Each entry below is (what,
# the state vector, its index, the stated bound, strict or not, the healthy side). A wrong number, or a wrong
# strictness, fails it.

# %%
BOUNDS = {  # robot: [(what, "qpos" or "qvel", index, the stated bound, strict?, the healthy side: +1 above, -1 below)]
    "Hopper-v5": [("z > 0.7", "qpos", 1, 0.7, True, +1), ("angle > -0.2", "qpos", 2, -0.2, True, +1),
                  ("angle < 0.2", "qpos", 2, 0.2, True, -1), ("joint angle < 100", "qpos", 3, 100.0, True, -1),
                  ("velocity > -100", "qvel", 4, -100.0, True, +1)],
    "Walker2d-v5": [("z > 0.8", "qpos", 1, 0.8, True, +1), ("z < 2", "qpos", 1, 2.0, True, -1),
                    ("angle > -1", "qpos", 2, -1.0, True, +1), ("angle < 1", "qpos", 2, 1.0, True, -1)],
    "Ant-v5": [("z >= 0.2", "qpos", 2, 0.2, False, +1), ("z <= 1", "qpos", 2, 1.0, False, -1)],
    "Humanoid-v5": [("z > 1", "qpos", 2, 1.0, True, +1), ("z < 2", "qpos", 2, 2.0, True, -1)],
}


def healthy_with(env, field, index, value):
    """Whether the robot is healthy in its starting state with one coordinate changed (no step taken)."""
    qpos, qvel = env.unwrapped.init_qpos.copy(), env.unwrapped.init_qvel.copy()
    (qpos if field == "qpos" else qvel)[index] = value
    env.unwrapped.set_state(qpos, qvel)
    return bool(env.unwrapped.is_healthy)


for env_id, bounds in BOUNDS.items():
    env = make_env(env_id)
    env.reset(seed=0)
    for what, field, index, bound, strict, side in bounds:
        inside, on, outside = (healthy_with(env, field, index, bound + side * delta) for delta in (1e-6, 0.0, -1e-6))
        assert inside and not outside and on == (not strict), (env_id, what, inside, on, outside)
    print(f"{env_id:>15}: {', '.join(what for what, *_ in bounds)} hold as stated (strict unless >=, <=)")
ant = make_env("Ant-v5")
ant.reset(seed=0)
assert not healthy_with(ant, "qvel", 0, np.nan)  # Ant also requires a finite state

# %% [markdown]
# **The run queue.** `softac runs status` shows what is done and what is left; `softac runs work --jobs 2 --hours 3`
# trains whatever is unfinished, checkpointing so that a stop loses nothing.
#
# **Every run with `SACConfig()`.** The cell checks each published run of the chapter's experiments, and each run the
# declared comparison reads, against `SACConfig()`. One field is set aside: `fused_update` chooses how the same step
# is computed (below).

# %%
def used_the_defaults(meta) -> bool:
    """Whether a run's metadata records SACConfig() (fused_update aside: it chooses how the same step is computed)."""
    return replace(SACConfig.from_dict(meta["sac_config"]), fused_update=SACConfig().fused_update) == SACConfig()


checked = 0
for name, results in (("softac", runs), ("SB3", sb3)):
    for env_id, run in results.items():
        for meta in run["meta"]:
            assert used_the_defaults(meta), (name, env_id, meta["seed"])
            checked += 1
print(f"{checked} published runs of chapter 5's experiments, every one with SACConfig()"
      if checked else "no run of chapter 5's experiments is published yet")
for arm in (reading.hypothesis.a, reading.hypothesis.b):  # "with the same hyperparameters": every run it reads
    for task, by_seed in arm.runs.items():
        for seed, key in by_seed.items():
            meta = published_meta(plan.runs[key], plan.results_root)
            if meta is not None:
                assert used_the_defaults(meta), (arm.label, task, seed)

# %% [markdown]
# **The runs.** Every curve and table above is read from `book/results/` through the run plan, and each run's
# metadata beside its CSV records its configuration, versions, CPU, steps per second, core-hours and the command that
# made it. The listing below gives each of the chapter's runs with the gradient step it took. One field of
# `SACConfig` is not a hyperparameter: `fused_update` chooses how softac computes the same gradient step (chapter 4,
# "SAC's backward pass by hand"), and a run resumes with the one it started with. A run's metadata records it since
# the fused update became the default; the runs from before took `SAC.update`. A robot's seeds are pooled although
# some took the fused update and some `SAC.update`: a test pins the two to the same step on the same batch and noise,
# up to rounding, so they are one algorithm. They are not one trajectory. A rounding difference grows over 100k steps
# like any other, so the same seed run by the other update is another draw from the same distribution, not a repeat.
# Beyond the runs listed, the test suite trains every robot for 250 steps with a tiny configuration, which shows only
# that the code runs on it. The last lines count the runs by the CPU their metadata names.
#
# **Runs that were replaced.** Some of the chapter's seeds were run twice, and the later run replaced the earlier
# one's rows. The earlier runs could not be continued to 300k steps (they kept no checkpoint), so each 300k run started
# again from step 0, with the code of its day:
#
# * HalfCheetah seeds 0-2 first gave 6,067, 4,780 and 5,533 at 100k by `SAC.update` (commits d6c47d3, 1966bad,
#   2d18a15). Their 100k rows are now chapter 4's fused seeds 0-2, 4,094, 4,832 and 4,449 (8d1d7d7, a4b665b).
# * Hopper seeds 0 and 1 first gave 719 and 1,569 at 100k, before the run queue. Their reruns gave 610 and 699
#   (6550b53, 9744d1b).
#
# Seed 0's 6,067 against 4,094 shows the point above: the same seed by another update is another draw. The
# replacements lowered softac's numbers, so they did not favour it.
#
# **Why the declared comparison reads other runs.** `softac-below-sb3`'s softac arm is the book's one ten-seed SAC set
# per robot, which chapters 6 and 7's comparisons read too. On HalfCheetah its seeds 0-2 are this chapter's (chapter
# 4's fused seeds). On Hopper its seeds 0-2 are chapter 6's `ch06-twin-q`, the same configuration and seeds run again
# later with chapter 6's extra measurements: they ended at 782, 410 and 838, where this chapter's ended at 610, 699
# and 1,204. Both are draws from the same distribution; Table 5.4 uses the chapter's own, Tables 5.5 and 5.6 the
# arm's.

# %%
def update_of(meta):
    """The gradient step a softac run took, from its metadata."""
    fused = meta["sac_config"].get("fused_update")  # absent: the run predates the fused update
    return "fused" if fused else "SAC.update"


for name, results in (("softac", runs), ("SB3", sb3)):
    for env_id in ROBOTS:
        metas = results[env_id]["meta"] if env_id in results else []
        done = ", ".join(f"seed {m['seed']}: {m['steps_done']:,} steps"
                         + (f" ({update_of(m)})" if name == "softac" else "")
                         for m in sorted(metas, key=lambda m: m["seed"]))
        if done or name == "softac":
            print(f"{name:>6} {env_id:>15}: {done or 'not run with SACConfig() yet'}")
if not sb3:
    print("   SB3: no run committed yet (experiment ch05-sb3-100k; needs the [bench] extra)")
machines = {}  # CPU -> runs, over the chapter's runs and those its declared comparison reads
for results in (runs, sb3):
    for run in results.values():
        for meta in run["meta"]:
            machines.setdefault(meta["cpu"], set()).add(meta["run"])
for arm in (reading.hypothesis.a, reading.hypothesis.b):
    for by_seed in arm.runs.values():
        for key in by_seed.values():
            meta = published_meta(plan.runs[key], plan.results_root)
            if meta is not None:
                machines.setdefault(meta["cpu"], set()).add(key)
for cpu, keys in sorted(machines.items()):
    print(f"{len(keys):>3} run(s) on {cpu}")
if speed is not None:
    print(f"the speed measurement: {speed['cpu']}, {speed['threads']} threads, torch {speed['torch']}, "
          f"{speed['date']}: `{speed['command']}`")

# %% [markdown]
# **Three runs a side, on this chapter's own runs.** Table 5.4 sets chapter 5's own seeds 0-2 of each learner side by
# side at 100k steps. The three Hopper runs all ended above SB3's three: $P = 1$, the strongest result three seeds a
# side can give, and its two-sided p is 0.10 (the box). On HalfCheetah it went the other way: one pair in nine favours
# softac, $P = 1/9$, and a one-sided test for a loss gives p = 0.10. Neither robot says anything at 5%.

# %%
three_a_side = []  # Table 5.4: chapter 5's own seeds, three a side
for env_id in ("HalfCheetah-v5", "Hopper-v5"):
    ours, theirs = tables.at_step(runs.get(env_id), 100_000), tables.at_step(sb3.get(env_id), 100_000)
    if ours.size == theirs.size == 3:
        three_a_side.append(tables.three_a_side_row(env_id, ours, theirs))
if len(three_a_side) == 2:
    display(tables.table(three_a_side, caption="**Table 5.4.** Chapter 5's own seeds 0-2 at 100k steps, three a side: "
                                               "P(softac > SB3) and the exact rank test's p in each direction."))
    hopper, cheetah = (tables.at_step(runs[e], 100_000) for e in ("Hopper-v5", "HalfCheetah-v5"))
    sb3_hopper, sb3_cheetah = (tables.at_step(sb3[e], 100_000) for e in ("Hopper-v5", "HalfCheetah-v5"))
    assert hopper.min() > sb3_hopper.max()  # "all ended above SB3's three"
    assert np.isclose(stats.rank_test_p(hopper, sb3_hopper), 0.10)  # two-sided
    assert np.isclose(stats.probability_of_improvement(cheetah, sb3_cheetah), 1 / 9)  # "one pair in nine"
    assert np.isclose(stats.rank_test_p(sb3_cheetah, cheetah, alternative="greater"), 0.10)  # one-sided, a loss
else:
    print("chapter 5's three seeds of each learner are not all in on both robots: Table 5.4 is not shown")

# %% [markdown]
# **The declared comparison.** Chapter 5's `[[hypothesis]]` table as the run plan has it:

# %%
display(tables.Table(f"```toml\n{tables.declaration(plan, 'softac-below-sb3')}\n```"))

# %% [markdown]
# It was declared on 2026-12-23 (commit 8ee2dcd). By then 12 of the softac arm's 20 values were committed:
# HalfCheetah seeds 0-5 (`ch04-fused-halfcheetah-100k`, Dec 13-14) and Hopper seeds 0-2 (`ch06-twin-q`, Dec 14) and
# 3-5 (`ch07-undelayed-fresh`, Dec 15). So were 6 of the SB3 arm's: seeds 0-2 on both robots (`ch05-sb3-100k`,
# Dec 13-14). The direction, a loss, is the question's ("does speed cost return?"), not a choice made after seeing which
# learner came out ahead. But the test is not one declared before any run, and its p should be read at that
# strength. The relabelling p of Algorithm 5.2 is exact while the relabellings number at most 200,000; beyond that
# it is estimated from 100,000 drawn at random.
#
# The cell below keeps the text honest about the test: it records what the text says of each declared comparison.
# On the book's own results it fails if the reading disagrees; on other results (a test's made-up ones) it prints a
# note instead.

# %%
CLAIMED = {"softac-below-sb3": "not decided"}  # what this chapter's text says of each of its declared comparisons
assert set(CLAIMED) == set(readings), "every declared comparison of chapter 5 needs its word in the text"
for name, said in CLAIMED.items():
    state = "pending" if not readings[name].complete else "decided" if readings[name].decided else "not decided"
    if state == said:
        print(f"{name}: {state}, as the text says" + (f", p = {readings[name].comparison.p:.3g}"
                                                      if readings[name].complete else ""))
    else:
        assert not OWN_RESULTS, f"{name} is {state}: the text calls it {said}"
        print(f"note: {name} is {state} on these results; the text calls it {said}")

# %% [markdown]
# **The bullets, checked.** Each "What we learned" bullet is checked against the results, once all the runs behind
# it are in.

# %%
# the second bullet (every seed above random actions is asserted with the curves)
if all_in("ch05-robots-100k", "Ant-v5", 100_000):
    assert (tables.at_step(runs["Ant-v5"], 100_000) <= max(zero_returns["Ant-v5"])).all(), \
        "the second bullet: an Ant seed beats standing still at 100k"
else:
    print("not every Ant seed is in at 100k: 'no seed did' is not checked")
if all_in("ch05-humanoid-100k", "Humanoid-v5", 100_000):  # "Humanoid's one seed included"
    assert tables.at_step(runs["Humanoid-v5"], 100_000).min() > max(random_returns["Humanoid-v5"])
# the third bullet is asserted with Figure 5.5
# the fourth bullet: the record, by the mean of softac's seeds
RECORD = {("HalfCheetah-v5", 100_000): "below", ("Hopper-v5", 100_000): "below", ("Walker2d-v5", 100_000): "above",
          ("Ant-v5", 100_000): "below", ("HalfCheetah-v5", 300_000): "below", ("Hopper-v5", 300_000): "below"}
kinds, marks = tables.record_kinds(ROBOTS, runs), tables.spinning_up_marks()
for (env_id, step), said in RECORD.items():
    if all_in("ch05-robots-300k" if step == 300_000 else "ch05-robots-100k", env_id, step):
        assert kinds[(env_id, step)] == said, f"the fourth bullet: {env_id} at {step:,} is {kinds[(env_id, step)]}"
        if said == "below":  # "a fifth to over a quarter below"
            share = -tables.gap(tables.at_step(runs[env_id], step), marks[(env_id, step)])
            assert 0.19 <= share <= 0.30, f"the fourth bullet: {env_id} at {step:,} is {share:.1%} below"
    else:
        print(f"not every {env_id} seed is in at {step:,}: the record bullet is not checked there")
# the fourth bullet: against SB3 no loss is shown (the claim itself is checked with CLAIMED above)
print("the bullets agree with the results they can be checked on")

# %% [markdown]
# **How SB3 is run.** The plan's `sb3-sac` runs give SB3's SAC softac's hyperparameters, mapped by `softac.lab.sb3`.
# That covers the learning rate, batch, buffer, $\gamma$, $\tau$ and layers, the 5,000 random steps, the initial
# temperature of 1 and the target entropy $-\dim(\mathcal A)$ in the same normalised units. The runs are evaluated
# with softac's own `evaluate`. The losses are the same, the temperature's included (SB3's is in $\log\alpha$ too, eq.
# (log-temperature-loss)). The code differs in three places:
#
# * SB3 steps the temperature first in each update, and softac last. Both use the temperature from before its step in
#   the critic's target and the actor's loss. Both step it on the $\log\pi$ of the actor loss's sample. Only the
#   order of the random draws changes.
# * SB3 computes the tanh correction as $\log(1 - \tanh^2 u + 10^{-6})$. Where an action saturates, that stops falling
#   at $\log 10^{-6} \approx -13.8$ per joint; softac computes it exactly (`softac.distributions`).
# * SB3's replay buffer and networks are its own, with the same sizes and PyTorch's default initialisation.
#
# **Stable-Baselines3 in the queue.** The queue steps SB3 exactly as SB3's own `learn()` does; a test pins the weights
# equal, bit for bit. That costs nothing that `benchmarks/sb3_overhead.py` can resolve. It times both in CPU time,
# interleaved, on HalfCheetah-v5, and its differences lie within the timing's noise, in either direction; no result
# file of it is kept. SB3 saves a model's tensors as tensors, but the rest of it (spaces, schedules) and
# its replay buffer only by pickling, which this book never loads. So an SB3 run cannot resume: a stopped one starts
# over from step 0, and the queue does not start one that its deadline would cut short.
#
# **The units of the target entropy, before a fix.** softac once measured $\log\pi$, and so the target entropy, in
# environment units (the case chapter 4's "Which units" warns of). The fix changed nothing on HalfCheetah, Hopper,
# Walker2d or Ant, whose boxes are $[-1, 1]$ and where the two units agree; only Humanoid's target moves.

# %% [markdown]
# **The box's intervals, worked out.** These are the numbers behind the box "What n seeds can tell you". With four
# runs the IQM is the mean of the middle two, and a resample's is the worst run when at least three of its four draws
# are: $13/256 \approx 5.1\%$, again more than 2.5%. Only from five runs ($21/3125 \approx 0.7\%$) is the interval
# narrower than the range. The cell checks both, checks the 75% on a skewed distribution (an exponential), and
# simulates how often the "95%" interval of n normal returns holds the true IQM: about 89% of the time at five seeds,
# 93% at eight, and only at ten about the 95% it claims. It also checks the eight-seed rule of
# `softac.lab.stats.seeds_cell`, and draws the three-run case (Figure 5.4).

# %%
# the box's intervals worked out: four and five runs, three runs' 75%, the coverage simulation, Figure 5.4
assert np.isclose(stats.prob_resampled_iqm_is_the_worst(4), 13 / 256)
assert np.isclose(stats.prob_resampled_iqm_is_the_worst(5), 21 / 3125)
rng = np.random.default_rng(0)
example = rng.normal(1500, 600, size=5)
assert not stats.seed_statistics(example).interval_is_the_range  # five seeds: narrower than the range
assert stats.seed_statistics(example[:4]).interval_is_the_range  # four: the whole range
exponential = rng.exponential(1000.0, size=(20_000, 3))  # skewed "returns" with median 1000 log 2
median = 1000.0 * np.log(2)
straddles = np.mean((exponential.min(axis=1) < median) & (median < exponential.max(axis=1)))
print(f"three seeds from an exponential distribution straddle its median in {straddles:.1%} of 20,000 draws")
assert abs(straddles - 0.75) < 0.01
coverage = {}  # n -> how often the 95% percentile-bootstrap interval of n normal returns holds the true IQM (0)
for n in (3, 5, 8, 10):
    samples = rng.normal(0.0, 1.0, size=(1000, n))
    draws = np.take_along_axis(samples[:, None, :], rng.integers(0, n, size=(1000, 1000, n)), axis=2)
    low, high = np.quantile(trim_mean(draws, 0.25, axis=2), [0.025, 0.975], axis=1)
    coverage[n] = float(np.mean((low < 0.0) & (0.0 < high)))
print("how often a '95%' bootstrap interval holds the true IQM, 1,000 simulated sets of normal returns: "
      + ", ".join(f"{n} seeds {c:.0%}" for n, c in coverage.items()))
assert abs(coverage[3] - 0.75) < 0.04  # three seeds: the range, a 75% interval
assert round(coverage[5], 2) in (0.88, 0.89, 0.90) and round(coverage[8], 2) in (0.92, 0.93, 0.94)  # "89%", "93%"
assert coverage[5] < coverage[10] and 0.935 <= coverage[10] <= 0.965  # "only at ten about the 95% it claims"
seven, eight = rng.normal(1500, 600, size=7), rng.normal(1500, 600, size=8)
print(f"seven seeds: {stats.seeds_cell(seven)}; eight seeds: {stats.seeds_cell(eight)}")
assert stats.INTERVAL_SEEDS == 8 and "[" not in stats.seeds_cell(seven) and "[" in stats.seeds_cell(eight)
three = np.array([600.0, 700.0, 1200.0])  # three returns: the 27 equally likely resamples, and 20,000 drawn ones
every_resample = np.array([three[list(i)].mean() for i in np.ndindex(3, 3, 3)])
drawn = trim_mean(three[rng.integers(0, 3, size=(20_000, 3))], 0.25, axis=1)
low, high = np.quantile(drawn, [0.025, 0.975])
fig, ax = plt.subplots(figsize=(7, 2.8))
values, counts = np.unique(np.round(every_resample, 6), return_counts=True)
ax.bar(values, counts / 27, width=12, color="C0")
for x, text in ((low, "2.5% quantile"), (high, "97.5% quantile")):
    ax.axvline(x, color="C3", ls="--")
    ax.text(x, 0.2, f" {text}", color="C3", fontsize=8)
ax.plot(three, np.zeros(3), "kv", ms=9, label="the three seeds")
ax.set(xlabel="IQM (here the mean) of a resample", ylabel="probability")
ax.legend(fontsize=8)
plt.tight_layout()
plt.show()
assert low == three.min() and high == three.max()  # the "95% interval" of three seeds is their range
assert np.isclose(np.mean(every_resample == three.min()), 1 / 27)

# %% [markdown]
# **Figure 5.4.** The bootstrap for three returns (600, 700 and 1,200, black triangles): the IQM of each of the 27
# equally likely resamples, which with three runs is their mean. Each end value has probability $1/27$, more than
# 2.5%, so the 2.5% and 97.5% quantiles of 20,000 resamples (red) fall exactly on the worst and the best seed.

# %% [markdown]
# **The bootstraps, and why not `rliable`.** Across robots, the interval of the averaged $P(A > B)$ comes from a
# bootstrap that resamples each robot's runs separately (a "stratified" bootstrap), so every resample keeps every robot;
# the relabelling test works the same way, relabelling within each robot. softac computes intervals over seeds in two
# ways. One robot's IQM interval (`seed_statistics`, the check that the interval is the range) uses SciPy:
# `scipy.stats.trim_mean(x, 0.25)` and `scipy.stats.bootstrap`, percentile method, $B = 50{,}000$, the defaults of the
# `rliable` package that accompanies Agarwal et al. The tables' cells (`seeds_cell`) and the declared test's intervals
# (`difference_interval`, `probability_interval`) resample with NumPy, percentile method, `BOOTSTRAP_DRAWS` = 20,000
# draws. softac does not use `rliable` itself. That package installs cleanly with this project's pins (checked with
# `pip install --dry-run rliable`), but brings ten packages (arch, statsmodels, pandas, seaborn, absl-py and their
# dependencies) for what is, per robot, these two SciPy calls:

# %%
assert stats.BOOTSTRAP_RESAMPLES == 50_000 and stats.BOOTSTRAP_DRAWS == 20_000  # the two bootstraps, as said
source(stats.iqm_confidence_interval)

# %% [markdown]
# **The exported actors.** The check behind Figure 5.6 could fail: replaying the run's evaluation at a step (its 10
# episodes, seeded `seed + 10000 + step`) with the exported actor must give the published return, to the CSV's
# rounding of 0.01. Each row shows the lowest seed whose actor passes, at the largest step it passes at. The run queue
# exports a small actor file (`<env>_seed<k>_actor.pt`: configuration, bounds,
# actor weights, loaded with `weights_only=True`) when a run finishes the step count it is being trained to, where an
# experiment asks for one (the 100k runs). Files exported before the queue recorded it hold no step count; newer ones
# have `steps_done`. A run trained straight to 300k, or rerun from scratch, leaves an older run's file in place until
# it finishes. So the label of Figure 5.6 is checked by replaying the run's evaluation, whatever the file says, and a
# file that does not replay it is named above the figure with the two returns.
#
# **What a rerun costs.** Every published run records its compute (`env_steps_per_s` and `core_hours` in its
# metadata). From the finished runs, the core-hours per environment step of each algorithm, robot and configuration
# give what rerunning every run of this chapter costs, each at the largest step count the plan needs. A robot or
# algorithm with no finished run yet is estimated from the others and marked "estimated"; with no finished run at all
# the cost is unknown. Two kinds of run overstate what a rerun with today's code costs, and each line counts them. Runs
# from before the queue recorded CPU time were timed by the wall clock on a busy 2-core machine, so their figures are
# upper bounds. And runs that took `SAC.update` spent more per step than the fused update does.

# %%
cost = rerun_cost(plan, chapter=5)
cpus = sorted({meta["cpu"] for results in (runs, sb3) for run in results.values() for meta in run["meta"]})
by_group: dict = {}
for row in cost:
    group = by_group.setdefault((row["algo"], row["env_id"], row["steps"]),
                                {"runs": 0, "core_hours": 0.0, "measured": row["measured"], "basis": set()})
    group["runs"] += 1
    group["core_hours"] = None if row["core_hours"] is None else group["core_hours"] + row["core_hours"]
    group["basis"] |= set(row["measured_by"])


def basis_note(keys):
    """How many of the finished runs a figure is measured by timed wall clock only, or took SAC.update."""
    metas = [published_meta(plan.runs[key], plan.results_root) for key in sorted(keys)]
    by_wall = sum(not meta.get("cpu_time_s") for meta in metas)
    by_reference = sum(plan.runs[key].algo == "sac" and not meta["sac_config"].get("fused_update")
                       for key, meta in zip(sorted(keys), metas))
    notes = ([f"{by_wall} timed by wall clock only"] if by_wall else []) + (
        [f"{by_reference} by SAC.update"] if by_reference else [])
    return f"from {len(metas)} finished run(s)" + "".join(f", {note}" for note in notes)


for (algo, env_id, steps), group in by_group.items():
    figure = "unknown" if group["core_hours"] is None else f"{group['core_hours']:5.1f} core-hours"
    print(f"{algo:>8} {env_id:>15} x {group['runs']} seed(s) to {steps:>7,} steps: {figure}"
          + ("" if group["core_hours"] is None else f" ({'' if group['measured'] else 'estimated, '}"
                                                    f"{basis_note(group['basis'])})"))
if any(group["core_hours"] is None for group in by_group.values()):
    print("\nno run of the plan has finished yet: what a rerun costs is unknown until one has")
else:
    total = sum(group["core_hours"] for group in by_group.values())
    print(f"\nall of chapter 5: about {total:.0f} core-hours on {', '.join(cpus) or 'this machine'}; "
          f"`softac runs work --jobs N` spreads them over N cores (about {total / 2:.0f} hours on 2)")
