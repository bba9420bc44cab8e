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

# %%

# %% [markdown]
# # Chapter 6. SAC against DDPG, TD3 and PPO, and what each part of SAC buys
#
# This chapter sets SAC beside DDPG, TD3, PPO and its own first version: each as a few equations next to the `softac`
# code that implements them, with a piece of each checked by hand. Then it runs them on two MuJoCo robots, and takes
# SAC apart one piece at a time to see what each piece buys.
#
# ## Six learners, two loops
#
# Every off-policy learner here runs in one training loop, `softac.train.Trainer`: SAC (chapter 4), DDPG, TD3, SAC's
# first version and, near the end, SAC with a Beta policy. The loop owns the replay buffer, the random warm-up, the
# difference between termination and truncation, and the evaluation. The learners differ only in how they act and
# how they update; the loop picks the agent from the type of its config (`softac.baselines.AGENTS`). PPO learns
# on-policy, so it has a loop of its own with the same interface, `softac.ppo.PPOTrainer`: collect a rollout, learn
# from it, throw it away.
#
# | learner | actor | critics | the critic's target | exploration | temperature | data |
# |---|---|---|---|---|---|---|
# | DDPG (2016) | deterministic $\mu_\phi$ | one $Q$ | target actor and target critic | Ornstein-Uhlenbeck noise | none | replay |
# | TD3 (2018) | deterministic $\mu_\phi$ | two, the minimum | target actor plus clipped noise | Gaussian noise | none | replay |
# | SAC v1 (2018a) | tanh-Gaussian | two, the minimum, and a value network $V$ | target $V$ | its own samples | fixed $\alpha$ | replay |
# | SAC (2018b) | tanh-Gaussian | two, the minimum | target $Q$s and the entropy bonus | its own samples | learned $\alpha$ | replay |
# | PPO (2017) | Gaussian | a value network $V$ | GAE (generalised advantage estimates, below) over a fresh rollout | its own samples | none | on-policy, then thrown away |
#
# **Table 6.1.** The learners of this chapter, piece by piece. Read down a column to see what changes from one
# learner to the next; the hand cases below check those pieces in softac's code.
#
# The cell below runs each learner for 300 steps of Pendulum-v1 through the same `train` function, with tiny networks.
# It shows that the loop runs each of them, not that they learn (the learning tests are in the Reproducibility notes).

# %%
import json
import math
from dataclasses import fields, replace
from pathlib import Path

import matplotlib.pyplot as plt
import numpy as np
import torch
from IPython.display import display
from scipy import optimize
from scipy.stats import beta as beta_dist
from scipy.stats import norm

import softac
from softac import quick_mode
from softac.baselines import (AGENTS, DDPG, SACv1, TD3, DDPGConfig, OrnsteinUhlenbeckNoise, SACv1Config, TD3Config,
                              agent_class)
from softac.beta import SACBeta, SACBetaConfig, beta_concentrations, beta_entropy, beta_log_prob
from softac.buffer import Batch
from softac.distributions import log_one_minus_tanh_sq
from softac.envs import make_env
from softac.lab.diagnostics import (Episode, counted_states, discounted_returns, evaluate_stochastic, overestimation,
                                    overestimation_from, tail_horizon)
from softac.lab.results import (column_by_seed, column_statistics, experiment_state, method_statistics,
                                plot_method_curves, setting_spread)
from softac.lab.runs import ALGORITHMS, load_plan
from softac.lab.show import source
from softac.lab.stats import (iqm, mean_probability_of_improvement, rank_test_p, read_hypothesis, seeds_cell,
                              separation_everywhere, verdict_rows)
from softac.plotting import legend_or_pending, plot_learning_curves
from softac.ppo import PPOAgent, PPOConfig, PPOTrainer, clipped_surrogate, gae
from softac.sac import SAC, SACConfig
from softac.train import evaluate, train

from bookhelpers.ch06 import (TD3_PUBLISHED_100K, TD3_PUBLISHED_LABEL, bias_rows, config_source, evaluation_rows,
                              late_column_means, late_means, learner_rows, paired_evaluations, pair_rows, table,
                              variant_rows)

QUICK = quick_mode()
OFF_POLICY = ["sac", "ddpg", "td3", "sac-v1", "sac-beta"]  # this chapter's (chapter 10 registers more)
for name in OFF_POLICY:
    config_class, agent = AGENTS[name]
    print(f"{name:>8}: {config_class.__name__:<13} -> {agent.__name__}")
tiny = {"sac": SACConfig(hidden=(32, 32), batch_size=32, buffer_size=1000, random_steps=150),
        "ddpg": DDPGConfig(hidden=(32, 32), batch_size=32, buffer_size=1000, random_steps=150),
        "td3": TD3Config(hidden=(32, 32), batch_size=32, buffer_size=1000, random_steps=150),
        "sac-v1": SACv1Config(hidden=(32, 32), batch_size=32, buffer_size=1000, random_steps=150),
        "sac-beta": SACBetaConfig(hidden=(32, 32), batch_size=32, buffer_size=1000, random_steps=150),
        "ppo": PPOConfig(hidden=(32, 32), rollout_steps=100, minibatch_size=25, epochs=2)}
for name, config in tiny.items():
    result = train("Pendulum-v1", steps=300, seed=0, out=None, config=config, eval_every=300, eval_episodes=1,
                   progress=False)
    built = PPOAgent if name == "ppo" else AGENTS[name][1]  # the agent the loop picked from the config's type
    assert type(result["agent"]) is built and len(result["eval"]) == 1
    print(f"{name:>8}: {type(result['agent']).__name__:<8} 300 steps, one evaluation episode: "
          f"{result['eval'][-1]['return_mean']:8.1f} (untrained: no claim)")
assert [agent_class(tiny[name]) for name in OFF_POLICY] == [SAC, DDPG, TD3, SACv1, SACBeta]

# %% [markdown]
# ## DDPG: a deterministic actor and a critic
#
# DDPG (Lillicrap et al. 2016, "Continuous control with deep reinforcement learning") learns one critic $Q_\theta$ and
# a deterministic actor $\mu_\phi$. Each has a target network that follows it slowly, chapter 4's eq. (polyak), with
# $\tau = 0.001$. With $d$ the termination flag (a truncation still bootstraps, as in chapter 4), the critic regresses
# on
#
# $$ y = r + \gamma (1 - d)\, Q_{\bar\theta}\big(s', \mu_{\bar\phi}(s')\big), \tag{ddpg-target} $$
#
# $$ \begin{aligned} L(\theta) &= \mathbb E_{\mathcal D}\big[(Q_\theta(s, a) - y)^2\big] \\
# &\quad {}+ \tfrac{\kappa}{2}\lVert\theta\rVert^2, \\
# \kappa &= 10^{-2}. \end{aligned} \tag{ddpg-critic-loss} $$
#
# The weight decay is Adam's (see the Reproducibility notes). The actor climbs the critic along the deterministic
# policy gradient (Silver et al. 2014), the gradient of $\mathbb E_s[Q_\theta(s, \mu_\phi(s))]$:
#
# $$ \begin{aligned} \nabla_\phi J(\phi) &= \mathbb E_{s \sim \mathcal D}\Big[\nabla_a Q_\theta(s, a)\big|_{a = \mu_\phi(s)} \\
# &\quad \nabla_\phi \mu_\phi(s)\Big]. \end{aligned} \tag{dpg} $$
#
# A deterministic actor does not explore, so DDPG adds noise to its action. softac's actors act in chapter 4's
# normalised box, $\tilde a \in [-1, 1]^{\dim A}$. The environment gets $a = c + h \odot \tilde a$, with $c$ and $h$ the
# box's centre and half-width:
#
# $$ a = c + h \odot \operatorname{clip}\big(\mu_\phi(s) + n_t, -1, 1\big). \tag{exploration} $$
#
# DDPG's noise $n_t$ is an Ornstein-Uhlenbeck process with mean 0: one step of $dn = -\theta n\,dt + \sigma\,dW$ per
# environment step. (Here $\theta$ and $\sigma$ belong to the process, not to the networks.)
#
# $$ \begin{aligned} n_{t+1} &= n_t - \theta n_t\,\Delta t + \sigma\sqrt{\Delta t}\,\varepsilon_t, \\
# \varepsilon_t &\sim \mathcal N(0, I). \end{aligned} \tag{ou-process} $$
#
# Taking expectations step by step, it falls back to 0 geometrically:
#
# $$ \mathbb E[n_{t+k} \mid n_t] = (1 - \theta\Delta t)^k\, n_t. \tag{ou-mean-reversion} $$
#
# Its variance obeys $v_{t+1} = (1 - \theta\Delta t)^2 v_t + \sigma^2\Delta t$. For $0 < \theta\Delta t < 2$ the fixed
# point is the stationary variance
#
# $$ \operatorname{Var}_\infty = \frac{\sigma^2 \Delta t}{1 - (1 - \theta\Delta t)^2} = \frac{\sigma^2}{\theta(2 - \theta\Delta t)}. \tag{ou-stationary-variance} $$
#
# As $\Delta t \to 0$ it tends to the continuous process's $\sigma^2 / (2\theta)$. The paper gives $\theta = 0.15$ and
# $\sigma = 0.2$ but no $\Delta t$. softac takes one step of the process per environment step, $\Delta t = 1$ (our
# choice; OpenAI baselines uses 0.01). Then the variance is $0.1441$, not $0.1333$: a standard deviation of 0.38 in
# normalised units. Neighbouring steps are correlated by $1 - \theta\Delta t = 0.85$, so the noise pushes the same
# way for several steps at a time. That is the point of it: on a system with inertia, independent noise at every step
# mostly cancels out. Figure 6.1 (right) shows this on the simplest such system, a velocity that sums the noise.
#
# ```text
# DDPG (Lillicrap et al. 2016), after the warm-up:
# for each environment step:
#     act  a = c + h * clip(mu(s) + n_t, -1, 1), n_t the OU noise                (exploration), (ou-process)
#     step the environment; store (s, a, r, s', terminated, truncated)
#     sample a minibatch of 64 transitions
#     y = r + gamma (1 - d) Q_target(s', mu_target(s'))                          (ddpg-target)
#     one Adam step on the critic, with weight decay                             (ddpg-critic-loss)
#     one Adam step on the actor, up the critic                                  (dpg)
#     move the target critic and the target actor by tau = 0.001                 (polyak)
# ```
#
# The update, line for line, and the noise:

# %%
for piece in [DDPG.update, DDPG.q_target, DDPG.critic_loss, DDPG.policy_loss, OrnsteinUhlenbeckNoise]:
    display(source(piece))

# %% [markdown]
# The defaults are the paper's Section 7, with two departures (see the Reproducibility notes). The run plan adds a
# warm-up of 5,000 random steps (see "The comparison", below).

# %%
config_source(DDPGConfig)

# %% [markdown]
# ### Experiment 1: the Ornstein-Uhlenbeck noise, measured
#
# We run 4,000 processes with DDPG's settings through softac's `OrnsteinUhlenbeckNoise`. **Claims:** from $n_0 = 1$,
# their mean follows eq. (ou-mean-reversion) within five standard errors for 30 steps. After 100 steps their variance
# is within 2% of eq. (ou-stationary-variance), and more than 5% away from $\sigma^2/(2\theta)$. Neighbouring steps
# are correlated by $0.85$, within 0.01. And summed over 20 steps, as a velocity sums the forces on a mass, the OU
# noise spreads about three times as far as independent noise of the same variance. The measured ratio is within 5%
# of its formula (see the Reproducibility notes).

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

white = np.sqrt(formula) * np.random.default_rng(1).standard_normal(stationary.shape)  # the same spread, no memory
horizon = 20  # steps summed, as a velocity sums the pushes on a mass
sum_ratio = stationary[:horizon].sum(axis=0).std() / white[:horizon].sum(axis=0).std()
lags = np.arange(1, horizon)
predicted_ratio = math.sqrt((horizon + 2 * np.sum((horizon - lags) * decay**lags)) / horizon)
print(f"summed over {horizon} steps: OU spread / independent spread = {sum_ratio:.2f} (formula {predicted_ratio:.2f})")
assert 2.5 < sum_ratio < 3.5 and abs(sum_ratio / predicted_ratio - 1) < 0.05  # "about three times"

fig, axes = plt.subplots(1, 2, figsize=(11, 2.8))
axes[0].plot(stationary[:120, 0], label=f"Ornstein-Uhlenbeck, theta = {theta}, sigma = {sigma}")
axes[0].plot(white[:120, 0], alpha=0.7, label="independent Gaussian noise of the same variance")
axes[0].axhline(0, color="gray", lw=0.5)
axes[0].set(xlabel="environment step", ylabel="noise (normalised units)", title="the noise, one coordinate")
axes[1].plot(np.cumsum(stationary[:120, :5], axis=0), color="C0", lw=0.8)
axes[1].plot(np.cumsum(white[:120, :5], axis=0), color="C1", lw=0.8, alpha=0.8)
axes[1].set(xlabel="environment step", ylabel="running sum", title="summed, as by a mass: five processes each")
axes[0].legend(fontsize=7)
plt.tight_layout()
plt.show()

# %% [markdown]
# **Figure 6.1.** Left: DDPG's exploration noise (blue, one coordinate) beside independent Gaussian noise of the same
# variance (orange); the Ornstein-Uhlenbeck noise stays on one side of zero for several steps at a time. Right: their
# running sums; look at how much farther the correlated pushes carry a mass.
#
# ## TD3: three fixes to DDPG
#
# TD3 (Fujimoto et al. 2018, "Addressing Function Approximation Error in Actor-Critic Methods") keeps DDPG's
# deterministic actor and changes three things.
#
# **Target policy smoothing.** The target action gets clipped noise, so the critic is fitted to a small neighbourhood
# of the target action, not to one point that a deterministic actor could exploit:
#
# $$ \begin{aligned} a' &= \operatorname{clip}\big(\mu_{\bar\phi}(s') \\
# &\quad {}+ \operatorname{clip}(\tilde\sigma\varepsilon, -c_{\text{clip}}, c_{\text{clip}}), -1, 1\big), \\
# \varepsilon &\sim \mathcal N(0, I). \end{aligned} \tag{td3-smoothing} $$
#
# Here $\tilde\sigma = 0.2$ and $c_{\text{clip}} = 0.5$ are in normalised units, as in the authors' code. The outer
# clip to the box is also their code's (see the Reproducibility notes).
#
# **Clipped double Q.** Two critics, and the target takes the smaller of their values:
#
# $$ y = r + \gamma (1 - d) \min_{j=1,2} Q_{\bar\theta_j}(s', a'), \tag{td3-target} $$
#
# $$ L(\theta_1, \theta_2) = \sum_{j=1,2} \mathbb E_{\mathcal D}\big[(Q_{\theta_j}(s, a) - y)^2\big]. \tag{td3-critic-loss} $$
#
# **Delayed policy updates.** The actor and both target networks move only on every second critic update, so that
# the actor climbs a critic that has had time to settle. It climbs the first critic alone, by descending the loss
#
# $$ L_\pi(\phi) = -\mathbb E_{s \sim \mathcal D}\big[Q_{\theta_1}(s, \mu_\phi(s))\big]. \tag{td3-policy-loss} $$
#
# SAC took the clipped double Q from TD3, and applies the minimum in the actor's loss too, chapter 4's eq.
# (policy-loss); chapter 4's Experiment 2 measured what it removes in a toy model. SAC adds no target smoothing. Its
# target action is a sample from its stochastic policy, which plays a similar role while the policy's spread is not
# small.
#
# ```text
# TD3 (Fujimoto et al. 2018), after the warm-up:
# for each environment step:
#     act  a = c + h * clip(mu(s) + N(0, 0.1^2), -1, 1)
#     step the environment; store the transition; sample a minibatch
#     a' = clip(mu_target(s') + clip(0.2 eps, -0.5, 0.5), -1, 1)                 (td3-smoothing)
#     y  = r + gamma (1 - d) min_j Q_target_j(s', a')                            (td3-target)
#     one Adam step on both critics                                              (td3-critic-loss)
#     on every second update:
#         one Adam step on the actor, up Q_1                                     (td3-policy-loss)
#         move the target actor and both target critics by tau = 0.005           (polyak)
# ```

