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
# # Chapter 2. Tabular soft policy iteration: a proof, checked by numbers
#
# With finitely many states and actions, the maximum-entropy objective of chapter 1 can be solved exactly by
# alternating *soft policy evaluation* and *soft policy improvement*. This chapter states the algorithm, proves that
# it converges to the optimal maximum-entropy policy, and checks each step of the proof numerically. Chapter 4 can
# then replace the tables by neural networks, knowing what the tables guarantee.
#
# ## The idea
#
# A finite MDP has transition probabilities $P(s' \mid s, a)$, rewards $r(s, a)$ and a discount
# $\gamma \in (0, 1]$. Episodes may end in *terminal* states, which are worth $0$ and earn no entropy.
# For a policy $\pi$, write $Q$ for its soft action value $Q^\pi$, defined below as the fixed point of the soft
# Bellman operator. (The operator applies the same formula to any $Q$.) The soft state value is
#
# $$ \begin{aligned} V^\pi(s) &= \mathbb{E}_{a \sim \pi(\cdot|s)}\big[\,Q(s, a)
# \\ &\qquad {}- \alpha \log \pi(a \mid s)\,\big]. \end{aligned} \tag{soft-state-value} $$
#
# It adds the entropy bonus of the current state to the soft action value. The soft Bellman operator backs that value
# up one step:
#
# $$ \begin{aligned} &(\mathcal{T}^\pi Q)(s, a) = r(s, a)
# \\ &\quad {}+ \gamma\, \mathbb{E}_{s' \sim P(\cdot|s,a)}\big[V^\pi(s')\big]. \end{aligned} \tag{soft-bellman} $$
#
# **Soft policy evaluation** finds $Q^\pi$, the fixed point of $\mathcal{T}^\pi$. **Soft policy improvement**
# replaces $\pi$ by the Boltzmann policy of its soft Q-function, which is chapter 1's one-step solution applied in
# every state:
#
# $$ \pi_{\text{new}}(a \mid s) = \frac{\exp(Q^{\pi_{\text{old}}}(s, a)/\alpha)}{\sum_b \exp(Q^{\pi_{\text{old}}}(s, b)/\alpha)}. \tag{soft-improvement} $$
#
# At the optimum, improvement leaves the policy unchanged: $\pi$ is the Boltzmann policy of its own $Q$. The state
# value then becomes a soft maximum:
#
# $$ \begin{gathered} V^*(s) = \alpha \log \sum_a \exp(Q^*(s, a)/\alpha),
# \\ Q^* = r + \gamma P V^*, \end{gathered} \tag{soft-optimal-value} $$
#
# with $V^* = 0$ at terminal states. Substituting the first line into the second and iterating,
# $Q \leftarrow r + \gamma P\, \alpha \log \sum_a e^{Q/\alpha}$, is **soft value iteration**, an independent route
# to the same fixed point.
#
# ## The theorem and its proof
#
# Throughout, $\alpha > 0$: the improvement step divides by it. The code also accepts $\alpha = 0$, where the
# improvement is the greedy argmax and the algorithm is ordinary policy iteration. Ordinary policy iteration converges
# because there are finitely many deterministic policies; the proof below does not cover that case.
#
# **Theorem (soft policy iteration).** Take a finite MDP with either $\gamma < 1$, or
# $\gamma = 1$ with every policy reaching a terminal state with probability 1. From any initial policy,
# alternating soft evaluation and soft improvement produces soft Q-functions that never decrease anywhere. They
# converge to $Q^*$, the Q-function of a policy $\pi^*$ that is the Boltzmann policy of $Q^*$. Moreover,
# $Q^* \ge Q^{\pi}$ for every stationary policy $\pi$ at every $(s, a)$, and $Q^*$ is the only solution of
# eq. (soft-optimal-value).
#
# *Proof.* Write
# $(\mathcal{T}^\pi Q)(s, a) = r(s, a) + \gamma \sum_{s'} P(s' | s, a)\,
# \big[\textstyle\sum_{a'} \pi(a'|s') Q(s', a') + \alpha \mathcal{H}(\pi(\cdot|s'))\big]$,
# with the bracket set to $0$ at terminal $s'$. This is an affine map of $Q$. Its linear part is
# $M_\pi = \gamma P \Pi$, where $(\Pi Q)(s') = \sum_{a'} \pi(a'|s') Q(s', a')$ at live $s'$ and $0$ at terminal $s'$.
# $M_\pi$ has non-negative entries and row sums at most $\gamma$.
#
# (0) **$\mathcal{T}^\pi$ is monotone**: $Q \le Q'$ entrywise implies $\mathcal{T}^\pi Q \le \mathcal{T}^\pi Q'$,
# because $\mathcal{T}^\pi Q' - \mathcal{T}^\pi Q = M_\pi (Q' - Q)$ and $M_\pi \ge 0$.
#
# (1) **Evaluation converges.** For $\gamma < 1$,
# $\|\mathcal{T}^\pi Q - \mathcal{T}^\pi Q'\|_\infty \le \gamma \|Q - Q'\|_\infty$: a contraction, with a unique fixed
# point $Q^\pi = \lim_n (\mathcal{T}^\pi)^n Q_0$ from any $Q_0$. For $\gamma = 1$ the one-step factor can be 1, so we
# show instead that a power of $M_\pi$ shrinks. The row of $M_\pi^n$ at $(s, a)$ sums to the probability that the
# episode is still running after $n$ steps.
#
# Sort the live states into layers: layer 1 holds those from which every action ends the episode with positive
# probability. Layer $k$ holds those from which every action, with positive probability, reaches an earlier layer or
# ends the episode. The layers use up all live states: if some set $C$ were left over, every state in $C$ would have
# an action whose successors all lie in $C$. The policy that takes those actions would never end. So from every
# $(s, a)$, any policy ends within $N + 1$ steps ($N$ = the number of live states) with probability at least some
# $\delta > 0$. The bound $\delta$ is fixed by $P$ alone, because every action has the layer property. Then
# $\|M_\pi^{N+1}\|_\infty \le 1 - \delta$, so $(\mathcal{T}^\pi)^{N+1}$ is a contraction and the same conclusions hold.
# (`FiniteMDP` checks exactly this before it accepts $\gamma = 1$.)
#
# Either way the spectral radius of $M_\pi$ is below 1. So $I - M_\pi$ is invertible, and $Q^\pi$ is also the solution
# of one linear system. Finally, $|Q^\pi| \le (\max|r| + \alpha \log|A|)\, L$ for every policy, with
# $L = 1/(1-\gamma)$, or $L = (N+1)/\delta$ (a bound on the expected episode length) at $\gamma = 1$.
#
# (2) **Improvement is monotone.** Let $\pi' = $ eq. (soft-improvement) applied to $Q^\pi$. By chapter 1, applied in
# each state to the "rewards" $Q^\pi(s, \cdot)$, $\pi'(\cdot|s)$ maximises
# $\mathbb{E}_{a\sim p}[Q^\pi(s,a) - \alpha \log p(a)]$ over distributions $p$. So the bracket above is at least as
# large under $\pi'$ as under $\pi$: $\mathcal{T}^{\pi'} Q^\pi \ge \mathcal{T}^{\pi} Q^\pi = Q^\pi$. Apply
# $\mathcal{T}^{\pi'}$ to both sides again and again; by monotonicity (0) each application keeps the order, so
# $Q^\pi \le \mathcal{T}^{\pi'} Q^\pi \le (\mathcal{T}^{\pi'})^2 Q^\pi \le \dots \to Q^{\pi'}$ by (1).
#
# (3) **The limit is a soft-optimal fixed point.** The sequence $Q^{\pi_k}$ is non-decreasing (2) and bounded (1),
# so it converges to some $\bar Q$. The improvement map is continuous, so $\pi_{k+1} \to \bar\pi$, the Boltzmann
# policy of $\bar Q$. Evaluation is continuous in $\pi$ (a linear solve with an invertible matrix, and the
# entropy is continuous), so $Q^{\pi_{k+1}} \to Q^{\bar\pi}$, hence $Q^{\bar\pi} = \bar Q$. As $\bar\pi$ is the
# Boltzmann policy of its own Q-function, chapter 1 gives
# $\mathbb{E}_{\bar\pi}[\bar Q - \alpha \log \bar\pi] = \alpha \log \sum_a e^{\bar Q(s,a)/\alpha}$: $\bar Q$ solves
# eq. (soft-optimal-value). Call it $Q^*$ and $\bar\pi = \pi^*$.
#
# (4) **Optimality.** Let $\pi$ be any stationary policy. By chapter 1, in each state,
# $\mathbb{E}_{\pi}[Q^*(s, \cdot) - \alpha \log \pi] \le \alpha \log \sum_a e^{Q^*(s,a)/\alpha} = V^*(s)$, so
# $\mathcal{T}^\pi Q^* \le r + \gamma P V^* = Q^*$. By monotonicity (0),
# $(\mathcal{T}^\pi)^{n} Q^* \le (\mathcal{T}^\pi)^{n-1} Q^* \le \dots \le Q^*$ for every $n$, and the left side
# tends to $Q^\pi$ by (1): $Q^\pi \le Q^*$.
#
# This step uses only that $Q^*$ solves eq. (soft-optimal-value), never that $\pi^*$ is optimal. So if $Q'$ is any
# other solution, with Boltzmann policy $\tilde\pi$, then $Q' = Q^{\tilde\pi}$ (it is a fixed point of
# $\mathcal{T}^{\tilde\pi}$), and the argument gives both $Q' \le Q^*$ and $Q^* \le Q'$. The solution is unique, so
# soft value iteration, whenever it converges, can only land on this $Q^*$. (For $\gamma < 1$ it does converge: the
# log-sum-exp backup is also a $\gamma$-contraction, which we do not prove here.) $\square$
#
# ## The algorithms
#
# | **Algorithm 2.1.** Soft policy iteration (`T.soft_policy_iteration`) |
# |:---|
# | Given a finite MDP and a temperature $\alpha > 0$. Start from the uniform policy $\pi_0$. |
# | **for** $k = 0, 1, 2, \ldots$ **do** |
# | &emsp; **evaluate:** solve eq. (soft-bellman) exactly for $Q^{\pi_k}$ (one linear solve) |
# | &emsp; **improve:** $\pi_{k+1}(\cdot \mid s) \propto e^{Q^{\pi_k}(s, \cdot)/\alpha}$, eq. (soft-improvement) |
# | &emsp; **stop** when $\pi_{k+1}$ differs from $\pi_k$ by less than `tol` in every entry |
# | **end for** |
#
# | **Algorithm 2.2.** Soft value iteration (`T.soft_value_iteration`) |
# |:---|
# | Given a finite MDP and $\alpha > 0$. Start from $Q = 0$. |
# | **repeat** $Q \leftarrow r + \gamma P V$, with $V(s) = \alpha \log \sum_a e^{Q(s,a)/\alpha}$ and $V = 0$ at terminal states: eq. (soft-optimal-value) |
# | **until** one sweep changes $Q$ by less than `tol`; the policy is then $\propto e^{Q/\alpha}$ |
#
# Policy iteration takes few, expensive steps (a linear solve each); value iteration takes many cheap ones. The theorem
# above says where policy iteration converges, and that value iteration, when it converges, ends there too. Experiment 3
# runs both.
#
# ## The code
#
# `softac.tabular` implements the equations directly: eq. (soft-state-value), eq. (soft-bellman) and
# eq. (soft-improvement), then the two algorithms. Note the two stopping rules: policy iteration stops
# when the improved policy no longer differs from the current one, value iteration when one sweep changes $Q$ by less
# than `tol`. Experiment 3 relies on the difference.

