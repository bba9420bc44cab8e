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
# # Chapter 1. The maximum-entropy objective
#
# Soft Actor-Critic maximises reward *plus* the entropy of its own policy. This chapter states that
# objective, solves it exactly when there is a single decision, and shows what the temperature
# $\alpha$ buys: a policy that keeps every good option alive instead of betting on one.
#
# ## The idea
#
# Ordinary reinforcement learning looks for a policy $\pi$ that maximises expected return. Maximum-entropy
# RL adds a bonus, at every visited state, for how *uncertain* the policy still is about its action:
#
# $$
# J(\pi) = \sum_t \mathbb{E}_{(s_t, a_t) \sim \rho_\pi}\big[\, r(s_t, a_t) + \alpha\, \mathcal{H}(\pi(\cdot \mid s_t)) \,\big],
# \qquad \mathcal{H}(p) = -\sum_a p(a) \log p(a). \tag{maxent-objective}
# $$
#
# The temperature $\alpha \ge 0$ sets the exchange rate between reward and entropy (in nats).
# At $\alpha = 0$ the bonus vanishes and $J$ is the ordinary objective; as $\alpha$ grows the policy is
# pushed towards uniform. Three reasons to pay for entropy recur through the book:
#
# * **exploration** - a policy with entropy keeps trying actions whose value it has not pinned down;
# * **robustness** - when several actions are nearly as good, the policy keeps all of them, so a
#   perturbation that spoils one does not leave it with nothing;
# * **a smoother optimisation problem** - the hard `max` of Bellman backups becomes a soft, differentiable
#   `logsumexp` (chapter 2).

# %%
import inspect
import math

import matplotlib.pyplot as plt
import numpy as np
import torch

from softac import maxent, quick_mode

QUICK = quick_mode()
print("quick mode" if QUICK else "full mode")

# %% [markdown]
# ## One decision, solved exactly
#
# With one state (a *bandit*) and reward $r(a)$ for each of finitely many actions, the objective is
#
# $$ J(\pi) = \mathbb{E}_{a \sim \pi}[r(a)] + \alpha\, \mathcal{H}(\pi). \tag{maxent-bandit} $$
#
# Write $Z = \sum_a e^{r(a)/\alpha}$ and $\pi^*(a) = e^{r(a)/\alpha} / Z$. Then for any $\pi$,
# $\;\mathbb{E}_\pi[r] + \alpha \mathcal{H}(\pi) = \alpha \log Z - \alpha\, \mathrm{KL}(\pi \,\|\, \pi^*)$
# (expand the KL and the terms in $r$ cancel). The KL is non-negative and zero only at $\pi = \pi^*$, so
#
# $$ \pi^*(a) = \frac{\exp(r(a)/\alpha)}{\sum_{b} \exp(r(b)/\alpha)} \tag{boltzmann-policy} $$
#
# $$ V^* = \max_\pi J(\pi) = \alpha \log \sum_a \exp(r(a)/\alpha). \tag{soft-value} $$
#
# $V^*$ is a *soft maximum*: it lies between $\max_a r(a)$ and $\max_a r(a) + \alpha \log |A|$, and tends
# to $\max_a r(a)$ as $\alpha \to 0$. Computed naively, $e^{r/\alpha}$ overflows at once
# ($r = 10^4$, $\alpha = 10^{-3}$ gives $e^{10^7}$); shifting by the largest reward keeps every exponent
# at or below zero. This is the code the rest of the book uses:

# %%
print(inspect.getsource(maxent.softmax_policy))
print(inspect.getsource(maxent.soft_value))

# %% [markdown]
# **Check (could fail):** the Boltzmann policy beats every other policy on $J$, and $J(\pi^*)$ equals the
# closed-form soft value. We test it against many random policies, and at the extreme scale where a naive
# computation overflows.

