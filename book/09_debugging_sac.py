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
# # Chapter 9. Debugging SAC
#
# A SAC run that looks wrong rarely says why: most bugs do not crash, they only learn worse. This chapter builds a
# dashboard you can log on any run, plants ten real bugs one line at a time, and reads each bug's signature off the
# dashboard, so that "this run looks wrong" becomes "suspect this line".
#
# ## The idea
#
# The return is a poor debugger. It is noisy, it lags, and many bugs leave it almost unchanged on an easy task. Worse,
# a bug in SAC rarely raises an error. A wrong sign, a forgotten update or a misplaced mask gives tensors of the right
# shape, and the learner trains on them without complaint.
#
# So we log more than the return. Every quantity on the dashboard has a value it *should* have, and the dashboard
# shows the two side by side. There are three kinds of check:
#
# * **A reading against its target.** The temperature tunes the policy's entropy towards a target; the entropy should
#   sit there. The loop promises one gradient step per environment step; the replay ratio should be 1.
# * **The learner's own view against an independent measurement.** The learner computes its own entropy from its own
#   $\log\pi$. The dashboard measures it again from the actor's outputs, with the book's equations. The critic claims
#   a value for each state and action; the dashboard rolls the policy out and computes what that value really is.
# * **Scale and saturation.** The TD error should stay on the scale of one step's reward. The gradient norms have no
#   set value: compare them with a healthy run's, beside which a bug can move them by orders of magnitude. Actions pinned at the edge of the box, or a log-std held by its clamp, mean the policy has left the region
#   where its gradients work.
#
# One rule makes the second kind of check honest. **The dashboard measures with the book's equations, not with the
# learner's code.** Otherwise a learner with a bug in its log-probability would measure its own entropy with that bug,
# and find it fine. In softac, the book's equations are the library's functions, which chapter 4's unit tests pin. A
# bug planted in one agent leaves them alone. A bug in those functions themselves is for their unit tests to catch.
#
# Most rules below compare a run with **a healthy one**. That is a run you trust, of the same code and settings: this
# chapter's committed healthy runs, or your code on a task it is known to learn (Pendulum at 15k steps costs a few
# CPU-minutes: Table 9.1 prices it).
#
# The dashboard must also not change the run it watches. It draws its own random numbers from generators of its own,
# and runs its episodes in environments of its own. A run trains the same, bit for bit, with it or without it.

# %% [markdown]
# ## What the dashboard reads
#
# Each reading covers one **evaluation window**: the environment steps since the previous evaluation.
#
# **Temperature and entropy.** The window's updates report the temperature $\alpha$ they used and the entropy they
# computed, $\mathcal H_{\text{learner}} = -\overline{\log\pi}$ over their batches. The dashboard measures the entropy
# again on a **probe batch** $\mathcal P$ of 256 states from the replay buffer, four samples each. It uses chapter 4's
# normalised units: the density of the squashed action $\tilde a \in (-1, 1)^{\dim A}$, before it is scaled to the box.
#
# $$ \begin{aligned} \hat{\mathcal H} &= -\frac{1}{4|\mathcal P|}\sum_{s \in \mathcal P} \sum_{k=1}^{4} \log \pi(\tilde a_k \mid s), \\
# \tilde a_k &= \tanh(u_k), \\
# u_k &= \mu(s) + \sigma(s)\,\varepsilon_k, \end{aligned} \tag{measured-entropy} $$
#
# with $\log\pi$ from eq. (tanh-log-prob). Number the evaluation windows $t = 1, 2, \dots$ The learner's reading averages
# window $t$; the measured one is taken at its end. So while the entropy falls, the learner's sits above it with no
# bug at all. The lag is easy to take out: the window's average of a quantity that changes steadily is the mean of
# its two end values. So the gap that should be 0 is
#
# $$ \Delta\mathcal H_t = \mathcal H_{\text{learner}, t} - \tfrac12\big(\hat{\mathcal H}_{t-1} + \hat{\mathcal H}_t\big). \tag{lag-free-gap} $$
#
# A healthy run has $\Delta\mathcal H \approx 0$, and both entropies near the target $\bar{\mathcal H} = -\dim(A)$ once
# the temperature has settled.
#
# **The critic against the truth.** Chapter 6's measurement rolls out the policy. At each visited state and action it
# compares the critic with the discounted soft Monte-Carlo return $G^{\text{soft}}_t$ of eq. (soft-mc-return). The mean
# gap is the bias. The soft return adds its entropy bonus with the book's $\log\pi$, not the learner's. So it is the
# value a correct critic would estimate. A learner with a wrong $\log\pi$ trains its critic towards another value, and
# the bias shows that too.
#
# $$ b = \overline{\min_j Q_{\theta_j}(s_t, a_t) - G^{\text{soft}}_t}. \tag{overestimation} $$
#
# The episodes here run past the task's time limit. We keep stepping $H = \lceil \log 0.01 / \log\gamma \rceil = 459$
# more steps (at $\gamma = 0.99$), so what is cut off from the return of any state before the limit is at most 1% of the
# largest absolute return ($\gamma^H \le 0.01$). (Chapter 6 counted only states $H$ steps before the limit, which leaves
# none of Pendulum's 200.) Five sampled episodes make one reading.
#
# **How well the critic fits its own target.** The TD error is measured on the probe batch, against the learner's
# own target $y$ of eq. (soft-q-target), for each of its $E = 2$ critics.
#
# $$ \delta = \frac{1}{E\,|\mathcal P|} \sum_{j=1}^{E} \sum_{(s,a) \in \mathcal P} \big|Q_{\theta_j}(s, a) - y\big|. \tag{td-error} $$
#
# A small $\delta$ beside a large $b$ is a telling pair: the critic fits its target well, and the target is wrong.
#
# **Gradients, saturation, the clamp.** The dashboard reads the gradient norms of the learner's three losses on the
# probe batch: $\|\nabla_\theta J_Q\|$, $\|\nabla_\phi J_\pi\|$ and $|\partial J / \partial \log\alpha|$. It counts the
# sampled action coordinates at the box's edge.
#
# $$ \begin{aligned} &\text{saturated} = \\
# &\quad \frac{1}{4|\mathcal P| \dim(A)} \sum_{s, k, i} \mathbb 1\big[|\tanh u_{k,i}| > 0.99\big], \end{aligned} \tag{saturated-share} $$
#
# There, $\tanh$'s slope $1 - \tilde a_i^2$ has fallen below 0.02. It also counts the log-std coordinates that chapter
# 4's clamp $[-20, 2]$ holds.
#
# **Replay ratio.** The gradient steps the window took, divided by its environment steps.
#
# $$ \rho = \frac{\#\,\text{updates in the window}}{\#\,\text{environment steps in the window}}. \tag{replay-ratio} $$
#
# It is 0 during the random warm-up and `updates_per_step` after it (the config's gradient steps per environment step, 1
# by default). A loop that trains less often than it should shows here first.

# %% [markdown]
# ## Algorithm 9.1: one reading of the dashboard
#
# ```text
# at each evaluation, after the deterministic episodes:
#   1. from the window's counted updates: their mean alpha and learner's entropy,
#      and the replay ratio                                        eq. (replay-ratio)
#   2. five sampled episodes of the policy, each past the time limit by H;
#      the critic against the soft return, at the window's alpha   eq. (overestimation)
#   3. a probe batch of 256 buffer rows, drawn with the dashboard's own generator:
#      the learner's target and losses: TD error, gradient norms   eq. (td-error)
#      the actor's outputs through the tanh-Gaussian: entropy,
#      saturated share, clamped log-std                            eqs. (measured-entropy), (saturated-share)
#   4. start a new window
# ```
#
# Steps 2 and 3 sample inside `isolated_torch_rng` (from `softac.lab.diagnostics`), which puts torch's generator back as
# it was. The gradients come from `torch.autograd.grad`, which fills no `.grad` and steps no optimiser. The code, from
# `softac.lab.dashboard`:

# %%
import json
import math
from pathlib import Path

import matplotlib.pyplot as plt
import numpy as np
import torch
from bookhelpers import ch09 as gallery
from IPython.display import display
from scipy.stats import norm

from softac import quick_mode
from softac.distributions import LOG_STD_MAX, squashed_sample
from softac.envs import make_env
from softac.lab import bugs, dashboard, runs
from softac.lab.dashboard import Dashboard, plot_dashboard
from softac.lab.show import source
from softac.sac import SACConfig
from softac.train import Trainer

QUICK = quick_mode()
source(Dashboard.__call__)

# %% [markdown]
# The probe batch, where the learner's own pieces and the book's equations are read side by side:

# %%
source(Dashboard.probe_columns)

# %% [markdown]
# ## Hand checks
#
# ### Experiment 1: saturation and the clamp on a case solved by hand
#
# Set the actor's last layer so that every state gets mean $\mu = 5$ and raw log-std 3. The clamp holds the log-std at
# $2$, so $\sigma = e^2 = 7.39$ for every coordinate: the clamp share is exactly 1. A sample is saturated when
# $|5 + 7.39\,\varepsilon| > \operatorname{atanh}(0.99) = 2.647$, which has probability
#
# $$ p = 1 - \Big[\Phi\Big(\tfrac{2.647 - 5}{7.39}\Big) - \Phi\Big(\tfrac{-2.647 - 5}{7.39}\Big)\Big] = 0.775, $$
#
# with $\Phi$ the standard normal distribution function.
# **Claim:** the dashboard's saturated share of its 1,024 samples lies within four binomial standard deviations of
# $p$, and its clamp share is 1.

