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
# # Chapter 3. The temperature as a dual variable
#
# This chapter replaces a hand-set temperature $\alpha$ by a constraint on the policy's *entropy*, and derives $\alpha$
# as the Lagrange multiplier of that constraint. On finite MDPs it checks that dual descent on $\alpha$ finds the exact
# multipliers, and measures how fast and how stably it does so under the step rules SAC actually uses.
#
# Choosing $\alpha$ by hand is awkward: its right value depends on the reward scale, and it should change as the policy
# improves.
#
# ## The constrained problem
#
# Ask for the largest expected return among policies whose expected entropy, at every step, is at least a target
# $\bar{\mathcal{H}}$:
#
# $$ \begin{aligned} &\max_{\pi_{0:T}} \; \mathbb{E}_{\rho_\pi}\Big[\sum_{t=0}^T r(s_t, a_t)\Big]
# \\ &\quad \text{s.t.} \quad \mathbb{E}_{(s_t, a_t) \sim \rho_\pi}\big[-\log \pi_t(a_t \mid s_t)\big]
# \\ &\qquad \ge \bar{\mathcal{H}} \quad \forall t. \end{aligned} \tag{constrained} $$
#
# Only the *average* entropy over the states visited at step $t$ is constrained. The policy may be nearly deterministic
# where precision matters and random elsewhere.
#
# ## One Lagrangian for all steps
#
# Attach a multiplier $\alpha_t \ge 0$ to each step's constraint and collect them in one Lagrangian:
#
# $$ \begin{aligned} &L(\pi, \alpha) = \mathbb{E}_{\rho_\pi}\Big[\sum_{t=0}^T r(s_t, a_t)\Big]
# \\ &\quad {}+ \sum_{t=0}^T \alpha_t \Big(\mathbb{E}_{\rho_\pi}\big[-\log\pi_t(a_t \mid s_t)\big]
# \\ &\qquad {}- \bar{\mathcal H}\Big). \end{aligned} \tag{lagrangian} $$
#
# *For fixed $\alpha$ the maximisation over $\pi$ is soft RL*, with temperature $\alpha_t$ at step $t$. The objective,
# $\mathbb{E}[\sum_t r_t - \alpha_t \log \pi_t]$ minus the constant $\bar{\mathcal H}\sum_t \alpha_t$, is a
# finite-horizon version of chapter 1's eq. (maxent-objective), with a temperature per step. Backward soft dynamic
# programming maximises it from every state at once. With $Q_T = r$,
#
# $$ \begin{aligned} &Q_t(s_t, a_t) = r(s_t, a_t)
# \\ &\quad {}+ \mathbb{E}_{s_{t+1}}\Big[\mathbb{E}_{a_{t+1} \sim \pi_{t+1}}\big[Q_{t+1}(s_{t+1}, a_{t+1})
# \\ &\qquad {}- \alpha_{t+1} \log \pi_{t+1}(a_{t+1} \mid s_{t+1})\big]\Big],
# \\ &\pi_t(\cdot \mid s) \propto e^{Q_t(s, \cdot)/\alpha_t}. \end{aligned} \tag{soft-q-recursion} $$
#
# The state distribution $\rho_t$ depends on the earlier policies. That does not matter here, because dynamic
# programming is optimal for every start. The maximum is the *dual function*
#
# $$ \begin{aligned} g(\alpha) &= \max_\pi L(\pi, \alpha)
# \\ &= \mathbb{E}_{\pi_\alpha}\Big[\sum_{t=0}^T \big(r(s_t, a_t)
# \\ &\qquad {}- \alpha_t \log \pi_{\alpha,t}(a_t \mid s_t)\big)\Big]
# \\ &\quad {}- \bar{\mathcal H} \sum_{t=0}^T \alpha_t, \end{aligned} \tag{dual-function} $$
#
# where $\pi_\alpha$ is the soft-DP policy.
#
# *Weak duality:* a feasible $\pi$ makes every bracket in (lagrangian) non-negative, so
# $\mathbb{E}_\pi[\sum_t r_t] \le L(\pi, \alpha) \le g(\alpha)$ for every $\alpha \ge 0$. *Strong duality* says the best
# such bound is tight:
#
# $$ \begin{aligned} &\max_{\substack{\pi:\ \text{constraints} \\ \text{of (constrained)}}} \mathbb{E}_{\rho_\pi}\Big[\sum_{t=0}^T r(s_t, a_t)\Big] =
# \\ &\quad \min_{\alpha \ge 0}\, g(\alpha). \end{aligned} \tag{dual} $$
#
# *Why (dual) holds.* Write the problem in the occupancy measures $d_t(s, a) = \Pr(s_t = s, a_t = a)$. They obey linear
# flow constraints, with $d_t \ge 0$:
# $\sum_a d_0(s, a) = \mu_0(s)$ and $\sum_a d_{t+1}(s', a) = \sum_{s, a} P(s' \mid s, a)\, d_t(s, a)$,
# where $\mu_0$ is the start-state distribution.
# Every such $d$ comes from a policy, $\pi_t(a|s) = d_t(s,a) / \sum_b d_t(s, b)$. The return
# $\sum_t \sum_{s,a} d_t(s,a)\, r(s,a)$ is linear in $d$, and the expected entropy at step $t$ is the conditional
# entropy $-\sum_{s,a} d_t(s,a) \log \frac{d_t(s,a)}{\sum_b d_t(s,b)}$, which is concave in $d_t$. It is the perspective
# of the concave entropy function, summed over states. So (constrained) maximises a linear function subject to linear
# equalities and concave-$\ge$ inequalities: it is a convex program.
#
# If $\bar{\mathcal H} < \log|A|$, the uniform policy meets every entropy constraint strictly, since its entropy is
# $\log|A|$ at every step. It also tries every action, so its occupancy is strictly positive on every state-step that
# any policy can reach. The other state-steps carry zero mass under every policy and drop out. That makes the uniform
# policy's occupancy a strictly feasible point in the relative interior of the domain. This is Slater's condition, which
# gives a zero duality gap and a minimiser $\alpha^*$ of $g$. Experiment 2 solves this convex program directly and
# compares.
#
# *Finding $\alpha^*$.* $g$ is convex, as a maximum of functions affine in $\alpha$. Danskin's theorem gives its
# gradient, under three conditions. First, the maximisation runs over a compact set (products of probability simplices).
# Second, $L$ is continuous in $(\pi, \alpha)$, since $p \log p \to 0$ as $p \to 0$. Third, all maximisers give $L$
# the same slope in $\alpha$. With every $\alpha_t > 0$ this holds: the maximiser is soft DP's softmax policy on every
# state-step the policy reaches, and elsewhere $\pi$ changes neither $L$ nor its slope. Then $g$ is differentiable, and
# its gradient is the constraint function at any maximiser:
#
# $$ \begin{gathered} \alpha^* = \arg\min_{\alpha \ge 0}\, g(\alpha),
# \\ \frac{\partial g}{\partial \alpha_t} = \mathbb{E}_{\rho_t}\big[\mathcal H(\pi_{\alpha,t})\big] - \bar{\mathcal H}. \end{gathered} \tag{alpha-star} $$
#
# Where some $\alpha_t = 0$ and the greedy policy has ties, this gradient is a subgradient.
#
# The KKT conditions follow: at $\alpha^*$, every step with $\alpha_t^* > 0$ meets the target exactly. A step with
# $\alpha_t^* = 0$ is one where the greedy policy already meets or exceeds it (complementary slackness). For fixed $Q_t$
# and $\rho_t$, the expected entropy is non-decreasing in $\alpha_t$: its derivative is
# $\mathrm{Var}_{\pi_t}(Q_t)/\alpha_t^3 \ge 0$ in each state. So one $\alpha_t$ is found by bisection. But $Q_t$ depends
# on the later multipliers, and $\rho_t$ on the earlier policies, which depend on all of them. So
# `softac.temperature.solve_finite_horizon` repeats backward bisection sweeps until every $\alpha_t$ settles.
#
# **What the SAC paper writes.** Haarnoja et al. ("Soft Actor-Critic Algorithms and Applications", 2018) solve the last
# step first, and define
# $\alpha_T^* = \arg\min_{\alpha_T} \mathbb{E}_{\pi_T^*}\big[-\alpha_T \log \pi_T^*(a_T \mid s_T; \alpha_T) - \alpha_T
# \bar{\mathcal H}\big]$.
# That expression is not $g$ of (dual-function): it leaves out $\mathbb{E}_{\pi^*_\alpha}[r]$, which depends on $\alpha$
# through $\pi^*_\alpha$. Its derivative is $(\mathcal H - \bar{\mathcal H}) + \alpha\, \mathcal H'(\alpha)$, not the
# $\mathcal H - \bar{\mathcal H}$ of (alpha-star). So its minimiser sits where the entropy is still *below* the target
# (experiment 1). The paper then nests backwards: solving step $T$ leaves a term $-\alpha_T^* \bar{\mathcal H}$, which
# it treats as a constant for the earlier steps. But $\alpha_T^*$ depends on $\rho_T$, and $\rho_T$ on the earlier
# policies. The single Lagrangian above needs neither the backward nesting nor that constant. SAC's update is
# unaffected: its loss (temperature-loss) below holds the policy fixed, and with the policy fixed its gradient in
# $\alpha$ is exactly the Danskin gradient of $g$.
#
# ## The practical, stationary version
#
# SAC drops the time index: one policy, one soft Q-function, one temperature, and the constraint averaged over the
# states in the replay buffer $\mathcal D$. Exact minimisation over $\alpha$ becomes one gradient step per update
# (*truncated dual gradient descent*) on
#
# $$ \begin{aligned} J(\alpha) &= \mathbb{E}_{s \sim \mathcal{D},\, a \sim \pi(\cdot|s)}\big[-\alpha \log \pi(a \mid s)
# \\ &\qquad {}- \alpha \bar{\mathcal{H}}\big], \end{aligned} \tag{temperature-loss} $$
#
# $$ \begin{gathered} \frac{\partial J}{\partial \alpha} = \mathcal{H}(\pi) - \bar{\mathcal{H}}:
# \\ \alpha \leftarrow \max\big(0, \alpha - \lambda (\mathcal{H}(\pi) - \bar{\mathcal{H}})\big)
# \\ \text{(plain projected gradient descent)}. \end{gathered} \tag{dual-gradient} $$
#
# Here $\lambda > 0$ is the step size (learning rate), not a multiplier: in this chapter the multipliers are the
# $\alpha$'s. Entropy below target raises $\alpha$; above target lowers it. Implementations optimise $\log\alpha$
# instead, with the surrogate loss
#
# $$ \begin{aligned} &J(\log\alpha) =
# \\ &\quad \mathbb{E}_{s \sim \mathcal{D},\, a \sim \pi}\big[-\log\alpha\,(\log\pi(a \mid s)
# \\ &\qquad {}+ \bar{\mathcal H})\big], \end{aligned} \tag{log-temperature-loss} $$
#
# whose gradient in $\log\alpha$ is the same $\mathcal H - \bar{\mathcal H}$. It has the same fixed point, and needs no
# projection. Softlearning, SB3 and softac use this form. CleanRL differentiates $J(e^{\log\alpha})$ instead; its
# gradient $\alpha(\mathcal H - \bar{\mathcal H})$ has the same sign and zero and, under Adam, nearly the same step.
# Under plain gradient descent, a step on (log-temperature-loss) multiplies $\alpha$ by
# $e^{-\lambda(\mathcal H - \bar{\mathcal H})}$:
#
# $$ \begin{aligned} &\log\alpha \leftarrow \log\alpha - \lambda\,(\mathcal{H}(\pi) - \bar{\mathcal{H}})
# \\ &\quad \text{(plain gradient descent)}. \end{aligned} \tag{log-temperature-step} $$
#
# **The optimiser SAC uses is Adam**, and Adam changes the step. It moves $\log\alpha$ by
# $-\lambda\, \hat m_k / (\sqrt{\hat v_k} + \epsilon)$, where $\hat m_k$ and $\hat v_k$ are bias-corrected moving
# averages ($\beta_1 = 0.9$, $\beta_2 = 0.999$) of $G_k$ and of $G_k^2$. Here $G_k$ is the gradient on the $k$-th
# minibatch, of $B$ samples. This has three consequences, each measured in experiment 9:
#
# 1. Multiplying the loss by a constant leaves the step unchanged, except through $\epsilon$. (A sum over the minibatch
#    instead of a mean multiplies the loss by $B$.)
# 2. While the gradient keeps one sign and a steady size, $|\hat m_k| \approx \sqrt{\hat v_k}$. Then $\log\alpha$ moves
#    by about $\lambda$ per update, *whatever the size of* $\mathcal H - \bar{\mathcal H}$.
# 3. Near the target, where the mean gradient $\mu$ is small against its minibatch noise $\sigma$, the step shrinks to
#    about $\lambda\,\mu/\sqrt{\mu^2 + \sigma^2}$.
#
# In this chapter, statements about (dual-gradient) and (log-temperature-step) are about plain gradient descent;
# statements about SAC's step are about Adam.
#
# Algorithm 3.1 puts the pieces together on a finite MDP, as experiments 4 to 8 run it (`K.stationary_dual_descent`,
# shown below). SAC's update (chapter 4, Algorithm 4.1) does the same with learned networks, one minibatch at a time,
# and Adam.
#
# | **Algorithm 3.1.** Truncated dual descent on $\alpha$, the tabular analogue of SAC's temperature step (`K.stationary_dual_descent`) |
# |:---|
# | Given a target $\bar{\mathcal H}$, a step size $\lambda$ and a start $\alpha_0$. Start from the uniform policy $\pi$. |
# | **for** $k = 0, 1, 2, \ldots$ **do** |
# | &emsp; **evaluate:** $\pi$ at the current $\alpha$, $Q^\pi$, chapter 2's eq. (soft-bellman) |
# | &emsp; **improve** once: $\pi(\cdot \mid s) \propto e^{Q^\pi(s, \cdot)/\alpha}$, chapter 2's eq. (soft-improvement) |
# | &emsp; **measure:** $\mathcal H(\pi)$, the entropy weighted by $\pi$'s discounted state visitation from a uniform start (experiment 4) |
# | &emsp; **step** $\alpha$ once: eq. (dual-gradient), or eq. (log-temperature-step) in the log form |
# | **end for** |
#
# Nothing waits for the inner problem to be solved: $\pi$ gets one improvement per step of $\alpha$. That is what
# "truncated" means. As with any plain gradient step, the step size then decides whether $\alpha$ settles (experiment 5).
#
# **Target entropy.** For continuous actions SAC uses $\bar{\mathcal H} = -\dim(A)$ nats; differential entropy can be
# negative. Here $\log\pi$ is measured in normalised action units, $a \in [-1, 1]^d$, as softac does throughout (chapter
# 4). A density on $(-1, 1)^d$ has entropy at most its log-volume $d \log 2$, so a target above that is unreachable
# (experiment 8). For discrete actions the maximum is $\log|A|$, and a target is a fraction of it.
#
# **The code.** Below, from `softac.temperature`: the two losses, the plain dual step, soft DP (soft-q-recursion) and
# the dual (dual-function); Algorithm 3.1. Then comes the temperature loss that SAC's update calls (`softac.sac`,
# chapter 4), which is (log-temperature-loss) again.