# %%
rng = np.random.default_rng(0)
rewards = np.array([1.0, 0.2, 0.9, -0.5, 0.0])
alpha = 0.3
best = maxent.softmax_policy(rewards, alpha)
J_best = maxent.maxent_objective(best, rewards, alpha)
random_policies = rng.dirichlet(np.ones(len(rewards)), size=2000 if not QUICK else 200)
J_random = maxent.maxent_objective(random_policies, rewards, alpha)
print(f"J(pi*) = {J_best:.6f}, soft value = {maxent.soft_value(rewards, alpha):.6f}, best random = {J_random.max():.6f}")
assert np.isclose(J_best, maxent.soft_value(rewards, alpha))
assert (J_random <= J_best + 1e-12).all()

with np.errstate(over="raise"):
    big = maxent.soft_value(np.array([1e4, 1e4 - 1e-3]), 1e-3)
print(f"soft value of r = (1e4, 1e4 - 1e-3) at alpha = 1e-3: {big:.6f}  (naive exp would overflow)")
assert np.isfinite(big) and 1e4 <= big <= 1e4 + 1e-3 * math.log(2)

# %% [markdown]
# ## The return/entropy trade-off
#
# As $\alpha$ sweeps from near zero to large, $\pi^*$ moves from greedy to uniform: its expected reward
# falls from $\max_a r(a)$ to the plain average, and its entropy rises from $0$ to $\log |A|$.
# **Claim:** both curves are monotone in $\alpha$ and reach those limits.

# %%
alphas = np.logspace(-3, 2, 60 if not QUICK else 25)
policies = np.stack([maxent.softmax_policy(rewards, a) for a in alphas])
expected_reward = policies @ rewards
policy_entropy = maxent.entropy(policies)

fig, ax = plt.subplots(1, 2, figsize=(10, 3.5))
ax[0].semilogx(alphas, expected_reward, label=r"$\mathbb{E}_{\pi^*}[r]$")
ax[0].axhline(rewards.max(), ls="--", c="gray", lw=1, label=r"$\max_a r(a)$")
ax[0].axhline(rewards.mean(), ls=":", c="gray", lw=1, label="mean reward")
ax[0].set(xlabel=r"temperature $\alpha$", ylabel="expected reward", title="return falls as alpha grows")
ax[0].legend()
ax[1].semilogx(alphas, policy_entropy, c="C1")
ax[1].axhline(math.log(len(rewards)), ls="--", c="gray", lw=1, label=r"$\log|A|$")
ax[1].set(xlabel=r"temperature $\alpha$", ylabel="entropy (nats)", title="entropy rises as alpha grows")
ax[1].legend()
plt.tight_layout()
plt.show()

assert np.all(np.diff(expected_reward) <= 1e-12) and np.all(np.diff(policy_entropy) >= -1e-12)
assert abs(expected_reward[0] - rewards.max()) < 1e-6 and abs(policy_entropy[-1] - math.log(5)) < 0.01

# %% [markdown]
# ## Two near-equal peaks: keep both
#
# Discretise a one-dimensional action $a \in [-1, 1]$ into many bins and give it a reward with two bumps,
# the right one 2% higher. A greedy policy ($\alpha = 0$) puts all its mass on the right peak; if the
# world later changes and that peak disappears, it has no idea the other exists. The maximum-entropy
# policy at a moderate $\alpha$ keeps substantial mass on both.
# **Claim:** at $\alpha = 0.05$ each peak's neighbourhood holds at least 25% of the probability; at $\alpha = 0$
# the left one holds none.

# %%
actions = np.linspace(-1, 1, 401 if not QUICK else 201)
bump = lambda center, height: height * np.exp(-0.5 * ((actions - center) / 0.12) ** 2)
two_peaks = bump(-0.5, 1.0) + bump(0.5, 1.02)

