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
# # Chapter 2. Tabular soft policy iteration, proved by numbers
#
# With finitely many states and actions, the maximum-entropy objective of chapter 1 can be solved exactly by
# alternating *soft policy evaluation* and *soft policy improvement*. This chapter states the algorithm,
# sketches why it converges to the optimal maximum-entropy policy, and checks each step of the argument
# numerically, so that chapter 4 can replace tables by neural networks knowing what the tables guarantee.
#
# ## The idea
#
# A finite MDP has transition probabilities $P(s' \mid s, a)$, rewards $r(s, a)$ and a discount
# $\gamma \in (0, 1]$. Episodes may end in *terminal* states, which are worth $0$ and earn no entropy.
# For a policy $\pi$, the soft state value adds the entropy bonus of the current state to the soft
# action value, and the soft Bellman operator backs that value up one step:
#
# $$ V^\pi(s) = \mathbb{E}_{a \sim \pi(\cdot|s)}\big[\,Q(s, a) - \alpha \log \pi(a \mid s)\,\big], \tag{soft-state-value} $$
#
# $$ (\mathcal{T}^\pi Q)(s, a) = r(s, a) + \gamma\, \mathbb{E}_{s' \sim P(\cdot|s,a)}\big[V^\pi(s')\big]. \tag{soft-bellman} $$
#
# **Soft policy evaluation** finds $Q^\pi$, the fixed point of $\mathcal{T}^\pi$. **Soft policy improvement**
# replaces $\pi$ by the Boltzmann policy of its soft Q-function, which is chapter 1's one-step solution
# applied in every state:
#
# $$ \pi_{\text{new}}(a \mid s) = \frac{\exp(Q^{\pi_{\text{old}}}(s, a)/\alpha)}{\sum_b \exp(Q^{\pi_{\text{old}}}(s, b)/\alpha)}. \tag{soft-improvement} $$
#
# At the optimum the two are consistent, and the state value becomes a soft maximum:
#
# $$ V^*(s) = \alpha \log \sum_a \exp(Q^*(s, a)/\alpha), \qquad Q^* = r + \gamma P V^*. \tag{soft-optimal-value} $$
#
# Iterating the right-hand identity directly is **soft value iteration**, an independent route to the same
# fixed point.
#
# ## The theorem and a sketch of its proof
#
# **Theorem (soft policy iteration).** In a finite MDP with $\gamma < 1$ (or $\gamma = 1$ where every policy
# terminates), starting from any policy with full support, alternating soft evaluation and soft improvement
# produces soft Q-functions that never decrease anywhere, and converges to a policy $\pi^*$ with
# $Q^{\pi^*}(s,a) \ge Q^{\pi}(s,a)$ for every policy $\pi$ and every $(s, a)$.
#
# *Sketch.* (1) **Evaluation converges**: $\mathcal{T}^\pi$ is affine in $Q$ with slope $\gamma P^\pi$, so
# $\|\mathcal{T}^\pi Q - \mathcal{T}^\pi Q'\|_\infty \le \gamma \|Q - Q'\|_\infty$, a contraction with a unique
# fixed point. Being affine, the fixed point is also the solution of one linear system.
# (2) **Improvement is monotone**: by chapter 1, in each state $\pi_{\text{new}}$ maximises
# $\mathbb{E}_{a\sim\pi}[Q^{\pi_{\text{old}}}(s,a) - \alpha\log\pi(a|s)]$, so
# $V^{\pi_{\text{old}}} \le \mathbb{E}_{\pi_{\text{new}}}[Q^{\pi_{\text{old}}} - \alpha \log \pi_{\text{new}}]$.
# Substituting this inequality into the Bellman equation for $Q^{\pi_{\text{old}}}$ again and again gives
# $Q^{\pi_{\text{old}}} \le \mathcal{T}^{\pi_{\text{new}}} Q^{\pi_{\text{old}}} \le (\mathcal{T}^{\pi_{\text{new}}})^2 Q^{\pi_{\text{old}}} \le \dots \to Q^{\pi_{\text{new}}}$.
# (3) **Convergence**: the sequence $Q^{\pi_k}$ is monotone and bounded (rewards and entropies are bounded),
# so it converges; at the limit the policy is the Boltzmann policy of its own Q, and any other policy
# $\pi$ satisfies $V^{\pi} \le V^{\pi^*}$ state by state by the same chapter-1 inequality, hence
# $Q^\pi \le Q^{\pi^*}$. $\square$
#
# ## The code
#
# The whole of `softac.tabular` follows these equations line by line:

# %%
import inspect

import matplotlib.pyplot as plt
import numpy as np

from softac import quick_mode
from softac import tabular as T
from softac.plotting import plot_grid

QUICK = quick_mode()
for fn in (T.soft_state_value, T.soft_bellman_backup, T.soft_policy_improvement):
    print(inspect.getsource(fn))

# %% [markdown]
# ## Experiment 1: evaluation contracts geometrically at rate $\gamma$
#
# **Claim:** starting from an arbitrary $Q_0$, the error of the $k$-th backup satisfies
# $\|Q_k - Q^\pi\|_\infty \le \gamma^k \|Q_0 - Q^\pi\|_\infty$, over many random MDPs and policies.

# %%
n_mdps = 30 if not QUICK else 8
fig, ax = plt.subplots(figsize=(6, 3.5))
worst_ratio = 0.0
for seed in range(n_mdps):
    mdp = T.random_mdp(12, 3, gamma=0.9, seed=seed, branching=4, n_terminal=seed % 3)
    pi = np.random.default_rng(seed).dirichlet(np.ones(3), size=12)
    Q_pi = T.soft_policy_evaluation(mdp, pi, alpha=0.5)
    Q = np.random.default_rng(seed + 1).normal(size=Q_pi.shape) * 5
    errors = [np.abs(Q - Q_pi).max()]
    for _ in range(60):
        Q = T.soft_bellman_backup(mdp, Q, pi, alpha=0.5)
        errors.append(np.abs(Q - Q_pi).max())
    errors = np.array(errors)
    worst_ratio = max(worst_ratio, (errors / (0.9 ** np.arange(61) * errors[0])).max())
    ax.semilogy(errors / errors[0], c="C0", alpha=0.3)
ax.semilogy(0.9 ** np.arange(61), "k--", label=r"$\gamma^k$ bound")
ax.set(xlabel="backup k", ylabel=r"$\|Q_k - Q^\pi\|_\infty$ / initial", title=f"{n_mdps} random MDPs, gamma = 0.9")
ax.legend()
plt.show()
print(f"largest error / bound over all MDPs and backups: {worst_ratio:.4f}")
assert worst_ratio <= 1 + 1e-9

# %% [markdown]
# ## Experiment 2: improvement is monotone
#
# **Claim:** every soft policy-iteration step raises (or keeps) every entry of $Q$:
# $\min_{s,a} (Q^{\pi_{k+1}} - Q^{\pi_k}) \ge 0$ at every iteration $k$.

# %%
fig, ax = plt.subplots(1, 2, figsize=(10, 3.5))
smallest_gain = np.inf
for seed in range(n_mdps):
    mdp = T.random_mdp(15, 4, gamma=0.95, seed=seed, branching=3, n_terminal=1)
    pi0 = np.random.default_rng(seed).dirichlet(0.3 * np.ones(4), size=15)  # a poor, lopsided start
    sol = T.soft_policy_iteration(mdp, alpha=0.3, pi0=pi0)
    Qs = [Q for _, Q in sol.history]
    gains = [np.min(b - a) for a, b in zip(Qs, Qs[1:])]
    smallest_gain = min([smallest_gain] + gains)
    ax[0].plot([Q.mean() for Q in Qs], c="C0", alpha=0.4)
    ax[1].plot(range(1, len(Qs)), gains, c="C1", alpha=0.4, marker=".")
ax[0].set(xlabel="iteration k", ylabel=r"mean of $Q^{\pi_k}$", title="soft Q rises each iteration")
ax[1].set(xlabel="iteration k", ylabel=r"$\min_{s,a}(Q^{\pi_k} - Q^{\pi_{k-1}})$", title="never negative")
ax[1].axhline(0, c="k", lw=1)
plt.tight_layout()
plt.show()
print(f"smallest change of any Q entry across all iterations: {smallest_gain:.3e}")
assert smallest_gain >= -1e-9