# %%

import matplotlib.pyplot as plt
import numpy as np

from softac import quick_mode
from softac import tabular as T
from softac.plotting import plot_grid
from softac.lab.show import source

QUICK = quick_mode()
for fn in (T.soft_state_value, T.soft_bellman_backup, T.soft_policy_improvement, T.soft_policy_iteration,
           T.soft_value_iteration):
    display(source(fn))

# %% [markdown]
# ## Experiment 1: evaluation contracts geometrically at rate $\gamma$
#
# **Claim:** over many random MDPs and policies, starting from an arbitrary $Q_0$, each backup shrinks the error by at
# least the factor $\gamma$, so $\|Q_k - Q^\pi\|_\infty \le \gamma^k \|Q_0 - Q^\pi\|_\infty$. The factor cannot be
# improved in general. On an MDP with no terminal state, $P\Pi$ is a stochastic matrix, which maps a constant vector to
# itself, so $\gamma P \Pi$ shrinks a constant error by exactly $\gamma$. Every third random MDP has no terminal
# state, and on the MDPs without a terminal state the worst one-step ratio reaches $\gamma$ (to $10^{-3}$).

# %%
n_mdps = 30 if not QUICK else 8
fig, ax = plt.subplots(figsize=(6, 3.5))
worst_ratio, worst_step, worst_step_no_terminal = 0.0, 0.0, 0.0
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
    worst_ratio = max(worst_ratio, (errors[1:] / (0.9 ** np.arange(1, 61) * errors[0])).max())
    step_ratio = (errors[1:] / errors[:-1]).max()  # ||Q_{k+1} - Q^pi|| / ||Q_k - Q^pi||
    worst_step = max(worst_step, step_ratio)
    if not mdp.terminal.any():
        worst_step_no_terminal = max(worst_step_no_terminal, step_ratio)
    ax.semilogy(errors / errors[0], c="C0", alpha=0.3)
