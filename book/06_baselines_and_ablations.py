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
# # Chapter 6. SAC against DDPG, TD3 and PPO, and what each part of SAC buys
#
# This chapter sets SAC beside the three learners it is usually compared with, DDPG, TD3 and PPO, and beside its own
# first version with a soft value network, each in a few lines of math next to the `softac` code that implements it,
# with a piece of each checked on a case small enough to work by hand. It then reads the run plan's comparison and
# ablation experiments (three seeds each, the same environment steps for every learner) and says what their
# committed results do and do not support; where an experiment has not run yet, it says so and claims nothing.
#
# ## One footing
#
# The four off-policy learners, SAC (chapter 4), DDPG, TD3 and SAC v1 (and SAC with a Beta policy, near the end of the
# chapter), run in one training loop, `softac.train.Trainer`:
# the same replay buffer, the same handling of termination against truncation, the same uniformly random warm-up, the
# same evaluation (the deterministic policy, 10 episodes), the same run queue and metadata. They differ only in the
# agent: its `act` and its `update`. The loop picks the agent from the type of its config, through the registry
# `softac.baselines.AGENTS`. PPO is on-policy and needs a loop of its own (`softac.ppo.PPOTrainer`: collect a
# rollout, learn from it, throw it away) with the same interface, so the run queue and `softac train --algo ppo` drive
# it the same way. Each learner's defaults are its own paper's, not SAC's, each with its source below; where the
# paper is silent (DDPG's noise time step, PPO's implementation details) or its authors' code replaced a value (TD3),
# the comment says so and names the source used instead.
#
# Below, each learner runs 300 steps of Pendulum-v1 through the same `train` function, with tiny networks. This shows
# that the loop runs each of them, not that they learn. The learning tests are in the test suite, and they do not use
# the defaults either: `tests/test_baselines.py` trains DDPG (with $\tau = 0.005$, not the paper's 0.001), TD3 and
# SAC v1 (both with 64x64 networks and a learning rate of $10^{-3}$), each after 1,000 random steps, on Pendulum-v1
# for one seed, and requires a best evaluation of at least -250 and a mean of the last two of at least -350, where the
# first evaluation (after the random steps, before any update) is below -1000; `tests/test_ppo.py` trains PPO with
# its defaults on InvertedPendulum-v5 for 24,576 steps to a mean return of at least 800 (of 1,000), and checks that
# the same budget with the advantage's sign flipped stays below it. So the suite shows that each update can learn a
# small task, not that the defaults that the run plan uses learn a robot; that is what the experiments below are for.

# %%
import inspect
import json
import math
from dataclasses import fields, replace
from pathlib import Path

import matplotlib.pyplot as plt
import numpy as np
import torch
from scipy.special import comb
from scipy import optimize
from scipy.stats import beta as beta_dist
from scipy.stats import mannwhitneyu, norm

import softac
from softac import quick_mode
from softac.baselines import (AGENTS, DDPG, SACv1, TD3, DDPGConfig, OrnsteinUhlenbeckNoise, SACv1Config, TD3Config,
                              agent_class)
from softac.beta import SACBeta, SACBetaConfig, beta_concentrations, beta_entropy, beta_log_prob
from softac.buffer import Batch
from softac.ppo import PPOConfig, PPOTrainer, clipped_surrogate, gae
from softac.diagnostics import (Episode, counted_states, discounted_returns, evaluate_stochastic, overestimation,
                                overestimation_from, tail_horizon)
from softac.envs import make_env
from softac.distributions import log_one_minus_tanh_sq
from softac.plotting import plot_learning_curves
from softac.results import (iqm_cell, column_by_seed, column_statistics, experiment_state, method_statistics,
                            method_table, plot_method_curves, rank_comparison, rank_test_p,
                            separation_everywhere, setting_spread)
from softac.runs import ALGORITHMS, load_plan
from softac.sac import SAC, SACConfig, polyak_update
from softac.train import evaluate, train

QUICK = quick_mode()
for name, (config_class, agent) in AGENTS.items():
    print(f"{name:>7}: {config_class.__name__:<12} -> {agent.__name__}")
tiny = {"sac": SACConfig(hidden=(32, 32), batch_size=32, buffer_size=1000, random_steps=150),
        "ddpg": DDPGConfig(hidden=(32, 32), batch_size=32, buffer_size=1000, random_steps=150),
        "td3": TD3Config(hidden=(32, 32), batch_size=32, buffer_size=1000, random_steps=150),
        "sac-v1": SACv1Config(hidden=(32, 32), batch_size=32, buffer_size=1000, random_steps=150),
        "sac-beta": SACBetaConfig(hidden=(32, 32), batch_size=32, buffer_size=1000, random_steps=150),
        "ppo": PPOConfig(hidden=(32, 32), rollout_steps=100, minibatch_size=25, epochs=2)}
for name, config in tiny.items():
    result = train("Pendulum-v1", steps=300, seed=0, out=None, config=config, eval_every=300, eval_episodes=1,
                   progress=False)
    expected = PPOConfig if name == "ppo" else AGENTS[name][0]
    assert isinstance(config, expected) and len(result["eval"]) == 1
    print(f"{name:>7}: {type(result['agent']).__name__:<8} 300 steps, one evaluation episode: "
          f"{result['eval'][-1]['return_mean']:8.1f} (untrained: no claim)")
assert [agent_class(tiny[name]) for name in AGENTS] == [SAC, DDPG, TD3, SACv1, SACBeta]

# %% [markdown]
# Each config class lists its defaults with the source of each in a comment. The helper below prints a class's
# fields and those comments, and leaves out its checks of bad values.

# %%
def defaults_with_sources(config_class) -> str:
    """The config class's docstring and fields with their comments: its source up to the checks."""
    source = inspect.getsource(config_class)
    return source.split("    def __post_init__")[0].rstrip()


# %% [markdown]
# ## DDPG: a deterministic actor and a critic
#
# DDPG (Lillicrap et al. 2016, "Continuous control with deep reinforcement learning") learns one critic $Q_\theta$ and
# a deterministic actor $\mu_\phi$, each with a target network that follows it slowly, eq. (polyak), with
# $\tau = 0.001$. With $d$ the termination flag (a truncation still bootstraps, as in chapter 4), the critic regresses
# on
#
# $$ y = r + \gamma (1 - d)\, Q_{\bar\theta}\big(s', \mu_{\bar\phi}(s')\big), \tag{ddpg-target} $$
#
# $$ L(\theta) = \mathbb E_{\mathcal D}\big[(Q_\theta(s, a) - y)^2\big] + \tfrac{\lambda}{2}\lVert\theta\rVert^2, \quad \lambda = 10^{-2}, \tag{ddpg-critic-loss} $$
#
# where the paper's "L2 weight decay of $10^{-2}$" is Adam's `weight_decay`, which adds $\lambda\theta$ to the gradient
# (the gradient of the second term) on every parameter of the critic, biases included: the paper does not say which.
#
# and the actor climbs the critic along the deterministic policy gradient (Silver et al. 2014), which is the gradient
# of $\mathbb E_s[Q_\theta(s, \mu_\phi(s))]$:
#
# $$ \nabla_\phi J(\phi) = \mathbb E_{s \sim \mathcal D}\Big[\nabla_a Q_\theta(s, a)\big|_{a = \mu_\phi(s)}\, \nabla_\phi \mu_\phi(s)\Big]. \tag{dpg} $$
#
# A deterministic actor does not explore, so noise is added to its action. softac's actors act in the normalised box
# $y \in [-1, 1]^{\dim A}$ (chapter 4) and the environment gets $a = c + \sigma_a \odot y$, with $c$ and $\sigma_a$
# the box's centre and half-width:
#
# $$ a = c + \sigma_a \odot \operatorname{clip}\big(\mu_\phi(s) + n_t, -1, 1\big). \tag{exploration} $$
#
# DDPG's noise $n_t$ is an Ornstein-Uhlenbeck process, one step of $dx = \theta(\mu - x)\,dt + \sigma\,dW$ per
# environment step ($\theta$ and $\sigma$ here are the process's, not the networks' parameters):
#
# $$ x_{k+1} = x_k + \theta(\mu - x_k)\,\Delta t + \sigma\sqrt{\Delta t}\,\varepsilon_k, \quad \varepsilon_k \sim \mathcal N(0, I). \tag{ou-process} $$
#
# Taking expectations step by step, it reverts to $\mu$ geometrically:
#
# $$ \mathbb E[x_{k+n} \mid x_k] = \mu + (1 - \theta\Delta t)^n (x_k - \mu). \tag{ou-mean-reversion} $$
#
# Its variance obeys $v_{k+1} = (1 - \theta\Delta t)^2 v_k + \sigma^2\Delta t$, whose fixed point, for
# $0 < \theta\Delta t < 2$, is the stationary variance
#
# $$ \operatorname{Var}_\infty = \frac{\sigma^2 \Delta t}{1 - (1 - \theta\Delta t)^2} = \frac{\sigma^2}{\theta(2 - \theta\Delta t)}. \tag{ou-stationary-variance} $$
#
# As $\Delta t \to 0$ it tends to the continuous process's $\sigma^2 / (2\theta)$. The paper gives $\theta$ and $\sigma$
# but no $\Delta t$; softac takes one step of the process per environment step, $\Delta t = 1$ (OpenAI baselines' OU
# noise uses $\Delta t = 0.01$, a hundred times longer memory), a choice of ours, not the paper's. With
# $\Delta t = 1$ and the paper's $\theta = 0.15$ and $\sigma = 0.2$ the variance is $0.1441$, not $0.1333$: a standard deviation
# of 0.38 in normalised units, with neighbouring steps correlated by $1 - \theta\Delta t = 0.85$, so that the noise
# pushes the same way for several steps at a time. That is the point of it: on a system with inertia, independent
# noise at every step mostly cancels out.
#
# The update, line for line (eq. (polyak) is chapter 4's):

# %%
for piece in [DDPG.update, DDPG.q_target, DDPG.critic_loss, DDPG.policy_loss, OrnsteinUhlenbeckNoise]:
    print(inspect.getsource(piece))

# %% [markdown]
# The defaults are the paper's Section 7, with two departures that let DDPG share the core's networks (no batch
# normalisation; the critic takes the action at its input layer). The paper acts with the noisy policy from the first
# step, so the config's own `random_steps` is 0; the run plan sets 5,000 (see "The same warm-up" below).

# %%
print(defaults_with_sources(DDPGConfig))

# %% [markdown]
# ### Experiment 1: the Ornstein-Uhlenbeck noise, measured
#
# **Claims:** 4,000 independent processes with DDPG's settings, run by softac's `OrnsteinUhlenbeckNoise`: from $x_0 = 1$,
# their mean follows eq. (ou-mean-reversion) within five standard errors for 30 steps; after 100 steps their variance
# is within 2% of eq. (ou-stationary-variance) and more than 5% away from the continuous-time $\sigma^2/(2\theta)$;
# and the correlation of neighbouring steps is $1 - \theta\Delta t = 0.85$ within 0.01.

# %%
config = DDPGConfig()
theta, sigma, dt = config.ou_theta, config.ou_sigma, config.ou_dt
n_processes, burn_in, kept = 4000, 100, 400
ou = OrnsteinUhlenbeckNoise(n_processes, theta, sigma, dt, np.random.default_rng(0))
ou.state[:] = 1.0
paths = np.stack([ou.sample((n_processes,)).astype(np.float64) for _ in range(burn_in + kept)])  # (time, process)
decay = 1 - theta * dt
predicted_mean = decay ** np.arange(1, 31)  # eq. (ou-mean-reversion), mu = 0, x_0 = 1
standard_error = np.sqrt(paths[:30].var(axis=1) / n_processes)
stationary = paths[burn_in:]
measured = stationary.var()
formula = sigma**2 / (theta * (2 - theta * dt))  # eq. (ou-stationary-variance)
continuous = sigma**2 / (2 * theta)
centred = stationary - stationary.mean()
lag_one = (centred[1:] * centred[:-1]).mean() / (centred**2).mean()
print(f"mean over processes, first 30 steps: largest gap to (1 - theta dt)^n is "
      f"{np.max(np.abs(paths[:30].mean(axis=1) - predicted_mean) / standard_error):.1f} standard errors")
print(f"stationary variance: measured {measured:.4f}, eq. (ou-stationary-variance) {formula:.4f} "
      f"({measured / formula - 1:+.1%}), continuous-time sigma^2/(2 theta) {continuous:.4f} ({measured / continuous - 1:+.1%})")
print(f"correlation of neighbouring steps: {lag_one:.3f} (1 - theta dt = {decay:.3f})")
assert np.all(np.abs(paths[:30].mean(axis=1) - predicted_mean) < 5 * standard_error)
assert abs(measured / formula - 1) < 0.02 and abs(measured / continuous - 1) > 0.05
assert abs(lag_one - decay) < 0.01

gaussian = np.sqrt(formula) * np.random.default_rng(1).standard_normal(120)  # the same spread, no memory
fig, ax = plt.subplots(figsize=(9, 2.8))
ax.plot(stationary[:120, 0], label=f"Ornstein-Uhlenbeck, theta = {theta}, sigma = {sigma}")
ax.plot(gaussian, alpha=0.7, label="independent Gaussian noise of the same variance")
ax.axhline(0, color="gray", lw=0.5)
ax.set(xlabel="environment step", ylabel="noise (normalised units)", title="DDPG's exploration noise, one coordinate")
ax.legend(fontsize=8)
plt.tight_layout()
plt.show()

# %% [markdown]
# ## TD3: three fixes to DDPG
#
# TD3 (Fujimoto et al. 2018, "Addressing Function Approximation Error in Actor-Critic Methods") keeps DDPG's
# deterministic actor and changes three things. **Target policy smoothing:** the target action gets clipped noise, so
# that the critic is fitted to the value of a small neighbourhood of the target action rather than to one point a
# deterministic actor could exploit:
#
# $$ a' = \operatorname{clip}\big(\mu_{\bar\phi}(s') + \operatorname{clip}(\tilde\sigma\varepsilon, -c, c), -1, 1\big), \quad \varepsilon \sim \mathcal N(0, I), \tag{td3-smoothing} $$
#
# with $\tilde\sigma = 0.2$ and $c = 0.5$ in normalised units, i.e. relative to the box's half-width, as the authors'
# code scales them by the largest action. The paper's eq. (15) clips only the noise; the outer clip to the box is the
# authors' code's, and softac's. **Clipped double Q:** two critics, and the target
# takes the smaller of their targets,
#
# $$ y = r + \gamma (1 - d) \min_{j=1,2} Q_{\bar\theta_j}(s', a'), \tag{td3-target} $$
#
# $$ L(\theta_1, \theta_2) = \sum_{j=1,2} \mathbb E_{\mathcal D}\big[(Q_{\theta_j}(s, a) - y)^2\big]. \tag{td3-critic-loss} $$
#
# **Delayed policy updates:** the actor, and both target networks, move only on every second critic update, so that
# the actor climbs a critic that has had time to settle. It climbs the first critic alone:
#
# $$ J(\phi) = -\mathbb E_{s \sim \mathcal D}\big[Q_{\theta_1}(s, \mu_\phi(s))\big]. \tag{td3-policy-loss} $$
#
# SAC took the clipped double Q from TD3 and applies the minimum in the actor's loss too, eq. (policy-loss); chapter 4's
# Experiment 2 measured, in a toy model, how much of a single critic's overestimation each of these rules removes. SAC
# has no target smoothing: its target action is a sample from a stochastic policy, which smooths the target on its own.

