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
# # Chapter 10. Beyond SAC: CrossQ and the update-to-data axis
#
# SAC's successors learn the same robots several times faster per environment step, and two of their ideas are
# small enough to add to chapter 4's code. This chapter builds CrossQ, which normalises its critics over each batch
# and drops the target networks, and measures it against SAC at equal steps and at equal CPU time. Then it turns a
# second dial: more critic updates per environment step, with and without normalised critics.
#
# The chapter's CrossQ and sweep runs are planned but not yet committed. Until they land, Figures 10.1 and 10.3
# draw SAC alone, and Tables 10.2 and 10.3 say "pending" and "not run yet".
#
# ## How far the successors have come
#
# Table 10.1 sets one successor beside softac's SAC. MR.Q (Fujimoto et al., ICLR 2025) learns a model-based
# representation and then acts model-free. At 100k steps its means lie above our SAC's means on all four robots:
# 1.6 times on HalfCheetah, about three to five times on the others (the lines under the table).
#
# MR.Q's machinery is more than one chapter can build. CrossQ (Bhatt, Palenicek et al., ICLR 2024) is the smallest
# step that its authors report as a large gain. It makes three changes to SAC's critics: batch normalisation, no
# target networks, and wider layers. Its code also changes the optimiser's settings.

# %%
import copy
import json
import math
import time
from pathlib import Path

import matplotlib.pyplot as plt
import numpy as np
import torch
from IPython.display import display

import softac
from bookhelpers import ch10 as helpers
from softac import quick_mode
from softac.buffer import Batch
from softac.crossq import BatchRenorm, CrossQ, CrossQConfig, CrossQCritic, batch_renorm
from softac.lab.runs import load_plan
from softac.lab.show import source
from softac.lab.stats import markdown_table, read_hypothesis, seeds_cell, verdict_rows
from softac.sac import SAC, SACConfig
from softac.sac_layernorm import EnsembleLayerNorm, LayerNormCritic, SACLayerNorm, SACLayerNormConfig

QUICK = quick_mode()
plan = load_plan()
# the book's own committed results, not a test's made-up ones: the sentences below are checked only on these
OWN_RESULTS = plan.results_root.resolve() == Path(softac.__file__).resolve().parents[1] / "book" / "results"

published, sac_mean = helpers.published_table(plan)
display(published)
for env_id, mean in sac_mean.items():
    mrq = helpers.MRQ[helpers.short(env_id)][0]
    if mean is not None:
        print(f"{helpers.short(env_id)}: MR.Q's mean at 100k is {mrq / mean:.1f}x softac SAC's mean")
        if OWN_RESULTS:  # "1.6 times on HalfCheetah, about three to five times on the others" (Hopper 2.7 at 20 seeds)
            assert 1.55 < mrq / mean < 1.65 if env_id == "HalfCheetah-v5" else 2.5 < mrq / mean < 5.5

