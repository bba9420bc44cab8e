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
# # Chapter 1. The maximum-entropy objective
#
# Soft Actor-Critic maximises reward *plus* the entropy of its own policy. This chapter states that objective and
# solves it exactly for a single decision. It then shows what the temperature $\alpha$ buys: a policy that keeps
# every good option alive instead of betting on one.
#
# ## The idea
#
# Ordinary reinforcement learning looks for a policy $\pi$ that maximises expected return. Maximum-entropy RL adds a
# bonus for how *uncertain* the policy still is about its action, at every visited state. The objective becomes
#
# $$
# \begin{aligned}
# J(\pi) &= \sum_t \mathbb{E}_{(s_t, a_t) \sim \rho_\pi}\big[\, r(s_t, a_t)
# \\ &\qquad {}+ \alpha\, \mathcal{H}(\pi(\cdot \mid s_t)) \,\big],
# \\ \mathcal{H}(p) &= -\sum_a p(a) \log p(a).
# \end{aligned} \tag{maxent-objective}
# $$
#
# The temperature $\alpha \ge 0$ sets the exchange rate between reward and entropy (in nats). At $\alpha = 0$ the
# bonus vanishes and $J$ is the ordinary objective; as $\alpha$ grows, the policy is pushed towards uniform. Three
# reasons to pay for entropy recur through the book:
#
# * **Exploration.** A policy with entropy keeps trying actions whose value it has not pinned down.
# * **Robustness.** When several actions are nearly as good, the policy keeps all of them, so a perturbation that
#   spoils one does not leave it with nothing.
# * **A smoother optimisation problem.** The hard `max` of Bellman backups becomes a soft, differentiable
#   `logsumexp` (chapter 2).

# %%
import math

import matplotlib.pyplot as plt
import numpy as np
import torch

from softac import maxent, quick_mode
from softac.lab.show import source

QUICK = quick_mode()
print("quick mode" if QUICK else "full mode")

# %% [markdown]
# ## One decision, solved exactly
#
# Consider one state (a *bandit*) and finitely many actions, each with a reward $r(a)$. The objective is
#
# $$ J(\pi) = \mathbb{E}_{a \sim \pi}[r(a)] + \alpha\, \mathcal{H}(\pi). \tag{maxent-bandit} $$
#
# Take $\alpha > 0$ (at $\alpha = 0$ the objective is plain reward, maximised by any policy on the best actions).
# Write $Z = \sum_a e^{r(a)/\alpha}$ and $\pi^*(a) = e^{r(a)/\alpha} / Z$, so that
# $\log \pi^*(a) = r(a)/\alpha - \log Z$. Then for any $\pi$,
#
# $$ \alpha \log Z - \alpha\, \mathrm{KL}(\pi \,\|\, \pi^*)
# = \alpha \log Z - \alpha \sum_a \pi(a) \big(\log \pi(a) - r(a)/\alpha + \log Z\big)
# = \mathbb{E}_\pi[r] + \alpha \mathcal{H}(\pi) = J(\pi): $$
#
# the two $\log Z$ terms cancel, and what is left is the objective.
# The KL is non-negative and zero only at $\pi = \pi^*$, so this *Boltzmann* (softmax) policy is the unique
# maximiser, with value $\alpha \log Z$:
#
# $$ \pi^*(a) = \frac{\exp(r(a)/\alpha)}{\sum_{b} \exp(r(b)/\alpha)} \tag{boltzmann-policy} $$
#
# $$ V^* = \max_\pi J(\pi) = \alpha \log \sum_a \exp(r(a)/\alpha). \tag{soft-value} $$
#
# $V^*$ is a *soft maximum*: it lies between $\max_a r(a)$ and $\max_a r(a) + \alpha \log |A|$, where $|A|$ is the
# number of actions. It tends to $\max_a r(a)$ as $\alpha \to 0$.
#
# Computed naively, $e^{r/\alpha}$ overflows at once ($r = 10^4$, $\alpha = 10^{-3}$ gives $e^{10^7}$); shifting by
# the largest reward keeps every exponent at or below zero. With a batch of states (one row per state) the shift must
# be each row's own maximum. A single global maximum would leave a row whose rewards all lie far below it with
# $e^{-10^7} = 0$ everywhere, and $0/0$. This is the code the rest of the book uses.

# %%
display(source(maxent.softmax_policy))
display(source(maxent.soft_value))