# %%
torch.set_num_threads(1)
# fused_update=False: the readable SAC.update, the one the gallery plants its bugs in ("Planting a bug", below)
small = SACConfig(hidden=(32, 32), batch_size=32, buffer_size=2_000, random_steps=100, fused_update=False)
trainer = Trainer("Pendulum-v1", seed=0, config=small)
for _ in range(50):
    trainer.step()
with torch.no_grad():
    last_layer = trainer.agent.actor.net[-1]
    last_layer.weight.zero_()
    last_layer.bias.copy_(torch.tensor([5.0, 3.0]))  # [mean, raw log-std] for every state
read = Dashboard(trainer).probe_columns(step=50, alpha=1.0)
edge, sigma = math.atanh(dashboard.SATURATION), math.exp(LOG_STD_MAX)
p = 1 - (norm.cdf((edge - 5) / sigma) - norm.cdf((-edge - 5) / sigma))
n = dashboard.PROBE_BATCH * dashboard.SAMPLES_PER_STATE
print(f"saturated: measured {read['saturated']:.3f}, by hand {p:.3f} +- {4 * math.sqrt(p * (1 - p) / n):.3f}; "
      f"clamp share {read['log_std_at_bound']:.2f}, mean log-std {read['log_std_mean']:.2f}")
assert abs(read["saturated"] - p) < 4 * math.sqrt(p * (1 - p) / n)
assert read["log_std_at_bound"] == 1.0 and read["log_std_mean"] == LOG_STD_MAX

# %% [markdown]
# ### Experiment 2: the dashboard leaves the run alone, and reads the book's entropy
#
# Train the same seed twice for 1,500 steps (300 in quick mode): once plain, once with the dashboard read every 100
# steps.
# **Claims:** every weight, optimiser state, buffer row and random generator ends identical, bit for bit. And the
# dashboard's measured entropy is the book's. Plant the missing tanh correction (the gallery's `no-tanh-correction`,
# below) into a copy with the same weights and buffer. The measured entropy does not move; the learner's own reading
# of it does. The learner's reading, printed last, uses other states and samples than the dashboard's probe batch. So
# its healthy value differs from the measured one by sampling noise.

# %%
steps = 300 if QUICK else 1_500


def train_briefly(read_every=None, bug=None):
    trainer = Trainer("Pendulum-v1", seed=1, config=small)
    if bug is not None:
        bugs.plant(trainer, bug)
    board, env, rows = (Dashboard(trainer, episodes=2) if read_every else None), make_env("Pendulum-v1"), []
    for _ in range(steps):
        trainer.step()
        if board is not None and trainer.step_count % read_every == 0:
            rows.append(board(trainer.step_count, env))
    return trainer, rows


def flat_state(trainer):
    """Every tensor and number of a trainer's state (Trainer.state_dict), by path."""
    out = {}

    def walk(prefix, value):
        if isinstance(value, dict):
            for key, inner in value.items():
                walk(f"{prefix}/{key}", inner)
        else:
            out[prefix] = value
    walk("", trainer.state_dict())
    return out


plain, _ = train_briefly()
watched, watched_rows = train_briefly(read_every=100)
a, b = flat_state(plain), flat_state(watched)
differ = [k for k in a if not (torch.equal(a[k], b[k]) if isinstance(a[k], torch.Tensor) else a[k] == b[k])]
print(f"{len(a)} entries of the training state compared after {steps} steps; {len(differ)} differ")
assert a.keys() == b.keys() and differ == []

planted, _ = train_briefly(bug="no-tanh-correction")
for part in ("actor", "critic", "critic_target"):
    getattr(planted.agent, part).load_state_dict(getattr(watched.agent, part).state_dict())
planted.buffer.load_state_dict(watched.buffer.state_dict())
book_read = Dashboard(watched).probe_columns(step=steps, alpha=0.5)
bug_read = Dashboard(planted).probe_columns(step=steps, alpha=0.5)
print(f"measured entropy: healthy {book_read['entropy']:.4f}, with the bug planted {bug_read['entropy']:.4f}")
assert book_read["entropy"] == bug_read["entropy"] and book_read["saturated"] == bug_read["saturated"]
healthy_policy = watched.agent.policy
torch.manual_seed(0)
_, log_pi_book = healthy_policy(watched.buffer.storage[:256, :3])  # a row's first 3 columns: Pendulum's observation
torch.manual_seed(0)
_, log_pi_bug = planted.agent.policy(planted.buffer.storage[:256, :3])
print(f"the learner's own entropy on 256 buffer states: healthy {-log_pi_book.mean():.3f}, "
      f"with the bug {-log_pi_bug.mean():.3f}")
assert not torch.allclose(log_pi_book, log_pi_bug)

# %% [markdown]
# ## What it costs
#
# `benchmarks/dashboard_overhead.py` times the learning steps, an evaluation and one dashboard reading, and prices a
# gallery run from them. **Claim:** on both tasks the dashboard costs under 5% of a gallery run.

# %%
overhead = json.loads((runs.ROOT / "book" / "results" / "ch09_dashboard_overhead.json").read_text())
lines = ["| task | learning steps per CPU-second | an evaluation | a dashboard reading | share of a gallery run |",
         "|---|---|---|---|---|"]
for env_id, task in overhead["tasks"].items():
    lines.append(f"| {env_id} | {task['learning_steps_per_cpu_s']:.1f} | {task['evaluation_cpu_s']:.2f} s | "
                 f"{task['dashboard_cpu_s']:.2f} s | {100 * task['dashboard_share_of_a_gallery_run']:.1f}% |")
display(gallery.Table("\n".join(lines)))
assert all(task["dashboard_share_of_a_gallery_run"] < 0.05 for task in overhead["tasks"].values())

# %% [markdown]
# **Table 9.1.** What the dashboard costs, from `results/ch09_dashboard_overhead.json` (CPU time at one thread).
#
# That is cheap enough to leave on. `softac train ENV --diagnostics` writes the dashboard's columns into every row of
# `eval.csv` and draws `dashboard.png`; in the run plan, `dashboard = true` does the same for a queued run.

# %% [markdown]
# ## Planting a bug
#
# A bug of the gallery is a piece of the reference with one line changed. `softac.lab.bugs` takes the piece's own
# source, changes that line, compiles it, and binds it to one agent. Nothing in `softac` itself changes: other agents,
# the class `SAC` and the module functions stay as they are. Nine of the ten wrong versions are made from the right
# one's text, so they follow every later edit of it. The switch is one call:
#
# ```python
# trainer = Trainer("Pendulum-v1", config=SACConfig(fused_update=False))
# bugs.plant(trainer, "mean-of-twins")
# ```
#
# Bugs live in the readable update, `SAC.update`, so a planted trainer uses it (`fused_update = False`); so does the
# gallery's healthy arm, so that only the bug differs. The planting code:

# %%
source(bugs.plant)

# %% [markdown]
# The ten bugs, each as the one line it changes (Table 9.2). Several were met, or proposed, in the issue trackers of
# SAC's popular implementations (Reproducibility notes); the others are close cousins. `log-pi-in-env-units` is
# CleanRL's convention: CleanRL computes $\log\pi$ in the environment's units throughout, and there $-\dim(A)$ is just
# another target. It is a bug only where those units meet a target meant for normalised ones.

# %%
for name, bug in bugs.BUGS.items():
    print(f"{name}: {bug.does}\n{bugs.diff(name)}")

# %%
lines = ["| bug | what it does | explained in |", "|---|---|---|"]
lines += [f"| `{name}` | {bug.does} | {bug.explained_in} |" for name, bug in bugs.BUGS.items()]
display(gallery.Table("\n".join(lines)))

# %% [markdown]
# **Table 9.2.** The gallery's bugs.

# %% [markdown]
# ## The gallery
#
# Each bug ran on Pendulum-v1 for 15k steps, three seeds, beside a healthy arm trained by the same update and seeds.
# Hopper-v5 ran four arms for 50k steps (below). The chapter reads their committed results and trains nothing. The
# gallery shows what each bug looks like; it does not rank the bugs.
#
# A signature is read **late** in a run, once a healthy learner has settled: from 10k of Pendulum's 15k steps (the last
# third), and from 30k of Hopper's 50k (the last 40%). A signature that follows from the planted line, on every seed,
# is asserted. The others are observations: the runs show them, but no comparison was declared for them in advance
# (Table 9.3 and the Reproducibility notes).

# %%
plan = runs.load_plan()
BOOK_RESULTS = Path(plan.results_root).resolve() == (runs.ROOT / "book" / "results").resolve()
pendulum = gallery.gallery(plan, "pendulum")
hopper = gallery.gallery(plan, "hopper")
print(gallery.state_line(plan, "pendulum", pendulum, 15_000))
print(gallery.state_line(plan, "hopper", hopper, 50_000))


def show(task, arms, panels, bug=None):
    """The dashboards of ``arms`` (healthy in gray beneath), on the panels named; absent arms say so."""
    present = {arm: arms[arm] for arm in ["healthy", *([bug] if bug else [])] if arm in arms}
    if not present:
        print(f"no committed run of {gallery.experiment(task, bug or 'healthy')} yet")
        return
    missing = [arm for arm in ["healthy", *([bug] if bug else [])] if arm not in arms]
    if missing:
        print("not committed yet:", ", ".join(gallery.experiment(task, arm) for arm in missing))
    plot_dashboard(present, panels=panels, reference="healthy" if bug else None, columns=min(4, len(panels)))
    plt.show()


