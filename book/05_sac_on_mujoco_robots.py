# ---
# jupyter:
#   jupytext:
#     formats: ipynb,py:percent
#     text_representation:
#       extension: .py
#       format_name: percent
#       format_version: '1.3'
#       jupytext_version: 1.19.7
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
# shows the learning curves as the SAC paper does (mean over seeds, band from the worst to the best seed), and sets
# them beside the published record, with each figure's conditions.
#
# ## The robots
#
# All are simulated in MuJoCo, pay for moving forward, and are *truncated* after 1000 steps: a time limit that is not
# part of the task, so the critic still bootstraps there. Four of the five also *terminate* an episode when the robot
# is "unhealthy": a real end, which must not be bootstrapped (chapter 4's contract). The rules, with Gymnasium's v5
# defaults (z is the torso's height, "angle" the torso's pitch; every bound is strict unless marked):
#
# * **HalfCheetah**: a planar two-legged "cat"; it observes its torso's height and pitch, its joint angles and all
#   velocities (not its x position), drives 6 joints (thigh, shin, foot of each leg), and is paid forward velocity
#   minus a small control cost. It has **no termination rule**: it can flip onto its back, and the episode simply goes
#   on until the time limit.
# * **Hopper**: a planar one-legged hopper with 3 actuated joints; paid forward velocity plus 1 per step for staying
#   healthy, minus a control cost. Terminates unless z > 0.7, -0.2 < angle < 0.2 and every other entry of the state
#   (joint angles, all velocities) lies in (-100, 100). The observation clips velocities to [-10, 10]; the rule reads
#   the true ones.
# * **Walker2d**: a planar biped, 6 actuated joints, the same reward structure as Hopper. Terminates unless
#   0.8 < z < 2 and -1 < angle < 1.
# * **Ant**: a four-legged robot in 3-D, 8 actuated joints; observations include contact forces; paid forward velocity
#   plus 1 per step for staying healthy, minus control and contact costs. Terminates unless the state is finite and
#   0.2 <= z <= 1 (inclusive).
# * **Humanoid**: a 3-D humanoid, 17 actuated joints, 348 observations; paid 1.25 times its forward velocity plus 5
#   per step for staying healthy, minus control and contact costs. Terminates unless 1 < z < 2.
#
# The sizes, as Gymnasium reports them (`softac.envs.make_env` is `gymnasium.make` without a deprecation notice that
# HalfCheetah's model file makes MuJoCo print):

# %%
import inspect
import os
import tempfile
from dataclasses import replace
from pathlib import Path

import matplotlib.pyplot as plt
import numpy as np
from scipy.special import comb
from scipy.stats import mannwhitneyu, trim_mean

from softac import quick_mode
from softac.envs import make_env
from softac.plotting import plot_learning_curves
from softac.results import (PUBLISHED, comparison_table, filmstrip, iqm_confidence_interval,
                            prob_resampled_iqm_is_the_worst, rerun_cost, seed_statistics, statistics_at,
                            what_the_numbers_support)
from softac.runs import load_plan
from softac.sac import SAC, SACConfig
from softac.train import train

os.environ.setdefault("MUJOCO_GL", "egl")
QUICK = quick_mode()
ROBOTS = ["HalfCheetah-v5", "Hopper-v5", "Walker2d-v5", "Ant-v5", "Humanoid-v5"]
STATED = {"HalfCheetah-v5": (6, 1.0), "Hopper-v5": (3, 1.0), "Walker2d-v5": (6, 1.0), "Ant-v5": (8, 1.0),
          "Humanoid-v5": (17, 0.4)}  # the joints and the box's half-width that the text above gives
for env_id in ROBOTS:
    env = make_env(env_id)
    print(f"{env_id:>15}: observes {env.observation_space.shape[0]:>3} numbers, actuates {env.action_space.shape[0]:>2} "
          f"joints in [{env.action_space.low.min():g}, {env.action_space.high.max():g}], {env.spec.max_episode_steps} steps at most")
    joints, half_width = STATED[env_id]
    assert env.action_space.shape == (joints,) and env.spec.max_episode_steps == 1000
    assert np.allclose(env.action_space.low, -half_width) and np.allclose(env.action_space.high, half_width)
assert env.observation_space.shape == (348,)  # Humanoid, the last