# %%
import json
import math

import matplotlib.pyplot as plt
import numpy as np
import torch
from gymnasium import spaces
from scipy.optimize import minimize_scalar

from softac import quick_mode
from softac import tabular as T
from softac import temperature as K
from softac.distributions import squashed_sample
from softac.lab.runs import load_plan
from softac.sac import SAC, SACConfig
from softac.lab.show import source

QUICK = quick_mode()
for fn in (K.temperature_loss, K.log_temperature_loss, K.dual_step, K.finite_horizon_soft_dp, K.dual_function,
           K.stationary_dual_descent, SAC.temperature_loss):
    display(source(fn))
print("Box(6) target:", K.target_entropy(spaces.Box(-1, 1, (6,))), "  Discrete(4), fraction 0.5:", round(K.target_entropy(spaces.Discrete(4)), 4))

# %% [markdown]
# ## Experiment 1: the dual versus the paper's expression, on a bandit
#
# The bandit has one state, rewards $r = (1, 0, -0.5)$ and target $\bar{\mathcal H} = 0.5$ nats. The dual
# (dual-function) is $g(\alpha) = \mathbb{E}_{\pi^*_\alpha}[r - \alpha\log\pi^*_\alpha] - \alpha\bar{\mathcal H}$ with
# $\pi^*_\alpha = \mathrm{softmax}(r/\alpha)$; the paper's expression is the same without $\mathbb{E}[r]$.
#
# **Claims.** The minimiser of $g$ is the temperature at which the entropy equals $\bar{\mathcal H}$, because
# $g'(\alpha) = \mathcal H(\pi^*_\alpha) - \bar{\mathcal H}$ (Danskin). $g(\alpha^*)$ equals the constrained maximum
# found by brute force over a grid of the probability simplex, to $10^{-3}$, and no $g(\alpha)$ lies below it (weak
# duality). The paper's expression is minimised at a different, smaller $\alpha$, where the constraint is violated.

