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
# # Chapter 4. Continuous SAC
#
# Chapters 2 and 3 solved the maximum-entropy problem exactly with tables. Here the tables become neural networks
# and the exact steps become stochastic gradient steps on sampled transitions, which is Soft Actor-Critic as in
# "Soft Actor-Critic Algorithms and Applications" (Haarnoja et al., 2018): twin soft Q-functions, a tanh-squashed
# Gaussian actor, Polyak-averaged target critics, and a learned temperature.
#
# ## From tables to function approximation
#
# **Soft policy evaluation** becomes regression of $Q_{\theta_j}$ ($j = 1, 2$) onto a one-sample estimate of the
# soft Bellman backup of chapter 2, using transitions $(s, a, r, s', d)$ from a replay buffer $\mathcal D$:
#
# $$ y = r + \gamma (1 - d) \Big( \min_{j=1,2} Q_{\bar\theta_j}(s', a') - \alpha \log \pi_\phi(a' \mid s') \Big), \quad a' \sim \pi_\phi(\cdot \mid s'), \tag{soft-q-target} $$
#
# $$ J_Q(\theta_j) = \mathbb{E}_{(s,a,r,s',d) \sim \mathcal{D}}\Big[\tfrac12 \big(Q_{\theta_j}(s, a) - y\big)^2\Big]. \tag{soft-q-loss} $$
#
# Three details are easy to get wrong. $d$ is *termination*, not the end of an episode: a time-limit truncation
# still has a future, so it bootstraps. The entropy term sits inside the $(1-d)$ mask: a terminal state takes no
# further actions, so there is no entropy to collect (chapter 2's terminal states were worth exactly 0). And $a'$ comes
# from the *current* policy: SAC has target critics but no target policy.
#
# **Soft policy improvement** of chapter 2 set $\pi \propto \exp(Q/\alpha)$, which has no closed form for a
# neural Gaussian. SAC instead minimises the KL divergence to it, which up to a constant is
#
# $$ J_\pi(\phi) = \mathbb{E}_{s \sim \mathcal{D},\, \varepsilon \sim \mathcal{N}(0, I)}\Big[\alpha \log \pi_\phi(a_\phi(\varepsilon; s) \mid s) - \min_{j} Q_{\theta_j}(s, a_\phi(\varepsilon; s))\Big], \tag{policy-loss} $$
#
# with the action written as a differentiable function of noise (chapter 1's reparameterisation trick),
# $a_\phi(\varepsilon; s) = c + \sigma_a \tanh(\mu_\phi(s) + \sigma_\phi(s)\,\varepsilon)$, where $c$ and $\sigma_a$ are the
# centre and half-width of the action box $[\text{low}, \text{high}]$.
#
# ## The tanh correction
#
# A Gaussian has unbounded support; actions do not. Squash $u \sim \mathcal{N}(\mu, \sigma^2)$ by $\tanh$ and rescale:
# $a = c + \sigma_a \tanh(u)$. For an invertible map the change of variables gives
# $\log \pi(a|s) = \log \mathcal N(u) - \log |\det \partial a / \partial u|$, and the Jacobian is diagonal with entries
# $\sigma_{a,i}(1 - \tanh^2 u_i)$:
#
# $$ \log \pi(a \mid s) = \log \mathcal{N}(u; \mu, \sigma^2) - \sum_i \log\big(1 - \tanh^2 u_i\big) - \sum_i \log \sigma_{a,i}. \tag{tanh-log-prob} $$
#
# In float32, $\tanh(u)$ rounds to exactly $\pm 1$ for $|u| \gtrsim 9$, and $\log(1 - \tanh^2 u) = \log 0 = -\infty$. Since
# $1 - \tanh^2 u = \operatorname{sech}^2 u = 4/(e^u + e^{-u})^2$,
#
# $$ \log(1 - \tanh^2 u) = 2\big(\log 2 - u - \operatorname{softplus}(-2u)\big), \tag{tanh-correction} $$
#
# which is exact and finite for every $u$.
#
# ## Why two critics, why target networks
#
# The actor climbs $Q$, so wherever $Q$ overestimates, the actor goes there, and the bootstrapped target carries the
# error into other states. Taking the minimum of two independently initialised critics (clipped double-Q, from TD3)
# counters this upward bias. The target critics $\bar\theta$ follow the online ones slowly,
#
# $$ \bar\theta \leftarrow (1 - \tau)\,\bar\theta + \tau\, \theta, \quad \tau = 0.005, \tag{polyak} $$
#
# so that the regression target does not move with every gradient step.
#
# ## The learned temperature
#
# Chapter 3's stationary dual descent, with $\bar{\mathcal H} = -|A|$, one step per update, as a batch mean:
#
# $$ J(\log\alpha) = \mathbb{E}_{s\sim\mathcal{D}, a\sim\pi}\big[-\log\alpha\,(\log\pi(a|s) + \bar{\mathcal H})\big]. \tag{log-temperature-loss} $$
#
# ## The algorithm box, and the code beside it
#
# > **for** each environment step: $a \sim \pi_\phi(\cdot|s)$ (uniform for the first 5000 steps); step the environment; store $(s, a, r, s', \text{terminated}, \text{truncated})$ in $\mathcal D$
# > &nbsp;&nbsp;**for** each gradient step (one per environment step), on a minibatch of 256 from $\mathcal D$:
# > 1. compute the critic targets $y$ — eq. (soft-q-target)
# > 2. $\theta_j \leftarrow \theta_j - \lambda \nabla J_Q(\theta_j)$ for $j = 1, 2$ — eq. (soft-q-loss)
# > 3. $\phi \leftarrow \phi - \lambda \nabla J_\pi(\phi)$ — eq. (policy-loss)
# > 4. $\log\alpha \leftarrow \log\alpha - \lambda \nabla J(\log\alpha)$ — eq. (log-temperature-loss)
# > 5. $\bar\theta_j \leftarrow (1-\tau)\bar\theta_j + \tau\theta_j$ — eq. (polyak)
#
# The update in `softac.sac`, line for line:

# %%
import inspect
from pathlib import Path

import matplotlib.pyplot as plt
import numpy as np
import torch
from torch.distributions import AffineTransform, Normal, TanhTransform, TransformedDistribution

from softac import distributions, quick_mode
from softac.plotting import by_seed, plot_learning_curves, read_csv
from softac.sac import SAC, SACConfig
from softac.train import train

QUICK = quick_mode()
print(inspect.getsource(SAC.update))
print(inspect.getsource(SAC.soft_q_target))
print(inspect.getsource(SAC.critic_loss))
print(inspect.getsource(SAC.policy_loss))

# %% [markdown]
# The hyperparameters are one set for every task, the paper's:

# %%
print(SACConfig())

# %% [markdown]
# ## Experiment 1: the tanh-Gaussian log-probability
#
# **Claims:** `softac.distributions.squashed_sample` agrees with `torch.distributions` (Normal, then TanhTransform,
# then an affine map onto $[0, 5]$) wherever the latter is numerically stable; and where actions saturate, the naive
# formula returns $-\infty$ while ours stays finite.

# %%
print(inspect.getsource(distributions.log_one_minus_tanh_sq))
torch.manual_seed(0)
low, high = torch.tensor([0.0]), torch.tensor([5.0])
scale, center = (high - low) / 2, (high + low) / 2
means = torch.linspace(-12, 12, 400).unsqueeze(-1)
log_std = torch.full_like(means, -1.0)
action, ours = distributions.squashed_sample(means, log_std, scale, center)
reference = TransformedDistribution(Normal(means, log_std.exp()), [TanhTransform(), AffineTransform(center, scale)]).log_prob(action).sum(-1)
u = means + log_std.exp() * torch.randn_like(means)
fig, ax = plt.subplots(1, 2, figsize=(11, 3.5))
ax[0].plot(means.squeeze(), ours, label="softac", lw=3, alpha=0.6)
ax[0].plot(means.squeeze(), reference, "--", label="torch.distributions")
ax[0].set(xlabel=r"pre-squash mean $\mu$", ylabel=r"$\log\pi(a|s)$", title="log-prob of a sample, action bounds [0, 5]")
ax[0].legend()
grid = torch.linspace(0, 30, 300)
ax[1].plot(grid, torch.log(1 - torch.tanh(grid) ** 2), label=r"naive $\log(1-\tanh^2 u)$")
ax[1].plot(grid, distributions.log_one_minus_tanh_sq(grid), "--", label="eq. (tanh-correction)")
ax[1].set(xlabel="u", title="the naive form falls off a cliff at |u| ~ 9")
ax[1].legend()
plt.tight_layout()
plt.show()
stable = (action > low + 1e-3).squeeze() & (action < high - 1e-3).squeeze()
print(f"max |softac - torch.distributions| where stable ({int(stable.sum())} of 400): {(ours - reference)[stable].abs().max():.2e}")
print("non-finite values: naive", int((~torch.isfinite(torch.log(1 - torch.tanh(grid) ** 2))).sum()),
      "| ours", int((~torch.isfinite(distributions.log_one_minus_tanh_sq(grid))).sum()))