# %% [markdown]
# ### A healthy run
#
# First the baseline. On the healthy runs the return climbs from about $-1{,}500$ to above $-200$ within 10k steps; an
# evaluation can still dip when some of its ten episodes fail to swing up. The temperature falls at least threefold. The
# learner's entropy stays within 0.3 nats of the measured one, the lag taken out (eq. lag-free-gap), and ends near the
# target $-1$. The critic starts hundreds above the soft return: an untrained critic reads about 0, and Pendulum's
# rewards are negative, so a return of many steps lies far below 0. It closes to within 100 as the policy settles. Five
# episodes make a noisy reading: one failed swing-up moves the soft return by a hundred. After the warm-up the TD error
# stays below 3, on the scale of one step's reward (Pendulum's lies between about $-16.3$ and 0). Under a quarter of the actions sit at the edge,
# the clamp holds no log-std, and the replay ratio is exactly 1 after the 5,000 random steps. The cell checks each of
# these sentences on every finished healthy seed.

# %%
show("pendulum", pendulum, list(dashboard.PANELS))
healthy_seeds = gallery.seeds_in(pendulum.get("healthy", []), 15_000)
for seed in healthy_seeds:
    run = sorted((r for r in pendulum["healthy"] if r["seed"] == seed), key=lambda r: r["step"])
    learning = [r for r in run if r["step"] > 5_000]
    checks = {
        "above -200 within 10k steps": max(r["return_mean"] for r in run if r["step"] <= 10_000) > -200,
        "the temperature falls at least threefold": learning[-1]["alpha_used"] <= learning[0]["alpha_used"] / 3,
        "the two entropies within 0.3 nats": all(abs(gap) < 0.3 for step, gap in gallery.lag_free_gaps(run).items()
                                                 if step > 5_000),
        "the entropy ends near its target": abs(learning[-1]["entropy_learner"] - learning[-1]["target_entropy"]) < 0.3,
        "the critic starts hundreds above the soft return": run[0]["bias"] > 200,
        "late, within 100 of it": abs(gallery.late(run, "bias", "Pendulum-v1")[seed]) < 100,
        "the TD error below 3": all(r["td_error"] < 3 for r in learning),
        "under a quarter at the edge, none held by the clamp": all(r["saturated"] < 0.25 and r["log_std_at_bound"] == 0
                                                                   for r in run),
        "the replay ratio 0, then exactly 1": all(r["replay_ratio"] == (1.0 if r["step"] > 5_000 else 0.0) for r in run),
    }
    print(f"healthy seed {seed}: " + "; ".join(f"{k}: {'yes' if v else 'NO'}" for k, v in checks.items()))
    if BOOK_RESULTS:
        assert all(checks.values()), (seed, checks)
if not healthy_seeds:
    print("no healthy seed has finished yet: the sentences above are not checked")

# %% [markdown]
# **Figure 9.1.** The dashboard of the healthy Pendulum runs. Each line is the median over seeds; the shaded band
# around a panel's solid line runs from the worst seed to the best (dashed and dotted lines show the median only). The
# temperature, critic and bias panels have *symlog* axes: logarithmic in both directions away from 0, and linear near
# it (the critic's and the bias's between $-10$ and $10$), so that they can show values of either sign. The TD error
# and gradient panels have log axes. The temperature panel shows the window's lag too: while the temperature falls,
# the solid line (the window's average) sits above the dashed one (read at its end). Late in the run the soft return
# can sit above 0 although every reward is negative: it adds the entropy bonus along the sampled episodes, which at 9k
# adds 15 to 17 (the CSV's soft and plain returns differ by it). The probe batch's entropy is negative then; the
# episodes' states are not the buffer's.

# %% [markdown]
# ### What the return alone shows
#
# Before the dashboards, the returns. Some bugs wreck learning, others leave it almost untouched.

# %%
finals = gallery.final_returns(pendulum, 15_000)
fig, ax = plt.subplots(figsize=(8, 3.4))
SECTIONS = ["frozen-target", "stale-next-action", "mean-of-twins", "no-tanh-correction", "log-pi-in-env-units",
            "alpha-without-exp", "target-entropy-sign", "reward-scale-100", "truncation-as-termination"]  # as below
order = ["healthy"] + [arm for arm in SECTIONS if arm in pendulum]
colours = [c for k, c in enumerate(plt.rcParams["axes.prop_cycle"].by_key()["color"]) if k != 7]  # C7 is gray
for i, arm in enumerate(order):
    values = list(finals.get(arm, {}).values())
    offsets = [0.12 * (k - (len(values) - 1) / 2) for k in range(len(values))]  # side by side, not on top
    ax.scatter([i + o for o in offsets], values, color="0.5" if arm == "healthy" else colours[(i - 1) % len(colours)],
               zorder=3)
ax.set_xticks(range(len(order)), order, rotation=35, ha="right", fontsize=8)
ax.set_ylabel("return at 15k (each seed)")
ax.axhline(-200, color="0.8", lw=0.8, ls="--")
plt.tight_layout()
plt.show()
for arm in order:
    if arm in finals:
        print(f"{arm:>26}: {gallery.spread(finals[arm], 0)}  (median, worst to best, over seeds {sorted(finals[arm])})")
below = {arm: sum(v < -200 for v in values.values()) for arm, values in finals.items()}  # seeds below the dashed line
if BOOK_RESULTS and len(finals) == len(SECTIONS) + 1:  # the next paragraph's sentences
    assert {arm for arm, n in below.items() if n == 3} == {"frozen-target", "target-entropy-sign"}
    assert below["truncation-as-termination"] == 1 and sum(below.values()) == 7

# %% [markdown]
# **Figure 9.2.** Each Pendulum arm's deterministic return at 15k steps, one dot per seed; the dashed line marks $-200$.
#
# Two bugs wreck the return: `frozen-target` and `target-entropy-sign`. One seed of `truncation-as-termination` ends
# below the line, at its last evaluation only (it read $-144$ one evaluation earlier); healthy seeds dip as low in
# mid-run (to $-344$ and $-410$ at 13k). The other six bugs end beside the healthy runs too. So the return alone would
# catch only two of the nine.
#
# The gallery below takes the bugs one at a time: the line, what the math predicts, and what the dashboard shows.
# Each figure draws the healthy runs in gray and the bug's in colour, on the panels where the bug shows.

# %% [markdown]
# ### `frozen-target`: the Polyak step forgotten
#
# The line `polyak_update(self.critic_target, self.critic, self.config.tau)` is gone from `SAC.update`. The target
# critics keep their initial weights, which output about 0 everywhere. So the critic learns
# $Q(s, a) \approx r - \gamma\alpha\log\pi(\tilde a' \mid s')$: one step's reward and bonus, not a return. Pendulum's
# rewards are negative, so one step's worth sits far above a return that adds up many. The target never moves, so the
# critic fits it easily, so its TD error falls far below a healthy critic's. The actor climbs a critic that sees one
# step ahead, and Pendulum needs many.
#
# One step ahead, there is almost nothing to climb. Pendulum's reward depends on the action only through a small
# $0.001\,a^2$ term, so the learned critic is nearly flat in the action. The entropy bonus is all the actor can gain,
# so the policy stays nearly uniform on the box. Its entropy sits near $\log 2 = 0.69$, the most a policy on $(-1, 1)$
# can have, far above the target $-1$. So the temperature falls all run, by about the learning rate $\lambda$ in
# $\log\alpha$ at every update: the fastest Adam moves it.
#
# **If you see**, late in a run, the critic far above the soft return, a TD error far below a healthy run's and a
# return that does not improve, **suspect** the target network. It is not being updated, or not from the right
# weights. On Pendulum, "far above" is a bias over 100 beyond a healthy critic's, and "far below" is under a fifth of
# the healthy TD error. Early on, a healthy critic sits above too (Figure 9.1).

# %%
show("pendulum", pendulum, ["return", "critic", "bias", "td_error", "entropy", "alpha"], "frozen-target")
if "frozen-target" in pendulum and "healthy" in pendulum:
    frozen = {column: gallery.late(pendulum["frozen-target"], column, "Pendulum-v1") for column in ("td_error", "entropy")}
    healthy_td = gallery.late(pendulum["healthy"], "td_error", "Pendulum-v1")
    frozen_alpha = gallery.final_values(pendulum["frozen-target"], "alpha", 15_000)
    updates = 15_000 - SACConfig().random_steps
    print(f"late TD error {gallery.spread(frozen['td_error'])} against the healthy {gallery.spread(healthy_td)}; "
          f"measured entropy {gallery.spread(frozen['entropy'])} (log 2 = {math.log(2):.2f}); temperature at 15k "
          f"{gallery.spread(frozen_alpha, 3)}, log alpha down by {-math.log(max(frozen_alpha.values())):.3f} in {updates:,} "
          f"updates (lambda per update would be {updates * SACConfig().lr:.2f})")
    if BOOK_RESULTS:  # "near log 2", "by about the learning rate at every update"
        assert all(abs(v - math.log(2)) < 0.05 for v in frozen["entropy"].values())
        assert all(0.9 < -math.log(v) / (updates * SACConfig().lr) < 1.01 for v in frozen_alpha.values())