# %% [markdown]
# The termination rules, checked on the environments themselves: each robot is put into a state that breaks its rule
# (HalfCheetah: upside down) and stepped once with zero torque; then each runs one episode of uniformly random actions.
# The claim that could fail: exactly the four robots with a health rule report `terminated`, and HalfCheetah's
# random episode ends only by truncation, at step 1000. A second cell probes every bound stated above on both sides
# and exactly on it, from each robot's healthy starting state, through the environment's own `is_healthy`: a wrong
# number or a wrong strictness in the list above fails it.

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
# ## One hyperparameter set
#
# The long runs below use `SACConfig()` as it is. Most of it is the hyperparameter table of the SAC paper (Haarnoja et
# al., "Soft Actor-Critic Algorithms and Applications", 2018): Adam with learning rate $3\cdot10^{-4}$, batch 256,
# replay buffer $10^6$, $\gamma = 0.99$, $\tau = 0.005$, two hidden layers of 256, one gradient step per environment
# step, and target entropy $-\dim(\mathcal A)$. Two values are *not* in that table:
#
# * `random_steps = 5000` uniformly random actions before learning starts. This is our choice; it is the value of
#   CleanRL's `learning_starts`. Others differ: softlearning (the authors' code) warms up with 10 episodes' worth,
#   10,000 steps on these robots; Spinning Up uses 10,000; Stable-Baselines3's default `learning_starts` is 100.
# * `init_alpha = 1`: softlearning's starting temperature ($\log\alpha = 0$).
#
# Nothing is tuned per robot.
#
# **Units of the target entropy.** softac measures $\log\pi$, and so the entropy that the temperature steers toward
# $-\dim(\mathcal A)$, in the normalised action $y \in [-1, 1]^d$, before the rescale $a = c + s \odot y$ to the
# environment's box (chapter 4). In environment units the entropy would be larger by $\sum_i \log s_i$. For
# HalfCheetah, Hopper, Walker2d and Ant the box is $[-1, 1]$ in every joint: $s_i = 1$, $\log 1 = 0$, the two units
# agree, and nothing about these four robots depends on the choice. Humanoid's box is $[-0.4, 0.4]$: $\sum_i \log s_i
# = 17 \log 0.4 \approx -15.6$. Measured in environment units (as softac did before a fix to its units), the target
# $-17$ would ask for a normalised entropy of about $-1.4$, a far more random policy than the paper's $-17$, and the
# entropy bonus in the critic's target would become a constant penalty of $15.6\,\alpha$ per step, which on a robot
# that terminates rewards falling early. The check below computes $\sum_i \log s_i$ from each robot's box.

# %%
print(SACConfig())
for env_id in ROBOTS:
    env = make_env(env_id)
    scale = (env.action_space.high - env.action_space.low) / 2
    agent = SAC.for_env(env, SACConfig(hidden=(8, 8), buffer_size=1000))
    shift = float(np.log(scale.astype(np.float64)).sum())
    print(f"{env_id:>15}: target entropy {agent.target_entropy:>5.0f} (normalised units); "
          f"sum log scale = {shift:+.2f}, so environment units would move it by that much")
    assert agent.target_entropy == -env.action_space.shape[0]
    assert (shift == 0.0) == (env_id != "Humanoid-v5")
assert np.isclose(shift, 17 * np.log(0.4), atol=1e-5)  # Humanoid, the last robot: -15.58

# %% [markdown]
# ## A short run
#
# The training loop on a MuJoCo robot, in seconds: HalfCheetah for 300 steps with a tiny configuration (hidden layers of
# 32, batch 32, 150 random steps), not `SACConfig()`. It checks that the loop runs on a robot, not that it learns, and
# it is the same in quick and full mode. What 20k steps of `SACConfig()` give is not retrained here: full mode prints
# the first 20k steps of the committed seed 0 of the run plan's `ch05-robots-100k` (below), evaluated every 5k steps
# with 10 deterministic episodes; its first 5k steps are uniformly random actions (`random_steps`). The learning
# curves below show all of its committed steps, beside the other seeds and robots.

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
    print("SACConfig(), HalfCheetah-v5 seed 0 as committed:",
          ", ".join(f"{row['step']:,} steps {row['return_mean']:.1f}" for row in first_20k))