# %% [markdown]
# **Table 10.1.** MR.Q beside softac's SAC. The MR.Q columns: the mean of its ten seeds at 100k, 300k and 1M steps
# on Gym's v4 robots (its repository's `results/gym_results.txt`). Then the mean of our SAC's runs at 100k on the v5
# robots. Last, how many runs, and chapter 5's summary of them: below eight the mean (worst to best), from eight the
# IQM [95% interval], which is not the mean beside it. The conditions differ: robot versions, evaluation episodes,
# and MR.Q's own hyperparameters. The table shows the size of the gap, not a controlled comparison.
#
# ## What target networks are for
#
# SAC regresses each critic onto the target of eq. (soft-q-target), which reads *target* critics $\bar\theta$. These
# follow the online critics slowly, by chapter 4's eq. (polyak) with $\tau = 0.005$. Without them the target would
# move with every gradient step: each step would chase its own prediction. With bootstrapping, function
# approximation and off-policy data together, such a feedback loop can make values grow without bound (Sutton and
# Barto call the three together the deadly triad). A slow copy holds the target nearly still.
#
# The price is delay. After $k$ updates the target has moved a fraction $1 - (1 - \tau)^k$ of the way, so a change
# in the online critic has reached the target most of the way ($1 - e^{-1} \approx 63\%$) only after about
# $1/\tau = 200$ updates. Each step of value propagation waits that long. CrossQ removes the delay. The next section
# shows what holds the loop still instead.
#
# ## What batch statistics do to a critic
#
# Batch normalisation (Ioffe and Szegedy 2015) rescales each feature of a layer's input by the mean and variance over
# the batch. It speeds up the training of deep networks, but in deep RL critics it had rarely worked. The CrossQ
# paper traces why to what a SAC update feeds its critics. A minibatch holds $B = 256$ transitions. The pair
# $(s, a)$ comes from the replay buffer: states the robot visited, actions that older policies took. The pair
# $(s', a')$ for the target draws $a'$ from the *current* policy. These are two different distributions. Statistics
# computed on one misplace the other: a normalised $a'$ need not have mean 0 or variance 1.
#
# CrossQ's remedy is one forward pass over both halves at once, $[(s, a); (s', a')]$, a batch of $2B$ rows. Every
# layer normalises with the statistics of the mixture, so $Q(s, a)$ and $Q(s', a')$ are computed the same way. A
# target network would need a forward of its own. CrossQ drops it instead: the target uses the online critics' own
# $Q(s', a')$, held constant ($\operatorname{sg}$, stop gradient):
#
# $$ \begin{aligned} y &= r + \gamma (1 - d) \Big( \min_{j=1,2} \operatorname{sg}\big[Q_{\theta_j}(s', a')\big] \\
# &\qquad {}- \alpha \log \pi_\phi(\tilde a' \mid s') \Big), \\
# \tilde a' &\sim \pi_\phi(\cdot \mid s'),\quad a' = c + h \odot \tilde a'. \end{aligned} \tag{crossq-target} $$
#
# It is eq. (soft-q-target), in chapter 4's units, with $\theta$ in place of $\bar\theta$. The loss is still
# eq. (soft-q-loss). The stop-gradient holds the values constant, not the statistics. The $(s', a')$ rows still help
# set each layer's batch mean and variance, so the loss's gradient still reaches those rows, through the statistics.
#
# The paper's story, then, has three steps. Batch normalisation failed in critics because the two halves were
# normalised differently. The joint forward normalises them together. Dropping the target network is a separate
# choice, and the paper backs it by experiment, not by proof: critics trained this way do not diverge without the
# slow copy, and they learn faster without its delay. That is the claim this chapter tests on our robots.
#
# ## Batch renormalisation
#
# Batch normalisation makes a critic two functions. In training mode a value depends on the other rows of its batch;
# in evaluation mode, which uses running averages, on its row alone. Outside the critic step CrossQ's code reads the
# critics in evaluation mode, even in the actor's loss, which has a batch of 256 states. We copy that choice: it
# keeps the actor's loss from moving the statistics. Its price is that the actor climbs one function while the
# critic step trains the other. Batch renormalisation (Ioffe 2017) narrows that gap.
#
# We name its symbols once, apart from the target's $r$, $d$, $\gamma$ and $y$. For one feature $x$: the batch mean
# $\mu_B$ and variance $\operatorname{var}_B$ (the biased one, dividing by the number of rows); the running mean $\mu$
# and variance $\operatorname{var}$; a small $\epsilon$; a learned scale $g$ and shift $b$; and the layer's output
# $z$. In training, a correction of scale $\rho$ and shift $\delta$ moves the batch's normalisation toward the
# running statistics:
#
# $$ \begin{aligned} \hat x &= \frac{x - \mu_B}{\sigma_B}\, \rho + \delta, \\
# \rho &= \operatorname{clip}\Big(\frac{\sigma_B}{\sigma}, \frac{1}{\rho_{\max}}, \rho_{\max}\Big), \\
# \delta &= \operatorname{clip}\Big(\frac{\mu_B - \mu}{\sigma}, -\delta_{\max}, \delta_{\max}\Big), \\
# z &= g \hat x + b, \end{aligned} \tag{brn-train} $$
#
# with $\sigma_B = \sqrt{\operatorname{var}_B + \epsilon}$ and $\sigma = \sqrt{\operatorname{var} + \epsilon}$. The code
# calls $\rho$ and $\delta$ `r` and `d`, $g$ and $b$ `weight` and `bias`, and $z$ `y`. Unclipped, $\hat x$ would be
# exactly $(x - \mu)/\sigma$, the running statistics' answer. Why not write that, then? Because $\rho$ and $\delta$
# carry no gradient: the *value* is the running answer, but the *gradient* is batch normalisation's, through $\mu_B$ and
# $\sigma_B$, times $\rho$. The clips keep the correction small while the running statistics are still poor. In
# evaluation mode the layer uses the running statistics alone:
#
# $$ z = g\, \frac{x - \mu}{\sigma} + b. \tag{brn-eval} $$
#
# After each training forward the running statistics move toward the batch's, with momentum $m$:
#
# $$ \begin{aligned} \mu &\leftarrow \mu + m\,(\mu_B - \mu), \\
# \operatorname{var} &\leftarrow {\operatorname{var}} + m\,(\operatorname{var}_B - \operatorname{var}). \end{aligned} \tag{brn-running} $$
#
# CrossQ's code uses $m = 0.01$, $\rho_{\max} = 3$, $\delta_{\max} = 5$ and $\epsilon = 10^{-3}$. It also warms up:
# for the first 100,000 training forwards of each layer it sets $\rho = 1$ and $\delta = 0$, which is plain batch
# normalisation, while the running statistics settle. Our runs of 100k environment steps take 95,000 critic steps, so
# they never leave that warm-up. In our runs, then, batch renormalisation is plain batch normalisation: the gap
# between the function the critic step trains and the one the actor reads is never narrowed. The correction is
# written out and tested here; only a longer run would use it.
#
# ## The algorithm
#
# | **Algorithm 10.1.** CrossQ (the settings are `CrossQConfig()`'s) |
# |:---|
# | Initialise the actor $\phi$ and the critics $\theta_1, \theta_2$ (no targets); $\log\alpha = 0$. Empty the replay buffer $\mathcal D$. |
# | **for** each environment step $t = 1, 2, \ldots$ **do** |
# | &emsp; **act:** $a$ uniform over the box while $t \le 5000$, else $a \sim \pi_\phi(\cdot \mid s)$; step, store, reset as in Algorithm 4.1 |
# | &emsp; **if** $t > 5000$, **learn** on a minibatch of 256 transitions from $\mathcal D$: |
# | &emsp;&emsp; 1. draw $\tilde a' \sim \pi_\phi(\cdot \mid s')$, $a' = c + h \odot \tilde a'$; run both critics in training mode on $[(s, a); (s', a')]$: eq. (brn-train), then eq. (brn-running) |
# | &emsp;&emsp; 2. compute $y$ from that forward's $Q(s', a')$, held constant: eq. (crossq-target) |
# | &emsp;&emsp; 3. take an Adam step ($\beta_1 = 0.5$) on $J_Q(\theta_j)$ for $j = 1, 2$: eq. (soft-q-loss) |
# | &emsp;&emsp; **on every 3rd update:** |
# | &emsp;&emsp; 4. take an Adam step ($\beta_1 = 0.5$) on $J_\pi(\phi)$, the critics in evaluation mode: eq. (policy-loss), eq. (brn-eval) |
# | &emsp;&emsp; 5. take an Adam step on $J(\log\alpha)$ with step 4's $\log\pi$: eq. (log-temperature-loss) |
# | **end for** |
#
# There is no Polyak step: nothing to average. The actor, its loss and the temperature are chapter 4's. Three
# settings come from the CrossQ code: Adam's $\beta_1 = 0.5$ for actor and critics (SAC's is 0.9), the actor's delay
# of 3 (SAC's is 1), and a learning rate of $10^{-3}$ (SAC's is $3 \times 10^{-4}$). We copy them as settings: the
# chapter tests none of them alone, and its comparison is of the whole package.
#
# ## The code
#
# `CrossQ.update` in `softac.crossq` is the learning step of Algorithm 10.1. Its comments 1 to 5 are the box's steps
# 1 to 5.

# %%
source(CrossQ.update)

# %% [markdown]
# The joint forward and the target. `joint_q` switches the critics to training mode for one forward, then back, so
# that every other reader of the critics sees the running statistics:

# %%
for piece in [CrossQ.joint_q, CrossQ.crossq_target, CrossQ.policy_loss]:
    display(source(piece))

# %% [markdown]
# Batch renormalisation, as a function and as the layer that keeps its statistics. The function folds
# eq. (brn-train) into one scale and one shift per feature, so that it passes over the batch once. The layer applies
# eq. (brn-running) after each training forward and counts those forwards for the warm-up:

# %%
for piece in [batch_renorm, BatchRenorm.forward, CrossQCritic]:
    display(source(piece))

# %% [markdown]
# The settings, each with its source in `softac/crossq.py`. We depart from the CrossQ code twice. The critics are
# 256 wide, not 2048 ("What it costs on a CPU", below), though width matters (the appendix quotes
# Stable-Baselines3-contrib on it). And the actor is chapter 4's, where the CrossQ code puts batch renormalisation in
# the actor too.

# %%
CrossQConfig()

