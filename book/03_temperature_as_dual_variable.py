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
# # Chapter 3. The temperature as a dual variable
#
# Choosing $\alpha$ by hand is awkward: its right value depends on the reward scale, and it should change as
# the policy improves. This chapter constrains the policy's *entropy* instead, derives $\alpha$ as the Lagrange
# multiplier of that constraint, and checks on finite MDPs that dual gradient descent on $\alpha$ finds the exact
# multipliers and hits the entropy target.
#
# ## The constrained problem
#
# Ask for the largest expected return among policies whose expected entropy, at every step, is at least a
# target $\bar{\mathcal{H}}$:
#
# $$ \max_{\pi_{0:T}} \; \mathbb{E}_{\rho_\pi}\Big[\sum_{t=0}^T r(s_t, a_t)\Big]
# \quad \text{s.t.} \quad \mathbb{E}_{(s_t, a_t) \sim \rho_\pi}\big[-\log \pi_t(a_t \mid s_t)\big] \ge \bar{\mathcal{H}} \quad \forall t. \tag{constrained} $$
#
# Only the *average* entropy over the states visited at step $t$ is constrained: the policy may be nearly
# deterministic where precision matters and random elsewhere.
#
# ## The finite-horizon derivation, from the last step back
#
# The policy at step $t$ affects only rewards from $t$ on, so the problem nests:
# $\max_{\pi_0}\big(\mathbb{E}[r_0] + \max_{\pi_1}(\dots + \max_{\pi_T} \mathbb{E}[r_T])\big)$.
# At the last step, attach a multiplier $\alpha_T \ge 0$ to its constraint. The Lagrangian is
# $\mathbb{E}[r(s_T, a_T) - \alpha_T \log \pi_T(a_T|s_T)] - \alpha_T \bar{\mathcal H}$, and
#
# $$ \max_{\pi_T} \mathbb{E}[r(s_T, a_T)] = \min_{\alpha_T \ge 0} \max_{\pi_T} \mathbb{E}\big[r(s_T, a_T) - \alpha_T \log \pi_T(a_T \mid s_T)\big] - \alpha_T \bar{\mathcal{H}}. \tag{dual} $$
#
# *Why the min and max may be swapped (strong duality).* Written in terms of the step's state-action
# distribution $d(s, a) = \rho_T(s)\pi_T(a|s)$, the objective is linear in $d$ and the expected entropy
# $-\sum_{s,a} d(s,a) \log \frac{d(s,a)}{\sum_b d(s,b)}$ is concave in $d$, so the feasible set is convex; a
# strictly feasible policy exists whenever $\bar{\mathcal H} < \log|A|$ (Slater's condition).
#
# For fixed $\alpha_T$ the inner maximisation is chapter 1's problem in every state: $\pi_T^*(\cdot|s;\alpha_T)$
# is the Boltzmann policy of $r(s, \cdot)$ at temperature $\alpha_T$. The outer minimisation picks
#
# $$ \alpha_T^* = \arg\min_{\alpha_T \ge 0} \; \mathbb{E}_{\pi_T^*}\big[-\alpha_T \log \pi_T^*(a_T \mid s_T; \alpha_T) - \alpha_T \bar{\mathcal{H}}\big]. \tag{alpha-star} $$
#
# Define the soft Q-function recursively, with $Q_T^* = r$ and
#
# $$ Q_t^*(s_t, a_t) = r(s_t, a_t) + \mathbb{E}_{s_{t+1}}\Big[\mathbb{E}_{a_{t+1} \sim \pi^*_{t+1}}\big[Q_{t+1}^*(s_{t+1}, a_{t+1}) - \alpha_{t+1}^* \log \pi_{t+1}^*(a_{t+1} \mid s_{t+1})\big]\Big]. \tag{soft-q-recursion} $$
#
# Substituting the solved last step into step $T-1$ leaves the same problem with $Q_{T-1}^*$ in place of $r$
# (plus the constant $-\alpha_T^*\bar{\mathcal H}$), so the argument repeats back to $t = 0$: every step's policy is
# the Boltzmann policy of its soft Q at its own temperature $\alpha_t^*$, and $\alpha_t^*$ solves (alpha-star).
# Two facts make $\alpha_t^*$ easy to find: the dual is convex in $\alpha_t$ with derivative
# $\mathbb{E}_{\rho_t}[\mathcal H(\pi_t)] - \bar{\mathcal H}$, and that expected entropy is non-decreasing in $\alpha_t$.
# So $\alpha_t^*$ is where the entropy meets the target, or $0$ when even the greedy policy satisfies the
# constraint (complementary slackness). `softac.temperature.solve_finite_horizon` finds them by bisection;
# since $\rho_t$ depends on the earlier steps' policies, it repeats backward sweeps until the multipliers settle,
# and we check the result has zero duality gap.
#
# ## The practical, stationary version
#
# SAC drops the time index: one policy, one soft Q-function, one temperature, and the constraint averaged over
# the states in the replay buffer $\mathcal D$. Exact minimisation over $\alpha$ is replaced by one gradient step
# per update (*truncated dual gradient descent*) on
#
# $$ J(\alpha) = \mathbb{E}_{s \sim \mathcal{D},\, a \sim \pi(\cdot|s)}\big[-\alpha \log \pi(a \mid s) - \alpha \bar{\mathcal{H}}\big], \tag{temperature-loss} $$
#
# $$ \frac{\partial J}{\partial \alpha} = \mathcal{H}(\pi) - \bar{\mathcal{H}}: \quad \alpha \leftarrow \max\big(0, \alpha - \lambda (\mathcal{H}(\pi) - \bar{\mathcal{H}})\big). \tag{dual-gradient} $$
#
# Entropy below target raises $\alpha$; above target lowers it. Implementations usually optimise $\log\alpha$ with
# the surrogate $\mathbb{E}[-\log\alpha\,(\log\pi + \bar{\mathcal H})]$, whose gradient in $\log\alpha$ is the same
# $\mathcal H - \bar{\mathcal H}$: same fixed point, no projection needed, but a step now multiplies $\alpha$ by
# $e^{-\lambda(\mathcal H - \bar{\mathcal H})}$.
#
# $$ \log\alpha \leftarrow \log\alpha - \lambda\,(\mathcal{H}(\pi) - \bar{\mathcal{H}}). \tag{log-temperature-loss} $$
#
# **Target entropy.** For continuous actions SAC uses $\bar{\mathcal H} = -|A|$ (differential entropy can be
# negative). For discrete actions the maximum is $\log|A|$ and a target is a fraction of it.