ax.semilogy(0.9 ** np.arange(61), "k--", label=r"$\gamma^k$ bound")
ax.set(xlabel="backup k", ylabel=r"$\|Q_k - Q^\pi\|_\infty$ / initial", title=f"{n_mdps} random MDPs, gamma = 0.9")
ax.legend()
plt.show()
print(f"largest error / (gamma^k x initial error) over all MDPs and backups k >= 1: {worst_ratio:.4f}")
print(f"largest one-step ratio: {worst_step:.6f} (gamma = 0.9); on the MDPs without a terminal state: {worst_step_no_terminal:.6f}")
assert worst_ratio <= 1 + 1e-9 and worst_step <= 0.9 + 1e-9
assert worst_step_no_terminal > 0.9 - 1e-3  # the bound is attained, not loose

# %% [markdown]
# **Figure 2.1.** The error of repeated soft backups relative to its start, one line per random MDP ($\gamma = 0.9$),
# against the bound $\gamma^k$ (dashed). Every line stays below the bound, and the slowest ones run parallel to it, so
# the factor $\gamma$ cannot be improved in general.
#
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
# **Figure 2.2.** Soft policy iteration from lopsided starts, one line per random MDP: the mean of $Q^{\pi_k}$ (left)
# and the smallest change of any entry (right). That change never drops below $0$, so no soft Q-value ever falls.
#
# ## Experiment 3: policy iteration and value iteration meet at one fixed point
#
# Step (4) of the proof says eq. (soft-optimal-value) has one solution, so two algorithms that solve it by different
# routes must agree once both converge. Policy iteration solves linear systems and improves the policy; value
# iteration never forms a policy and iterates the soft maximum.
#
# **Claim:** soft PI and soft VI give the same $Q^*$ and the same optimal policy, both to $10^{-8}$. In particular,
# PI's $\pi^*$ equals the Boltzmann policy of VI's $Q^*$, computed from VI's fixed point alone. On every MDP and
# temperature, policy iteration needs fewer evaluations than value iteration needs sweeps (PI to its default `tol`,
# VI to $10^{-12}$).
#
# Checking that PI's $\pi^*$ is the softmax of PI's *own* $Q$ would prove nothing: that is true by construction,
# since it is PI's stopping rule.

