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
# # Chapter 7. What a real robot needs
#
# SAC's authors trained it on real robots, and a real robot asks more of an implementation than chapter 4's
# algorithm. This chapter builds six of those additions in `softac.robot`, shows each one working in seconds, and
# measures what it does on simulated robots. A seventh, stopping and resuming safely, is chapter 5's run queue.
#
# ## The real-robot story
#
# Haarnoja and colleagues (UC Berkeley and Google) described three robots that SAC trained from scratch, with no
# simulator and no demonstrations, on the Berkeley AI Research blog in 2018 (bair.berkeley.edu/blog/2018/12/14/sac):
#
# * **Minitaur**, a small quadruped with eight direct-drive motors, learned to walk in **2 hours**. Trained on flat
#   ground, it then walked over slopes and obstacles it had never seen; the authors credit the entropy term.
# * A **three-fingered hand** learned to turn a valve to a target angle in **20 hours from camera images**, and in
#   **3 hours** when told the valve's angle.
# * A **Sawyer arm** learned to stack Lego blocks in **2 hours**.
#
# Each figure is one robot's time on one run. The post also names what the *implementation* had to provide.
# Training should go on while the robot moves and resets, so sampling runs asynchronously, and inference must be fast.
# Training must stop and resume safely, because hardware fails. Gaussian exploration makes motors jitter at high
# frequency, which can damage them. Being off-policy lets the learner reuse old data after a reward is reshaped. The
# paper behind the post (Haarnoja et al. 2018b, arXiv:1812.05905) adds that latency and contacts made the Minitaur's
# dynamics non-Markovian, so its state held the current and the past five observations and actions, and that
# training and data collection ran as two parallel jobs.
#
# We have no robot. We can build each piece, simulate the property of a robot that calls for it (a clock that does not
# wait, a delay, a slow actuator, a push), and measure what the piece does.
#
# | the robot needs | softac builds | module | this chapter measures |
# |---|---|---|---|
# | learning while it moves | a sampler process beside the learner, sharing memory | `softac.robot.async_sampling` | updates per step at a 20 ms period; the policy lag; what the lag costs on Pendulum and Hopper |
# | stop and resume | the run queue's checkpoints | `softac.checkpoint`, `softac.lab.runs` | (chapter 5's: every long run here goes through it) |
# | smooth commands | OU and pink noise inside the reparameterisation; a low-pass action filter | `softac.robot.noise`, `softac.robot.wrappers` | jitter and high-frequency power; the return when trained with each |
# | fast inference | a weights-only file and a numpy forward pass | `softac.robot.deploy` | equality with the agent; latency beside Stable-Baselines3 |
# | a state despite latency | an action delay and an observation-action history | `softac.robot.wrappers` | the broken Markov property; Hopper with and without the history |
# | reusing data after a reward change | relabelling the replay buffer | `softac.robot.relabel` | exact relabelled rewards; relabelling against starting over |
# | coping with the unseen | pushes, less friction, more mass | `softac.robot.perturb` | how much return trained actors keep |

# %%
import csv
import itertools
import json
import math
import os
import subprocess
import sys
import tempfile
import time
from dataclasses import replace
from pathlib import Path

os.environ.setdefault("MUJOCO_GL", "egl")  # MuJoCo renders offscreen through EGL: no display needed

import gymnasium as gym
import matplotlib.pyplot as plt
import numpy as np
import torch
from IPython.display import display
from matplotlib.ticker import FuncFormatter
from scipy import stats

import softac
from softac import quick_mode
from softac.baselines import OrnsteinUhlenbeckNoise as DDPGNoise
from softac.baselines import load_policy
from softac.buffer import ReplayBuffer
from softac.distributions import squashed_sample
from softac.envs import make_env
from softac.lab.results import experiment_state, exported_actors, statistics_at
from softac.lab.runs import load_plan
from softac.lab.show import source
from softac.lab.stats import (interquartile_mean, markdown_table, rank_test_p, read_hypothesis, seed_statistics,
                              separation_everywhere)
from softac.plotting import legend_or_pending, plot_learning_curves
from softac.robot import deploy, metrics, noise, perturb, relabel, wrappers
from softac.robot.async_sampling import AsyncSACConfig, AsyncTrainer, SimulatedControlPeriod, allowed_updates
from softac.sac import SAC, SACConfig
from softac.train import Trainer

from bookhelpers.ch07 import (Arm, Table, acting_versions, curve_means, kept_share_table, pairs_table, same_learner,
                              verdict_table, with_seeds)

QUICK = quick_mode()
ROOT_RESULTS = Path(softac.__file__).resolve().parents[1] / "book" / "results"  # the book's own
THOUSANDS = FuncFormatter(lambda x, _: f"{x / 1000:g}k")  # environment steps on an axis
plan = load_plan()
own_results = Path(plan.results_root).resolve() == ROOT_RESULTS  # the book's own, not made-up ones
# SAC on Hopper-v5 by today's code (chapter 6's twin-critic runs): the reference of every Hopper variant below
white_runs = plan.results("ch06-twin-q")
REFERENCE_STEPS = plan.items_of("ch06-twin-q")[0].steps
hopper_actors = {seed: path for (env_id, seed), path in exported_actors(plan, "ch05-robots-300k").items()
                 if env_id == "Hopper-v5"}  # chapter 5's Hopper actors, trained 300k steps
cheetah_actors = {seed: path for (env_id, seed), path in exported_actors(plan, "ch05-robots-300k").items()
                  if env_id == "HalfCheetah-v5"}
HOPPER_DT = make_env("Hopper-v5").unwrapped.dt  # the control period, 8 ms: four 2 ms physics steps
print(f"quick mode: {QUICK}; chapter 5's exported actors: Hopper-v5 seeds {sorted(hopper_actors)}, "
      f"HalfCheetah-v5 seeds {sorted(cheetah_actors)}; Hopper's control period {HOPPER_DT * 1000:g} ms")
for name in [n for n in plan.experiments if plan.experiments[n].get("chapter") == 7]:
    print(experiment_state(plan, name).note())

# %% [markdown]
# ## 1. Asynchronous sampling
#
# A robot runs on a clock. A step takes one control period whatever the computer does meanwhile, and a reset takes
# seconds. The synchronous loop of `softac.train.Trainer` acts, steps, stores and updates, one after the other. While
# the robot moves, the computer waits; while the computer updates, the robot waits (Figure 7.1).
#
# `softac.robot.async_sampling.AsyncTrainer` runs the two sides at once, in two processes. The **sampler** acts with
# the newest weights it has, steps the environment, and writes each transition into shared memory, tagged with the
# *version* of the weights that chose its action. The **learner** copies new transitions into the replay buffer, does
# chapter 4's SAC update, and publishes the actor's weights every $K$ updates (`weight_sync_every`).

# %%
period_ms, update_ms_drawn, span = 20, 12, 128  # a 20 ms control period and a 12 ms update, drawn to scale
fig, ax = plt.subplots(figsize=(10, 2.2))
t, rows = 0, {"synchronous: robot": [], "synchronous: computer": [], "asynchronous: robot": [],
              "asynchronous: computer": []}
while t + period_ms <= span:  # the synchronous loop: a step, then an update, never both at once
    rows["synchronous: robot"].append((t, period_ms))
    if t + period_ms + update_ms_drawn <= span:
        rows["synchronous: computer"].append((t + period_ms, update_ms_drawn))
    t += period_ms + update_ms_drawn
rows["asynchronous: robot"] = [(t, period_ms) for t in range(0, span - period_ms + 1, period_ms)]
rows["asynchronous: computer"] = [(t, update_ms_drawn) for t in range(0, span - update_ms_drawn + 1, update_ms_drawn)]
for y, (label, bars) in enumerate(reversed(list(rows.items()))):
    ax.broken_barh([(start + 0.4, width - 0.8) for start, width in bars], (y - 0.35, 0.7),
                   color="C1" if "computer" in label else "C0")
ax.set(yticks=range(4), yticklabels=list(reversed(rows)), xlabel="time (ms)", xlim=(0, span))
ax.set_title(f"the same {span} ms: synchronous, {len(rows['synchronous: robot'])} steps and "
             f"{len(rows['synchronous: computer'])} updates; asynchronous, {len(rows['asynchronous: robot'])} steps and "
             f"{len(rows['asynchronous: computer'])} updates", fontsize=9)
plt.tight_layout()
plt.show()

# %% [markdown]
# **Figure 7.1.** A schematic of the two loops (blue: the robot carries out one action; orange: one gradient
# update). The synchronous loop alternates, so each side idles while the other works. The asynchronous loop keeps both
# busy, and its actions come from weights that are a few updates old.
#
# Two numbers describe such a loop. The **update-to-data ratio** $\kappa$ caps the learner: with $n$ transitions in,
# it may have done at most
#
# $$ \begin{gathered} U_{\max}(n) = \max\big(0, \lfloor \kappa\,(n - s_0) \rfloor\big), \\
# s_0 = \max(\text{random steps},\ \text{batch} - 1), \end{gathered} \tag{update-to-data} $$
#
# updates. At $\kappa = 1$ this is the Trainer's own count; `update_ratio=None` lets the learner run freely. The
# **policy lag** of transition $i$ is how many updates old the weights that chose its action are when the learner
# copies it into the buffer,
#
# $$ \ell_i = U(i) - v_i, \tag{policy-lag} $$
#
# with $U(i)$ the learner's update count at that moment and $v_i$ the version that acted. Measured against the
# synchronous schedule instead, it is $\ell^{\text{sched}}_i = U_{\max}(i - 1) - v_i \ge \ell_i$. The run queue's
# learner copies one transition per step, on that schedule, so for its runs the two are equal.
#
# The sampler never waits for the learner, as a robot's clock does not stop, unless `max_lead` $= L$ is set. Then
# the lag of one step $t$ is a sum of two parts (Figure 7.2; the three steps behind it are in the Reproducibility
# notes),
#
# $$ \ell_t \le \ell^{\text{sched}}_t \le \underbrace{U_{\max}(t - 1) - U_{\max}(t - 1 - L)}_{\text{the sampler's lead: } L \text{ at } \kappa = 1} + \underbrace{(K - 1)}_{\text{since the last publication}}, $$
#
# at most $L + K - 1$ at $\kappa = 1$.

# %%
fig, ax = plt.subplots(figsize=(10, 1.9))
lead_drawn, sync_drawn, now = 3, 2, 10  # L = 3, K = 2, kappa = 1: U_max(t - 1) = 10 updates at step t
allowed = now - lead_drawn  # U_max(t - 1 - L): the count the sampler waits for
acting = allowed - allowed % sync_drawn  # the last publication at or below it: the worst case, K - 1 below
ax.hlines(0, -0.5, now + 1.5, color="0.6")
ax.plot(range(now + 2), [0] * (now + 2), "|", color="0.6", ms=8)
for x, name, colour in ((acting, "$v_t$: the weights that act", "C1"),
                        (allowed, "$U_{\\max}(t-1-L)$: the sampler may act", "C0"),
                        (now, "$U_{\\max}(t-1)$: transition $t$ copied", "C2")):
    ax.plot(x, 0, "o", color=colour, ms=9)
    ax.annotate(name, (x, 0), (x, 0.55), ha="center", fontsize=8, color=colour)
for start, end, name in ((acting, allowed, "$\\leq K - 1$"), (allowed, now, "the lead: $L$ at $\\kappa = 1$")):
    ax.annotate("", (end, -0.35), (start, -0.35), arrowprops=dict(arrowstyle="<->", lw=0.9))
    ax.text((start + end) / 2, -0.75, name, ha="center", fontsize=8)
ax.set(xlim=(-0.5, now + 1.5), ylim=(-1.1, 1.0), yticks=[], xlabel="the learner's update count")
for side in ("left", "right", "top"):
    ax.spines[side].set_visible(False)
ax.set_title(f"one step t, drawn with L = {lead_drawn}, K = {sync_drawn}: a lag of {now - acting} = L + K - 1 "
             f"updates, the worst case", fontsize=9)
plt.tight_layout()
plt.show()

# %% [markdown]
# **Figure 7.2.** The policy lag of one step $t$, on the learner's update count: the three moments of the bound
# above, in the worst case.
#
# | **Algorithm 7.1.** Asynchronous SAC (`AsyncTrainer`), $N$ environment steps |
# |:---|
# | **sampler** (a child process), **for** $t = 1, \dots, N$ **do** |
# | &emsp; with a lead cap $L$: wait until the learner has done $U_{\max}(t - 1 - L)$ updates |
# | &emsp; load the newest published weights, version $v$; choose $a_t \sim \pi_v(\cdot \mid s_t)$ (uniform during the random steps) |
# | &emsp; step the environment; write $(s_t, a_t, r_t, s_{t+1}, \text{terminated}, \text{truncated})$ and $v$ into shared memory |
# | **learner** (the main process), **until** $N$ transitions are in and their updates are done **do** |
# | &emsp; copy the new transitions into the replay buffer $\mathcal D$, recording each lag $\ell_i = U - v_i$: eq. (policy-lag) |
# | &emsp; **if** $U < U_{\max}(n)$, eq. (update-to-data): one SAC update on a minibatch from $\mathcal D$ (Algorithm 4.1's steps 1-5); $U \leftarrow U + 1$; every $K$-th update, publish the actor's weights as version $U$ |
# | &emsp; **else** wait for the sampler |
#
# The cap, and the learner's loop:

# %%
source(allowed_updates)

# %%
source(AsyncTrainer._learn)

# %% [markdown]
# ### Experiment 1 (a hand check): the update count and the lag bound
#
# On Pendulum-v1 at $\kappa = 1$, with the sampler at most $L = 8$ steps ahead and weights published after every
# update ($K = 1$), a run of $N$ steps must end with exactly $U_{\max}(N) = N - s_0$ updates, the synchronous
# Trainer's count. No action may come from weights more than $L + K - 1 = 8$ updates behind the synchronous
# schedule. The simulator outruns the learner, so the sampler should wait at its cap, with a mean
# $\ell^{\text{sched}}$ near $L$ (at least $L/2$). `AsyncTrainer.run`'s own $\ell$ comes out near 0 here (see the
# Reproducibility notes).

# %%
if QUICK:
    async_config, async_steps = SACConfig(hidden=(64, 64), batch_size=64, random_steps=100), 400
else:
    async_config, async_steps = SACConfig(random_steps=500), 2_000
LEAD = 8
# forkserver: its server imports torch once, and the second sampler below starts in a fraction of a second
bounded = AsyncTrainer("Pendulum-v1", seed=0, config=async_config, update_ratio=1.0, max_lead=LEAD,
                       capacity=async_steps, start_method="forkserver")
run = bounded.run(async_steps)
s0 = max(async_config.random_steps, async_config.batch_size - 1)
print(f"{run['env_steps']} environment steps, {run['updates']} updates (N - s0 = {async_steps} - {s0}); start-up "
      f"{run['startup_s']:.1f} s (the sampler process imports torch)")
print(f"sampler: {run['env_steps_per_s']:,.0f} steps/s overall, {run['policy_steps_per_s']:,.0f} steps/s with the "
      f"policy acting; learner: {run['updates_per_s']:,.0f} updates/s, busy {run['learner_busy']:.0%} of the time")
versions = acting_versions(bounded)  # v_t of each transition, -1 for a random action
steps_t = np.arange(1, async_steps + 1)
acted = versions >= 0
schedule_lag = np.array([allowed_updates(t - 1, s0, 1.0) for t in steps_t[acted]]) - versions[acted]
print(f"against the synchronous schedule, over the policy's {acted.sum()} actions: mean "
      f"{schedule_lag.mean():.2f}, max {schedule_lag.max()} updates (bound {LEAD})")
print(f"as AsyncTrainer.run records it, at the copy: mean {run['policy_lag_mean']:.2f}, 95th percentile "
      f"{run['policy_lag_p95']:.0f}, max {run['policy_lag_max']} updates (copied as soon as written)")
assert run["updates"] == allowed_updates(async_steps, s0, 1.0) == async_steps - s0  # the Trainer's count
assert np.all(bounded.policy_lags[acted] <= schedule_lag) and 0 <= run["policy_lag_max"] <= LEAD  # l <= l_sched
assert schedule_lag.min() >= 0 and schedule_lag.max() <= LEAD  # the bound L + K - 1, K = 1
if run["learner_busy"] >= 0.5:  # the learner kept busy: the sampler waited at its cap, not the learner for data
    assert LEAD / 2 <= schedule_lag.mean() <= LEAD  # about L updates behind the synchronous schedule
else:
    print(f"the learner was busy only {run['learner_busy']:.0%} of the time (the sampler's core was busy): 'near L' "
          f"is not checked on this run")

# %% [markdown]
# ### Experiment 2: a simulated 20 ms control period
#
# `SimulatedControlPeriod` makes each `step` return 20 ms after it was called, as a robot carries out an action for
# one period before the next observation arrives. The synchronous Trainer waits out the period and then does its one
# update. The asynchronous learner without a cap (`update_ratio=None`) updates for as long as the robot moves.
#
# **Claim:** at the same period, the synchronous loop does exactly one update per step and the asynchronous learner
# more than one. The sampler keeps the clock: its steps take the period plus the time to choose an action, less than
# a quarter of a period more. A transition reaches the buffer about one step after its action was chosen, and the
# learner keeps updating meanwhile, so the free learner's mean lag lies near its updates per step (between half of it
# and twice it plus one).

# %%
PERIOD = 0.020
if QUICK:
    period_config, period_steps = SACConfig(hidden=(64, 64), batch_size=64, random_steps=64), 300
else:
    period_config, period_steps = SACConfig(random_steps=100), 500

synchronous = Trainer("Pendulum-v1", seed=0, config=period_config, capacity=period_steps)
synchronous.env = SimulatedControlPeriod(synchronous.env, PERIOD)
gradient_step, sync_updates = synchronous.update, [0]


def counted_update(batch):  # the Trainer's own update, counted
    sync_updates[0] += 1
    return gradient_step(batch)


synchronous.update = counted_update
warm_up = max(period_config.random_steps, period_config.batch_size - 1)
for _ in range(warm_up):  # random actions, no updates
    synchronous.step()
started, learning_steps = time.perf_counter(), period_steps - warm_up
for _ in range(learning_steps):
    synchronous.step()
sync_s = time.perf_counter() - started
sync = {"steps/s": learning_steps / sync_s, "updates/s": sync_updates[0] / sync_s,
        "updates per step": sync_updates[0] / learning_steps, "step period (ms)": 1000 * sync_s / learning_steps}

free = AsyncTrainer("Pendulum-v1", seed=0, config=period_config, update_ratio=None, control_period=PERIOD,
                    capacity=period_steps, start_method="forkserver")
free_run = free.run(period_steps)
sampler = free_run["sampler"]
asynchronous = {"steps/s": free_run["policy_steps_per_s"], "updates/s": free_run["updates_per_s"],
                "updates per step": free_run["updates"] / (period_steps - free.s0),
                "step period (ms)": 1000 * sampler["wall_s"] / sampler["steps"]}
print(f"{'loop':<26} " + " ".join(f"{column:>17}" for column in sync))
for label, row in (("synchronous Trainer", sync), ("asynchronous, no cap", asynchronous)):
    print(f"{label:<26} " + " ".join(f"{value:>17,.1f}" for value in row.values()))
choose_ms = 1000 * sampler["act_s"] / sampler["steps"]  # choosing the action (and loading new weights)
late_ms = 1000 * sampler["env_s"] / sampler["steps"] - 1000 * PERIOD  # inside step() and after it, past the period
print(f"asynchronous: learner busy {free_run['learner_busy']:.0%} of the time; sampler overruns {sampler['overruns']}; "
      f"policy lag mean {free_run['policy_lag_mean']:.1f}, max {free_run['policy_lag_max']} updates, against "
      f"{asynchronous['updates per step']:.1f} updates per step")
print(f"a sampler step: choosing the action {choose_ms:.2f} ms, then the period and {late_ms:.2f} ms past it")
assert sync_updates[0] == learning_steps
update_ms = sync["step period (ms)"] - 1000 * PERIOD  # the synchronous step's update (and action), measured just now
if update_ms < 1000 * PERIOD / 2:  # room for two updates in a period
    assert asynchronous["updates per step"] > 1.0
else:
    print(f"an update took {update_ms:.0f} ms just now, more than half the {1000 * PERIOD:g} ms period (the cores "
          f"are busy): 'more than one update per step' is not checked on this run")
# each step sleeps until its period is over (time.sleep never returns early), on any computer
assert asynchronous["step period (ms)"] >= 1000 * PERIOD
assert free_run["policy_lag_mean"] <= 2 * asynchronous["updates per step"] + 1
if late_ms < 1000 * PERIOD / 8:  # woken on time
    assert asynchronous["step period (ms)"] < 1.25 * 1000 * PERIOD  # the period, plus choosing the action
    assert 0.5 * asynchronous["updates per step"] <= free_run["policy_lag_mean"]
else:
    print(f"the sampler's steps ran {late_ms:.1f} ms past the period on average (choosing an action took "
          f"{choose_ms:.1f} ms): the operating system woke it late, its cores busy, so 'less than a quarter of a "
          f"period more' and the lag's lower end are not checked on this run")

fig, axes = plt.subplots(1, 2, figsize=(10, 3.2))
labels = ["synchronous", "asynchronous"]
axes[0].bar(labels, [sync["updates per step"], asynchronous["updates per step"]], color=["C0", "C1"])
axes[0].set(ylabel="updates per environment step",
            title=f"learning while the robot moves ({PERIOD * 1000:g} ms a step)")
lags = free.policy_lags[free.policy_lags >= 0]
axes[1].hist(lags, bins=np.arange(lags.max() + 2) - 0.5, color="C1")
axes[1].set(xlabel="policy lag (updates)", ylabel="policy actions", title="how old the acting weights were")
plt.tight_layout()
plt.show()

# %% [markdown]
# **Figure 7.3.** Left: updates per environment step at a 20 ms control period, measured just now. Right: the policy
# lag of each action the free learner's sampler took.
#
# The free learner fills the period with updates, and its mean lag comes out near its updates per step. So the
# acting weights are about one control period behind, which is what "the robot does not wait" costs. (The tests pin
# the rest; the appendix lists what.)
#
# ### What does the lag cost, at equal environment steps?
#
# The free learner changes two things at once: how old the acting weights are, and how many updates each transition
# gets. The run plan isolates the first. Its `sac-async` runs use $\kappa = 1$, so an evaluation at step $n$ comes
# after as many transitions and updates as the synchronous run's. Without a control period the simulator outruns the
# learner, so the sampler should sit at its cap, $L$ steps ahead, with a mean lag near $L + (K - 1)/2$. Three
# experiments face synchronous SAC: Pendulum-v1 at 15k steps with $L = 8, K = 1$; Pendulum-v1 with $L = 200, K = 50$ (a
# whole 200-step episode ahead); and Hopper-v5 at 100k steps with $L = 200, K = 50$ (a fifth of its episode). Table 7.1
# checks that every run sat at its cap; Table 7.2 gives the returns.

# %%
# each asynchronous experiment against the synchronous runs it shares its seeds with
async_experiments = {"ch07-async-pendulum-lead8": "ch04-pendulum-15k",
                     "ch07-async-pendulum-lead200": "ch04-pendulum-15k",
                     "ch07-async-hopper-lead200": "ch06-twin-q"}
# the plan as the prose above describes it: (L, K, steps) of each asynchronous experiment
assert {name: (plan.experiments[name]["config"]["max_lead"], plan.experiments[name]["config"]["weight_sync_every"],
               plan.items_of(name)[0].steps) for name in async_experiments} == {
    "ch07-async-pendulum-lead8": (8, 1, 15_000), "ch07-async-pendulum-lead200": (200, 50, 15_000),
    "ch07-async-hopper-lead200": (200, 50, 100_000)}