# %% [markdown]
# ## A hand check: four rows through batch renormalisation
#
# Four rows of two features are small enough to normalise by hand. The cell computes eqs. (brn-train) and
# (brn-eval) in float64 from their definitions, with numpy, and compares with `batch_renorm`. The second feature's
# batch is 14 times wider than its running statistics, so its $\rho$ must clip at $\rho_{\max} = 3$. Its mean lies
# 10 running deviations away, so its $\delta$ must clip at $\delta_{\max} = 5$.

# %%
x = np.array([[1.0, 10.0], [2.0, -10.0], [3.0, 30.0], [6.0, 10.0]])
mu, var = np.array([2.0, 0.0]), np.array([4.0, 1.0])
g, b, eps = np.array([1.5, 0.5]), np.array([0.1, -0.2]), 1e-3  # the learned scale and shift
mu_b, var_b = x.mean(axis=0), x.var(axis=0)  # numpy's var divides by B: the biased variance
sigma_b, sigma = np.sqrt(var_b + eps), np.sqrt(var + eps)
rho = np.clip(sigma_b / sigma, 1 / 3, 3)
delta = np.clip((mu_b - mu) / sigma, -5, 5)
by_hand = {"warm-up (rho = 1, delta = 0)": g * (x - mu_b) / sigma_b + b,
           "after the warm-up": g * ((x - mu_b) / sigma_b * rho + delta) + b,
           "evaluation": g * (x - mu) / sigma + b}
t = {name: torch.tensor(v) for name, v in dict(x=x, mu=mu, var=var, g=g, b=b).items()}
code = {name: batch_renorm(t["x"], t["mu"], t["var"], t["g"], t["b"], training=mode != "evaluation",
                           warmed_up=mode == "after the warm-up", r_max=3.0, d_max=5.0, eps=eps)[0].numpy()
        for mode in by_hand for name in [mode]}
print(f"batch mean {mu_b}, batch std {np.round(sigma_b, 4)}; rho = {np.round(sigma_b / sigma, 3)} clipped to "
      f"{np.round(rho, 3)}, delta = {np.round((mu_b - mu) / sigma, 3)} clipped to {np.round(delta, 3)}")
for mode in by_hand:
    print(f"{mode:>28}: by hand {np.round(by_hand[mode][:, 1], 4)} (feature 2), batch_renorm "
          f"{np.round(code[mode][:, 1], 4)}")
    # float64, a handful of roundings of numbers below 100: 1e-12 is thousands of units in the last place
    assert np.allclose(by_hand[mode], code[mode], rtol=0, atol=1e-12)
assert rho[1] == 3 and delta[1] == 5 and 1 / 3 < rho[0] < 3 and abs(delta[0]) < 5  # feature 2 clips both, 1 neither
assert round(sigma_b[1] / sigma[1]) == 14 and round((mu_b[1] - mu[1]) / sigma[1]) == 10  # "14 times", "10 deviations"

# %% [markdown]
# `tests/test_crossq.py` pins the code's other contracts, listed in the appendix.
#
# ## Experiment 10.1: in training mode a Q-value depends on its batch
#
# **Claim:** in training mode a critic with batch statistics gives the same $(s, a)$ different values in different
# batches; in evaluation mode it gives the same value. And the joint forward's $Q(s', a')$ differs both from a
# training-mode forward over $(s', a')$ alone and from evaluation mode. Last, the loss's gradient reaches the $s'$
# rows through the shared statistics, though the target is held constant.
#
# Why not read the target in evaluation mode, then? The critic step runs $Q(s, a)$ in training mode, so the two
# halves would again be computed by different functions. And the running statistics trail the batch's by about
# $1/m = 100$ critic steps: a delay like a target network's, back in another form. The experiment shows that a value
# depends on its batch; it does not show that the joint forward is needed. That would take an ablation with separate
# forwards, which we have not run.

# %%
torch.manual_seed(0)
critic = CrossQCritic(11, 3, (64, 64), 2, CrossQConfig())  # Hopper's sizes, a small critic
one_row = (torch.randn(1, 11), torch.rand(1, 3) * 2 - 1)
batches = [(torch.randn(63, 11) * scale, torch.rand(63, 3) * 2 - 1) for scale in (1.0, 3.0)]


def q_of_first_row(others, training: bool) -> torch.Tensor:
    """Q of ``one_row`` inside a batch with ``others`` (a copy of the critic, so its statistics stay as they are)."""
    net = copy.deepcopy(critic).train(training)
    with torch.no_grad():
        return net(torch.cat([one_row[0], others[0]]), torch.cat([one_row[1], others[1]]))[:, 0]


train_values = [q_of_first_row(b, training=True) for b in batches]
eval_values = [q_of_first_row(b, training=False) for b in batches]
print(f"training mode:   Q(s, a) = {train_values[0].numpy().round(4)} in batch A, {train_values[1].numpy().round(4)} "
      f"in batch B (the critics' two values)")
print(f"evaluation mode: Q(s, a) = {eval_values[0].numpy().round(4)} in batch A, {eval_values[1].numpy().round(4)} in B")
assert not torch.allclose(train_values[0], train_values[1], atol=1e-3)
assert torch.equal(eval_values[0], eval_values[1])  # the running statistics: the row alone decides

# the joint forward against a forward over (s', a') alone, and against evaluation mode
agent = CrossQ(11, -np.ones(3), np.ones(3), CrossQConfig(hidden=(64, 64), critic_hidden=(64, 64)), seed=0)
g = torch.Generator().manual_seed(1)
batch = Batch(torch.randn(128, 11, generator=g), torch.rand(128, 3, generator=g) * 2 - 1, torch.randn(128, generator=g),
              torch.randn(128, 11, generator=g) * 2 + 1, torch.zeros(128), torch.zeros(128))
before = copy.deepcopy(agent.critic)
torch.manual_seed(2)
_, next_q_joint, _ = agent.joint_q(batch)
torch.manual_seed(2)
next_action, _ = agent.policy(batch.next_obs)  # the same a'
with torch.no_grad():
    next_q_alone = copy.deepcopy(before).train()(batch.next_obs, next_action)
    next_q_eval = copy.deepcopy(before).eval()(batch.next_obs, next_action)
gap_alone = (next_q_joint - next_q_alone).abs().mean().item()
gap_eval = (next_q_joint - next_q_eval).abs().mean().item()
print(f"Q(s', a'): the joint forward differs from (s', a') alone by {gap_alone:.4f} and from evaluation mode by "
      f"{gap_eval:.4f} on average (|Q| ~ {next_q_joint.abs().mean().item():.3f})")
assert gap_alone > 1e-3 and gap_eval > 1e-3