# %%
gaps = []
for seed in range(n_mdps):
    mdp = T.random_mdp(20, 3, gamma=0.9, seed=seed, branching=5, n_terminal=2)
    for alpha in (0.05, 0.5, 2.0):
        pi_sol, vi_sol = T.soft_policy_iteration(mdp, alpha), T.soft_value_iteration(mdp, alpha, tol=1e-12)
        # vi_sol.pi is the Boltzmann policy of VI's own fixed point: independent of PI's policy
        gaps.append((np.abs(pi_sol.Q - vi_sol.Q).max(), np.abs(pi_sol.pi - vi_sol.pi).max(),
                     len(pi_sol.history), len(vi_sol.history)))
gaps = np.array(gaps)
print(f"max |Q_PI - Q_VI| = {gaps[:, 0].max():.2e};  max |pi_PI - softmax(Q_VI / alpha)| = {gaps[:, 1].max():.2e}")
print(f"policy iteration took {gaps[:, 2].mean():.1f} evaluations on average, value iteration {gaps[:, 3].mean():.0f} sweeps")
assert gaps[:, 0].max() < 1e-8 and gaps[:, 1].max() < 1e-8
assert np.all(gaps[:, 2] < gaps[:, 3])  # fewer evaluations than sweeps, on every MDP and temperature

