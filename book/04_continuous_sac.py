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
# # Chapter 4. Continuous SAC
#
# This chapter turns the exact tabular steps of chapters 2 and 3 into Soft Actor-Critic for continuous actions, as in
# "Soft Actor-Critic Algorithms and Applications" (Haarnoja et al., 2018). It builds the algorithm from four parts (twin
# soft Q-networks, a tanh-squashed Gaussian actor, slow target critics and a learned temperature), shows the `softac`
# code beside each equation, and checks the parts one by one before training SAC on Pendulum.
#
# ## The idea
#
# Chapter 2 alternated two exact steps on a table: evaluate the policy's soft Q-function, then make the policy the
# Boltzmann distribution of that Q. With continuous states and actions neither step can be done exactly. SAC does each
# approximately, with one gradient step at a time:
#
# * **Soft policy evaluation.** A *critic* network $Q_\theta(s, a)$ regresses onto a one-sample soft Bellman backup.
# * **Soft policy improvement.** An *actor* network $\pi_\phi$ moves towards $\exp(Q/\alpha)$.
# * **The temperature.** $\alpha$ takes one step of chapter 3's dual descent.
#
# The data come from a replay buffer $\mathcal D$ of past transitions $(s, a, r, s', d)$, where $d = 1$ marks a
# transition into a terminal state. The buffer holds transitions from older policies, so every step is off-policy.
# Two more pieces keep the critics honest and steady: a
# second critic counters overestimation, and slowly moving copies of both critics give the regression a target that
# does not jump with every step.
#
# ## From tables to networks
#
# The actor outputs a distribution over the *normalised action* $\tilde a \in (-1, 1)^{\dim A}$; its density is
# $\pi_\phi(\tilde a \mid s)$. The environment receives $a = c + h \odot \tilde a$, where $c$ and $h$ are the centre
# and half-width of the action box $[\text{low}, \text{high}]$. The critics take the environment's action. (Why $\log\pi$
# is measured on $\tilde a$ and not on $a$ is the subject of "Which units", below.)
#
# **Soft policy evaluation** regresses each critic $Q_{\theta_j}$ ($j = 1, 2$) onto a one-sample estimate of chapter 2's
# soft Bellman backup. The estimate uses *target critics* $Q_{\bar\theta_j}$, slowly moving copies of the two critics
# (eq. (polyak) below):
#
# $$ \begin{aligned} y &= r + \gamma (1 - d) \Big( \min_{j=1,2} Q_{\bar\theta_j}(s', a')
# \\ &\qquad {}- \alpha \log \pi_\phi(\tilde a' \mid s') \Big),
# \\ \tilde a' &\sim \pi_\phi(\cdot \mid s'),\ a' = c + h \odot \tilde a', \end{aligned} \tag{soft-q-target} $$
#
# $$ \begin{aligned} &J_Q(\theta_j) =
# \\ &\quad \mathbb{E}_{(s,a,r,s',d) \sim \mathcal{D}}\Big[\tfrac12 \big(Q_{\theta_j}(s, a) - y\big)^2\Big]. \end{aligned} \tag{soft-q-loss} $$
#
# Three details are easy to get wrong:
#
# * $d$ is *termination*, not the end of an episode. A time limit cuts an episode that still has a future, so a
#   truncated transition keeps its $\gamma \min Q$ term.
# * The entropy term sits inside the $(1-d)$ mask. A terminal state takes no further actions, so it has no entropy to
#   collect (chapter 2's terminal states were worth exactly 0).
# * $a'$ comes from the *current* policy. SAC has target critics but no target policy.
#
# **Soft policy improvement** in chapter 2 set $\pi \propto \exp(Q/\alpha)$. For a Q-network that distribution has no
# closed form, and a squashed Gaussian cannot represent it exactly. So SAC minimises the KL divergence to it instead.
# With $a = c + h \odot \tilde a$ and $Z(s) = \int \exp(Q(s, a)/\alpha)\, d\tilde a$ the normalising constant,
# $\mathrm{KL}\big(\pi_\phi \,\|\, e^{Q/\alpha}/Z\big) = \mathbb E_{\tilde a \sim \pi_\phi}[\log\pi_\phi(\tilde a \mid s) - Q(s, a)/\alpha] + \log Z(s)$.
# This direction of the KL needs only samples from $\pi_\phi$ and values of $Q$. The other direction would need samples
# from $e^{Q/\alpha}/Z$, which we cannot draw.
#
# The sample is a differentiable function of noise (chapter 1's reparameterisation trick). The actor's network gives a
# mean $\mu_\phi(s)$ and a standard deviation $\sigma_\phi(s)$, and
# $\tilde a_\phi(\varepsilon; s) = \tanh(\mu_\phi(s) + \sigma_\phi(s) \odot \varepsilon)$ with
# $\varepsilon \sim \mathcal N(0, I)$; the environment's action is $a_\phi(\varepsilon; s) = c + h \odot \tilde a_\phi(\varepsilon; s)$.
# Multiply the KL by $\alpha$, drop the constant $\alpha \log Z$, and write the twin critics' minimum for $Q$:
#
# $$ \begin{aligned} &J_\pi(\phi) =
# \\ &\quad \mathbb{E}_{s \sim \mathcal{D},\, \varepsilon \sim \mathcal{N}(0, I)}\Big[\alpha \log \pi_\phi(\tilde a_\phi(\varepsilon; s) \mid s)
# \\ &\qquad {}- \min_{j} Q_{\theta_j}(s, a_\phi(\varepsilon; s))\Big]. \end{aligned} \tag{policy-loss} $$
#
# The gradient of $J_\pi$ then flows through the action into the actor.
#
# ## The networks
#
# The actor is a network with two hidden layers of 256 ReLU units. Its last layer has $2\dim(A)$ outputs: the mean
# $\mu_\phi(s)$ and the log standard deviation $\log\sigma_\phi(s)$, both functions of the state. The log standard
# deviation is clamped to $[-20, 2]$, so $\sigma$ stays between $2 \cdot 10^{-9}$ and $7.4$ and $e^{\log\sigma}$ and
# $1/\sigma$ stay finite. Each critic has the same hidden layers, takes $[s, a]$ and returns one number. The two critics
# are one *ensemble* of $E = 2$ members, so a batch of $B$ transitions gives Q-values of shape $(E, B)$.
#
# While training, the agent acts with a sample, $a = c + h \odot \tanh(\mu_\phi(s) + \sigma_\phi(s) \odot \varepsilon)$.
# Evaluation uses the mean instead, $a = c + h \odot \tanh \mu_\phi(s)$; an episode played that way is a *deterministic
# episode*.
#
# ## The tanh-squashed Gaussian
#
# A Gaussian has unbounded support; actions do not. So SAC samples $u \sim \mathcal{N}(\mu, \sigma^2)$, squashes it into
# the normalised box, $\tilde a = \tanh(u) \in (-1, 1)^{\dim A}$, and rescales to the environment's box,
# $a = c + h \odot \tilde a$. For an invertible map the change of variables gives
# $\log p(\tilde a) = \log \mathcal N(u) - \log |\det \partial \tilde a / \partial u|$. The Jacobian of $\tanh$ is
# diagonal with entries $1 - \tanh^2 u_i$, so
#
# $$ \begin{aligned} &\log \pi(\tilde a \mid s) = \log \mathcal{N}(u; \mu, \sigma^2)
# \\ &\quad {}- \sum_i \log\big(1 - \tanh^2 u_i\big). \end{aligned} \tag{tanh-log-prob} $$
#
# The rescale has its own Jacobian, $\operatorname{diag}(h)$, so the density of the environment's action is
#
# $$ \log \pi_{\text{env}}(a \mid s) = \log \pi(\tilde a \mid s) - \sum_i \log h_i. \tag{env-unit-log-prob} $$
#
# Figure 4.1 shows what the squash does to a wide Gaussian: the mass beyond $|u| \approx 2$ piles up near the box's
# edges, and eq. (tanh-log-prob) describes the result exactly. (softac's docstrings write the normalised action
# $\tilde a$ as `y`; in this book $y$ is the critic target.)

# %%
import json
import math
import platform
import tempfile
import time
from pathlib import Path

import matplotlib.pyplot as plt
import numpy as np
import torch
from IPython.display import Markdown, display
from scipy.special import ndtr
from torch.distributions import AffineTransform, Normal, TanhTransform, TransformedDistribution

from bookhelpers.ch04 import (actor_gradient_check, config_table, plot_update_flow, sigma_for_entropy,
                              tanh_gaussian_density, tanh_gaussian_entropy)
from softac import distributions, quick_mode
from softac.buffer import Batch
from softac.envs import make_env
from softac.lab import runs, stats
from softac.lab.show import source
from softac.plotting import plot_learning_curves, read_csv
from softac.sac import SAC, SACConfig, polyak_update
from softac.train import train

QUICK = quick_mode()

mu, sigma, n_samples = 0.5, 1.5, 200_000
u_line = np.linspace(-12, 12, 200_001)  # a fine grid in u; its image under tanh is a grid in y that reaches the edges
y_line = np.tanh(u_line)
keep = np.abs(y_line) < 1  # where float64's tanh has not yet rounded to +-1
u_line, y_line = u_line[keep], y_line[keep]
log_gaussian = -0.5 * ((u_line - mu) / sigma) ** 2 - math.log(sigma) - 0.5 * math.log(2 * math.pi)
density_y = np.exp(log_gaussian - distributions.log_one_minus_tanh_sq(torch.as_tensor(u_line)).numpy())  # (tanh-log-prob)
torch.manual_seed(0)
samples, _ = distributions.squashed_sample(torch.full((n_samples, 1), mu, dtype=torch.float64),
                                           torch.full((n_samples, 1), math.log(sigma), dtype=torch.float64),
                                           torch.ones(1, dtype=torch.float64), torch.zeros(1, dtype=torch.float64))
edges = np.linspace(-1, 1, 101)
counts, _ = np.histogram(samples.numpy().ravel(), edges)
# each bin's probability from the Gaussian's CDF at atanh of its edges: an independent computation
expected = n_samples * np.diff(ndtr((np.arctanh(np.clip(edges, -1 + 1e-15, 1 - 1e-15)) - mu) / sigma))
z_scores = (counts - expected) / np.sqrt(expected)

fig, ax = plt.subplots(1, 2, figsize=(11, 3.2))
ax[0].plot(u_line, np.exp(log_gaussian))
ax[0].set(xlim=(-5, 6), xlabel="u", ylabel="density", title=rf"$u \sim \mathcal{{N}}({mu}, {sigma}^2)$")
ax[1].hist(samples.numpy().ravel(), edges, density=True, alpha=0.4, label=f"{n_samples:,} samples of tanh(u)")
ax[1].plot(y_line, density_y, label="eq. (tanh-log-prob)")
ax[1].set(xlabel=r"$\tilde a = \tanh(u)$", title="after the squash")
ax[1].legend(fontsize=8)
plt.tight_layout()
plt.show()
total = np.trapezoid(density_y, y_line)
print(f"integral of eq. (tanh-log-prob)'s density over (-1, 1): {total:.6f}; "
      f"largest |z| of the 100 bins against the CDF: {np.abs(z_scores).max():.1f}")
assert abs(total - 1) < 1e-5  # it is a density
assert np.abs(z_scores).max() < 5  # the samples follow it (a 5-sigma bound over 100 bins)

# %% [markdown]
# **Figure 4.1.** A Gaussian in $u$ (left) and the distribution of $\tilde a = \tanh u$ (right): the histogram of
# samples and the density of eq. (tanh-log-prob) agree, and the density integrates to 1.
#
# One more detail matters in code. In float32, $\tanh(u)$ rounds to exactly $\pm 1$ once $|u| \gtrsim 9$, and then
# $\log(1 - \tanh^2 u) = \log 0 = -\infty$. The way out is to never form $\tanh u$. Write
# $1 - \tanh^2 u = \operatorname{sech}^2 u = 4/(e^u + e^{-u})^2$ and factor out the larger exponential,
# $e^u + e^{-u} = e^u (1 + e^{-2u})$. With $\operatorname{softplus}(x) = \log(1 + e^x)$,
#
# $$ \begin{aligned} &\log(1 - \tanh^2 u) =
# \\ &\quad 2\big(\log 2 - u - \operatorname{softplus}(-2u)\big), \end{aligned} \tag{tanh-correction} $$
#
# which is exact and finite for every $u$. It is the form that Spinning Up's SAC uses, and what `torch.distributions`'
# `TanhTransform` computes for its log-Jacobian. Stable-Baselines3 writes $\log(1 - \tanh^2 u + 10^{-6})$ instead, and
# CleanRL the same with $h_i$ inside the logarithm. That is finite, but never below $\log 10^{-6} = -13.8$ per
# dimension, so it is wrong exactly where actions saturate (Experiment 1 shows both). This is softac's version:

# %%
source(distributions.log_one_minus_tanh_sq)

# %% [markdown]
# ## Why two critics, and why target networks
#
# The actor climbs $Q$. Wherever $Q$ overestimates, the actor goes there, and the target carries the error into other
# states. Taking the minimum of two independently initialised critics counters this upward bias. The idea is *clipped
# double-Q learning*, from TD3 (Fujimoto et al. 2018, "Addressing Function Approximation Error in Actor-Critic
# Methods"), a deterministic-actor method that chapter 6 runs beside SAC. SAC applies the minimum in both places: the
# target uses $\min_j Q_{\bar\theta_j}$, and the actor climbs $\min_j Q_{\theta_j}$ in eq. (policy-loss). TD3's actor
# climbs $Q_1$ alone. Experiment 2 measures what each rule leaves of the bias.
#
# The target critics $\bar\theta$ follow the online ones slowly,
#
# $$ \bar\theta \leftarrow (1 - \tau)\,\bar\theta + \tau\, \theta, \quad \tau = 0.005, \tag{polyak} $$
#
# so the regression target moves only $\tau$ of the way towards the online critics at each step.
#
# ## The learned temperature
#
# The temperature is chapter 3's stationary dual descent, with $\log\pi$ the normalised density of eq. (tanh-log-prob).
# Its target entropy is $\bar{\mathcal H} = -\dim(A)$, the SAC paper's choice (its Table 1). Each update takes one
# Adam step on chapter 3's loss in $\log\alpha$, a batch mean, repeated here under the same label:
#
# $$ \begin{aligned} &J(\log\alpha) =
# \\ &\quad \mathbb{E}_{s\sim\mathcal{D},\, \tilde a\sim\pi_\phi(\cdot \mid s)}\big[-\log\alpha\,(\log\pi_\phi(\tilde a \mid s)
# \\ &\qquad {}+ \bar{\mathcal H})\big]. \end{aligned} \tag{log-temperature-loss} $$
#
# Entropy below the target raises $\alpha$, and entropy above it lowers $\alpha$. Chapter 3 showed that under Adam
# $\log\alpha$ moves by about the learning rate per update while the gradient keeps its sign. (The paper writes the
# loss with $\alpha$ in place of $\log\alpha$; the two gradients differ by the positive factor $\alpha$, so they have
# the same sign and the same fixed point.)
#
# What does $-\dim(A)$ ask for? It is $-1$ nat per action dimension. In one dimension, a Gaussian of entropy $-1$ has
# $\sigma = e^{-1}/\sqrt{2\pi e} \approx 0.09$: about 95% of the actions within $\pm 0.18$ of the mean, in a box of
# half-width 1. So the target asks for a policy that is nearly deterministic but keeps some spread. Figure 4.2 draws it.

# %%
entropies = [0.0, -1.0, -3.0]
spread = {H: sigma_for_entropy(H) for H in entropies}  # the sigma of u at which tanh(N(0, sigma^2)) has entropy H
a_grid = np.linspace(-0.999, 0.999, 4001)
fig, ax = plt.subplots(figsize=(7, 3))
for H, s in spread.items():
    ax.plot(a_grid, tanh_gaussian_density(a_grid, s), label=rf"entropy {H:+.0f} nat ($\sigma$ = {s:.3f})")
ax.set(xlabel=r"normalised action $\tilde a$", ylabel="density", yscale="log", ylim=(1e-2, 60),
       title="a one-dimensional tanh-Gaussian policy at three entropies (mean 0)")
ax.legend(fontsize=8)
plt.tight_layout()
plt.show()
gaussian_sigma = math.exp(-1 - 0.5 * math.log(2 * math.pi * math.e))  # a plain Gaussian of entropy -1
print({H: round(s, 4) for H, s in spread.items()}, f"| a plain Gaussian of entropy -1: sigma {gaussian_sigma:.4f}")
assert all(abs(tanh_gaussian_entropy(s) - H) < 1e-6 for H, s in spread.items())
assert abs(gaussian_sigma - 0.09) < 0.005 and abs(spread[-1.0] - 0.09) < 0.005  # "sigma ~ 0.09", with or without tanh

# %% [markdown]
# **Figure 4.2.** The density of $\tilde a = \tanh u$, $u \sim \mathcal N(0, \sigma^2)$, at the entropies $0$, $-1$
# (the target for one action dimension) and $-3$ nats, on a log scale. Each nat less narrows the policy by a factor
# of about $e$.
#
# ## The algorithm
#
# | **Algorithm 4.1.** Soft Actor-Critic (the settings are `SACConfig()`'s) |
# |:---|
# | Initialise the actor $\phi$, the critics $\theta_1, \theta_2$, the targets $\bar\theta_j \leftarrow \theta_j$ and $\log\alpha = 0$. Empty the replay buffer $\mathcal D$. |
# | **for** each environment step $t = 1, 2, \ldots$ **do** |
# | &emsp; **act:** $a$ uniform over the box while $t \le 5000$, else $a = c + h \odot \tilde a$ with $\tilde a \sim \pi_\phi(\cdot \mid s)$; step the environment |
# | &emsp; **store** $(s, a, r, s', \text{terminated}, \text{truncated})$ in $\mathcal D$; reset the environment if the episode ended |
# | &emsp; **if** $t > 5000$, **learn** on a minibatch of 256 transitions drawn from $\mathcal D$: |
# | &emsp;&emsp; 1. compute the critic targets $y$, with no gradient: eq. (soft-q-target) |
# | &emsp;&emsp; 2. take an Adam step on $J_Q(\theta_j)$ for $j = 1, 2$: eq. (soft-q-loss) |
# | &emsp;&emsp; 3. take an Adam step on $J_\pi(\phi)$, through the updated critics: eq. (policy-loss) |
# | &emsp;&emsp; 4. take an Adam step on $J(\log\alpha)$, with the $\log\pi$ of step 3's sample: eq. (log-temperature-loss) |
# | &emsp;&emsp; 5. move the targets, $\bar\theta_j \leftarrow (1-\tau)\bar\theta_j + \tau\theta_j$: eq. (polyak) |
# | **end for** |
#
# The buffer stores two flags. The target's $d$ is the first, `terminated`. The second, `truncated`, marks where a time
# limit cut an episode; the target never reads it, and keeping it apart stops the two kinds of ending from being merged.
# Figure 4.3 draws where each quantity of one learning step comes from.

# %%
fig, ax = plt.subplots(figsize=(11, 4.2))
plot_update_flow(ax)
plt.show()

# %% [markdown]
# **Figure 4.3.** One learning step of Algorithm 4.1. The actor runs twice: on $s'$ for the critic target, and on $s$
# for its own loss and the temperature's. The target critics enter only the target, and Polyak averaging moves them
# after the three gradient steps.
#
# ## Which units: SAC measures $\log\pi$ in normalised units
#
# The two densities of eq. (tanh-log-prob) and eq. (env-unit-log-prob) differ by a constant. Entropy is
# $\mathcal H = -\mathbb E[\log\pi]$, so the two entropies and the two entropy bonuses differ by constants too:
#
# $$ \mathcal H_{\text{env}} = \mathcal H + \sum_i \log h_i, \qquad -\alpha\log\pi_{\text{env}} = -\alpha\log\pi + \alpha \sum_i \log h_i. $$
#
# The constant contains no parameter, so at a fixed $\alpha$ it changes no gradient of the actor. It changes two other
# things. First, the temperature: eq. (log-temperature-loss) compares the entropy with its target, so a shifted
# entropy moves $\alpha$. Second, the critic target: its entropy bonus gains $\alpha \sum_i \log h_i$ at every step.
#
# The `softac` code uses eq. (tanh-log-prob), the density of $\tilde a$, everywhere in the algorithm: in the critic
# target, the actor loss and the temperature loss. The reason is the target entropy. The SAC paper's $-\dim(A)$ was
# set for actions in $[-1, 1]^{\dim A}$, where its code (softlearning, the authors' library) squashes them. Measured in
# environment units, the same target would mean a different entropy on every box:
#
# * **HalfCheetah, Hopper, Walker2d and Ant** have the box $[-1, 1]^{\dim A}$. There $h_i = 1$, $\log 1 = 0$, and the two
#   units agree exactly.
# * **Humanoid-v5** has 17 actions in $[-0.4, 0.4]$, so $\sum_i \log h_i = 17 \log 0.4 = -15.58$. A target of $-17$ in
#   environment units asks for $\mathcal H = -17 + 15.58 = -1.42$ in normalised units: about a twelfth as far below
#   zero as intended. Worse, the bonus $-\alpha\log\pi_{\text{env}}$ carries $-15.58\,\alpha$ every step. On a task that
#   ends when the robot falls, a per-step penalty rewards falling early.
# * **Pendulum** has one action in $[-2, 2]$. The shift is $\log 2 = 0.69$ per step, the other way: a constant bonus of
#   $0.69\,\alpha$.
#
# Eq. (env-unit-log-prob) stays available for analysis as `softac.distributions.log_prob_in_env_units`. Other
# libraries' choices are listed in the Reproducibility notes. **Claims:** the four $[-1, 1]$ robots have
# $\sum_i \log h_i = 0$; Humanoid-v5's box gives $17 \log 0.4 = -15.58$, and Pendulum's $\log 2$. The cell reads the
# shifts from the environments' own action spaces.

# %%
shift = {}
for env_id in ["HalfCheetah-v5", "Hopper-v5", "Walker2d-v5", "Ant-v5", "Humanoid-v5", "Pendulum-v1"]:
    space = make_env(env_id).action_space
    half_width = torch.as_tensor((space.high - space.low) / 2, dtype=torch.float64)
    shift[env_id] = torch.log(half_width).sum().item()  # log pi_env - log pi = -shift  (eq. env-unit-log-prob)
    target = -space.shape[0]
    print(f"{env_id:>15}: dim(A) = {space.shape[0]:2d}, box [{space.low.min():.1f}, {space.high.max():.1f}], "
          f"sum log(half-width) = {shift[env_id]:+7.3f}; an environment-unit target {target} asks for a normalised "
          f"entropy of {target - shift[env_id]:+.2f} and adds {shift[env_id]:+.2f} alpha to every step's entropy bonus")
assert all(shift[e] == 0.0 for e in ["HalfCheetah-v5", "Hopper-v5", "Walker2d-v5", "Ant-v5"])
assert abs(shift["Humanoid-v5"] - 17 * np.log(0.4)) < 1e-5 and abs(-17 - shift["Humanoid-v5"] - (-1.42)) < 0.005
assert abs(shift["Pendulum-v1"] - np.log(2)) < 1e-6

# %% [markdown]
# ## The code
#
# `SAC.update` in `softac.sac` is the learning step of Algorithm 4.1, line for line. Its comments 1 to 5 are the box's
# steps 1 to 5, and each step calls one method labelled with its equation.

# %%
source(SAC.update)

# %% [markdown]
# The pieces it calls, in the order of the box, and the tanh-Gaussian sample of eq. (tanh-log-prob):

# %%
for piece in [SAC.soft_q_target, SAC.critic_loss, SAC.policy_loss, SAC.temperature_loss, polyak_update,
              distributions.squashed_sample]:
    display(source(piece))