# the loss's gradient reaches s' through the batch statistics alone: a' is drawn without gradient, y held constant
batch = batch._replace(next_obs=batch.next_obs.clone().requires_grad_())
q, next_q, next_log_pi = agent.joint_q(batch)
agent.critic_loss(q, agent.crossq_target(batch, next_q, next_log_pi, agent.log_alpha.exp().detach())).backward()
grad_next = batch.next_obs.grad.abs().mean().item()
print(f"mean |d J_Q / d s'| = {grad_next:.3g}: the (s', a') rows receive gradient through the statistics")
assert grad_next > 1e-6

# %% [markdown]
# ## Experiment 10.2: CrossQ against SAC on Hopper and Walker2d
#
# **The claim, declared before CrossQ's runs.** The run plan declares two comparisons, ten seeds a side, each read
# alone by chapter 5's one-sided test at 5% across both robots:
#
# * `crossq-above-sac-steps`: CrossQ ends above SAC at 100k environment steps;
# * `crossq-above-sac-compute`: CrossQ at 65k steps ends above SAC at 100k.
#
# SAC's default update is the *fused update*: chapter 4's `softac.fused.FusedUpdate`, the same step as
# `SAC.update` with its gradients written out by hand. CrossQ has no such path; it runs on autograd. Measured before
# the runs, a CrossQ learning step cost 1.54 times a fused SAC step at one thread. Both arms' first 5,000 steps are
# random and take no learning step. So CrossQ's first 61,700 learning steps cost what SAC's 95,000 do, and CrossQ is
# read at its last evaluation before that point, 65k.
#
# The first direction is the CrossQ paper's: CrossQ ahead of SAC per environment step on these robots, in its
# learning curves, with 2048-wide critics. The second question is our own: does the cost per step eat the gain?
#
# The arms differ in more than the critics: CrossQ also brings the three settings under Algorithm 10.1. Both arms'
# critics are 256 wide. A verdict is about this whole package, not any one part of it. The SAC arm is `SACConfig()`,
# its runs gathered from earlier chapters and this one. The appendix lists them, and says when each comparison was
# declared.
#
# Figure 10.1 draws the runs against environment steps and against CPU hours at the benchmark's cost per step
# (Table 10.4, in "What it costs on a CPU" below).

# %%
STATED = {"crossq-above-sac-steps": "pending", "crossq-above-sac-compute": "pending"}
assert {name for name, h in plan.hypotheses.items() if h.chapter == 10} == set(STATED)
readings = {name: read_hypothesis(plan, name) for name in STATED}
ROBOTS = plan.hypotheses["crossq-above-sac-steps"].envs
steps_h = plan.hypotheses["crossq-above-sac-steps"]
curves = {env_id: {"CrossQ": helpers.arm_runs(plan, steps_h.a, env_id, 100_000),
                   "SAC": helpers.arm_runs(plan, steps_h.b, env_id, 100_000)} for env_id in ROBOTS}
SPEED = helpers.speed_figures(plan.results_root / "ch10_speed.json")
ARM_COST = {"CrossQ": "crossq 256", "SAC": "sac (fused)"}  # the benchmark's learners, as the equal-compute step
fig, axes = plt.subplots(2, len(ROBOTS), figsize=(11, 6.4), squeeze=False)
for col, env_id in enumerate(ROBOTS):
    for label, color in (("CrossQ", "C3"), ("SAC", "C0")):
        ms = SPEED["figures"][env_id][ARM_COST[label]]["ms_per_step"]
        for row, cost in enumerate((None, ms)):
            drawn = helpers.band(curves[env_id][label], cost)
            if drawn is None:
                continue
            axes[row, col].plot(drawn[0], drawn[1], color=color, label=helpers.legend(label, drawn))
            axes[row, col].fill_between(drawn[0], drawn[2], drawn[3], color=color, alpha=0.15)
    axes[0, col].axvline(65_000, color="C3", lw=0.8, ls=":")
    axes[0, col].set(title=env_id, xlabel="environment steps", ylabel="return (deterministic)")
    axes[1, col].set(xlabel="CPU hours of learning steps (Table 10.4's cost per step)",
                     ylabel="return (deterministic)")
    for row in range(2):
        if axes[row, col].get_legend_handles_labels()[0]:
            axes[row, col].legend(fontsize=8)
        else:
            axes[row, col].text(0.5, 0.5, "no runs committed yet", ha="center", transform=axes[row, col].transAxes)
plt.tight_layout()
plt.show()
for env_id in ROBOTS:
    n_crossq, n_sac = len(curves[env_id]["CrossQ"]), len(curves[env_id]["SAC"])
    print(f"{env_id}: {n_crossq} CrossQ and {n_sac} SAC runs with rows committed, of 10 each")
    if OWN_RESULTS:  # the introduction's "planned but not yet committed": Figure 10.1 draws SAC alone
        assert n_crossq == 0, "CrossQ's runs have landed: the introduction's status sentence is out of date"

# %% [markdown]
# **Figure 10.1.** CrossQ (red) and SAC (blue) on Hopper-v5 and Walker2d-v5: at each step, the median and range
# over the runs that have reached it (the legend gives how many reach the end). Top: against environment steps; the
# dotted line is 65k, CrossQ's step at SAC's CPU time for 100k. Bottom: against CPU hours, the steps past the
# random phase times Table 10.4's cost per learning step (SAC's fused update for the whole SAC arm), as the
# equal-compute step counts them.
#
# Table 10.2 reads the declared comparisons. A row says "pending", with the runs in so far, until all ten seeds of
# both arms are in.

# %%
for name, reading in readings.items():
    outcome = ("decided" if reading.decided else "not decided") if reading.complete else "pending"
    if STATED[name] != outcome:  # the text says what the test says: pending, decided or not decided
        assert not OWN_RESULTS, f"{name} is {outcome}, but the chapter's text says {STATED[name]}"
        print(f"NOTE (made-up results, the text not checked): {name} is {outcome}"
              + (f", p = {reading.comparison.p:.3g}" if reading.complete else "")
              + f"; the chapter's text says {STATED[name]}")
helpers.Table(markdown_table(verdict_rows(readings.values())))

# %% [markdown]
# **Table 10.2.** The chapter's declared comparisons: the runs in so far of ten a side, each arm's median and, once
# complete, the difference of interquartile means with its 95% interval and the one-sided p. "Decided" means that
# the test rejects "no difference" at 5% in the declared direction (chapter 5's box).
#
# "Not decided" would mean that ten seeds a side did not separate the arms, not that CrossQ is no better. Nor could
# it name a cause: this CrossQ differs from the paper's in width, actor and robot version.
#
# The cell below prints the plan's three Hopper runs with 512-wide critics as they land: a description, not a test.