# %% [markdown]
# ## Experiment 4: as $\alpha \to 0$, soft becomes ordinary
#
# For a fixed policy $\pi$,
# $V^\pi_\alpha = V^\pi_0 + \alpha\, \mathbb{E}_\pi[\sum_t \gamma^t \mathcal{H}(\pi(\cdot|s_t))]$: its ordinary value
# plus $\alpha$ times its discounted entropy, which lies between $0$ and $\log|A|/(1-\gamma)$. The
# ordinary optimal policy is deterministic (entropy 0), so $V^*_\alpha \ge V^*_0$. The soft-optimal policy's ordinary
# value is at most $V^*_0$ and its entropy term at most $\alpha\log|A|/(1-\gamma)$, so
# $V_\alpha^* \le V_0^* + \alpha\log|A|/(1-\gamma)$. As a maximum of functions that do not decrease in $\alpha$,
# $V^*_\alpha$ does not decrease in $\alpha$ either, so the gap can only shrink as $\alpha \to 0$.
#
# **Claim:** the gap to ordinary policy iteration's values lies inside that bound and shrinks monotonically as
# $\alpha$ falls. For $\alpha \le 10^{-2}$ it is under 1% of the bound, and at $\alpha = 10^{-4}$ it is below
# $10^{-3}$. At that $\alpha$, the soft-optimal policy's most likely action is the ordinary optimal action in every
# live state.
#
# The bound is linear in $\alpha$, but the gap falls much faster. A non-greedy action whose ordinary Q-value is
# $\Delta$ below the best gets probability of order $e^{-\Delta/\alpha}$. So, with one best action per state, the
# gap falls exponentially. Tied best actions would add a term linear in $\alpha$: $\alpha \log k$ for $k$ tied
# actions, from chapter 1's $\log k$ entropy. This MDP has no ties: the smallest gap between the best and
# second-best ordinary Q-values, printed below, is about $0.05$. Where the gap drops below float64's resolution of $V$,
# it is exactly $0$, and Figure 2.3 draws it at $10^{-16}$.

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
ax[0].loglog(alphas, np.maximum(value_gap, 1e-16), marker=".", label=r"$\max_s |V^*_\alpha - V^*_0|$ (0 drawn at 1e-16)")
ax[0].loglog(alphas, alphas * np.log(4) / (1 - mdp.gamma), "k--", label=r"$\alpha \log|A| / (1-\gamma)$")
ax[0].set(xlabel=r"$\alpha$", title="soft values approach ordinary values")
ax[0].legend()
ax[1].semilogx(alphas, action_agreement, marker=".")
ax[1].set(xlabel=r"$\alpha$", ylabel="fraction of states", title="most likely action = ordinary optimal action")
plt.tight_layout()
plt.show()
bound = alphas * np.log(4) / (1 - mdp.gamma)
sorted_Q = np.sort(ordinary.Q[~mdp.terminal], axis=1)
print(f"smallest gap between the best and second-best ordinary Q-values: {(sorted_Q[:, -1] - sorted_Q[:, -2]).min():.4f}")
for i in (0, int(np.searchsorted(alphas, 1e-2, side="right")) - 1, len(alphas) - 1):
    print(f"alpha = {alphas[i]:.2e}: gap {value_gap[i]:.2e}, bound {bound[i]:.2e}")
assert np.all(np.array(value_gap) <= bound + 1e-9)
assert np.all(np.array(value_gap)[alphas <= 1e-2] < 0.01 * bound[alphas <= 1e-2])
assert np.all(np.diff(value_gap) >= -1e-9)  # alphas increase, so the gap must not fall
assert value_gap[0] < 1e-3 and action_agreement[0] == 1.0
assert round((sorted_Q[:, -1] - sorted_Q[:, -2]).min(), 2) == 0.05  # "no ties ... about 0.05"

# %% [markdown]
# **Figure 2.3.** Left: the largest gap between soft-optimal and ordinary optimal values, inside the bound
# $\alpha \log|A|/(1-\gamma)$ (dashed) and shrinking far faster. Right: the fraction of live states whose most likely
# action is the ordinary optimal one, 1 at small $\alpha$.
#
# ## Experiment 5: two goals of near-equal value
#
# Two exits lie at the same distance from the start; $A$ pays $1.0$, $B$ pays $0.98$, each step costs $0.01$.
# **Claim:** at moderate temperatures ($\alpha = 0.02$ and $0.05$) the soft-optimal policy keeps both routes: from
# the start, each exit is reached with probability above 20%. As $\alpha \to 0$ it keeps only $A$: it reaches $A$ with
# probability above 99.9% at $\alpha = 10^{-3}$, and with probability 1 under ordinary policy iteration ($\alpha = 0$).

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
reach[1e-3] = T.reach_probabilities(world, T.soft_policy_iteration(world, 1e-3).pi)[world.start, goals]
for alpha, (to_A, to_B) in sorted(reach.items()):
    print(f"alpha = {alpha:g}: P(reach A) = {to_A:.4f}, P(reach B) = {to_B:.4f}")