async_runs, async_lags, async_finals, async_arms, async_pairs, lag_rows = {}, {}, {}, {}, [], []
for name, sync_name in async_experiments.items():
    spec, (env_id,) = plan.experiments[name], plan.experiments[name]["envs"]
    step = plan.items_of(name)[0].steps
    assert step == plan.items_of(sync_name)[0].steps  # compared at the same step count
    max_lead, sync_every = spec["config"]["max_lead"], spec["config"]["weight_sync_every"]
    label = f"{env_id}, L = {max_lead}, K = {sync_every}"
    lagged_runs = plan.results(name)
    synchronous_runs = with_seeds(plan.results(sync_name), env_id, spec["seeds"])
    async_runs[name] = (lagged_runs, synchronous_runs, env_id, spec["seeds"])
    metas = [m for results in (lagged_runs, synchronous_runs) for m in results.get(env_id, {"meta": []})["meta"]]
    # one gradient step on both sides (no "update" in the metadata: a run from before the fused update, SAC.update),
    # and the synchronous runs' SACConfig equal to the asynchronous one's, field by field
    assert len({m.get("update", "reference") for m in metas}) <= 1
    hyperparameters = AsyncSACConfig.from_dict(spec["config"])
    for m in synchronous_runs.get(env_id, {"meta": []})["meta"]:
        assert all(getattr(hyperparameters, k) == (tuple(v) if isinstance(v, list) else v)
                   for k, v in m["sac_config"].items())
    for m in lagged_runs.get(env_id, {"meta": []})["meta"]:  # committed by the plan's definition, L and K included
        assert AsyncSACConfig.from_dict(m.get("config") or m["sac_config"]) == hyperparameters
    # the lag as each finished run measured it (a partly run one may not have updated yet)
    s0 = max(hyperparameters.random_steps, hyperparameters.batch_size - 1)
    recorded = [m["async"] for m in lagged_runs.get(env_id, {"meta": []})["meta"] if "async" in m and m["finished"]]
    at_cap_mean = max_lead + (sync_every - 1) / 2  # every action waiting L updates, its weights K/2 behind
    tolerance = 1 + max_lead * (max_lead + sync_every - 1) / (step - s0)  # the first L actions wait less (appendix)
    if recorded:
        for r in recorded:  # kappa = 1 with a bounded lead: exactly the Trainer's updates, every lag within its bound
            assert r["updates"] == step - s0 and r["policy_lag_max"] <= r["policy_lag_bound"] == max_lead + sync_every - 1
        at_cap = all(abs(r["policy_lag_mean"] - at_cap_mean) <= tolerance for r in recorded)
        async_lags[name] = (recorded, at_cap)
        lag_rows.append({"experiment": label, "runs": len(recorded),
                         "updates (the Trainer's)": ", ".join(f"{r['updates']:,}" for r in recorded) + f" ({step - s0:,})",
                         "mean lag at the cap, L + (K - 1)/2": f"{at_cap_mean:g} within {tolerance:.2f}",
                         "mean lag measured": ", ".join(f"{r['policy_lag_mean']:.2f}" for r in recorded),
                         "largest lag (bound)": f"{max(r['policy_lag_max'] for r in recorded)} "
                                                f"({recorded[0]['policy_lag_bound']})",
                         "at its cap": "yes, every run" if at_cap else "NOT every run"})
    else:
        lag_rows.append({"experiment": label, "runs": 0, "updates (the Trainer's)": f"({step - s0:,})",
                         "mean lag at the cap, L + (K - 1)/2": f"{at_cap_mean:g} within {tolerance:.2f}",
                         "mean lag measured": "no finished run's metadata carries a lag measurement yet",
                         "largest lag (bound)": "", "at its cap": ""})
    lagged, synced = Arm.of(lagged_runs, env_id, step), Arm.of(synchronous_runs, env_id, step)
    async_arms[f"asynchronous, {label}"], async_arms[f"synchronous, {env_id}"] = lagged, synced
    async_pairs.append((f"asynchronous, {label}", f"synchronous, {env_id}"))
    async_finals[name] = [lagged.stats, synced.stats]
for name in list(async_experiments) + sorted(set(async_experiments.values())):
    print(experiment_state(plan, name).note())
display(Table(markdown_table(lag_rows)))

# %% [markdown]
# **Table 7.1.** The lag each asynchronous run measured (its metadata), against the lag of a sampler sitting at its
# cap. Every run did exactly the Trainer's number of updates, and no lag exceeded its bound $L + K - 1$. Its
# tolerance is derived in the Reproducibility notes.
#
# **Acting on weights 8 to 224 updates old cost no return that three runs could measure.** In every experiment the
# lagged and synchronous runs overlap (Table 7.2). Three runs a side cannot rule out a cost (chapter 5's box, "What n
# seeds can tell you"; seed by seed, see the Reproducibility notes).

# %%
display(pairs_table(async_arms, async_pairs))

# %% [markdown]
# **Table 7.2.** Final returns of the asynchronous runs against synchronous SAC on the same seeds (Pendulum-v1 at
# 15k steps, Hopper-v5 at 100k; deterministic return over 10 episodes). "Pairs with A above B" counts the pairs of
# one run from each arm in A's favour, a tie counting a half (over the 9 pairs, it is chapter 5's $P(A > B)$).

# %%
async_curves = {}
for name, (lagged_runs, synchronous_runs, env_id, seeds) in async_runs.items():
    spec = plan.experiments[name]["config"]
    async_curves.setdefault(env_id, {})[f"asynchronous, L = {spec['max_lead']}, K = {spec['weight_sync_every']}"] = \
        lagged_runs
    async_curves[env_id].setdefault("synchronous", synchronous_runs)
fig, axes = plt.subplots(1, len(async_curves), figsize=(11, 3.4))
for ax, (env_id, curves) in zip(axes, async_curves.items()):
    drawn = []
    for label, results in curves.items():
        if env_id in results:
            plot_learning_curves(ax, results[env_id]["steps"], results[env_id]["returns"],
                                 label=f"{label}, seeds {results[env_id]['seeds']}")
            drawn.append(label)
    if len(drawn) < len(curves):
        ax.text(0.5, 0.05, "not run yet: " + ", ".join(c for c in curves if c not in drawn), ha="center", fontsize=7,
                transform=ax.transAxes)
    ax.set(title=f"{env_id}: asynchronous against synchronous", xlabel="environment step",
           ylabel="deterministic return (10 episodes)")
    ax.xaxis.set_major_formatter(THOUSANDS)
    if drawn:
        ax.legend(fontsize=7)
plt.tight_layout()
plt.show()

# %% [markdown]
# **Figure 7.4.** Learning curves of the asynchronous and synchronous runs (mean over runs; shaded: worst to best).
# The Reproducibility notes also compare the whole curves.
#
# ## 2. Smooth exploration
#
# SAC's action is reparameterised (chapter 1's eq. (reparameterisation)) and squashed into the box (chapter 4's eq.
# (tanh-log-prob)):
#
# $$ a_t = c + h \odot \tilde a_t, \qquad \tilde a_t = \tanh\big(\mu(s_t) + \sigma(s_t) \odot \varepsilon_t\big), $$
#
# with $c$ and $h$ the box's centre and half-width and $\tilde a_t$ the normalised action, as in chapter 4. SAC draws
# $\varepsilon_t \sim \mathcal N(0, I)$ afresh at every step, so the commanded torque jumps from one control period to
# the next. The noise's changes have twice its variance, $\operatorname{Var}(\varepsilon_{t+1} - \varepsilon_t) = 2$.
# Its power is spread evenly up to the Nyquist frequency $1/(2T)$, the highest frequency a sequence sampled every
# period $T$ can carry (62.5 Hz at Hopper's 8 ms). That is where a robot's mass cannot follow and its gearbox wears.
#
# The remedy is to correlate $\varepsilon_t$ in time while keeping it $\mathcal N(0, I)$ at every step:
#
# $$ \begin{aligned} \varepsilon_{t+1} &= \rho\, \varepsilon_t + \sqrt{1 - \rho^2}\, \xi_t, \\
# \xi_t &\sim \mathcal N(0, I), \\
# \varepsilon_0 &\sim \mathcal N(0, I). \end{aligned} \tag{standard-ou} $$
#
# This is the Ornstein-Uhlenbeck process $d\varepsilon = -\lambda\varepsilon\,dt + \sqrt{2\lambda}\,dW$, with
# $\lambda$ its mean-reversion rate and $W$ a Brownian motion, sampled exactly once per period $T$, with
# $\rho = e^{-\lambda T}$. It keeps unit variance: $\operatorname{Var}\varepsilon_t = 1$ gives
# $\operatorname{Var}\varepsilon_{t+1} = \rho^2 + (1 - \rho^2) = 1$. Its lag-$n$ autocorrelation is $\rho^n$, and its
# changes have variance $2(1 - \rho)$, a tenth of white noise's at $\rho = 0.9$. Pink noise (Eberhard et al. 2023)
# draws a whole episode's sequence at once, with power spectrum
#
# $$ S(f) \propto 1/f^{\nu}, \quad \nu = 1, \tag{colored-spectrum} $$
#
# by an inverse FFT of independent Gaussian coefficients. It is scaled by its exact standard deviation, so each
# $\varepsilon_t$ is again $\mathcal N(0, 1)$.
#
# | **Algorithm 7.2.** Acting with correlated noise (`SAC.act` with `exploration_noise = "ou"` or `"pink"`) |
# |:---|
# | at an episode's start: draw $\varepsilon_0 \sim \mathcal N(0, I)$ (OU), or a whole pink sequence $\varepsilon_0, \varepsilon_1, \dots$ |
# | **for** each step $t$ **do** |
# | &emsp; act $a_t = c + h \odot \tanh(\mu(s_t) + \sigma(s_t) \odot \varepsilon_t)$ |
# | &emsp; draw $\varepsilon_{t+1}$ by eq. (standard-ou), or take the next of the pink sequence |
# | in every loss: fresh white noise, exactly as in Algorithm 4.1 |
#
# **Why SAC's update stays right.** Each $\varepsilon_t$ is $\mathcal N(0, I)$, so at a given $(\mu, \sigma)$ each
# explored action has $\pi$'s distribution. The critic target and the actor's loss draw their actions with fresh white
# noise, so the update never needs the behaviour's density. And in a Markov environment every stored pair is a fair
# sample, however its action was chosen; the filtered and delayed robots below lack a Markov state. DDPG's OU noise
# (chapter 6) would not give $\pi$'s distribution: it starts at 0 and settles at a variance of
# $0.2^2/(0.15\,(2 - 0.15)) = 0.14$, a standard deviation of 0.38 where $\pi$'s $\varepsilon$ has 1. (The argument step
# by step, and its caveats, are in the Reproducibility notes.)
#
# The noises, and SAC's acting path that uses them:

# %%
source(noise.OrnsteinUhlenbeckNoise.sample)

# %%
source(noise.colored_noise)

# %%
source(SAC._act_one_numpy)

# %% [markdown]
# ### Experiment 3 (a hand check): the marginal stays $\mathcal N(0, 1)$; the correlation is what changes
#
# We draw thousands of independent chains of 1,000 steps of each noise with softac's own classes. **Claims:**
#
# * (a) For white, OU ($\rho = 0.9$) and pink noise, the variance over chains at *every* step is 1 within six
#   standard errors.
# * (b) OU's autocorrelation at lags 1, 5, 10 and 20 is $\rho^n$ within 0.03, and white noise's is 0 within 0.03.
# * (c) The action $\tanh(\mu + \sigma\varepsilon_t)$ at step 500 ($\mu = 0.3$, $\sigma = 0.5$) passes a
#   Kolmogorov-Smirnov test against $\pi$'s tanh-Gaussian distribution ($p > 0.001$) for all three, and fails it
#   ($p < 10^{-6}$) with DDPG's OU noise.
# * (d) The $\log\pi$ that `squashed_sample` returns for those actions equals `torch.distributions`' Normal density
#   of $u$ minus $\sum\log(1 - \tanh^2 u)$, computed independently (a check of the code, not of the noise).

# %%
n_chains, horizon = (2_000, 1_000) if QUICK else (4_000, 1_000)
rng = np.random.default_rng(0)
sources = {"white": noise.WhiteNoise(n_chains, rng), "OU, rho = 0.9": noise.OrnsteinUhlenbeckNoise(n_chains, 0.9, rng),
           "pink": noise.ColoredNoise(n_chains, 1.0, horizon, rng)}
paths = {name: np.stack([source_.sample() for _ in range(horizon)]).astype(np.float64)  # (T, chains)
         for name, source_ in sources.items()}
ddpg = DDPGNoise(n_chains, theta=0.15, sigma=0.2, dt=1.0, rng=rng)  # chapter 6's defaults
paths_ddpg = np.stack([ddpg.sample((n_chains,)) for _ in range(horizon)]).astype(np.float64)


def autocorrelation(x: np.ndarray, lag: int) -> float:
    """E[eps_t eps_{t+lag}] over chains and steps, for unit-variance noise (T, chains): its lag correlation."""
    return float(np.mean(x[:-lag] * x[lag:])) if lag else float(np.mean(x * x))


tolerance = 6 * math.sqrt(2 / n_chains)  # six standard errors of a variance estimate from n_chains N(0, 1) draws
mu, sigma, t_check = 0.3, 0.5, 500
law = lambda y: stats.norm.cdf((np.arctanh(np.clip(y, -1 + 1e-12, 1 - 1e-12)) - mu) / sigma)  # noqa: E731 (pi's CDF)
print(f"{'noise':<16} {'worst |Var - 1|':>16} {'lag 1':>7} {'lag 5':>7} {'lag 10':>7} {'lag 20':>7} {'lag 100':>8} "
      f"{'KS p at t=500':>14}")
for name, x in list(paths.items()) + [("DDPG's OU", paths_ddpg)]:
    worst = np.max(np.abs(x.var(axis=1) - 1))
    lags = [autocorrelation(x, n) / autocorrelation(x, 0) for n in (1, 5, 10, 20, 100)]
    p = stats.kstest(np.tanh(mu + sigma * x[t_check]), law).pvalue
    print(f"{name:<16} {worst:>16.3f} " + " ".join(f"{c:>7.3f}" for c in lags[:4]) + f" {lags[4]:>8.3f} {p:>14.2g}")
    if name == "DDPG's OU":
        assert p < 1e-6
        continue
    assert worst < tolerance and p > 1e-3, name
    if name.startswith("OU"):
        assert all(abs(c - 0.9**n) < 0.03 for c, n in zip(lags, (1, 5, 10, 20)))
    if name == "white":
        assert all(abs(c) < 0.03 for c in lags)
print(f"(variance tolerance {tolerance:.3f}; DDPG's OU: stationary variance "
      f"{0.2**2 / (0.15 * (2 - 0.15)):.3f}, measured {paths_ddpg[t_check].var():.3f} at t = {t_check})")

eps = torch.from_numpy(paths["OU, rho = 0.9"][t_check, :1000]).float().reshape(-1, 1)
mean, log_std = torch.full_like(eps, mu), torch.full_like(eps, math.log(sigma))
action, log_pi = squashed_sample(mean, log_std, torch.ones(1), torch.zeros(1), noise=eps)
u = mu + sigma * eps
by_hand = torch.distributions.Normal(mu, sigma).log_prob(u).sum(-1) - torch.log1p(-torch.tanh(u) ** 2).sum(-1)
# float32: the naive log1p(-tanh^2 u) loses 1 / (1 - tanh^2 u) of its precision, 274 at |u| = 3.5 (eps at 6.4 sigma):
# 274 x 2 x 2^-24 = 3e-5 of error, within 1e-4; a missing or doubled tanh term is off by more than 0.1
assert torch.allclose(log_pi, by_hand, atol=1e-4), (log_pi - by_hand).abs().max()
print(f"log pi of 1,000 OU-noise actions: squashed_sample against Normal(mu, sigma) - log(1 - tanh^2): "
      f"max difference {(log_pi - by_hand).abs().max():.1e}")

fig, axes = plt.subplots(1, 3, figsize=(13, 3.2))
for offset, (name, x) in enumerate(paths.items()):
    axes[0].plot(np.arange(250), x[:250, 0] + 4 * offset, lw=0.8, label=name)
axes[0].set(xlabel="step", yticks=[], title="one chain of each (offset for clarity)")
axes[0].legend(fontsize=7)
lag_grid = np.unique(np.geomspace(1, 300, 30).astype(int))
for name, x in paths.items():
    axes[1].plot(lag_grid, [autocorrelation(x, n) for n in lag_grid], label=name)
axes[1].plot(lag_grid, 0.9**lag_grid, "k:", lw=1, label=r"$0.9^n$")
axes[1].set(xscale="log", xlabel="lag (steps)", ylabel="autocorrelation", title="correlation in time")
axes[1].legend(fontsize=7)
frequencies = np.fft.rfftfreq(horizon, d=HOPPER_DT)[1:]
for name, x in paths.items():
    power = (np.abs(np.fft.rfft(x, axis=0)) ** 2).mean(axis=1)[1:]
    axes[2].loglog(frequencies, power, lw=0.8, label=name)
axes[2].set(xlabel="frequency (Hz, at Hopper's 8 ms)", ylabel="power", title="power spectrum")
axes[2].legend(fontsize=7)
plt.tight_layout()
plt.show()

# %% [markdown]
# **Figure 7.5.** Three noises with the same $\mathcal N(0, 1)$ at every step. Left: one chain of each. Middle: the
# autocorrelation against the lag; OU follows $0.9^n$. Right: the power spectrum at Hopper's 8 ms period; pink noise
# puts its power at the lowest frequencies.
#
# In time the three differ. White noise forgets at once. OU forgets over about $-1/\ln\rho \approx 9.5$ steps (76 ms
# at Hopper's period). Pink noise remembers over the whole episode.
#
# ### The low-pass action filter
#
# The second remedy acts on the command rather than on the noise. An actuator with finite bandwidth, or a filter put
# before the motors, applies
#
# $$ \begin{aligned} \bar a_t &= \beta\, \bar a_{t-1} + (1 - \beta)\, a_t, \\
# \bar a_{-1} &= \tfrac{1}{2}(\text{low} + \text{high}), \end{aligned} \tag{lowpass-action} $$
#
# $$ \beta = e^{-2\pi f_c T}. \tag{lowpass-beta} $$
#
# with $a_t$ the command and $\bar a_t$ what the motors apply: the filter $\dot{\bar a} = 2\pi f_c\,(a - \bar a)$
# with cut-off $f_c$, solved exactly over each period $T$ of held input. At $f_c = 10$ Hz and
# $T = 8$ ms, $\beta = 0.605$. A sine of frequency $f$ comes out scaled by
#
# $$ |H(f)| = \frac{1 - \beta}{\left|1 - \beta e^{-2\pi i f T}\right|}. \tag{lowpass-gain} $$
#
# Unlike the noise, the filter changes the robot. The applied action depends on past commands that the policy does not
# observe, so the filtered robot is not Markovian in its plain observation. The filter's gain is 1 at zero frequency and
# falls above $f_c$, so it removes jitter; the price is a lag. A command that jumps from 0 to 1 and stays there (a unit
# step) is applied at $1 - \beta = 40\%$ in the first period and at $1 - \beta^2 = 63\%$ in the second.
# `LowPassAction` is the wrapper, and `softac/Hopper-lowpass10hz-v0` the registered Hopper behind it.

# %%
source(wrappers.lowpass_coefficient)

# %%
source(wrappers.LowPassAction.step)

# %% [markdown]
# **A hand check.** Sines of 2 to 40 Hz sent through the wrapper must come out with the gain of eq. (lowpass-gain),
# within 0.1% (fitted after the start-up transient), and the half-power frequency must lie within 5% of $f_c$. Any
# environment with a box of actions can carry the wrapper: here Pendulum's, with the period set to Hopper's
# (Figure 7.6).

# %%
beta = wrappers.lowpass_coefficient(10.0, HOPPER_DT)
registered = make_env("softac/Hopper-lowpass10hz-v0")
assert math.isclose(registered.get_wrapper_attr("beta"), beta)  # the variant the plan trains on: the same filter
assert round(beta, 3) == 0.605 and round(1 - beta, 2) == 0.40 and round(1 - beta**2, 2) == 0.63  # the prose's figures
filtered_env = wrappers.LowPassAction(gym.make("Pendulum-v1").unwrapped, beta=beta)
gain = lambda f: (1 - beta) / abs(1 - beta * np.exp(-2j * np.pi * f * HOPPER_DT))  # noqa: E731  (eq. lowpass-gain)
filtered_env.reset(seed=0)
measured_gains = {}  # frequency: the gain fitted to the wrapper's output
print(f"beta = exp(-2 pi 10 Hz 8 ms) = {beta:.4f}")
for frequency in (2.0, 5.0, 10.0, 20.0, 40.0):
    steps = np.arange(1000)
    command = np.sin(2 * np.pi * frequency * steps * HOPPER_DT)
    outputs = []
    for a in command:
        filtered_env.step(np.array([a], np.float32))
        outputs.append(filtered_env.filtered[0])
    t = steps[200:]  # beta^200: the start is forgotten
    basis = np.stack([np.sin(2 * np.pi * frequency * t * HOPPER_DT), np.cos(2 * np.pi * frequency * t * HOPPER_DT)], 1)
    fit, *_ = np.linalg.lstsq(basis, np.array(outputs)[200:], rcond=None)
    measured = measured_gains[frequency] = float(np.hypot(*fit))
    print(f"{frequency:>5.0f} Hz: gain measured {measured:.4f}, eq. (lowpass-gain) {gain(frequency):.4f}")
    assert abs(measured / gain(frequency) - 1) < 1e-3
    filtered_env.reset(seed=0)
half_power = math.acos((1 + beta**2 - 2 * (1 - beta) ** 2) / (2 * beta)) / (2 * math.pi * HOPPER_DT)
print(f"the sampled filter's half-power frequency: {half_power:.2f} Hz (the continuous filter's: 10 Hz)")
assert math.isclose(gain(half_power) ** 2, 0.5, rel_tol=1e-9) and abs(half_power / 10.0 - 1) < 0.05
fig, ax = plt.subplots(figsize=(6, 3))
grid = np.geomspace(0.5, 0.5 / HOPPER_DT, 200)
ax.loglog(grid, gain(grid), label="eq. (lowpass-gain)")
ax.loglog(list(measured_gains), list(measured_gains.values()), "o", label="a sine through the wrapper")
ax.axvline(half_power, color="k", ls=":", lw=0.8, label=f"half power, {half_power:.1f} Hz")
ax.set(xlabel="frequency (Hz)", ylabel="gain $|H(f)|$", title="the 10 Hz filter at Hopper's 8 ms period")
ax.legend(fontsize=7)
plt.tight_layout()
plt.show()

# %% [markdown]
# **Figure 7.6.** The filter's gain against frequency: eq. (lowpass-gain) as a line, the gains fitted to sines sent
# through the wrapper as dots.
#
# ### Measuring smoothness
#
# Two numbers per episode of actions $a_1, \dots, a_N$, in normalised units ($[-1, 1]$ per dimension; Hopper's box
# already is). The **jitter** is the mean squared change from one step to the next:
#
# $$ J = \frac{1}{(N-1)\,m} \sum_{t=1}^{N-1} \sum_{i=1}^{m} (a_{t+1,i} - a_{t,i})^2, \tag{jitter} $$
#
# with $m$ the number of action dimensions (3 for Hopper).
#
# The **high-frequency share** is the share of the actions' fluctuation power above a cut-off $f_c$, from each
# dimension's FFT $X_i$ after removing its episode mean:
#
# $$ \mathrm{HF} = \frac{\sum_i \sum_{f_k > f_c} w_k |X_i(f_k)|^2}{\sum_i \sum_k w_k |X_i(f_k)|^2}, \tag{high-frequency-share} $$
#
# with $w_k$ the weight of each FFT bin (see the Reproducibility notes). **A hand check:** white noise of variance $v$
# has $J = 2v$ and $\mathrm{HF} \approx (f_{\mathrm{Nyq}} - f_c)/f_{\mathrm{Nyq}}$, with $f_{\mathrm{Nyq}} = 1/(2T)$.
# The cell checks both on 20,000 samples, within 3%. We take $f_c = 10$ Hz, the filter's cut-off.

# %%
display(source(metrics.action_jitter), source(metrics.high_frequency_share))
CUTOFF = 10.0
white = np.random.default_rng(1).normal(0.0, 0.5, (20_000, 3))
nyquist = 0.5 / HOPPER_DT
print(f"white noise, variance 0.25: jitter {metrics.action_jitter(white):.4f} (2v = 0.5), high-frequency share "
      f"{metrics.high_frequency_share(white, CUTOFF, HOPPER_DT):.4f} ((f_Nyq - f_c) / f_Nyq = "
      f"{(nyquist - CUTOFF) / nyquist:.4f})")
assert abs(metrics.action_jitter(white) / 0.5 - 1) < 0.03
assert abs(metrics.high_frequency_share(white, CUTOFF, HOPPER_DT) / ((nyquist - CUTOFF) / nyquist) - 1) < 0.03

# %% [markdown]
# ### Experiment 4: one trained actor, six ways of acting
#
# Chapter 5's Hopper-v5 actors (trained for 300k steps with white noise) act from the same initial states in six
# ways: deterministic; sampled with white, OU ($\rho = 0.9$) or pink noise, through SAC's own acting path; and
# deterministic or white-noise actions behind the 10 Hz filter. The table gives the return and the smoothness of the
# *applied* action, what the motors get.
#
# **Claims, for every actor:** OU and pink noise give lower jitter and a lower high-frequency share than white noise,
# and the filter lowers both for the white-noise actions it filters. Nothing is claimed about the return: these actors
# never met another noise or the filter in training (training with them comes next). In full mode (five episodes
# an actor), OU and pink noise cut the jitter to between 0.4 and 0.7 of white noise's (Table 7.3).