# %% [markdown]
# **Check (could fail):** the identity $J(\pi) = \alpha \log Z - \alpha \mathrm{KL}(\pi \| \pi^*)$ holds for every
# policy, the Boltzmann policy beats every other policy on $J$, and $J(\pi^*)$ equals the closed-form soft value. We
# test all three against many random policies, and the soft value at the extreme scale where a naive computation
# overflows.

# %%
rng = np.random.default_rng(0)
rewards = np.array([1.0, 0.2, 0.9, -0.5, 0.0])
alpha = 0.3
best = maxent.softmax_policy(rewards, alpha)
J_best = maxent.maxent_objective(best, rewards, alpha)
random_policies = rng.dirichlet(np.ones(len(rewards)), size=2000 if not QUICK else 200)
J_random = maxent.maxent_objective(random_policies, rewards, alpha)
kl_to_best = (random_policies * (np.log(random_policies) - np.log(best))).sum(axis=1)
assert np.allclose(J_random, maxent.soft_value(rewards, alpha) - alpha * kl_to_best, atol=1e-12)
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
# As $\alpha$ sweeps from near zero to large, $\pi^*$ moves from greedy to uniform. Its expected reward falls from
# $\max_a r(a)$ to the plain average, and its entropy rises from $0$ to $\log |A|$.
#
# The entropy starts from $0$ only because a single action has the largest reward in our running example,
# $r = (1, 0.2, 0.9, -0.5, 0)$. As $\alpha \to 0$ the Boltzmann policy becomes uniform over *all* maximisers, so
# with $k$ tied best actions the entropy starts from $\log k$.
#
# Both curves (Figure 1.1) are monotone, for any rewards. Write $\beta = 1/\alpha$, so
# $\log \pi^*(a) = \beta r(a) - \log Z$ and $\mathcal{H}(\pi^*) = \log Z - \beta\, \mathbb{E}_{\pi^*}[r]$.
# Differentiating, $\frac{d}{d\beta} \log Z = \mathbb{E}_{\pi^*}[r]$ and
# $\frac{d}{d\beta} \mathbb{E}_{\pi^*}[r] = \mathrm{Var}_{\pi^*}(r) \ge 0$, hence
# $\frac{d}{d\beta} \mathcal{H}(\pi^*) = -\beta\, \mathrm{Var}_{\pi^*}(r) \le 0$: as $\alpha$ grows ($\beta$
# falls) the expected reward falls and the entropy rises.
#
# **Claim:** both curves are monotone in $\alpha$ and reach their greedy and uniform limits: to $10^{-6}$ at
# $\alpha = 10^{-3}$, and to $0.01$ at $\alpha = 100$. With two tied best actions, the small-$\alpha$ entropy is
# $\log 2$, not $0$.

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
assert abs(expected_reward[-1] - rewards.mean()) < 0.01
assert policy_entropy[0] < 1e-6  # one best action: the greedy limit is deterministic

tied = np.array([1.0, 0.2, 1.0, -0.5, 0.0])  # actions 0 and 2 share the best reward
tied_entropy = maxent.entropy(maxent.softmax_policy(tied, alphas[0]))
print(f"entropy at alpha = {alphas[0]:g}: one best action {policy_entropy[0]:.2e}, two tied best actions {tied_entropy:.4f} (log 2 = {math.log(2):.4f})")
assert abs(tied_entropy - math.log(2)) < 1e-6

# %% [markdown]
# **Figure 1.1.** The Boltzmann policy's expected reward (left) and entropy (right) as $\alpha$ sweeps from $10^{-3}$ to
# $100$, for the five rewards $(1, 0.2, 0.9, -0.5, 0)$. The reward falls from its maximum to the mean reward, and the
# entropy rises from $0$ to $\log 5$.
#
# ## Two near-equal peaks: keep both
#
# Discretise a one-dimensional action $a \in [-1, 1]$ into many bins and give it a reward with two bumps, the right
# one 2% higher. A greedy policy ($\alpha = 0$) puts all its mass on the right peak. If the world later changes and
# that peak disappears, the greedy policy has no idea the other exists. The maximum-entropy policy at a moderate
# $\alpha$ keeps substantial mass on both. Call a peak's *neighbourhood* the actions within $0.25$ of its centre
# (about two bump widths).
#
# **Claim:** at $\alpha = 0.05$ each peak's neighbourhood holds at least 25% of the probability, and the two together
# hold at least 95%. At $\alpha = 0.2$ each neighbourhood also holds at least 25%. At $\alpha = 0$ the left
# neighbourhood holds none.

# %%
actions = np.linspace(-1, 1, 401 if not QUICK else 201)
bump = lambda center, height: height * np.exp(-0.5 * ((actions - center) / 0.12) ** 2)
two_peaks = bump(-0.5, 1.0) + bump(0.5, 1.02)