# %%
for piece in [TD3.update, TD3.smoothed_target_action, TD3.q_target, TD3.critic_loss, TD3.policy_loss]:
    print(inspect.getsource(piece))

# %% [markdown]
# The defaults are those of the authors' current code (github.com/sfujim/TD3), whose README says that it "is no longer
# exactly representative of the code used in the paper" (minor adjustments to hyperparameters); where the code's value
# differs from the paper's, the comment names both.

# %%
print(defaults_with_sources(TD3Config))

# %% [markdown]
# ### Experiment 2: TD3's target on a hand case, and the delay
#
# A target actor that outputs $\mu_{\bar\phi}(s') = 0.9$ (normalised) in every state, on the box $[0, 4]$ (centre 2,
# half-width 2), and four noise draws $\varepsilon = 3, -3, 0.5, -0.5$. By hand, eq. (td3-smoothing): $\tilde\sigma
# \varepsilon = 0.6, -0.6, 0.1, -0.1$; clipped to $\pm 0.5$: $0.5, -0.5, 0.1, -0.1$; added to 0.9 and clipped to the box:
# $1, 0.4, 1, 0.8$; in environment units $a' = 2 + 2y' = 4, 2.8, 4, 3.6$. **Claims:** softac's smoothed target action is
# these four numbers; its target, eq. (td3-target), is $r + \gamma(1-d)\min_j Q_{\bar\theta_j}$ of the target critics
# at exactly these actions, with the terminated row equal to its reward and the truncated row bootstrapped; and in
# six updates the critics move on every one, and the actor and both target networks on updates 2, 4 and 6 only.

# %%
td3 = TD3(obs_dim=2, action_low=[0.0], action_high=[4.0], config=TD3Config(hidden=(16, 16), batch_size=4,
          buffer_size=16), seed=0)
with torch.no_grad():  # the target actor's last layer: weights 0, bias atanh(0.9), so tanh(...) = 0.9 everywhere
    td3.actor_target.net[-1].weight.zero_()
    td3.actor_target.net[-1].bias.fill_(math.atanh(0.9))
eps = torch.tensor([[3.0], [-3.0], [0.5], [-0.5]])
by_hand = torch.tensor([[4.0], [2.8], [4.0], [3.6]])
smoothed = td3.smoothed_target_action(torch.zeros(4, 2), eps)
print("smoothed target actions:", smoothed.squeeze(-1).tolist(), "by hand:", by_hand.squeeze(-1).tolist())
assert torch.allclose(smoothed, by_hand, atol=1e-6)

g = torch.Generator().manual_seed(0)
batch = Batch(obs=torch.randn(4, 2, generator=g), act=4 * torch.rand(4, 1, generator=g),
              rew=torch.tensor([1.0, -1.0, 0.5, 2.0]), next_obs=torch.randn(4, 2, generator=g),
              terminated=torch.tensor([0.0, 1.0, 0.0, 0.0]), truncated=torch.tensor([0.0, 0.0, 1.0, 0.0]))
target = td3.q_target(batch, eps)
with torch.no_grad():
    twin = td3.critic_target(batch.next_obs, by_hand)  # (2, B): both target critics at the hand-worked actions
expected = batch.rew + td3.config.gamma * (1 - batch.terminated) * torch.minimum(twin[0], twin[1])
print("targets:", [round(v, 4) for v in target.tolist()], "| terminated row:", target[1].item(), "= its reward",
      "| truncated row bootstraps:", round(target[2].item() - batch.rew[2].item(), 4))
assert torch.allclose(target, expected, atol=1e-6) and target[1].item() == -1.0 and target[2] != batch.rew[2]

networks = ["critic", "actor", "actor_target", "critic_target"]
moved = {name: [] for name in networks}  # name -> the updates on which it moved
for update in range(1, 7):
    before = {name: [p.clone() for p in getattr(td3, name).parameters()] for name in networks}
    td3.update(batch)
    for name in networks:
        if any(not torch.equal(a, b) for a, b in zip(before[name], getattr(td3, name).parameters())):
            moved[name].append(update)
print("the updates on which each network moved:", moved)
assert moved["critic"] == [1, 2, 3, 4, 5, 6]
assert moved["actor"] == moved["actor_target"] == moved["critic_target"] == [2, 4, 6]

# %% [markdown]
# ### Experiment 3: what target smoothing does to a critic
#
# Suppose the target critic, as a function of the action at one state, has a narrow spurious peak: $Q(a) =
# e^{-(a - 0.3)^2 / (2 w^2)}$ with $w = 0.05$, the kind of error a deterministic actor would climb into and the
# bootstrap would then spread. Smoothing replaces $Q(\mu)$ in the target by $\mathbb E[Q(a')]$ with $a'$ from
# eq. (td3-smoothing). Away from the clips this is the peak convolved with $\mathcal N(0, \tilde\sigma^2)$, which at the
# peak is $w / \sqrt{w^2 + \tilde\sigma^2} = 0.243$: the spike loses three quarters of its height. A broad optimum,
# $Q(a) = -(a - 0.3)^2$, keeps its place and drops by the variance of the clipped noise,
# $\operatorname{Var}[\operatorname{clip}(\tilde\sigma\varepsilon, -c, c)] = \tilde\sigma^2\big(2\Phi(k) - 1 - 2k\varphi(k)\big) + 2c^2\big(1 - \Phi(k)\big)$
# with $k = c / \tilde\sigma$. **Claims:** TD3's own `smoothed_target_action`, averaged over 50,000 noise draws, gives
# the spike's smoothed height within 0.005 of 0.243, keeps the broad optimum's maximum within one grid step of 0.3, and
# lowers it by the clipped variance within 0.001.

# %%
def smoothed_value(critic, mu: float, n: int = 50_000, seed: int = 0) -> float:
    """E[critic(a')] with a' from TD3's target smoothing around a target actor fixed at mu (box [-1, 1])."""
    agent = TD3(obs_dim=1, action_low=[-1.0], action_high=[1.0], config=TD3Config(hidden=(4,), buffer_size=256))
    with torch.no_grad():
        agent.actor_target.net[-1].weight.zero_()
        agent.actor_target.net[-1].bias.fill_(math.atanh(mu))
    noise = torch.randn(n, 1, generator=torch.Generator().manual_seed(seed))
    return critic(agent.smoothed_target_action(torch.zeros(n, 1), noise)).mean().item()


w, peak = 0.05, 0.3
spike = lambda a: torch.exp(-((a - peak) ** 2) / (2 * w**2))  # noqa: E731
hill = lambda a: -((a - peak) ** 2)  # noqa: E731
smoothing, clip = TD3Config().policy_noise, TD3Config().noise_clip
k = clip / smoothing
clipped_variance = smoothing**2 * (2 * norm.cdf(k) - 1 - 2 * k * norm.pdf(k)) + 2 * clip**2 * norm.sf(k)
grid = np.linspace(-0.5, 0.9, 29 if QUICK else 57)
smoothed_spike = [smoothed_value(spike, m) for m in grid]
smoothed_hill = [smoothed_value(hill, m) for m in grid]
spike_top = smoothed_value(spike, peak)
print(f"spike: Q(0.3) = 1, smoothed {spike_top:.4f}, closed form {w / math.hypot(w, smoothing):.4f}")
best = grid[int(np.argmax(smoothed_hill))]
drop = smoothed_value(hill, peak)
print(f"broad optimum: smoothed maximum at {best:.3f}; at 0.3 it is {drop:.4f}, "
      f"minus the clipped noise's variance {-clipped_variance:.4f}")
assert abs(spike_top - w / math.hypot(w, smoothing)) < 0.005
assert abs(best - peak) <= grid[1] - grid[0] + 1e-9 and abs(drop + clipped_variance) < 0.001
fig, axes = plt.subplots(1, 2, figsize=(10, 3.2))
fine = torch.linspace(-0.5, 0.9, 400)
for ax, critic, smoothed_curve, title in ((axes[0], spike, smoothed_spike, "a narrow spurious peak"),
                                          (axes[1], hill, smoothed_hill, "a broad optimum")):
    ax.plot(fine, critic(fine), label=r"the target critic $Q(\mu)$")
    ax.plot(grid, smoothed_curve, "o-", ms=3, label=r"smoothed: $\mathbb{E}[Q(a')]$, eq. (td3-smoothing)")
    ax.set(xlabel=r"target action $\mu(s')$", title=title)
    ax.legend(fontsize=8)
plt.tight_layout()
plt.show()

# %% [markdown]
# ## SAC v1: a soft value network
#
# The first SAC paper (Haarnoja et al. 2018a, "Soft Actor-Critic: Off-Policy Maximum Entropy Deep Reinforcement
# Learning with a Stochastic Actor") learns, besides twin soft Q-functions and the tanh-Gaussian actor, a soft
# state-value network $V_\psi$ with a Polyak-averaged target $V_{\bar\psi}$, eq. (polyak). $V$ regresses on the soft
# value that chapter 2 defined, estimated with one fresh action of the current policy per state and the *online*
# critics:
#
# $$ \hat V(s) = \min_{j=1,2} Q_{\theta_j}(s, a) - \alpha \log\pi_\phi(a \mid s), \quad a \sim \pi_\phi(\cdot \mid s), \tag{v1-value-target} $$
#
# $$ J_V(\psi) = \mathbb E_{s \sim \mathcal D}\Big[\tfrac12\big(V_\psi(s) - \hat V(s)\big)^2\Big], \tag{v1-value-loss} $$
#
# and the Q-functions, which have no targets of their own, bootstrap from the target value network:
#
# $$ \hat Q(s, a) = r + \gamma (1 - d)\, V_{\bar\psi}(s'), \tag{v1-q-target} $$
#
# $$ J_Q(\theta) = \sum_{j=1,2} \mathbb E_{\mathcal D}\Big[\tfrac12\big(Q_{\theta_j}(s, a) - \hat Q(s, a)\big)^2\Big]. \tag{v1-q-loss} $$
#
# The actor's loss is chapter 4's eq. (policy-loss). The temperature is fixed: the paper scales rewards by 5 (20 for
# Humanoid) at $\alpha = 1$, which has the same optimal policy as the unscaled reward at $\alpha = 1/5$, so softac's
# SAC v1 uses $\alpha = 0.2$ (learning it with eq. (log-temperature-loss) is an option).
#
# **Why the second version dropped V.** Eq. (v1-value-target) defines $V$ from $Q$ and $\pi$, so a separate network is
# not needed in principle; the first paper kept one because it found it stabilised training. The second paper
# (Haarnoja et al. 2018b, "Soft Actor-Critic Algorithms and Applications") has no $V$: its critic target,
# eq. (soft-q-target), estimates the next state's soft value with one sample $a' \sim \pi(\cdot \mid s')$ and
# Polyak-averaged target Q-networks, and it learns $\alpha$. In our reading (the second paper gives no reason), what
# dropping $V$ saves is one network to fit, and a target that lags twice: $V$ regresses on a target that moves with
# both $Q$ and $\pi$, and $Q$ then bootstraps from a slow copy of $V$. That is an argument, not a measurement; whether
# $V$ helps or hurts at this budget is what the experiment `ch06-sac-v1-100k` measures, below.

# %%
for piece in [SACv1.update, SACv1.soft_value_target, SACv1.value_loss, SACv1.soft_q_target, SACv1.critic_loss]:
    print(inspect.getsource(piece))
print(defaults_with_sources(SACv1Config))

# %% [markdown]
# ### Experiment 3b: SAC v1's two targets and its one Polyak average, on a batch
#
# On Experiment 2's batch (box $[0, 4]$, one terminated and one truncated row), with a freshly built SAC v1.
# **Claims:** eq. (v1-value-target) is $\min_j Q_{\theta_j}(s, a) - \alpha\log\pi(a \mid s)$ at a fresh action
# $a = 2 + 2\tanh(u)$, $u = \mu(s) + \sigma(s)\varepsilon$, of the current policy, with its log-density computed here
# from `torch.distributions` in normalised units, and of the online critics (not at the buffer's action); at each
# update (checked at the 20th) the target value network moves by exactly $\tau$ of the way to the updated $V$,
# eq. (polyak), and there is no target Q-network at all; and eq. (v1-q-target) bootstraps from $V_{\bar\psi}$, not
# from $V_\psi$, with the terminated row equal to its reward.

# %%
sac_v1 = SACv1(obs_dim=2, action_low=[0.0], action_high=[4.0], config=SACv1Config(hidden=(16, 16), batch_size=4,
               buffer_size=16), seed=0)
alpha = torch.tensor(sac_v1.config.alpha)
torch.manual_seed(1)
value_target = sac_v1.soft_value_target(batch.obs, alpha)
torch.manual_seed(1)  # the same draw of epsilon, by hand
with torch.no_grad():
    mean, log_std = sac_v1.actor(batch.obs)
    u = mean + log_std.exp() * torch.randn_like(mean)
    y = torch.tanh(u)
    log_pi = (torch.distributions.Normal(mean, log_std.exp()).log_prob(u) - torch.log1p(-y**2)).sum(-1)
    fresh = sac_v1.critic(batch.obs, 2 + 2 * y).min(dim=0).values - alpha * log_pi
    at_buffer_action = sac_v1.critic(batch.obs, batch.act).min(dim=0).values - alpha * log_pi
print("V target:", [round(v, 4) for v in value_target.tolist()], "| by hand:", [round(v, 4) for v in fresh.tolist()],
      "| at the buffer's action instead:", [round(v, 4) for v in at_buffer_action.tolist()])
assert torch.allclose(value_target, fresh, atol=1e-5) and not torch.allclose(value_target, at_buffer_action, atol=1e-3)

tau = sac_v1.config.tau
for _ in range(20):  # several updates, so that V and its slow copy differ visibly
    value_target_before = [p.clone() for p in sac_v1.value_target.parameters()]
    sac_v1.update(batch)
polyak_gap = max((target - (old + tau * (online - old))).abs().max().item() for target, old, online in
                 zip(sac_v1.value_target.parameters(), value_target_before, sac_v1.value.parameters()))
with torch.no_grad():
    bootstrap_slow = sac_v1.value_target(batch.next_obs).squeeze(-1)
    bootstrap_online = sac_v1.value(batch.next_obs).squeeze(-1)
q_target = sac_v1.soft_q_target(batch)
gamma_v1 = sac_v1.config.gamma
print(f"target V after the 20th update against (1 - tau) V_bar + tau V, largest gap in a parameter: {polyak_gap:.1e}; "
      f"target Q-networks: {'none' if not hasattr(sac_v1, 'critic_target') else 'present'}")