# %%
EXPLORATIONS = ("deterministic", "white", "OU", "pink", "deterministic, 10 Hz filter", "white, 10 Hz filter")
NOISE_OF = {"white": "white", "OU": "ou", "pink": "pink", "white, 10 Hz filter": "white"}
smooth_episodes = 1 if QUICK else 5


def acting_agent(base: SAC, kind: str, seed: int) -> SAC:
    """SAC with exploration_noise=kind and base's actor: what acting during training does with that noise."""
    config = replace(base.config, exploration_noise=kind)
    agent = SAC(base.obs_dim, base.action_low, base.action_high, config, seed=seed)
    agent.actor.load_state_dict(base.actor.state_dict())
    return agent


def rollout(agent: SAC, env, deterministic: bool, seed: int, filtered: bool) -> dict:
    """One episode: the return, the length and the applied actions (T, A) (behind a LowPassAction: its output)."""
    obs, _ = env.reset(seed=seed)
    agent.end_episode()  # correlated noise starts afresh, as the Trainer does at an episode's end
    total, applied, done = 0.0, [], False
    while not done:
        action = agent.act(obs, deterministic=deterministic)
        obs, reward, terminated, truncated, _ = env.step(action)
        applied.append(env.filtered.copy() if filtered else action)
        total, done = total + reward, terminated or truncated
    return {"return": total, "length": len(applied), "actions": np.array(applied)}


def smoothness_rows(base: SAC, seed: int, kinds=EXPLORATIONS) -> dict[str, list[dict]]:
    rows = {}
    plain, behind = make_env("Hopper-v5"), wrappers.LowPassAction(make_env("Hopper-v5"), cutoff_hz=CUTOFF)
    for kind in kinds:
        filtered = "filter" in kind
        agent = acting_agent(base, NOISE_OF.get(kind, "white"), seed=seed)
        rows[kind] = []
        for episode in range(smooth_episodes):
            result = rollout(agent, behind if filtered else plain, kind.startswith("deterministic"), 100 + episode,
                             filtered)
            result["jitter"] = metrics.action_jitter(result["actions"])
            result["hf"] = metrics.high_frequency_share(result["actions"], CUTOFF, HOPPER_DT)
            rows[kind].append(result)
    return rows


smoothness = {seed: smoothness_rows(SAC.load_actor(path), seed) for seed, path in hopper_actors.items()}
print(f"{'actor':<7} {'actions':<28} {'return':>8} {'length':>7} {'jitter':>8} {'HF share > 10 Hz':>17}  "
      f"({smooth_episodes} episode(s) each, the same initial states)")
for seed, rows in smoothness.items():
    for kind, results in rows.items():
        print(f"seed {seed:<2} {kind:<28} {np.mean([r['return'] for r in results]):>8,.0f} "
              f"{np.mean([r['length'] for r in results]):>7.0f} {np.mean([r['jitter'] for r in results]):>8.4f} "
              f"{np.mean([r['hf'] for r in results]):>17.3f}")
    mean_of = lambda kind, key: np.mean([r[key] for r in rows[kind]])  # noqa: E731
    for key in ("jitter", "hf"):
        assert mean_of("OU", key) < mean_of("white", key) and mean_of("pink", key) < mean_of("white", key), (seed, key)
        assert mean_of("white, 10 Hz filter", key) < mean_of("white", key), (seed, key)
if not smoothness:
    print("no exported Hopper-v5 actor of chapter 5 is committed: nothing to measure")

# %% [markdown]
# **Table 7.3.** Chapter 5's Hopper actors acting six ways (printed above): the return, the length, and the applied
# action's jitter and high-frequency share, means over episodes from the same initial states.

# %%
if smoothness:
    seed = max(smoothness)
    fig, ax = plt.subplots(figsize=(10, 3))
    one_second = int(round(1 / HOPPER_DT))
    for kind, style in (("white", "-"), ("pink", "-"), ("white, 10 Hz filter", "-"), ("deterministic", "k--")):
        actions = smoothness[seed][kind][0]["actions"][:one_second, 0]
        ax.plot(np.arange(len(actions)) * HOPPER_DT, actions, style, lw=0.9, label=kind)
    ax.set(xlabel="time (s)", ylabel="thigh torque (normalised)",
           title=f"chapter 5's Hopper actor, seed {seed}: the first second of the applied thigh command")
    ax.legend(fontsize=7, ncol=4)
    plt.tight_layout()
    plt.show()

# %% [markdown]
# **Figure 7.7.** The first second of one actor's thigh command: sampled with white noise, with pink noise, with white
# noise behind the 10 Hz filter, and deterministic. White noise jumps at every step; pink noise wanders slowly; the
# filter smooths the white-noise command.
#
# ### Does smooth exploration cost return?
#
# The hardware's worry is the jitter; the learner's is whether smoother exploration explores worse. The run plan
# trains SAC on Hopper-v5 for 100k steps with pink noise (`ch07-pink-noise`), and behind the 10 Hz filter
# (`ch07-lowpass`), three runs each. White-noise SAC by the same code (`ch06-twin-q`) is the reference. The filtered
# runs are evaluated behind the filter, on a robot that is harder to control. So their return answers "can SAC learn
# through the filter?", not "is the filter free?".
#
# **Neither change cost return that three runs could measure.** The pink-noise runs and the filtered runs both
# interleave with white-noise SAC's (Table 7.4; seed by seed, see the Reproducibility notes).

# %%
STEPS = {name: plan.items_of(name)[0].steps for name in ("ch07-pink-noise", "ch07-lowpass")}
assert set(STEPS.values()) == {REFERENCE_STEPS}  # compared at the reference's step count
same_learner(white_runs, plan.results("ch07-pink-noise"), {"exploration_noise": "pink"})
same_learner(white_runs, plan.results("ch07-lowpass"), {})  # the environment alone differs
smooth_variants = {"white noise (ch06-twin-q)": (white_runs, "Hopper-v5", REFERENCE_STEPS),
                   "pink noise": (plan.results("ch07-pink-noise"), "Hopper-v5", STEPS["ch07-pink-noise"]),
                   "10 Hz filter": (plan.results("ch07-lowpass"), "softac/Hopper-lowpass10hz-v0",
                                    STEPS["ch07-lowpass"])}
for name in ("ch06-twin-q", "ch07-pink-noise", "ch07-lowpass"):
    print(experiment_state(plan, name).note())
smooth_arms = {label: Arm.of(*variant) for label, variant in smooth_variants.items()}
smooth_stats = {label: arm.stats for label, arm in smooth_arms.items()}
display(pairs_table(smooth_arms, [("pink noise", "white noise (ch06-twin-q)"),
                                  ("10 Hz filter", "white noise (ch06-twin-q)")]))

# %% [markdown]
# **Table 7.4.** Hopper-v5 at 100k steps: SAC trained with pink noise, and SAC trained and evaluated behind the 10 Hz
# filter, against white-noise SAC on the same seeds.

# %%
def plot_variants(ax, variants: dict, title: str) -> list[str]:
    """Each variant's evaluation curve on its own environment, mean over runs with the worst-to-best band."""
    drawn = []
    for label, (results, env_id, step) in variants.items():
        if env_id in results:
            run_ = results[env_id]
            plot_learning_curves(ax, run_["steps"], run_["returns"], label=f"{label}, seeds {run_['seeds']}")
            drawn.append(label)
    ax.set(title=title, xlabel="environment step", ylabel="deterministic return (10 episodes)")
    ax.xaxis.set_major_formatter(THOUSANDS)
    if len(drawn) < len(variants):
        ax.text(0.5, 0.05, "not run yet: " + ", ".join(v for v in variants if v not in drawn), ha="center",
                fontsize=7, transform=ax.transAxes)
    if drawn:
        ax.legend(fontsize=7)
    return drawn


fig, ax = plt.subplots(figsize=(7, 3.6))
drawn = plot_variants(ax, smooth_variants, "Hopper: white noise, pink noise, a 10 Hz actuator filter")
plt.tight_layout()
plt.show()
print("plotted:", drawn)

# %% [markdown]
# **Figure 7.8.** Hopper-v5 learning curves with white noise, with pink noise, and behind the 10 Hz filter (mean over
# three runs; shaded: worst to best).
#
# Are the actors trained this way smoother? We measure each as a robot would see it: exploring with its own noise,
# and deterministic (behind its filter, for the filtered actors), against `ch06-twin-q`'s white-trained actors.
#
# **Behind the filter the motors receive smoother commands; pink training did not make smoother actors.** For the
# filtered actors we measured the filter's output, which is smooth by construction (Experiment 4). The pink-trained
# actors interleave with the white-trained ones on both measures (Table 7.5; actor by actor, see the Reproducibility
# notes).

# %%
def measured_smoothness(path, seed: int, kinds) -> dict[str, dict[str, float]]:
    """{kind: {"return", "jitter", "hf"}} of one exported actor, each a mean over ``smooth_episodes`` episodes."""
    rows = smoothness_rows(SAC.load_actor(path), seed, kinds=kinds)
    return {kind: {key: float(np.mean([r[key] for r in results])) for key in ("return", "jitter", "hf")}
            for kind, results in rows.items()}


# label: (experiment, its exploration, its deterministic policy as the robot runs it)
trained_smooth = {"pink noise": ("ch07-pink-noise", "pink", "deterministic"),
                  "10 Hz filter": ("ch07-lowpass", "white, 10 Hz filter", "deterministic, 10 Hz filter")}
white_actors = {seed: path for (env_id, seed), path in exported_actors(plan, "ch06-twin-q").items()
                if env_id == "Hopper-v5"}
white_measured = {seed: measured_smoothness(path, seed, ("white", "deterministic"))
                  for seed, path in sorted(white_actors.items())}
trained_smoothness = {}  # label: {seed: measured_smoothness}
smooth_actor_arms, smooth_actor_pairs = {}, []
if not white_actors:
    print("ch06-twin-q: no exported actor yet, no white-noise reference to measure")
for label, (name, kind, deterministic) in trained_smooth.items():
    actors = exported_actors(plan, name)
    if not actors:
        print(f"{name}: no exported actor yet, nothing to measure")
        continue
    trained = trained_smoothness[label] = {seed: measured_smoothness(path, seed, (kind, deterministic))
                                           for (env_id, seed), path in actors.items()}
    print(f"{name}: measured seeds {sorted(trained)} ({kind} sampling, and {deterministic})")
    if not white_measured:
        continue
    for mine, theirs, what in ((kind, "white", "exploring"), (deterministic, "deterministic", "deterministic")):
        for key, key_label in (("jitter", "jitter"), ("hf", "HF share")):
            ours = f"{'pink' if label == 'pink noise' else 'filter'}-trained, {what}: {key_label}"
            reference = f"white-trained, {what}: {key_label}"
            smooth_actor_arms[ours] = Arm.from_values([m[mine][key] for m in trained.values()])
            smooth_actor_arms[reference] = Arm.from_values([m[theirs][key] for m in white_measured.values()])
            smooth_actor_pairs.append((ours, reference))
if smooth_actor_pairs:
    display(pairs_table(smooth_actor_arms, smooth_actor_pairs))

# %% [markdown]
# **Table 7.5.** The smoothness of trained actors (lower is smoother). "Exploring":
# the pink-trained actors sampling with pink noise, the filtered ones sampling with white noise behind their filter,
# the white-trained ones with white noise. "Deterministic": each actor's mean action, behind its filter where it has
# one.

# %% [markdown]
# ## 3. Low-latency inference
#
# On the robot only the deterministic policy runs, once per control period, on whatever computer the robot carries:
#
# $$ \begin{aligned} & z_0 = s, \\
# & z_{l+1} = \operatorname{relu}(W_l z_l + b_l), \\
# & a = \operatorname{clip}\big(c + h \odot \tanh(W_L z_L + b_L), \\
# &\quad \text{low},\ \text{high}\big). \end{aligned} \tag{deployed-policy} $$
#
# `agent.act` already has a numpy path, so why export? Because the robot's computer should need neither torch nor a
# pickle, whose loading can run arbitrary code. `export_policy` writes one `.npz` file: each layer as float32 arrays
# and a JSON description. `NumpyPolicy` computes eq. (deployed-policy) with numpy alone, through buffers allocated
# once. Its module imports no torch (the cell loads it with torch made unimportable). Speed is a bonus, measured
# below.

# %%
source(deploy.export_policy)

# %%
no_torch = subprocess.run([sys.executable, "-c", "import sys; sys.modules['torch'] = None; import softac.robot.deploy"],
                          capture_output=True, text=True)  # torch made unimportable: the module must load without it
assert no_torch.returncode == 0, no_torch.stderr  # the robot's side needs numpy and json only
source(deploy.NumpyPolicy._act_one)

# %% [markdown]
# ### Experiment 5: the exported policy is the agent's, and how long a call takes
#
# **Claim:** on 1,000 states that a Hopper episode visits, `NumpyPolicy` gives the agent's deterministic action,
# one state at a time and as a batch, up to float32 rounding. How far rounding can go is computed for each state by
# `NumpyPolicy.rounding_bound` (see the Reproducibility notes).
#
# Then we time three ways to compute one action, in interleaved rounds: `NumpyPolicy`, `agent.act` on one
# observation (its own numpy path), and `agent.act` on a batch of one (torch).

# %%
deployed_seed = max(hopper_actors) if hopper_actors else None
if deployed_seed is not None:
    agent = SAC.load_actor(hopper_actors[deployed_seed])
    folder = Path(tempfile.mkdtemp(prefix="softac_ch07_"))
    path = folder / "hopper_policy.npz"
    metadata = deploy.export_policy(agent, path)
    policy = deploy.NumpyPolicy(path)
    print(f"exported chapter 5's Hopper-v5 actor, seed {deployed_seed}: {path.stat().st_size / 1024:.0f} KiB, layers "
          f"{metadata['layer_sizes']}, {metadata['policy']}")
    env = make_env("Hopper-v5")
    obs, _ = env.reset(seed=7)
    states = []
    rng = np.random.default_rng(7)
    while len(states) < 1000:  # the policy's states with a little noise on the actions, so that episodes vary
        states.append(obs)
        action = np.clip(policy(obs) + rng.normal(0, 0.1, 3), -1, 1)
        obs, _, terminated, truncated, _ = env.step(action)
        if terminated or truncated:
            obs, _ = env.reset()
    states = np.array(states, np.float32)
    one_by_one = np.array([policy(s) for s in states])
    reference = np.array([agent.act(s, deterministic=True) for s in states])
    batch_difference = np.abs(policy(states) - agent.act(states, deterministic=True))
    rounding = 2 * policy.rounding_bound(states)  # (1000, 3): two float32 evaluations, each within the bound
    print(f"largest difference from agent.act(obs, deterministic=True): one at a time "
          f"{np.abs(one_by_one - reference).max():.1e}, as a batch of 1,000 {batch_difference.max():.1e}; what "
          f"float32 rounding allows: {rounding.min():.1e} to {rounding.max():.1e} (median {np.median(rounding):.1e})")
    assert np.all(np.abs(one_by_one - reference) <= rounding) and np.all(batch_difference <= rounding)

    candidates = {"NumpyPolicy(obs)": lambda s: policy(s),
                  "agent.act(obs) (its numpy path)": lambda s: agent.act(s, deterministic=True),
                  "agent.act(obs[None]) (torch)": lambda s: agent.act(s[None], deterministic=True)}
    rounds, calls = (5, 100) if QUICK else (20, 250)
    timings = {name: [] for name in candidates}
    for fn in candidates.values():  # warm-up, untimed
        for s in states[:200]:
            fn(s)
    for r in range(rounds):
        order = list(candidates)[r % 3:] + list(candidates)[:r % 3]  # rotated
        for name in order:
            fn = candidates[name]
            for s in states[(r * calls) % 1000:][:calls]:
                start = time.perf_counter_ns()
                fn(s)
                timings[name].append(time.perf_counter_ns() - start)
    print(f"{'batch-1 call':<34} {'p50 (us)':>9} {'p99 (us)':>9} {'max (us)':>9}   ({rounds * calls:,} calls each)")
    for name, ns in timings.items():
        us = np.array(ns) / 1000
        print(f"{name:<34} {np.percentile(us, 50):>9.1f} {np.percentile(us, 99):>9.1f} {us.max():>9.1f}")
    print(f"Hopper's control period: {HOPPER_DT * 1e6:,.0f} us")
else:
    print("no exported Hopper-v5 actor of chapter 5 is committed: nothing to export")

# %% [markdown]
# A control loop must budget for the tail, the p99 or the maximum: the median says how fast a call usually is, the
# tail how late an action can come. The benchmark (Table 7.6) adds Stable-Baselines3's `predict`; its ratios belong
# to the computer that ran it (see the Reproducibility notes).
#
# **The numpy policy answers about 1.6 times faster than `agent.act` and about 18 times faster than SB3's `predict`,
# and every p99 lies far inside Hopper's 8 ms period.**

# %%
LATENCY = Path(plan.results_root) / "latency.json"
if LATENCY.exists():
    measured = json.loads(LATENCY.read_text())
    print(f"benchmarks/latency.py on {measured['cpu']} ({measured['date']}, torch {measured['torch']}, "
          f"{measured['threads']} thread): {measured['env']} actor {'-'.join(map(str, measured['actor']))}, "
          f"{measured['calls']:,} calls each in {measured['rounds']} interleaved rounds")
    display(Table(markdown_table([{"batch-1 call": name, "p50 (us)": f"{figures['p50_us']:.1f}",
                                   "p99 (us)": f"{figures['p99_us']:.1f}", "max (us)": f"{figures['max_us']:.1f}"}
                                  for name, figures in measured["latency"].items()])))
    numpy_p50, act_p50, sb3_p50 = (figures["p50_us"] for figures in measured["latency"].values())
    print(f"at the median the numpy policy is {act_p50 / numpy_p50:.1f}x faster than agent.act and "
          f"{sb3_p50 / numpy_p50:.0f}x faster than SB3's predict; every p99 "
          f"{'within' if max(f['p99_us'] for f in measured['latency'].values()) < HOPPER_DT * 1e6 else 'NOT within'} "
          f"Hopper's {HOPPER_DT * 1e3:g} ms control period")
else:
    print(f"{LATENCY} is not committed: run OMP_NUM_THREADS=1 python benchmarks/latency.py --json {LATENCY} on an idle "
          f"machine")

# %% [markdown]
# **Table 7.6.** Batch-1 latency of Hopper's actor by `benchmarks/latency.py` (`book/results/latency.json`; see the
# Reproducibility notes).
#
# ## 4. History against latency
#
# A command reaches the motors $d$ control periods after the state it was computed from was measured. The delay is
# the computation, the bus and the motor driver's cycle. The dynamics are then
#
# $$ s_{t+1} \sim P(\cdot \mid s_t, a_{t-d}), \tag{delayed-dynamics} $$
#
# and the observation $o_t = s_t$ is no longer a Markov state for the agent. What comes next depends on the commands
# $a_{t-d}, \dots, a_{t-1}$, which the agent chose but $o_t$ does not contain. Two histories that reach the same
# $o_t$ with different pending commands go on differently under the same $a_t$.
#
# The fix the paper reports for the Minitaur is a state made of the recent observations and actions,
#
# $$ \tilde s_t = (o_{t-k+1}, \dots, o_t,\ a_{t-k}, \dots, a_{t-1}), \tag{history-state} $$
#
# oldest first, with zeros before the episode's start. With $k \ge d$ it holds every command still on its way, so the
# delayed problem is Markovian in $\tilde s_t$ (given that $o_t$ is the full state, as Hopper's nearly is).
# `ActionDelay` and `HistoryStack` are the two wrappers; `softac/Hopper-delay1-v0` and
# `softac/Hopper-delay1-history4-v0` are Hopper behind them. Four past steps hold a one-step delay with room to
# spare.

# %%
source(wrappers.ActionDelay.step)

# %%
source(wrappers.HistoryStack.step)

# %% [markdown]
# ### Experiment 6 (a hand check): what the delay does, and what the history holds
#
# **Claims:** (a) `softac/Hopper-delay1-v0` driven by $a_0, a_1, \dots$ gives, bit for bit, the observations of
# Hopper-v5 driven by $0, a_0, a_1, \dots$. (b) Start two episodes from the same state, with first actions $+0.8$ and
# $-0.8$ on every joint and equal second actions. They see the *same* $o_1$ and different $o_2$, so the plain
# observation and action do not determine what comes next; their history states $\tilde s_1$ differ, as they must. (c)
# On the first steps, the history's observation slots run oldest first and end with the current observation, and its
# action slots hold $a_{t-4}, \dots, a_{t-1}$, with zeros before the start.

# %%
plain_env, delayed_env = make_env("Hopper-v5"), make_env("softac/Hopper-delay1-v0")
actions = np.random.default_rng(3).uniform(-1, 1, (60, 3)).astype(np.float32)
o_plain, _ = plain_env.reset(seed=3)
o_delayed, _ = delayed_env.reset(seed=3)
for t, a in enumerate(actions):
    o_delayed, _, done_delayed, _, _ = delayed_env.step(a)
    o_plain, _, done_plain, _, _ = plain_env.step(np.zeros(3, np.float32) if t == 0 else actions[t - 1])
    assert np.array_equal(o_delayed, o_plain) and done_delayed == done_plain, t
    if done_plain:
        break
print(f"(a) {t + 1} steps: the delayed Hopper's observations equal the plain Hopper's one action behind, bit for bit")

histories = {}
for sign in (+1, -1):
    seen = []
    for env_id in ("softac/Hopper-delay1-v0", "softac/Hopper-delay1-history4-v0"):
        env = make_env(env_id)
        first, _ = env.reset(seed=4)
        second, *_ = env.step(np.full(3, 0.8 * sign, np.float32))
        third, *_ = env.step(np.zeros(3, np.float32))
        seen.append((first, second, third))
    histories[sign] = seen
(plain_up, stacked_up), (plain_down, stacked_down) = histories[+1], histories[-1]
assert np.array_equal(plain_up[1], plain_down[1]) and not np.allclose(plain_up[2], plain_down[2])
assert not np.array_equal(stacked_up[1], stacked_down[1])
print(f"(b) o_1 after a_0 = +0.8 and a_0 = -0.8: identical; o_2 after the same a_1 = 0: differs by "
      f"{np.linalg.norm(plain_up[2] - plain_down[2]):.4f} (norm); the history states s_1 differ in their action slots")

history_env, reference_env = make_env("softac/Hopper-delay1-history4-v0"), make_env("softac/Hopper-delay1-v0")
k, obs_dim, act_dim = 4, reference_env.observation_space.shape[0], reference_env.action_space.shape[0]
state, _ = history_env.reset(seed=5)
observation, _ = reference_env.reset(seed=5)
seen_obs, seen_act = [observation], []
print(f"(c) the history state, {history_env.observation_space.shape[0]} = {k} x {obs_dim} + {k} x {act_dim} numbers; "
      f"each observation slot shown by its forward and vertical velocities (entries 5, 6), the action slots in full")
for t in range(5):
    obs_slots, act_slots = state[:k * obs_dim].reshape(k, obs_dim), state[k * obs_dim:].reshape(k, act_dim)
    want_obs = [np.zeros(obs_dim)] * max(0, k - len(seen_obs)) + seen_obs[-k:]
    want_act = [np.zeros(act_dim)] * max(0, k - len(seen_act)) + seen_act[-k:]
    assert np.allclose(obs_slots, want_obs) and np.allclose(act_slots, want_act), t
    shown = [np.array2string(slot[5:7], precision=2, suppress_small=True) for slot in obs_slots]
    print(f"  t = {t}: obs " + " | ".join(shown) + "   actions "
          + " | ".join(np.array2string(slot, precision=2) for slot in act_slots))
    a = np.array([0.1, -0.15, 0.2], np.float32) * (t + 1)  # inside the box [-1, 1]
    state, *_ = history_env.step(a)
    observation, *_ = reference_env.step(a)
    seen_obs.append(observation)
    seen_act.append(a)

# %% [markdown]
# ### The delayed Hopper, with and without the history
#
# `ch07-delay1` trains SAC on the delayed Hopper with the plain 11-number observation, and `ch07-delay1-history4` with
# the 56-number history, three runs of 100k steps each; undelayed SAC (`ch06-twin-q`) says what the delay costs. The
# history restores the Markov property but makes the input five times as long, and one step of 8 ms might matter
# little to a learner that sees the joint velocities.
#
# **In these runs the one-step delay hurt, and the history more than repaired it.** Every plain delayed run ended below
# every undelayed run, and every history run above every plain delayed one (Table 7.7): the clearest ordering three
# runs a side can show, though not a decided one. The history runs even ended above every undelayed run. A restored
# Markov state cannot explain that: without a delay, nothing was missing.