# %% [markdown]
# **Figure 9.3.** `frozen-target` (colour) against the healthy runs (gray). Look for the dashed soft return stuck
# hundreds below 0 while the solid Q sits near one step's reward, so that the bias sits hundreds above the gray. Look
# too for a TD error far below the gray one, and an entropy held near $\log 2$ while the temperature falls all run.

# %% [markdown]
# ### `stale-next-action`: the next action from an old policy
#
# In eq. (soft-q-target), $\tilde a' \sim \pi(\cdot \mid s')$ comes from the *current* policy. Here it comes from a copy
# of the actor made at the start and never trained, as when a target actor (ported from TD3 code) is created and never
# updated. The critic then learns the soft value of the initial, nearly random policy, not of the one acting. The actor
# still improves on that policy, so the critic ends up below the acting policy's return. It
# gets there slowly, as bootstrapping carries the old policy's failed swing-ups back through the states. And its targets are noisy,
# since $\tilde a'$ comes from a wide, random policy. **Prediction:** the critic sinks below the soft return as the run
# goes on, and the TD error runs above the healthy one's.
#
# **If you see** the critic *below* the soft return of the policy you are running, and sinking, with a TD error a few
# times the healthy one, while the temperature is steady, **suspect** the next action: the target is evaluating some
# other, older policy. Check the temperature: one that climbs, with the entropy above 0, sinks the critic too, since
# the critic lags the growing entropy bonus (Figure 9.9).

# %%
show("pendulum", pendulum, ["return", "bias", "td_error"], "stale-next-action")

# %% [markdown]
# **Figure 9.4.** `stale-next-action`: look for the bias sinking below 0 as the run goes on, and for a TD error a few
# times the gray one.

# %% [markdown]
# ### `mean-of-twins`: the mean of the twin critics, not their minimum
#
# Chapter 4 showed in a toy model that the actor, climbing a noisy critic, finds its errors upwards; the minimum of two
# critics cancels part of that. The mean of the two cancels less. **Prediction:** the critic sits higher above the soft
# return than the healthy one (or less far below it). The dashboard's bias reads the minimum of the twins, as a healthy target does; this learner's own target
# takes their mean, which sits higher still, so the bias understates the bug.
#
# **If you see** the critic sit above the soft return by more than a healthy critic does, over several seeds (a hint),
# and no entropy gap, **suspect** the twin minimum (or a single critic). Check the entropy gap first: a bug in
# $\log\pi$ lifts the critic too, by more (the next two sections).

# %%
show("pendulum", pendulum, ["return", "bias"], "mean-of-twins")
for arm in ("healthy", "mean-of-twins"):
    if arm in pendulum:
        print(f"{arm}: late bias {gallery.spread(gallery.late(pendulum[arm], 'bias', 'Pendulum-v1'))} (median over "
              f"seeds, worst to best)")

# %% [markdown]
# **Figure 9.5.** `mean-of-twins`: the bias a few units above the gray one, late in the run. On this scale the two
# lines nearly coincide; the printout gives the numbers. This is the faintest mark of the Pendulum gallery (Hopper's
# is plain: Figure 9.12).

# %% [markdown]
# ### `no-tanh-correction`: $\log\pi$ without the tanh correction
#
# The learner's $\log\pi$ is the Gaussian density of $u$, eq. (tanh-log-prob) without its last term. That term grows
# with $|u|$: it is what tells the learner that a sample far past the box's edge is nearly deterministic. Without it,
# widening the Gaussian raises the learner's entropy for free, while tanh squashes the wide samples onto the edge.
# **Prediction:** the log-std can run to chapter 4's clamp, where the learner's entropy peaks at
# $\tfrac12\log(2\pi e) + 2 = 3.42$, above the target, so the temperature falls all run, by $\lambda$ at every update,
# to a quarter of the healthy run's at 15k. The measured entropy is far lower. With $\sigma = e^2$, at least 72% of the samples saturate wherever the mean is (Experiment 1's sum, mean 0).
#
# The runs bear this out, and the measured entropy sinks further than $\sigma = e^2$ alone explains: to about $-70$
# nats. Nothing holds the mean back. The learner's $\log\pi$ no longer depends on it, and the critic's gradient through
# a saturated $\tanh$ is tiny. Adam scales even a tiny gradient to a step of about its learning rate, so the mean
# wanders, and nothing brings it back. So it drifts far past the edge, and the samples pile up at $\pm 1$, where the
# density of $\tilde a$ is very high and $-\log\pi$ very low. The next cell measures the entropy at the clamp's
# $\sigma$ for a few means: the mean has to sit tens of units past the edge to reach $-70$.
#
# The critic learns the learner's entropy bonus; the soft return adds the book's, which is far lower. So the bias is
# large: late, it reads 244 to 260 (the cell prints it), and it falls as the temperature does. A raised bias here is
# not the target network's bug; the entropy gap tells them apart.
#
# **If you see** the learner's entropy far above the measured one, actions at the edge of the box and the log-std at
# its clamp, **suspect** the log-probability: its tanh correction is missing (or wrong).

# %%
show("pendulum", pendulum, ["return", "alpha", "entropy", "saturated", "log_std", "bias"], "no-tanh-correction")
if "no-tanh-correction" in pendulum:
    tanh_bias = gallery.late(pendulum["no-tanh-correction"], "bias", "Pendulum-v1")
    tanh_alpha = gallery.final_values(pendulum["no-tanh-correction"], "alpha", 15_000)
    healthy_alpha = gallery.final_values(pendulum.get("healthy", []), "alpha", 15_000)
    print(f"late bias {gallery.spread(tanh_bias)}; the temperature at 15k {gallery.spread(tanh_alpha, 3)} against the "
          f"healthy {gallery.spread(healthy_alpha, 3)}")
    if BOOK_RESULTS:  # "244 to 260"; "by lambda at every update, to a quarter of the healthy run's"
        assert (round(min(tanh_bias.values())), round(max(tanh_bias.values()))) == (244, 260)
        updates = 15_000 - SACConfig().random_steps
        assert all(0.99 < -math.log(v) / (updates * SACConfig().lr) < 1.01 for v in tanh_alpha.values())
        assert 0.2 < min(tanh_alpha.values()) / max(healthy_alpha.values())
        assert max(tanh_alpha.values()) / min(healthy_alpha.values()) < 0.35
eps = torch.randn(100_000, 1, generator=torch.Generator().manual_seed(0))
for mean_u in (0.0, 10.0, 20.0, 35.0):  # the book's entropy of the tanh-Gaussian at the clamp's sigma = e^2
    _, log_pi = squashed_sample(torch.full_like(eps, mean_u), torch.full_like(eps, LOG_STD_MAX), torch.ones(1),
                                torch.zeros(1), noise=eps)
    print(f"mean {mean_u:>4.0f} (the box's edge is at |u| = 2.6), sigma = e^2: entropy {-log_pi.mean().item():6.1f} nats")

# %% [markdown]
# **Figure 9.6.** `no-tanh-correction`: look for the dashed learner's entropy far above the solid measured one, for
# high saturated and clamp shares, and for a bias in the hundreds.

# %% [markdown]
# ### `log-pi-in-env-units`: $\log\pi$ in the environment's units
#
# The learner measures $\log\pi$ of the environment's action, eq. (env-unit-log-prob): $\log\pi(\tilde a \mid s) -
# \sum_i\log h_i$, with $h_i$ the box's half-width. Pendulum's box is $[-2, 2]$, so $h = 2$ and every $\log\pi$ is
# $\log 2$ lower. The learner's entropy, the mean of $-\log\pi$, is then the normalised entropy plus $\log 2$. The
# temperature drives the learner's entropy towards $-1$, so the normalised one heads for $-1 - \log 2 = -1.69$, which a
# 15k-step run need not reach. The gap between the two is $\log 2$ all the way. On a box $[-1, 1]$, such as Hopper's,
# the bug changes nothing: $\log 1 = 0$, bit for bit.
#
# The critic learns the learner's entropy bonus, $\alpha\log 2$ more at every step than the book's. Summed over the
# steps after the first, a critic that had converged would sit above the soft return by
# $\alpha\log 2\,\gamma/(1-\gamma)$. That offset falls with the temperature: from 21 at 10k to 7 at 15k, and 11.6
# at this arm's late median $\alpha \approx 0.17$. The critic has not converged to it. An offset reaches the values
# only as fast as the slow target network carries it, in about $1/(\tau(1-\gamma)) = 20{,}000$ updates, longer than
# the run. So the measured lift, about 10 over the healthy bias, is a lagged average of that falling offset, not the
# offset itself. Either way this bug raises the bias, more than `mean-of-twins` does (the cell prints this arm's;
# Figure 9.5's cell prints the twins').
#
# **If you see** the learner's entropy and the measured one a constant apart, **suspect** the units of $\log\pi$: the
# constant is $\sum_i \log h_i$ of the box. Table 9.3 gives the gap with the window's lag taken out.