assert reach[0.02].min() > 0.2 and reach[0.05].min() > 0.2
assert reach[1e-3][0] > 0.999 and reach[0.0][0] == 1.0

# %% [markdown]
# **Figure 2.4.** The two-goal gridworld at $\alpha = 0.05$, $0.02$ and $0$: visitation from S (colour), the policy
# (arrows) and each exit's probability (titles). At both positive temperatures the agent uses both routes; the greedy
# policy takes only the route to A.
#
# ## Experiment 6: what the temperature does to entropy and to where the agent goes
#
# The slippery gridworld replaces each move by a random one 20% of the time. On it we sweep $\alpha$ and measure two
# things: the policy's mean entropy over non-terminal states, and the expected number of steps before the episode
# ends. One might expect entropy to rise steadily to $\log 4$. It does not: it reaches $\log 4$ at one temperature,
# $\alpha^*$, and then *falls*.
#
# Ending the episode forfeits all future entropy bonus, and at $\alpha^*$ that forfeit exactly balances the goal.
# Every move costs $c = 0.01$ and entering the goal pays $G = 1$, so an action that enters the goal with probability
# $p_G$ has $r(s, a) = -c + p_G G$. Guess that $Q^*(s, a) = q$ at every live $(s, a)$. Then
# $V^*(s) = q + \alpha \log 4$ at live states (eq. soft-optimal-value with four equal terms) and $0$ at the goal, and
# eq. (soft-optimal-value) asks for $q = -c + p_G G + \gamma (1 - p_G)(q + \alpha \log 4)$, whatever $p_G$ is. That
# holds for every action when $\gamma (q + \alpha \log 4) = G$ and $q = G - c$, that is, at
#
# $$ \alpha^* = \frac{G (1 - \gamma)/\gamma + c}{\log 4}. \tag{uniform-temperature} $$
#
# The solution is unique (step 4 of the proof), so at $\alpha^*$ the guess *is* $Q^*$. The soft-optimal policy is then
# uniform in every live state, for any slip probability. Below $\alpha^*$ the goal's reward outweighs the future
# entropy that entering it gives up, and the policy heads for it. Above $\alpha^*$ the forfeit wins, and the policy
# steers *away* from the goal,
# which makes it less uniform again.
#
# As $\alpha \to \infty$ the reward stops mattering: dividing eq. (soft-optimal-value) by $\alpha$ shows that
# $Q^*/\alpha$ tends to the soft-optimal Q of the same gridworld with *zero* reward at $\alpha = 1$. The policy
# therefore tends to that reward-free problem's soft-optimal policy. With no reward, entering the goal only gives up
# future entropy, so that policy steers away from G. Beside G it all but rules out the move into G, and its entropy
# stays well below $\log 4$.
#
# **Claims:** (a) At $\alpha = 10^{-3}$ the mean entropy is below 0.1 nats, but not 0. The start has two equally
# short routes, and as in chapter 1 the greedy limit splits between tied actions: the start's entropy is $\log 2$
# (to $10^{-3}$). (b) At the $\alpha^*$ of eq. (uniform-temperature), the
# soft-optimal policy is uniform in every live state and $Q^* = G - c$, both to $10^{-9}$, so the mean entropy is
# $\log 4$. The sweep, which includes $\alpha^*$, rises up to $\alpha^*$ and falls after it, by more than 0.1 nats.
# (c) At large $\alpha$ it settles, to within $10^{-3}$, on the entropy of the reward-free problem's policy, computed
# separately. That limit is more than 0.1 nats below $\log 4$. (d) The expected time to reach the goal grows with
# $\alpha$ and more than doubles: from about 7 steps at $\alpha = 10^{-3}$ to about 2,700 at $\alpha = 100$.