# %%
import inspect
import math

import matplotlib.pyplot as plt
import numpy as np
import torch
from gymnasium import spaces

from softac import quick_mode
from softac import tabular as T
from softac import temperature as K

QUICK = quick_mode()
for fn in (K.temperature_loss, K.log_temperature_loss, K.dual_step):
    print(inspect.getsource(fn))
print("Box(6) target:", K.target_entropy(spaces.Box(-1, 1, (6,))), "  Discrete(4), fraction 0.5:", round(K.target_entropy(spaces.Discrete(4)), 4))

# %% [markdown]
# ## Experiment 1: dual gradient descent finds the exact multipliers
#
# A random 12-state, 3-action MDP, horizon $T = 8$, target $\bar{\mathcal H} = 0.5$ nats (45% of $\log 3$).
# **Claims:** the exact solution has every constraint tight and zero duality gap; dual gradient descent,
# with the inner soft problem solved exactly at each step, converges to the same $\alpha_t^*$ (gap below $10^{-6}$),
# and the expected entropy at every step meets $\bar{\mathcal H}$.

# %%
mdp = T.random_mdp(12, 3, gamma=0.9, seed=3, branching=4)
horizon, target = 8, 0.5
exact = K.solve_finite_horizon(mdp, horizon, target)
alpha_hist, entropy_hist = K.dual_gradient_descent(mdp, horizon, target, lr=1.0, steps=800 if not QUICK else 300)
gap = np.abs(alpha_hist[-1] - exact.alphas).max()
print("exact alpha_t*:", exact.alphas.round(4))
print(f"duality gap {exact.dual_value - exact.expected_return:.2e};  max |alpha_DGD - alpha*| = {gap:.2e}")

fig, ax = plt.subplots(1, 2, figsize=(11, 3.5))
for t in (0, 4, 8):
    line, = ax[0].plot(alpha_hist[:, t], label=f"t = {t}")
    ax[0].axhline(exact.alphas[t], ls="--", c=line.get_color(), lw=1)