# %%
show("pendulum", pendulum, ["return", "entropy", "bias"], "log-pi-in-env-units")
if "log-pi-in-env-units" in pendulum and "healthy" in pendulum:
    env_units = {column: gallery.late(pendulum["log-pi-in-env-units"], column, "Pendulum-v1")
                 for column in ("bias", "alpha_used")}
    healthy_bias = gallery.late(pendulum["healthy"], "bias", "Pendulum-v1")
    gamma = SACConfig().gamma
    shift = {seed: a * math.log(2) * gamma / (1 - gamma) for seed, a in env_units["alpha_used"].items()}
    print(f"late bias {gallery.spread(env_units['bias'])} against the healthy {gallery.spread(healthy_bias)}; "
          f"predicted shift alpha log 2 gamma / (1 - gamma) = {gallery.spread(shift)}")
    if BOOK_RESULTS:  # the bias lifted beyond every healthy seed, by "about 10", below the late-median offset 11.6
        lift = min(env_units["bias"].values()) - max(healthy_bias.values())
        median_lift = float(np.median(list(env_units["bias"].values())) - np.median(list(healthy_bias.values())))
        assert lift > 5 and 9 < median_lift < min(shift.values())

# %% [markdown]
# **Figure 9.7.** `log-pi-in-env-units`: look for the dashed learner's entropy about 0.69 above the solid measured one
# (a little more while the entropy falls), and for a bias about 10 above the gray one.

# %% [markdown]
# ### `alpha-without-exp`: the temperature's parameter read as $\alpha$
#
# The paper's temperature loss (its eq. 18) is written in $\alpha$; softlearning, Stable-Baselines3, CleanRL and this
# book optimise $\log\alpha$, so that $\alpha = e^{\log\alpha}$ stays positive (chapter 3, Experiment 6). The line
# `alpha = self.log_alpha.exp().detach()` lost its `exp()`. The update reads $\log\alpha$ itself as $\alpha$: it starts
# at $\log 1 = 0$, and the temperature loss pushes it down while the entropy is above its target. Below zero the entropy
# bonus turns into a penalty, and the policy is paid to be *less* random. **Prediction:** the temperature the updates
# use goes below zero and stays there; the entropy collapses, and the return suffers.
#
# **The prediction failed.** The temperature did go below zero, for a few dozen updates (the cell below replays seed
# 0's first updates one by one), and never by more than 0.005. Then the loss pulled it back. The temperature loss is a feedback loop:
# with a temperature near 0 the policy's entropy soon falls below its target, and from then on the loss raises the
# temperature. A window averages 1,000 updates, so its mean stays positive (0.035 to 0.048 in the first window).
#
# In fact the bug turns this book's loss into the paper's. The parameter the optimiser moves is now the temperature
# itself, so the updates minimise eq. 18, which is linear in $\alpha$ and has no $\alpha \ge 0$ constraint: hence the
# dip. This book's loss is $-\log\alpha\,(\log\pi + \bar{\mathcal H})$ in $\log\alpha$; the paper's is
# $-\alpha\,(\log\pi + \bar{\mathcal H})$ in $\alpha$. Each has the gradient $-(\log\pi + \bar{\mathcal H})$ with
# respect to its own parameter. So the optimiser takes the same steps as before. Adam moves the parameter by about its
# learning rate each time, but the parameter is now read as $\alpha$ itself, not as $\log\alpha$. The temperature
# settles where the entropy meets its target. That is near where the healthy run's is heading (the healthy agent's
# $\alpha$ is 0.17 to 0.20 at 15k, still falling). And the return is about as good as the healthy one's (Figure 9.2).
#
# What the dashboard does show is the mismatch. The agent reports its temperature as $e^{\log\alpha}$, which climbs
# above 1. The updates use $\log\alpha$, about a seventh of that. And the first updates use a temperature near 0, where
# they should start at 1.
#
# **If you see** the temperature the updates use several times smaller than the one the agent reports, or starting
# near 0, **suspect** the parameterisation: $\alpha$ must be $e^{\log\alpha}$. Log the temperature where the loss
# uses it, not only where it is stored. Logged at every update, not averaged over a window, a temperature below zero
# is the same bug, caught in its first updates.

# %%
show("pendulum", pendulum, ["return", "alpha", "entropy"], "alpha-without-exp")
first_window = {arm: gallery.first_learning(pendulum.get(arm, []), "alpha_used")
                for arm in ("healthy", "alpha-without-exp")}
print("the temperature the first updates used (step 5k to 6k), each seed:",
      {arm: {seed: round(v, 3) for seed, v in values.items()} for arm, values in first_window.items()})
if BOOK_RESULTS and first_window["alpha-without-exp"]:  # "near 0, where they should start at 1"
    assert max(first_window["alpha-without-exp"].values()) < 0.1 < 0.8 < min(first_window["healthy"].values())

# the first updates, one by one: seed 0's start replayed with the bug planted (in quick mode, a smaller net and warm-up)
replay = SACConfig(fused_update=False) if not QUICK else small
trainer = Trainer("Pendulum-v1", seed=0, config=replay)
bugs.plant(trainer, "alpha-without-exp")
used = []  # the temperature each update used: log alpha as it stood before the update
for _ in range(replay.random_steps + (200 if not QUICK else 400)):
    used.append(trainer.agent.log_alpha.item())
    trainer.step()
learning = used[replay.random_steps:]
below = [i for i, value in enumerate(learning) if value < 0]
print(f"updates that used a temperature below zero: {len(below)} of the first {len(learning)} "
      f"(updates {below[0] + 1} to {below[-1] + 1}), lowest {min(learning):.4f}; after the last of them, "
      f"{learning[-1]:.3f}" if below else "no update used a temperature below zero")
assert below and learning[-1] > 0 and all(v >= 0 for v in learning[below[-1] + 1:])
if not QUICK:  # "a few dozen updates"
    assert len(below) < 100

# %% [markdown]
# **Figure 9.8.** `alpha-without-exp`: look for the solid temperature the updates used far below the dashed one the agent
# reports, and starting near 0.

# %% [markdown]
# ### `target-entropy-sign`: a target entropy out of reach
#
# The target $+\dim(A)$ instead of $-\dim(A)$. On a bounded box no tanh-Gaussian can reach it: on Pendulum's one
# dimension the most random policy, uniform on $(-1, 1)$, has entropy $\log 2 = 0.69 < 1$. Chapter 3's dual variable
# then grows without bound. The temperature loss's gradient never changes sign, so under Adam $\log\alpha$ climbs by
# about the learning rate $\lambda = 3\cdot10^{-4}$ at every update, whatever the policy does.
#
# The critic falls behind too. The entropy stays above 0 here, so the bonus grows with the temperature, about 35% a
# window. The soft return is computed at each window's temperature; the critic learns it through a slow target
# network, so it lags. It sinks below the soft return, as `stale-next-action`'s does for another reason, and its TD
# error runs about twice the healthy one's.
#
# **If you see** the temperature rise at every evaluation while the entropy stays below its target, **suspect** the
# target entropy: it cannot be reached (check its sign, and its units). Here the dotted target line sits at $+1$, above
# every entropy a policy on the box can have.

# %%
show("pendulum", pendulum, ["return", "alpha", "entropy", "bias", "td_error"], "target-entropy-sign")
if "target-entropy-sign" in pendulum and "healthy" in pendulum:
    for column in ("bias", "td_error"):
        print(f"{column}, late: {gallery.spread(gallery.late(pendulum['target-entropy-sign'], column, 'Pendulum-v1'))} "
              f"with the bug, {gallery.spread(gallery.late(pendulum['healthy'], column, 'Pendulum-v1'))} healthy")

# %% [markdown]
# **Figure 9.9.** `target-entropy-sign`: look for a temperature that climbs at every evaluation, entropies below the
# dotted target at $+1$, and a critic that sinks below the soft return.

# %% [markdown]
# ### `reward-scale-100`: rewards a hundred times larger
#
# The target uses $100\,r$. The critic's values, its TD error and its gradients grow a hundredfold or more: late in
# these runs the TD error is over 200 times the healthy one's, and the critic's gradient norm thousands of times (the
# cell prints both). Scaling the rewards by 100 is the same as dividing $\alpha$ by 100: every value is 100 times
# larger, and the entropy bonus weighs 100 times less beside them. So the temperature that gives back the healthy run
# is 100 times the healthy one's: about 19 where that one ends near 0.19, $\log 19 = 2.9$ above the start. Under
# Adam, $\log\alpha$ moves by at most about $\lambda = 3\cdot10^{-4}$ per update (chapter 3), so that takes about
# 9,800 of the run's 10,000 updates. In fact it takes longer, since Adam's steps average less than $\lambda$ (the
# first window even dips): at 15k the temperature is still short of 19.
#
# **If you see** TD errors far above the scale of one step's reward (Pendulum's spans 16), **suspect** the reward
# scale: with a learned temperature SAC adapts to it, but only slowly. Its temperature climbs too, as with an
# unreachable target entropy (Figure 9.9). There the TD error is about twice the healthy one's, not hundreds of
# times. (Its bias means nothing: the critic learns values of $100\,r$, and the soft return adds up $r$.)