fig, ax = plt.subplots(figsize=(8, 3.5))
ax.plot(actions, two_peaks, c="k", label="reward r(a)")
ax2 = ax.twinx()
near_left, near_right = np.abs(actions + 0.5) <= 0.25, np.abs(actions - 0.5) <= 0.25
mass_near = {}
for a_temp, color in [(0.0, "C3"), (0.05, "C0"), (0.2, "C2")]:
    pi = maxent.softmax_policy(two_peaks, a_temp)
    mass_near[a_temp] = (pi[near_left].sum(), pi[near_right].sum())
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
for a_temp, (left, right) in mass_near.items():
    print(f"alpha = {a_temp}: mass within 0.25 of the left peak {left:.3f}, of the right peak {right:.3f}")
assert mass_near[0.0] == (0.0, 1.0)
assert min(mass_near[0.05]) >= 0.25 and sum(mass_near[0.05]) >= 0.95
assert min(mass_near[0.2]) >= 0.25  # the caption: both maximum-entropy policies keep mass on each peak

# %% [markdown]
# **Figure 1.2.** A reward with two bumps (black, left axis), the right one 2% higher, and the Boltzmann policy at
# $\alpha = 0.05$ and $0.2$ (right axis). The greedy policy puts all its mass on the right peak (dashed line); both
# maximum-entropy policies keep mass on each peak.
#
# ## A continuous action: the Gaussian policy and the reparameterisation trick
#
# For continuous actions a policy is a density, and its entropy is a differential entropy. A Gaussian with standard
# deviations $\sigma_i$ in $d$ dimensions has
#
# $$ \begin{aligned} \mathcal{H}(\mathcal{N}(\mu, \mathrm{diag}\,\sigma^2)) &= \sum_{i=1}^d \log \sigma_i
# \\ &\quad {}+ \tfrac{d}{2} \log (2 \pi e). \end{aligned} \tag{gaussian-entropy} $$
#
# This closed form does not depend on the mean. Unlike a discrete entropy, it can be negative (in one dimension, for
# $\sigma < 1/\sqrt{2\pi e} \approx 0.24$).
#
# To *optimise* $\mathbb{E}_{a \sim \mathcal{N}(\mu, \sigma^2)}[r(a)]$ by gradient ascent, we write the sample as a
# differentiable function of the parameters and of independent noise:
#
# $$ \begin{gathered} a = \mu + \sigma\, \varepsilon, \quad \varepsilon \sim \mathcal{N}(0, 1),
# \\ \nabla_{\mu,\sigma} \mathbb{E}[r(a)] = \mathbb{E}_\varepsilon[\nabla_{\mu,\sigma}\, r(\mu + \sigma \varepsilon)]. \end{gathered} \tag{reparameterisation} $$
#
# This is the trick SAC's *actor*, its policy network, uses (chapter 4). Take $r(a) = -(a - 1)^2$. Then
# $J(\mu, \sigma) = -(\mu - 1)^2 - \sigma^2 + \alpha(\log \sigma + \tfrac12 \log 2\pi e)$, maximised at
# $\mu = 1$ and $\sigma = \sqrt{\alpha / 2}$: the entropy bonus stops the policy from collapsing to a point.
#
# **Claims:** (1) the closed-form entropy matches a Monte Carlo estimate of $-\mathbb{E}[\log p(a)]$;
# (2) stochastic gradient ascent with reparameterised gradients finds $\mu = 1$, $\sigma = \sqrt{\alpha/2}$.

# %%
display(source(maxent.gaussian_entropy))
display(source(maxent.reparameterise))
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

fig, ax = plt.subplots(figsize=(6, 3.5))
ax.plot(trace[:, 0], label=r"$\mu$")
ax.plot(trace[:, 1], label=r"$\sigma$")
ax.axhline(1.0, ls="--", c="C0", lw=1)
ax.axhline(math.sqrt(alpha / 2), ls="--", c="C1", lw=1, label=r"$\sqrt{\alpha/2}$")
ax.set(xlabel="gradient step", title=fr"reparameterised ascent, $\alpha$ = {alpha}")
ax.legend()
plt.tight_layout()
plt.show()

final_mean, final_sigma = trace[-50:].mean(axis=0)
print(f"found mu = {final_mean:.3f} (optimum 1), sigma = {final_sigma:.3f} (optimum {math.sqrt(alpha / 2):.3f})")
assert abs(final_mean - 1) < 0.05 and abs(final_sigma - math.sqrt(alpha / 2)) < 0.05