print("Q target:", [round(v, 4) for v in q_target.tolist()], "| V_bar(s') against V(s'):",
      [round(v, 4) for v in bootstrap_slow.tolist()], [round(v, 4) for v in bootstrap_online.tolist()])
assert polyak_gap < 1e-6 and not hasattr(sac_v1, "critic_target")
assert torch.allclose(q_target, batch.rew + gamma_v1 * (1 - batch.terminated) * bootstrap_slow, atol=1e-6)
assert (bootstrap_slow - bootstrap_online).abs().max() > 1e-3 and q_target[1].item() == -1.0

# %% [markdown]
# ## PPO: on-policy, clipped
#
# PPO (Schulman et al. 2017, "Proximal Policy Optimization Algorithms") keeps no replay buffer. It collects a rollout of
# $T = 2048$ steps with the current Gaussian policy $\pi_{\text{old}}$, takes 10 epochs of minibatch steps on it, and
# throws it away. With the probability ratio $r_t(\vartheta) = \pi_\vartheta(u_t \mid s_t) / \pi_{\text{old}}(u_t \mid
# s_t)$ of the stored, unclipped Gaussian sample $u_t$, and an advantage estimate $\hat A_t$, the clipped surrogate is
#
# $$ L^{\mathrm{CLIP}}_t(\vartheta) = \min\big(r_t(\vartheta)\hat A_t,\ \operatorname{clip}(r_t(\vartheta), 1 - \epsilon, 1 + \epsilon)\,\hat A_t\big), \quad \epsilon = 0.2, \tag{ppo-clip} $$
#
# to be maximised. The min makes it a pessimistic bound on the unclipped surrogate: a ratio that moves the way
# $\hat A_t$ rewards stops paying beyond $1 \pm \epsilon$ (its gradient is zero there), while one that moves against
# it is never clipped. The advantages are generalised advantage estimates (Schulman et al. 2016), computed backwards
# through the rollout from the TD residuals, with $s'_t$ the observation that step $t$ returned:
#
# $$ \delta_t = r_t + \gamma (1 - d_t)\, V(s'_t) - V(s_t), \tag{td-residual} $$
#
# $$ \hat A_t = \delta_t + \gamma\lambda\,(1 - e_t)\,\hat A_{t+1}, \quad \hat A_T = 0, \tag{gae} $$
#
# $$ R_t = \hat A_t + V(s_t), \tag{gae-return} $$
#
# where $d_t$ is termination and $e_t$ is the end of the episode for either reason. The two flags do different
# things. A truncation (the time limit) cuts an episode that would have gone on: $\delta_t$ bootstraps with
# $V(s'_t)$, the value of the true final observation. A termination ends it: nothing follows, so no bootstrap. Neither
# lets the next episode's advantage flow back into this one, and the rollout's own end is a cut like a truncation
# (the recursion starts from $\hat A_T = 0$, and $V(s'_{T-1})$ bootstraps it). $V$ regresses on $R_t$,
#
# $$ L^{\mathrm{VF}} = \mathbb E_t\big[\tfrac12 (V(s_t) - R_t)^2\big], \tag{ppo-value-loss} $$
#
# and each minibatch step ascends
#
# $$ \mathbb E_t\big[L^{\mathrm{CLIP}}_t\big] - c_1 L^{\mathrm{VF}} + c_2\, \mathcal H[\pi_\vartheta], \quad c_1 = 0.5,\ c_2 = 0. \tag{ppo-objective} $$
#
# The paper's $L^{\mathrm{VF}}$ is the squared error without the $\tfrac12$; eq. (ppo-value-loss) and $c_1 = 0.5$ are
# OpenAI baselines' (its `vf_coef`), so the squared error's weight is $0.25$. The paper calls $c_1$ irrelevant when the
# policy and the value function share no parameters, as here, and under Adam that is nearly so; but the gradient-norm
# clip below acts on all parameters together, so the value gradient's size changes how much the policy's step is cut.
# $c_2 = 0$ is the paper's: no entropy bonus on MuJoCo.
#
# What the MuJoCo implementations add to the paper (observation normalisation, reward scaling, orthogonal
# initialisation, advantage normalisation per minibatch, gradient clipping) is listed in the module's docstring, with
# what softac does with each.

# %%
for piece in [clipped_surrogate, gae, PPOTrainer.update]:
    print(inspect.getsource(piece))
print(defaults_with_sources(PPOConfig))

# %% [markdown]
# ### Experiment 4: the clip region
#
# **Claims:** for $\hat A = +1$, $L^{\mathrm{CLIP}}$ as a function of the ratio equals $r$ up to $1 + \epsilon$ and is flat
# above it, with gradient 1 below and 0 above; for $\hat A = -1$ it equals $-r$ down to $1 - \epsilon$ and is flat below,
# with gradient $-1$ above and 0 below. On the losing side (a ratio that has moved against the advantage) it is never
# clipped. The gradients are autograd's, through softac's `clipped_surrogate`.

# %%
epsilon = PPOConfig().clip_range
ratio = torch.linspace(0.4, 1.6, 240, dtype=torch.float64, requires_grad=True)  # misses the kinks at 1 -+ eps
fig, ax = plt.subplots(figsize=(7, 3.4))
for advantage_value, color in ((1.0, "C0"), (-1.0, "C3")):
    advantage = torch.full_like(ratio, advantage_value)
    objective = clipped_surrogate(ratio, advantage, epsilon)
    (slope,) = torch.autograd.grad(objective.sum(), ratio)
    r = ratio.detach()
    free = r < 1 + epsilon if advantage_value > 0 else r > 1 - epsilon
    assert torch.allclose(objective.detach()[free], advantage_value * r[free])
    assert torch.allclose(slope[free], torch.full_like(r[free], advantage_value)) and torch.all(slope[~free] == 0)
    bound = 1 + epsilon if advantage_value > 0 else 1 - epsilon
    assert torch.allclose(objective.detach()[~free], torch.full_like(r[~free], advantage_value * bound))
    ax.plot(r, objective.detach(), color=color, label=rf"$L^{{CLIP}}$, $\hat A = {advantage_value:+.0f}$")
    ax.plot(r, advantage_value * r, color=color, ls=":", lw=1, label=rf"$r \hat A$ (unclipped), $\hat A = {advantage_value:+.0f}$")
for edge in (1 - epsilon, 1 + epsilon):
    ax.axvline(edge, color="gray", lw=0.6)
ax.set(xlabel=r"probability ratio $r = \pi_\vartheta / \pi_{old}$", ylabel="objective (maximised)",
       title=rf"eq. (ppo-clip), $\epsilon$ = {epsilon}")
ax.legend(fontsize=7)
plt.tight_layout()
plt.show()
print(f"flat (zero gradient) beyond 1 + {epsilon} for A > 0 and below 1 - {epsilon} for A < 0; nowhere else")

# %% [markdown]
# ### Experiment 5: GAE on a rollout with a truncation and a termination
#
# Six steps, $\gamma = 0.9$, $\lambda = 0.5$ ($\gamma\lambda = 0.45$). Steps 0 to 2 are one episode, cut by the time
# limit at step 2; steps 3 and 4 are a second, which terminates at step 4; step 5 starts a third, which the rollout
# cuts. The rewards are $1, 1, 1, 2, 2, 0.5$; $V(s_t) = 5, 4, 3, 2, 1, 4$; $V(s'_t) = 4, 3, 6, 1, 9, 3$ (the 6 at step 2
# is the value of the final observation at the time limit; the 9 at step 4 is what a network would say of the
# terminal state, which must not be used). By hand, eq. (td-residual): $\delta = -0.4, -0.3, 3.4, 0.9, 1.0, -0.8$
# ($\delta_2 = 1 + 0.9 \cdot 6 - 3$ bootstraps; $\delta_4 = 2 - 1$ does not). Eq. (gae), backwards, restarting at each
# episode's end: $\hat A_5 = -0.8$; $\hat A_4 = 1.0$; $\hat A_3 = 0.9 + 0.45 \cdot 1.0 = 1.35$; $\hat A_2 = 3.4$;
# $\hat A_1 = -0.3 + 0.45 \cdot 3.4 = 1.23$; $\hat A_0 = -0.4 + 0.45 \cdot 1.23 = 0.1535$. **Claims:** softac's `gae`
# gives these numbers; with $\lambda = 1$ its value target $R_0$ is the discounted return of the first episode
# bootstrapped at its cut, $1 + 0.9 + 0.81\,(1 + 0.9 \cdot 6) = 7.084$; with $\lambda = 0$ its advantages are the
# residuals. Two wrong readings of the flags are shown beside it: a truncation treated as a termination, and a
# termination bootstrapped.

# %%
rewards = torch.tensor([1.0, 1.0, 1.0, 2.0, 2.0, 0.5])
values = torch.tensor([5.0, 4.0, 3.0, 2.0, 1.0, 4.0])
next_values = torch.tensor([4.0, 3.0, 6.0, 1.0, 9.0, 3.0])
terminated = torch.tensor([0.0, 0.0, 0.0, 0.0, 1.0, 0.0])
truncated = torch.tensor([0.0, 0.0, 1.0, 0.0, 0.0, 0.0])
gamma, lam = 0.9, 0.5
advantages, returns = gae(rewards, values, next_values, terminated, truncated, gamma, lam)
deltas = [-0.4, -0.3, 3.4, 0.9, 1.0, -0.8]
worked = [0.1535, 1.23, 3.4, 1.35, 1.0, -0.8]
as_termination, _ = gae(rewards, values, next_values, torch.maximum(terminated, truncated), truncated, gamma, lam)
bootstrapped, _ = gae(rewards, values, next_values, torch.zeros(6), torch.maximum(terminated, truncated), gamma, lam)
print(f"{'t':>2} {'end':>10} {'delta':>6} {'A (softac)':>10} {'by hand':>8} | {'truncation as termination':>25} "
      f"{'termination bootstrapped':>24}")
for t in range(6):
    end = "truncated" if truncated[t] else "terminated" if terminated[t] else ""
    print(f"{t:>2} {end:>10} {deltas[t]:>6.2f} {advantages[t].item():>10.4f} {worked[t]:>8.4f} | "
          f"{as_termination[t].item():>25.4f} {bootstrapped[t].item():>24.4f}")
assert torch.allclose(advantages, torch.tensor(worked, dtype=torch.float64), atol=1e-9)
assert torch.allclose(returns, advantages + values.double())
_, returns_mc = gae(rewards, values, next_values, terminated, truncated, gamma, 1.0)
residuals, _ = gae(rewards, values, next_values, terminated, truncated, gamma, 0.0)
print(f"lambda = 1: R_0 = {returns_mc[0].item():.4f} (the first episode's discounted return, bootstrapped at its cut: 7.084)")
assert abs(returns_mc[0].item() - 7.084) < 1e-9 and torch.allclose(residuals, torch.tensor(deltas, dtype=torch.float64))
assert abs(as_termination[2].item() - (1 - 3)) < 1e-9 and abs(bootstrapped[4].item() - (2 + 0.9 * 9 - 1)) < 1e-9
changed = {label: [t for t in range(6) if abs(wrong[t].item() - advantages[t].item()) > 1e-9]
           for label, wrong in (("truncation as termination", as_termination), ("termination bootstrapped", bootstrapped))}
print("steps whose advantage each wrong reading changes:", changed)
assert changed == {"truncation as termination": [0, 1, 2], "termination bootstrapped": [3, 4]}
assert all(as_termination[t] < advantages[t] for t in (0, 1, 2)) and all(bootstrapped[t] > advantages[t] for t in (3, 4))

# %% [markdown]
# The two wrong readings change different steps (the check above lists them): treating the time limit as a
# termination drops $0.9 \cdot 6$ from $\delta_2$ and so lowers $\hat A_0$, $\hat A_1$ and $\hat A_2$, which tells the
# policy that the actions before a time limit were bad; bootstrapping the termination adds $0.9 \cdot 9 = 8.1$ to
# $\delta_4$, so to $\hat A_4$, and $0.45 \cdot 8.1$ to $\hat A_3$: a value for what follows a terminal state, where
# nothing does. The first is what any code that reads only Gym's old single `done` flag does (Gymnasium split it into
# `terminated` and `truncated`; Pardo et al. 2018, "Time Limits in Reinforcement Learning", study its cost); on
# Hopper, whose episodes end both ways, each would bias the advantages of a different set of steps.
#
# ## The same warm-up for every off-policy learner
#
# Each paper starts differently. SAC here takes 5,000 uniformly random actions before learning (chapter 5: CleanRL's
# `learning_starts`); TD3's authors' code takes 25,000 (the paper: 10,000 on HalfCheetah and Ant, 1,000 elsewhere); SAC
# v1's code 1,000 (10,000 on HalfCheetah and Ant); DDPG none. The run plan gives every off-policy learner SAC's 5,000,
# so that each learner starts from equally many uniformly random transitions and the curves differ by the learning
# rule, not by the warm-up. With its own 25,000, TD3 would spend a quarter of a 100k budget on random actions, and its
# curve at 50k would measure its warm-up as much as its update. The price: each baseline runs at one setting that is
# not its paper's, so these are "TD3's update with SAC's warm-up", not a rerun of the authors' TD3. PPO gets no warm-up
# at all: it is on-policy, and learns only from actions of the policy that its ratio compares with (its exploration is
# its own Gaussian, of standard deviation 1 in the environment's units at the start). **Claim (on the plan):** every
# chapter 6 experiment and chapter 5's SAC runs start with exactly 5,000 random steps, except PPO, whose config has no
# such field.

# %%
plan = load_plan()
CH06 = [name for name in plan.experiments if name.startswith("ch06-")]
assert {plan.items_of(name)[0].run.algo for name in CH06} == {"sac", "td3", "ddpg", "ppo", "sac-v1", "sac-beta"}
for name in ["ch05-robots-100k", *CH06]:
    item = plan.items_of(name)[0]
    config = ALGORITHMS[item.run.algo].config_class().from_dict(item.run.overrides)
    warm_up = getattr(config, "random_steps", None)
    print(f"{name:<27} {item.run.algo:>7}: random_steps = {warm_up if warm_up is not None else 'none (on-policy)'}; "
          f"overrides {item.run.overrides}")
    if item.run.algo == "ppo":
        assert not hasattr(config, "random_steps")
    else:
        assert warm_up == SACConfig().random_steps == 5000