assert (ours - reference)[stable].abs().max() < 5e-3 and torch.isfinite(ours).all()

# %% [markdown]
# ## Experiment 2: why the minimum of two critics
#
# A critic's estimate is the truth plus error. The actor picks the action that *looks* best, so it harvests the
# positive errors: $\mathbb E[\max_a (Q(a) + \epsilon_a)] > \max_a Q(a)$. **Claim:** with independent estimation noise,
# the bias of a single critic's maximum is positive and grows with the noise; the minimum of two independent critics
# at the chosen action cuts it, at the price of a smaller downward bias.

# %%
rng = np.random.default_rng(0)
true_q = np.zeros(20)  # 20 actions, all truly worth 0
noise_levels = np.linspace(0, 1, 11)
single, clipped = [], []
for sd in noise_levels:
    e1, e2 = rng.normal(0, sd, (2, 20000, 20))
    pick = np.argmax(true_q + e1, axis=1)  # the actor follows critic 1
    single.append((true_q + e1)[np.arange(20000), pick].mean())
    clipped.append(np.minimum(true_q + e1, true_q + e2)[np.arange(20000), pick].mean())
fig, ax = plt.subplots(figsize=(6, 3.5))
ax.plot(noise_levels, single, marker="o", label="one critic: Q1 at argmax Q1")
ax.plot(noise_levels, clipped, marker="o", label="clipped: min(Q1, Q2) at argmax Q1")
ax.axhline(0, c="k", lw=1)
ax.set(xlabel="critic noise (std)", ylabel="bias of the value the actor sees", title="overestimation and its clipping")
ax.legend()
plt.show()
assert single[-1] > 1.0 and abs(clipped[-1]) < single[-1] / 3

# %% [markdown]
# ## Experiment 3: SAC on Pendulum
#
# Pendulum-v1: swing a pendulum up and hold it, torque in $[-2, 2]$, 200 steps an episode, return between about
# $-1600$ (flailing) and $0$. **Claim (full mode, and `tests/test_learning.py`):** with the default hyperparameters,
# the mean deterministic return reaches $-300$ within 10k environment steps and stays there (the evaluations at
# 8k, 9k and 10k steps average at least $-300$; a single evaluation can dip when one of its 10 episodes fails). In quick mode the run is a few
# hundred steps on small networks, which checks the loop and the logs, not learning.

# %%
if QUICK:
    steps, config, eval_every = 600, SACConfig(hidden=(64, 64), random_steps=300, batch_size=64), 300
else:
    steps, config, eval_every = 15_000, SACConfig(), 1_000
run_dir = Path("runs/chapter4_pendulum")
result = train("Pendulum-v1", steps=steps, seed=0, out=run_dir, config=config, eval_every=eval_every,
               eval_episodes=10 if not QUICK else 2, log_every=250 if not QUICK else 50, progress=not QUICK)
ev, tr = read_csv(run_dir / "eval.csv"), read_csv(run_dir / "train.csv")
fig, ax = plt.subplots(1, 3, figsize=(14, 3.5))
ax[0].plot(ev["step"], ev["return_mean"], marker="o")
ax[0].fill_between(ev["step"], ev["return_min"], ev["return_max"], alpha=0.2)
ax[0].axhline(-300, ls="--", c="gray", lw=1)
ax[0].set(xlabel="environment step", ylabel="return (10 deterministic episodes)", title="return")
ax[1].semilogy(tr["step"], tr["alpha"])
ax[1].set(xlabel="environment step", title=r"temperature $\alpha$")
ax[2].plot(tr["step"], tr["entropy"])
ax[2].axhline(-1, ls="--", c="gray", lw=1, label=r"target $-|A|$")
ax[2].set(xlabel="environment step", title=r"entropy estimate $-\log\pi$")
ax[2].legend()
plt.tight_layout()
plt.show()
final = ev["return_mean"][-1]
print(f"final mean return {final:.1f}; learning ran at {result['learning_steps_per_s'] or float('nan'):.0f} env steps/s")
if not QUICK:
    up_to_10k = ev["return_mean"][ev["step"] <= 10_000]
    assert up_to_10k.max() >= -300 and up_to_10k[-3:].mean() >= -300

# %% [markdown]
# ### Five seeds
#
# `python benchmarks/pendulum_seeds.py` trains five seeds for 15k steps each and writes `book/results/pendulum_sac.csv`;
# when that file is present we plot it: the mean over seeds with the band from the worst to the best seed.