# %%
for piece in [TD3.update, TD3.smoothed_target_action, TD3.q_target, TD3.critic_loss, TD3.policy_loss]:
    display(source(piece))

# %% [markdown]
# The defaults are those of the authors' current code (github.com/sfujim/TD3), which has moved away from the paper's
# settings; where the two differ, the comment names both. Below, **"TD3, current authors' settings"** means these
# values (learning rate $3 \cdot 10^{-4}$, 256-256 networks, batch 256). **"TD3, paper settings"** means the paper's:
# learning rate $10^{-3}$, 400-300 networks, batch 100.

# %%
config_source(TD3Config)

# %% [markdown]
# ### Experiment 2: TD3's target on a hand case, and the delay
#
# A target actor outputs $\mu_{\bar\phi}(s') = 0.9$ (normalised) in every state, on the box $[0, 4]$ (centre 2,
# half-width 2), and the noise draws are $\varepsilon = 3, -3, 0.5, -0.5$. By hand, eq. (td3-smoothing):
# $\tilde\sigma\varepsilon = 0.6, -0.6, 0.1, -0.1$; clipped to $\pm 0.5$, that is $0.5, -0.5, 0.1, -0.1$. Added to 0.9
# and clipped to the box: $1, 0.4, 1, 0.8$. In environment units, $a' = 2 + 2\tilde a' = 4, 2.8, 4, 3.6$.
#
# **Claims:** softac's smoothed target action is these four numbers. Its target, eq. (td3-target), uses the target
# critics at exactly these actions; the terminated row equals its reward, and the truncated row bootstraps. In six
# updates the critics move on every one, the actor and both target networks on updates 2, 4 and 6 only.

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
# Suppose the target critic, as a function of the action at one state, has a narrow spurious peak:
# $Q(a) = e^{-(a - 0.3)^2 / (2 w^2)}$ with $w = 0.05$. A deterministic actor would climb into it. Smoothing replaces
# $Q(\mu)$ in the target by $\mathbb E[Q(a')]$, with $a'$ from eq. (td3-smoothing): away from the clips, the peak
# convolved with $\mathcal N(0, \tilde\sigma^2)$. Its top falls to $w / \sqrt{w^2 + \tilde\sigma^2} = 0.243$
# (derived in the Reproducibility notes): the spike loses three quarters of its height.
#
# A broad optimum, $Q(a) = -(a - 0.3)^2$, keeps its place: smoothing gives the same parabola, lowered by the clipped
# noise's variance $\operatorname{Var}[\xi]$ (in closed form in the Reproducibility notes).
#
# **Claims:** TD3's own `smoothed_target_action`, averaged over 50,000 noise draws, gives the spike's smoothed height
# within 0.005 of 0.243, keeps the broad optimum's maximum within one grid step of 0.3, and lowers it by the clipped
# variance within 0.001.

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
# **Figure 6.2.** A target critic (blue) and TD3's smoothed target (orange): a narrow spurious peak keeps a quarter of
# its height (left), a broad optimum stays where it was (right).
#
# ## SAC v1: a soft value network
#
# The first SAC paper (Haarnoja et al. 2018a) learns twin soft Q-functions and the tanh-Gaussian actor, and besides
# them a soft state-value network $V_\psi$ with a Polyak-averaged target $V_{\bar\psi}$. $V$ regresses on chapter 2's
# soft value, estimated with one fresh action of the current policy per state and the *online* critics:
#
# $$ \begin{aligned} \hat V(s) &= \min_{j=1,2} Q_{\theta_j}(s, a) \\
# &\quad {}- \alpha \log\pi_\phi(a \mid s), \\
# a &\sim \pi_\phi(\cdot \mid s), \end{aligned} \tag{v1-value-target} $$
#
# $$ J_V(\psi) = \mathbb E_{s \sim \mathcal D}\Big[\tfrac12\big(V_\psi(s) - \hat V(s)\big)^2\Big]. \tag{v1-value-loss} $$
#
# The Q-functions have no targets of their own. They bootstrap from the target value network:
#
# $$ \hat Q(s, a) = r + \gamma (1 - d)\, V_{\bar\psi}(s'), \tag{v1-q-target} $$
#
# $$ \begin{aligned} J_Q(\theta) &= \sum_{j=1,2} \mathbb E_{\mathcal D}\Big[\tfrac12\big(Q_{\theta_j}(s, a) \\
# &\quad {}- \hat Q(s, a)\big)^2\Big]. \end{aligned} \tag{v1-q-loss} $$
#
# The actor's loss is chapter 4's eq. (policy-loss). The temperature is fixed: the paper scales rewards by 5 at
# $\alpha = 1$, which has the same optimal policy as the unscaled reward at $\alpha = 1/5$, so softac's SAC v1 uses
# $\alpha = 0.2$.
#
# ```text
# SAC v1 (Haarnoja et al. 2018a), after the warm-up:
# for each environment step:
#     act  a ~ pi(.|s); step the environment; store the transition; sample a minibatch
#     V_hat(s) = min_j Q_j(s, a~) - alpha log pi(a~|s),  a~ ~ pi(.|s) fresh       (v1-value-target)
#     one Adam step on V                                                           (v1-value-loss)
#     Q_hat(s, a) = r + gamma (1 - d) V_target(s')                                 (v1-q-target)
#     one Adam step on both critics                                                (v1-q-loss)
#     one Adam step on the actor                                                   (policy-loss)
#     move V_target by tau = 0.005                                                 (polyak)
# ```
#
# **Why the second version dropped V.** Eq. (v1-value-target) defines $V$ from $Q$ and $\pi$, so a separate network
# is not needed in principle; the first paper found that one stabilised training. The second paper (Haarnoja et al.
# 2018b) has no $V$: chapter 4's eq. (soft-q-target) estimates the next state's soft value with one sample
# $a' \sim \pi(\cdot \mid s')$ and target Q-networks, and it learns $\alpha$. It gives no reason. In our reading,
# dropping $V$ removes a target that lags twice: $V$ chases both $Q$ and $\pi$, and $Q$ chases a slow copy of $V$.
# Which network's target feeds which:
#
# ```text
# SAC v1:  Q_1, Q_2, pi  --(v1-value-target)-->  V  --Polyak-->  V_target  --(v1-q-target)-->  Q_1, Q_2
#          (Q learns from a slow copy of V, which learns from Q: two steps of lag between Q and its own target)
# SAC v2:  Q_1, Q_2  --Polyak-->  Q_target_1, Q_target_2  --(soft-q-target), with a' ~ pi-->  Q_1, Q_2
#          (one step of lag)
# ```
#
# The ablations below run SAC v1. The Reproducibility notes check its two targets and its Polyak average on a batch.

# %%
for piece in [SACv1.update, SACv1.soft_value_target, SACv1.value_loss, SACv1.soft_q_target, SACv1.critic_loss]:
    display(source(piece))
config_source(SACv1Config)

# %% [markdown]
# ## PPO: on-policy, clipped
#
# PPO (Schulman et al. 2017) keeps no replay buffer. It collects a rollout of $N = 2048$ steps with the current
# Gaussian policy $\pi_{\text{old}}$, takes 10 epochs of minibatch steps on it, and throws it away. Its actor has no
# tanh: softac's PPO clips the Gaussian sample $u_t$ to the action box before the environment sees it, and stores the
# unclipped $u_t$, whose density is the Gaussian's. (SAC instead squashes $u$ with tanh and corrects the density for
# it, chapter 4.) With $r_t(\vartheta) = \pi_\vartheta(u_t \mid s_t) / \pi_{\text{old}}(u_t \mid s_t)$ the probability
# ratio of that stored sample, and $\hat A_t$ an advantage estimate, the clipped surrogate to be maximised is
#
# $$ \begin{aligned} & L^{\mathrm{CLIP}}_t(\vartheta) = \min\big(r_t(\vartheta)\hat A_t, \\
# &\quad \operatorname{clip}(r_t(\vartheta), 1 - \epsilon, 1 + \epsilon)\,\hat A_t\big), \\
# & \epsilon = 0.2. \end{aligned} \tag{ppo-clip} $$
#
# The min makes it a pessimistic bound on the unclipped surrogate. A ratio that moves the way $\hat A_t$ rewards stops
# paying beyond $1 \pm \epsilon$: its gradient is zero there. A ratio that moves against $\hat A_t$ is never clipped.
#
# The advantages are generalised advantage estimates (Schulman et al. 2016), computed backwards through the rollout
# from the TD residuals, with $s'_t$ the observation that step $t$ returned:
#
# $$ \delta_t = r_t + \gamma (1 - d_t)\, V(s'_t) - V(s_t), \tag{td-residual} $$
#
# $$ \hat A_t = \delta_t + \gamma\lambda\,(1 - e_t)\,\hat A_{t+1}, \quad \hat A_N = 0, \tag{gae} $$
#
# $$ R_t = \hat A_t + V(s_t), \tag{gae-return} $$
#
# where $d_t$ is termination and $e_t$ is the end of the episode for either reason. Unrolled, eq. (gae) is the same as
# $\hat A_t = \sum_{l \ge 0} (\gamma\lambda)^l \delta_{t+l}$, summed up to the end of step $t$'s episode or of the
# rollout. A truncation (the time limit) cuts
# an episode that would have gone on, so $\delta_t$ bootstraps with $V(s'_t)$, the value of the true final
# observation. A termination ends it, so nothing follows. Neither lets the next episode's advantage flow back into
# this one. The rollout's own end is a cut, like a truncation. $V$ regresses on $R_t$,
#
# $$ L^{\mathrm{VF}} = \mathbb E_t\big[\tfrac12 (V(s_t) - R_t)^2\big], \tag{ppo-value-loss} $$
#
# and each minibatch step ascends
#
# $$ \begin{gathered} \mathbb E_t\big[L^{\mathrm{CLIP}}_t\big] - c_1 L^{\mathrm{VF}} + c_2\, \mathcal H[\pi_\vartheta], \\
# c_1 = 0.5,\ c_2 = 0. \end{gathered} \tag{ppo-objective} $$
#
# $c_2 = 0$ is the paper's: no entropy bonus on MuJoCo. Beyond the paper, softac's PPO uses what the common MuJoCo
# implementations add (see the Reproducibility notes).
#
# ```text
# PPO (Schulman et al. 2017):
# repeat:
#     run the policy for N = 2048 steps; store (s, u, log pi_old(u|s), r, s', terminated, truncated)
#     compute delta_t, A_t and R_t backwards through the rollout                 (td-residual), (gae), (gae-return)
#     for 10 epochs, for each minibatch of 64:
#         one Adam step up the clipped surrogate, minus the value loss            (ppo-clip), (ppo-objective)
#     throw the rollout away
# ```

# %%
for piece in [clipped_surrogate, gae, PPOTrainer.update]:
    display(source(piece))
config_source(PPOConfig)

# %% [markdown]
# ### Experiment 4: the clip region
#
# **Claims:** for $\hat A = +1$, $L^{\mathrm{CLIP}}$ equals $r$ up to $1 + \epsilon$ and is flat above it, with gradient
# 1 below and 0 above. For $\hat A = -1$ it equals $-r$ down to $1 - \epsilon$ and is flat below. A ratio that has
# moved against the advantage is never clipped. The gradients are autograd's, through softac's `clipped_surrogate`.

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
# **Figure 6.3.** PPO's clipped objective (solid) and the unclipped one (dotted), for $\hat A = +1$ (blue) and
# $\hat A = -1$ (red): flat only where the ratio has moved the way the advantage rewards.
#
# ### Experiment 5: GAE on a rollout with a truncation and a termination
#
# Six steps, $\gamma = 0.9$, $\lambda = 0.5$ ($\gamma\lambda = 0.45$). Steps 0 to 2 are one episode, cut by the time
# limit at step 2; steps 3 and 4 a second, which terminates at step 4; step 5 starts a third, which the rollout cuts.
# The rewards are $1, 1, 1, 2, 2, 0.5$; $V(s_t) = 5, 4, 3, 2, 1, 4$; $V(s'_t) = 4, 3, 6, 1, 9, 3$. The 9 at step 4 is
# what a network would say of the terminal state, which must not be used. The advantages flow backwards, and stop at
# each episode's end:
#
# ```text
# step t:      0      1      2     |  3      4      |  5
# episode:     first ------------  |  second ------ |  third
# ends:                 truncated  |     terminated |  cut by the rollout
# A flows:     A_0 <- A_1 <- A_2   |  A_3 <- A_4    |  A_5
# delta_t bootstraps with V(s'_t) at every step but 4: after a termination nothing follows
# ```
#
# By hand, eq. (td-residual) gives $\delta = -0.4, -0.3, 3.4, 0.9, 1.0, -0.8$: $\delta_2 = 1 + 0.9 \cdot 6 - 3$
# bootstraps, $\delta_4 = 2 - 1$ does not. Eq. (gae), backwards, restarts at each episode's end: $\hat A_5 = -0.8$;
# $\hat A_4 = 1.0$; $\hat A_3 = 0.9 + 0.45 \cdot 1.0 = 1.35$; $\hat A_2 = 3.4$; $\hat A_1 = -0.3 + 0.45 \cdot 3.4 =
# 1.23$; $\hat A_0 = -0.4 + 0.45 \cdot 1.23 = 0.1535$.
#
# **Claims:** softac's `gae` gives these numbers. With $\lambda = 1$ its $R_0$ is the first episode's discounted
# return, bootstrapped at its cut: $1 + 0.9 + 0.81\,(1 + 0.9 \cdot 6) = 7.084$. With $\lambda = 0$ its advantages are
# the residuals. Beside it are two wrong readings of the flags: a truncation treated as a termination, and a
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
# The two wrong readings change different steps. Treating the time limit as a termination drops $0.9 \cdot 6$ from
# $\delta_2$, and so lowers $\hat A_0$, $\hat A_1$ and $\hat A_2$: it tells the policy that the actions before a time
# limit were bad. Bootstrapping the termination adds $0.9 \cdot 9 = 8.1$ to $\delta_4$, so to $\hat A_4$, and
# $0.45 \cdot 8.1$ to $\hat A_3$: a value for what follows a terminal state, where nothing does. The first is what any
# code does that reads only Gym's old single `done` flag (Pardo et al. 2018 study its cost). On Hopper, whose episodes
# end both ways, each mistake would bias a different set of steps.
#
# ## The comparison: SAC, TD3, DDPG and PPO at 100k steps
#
# The SAC papers claim better sample efficiency than DDPG, TD3 and PPO on the MuJoCo robots. The run plan
# (`book/runs.toml`, whose experiments have names such as `ch06-td3-100k`) puts each learner on HalfCheetah-v5 (no
# termination) and Hopper-v5 (terminates when it falls) for 100k steps, three runs each. All are evaluated like SAC:
# 10 deterministic episodes every 5k steps (PPO every 10k). SAC's runs are chapter 5's. PPO also runs to 1M steps,
# since the papers' curves show it needing many more.
#
# Every off-policy learner takes SAC's 5,000 random actions before learning, so that the curves differ by the learning
# rule, not by the warm-up (see the Reproducibility notes). PPO learns only from its own actions and has no warm-up.
# Each label names its settings:
#
# * **SAC**: `SACConfig()`, the SAC paper's table (chapter 4).
# * **TD3, current authors' settings**: learning rate $3 \cdot 10^{-4}$, 256-256 networks, batch 256.
# * **DDPG, 2016 settings**: $\tau = 0.001$, batch 64, critic weight decay 0.01. This is a weak baseline (see the
#   Reproducibility notes).
# * **PPO, 2017 MuJoCo settings**: the PPO paper's MuJoCo table (rollouts of 2,048 steps, 10 epochs, clip 0.2).
#
# Three runs a side say little (chapter 5's box). So the criterion asks for complete separation on both robots at
# once: every run of one learner above every run of the other, on each robot. It is read at the last evaluation and
# on the *late means*, each run's mean over the last fifth of training (80k to 100k), which swing less. When each
# reading was fixed is in the Reproducibility notes.