# %%
show("pendulum", pendulum, ["return", "alpha", "td_error", "gradients"], "reward-scale-100")
if "reward-scale-100" in pendulum and "healthy" in pendulum:
    scaled = {column: (gallery.late(pendulum["reward-scale-100"], column, "Pendulum-v1"),
                       gallery.late(pendulum["healthy"], column, "Pendulum-v1")) for column in ("td_error", "grad_critic")}
    for column, (bug, healthy) in scaled.items():
        print(f"{column}, late: {gallery.spread(bug)} with the bug, {gallery.spread(healthy)} healthy: "
              f"{min(bug.values()) / max(healthy.values()):,.0f} to {max(bug.values()) / min(healthy.values()):,.0f} times")
    at_end = gallery.final_values(pendulum["reward-scale-100"], "alpha", 15_000)
    print(f"the temperature at 15k: {gallery.spread(at_end)} (the healthy runs': "
          f"{gallery.spread(gallery.final_values(pendulum['healthy'], 'alpha', 15_000))})")
    if BOOK_RESULTS and at_end:  # "over 200 times", "thousands of times", "still short of" 100 times the healthy one
        assert min(scaled["td_error"][0].values()) > 200 * max(scaled["td_error"][1].values())
        assert min(scaled["grad_critic"][0].values()) > 1_000 * max(scaled["grad_critic"][1].values())
        assert max(at_end.values()) < 100 * min(gallery.final_values(pendulum["healthy"], "alpha", 15_000).values())

# %% [markdown]
# **Figure 9.10.** `reward-scale-100`: look for a TD error hundreds of times the gray one, a critic gradient norm
# thousands of times (log axes), and a temperature that climbs all run.

# %% [markdown]
# ### `truncation-as-termination`: no bootstrap at the time limit
#
# The mask uses `terminated or truncated`. Every Pendulum episode is cut at 200 steps, so one transition in 200 is
# treated as a last step, and its target drops the future $\gamma V(s')$. Pendulum's rewards are negative, so "no
# future" looks better than the real one. The critic cannot see the time, so it averages, and its values should rise.
# How much depends on what is dropped. While swing-ups still fail, $V(s')$ at the limit is hundreds below 0 (Figure
# 9.1's first soft returns); once the pole is upright by step 200, with rewards near 0, the dropped future is small.
# The bias does not show the rise. In mid-run, every bug arm's bias swings by hundreds whenever the five sampled
# episodes include a failed swing-up (the healthy runs' sampled episodes after 7k never fail that badly), and late,
# this one sits beside the healthy one. What does show is the fit: the critic
# cannot fit targets that jump at the time limit, so its TD error runs about twice a healthy critic's. The return
# falls back in mid-run on two seeds (Figure 9.11), and one seed is low at 15k (Figure 9.2).
#
# **If you see** a TD error about twice the healthy one, late, while the bias, the entropy and most returns look
# healthy, **suspect** the mask at the time limit. The bias tells it from a stale next action, whose critic sinks tens
# below the soft return. Only chapter 4's unit tests pin it ("truncation bootstraps, termination does not").

# %%
show("pendulum", pendulum, ["return", "bias", "td_error", "entropy"], "truncation-as-termination")
for arm in ("healthy", "truncation-as-termination", "stale-next-action"):
    if arm in pendulum:
        print(f"{arm}: late bias {gallery.spread(gallery.late(pendulum[arm], 'bias', 'Pendulum-v1'))}, late TD error "
              f"{gallery.spread(gallery.late(pendulum[arm], 'td_error', 'Pendulum-v1'))}")

# %% [markdown]
# **Figure 9.11.** `truncation-as-termination`: look for a TD error that climbs to about twice the gray one, with
# the entropy and, late, the bias close to the healthy ones. Unlike `stale-next-action` (Figure 9.4), the bias does
# not sink.

# %% [markdown]
# ### On a robot: Hopper
#
# Hopper-v5 has the box $[-1, 1]$ and three actions, and its episodes end when it falls. One bug needs such a task to
# show, and two more are worth seeing in three dimensions:
#
# * `no-termination-mask`: the target bootstraps through falls, as if a fall had a future. Hopper earns about 1 a step
#   for staying up, so a fall should be worth 0 from then on. Without the mask it is worth whatever the critic makes of
#   fallen states. It meets them only as next states, never as the states it is trained on, so it values them like the
#   standing states they resemble: too high. Pendulum never terminates, so there the bug changes nothing, bit for bit.
# * `no-tanh-correction`, in three dimensions.
# * `mean-of-twins`, where chapter 6 measured a single critic's overestimation on this robot.
#
# **If you see** the critic above the soft return on a task with terminations, a TD error below a healthy run's, and
# the robot not learning to stay up, **suspect** the termination mask. (The TD error is how the runs below tell it from
# the mean of the twins, which lifts the critic too.)

# %%
hopper_bugs = ["no-termination-mask", "no-tanh-correction", "mean-of-twins"]
hopper_panels = ["return", "bias", "td_error", "alpha", "entropy", "saturated"]
fig, axes = plt.subplots(len(hopper_bugs), len(hopper_panels), figsize=(19, 2.9 * len(hopper_bugs)), squeeze=False)
for row, bug in zip(axes, hopper_bugs):
    present = {arm: hopper[arm] for arm in ("healthy", bug) if arm in hopper}
    if present:
        plot_dashboard(present, hopper_panels, reference="healthy", axes=row)
    for ax in row:
        if not ax.get_legend_handles_labels()[0]:
            ax.text(0.5, 0.5, f"{bug}: not committed yet", ha="center", transform=ax.transAxes, fontsize=8)
    row[0].set_ylabel(bug, fontsize=9)
    print(f"{bug}: {'in' if bug in hopper else 'not committed yet'}; healthy: {'in' if 'healthy' in hopper else 'not yet'}")
plt.show()
hopper_columns = {"return": ("return_mean", 0), "bias": ("bias", 1), "TD error": ("td_error", 2),
                  "temperature used": ("alpha_used", ".2g"), "saturated": ("saturated", 2)}
finished_hopper = {arm: [r for r in hopper.get(arm, []) if int(r["seed"]) in gallery.seeds_in(hopper[arm], 50_000)]
            for arm in ["healthy", *hopper_bugs]}
hopper_late = {arm: {name: gallery.late(rows, column, "Hopper-v5") for name, (column, _) in hopper_columns.items()}
               for arm, rows in finished_hopper.items() if rows}
lines = ["| arm | " + " | ".join(f"{name}, late" for name in hopper_columns) + " |",
         "|---|" + "---|" * len(hopper_columns)]
for arm, readings in hopper_late.items():
    lines.append(f"| `{arm}` | " + " | ".join(gallery.spread(readings[name], digits)
                                             for name, (_, digits) in hopper_columns.items()) + " |")
display(gallery.Table("\n".join(lines)))
if BOOK_RESULTS and len(hopper_late) == 1 + len(hopper_bugs):  # the sentences under Figure 9.12
    healthy_late, mask_late, tanh_late, twins_late = (hopper_late[arm] for arm in ["healthy", *hopper_bugs])
    assert min(mask_late["bias"].values()) > max(healthy_late["bias"].values())
    assert max(mask_late["return"].values()) < min(healthy_late["return"].values())
    assert max(mask_late["TD error"].values()) < min(healthy_late["TD error"].values())  # "below the healthy one's"
    assert all(v < 1e-4 for v in tanh_late["temperature used"].values())  # "below 1e-4": no bonus, no lift
    assert all(abs(v) < 15 for v in tanh_late["bias"].values())  # "back near 0 (-11 to +4)"
    assert sorted(round(v) for v in tanh_late["return"].values()) == [217, 220, 821]  # "near 220 ... late 821"
    assert min(twins_late["TD error"].values()) > max(healthy_late["TD error"].values())  # the twins' TD error above
    tanh_learner = gallery.late(finished_hopper["no-tanh-correction"], "entropy_learner", "Hopper-v5")
    first_lift = {seed: next(r["bias"] for r in sorted(finished_hopper["no-tanh-correction"], key=lambda r: r["step"])
                             if r["seed"] == seed and math.isfinite(r["alpha_used"]))
                  for seed in gallery.seeds_in(finished_hopper["no-tanh-correction"], 50_000)}
    assert min(first_lift.values()) > 1_000  # "the bias reads thousands" early: the first window with updates
    assert all(abs(v - 3 * (0.5 * math.log(2 * math.pi * math.e) + LOG_STD_MAX)) < 0.05 for v in tanh_learner.values())
    assert min(twins_late["bias"].values()) > 5 * max(healthy_late["bias"].values())  # "plain"
    stated = {("healthy", "bias"): (6, 15), ("healthy", "return"): (334, 468),
              ("no-termination-mask", "bias"): (105, 984), ("no-termination-mask", "return"): (4, 196),
              ("mean-of-twins", "bias"): (95, 128), ("no-tanh-correction", "bias"): (-11, 4)}
    for (arm, name), (low, high) in stated.items():  # the ranges the sentences give
        assert (round(min(hopper_late[arm][name].values())), round(max(hopper_late[arm][name].values()))) == (low, high)
    tanh_gap = gallery.late_entropy_gap(finished_hopper["no-tanh-correction"], "Hopper-v5")
    assert (round(min(tanh_gap.values())), round(max(tanh_gap.values()))) == (276, 375)
    saturated_percent = [round(100 * v) for v in tanh_late["saturated"].values()]
    assert (min(saturated_percent), max(saturated_percent)) == (96, 98)