# %% [markdown]
# ## The learning curves
#
# The long runs are declared in the book's run plan, `book/runs.toml`, and trained by its run queue: `softac runs
# status` shows what is done and what is left, and `softac runs work --jobs 2 --hours 3` trains whatever is
# unfinished, checkpointing so that any stop loses nothing. Chapter 5 names four experiments there:
#
# * `ch05-robots-100k`: HalfCheetah, Hopper, Walker2d and Ant, seeds 0, 1, 2, 100k steps each;
# * `ch05-sb3-100k`: Stable-Baselines3's SAC (below) on HalfCheetah and Hopper, seeds 0, 1, 2, 100k steps;
# * `ch05-robots-300k`: HalfCheetah and Hopper continued from their 100k checkpoints to 300k steps;
# * `ch05-humanoid-100k`: Humanoid, one seed, if time allows.
#
# Each run evaluates the deterministic policy for 10 episodes every 5k steps (seeded `seed + 10000 + step`) and
# publishes `book/results/<folder>/<env>_seed<k>.csv` with a metadata file beside it (configuration, versions, CPU,
# steps per second, core-hours, the command). The set takes many hours on 2 cores. Whatever has been committed is
# plotted here, read through the plan; where seeds have reached different steps, each point uses the seeds that
# have reached it, and the mean is dashed there (the band narrows to a line where only one has).
#
# **Stable-Baselines3 beside it.** The plan's `sb3-sac` runs use SB3's SAC with the same hyperparameters, mapped by
# `softac.sb3` (learning rate, batch, buffer, $\gamma$, $\tau$, layers, `learning_starts = random_steps = 5000`, initial
# temperature 1, target entropy $-\dim(\mathcal A)$ in the same normalised units), and the same evaluation, with
# softac's own `evaluate`. The queue steps SB3 exactly as SB3's own `learn()` does (a test pins the weights equal,
# bit for bit), at no cost that `benchmarks/sb3_overhead.py` can resolve: it times both in CPU time, interleaved, on
# HalfCheetah-v5, and its differences lie within the timing's noise, in either direction (one run on this book's
# loaded 2-core machine: 19.0 against 20.8 CPU-ms per learning step, the step-by-step driver the faster; no result
# file is kept). The algorithm is the same, and so is each of its losses (SB3's temperature loss is in $\log\alpha$
# too, eq. (log-temperature-loss)); the code is not. SB3 steps the temperature first in each update and softac last,
# which changes only the order in which random numbers are drawn: both use the temperature from before its step in
# the critic target and the actor loss, and both step it on the $\log\pi$ of the actor loss's sample. SB3 computes
# the tanh correction as $\log(1 - \tanh^2 u + 10^{-6})$, which stops falling at $\log 10^{-6} \approx -13.8$ per joint
# where an action saturates, where softac computes it exactly (`softac.distributions`); its replay buffer and networks
# are its own (the same sizes and PyTorch's default initialisation). SB3 saves a model's tensors as tensors, but the
# rest of it (spaces, schedules) and its replay buffer only by pickling, which this book never loads, so an SB3 run
# cannot resume: a stopped one starts over from step 0, and the queue does not start one that its deadline would cut
# short.

# %% [markdown]
# What has been run, read from the metadata committed beside each result (a robot missing here has not run with
# `SACConfig()`: only for 250 steps with a tiny configuration, in the test suite). One field of `SACConfig` is not a
# hyperparameter: `fused_update` chooses how softac computes the same gradient step (chapter 4, "SAC's backward pass
# by hand"), and a run resumes with the one it started with. The check below allows either; each softac run is listed
# with the update it took (a run's metadata records it since the fused update became the default; the runs from
# before took `SAC.update`).

# %%
plan = load_plan()  # book/runs.toml
runs = {}  # softac: every robot, with the 300k experiment's longer rows where it has them
for experiment in ("ch05-robots-100k", "ch05-humanoid-100k", "ch05-robots-300k"):
    runs.update(plan.results(experiment))
sb3 = plan.results("ch05-sb3-100k")


def update_of(meta):
    """The gradient step a softac run took, from its metadata."""
    fused = meta["sac_config"].get("fused_update")  # absent: the run predates the fused update
    return "fused" if fused else "SAC.update"