ax[0].set(xlabel="dual step", ylabel=r"$\alpha_t$", title="dual descent (solid) vs exact (dashed)")
ax[0].legend()
ax[1].plot(entropy_hist[-1], "o-", label="after dual descent")
ax[1].axhline(target, ls="--", c="k", label=r"target $\bar{\mathcal{H}}$")
ax[1].set(xlabel="step t", ylabel=r"$\mathbb{E}_{\rho_t}[\mathcal{H}(\pi_t)]$", ylim=(0, math.log(3)), title="every step meets the target")
ax[1].legend()
plt.tight_layout()
plt.show()
assert abs(exact.dual_value - exact.expected_return) < 1e-8 and np.allclose(exact.entropies, target, atol=1e-8)
assert gap < 1e-6 and np.allclose(entropy_hist[-1], target, atol=1e-6)

# %% [markdown]
# ## Experiment 2: the average meets the target, individual states do not have to
#
# **Claim:** at a fixed step the entropy of $\pi_t(\cdot|s)$ varies widely across states while its
# $\rho_t$-weighted average equals $\bar{\mathcal H}$.

# %%
t = 3
state_entropy = T.policy_entropy(exact.pi[t])
order = np.argsort(state_entropy)
fig, ax = plt.subplots(figsize=(7, 3.2))
shade = plt.cm.Blues(0.3 + 0.7 * exact.rho[t][order] / exact.rho[t].max())
ax.bar(range(mdp.n_states), state_entropy[order], color=shade)
ax.axhline(target, ls="--", c="k", label=r"$\bar{\mathcal{H}}$ = weighted average")
ax.set(xlabel="state (sorted; darker = visited more at t)", ylabel=r"$\mathcal{H}(\pi_t(\cdot|s))$", title=f"per-state entropy at t = {t}")
ax.legend()
plt.show()
print(f"per-state entropy ranges over [{state_entropy.min():.3f}, {state_entropy.max():.3f}]; weighted mean {exact.rho[t] @ state_entropy:.6f}")
assert state_entropy.max() - state_entropy.min() > 0.2 and abs(exact.rho[t] @ state_entropy - target) < 1e-8

# %% [markdown]
# ## Experiment 3: learned versus fixed temperature, and when the learned one oscillates
#
# Now the stationary version on a discounted MDP, run as SAC runs it: each iteration does one soft policy
# evaluation and improvement at the current $\alpha$, then *one* dual step. Seed 003's discussion asks whether a
# learned $\alpha$ settles or oscillates. **Claims:** with a moderate step the learned $\alpha$ converges to the
# exact stationary $\alpha^*$ and its entropy to the target, whatever it starts from; with a large step the
# $\alpha$-parameterised update never settles (it swings, bouncing off the projection at $\alpha = 0$), while the log-parameterised one at the same step
# converges.

# %%
stationary = T.random_mdp(10, 3, gamma=0.9, seed=0, branching=3)
target_s = 0.5
alpha_star = K.stationary_alpha_star(stationary, target_s)
iters = 120
runs = {
    "fixed alpha = 1.0": K.stationary_dual_descent(stationary, None, iters, alpha0=1.0),
    "fixed alpha = 0.05": K.stationary_dual_descent(stationary, None, iters, alpha0=0.05),
    "learned, log-alpha, lr 0.3": K.stationary_dual_descent(stationary, target_s, iters, lr=0.3),
    "learned, alpha, lr 3 (oscillates)": K.stationary_dual_descent(stationary, target_s, iters, lr=3.0, parameterisation="alpha"),
    "learned, log-alpha, lr 3": K.stationary_dual_descent(stationary, target_s, iters, lr=3.0),
}
fig, ax = plt.subplots(1, 3, figsize=(15, 3.5))
for name, log in runs.items():
    for axis, key in zip(ax, ("alpha", "entropy", "return")):
        axis.plot(log[key], label=name)