# %% [markdown]
# ## The comparison: SAC, TD3, DDPG and PPO at 100k steps
#
# **What it is designed to show.** The SAC papers claim better sample efficiency than DDPG, TD3 and PPO on the MuJoCo
# robots. The plan puts each learner on HalfCheetah-v5 (no termination) and Hopper-v5 (terminates when it falls) for
# 100k environment steps, three seeds each, every one evaluated like SAC (10 deterministic episodes, every 5k steps;
# PPO every 10k). SAC's runs are chapter 5's `ch05-robots-100k`. PPO also runs to 1M steps, because it is cheap per
# step and the SAC and TD3 papers' curves show it needing many more of them: the 1M runs say where it gets with ten
# times the steps, a number of steps and not a verdict at one budget. Whether our runs repeat that picture is for the
# committed seeds to say, below.
#
# **What would count as evidence.** At 100k steps, every seed of one learner above every seed of another, on both
# robots. On one robot that is weak: the exact two-sided Mann-Whitney test over three seeds each cannot give less than
# $p = 2/\binom{6}{3} = 0.10$ (computed below), so no ordering by one robot's three seeds each is significant at 5%,
# and overlapping seeds order nothing. On both robots at once it is stronger against one hypothesis: if on each robot
# the two learners' seeds came from one distribution (every split of the six pooled seeds equally likely, the robots
# independent), complete separation in one common direction on both would have probability $2 \cdot (1/20)^2 =
# 0.005$ (`softac.results.separation_everywhere`; four comparisons with SAC are made, so even counted four times over
# it stays at 0.02). Rejecting that says the two learners differ somewhere; that one is above the other on *each*
# robot still rests on each robot's own 0.10. The p is only as good as the criterion's being fixed before the runs,
# as this one was, and it takes the seeds as exchangeable (the learners' runs share seed numbers, so they may share
# evaluation episodes' initial states: a mild pairing the test ignores). One more check was added after the runs,
# in the chapter's review, because a seed's return at a single evaluation swings by hundreds on Hopper: the same
# criterion on each seed's mean over the evaluations of the last fifth of its steps (80k to 100k: five evaluations,
# PPO's three). It can only withhold a verdict, never make one: a verdict needs both. The sentences after the table
# say, for each pair, which holds.
#
# Where each experiment stands, read from the committed results (an experiment that has not run says so, with the
# compute it needs):

# %%
smallest_p = mannwhitneyu([0.0, 1.0, 2.0], [3.0, 4.0, 5.0], alternative="two-sided", method="exact").pvalue
print(f"smallest two-sided p-value with three seeds against three: {smallest_p:.2f}")
assert math.isclose(smallest_p, 2 / comb(6, 3))
states = {name: experiment_state(plan, name) for name in ["ch05-robots-100k", *CH06]}
for state in states.values():
    print(state.note())
    assert ("not run yet" in state.note()) == (not state.started)

# %% [markdown]
# The runs that have been committed used the plan's configuration, read from their metadata (a run that drifted
# from the plan would fail here):

# %%
ROBOTS = ["HalfCheetah-v5", "Hopper-v5"]
results = {name: plan.results(name) for name in states}
checked = set()  # (results folder, robot, seed): a run that two experiments share is checked once
for name, by_env in results.items():
    item = plan.items_of(name)[0]
    planned = ALGORITHMS[item.run.algo].config_class().from_dict(item.run.overrides)
    for env_id, run in by_env.items():
        for meta in run["meta"]:
            used = type(planned).from_dict(meta["sac_config"] if "sac_config" in meta else meta["config"])
            if isinstance(used, SACConfig):  # fused_update chooses how SAC computes its step, not what (chapter 4)
                used = replace(used, fused_update=planned.fused_update)
            assert used == planned, (name, env_id, meta["seed"])
            checked.add((item.run.results, env_id, meta["seed"]))
print("committed runs checked against the plan:", len(checked))

comparison = {"SAC": (results["ch05-robots-100k"], 100_000), "TD3": (results["ch06-td3-100k"], 100_000),
              "DDPG": (results["ch06-ddpg-100k"], 100_000), "PPO": (results["ch06-ppo-100k"], 100_000),
              "PPO at 1M": (results["ch06-ppo-1m"], 1_000_000)}
print(method_table(comparison, ROBOTS))

# %% [markdown]
# Each learner against SAC, robot by robot, as the seeds say it (generated from the committed results by
# `softac.results.rank_comparison`, so the sentences stay true as runs are added):

# %%
def against_sac(methods: dict, env_ids: list[str], reference: str = "SAC") -> list[str]:
    sentences = []
    for env_id in env_ids:
        stats = method_statistics(methods, env_id)
        for label in methods:
            if label != reference:
                sentences.append(f"{env_id}, {label} against {reference}: "
                                 + rank_comparison(reference, stats[reference], label, stats[label]))
    return sentences


for sentence in against_sac(comparison, ROBOTS):
    print(sentence.replace("PPO at 1M against SAC: ", "PPO at 1M against SAC at 100k: "))


def late_means(run: dict, step: int) -> np.ndarray:
    """Each seed's mean return over its evaluations in the last fifth of ``step`` steps (0.8 step to step); only
    the seeds that have every one of them."""
    window = (run["steps"] >= 0.8 * step) & (run["steps"] <= step)
    values = run["returns"][:, window]
    return values[np.isfinite(values).all(axis=1)].mean(axis=1) if window.any() else np.array([])


def on_both_robots(methods: dict, label: str, reference: str = "SAC") -> dict | None:
    """The criterion on both robots at once, at the final step and on the late means: (direction, p) or None."""
    at_end, late = [], []
    for env_id in ROBOTS:
        stats = method_statistics(methods, env_id)
        if stats[label] is None or stats[reference] is None:
            return None
        at_end.append((stats[reference].returns, stats[label].returns))
        late.append(tuple(late_means(methods[name][0][env_id], methods[name][1]) for name in (reference, label)))
    if any(x.size == 0 for pair in late for x in pair):
        return None
    return {"at the end": separation_everywhere(at_end), "late means": separation_everywhere(late), "late": late}


def both_robots_sentence(label: str, verdict: dict | None, reference: str = "SAC") -> str:
    if verdict is None:
        return f"{label} against {reference}: not on both robots yet"
    parts = []
    for when, result in (("at the final evaluation", verdict["at the end"]), ("on the late means", verdict["late means"])):
        if result is None:
            parts.append(f"{when}, not separated on both robots in one direction")
        else:
            higher = reference if result[0] > 0 else label
            parts.append(f"{when}, every {higher} seed above on both robots (p = {result[1]:.3f})")
    late = "; ".join(f"{env_id}: {reference} {', '.join(f'{v:,.0f}' for v in ref)} against "
                     f"{', '.join(f'{v:,.0f}' for v in other)}" for env_id, (ref, other) in zip(ROBOTS, verdict["late"]))
    return f"{label} against {reference}: {'; '.join(parts)}. Late means per seed, {late}"


both_robots = {label: on_both_robots(comparison, label) for label in comparison if label != "SAC"}
for label, verdict in both_robots.items():
    print(both_robots_sentence(label + (" (its last fifth: 800k to 1M)" if label == "PPO at 1M" else ""), verdict))

# %% [markdown]
# The curves, mean over seeds with a band from the worst to the best seed, dashed where some seed has not reached
# the step yet (a learner without committed results is
# absent from its robot's plot; PPO's 1M curve is drawn to 100k here, and in full on its own axis):

# %%
def plot_robots(methods: dict, env_ids: list[str], title: str, xmax: int | None = None):
    fig, axes = plt.subplots(1, len(env_ids), figsize=(5.5 * len(env_ids), 3.8), squeeze=False)
    drawn = {}
    for ax, env_id in zip(axes[0], env_ids):
        drawn[env_id] = plot_method_curves(ax, methods, env_id)
        ax.set(title=env_id, xlabel="environment step", ylabel="deterministic return")
        if xmax is not None:
            ax.set_xlim(0, xmax)
        if drawn[env_id]:
            ax.legend(fontsize=7)
        else:
            ax.text(0.5, 0.5, "no committed results yet", ha="center", transform=ax.transAxes)
    fig.suptitle(title)
    plt.tight_layout()
    plt.show()
    return drawn


drawn = plot_robots({k: v for k, v in comparison.items() if k != "PPO at 1M"}, ROBOTS,
                    "100k steps: mean over seeds, band from the worst to the best seed", xmax=100_000)
missing = {env_id: [k for k in comparison if k != "PPO at 1M" and k not in labels] for env_id, labels in drawn.items()}
print("not plotted (no committed results on that robot):", missing)
if any(env_id in results["ch06-ppo-1m"] for env_id in ROBOTS):
    plot_robots({"PPO at 1M": comparison["PPO at 1M"], "SAC": comparison["SAC"]}, ROBOTS,
                "PPO to 1M steps beside SAC's 100k")
else:
    print("PPO to 1M steps: not run yet, nothing to plot")

# %% [markdown]
# ## Ablations: what each part of SAC buys
#
# Each ablation changes one piece of `SACConfig()` and runs three seeds on Hopper-v5 for 100k steps. Each is compared
# with SAC as it is, run by the same code on the same seeds (`ch06-twin-q`, whose diagnostics leave its training
# untouched): chapter 5's three Hopper seeds were made by earlier code, which today's does not repeat row for row (a
# one-off check, not rerun here: today's code on chapter 5's own plan entry, seed 0, evaluates 202.12 at 10k, as
# `ch06-twin-q`'s seed 0 does, where chapter 5's committed row says 213.95), so a difference from them would mix the
# ablation with the code's changes. They stay in the table, as a second set of
# SAC seeds. Hopper is the cheapest of the robots whose episodes end when they fall, and we expect the
# pieces ablated here (how much the policy explores, how biased its critics are) to matter most where one bad step
# ends the episode: a reason for the choice, not a finding. Its three SAC seeds in chapter 5 ended far apart (the
# table's second line gives their range; the check after the table asserts that it is wider than half their median),
# so three seeds of an ablation may well not separate it from SAC: that is a finding too, and the sentences say so
# where it holds. Each ablation is designed to show one thing:
#
# * **learned against fixed temperature** (`ch06-fixed-alpha-0.2`, `ch06-fixed-alpha-0.05`): whether eq.
#   (log-temperature-loss) earns its place over a hand-picked $\alpha$; 0.2 is the value of Spinning Up and of SAC v1,
#   0.05 a smaller one. Evidence for the learned temperature: its seeds above a fixed one's;
# * **twin against single Q** (`ch06-single-q`): whether the minimum of two critics, eq. (soft-q-target), helps on a
#   robot. The overestimation itself (the critic's estimate against the discounted Monte-Carlo return from the same
#   states) is measured in its own section below, against `ch06-twin-q`;
# * **the target entropy** $\bar{\mathcal H} = -|\mathcal A|/2$ and $-2|\mathcal A|$ (`ch06-target-entropy-half`,
#   `ch06-target-entropy-double`, i.e. $-1.5$ and $-6$ on Hopper's three joints) against $-|\mathcal A| = -3$: how
#   sensitive SAC is to its one heuristic setting;
# * **SAC v1 against v2** (`ch06-sac-v1-100k`): v1 has the value network *and* a fixed $\alpha = 0.2$, so against
#   SAC it changes two things at once. Against `ch06-fixed-alpha-0.2` (v2 with $\alpha$ fixed at 0.2) it
#   changes only the value network (and with it the critics' bootstrap: $V_{\bar\psi}(s')$ in place of target
#   Q-networks): the check below confirms that the two share every other setting, by name, leaving out only the
#   temperature's fields (compared after) and those that do nothing here: the target entropy (the temperature is not
#   learned), `fused_update` (how SAC computes its step, not what: chapter 4) and chapter 7's exploration-noise fields
#   (`exploration_noise` and its parameters), whose default, white noise, is how SAC v1 draws its noise too (checked
#   below).

# %%
v1 = SACv1Config.from_dict(plan.items_of("ch06-sac-v1-100k")[0].run.overrides)
v2_fixed = SACConfig.from_dict(plan.items_of("ch06-fixed-alpha-0.2")[0].run.overrides)
v1_fields, v2_fields = ({f.name for f in fields(c)} for c in (v1, v2_fixed))
shared = sorted(v1_fields & v2_fields - {"target_entropy"})
NOISE_FIELDS = {"exploration_noise", "ou_correlation", "noise_exponent", "noise_horizon"}  # chapter 7's
assert v1_fields - v2_fields == {"alpha", "learn_alpha"}
assert v2_fields - v1_fields == {"init_alpha", "learn_temperature", "fused_update"} | NOISE_FIELDS
assert v2_fixed.exploration_noise == "white"
for field in shared:
    print(f"{field:>16}: SAC v1 {getattr(v1, field)!s:<12} SAC v2 with fixed alpha {getattr(v2_fixed, field)}")
print(f"{'temperature':>16}: SAC v1 {v1.alpha} (learned: {v1.learn_alpha}); SAC v2 {v2_fixed.init_alpha} "
      f"(learned: {v2_fixed.learn_temperature})")
assert all(getattr(v1, f) == getattr(v2_fixed, f) for f in shared)
assert v1.alpha == v2_fixed.init_alpha == 0.2 and not v1.learn_alpha and not v2_fixed.learn_temperature

# %%
ablations = {"SAC (ch06-twin-q)": (plan.results("ch06-twin-q"), 100_000),
             "SAC (chapter 5)": (results["ch05-robots-100k"], 100_000),
             "fixed alpha 0.2": (results["ch06-fixed-alpha-0.2"], 100_000),
             "fixed alpha 0.05": (results["ch06-fixed-alpha-0.05"], 100_000),
             "one critic": (results["ch06-single-q"], 100_000),
             "target entropy -1.5": (results["ch06-target-entropy-half"], 100_000),
             "target entropy -6": (results["ch06-target-entropy-double"], 100_000),
             "SAC v1 (V, alpha 0.2)": (results["ch06-sac-v1-100k"], 100_000)}
print(method_table(ablations, ["Hopper-v5"]))
print()
sac_hopper = method_statistics(ablations, "Hopper-v5")["SAC (chapter 5)"]
assert sac_hopper.best - sac_hopper.worst > 0.5 * sac_hopper.median  # "far apart", as the prose says
for sentence in against_sac(ablations, ["Hopper-v5"], reference="SAC (ch06-twin-q)"):
    print(sentence)
v_only = method_statistics(ablations, "Hopper-v5")
print("\nThe value network alone, Hopper-v5: "
      + rank_comparison("fixed alpha 0.2", v_only["fixed alpha 0.2"], "SAC v1 (V, alpha 0.2)", v_only["SAC v1 (V, alpha 0.2)"]))
plot_robots(ablations, ["Hopper-v5"], "Hopper-v5 ablations, 100k steps", xmax=100_000);