for name, results in (("softac", runs), ("SB3", sb3)):
    for env_id in ROBOTS:
        metas = results[env_id]["meta"] if env_id in results else []
        for meta in metas:  # every committed run used the default hyperparameters, unchanged
            used = SACConfig.from_dict(meta["sac_config"])
            assert replace(used, fused_update=SACConfig().fused_update) == SACConfig(), (name, env_id, meta["seed"])
        done = ", ".join(f"seed {m['seed']}: {m['steps_done']:,} steps" + (f" ({update_of(m)})" if name == "softac" else "")
                         for m in sorted(metas, key=lambda m: m["seed"]))
        if done or name == "softac":
            print(f"{name:>6} {env_id:>15}: {done or 'not run with SACConfig() yet'}")
if not sb3:
    print("   SB3: no run committed yet (experiment ch05-sb3-100k; needs the [bench] extra)")

# %% [markdown]
# The curves, with two policies that learn nothing, five episodes each: uniformly random actions (dotted) and zero
# torque in every joint (dash-dotted). The claim that could fail: every seed, softac's or SB3's, that has reached 100k
# steps scores above the best of the five random episodes. That is the weakest sign of learning, and on a robot paid
# for staying healthy it is too weak: random torques end Ant's episodes early and pay control costs, while zero torque
# lets it stand for all 1000 steps and collect its healthy reward, about 1,000, so a policy that moves but ends its
# episodes early can score less than one that stands still. Each seed at 100k is therefore also set beside the best
# zero-torque episode, printed, not asserted: a seed below it has learned less than standing still. (The first point of each curve, at 5k steps, is the untrained actor, whose
# deterministic action is close to zero: on Ant it is the zero-torque score.) That is still not the papers' claim of
# reliability; the statistics below are for that.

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
        stats = statistics_at(results[env_id], 100_000) if env_id in results else None
        if stats is not None:
            best_random, best_zero = max(random_returns[env_id]), max(zero_returns[env_id])
            print(f"{name:>6} {env_id:>15}: seeds at 100k {stats.worst:,.0f} to {stats.best:,.0f}; best random "
                  f"episode {best_random:,.0f}, best zero-torque episode {best_zero:,.0f}")
            assert stats.worst > best_random, (name, env_id)
            if stats.worst <= best_zero:
                below_standing.append((name, env_id, sum(r <= best_zero for r in stats.returns), stats.n_seeds))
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
                plot_learning_curves(ax, run["steps"], run["returns"], label=f"{name}, seeds {run['seeds']}", color=color)
        ax.axhline(np.mean(random_returns[env_id]), color="gray", ls=":", label="uniformly random actions")
        ax.axhline(np.mean(zero_returns[env_id]), color="gray", ls="-.", label="zero torque")
        ax.set(title=env_id, xlabel="environment step", ylabel="deterministic return")
        ax.legend(fontsize=8)
    fig.suptitle("mean over seeds, band from the worst to the best seed")
    plt.tight_layout()
    plt.show()
else:
    print("no results under book/results yet")

# %% [markdown]
# ## Statistics over seeds
#
# A handful of seeds is a small sample from a wide distribution: seeds of one configuration can end far apart (the
# worst-to-best ranges in the table below). Agarwal et al. ("Deep Reinforcement Learning at the Edge of the
# Statistical Precipice", 2021) recommend reporting, instead of a mean with no interval, the **interquartile mean**
# (IQM: the mean of the middle half of the runs, less swayed by one failed or one lucky seed than the mean, using
# more of them than the median) with a **stratified bootstrap** confidence interval: resample the runs with replacement within each task, recompute the
# statistic, and take the interval between the 2.5th and 97.5th percentiles of the resampled values. For one robot
# at a time, "within each task" means a bootstrap over that robot's seeds, which is what is done here. With $n$
# returns sorted, $x_{(1)} \le \dots \le x_{(n)}$, and $k = \lfloor n/4 \rfloor$:
#
# $$\mathrm{IQM}(x) = \frac{1}{n - 2k} \sum_{i=k+1}^{n-k} x_{(i)},$$
#
# $$\mathrm{CI}_{95\%} = \big[\,q_{0.025},\ q_{0.975}\,\big] \text{ of } \{\mathrm{IQM}(x^{*b})\}_{b=1}^{B}, \tag{iqm-bootstrap}$$
#
# where each $x^{*b}$ is $n$ returns drawn from $x$ with replacement.
#
# softac computes both with SciPy (`scipy.stats.trim_mean(x, 0.25)` and `scipy.stats.bootstrap`, percentile method,
# $B = 50{,}000$: the defaults of the `rliable` package that accompanies the paper). It does not use `rliable`
# itself: that installs cleanly with this project's pins (checked with `pip install --dry-run rliable`), but brings
# ten packages (arch, statsmodels, pandas, seaborn, absl-py and their dependencies) for what is, per robot, these
# two SciPy calls.