# %% [markdown]
# ## Experiment 3: policy iteration and value iteration meet at one fixed point
#
# **Claim:** soft PI and soft VI give the same $Q^*$ (to $10^{-8}$), and the optimal policy is the softmax of
# its own soft Q, eq. (soft-improvement) with $Q^{\pi^*}$.

# %%
gaps = []
for seed in range(n_mdps):
    mdp = T.random_mdp(20, 3, gamma=0.9, seed=seed, branching=5, n_terminal=2)
    for alpha in (0.05, 0.5, 2.0):
        pi_sol, vi_sol = T.soft_policy_iteration(mdp, alpha), T.soft_value_iteration(mdp, alpha, tol=1e-12)
        gaps.append((np.abs(pi_sol.Q - vi_sol.Q).max(),
                     np.abs(T.soft_policy_improvement(pi_sol.Q, alpha) - pi_sol.pi).max(),
                     len(pi_sol.history), len(vi_sol.history)))
gaps = np.array(gaps)
print(f"max |Q_PI - Q_VI| = {gaps[:, 0].max():.2e};  max |softmax(Q*/alpha) - pi*| = {gaps[:, 1].max():.2e}")
print(f"policy iteration took {gaps[:, 2].mean():.1f} evaluations on average, value iteration {gaps[:, 3].mean():.0f} sweeps")
assert gaps[:, 0].max() < 1e-8 and gaps[:, 1].max() < 1e-9

# %% [markdown]
# ## Experiment 4: as $\alpha \to 0$, soft becomes ordinary
#
# Entropy adds at most $\alpha \log|A|$ per step, so $V_0^* \le V_\alpha^* \le V_0^* + \alpha\log|A|/(1-\gamma)$.
# **Claim:** the gap to ordinary policy iteration's values lies inside that bound and shrinks to zero,
# and the soft-optimal policy's greedy action becomes the ordinary optimal action.

# %%
mdp = T.random_mdp(20, 4, gamma=0.9, seed=7, branching=4, n_terminal=2)
ordinary = T.soft_policy_iteration(mdp, 0.0)
alphas = np.logspace(-4, 1, 30 if not QUICK else 12)
value_gap, action_agreement = [], []
for alpha in alphas:
    soft = T.soft_policy_iteration(mdp, alpha)
    value_gap.append(np.abs(soft.V - ordinary.V).max())
    live = ~mdp.terminal
    action_agreement.append((soft.pi.argmax(1) == ordinary.pi.argmax(1))[live].mean())
fig, ax = plt.subplots(1, 2, figsize=(10, 3.5))
ax[0].loglog(alphas, value_gap, marker=".", label=r"$\max_s |V^*_\alpha - V^*_0|$")
ax[0].loglog(alphas, alphas * np.log(4) / (1 - mdp.gamma), "k--", label=r"$\alpha \log|A| / (1-\gamma)$")
ax[0].set(xlabel=r"$\alpha$", title="soft values approach ordinary values")
ax[0].legend()
ax[1].semilogx(alphas, action_agreement, marker=".")
ax[1].set(xlabel=r"$\alpha$", ylabel="fraction of states", title="most likely action = ordinary optimal action")
plt.tight_layout()
plt.show()
assert np.all(np.array(value_gap) <= alphas * np.log(4) / (1 - mdp.gamma) + 1e-9)
assert value_gap[0] < 1e-3 and action_agreement[0] == 1.0

# %% [markdown]
# ## Experiment 5: two goals of near-equal value
#
# Two exits lie at the same distance from the start; $A$ pays $1.0$, $B$ pays $0.98$, each step costs $0.01$.
# **Claim:** at a moderate temperature the soft-optimal policy keeps both routes (each reached with probability
# above 20% from the start), while as $\alpha \to 0$ it keeps only $A$.

# %%
world = T.two_goal_gridworld()
goals = np.flatnonzero(world.terminal)
fig, axes = plt.subplots(1, 3, figsize=(13, 3))
reach = {}
for ax, alpha in zip(axes, (0.05, 0.02, 0.0)):
    sol = T.soft_policy_iteration(world, alpha)
    reach[alpha] = T.reach_probabilities(world, sol.pi)[world.start, goals]
    visits = T.state_visitation(world, sol.pi, world.start)
    plot_grid(ax, world, visits, sol.pi, title=fr"$\alpha$={alpha}: P(A)={reach[alpha][0]:.2f}, P(B)={reach[alpha][1]:.2f}")