ax[0].axhline(alpha_star, ls="--", c="k", lw=1, label=r"exact $\alpha^*$")
ax[0].set(yscale="log", xlabel="iteration", title=r"$\alpha$")
ax[1].axhline(target_s, ls="--", c="k", lw=1)
ax[1].set(xlabel="iteration", title="average entropy (target dashed)")
ax[2].set(xlabel="iteration", title="expected return (reward only)")
ax[0].legend(fontsize=7)
plt.tight_layout()
plt.show()
osc = runs["learned, alpha, lr 3 (oscillates)"]["alpha"][-20:]
print(f"alpha* = {alpha_star:.4f}; log-alpha lr 0.3 ends at {runs['learned, log-alpha, lr 0.3']['alpha'][-1]:.4f}; "
      f"alpha-form lr 3 keeps swinging between {osc.min():.3f} and {osc.max():.3f}")
assert abs(runs["learned, log-alpha, lr 0.3"]["alpha"][-1] - alpha_star) < 1e-6
assert abs(runs["learned, log-alpha, lr 3"]["alpha"][-1] - alpha_star) < 1e-6
assert osc.max() - osc.min() > 0.5

# %% [markdown]
# **Reading.** The oscillation is a property of the *step size* of truncated dual descent, not of the constrained
# problem: the fixed point is the same, and near it the update is a map $\alpha \mapsto \alpha - \lambda(\mathcal H(\alpha) - \bar{\mathcal H})$
# that overshoots when $\lambda\,\mathcal H'(\alpha) > 2$. The log form's effective step near $\alpha^*$ is
# $\lambda\,\alpha^*\mathcal H'(\alpha^*)$, smaller here since $\alpha^* < 1$; with a larger $\alpha^*$ it can
# overshoot too. In SAC the learning rate is small ($3\cdot10^{-4}$) and the entropy is estimated from a
# minibatch, so one sees noise around the target rather than a clean cycle; a sustained swing there points
# to a critic or policy that lags far behind $\alpha$.
#
# ## Experiment 4: complementary slackness
#
# **Claim:** a target the greedy policy already satisfies ($\bar{\mathcal H} \le 0$ for discrete actions) makes the
# constraint inactive: the exact multipliers are 0, and dual descent drives $\alpha$ to 0, recovering ordinary RL.

# %%
inactive = K.solve_finite_horizon(mdp, horizon, target=-0.5)
inactive_hist, _ = K.dual_gradient_descent(mdp, horizon, target=-0.5, lr=0.5, steps=30)
stationary_inactive = K.stationary_dual_descent(stationary, -0.5, 60, lr=0.5, alpha0=1.0, parameterisation="alpha")
print("exact:", inactive.alphas, " after 30 dual steps:", inactive_hist[-1], " stationary:", stationary_inactive["alpha"][-1])
assert np.all(inactive.alphas == 0) and np.all(inactive_hist[-1] == 0) and stationary_inactive["alpha"][-1] == 0

# %% [markdown]
# ## Experiment 5: the discrete target-entropy pitfall
#
# A common choice for discrete SAC is $\bar{\mathcal H} = 0.98 \log|A|$. With $|A| = 2$ that leaves 2% of slack,
# and chapter 2 showed the largest *reachable* average entropy can lie below $\log|A|$: where an episode can end,
# the soft-optimal policy at large $\alpha$ prefers states with more future entropy. If the target is above what
# any $\alpha$ reaches, the dual gradient never changes sign and $\alpha$ grows without bound.
# **Claim:** on a two-action MDP with a terminal state, $0.98\log 2$ sends $\alpha$ past $10^3$ and still rising,
# while $0.5\log 2$ settles.

# %%
two_actions = T.random_mdp(10, 2, gamma=0.9, seed=1, branching=3, n_terminal=1)
steps = 300 if not QUICK else 200
high = K.stationary_dual_descent(two_actions, 0.98 * math.log(2), steps, lr=0.5)
half = K.stationary_dual_descent(two_actions, 0.5 * math.log(2), steps, lr=0.5)
fig, ax = plt.subplots(1, 2, figsize=(10, 3.5))
ax[0].semilogy(high["alpha"], label=r"$0.98 \log 2$")
ax[0].semilogy(half["alpha"], label=r"$0.5 \log 2$")
ax[0].set(xlabel="iteration", title=r"$\alpha$")
ax[0].legend()
ax[1].plot(high["entropy"], label="entropy, 0.98 target")
ax[1].plot(half["entropy"], label="entropy, 0.5 target")
ax[1].axhline(0.98 * math.log(2), ls="--", c="C0", lw=1)
ax[1].axhline(0.5 * math.log(2), ls="--", c="C1", lw=1)
ax[1].set(xlabel="iteration", title="the 0.98 target is never reached")
ax[1].legend()
plt.tight_layout()
plt.show()
print(f"final alpha: {high['alpha'][-1]:.3g} (0.98 target), {half['alpha'][-1]:.4f} (0.5 target)")
assert high["alpha"][-1] > 1e3 and np.all(np.diff(high["alpha"][10:]) > 0) and abs(half["entropy"][-1] - 0.5 * math.log(2)) < 1e-6