# %%
print(inspect.getsource(iqm_confidence_interval))

# %% [markdown]
# The IQM of each robot's seeds at its last committed step, beside their mean: with fewer than four seeds nothing is
# trimmed and the two agree. On five made-up seeds, one of which failed, the mean, the median and the IQM all differ.
# %%
for env_id, run in sorted(runs.items()):
    final = run["returns"][:, -1]
    final = final[np.isfinite(final)]
    iqm = trim_mean(final, 0.25)
    print(f"{env_id}: {len(final)} seed(s) at {int(run['steps'][-1]):,} steps: IQM {iqm:,.0f}, mean {final.mean():,.0f}")
    if len(final) < 4:  # floor(n/4) = 0: nothing is trimmed
        assert np.isclose(iqm, final.mean())
toy = np.array([3200.0, 2900.0, 3100.0, 400.0, 2500.0])  # five seeds, one of which failed
print(f"five seeds {toy}: mean {toy.mean():,.0f}, median {np.median(toy):,.0f}, IQM {trim_mean(toy, 0.25):,.0f}")
assert np.isclose(trim_mean(toy, 0.25), np.mean([2500.0, 2900.0, 3100.0]))  # one seed dropped at each end
assert len({round(toy.mean()), round(np.median(toy)), round(trim_mean(toy, 0.25))}) == 3

# %% [markdown]
# **What three seeds can say.** A resample's IQM is the worst seed whenever enough of its $n$ draws are the worst
# seed: all three for $n = 3$ (probability $1/27 \approx 3.7\%$); three of the four for $n = 4$, where the IQM is the
# mean of the middle two ($13/256 \approx 5.1\%$). Both exceed the 2.5% in each tail, so with up to four seeds the 95%
# interval is exactly the range from the worst to the best seed; from five seeds ($21/3125 \approx 0.7\%$) it is
# narrower. Nor is that range a 95% interval for anything: $n$ seeds drawn from any continuous distribution straddle
# its median with probability $1 - 2 \cdot 2^{-n}$ (all above it, or all below, are the two misses), 75% for three
# seeds and 87.5% for four, and for a symmetric distribution the median is also its IQM. So a three-seed "95%
# interval" says where these seeds fell, and misses the middle of the distribution they came from about one time in
# four. The claims that could fail: the probabilities, computed (`prob_resampled_iqm_is_the_worst`) and compared with
# 2.5%; for every robot and step count with two to four seeds committed, the computed interval equals the
# worst-to-best range, and with five seeds it does not; and the 75%, by simulation on a skewed distribution.

# %%
for n in (2, 3, 4, 5, 10):
    print(f"{n:>2} seeds: P(a resample's IQM is the worst seed) = {prob_resampled_iqm_is_the_worst(n):.4f}; "
          f"P(the seeds straddle the median) = {1 - 2 * 0.5 ** n:.3f}")
assert [n for n in range(2, 11) if prob_resampled_iqm_is_the_worst(n) > 0.025] == [2, 3, 4]
rng = np.random.default_rng(0)
example = rng.normal(1500, 600, size=5)
assert not seed_statistics(example).interval_is_the_range and seed_statistics(example[:4]).interval_is_the_range
exponential = rng.exponential(1000.0, size=(20_000, 3))  # skewed "returns" with median 1000 log 2
median = 1000.0 * np.log(2)
straddles = np.mean((exponential.min(axis=1) < median) & (median < exponential.max(axis=1)))
print(f"three seeds from an exponential distribution straddle its median in {straddles:.1%} of 20,000 draws")
assert abs(straddles - 0.75) < 0.01
for name, results in (("softac", runs), ("SB3", sb3)):
    for env_id, run in sorted(results.items()):
        for step in (100_000, 300_000):
            stats = statistics_at(run, step)
            if stats is not None and stats.n_seeds in (2, 3, 4):
                assert stats.interval_is_the_range, (name, env_id, step, stats)