# %%
slippery = T.slippery_gridworld()
live = ~slippery.terminal
goal_reward, step_cost = 1.0, 0.01  # as slippery_gridworld builds it; checked against its rewards:
p_goal = slippery.P[:, :, slippery.terminal].sum(axis=2)
assert np.allclose(slippery.R[live], (-step_cost + p_goal * goal_reward)[live])
# eq. (uniform-temperature): where the entropy forfeited at the goal balances the goal's reward
alpha_star = (goal_reward * (1 - slippery.gamma) / slippery.gamma + step_cost) / np.log(4)
alphas = np.sort(np.append(np.logspace(-3, 2, 26 if not QUICK else 11), alpha_star))  # the sweep includes alpha*
star = int(np.flatnonzero(alphas == alpha_star)[0])
mean_policy_entropy = lambda mdp, alpha: T.policy_entropy(T.soft_policy_iteration(mdp, alpha).pi)[live].mean()
mean_entropy, steps_to_goal = [], []
for alpha in alphas:
    pi = T.soft_policy_iteration(slippery, alpha).pi
    mean_entropy.append(T.policy_entropy(pi)[live].mean())
    # expected steps to termination from S: solve (I - P_live) t = 1 over live states
    P_pi = np.einsum("sa,sat->st", pi, slippery.P)[np.ix_(live, live)]
    t = np.linalg.solve(np.eye(live.sum()) - P_pi, np.ones(live.sum()))
    steps_to_goal.append(t[np.flatnonzero(live).tolist().index(slippery.start)])
mean_entropy, steps_to_goal = np.array(mean_entropy), np.array(steps_to_goal)

at_alpha_star = T.soft_policy_iteration(slippery, alpha_star)

# the large-alpha limit: the same gridworld with no reward at all, at alpha = 1
reward_free = T.FiniteMDP(slippery.P, np.zeros_like(slippery.R), slippery.gamma, slippery.terminal)
limit_entropy = mean_policy_entropy(reward_free, 1.0)

fig, ax = plt.subplots(1, 2, figsize=(10, 3.5))
ax[0].semilogx(alphas, mean_entropy, marker=".", label="sweep")
ax[0].plot(alpha_star, mean_entropy[star], "k*", ms=10, label=fr"$\alpha^*$ = {alpha_star:.4f}: uniform policy")
ax[0].axhline(np.log(4), ls="--", c="gray", label=r"$\log 4$")
ax[0].axhline(limit_entropy, ls=":", c="C3", label=f"reward-free limit {limit_entropy:.4f}")
ax[0].set(xlabel=r"$\alpha$", ylabel="mean policy entropy (nats)", title="entropy peaks, then falls")
ax[0].legend(fontsize=8)
ax[1].loglog(alphas, steps_to_goal, marker=".", c="C1")
ax[1].set(xlabel=r"$\alpha$", ylabel="expected steps from S to G", title="high alpha lingers")
plt.tight_layout()
plt.show()

start_entropy = T.policy_entropy(T.soft_policy_iteration(slippery, alphas[0]).pi)[slippery.start]
print(f"alpha = {alphas[0]:g}: mean entropy {mean_entropy[0]:.4f}, of which the start contributes "
      f"{start_entropy:.4f} (log 2 = {np.log(2):.4f}) / {live.sum()} live states")
print(f"alpha* = {alpha_star:.5f}: mean entropy {mean_entropy[star]:.10f} (log 4 = {np.log(4):.10f}), "
      f"max |pi - 1/4| = {np.abs(at_alpha_star.pi[live] - 0.25).max():.1e}, "
      f"max |Q* - (G - c)| = {np.abs(at_alpha_star.Q[live] - (goal_reward - step_cost)).max():.1e}")
print(f"other sweep points: {mean_entropy[star - 1]:.4f} at alpha = {alphas[star - 1]:.4f}, {mean_entropy[star + 1]:.4f} "
      f"at alpha = {alphas[star + 1]:.4f}; {mean_entropy[-1]:.4f} at alpha = {alphas[-1]:g}; reward-free limit {limit_entropy:.4f}")
print(f"expected steps from S to G: {steps_to_goal[0]:.1f} at alpha = {alphas[0]:g}, {steps_to_goal[-1]:.0f} at alpha = {alphas[-1]:g}")
assert mean_entropy[0] < 0.1 and abs(start_entropy - np.log(2)) < 1e-3  # (a)
rises, falls = np.diff(mean_entropy[: star + 1]), np.diff(mean_entropy[star:])
assert np.all(rises >= -1e-9) and np.all(falls <= 1e-9)  # (b) unimodal, with its peak at alpha*
assert np.abs(at_alpha_star.pi[live] - 0.25).max() < 1e-9  # (b) uniform at alpha*
assert np.abs(at_alpha_star.Q[live] - (goal_reward - step_cost)).max() < 1e-9
assert mean_entropy[star] - mean_entropy[-1] > 0.1  # (b)
assert abs(mean_entropy[-1] - limit_entropy) < 1e-3 and limit_entropy < np.log(4) - 0.1  # (c)
assert np.all(np.diff(steps_to_goal) >= -1e-9) and steps_to_goal[-1] > 2 * steps_to_goal[0]  # (d)
assert round(steps_to_goal[0]) == 7 and round(steps_to_goal[-1], -2) == 2_700  # the caption's "about 7 to 2,700"