# %%
delay_names = ("ch07-delay1", "ch07-delay1-history4")
for name in delay_names:
    print(experiment_state(plan, name).note())
for name in delay_names:  # SAC by the same code and seeds; only the environment differs
    assert plan.items_of(name)[0].steps == REFERENCE_STEPS
    same_learner(white_runs, plan.results(name), {})
delay_variants = {"no delay (ch06-twin-q)": (white_runs, "Hopper-v5", REFERENCE_STEPS),
                  "delay 1, plain": (plan.results("ch07-delay1"), "softac/Hopper-delay1-v0",
                                     plan.items_of("ch07-delay1")[0].steps),
                  "delay 1, history 4": (plan.results("ch07-delay1-history4"), "softac/Hopper-delay1-history4-v0",
                                         plan.items_of("ch07-delay1-history4")[0].steps)}
delay_arms = {label: Arm.of(*variant) for label, variant in delay_variants.items()}
delay_stats = {label: arm.stats for label, arm in delay_arms.items()}
display(pairs_table(delay_arms, [("delay 1, plain", "no delay (ch06-twin-q)"), ("delay 1, history 4", "delay 1, plain"),
                                 ("delay 1, history 4", "no delay (ch06-twin-q)")]))

# %% [markdown]
# **Table 7.7.** Hopper at 100k steps: SAC on the robot with a one-step action delay, given the plain observation or
# the 4-step history, against SAC without the delay (same seeds 0-2; the test is in the Reproducibility notes).

# %%
fig, ax = plt.subplots(figsize=(7, 3.6))
drawn = plot_variants(ax, delay_variants, "Hopper with a one-step action delay")
plt.tight_layout()
plt.show()
print("plotted:", drawn)

# %% [markdown]
# **Figure 7.9.** Hopper learning curves with a one-step action delay, given the plain observation or the 4-step
# history, and without the delay.
#
# Why would a history beat a learner whose observation is already its state? There are four candidates: chance, the
# past observations, the past actions, or the wider input layer (the Reproducibility notes weigh them).
#
# **A follow-up did not repeat the ordering.** With new runs it asked two questions, each against plain undelayed SAC:
#
# * **Q1:** does the delayed robot with the history end above plain SAC without a delay?
# * **Q2:** does the history help without any delay (`softac/Hopper-history4-v0`)?
#
# The rule set before its runs asked, in each question, for every history run above every plain run. Neither held: in
# each, one fresh plain run (1,628) ended above one history run, so 8 of 9 pairs went the history's way (Table 7.8; the
# design is in the Reproducibility notes).

# %%
FOLLOW_UP = ("ch07-delay1-history4-fresh", "ch07-undelayed-fresh", "ch07-history4")
for name in FOLLOW_UP:
    print(experiment_state(plan, name).note())
    assert plan.items_of(name)[0].steps == REFERENCE_STEPS
for name in FOLLOW_UP:
    same_learner(white_runs, plan.results(name), {}, fresh_seeds=True)
seen_seeds = set(plan.experiments["ch07-delay1-history4"]["seeds"]) | set(plan.experiments["ch06-twin-q"]["seeds"])
for name in FOLLOW_UP:
    assert seen_seeds.isdisjoint(plan.experiments[name]["seeds"]), "fresh seeds"
follow_up_variants = {
    "delay 1, history 4, fresh seeds": (plan.results("ch07-delay1-history4-fresh"), "softac/Hopper-delay1-history4-v0"),
    "no delay, plain, fresh seeds": (plan.results("ch07-undelayed-fresh"), "Hopper-v5"),
    "no delay, history 4": (plan.results("ch07-history4"), "softac/Hopper-history4-v0")}
follow_up_arms = {label: Arm.of(results, env_id, REFERENCE_STEPS)
                  for label, (results, env_id) in follow_up_variants.items()}
follow_up = {label: arm.stats for label, arm in follow_up_arms.items()}
fresh_plain = follow_up["no delay, plain, fresh seeds"]
display(pairs_table(follow_up_arms, [("delay 1, history 4, fresh seeds", "no delay, plain, fresh seeds"),
                                     ("no delay, history 4", "no delay, plain, fresh seeds")], one_sided=True))
follow_up_done = all(experiment_state(plan, name).complete for name in FOLLOW_UP)
questions = {1: "delay 1, history 4, fresh seeds", 2: "no delay, history 4"}
if follow_up_done:
    assert all(stats_.n_seeds == 3 for stats_ in follow_up.values()), "three finite runs each"
    held = {number: follow_up[label].worst > fresh_plain.best for number, label in questions.items()}
    print("by the rule fixed before these runs (every history run above every fresh plain run): "
          + "; ".join(f"Q{number} ({questions[number]}) {'holds' if ok else 'fails'}"
                      for number, ok in held.items()))
else:
    print("the rule fixed before the follow-up's runs waits for " + ", ".join(FOLLOW_UP) + " to finish")

# %% [markdown]
# **Table 7.8.** The follow-up on fresh seeds, one-sided in the direction fixed before its runs (history above plain).
# The rule's outcome is printed under the table.
#
# Q2 is the question that matters for any robot: a gain with no delay at all would matter for robots that are not
# delayed too. The follow-up's three runs a side only suggested it (8 of 9 pairs, one-sided $p = 0.10$). So we declared
# Q2 as its own comparison before new runs: **`history-above-plain`**, the 4-step history against the plain observation
# on the undelayed Hopper at 100k steps, on ten fresh seeds a side (10-19), decided by a one-sided test at 5% (chapter
# 5's box). Q1 stays open.

# %%
history_reading = read_hypothesis(plan, "history-above-plain")
display(verdict_table([history_reading]))
if history_reading.complete and own_results:  # the figures the text quotes
    history_c = history_reading.comparison
    history_arms = [sorted(side.values()) for side in history_reading.scores["Hopper-v5"]]
    assert history_reading.decided and f"{history_c.p:.2g}" == "0.0014"
    assert [round(float(np.median(side))) for side in history_arms] == [1857, 876]
    assert round(history_c.difference["Hopper-v5"]) == 1158 and round(100 * history_c.probability) == 88
    assert [round(x) for x in history_c.difference_interval["Hopper-v5"]] == [378, 2019]
    assert [round(interquartile_mean(side)) for side in history_arms] == [2016, 858]
    assert [(round(side[0]), round(side[-1])) for side in history_arms] == [(739, 3348), (276, 1156)]  # the notes

# %% [markdown]
# **Table 7.9.** The declared comparison `history-above-plain` (`book/runs.toml`), read on the committed results: the
# runs in so far, and the verdict once every declared run is in. Its difference is of interquartile means (2,016 and
# 858), not of the medians the text quotes.
#
# **Decided: on Hopper at 100k steps, the history helps even without a delay.** The 4-step history's median return is
# 1,857 against the plain observation's 876, and a history run ends above a plain one in 88% of the pairs. Were the
# history no help, a split this lopsided would come about once in 700 tries (Table 7.9 gives the test and the size of
# the gain). Hopper's own observation is its state, up to the clip of its velocities at $\pm 10$. What carries the
# gain, then: the past observations, the past actions, or the wider input layer? This chapter leaves that open.
# Telling them apart takes more arms: a history of observations only, one of actions only, and one of zeros.

# %% [markdown]
# ## 5. Reusing collected data after the reward changes
#
# On a robot every transition costs time and wear. Say the engineers reshape the reward: "run at 1 m/s" in place of
# "as fast as possible". The transitions already collected are still true experience of the same dynamics; only their
# rewards are stale. An off-policy learner can keep them if it can recompute each stored reward,
#
# $$ \begin{aligned} & r'_i = R'(s_i, a_i, s'_i, \text{info}_i) \\
# &\quad \text{for every stored transition } i, \end{aligned} \tag{relabel} $$
#
# which needs whatever $R'$ reads. For Hopper that is in the environment's `info` (`x_velocity`, `reward_survive`), so
# the replay buffer keeps named info values per transition (`ReplayBuffer(info_keys=...)`). `relabel(buffer, reward)`
# applies eq. (relabel) to every row at once. Hopper-v5's own reward and the new one differ in one term:
#
# $$ r = v_x + r_{\text{healthy}} - 10^{-3}\lVert a\rVert^2, \qquad r' = -|v_x - 1| + r_{\text{healthy}} - 10^{-3}\lVert a\rVert^2, $$
#
# with $v_x$ the forward velocity (m/s) and $r_{\text{healthy}}$ the healthy bonus, 1 on every step but the one on
# which the hopper falls. `softac/Hopper-speed1-v0` pays $r'$. Relabelling changes rewards only, not where episodes
# end.
#
# | **Algorithm 7.3.** Relabel and continue (`softac.robot.relabel.continue_with_reward`) |
# |:---|
# | train SAC on the old reward $R$, the buffer keeping the info values that $R'$ will read |
# | when the reward changes to $R'$: recompute every stored reward by eq. (relabel) |
# | train on with the same agent, optimisers and temperature, in the environment that pays $R'$ |

# %%
source(relabel.LocomotionReward.__call__)

# %%
source(relabel.relabel)

# %% [markdown]
# ### Experiment 7 (a hand check): relabelled rewards are the new environment's
#
# **Claim:** transitions of Hopper-v5, stored and relabelled, get exactly (bit for bit, as float64) the rewards that
# `softac/Hopper-speed1-v0` pays for the same transitions, stepped side by side. The actions are chapter 5's Hopper
# actor's plus Gaussian noise, so the hopper runs both slower and faster than 1 m/s. Below 1 m/s the new reward is the
# old one minus exactly 1, since $r - r' = v_x + |v_x - 1| = 1$; above it the difference is $2v_x - 1$. Then a run
# continues under the new reward (`continue_with_reward`).

# %%
new_reward = relabel.reward_of("softac/Hopper-speed1-v0")
n_transitions = 300 if QUICK else 3_000
old_env, new_env = make_env("Hopper-v5"), make_env("softac/Hopper-speed1-v0")
buffer = ReplayBuffer(11, 3, n_transitions, info_keys=new_reward.info_keys)
rng = np.random.default_rng(11)
obs_old, _ = old_env.reset(seed=11)
obs_new, _ = new_env.reset(seed=11)
paid_by_new, episode = [], 0
driver = policy if deployed_seed is not None else None  # Experiment 5's NumpyPolicy of chapter 5's actor
for i in range(n_transitions):
    a = (np.clip(driver(obs_old) + rng.normal(0, 0.3, 3), -1, 1) if driver else rng.uniform(-1, 1, 3))
    a = a.astype(np.float32)
    next_old, r_old, terminated, truncated, info = old_env.step(a)
    next_new, r_new, *_ = new_env.step(a)
    assert np.array_equal(next_old, next_new)  # the same dynamics: only the reward differs
    buffer.add(obs_old, a, r_old, next_old, terminated, truncated, info)
    paid_by_new.append(r_new)
    obs_old, obs_new = next_old, next_new
    if terminated or truncated:
        episode += 1
        obs_old, _ = old_env.reset(seed=11 + episode)
        obs_new, _ = new_env.reset(seed=11 + episode)
reward_column = buffer.obs_dim + buffer.act_dim
stored_old = buffer.storage[:n_transitions, reward_column].numpy().astype(np.float64).copy()
relabelled = relabel.relabel(buffer, new_reward)
assert np.array_equal(relabelled, np.array(paid_by_new))
print(f"{n_transitions} transitions over {episode} finished episodes, info kept: {buffer.info_keys}")
print(f"relabelled rewards equal softac/Hopper-speed1-v0's on every transition; mean reward old "
      f"{stored_old.mean():.3f}, new {relabelled.mean():.3f}; "
      f"mean |old - new| {np.abs(stored_old - relabelled).mean():.3f}")
assert np.abs(stored_old - relabelled).mean() > 0.1
velocity = buffer.info[:n_transitions, buffer.info_keys.index("x_velocity")]
slow = velocity <= 1.0
assert np.allclose(stored_old[slow] - relabelled[slow], 1.0, atol=1e-5)  # v_x + |v_x - 1| = 1; float32 as stored
assert np.allclose(stored_old[~slow] - relabelled[~slow], 2 * velocity[~slow] - 1, atol=1e-5)  # v_x + (v_x - 1)
print(f"old - new: exactly 1 on the {slow.sum()} transitions with v_x <= 1 m/s, 2 v_x - 1 on the {(~slow).sum()} "
      f"faster ones (to float32 rounding)")
if driver is not None:
    assert slow.any() and (~slow).any()  # both branches of |v_x - 1| are tested

tiny = SACConfig(hidden=(32, 32), batch_size=32, random_steps=200)
old_run = Trainer("Hopper-v5", seed=0, config=tiny, capacity=400, info_keys=new_reward.info_keys)
for _ in range(250):
    old_run.step()
checkpoint = old_run.state_dict()
continued = relabel.continue_with_reward(checkpoint, "softac/Hopper-speed1-v0", seed=0)
stale = relabel.trainer_from_checkpoint(checkpoint, "softac/Hopper-speed1-v0", seed=0)  # the ablation: no relabelling
n, column = len(continued.buffer), old_run.buffer.obs_dim + old_run.buffer.act_dim  # the reward's column
rows = old_run.buffer.storage[:n].numpy().astype(np.float64)
o, a, _, o_next, _, _ = np.split(rows, np.cumsum(old_run.buffer.widths)[:-1], axis=1)
expected = new_reward(o, a, o_next, {key: old_run.buffer.info[:n, j] for j, key in enumerate(old_run.buffer.info_keys)})
assert np.allclose(continued.buffer.storage[:n, column].numpy(), expected, atol=1e-5)  # float32 as stored
assert torch.equal(stale.buffer.storage[:n, column], old_run.buffer.storage[:n, column])  # stale: the old rewards kept
assert not torch.equal(continued.buffer.storage[:n, column], old_run.buffer.storage[:n, column])
for _ in range(20):
    continued.step()
print(f"continued under the new reward: {n} old transitions relabelled, step count {old_run.step_count} -> "
      f"{continued.step_count} after 20 new steps, buffer {len(continued.buffer)}")

# %% [markdown]
# ### Does reuse pay? A first design that could not tell
#
# The first experiment asked Hopper, after 50k steps of running flat out, to run at 1 m/s for 30k new steps, in three
# arms: relabel and continue, continue with the stale rewards, and start over. **No arm learned the new task, so reuse
# had nothing to show.** Every run ended below 200, far below the roughly 1,000 that holding 1 m/s for a whole episode
# would earn (a healthy bonus of 1 a step for 1,000 steps, less a small control cost). The runs, and the design's
# details, are in the Reproducibility notes (Table 7.15, Figure 7.14).
#
# ### A second design: Pendulum asked to hold 0.3 rad
#
# A fair test of reuse needs a new task that some arm can learn in the budget. The redesign trains SAC on Pendulum-v1
# for 10k steps, then asks it to hold the pole 0.3 rad from upright (`softac/Pendulum-tilt0.3-v0`, a reward change
# only):
#
# $$ r' = -\big(\operatorname{wrap}(\theta - 0.3)^2 + 0.1\,\dot\theta^2 + 0.001\,a^2\big), $$
#
# with $\theta$ the pole's angle from upright, $\operatorname{wrap}$ bringing an angle into $[-\pi, \pi)$, and $a$ the
# motor's torque. (Pendulum-v1's own reward is the same with 0 in place of 0.3.)
#
# Gravity's torque at 0.3 rad is about 1.48 N m, within the motor's limit of 2, so the pose can be held. The three
# arms then get 10k new steps each, on ten fresh seeds:
#
# * **relabel and continue**: the trained agent and its buffer, every stored reward recomputed by eq. (relabel).
# * **continue with stale rewards**: the same agent and buffer, the stored rewards kept as the old task paid them.
#   Only new transitions carry the new reward.
# * **start over**: a fresh agent on the new task, random phase included.
#
# Two comparisons are declared (chapter 5's box: decided means the one-sided test fixed in advance rejects "no
# difference" at 5%): **`relabel-above-restart`** (relabelling and continuing ends above starting over) and
# **`relabel-above-stale`** (it ends above the stale continuation). Both read the return at the last step only, 10k new
# steps. Only the second tests the data, since its arms differ in the stored rewards alone. The first tests the whole
# procedure: a continuation also starts from an agent trained for 10k steps. **A hand check:** Pendulum's reward
# reads only the state and the action, so, unlike Hopper's, the buffer needs no info values; relabelled transitions
# get exactly the rewards the new task pays.

# %%
tilt_reward = relabel.reward_of("softac/Pendulum-tilt0.3-v0")
assert tilt_reward.target_angle == 0.3 and tilt_reward.info_keys == ()  # the reward the prose writes down
pendulum_old, pendulum_new = make_env("Pendulum-v1"), make_env("softac/Pendulum-tilt0.3-v0")
tilt_buffer = ReplayBuffer(3, 1, 400)
o_old, _ = pendulum_old.reset(seed=12)
pendulum_new.reset(seed=12)
tilt_paid = []
for a in np.random.default_rng(12).uniform(-2, 2, (400, 1)).astype(np.float32):
    next_old, r_old, terminated, truncated, info = pendulum_old.step(a)
    _, r_new, *_ = pendulum_new.step(a)
    tilt_buffer.add(o_old, a, r_old, next_old, terminated, truncated, info)
    tilt_paid.append(r_new)
    o_old = next_old
assert np.array_equal(relabel.relabel(tilt_buffer, tilt_reward), np.array(tilt_paid))
print(f"gravity's torque at 0.3 rad: (m g l / 2) sin 0.3 = {1.0 * 10.0 * 1.0 / 2 * math.sin(0.3):.2f}, the motor's "
      f"limit {tilt_reward.max_torque:g}; 400 relabelled Pendulum rewards equal softac/Pendulum-tilt0.3-v0's")
reuse_readings = [read_hypothesis(plan, name) for name in ("relabel-above-restart", "relabel-above-stale")]
display(verdict_table(reuse_readings))
if own_results and all(r.complete for r in reuse_readings):
    assert [round(r.comparison.p, 2) for r in reuse_readings] == [0.16, 0.36]  # "p = 0.16 and 0.36"

# %% [markdown]
# **Table 7.10.** The declared reuse comparisons on Pendulum at 0.3 rad, 10k new steps, ten fresh seeds an arm (a
# continuation's step 20,000 is its 10,000th new step).

# %%
TILT = "softac/Pendulum-tilt0.3-v0"
tilt_source_steps = plan.items_of("h-relabel-pendulum-source")[0].steps  # a continuation's new steps start here
tilt_arms = {"relabel and continue": ("h-relabel-pendulum", tilt_source_steps),
             "continue, stale rewards": ("h-relabel-pendulum-stale", tilt_source_steps),
             "start over": ("h-relabel-pendulum-restart", 0)}  # label: (experiment, steps before the new task)


def plot_reuse_arms(arms: dict, env_id: str, title: str) -> list:
    """Each arm's runs on env_id against its new steps, under the new reward; the labels of the arms drawn."""
    fig, ax = plt.subplots(figsize=(7, 3.6))
    drawn = []
    for label, (name, offset) in arms.items():
        run_ = plan.results(name).get(env_id)
        if run_ is not None:
            plot_learning_curves(ax, run_["steps"] - offset, run_["returns"],
                                 label=f"{label}, {len(run_['seeds'])} seeds")
            drawn.append(label)
    ax.set(title=title, xlabel="new environment steps", ylabel="deterministic return (new reward)")
    ax.xaxis.set_major_formatter(THOUSANDS)
    legend_or_pending(ax, bool(drawn))
    plt.tight_layout()
    plt.show()
    print("plotted:", drawn or "nothing yet")
    return drawn


tilt_drawn = plot_reuse_arms(tilt_arms, TILT, "Pendulum asked to hold 0.3 rad: reusing the old data or starting over")
if len(tilt_drawn) == 3 and own_results:  # the figures the text below quotes
    tilt_medians = {label: np.median(plan.results(name)[TILT]["returns"], axis=0) for label, (name, _) in
                    tilt_arms.items()}  # per evaluation; a continuation's first is at 0 new steps, a restart's at 1k
    relabelled, stale_ = tilt_medians["relabel and continue"], tilt_medians["continue, stale rewards"]
    at_zero = relabelled[0]
    assert round(at_zero) == -138 and abs(tilt_medians["start over"][-1] - at_zero) < 3  # "ends where they began"
    assert (tilt_medians["start over"][:7] < relabelled[1:8] - 500).all()  # "far ahead" at 1k to 7k new steps
    assert np.abs(relabelled - stale_)[1:].max() < 5  # "overlap" (at 0 new steps they are one checkpoint)

# %% [markdown]
# **Figure 7.10.** The three arms of Table 7.10 over their 10k new steps, evaluated under the new reward (mean, and
# the band from the worst seed to the best). At 0 new steps a continuation is its source's policy, trained to hold the
# pole upright. The two continuations overlap: blue lies under orange. Their shared wiggles come from the start
# states, which each evaluation step draws anew.
#
# **Neither test decides** (Table 7.10: $p = 0.16$ and $0.36$). Figure 7.10 suggests why. The policy trained to hold
# the pole upright already earns a median of -138 under the new reward, and starting over reaches that only at its
# last evaluation. Before then both continuations are far ahead. (Until 5k new steps starting over is in its random
# phase and has made no update: equal steps are not equal updates.)
# That head start comes from keeping the trained agent, not from relabelling: the stale continuation has it too. (This
# reading of the curves was not declared.)
#
# Relabelling did change the stored rewards: the mean $|r' - r|$ is 0.95 a transition. Except near the bottom, where
# $\operatorname{wrap}(\theta - 0.3)$ jumps, $r' - r = 0.6\,\theta - 0.09$. The large changes come at large angles, in
# the swing-up, where both tasks want the same motion. Near upright, where the tasks differ, the change is only about
# 0.1 a step, so relabelling gives the learner little new signal there.
#
# So did any arm learn the new task? The return is a weak probe. Holding 0.3 rad instead of upright earns about 18 more
# in a 200-step episode that starts at the target, less after a swing-up, against hundreds of variation from the start
# state alone. The angle is direct: Table 7.11 shows where each arm's final policy holds the pole.

# %%
angles_path = plan.results_root / "ch07_relabel_pendulum_angles.csv"
changes_path = plan.results_root / "ch07_relabel_pendulum_reward_change.csv"
pendulum = make_env(TILT)
physics, episode_steps = pendulum.unwrapped, pendulum.spec.max_episode_steps
hold_torque = physics.m * physics.g * physics.l / 2 * math.sin(tilt_reward.target_angle)  # gravity's, at the target
pendulum.reset(seed=0)
physics.state = np.array([tilt_reward.target_angle, 0.0])
pendulum.step(np.array([-hold_torque], dtype=np.float32))
assert abs(physics.state[1]) < 1e-6  # that torque holds the pole still at 0.3 rad
hold_gain_step = tilt_reward.target_angle ** 2 - tilt_reward.ctrl_cost_weight * hold_torque ** 2
print(f"holding {tilt_reward.target_angle} rad rather than upright: torque {hold_torque:.2f} N m, {hold_gain_step:.4f} "
      f"more a step, {episode_steps * hold_gain_step:.1f} over a {episode_steps}-step episode")
assert round(episode_steps * hold_gain_step) == 18 and round(hold_torque, 2) == 1.48  # "about 18 more", "1.48 N m"
UNSETTLED = 0.5  # rad: an episode whose pole swings further than this over its last 100 steps never settled
if angles_path.exists() and changes_path.exists():
    angle_rows = list(csv.DictReader(angles_path.open()))
    settled, unsettled = {}, []  # arm -> seed -> the settled angles of its episodes; the episodes that never settled
    for row in angle_rows:
        settled.setdefault(row["arm"], {}).setdefault(int(row["seed"]), []).append(float(row["settled_angle"]))
        if float(row["settled_max_abs_angle"]) > UNSETTLED:
            unsettled.append((row["arm"], int(row["seed"]), int(row["episode"])))
    per_seed = {arm: [float(np.median(v)) for v in by_seed.values()] for arm, by_seed in settled.items()}
    table_rows = [{"arm": arm, "seeds": len(medians), "settled angle (rad), median of seeds":
                   f"{np.median(medians):+.3f} ({min(medians):+.3f} to {max(medians):+.3f})",
                   "seeds leaning to +0.3": f"{sum(m > 0 for m in medians)} of {len(medians)}",
                   "episodes that never settled": sum(u[0] == arm for u in unsettled),
                   "return (median of episodes)":
                       f"{np.median([float(r['return']) for r in angle_rows if r['arm'] == arm]):.0f}"}
                  for arm, medians in per_seed.items()]
    display(Table(markdown_table(table_rows)))
    change_rows = list(csv.DictReader(changes_path.open()))
    reward_change = [float(r["mean_abs_change"]) for r in change_rows]
    print(f"relabelling changed each source run's stored rewards by {min(reward_change):.2f} to "
          f"{max(reward_change):.2f} on average (mean |r - r'| over its {int(change_rows[0]['transitions']):,} "
          f"transitions); never settled: {unsettled}")
    if own_results:  # the prose's claims, on the book's own measurement
        assert all(abs(m) < 0.09 for medians in per_seed.values() for m in medians)  # "within 0.09 rad"
        assert [(arm, seed) for arm, seed, _ in unsettled] == [("source (old task, 10k)", 11), ("start over", 19)]
        assert [sum(m > 0 for m in per_seed[arm]) for arm in per_seed] == [4, 8, 7, 8]  # the notes' counts
        assert [round(float(np.median(per_seed[arm])), 2) for arm in per_seed] == [-0.01, 0.02, 0.01, 0.04]  # "lean"
        assert round(float(np.mean(reward_change)), 2) == 0.95 and len(reward_change) == 10
        assert [round(float(np.median([float(r["return"]) for r in angle_rows if r["arm"] == arm])))
                for arm in per_seed] == [-139, -135, -137, -136]  # the notes' returns on common start states