# %%
plan = load_plan()
OWN_RESULTS = plan.results_root.resolve() == Path(softac.__file__).resolve().parents[1] / "book" / "results"
CH06 = [name for name in plan.experiments if name.startswith("ch06-")]
assert {plan.items_of(name)[0].run.algo for name in CH06} == {"sac", "td3", "ddpg", "ppo", "sac-v1", "sac-beta"}
TD3_PAPER = {"h-td3-paper-halfcheetah": 10_000, "h-td3-paper-hopper": 1_000}  # its paper's warm-up, per robot
ROBOTS = ["HalfCheetah-v5", "Hopper-v5"]
results = {name: plan.results(name) for name in ["ch05-robots-100k", *CH06]}
TD3_LABEL, DDPG_LABEL = "TD3, current authors' settings", "DDPG, 2016 settings"
PPO_LABEL, PPO_1M_LABEL = "PPO, 2017 MuJoCo settings", "PPO, 2017 MuJoCo settings, 1M steps"
comparison = {"SAC": (results["ch05-robots-100k"], 100_000), TD3_LABEL: (results["ch06-td3-100k"], 100_000),
              DDPG_LABEL: (results["ch06-ddpg-100k"], 100_000), PPO_LABEL: (results["ch06-ppo-100k"], 100_000),
              PPO_1M_LABEL: (results["ch06-ppo-1m"], 1_000_000)}
published_td3 = {env_id: (TD3_PUBLISHED_LABEL, TD3_PUBLISHED_100K[env_id.split("-")[0]]) for env_id in ROBOTS}
display(table(learner_rows(comparison, ROBOTS, published_td3)))

# %% [markdown]
# **Table 6.2.** Each learner's return at the end of its runs, with the ten published TD3 runs at 100k (gym's v1
# robots; ours are Gymnasium's v5). A cell shows the mean, and the worst and the best run.

# %%
def plot_robots(methods: dict, env_ids: list[str], title: str, xmax: int | None = None, published: dict | None = None):
    fig, axes = plt.subplots(1, len(env_ids), figsize=(5.5 * len(env_ids), 3.8), squeeze=False)
    drawn = {}
    for ax, env_id in zip(axes[0], env_ids):
        drawn[env_id] = plot_method_curves(ax, methods, env_id)
        if published and env_id in published:
            label, values = published[env_id]
            ax.plot([100_000] * len(values), values, "k_", ms=12, label=label)
            drawn[env_id].append(label)
        ax.set(title=env_id, xlabel="environment step", ylabel="deterministic return")
        if xmax is not None:
            ax.set_xlim(0, xmax * 1.04)
        legend_or_pending(ax, bool(drawn[env_id]))
    fig.suptitle(title)
    plt.tight_layout()
    plt.show()
    return drawn


at_100k = {k: v for k, v in comparison.items() if k != PPO_1M_LABEL}
drawn = plot_robots(at_100k, ROBOTS, "100k steps: mean over runs, band from the worst to the best run", xmax=100_000,
                    published=published_td3)
missing = {env_id: [k for k in at_100k if k not in labels] for env_id, labels in drawn.items()}
print("not plotted (no committed results on that robot):", missing)

# %% [markdown]
# **Figure 6.4.** Learning curves to 100k steps (mean over runs, band from the worst to the best run); the black dashes
# are the ten published TD3 runs (paper settings, v1 robots). On HalfCheetah, SAC and TD3 pull away from DDPG.
#
# **SAC ended above DDPG on both robots, narrowly on Hopper. Against TD3 and PPO, three runs do not settle it; ten a
# side settle one of TD3's two set-ups (next section).** Table 6.3 compares each learner with SAC at the last
# evaluation and on the late means. Chapter 5's SAC runs lie above DDPG's on both robots, at the end and on the late
# means. If the two learners were interchangeable, that would happen with probability at most 0.005 (derived in the
# Reproducibility notes). On Hopper the closest runs are only 18 apart. Against TD3 and PPO the three-run picture is
# mixed (Table 6.3): each is ahead of SAC on one robot or one reading. The Reproducibility notes give it robot by robot.

# %%
PAIRS = [("SAC", label) for label in comparison if label != "SAC"]
display(table(pair_rows(comparison, PAIRS, ROBOTS)))

# %% [markdown]
# **Table 6.3.** SAC against each learner: medians, the exact two-sided rank test's p, and whether one side's runs lie
# wholly above the other's, at the end and over the last fifth ("late means"), on each robot and on both at once.
#
# ### Ten runs a side: the declared tests
#
# Three runs cannot settle SAC against TD3, so the run plan declares the comparison as a test: ten runs a side at 100k
# steps, read by a one-sided test in the direction the SAC paper claims (chapter 5's box). There is one test for each
# of TD3's settings, `sac-above-td3-current` and `sac-above-td3-paper`; a third, `twin-above-single-critic`, belongs
# to the ablations. A test reads "pending", with the runs in so far, until every declared run is in (Table 6.4). When
# each test was declared is in the Reproducibility notes.
#
# **Against TD3 with its authors' current settings, the test is decided: SAC ends above it** (one-sided $p < 0.001$
# over both robots; it holds on each robot alone too, Table 6.4). Pick a robot, then one run of each learner on it, at
# random: SAC's is the higher about 88 times in 100 (chapter 5's probability of improvement). SAC does not win every
# pairing: one TD3 run on Hopper ended above all ten of SAC's.
#
# **Against TD3 with its paper's settings, the test is not decided: SAC is not shown to end above it** (one-sided
# $p = 0.71$). Here TD3 also keeps its paper's warm-up: 10,000 random steps on HalfCheetah and 1,000 on Hopper, where
# every other arm takes SAC's 5,000. TD3's interquartile mean is the higher on HalfCheetah, SAC's on Hopper, and each
# difference's 95% interval includes zero. A random pair favours SAC 45 times in 100, with an interval (27 to 64) that
# includes an even 50.
#
# So whether SAC is *shown* above TD3 at 100k steps depends on how TD3 is run. On HalfCheetah, TD3 at its paper's
# settings ends far above TD3 at its current ones (interquartile means 5,215 against 3,388). That comparison came after
# the runs. The two arms differ in four settings at once (learning rate, networks, batch and warm-up), so it cannot say
# which one matters. The Reproducibility notes give both tests robot by robot.
#
# **The third test, `twin-above-single-critic`, is not decided: two critics are not shown to end above one** on
# Hopper at 100k (one-sided $p = 0.12$, ten runs a side). The twin critics' median is 777 against one critic's 567,
# and a random pair favours the twins 66 times in 100, with an interval (40 to 89) that includes an even 50.

# %%
# what the text says of each test: "pending", "decided" or "not decided"
STATED = {"sac-above-td3-current": "decided", "sac-above-td3-paper": "not decided",
          "twin-above-single-critic": "not decided"}
assert {name for name, h in plan.hypotheses.items() if h.chapter == 6} == set(STATED)
readings = {name: read_hypothesis(plan, name) for name in STATED}
stale = []  # tests that completed after the text was written (only on made-up results: the book's own fail below)
for name, reading in readings.items():
    state = "pending" if not reading.complete else "decided" if reading.decided else "not decided"
    if state != STATED[name]:
        # On the book's own results a completed test fails the chapter until its sentences (this section, the
        # ablations' headline, What we learned) and STATED are rewritten. A made-up result in the chapter's tests
        # prints a note instead, so that the test can show the reading.
        assert not OWN_RESULTS, f"{name} is {state}: the text calls it {STATED[name]}"
        stale.append(name)
        if reading.complete:
            print(f"note: {name} is complete ({'decided' if reading.decided else 'not decided'}, p = "
                  f"{reading.comparison.p:.3g}) since this chapter's text was written; the text above still calls it "
                  f"{STATED[name]}")
        else:  # made-up results that leave out runs the book has
            print(f"note: {name} is pending on these results; the text above calls it {STATED[name]}")
    for task, (a, b) in reading.scores.items():
        if OWN_RESULTS and a and b and not reading.complete:  # "so far they overlap": more runs keep it true
            assert min(a.values()) < max(b.values()) and min(b.values()) < max(a.values()), (name, task)


display(table(verdict_rows(readings.values())))
twin_reading = readings["twin-above-single-critic"]
if OWN_RESULTS and twin_reading.complete:  # the paragraph on the third test, number by number
    twin_c = twin_reading.comparison
    assert f"{twin_c.p:.2f}" == "0.12" and round(100 * twin_c.probability) == 66
    assert [round(100 * x) for x in twin_c.probability_interval] == [40, 89]
    assert [round(float(np.median(list(side.values())))) for side in twin_reading.scores["Hopper-v5"]] == [777, 567]

# %% [markdown]
# **Table 6.4.** The chapter's declared comparisons: the runs in so far of ten a side, each side's median and, once
# complete, the difference of interquartile means with its 95% interval and the one-sided p. "Decided" means that
# the test rejects "no difference" at 5% in the declared direction.
#
# With ten times the steps, PPO still ends below every SAC run at 100k on HalfCheetah. On Hopper its last fifth lies
# above SAC's (Table 6.5 and Figure 6.5, in the Reproducibility notes).

# %% [markdown]
# ## Ablations: what each part of SAC buys
#
# Each ablation changes one piece of `SACConfig()` and runs three times on Hopper-v5 for 100k steps. Each is compared
# with SAC as it is, run by the same code on the same seeds (`ch06-twin-q`; see the Reproducibility notes). Hopper is
# the cheapest robot whose episodes end when it falls, where we expect exploration and critic bias to matter most.
# Each ablation asks one question:
#
# * **Fixed temperature** ($\alpha = 0.2$, as in OpenAI's Spinning Up and SAC v1, or 0.05): does learning $\alpha$
#   (chapter 4's eq. (log-temperature-loss)) earn its place? A learned $\alpha$ falls as the entropy comes down to its
#   target, so the bonus weighs less as training goes on; a fixed one keeps its weight (Figure 6.6, right).
# * **One critic** instead of the minimum of two: nothing then cuts the critic's upward errors, so we expect it to
#   overestimate; the next section measures that.
# * **The target entropy** halved or doubled ($-1.5$ and $-6$ on Hopper's three joints, against $-3$): how sensitive
#   is SAC to its one heuristic setting? $-1.5$ demands more randomness, so $\alpha$ must stay higher; $-6$ less.
# * **SAC v1**: the value network *and* a fixed $\alpha = 0.2$. Beside the run at a fixed $\alpha = 0.2$ it changes
#   only the value network (the Reproducibility notes check the other settings).
#
# **At three runs, none of these is separated from SAC; chapter 5's box says why that is weak evidence either way.**
# No single piece, taken away, visibly breaks SAC on Hopper by 100k steps; that does not make the pieces useless.
# SAC's own runs ended far apart, from 410 to 838, so three runs can show only an effect of about that size. Nor is
# SAC v1 separated from the fixed $\alpha = 0.2$. The temperature did move as expected, higher for $-1.5$ and lower
# for $-6$ (Figure 6.6, right; the Reproducibility notes read it run by run).

# %%
REFERENCE = "SAC (ch06-twin-q)"
ablations = {REFERENCE: (plan.results("ch06-twin-q"), 100_000),
             "SAC (chapter 5)": (results["ch05-robots-100k"], 100_000),
             "fixed alpha 0.2": (results["ch06-fixed-alpha-0.2"], 100_000),
             "fixed alpha 0.05": (results["ch06-fixed-alpha-0.05"], 100_000),
             "one critic": (results["ch06-single-q"], 100_000),
             "target entropy -1.5": (results["ch06-target-entropy-half"], 100_000),
             "target entropy -6": (results["ch06-target-entropy-double"], 100_000),
             "SAC v1 (V, alpha 0.2)": (results["ch06-sac-v1-100k"], 100_000)}
CHANGES = {REFERENCE: "nothing: SAC as it is", "SAC (chapter 5)": "nothing: earlier code (Reproducibility notes)",
           "fixed alpha 0.2": "alpha fixed at 0.2", "fixed alpha 0.05": "alpha fixed at 0.05",
           "one critic": "one critic, no minimum", "target entropy -1.5": "target entropy halved",
           "target entropy -6": "target entropy doubled", "SAC v1 (V, alpha 0.2)": "a V network and alpha fixed at 0.2"}
ablation_stats = method_statistics(ablations, "Hopper-v5")
reference_sac = ablation_stats[REFERENCE]
if OWN_RESULTS:  # "far apart", as the prose says (of the book's runs)
    assert reference_sac.best - reference_sac.worst > 0.5 * reference_sac.median
if ablation_stats["SAC (chapter 5)"] is not None:
    chapter5_sac = ablation_stats["SAC (chapter 5)"]
    assert chapter5_sac.best - chapter5_sac.worst > 0.5 * chapter5_sac.median
v1_against_fixed = (ablation_stats["fixed alpha 0.2"], ablation_stats["SAC v1 (V, alpha 0.2)"])
if all(s is not None and s.n_seeds >= 2 for s in v1_against_fixed):
    print(f"the value network alone: SAC v1 against fixed alpha 0.2, p = "
          f"{rank_test_p(v1_against_fixed[0].returns, v1_against_fixed[1].returns):.2f} (two-sided)")
display(table(variant_rows(ablations, REFERENCE, "Hopper-v5", CHANGES)))

# %% [markdown]
# **Table 6.6.** The ablations on Hopper-v5 at 100k steps against SAC by the same code (exact two-sided rank test).

# %%
TEMPERATURES = {"SAC (ch06-twin-q), target -3": "ch06-twin-q", "target entropy -1.5": "ch06-target-entropy-half",
                "target entropy -6": "ch06-target-entropy-double"}
alpha_curves = {label: column_by_seed(plan.rows(name), "alpha", "Hopper-v5") for label, name in TEMPERATURES.items()}
if OWN_RESULTS:  # Figure 6.6, right: where the learned temperature starts and where it goes
    twin_alpha = alpha_curves["SAC (ch06-twin-q), target -3"]
    at_20k = twin_alpha["values"][:, list(twin_alpha["steps"]).index(20_000)]
    assert (at_20k < 0.11).all() and 0.05 <= twin_alpha["values"][:, -1].max() < 0.2  # below 0.2 after 20k steps
    assert all(c["values"][:, 0].tolist() == [1.0] * 3 for c in alpha_curves.values())  # each starts at 1

fig, axes = plt.subplots(1, 2, figsize=(12, 3.8))
reference_runs = ablation_stats[REFERENCE]
if reference_runs is not None:
    axes[0].axvspan(reference_runs.worst, reference_runs.best, color="gray", alpha=0.2, label=f"{REFERENCE}: its range")
for row, (label, stats_) in enumerate(ablation_stats.items()):
    if stats_ is not None:
        axes[0].plot(stats_.returns, [row] * stats_.n_seeds, "o", color="C0" if label.startswith("SAC") else "C1")