# %%
r_bandit, target_bandit = np.array([1.0, 0.0, -0.5]), 0.5
alphas_grid = np.linspace(0.02, 1.5, 1500)
dual = np.array([K.one_state_dual(r_bandit, a, target_bandit) for a in alphas_grid])
paper = np.array([K.paper_temperature_objective(r_bandit, a, target_bandit) for a in alphas_grid])
entropy_of = lambda a: K.entropy_at_temperature(r_bandit[None], np.ones(1), a)
alpha_root = K.alpha_for_entropy(r_bandit[None], np.ones(1), target_bandit)  # where H(pi*_alpha) = H-bar
alpha_dual, alpha_paper = alphas_grid[dual.argmin()], alphas_grid[paper.argmin()]
# the paper's minimiser off the grid, by a bounded scalar search (the prose below quotes it)
alpha_paper_exact = minimize_scalar(lambda a: K.paper_temperature_objective(r_bandit, a, target_bandit), bounds=(0.02, 1.5),
                                    method="bounded", options=dict(xatol=1e-10)).x

# Danskin: the dual's slope is the entropy gap, checked by central differences
h = 1e-6
danskin_error = max(abs((K.one_state_dual(r_bandit, a + h, target_bandit) - K.one_state_dual(r_bandit, a - h, target_bandit)) / (2 * h)
                        - (entropy_of(a) - target_bandit)) for a in (0.1, 0.3, alpha_root, 1.0))
# brute force: the best expected reward over a grid of the simplex, among distributions with entropy >= H-bar
n_grid = 1000 if QUICK else 2000
p1, p2 = np.meshgrid(np.linspace(0, 1, n_grid + 1), np.linspace(0, 1, n_grid + 1), indexing="ij")
simplex = np.stack([p1, p2, 1 - p1 - p2], axis=-1)[p1 + p2 <= 1 + 1e-12].clip(0, 1)
simplex_entropy = -np.where(simplex > 0, simplex * np.log(np.where(simplex > 0, simplex, 1)), 0).sum(axis=1)
constrained_max = (simplex[simplex_entropy >= target_bandit] @ r_bandit).max()

fig, ax = plt.subplots(1, 2, figsize=(11, 3.5))
ax[0].plot(alphas_grid, dual, label=r"dual $g(\alpha)$")
ax[0].axhline(constrained_max, c="k", ls=":", lw=1, label="constrained max (brute force)")
ax[0].axvline(alpha_root, c="C0", ls="--", lw=1)
ax[0].set(xlabel=r"$\alpha$", title=r"the dual: minimum where $\mathcal{H} = \bar{\mathcal{H}}$")
ax[0].legend(fontsize=8)
ax[1].plot(alphas_grid, paper, c="C1", label=r"paper: $\mathbb{E}[-\alpha\log\pi^* - \alpha\bar{\mathcal{H}}]$")
ax[1].axvline(alpha_paper, c="C1", ls="--", lw=1)
ax[1].axvline(alpha_root, c="C0", ls="--", lw=1, label=r"$\alpha^*$ of the dual")
ax[1].set(xlabel=r"$\alpha$", title="the paper's expression: a different minimiser")
ax[1].legend(fontsize=8)
plt.tight_layout()
plt.show()
print(f"argmin of the dual {alpha_dual:.4f} (entropy root {alpha_root:.4f}); argmin of the paper's expression {alpha_paper_exact:.4f} "
      f"(grid {alpha_paper:.4f}), where the entropy is {entropy_of(alpha_paper_exact):.3f} < {target_bandit}")
print(f"g(alpha*) = {K.one_state_dual(r_bandit, alpha_root, target_bandit):.5f}; brute-force constrained max {constrained_max:.5f}; "
      f"max |g' - (H - H-bar)| = {danskin_error:.1e}")
assert abs(alpha_dual - alpha_root) < 2e-3 and danskin_error < 1e-5
assert dual.min() >= constrained_max - 1e-12  # weak duality: every g(alpha) bounds the constrained maximum
assert abs(K.one_state_dual(r_bandit, alpha_root, target_bandit) - constrained_max) < 1e-3  # strong duality, to grid resolution
assert abs(alpha_paper - alpha_paper_exact) < 2e-3 and alpha_paper_exact < 0.6 * alpha_root and entropy_of(alpha_paper_exact) < target_bandit - 0.1
assert (f"{alpha_paper_exact:.3f}", f"{alpha_root:.3f}") == ("0.255", "0.483"), "update the numbers quoted in the summary"

# %% [markdown]
# **Figure 3.1.** The bandit's dual $g(\alpha)$ (left) and the paper's expression (right), with the dual's minimiser
# $\alpha^*$ dashed in blue. The dual's minimum meets the brute-force constrained maximum (dotted). The paper's
# minimiser (orange) lies at $0.255$, where the entropy is below the target.
#
# ## Experiment 2: dual gradient descent finds the exact multipliers
#
# A random 12-state, 3-action MDP, with horizon $T = 8$ and target $\bar{\mathcal H} = 0.5$ nats (46% of $\log 3$).
#
# **Claims.** The exact solution meets every constraint with equality. The gradient of $g$ (computed by soft DP) is the
# vector of entropy gaps, as Danskin's theorem says. No perturbed $\alpha$ gives a smaller dual value. And dual gradient
# descent, with the inner soft problem solved exactly at each step, converges to the same $\alpha_t^*$.
#
# *About the duality gap.* By the definition of (lagrangian),
# $g(\alpha) - \mathbb{E}_{\pi_\alpha}[\sum_t r_t] = \sum_t \alpha_t(\mathbb{E}_{\rho_t}[\mathcal H_t] - \bar{\mathcal
# H})$
# for every $\alpha$ (checked below at an arbitrary $\alpha$). So a zero gap at the solver's answer is the same fact as
# complementary slackness (every constraint with $\alpha_t > 0$ tight), not further evidence. What it gives is a
# *certificate*: $\pi_{\alpha^*}$ is feasible, and by weak duality no feasible policy earns more than $g(\alpha^*)$,
# which $\pi_{\alpha^*}$ earns. The certificate rests on soft DP maximising $L$ exactly (chapter 2's soft optimality,
# applied backwards in time).
#
# *Strong duality, independently.* A smaller MDP (6 states, 3 actions, $T = 4$) is small enough for a dense solver. On
# it, `K.solve_occupancy_program` writes the primal (constrained) in occupancy measures, as in the argument above, and
# hands it to scipy's SLSQP: no soft DP, no multipliers. **Claim:** its optimum equals $g(\alpha^*)$ of the bisection
# sweeps, at a feasible point, and its occupancy is that of $\pi_{\alpha^*}$.

# %%
mdp = T.random_mdp(12, 3, gamma=0.9, seed=3, branching=4)
horizon, target = 8, 0.5
mu0 = np.full(mdp.n_states, 1 / mdp.n_states)
exact = K.solve_finite_horizon(mdp, horizon, target)
alpha_hist, entropy_hist = K.dual_gradient_descent(mdp, horizon, target, lr=1.0, steps=800 if not QUICK else 300)
gap = np.abs(alpha_hist[-1] - exact.alphas).max()

# the gap identity and Danskin's gradient, at an alpha that is not optimal
some_alpha = 0.5 * exact.alphas + 0.2
_, pi_some, _ = K.finite_horizon_soft_dp(mdp, some_alpha)
rho_some = K.state_distributions(mdp, pi_some, mu0)
entropy_gap = K.expected_entropies(rho_some, pi_some) - target
identity_error = abs(K.dual_function(mdp, some_alpha, target, mu0) - K.expected_return(mdp, pi_some, rho_some) - some_alpha @ entropy_gap)
h = 1e-6
finite_difference = np.array([(K.dual_function(mdp, some_alpha + h * e, target, mu0) - K.dual_function(mdp, some_alpha - h * e, target, mu0)) / (2 * h)
                              for e in np.eye(horizon + 1)])