# %%
wide = helpers.experiment_runs(plan, ["ch10-crossq-512-hopper"], "Hopper-v5", 100_000)
for label, runs_of_arm in (("256-wide critics", curves["Hopper-v5"]["CrossQ"]), ("512-wide critics", wide)):
    values = helpers.at(runs_of_arm, 100_000)
    print(f"CrossQ with {label} on Hopper-v5 at 100k: " + (f"{seeds_cell(values)} over {len(values)} runs"
                                                           if values else "no run has reached 100k yet"))

# %% [markdown]
# ## The update-to-data axis
#
# CrossQ keeps one critic update per environment step. The other road to sample efficiency is more updates per step:
# a higher *update-to-data ratio* $G$, critic steps per environment step. $G$ plays the part of chapter 7's
# $\kappa$ (eq. (update-to-data)) for the critics; the actor still steps once per environment step. Each transition is
# then used $G$ times as often. REDQ (Chen et al., ICLR 2021) and DroQ (Hiraoka et al., ICLR 2022) run $G = 20$. Their
# critics overfit the early data unless something holds them back. An overfit critic assigns confident values to
# actions it has never seen, and the actor climbs toward them. REDQ holds them back with an ensemble of ten critics;
# DroQ with dropout and layer normalisation in two.
#
# This sweep therefore uses SAC with LayerNorm critics, DroQ's normaliser, and not CrossQ at $G > 1$. LayerNorm has
# no batch statistics, so training and evaluation compute the same function, and SAC's target networks work as
# before. The sweep varies $G$ with LayerNorm critics, and removes LayerNorm at $G = 4$.
#
# Layer normalisation (Ba et al. 2016) normalises each row over its own $n$ features, with a learned scale $g$ and
# shift $b$ per feature:
#
# $$ \begin{aligned} \operatorname{LN}(h) &= g \odot \frac{h - \bar h}{\sqrt{s^2 + \epsilon}} + b, \\
# \bar h &= \frac{1}{n}\sum_{i=1}^n h_i, \\
# s^2 &= \frac{1}{n}\sum_{i=1}^n (h_i - \bar h)^2. \end{aligned} \tag{layer-norm} $$
#
# It also bounds what a critic can say. The normalised entries have mean 0 and mean square
# $s^2/(s^2 + \epsilon) \le 1$, so the normalised vector has length at most $\sqrt n$. A ReLU does not lengthen a
# vector. So the last hidden layer's output $z = \operatorname{LN}(h)$ satisfies
# $\lVert \operatorname{relu}(z) \rVert \le \lVert g \rVert_\infty \sqrt n + \lVert b \rVert$, whatever the input.
# The critic's output $w^\top \operatorname{relu}(z) + w_0$ is then bounded too:
#
# $$ \begin{aligned} |Q(s, a)| &\le \lVert w \rVert \big( \lVert g \rVert_\infty \sqrt n + \lVert b \rVert \big) \\
# &\quad {}+ |w_0|. \end{aligned} \tag{layer-norm-bound} $$
#
# A plain critic has no such bound: far from its data a ReLU network grows linearly with its input. What the bound
# does at $G = 4$: however an overfit critic bends, its values stay under a ceiling set by its last layer. What it
# does not do: Experiment 10.3 tests it on inputs up to $10^4$ times their size, but our actions lie in $[-1, 1]$,
# so an unseen action is never that far from the data. And the ceiling rises with $\lVert w \rVert$, which
# training changes. The bound limits how far a value can run off, not whether the critic overfits.
#
# | **Algorithm 10.2.** SAC with LayerNorm critics at $G$ critic steps per environment step (`SACLayerNormConfig(updates_per_step=G)`) |
# |:---|
# | As Algorithm 4.1, with each critic Linear, LayerNorm, ReLU per hidden layer: eq. (layer-norm). After each environment step (past the random phase): |
# | &emsp; **repeat** $G$ times, each on a fresh minibatch: |
# | &emsp;&emsp; 1. compute the targets $y$ with the target critics: eq. (soft-q-target) |
# | &emsp;&emsp; 2. take an Adam step on $J_Q(\theta_j)$ for $j = 1, 2$: eq. (soft-q-loss) |
# | &emsp;&emsp; 3. move the targets: eq. (polyak) |
# | &emsp; **then once,** on the last of those minibatches: |
# | &emsp;&emsp; 4. take an Adam step on $J_\pi(\phi)$: eq. (policy-loss) |
# | &emsp;&emsp; 5. take an Adam step on $J(\log\alpha)$ with step 4's $\log\pi$: eq. (log-temperature-loss) |
#
# This is DroQ's and REDQ's schedule (one actor step per environment step), without DroQ's dropout, so that the one
# change measured is the normalisation. At $G = 1$ it is SAC with normalised critics. `layer_norm=False` gives the same
# step with chapter 4's critics: the control. The Trainer calls `SACLayerNorm.update` $G$ times per environment step.
# Its comments 1 to 5 are the box's steps, 4 and 5 on every $G$-th call.

# %%
for piece in [SACLayerNorm.update, EnsembleLayerNorm, LayerNormCritic.forward]:
    display(source(piece))

# %% [markdown]
# ### Experiment 10.3: LayerNorm bounds a critic far from its data
#
# **Claim:** a LayerNorm critic's output stays within eq. (layer-norm-bound) for inputs of any size, while the same
# critic without LayerNorm grows in proportion to its input. The cell feeds both critics one random direction, scaled
# by 1 to $10^4$.

# %%
torch.manual_seed(3)
normed = LayerNormCritic(11, 3, (256, 256), 2, layer_norm=True, eps=1e-5)
plain = LayerNormCritic(11, 3, (256, 256), 2, layer_norm=False, eps=1e-5)
with torch.no_grad():  # a learned scale and shift away from their start, so the bound has work to do
    for norm in normed.norms:
        norm.weight.uniform_(0.5, 2.0), norm.bias.uniform_(-0.5, 0.5)
direction = torch.randn(1, 14)
scales = torch.logspace(0, 4, 9)
with torch.no_grad():
    q_normed = torch.stack([normed(direction[:, :11] * s, direction[:, 11:] * s)[:, 0] for s in scales])
    q_plain = torch.stack([plain(direction[:, :11] * s, direction[:, 11:] * s)[:, 0] for s in scales])
last, norm = normed.layers[-1], normed.norms[-1]
bound = (last.weight[:, :, 0].norm(dim=1) * (norm.weight.abs().amax(dim=(1, 2)) * math.sqrt(256)
                                             + norm.bias[:, 0].norm(dim=1)) + last.bias[:, 0, 0].abs()).detach()