axes[0].set_yticks(range(len(ablation_stats)), list(ablation_stats), fontsize=8)
axes[0].invert_yaxis()
axes[0].set(xlabel="return at 100k (one dot a run)", title="Hopper-v5 ablations")
for label, curve in alpha_curves.items():
    if curve is not None:
        plot_learning_curves(axes[1], curve["steps"], curve["values"], label=f"{label} (learned)")
for fixed in (0.2, 0.05):
    axes[1].axhline(fixed, color="gray", ls="--", lw=0.8)
    axes[1].text(100_000, fixed, f"fixed {fixed}", fontsize=7, va="bottom", ha="right")
axes[1].set(yscale="log", xlabel="environment step", ylabel="temperature alpha", title="the temperature over training",
            xlim=(0, 104_000))
for ax in axes:
    if ax.get_legend_handles_labels()[0]:
        ax.legend(fontsize=7)
plt.tight_layout()
plt.show()

# %% [markdown]
# **Figure 6.6.** Left: each ablation's runs at 100k steps on Hopper-v5 (one dot a run), over the range of SAC's own
# runs (grey); look for a variant whose dots all lie on one side of the grey band: there is none. Right: the learned
# temperature (mean over runs, band from the lowest to the highest), against the two fixed values (dashed).
#
# ## Twin against single Q: the overestimation, measured
#
# Chapter 4 measured in a toy model how a single critic overestimates, and how much of that the minimum of two
# removes. On a robot two questions remain: how large is the bias, and do the returns follow it?
# `softac.lab.diagnostics` compares the critic's value at each state and action visited by the policy (for SAC, the
# stochastic one) with what that value should be.
#
# SAC's critic is a *soft* Q-function. The fixed point of chapter 4's eq. (soft-q-target) is the expected discounted
# reward plus the entropy bonus of every *later* action: none for the action it is given, and none after a
# termination. Unrolled one step at a time (the steps are in the Reproducibility notes), it is
#
# $$ \begin{aligned} & Q^\pi(s_t, a_t) = \mathbb E\Big[r_t + \sum_{k \ge 1} \gamma^k \big(r_{t+k} \\
# &\quad {}- \alpha \log\pi(a_{t+k} \mid s_{t+k})\big)\Big], \end{aligned} \tag{soft-mc-return} $$
#
# with $\log\pi$ in chapter 4's normalised units and $\alpha$ the temperature at the time of the measurement. One
# episode's sum inside the expectation is the soft Monte-Carlo return $G^{\mathrm{soft}}_t$; its plain part $G_t =
# \sum_k \gamma^k r_{t+k}$ is reported beside it. The bias is the mean, over the visited states, of
#
# $$ b_t = \min_j Q_{\theta_j}(s_t, a_t) - G^{\mathrm{soft}}_t, \tag{overestimation} $$
#
# the critic as the actor uses it (a single critic is itself). Its mean estimates the critic's mean error on the
# policy's own states and actions, since a terminated episode's soft return is an unbiased sample of
# $Q^\pi(s_t, a_t)$. That error is not only overestimation: a critic that lags behind an improving policy carries the
# lag too, with one critic or two.
#
# **Which states count.** A time limit $T$ cuts the sum, although training bootstraps there. A state $T - t$ steps
# before the cut misses the tail $\gamma^{T-t} V(s_T)$. That is more than 1% of $V(s_T)$ unless $T - t \ge H =
# \lceil \log 0.01 / \log\gamma \rceil$, which is 459 at $\gamma = 0.99$. So the measurement counts, in *every*
# episode, only the states $t \le T - H$: on Hopper, $t \le 1{,}000 - 459 = 541$, the first 542 of its 1,000.
#
# ```text
# t:        0 ........................ 541 | 542 ................. 999 | time limit T = 1,000
# counted:  yes, in every episode          | no, in every episode      | (the tail gamma^(T-t) V(s_T) > 1%)
# ```
#
# The rule looks only at $t$, never at how the episode went on; counting late states only in episodes that
# terminated would read the bias high (see the Reproducibility notes). The measurement runs evaluation episodes of its
# own, which leave training untouched. Experiment 6, in the Reproducibility notes, checks it on a hand case. The code,
# line for line:

# %%
for piece in [discounted_returns, counted_states, overestimation_from, overestimation]:
    display(source(piece))

# %% [markdown]
# ### The experiment: one critic against two on Hopper-v5
#
# Evidence that the minimum of two removes an overestimation would be every one-critic run's bias at 100k above every
# twin run's, and above zero. A stricter reading also holds (see the Reproducibility notes). That the bias costs
# return needs more: every one-critic run's return below every twin's.
# The Beta policy's twin critics are measured the same way; their row is printed beside, not tested.
#
# **One critic overestimates; the minimum of two does not.** For SAC, this is the reason for its second critic, seen
# on a robot. Every one-critic run's bias lies above every twin run's, and each is more than 100 above zero over 80k
# to 100k: in each run its $Q$ is about twice the soft return it estimates. The twin critics' bias is small and
# slightly negative, $-17$ ($-31$ to $0.7$): on average an underestimate of about a tenth of their $Q$. The returns do
# not show it: with ten runs a side, the declared test `twin-above-single-critic` does not decide (Table 6.4,
# $p = 0.12$).

# %%
OVERESTIMATION = {"two critics (min)": "ch06-twin-q", "one critic": "ch06-single-q"}
MEASURED = {**OVERESTIMATION, "two critics, Beta policy": "ch06-sac-beta-100k"}  # the Beta's row: beside, not tested
LATE = (80_000, 100_000)  # one evaluation's bias is noisy (it can swing by tens between two): its sign over five
bias_by_label = {label: plan.rows(name) for label, name in MEASURED.items()}
bias_stats = {label: column_statistics(rows, "bias", "Hopper-v5", 100_000) for label, rows in bias_by_label.items()}
late_bias = {label: late_column_means(rows, "bias", "Hopper-v5", LATE) for label, rows in bias_by_label.items()}
for label, means in late_bias.items():
    print(f"{label}: mean bias over the five evaluations from {LATE[0] // 1000}k to {LATE[1] // 1000}k, per run: "
          + ("no run has all five yet" if means is None else
             f"{', '.join(f'{m:+.1f}' for m in means)} ({int((means > 0).sum())} of {len(means)} above zero)"))
one_bias, two_bias = bias_stats["one critic"], bias_stats["two critics (min)"]
at_100k_by_seed = {c: column_by_seed(bias_by_label["one critic"], c, "Hopper-v5")
                   for c in ("q_estimate", "soft_mc_return")}
q_over_soft = None  # per one-critic run: its Q over its soft return at 100k
if all(c is not None and 100_000 in c["steps"] for c in at_100k_by_seed.values()):
    q_over_soft = np.divide(*(c["values"][:, list(c["steps"]).index(100_000)] for c in at_100k_by_seed.values()))
    print("one critic, Q over its soft return at 100k, per run:", ", ".join(f"{r:.2f}" for r in q_over_soft))
if one_bias is not None and two_bias is not None:
    print(f"one critic against two, bias at 100k: {'every one-critic run above every twin run' if one_bias.worst > two_bias.best else 'the runs overlap'}"
          f" (p = {rank_test_p(one_bias.returns, two_bias.returns):.2f}, two-sided)")
display(table(bias_rows(bias_by_label, "Hopper-v5", 100_000)))

# %% [markdown]
# **Table 6.7.** The critic's value, the soft and plain Monte-Carlo returns (means over runs), and the bias,
# eq. (overestimation), on Hopper-v5 at 100k steps.

# %%
fig, axes = plt.subplots(1, 2, figsize=(11, 3.6))
for label, rows in bias_by_label.items():
    for ax, column in zip(axes, ("bias", "q_estimate")):
        curve = column_by_seed(rows, column, "Hopper-v5")
        if curve is not None:
            plot_learning_curves(ax, curve["steps"], curve["values"], label=f"{label}, seeds {curve['seeds']}")
    soft = column_by_seed(rows, "soft_mc_return", "Hopper-v5")
    if soft is not None:
        axes[1].plot(soft["steps"], np.nanmean(soft["values"], axis=0), ls=":", label=f"{label}: soft MC return")
axes[0].axhline(0, color="gray", lw=0.6)
axes[0].set(title="eq. (overestimation): critic minus soft return", xlabel="environment step", ylabel="bias")
axes[1].set(title="the critic's estimate and the soft return", xlabel="environment step", ylabel="value")
for ax in axes:
    legend_or_pending(ax)
plt.tight_layout()
plt.show()

# %% [markdown]
# **Figure 6.7.** The bias over training (left); the critic's estimate (solid) and its soft return (dotted, right).
# The single critic climbs away from its soft return; the twin critics stay close to theirs.
#
# Every learner here is evaluated with its deterministic action, although SAC optimises the stochastic policy. On
# Hopper at 100k steps, evaluating with sampled actions instead gives no consistent difference, for either policy
# family (see the Reproducibility notes).

# %% [markdown]
# ## The policy family: a Beta policy against the tanh-Gaussian
#
# The squashed Gaussian is one way to put a distribution on the box. A critique of SAC among the book's sources,
# Peruvemba's (see the Reproducibility notes), suggests that bounded actions may suit the Beta distribution better.
# It lives on an interval, and Chou et al. 2017 found that it helped a policy-gradient learner. `softac.beta.SACBeta`
# is SAC with that one piece changed. Per action dimension its actor outputs two concentrations, $p$ and $q$ (the
# Beta's usual $\alpha$ and $\beta$, renamed because $\alpha$ here is the temperature):
#
# $$ \begin{aligned} p(s) &= 1 + \operatorname{softplus}(z_p(s)), \\
# q(s) &= 1 + \operatorname{softplus}(z_q(s)), \end{aligned} \tag{beta-concentrations} $$
#
# with $z_p, z_q$ the network's two outputs. Both concentrations are above 1, so that each density is unimodal and
# vanishes at both ends (Chou et al.'s choice). A sample $x \sim \mathrm{Beta}(p, q)$ on $(0, 1)$ becomes the
# normalised action $\tilde a = 2x - 1$, and the environment's $a = c + h \odot \tilde a$, as for the tanh-Gaussian.
# Every $\log\pi$ in SAC is measured in these normalised units (chapter 4). Each coordinate's Jacobian is
# $d\tilde a / dx = 2$, so
#
# $$ \begin{aligned} & \log\pi(\tilde a \mid s) = \sum_i \Big[(p_i - 1)\log x_i \\
# &\quad {}+ (q_i - 1)\log(1 - x_i) \\
# &\quad {}- \log B(p_i, q_i) - \log 2\Big], \end{aligned} \tag{beta-log-prob} $$
#
# $$ \begin{aligned} & \mathcal H[\tilde a] = \sum_i \Big[\log B(p_i, q_i) \\
# &\quad {}- (p_i - 1)\psi(p_i) - (q_i - 1)\psi(q_i) \\
# &\quad {}+ (p_i + q_i - 2)\psi(p_i + q_i) \\
# &\quad {}+ \log 2\Big], \end{aligned} \tag{beta-entropy} $$
#
# with $B$ the Beta function and $\psi$ the digamma function (the Reproducibility notes check both against SciPy).
# Sampling is reparameterised (torch's `Beta.rsample`; see the Reproducibility notes), so the actor's gradient flows
# through the action as chapter 1's eq. (reparameterisation) does for the Gaussian. The deterministic action is the
# mean, $x = p / (p + q)$.
#
# Everything else is SAC's: the `update` is inherited, and the losses call the Beta's `policy`. The target entropy
# stays $-\dim\mathcal A$. The reason: both families' $\log\pi$ are densities of the same normalised action on
# $[-1, 1]^{\dim\mathcal A}$. An entropy measured there describes the action's spread, whichever family made it. No
# distribution on the box has more than $\dim\mathcal A \log 2$ (the uniform one). The Beta approaches that bound as
# $p, q \to 1$; the tanh-Gaussian's largest is about 0.68 per dimension (Experiment 7).

# %%
for piece in [beta_concentrations, beta_log_prob, beta_entropy, SACBeta.policy]:
    display(source(piece))
config_source(SACBetaConfig)

# %% [markdown]
# ### Experiment 7: what each family can do near the bounds
#
# **Claims.** (a) The entropy target limits both families alike. Take one action dimension and a mean action $m$
# between 0 and 0.98 (normalised). Ask for the largest entropy a tanh-Gaussian with that mean can have, and the
# largest a Beta can have: the two differ by less than 0.1 nats (at $m = 0$: about 0.68 against $\log 2 \approx
# 0.693$). For both
# families it is below the target $-1$ at every $m \ge 0.9$. So at an entropy of $-1$ per dimension, neither family
# can put its mean action within 10% of the bound.
#
# (b) They differ in shape. At the same mean (0.8) and entropy ($-1$), the Beta puts more than 100 times the
# tanh-Gaussian's probability within 0.01 of the bound: its tail there is polynomial, $(1 - x)^{q - 1}$. A
# tanh-Gaussian can also have a density that *rises* towards both bounds, which a Beta with both concentrations above
# 1 cannot. With $\sigma$ the Gaussian's spread before the tanh, two tanh-Gaussians of mean 0 reach an entropy of 0.3:
# a narrow one, $\sigma \approx 0.37$, and a wide one, $\sigma \approx 1.66$, whose density rises at both ends.
#
# The tanh-Gaussian's mean and entropy come from quadrature (see the Reproducibility notes).