# %% [markdown]
# `SAC.update` is the reference: the code to read. Training computes the same step with different code by default, its
# gradients written out by hand instead of found by autograd ("SAC's backward pass by hand", below).
#
# The hyperparameters are one set for every task (Table 4.1). They are the SAC paper's table, plus two that it does not
# have: the 5,000 random steps and the first temperature. The other rows are switches: `n_critics` and
# `learn_temperature` for chapter 6's ablations, `fused_update` for the code that computes the step, and the last four
# for chapter 7.

# %%
config_table(SACConfig())

# %% [markdown]
# **Table 4.1.** `SACConfig()`: softac's SAC settings, with what each one means.
#
# ## A hand check: three critic targets
#
# The three details of eq. (soft-q-target) show up in three transitions with the same reward and next state: an
# ordinary one, one cut by a time limit, and one that ended in a terminal state. The cell reads the pieces of the
# target (the next action's $\log\pi$ and the two target critics' values), computes $y$ by hand from them, and
# compares with `SAC.soft_q_target`. The truncated row must keep its future, and the terminated row must be $y = r$
# exactly, entropy term included.

# %%
hand = SAC(3, np.array([-2.0]), np.array([2.0]), SACConfig(hidden=(16, 16)), seed=0)  # Pendulum's sizes
three = Batch(obs=torch.zeros(3, 3), act=torch.zeros(3, 1), rew=torch.full((3,), -1.0),
              next_obs=torch.tensor([[0.3, -0.2, 0.5]]).repeat(3, 1),
              terminated=torch.tensor([0.0, 0.0, 1.0]), truncated=torch.tensor([0.0, 1.0, 0.0]))
alpha, gamma = torch.tensor(0.5), hand.config.gamma
torch.manual_seed(1)
y_code = hand.soft_q_target(three, alpha)
torch.manual_seed(1)  # the same draw of a' ~ pi(.|s') as inside soft_q_target
with torch.no_grad():
    next_action, next_log_pi = hand.policy(three.next_obs)
    next_q = hand.critic_target(three.next_obs, next_action)  # (2, 3): both target critics
y_hand = []
for row, label in enumerate(["ordinary", "truncated", "terminated"]):
    r, done = float(three.rew[row]), float(three.terminated[row])
    q1, q2, log_pi = float(next_q[0, row]), float(next_q[1, row]), float(next_log_pi[row])
    y_hand.append(r + gamma * (1 - done) * (min(q1, q2) - float(alpha) * log_pi))
    print(f"{label:>10}: r = {r}, Q1' = {q1:+.4f}, Q2' = {q2:+.4f}, log pi(a'|s') = {log_pi:+.4f}  ->  "
          f"y by hand {y_hand[-1]:+.6f}, SAC.soft_q_target {float(y_code[row]):+.6f}")
# a handful of float32 roundings of numbers of size ~1: 1e-6 is about 16 units of float32's last place
assert np.allclose(y_hand, y_code.double().numpy(), rtol=0, atol=1e-6)
assert y_code[2] == three.rew[2] and y_code[1] != three.rew[1]  # termination stops the future; truncation does not

# %% [markdown]
# The hand check covers the first two details. The third, that $a'$ comes from the current policy, cannot show here:
# both sides draw $a'$ from the same actor. `tests/test_sac.py` pins all three among these contracts of the update
# (exercise 5 asks you to find a broken one):
#
# * Truncation bootstraps, termination does not, and the mask covers the entropy term.
# * The next action comes from the current policy.
# * The target and the actor both use the minimum of the twin critics.
# * Q-values have shape `(E, B)`, for $E$ critics and $B$ transitions. A `(B, 1)` target is rejected rather than
#   broadcast.
# * The targets start as exact copies and move by exactly $\tau$.
# * The temperature loss is a batch mean, and it moves $\alpha$ the right way.
# * A box of half-width 0.4 gives the same $\log\pi$ as $[-1, 1]$ for the same $u$, and the temperature drives a
#   two-dimensional bandit on such a box to the normalised entropy $-2$.
# * A run is reproducible from its seed.
#
# ## Experiment 1: the log-probability, against `torch.distributions`
#
# **Claims:** `squashed_sample`'s $\log\pi$ agrees with `torch.distributions` (a Normal, then a TanhTransform) on the
# normalised action. `log_prob_in_env_units` agrees after a further affine map onto $[0, 5]$. Both hold wherever
# `torch.distributions` is numerically stable, and the cell compares away from the box's edges. Where actions
# saturate, $\log(1 - \tanh^2 u)$ returns $-\infty$, the $+10^{-6}$ form stops at $-13.8$, and eq. (tanh-correction)
# stays exact.
#
# "Agrees" needs a tolerance. `torch.distributions` gets $u$ back from the action by inverting the squash,
# $u = \operatorname{atanh}(\tilde a)$. Near the box's edges $\operatorname{atanh}$ magnifies the action's rounding
# error, so the two computations can differ by more than float32's last digit there.
# `squashed_log_prob_rounding` bounds that difference for each sample, and the cell checks against the bound.

# %%
torch.manual_seed(0)
low, high = torch.tensor([0.0]), torch.tensor([5.0])
scale, center = (high - low) / 2, (high + low) / 2
means = torch.linspace(-12, 12, 400).unsqueeze(-1)
log_std = torch.full_like(means, -1.0)
gaussian = Normal(means, log_std.exp())
log_pis = {}
for noise_name, noise in [("random", torch.randn_like(means)), ("zero", torch.zeros_like(means))]:
    action, ours = distributions.squashed_sample(means, log_std, scale, center, noise=noise)  # normalised log pi
    log_pis[noise_name] = {
        "action": action, "ours": ours, "ours_env": distributions.log_prob_in_env_units(ours, scale),
        "reference": TransformedDistribution(gaussian, [TanhTransform()]).log_prob((action - center) / scale).sum(-1),
        "reference_env": TransformedDistribution(gaussian, [TanhTransform(), AffineTransform(center, scale)]
                                                 ).log_prob(action).sum(-1)}
fig, ax = plt.subplots(1, 2, figsize=(11, 3.5))
smooth = log_pis["zero"]  # the sample at u = mu: one smooth curve per method
ax[0].plot(means.squeeze(), smooth["ours"], label="softac, normalised (used by SAC)", lw=3, alpha=0.6)
ax[0].plot(means.squeeze()[::8], smooth["reference"][::8], "k.", ms=3, label="torch.distributions")
ax[0].plot(means.squeeze(), smooth["ours_env"], label="softac, environment units", lw=3, alpha=0.6)
ax[0].plot(means.squeeze()[::8], smooth["reference_env"][::8], "k.", ms=3)
ax[0].set(xlabel=r"pre-squash mean $\mu$ (the sample at $u = \mu$)", ylabel=r"$\log\pi$",
          title="log-prob of the action, bounds [0, 5]")
ax[0].legend(fontsize=7)
grid = torch.linspace(0, 30, 300)
capped = torch.log(1 - torch.tanh(grid) ** 2 + 1e-6)  # Stable-Baselines3's form (CleanRL's, at half-width 1)
ax[1].plot(grid, torch.log(1 - torch.tanh(grid) ** 2), lw=3, alpha=0.6, label=r"$\log(1-\tanh^2 u)$")
ax[1].plot(grid, capped, label=r"$\log(1-\tanh^2 u + 10^{-6})$")
ax[1].plot(grid, distributions.log_one_minus_tanh_sq(grid), "--", label="eq. (tanh-correction)")
ax[1].set(xlabel="u", title="float32: the direct forms fail once tanh u rounds to 1")
ax[1].legend(fontsize=8)
plt.tight_layout()
plt.show()
for noise_name, lp in log_pis.items():
    stable = (lp["action"] > low + 1e-3).squeeze() & (lp["action"] < high - 1e-3).squeeze()
    rounding = distributions.squashed_log_prob_rounding(lp["action"], means, log_std, scale, center)[stable]
    normalised_gap, env_gap = (lp["ours"] - lp["reference"])[stable].abs(), (lp["ours_env"] - lp["reference_env"])[stable].abs()
    print(f"noise {noise_name}: max |softac - torch.distributions| where stable ({int(stable.sum())} of 400): normalised "
          f"{normalised_gap.max():.2e}, environment units {env_gap.max():.2e}; float32's reach there "
          f"{rounding.min():.1e} to {rounding.max():.1e}")
    assert torch.all(normalised_gap <= rounding) and torch.isfinite(lp["ours"]).all()
    assert torch.all(env_gap <= rounding + 4 * 2.0**-24 * lp["reference_env"][stable].abs())
naive_non_finite = int((~torch.isfinite(torch.log(1 - torch.tanh(grid) ** 2))).sum())
exact = distributions.log_one_minus_tanh_sq(grid)
print("non-finite values on u in [0, 30]: direct", naive_non_finite, "| ours", int((~torch.isfinite(exact)).sum()),
      f"| at u = 30: the +1e-6 form {float(capped[-1]):.2f}, eq. (tanh-correction) {float(exact[-1]):.2f}")
assert naive_non_finite > 0 and torch.isfinite(exact).all()
assert abs(float(capped.min()) - math.log(1e-6)) < 0.01 and float(exact[-1]) < -55  # capped at -13.8; exact -58.6

# %% [markdown]
# **Figure 4.4.** Left: $\log\pi$ of the action at $u = \mu$ as the pre-squash mean sweeps across the box $[0, 5]$, by
# softac (lines) and by `torch.distributions` (dots), in both units; the units differ by $\log 2.5$. $\log\pi$ rises
# towards the edges because the squash piles the mass up there (Figure 4.1). Right: in float32, the direct
# $\log(1 - \tanh^2 u)$ falls to $-\infty$ once $\tanh u$ rounds to 1, the $+10^{-6}$ form flattens at $-13.8$, and
# eq. (tanh-correction) stays exact (for large $u$, close to $2(\log 2 - u)$).
#
# ## Experiment 2: why the minimum of two critics
#
# A critic's estimate is the truth plus an error $e_a$. The actor picks the action that *looks* best, so it harvests
# the positive errors: $\mathbb E[\max_a (Q(a) + e_a)] > \max_a Q(a)$. A toy model makes this concrete. There are 20
# actions, all truly worth 0, and each critic's estimate is off by Gaussian noise of standard deviation $\sigma_e$. The
# actor is greedy (the limit $\alpha \to 0$). What is measured is the value at the actor's action that enters the
# target, eq. (soft-q-target), under three rules:
#
# * **One critic.** The value is $Q_1$ at $\arg\max_a Q_1$.
# * **TD3.** The actor climbs $Q_1$ alone, and the target takes $\min(Q_1, Q_2)$ at that action: $\min(Q_1, Q_2)$ at
#   $\arg\max_a Q_1$.
# * **SAC**, eq. (policy-loss). The actor climbs $\min(Q_1, Q_2)$ itself, and the target takes the same minimum at its
#   action: $\max_a \min(Q_1, Q_2)$.
#
# **Claims:** with independent errors at $\sigma_e = 1$, the single critic's bias is $\mathbb E[\max$ of 20 standard
# normals$] = +1.87$. SAC's rule leaves about half of it, $+0.93$, and TD3's leaves about none. Quadrature over the
# distribution of the maximum checks these figures independently. The fraction that SAC's rule leaves depends on the
# number of actions, and with two actions it is below zero. Independent errors are the optimistic case: twin critics
# learn from the same data towards the same targets, so their errors are correlated. As the correlation $\rho$ rises to
# 1, the minimum stops helping, and SAC's bias climbs back to the single critic's.

# %%
def expected_value(cdf, x):
    """E[X] for a distribution with this cdf on the grid x: the integral of x dF, by the trapezoid rule."""
    return np.trapezoid(x, cdf)


rng = np.random.default_rng(0)
n_actions, n_draws = 20, 20000
true_q = np.zeros(n_actions)  # every action is truly worth 0
rows = np.arange(n_draws)
noise_levels = np.linspace(0, 1, 11)
single, td3_rule, sac_rule = [], [], []
for sd in noise_levels:
    q1, q2 = true_q + rng.normal(0, sd, (2, n_draws, n_actions))
    pick = np.argmax(q1, axis=1)
    single.append(q1[rows, pick].mean())
    td3_rule.append(np.minimum(q1, q2)[rows, pick].mean())
    sac_rule.append(np.minimum(q1, q2).max(axis=1).mean())