# %% [markdown]
# ## Twin against single Q: the overestimation, measured
#
# Chapter 4 measured in a toy model how a single critic that is maximised over overestimates, and how much of that the
# minimum of two removes. On a robot the questions are how large the bias is, and whether the ablation's returns
# follow it. `softac.diagnostics` measures it along episodes of the policy the critic estimates (for SAC its
# stochastic policy), comparing the critic's value at each visited state and action with what that value should be.
# SAC's critic is a *soft* Q-function: the fixed point of eq. (soft-q-target) for the current policy and temperature is
# the expected discounted reward plus the entropy bonus of every *later* action (none for the action it is given, none
# after a termination). Unrolling the target $r_t + \gamma\,(Q(s_{t+1}, a_{t+1}) - \alpha\log\pi(a_{t+1} \mid
# s_{t+1}))$ step by step shows it: the first bonus is that of $a_{t+1}$, discounted once, and a terminated transition
# bootstraps neither a value nor a bonus,
#
# $$ Q^\pi(s_t, a_t) = \mathbb E\Big[r_t + \sum_{k \ge 1} \gamma^k \big(r_{t+k} - \alpha \log\pi(a_{t+k} \mid s_{t+k})\big)\Big], \tag{soft-mc-return} $$
#
# with $\log\pi$ in chapter 4's normalised units and $\alpha$ the temperature at the time of the measurement. One
# episode's sum inside the expectation is the soft Monte-Carlo return $G^{\mathrm{soft}}_t$; its plain part $G_t =
# \sum_k \gamma^k r_{t+k}$ is reported beside it. The bias is the mean, over the visited states, of
#
# $$ b_t = \min_j Q_{\theta_j}(s_t, a_t) - G^{\mathrm{soft}}_t, \tag{overestimation} $$
#
# the critic as the actor uses it (a single critic: itself; each member's mean is reported too). The mean of $b_t$
# estimates the critic's mean error over the states and actions the policy visits, because $G^{\mathrm{soft}}_t$ of a
# terminated episode is an unbiased sample of $Q^\pi(s_t, a_t)$ for the policy and temperature at the measurement,
# provided that whether state $t$ is counted does not depend on what happens after it (below). That
# error is not only the overestimation of maximising over a noisy critic: a critic that lags behind a policy that is
# still improving carries the lag too, in both arms of the comparison. A time limit cuts the sum (training bootstraps
# there, so $Q^\pi$ has no horizon): a state $T - t$ steps before the cut misses the tail $\gamma^{T-t} V(s_T)$, with
# $V(s_T) = \mathbb E[Q^\pi(s_T, a) - \alpha\log\pi(a \mid s_T)]$ the soft value there, and that is more than 1% of
# $V(s_T)$ unless $T - t \ge H = \lceil \log 0.01 / \log\gamma \rceil$, which is 459 at $\gamma = 0.99$. So the
# measurement counts, in *every* episode, only the states at least $H$ steps before the time limit: the first 542 of
# Hopper's 1,000 (both numbers are computed in Experiment 6). A terminated episode's later returns are complete, but
# counting them only when the episode terminated would pick, among the late states, those whose futures went badly
# (the episode that survives is cut and loses them): the returns would be biased low and the bias high. For a perfect
# critic, reward 1 a step and a termination hazard of 0.1% a step, 1,500 simulated episodes of Hopper's limit
# (`tests/test_diagnostics.py`) measure $+2.7\%$ of $Q$ with that selection and $-0.1\%$ with the rule used here (the
# test asserts above 1.5%, and within 1% of zero). What remains is the tail: it caps how far above zero a perfect
# critic's bias can be measured at $0.01\,V(s_T)$.
#
# Every evaluation of `ch06-single-q` and `ch06-twin-q` (every 5k steps) adds 10 such episodes on the evaluation's
# environment, reset with seeds of their own, with the sampling noise drawn inside a fork of torch's generator, seeded
# for the measurement, so the training's environment and random stream are untouched: `tests/test_diagnostics.py`
# trains a run with and without the measurement and compares the weights bit for bit (and shows that a measurement
# which reseeds the generator without restoring it fails that comparison). The twin-critic side is three new runs
# of SAC as it is, not chapter 5's: those runs' rows lack the columns, and their critics were not kept.
# `ch06-twin-q` was trained before the counting rule above replaced an earlier one, which counted every state of a
# terminated episode; each run's metadata says which rule it was measured under (printed below). The two rules agree
# whenever no measured episode lasts beyond 541 steps, and `benchmarks/remeasure_overestimation.py` repeats a run's
# measurement from its checkpoint under both: at 100k it gave every `ch06-twin-q` seed's published bias under both
# rules alike (its episodes there lasted 142 to 315 steps; a one-off check, not rerun by this chapter). Earlier
# evaluations of a twin-critic seed may differ from today's rule where one of its episodes was longer; where they
# differ, the earlier rule counts the late states of terminated episodes, whose returns are biased low, so it reads
# the bias high (the test above). The twin seeds' late means below (80k to 100k) are therefore, if anything, too
# high, which makes "one critic above two" the conservative reading. The first two evaluations of `ch06-single-q`
# (5k and 10k steps) were also made under the earlier rule, by a worker started before the change, with episodes of
# at most about 90 steps on average (19 to 23 at 5k, 88 to 93 at 10k: its rows' `mc_states` over 10 episodes); its
# metadata names the rule of its later evaluations. The code, line for line:

# %%
for piece in [discounted_returns, counted_states, overestimation_from, overestimation]:
    print(inspect.getsource(piece))

# %% [markdown]
# ### Experiment 6: the measurement on a hand case, and on a critic that is wrong by a known amount
#
# Episode A terminates after 3 steps with rewards $1, 2, 3$, and its actions have $\log\pi = -50, -20, -40$; at
# $\gamma = 0.5$ and $\alpha = 0.2$ the bonuses $-\alpha\log\pi$ are $10, 4, 8$. By hand, eq. (soft-mc-return):
# $G^{\mathrm{soft}}_2 = 3$, $G^{\mathrm{soft}}_1 = 2 + 0.5\,(8 + 3) = 7.5$, $G^{\mathrm{soft}}_0 = 1 + 0.5\,(4 + 7.5) =
# 6.75$, where counting the first action's bonus as well would give 16.75. Episode B is cut by the time limit of 6
# steps after 6 steps of reward 1 and $\log\pi = 0$; with a tail tolerance of 0.1, $H = \lceil \log 0.1 / \log 0.5
# \rceil = 4$, so only its first three states count; episode A keeps all three of its own, each at least 4 steps before
# the limit. **Claims:** `overestimation_from` gives these soft returns and counts these 6 states; whether a state
# counts does not depend on how its episode went on (an episode that terminated after 5 steps counts the same first
# three states as the cut one, and not its last two, although their returns are complete); two critics that differ
# from the soft returns by $+c$ and by $+c + 1$ give a bias of exactly $c$ (the minimum is the first); and the bias
# measured against the plain return instead is not $c$.

# %%
hand_gamma, hand_alpha, tolerance = 0.5, 0.2, 0.1
episode_a = Episode(np.zeros((3, 1)), np.zeros((3, 1)), np.array([1.0, 2.0, 3.0]), np.array([-50.0, -20.0, -40.0]),
                    terminated=True, truncated=False)
episode_b = Episode(np.zeros((6, 1)), np.zeros((6, 1)), np.ones(6), np.zeros(6), terminated=False, truncated=True)
soft_a = discounted_returns(episode_a.rewards, hand_gamma, -hand_alpha * episode_a.log_pi)
HAND_LIMIT = 6
kept_b = counted_states(6, time_limit=HAND_LIMIT, cut=True, gamma=hand_gamma, tail_tolerance=tolerance)
kept_terminated = counted_states(5, time_limit=HAND_LIMIT, cut=False, gamma=hand_gamma, tail_tolerance=tolerance)
print("soft returns of episode A:", soft_a.tolist(), "| states of episode B counted:", kept_b.astype(int).tolist(),
      "| of an episode terminated after 5 steps:", kept_terminated.astype(int).tolist(),
      f"(H = {tail_horizon(hand_gamma, tolerance)})")
assert soft_a.tolist() == [6.75, 7.5, 3.0] and kept_b.tolist() == [True] * 3 + [False] * 3
assert kept_terminated.tolist() == [True] * 3 + [False] * 2  # the rule does not look at the episode's end
hopper_counted = counted_states(1000, time_limit=1000, cut=True, gamma=0.99).sum()  # Hopper's limit, gamma = 0.99
print(f"at gamma = 0.99: H = {tail_horizon(0.99)}, so a 1,000-step episode cut by the time limit counts its first "
      f"{hopper_counted} states")
assert tail_horizon(0.99) == 459 and hopper_counted == 542  # the numbers in the prose above
c = 2.0
true_soft = [soft_a, discounted_returns(episode_b.rewards, hand_gamma)]  # episode B: log pi = 0, so soft = plain
biased = [np.stack([g + c, g + c + 1.0]) for g in true_soft]
measured = overestimation_from([episode_a, episode_b], biased, hand_gamma, hand_alpha, tolerance, HAND_LIMIT)
print(f"a critic wrong by +{c}: bias {measured.bias:.6f} over {measured.n_states} states; against the plain return "
      f"instead: {measured.q_estimate - measured.mc_return:.4f}")
assert measured.n_states == 6 and math.isclose(measured.bias, c)
assert not math.isclose(measured.q_estimate - measured.mc_return, c, abs_tol=0.1)

# %% [markdown]
# ### The experiment: one critic against two on Hopper-v5
#
# **What would count as evidence.** That the minimum of two critics removes an overestimation that one critic has:
# every `ch06-single-q` seed's bias at 100k above every `ch06-twin-q` seed's (three seeds each: $p = 0.10$ at best,
# as above), and every single-critic seed's bias above zero, averaged over its last five evaluations (80k to 100k;
# one evaluation's sign is too noisy to carry it: a seed's bias can swing by tens between two evaluations). That a
# bias costs return needs more: every single-critic seed's return at 100k below every twin's. The cell compares the
# two arms' returns too (the same code, run for run, as in the ablation table above). The Beta policy's runs (its
# own section, below) measure the bias of their twin critics the same way; their row is printed beside the two
# arms, and is not part of the criterion.

# %%
OVERESTIMATION = {"two critics (min)": "ch06-twin-q", "one critic": "ch06-single-q"}
MEASURED = {**OVERESTIMATION, "two critics, Beta policy": "ch06-sac-beta-100k"}  # the Beta's row: beside, not tested
RULES = {"not within the tail horizon of a truncation": "the earlier rule (every state of a terminated episode)",
         "before the time limit, in every episode": "today's rule (t <= T - H in every episode)"}
for name in MEASURED.values():
    print(experiment_state(plan, name).note())
    for env_id, run_ in plan.results(name).items():
        described = [meta.get("diagnostics", {}).get("measure_overestimation", "") for meta in run_["meta"]]
        rules = sorted({rule for text in described for phrase, rule in RULES.items() if phrase in text})
        print(f"  measured under {' and '.join(rules) or 'a rule its metadata does not name'}, seeds {run_['seeds']}")
bias_rows = {label: plan.rows(name) for label, name in MEASURED.items()}
print(f"\n{'Hopper-v5 at 100k':<26} {'seeds':>5} {'critic Q':>16} {'soft MC return':>16} {'plain MC return':>16} "
      f"{'bias: IQM [95% CI]':>26}")
bias_stats = {}
for label, rows in bias_rows.items():
    by_column = {column: column_statistics(rows, column, "Hopper-v5", 100_000)
                 for column in ("q_estimate", "soft_mc_return", "mc_return", "bias")}
    bias_stats[label] = by_column["bias"]
    if by_column["bias"] is None:
        print(f"{label:<26} {'-':>5} {'not run yet':>16}")
        continue
    print(f"{label:<26} {by_column['bias'].n_seeds:>5} " + " ".join(f"{by_column[c].iqm:>16,.1f}" for c in
          ("q_estimate", "soft_mc_return", "mc_return")) + f" {iqm_cell(by_column['bias'], digits=1):>26}")
print("\n" + rank_comparison("two critics (min)", bias_stats["two critics (min)"], "one critic",
                             bias_stats["one critic"], above="had a bias above"))
LATE = (80_000, 100_000)  # one evaluation's bias is noisy (it can swing by tens between two): its sign over five
for label, rows in bias_rows.items():
    table = column_by_seed(rows, "bias", "Hopper-v5")
    if table is None:
        continue
    window = (table["steps"] >= LATE[0]) & (table["steps"] <= LATE[1])
    complete = [i for i, seed_values in enumerate(table["values"][:, window]) if window.sum() == 5
                and np.isfinite(seed_values).all()]
    if not complete:
        print(f"{label}: no seed has all five evaluations from {LATE[0]:,} to {LATE[1]:,} yet")
        continue
    late_means = table["values"][complete][:, window].mean(axis=1)
    above = int((late_means > 0).sum())
    print(f"{label}: {above} of {len(complete)} seeds with a mean bias above zero over the five evaluations from "
          f"{LATE[0] // 1000}k to {LATE[1] // 1000}k ({', '.join(f'{m:+.1f}' for m in late_means)}; "
          f"{'every one: a measured overestimation' if above == len(complete) else 'not every one'})")
critic_returns = {label: (plan.results(name), 100_000) for label, name in OVERESTIMATION.items()}
returns_stats = method_statistics(critic_returns, "Hopper-v5")
print("Their returns: " + rank_comparison("two critics (min)", returns_stats["two critics (min)"], "one critic",
                                          returns_stats["one critic"]))

fig, axes = plt.subplots(1, 2, figsize=(11, 3.6))
for label, rows in bias_rows.items():
    for ax, column in zip(axes, ("bias", "q_estimate")):
        table = column_by_seed(rows, column, "Hopper-v5")
        if table is not None:
            plot_learning_curves(ax, table["steps"], table["values"], label=f"{label}, seeds {table['seeds']}")
    soft = column_by_seed(rows, "soft_mc_return", "Hopper-v5")
    if soft is not None:
        axes[1].plot(soft["steps"], np.nanmean(soft["values"], axis=0), ls=":", label=f"{label}: soft MC return")
axes[0].axhline(0, color="gray", lw=0.6)
axes[0].set(title="eq. (overestimation): critic minus soft return", xlabel="environment step", ylabel="bias")
axes[1].set(title="the critic's estimate and the soft return", xlabel="environment step", ylabel="value")
for ax in axes:
    if ax.get_legend_handles_labels()[0]:
        ax.legend(fontsize=7)
    else:
        ax.text(0.5, 0.5, "no committed results yet", ha="center", transform=ax.transAxes)
plt.tight_layout()
plt.show()

# %% [markdown]
# ## Deterministic against stochastic evaluation
#
# Every learner here is evaluated with its deterministic action, for SAC $c + \sigma_a \odot \tanh(\mu_\phi(s))$: the
# median of each coordinate of the policy's action, not a sample of it (for the Beta policy below: its mean). SAC
# optimises the stochastic policy (eq. (policy-loss)), and its critic is fitted to that policy's actions, so it is not
# obvious which of the two returns more: removing the exploration noise may keep a robot upright that sampled actions
# would tip over, or may take it to actions the critic never saw. `ch06-twin-q` (SAC as it is, on Hopper-v5, whose
# episodes end when it falls) and `ch06-sac-beta-100k` (below) evaluate both ways at every evaluation: the 10
# deterministic episodes, and 10 episodes with sampled actions from the *same* initial states (the same environment
# seeds), with sampling noise of their own. The stochastic return is the plain return, without the entropy bonus.
# **What would count as evidence:** every seed's deterministic return above its stochastic one (or every seed's
# below). Because the two are paired per seed, the test is a sign test: with three seeds all of one sign it gives
# $p = 2 \cdot (1/2)^3 = 0.25$, two-sided, so three seeds can show no more than a tendency.