else:
    print("the settled angles are not measured on these results (benchmarks/relabel_angles.py)")

# %% [markdown]
# **Table 7.11.** Where each final policy holds the pole on `softac/Pendulum-tilt0.3-v0`, from five start states a
# seed (`benchmarks/relabel_angles.py`). The settled angle is the pole's mean angle from upright over an episode's
# last 100 of 200 steps, after the swing-up: about 0 for a policy that holds it upright (the old task), +0.3 for one
# that learned the new task. An episode never settled if its pole swung more than 0.5 rad from upright in those
# steps. The first row is the source policy before the change, for reference.
#
# **No arm came near 0.3 rad.** Every seed's policy holds the pole within 0.09 rad of upright, starting over included;
# two episodes, one of the source and one of starting over, never settled. The arms trained on the new reward lean its
# way: their median seeds settle at +0.01 to +0.04 rad, against the source's -0.01 (a look not declared).
#
# **Why so close to upright? Part of the answer is SAC's own objective.** Holding 0.3 rad takes 1.48 N m, three
# quarters of the motor's limit: $\tanh u = 0.74$ in the squashed Gaussian. By chapter 4's eq. (tanh-log-prob), a
# policy centred there has $-\log(1 - 0.74^2) = 0.79$ nats less entropy a step than one centred on zero torque with the
# same pre-squash spread. That costs $0.79\,\alpha$ of soft reward a step. At the runs' final temperatures the cost is
# as large as what the hold gains, or larger (Table 7.12). So the soft objective's own best hold lies nearer upright,
# and the arms hold less than even that.

# %%
def soft_hold(theta, alpha):
    """Soft reward a step of holding the pole still at theta: r' plus alpha times the squash's entropy term."""
    squashed = physics.m * physics.g * physics.l / 2 * np.sin(theta) / physics.max_torque  # tanh u
    torque = squashed * physics.max_torque
    return -(theta - tilt_reward.target_angle) ** 2 - tilt_reward.ctrl_cost_weight * torque ** 2 + alpha * np.log(
        1 - squashed ** 2)


squash_cost = -math.log(1 - (hold_torque / physics.max_torque) ** 2)
print(f"the squash's entropy cost of holding {tilt_reward.target_angle} rad: {squash_cost:.2f} nats a step")
held = np.linspace(0.0, 0.4, 4001)  # below the largest angle the motor can hold, asin(0.4) = 0.41 rad
final_alphas = {}
for arm, (name, _) in tilt_arms.items():
    alphas = []  # the temperature at each run's last evaluation
    for item in plan.items_of(name):
        path = plan.results_root / f"{item.run.key}.csv"
        rows = list(csv.DictReader(path.open())) if path.exists() else []
        if rows and int(float(rows[-1]["step"])) == item.steps:
            alphas.append(float(rows[-1]["alpha"]))
    if len(alphas) == len(plan.items_of(name)):
        final_alphas[arm] = float(np.median(alphas))
soft_rows = [{"arm": arm, "final temperature (median)": f"{alpha:.2f}",
              "entropy cost of the hold (alpha x 0.79)": f"{alpha * squash_cost:.3f}",
              "what the hold earns": f"{hold_gain_step:.3f}",
              "soft objective's best held angle (rad)": f"{held[np.argmax(soft_hold(held, alpha))]:.2f}"}
             for arm, alpha in final_alphas.items()]
if soft_rows:
    display(Table(markdown_table(soft_rows)))
else:
    print("the arms' final temperatures are not in yet")
assert round(squash_cost, 2) == 0.79
if own_results:
    best = {arm: round(float(held[np.argmax(soft_hold(held, alpha))]), 2) for arm, alpha in final_alphas.items()}
    assert best == {"relabel and continue": 0.16, "continue, stale rewards": 0.16, "start over": 0.09}, best
    assert all(alpha * squash_cost > 0.8 * hold_gain_step for alpha in final_alphas.values())  # "as much, or more"

# %% [markdown]
# **Table 7.12.** The static estimate, at each arm's final temperature. Holding the pole still at an angle earns a
# soft reward $r' + \alpha \log(1 - \tanh^2 u)$ a step, with $\tanh u$ the hold torque over the limit; the last
# column is the angle that maximises it. It assumes a fixed spread of the pre-squash Gaussian: a sketch, not SAC's
# solution.
#
# **No arm learned to hold 0.3 rad.** Both tests are finished and neither decided, but they do not answer the
# question behind them: as on Hopper, there was no new learning for reused data to speed up. A next design needs a
# change where the old policy does clearly worse than one that learned the new task, a target that SAC's entropy does
# not pull back (a small hold torque), and a measure of the behaviour itself, all declared before its runs.
#
# ### A third design: Pendulum asked to hang still
#
# The third design turns the old task upside down. After 10k steps of swinging the pole up, SAC is asked to hang it
# still at the bottom (`softac/Pendulum-down-v0`):
#
# $$ r'' = -\big(\operatorname{wrap}(\theta - \pi)^2 + 0.1\,\dot\theta^2 + 0.001\,a^2\big). $$
#
# It meets the three conditions above. First, the old policy does far worse on the new task. It holds the pole
# upright, where the angle term charges $\pi^2 \approx 9.9$ a step, its most: a whole episode upright costs
# $200\pi^2 \approx 1{,}974$. Second, holding the new target needs no torque, so the squash's entropy charge of
# Table 7.12 is zero there. (Getting there does take torque: Pendulum has no friction, so a swinging pole must be
# braked.) Third, the return now measures the behaviour. The old behaviour and the new one differ by well over a
# thousand an episode, against about 18 for the 0.3 rad target.
#
# The same three arms run on ten fresh seeds, 10k new steps each. One flaw of the second design is fixed. A run's
# evaluation episodes start from states drawn from its seed and its step count, so a continuation at its step 10,000 + k
# and a restart at step k met different episodes. In Table 7.10 that mixed start-state luck, worth hundreds, into
# `relabel-above-restart` (`relabel-above-stale` was already paired). Now the restart draws its start states as if it
# were at step 10,000 + k (`eval_step_offset = 10_000` in the run plan). At each count of new steps all three arms face
# the same episodes. The two comparisons were declared before the runs, after a two-seed pilot (Reproducibility notes):
# **`relabel-down-above-stale`** and **`relabel-down-above-restart`**, read at 10k new steps as before.

# %%
DOWN = "softac/Pendulum-down-v0"
down_reward = relabel.reward_of(DOWN)
assert (down_reward.target_angle, down_reward.velocity_weight, down_reward.ctrl_cost_weight) == (math.pi, 0.1, 0.001)
upright, bottom = np.array([[1.0, 0.0, 0.0]]), np.array([[-1.0, 0.0, 0.0]])  # (cos theta, sin theta, thetadot)
still = np.zeros((1, 1))
assert math.isclose(-down_reward(upright, still, None, {})[0], math.pi ** 2) and down_reward(bottom, still, None, {})[0] == 0
just_past_bottom = np.array([[-1.0, -1e-3, 0.0]])  # theta = -pi + 0.001: unwrapped, theta - pi would cost 4 pi^2
assert -down_reward(just_past_bottom, still, None, {})[0] < 1e-5  # the wrap: pi and -pi are the same angle
angles = np.linspace(-math.pi, math.pi, 10_001)
at_rest = np.stack([np.cos(angles), np.sin(angles), np.zeros_like(angles)], axis=1)
assert math.isclose(-down_reward(at_rest, np.zeros((len(angles), 1)), None, {}).min(), math.pi ** 2,
                    rel_tol=1e-6)  # "pi^2, its most": the angle term's largest charge is upright
print(f"r'' a step: {down_reward(upright, still, None, {})[0]:.2f} held upright, {down_reward(bottom, still, None, {})[0]:.0f}"
      " hanging still")
down_readings = [read_hypothesis(plan, name) for name in ("relabel-down-above-stale", "relabel-down-above-restart")]
display(verdict_table(down_readings))
down_source_steps = plan.items_of("h-relabel-down-source")[0].steps
down_arms = {"relabel and continue": ("h-relabel-down", down_source_steps),
             "continue, stale rewards": ("h-relabel-down-stale", down_source_steps),
             "start over": ("h-relabel-down-restart", 0)}
down_drawn = plot_reuse_arms(down_arms, DOWN, "Pendulum asked to hang still: reusing the old data or starting over")
if len(down_drawn) == 3 and own_results and all(r.complete for r in down_readings):  # the figures the text quotes
    down_runs = {label: plan.results(name)[DOWN] for label, (name, _) in down_arms.items()}
    down_medians = {label: np.median(run_["returns"], axis=0) for label, run_ in down_runs.items()}
    relabelled, stale_, fresh = (down_medians[k] for k in down_arms)  # continuations from 0 new steps, restart from 1k
    finals = {label: run_["returns"][:, -1] for label, run_ in down_runs.items()}
    beats_stale, beats_fresh = (r.comparison for r in down_readings)
    stale_gap, fresh_gap = (c.difference[DOWN] for c in (beats_stale, beats_fresh))  # IQM(relabel) - IQM(other)
    stale_interval, fresh_interval = ([round(x) for x in c.difference_interval[DOWN]] for c in (beats_stale, beats_fresh))
    assert finals["relabel and continue"].min() > finals["continue, stale rewards"].max()  # "every relabelled seed"
    assert math.isclose(beats_stale.p, 1 / math.comb(20, 10), rel_tol=0.01)  # "the smallest p ten a side can give"
    assert round(stale_gap) == 1090 and stale_interval == [903, 1249]  # "1,090 [903, 1,249]"
    assert round(beats_fresh.p, 2) == 0.84 and round(fresh_gap) == -5 and fresh_interval == [-18, 8]
    assert [round(float(np.median(f))) for f in finals.values()] == [-74, -1163, -70]  # the three final medians
    # the paired look (not declared): the same seed's restart and relabelled run, on the same start states
    restart_lead = finals["start over"] - finals["relabel and continue"]
    assert down_runs["start over"]["seeds"] == down_runs["relabel and continue"]["seeds"]
    assert (restart_lead > 0).sum() == 8 and round(float(restart_lead.mean()), 1) == 4.9  # "8 of 10", "4.9"
    assert round(stats.wilcoxon(restart_lead).pvalue, 3) == 0.027  # "two-sided p = 0.027"
    assert round(float(np.corrcoef(finals["start over"], finals["relabel and continue"])[0, 1]), 2) == 0.94  # notes
    assert round(relabelled[0]) == -1795 and (relabelled[:4] < -1600).all()  # "about 1,800", "for 3k new steps"
    assert [round(relabelled[i]) for i in (4, 6)] == [-363, -49]  # "-363 at 4k, -49 at 6k"
    restart_alpha = [[float(row["alpha"]) for row in csv.DictReader((plan.results_root / f"{item.run.key}.csv").open())]
                     for item in plan.items_of("h-relabel-down-restart")]
    assert all(alphas[:5] == [1.0] * 5 and alphas[5] < 1.0 for alphas in restart_alpha)  # "no update before 5k"
    assert round(fresh[0]) == -360 and (fresh[:5] > -500).all() and round(fresh[5]) == -63  # "-360", "-63 at 6k"
    ahead = fresh > relabelled[1:]  # at 1k, ..., 10k new steps
    assert list(np.flatnonzero(~ahead) + 1) == [6, 7]  # "ahead at every evaluation but 6k and 7k"
    assert round(stale_.max()) == -978 and round(finals["continue, stale rewards"].max()) == -772  # "-978", "-772"

# %% [markdown]
# **Table 7.13.** The declared reuse comparisons on Pendulum asked to hang still, 10k new steps, ten fresh seeds an
# arm (a continuation's step 20,000 is its 10,000th new step). Each p is the one-sided rank test on the final returns
# (chapter 5); the difference is of interquartile means (IQM), with its 95% bootstrap interval.
#
# **Figure 7.11.** The three arms over their 10k new steps, evaluated under the new reward on the same start states:
# the mean over seeds, and the band from the worst seed to the best. The numbers in the text are medians. At 0 new
# steps a continuation is its source's policy; starting over's first evaluation is at 1k.
#
# **Relabelling beats the stale rewards, decisively.** At 10k new steps the relabelled continuations' median return is
# -74 and the stale continuations' -1,163. Every relabelled run ends above every stale one, the strongest result ten
# runs a side can give (Table 7.13). The design invited this result. Turning the task upside down makes the stale
# rewards as wrong as they can be; on the 0.3 rad task the same comparison did not decide.
#
# **Relabelling and continuing is no better than starting over.** Starting over ends at -70, the relabelled
# continuations at -74 (Table 7.13). If anything, starting over is ahead: on the same evaluation episodes it ends above
# the relabelled run of the same seed on 8 of 10, by 4.9 on average (a look not declared; Reproducibility notes).
#
# Figure 7.11 shows the path. At 0 new steps the old policy swings the pole up and loses about 1,800 under $r''$. The
# relabelled continuations train from their first new step, yet stay near that return for 3k steps; then they learn to
# hang within 3k more (median -363 at 4k, -49 at 6k). Starting over does no update for its first 5k steps: they are its
# random phase. So its early lead, -360 at 1k, is an untrained actor's. An actor that barely pushes already loses about
# 1,400 less than one that swings up. At 6k, after its first thousand updates, starting over is at -63 against the
# relabelled runs' -49. They stay ahead at 7k, and from 8k on starting over leads again. The stale continuations' 10k
# old transitions keep the old rewards (their new ones get $r''$), and they unlearn the swing-up only in part: their
# median is at best -978, their best seed ends at -772.
#
# Why did the trained agent need more updates than a fresh one? This was not tested. A critic and a policy fitted to the
# old task, a temperature already down to 0.32 (starting over begins at 1.0), and a buffer full of swing-up states all
# fit the curves. The comparison also mixes the agent with the data. Both arms hold the same 5k random transitions (the
# source's first 5k steps, drawn with the same seed); the continuation adds a trained agent and 5k swing-up transitions.
# A fresh agent on the relabelled buffer would separate the two, and was not run.
#
# ## 6. Robustness without more learning
#
# The Minitaur walked over ground it had never seen. `softac.robot.perturb` puts a trained robot under conditions
# absent from its training: random pushes on the torso, less friction, more mass. Each has one size parameter, and
# size 0 is the nominal environment itself. A push is a force of $F$ newtons on the torso for 2 steps (0.1 s on
# HalfCheetah), starting on average every 50 steps, in a random direction. HalfCheetah moves in a plane, so it is
# pushed forward, back, up and down. It weighs about 14 kg, so its pushes are scaled up to 50-400 N: the largest,
# 400 N for 0.1 s, changes its speed by about 2.9 m/s.

# %%
print(f"{'perturbation':<12} {'HalfCheetah-v5 sizes':<32} what the size is")
for kind in ("push", "friction", "mass"):
    print(f"{kind:<12} {str(perturb.sweep_sizes(kind, 'HalfCheetah-v5')):<32} {perturb.PERTURBATIONS[kind].label}")
source(perturb.RandomPush.step)

# %% [markdown]
# ### Experiment 8: chapter 5's HalfCheetah actors under each perturbation
#
# Chapter 5's SAC actors for HalfCheetah-v5, trained for 300k steps on the nominal robot, run as `NumpyPolicy` from
# the same initial states at every size, the pushes coming at the same times. The measure is the one the declared
# comparison below uses: each actor's return as a share of its own nominal return, its mean return at size 0 from
# the same start states. A share of 1 is unharmed, 0 earns nothing, and below 0 the control cost outweighs the
# progress. Shares, not returns, because the actors' nominal returns differ by thousands.

# %%
CHEETAH = "HalfCheetah-v5"
robust_episodes = 1 if QUICK else 3


def deployed(path) -> deploy.NumpyPolicy:
    """An exported actor (SAC's or TD3's) as the robot would run it."""
    folder = Path(tempfile.mkdtemp(prefix="softac_ch07_"))
    deploy.export_policy(load_policy(path), folder / "policy.npz")
    return deploy.NumpyPolicy(folder / "policy.npz")