# %% [markdown]
# **Figure 1.3.** Reparameterised gradient ascent on $J(\mu, \sigma)$ for $r(a) = -(a - 1)^2$ at $\alpha = 0.5$. Both
# parameters settle on their optimum (dashed), $\mu = 1$ and $\sigma = \sqrt{\alpha/2} = 0.5$, and stay there up to the
# noise of 256-sample gradients.
#
# ## Two gradient estimators, and when each wins
#
# For $a \sim \mathcal{N}(\mu, \sigma^2)$ there are two unbiased one-sample estimates of
# $\partial_\mu \mathbb{E}[r(a)]$:
#
# $$ \begin{aligned} \hat g_{\text{rep}} &= r'(\mu + \sigma \varepsilon), \\
# \hat g_{\text{sf}} &= \big(r(a) - b\big)\, \partial_\mu \log \mathcal{N}(a; \mu, \sigma^2)
# \\ &= \big(r(a) - b\big) \frac{a - \mu}{\sigma^2}, \end{aligned} \tag{gradient-estimators} $$
#
# the reparameterised one (eq. reparameterisation) and the score-function (REINFORCE) one. The baseline $b$ is any
# constant: it leaves the mean unchanged because $\mathbb{E}[\partial_\mu \log \mathcal{N}(a; \mu, \sigma^2)] = 0$.
#
# Neither estimator has lower variance for every reward. The spread of $\hat g_{\text{rep}}$ comes from the reward's
# *slope* over the actions the policy samples. The spread of $\hat g_{\text{sf}}$ comes from the reward's *size* there
# (measured from $b$), divided by $\sigma$. A rule of thumb, not a theorem, says which wins. Reparameterisation wins
# when $r$ is smooth on the scale $\sigma$: $r$'s slope times $\sigma$ is no larger than $r$'s variation across the
# samples. It loses when $r$ wiggles on a scale much finer than $\sigma$, because then the slope is large while $r$
# itself stays small. The variances in the two cases below are computed exactly.
#
# At $\mu = 0$, $\sigma = 1$ both are available in closed form from the moments of a standard normal
# ($\mathbb{E}\varepsilon^2 = 1$, $\mathbb{E}\varepsilon^4 = 3$, $\mathbb{E}\varepsilon^6 = 15$, odd moments 0):
#
# * $r(a) = -(a - 1)^2$, true gradient $2$. $\hat g_{\text{rep}} = -2(\varepsilon - 1)$ has standard deviation $2$.
#   $\hat g_{\text{sf}} = (r(\varepsilon) - b)\,\varepsilon$ has variance
#   $\mathbb{E}[(r - b)^2 \varepsilon^2] - 2^2 = 30 + 8b + b^2$: standard deviation $\sqrt{30} \approx 5.48$ without a
#   baseline, $\sqrt{18} \approx 4.24$ with the usual baseline $b = \mathbb{E}[r] = -2$, and $\sqrt{14} \approx 3.74$
#   with the best constant, $b = -4$. Reparameterisation wins against every constant baseline.
# * $r(a) = \sin(20 a)$, true gradient $20 e^{-200} \approx 0$. $\hat g_{\text{rep}} = 20 \cos(20 \varepsilon)$ has
#   variance $400\, \mathbb{E}[\cos^2 (20 \varepsilon)] - (20 e^{-200})^2 = 200 (1 + e^{-800}) - 400 e^{-400}
#   \approx 200$, standard deviation $\approx 14.14$. $\hat g_{\text{sf}} = \sin(20 \varepsilon)\, \varepsilon$ has
#   variance $\approx 1/2$, standard deviation $\approx 0.71$. Here $\mathbb{E}[r] = 0$, so the baseline
#   $b = \mathbb{E}[r]$ changes nothing. The score function wins, by a factor of 20.
#
# **Claims:** (3) the measured standard deviations match these closed forms to within 5%. (4) For the smooth
# quadratic, the reparameterised estimator has the lowest variance, against the best constant baseline too. (5) For
# $\sin(20a)$ the order reverses: the reparameterised estimator's standard deviation is more than ten times the score
# function's.