# %%
def paired_evaluations(name: str, env_id: str, step: int) -> dict | None:
    """Per seed at ``step``: the deterministic and the stochastic mean return of one experiment's evaluation rows."""
    rows = plan.rows(name)
    deterministic, stochastic = (column_by_seed(rows, c, env_id) for c in ("return_mean", "return_stochastic_mean"))
    if stochastic is None or step not in stochastic["steps"]:
        return None
    pairs = {}
    for seed in stochastic["seeds"]:
        d = deterministic["values"][deterministic["seeds"].index(seed), np.searchsorted(deterministic["steps"], step)]
        s = stochastic["values"][stochastic["seeds"].index(seed), np.searchsorted(stochastic["steps"], step)]
        if np.isfinite(d) and np.isfinite(s):
            pairs[seed] = (float(d), float(s))
    return pairs or None


print(f"sign test, three seeds all of one sign: two-sided p = {2 * 0.5**3:.2f}")
for name, label in (("ch06-twin-q", "SAC (tanh-Gaussian)"), ("ch06-sac-beta-100k", "SAC with a Beta policy")):
    print(experiment_state(plan, name).note())
    rows = plan.rows(name)
    for column, how in (("return_mean", "deterministic"), ("return_stochastic_mean", "stochastic")):
        stats_ = column_statistics(rows, column, "Hopper-v5", 100_000)
        print(f"  {label}, {how:>13}: " + (f"IQM [95% CI] {iqm_cell(stats_)} over {stats_.n_seeds} seeds" if stats_
                                           else "not run yet"))
    pairs = paired_evaluations(name, "Hopper-v5", 100_000)
    if pairs:
        differences = {seed: d - s for seed, (d, s) in pairs.items()}
        signs = {np.sign(v) for v in differences.values()}
        print(f"  deterministic minus stochastic, per seed: {', '.join(f'seed {k}: {v:+,.0f}' for k, v in differences.items())}"
              + (f"; all of one sign over {len(pairs)} seeds (sign test p = {2 * 0.5 ** len(pairs):.2f})"
                 if len(signs) == 1 and 0 not in signs else "; not all of one sign: these seeds do not order the two"))

fig, axes = plt.subplots(1, 2, figsize=(11, 3.6))
for ax, (name, label) in zip(axes, (("ch06-twin-q", "SAC (tanh-Gaussian)"), ("ch06-sac-beta-100k", "SAC, Beta policy"))):
    rows = plan.rows(name)
    for column, how in (("return_mean", "deterministic"), ("return_stochastic_mean", "sampled actions")):
        table = column_by_seed(rows, column, "Hopper-v5")
        if table is not None:
            plot_learning_curves(ax, table["steps"], table["values"], label=f"{how}, seeds {table['seeds']}")
    ax.set(title=f"{label}, Hopper-v5", xlabel="environment step", ylabel="return")
    if ax.get_legend_handles_labels()[0]:
        ax.legend(fontsize=7)
    else:
        ax.text(0.5, 0.5, "no committed results yet", ha="center", transform=ax.transAxes)
plt.tight_layout()
plt.show()

# %% [markdown]
# Chapter 5's exported Hopper-v5 actors give a look at a later stage of training than the runs above: they were
# trained to 300k steps (each actor's metadata says so, printed below), three seeds, and the cell evaluates each with
# `softac.train.evaluate` and `softac.diagnostics.evaluate_stochastic` from the same initial states. Three actors at
# one stage are three seeds, and the look claims nothing beyond them.

# %%
look_episodes = 2 if QUICK else 10
actors = sorted((plan.results_root / "mujoco").glob("Hopper-v5_seed*_actor.pt"))
hopper = make_env("Hopper-v5")
look_differences = []  # deterministic minus sampled, per actor
for path in actors:
    trained_for = json.loads(path.with_name(path.name.replace("_actor.pt", ".json")).read_text())["steps_done"]
    actor = SAC.load_actor(path)
    deterministic_returns = evaluate(actor, hopper, look_episodes, seed=123)
    sampled_returns = evaluate_stochastic(actor, hopper, look_episodes, seed=123, noise_seed=7)
    print(f"{path.name} ({trained_for:,} steps): {look_episodes} episodes from the same initial states: deterministic "
          f"{deterministic_returns.mean():,.0f} (worst {deterministic_returns.min():,.0f}), sampled actions "
          f"{sampled_returns.mean():,.0f} (worst {sampled_returns.min():,.0f}); deterministic minus sampled "
          f"{deterministic_returns.mean() - sampled_returns.mean():+,.0f}")
    look_differences.append(deterministic_returns.mean() - sampled_returns.mean())
if not actors:
    print("no exported Hopper-v5 actor is committed: nothing to look at")

# %% [markdown]
# ## The policy family: a Beta policy against the tanh-Gaussian
#
# The squashed Gaussian is one way to put a distribution on the box; a critique of SAC (seed 001 among the book's
# sources) suggests that bounded actions may suit the Beta distribution better, which lives on an interval and "has
# been shown to converge faster" for a policy gradient learner (Chou et al. 2017). `softac.beta.SACBeta` is SAC with
# that one piece changed. Per action dimension its actor outputs two concentrations,
#
# $$ \alpha(s) = 1 + \operatorname{softplus}(h_\alpha(s)), \quad \beta(s) = 1 + \operatorname{softplus}(h_\beta(s)), \tag{beta-concentrations} $$
#
# both above 1, so that each density is unimodal and vanishes at both ends (Chou et al.'s choice). A sample
# $x \sim \mathrm{Beta}(\alpha, \beta)$ on $(0, 1)$ becomes the normalised action $y = 2x - 1$ and the environment's
# $a = c + \sigma_a \odot y$, as for the tanh-Gaussian. In the normalised units of every $\log\pi$ in SAC (chapter 4),
# with the Jacobian $dy/dx = 2$ of each coordinate,
#
# $$ \log\pi(y \mid s) = \sum_i \Big[(\alpha_i - 1)\log x_i + (\beta_i - 1)\log(1 - x_i) - \log B(\alpha_i, \beta_i) - \log 2\Big], \tag{beta-log-prob} $$
#
# $$ \mathcal H[y] = \sum_i \Big[\log B(\alpha_i, \beta_i) - (\alpha_i - 1)\psi(\alpha_i) - (\beta_i - 1)\psi(\beta_i) + (\alpha_i + \beta_i - 2)\psi(\alpha_i + \beta_i) + \log 2\Big], \tag{beta-entropy} $$
#
# with $B$ the Beta function and $\psi$ the digamma function. Sampling is reparameterised: `torch.distributions.Beta`'s
# `rsample` differentiates the sample with respect to the concentrations implicitly, by the derivative of its CDF
# $F$ at the sample, $\partial x / \partial \alpha = -(\partial F / \partial \alpha) / p(x)$, which torch evaluates by a
# numerical approximation (Jankowiak & Obermeyer 2018; Figurnov et al. 2018), so the actor's gradient flows through
# the action as eq. (reparameterisation) does for the Gaussian. The deterministic action is the mean, $x = \alpha / (\alpha + \beta)$. Everything else is SAC's: its `update` is inherited as it is,
# and the losses call the Beta's `policy`. The target entropy stays $-\dim\mathcal A$, in the same units: both
# $\log\pi$ are densities of the same $y$ on $[-1, 1]^{\dim\mathcal A}$, so an entropy there is a property of the
# action's distribution, not of the family that produced it. No distribution on the box has more than
# $\dim\mathcal A \log 2$ (the uniform one); the Beta approaches it as $\alpha, \beta \to 1$, while the tanh-Gaussian's
# largest is about 0.68 per dimension (Experiment 7). The temperature holds the *mean* $-\log\pi$ over the states
# of a batch at the target, not the entropy at each state, for either family.

# %%
for piece in [beta_concentrations, beta_log_prob, beta_entropy, SACBeta.policy]:
    print(inspect.getsource(piece))
print(defaults_with_sources(SACBetaConfig))

# %% [markdown]
# ### Experiment 7: the Beta's density and entropy against SciPy, and what each family can do near the bounds
#
# **Claims.** (a) eq. (beta-log-prob) at samples of `SACBeta.policy` equals SciPy's Beta density moved to $[-1, 1]$
# (`loc = -1, scale = 2`), and eq. (beta-entropy) equals SciPy's entropy of it. (b) An entropy bounds both families
# alike: for every mean action $m \in [0, 0.98]$ (normalised, one dimension) the largest entropy a tanh-Gaussian with
# that mean can have and the largest a Beta with concentrations above 1 can have differ by less than 0.1 nats (at
# $m = 0$: about 0.68 against $\log 2 \approx 0.693$); and for both it is below the target $-1$ at every $m \ge 0.9$
# of the grid: at a state where the policy's entropy is $-1$ per dimension, its mean action cannot lie within 10% of
# the bound, in either family. (c) They differ in shape. At the same mean (0.8) and entropy ($-1$), the Beta puts
# more than 100 times the tanh-Gaussian's probability within 0.01 of the bound: its tail there is polynomial,
# $(1 - x)^{\beta - 1}$, the tanh-Gaussian's is Gaussian in $\operatorname{atanh} y$. And a tanh-Gaussian can have
# a density that *rises* towards both bounds (a wide $\sigma$: mean 0, entropy 0.3 is reached by $\sigma \approx 0.37$
# and by $\sigma \approx 1.66$), which a Beta with both concentrations above 1 cannot. The tanh-Gaussian's mean and
# entropy are computed by Gauss-Hermite quadrature, $\mathcal H[y] = \mathcal H[u] + \mathbb E[\log(1 - \tanh^2 u)]$,
# with softac's own `log_one_minus_tanh_sq`.

# %%
beta_agent = SACBeta(3, [-1.0, 0.0], [1.0, 4.0], SACBetaConfig(hidden=(16, 16)), seed=0)
sample_obs = torch.randn(200, 3, generator=torch.Generator().manual_seed(0))
with torch.no_grad():
    sampled_action, sampled_log_pi = beta_agent.policy(sample_obs)
    concentration_a, concentration_b = (t.double().numpy() for t in beta_agent.actor(sample_obs))
normalised = ((sampled_action - beta_agent.center) / beta_agent.scale).double().numpy()
scipy_log_pi = beta_dist(concentration_a, concentration_b, loc=-1, scale=2).logpdf(normalised).sum(-1)
scipy_entropy = beta_dist(concentration_a, concentration_b, loc=-1, scale=2).entropy().sum(-1)
ours_entropy = beta_entropy(torch.as_tensor(concentration_a), torch.as_tensor(concentration_b)).numpy()
print(f"(a) log pi: largest gap to SciPy {np.abs(sampled_log_pi.numpy() - scipy_log_pi).max():.1e}; "
      f"entropy: {np.abs(ours_entropy - scipy_entropy).max():.1e}")
assert np.allclose(sampled_log_pi.numpy(), scipy_log_pi, atol=1e-3) and np.allclose(ours_entropy, scipy_entropy, atol=1e-9)

NODES, WEIGHTS = np.polynomial.hermite_e.hermegauss(200)  # nodes and weights for E[f(u)], u ~ N(0, 1)
WEIGHTS = WEIGHTS / WEIGHTS.sum()


def tanh_gaussian_mean_entropy(mu: float, sigma: float) -> tuple[float, float]:
    """E[y] and H[y] of y = tanh(u), u ~ N(mu, sigma^2): H[y] = H[u] + E[log(1 - tanh(u)^2)], by quadrature."""
    u = mu + sigma * NODES
    log_jacobian = log_one_minus_tanh_sq(torch.as_tensor(u)).numpy()
    return float(WEIGHTS @ np.tanh(u)), 0.5 * math.log(2 * math.pi * math.e * sigma**2) + float(WEIGHTS @ log_jacobian)


def beta_mean_entropy(a: float, b: float) -> tuple[float, float]:
    """E[y] and H[y] of y = 2x - 1, x ~ Beta(a, b): the closed forms, eq. (beta-entropy) by softac.beta."""
    entropy = beta_entropy(torch.tensor([[a]], dtype=torch.float64), torch.tensor([[b]], dtype=torch.float64)).item()
    return 2 * a / (a + b) - 1, entropy


def tanh_gaussian_with_mean(mean: float, sigma: float) -> float:
    return optimize.brentq(lambda mu: tanh_gaussian_mean_entropy(mu, sigma)[0] - mean, -40, 40)


def beta_with_mean(mean: float, kappa: float) -> tuple[float, float]:
    """The Beta of total concentration kappa = a + b with mean action ``mean``."""
    x = (mean + 1) / 2
    return x * kappa, (1 - x) * kappa


SIGMAS = np.exp(np.linspace(-4, 2.5, 131))


def kappas(mean: float) -> np.ndarray:
    """Total concentrations at which both a and b are at least 1, from the smallest upwards."""
    return np.exp(np.linspace(1e-9, 6, 200)) / min((mean + 1) / 2, (1 - mean) / 2)


def widest(mean: float) -> tuple[float, float]:
    """The largest entropy of a tanh-Gaussian and of a Beta (a, b >= 1) with this mean action."""
    gaussian = max(tanh_gaussian_mean_entropy(tanh_gaussian_with_mean(mean, s), s)[1] for s in SIGMAS)
    return gaussian, max(beta_mean_entropy(*beta_with_mean(mean, k))[1] for k in kappas(mean))


means = np.linspace(0, 0.98, 8 if QUICK else 25)
widest_pairs = np.array([widest(m) for m in means])
at_0_8, at_0_9 = widest(0.8), widest(0.9)
print(f"(b) largest entropy at a given mean, tanh-Gaussian minus Beta: at most "
      f"{np.abs(widest_pairs[:, 0] - widest_pairs[:, 1]).max():.3f} nats over {len(means)} means in [0, 0.98]; at mean "
      f"0.8: {at_0_8[0]:.3f} and {at_0_8[1]:.3f}; at mean 0.9: {at_0_9[0]:.3f} and {at_0_9[1]:.3f}")
at_0 = widest_pairs[0]  # means[0] = 0
print(f"    at mean 0: tanh-Gaussian {at_0[0]:.3f}, Beta {at_0[1]:.3f}, log 2 = {math.log(2):.3f}")
assert np.abs(widest_pairs[:, 0] - widest_pairs[:, 1]).max() < 0.1
assert round(at_0[0], 2) == 0.68 < math.log(2) and math.isclose(at_0[1], math.log(2), abs_tol=1e-6)
assert max(at_0_9) < -1 < min(at_0_8) and widest_pairs[means >= 0.9].max() < -1

mean_action, entropy_target = 0.8, -1.0
along = [tanh_gaussian_mean_entropy(tanh_gaussian_with_mean(mean_action, s), s)[1] for s in SIGMAS]
sigma_match = optimize.brentq(lambda s: tanh_gaussian_mean_entropy(tanh_gaussian_with_mean(mean_action, s), s)[1]
                              - entropy_target, SIGMAS[0], SIGMAS[int(np.argmax(along))])