danskin_error = np.abs(finite_difference - entropy_gap).max()
rng = np.random.default_rng(0)
perturbed = [K.dual_function(mdp, np.maximum(0, exact.alphas + rng.normal(scale=0.1, size=horizon + 1)), target, mu0) for _ in range(50)]

print("exact alpha_t*:", exact.alphas.round(4))
print(f"certificate: return {exact.expected_return:.6f}, g(alpha*) {exact.dual_value:.6f}; gap identity error at another alpha {identity_error:.1e}")
print(f"max |dg/dalpha_t - (E H_t - H-bar)| = {danskin_error:.1e};  min over 50 perturbations of g - g(alpha*) = {min(perturbed) - exact.dual_value:.2e}")
print(f"max |alpha_DGD - alpha*| = {gap:.2e}")

# strong duality without soft DP: the convex program in occupancy measures, solved directly
small, small_horizon = T.random_mdp(6, 3, gamma=0.9, seed=2, branching=3), 4
small_mu0 = np.full(small.n_states, 1 / small.n_states)
primal_optimum, occupancy = K.solve_occupancy_program(small, small_horizon, target, small_mu0)
small_exact = K.solve_finite_horizon(small, small_horizon, target, small_mu0)
flow_error = max(np.abs(occupancy[0].sum(axis=1) - small_mu0).max(),
                 np.abs(occupancy[1:].sum(axis=2) - np.einsum("tsa,sap->tp", occupancy[:-1], small.P)).max())
occupancy_entropy = K.expected_entropies(occupancy.sum(axis=2), occupancy / occupancy.sum(axis=2, keepdims=True))
print(f"occupancy program (SLSQP): optimum {primal_optimum:.9f}, g(alpha*) {small_exact.dual_value:.9f}; flow error {flow_error:.1e}, "
      f"lowest entropy - H-bar {occupancy_entropy.min() - target:+.1e}; "
      f"max |d - rho pi_alpha*| {np.abs(occupancy - small_exact.rho[:, :, None] * small_exact.pi).max():.1e}")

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
assert np.allclose(exact.entropies, target, atol=1e-8) and abs(exact.dual_value - exact.expected_return) < 1e-8
assert identity_error < 1e-10 and danskin_error < 1e-5 and min(perturbed) >= exact.dual_value - 1e-12
assert gap < 1e-6 and np.allclose(entropy_hist[-1], target, atol=1e-6)
assert abs(primal_optimum - small_exact.dual_value) < 1e-9 and flow_error < 1e-10 and occupancy_entropy.min() >= target - 1e-9
assert np.allclose(occupancy, small_exact.rho[:, :, None] * small_exact.pi, atol=1e-6)

# %% [markdown]
# **Figure 3.2.** Dual gradient descent on the 12-state MDP, horizon 8. Left: each $\alpha_t$ settles on its exact
# multiplier (dashed). Right: the expected entropy at every step ends on the target $0.5$.
#
# ## Experiment 3: the average meets the target, individual states do not have to
#
# **Claim:** at a fixed step the entropy of $\pi_t(\cdot|s)$ varies widely across states (at $t = 3$, from 0.05 to
# 0.86), while its $\rho_t$-weighted average equals $\bar{\mathcal H}$.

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
assert (round(state_entropy.min(), 2), round(state_entropy.max(), 2)) == (0.05, 0.86)  # "from 0.05 to 0.86", below

# %% [markdown]
# **Figure 3.3.** The entropy of $\pi_3(\cdot \mid s)$ in each of the 12 states, sorted; darker bars are states visited
# more at $t = 3$. The entropies run from $0.05$ to $0.86$, but their visit-weighted mean is the target $0.5$ (dashed).
#
# ## Experiment 4: learned versus fixed temperature, from several starts
#
# Now the stationary version, on a discounted MDP, run as SAC runs it but with plain gradient steps. Each iteration does
# one soft policy evaluation and improvement at the current $\alpha$, then *one* dual step.
#
# A policy's *average entropy* here weights its entropy in each state by its normalised discounted state visitation,
# $d(s) \propto \sum_t \gamma^t \Pr(s_t = s)$, from a uniform start distribution. The *exact stationary* $\alpha^*$
# is the $\alpha$ at which chapter 2's soft-optimal policy for that $\alpha$ has average entropy $\bar{\mathcal H}$.
# Bisection finds it (`K.stationary_alpha_star`). The dual steps are (dual-gradient), the *$\alpha$ form*, and
# (log-temperature-step), the *log form*.
#
# **Claims.** With a moderate step, the learned $\alpha$ converges to the exact stationary $\alpha^*$, and its average
# entropy to the target, from starts $\alpha_0 = 0.01$, $1$ and $5$. With a large step the $\alpha$ form never settles:
# it swings, bouncing off the projection at $\alpha = 0$. The log form at the same step converges. Experiment 5 says
# why.