fig, ax = plt.subplots(figsize=(6.5, 3.2))
ax.loglog(scales, q_plain.abs()[:, 0], "o-", color="C7", label="no LayerNorm: |Q|")
ax.loglog(scales, q_normed.abs()[:, 0], "o-", color="C2", label="LayerNorm: |Q|")
ax.axhline(float(bound[0]), color="C2", ls="--", lw=1, label="eq. (layer-norm-bound)")
ax.set(xlabel="size of the input (a multiple of one random direction)", ylabel="|Q| of the first critic")
ax.legend(fontsize=8)
plt.tight_layout()
plt.show()
for s, qn, qp in zip(scales[::4], q_normed[::4], q_plain[::4]):
    print(f"input x {s:>8,.0f}: LayerNorm critic {qn.numpy().round(3)}, plain critic {qp.numpy().round(1)}")
share = q_normed.abs().amax(dim=0) / bound
print(f"eq. (layer-norm-bound) for the two LayerNorm critics: {bound.numpy().round(3)}; the largest |Q| is "
      f"{share.numpy().round(3)} of it")
assert torch.all(q_normed.abs() <= bound * (1 + 1e-5))  # float32 rounding of the bound's sums
assert torch.all(share < 0.1)  # "at most a few percent of it"
growth = (q_plain[-1] - q_plain[-2]).abs() / (q_plain[-2] - q_plain[-3]).abs()
assert torch.all((growth - 10 ** 0.5).abs() < 0.1 * 10 ** 0.5)  # linear: each step of 10^0.5 in size, 10^0.5 in Q

# %% [markdown]
# **Figure 10.2.** One critic of each kind, untrained, fed a random input direction scaled from 1 to $10^4$. Without
# LayerNorm, $|Q|$ grows in proportion to the input; with it, $|Q|$ stays below eq. (layer-norm-bound) (dashed).
# The bound is loose here: the largest $|Q|$ is at most a few percent of it.
#
# ### Experiment 10.4: what more updates buy per step, and what they cost
#
# The run plan's sweep trains SAC with LayerNorm critics at $G = 1$, 2 and 4 on Hopper-v5, and at $G = 4$ without
# LayerNorm, three runs each, for 50k steps (half the comparison's length, to fit the book's budget). SAC's own
# first three Hopper runs, chapter 6's, stand beside them at $G = 1$ without LayerNorm. Three runs a side make a
# description, not a test (chapter 5's box): the figure and the table show each arm's runs, and draw no verdict.

# %%
SWEEP = {"LayerNorm, G = 1": "ch10-utd-ln-g1", "LayerNorm, G = 2": "ch10-utd-ln-g2",
         "LayerNorm, G = 4": "ch10-utd-ln-g4", "no LayerNorm, G = 4": "ch10-utd-plain-g4",
         "SAC (chapter 6), G = 1": "ch06-twin-q"}
speed_hopper = SPEED["figures"]["Hopper-v5"]
SWEEP_COST = {"LayerNorm, G = 1": "sac-ln G=1", "LayerNorm, G = 2": "sac-ln G=2", "LayerNorm, G = 4": "sac-ln G=4",
              "no LayerNorm, G = 4": "sac-ln G=4, no LayerNorm", "SAC (chapter 6), G = 1": "sac (fused)"}
costs = {label: speed_hopper.get(key, {}).get("ms_per_step") for label, key in SWEEP_COST.items()}
sweep = {label: helpers.experiment_runs(plan, [name], "Hopper-v5", 50_000) for label, name in SWEEP.items()}
fig, axes = plt.subplots(1, 2, figsize=(11, 3.4))
for (label, runs_of_arm), color in zip(sweep.items(), ("C2", "C1", "C3", "C7", "C0")):
    for ax, cost in zip(axes, (None, costs[label])):
        drawn = helpers.band(runs_of_arm, cost)
        if drawn is not None and (ax is axes[0] or cost is not None):  # an arm with no measured cost: left only
            ax.plot(drawn[0], drawn[1], color=color, label=helpers.legend(label, drawn))
            ax.fill_between(drawn[0], drawn[2], drawn[3], color=color, alpha=0.12)
axes[0].set(xlabel="environment steps", ylabel="return (deterministic)", title="Hopper-v5: per step")
axes[1].set(xlabel="CPU hours of learning steps (Table 10.4's cost per step)", title="per CPU hour")
for ax in axes:
    if ax.get_legend_handles_labels()[0]:
        ax.legend(fontsize=7)
    else:
        ax.text(0.5, 0.5, "no runs committed yet", ha="center", transform=ax.transAxes)
plt.tight_layout()
plt.show()
if OWN_RESULTS:  # the introduction's "planned but not yet committed": the sweep's own arms have no runs yet
    assert not any(sweep[label] for label in SWEEP if "LayerNorm" in label), "update the introduction's status"
helpers.sweep_table(sweep, costs, 50_000)

# %% [markdown]
# **Figure 10.3.** The update-to-data sweep on Hopper-v5: the median and range over each arm's runs, against
# environment steps (left) and against CPU hours at Table 10.4's cost per learning step (right). The arm without
# LayerNorm is on the left only: the committed benchmark did not measure it, and the plan's ~1.1 core-hours for it
# is an estimate. **Table 10.3** (below the figure): each arm at 50k steps, mean (worst to best), and its cost per
# learning step from Table 10.4.
#
# ## What it costs on a CPU
#
# Table 10.4 gives each learner's CPU time per learning-phase step (act, environment step, store, updates) at one
# thread, the learners interleaved in one process. On Hopper a CrossQ step costs 1.54 times SAC's fused update and
# 1.19 times `SAC.update` (1.16 on Walker2d). The fused update has hand-written gradients (chapter 4); CrossQ has
# none. So 1.19 is the like-for-like cost, and 1.54 the practical one. CrossQ runs its backward pass over $2B = 512$
# rows, and batch renormalisation adds passes over the batch. It saves the Polyak step and two of every three actor
# steps. More critic steps cost less than in proportion: $G = 2$ costs 1.54 times $G = 1$, and $G = 4$ 2.61 times,
# since acting, the environment step and the actor step come once per step.

# %%
rows = []
for env_id, figures in SPEED["figures"].items():
    for name, f in figures.items():
        rows.append({"robot": env_id, "learner": name, "CPU ms per step": f"{f['ms_per_step']:.1f}",
                     "worst to best chunk": f"{f['worst_chunk']:.1f} to {f['best_chunk']:.1f}",
                     "x SAC (fused)": f"{f['relative_to_sac_fused']:.2f}"})
print(f"measured {SPEED['started']} on {SPEED['cpu']}, load average {' '.join(SPEED['load_average_before'])} "
      f"before and {' '.join(SPEED['load_average_after'])} after")
hopper, walker = SPEED["figures"]["Hopper-v5"], SPEED["figures"]["Walker2d-v5"]