# %%
results_file = Path("results/pendulum_sac.csv")
if results_file.exists():
    steps_done, returns, seeds = by_seed(read_csv(results_file))
    fig, ax = plt.subplots(figsize=(6, 3.5))
    plot_learning_curves(ax, steps_done, returns, label=f"SAC, {len(seeds)} seeds")
    ax.set(xlabel="environment step", ylabel="deterministic return", title="Pendulum-v1")
    ax.legend()
    plt.show()
    print("final return by seed:", dict(zip(seeds.astype(int).tolist(), returns[:, -1].round(1).tolist())),
          f"at step {int(steps_done[-1])}; median {np.median(returns[:, -1]):.1f}")
else:
    print("no results file yet: run python benchmarks/pendulum_seeds.py")

# %% [markdown]
# ## Where the time goes, and what made it fast
#
# One SAC update at the standard sizes (HalfCheetah: 17 observations, 6 actions, 256x256 networks, batch 256,
# twin critics) is about 0.58 GFLOP of matrix products: a forward pass of the actor and target critics for the
# target, forward and backward passes of the critics for their loss, and a forward pass plus a backward pass
# *through* the critics (to the action, not into their weights) for the actor. Divided into the matrix-product
# rate of the machine, that gives an upper bound on updates per second. `benchmarks/speed.py` measures it all in one
# process, interleaving softac and Stable-Baselines3 with the same hyperparameters; its last output is
# `book/results/speed.json`:

# %%
speed_file = Path("results/speed.json")
if speed_file.exists():
    import json

    speed = json.loads(speed_file.read_text())
    for key, value in speed.items():
        print(f"{key:>32}: {value}")
else:
    print("no results/speed.json yet: run python benchmarks/speed.py")

# %% [markdown]
# What the structure of `softac.sac` buys, and what did not pay (all measured on the 2-core CPU named above):
#
# * **Twin critics as one ensemble** (`EnsembleCritic`: one batched matmul per layer for both critics, one optimizer).
#   The matrix products cost the same as two separate networks; what is saved is dispatch, and the code is shorter.
# * **The actor's gradient through `torch.autograd.grad`**, restricted to the actor's parameters: the backward pass
#   through the critics computes gradients with respect to the action only, never the critics' weight gradients that
#   a plain `policy_loss.backward()` would compute and then throw away.
# * **No host synchronisation in the update**: it returns tensors; the training loop converts them only when it logs.
# * **One gather per minibatch**: the buffer keeps a transition's fields side by side in one preallocated tensor.
# * **A batch-1 `act()` that skips torch**: for one observation on the CPU the actor runs as three numpy
#   matrix-vector products over views of its weights (they follow every update, no copy). Latency fell from about
#   340 us to about 60 us at the median, against about 590 us for Stable-Baselines3's `predict`.
# * **What did not pay here:** fused versus foreach versus plain Adam differed by under 6%; `torch.compile` of the
#   whole update, of the two losses, and of the losses with the noise passed in (inductor, default and max-autotune)
#   was 3-12% *slower* than eager on this CPU.
#
# The result: about 1.5x Stable-Baselines3's environment steps per second, at about half of the fp32 bound. On
# this CPU (2 cores, AVX2, no AVX-512 or AMX, about 79 GFLOP/s on 256x256 fp32 products) both learners spend most of
# their time in matrix products already, so the ratio is capped well below the 2-3x one might hope for: the bare
# Stable-Baselines3 update already runs at over a third of the bound.

# %% [markdown]
# ## What the measurements support
#
# * The log-probability matches `torch.distributions` where that is stable and stays finite where it is not
#   (Experiment 1); `tests/test_sac.py` pins this and the other contracts: truncation bootstraps and termination does
#   not, the next action comes from the current policy, the actor and the target use the minimum of the twin critics,
#   Q outputs are `(E, B)` and a `(B, 1)` target is rejected, targets start as copies and move by exactly $\tau$,
#   the temperature loss is a batch mean that moves $\alpha$ the right way, and runs are reproducible from one seed.
# * Clipped double-Q removes most of the overestimation that a single maximised critic has under noise (Experiment 2);
#   what that does to learning on a real robot is a question for the ablations of chapter 6.
# * SAC solves Pendulum in 10k steps with the paper's hyperparameters, in one seed (the test) and across five
#   (the benchmark, plotted above when present).
#
# ## Exercises
#
# In `exercises/ch04_continuous_sac.py`: `tanh_gaussian_log_prob`, `soft_q_target`, `actor_loss`, and a
# *find the silent bug* exercise: a critic loss that runs and even learns, but is wrong in one line.
# Grade them with `softac grade ch04`.