mu_match = tanh_gaussian_with_mean(mean_action, sigma_match)
kappa_match = optimize.brentq(lambda k: beta_mean_entropy(*beta_with_mean(mean_action, k))[1] - entropy_target,
                              kappas(mean_action)[0], kappas(mean_action)[-1])
a_match, b_match = beta_with_mean(mean_action, kappa_match)
outer_gaussian = norm.sf(math.atanh(0.99), mu_match, sigma_match)  # P(y > 0.99)
outer_beta = beta_dist(a_match, b_match).sf((0.99 + 1) / 2)
print(f"(c) mean {mean_action}, entropy {entropy_target}: tanh-Gaussian mu = {mu_match:.3f}, sigma = {sigma_match:.3f}; "
      f"Beta({a_match:.2f}, {b_match:.2f}). P(y > 0.99): {outer_gaussian:.1e} against {outer_beta:.1e}")
assert outer_beta > 100 * outer_gaussian

at_zero = [tanh_gaussian_mean_entropy(0.0, s)[1] for s in SIGMAS]
widest_sigma = SIGMAS[int(np.argmax(at_zero))]
narrow, wide = (optimize.brentq(lambda s: tanh_gaussian_mean_entropy(0.0, s)[1] - 0.3, lo, hi)
                for lo, hi in ((SIGMAS[0], widest_sigma), (widest_sigma, SIGMAS[-1])))
symmetric = optimize.brentq(lambda k: beta_mean_entropy(k / 2, k / 2)[1] - 0.3, 2.0, 1000.0) / 2
tanh_gaussian_density = lambda y, mu, s: norm.pdf(np.arctanh(y), mu, s) / (1 - y**2)  # noqa: E731
print(f"    mean 0, entropy 0.3: sigma = {narrow:.2f} or {wide:.2f}; Beta({symmetric:.2f}, {symmetric:.2f}). Density at "
      f"y = 0 and y = 0.999: wide tanh-Gaussian {tanh_gaussian_density(0.0, 0, wide):.2f}, "
      f"{tanh_gaussian_density(0.999, 0, wide):.2f}")
assert tanh_gaussian_density(0.999, 0, wide) > tanh_gaussian_density(0.0, 0, wide) and symmetric > 1
assert (round(narrow, 2), round(wide, 2)) == (0.37, 1.66)  # the sigmas the prose names

fig, axes = plt.subplots(1, 3, figsize=(14, 3.5))
axes[0].plot(means, widest_pairs[:, 0], label="tanh-Gaussian")
axes[0].plot(means, widest_pairs[:, 1], "--", label=r"Beta, $\alpha, \beta > 1$")
axes[0].axhline(-1, color="gray", lw=0.6, label=r"target entropy $-\dim\mathcal{A}$ (one dimension)")
axes[0].set(xlabel="mean action (normalised)", ylabel="largest entropy", title="(b) the most spread at a given mean")
y_grid = np.linspace(-0.999, 0.999, 801)
axes[1].plot(y_grid, tanh_gaussian_density(y_grid, mu_match, sigma_match), label="tanh-Gaussian")
axes[1].plot(y_grid, beta_dist(a_match, b_match, loc=-1, scale=2).pdf(y_grid), "--", label="Beta")
axes[1].set(xlabel="y", ylabel="density", yscale="log", ylim=(1e-6, 10),
            title=f"(c) mean {mean_action}, entropy {entropy_target}")
for s, style in ((narrow, "-"), (wide, "-")):
    axes[2].plot(y_grid, tanh_gaussian_density(y_grid, 0.0, s), style, label=f"tanh-Gaussian, sigma {s:.2f}")
axes[2].plot(y_grid, beta_dist(symmetric, symmetric, loc=-1, scale=2).pdf(y_grid), "--", label="Beta")
axes[2].set(xlabel="y", ylabel="density", ylim=(0, 3), title="(c) mean 0, entropy 0.3")
for ax in axes:
    ax.legend(fontsize=7)
plt.tight_layout()
plt.show()

# %% [markdown]
# So the Beta does not keep actions away from the bounds; at the mean and entropy tested (0.8 and $-1$ nats) it
# reaches closer to them than the tanh-Gaussian does. What it cannot do is put its mass at both ends at once.
# Whether either matters on a robot is what the runs measure. The learning test (`tests/test_beta.py`) trains it on
# Pendulum-v1 for one seed for 8,000 steps with 64x64 networks, a learning rate of $10^{-3}$ and 1,000 random steps
# (TD3's learning-test settings), and
# requires more than the baselines' tests do: a best evaluation of at least -200 (theirs: -250) and a mean of the
# last three of at least -350 (theirs: the last two), from a first evaluation below -1000. So the Beta policy can learn with
# SAC's update; whether it learns as well as the tanh-Gaussian is not measured by the test (its docstring records one
# comparison on Pendulum, made when it was written and not rerun by this chapter), but by the experiment below.
#
# **The experiment** (`ch06-sac-beta-100k`): three seeds on Hopper-v5 at 100k steps, beside chapter 5's tanh-Gaussian
# SAC and the three `ch06-twin-q` seeds (the same SAC, by today's code). **What would count as evidence:** every Beta
# seed above (or below) every seed of both tanh-Gaussian sets.

# %%
family = {"SAC, tanh-Gaussian (chapter 5)": (results["ch05-robots-100k"], 100_000),
          "SAC, tanh-Gaussian (ch06-twin-q)": (plan.results("ch06-twin-q"), 100_000),
          "SAC, Beta policy": (plan.results("ch06-sac-beta-100k"), 100_000)}
print(experiment_state(plan, "ch06-sac-beta-100k").note())
print(method_table(family, ["Hopper-v5"]))
for sentence in against_sac(family, ["Hopper-v5"], reference="SAC, tanh-Gaussian (chapter 5)"):
    print(sentence)
family_stats = method_statistics(family, "Hopper-v5")
print("Hopper-v5, SAC, Beta policy against SAC, tanh-Gaussian (ch06-twin-q): "
      + rank_comparison("SAC, tanh-Gaussian (ch06-twin-q)", family_stats["SAC, tanh-Gaussian (ch06-twin-q)"],
                        "SAC, Beta policy", family_stats["SAC, Beta policy"]))
beta_stats, gaussian_sets = family_stats["SAC, Beta policy"], [family_stats[k] for k in family if "tanh" in k]
if beta_stats is None or beta_stats.n_seeds < 3:
    print(f"the criterion (every Beta seed above, or below, every seed of both tanh-Gaussian sets) waits for the "
          f"Beta's three seeds ({0 if beta_stats is None else beta_stats.n_seeds} committed at 100k)")
else:
    above = all(beta_stats.worst > g.best for g in gaussian_sets)
    below = all(beta_stats.best < g.worst for g in gaussian_sets)
    print("the criterion, every Beta seed above (or below) every seed of both tanh-Gaussian sets: "
          + ("met, the Beta above" if above else "met, the Beta below" if below else
             f"not met (Beta {', '.join(f'{r:,.0f}' for r in beta_stats.returns)}; tanh-Gaussian "
             f"{' and '.join(', '.join(f'{r:,.0f}' for r in g.returns) for g in gaussian_sets)}): the three seeds do "
             f"not tell the two families apart on Hopper-v5 at 100k"))
plot_robots(family, ["Hopper-v5"], "The policy family on Hopper-v5, 100k steps", xmax=100_000);

# %% [markdown]
# ## Robustness to the learning rate
#
# The SAC papers, and the critique among the book's sources, say that DDPG-style learners are brittle to their
# hyperparameters and that SAC is less so. The plan puts this to a small test: SAC and TD3 on Pendulum-v1 with one
# learning rate for every network (and for SAC's temperature, which shares it) at $10^{-4}$, $3 \cdot 10^{-4}$ (both
# configs' own) and $10^{-3}$ (the TD3 paper's), three seeds each, 15k steps, evaluated every 1k like chapter 4's
# Pendulum runs; TD3 gets SAC's 5,000 random steps. Pendulum is chosen because it is cheap (each experiment's cost is
# printed with its state below), so that a sweep costs little; whatever it shows is a statement about Pendulum, not
# about the robots. The measure of robustness is the spread of outcomes across learning rates: the highest setting's
# IQM at 15k minus the lowest's. Two cautions come with it. The spread is above zero even where the learning rate
# changes nothing, since the largest of three noisy IQMs minus the smallest is positive; so it is read beside its
# settings' intervals. And the two settings it compares are picked after the results are seen, so the rank test of
# that pair is optimistic (it is the most extreme of three pairs). **What would count as evidence:** SAC's spread
# smaller than TD3's, with TD3's highest and lowest settings completely separated and SAC's not; with three seeds a
# setting, two settings whose seeds overlap are not separated, and a spread made of overlapping settings is noise.
# The criterion was fixed before the runs; a separation says that the seeds order two settings, not that the
# difference matters, so the lines under the verdict give its size in return (with the worst and best seed).

# %%
LEARNING_RATES = ["1e-4", "3e-4", "1e-3"]
sweep = {f"{algo.upper()} lr {lr}": (plan.results(f"ch06-sweep-{algo}-lr{lr}"), 15_000)
         for algo in ("sac", "td3") for lr in LEARNING_RATES}
for algo in ("sac", "td3"):
    for lr in LEARNING_RATES:
        print(experiment_state(plan, f"ch06-sweep-{algo}-lr{lr}").note())
print(method_table(sweep, ["Pendulum-v1"]))
sweep_stats = method_statistics(sweep, "Pendulum-v1")
spreads, separated = {}, {}  # per learner: its spread, and whether its extreme settings' seeds are apart
for algo in ("SAC", "TD3"):
    spread = setting_spread({lr: sweep_stats[f"{algo} lr {lr}"] for lr in LEARNING_RATES})
    if spread is None:
        print(f"{algo}: fewer than two learning rates have committed results at 15k; no spread is claimed")
        continue
    lowest, highest = sweep_stats[f"{algo} lr {spread.lowest}"], sweep_stats[f"{algo} lr {spread.highest}"]
    spreads[algo], separated[algo] = spread, spread.gap > 0 and highest.worst > lowest.best
    if spread.gap == 0:  # every setting's IQM equal: no highest and lowest to compare
        print(f"{algo}: every learning rate's IQM is {lowest.iqm:,.1f}: a spread of 0, no setting apart")
        continue
    print(f"{algo}: IQM per learning rate {', '.join(f'{lr}: {v:,.0f}' for lr, v in spread.iqm.items())}; spread "
          f"{spread.gap:,.0f} (lr {spread.highest} highest, lr {spread.lowest} lowest)"
          + (f"; not run yet: {', '.join(spread.missing)}" if spread.missing else "") + ". "
          + rank_comparison(f"lr {spread.highest}", highest, f"lr {spread.lowest}", lowest))
if len(spreads) == 2 and not any(s.missing for s in spreads.values()):
    holds = spreads["SAC"].gap < spreads["TD3"].gap and separated["TD3"] and not separated["SAC"]
    print(f"SAC's spread {spreads['SAC'].gap:,.0f} against TD3's {spreads['TD3'].gap:,.0f}; TD3's extreme settings "
          f"{'' if separated['TD3'] else 'not '}separated, SAC's {'' if separated['SAC'] else 'not '}separated: the "
          f"evidence for SAC's robustness {'holds' if holds else 'is not there'} on Pendulum-v1 (the criterion fixed "
          f"before the runs, on whether seeds separate, not on how far apart: the sizes follow)")
    for algo in ("SAC", "TD3"):  # how large the differences are in return, beside whether the seeds separate them
        seeds = [(lr, r) for lr in LEARNING_RATES for r in sweep_stats[f"{algo} lr {lr}"].returns]
        worst_lr, worst = min(seeds, key=lambda pair: pair[1])
        medians = [sweep_stats[f"{algo} lr {lr}"].median for lr in LEARNING_RATES]
        print(f"  in return: {algo}'s settings' IQMs (with three seeds: their means) lie within "
              f"{spreads[algo].gap:,.0f} of each other, their medians within {max(medians) - min(medians):,.0f}; its "
              f"worst seed over all settings scored {worst:,.0f} (lr {worst_lr}), its best {max(r for _, r in seeds):,.0f}")
else:
    print("SAC's and TD3's spreads are not compared until all six settings have committed results at 15k")

fig, ax = plt.subplots(figsize=(6, 3.6))
for offset, algo in ((0.97, "SAC"), (1.03, "TD3")):
    points = [(float(lr) * offset, sweep_stats[f"{algo} lr {lr}"]) for lr in LEARNING_RATES]
    points = [(x, s) for x, s in points if s is not None]
    if points:
        xs = [x for x, _ in points]
        ax.errorbar(xs, [s.iqm for _, s in points], fmt="o-", capsize=3, label=algo,
                    yerr=np.array([[s.iqm - s.iqm_interval[0], s.iqm_interval[1] - s.iqm] if s.iqm_interval else [0, 0]
                                   for _, s in points]).T)
ax.set(xscale="log", xlabel="learning rate", ylabel="return at 15k: IQM [95% CI]", title="Pendulum-v1, three seeds")
if ax.get_legend_handles_labels()[0]:
    ax.legend(fontsize=8)
else:
    ax.text(0.5, 0.5, "no committed results yet", ha="center", transform=ax.transAxes)
plt.tight_layout()
plt.show()