# %% [markdown]
# ## Beside the published record
#
# Each published figure is quoted with its source and conditions. The Spinning Up and SAC-paper figures were read off
# plots (marked ~); Spinning Up used a fixed $\alpha = 0.2$, a learning rate of $10^{-3}$ and batch 100, evaluated
# every 10k steps and smoothed its mean curve over a window of 11 epochs, so its value at a step averages
# evaluations from well before and after it. CleanRL's figures are the returns of its training episodes, taken with
# the exploring stochastic policy, not a deterministic evaluation. Each published figure is a mean over its seeds
# (the SB3 zoo's is one run); softac's and SB3's rows give a median and an IQM, which for three seeds is their mean.
# Gymnasium's v5 robots differ from the v1-v4 ones of the sources (Ant the most: Gymnasium's notes list changes to
# its observation, its contact cost and its healthy reward), so only large gaps mean anything. For softac and for
# SB3 each row gives the median over seeds with the worst and best seed and the number of seeds that reached that
# step, then the IQM with its 95% bootstrap interval, eq. (iqm-bootstrap).

# %%
print(comparison_table(runs, sb3))
print()
for name, results in (("softac", runs), ("SB3", sb3)):
    for env_id, run in sorted(results.items()):
        reached = np.isfinite(run["returns"]).sum(axis=1)
        print(f"{name} {env_id}: seeds {run['seeds']} have reached steps {[int(run['steps'][n - 1]) for n in reached]}")

# %% [markdown]
# What these numbers support, robot by robot. The sentences are generated from the committed results (by
# `softac.results.what_the_numbers_support`), so they stay true as runs are added: each compares the IQM's interval
# with the published mark at that step, and, where SB3 has run, softac's seeds with SB3's through an exact two-sided
# Mann-Whitney rank test (with three seeds each, the smallest p-value it can give is $2/\binom{6}{3} = 0.10$: of the
# 20 equally likely ways to split six ranks into two sets of three, only the two complete separations are as extreme).
# Humanoid, which has no Spinning Up mark, gets its sentence too. Where a learner's seeds at 100k score no more than
# standing still with zero torque (the curves above), the sentence says so: a published mark inside the interval then
# says only that the source was there too, not that either learned to beat doing nothing.

# %%
smallest_p = mannwhitneyu([0.0, 1.0, 2.0], [3.0, 4.0, 5.0], alternative="two-sided", method="exact").pvalue
assert np.isclose(smallest_p, 2 / comb(6, 3)) and f"{smallest_p:.2f}" == "0.10"  # three seeds each, separated
planned = {(item.run.env_id, item.steps) for item in plan.items if item.chapter == 5}
for env_id in ROBOTS:
    for step in (100_000, 300_000):
        mark = PUBLISHED.get(("Spinning Up", env_id, step))
        if mark is None and (env_id, step) not in planned:
            continue
        ours = statistics_at(runs[env_id], step) if env_id in runs else None
        theirs = statistics_at(sb3[env_id], step) if env_id in sb3 else None
        text = what_the_numbers_support(env_id, step, ours, theirs, mark)
        for name, below_on, below, n in below_standing if step == 100_000 else []:
            if below_on == env_id:
                text += (f" {below} of {name}'s {n} seeds here score no more than the best zero-torque episode "
                         f"({max(zero_returns[env_id]):,.0f}): those seeds have not yet beaten standing still.")
        print(text, end="\n\n")
widths = {env_id: (s.iqm_interval[1] - s.iqm_interval[0]) / abs(s.iqm) for env_id, run in runs.items()
          if (s := statistics_at(run, 100_000)) is not None and s.iqm_interval is not None}
if widths:
    widest = max(widths, key=widths.get)
    print(f"widest interval at 100k relative to its IQM: {widest}, {widths[widest]:.0%} of it "
          f"(the others: {', '.join(f'{e} {w:.0%}' for e, w in widths.items() if e != widest) or 'none yet'})")

# %% [markdown]
# ## What a rerun costs
#
# Every published run records its compute (`env_steps_per_s` and `core_hours` in its metadata). From the finished
# runs, the core-hours per environment step of each algorithm, robot and configuration give what rerunning every run
# of this chapter costs, each at the largest step count the plan needs (a robot or algorithm with no finished run yet
# is estimated from the others, marked "estimated": for Humanoid, the largest model with 348 inputs, that estimate
# from smaller robots is likely low; with no finished run at all the cost is unknown). Two kinds of run overstate what
# a rerun with today's code costs, and each line counts how many of the runs it is measured by are of either kind:
# runs from before the queue recorded wall time, not CPU time, on a busy 2-core machine, so their figures are upper
# bounds; and runs that took `SAC.update` (those from before the fused update became the default) spent more per step
# than the fused update does.