def cheetah_sizes(kind: str) -> list[float]:
    nonzero = [s for s in perturb.sweep_sizes(kind, CHEETAH) if s != 0]
    return [nonzero[len(nonzero) // 2]] if QUICK else nonzero


def share_panels(lines_of) -> None:
    """One panel a perturbation: each (sizes, shares, plot style) line that lines_of(kind) gives, against the size."""
    fig, axes = plt.subplots(1, 3, figsize=(12, 3.2), sharey=True)
    for ax, kind in zip(axes, ("push", "friction", "mass")):
        for sizes, shares, style in lines_of(kind):  # friction: the scale left, on a log axis (0.9-0.99 spread out)
            ax.plot(1 - np.asarray(sizes) if kind == "friction" else sizes, shares, "o-", **style)
        ax.axhline(1.0, color="k", lw=0.6, ls=":")
        ax.axhline(0.0, color="k", lw=0.6)
        ax.set(xlabel=perturb.PERTURBATIONS[kind].label, title=kind)
        if kind == "friction":
            ax.set(xscale="log", xlabel="friction left (scale = 1 - size; log axis, right: less)")
            ax.invert_xaxis()
        ax.xaxis.label.set_size(7)
    axes[0].set_ylabel("share of its nominal return")
    axes[0].legend(fontsize=7)
    plt.tight_layout()
    plt.show()


cheetah_curves = {}  # seed: {"nominal": curve at size 0, kind: curve over its sizes}
for seed, path in sorted(cheetah_actors.items())[:1 if QUICK else None]:
    actor_policy = deployed(path)
    cheetah_curves[seed] = {"nominal": perturb.robustness_curve(actor_policy, lambda size: make_env(CHEETAH), [0.0],
                                                                robust_episodes)}
    for kind in ("push", "friction", "mass"):
        cheetah_curves[seed][kind] = perturb.robustness_curve(
            actor_policy, lambda size, kind=kind: perturb.perturbed_env(kind, size, env_id=CHEETAH), cheetah_sizes(kind),
            robust_episodes)
if cheetah_curves:
    cheetah_rows = []
    for seed, curves in cheetah_curves.items():
        nominal = float(curves["nominal"].mean[0])
        assert not curves["nominal"].terminated.any()  # HalfCheetah never ends an episode early: no fall to count
        for kind in ("push", "friction", "mass"):
            for size, value in zip(curves[kind].sizes, curves[kind].mean):
                cheetah_rows.append({"actor": f"seed {seed}", "perturbation": kind, "size": f"{size:g}",
                                     "return": f"{value:,.0f}", "share of its nominal return": f"{value / nominal:.0%}"})
        print(f"seed {seed}: nominal return {nominal:,.0f} ({robust_episodes} episode(s))")
    display(Table(markdown_table(cheetah_rows)))

    def own_lines(kind):  # each actor's shares, with the nominal size's 1 added in its place
        for seed, curves in cheetah_curves.items():
            sizes = np.concatenate([[0.0], curves[kind].sizes])
            order = np.argsort(sizes)
            shares = np.concatenate([[1.0], curves[kind].mean / curves["nominal"].mean[0]])
            yield sizes[order], shares[order], {"label": f"SAC seed {seed}"}

    share_panels(own_lines)
else:
    print("no exported HalfCheetah-v5 actor of chapter 5 is committed: nothing to perturb")

# %% [markdown]
# **Figure 7.12.** Chapter 5's HalfCheetah actors (SAC, 300k steps) under perturbations they never met in training:
# each actor's return as a share of its own nominal return, against the perturbation's size (this cell's own
# episodes, three a size in full mode; Figure 7.13 below reads the committed ten-episode sweep). Friction's axis is
# the share of friction left, 1 to 0.01, on a log scale. Mass's size is the mass added: 1 is twice the mass, -0.5 half
# of it.
#
# Pushes of 50 N cost these actors almost nothing. The largest push (400 N), and 99% less friction, leave them
# between a third and four fifths of their return. Mass hurts most: at twice the mass they keep less than
# two fifths, and at four and eight times the mass their return is about zero or below (full mode's figures).
#
# **Is SAC more robust than a learner without entropy?** The post credits the Minitaur's robustness to entropy. A
# first comparison, chapter 5's Ant actors against TD3's at 100k steps, could not answer: 29 of the actors' 60 nominal
# episodes ended early, leaving a perturbation little to break (see the Reproducibility notes). The redesign uses
# actors that hold their task: chapter 5's SAC actors on HalfCheetah at 300k against TD3 trained as long, with its
# authors' current settings (`h-td3-halfcheetah-300k`), three actors a side. **`sac-keeps-more-under-perturbation`**
# declares the direction: SAC keeps a larger share of its nominal return under the largest push, friction cut and mass
# increase (how it is tested is in the Reproducibility notes). TD3 differs from SAC in more than the entropy, so even
# a clear result would not isolate the entropy's role.

# %%
robustness_reading = read_hypothesis(plan, "sac-keeps-more-under-perturbation")
display(kept_share_table(robustness_reading))
cheetah_sweep_path = Path(plan.results_root) / robustness_reading.hypothesis.sweep  # benchmarks/robustness.py
cheetah_sweep = perturb.read_sweep(cheetah_sweep_path) if cheetah_sweep_path.exists() else {}
if {"sac", "td3"} <= set(cheetah_sweep):
    def sweep_lines(kind):  # one line per actor, one colour per learner
        for learner, color in (("sac", "C0"), ("td3", "C1")):
            curves = cheetah_sweep[learner][kind]
            for i, shares in enumerate(curves.kept()):
                label = learner.upper() if i == 0 else None
                yield curves.sizes, shares, {"color": color, "lw": 1, "ms": 3, "label": label}

    share_panels(sweep_lines)
else:
    print(f"{cheetah_sweep_path} holds no sweep of both learners yet: Figure 7.13 is not drawn")
if own_results and robustness_reading.comparison is not None:  # the figures the text below quotes
    shares_of = {kind: {side: np.array([sides[i][s] for s in sorted(sides[i])])
                        for i, side in enumerate(("SAC", "TD3"))} for kind, sides in robustness_reading.scores.items()}
    kept_median = {kind: {side: float(np.median(v)) for side, v in sides.items()} for kind, sides in shares_of.items()}
    robust = robustness_reading.comparison
    assert not robustness_reading.decided and round(robust.p, 2) == 0.25  # "not decided, p = 0.25"
    assert round(robust.probability, 2) == 0.63  # "lifts the mean of the three to 0.63"
    def improvement(a, b) -> float:  # P(A > B) over every pair, a tie counting half (chapter 5)
        return float(np.mean([(x > y) + 0.5 * (x == y) for x in a for y in b]))

    per_kind = {kind: improvement(sides["SAC"], sides["TD3"]) for kind, sides in shares_of.items()}
    assert [round(9 * v) for v in per_kind.values()] == [3, 6, 8]  # "3 of 9", "6 of 9", "8 of 9"
    assert math.isclose(np.mean(list(per_kind.values())), robust.probability) and robust.probability > 0.5
    # the test by hand: every split of the six actors into two groups of three, the same split in every perturbation
    pooled = {kind: np.concatenate([sides["SAC"], sides["TD3"]]) for kind, sides in shares_of.items()}
    split_scores = np.array([np.mean([improvement(v[list(group)], np.delete(v, list(group))) for v in pooled.values()])
                             for group in itertools.combinations(range(6), 3)])
    observed = split_scores[0]  # the first split is the real one: SAC's three actors against TD3's
    print(f"the test by hand: {np.sum(split_scores >= observed - 1e-12)} of {len(split_scores)} splits score at "
          f"least the real one's {observed:.2f}; one scores more ({split_scores.max():.2f})")
    assert np.sum(split_scores >= observed - 1e-12) == 5 and math.isclose(robust.p, 5 / 20)  # "5 of the 20"
    assert np.sum(split_scores > observed + 1e-12) == 1  # "one split scores higher"
    assert [round(kept_median["push"][side], 2) for side in ("SAC", "TD3")] == [0.65, 0.84]  # the push's medians
    assert [round(kept_median["friction"][side], 2) for side in ("SAC", "TD3")] == [0.62, 0.16]
    assert round(shares_of["friction"]["TD3"].max(), 2) == 0.89 and shares_of["friction"]["TD3"].argmax() == 1
    assert all((v < 0).all() for v in shares_of["mass"].values())  # "every actor below zero at eight times its mass"
    pushed = {learner: cheetah_sweep[learner]["push"] for learner in ("sac", "td3")}
    with cheetah_sweep_path.open() as f:  # each episode's return at the largest push: collapses and full runs
        episodes_at_400 = [np.array(row["returns"].split(), dtype=float) for row in csv.DictReader(f)
                           if row["perturbation"] == "push" and float(row["size"]) == 400]
    assert sorted(int((e < 2000).sum()) for e in episodes_at_400) == [0, 1, 2, 2, 4, 4]  # "0 to 4 an actor"
    assert min(e[e >= 2000].min() for e in episodes_at_400) > 4200  # "runs above 4,200"
    nominal = np.concatenate([pushed[learner].returns[:, pushed[learner].sizes == 0].ravel() for learner in pushed])
    assert [round(float(nominal.min())), round(float(nominal.max()))] == [5729, 8768]  # "5,729 to 8,768"
    assert all((c.terminated == 0).all() for by_kind in cheetah_sweep.values() for c in by_kind.values())
    heaviest = [cheetah_sweep[learner]["mass"] for learner in ("sac", "td3")]
    assert max(float(c.x_final[:, -1].max()) for c in heaviest) < 9  # "it moves at most 8 m"
    friction = {learner: cheetah_sweep[learner]["friction"] for learner in ("sac", "td3")}
    ordered = [friction["sac"].returns[:, i].min() > friction["td3"].returns[:, i].max()
               for i in range(len(friction["sac"].sizes))]
    assert [float(size) for size, o in zip(friction["sac"].sizes, ordered) if o] == [0.9, 0.95]  # "at 90% and 95%"
    shares_ordered = [friction["sac"].kept()[:, i].min() > friction["td3"].kept()[:, i].max()
                      for i in range(len(friction["sac"].sizes))]
    assert not any(shares_ordered)  # "not in shares"
    sac_final = plan.results("ch05-robots-300k")[CHEETAH]["returns"][:, -1]
    assert [round(float(v)) for v in sac_final] == [6391, 7004, 8734]  # the notes' final evaluations
    td3_final = plan.results("h-td3-halfcheetah-300k")[CHEETAH]["returns"][:, -1]
    assert [round(float(v)) for v in td3_final] == [6918, 5763, 7597]  # the notes' final evaluations

# %% [markdown]
# **Table 7.14.** The declared robustness comparison on HalfCheetah-v5 at 300k steps, three actors a side: each
# learner's shares of their own nominal return at each perturbation's largest size (a 400 N push, 99% less friction,
# eight times the mass), as mean (min to max). Each row's p is that perturbation alone, not the declared test.
#
# **Figure 7.13.** Every actor of both learners at every size, ten episodes each (`benchmarks/robustness.py`): its
# return as a share of its own nominal return, on Figure 7.12's axes. The test reads each panel's rightmost points.
# Mass's sizes run from half the mass (-0.5) to eight times (7).
#
# **SAC's actors were not shown to keep more: the test is not decided** ($p = 0.25$). Both learners hold the
# nominal task: their actors earn 5,729 to 8,768, and no episode of the sweep ended early. But the three
# perturbations point different ways. The test's statistic is the probability of improvement (chapter 5): over the 9
# pairs of one SAC actor and one TD3 actor, the share in which SAC's kept more.
#
# * **The largest push:** 3 of 9. TD3's actors kept more (median shares: SAC 0.65, TD3 0.84). Each share is noisy
#   itself: an actor's ten episodes split into collapses below 2,000 and runs above 4,200, 0 to 4 collapses an
#   actor.
# * **99% less friction:** 6 of 9 (medians: SAC 0.62, TD3 0.16). One TD3 actor, seed 1, kept 0.89, the most of all
#   six.
# * **Eight times the mass:** 8 of 9. But every actor ends below zero there. It moves at most 8 m, and its return is
#   little more than minus its control cost. That size compares control costs, not robustness, yet it lifts the mean
#   of the three to 0.63.
#
# The test asks how often a split of the six actors into two groups of three scores as high as the real one, the
# same split in all three perturbations, since they are the same actors. Of the 20 splits, 5 score at least 0.63 (the
# cell above counts them), so $p = 5/20$; one split scores higher. Deciding at 5% needs the real split to beat all
# 19 others. And TD3 differs from SAC in more than the entropy, so this experiment neither supports nor refutes the
# claim that entropy brings robustness.
#
# One pattern was not declared. At 90% and 95% less friction every SAC actor's return is above every TD3 actor's,
# though not in shares. It was picked after the sweep, among many such looks: a lead for a declared test, not a
# result.
#
# ## What we learned
#
# * **A sampler and a learner in two processes keep learning while the robot moves.** With a free core, the learner
#   does more than one update per 20 ms step where the synchronous loop does one. The price is acting on older
#   weights: about one control period behind, or at most $L + K - 1$ updates behind the synchronous schedule with a
#   lead cap. Lags of 8 to 224 updates cost no return that three runs a side could measure.
# * **Correlated noise inside the reparameterisation smooths exploration without breaking SAC.** OU and pink noise
#   keep each $\varepsilon_t \sim \mathcal N(0, I)$, so $\pi$'s density stays right, and cut the jitter of chapter 5's
#   actors to 0.4-0.7 of white noise's. A low-pass filter smooths what the motors receive, at the price of a lag and a
#   non-Markov robot. Neither pink noise nor the filter cost return we could measure in training.
# * **The deployed policy is a numpy forward pass, and trained actors tolerate some of the unseen.** The policy needs
#   no torch and no pickle, and equals the agent's action up to float32 rounding. On this book's computer it runs
#   about 18 times faster than SB3's `predict`, its p99 far inside 8 ms. Chapter 5's HalfCheetah actors keep at least a
#   third of their return under the largest push and friction cut, and about nothing at four times their mass.
#   Against TD3's actors trained as long, SAC's were not shown to keep more (`sac-keeps-more-under-perturbation`, not
#   decided, $p = 0.25$): the perturbations disagree, and TD3 differs from SAC in more than the entropy.
# * **A one-step delay breaks the Markov property; a 4-step history holds the pending command.** With three runs a
#   side, plain delayed SAC ended below undelayed SAC and the history runs above both. **The history also helps with
#   no delay at all**: on ten fresh seeds a side, Hopper's median return at 100k was 1,857 with it and 876 without,
#   decided by the test declared before those runs (`history-above-plain`, one-sided $p = 0.0014$).
# * **Relabelling is exact and removes the harm of stale rewards; it did not beat starting over.** Stored transitions
#   get, bit for bit, the reward the new task pays. Twice (Hopper at 1 m/s, Pendulum at 0.3 rad) no arm learned the
#   new task in its budget, and no comparison decided. Asked to hang the pole still, the arms did learn. Relabelled
#   continuations beat stale ones, every seed above every seed (`relabel-down-above-stale`, $p = 5.4 \times 10^{-6}$),
#   but ended no better than starting over (`relabel-down-above-restart`, $p = 0.84$). The trained agent took about
#   4k to 6k updates to unlearn its swing-up; a fresh agent learned to hang in about one thousand (not declared).
#
# The cell below checks that these bullets claim no decision that a declared comparison has not made.

# %%
STATED = {"history-above-plain": "decided", "relabel-above-restart": "not decided",
          "relabel-above-stale": "not decided", "relabel-down-above-stale": "decided",
          "relabel-down-above-restart": "not decided",
          "sac-keeps-more-under-perturbation": "not decided"}  # what the bullets above say of each declared comparison
assert set(STATED) == {name for name, h in plan.hypotheses.items() if h.chapter == 7}  # every one of this chapter's
readings = {name: read_hypothesis(plan, name) for name in STATED}
for name, stated in STATED.items():
    reading = readings[name]
    state = "pending" if not reading.complete else "decided" if reading.decided else "not decided"
    seeds_in = (f"scores in: {reading.seeds_in[0]} of {reading.seeds_declared} for A, {reading.seeds_in[1]} of "
                f"{reading.seeds_declared} for B")
    if state == stated:
        print(f"{name}: {state}, as the bullets say, " + (f"p = {reading.comparison.p:.3g}" if reading.complete
                                                          else seeds_in))
    elif stated == "pending":  # committing a finished run must not break the book: the next edit states the verdict
        print(f"{name}: complete since the bullets were written ({state}, p = {reading.comparison.p:.3g}); the "
              "bullets still call it pending")
    else:  # a bullet may call a comparison decided, or not, only once its declared test has said so
        assert not own_results, f"{name} is {state}: the bullets call it {stated}"
        print(f"note: {name} is {state} on these results ({seeds_in}); the bullets call it {stated}")

# %% [markdown]
# ## Exercises
#
# `exercises/ch07_real_robot.py` has three functions to write; grade them with
#
# ```
# softac grade ch07
# ```
#
# 1. `ou_step(eps, xi, rho)`: one step of eq. (standard-ou), with the innovation scaled so that $\mathcal N(0, 1)$
#    stays $\mathcal N(0, 1)$; $\rho$ outside $[0, 1)$ is a `ValueError`. The grader checks the step against the
#    formula and runs your step for thousands of chains to see that the variance stays 1 (DDPG's OU does not, nor
#    does an innovation without its square root).
# 2. `history_state(observations, actions, t, k)`: eq. (history-state) at step $t$ of an episode ($t = 0$ is the
#    first observation), from its observations $o_0, o_1, \dots$ and actions $a_0, a_1, \dots$ ($a_j$ taken after
#    seeing $o_j$). Return one flat vector: the $k$ observations, then the $k$ actions, each oldest first, zeros
#    before the start (not copies of $o_0$), and only the actions already taken. Checked against `HistoryStack`.
# 3. `relabel_rewards(old_rewards, x_velocity, actions, target_speed)`: Hopper-v5's stored rewards
#    $v_x + r_{\text{healthy}} - 10^{-3}\lVert a\rVert^2$ turned into the target-speed reward
#    $-|v_x - v^*| + r_{\text{healthy}} - 10^{-3}\lVert a\rVert^2$ (the exercise file calls the bonus `h`). The buffer
#    kept $v_x$ but not the bonus (0 on the step the hopper falls, else 1). Hint: no `terminated` flag is needed; solve
#    the stored reward for the bonus. Checked against `softac/Hopper-speed1-v0`'s own rewards.

# %% [markdown]
# ## Reproducibility notes
#
# This appendix holds what a careful reader may want to audit: which runs answer which question, where a design
# changed and why, the checks on the runs' metadata, and every finding stated in full with the cell that checks it
# on the committed results. Chapter 5's box, "What n seeds can tell you", explains the statistics used here.
#
# ### The sources and the reference runs
#
# The sources: T. Haarnoja, V. Pong, K. Hartikainen, A. Zhou, M. Dalal and S. Levine, "Soft Actor Critic: Deep
# Reinforcement Learning with Real-World Robots", BAIR blog, 14 December 2018 (bair.berkeley.edu/blog/2018/12/14/sac),
# for the three robots and their hours; T. Haarnoja et al., "Soft Actor-Critic Algorithms and Applications",
# arXiv:1812.05905 (2018b), its section on real-world robots, for the Minitaur's history state (the current and five
# past observations and actions), the two parallel jobs of sampling and training, and the credit given to the
# entropy term; and O. Eberhard, J. Hollenstein, C. Pinneri and G. Martius, "Pink Noise Is All You Need: Colored
# Noise Exploration in Deep Reinforcement Learning", ICLR 2023. The paper's robot details were first read through a
# published review of it and have not been rechecked against the paper at first hand in this revision. The hours are
# the post's own, single runs on single robots, and nothing here reproduces them. For the valve told its angle, the
# source adds that earlier work took 7.4 hours with PPO.
#
# The white-noise, undelayed reference of every Hopper variant is `ch06-twin-q`: SAC on Hopper-v5 by today's code on
# seeds 0-2 (its diagnostics leave training untouched). Chapter 5's own Hopper runs are not used as that reference:
# seeds 0 and 1 predate the run queue, and seed 0 rerun by today's code does not repeat its committed rows, so they
# would mix a variant's effect with the code's history. Chapter 5's exported Hopper and HalfCheetah actors, used in
# Experiments 4, 5, 7 and 8, are the actors of its 300k runs (each run that an experiment extends replaces its
# exported actor). They serve to compare explorations, or perturbations, on fixed actors, not trained actors with each
# other.
#
# ### 1. Asynchronous sampling
#
# **The lag bound, step by step (Figure 7.2).** Follow one step $t$:
#
# 1. The sampler may choose $a_t$ once the learner has done $U_{\max}(t - 1 - L)$ updates, the Trainer's count $L$
#    steps earlier.
# 2. Its weights were published at most $K - 1$ updates before that, since the learner publishes every $K$ updates.
# 3. When transition $t$ is copied, the learner has done at most $U_{\max}(t - 1)$ updates.
#
# **Experiment 1's two lags.** `AsyncTrainer.run` copies each transition as soon as it is written, so its own $\ell$
# comes out near 0 there; the queue's runs (Table 7.1) copy on the schedule. The rates are printed, not asserted: they
# depend on the computer.
#
# **Experiment 2 on a busy computer.** Some of its claims need free CPU cores; on a busy computer the cell says which
# it could not check.
#
# **The lag against the updates per step (Experiment 2).** The claim allows a band, between half the updates per
# step and twice them plus one, because the measured lag was not always above the updates per step. On an AMD EPYC
# it came out a little above; on an Intel Xeon in full mode a little below (a mean lag of 3.0 against 3.9 updates per
# step, twice). What takes from it there was not pinned down.
#
# **What the tests pin.** `tests/test_robot_async.py` and `tests/test_async_queue.py`: with $L = 0$ and $K = 1$ the
# asynchronous run is the Trainer's run with the same seed, bit for bit, and through the run queue it publishes the
# synchronous run's evaluation rows; training goes on during resets; the sampler is stopped cleanly on an exception in
# either process, on Ctrl-C, and when a queue run finishes, is stopped or fails. A queue run stops and resumes like any
# other, but not exactly. Its checkpoint holds the learner's side (agent, optimisers, replay buffer, counts, policy
# lags, torch's generator). The sampler's environment mid-episode and the rows it had written ahead live in the other
# process. So a resumed run starts a new sampler at the next step, from a fresh episode seeded seed + steps done, as
# the Trainer resumes on an environment whose state it cannot capture. The run's metadata lists its resumes.
#
# **The pairs.** `AsyncRunTrainer` uses the gradient step of the synchronous runs it is compared with: chapter 4's
# `SAC.update` on Pendulum (`ch04-pendulum-15k`, seeds 0-2 of its five) and the fused update on Hopper
# (`ch06-twin-q`). Each pair used one gradient step, the same seeds and the same hyperparameters; section 1's cell
# checks that from the metadata, field by field.
#
# **The lag at the cap (Table 7.1).** A sampler at its cap makes every action wait $L$ updates, and its weights are
# up to $K - 1$ updates older still, so the mean lag is about $L + (K - 1)/2$: 8 for $L = 8$, $K = 1$, and 224.5 for
# $L = 200$, $K = 50$. Only the first $L$ or so of a run's $N$ policy actions, chosen while the sampler gets ahead,
# wait less, each by at most $L + K - 1$. So the mean of a sampler at its cap lies within $1 + L(L + K - 1)/N$ of that:
# 1.5 for Hopper's 95,000 updates, and 6 for Pendulum's 10,000 at $L = 200$.
#
# **The design's details.** Equal steps at $\kappa = 1$ are not the same transitions: other weights chose their
# actions. $K = 50$ publishes the weights rarely, as a learner sending them over a network might.
#
# **The returns, seed by seed (Table 7.2).** On Pendulum the lagged and synchronous runs interleave, although two of
# the three runs a whole episode ahead ended below every synchronous run. On Hopper the lagged runs ended higher in 8
# of 9 pairs. Three runs a side cannot tell either from chance.
#
# **A second look, chosen after the Pendulum runs were seen.** Pendulum's return has levelled off well before 15k
# steps, so a lag that slowed learning could leave the final return untouched. Each run's mean return over all its
# evaluations (the area under its learning curve) would show it. This look was added after the runs were seen, so it
# can suggest but not confirm; it is applied to Hopper as well.

# %%
for name, (lagged_runs, synchronous_runs, env_id, seeds) in async_runs.items():
    metas = [m for results in (lagged_runs, synchronous_runs) for m in results.get(env_id, {"meta": []})["meta"]]
    print(f"{name} and its synchronous runs, their CPUs: "
          + "; ".join(f"{m['run']}: {m.get('cpu', 'not recorded')}" for m in metas))
async_curve_means, curve_arms, curve_pairs = {}, {}, []
for name, (lagged_runs, synchronous_runs, env_id, seeds) in async_runs.items():
    spec = plan.experiments[name]["config"]
    label = f"{env_id}, L = {spec['max_lead']}, K = {spec['weight_sync_every']}"
    if not all(env_id in results for results in (lagged_runs, synchronous_runs)):
        continue
    if not np.array_equal(lagged_runs[env_id]["steps"], synchronous_runs[env_id]["steps"]):
        print(f"{label}: the second look waits until the runs have evaluated at the same steps as the synchronous ones")
        continue
    means = [curve_means(results[env_id], seeds) for results in (lagged_runs, synchronous_runs)]
    async_curve_means[name] = means
    curve_arms[f"asynchronous, {label}"], curve_arms[f"synchronous, {env_id}"] = (
        Arm(m, "" if m else "no run reached the last evaluation") for m in means)
    curve_pairs.append((f"asynchronous, {label}", f"synchronous, {env_id}"))
if curve_pairs:
    display(pairs_table(curve_arms, curve_pairs))

# %% [markdown]
# The table gives each run's mean return over all its evaluations, asynchronous against synchronous.
#
# ### 2. Smooth exploration
#
# **Why SAC's update stays right, step by step.** Three steps.
#
# 1. *Each action has $\pi$'s distribution.* SAC's $\log\pi(\tilde a \mid s)$ (chapter 4's eq. (tanh-log-prob)) is
#    the density of $\tanh(\mu(s) + \sigma(s)\varepsilon)$ with $\varepsilon \sim \mathcal N(0, I)$. Each
#    $\varepsilon_t$ is $\mathcal N(0, I)$, so at a given $(\mu, \sigma)$ the explored action is distributed as $\pi$
#    says.
# 2. *The update never needs the behaviour's density.* Given the past, $\varepsilon_t$ is not fresh (for OU it is
#    $\mathcal N(\rho\varepsilon_{t-1}, 1 - \rho^2)$), so the data come from a behaviour that depends on the history.
#    But the critic target $r + \gamma(1 - \text{terminated})\big(\min_j \bar Q_j(s', a') - \alpha\log\pi(\tilde
#    a' \mid s')\big)$ draws $\tilde a'$ inside the loss with fresh white noise, and so does the actor's loss.
# 3. *A Markov state makes every stored pair a fair sample.* In a Markov environment the distribution of $(r, s')$
#    given $(s, a)$ does not depend on how $a$ was chosen. So the target is right for every stored pair; the behaviour
#    only decides which pairs are stored.
#
# Two caveats. Each OU step brings only $1 - \rho^2$ of fresh variance (0.19 at $\rho = 0.9$), so the behaviour
# explores less per step than $\pi$'s entropy says. And step 3 needs a Markov state, which the filtered and delayed
# robots of sections 2 and 4 lack. DDPG's OU noise (chapter 6) would break step 1: it starts at 0 and settles at a
# variance of $0.2^2/(0.15\,(2 - 0.15)) = 0.14$, a standard deviation of 0.38 where $\pi$'s $\varepsilon$ has 1.
#
# **The filter's discretisation.** The wrapper holds each period's output at the value the continuous filter reaches
# at the period's end. A continuous actuator would pass through the values in between, so the wrapper runs about half
# a period ahead of one.
#
# **The high-frequency share's weights.** In eq. (high-frequency-share), $w_k = 2$ for each FFT bin that stands for
# both $+f_k$ and $-f_k$, and $w_k = 1$ for the zero frequency and the Nyquist frequency, which have no twin.
#
# **The returns, seed by seed (Table 7.4).** Two of the three pink runs ended far above every white run, and one
# filtered run did; with three runs that is no evidence of a gain.
#
# **The smooth variants' audit (Table 7.4).** The cell checks that each variant differs from white-noise SAC
# (`ch06-twin-q`) in one thing only.
#
# **Table 7.5 in quick mode** measures one episode an actor.
#
# **The trained actors, actor by actor (Table 7.5).** Every filtered actor's applied commands had less jitter than
# every white-trained actor's, exploring and deterministic alike. What the filtered policies command before the filter
# was not measured. One pink-trained policy, deterministic, is jerkier than every white-trained one (full mode's five
# episodes).
#
# **How "no cost" was read, and a rule that changed.** With three runs a side, "the variant stays within the run-to-run
# spread of white-noise SAC" can only mean that the runs do not order the two. The claim fails if every variant run
# ends below every white run, which would indicate a cost without establishing it ($p = 0.10$ two-sided). This chapter
# first read "within the seed noise" as "the variant's IQM inside the white seeds' range". A review replaced that after
# the pink-noise runs were in, whose IQM lies above that range, and before the filtered runs were. The reason: the mean
# of three seeds lands outside the range of three others about a third of the time when all six come from one
# distribution, as the cell below simulates. The gaps the seeds show are observed, not bounds: the worst pink seed
# ended 365 below the best white seed, the worst filtered seed 226 below it, and with three runs a side no cost of
# any size is excluded (chapter 5's box).

# %%
draws = np.random.default_rng(0).standard_normal((200_000, 2, 3))
means = draws[:, 0].mean(axis=1)
outside = (means < draws[:, 1].min(axis=1)) | (means > draws[:, 1].max(axis=1))
print(f"a mean of three normal seeds outside three others' range, all from one distribution: {outside.mean():.0%} of "
      f"200,000 draws")

# %% [markdown]
# ### 3. Low-latency inference
#
# **The exported file.** SAC's last layer outputs the mean and the log standard deviation side by side; the file keeps
# only the mean's rows.
#
# **The rounding bound (Experiment 5).** A layer's sum of $n + 1$ terms $x_j$, added in any order in float32, has an
# error of at most $|\text{err}| \le (n + 1)\,u \sum_j |x_j|$, with $u = 2^{-24}$. `NumpyPolicy.rounding_bound`
# carries that through the network, and two evaluations differ by at most twice it.
#
# **Experiment 5's timings** are printed only, not asserted.
#
# **The benchmark's ratios (Table 7.6).** They measure Python's and torch's overhead per call, so they depend on the
# CPU and the library versions: read them as that computer's.
#
# `book/results/latency.json` records the computer, date, torch version and thread count of the committed
# benchmark (printed above Table 7.6); `OMP_NUM_THREADS=1 python benchmarks/latency.py --json book/results/latency.json`
# remeasures it, on an idle computer.
#
# ### 4. History against latency
#
# **Table 7.7's test.** There was no prediction to confirm. No direction was fixed before these runs, so the test is
# two-sided: with three runs a side its smallest p is 0.10 (chapter 5's box). Its orderings are the strongest three
# runs a side can show, each at a two-sided $p = 0.10$.
#
# **Three explanations (section 4).** Why would a history help a learner that lacks nothing? (a) Chance: three runs a
# side order two groups by chance one time in ten. (b) The past observations, though Hopper already observes its joint
# velocities. (c) The past actions: with them the policy can choose each command next to the previous ones.
#
# **The follow-up's seeds.** Its questions ran on seeds none of the first runs had: plain undelayed SAC on seeds 3-5,
# the delayed robot with the history on seeds 3-5, and the history without any delay on seeds 6-8.
#
# **Hopper's observation as a state.** The delayed problem is Markovian in the history state given that $o_t$ is the
# full state. Hopper's is, up to the forward position (which does not enter the dynamics) and its velocities' clip at
# $\pm 10$.
#
# **The wider input.** The hidden layers stay 256 wide; the first layers take 56 numbers (the critics 59) in place of
# 11 (14): 11,520 more weights per network, some 16% more parameters. Checked and ruled out as differences of the
# task: SAC here normalises no observation, the variant keeps Hopper-v5's reset and its 1,000-step limit, and beyond
# the one-step lag the delay adds only a zero command at the first step.
#
# **Chance, as the first explanation.** When the first delayed runs ended, every synchronous run of this codebase's
# SAC with the default configuration on the undelayed Hopper-v5 at 100k lay below 1,300, the lowest history seed:
# `ch06-twin-q`'s three, and chapter 5's 610, 699 and 1,204 by older code. That argued against chance. It no longer
# does: a fresh plain seed of the follow-up ended at 1,628, above two of the three first history seeds. The same
# learner also went higher with something else changed: pink exploration (2,667 and 3,140), the 10 Hz filter (2,484,
# seed 1) and the asynchronous loop of section 1 (2,172, seed 1). The spread of SAC on Hopper at 100k reaches above
# 2,000.
#
# **The follow-up's design, fixed before its runs.** The seeds that prompted the question cannot answer it: a group
# noticed for looking high tends to look less so when drawn again. Nor can their seed numbers. Both history robots
# give a 56-number input, and a seed fixes the initial weights, the random phase's actions and the episodes' resets, so
# `ch07-history4` on seeds 0-2 (as first planned, changed before any of its runs) would have started as the seen runs
# did. Each question (Q1, Q2 in section 4) compares unseen seeds only, and asks for complete separation in the
# direction stated before the runs. With three seeds a side and one distribution, every seed of the named group above
# every seed of the other
# happens with probability $1/\binom{6}{3} = 0.05$, a one-sided test at 5%. The two questions share their control
# group, so they are not independent. If all nine seeds came from one distribution, both would hold with probability
# $1/\binom{9}{3} = 1/84 \approx 0.012$, and Q2 would hold in $20/84 \approx 0.24$ of the cases where Q1 does. The
# reading in the case that came about, both failing, was revised after the runs: it had read "weak evidence that the
# first runs' lead was seed noise", which eight of nine pairs in the history's favour, in each question, do not bear
# out. The rule itself is as it was. The follow-up cannot tell past observations from past actions; a history of
# actions alone would.
#
# **The follow-up's outcome (Table 7.8).** Each question needed every history run above every plain run, the one
# result three runs a side can accept at 5% (chapter 5's box). Neither held: one fresh plain run (1,628) ended above
# one history run in each, so 8 of 9 pairs went the history's way each time.
#
# **A pooled look, after the fact.** The six unseen history seeds (three delayed, three not) beat the three unseen
# plain ones in 16 of 18 pairs (one-sided $p = 0.048$, printed below). The look was chosen after the data and was
# never declared. It also mixes the two questions: nine of its pairs compare a *delayed* history robot with
# *undelayed* plain SAC, so delay and history are confounded there. It is a look at the history robots as a whole,
# delayed robot included. On "without a delay" only `ch07-history4` bears: 8 of 9 pairs, one-sided $p = 0.10$.
#
# **The declared test.** `history-above-plain` was declared after chapter 7's seeds 0-8 suggested it, so it is tested
# on fresh seeds 10-19 only (`h-history4-hopper`, `h-plain-hopper-fresh`). All twenty runs are in: the history's
# seeds end at 739 to 3,348, the plain ones at 276 to 1,156 (Table 7.9). The declared one-sided test gives
# $p = 0.0014$. The interquartile means, 2,016 and 858, differ by 1,158 (95% bootstrap interval 378 to 2,019); Table
# 7.9's difference is of these, not of the medians beside it. Each run is SAC by the fused update with `SACConfig()`,
# one thread, evaluated on 10 deterministic episodes every 5k steps.

# %%
if follow_up_done:
    pooled = [value for label in questions.values() for value in follow_up[label].returns]  # six unseen history runs
    pooled_p = rank_test_p(pooled, fresh_plain.returns, alternative="greater")
    pooled_pairs = sum(a > b for a in pooled for b in fresh_plain.returns)
    print(f"after the fact, not declared: the six unseen history runs pooled against the three fresh plain runs, "
          f"{pooled_pairs} of {len(pooled) * fresh_plain.n_seeds} pairs the history's way, one-sided p = {pooled_p:.3f}")

# %% [markdown]
#
# ### 5. Reusing data: the Hopper design
#
# **The first design's runs.** Hopper, after 50k steps of running flat out, was asked to run at 1 m/s for 30k new
# steps in three arms: relabel and continue, continue with the stale rewards, and start over. No arm learned the new
# task (Table 7.15, Figure 7.14).

# %%
reuse_names = ("ch07-relabel-source", "ch07-relabel", "ch07-relabel-stale", "ch07-relabel-restart")
for name in reuse_names:
    print(experiment_state(plan, name).note())
SPEED1 = "softac/Hopper-speed1-v0"
source_steps = plan.items_of("ch07-relabel")[0].run.start_steps  # where both continuations begin: the source's end
new_steps = plan.items_of("ch07-relabel-restart")[0].steps
for name in ("ch07-relabel", "ch07-relabel-stale"):  # each continuation trains as many new steps as starting over
    assert plan.items_of(name)[0].run.start_steps == source_steps == plan.items_of("ch07-relabel-source")[0].steps
    assert plan.items_of(name)[0].steps - source_steps == new_steps
reuse_arms = {"relabelled continuation": ("ch07-relabel", source_steps), "stale continuation": (
    "ch07-relabel-stale", source_steps), "fresh start": ("ch07-relabel-restart", 0)}  # label: (experiment, offset)
reuse_results = {label: plan.results(name) for label, (name, _) in reuse_arms.items()}
reuse_stats, reuse_table_arms, reuse_pairs = {}, {}, []
for at in (5_000, new_steps):
    arms_at = {label: Arm.of(reuse_results[label], SPEED1, offset + at) for label, (_, offset) in reuse_arms.items()}
    reuse_stats[at] = {label: arm.stats for label, arm in arms_at.items()}
    for label, arm in arms_at.items():
        reuse_table_arms[f"{label}, {at:,} new steps"] = arm
    reuse_pairs += [(f"relabelled continuation, {at:,} new steps", f"{other}, {at:,} new steps")
                    for other in ("stale continuation", "fresh start")]
display(pairs_table(reuse_table_arms, reuse_pairs))

# %% [markdown]
# **Table 7.15.** Hopper asked to run at 1 m/s: the relabelled continuation against the stale continuation and against
# starting over, at 5k and 30k new steps, evaluated under the new reward.

# %%
fig, ax = plt.subplots(figsize=(7, 3.6))
drawn = []
for label, (name, offset) in reuse_arms.items():
    if SPEED1 in reuse_results[label]:
        run_ = reuse_results[label][SPEED1]
        plot_learning_curves(ax, run_["steps"] - offset, run_["returns"], label=f"{label}, seeds {run_['seeds']}")
        drawn.append(label)
ax.set(title="Hopper asked to run at 1 m/s: reusing the old data or starting over", xlabel="new environment steps",
       ylabel="deterministic return (new reward)")
ax.xaxis.set_major_formatter(THOUSANDS)
if len(drawn) < len(reuse_arms):
    ax.text(0.5, 0.05, "not run yet: " + ", ".join(v for v in reuse_arms if v not in drawn), ha="center", fontsize=7,
            transform=ax.transAxes)
if drawn:
    ax.legend(fontsize=7)
plt.tight_layout()
plt.show()
print("plotted:", drawn)

# %% [markdown]
# **Figure 7.14.** The three arms on Hopper at 1 m/s over 30k new steps. All stay far below the roughly 1,000 that
# holding the speed would earn.
#
# **What holding 1 m/s earns.** Holding 1 m/s for a whole episode earns about 1,000: no speed penalty, and a healthy
# bonus of 1 on each of 1,000 steps, less a small control cost. A continuation's step count includes its source's 50k
# (Table 7.15 counts new steps).
#
# The run plan trains SAC on Hopper-v5 for 50k steps with a buffer that keeps `x_velocity` and `reward_survive`
# (`ch07-relabel-source`, seeds 0-2). These are by today's code on `ch06-twin-q`'s seeds, whose evaluations they must
# repeat exactly, which the cell below checks: keeping two more columns changes no update. Each run then continues for
# 30k steps on `softac/Hopper-speed1-v0` in two ways: every stored reward relabelled (`ch07-relabel`), or the old
# rewards kept (`ch07-relabel-stale`, which isolates what relabelling adds). The third arm trains 30k steps on the new
# task from scratch (`ch07-relabel-restart`), random phase included. Against starting over, a continuation reuses the
# agent as well as the data, so that comparison measures the two together; a fresh agent on the relabelled buffer
# would isolate the data, and was not run. A continuation is a run of its own (`start_from` in the plan): the queue
# loads its source's checkpoint (agent, optimisers, temperature, buffer and random generators), relabels the stored
# rewards or keeps them, evaluates the old policy under the new reward (0 new steps), and trains on with the same
# SACConfig. The two continuations of a seed start from one state and differ only in the stored rewards. All arms are
# evaluated under the new reward at equal *new* steps; the source's 50k are not counted. Equal steps are not equal
# updates: starting over spends its first 5,000 steps on uniform random actions without an update, so at 5k new steps
# it is still the untrained actor, and at 30k it has done 25,000 updates to the continuations' 30,000. The claim fixed
# before the runs: relabel-and-continue ahead of starting over at 5k and at 30k new steps, and ahead of the stale
# continuation, "ahead" meaning every seed above every seed of the other arm. `benchmarks/relabel.py` runs a short
# version of the three arms outside the queue. The Pendulum redesign (`h-relabel-pendulum*`) follows the same pattern
# at 10k steps, with ten fresh seeds an arm; its 40 runs trained in one session, since a continuation needs its
# source's checkpoint on the same machine. Table 7.11 comes from `benchmarks/relabel_angles.py`, run on those runs'
# final checkpoints where they trained (a 2-core AMD EPYC); it also writes how much relabelling changed each source's
# stored rewards (`book/results/ch07_relabel_pendulum_reward_change.csv`). The checkpoints are not committed, so its
# CSVs can be rebuilt only by training the runs again. The declared `relabel-above-restart` reads its two arms on
# different start states: a run's evaluation episodes start from states seeded by its seed and step, so a
# continuation at its step 20,000 and a restart at 10,000 never share one, and Pendulum's return varies with the start
# state by hundreds. Its p and interval treat those scores as exchangeable, which they are not quite;
# `relabel-above-stale` compares the same seeds at the same step, so its start states are paired. On Table 7.11's
# five common start states the three arms' median returns are -135, -137 and -136. On the same table, the arms
# trained on the new reward settle above zero on 7 or 8 seeds of 10, against the source's 4 (a look not declared).
#
# The third design (`h-relabel-down*`, seeds 20-29) was chosen after a two-seed pilot on seeds 0 and 1, outside the
# book's results (its runs are not kept). The pilot tried two changes. A torque cost 250 times dearer
# (`ctrl_cost_weight` 0.25) changed the old policy's return by about 20, and no arm moved from it in 10k new steps: the
# swing-up spends little torque. Hanging still separated the arms: after 10k new steps, relabel and continue ended at
# -46 and -48, the stale continuation at -1,315 and -1,589, starting over at -40 and -43. So `relabel-down-above-stale`
# was expected to decide, and `relabel-down-above-restart` is the direction the book's sources expect, which the pilot
# did not show; both were declared in `book/runs.toml` before any run of seeds 20-29. (The plan's comment above these
# experiments first said the pilot chose among three designs; it tried the two above, and the comment now says so.) The
# restart's `eval_step_offset = 10_000` seeds its evaluation at step k as a continuation's at 10,000 + k, so the three
# arms meet the same evaluation episodes. The declared tests do not use that pairing: they compare the arms' final
# returns as two unpaired groups of ten, which is valid, and conservative when paired scores correlate. Here the
# restart's and the relabelled run's finals correlate across seeds at $r = 0.94$. `relabel-down-above-restart` gives $p
# = 0.84$ and an IQM difference of -5 [-18, 8]; `relabel-down-above-stale` gives $p = 5.4 \times 10^{-6}$, the smallest
# p ten seeds a side can give ($1/\binom{20}{10}$), and an IQM difference of 1,090 [903, 1,249]. A paired look, not
# declared, uses the pairing: starting over ends ahead of the same seed's relabelled run on 8 of 10 seeds, by 4.9 on
# average (Wilcoxon signed-rank, two-sided $p = 0.027$), a lead the unpaired interval, [-18, 8], cannot see. The arms
# share more than start states. A run's random phase draws its actions and its episodes from its seed alone, and the two
# environments differ only in the reward, so the restart's first 5k transitions are its source's (a replay of seeds 20
# and 27 outside the book matched bit for bit). The 40 runs trained in one session on a 2-core AMD EPYC, each
# continuation from its source's checkpoint on that machine, the sources and restarts packed several to a job: 0.8
# core-hours in all, by their metadata. Figure 7.11's readings of the curves (how long relabelling stayed at the old
# policy's return, when starting over led, the updates each took) were made after the runs and are not tests.

# %%
restart_config = SACConfig.from_dict(plan.experiments["ch07-relabel-restart"].get("config", {}))
restart_s0 = max(restart_config.random_steps, restart_config.batch_size - 1)  # the Trainer's steps before an update
# the numbers the prose above gives, checked against the plan
assert (source_steps, new_steps, restart_config.random_steps, new_steps - restart_s0) == (50_000, 30_000, 5_000, 25_000)
# at 0 new steps both continuations evaluate the same policy (the source's) with the same seeds: equal rows, or they
# did not start from the same checkpoint
continuations = [reuse_results[label][SPEED1] for label in ("relabelled continuation", "stale continuation")
                 if SPEED1 in reuse_results[label]]
if len(continuations) == 2 and all(source_steps in run_["steps"] for run_ in continuations):
    at_start = [dict(zip(run_["seeds"], run_["returns"][:, list(run_["steps"]).index(source_steps)]))
                for run_ in continuations]
    both = sorted(seed for seed in set(at_start[0]) & set(at_start[1])
                  if np.isfinite([arm[seed] for arm in at_start]).all())
    same = all(at_start[0][seed] == at_start[1][seed] for seed in both)
    print(f"at 0 new steps (the source's policy under the new reward), seeds {both}: relabelled arm "
          f"{', '.join(f'{at_start[0][seed]:,.1f}' for seed in both)}, stale arm "
          f"{', '.join(f'{at_start[1][seed]:,.1f}' for seed in both)}: "
          + ("equal, as one checkpoint and one evaluation must give" if same else
             "NOT equal: the two arms did not start from the same state, and their comparison mixes that in"))
    assert same, "the two continuations of a seed must start from one checkpoint"
# the source runs are SAC on Hopper-v5 by today's code and seeds, as ch06-twin-q: keeping two info columns in the
# buffer must leave training as it was, evaluation for evaluation wherever both evaluated
source_runs, twin_runs = plan.results("ch07-relabel-source").get("Hopper-v5"), white_runs.get("Hopper-v5")
if source_runs and twin_runs:
    shared_steps = sorted(set(source_runs["steps"]) & set(twin_runs["steps"]))
    shared_seeds = sorted(set(source_runs["seeds"]) & set(twin_runs["seeds"]))
    assert shared_steps and shared_seeds  # something to compare
    columns = [[list(run_["steps"]).index(step) for step in shared_steps] for run_ in (source_runs, twin_runs)]
    rows = [run_["returns"][[run_["seeds"].index(seed) for seed in shared_seeds]][:, c]
            for run_, c in zip((source_runs, twin_runs), columns)]
    same = np.array_equal(*rows, equal_nan=True)
    print(f"ch07-relabel-source against ch06-twin-q, seeds {shared_seeds} at {len(shared_steps)} shared evaluation "
          f"steps: {'identical' if same else 'NOT identical'}")
    assert same or not own_results  # simulated results may differ

# %% [markdown]
# ### 6. Robustness: Experiment 8
#
# Size 0 of every perturbation is the nominal environment itself, tested bit for bit. In full mode every actor runs
# every size three times; in quick mode one actor runs the middle sizes once.
#
# ### 6. Robustness: the Ant sweep
#
# The first robustness comparison ran on Ant-v5. `ch07-td3-ant` trained TD3 on nominal Ant-v5 (its authors' current
# settings but SAC's 5,000 random steps), three seeds of 100k steps, against chapter 5's three SAC actors at 100k.
# `benchmarks/robustness.py` measured all six actors at every size of every perturbation, ten episodes each from the
# same start states, and committed its table as `book/results/robustness/ant.csv`. It ran in three invocations while
# the TD3 runs finished (SAC's three actors, TD3's seeds 0 and 1, TD3's seed 2), their rows joined in that order and
# the committed figure drawn by the benchmark's own `plot`. Each actor is measured on its own, from start states that
# do not depend on the actor, so this equals the single command
# `OMP_NUM_THREADS=1 MUJOCO_GL=egl python benchmarks/robustness.py book/results/mujoco/Ant-v5_seed*_actor.pt
# book/results/ch07_td3_ant/Ant-v5_seed*_actor.pt --episodes 10 --csv book/results/robustness/ant.csv
# --png book/results/robustness/ant.png`.
#
# Ant-v5 pays 1 per step for staying up, so an actor that stands still scores about 1,000 over a full episode, and
# the distance walked (the final $x$) is reported beside the return. An episode ends early when the torso leaves
# Ant-v5's healthy band, $0.2 \le z \le 1$ m, in either direction: below is a fall, above is a jump or a flip, and the
# table counts both and how many left upwards ("high"). That height is measured from $z = 0$, not from the ground under
# the robot. On the terrain, whose heights span $\pm A/2$ about $z = 0$, the band moves against the ground by up to
# $A/2$ (0.2 m at the largest $A = 0.4$ m), so a termination there is partly the terrain's geometry.
#
# What is compared, and where, was fixed before the TD3 runs were in. Per perturbation, at its largest size, each
# actor's share of its own nominal return, by the rank test over three actors a side, provided that size lowered every
# actor's return (every share at most 1). A share is only as steady as the nominal return under it. Both learners'
# actors earn between about 360 and 890 on the nominal robot, and for five of the six, 4 to 8 of 10 nominal episodes
# end early. A perturbation that keeps such an actor in its band lifts its share above 1, which is not robustness but a
# weakness of the nominal policy. Where a share exceeds 1 the verdict compares the returns at that size instead: which
# learner does better on the perturbed robot, not which is more robust. Each verdict is at best $p = 0.10$ (three
# actors a side); the other twelve sizes are description. The four perturbations reuse the same actors, so their
# verdicts are not independent and are not pooled.

# %%
assert max(perturb.PERTURBATIONS["terrain"].sizes) == 0.4  # the largest A the prose above names
print(experiment_state(plan, "ch07-td3-ant").note())
SWEEP = Path(plan.results_root) / "robustness" / "ant.csv"  # benchmarks/robustness.py, committed
sweep = perturb.read_sweep(SWEEP) if SWEEP.exists() else {}
sweep_verdicts = {}  # perturbation: (what was compared, {"SAC": SeedStatistics, "TD3": ...}) at its largest size
sweep_described = []  # (perturbation, size, what, higher) where the rule, applied at another size, separates
if {"sac", "td3"} <= set(sweep):
    learners = {"SAC": sweep["sac"], "TD3": sweep["td3"]}
    for label, by_kind in learners.items():
        curves = next(iter(by_kind.values()))  # every perturbation's size 0 is the same nominal rows
        at_zero = curves.sizes == 0
        print(f"{label}: {len(curves.actors)} actors, {curves.episodes} episodes per size; nominal return "
              + ", ".join(f"{r:,.0f}" for r in curves.returns[:, at_zero].ravel()) + "; episodes ended early "
              + ", ".join(f"{t} ({h} high)" for t, h in zip(curves.terminated[:, at_zero].ravel(),
                                                             curves.terminated_high[:, at_zero].ravel())))
    fig, axes = plt.subplots(2, 4, figsize=(13, 5.6), sharey="row")
    for column, kind in enumerate(perturb.PERTURBATIONS):
        by_learner = {label: by_kind[kind] for label, by_kind in learners.items()}
        sizes = by_learner["SAC"].sizes
        assert np.array_equal(sizes, by_learner["TD3"].sizes), "both learners at the same sizes"
        nominal_ok = all(np.all(c.returns[:, c.sizes == 0] > 0) for c in by_learner.values())
        kept = {label: c.kept() for label, c in by_learner.items()} if nominal_ok else None
        print(f"\n{kind}: {perturb.PERTURBATIONS[kind].label}")
        print(f"{'size':>6} {'SAC return':>20} {'ended early':>12} {'TD3 return':>20} {'ended early':>12} "
              f"{'SAC kept':>9} {'TD3 kept':>9} {'p (kept)':>9}   (kept: the median actor's; p: '-' where a share "
              f"exceeds 100%)")
        for i, size in enumerate(sizes):
            line = f"{size:>6g}"
            for c in by_learner.values():
                returns = c.returns[:, i]
                line += (f" {np.mean(returns):>6,.0f} [{returns.min():>5,.0f}, {returns.max():>5,.0f}] "
                         f"{c.terminated[:, i].sum():>3} ({c.terminated_high[:, i].sum():>2} high)")
            if kept is not None:  # the median actor's share: a mean of three follows its weakest denominator
                line += f" {np.median(kept['SAC'][:, i]):>9.0%} {np.median(kept['TD3'][:, i]):>9.0%}"
                raised = any(np.any(shares[:, i] > 1) for shares in kept.values())  # not robustness: no test
                p_text = "-" if size == 0 or raised else f"{rank_test_p(kept['SAC'][:, i], kept['TD3'][:, i]):.2f}"
                line += f" {p_text:>9}"
            print(line)
        for i in range(len(sizes) - 1) if kept is not None else ():  # the rule at the other sizes: description
            if sizes[i] == 0:
                continue
            shares_fell = all(np.all(shares[:, i] <= 1) for shares in kept.values())
            measure = {label: (kept[label][:, i] if shares_fell else c.returns[:, i]) for label, c in by_learner.items()}
            if separation_everywhere([(measure["SAC"], measure["TD3"])]) is not None:
                higher = "SAC" if measure["SAC"].min() > measure["TD3"].max() else "TD3"
                sweep_described.append((kind, float(sizes[i]), "kept share" if shares_fell else "return", higher))
        largest = -1  # the verdict's size, fixed before the TD3 runs
        if kept is None:
            print(f"a nominal return not above 0: no share of it is defined, and {kind} is not compared")
        elif all(np.all(shares[:, largest] <= 1) for shares in kept.values()):
            stats_ = {label: seed_statistics(shares[:, largest]) for label, shares in kept.items()}
            sweep_verdicts[kind] = ("kept share", stats_)
            print(f"at size {sizes[largest]:g}, every actor's return lowered; the verdict compares each actor's share "
                  f"of its own nominal return:")
        else:
            stats_ = {label: seed_statistics(c.returns[:, largest]) for label, c in by_learner.items()}
            sweep_verdicts[kind] = ("return", stats_)
            raised = {label: [f"{v:.0%}" for v in shares[:, largest] if v > 1] for label, shares in kept.items()}
            print(f"at size {sizes[largest]:g} some actor's return rose above its nominal one (shares above 100%: "
                  + "; ".join(f"{label} {', '.join(v)}" for label, v in raised.items() if v)
                  + "): the verdict compares the returns on the perturbed robot (which learner does better there, "
                    "not which is more robust):")
        if kind in sweep_verdicts:
            what, stats_ = sweep_verdicts[kind]
            display(pairs_table({f"SAC, {what}": Arm(stats_["SAC"]),
                                 f"TD3 (current authors' settings), {what}": Arm(stats_["TD3"])},
                                [(f"SAC, {what}", f"TD3 (current authors' settings), {what}")]))
        for colour, (label, c) in zip(("C0", "C3"), by_learner.items()):
            for ax, values in zip(axes[:, column], (c.returns, c.x_final)):
                ax.plot(c.sizes, values.mean(axis=0), "o-", color=colour, label=f"{label} ({len(c.actors)} actors)")
                ax.fill_between(c.sizes, values.min(axis=0), values.max(axis=0), color=colour, alpha=0.2)
        axes[0, column].set(title=kind)
        axes[1, column].set_xlabel(perturb.PERTURBATIONS[kind].label, fontsize=7)
    axes[0, 0].set_ylabel(f"return (mean of {next(iter(sweep['sac'].values())).episodes} episodes)")
    axes[1, 0].set_ylabel("x at the episode's end, m")
    axes[0, 0].legend(fontsize=7)
    fig.suptitle("Ant-v5 actors trained on the nominal robot, under perturbations never seen (mean over actors, "
                 "shaded: worst to best)", fontsize=9)
    plt.tight_layout()
    plt.show()
    print("\nthe same rule at the twelve other sizes, a description (twelve looks, each p >= 0.10): complete "
          "separations at " + (", ".join(f"{kind} {size:g} ({what}, {higher} above)" for kind, size, what, higher
                                         in sweep_described) or "none"))
else:
    print(f"{SWEEP} holds no sweep of both learners yet ({sorted(sweep) or 'no file'}): the robustness "
          f"comparison is not made")

# %% [markdown]
# **Figure 7.15.** The Ant sweep: SAC (chapter 5's actors, 100k steps) against TD3 (its authors' current settings,
# 100k steps) under each perturbation, every size, ten episodes each.
#
# ### 6. Robustness: the declared HalfCheetah test
#
# **The declared test's settings.** TD3 runs with its authors' current settings and SAC's 5,000 random steps (Table
# 7.11).
#
# **How it is tested.** `sac-keeps-more-under-perturbation` is tested on the mean probability of improvement over the
# three perturbations (not on all three at once), relabelling the same six actors jointly across them, so its smallest
# p is $1/\binom{6}{3} = 1/20$. It reads its sweep, `book/results/robustness/halfcheetah.csv`, written in one
# invocation on a 2-core AMD EPYC once TD3's third run had finished (about 13 s an actor):
# `OMP_NUM_THREADS=1 MUJOCO_GL=egl python benchmarks/robustness.py --env HalfCheetah-v5
# book/results/mujoco/HalfCheetah-v5_seed*_actor.pt book/results/ch07_td3_halfcheetah/HalfCheetah-v5_seed*_actor.pt
# --perturbations push friction mass --episodes 10 --csv book/results/robustness/halfcheetah.csv
# --png book/results/robustness/halfcheetah.png`. The TD3 runs (`h-td3-halfcheetah-300k`, seeds 0-2) took about
# 0.8-1.0 core-hours each by their metadata; their final evaluations were 6,918, 5,763 and 7,597, against SAC's 6,391,
# 7,004 and 8,734.
#
# `sac-keeps-more-under-perturbation` was declared on 2026-12-23 (c592a66) without a push size. HalfCheetah's sizes,
# the largest push of 400 N included, were set just after (25acbb9), when the SAC arm's actors (`ch05-robots-300k`)
# were already committed and could have been looked at, and before any TD3 run. It was first declared with each
# perturbation relabelled on its own (8,000 relabellings, smallest p 1/8,000). That treats three correlated shares of
# the same six actors as independent, and a review simulated a false-positive rate of 0.18-0.20 at 5% under
# correlated shares. It was corrected to the joint relabelling (20 relabellings, smallest p 1/20) before any TD3 run
# (`book/runs.toml`'s note; `softac.lab.stats.one_sided_p(..., joint=True)`).
#
# ### The findings in full
#
# Every run of the chapter's own plan is in (the declared comparisons' runs, named `h-...`, are read through their
# hypotheses). Each sentence below is checked on the committed results by the cell after the list; full mode's
# smoothness and HalfCheetah figures in full mode only.
#
# * **Asynchronous sampling.** Experiment 1's $\ell$ (about 0.1-0.3 in its runs) is not Table 7.1's: `AsyncTrainer.run`
#   copies a transition as soon as it is written, while the queue's `AsyncRunTrainer` copies one per step, on the
#   Trainer's schedule. The chapter therefore reads Experiment 1's acting versions from the sampler's ring and computes
#   $\ell^{\text{sched}}$ itself (`bookhelpers.ch07.acting_versions`). The queue's `sac-async` runs were never resumed;
#   their metadata's `"resume": "exact"` says only that, since an asynchronous run resumes approximately (below).
#   Through the queue, at $\kappa = 1$, every finished run did exactly the Trainer's number
#   of updates with every action's lag within its bound ($L + K - 1$: 8 and 249), the sampler sitting at its cap
#   (every seed's mean lag within the tolerance above of $L + (K - 1)/2$; on Hopper 224.24 against 224.5). On
#   Pendulum-v1 at 15k steps neither lead is told apart from the synchronous loop on the same seeds: $L = 8, K = 1$
#   overlaps ($p = 0.50$), and so does $L = 200, K = 50$ ($p = 0.70$), although its IQM is 85 lower, two of its three
#   seeds ending below every synchronous seed. The second look overlaps for both ($p = 0.70$ and $1.00$): it does not
#   show a lag of a whole episode slowing learning on Pendulum. On Hopper-v5 at 100k, the same $L = 200, K = 50$ (a
#   mean lag of 224.24 updates) ended at 832, 2,172 and 945 against the synchronous loop's 782, 410 and 838, seeds 0-2
#   on both sides, compared unpaired: the seeds overlap ($p = 0.20$; medians 945 and 782, the IQM, here the mean of
#   three, 639 higher), 8 of the 9 pairs in the asynchronous runs' favour, and so do the mean returns over all
#   evaluations ($p = 0.40$). Three seeds a side cannot exclude a cost (at 5% the exact test rules out no shift of any
#   size).
# * **Smooth exploration.** OU and pink noise keep every step's $\varepsilon_t$ $\mathcal N(0, 1)$ (exactly by
#   construction; measured over many chains), so the actions' per-step distribution at a given $(\mu, \sigma)$ is the
#   $\pi$
#   whose density SAC computes, while DDPG's unstandardised OU would not be; that SAC's update stays right with such a
#   behaviour is an argument (the Markov state), not a measurement. On each of chapter 5's Hopper actors, OU and pink
#   noise lowered the jitter and the high-frequency share of the sampled actions below white noise's (in full mode's
#   five episodes, to between 0.4 and 0.7 of white noise's jitter), and the 10 Hz filter lowered both for the commands
#   it filtered. Trained with pink noise, SAC's return at 100k overlaps white-noise SAC's by the same code
#   ($p = 0.40$), two pink seeds (2,667 and 3,140) above every white one; the worst pink seed ended 365 below the
#   best white seed, and no cost of any size is excluded. The pink-trained actors' jitter and high-frequency share
#   with pink sampling overlap those of the
#   white-trained actors with white sampling, and their deterministic policies overlap too; one pink-trained policy
#   (seed 0) has more jitter, deterministic, than any white-trained one. Behind the 10 Hz filter, SAC's return
#   (evaluated behind the filter) at 100k overlaps white-noise SAC's ($p = 1.00$; one filtered seed, 2,484, above
#   every white one; the worst filtered seed ended 226 below the best white seed). The filtered actors' commands, as
#   the motors receive
#   them, have less jitter than every white-trained actor's, exploring and deterministic alike, and a lower
#   high-frequency share when exploring (every seed each time, $p = 0.10$); their deterministic high-frequency share
#   overlaps.
# * **Deployment.** The exported numpy policy equals the agent's deterministic action to float32 rounding. In the
#   committed benchmark it answers at the median about 1.6 times faster than `agent.act` and about 18 times faster
#   than Stable-Baselines3's `predict`, and every p99 lies well within Hopper's 8 ms control period. The ratios are
#   per-call overhead of Python and torch, so they belong to that computer and those library versions.
# * **Latency and history.** On Hopper at 100k, every seed of SAC with the plain observation on the delayed robot
#   (312, 225, 354) ended below every seed without the delay (782, 410, 838), and every seed given the 4-step history
#   (1,498, 1,729, 1,300) above every plain delayed seed: orderings of three seeds a side (two-sided $p = 0.10$ each,
#   no direction having been fixed before these runs). The history's seeds also ended above every undelayed seed of
#   `ch06-twin-q`, which the pending action cannot explain. The follow-up, read by the rule fixed before its runs,
#   shows neither that lead nor a gain from the history alone: the fresh delayed-history seeds (2,796, 1,174, 2,687) did
#   not all end above the fresh plain undelayed ones (406, 1,628, 382), and neither did the history on the undelayed
#   robot (3,173, 2,720, 1,470); one-sided $p = 0.10$ each. In each question 8 of the 9 pairs went the history's way,
#   one fresh plain seed (1,628) alone ending above a history seed, and the IQMs (outside the rule) are 2,219 and 2,454
#   against 805. Pooled after the fact, the six unseen history seeds beat the three unseen plain ones in 16 of 18 pairs
#   (one-sided $p = 0.048$, never declared), a look that mixes the delayed robot in; on the undelayed robot alone, 8
#   of 9 ($p = 0.10$). The declared ten-seed test on fresh seeds 10-19 then decided that second question (Table 7.9,
#   one-sided $p = 0.0014$). Whether past observations or past actions carry it is not tested.
# * **Data reuse.** Relabelled rewards equal the new environment's, exactly, and the two continuations of each seed
#   evaluated the same policy at 0 new steps. On Hopper asked to run at 1 m/s, at 5k and at 30k new steps the
#   relabelled continuation's seeds overlap both the stale continuation's and those of starting over, so the claim
#   fixed before the runs is not met. All three arms stay far below what holding 1 m/s for a whole episode would earn
#   (about 1,000): at 30k new steps their IQMs are 115, 93 and 88, every seed below 200.
# * **Robustness on Ant.** At the largest size of each perturbation, where the rule fixed before the TD3 runs compares
#   them, SAC's and TD3's actors are not ordered. At the strongest pushes (64 N) and the roughest terrain (0.4 m) every
#   actor's return fell, and the shares of their own nominal return that the two learners' actors kept overlap
#   ($p = 0.70$ and $1.00$); at the largest friction cut and mass increase some actors earned more than on the nominal
#   robot, and their returns there overlap too ($p = 1.00$ and $0.40$). Of the twelve other sizes, the same rule
#   separates the actors at one (the returns at half the mass, TD3 above, $p = 0.10$), less than the 1.2 that chance
#   gives in twelve looks. At 100k steps both learners' Ant actors are weak: on the nominal robot 29 of their 60
#   episodes ended early, every one with the torso above its band (not a fall), and over the whole sweep 369 of 376
#   (the other 7 on the terrain, where the band is confounded with the ground). Averaged over each learner's actors,
#   every friction cut and every mass increase left fewer episodes ending early and a higher return, though not for
#   every actor (TD3's seed 2 earns less at every mass increase, SAC's seed 2 less at the largest friction cut). That
#   TD3 actor ends within about 2 m of its start along $x$ under every condition, earning its nominal return almost
#   without walking, so its shares near 100% partly reward not walking.
# * **Robustness on HalfCheetah (Experiment 8, full mode).** Every one of chapter 5's 300k SAC actors kept at least
#   90% of its nominal return under 50 N pushes, between a third and 80% under the largest push (400 N) and under 99%
#   less
#   friction, less than 40% at twice the mass, and at four and eight times the mass a return about zero or below
#   (less than 5% of the nominal return).
# * **The real robots' hours** of the source are its own; nothing here reproduces them.

# %%
def seeds_overlap(a, b) -> bool:
    """Neither set of per-seed values lies wholly above the other (ties count as overlap)."""
    return separation_everywhere([(a, b)]) is None


PENDING: set[str] = set()  # the list's pending: none, every run of the chapter is in
# the findings' runs ("h-" experiments, issue 33) are read through their declared hypotheses, pending until complete
CH07 = [name for name in plan.experiments if plan.experiments[name].get("chapter") == 7 and not name.startswith("h-")]
complete = {name: experiment_state(plan, name).complete for name in CH07}
if own_results:  # on the book's own results, the list must be up to date
    assert {name for name, done in complete.items() if not done} <= PENDING, "the list calls a missing run finished"
    finished_since = sorted(name for name in PENDING if complete[name])
    if finished_since:  # committing a finished run must not break the book; the next edit of the list states it
        print(f"complete since the list above was written, its finding not yet stated there: {finished_since}")
    # asynchronous sampling: updates, lags and the cap were asserted per run in section 1
    for name in ("ch07-async-pendulum-lead8", "ch07-async-pendulum-lead200", "ch07-async-hopper-lead200"):
        recorded, at_cap = async_lags[name]
        assert len(recorded) == 3 and at_cap
    (lead8, sync8), (lead200, sync200) = (async_finals[n] for n in ("ch07-async-pendulum-lead8",
                                                                     "ch07-async-pendulum-lead200"))
    assert math.isclose(rank_test_p(lead8.returns, sync8.returns), 0.5)
    assert math.isclose(rank_test_p(lead200.returns, sync200.returns), 0.7)
    assert round(sync200.iqm - lead200.iqm) == 85 and sum(r < sync200.worst for r in lead200.returns) == 2
    assert seeds_overlap(lead8.returns, sync8.returns) and seeds_overlap(lead200.returns, sync200.returns)  # 7.2
    assert [round(rank_test_p(*(m.returns for m in async_curve_means[n])), 2)
            for n in ("ch07-async-pendulum-lead8", "ch07-async-pendulum-lead200")] == [0.7, 1.0]
    # asynchronous sampling, Hopper: overlap on the final return and on the mean over all evaluations
    lead200_hopper, sync_hopper = async_finals["ch07-async-hopper-lead200"]
    assert [round(r) for r in lead200_hopper.returns] == [832, 2172, 945]
    assert [round(r) for r in sync_hopper.returns] == [782, 410, 838]
    assert math.isclose(rank_test_p(lead200_hopper.returns, sync_hopper.returns), 0.2)
    assert seeds_overlap(lead200_hopper.returns, sync_hopper.returns)
    assert sum(a > b for a in lead200_hopper.returns for b in sync_hopper.returns) == 8  # "8 of 9 pairs"
    assert round(lead200_hopper.iqm - sync_hopper.iqm) == 639
    assert (round(lead200_hopper.median), round(sync_hopper.median)) == (945, 782)
    assert round(np.mean([r["policy_lag_mean"] for r in async_lags["ch07-async-hopper-lead200"][0]]), 2) == 224.24
    hopper_means = [m.returns for m in async_curve_means["ch07-async-hopper-lead200"]]
    assert math.isclose(rank_test_p(*hopper_means), 0.4) and seeds_overlap(*hopper_means)
    # smooth exploration: the returns
    pink, white = smooth_stats["pink noise"], smooth_stats["white noise (ch06-twin-q)"]
    lowpass = smooth_stats["10 Hz filter"]
    assert math.isclose(rank_test_p(pink.returns, white.returns), 0.4) and seeds_overlap(pink.returns, white.returns)
    assert math.isclose(rank_test_p(lowpass.returns, white.returns), 1.0)
    assert seeds_overlap(lowpass.returns, white.returns)
    assert (round(white.best - pink.worst), round(white.best - lowpass.worst)) == (365, 226)
    # "two of the three pink runs ended far above every white run, and one filtered run did"
    assert sum(r > white.best for r in pink.returns) == 2 and sum(r > white.best for r in lowpass.returns) == 1
    if not QUICK:  # the smoothness figures of full mode's five episodes (quick mode's single episode differs)
        for seed, rows in smoothness.items():  # chapter 5's actors: OU and pink against white
            jitter = {kind: np.mean([r["jitter"] for r in rows[kind]]) for kind in ("white", "OU", "pink")}
            # "0.4-0.7" (0.395 rounds to 0.4)
            assert all(0.395 < jitter[kind] / jitter["white"] < 0.7 for kind in ("OU", "pink")), (seed, jitter)
        for mine, theirs in (("pink", "white"), ("deterministic", "deterministic")):
            for key in ("jitter", "hf"):
                assert seeds_overlap([m[mine][key] for m in trained_smoothness["pink noise"].values()],
                                     [m[theirs][key] for m in white_measured.values()])
        pink_deterministic = {seed: m["deterministic"]["jitter"] for seed, m in trained_smoothness["pink noise"].items()}
        assert pink_deterministic[0] > max(m["deterministic"]["jitter"] for m in white_measured.values())
        below_white = {}  # (kind, measure): every filtered actor below every white-trained one
        for mine, theirs in (("white, 10 Hz filter", "white"), ("deterministic, 10 Hz filter", "deterministic")):
            for key in ("jitter", "hf"):
                ours = [m[mine][key] for m in trained_smoothness["10 Hz filter"].values()]
                reference = [m[theirs][key] for m in white_measured.values()]
                below_white[theirs, key] = max(ours) < min(reference)
                assert below_white[theirs, key] or seeds_overlap(ours, reference)
        assert below_white == {("white", "jitter"): True, ("white", "hf"): True, ("deterministic", "jitter"): True,
                               ("deterministic", "hf"): False}
        # Experiment 8: chapter 5's HalfCheetah actors, every size, three episodes each
        assert len(cheetah_curves) == 3
        for seed, curves in cheetah_curves.items():
            share = {kind: dict(zip(curves[kind].sizes, curves[kind].mean / curves["nominal"].mean[0]))
                     for kind in ("push", "friction", "mass")}
            assert share["push"][50.0] >= 0.9, (seed, share)
            # "between a third and four fifths"; "about zero or below" at four and eight times the mass
            assert 1 / 3 < share["push"][400.0] < 0.8 and 1 / 3 < share["friction"][0.99] < 0.8, (seed, share)
            assert share["mass"][1.0] < 0.4 and share["mass"][3.0] < 0.05 and share["mass"][7.0] < 0.05, (seed, share)
    # latency and history: the orderings the text states, and the follow-up's premise
    plain_delayed, history_delayed, undelayed = (delay_stats[label] for label in (
        "delay 1, plain", "delay 1, history 4", "no delay (ch06-twin-q)"))
    assert [round(r) for r in plain_delayed.returns] == [312, 225, 354]
    assert [round(r) for r in history_delayed.returns] == [1498, 1729, 1300]
    assert [round(r) for r in undelayed.returns] == [782, 410, 838]
    assert plain_delayed.best < undelayed.worst and history_delayed.worst > plain_delayed.best
    assert history_delayed.worst > undelayed.best  # the ordering the follow-up's prose starts from
    plain_hopper = statistics_at(plan.results("ch05-robots-100k")["Hopper-v5"], REFERENCE_STEPS)  # chapter 5's
    assert history_delayed.worst > max(plain_hopper.best, undelayed.best)  # "when the first delayed runs ended"
    assert sorted(round(r) for r in plain_hopper.returns) == [610, 699, 1204]
    assert round(lead200_hopper.best) == 2172  # the chance argument, with the pink and filtered seeds:
    assert sorted(round(r) for r in pink.returns if r > 2000) == [2667, 3140]
    assert [round(r) for r in lowpass.returns if r > 2000] == [2484]
    # the follow-up, by the rule fixed before its runs: both questions fail, 8 of 9 pairs each the history's way
    fresh_history, undelayed_history = follow_up["delay 1, history 4, fresh seeds"], follow_up["no delay, history 4"]
    assert [round(r) for r in fresh_history.returns] == [2796, 1174, 2687]
    assert [round(r) for r in fresh_plain.returns] == [406, 1628, 382]
    assert [round(r) for r in undelayed_history.returns] == [3173, 2720, 1470]
    assert [round(r) for r in fresh_plain.returns if r > history_delayed.worst] == [1628]  # "above two of the three"
    assert sum(r < 1628 for r in history_delayed.returns) == 2
    for group in (fresh_history, undelayed_history):
        assert group.worst < fresh_plain.best  # the question fails
        assert math.isclose(rank_test_p(group.returns, fresh_plain.returns, alternative="greater"), 0.1)
        assert sum(a > b for a in group.returns for b in fresh_plain.returns) == 8
    assert [round(b) for b in fresh_plain.returns
            if any(b > a for group in (fresh_history, undelayed_history) for a in group.returns)] == [1628]
    assert [round(g.iqm) for g in (fresh_history, undelayed_history, fresh_plain)] == [2219, 2454, 805]
    assert all(math.isclose(rank_test_p(a.returns, b.returns), 0.1) for a, b in (
        (plain_delayed, undelayed), (history_delayed, plain_delayed), (history_delayed, undelayed)))
    pooled_history = fresh_history.returns + undelayed_history.returns  # the pooled look, after the fact
    assert sum(a > b for a in pooled_history for b in fresh_plain.returns) == 16
    assert round(rank_test_p(pooled_history, fresh_plain.returns, alternative="greater"), 3) == 0.048
    # data reuse: the claim not met at either step, the relabelled seeds overlapping both other arms
    for at in reuse_stats:
        ours = reuse_stats[at]["relabelled continuation"].returns
        assert all(seeds_overlap(ours, reuse_stats[at][other].returns)
                   for other in ("stale continuation", "fresh start"))
        assert all(stats_.best < 200 for stats_ in reuse_stats[at].values())  # far below about 1,000
    assert [round(reuse_stats[new_steps][label].iqm) for label in reuse_arms] == [115, 93, 88]
    # robustness on Ant: the committed sweep and the verdicts of the rule fixed before the TD3 runs
    assert {"sac", "td3"} <= set(sweep) and all(len(c.actors) == 3 and c.episodes == 10
                                                for by_kind in sweep.values() for c in by_kind.values())
    assert {kind: what for kind, (what, _) in sweep_verdicts.items()} == {
        "push": "kept share", "friction": "return", "mass": "return", "terrain": "kept share"}
    for kind, (_, verdict) in sweep_verdicts.items():
        assert seeds_overlap(verdict["SAC"].returns, verdict["TD3"].returns), kind
    assert {kind: round(rank_test_p(v["SAC"].returns, v["TD3"].returns), 2) for kind, (_, v) in
            sweep_verdicts.items()} == {"push": 0.7, "friction": 1.0, "mass": 0.4, "terrain": 1.0}
    for by_kind in sweep.values():  # the sizes the prose names: every size of every perturbation
        assert {kind: tuple(c.sizes) for kind, c in by_kind.items()} == {
            kind: tuple(sorted(perturbation.sizes)) for kind, perturbation in perturb.PERTURBATIONS.items()}
    assert sweep_described == [("mass", -0.5, "return", "TD3")]
    nominal_rows = [by_kind["push"] for by_kind in sweep.values()]
    assert [int(sum(c.terminated[:, c.sizes == 0].sum() for c in nominal_rows)),
            int(sum(c.terminated_high[:, c.sizes == 0].sum() for c in nominal_rows)),
            sum(c.episodes * len(c.actors) for c in nominal_rows)] == [29, 29, 60]
    assert all(360 < r < 890 for c in nominal_rows for r in c.returns[:, c.sizes == 0].ravel())  # "360 and 890"
    assert sum(4 <= t <= 8 for c in nominal_rows for t in c.terminated[:, c.sizes == 0].ravel()) == 5  # "five of six"
    ended = {kind: np.sum([(c.terminated[:, c.sizes != 0].sum(), c.terminated_high[:, c.sizes != 0].sum())
                           for c in (by_kind[kind] for by_kind in sweep.values())], axis=0)
             for kind in perturb.PERTURBATIONS}  # the nominal rows (29, 29) counted once, above
    assert tuple(map(int, np.sum(list(ended.values()), axis=0) + 29)) == (376, 369)
    assert all(int(low - high) == 0 for kind, (low, high) in ended.items() if kind != "terrain")  # the 7: terrain
    for by_kind in sweep.values():  # averaged over the actors, every friction cut and mass increase
        for kind in ("friction", "mass"):
            c = by_kind[kind]
            nominal = c.sizes == 0
            for i in np.flatnonzero(c.sizes > 0):
                assert c.returns[:, i].mean() > c.returns[:, nominal].mean()
                assert c.terminated[:, i].sum() < c.terminated[:, nominal].sum()
    td3_mass, sac_friction = sweep["td3"]["mass"], sweep["sac"]["friction"]
    assert np.all(td3_mass.returns[2, td3_mass.sizes > 0] < td3_mass.returns[2, td3_mass.sizes == 0])
    assert sac_friction.returns[2, -1] < sac_friction.returns[2, sac_friction.sizes == 0]
    assert sweep["td3"]["push"].actors[2].endswith("ch07_td3_ant/Ant-v5_seed2_actor.pt")
    assert all(np.all(np.abs(c.x_final[2]) < 2.5) for c in sweep["td3"].values())  # "within about 2 m"
    # deployment: the committed benchmark
    assert LATENCY.exists(), "the text cites benchmarks/latency.py's committed figures"
    figures = json.loads(LATENCY.read_text())["latency"]
    numpy_p50, act_p50, sb3_p50 = (figures[name]["p50_us"] for name in (
        "NumpyPolicy (deploy)", "SAC.act(deterministic=True)", "SB3 predict(deterministic=True)"))
    assert 1.3 < act_p50 / numpy_p50 < 2.0 and 12 < sb3_p50 / numpy_p50 < 25  # "about 1.6" and "about 18"
    assert max(f["p99_us"] for f in figures.values()) < HOPPER_DT * 1e6 / 4  # "well within" the period
    print("every sentence of the chapter's findings holds on the committed results"
          + ("" if not QUICK else " (the smoothness and HalfCheetah figures of full mode not checked: quick mode)")
          + ("; pending: " + ", ".join(sorted(PENDING)) if PENDING else "; no run of the chapter's own plan is pending"))
else:  # simulated results (the chapter's tests): the text describes the book's own, and is not checked here
    print("not the book's own results: the findings above are not checked")