correlations = np.linspace(0, 1, 11)
sac_correlated = []
for rho in correlations:  # sigma_e = 1, corr(e1, e2) = rho
    e1, z = rng.normal(0, 1, (2, n_draws, n_actions))
    sac_correlated.append(np.minimum(e1, rho * e1 + np.sqrt(1 - rho**2) * z).max(axis=1).mean())

# by quadrature, for independent errors at sigma_e = 1 and any number of actions n:
x = np.linspace(-10, 10, 200_001)
normal_cdf = ndtr(x)
def by_quadrature(n):
    """(one critic, SAC's rule, TD3's rule) for n actions: the max of n normals has cdf F^n; the min of two has cdf
    1 - (1 - F)^2; TD3's min(Q1, Q2) at argmax Q1 is the min of an independent normal and the max of n."""
    return (expected_value(normal_cdf**n, x), expected_value((1 - (1 - normal_cdf) ** 2) ** n, x),
            expected_value(1 - (1 - normal_cdf**n) * (1 - normal_cdf), x))
counts_of_actions = [2, 5, 10, 20, 100, 1000]
quadrature = {n: by_quadrature(n) for n in counts_of_actions}
exact_single, exact_sac, exact_td3 = quadrature[n_actions]

fig, ax = plt.subplots(1, 3, figsize=(15, 3.5))
ax[0].plot(noise_levels, single, marker="o", label=r"one critic: $Q_1$ at argmax $Q_1$")
ax[0].plot(noise_levels, sac_rule, marker="o", label=r"SAC: max of min$(Q_1, Q_2)$")
ax[0].plot(noise_levels, td3_rule, marker="o", label=r"TD3: min$(Q_1, Q_2)$ at argmax $Q_1$")
ax[0].axhline(0, c="k", lw=1)
ax[0].set(xlabel=r"critic error (std $\sigma_e$), independent", ylabel="bias at the greedy actor's action",
          title="20 actions: overestimation and its clipping")
ax[0].legend(fontsize=8)
ax[1].plot(correlations, sac_correlated, marker="o", c="C1", label=r"SAC's rule, $\sigma_e = 1$")
ax[1].axhline(exact_single, ls="--", c="C0", lw=1, label="one critic")
ax[1].set(xlabel=r"correlation $\rho$ of the two critics' errors", title="20 actions: correlated critics clip less")
ax[1].legend(fontsize=8)
for k, label in enumerate(["one critic", "SAC's rule", "TD3's rule"]):
    ax[2].plot(counts_of_actions, [quadrature[n][k] for n in counts_of_actions], marker="o", label=label)
ax[2].axhline(0, c="k", lw=1)
ax[2].set(xscale="log", xlabel="number of actions", title=r"$\sigma_e = 1$, by quadrature")
ax[2].legend(fontsize=8)
plt.tight_layout()
plt.show()
print(f"sigma_e = 1, 20 actions: one critic {single[-1]:+.3f} (quadrature {exact_single:+.3f}), SAC's rule "
      f"{sac_rule[-1]:+.3f} (quadrature {exact_sac:+.3f}), TD3's rule {td3_rule[-1]:+.3f} (quadrature {exact_td3:+.3f})")
print("SAC's rule against the correlation:", dict(zip(correlations.round(1).tolist(), np.round(sac_correlated, 2).tolist())))
fraction_left = {n: quadrature[n][1] / quadrature[n][0] for n in counts_of_actions}
print("the fraction of one critic's bias that SAC's rule leaves, by the number of actions:",
      {n: round(float(f), 2) for n, f in fraction_left.items()})
assert abs(single[-1] - exact_single) < 0.03 and abs(sac_rule[-1] - exact_sac) < 0.03  # simulation vs quadrature
assert abs(td3_rule[-1] - exact_td3) < 0.03
assert abs(exact_single - 1.87) < 0.005 and abs(exact_sac - 0.93) < 0.005
assert abs(fraction_left[20] - 0.5) < 0.01 and -0.05 < exact_td3 < 0  # "about half"; "about none" (slightly below)
assert np.all(np.diff(list(fraction_left.values())) > 0) and fraction_left[2] < 0  # the fraction grows with n
assert all(quadrature[n][2] < 0 for n in counts_of_actions)  # TD3's rule underestimates at every count
assert np.all(np.diff(sac_correlated) > 0) and abs(sac_correlated[-1] - single[-1]) < 0.03

# %% [markdown]
# **Figure 4.5.** Left: the bias at the greedy actor's action under the three rules, for 20 actions, as the critics'
# error grows (independent errors). Middle: SAC's rule at $\sigma_e = 1$ as the two critics' errors become
# correlated. Right: the three rules against the number of actions.
#
# Why the rules differ: TD3's actor chooses its action with $Q_1$ alone, so $Q_2$'s error at that action is not
# selected for, and the minimum pulls the value down to about 0. SAC's actor chooses with the minimum itself, so it
# harvests the minimum's positive errors.
#
# Then why does SAC's actor climb the minimum, when TD3's rule leaves less bias? Because less bias is not the only aim.
# The minimum can also underestimate: with two actions even SAC's rule lands below zero, and TD3's is below zero at
# every count. Pessimism has its own cost, since it can keep an actor away from actions whose value it is unsure of.
# And a real actor follows a gradient over a continuum of actions instead of taking an argmax over 20, so the toy
# shows the direction of the effect, not its size. This chapter does not measure which rule learns better. Chapter 6
# asks the larger question on a robot: SAC with one critic against SAC with two.
#
# ## Experiment 3: SAC on Pendulum
#
# Pendulum-v1 asks the agent to swing a pendulum up and hold it upright, with a torque $T \in [-2, 2]$ and 200
# steps an episode. Each step costs $\theta^2 + 0.1\,\dot\theta^2 + 0.001\,T^2$, where $\theta$ is the angle from
# upright. An episode that starts upright and stays there scores about 0. One spent hanging still would score
# $-200\pi^2 \approx -1974$. One that fails to get the pendulum up, or gets it up late, scores about $-900$ or worse.
# An episode that starts low and swings up pays for the swing. So a mean return of $-300$ over ten episodes means that
# nearly every episode swung up. Every 1k steps the agent is evaluated on 10 deterministic episodes.
#
# **Claim:** with `SACConfig()` and seed 0, the mean evaluation return reaches $-300$ within 10k environment steps, and
# it stays there on average: the evaluations at 8k, 9k and 10k average at least $-300$.

# %%
if QUICK:
    run_dir = Path(tempfile.mkdtemp(prefix="softac_ch04_"))  # quick mode leaves nothing in the work tree
    result = train("Pendulum-v1", steps=600, seed=0, out=run_dir, config=SACConfig(hidden=(64, 64), random_steps=300,
                   batch_size=64), eval_every=300, eval_episodes=2, log_every=50, progress=False)
    ev, steps_per_s = read_csv(run_dir / "eval.csv"), result["learning_steps_per_s"]
    where = f"here, {'the fused update' if SACConfig().fused_update else 'SAC.update'}"
else:  # seed 0 of ch04-pendulum-15k, as committed: nothing is trained
    plan = runs.load_plan()
    rows = [row for row in plan.rows("ch04-pendulum-15k") if row["seed"] == 0]
    pendulum = plan.results("ch04-pendulum-15k").get("Pendulum-v1", {"seeds": [], "meta": []})
    if not rows or 0 not in pendulum["seeds"]:
        raise FileNotFoundError("Pendulum seed 0 is not published: run python benchmarks/pendulum_seeds.py")
    meta = pendulum["meta"][pendulum["seeds"].index(0)]
    # the claim is about the default hyperparameters and this evaluation protocol: the run's metadata must say so
    # (fused_update is not a hyperparameter: it picks how the same step is computed, and older runs do not record it)
    assert SACConfig.from_dict({**meta["sac_config"], "fused_update": SACConfig().fused_update}) == SACConfig()
    assert meta["finished"] and (meta["eval_every"], meta["eval_episodes"]) == (1_000, 10)
    ev = {key: np.array([row[key] for row in rows]) for key in ("step", "return_mean", "return_min", "return_max", "alpha")}
    # a run that does not record its update predates the record, and with it the fused update (Reproducibility notes)
    update = "the fused update" if meta["sac_config"].get("fused_update", False) else "SAC.update"
    steps_per_s, where = meta["learning_steps_per_s"], f"{update}, on {meta['cpu']}, {meta['threads']} thread(s)"
fig, ax = plt.subplots(1, 2, figsize=(10, 3.5))
ax[0].plot(ev["step"], ev["return_mean"], marker="o")
ax[0].fill_between(ev["step"], ev["return_min"], ev["return_max"], alpha=0.2)
ax[0].axhline(-300, ls="--", c="gray", lw=1)
ax[0].set(xlabel="environment step", ylabel="return (10 deterministic episodes)", title="return, seed 0")
ax[1].semilogy(ev["step"], ev["alpha"], marker="o")
ax[1].set(xlabel="environment step", title=r"temperature $\alpha$ at each evaluation")
plt.tight_layout()
plt.show()
print(f"final mean return {ev['return_mean'][-1]:.1f} at step {int(ev['step'][-1])}; "
      f"learning ran at {steps_per_s or float('nan'):.0f} env steps/s ({where})")
if not QUICK:
    history = dict(zip(ev["step"].astype(int).tolist(), ev["return_mean"].tolist()))
    up_to_10k = np.array([r for t, r in history.items() if t <= 10_000])
    assert [t for t in history if t <= 10_000][-3:] == [8000, 9000, 10000]  # the three evaluations averaged
    print(f"best evaluation up to 10k steps {up_to_10k.max():.1f}; mean at 8k, 9k, 10k {up_to_10k[-3:].mean():.1f}")
    assert up_to_10k.max() >= -300 and up_to_10k[-3:].mean() >= -300
    # the sentences under the figure: alpha is 1 through the random phase and falls at every evaluation after it;
    # the first evaluation at -300 or above comes 2,000 to 3,000 updates after learning starts (on the 1k grid: at 8k)
    random_phase = ev["step"] <= SACConfig().random_steps
    first_reached = int(ev["step"][ev["return_mean"] >= -300][0])
    print(f"alpha through the random phase {sorted(set(ev['alpha'][random_phase].tolist()))}, then "
          f"{np.round(ev['alpha'][~random_phase], 3).tolist()}; first evaluation >= -300 at step {first_reached:,}")
    assert np.all(ev["alpha"][random_phase] == 1.0) and np.all(np.diff(ev["alpha"][~random_phase]) < 0)
    assert ev["alpha"][~random_phase][0] < 1.0 and 2_000 < first_reached - SACConfig().random_steps <= 3_000

# %% [markdown]
# **Figure 4.6.** SAC on Pendulum-v1, seed 0 (in quick mode, 600 steps of a small network). Left: the mean return of
# each evaluation, with a band from its worst to its best episode. Right: the temperature $\alpha$ at each evaluation.
#
# No gradient step is taken during the 5,000 random steps, so $\alpha$ stays at 1. Between 2,000 and 3,000 updates
# after that, the pendulum swings up. From then on $\alpha$ falls at every evaluation. Under eq. (log-temperature-loss)
# that means the policy's entropy stayed mostly above its target of $-1$ (chapter 3).
#
# ### Five seeds
#
# One seed could be lucky. Five seeds of the same run show the spread. **Claims:** the criterion above holds on every
# seed, and every seed's evaluation at 15k steps is at least $-300$. The cell lists the evaluations that dip below
# $-300$ after a seed first reached it, with the worst of their ten episodes.

# %%
plan, experiment, planned_steps = runs.load_plan(), "ch04-pendulum-15k", 15_000
queued = plan.results(experiment).get("Pendulum-v1")
if queued is None or len(queued["seeds"]) < len(plan.items_of(experiment)):  # the claims are never skipped silently
    raise FileNotFoundError("the five Pendulum seeds are not all published: run python benchmarks/pendulum_seeds.py")