# %%
from softac.runs import published_meta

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

# %% [markdown]
# ## A filmstrip
#
# MuJoCo renders offscreen through EGL (`MUJOCO_GL=egl`), no display needed. The run queue exports a small actor file
# (`<env>_seed<k>_actor.pt`: configuration, bounds, actor weights, loaded with `weights_only=True`) when a run
# finishes the step count it is being trained to, where an experiment asks for one (the 100k runs). Files exported
# before the queue recorded it hold no step count (newer ones have `steps_done`), and a run trained straight to 300k,
# or rerun from scratch, leaves an older run's file in place until it finishes; so before a policy is shown it is
# checked to be the one its label names, whatever the file says. The claim that could fail:
# replaying the run's evaluation at that step (its 10 episodes, seeded `seed + 10000 + step`) with the exported actor
# gives exactly the committed return (which the CSV rounds to 0.01). Each robot's row shows the lowest seed whose
# actor passes, at the largest step count of the plan it passes at; an actor that passes at none is reported and not
# shown, and a robot without one shows an untrained policy, labelled as such.

# %%
from softac.results import exported_actors
from softac.train import evaluate

exported = {**exported_actors(plan, "ch05-robots-100k"), **exported_actors(plan, "ch05-humanoid-100k")}
chapter_steps = {}  # run key -> the step counts chapter 5's experiments train it to
for item in plan.items:
    if item.chapter == 5:
        chapter_steps.setdefault(item.run.key, set()).add(item.steps)


def step_reproduced(env_id, seed, actor_path):
    """The largest of the run's step counts at which the exported actor replays the committed evaluation, or None."""
    run = next(item.run for item in plan.items_of("ch05-robots-100k") + plan.items_of("ch05-humanoid-100k")
               if (item.run.env_id, item.run.seed) == (env_id, seed))
    committed = runs[env_id]["returns"][runs[env_id]["seeds"].index(seed)]
    agent = SAC.load_actor(actor_path)
    for step in sorted(chapter_steps[run.key], reverse=True):
        where = np.flatnonzero(runs[env_id]["steps"] == step)
        if len(where) and np.isfinite(committed[where[0]]):
            replayed = evaluate(agent, make_env(env_id), run.eval_episodes, seed=seed + 10_000 + step).mean()
            if abs(replayed - committed[where[0]]) <= 0.006:
                return step
            print(f"{env_id} seed {seed}: its exported actor gives {replayed:,.2f} on the evaluation at {step:,} "
                  f"steps, where the run committed {committed[where[0]]:,.2f}: the file is not that run's policy there")
    return None


shown = {}  # env_id -> (seed, step, actor file): the policy each robot's row and animation show
for (env_id, seed), actor_path in exported.items():  # sorted by robot, then seed
    if env_id not in shown and env_id in runs and seed in runs[env_id]["seeds"]:
        step = step_reproduced(env_id, seed, actor_path)
        if step is not None:
            shown[env_id] = (seed, step, actor_path)
n_frames, every = (3, 4) if QUICK else (5, 8)
fig, axes = plt.subplots(4, n_frames, figsize=(2.6 * n_frames, 2.3 * 4), squeeze=False)
for row, env_id in enumerate(ROBOTS[:4]):
    if env_id in shown:
        seed, step, actor_path = shown[env_id]
        agent, label = SAC.load_actor(actor_path), f"trained, seed {seed}, {step:,} steps"
    else:
        agent = SAC.for_env(make_env(env_id), SACConfig(buffer_size=1000))
        label = "untrained (no checked exported actor)"
    frames = filmstrip(agent, env_id, n_frames=n_frames, every=every)
    for i, ax in enumerate(axes[row]):
        ax.set(xticks=[], yticks=[])
        if i < len(frames):
            ax.imshow(frames[i])
            ax.set_title(f"t = {every * i}", fontsize=8)
    axes[row][0].set_ylabel(f"{env_id}\n{label}", fontsize=8)
    assert all(frame.shape == (240, 320, 3) and frame.std() > 0 for frame in frames)
    print(f"{env_id:>15}: {label}")