def times(figures, a, b):
    return round(figures[a]["ms_per_step"] / figures[b]["ms_per_step"], 2)


# the sentences above the table: 1.54, 1.19 (1.16 on Walker2d); G = 2 1.54 and G = 4 2.61 times G = 1
assert times(hopper, "crossq 256", "sac (fused)") == 1.54 and times(hopper, "crossq 256", "sac (SAC.update)") == 1.19
assert times(walker, "crossq 256", "sac (SAC.update)") == 1.16
assert times(hopper, "sac-ln G=2", "sac-ln G=1") == 1.54 and times(hopper, "sac-ln G=4", "sac-ln G=1") == 2.61
# Experiment 10.2: at 1.54, 61,700 CrossQ learning steps cost SAC's 95,000; with 5,000 random steps first, the last
# evaluation (every 5,000) before that is 65k
crossq_learning = round(95_000 / times(hopper, "crossq 256", "sac (fused)"), -2)
assert crossq_learning == 61_700 and (5_000 + crossq_learning) // 5_000 * 5_000 == 65_000
compute_h = plan.hypotheses["crossq-above-sac-compute"]  # the plan reads the arms at those steps, on that grid
assert (compute_h.a.step, compute_h.b.step) == (65_000, 100_000)
assert CrossQConfig().random_steps == SACConfig().random_steps == 5_000
assert {plan.experiments[e]["eval_every"] for e in compute_h.a.experiments + compute_h.b.experiments} == {5_000}
# the appendix: read at 65k, CrossQ's 60,000 learning steps against SAC's 95,000, in millions of CPU ms
assert [round(60_000 * f["crossq 256"]["ms_per_step"] / 1e6, 2) for f in (hopper, walker)] == [1.39, 1.34]
assert [round(95_000 * f["sac (fused)"]["ms_per_step"] / 1e6, 2) for f in (hopper, walker)] == [1.43, 1.47]
helpers.Table(markdown_table(rows))

# %% [markdown]
# **Table 10.4.** CPU milliseconds per learning-phase step at one thread (`benchmarks/crossq_speed.py`, committed in
# `book/results/ch10_speed.json`): the median over chunks of 100 steps, the worst and best chunk, and the ratio to
# SAC's fused update. Other jobs shared the computer, so the levels are high; the ratios come from interleaved
# chunks.
#
# Why not the paper's 2048-wide critics? Their hidden layer is a $2048 \times 2048$ product, 64 times a
# $256 \times 256$ one. The cell times one such product for CrossQ's $2B = 512$ rows here, and counts the
# products of one update: forward and backward through two critics for 512 rows, and the actor's pass every third
# update.

# %%
torch.set_num_threads(1)
width, rows_b = (512, 512) if QUICK else (2048, 512)
a_mat, b_mat = torch.randn(rows_b, width), torch.randn(width, width)
a_mat @ b_mat
start = time.process_time()
repeats = 3
for _ in range(repeats):
    a_mat @ b_mat
seconds = (time.process_time() - start) / repeats
flops_per_s = 2 * rows_b * width * width / seconds
print(f"one {rows_b} x {width} @ {width} x {width} product: {seconds * 1e3:.0f} ms of CPU, {flops_per_s / 1e9:.1f} "
      "GFLOP/s at one thread")
products = {}
for w in (256, 2048):
    per_row = 14 * w + w * w + w  # Hopper: (11 + 3) inputs, one hidden product, the output, per critic
    # the critic step: forward, then the backward's two products per layer, over 512 rows and two critics; the actor
    # every third update: forward and backward through both critics to the action, 256 rows
    flops = 2 * per_row * (3 * 2 * 512 + 2 * 2 * 256 / 3)
    hours, products[w] = 95_000 * flops / flops_per_s / 3600, flops
    print(f"CrossQ with {w}-wide critics: {flops / 1e9:.2f} GFLOP of critic products an update, at that rate "
          f"{hours:.1f} CPU hours for a 100k run's 95,000 updates")
assert 55 < products[2048] / products[256] < 65  # "about 60 times the products"