steps_done, returns, seeds = queued["steps"], queued["returns"], np.array(queued["seeds"])
worst_episode = {(int(row["seed"]), int(row["step"])): float(row["return_min"]) for row in plan.rows(experiment)}
fig, ax = plt.subplots(figsize=(6, 3.5))
plot_learning_curves(ax, steps_done, returns, label=f"SAC, {len(seeds)} seeds")
ax.set(xlabel="environment step", ylabel="deterministic return", title="Pendulum-v1")
ax.legend()
plt.show()
final = returns[:, -1]
print("final return by seed:", dict(zip(seeds.astype(int).tolist(), final.round(1).tolist())),
      f"at step {int(steps_done[-1])}: worst {final.min():.1f}, median {np.median(final):.1f}, best {final.max():.1f}")
first_reached, dips = {}, {}
for seed, curve in zip(seeds.astype(int), returns):
    reached = steps_done[curve >= -300]
    first_reached[seed] = int(reached[0]) if len(reached) else None
    dips[seed] = {int(t): (round(float(r), 1), worst_episode[seed, int(t)])
                  for t, r in zip(steps_done, curve) if first_reached[seed] and t > first_reached[seed] and r < -300}
    print(f"seed {seed}: first evaluation >= -300 at step {first_reached[seed]}; later evaluations below -300 "
          f"(mean, worst episode): {dips[seed] or 'none'}")
after_10k = returns[:, steps_done > 10_000]
print(f"evaluations after 10k steps below -300: {int((after_10k < -300).sum())} of {after_10k.size}")
up_to_10k = returns[:, steps_done <= 10_000]
assert steps_done[steps_done <= 10_000][-3:].tolist() == [8000, 9000, 10000]
# the learning test's claim, on every seed: -300 reached within 10k steps, and held on average over 8k, 9k, 10k
assert np.all(up_to_10k.max(axis=1) >= -300) and np.all(up_to_10k[:, -3:].mean(axis=1) >= -300)
assert steps_done[-1] == planned_steps and np.all(final >= -300)  # and every seed ends above -300 at 15k
# "What we learned": every seed swung up 2,000 to 3,000 updates after learning started; at 15k (one evaluation each)
# the seeds ranged from -166 to -131; 3 of the 25 evaluations after 10k fell below -300, each with an episode of -900
# or worse in it (a swing-up that failed or came late)
assert all(first is not None and 2_000 < first - SACConfig().random_steps <= 3_000 for first in first_reached.values())
assert (f"{final.min():.0f}", f"{final.max():.0f}") == ("-166", "-131"), final
assert int((after_10k < -300).sum()) == 3 and after_10k.size == 25
assert all(worst < -900 for seed_dips in dips.values() for _, worst in seed_dips.values())

# %% [markdown]
# **Figure 4.7.** SAC on Pendulum-v1, five seeds: the mean over seeds of each evaluation, with a band from the worst
# seed to the best.
#
# Every seed swung up between 2,000 and 3,000 updates after learning started. The evaluations that dipped below $-300$
# later each held one episode of ten at $-900$ or worse: a swing-up that failed or came late. One task with a
# one-dimensional action says little about the robots of chapter 5, which run this same code.
#
# ## SAC's backward pass by hand
#
# `SAC.update` lets autograd find its gradients. SAC's networks are small and always the same, so each gradient also
# has a short closed form. `softac.fused.FusedUpdate` writes them out, and training runs it on the CPU by default
# (`SACConfig.fused_update`). Tests pin one step of it equal to one `SAC.update` step to float32 rounding, and six
# seeds of each on HalfCheetah ended at about the same return (Reproducibility notes). Most of its gradients are the
# ordinary chain rule through ReLU layers. The one worth deriving by hand is the actor's, because it runs through the
# sample and the squash.
#
# The actor loss, eq. (policy-loss), on a batch of $B$ states is
# $J_\pi = \tfrac1B \sum_b \big(\alpha \log\pi_b - \min_j Q_j(s_b, a_b)\big)$. Take one sample: $u = \mu + \sigma
# \odot \varepsilon$, $\tilde a = \tanh u$ and $a = c + h \odot \tilde a$. Since $(u - \mu)/\sigma = \varepsilon$, the
# Gaussian's log-density is $\log \mathcal N(u; \mu, \sigma^2) = \sum_i (-\tfrac12\varepsilon_i^2 - \log\sigma_i -
# \tfrac12\log 2\pi)$, and eq. (tanh-log-prob) becomes
#
# $$ \log\pi = \sum_i\big(-\tfrac12\varepsilon_i^2 - \log\sigma_i - \tfrac12\log 2\pi\big) - \sum_i \log(1 - \tanh^2 u_i). $$
#
# The critics' part of the loss reaches the actor through the action. Write $g_i$ for the gradient of $J_\pi$ with
# respect to $a_i$ through the critics only, $g_i = -\tfrac1B\, \partial Q_{j^*}(s, a)/\partial a_i$, where $j^*$ is the
# critic that attains the minimum. Backpropagation through that critic gives it. Hold $\varepsilon$ fixed (that is what
# reparameterisation means). The chain rule then gives the total gradient with respect to $u_i$, and from it the
# gradients with respect to the actor's two outputs:
#
# $$\frac{\partial J_\pi}{\partial u_i} = g_i\, h_i (1 - \tanh^2 u_i) + \frac{\alpha}{B}\, 2\tanh u_i, \qquad
#   \frac{\partial J_\pi}{\partial \mu_i} = \frac{\partial J_\pi}{\partial u_i}, \qquad
#   \frac{\partial J_\pi}{\partial \log\sigma_i} = \frac{\partial J_\pi}{\partial u_i}\,\sigma_i\varepsilon_i -
#   \frac{\alpha}{B}.$$
#
# Three facts give these. First, $\frac{d}{du}[-\log(1 - \tanh^2 u)] = \frac{2\tanh u\,(1 - \tanh^2 u)}{1 - \tanh^2 u} =
# 2\tanh u$. The simplified form stays finite where $\tanh u$ rounds to $\pm 1$ and the ratio would be $0/0$. Second,
# the Gaussian term $-\tfrac12\varepsilon^2$ does not move at fixed $\varepsilon$. Third, $\partial u/\partial
# \log\sigma = \sigma\varepsilon$, and $-\log\sigma$ contributes $-1$ per coordinate. Where the actor's raw $\log\sigma$
# lies outside $[-20, 2]$, the clamp holds it at the edge and its gradient is 0. The chain rule down the actor's layers
# does the rest.
#
# **Claims:** the three formulas match autograd on a box of half-widths 0.6, 2 and 1, so that a forgotten $h_i$ would
# show, with one coordinate saturated at $u = 40$. There the simplified $2\tanh u$ is finite and the unsimplified ratio
# is not a number. (The cell's code is in `book/bookhelpers/ch04.py`, since exercise 4 asks you to write its first
# part.)

# %%
check = actor_gradient_check()
print(f"dJ/dmu and dJ/dlog sigma, by hand against autograd: largest |difference| {check['difference']}")
print(f"at the saturated coordinate: tanh u = {check['tanh_u']}, 2 tanh u = {check['simplified']}, "
      f"the unsimplified ratio {check['ratio']}")
assert all(difference < 1e-6 for difference in check["difference"].values())
assert check["tanh_u"] == 1 and check["simplified"] == 2 and math.isnan(check["ratio"])

# %% [markdown]
# ## What we learned
#
# * **SAC is soft policy iteration, one gradient step at a time.** The critics regress onto a one-sample soft Bellman
#   target built from slowly moving target critics. The actor minimises the KL divergence to $\exp(Q/\alpha)$, which
#   needs only its own samples, made differentiable by reparameterising through the tanh squash. The temperature takes
#   one dual step towards the target entropy, $-1$ nat per action dimension.
# * **Three details make the critic target right.** Truncation bootstraps and termination does not; the entropy term
#   sits inside the $(1 - d)$ mask; the next action comes from the current policy. The hand check shows the first two,
#   and `tests/test_sac.py` pins all three.
# * **SAC's $\log\pi$ is the density of the squashed action in normalised units.** Computed with the softplus form of
#   the tanh correction, it matches `torch.distributions` wherever that is stable and stays exact where actions
#   saturate. The units matter only off $[-1, 1]$: by $-15.58$ nats on Humanoid-v5, and by $\log 2$ on Pendulum.
# * **The minimum of two critics clips overestimation, by an amount that depends on the setting.** In a 20-action toy
#   with independent errors, SAC's rule (the actor on the minimum) leaves about half of one critic's bias and TD3's
#   (the actor on $Q_1$) about none. The fraction grows with the number of actions, and correlated errors clip less.
# * **With `SACConfig()` (the paper's table, 5,000 random steps, $\alpha$ starting at 1), SAC learns Pendulum within
#   3,000 updates.** All five seeds swung up 2,000 to 3,000 updates after the 5,000 random steps. At 15k steps (one
#   evaluation each) they ranged from $-166$ to $-131$, though 3 of the 25 evaluations after 10k dipped below $-300$,
#   each with one episode of $-900$ or worse.
#
# ## Exercises
#
# In `exercises/ch04_continuous_sac.py`:
#
# 1. `tanh_gaussian_log_prob`: eq. (tanh-log-prob), in normalised units, as SAC's losses use it. The input is the
#    pre-squash sample $u$, with the Gaussian's mean and log-std; it must stay finite at $u = \pm 40$.
# 2. `soft_q_target`: eq. (soft-q-target), with the mask in the right place.
# 3. `actor_loss`: eq. (policy-loss), as a batch mean. It is graded on its value and on its gradients with respect to
#    $\log\pi$, $Q_1$ and $Q_2$, so do not detach anything.
# 4. `log_prob_grads`: the gradient of $\log\pi$ with respect to the mean and log-std at fixed noise, by hand, as
#    derived in "SAC's backward pass by hand" (with $\alpha/B = 1$ and no critics). It must stay finite at
#    $u = \pm 40$.
# 5. *Find the silent bug*: a critic loss that runs and returns a plausible value, but breaks one of the contracts
#    listed after the hand check. Fix it, then set `FIXED = True` so that the grader checks it.
#
# Grade them with `softac grade ch04` (untouched exercises show as *not attempted*).
#
# ## Reproducibility notes
#
# ### The Pendulum runs
#
# Figures 4.6 and 4.7 are the run plan's experiment `ch04-pendulum-15k` (`book/runs.toml`): five seeds, 15k steps each,
# with the defaults and the protocol of Experiment 3 (10 deterministic episodes every 1k steps). In full mode the cells
# read them through the plan and train nothing. In quick mode Figure 4.6's cell trains 600 steps on small networks
# instead, which checks the loop and the logs, not learning. Figure 4.6's cell checks that seed 0's metadata records
# the default hyperparameters and this protocol (`fused_update` is not a hyperparameter: it picks how the same step is
# computed).
#
# **Which update made them.** The committed rows were made by `SAC.update`, on one thread of the AMD EPYC their
# metadata names; the steps per second printed under Figure 4.6 are that run's own. The runs predate the record of
# `fused_update` in a run's metadata: they were published in commit 0d72344, on the day `softac.fused` landed, and a
# rerun of seed 0 with `fused_update = false` gave the committed rows exactly (`book/runs.toml`, beside chapter 7's
# asynchronous Pendulum runs). The experiment has no `config` of its own, so `python benchmarks/pendulum_seeds.py`
# would today train them with the default fused update. Such a rerun reproduces the figures statistically, not bit for
# bit, and so does `tests/test_learning.py`, which trains seed 0 afresh with the fused update and checks Experiment 3's
# claim. The plan's config is left as it is: it is part of each run's identity.
#
# **What is checked.** Experiment 3's claim is the learning test's: $-300$ reached within 10k steps, and the
# evaluations at 8k, 9k and 10k averaging at least $-300$. It averages three evaluations because a single evaluation
# can dip when one of its ten episodes fails to swing up. The five-seed cell adds the claims of "What we learned": the
# step of each seed's first evaluation at $-300$ (on the 1k grid, so "2,000 to 3,000 updates" means the evaluation at
# 8k, with the one at 7k still below), the range at 15k (the observed range of one evaluation per seed, not a bound),
# and the dips after 10k. The policy's entropy is logged at every update only in a run's own `train.csv` (`softac
# train` writes it), which the run queue does not publish; so Figure 4.6 shows the return and the temperature, the two
# things the committed rows record, and the text infers the entropy's side of its target from $\alpha$'s direction.
#
# ### Where the settings and the units come from
#
# * **The target entropy.** $-\dim(A)$ is the SAC paper's (Haarnoja et al. 2018b, Table 1). The authors' softlearning
#   implements it on actions squashed into $[-1, 1]^{\dim A}$. Stable-Baselines3 and Spinning Up also measure $\log\pi$
#   before rescaling. Spinning Up's SAC keeps $\alpha$ fixed at 0.2, so there its units affect only the entropy bonus.
#   CleanRL's single-file SAC subtracts $\log h$, so its entropy, and its target, are in environment units.
# * **The temperature loss.** The paper writes it in $\alpha$, $\mathbb E[-\alpha(\log\pi + \bar{\mathcal H})]$.
#   softac, Stable-Baselines3 and softlearning's first (TensorFlow 1) code multiply by $\log\alpha$ instead, as
#   chapter 3 does.
# * **The warm-up.** `random_steps = 5000` is our choice, the value of CleanRL's `learning_starts`. Softlearning warms
#   up with ten episodes' worth (10,000 steps on the MuJoCo robots), Spinning Up with 10,000 steps, and
#   Stable-Baselines3 with 100. `init_alpha = 1` is softlearning's initial temperature ($\log\alpha = 0$).
#
# ### The fused update in full
#
# `softac.fused.FusedUpdate` computes the five steps of Algorithm 4.1 from the same parameters, Adam states and noise
# as `SAC.update`, over buffers allocated once, with no graph. `softac train` and the run queue run it on the CPU by
# default (`SACConfig.fused_update`), and a run resumes with the update it started with. Besides the actor's gradient
# derived in the chapter, it needs these.
#
# **Layers.** A hidden layer is $x' = \mathrm{relu}(b + x W)$. Let $\delta' = \partial J/\partial x'$ at its output
# (after the ReLU), and $\delta = \delta' \odot \mathbb 1[x' > 0]$. Then
# $\partial J/\partial W = x^\top \delta$, $\partial J/\partial b = \textstyle\sum_{\text{batch}} \delta$ and
# $\partial J/\partial x = \delta W^\top$. The two critics are one ensemble, so each of these is one batched product.
#
# **Critic step**, eq. (soft-q-loss): $J_Q = \sum_j \tfrac12\,\mathrm{mean}_b (Q_j(s_b, a_b) - y_b)^2$ with the target
# $y$ held fixed, so $\partial J_Q/\partial Q_{j,b} = (Q_{j,b} - y_b)/B$, and the layer rule carries it down each
# critic. The first layer's input gradient is never needed here.
#
# **Actor step.** The minimum passes its gradient to the member that attains it: $\partial J_\pi/\partial Q_{j,b} =
# -1/B$ there and 0 at the others (on a tie, to the one `min` returns, as in autograd). The layer rule runs down the
# critics to their input. Only the action columns of the first layer's weights matter there, and they give the $g_i$
# of the chapter's derivation; the critics' weights get no gradient from this loss. On the clamp's edges themselves
# the gradient passes, as autograd's clamp passes it.
#
# **Temperature step**, eq. (log-temperature-loss): $J(\log\alpha) = -\mathrm{mean}_b\,\log\alpha\,(\log\pi_b +
# \bar{\mathcal H})$, so $\partial J/\partial\log\alpha = -\mathrm{mean}_b(\log\pi_b + \bar{\mathcal H})$. **Polyak**
# averaging has no gradient.
#
# Three structural savings come with the rewrite. One actor forward on the stacked batch $[s'; s]$ serves both the
# target and the policy loss, since the critic step does not move the actor. The critics' scalar heads are a multiply
# and a sum instead of a batched product with one output column. And one fused Adam call per network replaces
# `Optimizer.step()`. Here is the actor step of `FusedUpdate`, the chapter's equations line by line:

# %%
from softac.fused import FusedUpdate

source(FusedUpdate.__call__, "# 3. actor step", 'self._done("3. actor step")')

# %% [markdown]
# The check below compares one whole fused step with one `SAC.update` step on the same batch and noise. The box has
# half-width 0.6, so that a forgotten factor $h_i$ would show. It compares the gradients themselves, not the
# parameters after the step. Adam's first step moves each parameter by almost exactly its learning rate, in the
# direction of its gradient's sign, whatever the gradient's size (the cell prints how far the critics moved). So a
# gradient off by a factor of two would leave the parameters unchanged. After one step from a fresh optimizer, Adam's
# first moment is $(1 - \beta_1)$ times the gradient, and that is what is compared. **Claims:** the gradients,
# statistics and $\log\alpha$ agree to within about $10^{-5}$ of their size. The parameters agree to that, plus Adam's
# magnification of rounding where a gradient is as small as Adam's constant `eps` ($10^{-8}$).

# %%
def halfcheetah_batch(agent, seed=0, B=256):
    """Replay-like transitions at HalfCheetah's sizes: s' near s, actions inside the box, 5% terminal."""
    g = torch.Generator().manual_seed(seed)
    obs = torch.randn(B, agent.obs_dim, generator=g)
    act = agent.center + agent.scale * (2 * torch.rand(B, agent.act_dim, generator=g) - 1)
    return Batch(obs, act, torch.randn(B, generator=g), obs + 0.1 * torch.randn(B, agent.obs_dim, generator=g),
                 (torch.rand(B, generator=g) < 0.05).float(), torch.zeros(B))


# one whole step: the HalfCheetah sizes, the box [-0.2, 1] (half-width 0.6, centre 0.4), 5% terminal transitions
box_low, box_high = -0.2 * np.ones(6), np.ones(6)
reference = SAC(17, box_low, box_high, SACConfig(), seed=1)
fused_agent = SAC(17, box_low, box_high, SACConfig(), seed=1)
start = SAC(17, box_low, box_high, SACConfig(), seed=1)  # the parameters before the step
batch = halfcheetah_batch(reference, seed=2)
torch.manual_seed(3)
reference_stats = reference.update(batch)
torch.manual_seed(3)  # the same noise: the fused update draws it in SAC.update's order
fused_stats = FusedUpdate(fused_agent, 256)(batch)


def largest_relative_difference(tensors, reference_tensors):
    """The worst tensor's max |x - x_ref|, relative to that tensor's largest |x_ref|."""
    return max(float((x - r).detach().abs().max() / r.detach().abs().max()) for x, r in zip(tensors, reference_tensors))


def gradients(agent, name):
    """The gradients of a first step from a fresh Adam, read back from its first moment (1 - beta1) * gradient."""
    optimizer = getattr(agent, f"{name}_optimizer")
    params = [agent.log_alpha] if name == "alpha" else list(getattr(agent, name).parameters())
    return [optimizer.state[p]["exp_avg"] / (1 - optimizer.param_groups[0]["betas"][0]) for p in params]


def adam_first_step_allowance(agent_a, agent_b, name):
    """How far apart float32 rounding can put the parameters after a first Adam step, per tensor: 1e-5 of the
    tensor's size (the gradients' tolerance below), plus the step's sensitivity to the gradient. The first step is
    lr g / (|g| + eps), whose slope in g is lr eps / (|g| + eps)^2: a gradient as small as eps (1e-8; a hidden unit
    that one sample barely switches on) turns a rounding difference dg of it into a step difference lr dg / eps."""
    optimizer = getattr(agent_b, f"{name}_optimizer")
    lr, eps = optimizer.param_groups[0]["lr"], optimizer.param_groups[0]["eps"]
    params, grads_a, grads_b = getattr(agent_b, name).parameters(), gradients(agent_a, name), gradients(agent_b, name)
    return [1e-5 * p.detach().abs().max() + 2 * lr * eps * (g_a - g_b).abs() / (g_b.abs() + eps) ** 2
            for p, g_a, g_b in zip(params, grads_a, grads_b)]


gradient_difference = {n: largest_relative_difference(gradients(fused_agent, n), gradients(reference, n))
                       for n in ("actor", "critic", "alpha")}
parameter_difference = {n: largest_relative_difference(getattr(fused_agent, n).parameters(),
                                                       getattr(reference, n).parameters())
                        for n in ("actor", "critic", "critic_target")}
for name, difference in gradient_difference.items():
    print(f"{name:>13}: gradients, fused vs SAC.update, largest relative difference {difference:.1e}")
for name, difference in parameter_difference.items():
    print(f"{name:>13}: parameters after the step, largest relative difference {difference:.1e}")
critic_moved = torch.cat([(p - q).detach().abs().flatten()
                          for p, q in zip(reference.critic.parameters(), start.critic.parameters())])
print(f"how far the step moved the critics' parameters, in units of the learning rate: median "
      f"{float(critic_moved.median()) / SACConfig().lr:.3f}, largest {float(critic_moved.max()) / SACConfig().lr:.3f}")
log_alpha_after = float(fused_agent.log_alpha.detach()), float(reference.log_alpha.detach())
print(f"log alpha after the step: fused {log_alpha_after[0]:.7f}, SAC.update {log_alpha_after[1]:.7f}")
print("statistics:", {k: f"{float(v):.5f} / {float(reference_stats[k]):.5f}" for k, v in fused_stats.items()})
# 1e-5 of each tensor's size: each gradient is a sum over the batch's 256 samples reached through about five layers of
# sums of up to 256 terms, and rounding moves a sum of n terms by about sqrt(n) u (u = 2^-24), so the two updates
# differ by about 2 x 5 x sqrt(256) x u = 1e-5 (tests/test_fused.py)
assert all(difference < 1e-5 for difference in gradient_difference.values())
allowances = {name: adam_first_step_allowance(fused_agent, reference, name) for name in ("actor", "critic")}
# Polyak moves the targets by tau of the critics' new values: tau of the critics' difference, and their own rounding
allowances["critic_target"] = [SACConfig().tau * allowed + 1e-5 * p.detach().abs().max() for allowed, p in
                               zip(allowances["critic"], reference.critic_target.parameters())]
for name, allowed_by_tensor in allowances.items():  # Adam's first step magnifies rounding where a gradient is ~eps
    pairs = zip(getattr(fused_agent, name).parameters(), getattr(reference, name).parameters(), allowed_by_tensor)
    assert all(torch.all((p - q).detach().abs() <= allowed) for p, q, allowed in pairs), name
assert abs(log_alpha_after[0] - log_alpha_after[1]) <= 1e-5 * abs(log_alpha_after[1])
# the statistics, means over the batch, to 1e-5 of their size; 1e-6 for those near zero (the temperature loss is
# exactly 0 at log alpha = 0, q_mean a mean of freshly initialised Q-values of size ~0.1)
assert all(abs(float(fused_stats[k] - reference_stats[k])) <= 1e-5 * abs(float(reference_stats[k])) + 1e-6
           for k in reference_stats)