fig.suptitle("discounted state visitation from S (colour) and the policy (arrows)")
plt.tight_layout()
plt.show()
assert reach[0.02].min() > 0.2 and reach[0.0][0] == 1.0

# %% [markdown]
# ## Experiment 6: what the temperature does to entropy and to where the agent goes
#
# On the slippery gridworld (each move is replaced by a random one 20% of the time) we sweep $\alpha$ and
# measure the policy's mean entropy over non-terminal states and the expected number of steps before the
# episode ends. One might expect entropy to rise steadily to $\log 4$; it does not. Ending the episode forfeits
# all future entropy bonus, which grows with $\alpha$, so at large $\alpha$ the policy actively *avoids* the
# goal, and its entropy levels off below $\log 4$. **Claims:** entropy is near 0 at small $\alpha$ and
# near, but below, $\log 4$ at large $\alpha$; the time to reach the goal grows with $\alpha$.

# %%
slippery = T.slippery_gridworld()
live = ~slippery.terminal
alphas = np.logspace(-3, 1, 25 if not QUICK else 10)
mean_entropy, steps_to_goal = [], []
for alpha in alphas:
    pi = T.soft_policy_iteration(slippery, alpha).pi
    mean_entropy.append(T.policy_entropy(pi)[live].mean())
    # expected steps to termination from S: solve (I - P_live) t = 1 over live states
    P_pi = np.einsum("sa,sat->st", pi, slippery.P)[np.ix_(live, live)]
    t = np.linalg.solve(np.eye(live.sum()) - P_pi, np.ones(live.sum()))
    steps_to_goal.append(t[np.flatnonzero(live).tolist().index(slippery.start)])
fig, ax = plt.subplots(1, 2, figsize=(10, 3.5))
ax[0].semilogx(alphas, mean_entropy, marker=".")
ax[0].axhline(np.log(4), ls="--", c="gray", label=r"$\log 4$")
ax[0].set(xlabel=r"$\alpha$", ylabel="mean policy entropy (nats)", title="entropy rises, then levels off")
ax[0].legend()
ax[1].loglog(alphas, steps_to_goal, marker=".", c="C1")
ax[1].set(xlabel=r"$\alpha$", ylabel="expected steps from S to G", title="high alpha lingers")
plt.tight_layout()
plt.show()

fig, axes = plt.subplots(1, 3, figsize=(13, 3))
for ax, alpha in zip(axes, (0.003, 0.1, 3.0)):
    pi = T.soft_policy_iteration(slippery, alpha).pi
    plot_grid(ax, slippery, T.state_visitation(slippery, pi, slippery.start), pi, title=fr"visitation, $\alpha$={alpha}")
plt.tight_layout()
plt.show()
assert mean_entropy[0] < 0.1 and 0.8 * np.log(4) < mean_entropy[-1] < np.log(4)
assert steps_to_goal[-1] > 2 * steps_to_goal[0]

# %% [markdown]
# ## What the measurements support
#
# * Soft policy evaluation is a $\gamma$-contraction (Experiment 1), improvement never lowers any soft Q-value
#   (Experiment 2), and policy and value iteration agree on the fixed point to $10^{-8}$ (Experiment 3). These
#   are checked on random MDPs here and, over more sizes and seeds, in `tests/test_tabular.py`.
# * The soft-optimal values converge to the ordinary ones as $\alpha \to 0$, inside the bound
#   $\alpha \log|A|/(1-\gamma)$ (Experiment 4).
# * Near-equal alternatives both stay in play at moderate $\alpha$ (Experiment 5).
# * What the numbers do **not** support: that more $\alpha$ means uniformly more entropy in every state, or that it
#   only "explores more". With terminal states it also changes *what the agent wants* - it lingers (Experiment 6).
#   Chapter 3 turns this around: fix the entropy we want and let $\alpha$ follow.
#
# ## Exercises
#
# In `exercises/ch02_soft_policy_iteration.py`: `soft_bellman_backup`, `soft_policy_improvement`,
# `soft_value_iteration`. Grade them with `softac grade ch02`.