# %%
n_samples = 100_000
eps = torch.randn(n_samples, dtype=torch.float64)  # a = mu + sigma eps at mu = 0, sigma = 1
quadratic, wiggly = lambda a: -((a - 1) ** 2), lambda a: torch.sin(20 * a)
estimators = {  # (reward, estimator): (one-sample estimates, eq. gradient-estimators; exact std; true gradient)
    ("-(a-1)^2", "reparameterised"): (-2 * (eps - 1), 2.0, 2.0),
    ("-(a-1)^2", "score function, b = 0"): (quadratic(eps) * eps, math.sqrt(30), 2.0),
    ("-(a-1)^2", "score function, b = E[r] = -2"): ((quadratic(eps) + 2) * eps, math.sqrt(18), 2.0),
    ("-(a-1)^2", "score function, b = -4 (best)"): ((quadratic(eps) + 4) * eps, math.sqrt(14), 2.0),
    ("sin(20a)", "reparameterised"): (20 * torch.cos(20 * eps), math.sqrt(200), 0.0),
    ("sin(20a)", "score function, b = E[r] = 0"): (wiggly(eps) * eps, math.sqrt(0.5), 0.0),
}
measured_std = {}
for (reward, name), (estimates, exact_std, true_grad) in estimators.items():
    measured_std[reward, name] = estimates.std().item()
    standard_error = exact_std / math.sqrt(n_samples)
    print(f"r = {reward:9s} {name:30s} mean {estimates.mean().item():+.3f} (true {true_grad:+.3f}), "
          f"std {measured_std[reward, name]:6.3f} (exact {exact_std:6.3f})")
    assert abs(estimates.mean().item() - true_grad) < 5 * standard_error  # both are unbiased
    assert abs(measured_std[reward, name] / exact_std - 1) < 0.05

fig, ax = plt.subplots(1, 2, figsize=(11, 3.5))
for panel, (reward, true_grad, bins) in enumerate([("-(a-1)^2", 2, np.linspace(-10, 15, 100)),
                                                  ("sin(20a)", 0, np.linspace(-22, 22, 120))]):
    for (r_name, name), (estimates, _, _) in estimators.items():
        if r_name == reward:
            ax[panel].hist(estimates.numpy(), bins=bins, alpha=0.5, density=True,
                           label=f"{name} (std {measured_std[reward, name]:.2f})")
    ax[panel].set(xlabel=fr"one-sample estimate of $\partial_\mu \mathbb{{E}}[r]$ (true value {true_grad})",
                  title=f"r(a) = {reward}")
    ax[panel].legend(fontsize=8)
plt.tight_layout()
plt.show()

score_stds = [std for (reward, name), std in measured_std.items() if reward == "-(a-1)^2" and name != "reparameterised"]
assert measured_std["-(a-1)^2", "reparameterised"] < min(score_stds)  # against every baseline tried
assert measured_std["sin(20a)", "reparameterised"] > 10 * measured_std["sin(20a)", "score function, b = E[r] = 0"]

# %% [markdown]
# **Figure 1.4.** One-sample estimates of $\partial_\mu \mathbb{E}[r]$ at $\mu = 0$, $\sigma = 1$, for the quadratic
# (left) and $\sin(20a)$ (right); the legend gives each standard deviation. On the quadratic the score function's
# estimates have the long tails; on $\sin(20a)$ the reparameterised ones spread over $[-20, 20]$.
#
# ## What we learned
#
# * **For one decision, the Boltzmann policy is exactly optimal, and its value is the soft maximum.** The code
#   computes both without overflow, even at extreme reward scales.
# * **The temperature moves the policy monotonically from greedy to uniform.** As $\alpha$ grows, the policy trades
#   reward for entropy.
# * **At a moderate $\alpha$, near-equal options both keep probability.** That is a statement about this reward
#   shape. *Whether* keeping both pays off (robustness) depends on the task, which later chapters measure.
# * **Reparameterised gradients find the entropy-regularised Gaussian optimum.** On $r(a) = -(a - 1)^2$ the entropy
#   bonus holds $\sigma$ at $\sqrt{\alpha/2}$ instead of letting it collapse to a point.
# * **Which gradient estimator has the lower variance depends on the reward.** On the smooth quadratic the
#   reparameterised one wins, with standard deviation 2. The score function's is 5.48 without a baseline, 4.24 with
#   the baseline $b = \mathbb{E}[r]$ and 3.74 with the best constant. For $\sin(20a)$, which wiggles far faster than
#   the policy's $\sigma = 1$, reparameterisation loses by a factor of 20 (14.1 against 0.71). SAC's actor
#   differentiates a learned soft Q-function (the *critic*; chapter 2 defines soft Q-functions). It uses
#   reparameterisation because the critic is meant to be smooth in the action on the scale of the policy's noise.
#   That smoothness is a property of the critic, not of the estimator. Nothing in this chapter shows that it holds.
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