plt.tight_layout()
plt.show()

# %% [markdown]
# The same policies moving: one deterministic episode each, its first 5 simulated seconds (less if the robot falls),
# the camera following the robot and the GIF playing at the simulator's own speed (`softac.book.policy_animation`).

# %%
from softac.book import policy_animation, show_animations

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
# ## What the measurements support
#
# * `SACConfig()`, unchanged, has run on the robots and to the steps listed in the table of runs above, and nowhere
#   else: the test suite trains every robot for 250 steps with a tiny configuration, which shows only that the code
#   runs on each of them. "One configuration for every robot" is a claim this chapter checks on the robots with
#   committed runs, not on the others.
# * Every seed, softac's or SB3's, that has reached 100k steps scores above the best of five uniformly random
#   episodes on its robot (asserted with the curves). That much is learned on each robot with such a seed; whether
#   it beats standing still with zero torque, the stronger baseline on a robot paid for staying healthy, is printed
#   with the curves, robot by robot, and where a seed does not, 100k steps of this configuration have not yet learned
#   to beat doing nothing there. How well, and how reliably, is what the statistics are for.
# * A robot's seeds are pooled although some took the fused update and some `SAC.update` (listed with the table of
#   runs): a test pins the two to the same step on the same batch and noise, up to rounding, so they are one
#   algorithm. They are not one trajectory: a rounding difference grows over 100k steps like any other, so the same
#   seed run by the other update is another draw from the same distribution, not a repeat.
# * Every interval above is a bootstrap over at most three seeds (the plan's), and with up to four seeds the 95%
#   interval is the whole worst-to-best range, which for three seeds straddles the median of the distribution they
#   come from only 75% of the time. It says where these seeds fell, not where a fourth would: an interval that
#   contains a published mark is consistent with it, and one that misses it is a gap under other conditions (Spinning
#   Up's fixed temperature, v3 robots, a smoothed curve, ~ values read off plots), not a ranking. The robot whose
#   interval is widest relative to its IQM (printed above) decides least. Three seeds decide little on any robot,
#   Hopper included: with three seeds its interval above is the whole range of its seeds.
# * softac and SB3 run the same algorithm with the same hyperparameters and evaluation; where both have committed
#   seeds, the rank test's p-value says how far the seeds go (with three each, never below 0.10), so no ordering of
#   the two is claimed from three seeds each.
# * The curves, the table and the sentences show exactly what has been run and committed: "not run yet" means no
#   claim is made.
# * The termination rules stated at the top, each bound and its strictness, are checked on the environments
#   themselves, and the units of the target entropy matter for Humanoid only.
#
# ## Exercises
#
# `exercises/ch05_mujoco.py` has six functions to write, five exercises (the rescale and its inverse are graded as
# one); grade them with
#
# ```
# softac grade ch05
# ```
#
# 1. `interquartile_mean`: the IQM of a set of seeds' returns, the mean of the middle half (drop the lowest and highest
#    quarter, `floor(n/4)` values each). It is less swayed by one lucky or one failed seed than the mean, and uses more
#    of the data than the median; with fewer than four seeds it *is* the mean, and with exactly four it is the median
#    of the four (the statistics section shows it on the committed seeds). The grader compares it with
#    `scipy.stats.trim_mean(x, 0.25)`.
# 2. `hopper_terminated`: from the observation that Hopper-v5 returns, decide whether the episode terminated. The
#    grader replays random-action episodes of the real environment and compares with its `terminated` flag (leaving
#    out the steps where a true velocity passed 100, which the clipped observation cannot show), then probes the
#    bounds, exactly on them (every bound is strict) and near them.
# 3. `hopper_target`: the critic's target for one Hopper transition. The episode may also have been truncated by the
#    time limit at that step: does that change the target?
# 4. `to_env_action` and `to_normalised_action`: the rescale between $y \in [-1, 1]^d$ and a box $[\text{low},
#    \text{high}]$ that need not be symmetric, and its inverse.
# 5. `env_log_prob`: the density of the environment action from that of the normalised one, chapter 4's
#    eq. (env-unit-log-prob); checked against `torch.distributions` on an asymmetric box and on Humanoid's.