# %% [markdown]
# ## Experiment 6: parameterising by $\alpha$ or by $\log\alpha$
#
# **Claim:** from starts on both sides of $\alpha^*$ and at a small step size, both forms converge to the same
# $\alpha^*$, at different speeds: the log form takes steps proportional to $\alpha$, so it moves slowly from a
# tiny start and fast from a large one, while the additive form does the opposite in relative terms.

# %%
fig, ax = plt.subplots(figsize=(7, 3.5))
finals = []
for alpha0, ls in ((0.01, "-"), (5.0, ":")):
    for param, color in (("alpha", "C0"), ("log_alpha", "C1")):
        log = K.stationary_dual_descent(stationary, target_s, 200, lr=0.2, alpha0=alpha0, parameterisation=param)
        finals.append(log["alpha"][-1])
        ax.plot(log["alpha"], ls=ls, c=color, label=f"{param}, start {alpha0}")
ax.axhline(alpha_star, c="k", lw=1, ls="--", label=r"$\alpha^*$")
ax.set(yscale="log", xlabel="iteration", ylabel=r"$\alpha$", title="same fixed point, different paths")
ax.legend(fontsize=8)
plt.show()
print("final alphas:", np.round(finals, 6), " alpha* =", round(alpha_star, 6))
assert np.allclose(finals, alpha_star, atol=1e-4)

# %% [markdown]
# ## The loss is a batch mean
#
# With $B$ sampled states the estimate of $\partial J/\partial\alpha$ is an average. Summing instead multiplies the
# step by $B$ (256 in SAC), which at the default learning rate would be the "large step" regime above.
# **Claim:** the gradient of the summed loss is exactly $B$ times that of the mean.

# %%
log_pi = torch.randn(256) - 2.0
grads = {}
for reduction in ("mean", "sum"):
    log_alpha = torch.tensor(0.0, requires_grad=True)
    per_sample = -(log_alpha * (log_pi + (-1.0)))
    (per_sample.mean() if reduction == "mean" else per_sample.sum()).backward()
    grads[reduction] = log_alpha.grad.item()
print(grads, "ratio", grads["sum"] / grads["mean"])
assert abs(grads["sum"] / grads["mean"] - 256) < 1e-3
assert abs(grads["mean"] - ((-log_pi).mean() - (-1.0)).item()) < 1e-5  # the mean's gradient is H - H-bar

# %% [markdown]
# ## What the measurements support
#
# * On finite-horizon tabular MDPs the recursion of the derivation is exact: the multipliers it finds meet the
#   entropy constraint at every step with zero duality gap, and dual gradient descent converges to them (gap
#   below $10^{-6}$ here; `tests/test_temperature.py` checks nine random MDPs).
# * The stationary, truncated version used by SAC converges to the exact stationary $\alpha^*$ at moderate step sizes
#   in either parameterisation; it oscillates when the step is too large for the local slope of entropy in $\alpha$.
# * An unreachable target is not a tuning problem but a bug: $\alpha$ diverges. For continuous actions, $-|A|$ is
#   always reachable by a Gaussian (its entropy is unbounded above), which is one reason the heuristic is safe there.
# * Not shown here: how minibatch noise in the entropy estimate interacts with the step size; chapter 4 measures
#   $\alpha$ and entropy during real SAC training.
#
# ## Exercises
#
# In `exercises/ch03_temperature.py`: `temperature_loss` (log-alpha form), `dual_step`, `alpha_by_bisection`.
# Grade them with `softac grade ch03`.