# %% [markdown]
# A 2048-wide critic does about 60 times the products of a 256-wide one, so a paper-sized CrossQ run of 100k steps
# would take many hours of one core, where this chapter's take well under one. On a GPU, where the paper ran, the
# same products take milliseconds.
#
# ## What we learned
#
# * **A target network trades delay for stability.** Polyak averaging holds the regression target nearly still, and
#   makes every change wait about $1/\tau = 200$ updates to reach it most of the way.
# * **Batch statistics make a critic two functions, and CrossQ's joint forward aligns the batch's two halves.** In
#   training mode a value depends on its batch (Experiment 10.1). CrossQ also drops the target network, by choice:
#   that the loop stays stable without it is the paper's finding, not a proof.
# * **Batch renormalisation corrects training toward the running statistics, within clips.** The hand check computes
#   $\rho$ and $\delta$ and their clips. In our runs of 100k steps the correction never starts: it is plain batch
#   normalisation.
# * **LayerNorm caps a critic's values, whatever its input.** Eq. (layer-norm-bound) held for inputs $10^4$ times
#   their size, where a plain critic grew linearly (Experiment 10.3). The cap rises with the last layer's weights, and
#   it does not stop a critic overfitting.
# * **On a CPU both roads cost.** A CrossQ step cost 1.54 times SAC's fused step here (1.19 times `SAC.update`), and
#   $G = 4$ critic updates cost 2.61 times one (Table 10.4).
#
# ## Exercises
#
# In `exercises/ch10_beyond_sac.py`, $\rho$ and $\delta$ are `r` and `d`, as in the code, and $g$, $b$ and $z$ are
# `scale`, `shift` and `y`. In `crossq_target`, `gamma` is the discount $\gamma$. The four exercises:
#
# 1. `batch_renorm_eval`: eq. (brn-eval), with the running statistics;
# 2. `batch_renorm_train`: eq. (brn-train), with the biased batch variance (dividing by $B$), graded on its value and
#    on its gradients ($\rho$ and $\delta$ carry none);
# 3. `running_statistics`: eq. (brn-running); return new tensors, and do not update the arguments in place;
# 4. `crossq_target`: eq. (crossq-target), held constant; $(1 - \text{terminated})$, not truncated, multiplies the
#    whole bootstrap term, the entropy term included.
#
# Grade them with `softac grade ch10` (untouched exercises show as *not attempted*). Beyond the graded four: train
# CrossQ with the target from a separate forward over $(s', a')$, and compare it with the joint forward.
#
# ## Reproducibility notes
#
# ### The runs and the declared comparisons
#
# The comparison's runs are the run plan's `ch10-crossq-100k` (CrossQ, `CrossQConfig()`, Hopper-v5 and Walker2d-v5,
# seeds 0-9, 100k steps) and, for SAC, the experiments its hypotheses name: on Hopper-v5 `ch06-twin-q` (seeds
# 0-2), `ch07-undelayed-fresh` (3-5) and `h-sac-hopper-more` (6-9); on Walker2d-v5 `ch10-sac-walker2d` (chapter 5's
# seeds 0-2, named again, the same runs) and `ch10-sac-walker2d-more` (3-9). The plan checks that each arm pools one
# learner. Chapter 5's Walker2d seeds were trained by older code with `SAC.update` (their metadata lacks
# `fused_update` and the newer fields), the others with the fused update: the same step up to float32 rounding.
# Chapter 4's undeclared test of the two updates on HalfCheetah (six seeds each) found their seeds interleaved
# (two-sided p = 0.82), which does not show that they are equal. The CrossQ paper reports learning curves, not a
# table, and we read no numbers off its figures: only MR.Q's stand beside ours (Table 10.1). Its compute claim (its
# abstract and Figure 1) is against REDQ and DroQ, counted in gradient steps. We count compute in CPU time, since on
# a shared computer the wall clock measures the load. Both hypotheses were committed before any of their
# new runs (`git log book/runs.toml`), after 9 of SAC's 20 values: Hopper seeds 0-5 and Walker2d seeds 0-2. Each is
# read alone at 5%, though they share their runs, with no correction for the two: Holm's correction would ask the
# smaller p to be at most 2.5%. Evaluation is the book's protocol: 10 deterministic episodes every 5,000 steps.
#
# The equal-compute step was fixed from one measurement, made before the runs: CrossQ 23.2 CPU ms per learning step
# against SAC's fused update 15.1 on Hopper-v5, a ratio of 1.54. Then CrossQ's 5,000 random steps and 61,700
# learning steps cost what SAC's 95,000 learning steps do. Its arm is read at 65,000, the evaluation at or before
# that point, so CrossQ never gets more CPU time than SAC. Read at 65k, CrossQ gets $60{,}000 \times 23.18$ ms =
# 1.39M ms against SAC's 1.43M on Hopper, and 1.34M against 1.47M on Walker2d. Evaluations are left out on both
# sides (the same protocol).
#
# The CPU axes of Figures 10.1 and 10.3 use the benchmark's cost per step, not each run's own CPU time. The runs'
# own times are not comparable. The SAC arm's committed costs per step run from 9.4 ms (`ch07-undelayed-fresh`, on
# an Intel Xeon) to 17.4 ms (`ch06-twin-q`, on the AMD EPYC, with its overestimation and stochastic-evaluation
# diagnostics on), a factor of 1.86. Seeds packed in one process report one shared total.
#
# The sweep's runs are `ch10-utd-ln-g1`, `-g2`, `-g4` and `ch10-utd-plain-g4` (three seeds, 50k), beside
# `ch06-twin-q`'s SAC seeds 0-2 read to 50k. `ch10-crossq-512-hopper` (CrossQ with 512-wide critics, three seeds)
# is in the plan last, beyond the chapter's budget of about 15 core-hours; the cell after Table 10.2 prints its runs
# as they land. The committed benchmark has no figure for `ch10-utd-plain-g4` (G = 4 without LayerNorm): the plan's
# ~1.1 core-hours for it is an estimate.
#
# ### What was checked in the implementation
#
# Before any run, `tests/test_crossq.py` checked: the batch renormalisation against torch's batch norm (warm-up and
# evaluation) and against the equations in float64 (after the warm-up), its gradients (the input's is batch
# normalisation's times $\rho$), the running statistics' rule and count, the joint forward (whose target differs from
# a forward over $(s', a')$ alone), the target's stop-gradient and the absence of a target copy, the actor's delay of
# 3 with the critics in evaluation mode, Adam's $\beta_1 = 0.5$ for actor and critics, the exact resume through the
# run queue, and `softac train Pendulum-v1 --algo crossq`. `softac.crossq` implements Ioffe's
# eq. (brn-train). After its warm-up the CrossQ code places $\epsilon$ differently: its $\rho$ uses
# $\sqrt{\operatorname{var}}$ without $\epsilon$, and it normalises by $\sqrt{\operatorname{var}/\rho^2 + \epsilon}$.
# Within 100k steps that never matters. CrossQ learned Pendulum-v1 in a short run
# before the plan was committed: seed 0, 1,000 random steps, evaluations of $-631$, $-167$, $-124$ and $-194$ at 2k,
# 4k, 6k and 8k steps (5 episodes each).
#
# ### Costs
#
# `python benchmarks/crossq_speed.py --measure 1000 --chunk 100 --json book/results/ch10_speed.json` wrote Table
# 10.4 on this book's 2-core AMD EPYC, beside the run queue and other engineers' jobs (the file records the load).
# A learning step's CPU time rises with the machine's load, so the run plan's costs scale the ratios by the queue's
# own SAC runs (0.25-0.30 core-hours per 100k at one thread): CrossQ ~0.43 core-hours a run, the sweep's arms ~0.46,
# 0.71 and 1.2 per 100k (1.1 at G = 4 without LayerNorm, estimated, not measured), CrossQ-512 ~1.0. A first version
# of `batch_renorm` took torch's `var` over the batch axis: 26 CPU ms per Hopper step against 16.5 after the
# statistics were folded into one scale and one shift. Those were one short measurement each, in one loaded session
# before the benchmark. Table 10.4's 23.2 ms came under another load: 16.5 and 23.2 are not comparable.
# The paper-size estimate above counts matrix products only, at the rate of one product timed in the cell.
#
# ### Sources
#
# CrossQ: Bhatt, Palenicek et al., "CrossQ: Batch Normalization in Deep Reinforcement Learning for Greater Sample
# Efficiency and Simplicity", ICLR 2024; the settings from its authors' code (github.com/adityab/CrossQ, `train.py`
# with `-algo crossq`, and its `BatchRenorm`). Stable-Baselines3-contrib's CrossQ (`sb3_contrib/crossq/policies.py`,
# which defaults to [1024, 1024]) on width: "While CrossQ already works with a [256,256] critic network, the authors
# found that a wider network significantly improves performance." Batch renormalisation: Ioffe, "Batch
# Renormalization", NeurIPS 2017.
# Layer normalisation: Ba, Kiros and Hinton 2016. REDQ: Chen et al., ICLR 2021. DroQ: Hiraoka et al., ICLR 2022.
# MR.Q: Fujimoto et al., ICLR 2025, its repository's `results/gym_results.txt` (Ant's mean at 100k recomputed from
# that file: 2,801). The deadly triad: Sutton and Barto, *Reinforcement Learning: An Introduction*, 2nd ed.,
# section 11.3.