# %% [markdown]
# **Figure 2.5.** The slippery gridworld's mean policy entropy (left) and expected steps from S to the goal (right), as
# $\alpha$ sweeps from $10^{-3}$ to $100$. The entropy peaks at $\log 4$ at $\alpha^*$ (star) and falls to the
# reward-free limit (dotted); the steps grow from about 7 to 2,700.

# %%
fig, axes = plt.subplots(1, 3, figsize=(13, 3))
for ax, alpha in zip(axes, (0.003, alpha_star, 3.0)):
    pi = T.soft_policy_iteration(slippery, alpha).pi
    plot_grid(ax, slippery, T.state_visitation(slippery, pi, slippery.start), pi, title=fr"visitation, $\alpha$={alpha:.3g}")
plt.tight_layout()
plt.show()

# %% [markdown]
# **Figure 2.6.** Visitation from S (colour) and the soft-optimal policy (arrows) on the slippery gridworld at
# $\alpha = 0.003$, $\alpha^*$ and $3$. Below $\alpha^*$ the arrows head for G, at $\alpha^*$ the policy is uniform, and
# at $3$ the arrows beside G point mostly away.
#
# ## What we learned
#
# * **Soft policy iteration converges to the unique $Q^*$, and the proof's steps hold numerically (here and in
#   `tests/test_tabular.py`).** Soft policy
#   evaluation is a $\gamma$-contraction, and on MDPs without terminal states no smaller factor holds (Experiment 1).
#   Improvement never lowers any soft Q-value (Experiment 2), and policy and value iteration agree on $Q^*$ and on
#   $\pi^*$ to $10^{-8}$ (Experiment 3). Random MDPs check these here, and `tests/test_tabular.py` checks them over
#   more sizes and seeds. The same tests check step (0) of the proof (the backup is monotone) and the terminating case
#   $\gamma = 1$. On MDPs where the one-step factor is exactly 1 but every policy ends, $(\mathcal{T}^\pi)^{N+1}$
#   contracts, and policy iteration is still monotone, still beats random policies and still meets value iteration.
# * **As $\alpha \to 0$, soft values become ordinary values.** The soft-optimal values converge monotonically to the
#   ordinary ones, inside the bound $\alpha \log|A|/(1-\gamma)$ (Experiment 4).
# * **At a moderate $\alpha$, near-equal alternatives both stay in play.** This is shown on one gridworld
#   (Experiment 5). How much each route keeps depends on the gap between the goals and on $\alpha$.
# * **More $\alpha$ need not mean more entropy, even on average over states.** Nor does it only "explore more": with
#   terminal states it also changes *what the agent wants*. On the slippery gridworld the mean entropy reaches
#   $\log 4$ exactly at the $\alpha^*$ of eq. (uniform-temperature). There the entropy forfeited at the goal balances
#   the goal's reward. Above $\alpha^*$ the entropy falls to that of the reward-free policy, because the agent lingers
#   to keep collecting entropy (Experiment 6). Chapter 3 turns this around: fix the entropy we want and let $\alpha$
#   follow.
# * **The guarantees are for exact evaluation.** Every evaluation here is exact (a linear solve) on a known model, so
#   nothing here speaks to *approximate* soft policy iteration. Chapter 4 replaces the solve with a few gradient steps
#   on sampled, bootstrapped targets, where neither the contraction nor monotone improvement is guaranteed. What
#   carries over is the fixed point being aimed at.
#
# ## Exercises
#
# In `exercises/ch02_soft_policy_iteration.py`:
#
# 1. `soft_bellman_backup(P, R, gamma, Q, pi, alpha)` - eq. (soft-state-value) then eq. (soft-bellman), with
#    $0 \log 0 = 0$ for policies that rule out an action;
# 2. `soft_policy_improvement(Q, alpha)` - eq. (soft-improvement), stable for large $Q/\alpha$;
# 3. `soft_value_iteration(P, R, gamma, alpha, tol, max_iter)` - iterate eq. (soft-optimal-value) from $Q = 0$, and raise
#    `RuntimeError` if it has not converged after `max_iter` sweeps. (The grader also stops any call after 10 s, so a
#    loop that diverges fails instead of hanging.)
#
# Grade them with `softac grade ch02` (untouched exercises show as *not attempted*).