fig, ax = plt.subplots(figsize=(8, 3.5))
ax.plot(actions, two_peaks, c="k", label="reward r(a)")
ax2 = ax.twinx()
mass_left = {}
for a_temp, color in [(0.0, "C3"), (0.05, "C0"), (0.2, "C2")]:
    pi = maxent.softmax_policy(two_peaks, a_temp)
    mass_left[a_temp] = pi[actions < 0].sum()
    if a_temp == 0.0:  # all mass in one bin: draw it as a marker, not a spike that dwarfs the rest
        ax.axvline(actions[pi.argmax()], c=color, ls="--", label=r"greedy ($\alpha$=0): all mass here")
    else:
        ax2.plot(actions, pi, c=color, label=fr"$\pi^*$, $\alpha$={a_temp}")
ax.set(xlabel="action a", ylabel="reward")
ax2.set_ylabel("probability per bin")
ax.legend(loc="upper left", fontsize=8)
ax2.legend(loc="upper center", fontsize=8)
ax.set_title("the greedy policy keeps one peak; the max-entropy policy keeps both")
plt.tight_layout()
plt.show()
print({k: round(float(v), 3) for k, v in mass_left.items()}, "= mass on the left peak")
assert mass_left[0.0] == 0.0 and 0.25 <= mass_left[0.05] <= 0.75

# %% [markdown]
# ## A continuous action: the Gaussian policy and the reparameterisation trick
#
# For continuous actions a policy is a density, and its (differential) entropy for a Gaussian with
# standard deviations $\sigma_i$ in $d$ dimensions has a closed form that does not depend on the mean:
#
# $$ \mathcal{H}(\mathcal{N}(\mu, \mathrm{diag}\,\sigma^2)) = \sum_{i=1}^d \log \sigma_i + \tfrac{d}{2} \log (2 \pi e). \tag{gaussian-entropy} $$
#
# Unlike a discrete entropy it can be negative (for $\sigma < 1/\sqrt{2\pi e} \approx 0.24$).
# To *optimise* $\mathbb{E}_{a \sim \mathcal{N}(\mu, \sigma^2)}[r(a)]$ by gradient ascent we write the sample
# as a differentiable function of the parameters and independent noise,
#
# $$ a = \mu + \sigma\, \varepsilon, \quad \varepsilon \sim \mathcal{N}(0, 1), \qquad
# \nabla_{\mu,\sigma} \mathbb{E}[r(a)] = \mathbb{E}_\varepsilon[\nabla_{\mu,\sigma}\, r(\mu + \sigma \varepsilon)]. \tag{reparameterisation} $$
#
# This is the trick SAC's actor uses (chapter 4). Take $r(a) = -(a - 1)^2$. Then
# $J(\mu, \sigma) = -(\mu - 1)^2 - \sigma^2 + \alpha(\log \sigma + \tfrac12 \log 2\pi e)$, maximised at
# $\mu = 1$ and $\sigma = \sqrt{\alpha / 2}$: the entropy bonus stops the policy from collapsing to a point.
# **Claims:** (1) the closed-form entropy matches a Monte Carlo estimate of $-\mathbb{E}[\log p(a)]$;
# (2) stochastic gradient ascent with reparameterised gradients finds $\mu = 1$, $\sigma = \sqrt{\alpha/2}$;
# (3) the reparameterised gradient has lower variance than the score-function (REINFORCE) estimator.

# %%
print(inspect.getsource(maxent.gaussian_entropy))
torch.manual_seed(0)
n_mc = 200_000 if not QUICK else 20_000
for log_std in (-2.0, 0.0, 1.0):
    dist = torch.distributions.Normal(0.0, math.exp(log_std))
    mc = -dist.log_prob(dist.sample((n_mc,))).mean().item()
    print(f"log sigma = {log_std:+.1f}: closed form {maxent.gaussian_entropy([log_std]):+.4f}, Monte Carlo {mc:+.4f}")
    assert abs(mc - maxent.gaussian_entropy([log_std])) < 0.03