# %% [markdown]
# ## What the measurements support
#
# * The pieces of each learner are checked on cases worked by hand: DDPG's exploration noise has the stationary
#   variance of eq. (ou-stationary-variance), which at one step per environment step is 8% above the continuous-time
#   formula (with $\Delta t = 1$, our choice); TD3's target smooths, clips and takes the minimum as eqs.
#   (td3-smoothing) and (td3-target) say, and its actor and target networks move on every second update; target
#   smoothing lowers a narrow spurious peak to a quarter of its height and keeps a broad optimum where it was; SAC v1's
#   value target uses a fresh action and the online critics, its critics bootstrap from the slow copy of $V$, and that
#   copy moves by $\tau$ per update; PPO's objective is flat exactly where eq. (ppo-clip) says; GAE bootstraps a
#   truncation and not a termination, and lets nothing flow across an episode's end. The unit tests
#   (`tests/test_baselines.py`, `tests/test_ppo.py`) check the same pieces and more, and train each learner on a small
#   task, with cheaper settings than the defaults for DDPG, TD3 and SAC v1: that each update can learn is tested; how
#   the papers' defaults do on the robots is what the comparison's committed seeds say, and no more: the sentences
#   under its table are generated from them, and where they say two learners' seeds overlap, nothing is ordered, even
#   where the papers would lead one to expect an order.
# * **The comparison at 100k steps.** Every SAC seed ended above every DDPG seed on HalfCheetah-v5 and on Hopper-v5,
#   at the final evaluation and on the late means: the criterion fixed before the runs. If the two learners were
#   interchangeable on both robots, that would happen with probability 0.005 (0.02 counted over the four
#   comparisons), so the seeds reject "no difference on either robot"; that SAC is above DDPG on each robot
#   separately rests on each robot's $p = 0.10$. No other learner is ordered against SAC on both robots. Every SAC
#   seed ended above every TD3 seed on Hopper-v5 at the final evaluation ($p = 0.10$), but not on the late means, and
#   on HalfCheetah-v5 their seeds overlap at the final evaluation and on the late means. Every SAC seed ended above
#   every PPO seed on HalfCheetah-v5 ($p = 0.10$), while on Hopper-v5 PPO at 100k has the higher IQM, its seeds
#   overlapping SAC's. PPO with ten times the steps (1M) ends below every SAC seed at 100k on HalfCheetah-v5, and on
#   Hopper-v5 the two readings part: at its final evaluation one PPO seed's 1,031 overlaps SAC's seeds, while on the
#   late means (800k to 1M) every PPO seed lies above every SAC seed's late mean at 100k. So these runs repeat the
#   papers' picture against DDPG, and at this budget and with three seeds they do not settle it against TD3 or PPO.
# * **PPO's 1M figures against the published record** (conditions differ, so this is a range check, not a
#   comparison): the TD3 paper's PPO (its Table 1: the best average return over 10 trials within 1M steps, v1 robots;
#   a maximum over training, which favours it) reached 1,795 on HalfCheetah and 2,165 on Hopper, where ours end at
#   IQMs within a fifth of each (the check below prints them; on Hopper ours is 15% higher and its seeds span 1,031
#   to 3,542, so "within a fifth" there is loose). The SB3 zoo's PPO (one run, v3, the zoo's own hyperparameters)
#   reached 5,819 and 2,410: a PPO can do much better on HalfCheetah than ours does with its paper's defaults. The
#   book's references give no published figure at 100k steps for TD3, DDPG or PPO.
# * **The ablations.** None of them separates from SAC by the same code on the same seeds (`ch06-twin-q`) on
#   Hopper-v5 at 100k: neither fixed temperature (0.2 or 0.05), one critic, the target entropy halved or doubled,
#   SAC v1, nor chapter 5's own SAC seeds; nor does the value network against the fixed temperature it shares. SAC's
#   own seeds there spread over hundreds (410 to 838), so three seeds can resolve only an effect of that size or
#   larger: what these pieces do to Hopper's return at 100k is smaller than that, or masked by it, and the
#   measurements cannot say which piece "buys" return there.
# * **The overestimation.** On Hopper-v5 at 100k, every one-critic seed's bias lies above every twin seed's ($p =
#   0.10$, the most three seeds a side can give), and each one-critic seed's mean bias over 80k to 100k is above zero
#   by more than 100, its $Q$ about twice the soft return it estimates; the twin critics' bias is $-17$
#   $[-31, 0.7]$, about a tenth of their $Q$ and slightly below zero. These seeds do not show that the bias cost
#   return by 100k: the two arms' returns overlap ($p = 0.70$). What the twin critics buy on Hopper is measured here
#   in the critic, not in the return.
# * **Deterministic against stochastic evaluation.** For the tanh-Gaussian the differences are not of one sign, at
#   100k and in the look at 300k, and for the Beta policy at 100k neither: the seeds do not say which evaluation
#   returns more.
# * **The policy family.** The Beta policy's three seeds end far apart (677 to 1,577) and overlap both tanh-Gaussian
#   sets ($p = 0.70$ against each): the criterion is not met, and the seeds do not tell the two families apart on
#   Hopper-v5 at 100k. Its twin critics' bias, $-27$ $[-38, -13]$, lies below zero on every seed's late mean and
#   overlaps the tanh-Gaussian twin critics' interval: the family does not change what the two critics do.
# * **The learning-rate sweep** ends where chapter 4's SAC runs on Pendulum-v1 end (above $-170$ at 15k), for every
#   setting of both learners but one TD3 seed: every setting's median lies within 20 of every other's. SAC's extreme
#   settings are separated, with IQMs about 11 apart and their closest seeds about 2 apart; TD3's spread of about 50
#   is one seed (about $-305$ at $10^{-4}$; its other two lie within a dozen points of the other settings' seeds), and
#   its medians lie within a few points of each other. The criterion fixed before the runs is not met, and the sweep supports neither side of
#   the claim that SAC is less brittle than TD3: a harder task, or more seeds, would be needed to test it.
# * Everything else says only what its committed seeds say, as the notes above list; the cell after this list checks
#   each of its sentences against the committed results, so that a rerun that changed them would fail there.
# * With three seeds a learner, the strongest evidence of a difference on one task is complete separation of the
#   seeds, and even that gives $p = 0.10$ in an exact two-sided rank test: on one task, three seeds can order two
#   learners only tentatively, and cannot separate two whose seeds overlap; a criterion fixed beforehand over two
#   tasks can reach $p = 0.005$. Every 95% interval in the tables is, with three seeds, the whole range of the seeds
#   (chapter 5), and the IQM of three seeds is their mean (a quarter trimmed at each end, rounded down, is none).
# * The comparison runs every off-policy learner with SAC's 5,000 random warm-up steps, and otherwise its own paper's
#   settings: a difference measured here is a difference between learning rules under one warm-up, on Gymnasium's v5
#   robots, and not a rerun of each paper's own experiment. SAC v1 against SAC v2 changes two things; only its
#   comparison with the fixed-temperature ablation isolates the value network.
# * The overestimation, the two evaluations, the policy family and the learning-rate sweep are measured the same way:
#   their pieces on hand cases (the soft Monte-Carlo return and the truncation rule by hand, a critic wrong by a known
#   amount measured as wrong by that amount; the Beta's density and entropy against SciPy), their experiments by the
#   committed seeds only, with the state of each printed above it. What the hand cases support beyond that is about
#   the families, not about learning: at a given mean action both can spread about as far (within 0.1 nats), the
#   Beta reaches closer to a bound at the one mean and entropy tested, and only the tanh-Gaussian can pile its mass
#   at both bounds. The overestimation is measured along the stochastic policy's episodes and pooled over states (a
#   long episode weighs more); at $\gamma = 0.99$ any Hopper episode contributes at most its first 542 states; and the bias holds the critic's lag behind a changing policy as well as its overestimation. The sweep is
#   on Pendulum-v1 only: a small spread there says nothing about a robot, and a spread of three noisy IQMs is above
#   zero even where the learning rate does nothing.

# %%
def ordered(a, b) -> bool:
    """Every seed of one set above every seed of the other (SeedStatistics or arrays of seeds' values)."""
    seeds = lambda x: x.returns if hasattr(x, "returns") else x  # noqa: E731
    return separation_everywhere([(seeds(a), seeds(b))]) is not None


ROOT_RESULTS = Path(softac.__file__).resolve().parents[1] / "book" / "results"  # the book's own
complete = {name: experiment_state(plan, name).complete for name in ["ch05-robots-100k", *CH06]}
if all(done for name, done in complete.items() if name != "ch06-sac-beta-100k"):
    # the comparison: DDPG on both robots at both readings; no other learner ordered on both
    assert both_robots["DDPG"]["at the end"][0] == both_robots["DDPG"]["late means"][0] == 1
    assert math.isclose(both_robots["DDPG"]["at the end"][1], 0.005) and 4 * 0.005 == 0.02
    assert all(both_robots[label][when] is None for label in ("TD3", "PPO", "PPO at 1M")
               for when in ("at the end", "late means"))
    cheetah, hopper_ = (method_statistics(comparison, env_id) for env_id in ROBOTS)
    late = {label: dict(zip(ROBOTS, both_robots[label]["late"])) for label in both_robots}
    assert not ordered(cheetah["SAC"], cheetah["TD3"]) and not ordered(*late["TD3"]["HalfCheetah-v5"])
    assert hopper_["SAC"].worst > hopper_["TD3"].best and not ordered(*late["TD3"]["Hopper-v5"])
    assert cheetah["SAC"].worst > cheetah["PPO"].best and hopper_["PPO"].iqm > hopper_["SAC"].iqm
    assert not ordered(hopper_["SAC"], hopper_["PPO"])
    assert cheetah["SAC"].worst > cheetah["PPO at 1M"].best and not ordered(hopper_["SAC"], hopper_["PPO at 1M"])
    sac_late, ppo_1m_late = late["PPO at 1M"]["Hopper-v5"]
    assert ppo_1m_late.min() > sac_late.max() and round(hopper_["PPO at 1M"].worst) == 1_031
    published_ppo = {"HalfCheetah-v5": (1_795, 5_819), "Hopper-v5": (2_165, 2_410)}  # TD3 paper, SB3 zoo (1M)
    for env_id, stats_ in zip(ROBOTS, (cheetah, hopper_)):
        ours = stats_["PPO at 1M"].iqm
        print(f"PPO at 1M on {env_id}: IQM {ours:,.0f}; the TD3 paper's PPO {published_ppo[env_id][0]:,}, the SB3 "
              f"zoo's PPO {published_ppo[env_id][1]:,}")
        assert abs(ours - published_ppo[env_id][0]) < 0.2 * published_ppo[env_id][0]  # "within a fifth"
    assert 0.1 < hopper_["PPO at 1M"].iqm / 2_165 - 1 < 0.2  # "15% higher"
    # the ablations
    ablation_stats = method_statistics(ablations, "Hopper-v5")
    reference_sac = ablation_stats["SAC (ch06-twin-q)"]
    assert not any(ordered(reference_sac, stats_) for stats_ in ablation_stats.values())
    assert not ordered(ablation_stats["fixed alpha 0.2"], ablation_stats["SAC v1 (V, alpha 0.2)"])
    assert (round(reference_sac.worst), round(reference_sac.best)) == (410, 838)
    # the overestimation
    one, two = bias_stats["one critic"], bias_stats["two critics (min)"]
    assert one.worst > two.best and round(two.iqm) == -17 and two.iqm < 0 < two.iqm_interval[1] < 1
    one_rows = column_by_seed(bias_rows["one critic"], "bias", "Hopper-v5")
    late_window = (one_rows["steps"] >= LATE[0]) & (one_rows["steps"] <= LATE[1])
    assert late_window.sum() == 5 and (one_rows["values"][:, late_window].mean(axis=1) > 100).all()
    q_one, soft_one = (column_statistics(bias_rows["one critic"], c, "Hopper-v5", 100_000).iqm
                       for c in ("q_estimate", "soft_mc_return"))
    q_two = column_statistics(bias_rows["two critics (min)"], "q_estimate", "Hopper-v5", 100_000).iqm
    assert 1.7 < q_one / soft_one < 2.5 and 0.05 < -two.iqm / q_two < 0.15  # "about twice", "about a tenth"
    assert not ordered(returns_stats["one critic"], returns_stats["two critics (min)"])
    # the two evaluations of the tanh-Gaussian, at 100k and in the look at 300k
    assert len({np.sign(d - s_) for d, s_ in paired_evaluations("ch06-twin-q", "Hopper-v5", 100_000).values()}) == 2
    assert QUICK or len(actors) < 2 or len({np.sign(d) for d in look_differences}) == 2  # full mode's 10 episodes
    # the policy family (once its three seeds are in)
    if complete["ch06-sac-beta-100k"]:
        beta_, tanh_sets = family_stats["SAC, Beta policy"], [family_stats[k] for k in family if "tanh" in k]
        assert (round(beta_.worst), round(beta_.best)) == (677, 1_577)
        assert not any(ordered(beta_, g) for g in tanh_sets)
        assert all(math.isclose(rank_test_p(beta_.returns, g.returns), 0.7) for g in tanh_sets)
        beta_bias = bias_stats["two critics, Beta policy"]
        assert round(beta_bias.iqm) == -27 and beta_bias.iqm_interval[0] < two.iqm_interval[1]
        assert beta_bias.iqm_interval[1] > two.iqm_interval[0]  # the two intervals overlap
        beta_rows = column_by_seed(bias_rows["two critics, Beta policy"], "bias", "Hopper-v5")
        beta_window = (beta_rows["steps"] >= LATE[0]) & (beta_rows["steps"] <= LATE[1])
        assert beta_window.sum() == 5 and (beta_rows["values"][:, beta_window].mean(axis=1) < 0).all()
        beta_pairs = paired_evaluations("ch06-sac-beta-100k", "Hopper-v5", 100_000)
        assert len(beta_pairs) == 3 and len({np.sign(d - s_) for d, s_ in beta_pairs.values()}) == 2
    # the sweep
    medians = [sweep_stats[label].median for label in sweep]
    assert max(medians) - min(medians) < 20 and not holds and separated["SAC"] and not separated["TD3"]
    assert all(min(sweep_stats[label].returns) > -170 for label in sweep if label != "TD3 lr 1e-4")
    assert 8 < spreads["SAC"].gap < 14 and 40 < spreads["TD3"].gap < 65
    sac_low, sac_high = sweep_stats[f"SAC lr {spreads['SAC'].lowest}"], sweep_stats[f"SAC lr {spreads['SAC'].highest}"]
    assert 1.5 < sac_high.worst - sac_low.best < 3.5  # "about 2 apart"
    td3_low = sorted(sweep_stats["TD3 lr 1e-4"].returns)
    others = [r for label in sweep if label.startswith("TD3") and label != "TD3 lr 1e-4" for r in sweep_stats[label].returns]
    assert td3_low[0] < -300 and all(min(others) - 12 < r < max(others) + 12 for r in td3_low[1:])
    td3_medians = [sweep_stats[f"TD3 lr {lr}"].median for lr in LEARNING_RATES]
    assert max(td3_medians) - min(td3_medians) < 5
    print("every sentence of the list above holds on the committed results")
else:  # only simulated results (the chapter's tests) may be incomplete: the book's own are not
    assert Path(plan.results_root).resolve() != ROOT_RESULTS, {name: done for name, done in complete.items() if not done}
    print("not every experiment of this chapter is complete: the list above is not checked")

# %% [markdown]
# ## Exercises
#
# `exercises/ch06_baselines.py` has four functions to write; grade them with
#
# ```
# softac grade ch06
# ```
#
# 1. `td3_target`: eqs. (td3-smoothing) and (td3-target) from the target actor's output, the noise and the two target
#    critics. The grader compares it with softac's TD3 on a batch where both clips matter and some rows are
#    terminated, truncated, or both.
# 2. `ppo_clip_objective`: eq. (ppo-clip) per sample, to be maximised, and differentiable in the ratio: the grader
#    checks its values and its gradient (zero exactly where the clip holds).
# 3. `gae`: eqs. (td-residual), (gae) and (gae-return) over a rollout with truncations, terminations, a step that is
#    both, and a cut at the rollout's end; the grader compares with the sum $\sum_l (\gamma\lambda)^l \delta_{t+l}$ over
#    the rest of each step's episode.
# 4. `ou_stationary_variance`: eq. (ou-stationary-variance), and a `ValueError` where the discretised process has no
#    stationary law.