# %%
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
print(f"(a) largest entropy at a given mean, tanh-Gaussian minus Beta: at most "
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
print(f"(b) mean {mean_action}, entropy {entropy_target}: tanh-Gaussian mu = {mu_match:.3f}, sigma = {sigma_match:.3f}; "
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
axes[0].plot(means, widest_pairs[:, 1], "--", label=r"Beta, $p, q > 1$")
axes[0].axhline(-1, color="gray", lw=0.6, label=r"target entropy $-\dim\mathcal{A}$ (one dimension)")
axes[0].set(xlabel="mean action (normalised)", ylabel="largest entropy", title="(a) the most spread at a given mean")
y_grid = np.linspace(-0.999, 0.999, 801)
axes[1].plot(y_grid, tanh_gaussian_density(y_grid, mu_match, sigma_match), label="tanh-Gaussian")
axes[1].plot(y_grid, beta_dist(a_match, b_match, loc=-1, scale=2).pdf(y_grid), "--", label="Beta")
axes[1].set(xlabel=r"normalised action $\tilde a$", ylabel="density", yscale="log", ylim=(1e-6, 10),
            title=f"(b) mean {mean_action}, entropy {entropy_target}")
for s, style in ((narrow, "-"), (wide, "-")):
    axes[2].plot(y_grid, tanh_gaussian_density(y_grid, 0.0, s), style, label=f"tanh-Gaussian, sigma {s:.2f}")
axes[2].plot(y_grid, beta_dist(symmetric, symmetric, loc=-1, scale=2).pdf(y_grid), "--", label="Beta")
axes[2].set(xlabel=r"normalised action $\tilde a$", ylabel="density", ylim=(0, 3), title="(b) mean 0, entropy 0.3")
for ax in axes:
    ax.legend(fontsize=7)
plt.tight_layout()
plt.show()

# %% [markdown]
# **Figure 6.9.** Left: each family's largest entropy at a given mean. Middle: both at one mean and entropy (log
# scale): the Beta reaches closer to the bound. Right: a wide tanh-Gaussian piles its mass at both bounds.
#
# So the Beta does not keep actions away from the bounds: at the mean and entropy tested it reaches closer to them
# than the tanh-Gaussian does. What it cannot do is put its mass at both ends at once. Whether either matters on a
# robot is for the runs to say. (A learning test shows that it learns with SAC's update: Reproducibility notes.)
#
# **The experiment** (`ch06-sac-beta-100k`): three runs on Hopper-v5 at 100k steps, beside both sets of tanh-Gaussian
# SAC runs. Evidence would be every Beta run above, or below, every run of both sets.
#
# **The three Beta runs do not tell the two families apart.** They end far apart, from 677 to 1,577, and overlap both
# tanh-Gaussian sets (Table 6.10). Their twin critics' bias overlaps the tanh-Gaussian's (Table 6.7; see the
# Reproducibility notes): at three runs, no difference between the families' critics is visible.

# %%
family = {"SAC, tanh-Gaussian (chapter 5)": (results["ch05-robots-100k"], 100_000),
          "SAC, tanh-Gaussian (ch06-twin-q)": (plan.results("ch06-twin-q"), 100_000),
          "SAC, Beta policy": (plan.results("ch06-sac-beta-100k"), 100_000)}
FAMILY_CHANGES = {"SAC, tanh-Gaussian (chapter 5)": "nothing: earlier code", "SAC, tanh-Gaussian (ch06-twin-q)":
                  "nothing: SAC as it is", "SAC, Beta policy": "a Beta policy instead of the tanh-Gaussian"}
family_stats = method_statistics(family, "Hopper-v5")
beta_stats, gaussian_sets = family_stats["SAC, Beta policy"], [family_stats[k] for k in family if "tanh" in k]
if beta_stats is None or beta_stats.n_seeds < 3 or any(g is None for g in gaussian_sets):
    print(f"the test (every Beta run above, or below, every run of both tanh-Gaussian sets) waits for the Beta's "
          f"three runs ({0 if beta_stats is None else beta_stats.n_seeds} committed at 100k)")
else:
    above = all(beta_stats.worst > g.best for g in gaussian_sets)
    below = all(beta_stats.best < g.worst for g in gaussian_sets)
    print("every Beta run above (or below) every run of both tanh-Gaussian sets: "
          + ("yes, the Beta above" if above else "yes, the Beta below" if below else "no"))
display(table(variant_rows(family, "SAC, tanh-Gaussian (ch06-twin-q)", "Hopper-v5", FAMILY_CHANGES)))

# %% [markdown]
# **Table 6.10.** The Beta policy against both sets of tanh-Gaussian SAC runs on Hopper-v5 at 100k steps.

# %%
plot_robots(family, ["Hopper-v5"], "The policy family on Hopper-v5, 100k steps", xmax=100_000);

# %% [markdown]
# **Figure 6.10.** The Beta policy's learning curves beside the tanh-Gaussian's on Hopper-v5; compare
# the bands at 100k with Table 6.10.
#
# The SAC papers also say that DDPG-style learners are brittle to their hyperparameters and SAC less so. A small
# learning-rate sweep on Pendulum-v1 supports neither side (see the Reproducibility notes).

# %% [markdown]
# ## What we learned
#
# * **Each learner is a few changes to another, and the hand cases check each change.** TD3 adds to DDPG target
#   smoothing, the minimum of two critics and a delayed actor. SAC v1 changes more: a stochastic tanh-Gaussian actor,
#   the entropy bonus, a soft value network, no smoothing and no delay. SAC drops $V$ (one target fewer lagging behind
#   another) and learns $\alpha$. PPO drops the replay buffer and clips a probability ratio. Target smoothing cut a
#   spurious spike to a quarter of its height; GAE must tell a time limit from a fall.
# * **At 100k steps SAC ended above DDPG (2016 settings, a weak baseline) on both robots, narrowly on Hopper. Against
#   TD3, whether SAC is shown ahead depends on how TD3 is run.** With ten runs a side, SAC ends above TD3 at its
#   authors' current settings (`sac-above-td3-current`, $p < 0.001$), but is not shown above TD3 at its paper's
#   settings and warm-up (`sac-above-td3-paper`, $p = 0.71$). At current settings our TD3 ends below all ten of its
#   authors' published HalfCheetah runs; at the paper's, among them (v5 against v1 robots; Reproducibility notes).
#   Against PPO three runs do not settle it.
# * **A critic's bias can be measured against the soft Monte-Carlo return, counting only states far enough from the
#   time limit.** Measured so, one critic overestimated: its $Q$ was about twice its soft return in each of its three
#   runs. The twin critics' bias was small and slightly negative. Ten runs a side did not show that the
#   overestimation costs return by 100k (`twin-above-single-critic`, not decided, $p = 0.12$).
# * **The Beta policy meets the same entropy limits as the tanh-Gaussian, but a different shape.** It reaches closer
#   to the bound at the same mean and entropy; only the tanh-Gaussian can pile its mass at both ends. On Hopper its
#   three runs are not separated from SAC's.
# * **At three runs, no ablation is separated from SAC, and neither evaluation wins on every run.** Fixed
#   temperatures, a halved or doubled target entropy and the value network all overlap SAC's own runs on Hopper, and
#   the learning-rate sweep does not show either learner as more brittle. Deterministic and sampled actions gave no
#   consistent difference. That is weak evidence either way (chapter 5's box).
#
# The cell below checks these sentences, and the headlines above, against the committed results.

# %%
def ordered(a, b) -> bool:
    """Every run of one set above every run of the other (SeedStatistics or arrays of runs' values)."""
    runs_of = lambda x: x.returns if hasattr(x, "returns") else x  # noqa: E731
    return separation_everywhere([(runs_of(a), runs_of(b))]) is not None


def on_both_robots(label: str, reference: str = "SAC") -> dict:
    """The criterion on both robots at once, at the final evaluation and on the late means: (direction, p) or None."""
    at_end, late = [], []
    for env_id in ROBOTS:
        stats = method_statistics(comparison, env_id)
        at_end.append((stats[reference].returns, stats[label].returns))
        late.append(tuple(late_means(comparison[name][0][env_id], comparison[name][1]) for name in (reference, label)))
    return {"at the end": separation_everywhere(at_end), "late means": separation_everywhere(late),
            "late": dict(zip(ROBOTS, late))}


complete = {name: experiment_state(plan, name).complete for name in ["ch05-robots-100k", *CH06]}
if all(done for name, done in complete.items() if name != "ch06-sac-beta-100k"):
    # the comparison: DDPG on both robots at both readings; no other learner ordered on both
    both = {label: on_both_robots(label) for label in comparison if label != "SAC"}
    assert both[DDPG_LABEL]["at the end"][0] == both[DDPG_LABEL]["late means"][0] == 1
    assert math.isclose(both[DDPG_LABEL]["at the end"][1], 0.005)  # "at most 0.005"
    assert len(both) == 4 and math.isclose(len(both) * both[DDPG_LABEL]["at the end"][1], 0.02)  # "four ... 0.02"
    assert all(both[label][when] is None for label in (TD3_LABEL, PPO_LABEL, PPO_1M_LABEL)
               for when in ("at the end", "late means"))
    cheetah, hopper_ = (method_statistics(comparison, env_id) for env_id in ROBOTS)
    late = {label: both[label]["late"] for label in both}
    assert not ordered(cheetah["SAC"], cheetah[TD3_LABEL]) and not ordered(*late[TD3_LABEL]["HalfCheetah-v5"])
    assert hopper_["SAC"].worst > hopper_[TD3_LABEL].best and not ordered(*late[TD3_LABEL]["Hopper-v5"])
    assert cheetah["SAC"].worst > cheetah[PPO_LABEL].best and hopper_[PPO_LABEL].iqm > hopper_["SAC"].iqm
    assert not ordered(hopper_["SAC"], hopper_[PPO_LABEL])
    assert cheetah["SAC"].worst > cheetah[PPO_1M_LABEL].best and not ordered(hopper_["SAC"], hopper_[PPO_1M_LABEL])
    sac_late, ppo_1m_late = late[PPO_1M_LABEL]["Hopper-v5"]
    assert ppo_1m_late.min() > sac_late.max() and round(hopper_[PPO_1M_LABEL].worst) == 1_031
    # the ablations: none separated from SAC by the same code, nor SAC v1 from the fixed temperature it shares
    assert not any(ordered(reference_sac, stats_) for stats_ in ablation_stats.values())
    assert not ordered(ablation_stats["fixed alpha 0.2"], ablation_stats["SAC v1 (V, alpha 0.2)"])
    assert (round(reference_sac.worst), round(reference_sac.best)) == (410, 838)
    # the overestimation
    one, two = bias_stats["one critic"], bias_stats["two critics (min)"]
    assert one.worst > two.best and round(two.iqm) == -17 and two.iqm < 0 < two.best < 1
    assert (round(two.worst), round(two.best, 1)) == (-31, 0.7)  # "-17 (-31 to 0.7)"
    assert (round(one.worst), round(one.best)) == (134, 163)  # the Reproducibility notes' "134 to 163"
    assert [round(m, 1) for m in (late_bias["one critic"].min(), late_bias["one critic"].max())] == [111.5, 174.5]
    assert late_bias["one critic"] is not None and len(late_bias["one critic"]) == 3 and (late_bias["one critic"] > 100).all()
    q_one, soft_one = (column_statistics(bias_by_label["one critic"], c, "Hopper-v5", 100_000).iqm
                       for c in ("q_estimate", "soft_mc_return"))
    q_two = column_statistics(bias_by_label["two critics (min)"], "q_estimate", "Hopper-v5", 100_000).iqm
    assert 1.7 < q_one / soft_one < 2.5 and 0.05 < -two.iqm / q_two < 0.15  # "about twice", "on average a tenth"
    assert q_over_soft is not None and len(q_over_soft) == 3 and ((1.7 < q_over_soft) & (q_over_soft < 2.5)).all()
    returns_stats = method_statistics({label: (plan.results(name), 100_000) for label, name in OVERESTIMATION.items()},
                                      "Hopper-v5")
    assert not ordered(returns_stats["one critic"], returns_stats["two critics (min)"])
    # the two evaluations of the tanh-Gaussian, at 100k and in the look at 300k
    assert len({np.sign(d - s_) for d, s_ in paired_evaluations(plan, "ch06-twin-q", "Hopper-v5", 100_000).values()}) == 2
    # the policy family (once its three runs are in)
    if complete["ch06-sac-beta-100k"]:
        beta_ = family_stats["SAC, Beta policy"]
        assert (round(beta_.worst), round(beta_.best)) == (677, 1_577)
        assert not any(ordered(beta_, g) for g in gaussian_sets)
        assert all(math.isclose(rank_test_p(beta_.returns, g.returns), 0.7) for g in gaussian_sets)
        beta_bias = bias_stats["two critics, Beta policy"]
        assert beta_bias.worst < two.best and beta_bias.best > two.worst  # the two ranges overlap
        beta_pairs = paired_evaluations(plan, "ch06-sac-beta-100k", "Hopper-v5", 100_000)
        assert len(beta_pairs) == 3 and len({np.sign(d - s_) for d, s_ in beta_pairs.values()}) == 2
    print("every sentence of the list above holds on the committed results"
          + (", except those on the declared tests listed below" if stale else "")
          + " (the declared tests' verdicts in Table 6.4; their figures and the published TD3 runs' in the "
            "Reproducibility notes' cells)")
else:  # only simulated results (the chapter's tests) may be incomplete: the book's own are not
    assert not OWN_RESULTS, {name: done for name, done in complete.items() if not done}
    print("not every experiment of this chapter is complete: the list above is not checked")
if stale:  # made-up results only: say loudly which sentences are behind
    print("NOT CHECKED: the sentences on these declared tests, whose state on these results is not the text's:",
          ", ".join(stale))

# %% [markdown]
# ## Exercises
#
# `exercises/ch06_baselines.py` has four functions to write; grade them with
#
# ```
# softac grade ch06
# ```
#
# 1. `td3_target(rew, terminated, truncated, next_mu, eps, target_q1, target_q2, gamma, policy_noise, noise_clip)`:
#    eqs. (td3-smoothing) and (td3-target). `next_mu` is the target actor's output and `eps` the noise, both in
#    normalised units; the two target critics are passed as callables that take $a'$ and return $Q'_j(s', a')$. The
#    grader compares it with softac's TD3 on a batch where both clips matter and some rows are terminated, truncated,
#    or both. A row that is both is a termination: it does not bootstrap.
# 2. `ppo_clip_objective`: eq. (ppo-clip) per sample, to be maximised, and differentiable in the ratio. The grader
#    checks its values and its gradient (zero exactly where the clip holds).
# 3. `gae`: eqs. (td-residual), (gae) and (gae-return) over a rollout with truncations, terminations, a step that is
#    both, and a cut at the rollout's end. The grader compares with the unrolled form given beside eq. (gae),
#    $\sum_l (\gamma\lambda)^l \delta_{t+l}$ over the rest of each step's episode.
# 4. `ou_stationary_variance`: eq. (ou-stationary-variance), and a `ValueError` where the discretised process has no
#    stationary law (look back at the condition $0 < \theta\Delta t < 2$ above the equation).

# %% [markdown]
# ## Reproducibility notes
#
# What a careful reader may want to audit, out of the student's way: where each experiment stands, that its runs used
# the plan's settings, what the learning tests check, the derivations and code checks the text skips, the comparisons
# and the ablations run by run, two side experiments (deterministic against stochastic evaluation, and the
# learning-rate sweep), how the overestimation measurement came to count what it counts, and how the three-run
# comparisons were read.
#
# ### Where each experiment stands
#
# Each experiment's state is read from the committed results. An experiment that has not run says so, with the
# compute it needs.

# %%
states = {name: experiment_state(plan, name) for name in ["ch05-robots-100k", *CH06, *TD3_PAPER]}
for state in states.values():
    print(state.note())
    assert ("not run yet" in state.note()) == (not state.started)

# %% [markdown]
# ### The runs used the plan's settings
#
# Every committed run of the chapter's experiments is read back from its metadata and compared with the plan's
# configuration; a run that drifted from the plan fails here. `fused_update` is left out of SAC's comparison, since it
# chooses how SAC computes its step, not what (chapter 4).

# %%
checked = set()  # (results folder, robot, seed): a run that two experiments share is checked once
for name, by_env in results.items():
    item = plan.items_of(name)[0]
    planned = ALGORITHMS[item.run.algo].config_class().from_dict(item.run.overrides)
    for env_id, run in by_env.items():
        for meta in run["meta"]:
            used = type(planned).from_dict(meta["sac_config"] if "sac_config" in meta else meta["config"])
            if isinstance(used, SACConfig):
                used = replace(used, fused_update=planned.fused_update)
            assert used == planned, (name, env_id, meta["seed"])
            checked.add((item.run.results, env_id, meta["seed"]))
print("committed runs checked against the plan:", len(checked))

# %% [markdown]
# ### One warm-up, on the plan
#
# Each paper starts differently: TD3's authors' code takes 25,000 random actions before learning, its paper 10,000 on
# HalfCheetah and 1,000 on Hopper; SAC v1's code 1,000 (10,000 on HalfCheetah), and DDPG none. Every chapter 6
# experiment and chapter 5's SAC runs start with exactly 5,000 random steps, except PPO, which has no such field, and
# TD3 at its paper's settings, which keeps its paper's warm-up (with its paper's learning rate, networks and batch).
# TD3's code's 25,000 would be a quarter of the 100k budget. The price of the common warm-up: each baseline in the
# comparison runs one setting that is not its paper's own.
#
# DDPG at its 2016 settings is a weak baseline: in the TD3 paper's Table 1, the authors' re-tuned DDPG reached 8,577 on
# HalfCheetah within 1M steps, and the DDPG beside it 3,306.

# %%
for name in ["ch05-robots-100k", *CH06, *TD3_PAPER]:
    item = plan.items_of(name)[0]
    config = ALGORITHMS[item.run.algo].config_class().from_dict(item.run.overrides)
    warm_up = getattr(config, "random_steps", None)
    print(f"{name:<27} {item.run.algo:>8}: random_steps = {warm_up if warm_up is not None else 'none (on-policy)'}; "
          f"overrides {item.run.overrides}")
    if item.run.algo == "ppo":
        assert not hasattr(config, "random_steps")
    elif name in TD3_PAPER:
        assert warm_up == TD3_PAPER[name] and (config.lr, config.batch_size, config.hidden) == (1e-3, 100, (400, 300))
    else:
        assert warm_up == SACConfig().random_steps == 5000

# %% [markdown]
# ### SAC v1 against the fixed temperature, setting by setting
#
# SAC v1 and SAC with $\alpha$ fixed at 0.2 should differ only in the value network. The cell below compares every
# setting they share, by name. The fields left out are the temperature's and those that do nothing here: the target
# entropy, `fused_update` (how SAC computes its step, not what), and chapter 7's exploration-noise fields (their
# default is SAC v1's white noise).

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

# %% [markdown]
# ### Implementation notes
#
# * DDPG's defaults depart from the paper's Section 7 in two ways, which let DDPG share the core's networks: no batch
#   normalisation, and the critic takes the action at its input layer. The paper explores with the noisy policy from
#   the first step, so `random_steps` is 0 in `DDPGConfig()`; the run plan sets 5,000. The weight decay of eq.
#   (ddpg-critic-loss) is Adam's `weight_decay`, on every critic parameter (the paper does not say which).
# * TD3's outer clip to the box in eq. (td3-smoothing) is the authors' code's; the paper's eq. (15) clips only the
#   noise.
# * softac's PPO uses what the common MuJoCo implementations add to the paper: observation normalisation, reward
#   scaling, advantage normalisation and gradient clipping (the module's docstring lists each, with what it leaves
#   out).
# * PPO's value loss: the paper's $L^{\mathrm{VF}}$ is the squared error without the $\tfrac12$; eq. (ppo-value-loss)
#   and $c_1 = 0.5$ are OpenAI baselines' (its `vf_coef`), so the squared error's weight is $0.25$. The paper calls
#   $c_1$ irrelevant when the policy and the value function share no parameters, as here, and under Adam that is
#   nearly so. But the gradient-norm clip acts on all parameters together, so the value gradient's size changes how
#   much the policy's step is cut.
# * The Beta's sample is reparameterised implicitly: torch's `Beta.rsample` differentiates it as
#   $\partial x / \partial p = -(\partial F / \partial p) / f(x)$, with $F$ the CDF and $f$ the density (Jankowiak &
#   Obermeyer 2018; Figurnov et al. 2018).
# * Experiment 7 computes the tanh-Gaussian's mean and entropy by Gauss-Hermite quadrature, $\mathcal H[\tilde a] =
#   \mathcal H[u] + \mathbb E[\log(1 - \tanh^2 u)]$, with softac's `log_one_minus_tanh_sq`.
# * The temperature, for either policy family, holds the *mean* $-\log\pi$ over the states of a batch at the target,
#   not the entropy at each state.
# * The learning-rate sweep evaluates every 1k steps, like chapter 4's Pendulum runs; TD3 there gets SAC's 5,000
#   random steps, and SAC's temperature shares the learning rate of the networks.
#
# ### The learning tests
#
# The cell at the top of the chapter shows that the loop runs each learner, not that it learns. The learning tests are
# in the test suite, and they do not use the defaults either. `tests/test_baselines.py` trains DDPG (with
# $\tau = 0.005$, not the paper's 0.001), TD3 and SAC v1 (both with 64x64 networks and a learning rate of $10^{-3}$),
# each after 1,000 random steps, on Pendulum-v1 for one seed. It requires a best evaluation of at least -250 and a mean
# of the last two of at least -350, where the first evaluation (after the random steps, before any update) is below
# -1000. `tests/test_ppo.py` trains PPO with its defaults on InvertedPendulum-v5 for 24,576 steps to a mean return of
# at least 800 (of 1,000), and checks that the same budget with the advantage's sign flipped stays below it.
# `tests/test_beta.py` trains the Beta policy on Pendulum-v1 for one seed for 8,000 steps with 64x64 networks, a
# learning rate of $10^{-3}$ and 1,000 random steps (TD3's learning-test settings). It requires more than the
# baselines' tests do: a best evaluation of at least -200 (theirs: -250) and a mean of the last three of at least -350
# (theirs: the last two), from a first evaluation below -1000. Whether the Beta policy learns as well as the
# tanh-Gaussian is not measured by that test (its docstring records one comparison on Pendulum, made when it was
# written and not rerun by this chapter), but by the runs. So the suite shows that each update can learn a small task,
# not that the defaults the run plan uses learn a robot; that is what the chapter's experiments are for.

# %% [markdown]
# ### The derivations the text skips
#
# **The summed noise (Experiment 1).** For a correlation $\rho$ between neighbours, the sum of $K$ steps of noise of
# variance $v$ has variance $v\,[K + 2\sum_{j=1}^{K-1} (K - j)\rho^j]$, against $vK$ for independent noise.
#
# **Target smoothing's two closed forms (Experiment 3).** The spike is an unnormalised Gaussian of variance $w^2$, and
# convolving two Gaussians adds their variances. So the smoothed peak has variance $w^2 + \tilde\sigma^2$ and, at
# its top, height $w / \sqrt{w^2 + \tilde\sigma^2}$. For the broad optimum, with $a' = \mu + \xi$ and $\xi$ the
# clipped noise (mean 0, since the clip is symmetric), $\mathbb E[-(a' - 0.3)^2] = -(\mu - 0.3)^2 -
# \operatorname{Var}[\xi]$, with $\operatorname{Var}[\xi] = \tilde\sigma^2\big(2\Phi(k) - 1 - 2k\varphi(k)\big) +
# 2c_{\text{clip}}^2\big(1 - \Phi(k)\big)$, $k = c_{\text{clip}} / \tilde\sigma$ and $\Phi$, $\varphi$ the standard
# normal CDF and density.
#
# **The soft return, unrolled.** Write $\ell_k = -\alpha\log\pi(a_k \mid s_k)$ for the bonus of step $k$. The
# target of chapter 4's eq. (soft-q-target) is $Q(s_t, a_t) = r_t + \gamma\,(\ell_{t+1} + Q(s_{t+1}, a_{t+1}))$ in
# expectation. Putting the same identity in for $Q(s_{t+1}, a_{t+1})$ gives $r_t + \gamma(\ell_{t+1} + r_{t+1}) +
# \gamma^2(\ell_{t+2} + Q(s_{t+2}, a_{t+2}))$, and so on: eq. (soft-mc-return).

# %% [markdown]
# ### SAC v1's two targets and its one Polyak average, on a batch
#
# On Experiment 2's batch, with a freshly built SAC v1. **Claims:** eq. (v1-value-target) is
# $\min_j Q_{\theta_j}(s, a) - \alpha\log\pi(a \mid s)$ of the online critics at a fresh action of the current policy,
# $a = 2 + 2\tanh(u)$ with $u = \mu(s) + \sigma(s)\varepsilon$, not at the buffer's action ($\log\pi$ here from
# `torch.distributions`). At each update (checked at the 20th) the target value network moves by exactly $\tau$ of the
# way to the updated $V$, and there is no target Q-network at all. And eq. (v1-q-target) bootstraps from
# $V_{\bar\psi}$, not $V_\psi$, with the terminated row equal to its reward.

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
# ### The comparison, run by run
#
# **The three-run picture.** Against TD3 at its authors' current settings, chapter 5's three Hopper runs all ended
# above TD3's, but not on the late means; on HalfCheetah the two overlap. Against PPO, SAC is above on HalfCheetah,
# while on Hopper PPO has the higher mean.
#
# **SAC on Hopper by today's code.** On Hopper, SAC's lowest run and DDPG's highest are 18 apart (610 against 592), and
# chapter 5's Hopper runs came
# from earlier code. Today's code has six SAC runs there (`ch06-twin-q`, `ch07-undelayed-fresh`), and three of them,
# 382 to 410, ended below DDPG's best two. Against TD3, today's three lowest end below TD3's 413 and 538.

# %%
# SAC on Hopper by today's code (chapter 5's Hopper runs are earlier code's): its six runs beside DDPG's and TD3's
TODAY = ("ch06-twin-q", "ch07-undelayed-fresh")
today_stats = [method_statistics({name: (plan.results(name), 100_000)}, "Hopper-v5")[name] for name in TODAY]
today_hopper = sorted(r for s_ in today_stats if s_ is not None for r in s_.returns)
today_late = np.concatenate([late_means(plan.results(name)["Hopper-v5"], 100_000) for name in TODAY
                             if "Hopper-v5" in plan.results(name)] or [np.array([])])
hopper_end = method_statistics(comparison, "Hopper-v5")
if today_hopper and all(hopper_end[k] is not None for k in ("SAC", DDPG_LABEL, TD3_LABEL)):
    ddpg_late = late_means(comparison[DDPG_LABEL][0]["Hopper-v5"], 100_000)
    print(f"SAC on Hopper-v5 by today's code, {len(today_hopper)} runs at 100k: "
          f"{', '.join(f'{r:,.0f}' for r in today_hopper)}; {DDPG_LABEL}: "
          f"{', '.join(f'{r:,.0f}' for r in sorted(hopper_end[DDPG_LABEL].returns))}; {TD3_LABEL}: "
          f"{', '.join(f'{r:,.0f}' for r in sorted(hopper_end[TD3_LABEL].returns))}")
    if OWN_RESULTS:  # "fragile": the sentences above, on the book's own runs
        assert len(today_hopper) == 6 and [round(r) for r in today_hopper[:3]] == [382, 406, 410]
        assert today_hopper[2] < sorted(hopper_end[DDPG_LABEL].returns)[-2]  # below DDPG's best two, 580 and 592
        assert today_hopper[2] < sorted(hopper_end[TD3_LABEL].returns)[-2]  # below TD3's 413 and 538
        assert (today_late < ddpg_late.max()).sum() == 3  # their late means too lie below DDPG's best one
        assert round(hopper_end["SAC"].worst - hopper_end[DDPG_LABEL].best) == 18  # "18 apart (610 against 592)"

# %% [markdown]
# ### The two TD3 tests, robot by robot
#
# **Current settings.** On HalfCheetah the interquartile means are 4,693 (SAC) against 3,388 (TD3), $p < 0.001$; on
# Hopper 773 against 367, $p = 0.012$. One TD3 run on Hopper ended above all ten of SAC's.
#
# **Paper settings.** TD3 keeps its paper's warm-up: 10,000 random steps on HalfCheetah and 1,000 on Hopper, against
# SAC's 5,000. On HalfCheetah TD3's interquartile mean is the higher, 5,215 against SAC's 4,693; the interval of the
# difference runs from $-893$ to $+192$. On Hopper SAC's is the higher, 773 against 503 ($p = 0.16$ on that robot), and
# one TD3 run again ended above all ten of SAC's. A random pair favours SAC 45 times in 100 (26 on HalfCheetah, 64 on
# Hopper); the 95% interval, 0.27 to 0.64, includes an even 50.
#
# **The two TD3 arms, read after the runs.** On HalfCheetah, TD3 at its paper's settings and warm-up (learning rate
# $10^{-3}$, 400-300 networks, batch 100, 10,000 random steps) ends far above TD3 at its authors' current settings
# after SAC's 5,000 random steps: interquartile means 5,215 against 3,388, with 99 of 100 pairs of runs in the paper
# settings' favour. This is not a declared test. On Hopper (1,000 random steps against 5,000) the two arms overlap, 503
# against 367.

# %%
def arm_iqms(reading) -> tuple[dict, dict]:
    """Each arm's interquartile mean on each robot, {task: IQM} for A and for B."""
    return tuple({task: iqm(np.array(list(sides[i].values()))) for task, sides in reading.scores.items()}
                 for i in (0, 1))


current = readings["sac-above-td3-current"]
if OWN_RESULTS and current.complete:  # 'Current settings' above and the main text's paragraph, number by number
    sac_iqm, td3_iqm = arm_iqms(current)
    assert current.comparison.p < 0.001 and current.comparison.p_per_task["HalfCheetah-v5"] < 0.001
    assert round(current.comparison.p_per_task["Hopper-v5"], 3) == 0.012
    assert [round(sac_iqm[t]) for t in ROBOTS] == [4_693, 773] and [round(td3_iqm[t]) for t in ROBOTS] == [3_388, 367]
    hopper_sac, hopper_td3 = current.scores["Hopper-v5"]
    assert sum(v > max(hopper_sac.values()) for v in hopper_td3.values()) == 1  # "one TD3 run ... above all ten"
    assert round(100 * current.comparison.probability) == 88
paper = readings["sac-above-td3-paper"]
if OWN_RESULTS and paper.complete:  # 'Paper settings' above and the main text's paragraph, number by number
    c = paper.comparison
    sac_iqm, td3_iqm = arm_iqms(paper)
    assert not paper.decided and round(c.p, 2) == 0.71 and round(c.p_per_task["Hopper-v5"], 2) == 0.16
    assert [round(sac_iqm[t]) for t in ROBOTS] == [4_693, 773] and [round(td3_iqm[t]) for t in ROBOTS] == [5_215, 503]
    low, high = c.difference_interval["HalfCheetah-v5"]
    assert c.difference["HalfCheetah-v5"] < 0 and (round(low), round(high)) == (-893, 192)  # "-893 to +192"
    hopper_sac, hopper_td3 = paper.scores["Hopper-v5"]
    assert sum(v > max(hopper_sac.values()) for v in hopper_td3.values()) == 1  # "one TD3 run again ... above all ten"
    assert round(100 * c.probability) == 45 and c.probability_interval[0] < 0.5 < c.probability_interval[1]
    assert [round(x, 2) for x in c.probability_interval] == [0.27, 0.64]  # "0.27 to 0.64"
    per_robot = {t: mean_probability_of_improvement([tuple(list(side.values()) for side in paper.scores[t])])
                 for t in ROBOTS}
    assert [round(100 * per_robot[t]) for t in ROBOTS] == [26, 64]
    assert all(low < 0 < high for low, high in c.difference_interval.values())  # "each ... interval includes zero"
    if current.complete:  # the two TD3 arms, read after the runs: "far above" on HalfCheetah, overlap on Hopper
        td3_arms = {t: (list(paper.scores[t][1].values()), list(current.scores[t][1].values())) for t in ROBOTS}
        current_td3 = {t: iqm(np.array(td3_arms[t][1])) for t in ROBOTS}
        assert [round(current_td3[t]) for t in ROBOTS] == [3_388, 367]
        assert round(100 * mean_probability_of_improvement([td3_arms["HalfCheetah-v5"]])) == 99
        assert separation_everywhere([td3_arms["Hopper-v5"]]) is None  # "overlap"

# %% [markdown]
# ### Our TD3 beside its published runs
#
# The TD3 authors publish their paper's learning curves: ten runs a robot, with the paper's settings on gym's v1
# robots. At 100k their HalfCheetah median is 5,683 (4,542 to 6,355), their Hopper median 424 (25 to 2,790). At its
# authors' current settings and SAC's 5,000 random steps, our TD3's ten runs (the declared test's) lie inside their
# wide range on Hopper (277 to 1,792, median 327) and below all ten of theirs on HalfCheetah (1,119 to 4,310). With
# its paper's settings and warm-up, it lands among the published runs on both robots. On HalfCheetah its median is
# 5,241, below their 5,683, with 8 of its 10 runs below their median and one (4,300) below their lowest; the two sets
# are not separated. On Hopper its runs (214 to 2,211) lie inside their range, with a median of 473 beside their 424,
# but that range is wide enough to test little. The robots (v5 against v1) and the code differ, so this checks a
# range, not a match.

# %%
published_median = {robot: float(np.median(v)) for robot, v in TD3_PUBLISHED_100K.items()}
print("published TD3 at 100k: " + "; ".join(f"{robot} median {published_median[robot]:,.0f} ({min(v):,.0f} to "
                                            f"{max(v):,.0f})" for robot, v in TD3_PUBLISHED_100K.items()))
assert [round(published_median[r]) for r in TD3_PUBLISHED_100K] == [5_683, 424]
assert [(round(min(v)), round(max(v))) for v in TD3_PUBLISHED_100K.values()] == [(4_542, 6_355), (25, 2_790)]
ten_runs = {settings: readings[name] for settings, name in  # the declared tests, read above
            (("current authors' settings", "sac-above-td3-current"), ("paper settings", "sac-above-td3-paper"))}
ours_ten = {settings: {env_id: np.array(list(reading.scores[env_id][1].values())) for env_id in ROBOTS}
            for settings, reading in ten_runs.items() if reading.complete}  # TD3's side of each declared test
for settings, runs in ours_ten.items():
    print(f"ours, {settings}: " + "; ".join(f"{env_id} median {np.median(v):,.0f} ({v.min():,.0f} to {v.max():,.0f})"
                                            for env_id, v in runs.items()))
if not ours_ten:
    print("neither declared TD3 test has its ten runs a robot yet: nothing to set beside the published runs")
published_cheetah, published_hopper = TD3_PUBLISHED_100K["HalfCheetah"], TD3_PUBLISHED_100K["Hopper"]
if OWN_RESULTS and len(ours_ten) == 2:  # the paragraph above, on the book's own runs
    cheetah_now, hopper_now = ours_ten["current authors' settings"]["HalfCheetah-v5"], ours_ten["current authors' settings"]["Hopper-v5"]
    assert cheetah_now.max() < min(published_cheetah) and (round(cheetah_now.min()), round(cheetah_now.max())) == (1_119, 4_310)
    assert min(published_hopper) < hopper_now.min() and hopper_now.max() < max(published_hopper)
    assert (round(hopper_now.min()), round(hopper_now.max()), round(np.median(hopper_now))) == (277, 1_792, 327)
    cheetah_paper, hopper_paper = ours_ten["paper settings"]["HalfCheetah-v5"], ours_ten["paper settings"]["Hopper-v5"]
    assert round(np.median(cheetah_paper)) == 5_241 and np.median(cheetah_paper) < published_median["HalfCheetah"]
    assert (cheetah_paper < published_median["HalfCheetah"]).sum() == 8
    assert (cheetah_paper < min(published_cheetah)).sum() == 1 and round(cheetah_paper.min()) == 4_300
    assert separation_everywhere([(cheetah_paper, np.array(published_cheetah))]) is None  # "not separated"
    assert round(np.median(hopper_paper)) == 473 and (round(hopper_paper.min()), round(hopper_paper.max())) == (214, 2_211)
    assert min(published_hopper) < hopper_paper.min() and hopper_paper.max() < max(published_hopper)

# %% [markdown]
# ### PPO with ten times the steps
#
# With 1M steps, PPO ends below every SAC run at 100k on HalfCheetah. On Hopper its final evaluations overlap SAC's
# (its worst run ended at 1,031), but over its last fifth every PPO run lies above every SAC run's last fifth at 100k.
# Table 6.5 sets our PPO beside two published ones, as a check of range. The TD3 paper's PPO (Table 1: the best
# average return within 1M steps, v1 robots) reached 1,795 on HalfCheetah and 2,165 on Hopper. Ours ends within a
# fifth of each, 15% higher on Hopper, where its runs span 1,031 to 3,542. The SB3 zoo's tuned PPO (one run, v3
# robots) reached 5,819 on HalfCheetah: a PPO can do much better there than ours does with its paper's settings.

# %%
PUBLISHED_PPO = {"HalfCheetah-v5": (1_795, 5_819), "Hopper-v5": (2_165, 2_410)}  # TD3 paper's Table 1, SB3 zoo (1M)
ppo_rows = []
for env_id in ROBOTS:
    ours = method_statistics(comparison, env_id)[PPO_1M_LABEL]
    ppo_rows.append({"robot": env_id, "ours at 1M: mean (worst to best)": "not run yet" if ours is None else
                     seeds_cell(ours.returns),
                     "TD3 paper's PPO (best within 1M, v1)": f"{PUBLISHED_PPO[env_id][0]:,}",
                     "SB3 zoo's PPO (1 run, v3)": f"{PUBLISHED_PPO[env_id][1]:,}"})
display(table(ppo_rows))

# %% [markdown]
# **Table 6.5.** Our PPO at 1M steps beside two published PPOs.

# %%
if any(env_id in results["ch06-ppo-1m"] for env_id in ROBOTS):
    plot_robots({PPO_1M_LABEL: comparison[PPO_1M_LABEL], "SAC": comparison["SAC"]}, ROBOTS,
                "PPO to 1M steps beside SAC's 100k")
else:
    print("PPO to 1M steps: not run yet, nothing to plot")

# %% [markdown]
# **Figure 6.5.** PPO's runs to 1M steps, beside SAC's runs to 100k (at the left edge). On HalfCheetah PPO at 1M still
# ends below SAC at 100k; on Hopper its last fifth lies above SAC's.

# %%
if all(done for name, done in complete.items() if name != "ch06-sac-beta-100k"):  # the sentences above, checked
    ppo_1m = {env_id: method_statistics(comparison, env_id)[PPO_1M_LABEL] for env_id in ROBOTS}
    for env_id, stats_ in ppo_1m.items():
        ours = stats_.iqm
        assert abs(ours - PUBLISHED_PPO[env_id][0]) < 0.2 * PUBLISHED_PPO[env_id][0]  # "within a fifth"
    assert 0.1 < ppo_1m["Hopper-v5"].iqm / 2_165 - 1 < 0.2  # "15% higher"
    assert round(ppo_1m["Hopper-v5"].worst) == 1_031 and round(ppo_1m["Hopper-v5"].best) == 3_542

# %% [markdown]
# ### When the declared tests were declared
#
# The tests were declared after some of their runs: SAC's seeds 0-5, TD3's 0-2 (current settings) and the single
# critic's 0-2 came first, and this chapter shows them. The direction comes from the papers, not from those seeds.

# %%
assert all("Declared after" in plan.hypotheses[name].note for name in STATED)  # "its note says which came first"

# %% [markdown]
# ### SAC's reference runs in the ablations
#
# The ablations compare with `ch06-twin-q`, SAC as it is, run by the same code on the same seeds (its diagnostics
# leave its training untouched), rather than with chapter 5's three Hopper seeds. Those were made by earlier code,
# which today's does not repeat row for row. A one-off check, not rerun here: today's code on chapter 5's own plan
# entry, seed 0, evaluates 202.12 at 10k, as `ch06-twin-q`'s seed 0 does, where chapter 5's committed row says 213.95.
# A difference from chapter 5's runs would mix the ablation with the code's changes, so they stay in the tables as a
# second set of SAC seeds only. Those three Hopper seeds also ended far apart (610 to 1,204; the ablation cell checks
# that their range is wider than half their median, as it does for `ch06-twin-q`'s).

# %% [markdown]
# ### The temperature, run by run
#
# From 20k to 100k steps, every run with the target entropy $-1.5$ kept a larger mean $\alpha$ than every SAC run
# (`ch06-twin-q`, target $-3$), and every run with $-6$ a smaller one.

# %%
mean_alpha = {label: None if c is None else c["values"][:, c["steps"] >= 20_000].mean(axis=1)
              for label, c in alpha_curves.items()}  # per run, from 20k to 100k
for label, values in mean_alpha.items():
    print(f"{label}: mean alpha from 20k to 100k, per run: "
          + ("no runs yet" if values is None else ", ".join(f"{v:.3f}" for v in values)))
if OWN_RESULTS:  # the sentence above: how the temperature moved
    ref_alpha, half_alpha, double_alpha = mean_alpha.values()
    assert half_alpha.min() > ref_alpha.max() and double_alpha.max() < ref_alpha.min()

# %% [markdown]
# ### The overestimation measurement
#
# Every evaluation of `ch06-single-q`, `ch06-twin-q` and `ch06-sac-beta-100k` (every 5k steps) adds 10 episodes on the
# evaluation's environment, reset with seeds of their own, with the sampling noise drawn inside a fork of torch's
# generator seeded for the measurement. So the training's environment and random stream are untouched:
# `tests/test_diagnostics.py` trains a run with and without the measurement and compares the weights bit for bit. It
# also shows that a measurement which reseeds the generator without restoring it fails that comparison. The
# twin-critic side is three new runs of SAC as it is, not chapter 5's: those runs' rows lack the columns, and their
# critics were not kept.
#
# **Why the rule ignores how an episode ended.** Suppose instead that the late states counted only in episodes that
# terminated. Those are the episodes whose futures went badly, so their returns are low, and the bias would read high:
# by about 3% of $Q$ for a perfect critic. The simulation in `tests/test_diagnostics.py` measures it on a perfect
# critic, reward 1 a step and a termination hazard of 0.1% a step, over 1,500 simulated episodes of Hopper's limit:
# $+2.7\%$ of $Q$ with that selection and $-0.1\%$ with the rule used here (the test asserts above 1.5%, and within
# 1% of zero).
#
# **The counting rule's history.** `ch06-twin-q` was trained before the counting rule above replaced an earlier one,
# which counted every state of a terminated episode; each run's metadata says which rule it was measured under
# (printed below). The two rules agree whenever no measured episode lasts beyond 542 steps (its states are then
# $t \le 541$, counted by both).
# `benchmarks/remeasure_overestimation.py` repeats a run's measurement from its checkpoint under both. At 100k it gave
# every `ch06-twin-q` seed's published bias under both rules alike; its episodes there lasted 142 to 315 steps (a
# one-off check, not rerun by this chapter). Earlier evaluations of a twin-critic seed may differ from today's rule
# where one of its episodes was longer. Where they differ, the earlier rule counts the late states of terminated
# episodes, whose returns are biased low, so it reads the bias high. The twin seeds' late means (80k to 100k) are
# therefore, if anything, too high, which makes "one critic above two" the conservative reading. The first two
# evaluations of `ch06-single-q` (5k and 10k steps) were also made under the earlier rule, by a worker started before
# the change, with episodes of at most about 90 steps on average (19 to 23 at 5k, 88 to 93 at 10k: its rows'
# `mc_states` over 10 episodes). Its metadata names the rule of its later evaluations.
#
# The overestimation is measured along the stochastic policy's episodes and pooled over states, so a long episode
# weighs more. At $\gamma = 0.99$ any Hopper episode contributes at most its first 542 states. What the counting rule
# leaves is the tail: it caps how far above zero a perfect critic's bias can read at $0.01\,V(s_T)$, with $V(s_T)$ the
# soft value at the cut.

# %%
RULES = {"not within the tail horizon of a truncation": "the earlier rule (every state of a terminated episode)",
         "before the time limit, in every episode": "today's rule (t <= T - H in every episode)"}
for name in MEASURED.values():
    print(experiment_state(plan, name).note())
    for env_id, run_ in plan.results(name).items():
        described = [meta.get("diagnostics", {}).get("measure_overestimation", "") for meta in run_["meta"]]
        rules = sorted({rule for text in described for phrase, rule in RULES.items() if phrase in text})
        print(f"  measured under {' and '.join(rules) or 'a rule its metadata does not name'}, seeds {run_['seeds']}")

# %% [markdown]
# ### Experiment 6: the measurement on a hand case, and on a critic that is wrong by a known amount
#
# Episode A terminates after 3 steps with rewards $1, 2, 3$, and its actions have $\log\pi = -50, -20, -40$. At
# $\gamma = 0.5$ and $\alpha = 0.2$ the bonuses $-\alpha\log\pi$ are $10, 4, 8$. By hand, eq. (soft-mc-return):
# $G^{\mathrm{soft}}_2 = 3$, $G^{\mathrm{soft}}_1 = 2 + 0.5\,(8 + 3) = 7.5$, and $G^{\mathrm{soft}}_0 = 1 + 0.5\,(4 +
# 7.5) = 6.75$. Counting the first action's bonus as well would give 16.75. Episode B is cut by the time limit of 6
# steps, after 6 steps of reward 1 and $\log\pi = 0$. With a tail tolerance of 0.1, $H = \lceil \log 0.1 / \log 0.5
# \rceil = 4$, so only its first three states count. Episode A keeps all three of its own, each at least 4 steps
# before the limit.
#
# **Claims:** `overestimation_from` gives these soft returns and counts these 6 states. An episode that terminated
# after 5 steps counts the same first three states, not its last two: the rule ignores how the episode ended. Two
# critics that differ from the soft returns by $+2$ and $+3$ give a bias of exactly 2, since the bias takes their
# minimum. Against the plain return instead, the bias is not 2.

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
assert tail_horizon(0.99) == 459 and hopper_counted == 542  # the numbers in "Which states count"
c = 2.0
true_soft = [soft_a, discounted_returns(episode_b.rewards, hand_gamma)]  # episode B: log pi = 0, so soft = plain
biased = [np.stack([g + c, g + c + 1.0]) for g in true_soft]
measured = overestimation_from([episode_a, episode_b], biased, hand_gamma, hand_alpha, tolerance, HAND_LIMIT)
print(f"a critic wrong by +{c}: bias {measured.bias:.6f} over {measured.n_states} states; against the plain return "
      f"instead: {measured.q_estimate - measured.mc_return:.4f}")
assert measured.n_states == 6 and math.isclose(measured.bias, c)
assert not math.isclose(measured.q_estimate - measured.mc_return, c, abs_tol=0.1)

# %% [markdown]
# ### Deterministic against stochastic evaluation
#
# Every learner here is evaluated with its deterministic action: for SAC, $c + h \odot \tanh(\mu_\phi(s))$,
# the median of each coordinate of the policy's action (for the Beta policy, its mean). But SAC optimises the
# stochastic policy, and its critic is fitted to that policy's actions. Removing the noise may keep a robot upright
# that sampled actions would tip over, or take it to actions the critic never saw.
#
# `ch06-twin-q` and `ch06-sac-beta-100k` evaluate both ways each time: 10 deterministic episodes, and 10 of sampled
# actions from the *same* initial states (the plain return, without the entropy bonus). Evidence would be every run's
# deterministic return above its stochastic one, or every run's below; three runs of one sign give a sign test's
# $p = 0.25$ at best.
#
# **Neither evaluation returns more on every run**, for either policy (Table 6.8). So at 100k steps on Hopper, the
# deterministic return that the papers report does not consistently flatter SAC.

# %%
pairs_by_policy = {label: paired_evaluations(plan, name, "Hopper-v5", 100_000) for name, label in
                   (("ch06-twin-q", "SAC (tanh-Gaussian)"), ("ch06-sac-beta-100k", "SAC with a Beta policy"))}
print(f"sign test, three runs all of one sign: two-sided p = {2 * 0.5**3:.2f}")
for label, pairs in pairs_by_policy.items():
    if pairs:
        signs = {np.sign(d - s) for d, s in pairs.values()}
        print(f"{label}: " + (f"all of one sign over {len(pairs)} runs (sign test p = {2 * 0.5 ** len(pairs):.2f})"
                              if len(signs) == 1 and 0 not in signs else "not all of one sign"))
display(table(evaluation_rows(pairs_by_policy)))

# %% [markdown]
# **Table 6.8.** Each run's deterministic and stochastic return at 100k steps on Hopper-v5, from the same initial
# states.

# %%
fig, axes = plt.subplots(1, 2, figsize=(11, 3.6))
for ax, (name, label) in zip(axes, (("ch06-twin-q", "SAC (tanh-Gaussian)"), ("ch06-sac-beta-100k", "SAC, Beta policy"))):
    rows = plan.rows(name)
    for column, how in (("return_mean", "deterministic"), ("return_stochastic_mean", "sampled actions")):
        curve = column_by_seed(rows, column, "Hopper-v5")
        if curve is not None:
            plot_learning_curves(ax, curve["steps"], curve["values"], label=f"{how}, seeds {curve['seeds']}")
    ax.set(title=f"{label}, Hopper-v5", xlabel="environment step", ylabel="return")
    legend_or_pending(ax)
plt.tight_layout()
plt.show()

# %% [markdown]
# **Figure 6.8.** Deterministic and stochastic evaluation over training, for each policy (mean over runs, band from the
# worst to the best run). The bands overlap; Table 6.8 gives each run's pair at 100k.
#
# Chapter 5's exported Hopper-v5 actors, trained to 300k steps, give a look at a later stage. The cell evaluates each
# both ways from the same initial states (Table 6.9). With 10 episodes each (full mode), the differences are again not
# all of one sign; three actors claim nothing beyond themselves.

# %%
look_episodes = 2 if QUICK else 10
actors = sorted((plan.results_root / "mujoco").glob("Hopper-v5_seed*_actor.pt"))
hopper = make_env("Hopper-v5")
look_differences, look_rows = [], []  # deterministic minus sampled, per actor; the table's rows
for path in actors:
    trained_for = json.loads(path.with_name(path.name.replace("_actor.pt", ".json")).read_text())["steps_done"]
    actor = SAC.load_actor(path)
    deterministic_returns = evaluate(actor, hopper, look_episodes, seed=123)
    sampled_returns = evaluate_stochastic(actor, hopper, look_episodes, seed=123, noise_seed=7)
    look_rows.append({"actor": path.name.replace("_actor.pt", ""), "trained for": f"{trained_for:,}",
                      "episodes": str(look_episodes),
                      "deterministic: mean (worst)":
                          f"{deterministic_returns.mean():,.0f} ({deterministic_returns.min():,.0f})",
                      "sampled actions: mean (worst)": f"{sampled_returns.mean():,.0f} ({sampled_returns.min():,.0f})",
                      "deterministic minus sampled": f"{deterministic_returns.mean() - sampled_returns.mean():+,.0f}"})
    look_differences.append(deterministic_returns.mean() - sampled_returns.mean())
if actors:
    display(table(look_rows))
else:
    print("no exported Hopper-v5 actor is committed: nothing to look at")

# %% [markdown]
# **Table 6.9.** Chapter 5's Hopper-v5 actors at 300k steps, evaluated both ways from the same initial states (two
# episodes each in quick mode, ten in full mode).

# %%
assert QUICK or len(actors) < 2 or len({np.sign(d) for d in look_differences}) == 2  # full mode's 10 episodes

# %% [markdown]
# ### The Beta's density and entropy against SciPy, and its critics
#
# **Claims:** eq. (beta-log-prob) at samples of `SACBeta.policy` equals SciPy's Beta density moved to $[-1, 1]$, and
# eq. (beta-entropy) equals SciPy's entropy of it.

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
print(f"log pi: largest gap to SciPy {np.abs(sampled_log_pi.numpy() - scipy_log_pi).max():.1e}; "
      f"entropy: {np.abs(ours_entropy - scipy_entropy).max():.1e}")
assert np.allclose(sampled_log_pi.numpy(), scipy_log_pi, atol=1e-3) and np.allclose(ours_entropy, scipy_entropy, atol=1e-9)

# %% [markdown]
# The Beta policy's twin critics' bias, $-27$ ($-38$ to $-13$), is below zero on every run's late mean and overlaps
# the tanh-Gaussian's (Table 6.7).

# %%
if all(complete.values()):  # the sentence above, checked (once the Beta's three runs are in)
    beta_bias = bias_stats["two critics, Beta policy"]
    assert round(beta_bias.iqm) == -27 and (round(beta_bias.worst), round(beta_bias.best)) == (-38, -13)
    assert late_bias["two critics, Beta policy"] is not None and (late_bias["two critics, Beta policy"] < 0).all()

# %% [markdown]
# ### Robustness to the learning rate
#
# The SAC papers, and Peruvemba's critique (citing Duan et al. 2016), say that DDPG-style learners are brittle
# to their hyperparameters and SAC less so. The plan tests this cheaply on Pendulum-v1: SAC and TD3 (current authors'
# settings) with one learning rate for every network, $10^{-4}$, $3 \cdot 10^{-4}$ or $10^{-3}$, three runs a setting,
# 15k steps. Whatever it shows is about Pendulum, not the robots.
#
# Robustness is measured by the spread across learning rates: the highest setting's mean at 15k minus the lowest's.
# Noise alone makes it positive, so it counts only beside a separation. Evidence for SAC would be SAC's spread smaller
# than TD3's, with TD3's extreme settings completely separated and SAC's not.
#
# **The sweep supports neither side.** On Pendulum, neither SAC nor TD3 cares much which of these learning rates it
# gets. Every run of both learners ends above $-170$, where chapter 4's SAC runs on Pendulum end, except one TD3 run.
# All medians lie within 20 of each other (Table 6.11). SAC's extreme settings are separated, but their means lie only
# about 11 apart, and their closest runs about 2. TD3's spread of about 50 comes from one run, about $-305$ at
# $10^{-4}$. Its other two runs at that rate lie within a dozen points of the other settings' runs, and its three
# medians lie within a few points of each other. A harder task, or more runs, would be needed to settle the claim.

# %%
LEARNING_RATES = ["1e-4", "3e-4", "1e-3"]
SWEEP_NAMES = {"SAC": "SAC", "TD3": "TD3, current authors' settings"}
sweep = {f"{SWEEP_NAMES[algo.upper()]}, lr {lr}": (plan.results(f"ch06-sweep-{algo}-lr{lr}"), 15_000)
         for algo in ("sac", "td3") for lr in LEARNING_RATES}
sweep_stats = method_statistics(sweep, "Pendulum-v1")
spreads, separated = {}, {}  # per learner: its spread, and whether its extreme settings' runs are apart
for algo, name in SWEEP_NAMES.items():
    spread = setting_spread({lr: sweep_stats[f"{name}, lr {lr}"] for lr in LEARNING_RATES})
    if spread is None:
        print(f"{algo}: fewer than two learning rates have committed results at 15k; no spread is claimed")
        continue
    lowest, highest = sweep_stats[f"{name}, lr {spread.lowest}"], sweep_stats[f"{name}, lr {spread.highest}"]
    spreads[algo], separated[algo] = spread, spread.gap > 0 and highest.worst > lowest.best
    if spread.gap == 0:  # every setting's mean equal: no highest and lowest to compare
        print(f"{algo}: every learning rate's mean (IQM) is {lowest.iqm:,.1f}: a spread of 0, no setting apart")
        continue
    print(f"{algo}: mean (IQM) per learning rate {', '.join(f'{lr}: {v:,.0f}' for lr, v in spread.iqm.items())}; spread "
          f"{spread.gap:,.0f} (lr {spread.highest} highest, lr {spread.lowest} lowest)"
          + (f"; not run yet: {', '.join(spread.missing)}" if spread.missing else "")
          + f"; the extreme settings' runs {'apart' if separated[algo] else 'overlap'} (p = "
          + f"{rank_test_p(highest.returns, lowest.returns):.2f}, two-sided)")
holds = None
if len(spreads) == 2 and not any(s.missing for s in spreads.values()):
    holds = spreads["SAC"].gap < spreads["TD3"].gap and separated["TD3"] and not separated["SAC"]
    print(f"SAC's spread {spreads['SAC'].gap:,.0f} against TD3's {spreads['TD3'].gap:,.0f}; TD3's extreme settings "
          f"{'' if separated['TD3'] else 'not '}separated, SAC's {'' if separated['SAC'] else 'not '}separated: the "
          f"evidence for SAC's robustness {'holds' if holds else 'is not there'} on Pendulum-v1")
    for algo, name in SWEEP_NAMES.items():  # how large the differences are in return
        outcomes = [(lr, r) for lr in LEARNING_RATES for r in sweep_stats[f"{name}, lr {lr}"].returns]
        worst_lr, worst = min(outcomes, key=lambda pair: pair[1])
        medians = [sweep_stats[f"{name}, lr {lr}"].median for lr in LEARNING_RATES]
        print(f"  in return: {algo}'s settings' means lie within {spreads[algo].gap:,.0f} of each other, their medians "
              f"within {max(medians) - min(medians):,.0f}; its worst run scored {worst:,.0f} (lr {worst_lr}), its best "
              f"{max(r for _, r in outcomes):,.0f}")
else:
    print("SAC's and TD3's spreads are not compared until all six settings have committed results at 15k")
display(table(learner_rows(sweep, ["Pendulum-v1"])))

# %% [markdown]
# **Table 6.11.** The learning-rate sweep on Pendulum-v1 at 15k steps, three runs a setting.

# %%
fig, ax = plt.subplots(figsize=(6, 3.6))
for offset, (algo, name) in zip((0.97, 1.03), SWEEP_NAMES.items()):
    points = [(float(lr) * offset, sweep_stats[f"{name}, lr {lr}"]) for lr in LEARNING_RATES]
    points = [(x, s) for x, s in points if s is not None]
    if points:
        centre = [float(np.mean(s.returns)) for _, s in points]
        ax.errorbar([x for x, _ in points], centre, fmt="o-", capsize=3, label=name,
                    yerr=np.array([[m - s.worst, s.best - m] for m, (_, s) in zip(centre, points)]).T)
ax.set(xscale="log", xlabel="learning rate", ylabel="return at 15k", title="Pendulum-v1, three runs a setting")
legend_or_pending(ax, fontsize=8)
plt.tight_layout()
plt.show()

# %% [markdown]
# **Figure 6.11.** The return at 15k steps against the learning rate (mean, bars from the worst to the best run). Both
# lines are nearly flat; TD3's long bar at $10^{-4}$ is its one low run.

# %%
if all(done for name, done in complete.items() if name != "ch06-sac-beta-100k"):  # the sentences above, checked
    medians = [sweep_stats[label].median for label in sweep]
    assert max(medians) - min(medians) < 20 and holds is False and separated["SAC"] and not separated["TD3"]
    assert all(min(sweep_stats[label].returns) > -170 for label in sweep if label != f"{SWEEP_NAMES['TD3']}, lr 1e-4")
    assert 8 < spreads["SAC"].gap < 14 and 40 < spreads["TD3"].gap < 65
    sac_low = sweep_stats[f"SAC, lr {spreads['SAC'].lowest}"]
    sac_high = sweep_stats[f"SAC, lr {spreads['SAC'].highest}"]
    assert 1.5 < sac_high.worst - sac_low.best < 3.5  # "about 2 apart"
    td3_low = sorted(sweep_stats[f"{SWEEP_NAMES['TD3']}, lr 1e-4"].returns)
    others = [r for label in sweep if label.startswith("TD3") and not label.endswith("lr 1e-4")
              for r in sweep_stats[label].returns]
    assert td3_low[0] < -300 and all(min(others) - 12 < r < max(others) + 12 for r in td3_low[1:])
    td3_medians = [sweep_stats[f"{SWEEP_NAMES['TD3']}, lr {lr}"].median for lr in LEARNING_RATES]
    assert max(td3_medians) - min(td3_medians) < 5
    print("every sentence above on the sweep holds on the committed results")

# %% [markdown]
# ### How the three-run comparisons were read
#
# With three seeds a side, the exact two-sided Mann-Whitney test cannot give less than $p = 2/\binom{6}{3} = 0.10$
# (computed below): complete separation, the strongest evidence so few seeds can give, is not significant at 5% on one
# robot, and seeds that overlap order nothing. Every "95% interval" of three seeds would be their whole range, and
# the IQM of three seeds is their mean (a quarter trimmed at each end, rounded down, is none); the tables therefore
# show the mean and the range (chapter 5's box).
#
# The comparison's criterion, fixed before the runs, is complete separation on both robots at once. If on each robot
# the two learners' seeds came from one distribution (every split of the six pooled seeds equally likely, the robots
# independent), complete separation in one common direction on both would have probability $2 \cdot (1/20)^2 = 0.005$
# (`softac.lab.stats.separation_everywhere`). Asking for the late means to separate too can only make the event rarer,
# so the probability of both is at most 0.005. Four comparisons with SAC are made, so even counted four times over it
# stays at 0.02. Rejecting that says the two learners differ somewhere; that one is above the other on *each* robot
# still rests on each robot's own 0.10. The p is only as good as the criterion's being fixed before the runs, as this
# one was, and it takes the seeds as exchangeable: the learners' runs share seed numbers, so they may share evaluation
# episodes' initial states, a mild pairing the test ignores.
#
# The SAC side of this comparison was fixed before the runs (chapter 5's three seeds), so its p is legitimate. But on
# Hopper those seeds came from earlier code, and today's code's six Hopper seeds overlap DDPG's and TD3's (checked
# in "The comparison, run by run", above). The verdict against DDPG is therefore stated as narrow on Hopper.
#
# The overestimation criterion was changed after its runs. Before them (commit a67c94f, December 13) it asked for
# every single-critic seed's bias at 100k above every twin seed's, and above zero. After them, the "above zero" part
# was read on each seed's mean over its last five evaluations (80k to 100k), because one evaluation's bias swings by
# tens. Both readings hold on the committed runs (the single critic's bias at 100k is 134 to 163, its late means 111.5
# to 174.5).
#
# One more check was added after the runs, in the chapter's review, because a seed's return at a single evaluation
# swings by hundreds on Hopper: the same criterion on each seed's mean over the evaluations of the last fifth of its
# steps (80k to 100k: five evaluations, PPO's three). It can only withhold a verdict, never make one: a verdict needs
# both, and Table 6.3 shows both.
#
# The comparison runs every off-policy learner with SAC's 5,000 random warm-up steps, and otherwise its own paper's
# settings (TD3 at its paper's settings, in the declared tests, keeps that paper's warm-up too). A difference
# measured here is a difference between learning rules under one warm-up, on Gymnasium's v5 robots, not a rerun of
# each paper's own experiment. SAC v1 against SAC v2 changes two things; only its comparison
# with the fixed-temperature ablation isolates the value network.
#
# The learning-rate sweep's criterion was fixed before its runs. The two settings its spread compares are picked after
# the results are seen, so the rank test of that pair is optimistic (it is the most extreme of three pairs). A
# separation says that the seeds order two settings, not that the difference matters, so the output gives its size in
# return beside it.

# %%
from scipy.special import comb  # noqa: E402
from scipy.stats import mannwhitneyu  # noqa: E402

smallest_two_sided = mannwhitneyu([0.0, 1.0, 2.0], [3.0, 4.0, 5.0], alternative="two-sided", method="exact").pvalue
print(f"smallest two-sided p-value with three seeds against three: {smallest_two_sided:.2f}")
assert math.isclose(smallest_two_sided, 2 / comb(6, 3))

# %% [markdown]
# ### Sources
#
# The critique that suggests a Beta policy, and repeats that DDPG-style learners are brittle, is Y. V. Peruvemba's
# presentation "Soft Actor-Critic Algorithms and Applications" (CS391R Robot Learning, Fall 2022; its "Critique"
# slide), one of the book's sources in `../shared/seeds/`. TD3's published learning curves are
# those of its authors' repository (github.com/sfujim/TD3, `learning_curves/`, MIT-licensed): ten seeds of each robot,
# 201 evaluations from 0 to 1M steps, each the average return of 10 episodes without exploration noise, the paper's
# settings on gym's v1 robots. The chapter keeps their values at 100k in `book/bookhelpers/ch06.py`. The other
# published figures are quoted with their conditions where they appear: the TD3 paper's Table 1 (the best average
# return over 10 trials within 1M steps, v1 robots) and rl-baselines3-zoo's `benchmark.md` (one run, v3 robots).