# %% [markdown]
# **Figure 9.12.** Hopper-v5: each of the three bugs (colour) against the healthy runs (gray), one row each. Look for
# a bias above the gray one (first and third rows), with a TD error below the gray one (first row) or above it
# (third); and for the entropy gap and saturation of Figure 9.6 (second row), whose bias reads thousands early while
# the temperature is still large. The table gives each arm's late readings: each seed's median over 30k to 50k steps,
# then the median over seeds, with the worst and best seed.
#
# The healthy runs are the baseline: late returns of 334 to 468 (still climbing at 50k), a bias of +6 to +15, a TD
# error near 2, 6 to 8% of actions at the edge, both entropies at the target $-3$, and a replay ratio of 1. What the
# robot shows, bug by bug:
#
# * `no-termination-mask` does what the argument said. The critic sits far above the soft return (late bias
#   105 to 984, against the healthy 6 to 15), and the robot learns little (late return 4 to 196, against
#   334 to 468). Its TD error is *below* the healthy one's, as `frozen-target`'s is. A large bias beside a small TD
#   error says that the critic fits its target well, and the target is wrong. One seed (1) collapses at 25k: from then
#   on the robot falls at once, its critic climbs to about 1,300, and its temperature climbs at every evaluation to
#   47.5k, from 0.04 to 0.85 (0.72 at 50k). A run broken that badly shows more than its own bug's signature.
# * `no-tanh-correction` shows its entropy gap, hundreds of nats here (276 to 375), with 96 to 98% of the actions at
#   the edge. The learner's entropy sits at $3 \times 3.42 = 10.3$, the clamp's peak in three dimensions. Early, while
#   the temperature is still large, the bias reads thousands: the soft return adds the book's entropy bonus, and the
#   book's entropy of these saturated actions is hundreds of nats below zero. Late, the temperature has fallen below
#   $10^{-4}$, the bonus vanishes from both sides, and the bias is back near 0 (−11 to +4). The gap between critic and
#   soft return is the temperature times the entropy gap, summed over the discounted future. The return is split:
#   two seeds stay near 220 from 12.5k on, below every healthy seed, and the third's late median, 821, is above every
#   healthy seed's.
# * `mean-of-twins`, the faintest mark on Pendulum, is plain on Hopper: a late bias of 95 to 128, against the healthy
#   6 to 15. That is close to what chapter 6 measured for a single critic on this robot (late means of 111.5 to
#   174.5 over 80k to 100k steps). Its TD error runs about twice the healthy one's, where the mask's runs below it, and its
#   return is healthy. Chapter 4's toy model says why the mean fails where the minimum holds: the actor climbs the
#   critics' errors, and the mean of two keeps more of them.

# %% [markdown]
# ### The signatures, checked
#
# Each sentence above that names a reading is a claim about the committed runs. The cell measures it on every finished
# seed: the seed's median over the late window, from 10k of 15k steps on Pendulum (the last third) and from 30k of 50k
# on Hopper (the last 40%). It asserts the signatures a planted line forces and prints the others as observations.

# %%
signatures = {"Pendulum-v1": gallery.signature_rows(pendulum, "Pendulum-v1", 15_000),
              "Hopper-v5": gallery.signature_rows(hopper, "Hopper-v5", 50_000)}
for env_id, rows in signatures.items():
    if rows:
        print(f"{env_id}:")
        display(gallery.signature_table(rows))
    for row in rows:
        if row["asserted"] and BOOK_RESULTS:
            assert row["holds"], f"{row['bug']}: the chapter says '{row['sentence']}', and the runs disagree: {row}"
        elif not row["holds"]:
            kind = "asserted on the book's results" if row["asserted"] else f"an observation, p = {row['p']:.2f}"
            print(f"({row['bug']}: '{row['sentence']}' does not hold on these runs; {kind})")
    pending = sorted({s.bug for s in gallery.SIGNATURES[env_id]} - {row["bug"] for row in rows})
    if pending:
        print(f"pending on {env_id}, no finished run yet:", ", ".join(pending))

# %% [markdown]
# **Table 9.3.** Each signature, on Pendulum and on Hopper: the median over seeds, with the range from the worst to the
# best, and how it is checked. "Asserted" marks a signature the planted line forces, checked on the book's results;
# "observed, p" one the runs show, with its one-sided rank test's $p$ (0.05 is the smallest three seeds a side can
# give: every bug seed beyond every healthy seed; the Reproducibility notes say more).

# %% [markdown]
# ## The symptom table
#
# The gallery read the other way round: from what you see to what to check. Each row names the gallery's run that
# shows it and the chapter that explains the right version.
#
# | symptom | look at | likely causes | in the gallery | explained in |
# |---|---|---|---|---|
# | late in a run: critic far **above** the soft return (Pendulum: by 100 more than a healthy critic); with a wrong target, the return flat and the TD error below a healthy one's | critic, TD error, entropy gap | target critics not updated, or never synced; a bootstrap through terminal states; a $\log\pi$ bug while the temperature is large (then the entropies disagree too) | `frozen-target`, `no-termination-mask` (Hopper), `no-tanh-correction` (Pendulum) | [chapter 4](04_continuous_sac.py), eq. (polyak) and (soft-q-target) |
# | critic **below** the soft return of the running policy, and sinking, with the temperature steady | critic, TD error, temperature | the next action from a stale or target policy; a bug in the target's $\log\pi$ (a climbing temperature sinks it too) | `stale-next-action` | [chapter 4](04_continuous_sac.py), eq. (soft-q-target) |
# | critic further above the soft return than a healthy critic, no entropy gap, the TD error (on Hopper) above a healthy one's and the return healthy (on Pendulum a hint over several seeds; on Hopper about tenfold) | critic, entropy, TD error | the mean of the twins, or one critic | `mean-of-twins` | [chapter 6](06_baselines_and_ablations.py), the overestimation measured |
# | learner's entropy far above the measured one; actions at the edge | entropy, saturated, log-std | no tanh correction; clipping instead of squashing | `no-tanh-correction` | [chapter 4](04_continuous_sac.py), eq. (tanh-log-prob) |
# | learner's and measured entropy a constant apart; the critic a little above the soft return | entropy, bias | $\log\pi$ in environment units on a box that is not $[-1, 1]$ | `log-pi-in-env-units` | [chapter 4](04_continuous_sac.py), "Which units" |
# | the temperature the updates use several times smaller than the one the agent reports, or starting near 0 (or below zero) | temperature, both readings | $\log\alpha$ used as $\alpha$ (or $\alpha$ optimised directly) | `alpha-without-exp` | [chapter 3](03_temperature_as_dual_variable.py), Experiment 6 |
# | temperature climbing all run, entropy below its target, TD error about twice a healthy one's | temperature, entropy, TD error | an unreachable target entropy (sign, units, a discrete target on a continuous box) | `target-entropy-sign` | [chapter 3](03_temperature_as_dual_variable.py), "which targets can be reached" |
# | TD error and gradients far beyond the rewards' scale (hundreds of times a healthy run's) | TD error, gradients | reward scale; a learning rate too large | `reward-scale-100` | [chapter 3](03_temperature_as_dual_variable.py) (the temperature under Adam), [chapter 6](06_baselines_and_ablations.py) (the learning-rate sweep) |
# | replay ratio not what the config says | replay ratio | `train_freq`/`gradient_steps` knobs, an update skipped in the loop | (the healthy run shows 1) | [chapter 4](04_continuous_sac.py), the algorithm box |
# | TD error about twice a healthy run's late, the bias and the rest healthy | TD error, then the unit tests | truncation treated as termination on a task with short episodes | `truncation-as-termination` | [chapter 4](04_continuous_sac.py), the mask; [chapter 5](05_sac_on_mujoco_robots.py), how an episode ends |
# | a resumed run dips, or starts its random phase again | the return and the replay ratio after the resume | the replay buffer, the optimisers or the step count left out of the checkpoint | - | the README's run queue (what a checkpoint holds) |
# | two runs of one seed differ | the first step where they part | thread counts that round differently, an unseeded generator, a GPU's kernels | - | the README's "Threads"; [chapter 4](04_continuous_sac.py) (rounding, not bit-identity) |
# | SAC refuses the task's actions | the action space | a `Discrete` space: this SAC is for boxes | - | [chapter 3](03_temperature_as_dual_variable.py), targets for discrete actions |
#
# **Table 9.4.** The symptom table.
#
# Two things the table cannot do. A bug with a faint mark (the mean of the twins on Pendulum, truncation as
# termination) is caught for sure only by a unit test. And bugs can share a symptom. The first row has three causes:
# the entropy gap tells the $\log\pi$ bug from the other two, and only the code tells those two apart (though a task
# without terminations, like Pendulum, rules out the mask).

# %% [markdown]
# ## What we learned
#
# * **Log what each quantity should be, beside what it is, measured with the book's equations.** A bug in $\log\pi$
#   hides from a learner that measures itself, not from an entropy computed from the actor's outputs. And the
#   dashboard must not change the run it watches (Experiment 2).
# * **The entropy gap names the log-probability bug.** A constant $\log 2$ on Pendulum: $\log\pi$ in the environment's
#   units. A large gap, with the actions at the box's edge and the log-std at its clamp: no tanh correction.
# * **The temperature names its own bugs, if you log the one the loss uses.** Several times smaller than the one the
#   agent reports, and starting near 0: $\log\alpha$ used as $\alpha$. Its dip below zero lasts a few dozen updates,
#   and then the loss pulls it back. Rising at every evaluation, with the entropy below its target: a target that
#   cannot be reached.
# * **Late in a run, the critic's error points at the cause.** Far above the return beside a small TD error: a target
#   that is wrong (one that does not move, or does not stop at falls). Above, with the entropies apart: a wrong
#   $\log\pi$, while the temperature is large. Below, and sinking, with the temperature steady: a target that values
#   another policy. Early on, a healthy critic sits above too.
# * **Some bugs are faint on one task and plain on another.** The mean of the twins moves Pendulum's bias by a few
#   units (Figure 9.5), and Hopper's about tenfold (Figure 9.12). Truncation treated as termination shows only as a TD
#   error about twice the healthy one (Figure 9.11), which other causes share. A unit test, not a dashboard, is what
#   catches them for sure.