# %% [markdown]
# ### What `tests/test_fused.py` pins
#
# The test pins one fused step equal to one `SAC.update` step in these cases: the default sizes, a fresh and a trained
# optimizer state, a one-dimensional action, a non-symmetric box, terminal and truncated transitions, saturated
# actions and clamped $\log\sigma$, one, two or five critics, a network of three hidden layers with a small batch, a
# batch drawn from the replay buffer, and a fixed temperature. The gradients (held in Adam's moments), the
# statistics, $\log\alpha$ and the target critics agree to within $10^{-5}$ of each tensor's largest entry. From a
# fresh optimizer the parameters agree to that plus the first-order effect of those gradient differences through
# Adam's division by $\sqrt{\hat v} + \epsilon_{\text{Adam}}$, which magnifies rounding where a gradient is as small as
# $\epsilon_{\text{Adam}}$. From a trained optimizer state they meet the plain $10^{-5}$. The test holds three
# consecutive steps through one `FusedUpdate` to the same tolerance.
#
# It also runs both updates for 1,000 steps. Over that many steps any rounding difference grows, so the test measures
# how fast rounding alone makes a run drift. It perturbs a `SAC.update` run by one unit in the last place (one ulp),
# once in one critic weight and once in every weight, and runs each for 1,000 steps; the larger distance from the
# unperturbed run sets the scale. The fused run must stay within three times that distance. So its rounding grows no
# faster than ordinary rounding does and does not accumulate into a bias, though a test this coarse could not catch a
# small bug alone. That is agreement to rounding, not bit-identity, which is why a checkpoint resumes with its own
# update.
#
# ### Does the fused update learn as `SAC.update` does?
#
# Agreement after one step does not settle learning. A rounding-level difference grows until one seed trained with
# the fused update is a different run from the same seed trained with `SAC.update`. So the two updates can only be
# compared as samples of runs: six seeds of each trained HalfCheetah-v5 for 100k steps, with `SACConfig()` but for
# `fused_update`, the plan's `ch04-fused-halfcheetah-100k` and `ch04-reference-halfcheetah-100k`, both by today's
# code.
#
# **The two updates ended at about the same return** (Table 4.2). Their medians differ by about 2%, and their seeds
# interleave (two-sided p = 0.82). That does not show that they are equal (chapter 5's box, *What n seeds can tell
# you*). The test is the exact two-sided Mann-Whitney rank test over the seeds. The comparison was not declared in the
# run plan before the runs, so its p only describes these seeds; it is not a test that could decide the question.
# With six seeds a side, complete separation would give $p = 2/\binom{12}{6} \approx 0.002$.

# %%
update_experiments = {"fused update": "ch04-fused-halfcheetah-100k", "SAC.update": "ch04-reference-halfcheetah-100k"}
finals = {}
for label, name in update_experiments.items():
    run = plan.results(name).get("HalfCheetah-v5")
    for meta in (run or {"meta": []})["meta"]:  # each run took the update it names
        assert meta["sac_config"]["fused_update"] == (label == "fused update"), (name, meta["seed"])
    at_100k = run["returns"][:, list(run["steps"]).index(100_000)] if run and 100_000 in run["steps"] else []
    finals[label] = {int(s): float(r) for s, r in zip(run["seeds"] if run else [], at_100k) if np.isfinite(r)}
planned = {label: len(plan.items_of(name)) for label, name in update_experiments.items()}
complete = all(len(finals[label]) == planned[label] for label in finals)
fused_final, reference_final = (np.array(list(finals[label].values())) for label in update_experiments)
if len(fused_final) >= 2 and len(reference_final) >= 2:
    update_p = stats.rank_test_p(fused_final, reference_final)
    row = {"comparison": "fused update vs SAC.update", "robot": "HalfCheetah-v5, 100k steps",
           "seeds": f"{len(fused_final)} v {len(reference_final)}" + ("" if complete else " (pending: not all in)"),
           "fused (median)": f"{np.median(fused_final):,.0f}", "SAC.update (median)": f"{np.median(reference_final):,.0f}",
           "fused: mean (worst to best)": stats.seeds_cell(fused_final),
           "SAC.update: mean (worst to best)": stats.seeds_cell(reference_final),
           "p (exact rank test, two-sided)": f"{update_p:.2f}"}
    display(Markdown(stats.markdown_table([row])))
if complete:  # the sentences above: medians about 2% apart, interleaved seeds, p = 0.82
    median_gap = abs(np.median(fused_final) - np.median(reference_final)) / np.median(reference_final)
    interleaved = not (fused_final.min() > reference_final.max() or reference_final.min() > fused_final.max())
    assert 0.015 <= median_gap <= 0.03 and interleaved and f"{update_p:.2f}" == "0.82", (median_gap, update_p)
else:
    print("not all twelve runs are committed yet: the comparison above is pending, and its sentences are not checked")
# the plan's declared comparisons (book/runs.toml [[hypothesis]]) that this chapter's text speaks of: none is declared
# for chapter 4. One declared later is a note here, not a failure: the text was written before it
STATED = {}
for name, hypothesis in plan.hypotheses.items():
    if hypothesis.chapter == 4 and name not in STATED:
        print(f"note: {name} is declared for chapter 4 in book/runs.toml, and this chapter's text does not discuss it yet")

# %% [markdown]
# **Table 4.2.** The fused update against `SAC.update`: the return at 100k steps on HalfCheetah-v5, six seeds each,
# shown as mean (worst to best) since there are fewer than eight seeds a side (chapter 5's box).
#
# **How the comparison came about.** The first three fused seeds were first compared with chapter 5's three
# `SAC.update` seeds as they stood before commit 8d1d7d7 (their files were replaced then, and git keeps the old ones).
# By seed, 0, 1 and 2, those ended at 6,067, 4,780 and 5,533, against the fused seeds' 4,094, 4,832 and 4,449: lower,
# but overlapping (p = 0.2). Those runs came from before today's six `SAC.update` seeds. Seed 2's returns at all
# twenty evaluations to 100k are today's seed 2's, while seeds 0 and 1 differ (today 4,958 and 4,783). To compare like
# with like, six seeds of each update were then run by the same code (`book/runs.toml` says so beside them). The cell
# prints where each experiment stands and its seeds, and checks these figures against the committed ones.

# %%
from softac.lab.results import experiment_state

for label, name in update_experiments.items():
    print(experiment_state(plan, name).note())
    print(f"{label:>12} at 100k, seed by seed:", {seed: round(value) for seed, value in finals[label].items()})
# chapter 5's SAC.update seeds 0-2 at 100k as they stood before commit 8d1d7d7 (git show 8d1d7d7^:book/results/mujoco/
# HalfCheetah-v5_seed{0,1,2}.csv), and the fused seeds 0-2 they were first compared with
EARLIER_REFERENCE = {0: 6066.97, 1: 4780.05, 2: 5533.48}
FIRST_FUSED = {0: 4094.45, 1: 4831.8, 2: 4449.18}
first_p = stats.rank_test_p(np.array(list(FIRST_FUSED.values())), np.array(list(EARLIER_REFERENCE.values())))
print(f"the first look, fused seeds 0-2 against the earlier SAC.update seeds 0-2: p = {first_p:.2f}")
assert f"{first_p:.1f}" == "0.2"
if complete:  # the paragraph's figures, against today's committed seeds
    assert {s: round(finals["fused update"][s], 2) for s in FIRST_FUSED} == FIRST_FUSED
    assert round(finals["SAC.update"][2], 2) == EARLIER_REFERENCE[2]  # seed 2: the same returns today
    assert all(round(finals["SAC.update"][s]) != round(EARLIER_REFERENCE[s]) for s in (0, 1))
    assert [round(finals["SAC.update"][s]) for s in (0, 1)] == [4958, 4783]
else:
    print("the comparison is pending: the paragraph's figures are not checked against today's seeds")

# %% [markdown]
# ### What an update costs
#
# One SAC update at HalfCheetah's sizes (17 observations, 6 actions, 256x256 networks, batch 256, two critics) is a
# fixed amount of matrix-product work. A layer with $n_\text{in}$ inputs and $n_\text{out}$ outputs costs
# $n_\text{in} n_\text{out}$ multiply-adds per sample in its forward pass. Its backward pass costs as many again for
# each gradient it computes: one for its weights, and one for its input. The cell counts them pass by pass, the way
# `benchmarks/speed.py` does.
#
# Dividing a CPU's rate for 256x256 products by this count gives a bound: the most updates per second there could be if
# every product ran at that rate and nothing else took time. `benchmarks/speed.py` measured that rate on a 2-thread CPU
# and timed three learners there with the same settings. `book/results/speed.json` holds its figures, and "The speed
# figures" below says where they came from. **Claims:** there the bound was about 320 updates per second. The fused
# update reached about half of it, `SAC.update` about 40%, and Stable-Baselines3's SAC under a third. With the fused
# update, softac took about twice as many environment steps per second as Stable-Baselines3, and about 1.4-1.5x as
# many with `SAC.update`. The fused update was about 1.35x as fast as `SAC.update`.

# %%
speed = json.loads(Path("results/speed.json").read_text())
B, obs_dim, act_dim, hidden = 256, 17, 6, 256  # HalfCheetah's sizes, SACConfig()'s networks and batch
critics = 2 * ((obs_dim + act_dim) * hidden + hidden * hidden + hidden)  # both critics, one forward, per sample
actor = obs_dim * hidden + hidden * hidden + hidden * 2 * act_dim  # one actor forward; its head gives mean, log sigma
multiply_adds = {  # per sample
    "1. target: the actor on s', the target critics on (s', a')": actor + critics,
    "2. critic step: forward, weight gradients, input gradients of layers 2-3": 2 * critics + 2 * (hidden**2 + hidden),
    "3. actor step: the actor on s, the critics on its action": actor + critics,
    "3. actor step: back through the critics to a, then through the actor": critics + actor + hidden**2 + hidden * 2 * act_dim,
}
flop = {name: 2 * B * n for name, n in multiply_adds.items()}  # a multiply-add is two floating-point operations
update_gflop = sum(flop.values()) / 1e9
for name, f in flop.items():
    print(f"{name:<78} {f / 1e6:6.1f} MFLOP {f / sum(flop.values()):4.0%}")
print(f"{'one update':<78} {update_gflop * 1e3:6.1f} MFLOP (the file: {speed['update_gflop']} GFLOP)")
bound = speed["fp32_bound_updates_per_s"]
sb3_fraction = speed["sb3_updates_per_s"] / bound
print(f"\n256x256 products at {speed['matmul_gflops_256']} GFLOP/s: a bound of {bound} updates/s")
print(f"bare updates at the bound: fused {speed['fraction_of_bound']:.0%}, SAC.update "
      f"{speed['fraction_of_bound_reference']:.0%}, Stable-Baselines3 {sb3_fraction:.0%}")
print(f"environment steps/s against Stable-Baselines3's: {speed['ratio']:.2f}x with the fused update, "
      f"{speed['ratio_reference']:.2f}x with SAC.update")
speedup = {"environment steps": speed["softac_env_steps_per_s"] / speed["softac_reference_env_steps_per_s"],
           "bare updates": speed["softac_updates_per_s"] / speed["softac_reference_updates_per_s"]}
print("fused against SAC.update:", {name: f"{x:.2f}x" for name, x in speedup.items()})
assert round(update_gflop, 3) == speed["update_gflop"]  # the hand count is the benchmark's
assert abs(speed["matmul_gflops_256"] / speed["update_gflop"] - bound) < 0.01 * bound and 300 <= bound <= 340
actor_step = sum(f for name, f in flop.items() if name.startswith("3."))  # the sentence under the cell
assert actor_step > flop[list(flop)[1]] > flop[list(flop)[0]]  # actor step > critic step > target
# the rounded statements above, against the file (a re-measured file that disagrees fails here)
assert 0.45 <= speed["fraction_of_bound"] <= 0.6  # "about half"
assert 0.35 <= speed["fraction_of_bound_reference"] <= 0.5 and sb3_fraction < 1 / 3  # "about 40%", "under a third"
assert 1.8 <= speed["ratio"] <= 2.2 and 1.35 <= speed["ratio_reference"] < 1.55  # "about 2x", "about 1.4-1.5x"
assert abs(speedup["bare updates"] - 1.35) < 0.05 and abs(speedup["environment steps"] - 1.35) < 0.05

# %% [markdown]
# The actor step is the largest pass: it runs forward through both networks and then back through both. The critic step
# is next, and the target costs least.
#
# `benchmarks/speed.py` also timed the fused update phase by phase, reading the clock as each phase ends (on the CPU
# every operation has finished by then). **Claims:** the two gradient steps take most of the time (over half), and the
# temperature step and Polyak averaging almost none (under 5% together).

# %%
phases = speed["fused_phase_us"]
total_us = sum(phases.values())
fig, ax = plt.subplots(figsize=(7, 2.8))
ax.barh(list(phases)[::-1], [us / 1000 for us in phases.values()][::-1])
ax.set(xlabel="ms per update", title="one fused update at HalfCheetah's sizes, phase by phase")
plt.tight_layout()
plt.show()
for phase, us in phases.items():
    print(f"  {phase:<26} {us:6d} us  {us / total_us:4.0%}")