# %%
stationary = T.random_mdp(10, 3, gamma=0.9, seed=0, branching=3)
target_s = 0.5
alpha_star = K.stationary_alpha_star(stationary, target_s)
iters = 120
runs = {
    "fixed alpha = 1.0": K.stationary_dual_descent(stationary, None, iters, alpha0=1.0),
    "fixed alpha = 0.05": K.stationary_dual_descent(stationary, None, iters, alpha0=0.05),
    **{f"learned, log-alpha, lr 0.3, start {a0}": K.stationary_dual_descent(stationary, target_s, iters, lr=0.3, alpha0=a0)
       for a0 in (0.01, 1.0, 5.0)},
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
learned = {name: log for name, log in runs.items() if name.startswith("learned, log-alpha, lr 0.3")}
osc = runs["learned, alpha, lr 3 (oscillates)"]["alpha"][-20:]
print(f"alpha* = {alpha_star:.4f}; log-alpha lr 0.3 ends at", {name.split(", ")[-1]: round(float(log["alpha"][-1]), 6) for name, log in learned.items()},
      f"; alpha-form lr 3 keeps swinging between {osc.min():.3f} and {osc.max():.3f}")
assert all(abs(log["alpha"][-1] - alpha_star) < 1e-6 and abs(log["entropy"][-1] - target_s) < 1e-6 for log in learned.values())
assert abs(runs["learned, log-alpha, lr 3"]["alpha"][-1] - alpha_star) < 1e-6
assert osc.max() - osc.min() > 0.5 and osc.min() == 0.0  # the swing reaches the projection at alpha = 0

# %% [markdown]
# **Figure 3.4.** Fixed and learned temperatures on the stationary MDP: $\alpha$ (left), the average entropy (middle)
# and the return (right). The log-$\alpha$ runs settle on $\alpha^*$ from every start, and the fixed ones miss the
# target. The $\alpha$ form at $\lambda = 3$ keeps swinging.
#
# ## Experiment 5: where the step size breaks it
#
# Near $\alpha^*$ the plain update is the map $\alpha \mapsto \alpha - \lambda(\mathcal H(\alpha) - \bar{\mathcal H})$.
# Its slope at the fixed point is $1 - \kappa$, with $\kappa = \lambda\,\mathcal H'(\alpha^*)$. For $\kappa < 1$ the
# error keeps its sign and shrinks; for $1 < \kappa < 2$ it changes sign every step but still shrinks (overshoot); for
# $\kappa > 2$ it grows, and the iteration is unstable. The log form is the same map in $\log\alpha$, with
# $\kappa = \lambda\,\alpha^* \mathcal H'(\alpha^*)$, the slope of the entropy in $\log\alpha$: smaller here, because
# $\alpha^* < 1$.
#
# **Claims.** Sweep $\lambda$ in both forms, with the truncated iteration of experiment 4 (one soft policy-iteration
# step per $\alpha$-step, not the exact soft-optimal policy). It shows no overshoot for $\kappa < 1$, overshoot with
# convergence for $1 < \kappa < 2$, and a sustained swing for $\kappa > 2$. Experiment 4's step $\lambda = 3$ has
# $\kappa > 2$ in the $\alpha$ form but $1 < \kappa < 2$ in the log form, which is why one swings and the other settles.

# %%
d_log_alpha = 1e-4  # H'(alpha*) by a central difference of the soft-optimal policy's entropy
entropy_s = lambda a: float(T.state_visitation(stationary, T.soft_policy_iteration(stationary, a).pi, np.full(10, 0.1))
                            @ T.policy_entropy(T.soft_policy_iteration(stationary, a).pi))
slope = (entropy_s(alpha_star * (1 + d_log_alpha)) - entropy_s(alpha_star * (1 - d_log_alpha))) / (2 * d_log_alpha * alpha_star)
sweep = []
for param, kappas in (("alpha", (0.3, 0.6, 0.9, 1.1, 1.4, 1.7, 1.9, 2.1, 2.5, 3.0)), ("log_alpha", (0.3, 0.7, 1.2, 1.5, 1.8, 2.2, 2.5, 3.0))):
    for kappa in kappas:
        lr = kappa / (slope * (alpha_star if param == "log_alpha" else 1.0))
        alpha_path = K.stationary_dual_descent(stationary, target_s, 400, lr=lr, alpha0=1.0, parameterisation=param)["alpha"]
        error = alpha_path - alpha_star
        signs = np.sign(error[np.abs(error) > 1e-6])
        sweep.append((param, kappa, int((signs[1:] != signs[:-1]).sum()), np.ptp(alpha_path[-50:])))
fig, ax = plt.subplots(1, 2, figsize=(11, 3.5))
for param, marker in (("alpha", "o"), ("log_alpha", "s")):
    rows = [row for row in sweep if row[0] == param]
    ax[0].plot([row[1] for row in rows], [row[2] for row in rows], marker, label=param)
    ax[1].semilogy([row[1] for row in rows], [max(row[3], 1e-16) for row in rows], marker, label=param)
for axis in ax:
    for edge in (1, 2):
        axis.axvline(edge, c="k", lw=1, ls="--")
    axis.set(xlabel=r"$\kappa$ = step $\times$ slope of entropy")
    axis.legend()
ax[0].set(ylabel="crossings of $\\alpha^*$ (400 iterations)", title="overshoot starts at 1")
ax[1].set(ylabel="swing over the last 50 iterations", title="instability starts at 2")
plt.tight_layout()
plt.show()
kappa_experiment_4 = {"alpha": 3.0 * slope, "log_alpha": 3.0 * alpha_star * slope}  # its runs at lr 3
print(f"H'(alpha*) = {slope:.4f}; experiment 4 at lr 3: kappa {kappa_experiment_4['alpha']:.2f} (alpha form), "
      f"{kappa_experiment_4['log_alpha']:.2f} (log form)")
print([(p, k, c, f"{w:.1e}") for p, k, c, w in sweep])
assert kappa_experiment_4["alpha"] > 2 and 1 < kappa_experiment_4["log_alpha"] < 2 and alpha_star < 1
for param, kappa, crossings, swing in sweep:
    if kappa < 1:
        assert crossings == 0 and swing < 1e-9, (param, kappa)
    elif kappa < 2:
        assert crossings > 0 and swing < 1e-9, (param, kappa)
    else:
        assert swing > 0.1, (param, kappa)

# %% [markdown]
# **Figure 3.5.** How often $\alpha$ crosses $\alpha^*$ in 400 iterations (left), and its swing over the last 50
# (right), against $\kappa$. Overshoot starts at $\kappa = 1$ and a lasting swing at $\kappa = 2$ (dashed), in both
# parameterisations.
#
# **Reading.** The oscillation is a property of the *step size* of truncated dual descent, not of the constrained
# problem: the fixed point is the same. The thresholds $\kappa = 1$ (overshoot) and $\kappa = 2$ (instability) of the
# linearised map hold in both parameterisations. The log form is no cure: with $\alpha^* > 1$ its $\kappa$ is the larger
# one. These thresholds are for plain gradient steps; under Adam the step is not proportional to the gradient at all
# (experiment 9).
#
# ## Experiment 6: parameterising by $\alpha$ or by $\log\alpha$
#
# The log form's steps in $\alpha$ are proportional to $\alpha$
# ($\Delta\alpha \approx -\lambda\alpha(\mathcal H - \bar{\mathcal H})$); the $\alpha$ form's are not.
#
# **Claims.** At a small step ($\lambda = 0.2$) both forms converge to the same $\alpha^*$ from $\alpha_0 = 0.01$ and
# from $\alpha_0 = 5$. From $0.01$ the $\alpha$ form gets within 1% of $\alpha^*$ in less than half the iterations of
# the log form. From $5$ the log form's first step is more than twice as large. But it slows as $\alpha$ falls, and the
# two forms arrive within 10% of each other's iteration count.

# %%
fig, ax = plt.subplots(figsize=(7, 3.5))
paths = {}
for alpha0, ls in ((0.01, "-"), (5.0, ":")):
    for param, color in (("alpha", "C0"), ("log_alpha", "C1")):
        paths[param, alpha0] = K.stationary_dual_descent(stationary, target_s, 200, lr=0.2, alpha0=alpha0, parameterisation=param)["alpha"]
        ax.plot(paths[param, alpha0], ls=ls, c=color, label=f"{param}, start {alpha0}")
ax.axhline(alpha_star, c="k", lw=1, ls="--", label=r"$\alpha^*$")
ax.set(yscale="log", xlabel="iteration", ylabel=r"$\alpha$", title="same fixed point, different paths")
ax.legend(fontsize=8)
plt.show()
within_1pct = {key: int(np.argmax(np.abs(path / alpha_star - 1) < 0.01)) for key, path in paths.items()}
first_step = {key: abs(path[1] - path[0]) for key, path in paths.items()}
print("final alphas:", {key: round(float(path[-1]), 6) for key, path in paths.items()}, " alpha* =", round(alpha_star, 6))
print("iterations to within 1% of alpha*:", within_1pct, "; first step from 5:", {k[0]: round(float(v), 3) for k, v in first_step.items() if k[1] == 5.0})
assert all(abs(path[-1] - alpha_star) < 1e-4 for path in paths.values())
assert all(np.all(np.abs(path[n:] / alpha_star - 1) < 0.01) for path, n in zip(paths.values(), within_1pct.values()))  # and stays there
assert 2 * within_1pct["alpha", 0.01] < within_1pct["log_alpha", 0.01]
assert first_step["log_alpha", 5.0] > 2 * first_step["alpha", 5.0]
assert abs(within_1pct["log_alpha", 5.0] - within_1pct["alpha", 5.0]) <= 0.1 * within_1pct["alpha", 5.0]

# %% [markdown]
# **Figure 3.6.** $\alpha$ under plain steps of $0.2$, in the $\alpha$ form (blue) and the log form (orange), from
# $0.01$ (solid) and $5$ (dotted). All four paths reach $\alpha^*$; from $0.01$ the $\alpha$ form gets there in less
# than half the iterations.
#
# ## Experiment 7: complementary slackness
#
# **Claim:** a target the greedy policy already satisfies ($\bar{\mathcal H} \le 0$ for discrete actions) makes the
# constraint inactive. The exact multipliers are 0, and dual descent drives $\alpha$ to 0, recovering ordinary RL.

# %%
inactive = K.solve_finite_horizon(mdp, horizon, target=-0.5)
inactive_hist, _ = K.dual_gradient_descent(mdp, horizon, target=-0.5, lr=0.5, steps=30)
stationary_inactive = K.stationary_dual_descent(stationary, -0.5, 60, lr=0.5, alpha0=1.0, parameterisation="alpha")
print("exact:", inactive.alphas, " after 30 dual steps:", inactive_hist[-1], " stationary:", stationary_inactive["alpha"][-1])
assert np.all(inactive.alphas == 0) and np.all(inactive_hist[-1] == 0) and stationary_inactive["alpha"][-1] == 0

# %% [markdown]
# ## Experiment 8: which targets can be reached
#
# **Discrete actions.** A common choice for discrete SAC is $\bar{\mathcal H} = 0.98 \log|A|$ (Christodoulou, "Soft
# Actor-Critic for Discrete Action Settings", 2019). That leaves 2% of slack (with $|A| = 2$, 0.014 nats). Chapter 2
# showed that, where episodes can end, more $\alpha$ can mean *less* entropy. On some MDPs, like the one below, no
# $\alpha$ we tried reaches $0.98\log|A|$. Where an episode can end, the soft-optimal policy at large $\alpha$ prefers
# states with more future entropy. If the target is above what any $\alpha$ reaches, the dual
# gradient never changes sign, and $\alpha$ grows without bound.
#
# **Claims.** On a two-action MDP with a terminal state, the soft-optimal policy's average entropy stays below
# $0.98\log 2$ at every $\alpha$ of a grid from $0.1$ to $10^6$, and `K.stationary_alpha_star`'s search finds no
# $\alpha$ that reaches it. So $0.98\log 2$ sends $\alpha$ past $10^3$ and still rising, while $0.5\log 2$
# settles on its target.

# %%
two_actions = T.random_mdp(10, 2, gamma=0.9, seed=1, branching=3, n_terminal=1)
steps = 300 if not QUICK else 200
high = K.stationary_dual_descent(two_actions, 0.98 * math.log(2), steps, lr=0.5)
half = K.stationary_dual_descent(two_actions, 0.5 * math.log(2), steps, lr=0.5)
alpha_scan = np.logspace(-1, 6, 43)
soft_optimal = [T.soft_policy_iteration(two_actions, a).pi for a in alpha_scan]
reachable = np.array([T.state_visitation(two_actions, pi, np.full(10, 0.1)) @ T.policy_entropy(pi) for pi in soft_optimal])
try:
    K.stationary_alpha_star(two_actions, 0.98 * math.log(2))
    search_failed = False
except ValueError:  # "no alpha up to 1e6 reaches the entropy target"
    search_failed = True
fig, ax = plt.subplots(1, 2, figsize=(10, 3.5))
ax[0].semilogy(high["alpha"], label=r"$0.98 \log 2$")
ax[0].semilogy(half["alpha"], label=r"$0.5 \log 2$")
ax[0].set(xlabel="iteration", title=r"$\alpha$")
ax[0].legend()
ax[1].plot(high["entropy"], label="entropy, 0.98 target")
ax[1].plot(half["entropy"], label="entropy, 0.5 target")
ax[1].axhline(0.98 * math.log(2), ls="--", c="C0", lw=1)
ax[1].axhline(0.5 * math.log(2), ls="--", c="C1", lw=1)
ax[1].axhline(reachable.max(), ls=":", c="k", lw=1, label=r"largest over $\alpha \in [0.1, 10^6]$")
ax[1].set(xlabel="iteration", title="the 0.98 target is never reached")
ax[1].legend()
plt.tight_layout()
plt.show()
print(f"largest average entropy over alpha in [0.1, 1e6]: {reachable.max():.4f} at alpha = {alpha_scan[reachable.argmax()]:.3g} "
      f"(0.98 log 2 = {0.98 * math.log(2):.4f}); the bisection's search for alpha* {'fails' if search_failed else 'succeeds'}")
print(f"final alpha: {high['alpha'][-1]:.3g} (0.98 target), {half['alpha'][-1]:.4f} (0.5 target)")
assert reachable.max() < 0.98 * math.log(2) and search_failed
assert high["alpha"][-1] > 1e3 and np.all(np.diff(high["alpha"][10:]) > 0) and abs(half["entropy"][-1] - 0.5 * math.log(2)) < 1e-6

# %% [markdown]
# **Figure 3.7.** Dual descent on the two-action MDP with a terminal state: $\alpha$ (left) and the average entropy
# (right), for two targets. The $0.5\log 2$ target is met; at $0.98\log 2$ the entropy stalls at the largest reachable
# value (dotted), and $\alpha$ keeps growing.
#
# **Continuous actions.** A Gaussian's entropy is unbounded above, but SAC's policy is a tanh-squashed Gaussian, whose
# actions live in $(-1, 1)^d$ in normalised units. Any density there has entropy at most the log-volume $d \log 2$ (the
# uniform density). The tanh-Gaussian's dimensions are independent, so it gets at most $d$ times the best
# one-dimensional value.
#
# **Claims.** The quadrature of `K.squashed_gaussian_entropy` agrees with a Monte Carlo estimate from
# `softac.distributions.squashed_sample`. The entropy per dimension peaks below $\log 2$, and runs from below $-1$
# (small $\sigma$) to above $-1$. So by continuity $\bar{\mathcal H} = -\dim(A)$ is reachable, and a target above the
# maximum is not, for any $\alpha$. In environment units every bound shifts by $\sum_i \log(\text{half-width}_i)$.

# %%
stds = np.logspace(-1.5, 1, 60)
fig, ax = plt.subplots(figsize=(7, 3.5))
for mean in (0.0, 1.0, 2.0):
    ax.semilogx(stds, [K.squashed_gaussian_entropy(mean, std) for std in stds], label=fr"$\mu$ = {mean}")
ax.axhline(math.log(2), c="k", ls="--", lw=1, label=r"$\log 2$ (uniform on $(-1, 1)$)")
ax.axhline(-1.0, c="k", ls=":", lw=1, label=r"target per dimension, $-1$")
ax.set(xlabel=r"$\sigma$ of the pre-tanh Gaussian", ylabel="entropy per dimension (nats)", ylim=(-3, 1), title="tanh-Gaussian entropy is bounded")
ax.legend(fontsize=8)
plt.show()
per_dim = [K.squashed_gaussian_entropy(0.0, std) for std in stds]
best = -minimize_scalar(lambda log_std: -K.squashed_gaussian_entropy(0.0, math.exp(log_std)), bounds=(-3.0, 2.0), method="bounded").fun
best_off_centre = max(K.squashed_gaussian_entropy(mean, std) for mean in (0.25, 0.5, 1.0, 2.0) for std in stds)
torch.manual_seed(0)
monte_carlo = {}
for std in (0.1, 0.5, 0.9, 3.0):
    _, log_pi = squashed_sample(torch.zeros(200_000, 1), torch.full((200_000, 1), math.log(std)), torch.ones(1), torch.zeros(1))
    monte_carlo[std] = (-log_pi.double().mean().item(), K.squashed_gaussian_entropy(0.0, std))
print(f"largest entropy per dimension {best:.4f} (mean 0; grid maximum at sigma = {stds[int(np.argmax(per_dim))]:.3f}), "
      f"{best_off_centre:.4f} off centre (log 2 = {math.log(2):.4f})")
print("Monte Carlo vs quadrature:", {s: tuple(round(v, 4) for v in pair) for s, pair in monte_carlo.items()})
assert all(abs(mc - quad) < 0.01 for mc, quad in monte_carlo.values())
assert -1.0 < best < math.log(2) and max(per_dim) <= best + 1e-12 and best_off_centre < best and min(per_dim) < -1.0
assert f"{best:.3f}" == "0.684", "update the bound quoted in the summary"

# %% [markdown]
# **Figure 3.8.** The entropy per dimension of a tanh-Gaussian against the $\sigma$ before the squash, for means $0$,
# $1$ and $2$. All stay below $\log 2$ (dashed); the mean-0 curve peaks at $0.684$ nats and crosses the target $-1$
# (dotted).
#
# ## Experiment 9: the temperature step under Adam
#
# Everything so far took plain gradient steps. SAC, and softac, run Adam on (log-temperature-loss), with
# $\lambda = 3\cdot10^{-4}$ and a minibatch of $B = 256$.
#
# **Claims**, all about Adam:
#
# (a) The summed loss and the mean loss give the same $\log\alpha$ after 1000 steps. Under plain gradient descent, the
# sum moves $\log\alpha$ exactly $B$ times as far. Both hold to float32 rounding. Each step rounds $\log\alpha$ once, by
# at most $u = 2^{-24}$ of its size, so 1000 steps can move the two runs at most $2 \cdot 1000\,u$ of it apart.
#
# (b) Take a gradient of mean $\mu$ and noise $\sigma$. The step is about $\lambda\,\mu/\sqrt{\mu^2+\sigma^2}$, at any
# scale of the gradient. So it is about $\lambda$ once $\mu \gg \sigma$, however large $\mu$ is.
#
# (c) Take the stationary MDP of experiment 4, with the entropy estimated from 256 sampled states and actions. From each
# of $\alpha_0 = 0.05$, $1$ and $5$, $\log\alpha$ first moves at nearly $\lambda$ per update. Adam's step is capped at
# about $\lambda$, as (b) shows, so reaching $\alpha^*$ takes at least $|\log(\alpha_0/\alpha^*)|/\lambda$ updates. Then
# $\log\alpha$ stays in a narrow band around $\log\alpha^*$, with the average entropy on target (the "noise around the
# target" regime). Plain gradient descent at the same $\lambda$, from $\alpha_0 = 5$, is still more than 0.3 away in
# $\log\alpha$ when Adam arrives.

# %%
torch.manual_seed(0)
batch = 256
stream = [0.5 * torch.randn(batch) - 0.3 for _ in range(1000)]  # log pi batches with entropy ~0.3 > H-bar = -1
moved = {}
for opt_name, opt_class in (("adam", torch.optim.Adam), ("sgd", torch.optim.SGD)):
    for reduction in ("mean", "sum"):
        log_alpha = torch.tensor(0.0, requires_grad=True)
        opt = opt_class([log_alpha], lr=3e-4)
        for log_pi in stream:
            loss = K.log_temperature_loss(log_alpha, log_pi, -1.0) * (batch if reduction == "sum" else 1)
            opt.zero_grad()
            loss.backward()
            opt.step()
        moved[opt_name, reduction] = log_alpha.item()
print("log alpha after 1000 steps:", {f"{o}, {r}": round(v, 6) for (o, r), v in moved.items()})
# float32 rounding: every step rounds log alpha once in each run, by at most u of its size (it moves one way, so its
# size is largest at the end); Adam's eps (1e-8) against sqrt(v_hat) ~ 1 adds ~1e-8 of each step, far less
rounding = 2 * len(stream) * 2.0**-24  # of |log alpha|: 1.2e-4
assert abs(moved["adam", "sum"] - moved["adam", "mean"]) <= rounding * abs(moved["adam", "mean"])
assert abs(moved["sgd", "sum"] / moved["sgd", "mean"] - batch) <= rounding * batch

# (b) Adam's mean step per update, for gradients mean + noise, on a vector of independent coordinates
ratios = np.logspace(-2, 2, 17)  # mu / sigma
adam_steps = {}
for scale in (1e-2, 1.0, 1e2):
    theta = torch.zeros(len(ratios), requires_grad=True)
    opt = torch.optim.Adam([theta], lr=3e-4)
    gen = torch.Generator().manual_seed(1)
    for k in range(3000):
        theta.grad = scale * (torch.as_tensor(ratios, dtype=torch.float32) + torch.randn(len(ratios), generator=gen))
        opt.step()
        if k == 999:
            start = theta.detach().clone()
    adam_steps[scale] = -(theta.detach() - start).numpy() / 2000 / 3e-4  # mean step over the last 2000 updates, in units of lr
approximation = ratios / np.sqrt(ratios**2 + 1)

# (c) the stationary MDP with minibatch entropy estimates, SAC's lr and batch (quick mode: 10x the lr, fewer updates)
lr_adam, n_updates = (3e-3, 2000) if QUICK else (3e-4, 15000)
minibatch = {(opt, a0): K.stationary_minibatch_descent(stationary, target_s, n_updates, lr=lr_adam, alpha0=a0, optimizer=opt)
             for opt, a0 in (("adam", 0.05), ("adam", 1.0), ("adam", 5.0), ("sgd", 5.0))}
fig, ax = plt.subplots(1, 3, figsize=(15, 3.5))
for scale, steps_ in adam_steps.items():
    ax[0].semilogx(ratios, steps_, "o", ms=4, label=f"Adam, gradient scale {scale:g} (the three coincide)")
ax[0].semilogx(ratios, approximation, "k-", lw=1, label=r"$\mu/\sqrt{\mu^2+\sigma^2}$")
ax[0].set(xlabel=r"$\mu / \sigma$ of the gradient", ylabel=r"mean step / $\lambda$", title="Adam: step ~ lr, not ~ gradient")
ax[0].legend(fontsize=7)
for (opt, a0), log in minibatch.items():
    ax[1].plot(log["alpha"], label=f"{opt}, start {a0}")
    ax[2].plot(np.convolve(log["entropy_estimate"], np.ones(100) / 100, mode="valid"), label=f"{opt}, start {a0}")
ax[1].axhline(alpha_star, c="k", ls="--", lw=1, label=r"$\alpha^*$")
ax[1].set(yscale="log", xlabel="update", title=fr"$\alpha$, lr {lr_adam:g}, batch 256")
ax[1].legend(fontsize=7)
ax[2].axhline(target_s, c="k", ls="--", lw=1)
ax[2].set(xlabel="update", title="batch entropy estimate (running mean of 100)")
plt.tight_layout()
plt.show()

summary = {}
for (opt, a0), log in minibatch.items():
    error = np.log(log["alpha"]) - math.log(alpha_star)
    bound = abs(math.log(a0 / alpha_star)) / lr_adam
    early = int(bound / 4)  # the first quarter of the shortest possible approach
    tail = slice(-n_updates // 4, None)
    summary[opt, a0] = dict(early_rate=abs(error[early] - error[0]) / early / lr_adam, bound=bound, path=np.abs(error),
                            reached=int(np.argmax(np.abs(error) < 0.05)) if (np.abs(error) < 0.05).any() else None,
                            tail_mean=error[tail].mean(), tail_std=error[tail].std(), tail_entropy=log["entropy"][tail].mean())
    print(f"{opt} from {a0}: early |d log alpha| per update {summary[opt, a0]['early_rate']:.2f} lr; within 5% of alpha* after "
          f"{summary[opt, a0]['reached']} updates (at least {summary[opt, a0]['bound']:.0f} at lr per update); last quarter: "
          f"log(alpha/alpha*) {summary[opt, a0]['tail_mean']:+.4f} +- {summary[opt, a0]['tail_std']:.4f}, entropy {summary[opt, a0]['tail_entropy']:.4f}")
assert all(np.all((0.95 < steps_[ratios >= 10]) & (steps_[ratios >= 10] < 1.001)) for steps_ in adam_steps.values())
assert all(np.abs(steps_ - approximation).max() < 0.1 for steps_ in adam_steps.values())
# the gradient's scale does not matter: 1e-3 bounds float32 rounding of theta (|theta| < 1), 2 u |theta| a step over the
# 2000 steps measured, in units of their 2000 lr: 2 u / lr = 4e-4; eps = 1e-8 against sqrt(v_hat) >= 1e-2 adds 1e-6
assert np.abs(adam_steps[1e-2] - adam_steps[1e2]).max() < 1e-3
for a0 in (0.05, 1.0, 5.0):
    s = summary["adam", a0]
    assert 0.8 < s["early_rate"] < 1.01 and s["reached"] >= s["bound"] / 1.01
    assert abs(s["tail_mean"]) < 0.02 and s["tail_std"] < 0.02 and abs(s["tail_entropy"] - target_s) < 0.01
assert summary["sgd", 5.0]["path"][summary["adam", 5.0]["reached"]] > 0.3  # plain steps: still far when Adam arrives
least_updates_from_5 = abs(math.log(5.0 / alpha_star)) / 3e-4  # at SAC's lr, quoted below
print(f"from alpha0 = 5 at lr 3e-4, Adam needs at least {least_updates_from_5:.0f} updates")
assert round(least_updates_from_5, -2) == 7800

# %% [markdown]
# **Figure 3.9.** Left: Adam's mean step, in units of $\lambda$, against the gradient's $\mu/\sigma$; all three gradient
# scales fall on $\mu/\sqrt{\mu^2+\sigma^2}$. Middle and right: $\alpha$ and the batch entropy on the stationary MDP;
# Adam reaches $\alpha^*$ from every start, while plain steps from $5$ lag behind.
#
# **Reading.** Under Adam the temperature does not follow (log-temperature-step). Far from the target it moves at a
# fixed rate, about $\lambda$ in $\log\alpha$ per update. So reaching $\alpha^*$ takes at least
# $|\log(\alpha_0/\alpha^*)|/\lambda$ updates: about 7,800 from $\alpha_0 = 5$ at $\lambda = 3\cdot10^{-4}$. The size of
# the entropy gap does not speed it up. Near the target the minibatch noise dominates the mean gradient, and the step
# shrinks with the gap: there the behaviour is a noisy equilibrium around $\alpha^*$.
#
# Whether the gradient's scale matters is a question about the optimiser. Under plain gradient descent the step is
# $\lambda(\mathcal H - \bar{\mathcal H})$, and a sum over the batch multiplies it by $B$. Under Adam neither the scale
# nor the sum changes anything. The MDP here has an exact critic and policy; in SAC both are learned and lag behind
# $\alpha$.
#
# ## Experiment 10: what the Pendulum runs show
#
# Chapter 4 trains SAC on Pendulum-v1 for 15k steps with five seeds, all from $\alpha_0 = 1$, and records $\alpha$ at
# every evaluation, every 1000 steps. Updates start after a random phase of 5,000 steps (`SACConfig.random_steps`), so
# 15k steps give 10k updates. Where the runs come from is in the Reproducibility notes.
#
# **Claims, computed from those runs.** On every seed, $\alpha$ falls at every evaluation after the random phase. Over
# the first 1000 updates, $\log\alpha$ falls at 0.9 to 1.0 times the learning rate per update. Over the last 3000
# updates the rate has slowed to less than half of that. $\log\alpha$ is still falling over the last 1000 updates, at
# more than 0.05 times the learning rate, so no run has settled by 15k steps.
#
# *Why these rates.* One learning rate per update is Adam's cap (experiment 9). It is reached while every minibatch
# gradient has the same sign and a steady size, as early on, when the entropy is well above its target. Under Adam, a
# step below the cap means the gradient is no longer steady. Either the minibatch gaps disagree, or the gap has shrunk
# while $\sqrt{\hat v_k}$, averaged over about 1000 updates, still remembers larger early gradients.

# %%
plan = load_plan()
rows = plan.rows("ch04-pendulum-15k")
if rows:
    run_config = {json.dumps(item.run.overrides) for item in plan.items_of("ch04-pendulum-15k")}
    assert run_config == {"{}"}, "experiment 10 assumes the runs use SACConfig() unchanged"
    config = SACConfig()
    fig, ax = plt.subplots(figsize=(7, 3.5))
    rates, rates_end = {}, {}
    for seed in sorted({int(row["seed"]) for row in rows}):
        mine = sorted((int(row["step"]), float(row["alpha"])) for row in rows if int(row["seed"]) == seed)
        updates = np.maximum(np.array([step for step, _ in mine]) - config.random_steps, 0) * config.updates_per_step
        first = np.flatnonzero(updates > 0)[0] - 1  # the last evaluation before learning starts: alpha0
        updates, log_alpha = updates[first:], np.log([alpha for _, alpha in mine[first:]])
        ax.plot(updates, log_alpha, "o-", ms=3, label=f"seed {seed}")
        rates[seed] = -np.diff(log_alpha) / np.diff(updates) / config.lr  # per interval, in units of lr
        rates_end[seed] = log_alpha[-1]
    ax.plot([0, updates.max()], [log_alpha[0], log_alpha[0] - config.lr * updates.max()], "k--", lw=1, label=r"Adam's cap: $-\lambda$ per update")
    ax.set(xlabel="update", ylabel=r"$\log\alpha$", title=r"Pendulum: $\log\alpha$ after the random phase")
    ax.legend(fontsize=8)
    plt.show()
    print("-d log alpha / d update over each 1000-step interval, in units of lr:")
    for seed, rate in rates.items():
        print(f"  seed {seed}: {np.round(rate, 2)}; alpha at the end {np.exp(rates_end[seed]):.3f}")
    assert all(np.all(rate > 0) and 0.9 < rate[0] <= 1.0 and rate[-3:].mean() < 0.5 * rate[0] and rate[-1] > 0.05
               for rate in rates.values()), \
        "the Pendulum data no longer show what experiment 10 says: update its text"
else:
    print("no Pendulum results yet: run softac runs work --only ch04-pendulum-15k")

# %% [markdown]
# **Figure 3.10.** $\log\alpha$ in chapter 4's five Pendulum runs after the random phase, against Adam's cap of
# $-\lambda$ per update (dashed). The runs follow the cap at first, then slow down, and are still falling at 10k
# updates.
#
# **Reading.** In 10k updates Adam can move $\log\alpha$ by at most about $10^4\lambda = 3$, so from $\alpha_0 = 1$ no
# run can get below about $e^{-3} \approx 0.05$. The recorded runs start at the cap, then slow down, as experiment 9's
# runs do when they near $\alpha^*$. But they are still falling at the end, and under Adam a slower step need not mean
# a nearer target (*Why these rates*, above). These data therefore show an approach that may be ending, not noise
# around a target. Nor do they show anything about independence from the start, since every run starts at 1.
# Experiment 9 shows both, but on a finite MDP with an exact critic and policy. Whether SAC's $\alpha$ settles on
# Pendulum needs longer runs than chapter 4's.
#
# ## What we learned
#
# * **The temperature is the Lagrange multiplier of an entropy constraint.** The dual is
#   $g(\alpha) = \mathbb{E}[r - \alpha\log\pi^*_\alpha] - \alpha\bar{\mathcal H}$, and its slope is the entropy gap. The
#   SAC paper's expression for $\alpha^*$ leaves out $\mathbb{E}[r]$ and has a different minimiser. On the bandit of
#   experiment 1 it is 0.255 against the dual's 0.483, and $g$ at 0.483 equals the brute-force constrained maximum
#   (to $10^{-3}$).
# * **On finite-horizon MDPs, dual descent finds the exact multipliers.** The multipliers from bisection sweeps meet
#   every constraint and minimise $g$ against perturbations. Dual gradient descent reaches them, to $10^{-6}$ here.
#   `tests/test_temperature.py` checks the descent on nine random MDPs and the perturbations on three. The zero
#   duality gap is a certificate of optimality given feasibility, not an independent measurement. The independent
#   one is the occupancy-measure program, solved without soft DP: its optimum is $g(\alpha^*)$ (one MDP here, three in
#   the tests).
# * **With plain gradient steps, stability is a matter of step size.** Truncated dual descent converges to the exact
#   stationary $\alpha^*$ from starts on both sides. It overshoots once $\kappa = \lambda\,\mathcal H' > 1$ and is
#   unstable once $\kappa > 2$, in the $\alpha$ form and in the log form.
# * **Under Adam, $\log\alpha$ moves about $\lambda$ per update while its gradient is steady, whatever the gap's
#   size.** The loss's scale (sum or mean) does not matter. A slower step means the gradient is no longer steady, not
#   necessarily that $\alpha$ is near $\alpha^*$. With minibatch noise the temperature ends in a narrow band around
#   $\alpha^*$ (experiment 9, with an exact critic and policy). Not shown: whether SAC's $\alpha$ settles on Pendulum
#   (the recorded runs end still falling), and how a learned, lagging critic changes the picture.
# * **An unreachable target is not a tuning problem but a bug: $\alpha$ diverges.** For continuous actions, $-\dim(A)$
#   lies well inside what a tanh-Gaussian reaches. That is up to $0.684\,d$ nats in normalised units, below the box's
#   $d\log 2$.
#
# ## Exercises
#
# In `exercises/ch03_temperature.py`: `temperature_loss` (log-alpha form), `dual_step`, `alpha_by_bisection`.
# Grade them with `softac grade ch03`.
#
# ## Reproducibility notes
#
# **Everything but experiment 10 is computed when the notebook runs**, with fixed seeds, in float64. The exceptions use
# torch tensors of its default dtype: experiment 8's Monte Carlo check and experiment 9(a)-(b) run in float32.
# Experiment 9(c)'s Adam steps a float64 $\log\alpha$. Quick mode (`SOFTAC_QUICK=1`, as the tests run it)
# makes the grids and runs smaller: experiment 1's grid of the simplex has a spacing of 1/1,000 instead of 1/2,000,
# experiment 2's dual descent takes 300 steps instead of 800, experiment 8's runs 200 instead of 300, and experiment
# 9(c) takes 2,000 updates at ten times SAC's learning rate instead of 15,000 at SAC's own. Every claim's assert runs
# in both modes.
#
# **Experiment 10 reads committed runs.** They are the run plan's experiment `ch04-pendulum-15k` (`book/runs.toml`):
# chapter 4's five Pendulum-v1 seeds with `SACConfig()`, 15k steps each, evaluated every 1,000 steps. The cell reads
# them through `softac.lab.runs` from `book/results/pendulum/` and trains nothing; chapter 4's Reproducibility notes
# say which update and which machine made them. The cell checks that the run plan gives these runs no overrides of
# `SACConfig()`, and takes from today's `SACConfig()` the learning rate, the random phase and the updates per step
# that turn evaluation steps into updates.