# %% [markdown]
# ## Exercises
#
# In `exercises/ch09_debugging.py`:
#
# * `mystery_run`: the run plan's `ch09-mystery` is SAC on Pendulum-v1 with one of the gallery's bugs planted, on a
#   seed the gallery did not use. Its dashboard is below, beside the healthy runs. Read it panel by panel against the
#   symptom table, and return the bug's name as a string, one of `softac.lab.bugs.BUGS` (e.g. `"mean-of-twins"`). A
#   reading that a planted line forces (Table 9.3's asserted rows) outranks a faint one.
# * `update`: a colleague's copy of `SAC.update` with two wrong lines, each a bug of the gallery or a close cousin.
#   Fix both, then set `FIXED = True`: that tells the grader to compare your update with `SAC.update` on one step.
# * `saturated_share`: the dashboard's eq. (saturated-share), by hand, from the actor's mean and log-std and the noise
#   $\varepsilon$, each an array of shape `(B, A)`.
#
# Grade them with `softac grade ch09`.

# %%
mystery = plan.rows("ch09-mystery")
if mystery:
    plot_dashboard({"healthy": pendulum.get("healthy", []), "mystery": mystery} if "healthy" in pendulum
                   else {"mystery": mystery}, reference="healthy")
    plt.show()
    for name, reading in gallery.MYSTERY_READINGS.items():
        print(f"{name}, late: mystery {gallery.spread(reading(mystery, 'Pendulum-v1'))}, healthy seeds "
              f"{gallery.spread(reading(pendulum.get('healthy', []), 'Pendulum-v1'))}")
else:
    print("the mystery run is not committed yet (experiment ch09-mystery)")

# %% [markdown]
# **Figure 9.13.** The mystery run (colour) against the healthy Pendulum runs (gray).

# %% [markdown]
# ## Reproducibility notes
#
# **The runs.** Every arm is an experiment of `book/runs.toml` (`ch09-pendulum-<arm>`, `ch09-hopper-<arm>`,
# `ch09-mystery`), with `config = { fused_update = false }`, `dashboard = true` and, for a bug, `bug = "<name>"`, which
# is part of the run's fingerprint. Pendulum-v1 ran 15k steps, evaluated every 1k; Hopper-v5 50k, every 2.5k; ten
# deterministic episodes per evaluation, SACConfig's other defaults. The cell prints what each committed run's
# metadata records.

# %%
for task, arms in (("pendulum", pendulum), ("hopper", hopper)):
    for arm in arms:
        for env_id, result in plan.results(gallery.experiment(task, arm)).items():
            metas = result["meta"]
            cpus = sorted({m.get("cpu", "?") for m in metas})
            hours = sum(m.get("core_hours", 0.0) for m in metas)
            planted = sorted({m.get("bug", "none") for m in metas})
            print(f"{gallery.experiment(task, arm)}: seeds {result['seeds']}, bug {planted}, update "
                  f"{sorted({m.get('update') for m in metas})}, {hours:.2f} core-hours, on {', '.join(cpus)}")
# the mystery run against the signatures of the bug the plan planted in it, without printing the bug (the exercise)
planted_in_mystery = {item.run.bug for item in plan.items_of("ch09-mystery")}.pop()
if mystery and "healthy" in pendulum:
    shown = gallery.signature_rows({"healthy": pendulum["healthy"], planted_in_mystery: mystery}, "Pendulum-v1", 15_000)
    if shown:
        print(f"the mystery run shows its bug's signature: {'yes' if all(r['holds'] for r in shown) else 'no'}")
        if BOOK_RESULTS:
            assert all(r["holds"] for r in shown if r["asserted"]), "the mystery run lacks its bug's signature"
    else:
        print("the mystery run has not finished its 15k steps")

# %% [markdown]
# **Asserted and observed.** The gallery is descriptive at three seeds: it declares no comparison in the plan. A
# signature that follows from the planted line, whatever the seed, is asserted on the book's results. The others are
# observations, even where the runs separate clearly: that the TD error of `stale-next-action` runs above the healthy
# one's is what the runs show, not a consequence of the line that holds on every seed. Table 9.3 prints each
# observation with the one-sided exact rank $p$ (Mann-Whitney) of its three seeds against the healthy three. Read it as
# a measure of separation, not as a test at chapter 5's 5% level. At three seeds a side the smallest $p$ can be is
# $1/20$, which means only "every seed beyond every healthy seed" (chapter 5's box on what $n$ seeds can tell you). And
# the arms share their seeds and their first 5,000 random steps, so the samples are paired, which a rank test of two
# independent groups ignores. Table 9.3 gives medians with the worst and best seed, since at three seeds the median is
# one of them. The healthy bias moves by tens between readings, which is why `mean-of-twins`'s signature is only
# observed.
#
# **The dashboard.** `softac.lab.dashboard`, every evaluation row: the window's updates counted by a wrapper of the
# trainer's update (`CountedUpdate`: tensor sums, no host sync); a probe batch of 256 buffer rows drawn with
# `torch.Generator` seeded seed + 5,000,000 + step; the learner's losses and their gradients by `torch.autograd.grad`;
# the book's entropy, saturation and clamp share from 4 samples per probe state; five sampled episodes seeded
# seed + 6,000,000 + step + episode, in copies of the task whose time limit is extended by $H$ (Pendulum: 659 steps,
# Hopper: 1,459), stepped together so that one batched forward of the actor serves them all. The soft return uses the
# temperature the window's updates used and the book's $\log\pi$: the value a correct critic, trained in that window,
# would estimate. A learner with a wrong $\log\pi$ trains its critic towards another value, which the bias shows too. A window that
# starts at a resume covers the steps since the resume. `tests/test_dashboard.py` checks the bit-for-bit claim on both
# updates (`SAC.update` and the fused one), the replay ratio at two updates per step, the hand case of Experiment 1,
# that the measured entropy ignores a planted log-probability bug, and the queue's and the CLI's columns.
#
# **Costs.** The script times each piece in CPU seconds at one thread, with `SAC.update` (the gallery's update); an
# evaluation is ten deterministic episodes. Hopper's reading is timed with a trained actor too (chapter 6's, whose
# episodes run long), and Table 9.1 uses the larger of the two. Hopper's evaluation is timed early in a run; later,
# longer episodes make its share lower than shown. The command: `OMP_NUM_THREADS=1 python
# benchmarks/dashboard_overhead.py --rounds 1 --learning-steps 1000 --late-actor
# Hopper-v5=book/results/ch06_twin_q/Hopper-v5_seed0_actor.pt --json book/results/ch09_dashboard_overhead.json`, on the
# book's 2-core AMD EPYC, while the run queue and other work kept the machine's load average near 10. CPU time is less
# disturbed by load than wall time, but not immune to it: the learning rate measured by the two runs of the script
# differs by up to 11% (the counted wrapper's change, the file's `counted_wrapper_change`, is within that noise). The
# plan's comments price the gallery from the first run, without the trained actor: about 0.056 core-hours a Pendulum run
# and 0.27 a Hopper run, 5.0 core-hours in all; the committed file is the second run. The healthy arm's seed 0 was trained
# by `softac runs work --only` with a private `SOFTAC_RUNS` folder, the other runs by the book's queue; the metadata
# above says which machine made each.
#
# **The mystery run.** `ch09-mystery` plants a bug chosen so that the exercise can be solved
# on any seed. The plan first planted one whose signature is as noisy as the seeds; it was changed before any step of
# the run had trained. The cell above checks the run against its bug's signatures without naming the bug.
#
# **Where the bugs were met.** [Spinning Up #314](https://github.com/openai/spinningup/issues/314) and [CleanRL
# #524](https://github.com/vwxyzjn/cleanrl/issues/524) on $\log\pi$'s units, [Stable-Baselines3
# #2013](https://github.com/DLR-RM/stable-baselines3/issues/2013) and [LeRobot
# #1871](https://github.com/huggingface/lerobot/issues/1871) on the temperature loss and the target's sign, [rlkit
# #50](https://github.com/rail-berkeley/rlkit/issues/50) on a diverging temperature: each was met or proposed there.
#
# **The planted bugs.** Each wrong piece is compiled from the reference's source at planting time
# (`bugs.edited_source`), so a later edit to the reference carries into its bugs; a run's metadata records the softac
# version that made it, and the bug it planted. The exception is `target-entropy-sign`, which sets an attribute: its
# line in Table 9.2 is written by hand, and it ignores `config.target_entropy`. The stale policy of `stale-next-action`
# is a copy of the actor at planting, before the first update; a resumed run plants again from its seed, which rebuilds
# the same initial actor. `tests/test_bugs.py` checks that each wrong piece is its reference with exactly one line
# changed, and that each computes what its line says, against the right computation written out by hand.