print(f"  {'total':<26} {total_us:6d} us")
matrix_steps = phases["2. critic step"] + phases["3. actor step"]
assert matrix_steps / total_us > 0.5  # the two gradient steps are most of it, the temperature and Polyak almost nothing
assert (phases["4. temperature step"] + phases["5. Polyak"]) / total_us < 0.05

# %% [markdown]
# **Figure 4.8.** The time of one fused update at HalfCheetah's sizes, phase by phase, from `book/results/speed.json`.
# One actor forward on $[s'; s]$ serves both the target and the actor step, so it is a phase of its own.
#
# **Why an update runs below its bound.** Besides its arithmetic, an update pays for every operation. Torch dispatches
# each one and allocates its output, and autograd records a node of its graph with the tensors it saves. Then three
# `Optimizer.step()` calls run their Python. **Claim:** `SAC.update` runs 28 matrix products and about 260 operations
# in all; the fused update runs 19 and fewer. The cell counts them (a count, not a timing, so it does not depend on
# the CPU).

# %%
from torch.utils._python_dispatch import TorchDispatchMode


class CountOps(TorchDispatchMode):
    """Counts the aten operations dispatched inside the block, autograd's backward included."""

    def __init__(self):
        super().__init__()
        self.total = self.matrix_products = 0

    def __torch_dispatch__(self, func, types, args=(), kwargs=None):
        self.total += 1
        self.matrix_products += func.overloadpacket.__name__ in ("mm", "addmm", "bmm", "baddbmm")
        return func(*args, **(kwargs or {}))


counted = SAC(17, -np.ones(6), np.ones(6), SACConfig(), seed=0)
count_batch = halfcheetah_batch(counted)
fused_count_update = FusedUpdate(counted, 256)
counted.update(count_batch)  # a first step of each, so that Adam's lazily created state is not counted
fused_count_update(count_batch)
op_counts = {}
for name, one_update in [("SAC.update", lambda: counted.update(count_batch)),
                         ("fused update", lambda: fused_count_update(count_batch))]:
    with CountOps() as ops:
        one_update()
    op_counts[name] = ops
    print(f"{name:>12}: {ops.total} aten operations (views included), {ops.matrix_products} of them matrix products")
assert (op_counts["SAC.update"].matrix_products, op_counts["fused update"].matrix_products) == (28, 19)
assert 240 <= op_counts["SAC.update"].total <= 280 and op_counts["fused update"].total < op_counts["SAC.update"].total

# %% [markdown]
# `SAC.update`'s 28 matrix products follow from its structure, one per layer and pass:
#
# * **15 in five forward passes** of three layers each. They are the actor on $s'$ and the target critics for the
#   target, the critics for their loss, and the actor on $s$ and the critics on its action for the policy loss.
# * **5 in the critics' backward**: three weight gradients, and the input gradients of layers 2 and 3.
# * **3 in the backward through the critics** to the action.
# * **5 in the actor's backward**: three weight gradients and two input gradients.
#
# The fused update runs nine fewer matrix products, but they are not nine products' worth of arithmetic. Three go
# because the actor runs once, on the stacked batch $[s'; s]$, instead of twice; one product on twice the rows does
# the same arithmetic as two. Six go because each critic's last layer has a single output, so a multiply and a sum do
# its work. Only one change saves arithmetic: going back through the critics to the action, the fused update
# multiplies by the first layer's action columns only, where autograd computes the gradient for the whole input
# $[s, a]$.
#
# Much of softac's speed comes from structure, in `SAC.update` as much as in the fused update:
#
# * **Twin critics as one ensemble.** `EnsembleCritic` runs one batched product per layer for both critics, with one
#   optimizer. The products cost the same as two networks; what is saved is dispatch, and the code is shorter.
# * **The actor's gradient through `torch.autograd.grad`**, restricted to the actor's parameters. The backward pass
#   through the critics computes gradients with respect to the action only. A plain `policy_loss.backward()` would also
#   compute the critics' weight gradients, and then throw them away.
# * **No host synchronisation in the update.** It returns tensors; the training loop converts them only when it logs.
# * **One gather per minibatch.** The buffer keeps a transition's fields side by side in one preallocated tensor.
# * **A batch-1 `act()` that skips torch.** For one observation on the CPU, the actor runs as three numpy
#   matrix-vector products over views of its weights (they follow every update, with no copy).
# * **The thread count is measured, not guessed.** While training, `softac.threads` picks torch's thread count by
#   timing the candidates, since the best count depends on the load.
#
# ### The speed figures
#
# `benchmarks/speed.py` times three learners in one process with the same hyperparameters, interleaved in chunks:
# softac with its default fused update, softac with `SAC.update` (`SACConfig(fused_update=False)`), and
# Stable-Baselines3. It writes `book/results/speed.json`. Every speed figure in this chapter is that file's, measured
# on the machine it names, which need not be the one running this notebook. The exceptions are the operation counts
# and the `act()` timing below, taken live, and the figures marked as anecdotes, which no file records. The cell
# prints the file and both machines, and checks this section's statements against the file.

# %%
for key, value in speed.items():
    print(f"{key:>34}: {value}")
cpuinfo = Path("/proc/cpuinfo").read_text().splitlines() if Path("/proc/cpuinfo").exists() else []
here = next((line.split(":", 1)[1].strip() for line in cpuinfo if line.startswith("model name")), platform.processor())
flags = set(next((line.split(":", 1)[1].split() for line in cpuinfo if line.startswith("flags")), []))
isa = ", ".join(f"{f} {'yes' if f in flags else 'no'}" for f in ("avx2", "avx512f", "amx_tile")) if flags else "unknown"
print(f"\nthe file was measured on: {speed['cpu']}, {speed['threads']} threads, torch {speed['torch']}, {speed['date']}")
print(f"this notebook runs on:    {here} ({isa}), {torch.get_num_threads()} threads, torch {torch.__version__}")
update_cap = bound / speed["sb3_updates_per_s"]
print(f"an update at the bound would be {update_cap:.1f}x Stable-Baselines3's")
per_update_us = {"phase loop": total_us, "environment-step loop (an env step and act() included)":
                 1e6 / speed["softac_env_steps_per_s"],
                 "bare-update loop": 1e6 / speed["softac_updates_per_s"]}
bare_us = {"SAC.update": 1e6 / speed["softac_reference_updates_per_s"], "Stable-Baselines3": 1e6 / speed["sb3_updates_per_s"]}
other_us = {name: 1e6 / speed[f"{key}_env_steps_per_s"] - bare_us[name]
            for name, key in [("SAC.update", "softac_reference"), ("Stable-Baselines3", "sb3")]}
print("the fused update timed three ways (us each, replay sampling included):",
      {name: round(us) for name, us in per_update_us.items()})
print("an environment-step loop's time per step less the bare-update loop's, the other learners:",
      {name: f"{us:+.0f} us ({us / bare_us[name]:+.1%})" for name, us in other_us.items()})
fraction = {name: 1e6 / us / bound for name, us in per_update_us.items()}
print("the fused update's fraction of the fp32 bound by each:", {name: round(f, 2) for name, f in fraction.items()})
print(f"phase loop against SAC.update's bare updates: {1e6 / total_us / speed['softac_reference_updates_per_s']:.2f}x")
# the statements below: the three timings agree to within 3%; the fused update reaches 0.50-0.53 of the bound by each;
# the other two learners' environment-step loops ran faster per step than their bare-update loops, by 2.6% and 3.7%
assert max(per_update_us.values()) / min(per_update_us.values()) < 1.03
assert 0.50 <= min(fraction.values()) and max(fraction.values()) <= 0.53
assert [f"{-us / bare_us[name]:.1%}" for name, us in other_us.items()] == ["2.6%", "3.7%"], other_us
assert speed["fraction_of_bound"] > speed["fraction_of_bound_reference"] and update_cap < 6
assert speed["softac_act_us_p50_p99"][0] < speed["sb3_predict_us_p50_p99"][0] / 5  # "a fifth of predict's, or less"

# %% [markdown]
# The file times the fused update three ways: the phase loop of Figure 4.8, the bare-update loop (rounds of 50
# updates, rotating between the three learners) and the environment-step loop, whose time per step also holds an
# environment step and an `act()`. The three agree to within 3%, at about 51-52% of the fp32 bound (the file's
# `fraction_of_bound` is the bare-update loop's). They ran at different moments of one run on a shared virtual
# machine, and its timing noise is up to about 4%. For `SAC.update` and Stable-Baselines3 the environment-step loop
# even took 2.6% and 3.7% *less* time per step than the bare-update loop, which it contains. The same noise is why the fused
# update's speed-up over `SAC.update` reads 1.33x by environment steps and 1.38x by bare updates: both are 1.35x to
# within it. (An earlier version of the benchmark, which ran each learner's bare updates in one block instead of in
# rotating rounds, once had the fused bare-update loop 10-20% *slower* than the environment-step loop.)
#
# Three runs of the benchmark on the file's machine gave ratios to Stable-Baselines3 of 2.00 (with the earlier
# block-wise bare-update loop), 1.92 and 1.96 with the fused update. The committed file is the 1.96 run, so "about
# twice" means 1.9-2.0x there, not reliably 2x. The file's `act()` at batch 1 took a fifth of the time of
# Stable-Baselines3's `predict`, or less.
#
# In a profile of the fused update on the file's machine (an anecdote: `torch.profiler`, not recorded in the file),
# batched and plain matrix products took about 70% of its time. If so, its 19 matrix products are most of it, running
# well below the 256x256 benchmark's rate, and its elementwise passes and Adam are the rest. There is no such profile
# of `SAC.update`, so this book does not say how much of its extra time was dispatch and autograd's bookkeeping and
# how much its nine extra matrix products.
#
# What did not pay, and is not recorded: fused, foreach and plain Adam inside `SAC.update` differed by under 6%. And
# `torch.compile` of the whole update, of the two losses, and of the losses with the noise passed in (inductor, default
# and max-autotune) was 3-12% *slower* than eager. Those were one-off timings that neither the file nor a script here
# records: an anecdote, not a measurement.
#
# The file's author describes its machine as a 2-core AMD EPYC virtual machine with AVX2 but no AVX-512 or AMX. The
# file records only the model name, so the same name printed above for this machine does not make it the same CPU. A
# CPU with AVX-512 or AMX, or a GPU, moves every one of these figures; they do not carry over without rerunning
# `benchmarks/speed.py`. The benchmark fixes torch at 2 threads, where training lets `softac.threads` choose.
#
# The batch-1 `act()` has two paths in softac: numpy for a single observation on the CPU, torch for a batch. The cell
# below times both on the machine running this notebook, for the HalfCheetah-sized actor (the median of many calls,
# the two paths in alternating rounds so that a change in the load hits both alike). The numpy path is the faster
# wherever most calls run undisturbed; on a machine so busy that they do not, the cell says so instead of comparing.

# %%
timed = SAC(17, -np.ones(6), np.ones(6), SACConfig())
one_obs = np.random.default_rng(0).normal(size=17).astype(np.float32)
act_paths = {"numpy": lambda: timed.act(one_obs), "torch": lambda: timed.act(one_obs[None])}
rounds, calls = (6, 50) if QUICK else (20, 150)
times = {name: [] for name in act_paths}
for fn in act_paths.values():  # warm-up, untimed
    for _ in range(50):
        fn()
for _ in range(rounds):
    for name, fn in act_paths.items():
        for _ in range(calls):
            began = time.perf_counter()
            fn()
            times[name].append(time.perf_counter() - began)
numpy_us, torch_us = (float(np.median(times[name]) * 1e6) for name in act_paths)
print(f"act() at batch 1, here: numpy path {numpy_us:.0f} us, torch path {torch_us:.0f} us ({torch_us / numpy_us:.1f}x); "
      f"the file: softac {speed['softac_act_us_p50_p99'][0]} us, SB3 predict {speed['sb3_predict_us_p50_p99'][0]} us")
undisturbed = all(np.median(t) < 2 * np.min(t) for t in times.values())  # most calls near each path's fastest
if undisturbed:
    assert numpy_us < torch_us  # the reason the numpy path exists
else:
    print("most calls ran more than twice as long as the fastest (the machine's cores are busy): the two medians are "
          "the load's, and their order is not checked on this run")