# %%
alpha = 0.5
mean = torch.zeros((), requires_grad=True)
log_std = torch.zeros((), requires_grad=True)
opt = torch.optim.Adam([mean, log_std], lr=0.05)
trace = []
for step in range(1500 if not QUICK else 600):
    a = maxent.reparameterise(mean, log_std, torch.randn(256))
    objective = -((a - 1) ** 2).mean() + alpha * (log_std + 0.5 * math.log(2 * math.pi * math.e))
    opt.zero_grad()
    (-objective).backward()
    opt.step()
    trace.append((mean.item(), log_std.exp().item()))
trace = np.array(trace)

# the two gradient estimators of d/dmu E[r(a)] at mu = 0, sigma = 1, one sample each
eps = torch.randn(10_000)
reparam_grad = -2 * (0.0 + eps - 1)  # d/dmu r(mu + sigma eps)
score_grad = -((eps - 1) ** 2) * eps  # r(a) * d/dmu log N(a; mu, 1)

fig, ax = plt.subplots(1, 2, figsize=(10, 3.5))
ax[0].plot(trace[:, 0], label=r"$\mu$")
ax[0].plot(trace[:, 1], label=r"$\sigma$")
ax[0].axhline(1.0, ls="--", c="C0", lw=1)
ax[0].axhline(math.sqrt(alpha / 2), ls="--", c="C1", lw=1, label=r"$\sqrt{\alpha/2}$")
ax[0].set(xlabel="gradient step", title=fr"reparameterised ascent, $\alpha$ = {alpha}")
ax[0].legend()
bins = np.linspace(-10, 15, 100)
ax[1].hist(score_grad.numpy(), bins=bins, alpha=0.6, density=True, label=f"score function (std {score_grad.std():.2f})")
ax[1].hist(reparam_grad.numpy(), bins=bins, alpha=0.6, density=True, label=f"reparameterised (std {reparam_grad.std():.2f})")
ax[1].set(xlabel=r"one-sample estimate of $\partial_\mu \mathbb{E}[r]$ (true value 2)", title="gradient estimators")
ax[1].legend()
plt.tight_layout()
plt.show()

final_mean, final_sigma = trace[-50:].mean(axis=0)
print(f"found mu = {final_mean:.3f} (optimum 1), sigma = {final_sigma:.3f} (optimum {math.sqrt(alpha / 2):.3f})")
assert abs(final_mean - 1) < 0.05 and abs(final_sigma - math.sqrt(alpha / 2)) < 0.05
assert abs(reparam_grad.mean() - 2) < 0.1 and abs(score_grad.mean() - 2) < 0.3
assert reparam_grad.std() < score_grad.std()

# %% [markdown]
# ## What the measurements support
#
# * In the one-step case the Boltzmann policy is exactly optimal for the maximum-entropy objective, and its
#   value is the soft maximum; both are computed without overflow at extreme reward scales.
# * The temperature moves the policy monotonically from greedy to uniform, trading reward for entropy.
# * Near-equal options both keep probability at moderate $\alpha$. That is a statement about this reward
#   shape; *whether* keeping both pays off (robustness) depends on the task, which later chapters measure.
# * Reparameterised gradients find the entropy-regularised Gaussian optimum, and here their variance is far
#   below the score-function estimator's. The gap is not a theorem for every reward; it holds for smooth
#   rewards like this one, which is why SAC's actor uses it.
#
# ## Exercises
#
# In `exercises/ch01_maximum_entropy.py`:
#
# 1. `softmax_policy(rewards, alpha)` - the Boltzmann policy, stable at any reward scale;
# 2. `soft_value(rewards, alpha)` - $\alpha \log\sum\exp(r/\alpha)$ without overflow;
# 3. `gaussian_entropy(log_std)` - the closed form of eq. (gaussian-entropy).
#
# Grade your work with `softac grade ch01` (untouched exercises show as *not attempted*).
