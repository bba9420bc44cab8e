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
# # Chapter 8. Case study: a biped learns to walk a line
#
# This chapter rebuilds a published comparison of SAC, DDPG and TD3 on a small 3-D biped that must walk along a
# straight line. We build the task from the paper's equations, check its reward term by term against the simulator,
# train the three learners, and set our results beside the paper's Tables 2 and 3.
#
# ## The idea: rebuilding a paper
#
# The paper is "A Trajectory Control for Bipedal Walking Robot Using Stochastic-Based Continuous Deep Reinforcement
# Learning", one of the sources this book builds on (our copy names no authors, venue or year). It trains a biped
# with SAC's first version (Haarnoja et al. 2018a), DDPG (Lillicrap et al. 2016) and TD3 (Fujimoto et al. 2018). It
# ranks them SAC, DDPG, TD3, both by the total reward of their training episodes (its Table 2) and by the share of
# those episodes that succeed (its Table 3).
#
# A paper's text is rarely enough to run its experiment again. This one gives the observation, the reward, the
# terminations and the torque range. It does not give the robot's masses, the length of an episode, or what counts
# as a success. Rebuilding it means filling each gap, saying how, and then asking which results can survive the
# change. The absolute totals cannot: they depend on the robot and on how many episodes are summed. The *order* of
# the learners can, and that is what we compare.
#
# Figure 8.1 shows our robot, `softac/Biped-v0`, in its neutral pose. It has a box for a torso and two legs with a
# hip, a knee and an ankle each. All six joints swing the legs forwards and backwards; none rolls. The robot can
# therefore keep its balance sideways only by when, and how far forward, it puts its feet down.

# %%
import math
import os
import tempfile
from collections import Counter
from dataclasses import replace
from pathlib import Path

os.environ.setdefault("MUJOCO_GL", "egl")  # MuJoCo renders offscreen through EGL: no display needed

import matplotlib.pyplot as plt
import mujoco
import numpy as np
from IPython.display import display
from matplotlib.ticker import FuncFormatter
from scipy.stats import mannwhitneyu

from softac import quick_mode
from softac.baselines import DDPGConfig, SACv1, TD3Config, load_policy
from softac.envs import BIPED_ID, biped, make_env
from softac.envs.biped import OBSERVATION_LAYOUT, BipedEnv, success_rate
from softac.lab.pictures import episode_frames, filmstrip
from softac.lab.results import (OUTCOME_FIELDS, PAPER_BIPED, PAPER_BIPED_EPISODES, column_by_seed, core_hours,
                                experiment_state, method_statistics, outcome_statistics, training_episodes,
                                training_outcomes)
from softac.lab.runs import ALGORITHMS, load_plan
from softac.lab.show import source
from softac.lab.site import policy_animation, show_animations
from softac.lab.stats import markdown_table, read_hypothesis, rank_test_p, verdict_rows
from softac.plotting import legend_or_pending, plot_learning_curves
from softac.sac import SAC, SACConfig
from softac.train import Trainer

from bookhelpers.ch08 import (SETTINGS, Table, check_stated, equal_episodes_table, figure, on_book_results,
                              order_line, pairs_table, per_seed_table, placing, spread_cell, study_table)

QUICK = quick_mode()
THOUSANDS = FuncFormatter(lambda x, _: f"{x / 1000:g}k")  # environment steps on an axis
env = make_env(BIPED_ID)
base = env.unwrapped
Ts = base.model.opt.timestep * base.frame_skip  # the control period, from the model's own timestep
Tf = env.spec.max_episode_steps * Ts  # the episode's length, from the registered time limit
gears = base.model.actuator_gear[:, 0]
GAMMA = SACConfig().gamma  # the discount every learner here uses
plan = load_plan()
BOOK = on_book_results(plan)  # the sentences describe the committed results; a test's made-up runs get notes instead

# %%
still = BipedEnv(reset_noise_scale=0.0, render_mode="rgb_array", width=320, height=320)
still.reset(seed=0)
side = still.render()
renderer = mujoco.Renderer(still.model, 320, 320)
front_left = mujoco.MjvCamera()
front_left.lookat[:], front_left.distance, front_left.azimuth, front_left.elevation = [0, 0, 0.4], 1.5, 210, -15
renderer.update_scene(still.data, camera=front_left)
three_quarter = renderer.render()
camera_at = renderer.scene.camera[0].pos.copy()
assert camera_at[0] > 0 and camera_at[1] > 0  # ahead of the robot (+x) and on its left (+y)
renderer.close()
fig, axes = plt.subplots(1, 3, figsize=(10.5, 3.6))
for ax, image, title in zip(axes, (side, three_quarter), ("from the side (the env's camera)", "from the front left")):
    ax.imshow(image)
    ax.set(xticks=[], yticks=[], title=title)
# the front view to scale, drawn from the model's own geoms in the neutral pose (every one axis-aligned there)
sketch, m = axes[2], still.model
feet_inner_edges = []
for g in range(m.ngeom):
    name = m.geom(g).name
    if name in ("floor", "line"):
        continue
    assert np.allclose(np.abs(still.data.geom_xmat[g].reshape(3, 3)), np.eye(3)), name
    size = m.geom_size[g]
    half_width, half_height = ((size[1], size[2]) if m.geom_type[g] == mujoco.mjtGeom.mjGEOM_BOX
                               else (size[0], size[1] + size[0]))  # a capsule: radius, half-length plus the cap
    y, z = still.data.geom_xpos[g][1:]
    sketch.add_patch(plt.Rectangle((y - half_width, z - half_height), 2 * half_width, 2 * half_height,
                                   color="C0" if name == "torso" else "0.6"))
    if name.endswith("_foot"):
        feet_inner_edges.append(abs(y) - half_width)
robot_com = still.data.subtree_com[still.model.body("torso").id]  # the whole robot's centre of mass
sketch.axvline(0, color="goldenrod", ls="--", lw=1, label="the line y = 0")
sketch.axhline(0, color="k", lw=0.8)
sketch.plot(robot_com[1], robot_com[2], "kx", ms=8, mew=2, label="centre of mass")
for sign in (-1, 1):
    sketch.annotate("", xy=(sign * min(feet_inner_edges), -0.03), xytext=(0, -0.03),
                    arrowprops=dict(arrowstyle="<->", lw=0.8))
sketch.text(0, -0.075, f"{min(feet_inner_edges):.2f} m each side", ha="center", fontsize=7)
sketch.set(xlim=(-0.3, 0.3), ylim=(-0.1, 0.85), aspect="equal", xlabel="y (m), + to the robot's left",
           ylabel="z (m)", title="from the front, to scale")
sketch.legend(fontsize=6, loc="upper right")
plt.tight_layout()
plt.show()
still.close()
assert side.shape == three_quarter.shape == (320, 320, 3) and side.std() > 0 and three_quarter.std() > 0
assert abs(robot_com[1]) < 1e-9 and all(math.isclose(edge, 0.03) for edge in feet_inner_edges)  # the caption's numbers

# %% [markdown]
# **Figure 8.1.** `softac/Biped-v0` in the neutral pose. Left: the environment's own camera, which follows the torso.
# Middle: from the front left, with the line $y = 0$ to follow (yellow). Right: the front view to scale. The centre
# of mass sits over the line, 0.03 m inside each foot's inner edge. On one foot it is outside that foot, and with no
# roll joint the robot cannot shift it over: it cannot stand still on one foot.
#
# ## The task
#
# Section 3.1 of the paper describes the robot and its goal. The torso is 0.35 m high, 0.2 m long and 0.24 m wide.
# Each of the six joints is driven by a torque between -3 and 3 N m, which the agent sets through an action in
# $[-1, 1]$. The goal is to walk "like a human gait" along a straight line. An episode ends when the torso falls,
# strays more than 1 m from the line, or tilts more than 0.7854 rad (45°). Section 3.3 scores each learner by its
# success rate over its 2,000 training episodes.
#
# ## The equations
#
# **The reward.** The paper's eq. (9), with the readings of the table of gaps below:
#
# $$ \begin{aligned} r_t &= v_x - 3\,p_y^2 - 50\,p_z^2 + 25\,\frac{T_s}{T_f} \\
# &\quad {}- 0.02 \sum_{i=1}^{6} \tau_{i,t-1}^2. \end{aligned} \tag{biped-reward} $$
#
# * $v_x = (x_t - x_{t-1}) / T_s$ pays forward progress. Summed over an episode it telescopes to $(x_T - x_0)/T_s$,
#   so every metre walked is worth $1/T_s = 40$, however it is walked. (An instantaneous velocity could instead be
#   earned by vibrating in place.)
# * $-3\,p_y^2$ keeps the robot on the line $y = 0$, and $-50\,p_z^2$ keeps the torso at its standing height. A
#   torso 0.3 m low costs 4.5 a step.
# * $25\,T_s/T_f$ is a survival bonus of 0.0625 a step. It is paid on every step, the last one included: 25 over a
#   full episode.
# * $-0.02 \sum_i \tau_{i,t-1}^2$ charges the torque that acted over the step ending at $t$, in normalised units: at
#   most $0.02 \times 6 = 0.12$ a step.
#
# Here $\tau$ is the paper's joint torque, so the Polyak rate ($\tau$ in chapter 4, `tau` in the configurations) is
# written $\rho$.
#
# **The observation.** The paper's eq. (8) lists, in this order,
#
# $$ o_t = [\,p\ \ \dot p\ \ \varphi\ \ \omega\ \ \theta_L\ \ \dot\theta_L\ \ \theta_R\ \ \dot\theta_R\ \ a_{t-1}\ \ F\,]: \tag{biped-observation} $$
#
# the torso's distance $p_y$ from the line and its height $p_z$ above the standing height. Then come its velocity
# $\dot p$, its roll, pitch and yaw $\varphi$, and its angular velocity $\omega$. Last are each leg's joint angles and
# speeds, the last action, and the feet's contact forces. This $\dot p$ is instantaneous; the reward's $v_x$ is the
# displacement over a step.
#
# **The end of an episode.** With $h_t = p_z + 0.625$ m the height of the torso's centre of mass, an episode
# terminates when
#
# $$ \begin{aligned} & h_t \le 0.1\ \mathrm{m} \quad\text{or} \\
# & \lvert p_y \rvert > 1\ \mathrm{m} \quad\text{or} \\
# & \max\big(\lvert\text{roll}\rvert, \lvert\text{pitch}\rvert, \lvert\text{yaw}\rvert\big) \\
# &\quad > 0.7854\ \mathrm{rad}. \end{aligned} \tag{biped-termination} $$
#
# Reaching $T_f$ is a truncation, not a termination. The learner bootstraps there, since the robot could have gone on
# walking (chapter 4's rule): its target keeps $\gamma V(s')$ at $T_f$ and drops it only after a termination.
#
# **The paper's two scores.** Table 2 reports a total reward, which the paper does not define. We read it as the sum
# of the returns of all $E$ training episodes,
#
# $$ R_{\text{total}} = \sum_{e=1}^{E} \sum_{t=1}^{T_e} r^{(e)}_t. \tag{total-reward} $$
#
# Table 3 reports the success rate of the paper's eq. (10),
#
# $$ \mathrm{SR} = \frac{\mathrm{SE}}{\mathrm{TE}} \times 100, \tag{success-rate} $$
#
# with SE the number of successful training episodes and TE the number of all training episodes.
#
# ## The gaps, and how we filled them
#
# `softac/Biped-v0` (`softac.envs.biped`) is this task on MuJoCo. The paper builds on "S. Castro's model", and its
# observation, reward and terminations are those of MathWorks' example "Train Biped Robot to Walk Using
# Reinforcement Learning Agents" (sources: the Reproducibility notes). Where the paper is silent we took that
# example's values, and where both are silent, our own. The table lists every choice; the module's docstring gives
# the reasons.
#
# | | the paper | softac/Biped-v0 |
# |---|---|---|
# | observation, eq. (biped-observation) | "29 data" | eq. (8) as written: **31** values. The paper's 29 (and MathWorks' list) leave out the contact forces $F$ |
# | contact forces $F$ | no unit | each foot's normal force over the robot's weight (about 0.5 each when standing) |
# | control period $T_s$ | "the environment of time during training" | $T_s = 0.025$ s: five 5 ms physics steps per action (MathWorks' sample time) |
# | episode length $T_f$ | "the final time of the training" | $T_f = 10$ s, 400 actions (MathWorks' end time); reaching it is a truncation, not a termination |
# | $25\,T_s/T_f$ in eq. (biped-reward) | as printed | the constant $0.025/10$: 0.0625 a step, 25 over a full episode (the paper's totals decide, below) |
# | $\tau$ in eq. (biped-reward) | "the torque of joint $i$", no unit | the normalised action ($\tau / 3$ N m), as MathWorks' formula charges its action. In N m, acting at random would cost almost six times the survival bonus |
# | $p_z$ in eqs. (biped-reward), (biped-observation) | "normalized with respect to the robot center of mass" | the torso's centre-of-mass height minus its standing height, 0.625 m |
# | $v_x$ in eq. (biped-reward) | the velocity along x | the torso's forward displacement over one control period, divided by $T_s$ |
# | eq. (biped-termination) | $p_z \le 0.1$, $p_y > 1$, $\varphi > 0.7854$ | the height $h_t$ (not $p_z$, which is 0 when standing) at or below 0.1 m; $\lvert p_y \rvert > 1$ m and $\lvert\varphi\rvert > 0.7854$ rad, both sides alike |
# | success | not defined | reach $T_f$ without termination, the torso's centre of mass at $x \ge 2$ m along the line (a mean 0.2 m/s) |
# | eq. (total-reward) | not defined (the conclusion calls it the "episode reward") | the sum of the returns of all training episodes: 192 an episode for the paper's SAC (below) |
# | joints | "roll joints" | all six turn about the lateral axis: roll and yaw are not actuated (Figure 8.1) |
# | the rest | not given | masses (2.5 kg in all), leg lengths, joint ranges, damping, foot boxes, the start noise: ours, in the docstring |
#
# The constants, read from the environment itself:

# %%
print(f"{BIPED_ID}: Ts = {Ts:g} s, Tf = {Tf:g} s = {env.spec.max_episode_steps} actions; "
      f"observation {env.observation_space.shape}, action {env.action_space.shape} in "
      f"[{env.action_space.low.min():g}, {env.action_space.high.max():g}], torque = {gears[0]:g} N m x action")
print(f"torso: {2 * base.model.geom('torso').size} m (long, wide, high); robot mass "
      f"{base.model.body('torso').subtreemass[0]:.2f} kg")
assert math.isclose(Ts, biped.CONTROL_PERIOD) and math.isclose(Tf, biped.EPISODE_SECONDS)
assert env.spec.max_episode_steps == biped.MAX_EPISODE_STEPS == round(Tf / Ts) == 400
assert np.allclose(gears, 3.0) and env.action_space.shape == (6,) and env.observation_space.shape == (31,)
assert np.allclose(2 * base.model.geom("torso").size, [0.2, 0.24, 0.35])
assert sum(s.stop - s.start for name, s in OBSERVATION_LAYOUT.items() if name != "F") == 29  # the paper's count

# %% [markdown]
# ## The algorithms
#
# **Algorithm 8.1: one step of `softac/Biped-v0`** (`BipedEnv.step`)
#
# ```
# input: an action a in [-1, 1]^6
# apply the torques 3a N m for five physics steps of 5 ms         (one control period, Ts = 0.025 s)
# o_t <- the 31 numbers of eq. (biped-observation)
# r_t <- the five terms of eq. (biped-reward), each reported in info, and their sum
# terminated <- a bound of eq. (biped-termination) is passed
# truncated  <- this is the episode's 400th step                  (Tf = 10 s)
# success    <- truncated, not terminated, and the torso is at x >= 2 m
# return o_t, r_t, terminated, truncated, info
# ```
#
# **Algorithm 8.2: the paper's SAC beside ours.** The paper trains SAC's first version (its section 3.2; chapter 6's
# `SACv1`). This study runs the second (chapter 4's `SAC`). Each gradient step uses a batch $(s, a, r, s', d)$ from
# the replay buffer, where $d = 1$ only if the episode terminated at $s'$. A truncation at $T_f$ has $d = 0$, so its
# target keeps $\gamma V'(s')$.
#
# | | SAC v1, the paper's | SAC v2, this study's |
# |---|---|---|
# | networks | a soft value $V$ and its slow copy $V'$; twin $Q_1, Q_2$; a policy $\pi$ | twin $Q_1, Q_2$ and their slow copies $\bar Q_1, \bar Q_2$; a policy $\pi$ |
# | value step | regress $V(s)$ on $\min_j Q_j(s, \tilde a) - \alpha \log\pi(\tilde a \mid s)$, $\tilde a \sim \pi(\cdot \mid s)$ (eq. v1-value-target) | none: there is no $V$ |
# | critic target | $y = r + \gamma (1 - d)\, V'(s')$ (eq. v1-q-target) | $y = r + \gamma (1 - d)\,[\min_j \bar Q_j(s', a') - \alpha \log\pi(a' \mid s')]$, $a' \sim \pi(\cdot \mid s')$ (eq. soft-q-target) |
# | critic step | regress $Q_1, Q_2$ on $y$ | the same (eq. soft-q-loss) |
# | policy step | minimise $\mathbb E[\alpha \log\pi(\tilde a \mid s) - \min_j Q_j(s, \tilde a)]$ (eq. policy-loss) | the same |
# | temperature | $\alpha$ fixed | one step on $J(\log\alpha)$ (eq. log-temperature-loss) |
# | slow copies | $V' \leftarrow (1 - \rho) V' + \rho V$ (eq. polyak) | $\bar Q_j \leftarrow (1 - \rho) \bar Q_j + \rho Q_j$ (eq. polyak) |
#
# The section "Which SAC" below says why the study runs only the second version.
#
# **Algorithm 8.3: the study**
#
# ```
# for each learner in SAC (v2), DDPG (2016 settings), TD3 (current authors' settings):
#     for each seed in 0, 1, 2:
#         act uniformly at random for 5,000 steps, then by the learner's own exploration
#         train for 200,000 environment steps, logging every training episode (return, length, success)
#         every 5,000 steps, evaluate the deterministic policy on 10 episodes
#             (SAC: tanh of the Gaussian's mean, scaled to the action box; DDPG, TD3: the actor without noise)
#     the paper's Table 2 (our Table 8.3): R_total over the logged episodes        (eq. total-reward)
#     the paper's Table 3 (our Table 8.4): SR over the logged episodes, warm-up included   (eq. success-rate)
# ```
#
# The paper trains for 2,000 episodes instead. A budget of episodes would give a learner that falls early fewer
# steps of experience than one that stands, so we fix the steps, and the number of episodes becomes a result.
#
# ## The code
#
# The environment computes the five terms of eq. (biped-reward) separately, reports each in `info`, and pays their
# sum (Algorithm 8.1).

# %%
source(BipedEnv.step)

# %% [markdown]
# Next come the terminations of eq. (biped-termination).

# %%
source(BipedEnv.termination_reasons)

# %% [markdown]
# This is the update the study runs, the right-hand column of Algorithm 8.2 (chapter 4 shows each method it calls).

# %%
source(SAC.update)

# %% [markdown]
# And this is the paper's learner, the left-hand column, as chapter 6's `SACv1` implements it.

# %%
source(SACv1.update)

# %% [markdown]
# ## Hand checks
#
# ### Experiment 8.1: the reward recomputed from MuJoCo's state
#
# **Claim:** on two repeatable episodes, each of the five terms recomputed from MuJoCo's own quantities equals the
# term in `info` at every step, and their sum equals the reward. The first episode, an open-loop gait of sine waves,
# falls within a second, so the height term matters. The second, a PD controller towards the neutral pose with a
# small sine wave added, stays up until $T_f$.
#
# The recomputation does not use the environment's code. It reads the torso's centre of mass from MuJoCo's `xipos`,
# while the environment reads the free joint's position; the torso's frame sits at its centre of mass, so the two
# are one point (asserted). The torque $\tau$ is the torque MuJoCo applied (`qfrc_actuator`) over the motor's gear.

# %%
model, data = base.model, base.data
torso = model.body("torso").id
dofs = [model.joint(name).dofadr[0] for name in biped.JOINTS]
neutral = mujoco.MjData(model)
mujoco.mj_forward(model, neutral)  # the neutral pose: every joint at 0, the model's initial position
standing_height = neutral.xipos[torso][2]
assert math.isclose(standing_height, biped.STANDING_HEIGHT, abs_tol=1e-12)
PHASES = np.array([0.0, 0.5, 1.0, math.pi, math.pi + 0.5, math.pi + 1.0])  # the left leg half a period from the right


def standing_pd(obs):
    angles = np.concatenate([obs[OBSERVATION_LAYOUT["theta_L"]], obs[OBSERVATION_LAYOUT["theta_R"]]])
    speeds = np.concatenate([obs[OBSERVATION_LAYOUT["theta_L_dot"]], obs[OBSERVATION_LAYOUT["theta_R_dot"]]])
    return np.clip(-(8.0 * angles + 0.3 * speeds) / biped.MAX_TORQUE, -1.0, 1.0)


def open_loop_gait(t, obs):
    return 0.6 * np.sin(2 * math.pi * t / 16 + PHASES)


def pd_with_a_wave(t, obs):
    return np.clip(standing_pd(obs) + 0.1 * np.sin(2 * math.pi * t / 40 + PHASES), -1.0, 1.0)


def reward_by_hand(policy, seed: int = 0) -> tuple[list, dict]:
    """One episode under policy(t, obs); at every step, eq. (biped-reward)'s terms from MuJoCo's state, asserted
    equal to info's and their sum to the reward. Returns [(t, terms, reward)] and the last info."""
    obs, _ = env.reset(seed=seed)
    checked, x_start = [], data.xipos[torso][0]
    for t in range(env.spec.max_episode_steps):
        x_before = data.xipos[torso][0]
        obs, reward, terminated, truncated, info = env.step(policy(t, obs))
        com = data.xipos[torso]
        assert np.allclose(com, data.qpos[:3], atol=1e-12), t  # the free joint's position is the torso's COM
        tau = data.qfrc_actuator[dofs] / gears  # N m over the gear: normalised
        terms = {"forward_velocity": (com[0] - x_before) / Ts, "lateral_penalty": -3 * com[1] ** 2,
                 "height_penalty": -50 * (com[2] - standing_height) ** 2, "time_bonus": 25 * Ts / Tf,
                 "torque_penalty": -0.02 * np.sum(tau**2)}
        for term, value in terms.items():
            assert math.isclose(info[f"reward_{term}"], value, rel_tol=1e-9, abs_tol=1e-12), (t, term)
        assert math.isclose(reward, sum(terms.values()), rel_tol=1e-9, abs_tol=1e-12), t
        checked.append((t, terms, reward))
        if terminated or truncated:
            break
    # the forward term telescopes: its sum is the distance covered over Ts
    forward = sum(terms["forward_velocity"] for _, terms, _ in checked)
    assert math.isclose(forward, (data.xipos[torso][0] - x_start) / Ts, rel_tol=1e-9, abs_tol=1e-9)
    return checked, info


for label, policy in (("open-loop gait", open_loop_gait), ("PD controller plus a wave", pd_with_a_wave)):
    checked, info = reward_by_hand(policy)
    print(f"{label}: {len(checked)} steps checked, every term and the total equal; the episode ended by "
          f"{info['terminated_by'] or 'truncation at Tf'}")
    print(f"{'t':>5} " + " ".join(f"{term:>17}" for term in checked[0][1]) + f" {'reward':>9}")
    for t, terms, reward in checked[:2] + checked[-2:]:
        print(f"{t:>5} " + " ".join(f"{value:>17.5f}" for value in terms.values()) + f" {reward:>9.5f}")
    if label == "open-loop gait":
        assert info["terminated_by"] and len(checked) * Ts < 1.0  # falls within a second
    else:
        assert len(checked) == env.spec.max_episode_steps and not info["terminated_by"]

# %% [markdown]
# The printed rows are samples, each episode's first two steps and last two. The check itself is the assert at
# every step: had one term differed anywhere, the cell would have failed.
#
# ### What each term is worth
#
# First the scale of each term; random actions cost exactly $0.02 \times 6 \times \mathbb E[a^2] = 0.04$ a step.
# Then three kinds of whole episode: the PD controller holding the neutral pose, zero torque, and random actions.
# Each return is also discounted by $\gamma = 0.99$, as a learner counts it.

# %%
def run_episode(policy, seed: int) -> dict:
    """One episode of softac/Biped-v0 under policy(obs) -> action: its return (and discounted by GAMMA), the sum of
    each term, its length, the torso's final x, how it ended, whether it succeeded, and at each step which feet
    touch the floor."""
    obs, info = env.reset(seed=seed)
    terms, total, discounted, steps, feet_down = Counter(), 0.0, 0.0, 0, []
    while True:
        obs, reward, terminated, truncated, info = env.step(policy(obs))
        total, discounted, steps = total + reward, discounted + GAMMA**steps * reward, steps + 1
        terms.update({k[len("reward_"):]: v for k, v in info.items() if k.startswith("reward_")})
        feet_down.append(obs[OBSERVATION_LAYOUT["F"]] > 0)  # [left, right]: a normal force, so a contact
        if terminated or truncated:
            return {"return": total, "discounted": discounted, "terms": dict(terms), "length": steps,
                    "x": info["x_position"], "ended_by": info["terminated_by"] or ("truncation",),
                    "success": info["success"], "feet_down": np.array(feet_down)}


steps_per_episode = env.spec.max_episode_steps
bonus = 25 * Ts / Tf  # a step
bonus_per_episode = bonus * steps_per_episode
bonus_discounted = bonus * (1 - GAMMA**steps_per_episode) / (1 - GAMMA)  # a full episode's bonus, discounted
walk_reward = base.success_distance / Ts  # the forward term's sum over 2 m, eq. (biped-reward) telescoped
random_actions = np.random.default_rng(0).uniform(-1, 1, (100_000, 6))
cost_normalised = 0.02 * np.mean(np.sum(random_actions**2, axis=1))
cost_newton_metres = 0.02 * np.mean(np.sum((biped.MAX_TORQUE * random_actions) ** 2, axis=1))
print(f"survival bonus over a full episode: {bonus_per_episode:.2f} ({bonus:.4f} a step); discounted by "
      f"gamma = {GAMMA:g}: {bonus_discounted:.2f}")
print(f"walking the success distance of {base.success_distance:g} m: {walk_reward:.0f} from the forward term")
print(f"random actions' control cost a step: {cost_normalised:.4f} normalised "
      f"({cost_normalised * steps_per_episode:.1f} over a full episode); in N m it would be {cost_newton_metres:.3f}, "
      f"{cost_newton_metres / bonus:.2f} times the survival bonus")
print(f"per step: a metre walked is worth 1/Ts = {1 / Ts:g}; full torque on every joint costs "
      f"{0.02 * len(biped.JOINTS):g}; a torso 0.3 m low costs {50 * 0.3**2:g}")
assert math.isclose(bonus_per_episode, 25.0) and math.isclose(walk_reward, 80.0) and math.isclose(1 / Ts, 40.0)
assert abs(cost_normalised - 0.04) < 0.001 and 5.5 < cost_newton_metres / bonus < 6  # "almost six times"
assert 3 < walk_reward / bonus_per_episode < 3.5  # "more than three times the bonus"

rng = np.random.default_rng(1)
episodes = {"PD controller holding the pose": [run_episode(standing_pd, seed) for seed in range(2 if QUICK else 5)],
            "zero torque": [run_episode(lambda obs: np.zeros(6), seed) for seed in range(2 if QUICK else 5)],
            "uniformly random actions": [run_episode(lambda obs: rng.uniform(-1, 1, 6), seed)
                                         for seed in range(3 if QUICK else 20)]}
TERMS = {"forward_velocity": "forward", "lateral_penalty": "off the line", "height_penalty": "height",
         "time_bonus": "survival bonus", "torque_penalty": "torque"}
fig, ax = plt.subplots(figsize=(8, 3.6))
for i, (label, runs_) in enumerate(episodes.items()):
    ends = Counter(reason for r in runs_ for reason in r["ended_by"])
    print(f"{label}, {len(runs_)} episodes: return {np.mean([r['return'] for r in runs_]):.2f} on average "
          f"(discounted {np.mean([r['discounted'] for r in runs_]):.2f}, at best "
          f"{max(r['discounted'] for r in runs_):.2f}), length {np.mean([r['length'] for r in runs_]):.0f} steps, "
          f"final x {np.mean([r['x'] for r in runs_]):.3f} m, ended by {dict(ends)}, "
          f"successes {sum(r['success'] for r in runs_)}")
    above = below = 0.0  # positive terms stack upwards from 0, negative ones downwards
    for j, (term, name) in enumerate(TERMS.items()):
        value = np.mean([r["terms"][term] for r in runs_])
        ax.bar(i, value, bottom=above if value >= 0 else below, width=0.5, color=f"C{j}",
               label=name if i == 0 else None)
        above, below = (above + value, below) if value >= 0 else (above, below + value)
    ax.plot(i, np.mean([r["return"] for r in runs_]), "k_", ms=40, mew=2, label="return" if i == 0 else None)
    ax.plot(i, np.mean([r["discounted"] for r in runs_]), "kx", ms=8, mew=2,
            label=f"discounted return (gamma {GAMMA:g})" if i == 0 else None)
ax.axhline(0, color="k", lw=0.6)
ax.set(xticks=range(len(episodes)), xticklabels=list(episodes), ylabel="sum over the episode (mean of episodes)")
ax.legend(fontsize=7, loc="lower left", ncol=2)
plt.tight_layout()
plt.show()

pd_runs = episodes["PD controller holding the pose"]
falls = episodes["zero torque"] + episodes["uniformly random actions"]
assert all(r["length"] == steps_per_episode and not r["success"] for r in pd_runs)  # stands for Tf, walks nowhere
assert all(abs(r["return"] - bonus_per_episode) < 1 for r in pd_runs)  # "about 25"
assert all(r["ended_by"] != ("truncation",) for r in episodes["uniformly random actions"])
assert max(np.mean([r["return"] for r in episodes[k]]) for k in ("zero torque", "uniformly random actions")) < min(
    r["return"] for r in pd_runs)  # undiscounted, falling pays less than standing
standing = np.mean([r["return"] for r in pd_runs])
bonus_lost_most = [bonus_per_episode - r["terms"]["time_bonus"] > (standing - r["return"]) / 2 for r in falls]
assert sum(bonus_lost_most) > len(falls) / 2  # most falls lose to standing mainly by the bonus they give up
assert any(r["terms"]["height_penalty"] < -20 for r in falls)  # a few lose far more, to the height term
assert all(abs(r["discounted"] - 6) < 0.5 for r in pd_runs) and abs(bonus_discounted - 6) < 0.5  # "about 6"
assert all(r["return"] - r["terms"]["time_bonus"] < 0 for r in pd_runs)  # without the bonus, standing earns < 0
best_fall = max(falls, key=lambda r: r["discounted"])
if not QUICK:  # full mode's twenty random-action falls include one that topples forward
    assert best_fall["discounted"] > max(r["discounted"] for r in pd_runs) and best_fall["terms"]["forward_velocity"] > 0

# %% [markdown]
# **Figure 8.2.** Each term of eq. (biped-reward) summed over an episode (the mean of the episodes above), with the
# return (bar) and the discounted return (cross). Standing earns the survival bonus and almost nothing else; a fall
# gives up most of it.
#
# Undiscounted, standing for $T_f$ earns about the bonus, 25, and falling pays less. Most falls lose mainly because
# they end early: a fall after 20 steps keeps 1.25 of the 25 bonus points. A few lose more, to the height term.
#
# A learner, though, maximises the discounted return. At $\gamma = 0.99$ the bonus of 400 steps is worth only
# $0.0625\,(1 - \gamma^{400})/(1 - \gamma) \approx 6$. A fall forward also earns from the forward term as the torso
# topples, so discounted, a fall can pay more than standing (in full mode, the best random-action fall does).
# Walking beats both: 2 m earn 80 from the forward term, more than three times the bonus, and at a steady pace
# discounting keeps that ratio. On this reward, the way to a high return is to walk.
#
# Why pay a bonus at all? After a termination every reward is 0 ($d = 1$). Without the bonus, a step spent standing
# would earn at best nothing (the PD controller's other terms sum to below 0), so staying up would never pay, and a
# learner could settle for falling early.
#
# ### The paper's totals, in our units
#
# Read as sums over 2,000 training episodes, the paper's totals have the scale of eq. (biped-reward). SAC's
# 384,752.98 is 192 an episode, about 0.42 m/s in our units ($400\,v + 25$ for a full episode at $v$ m/s). As one
# episode of 400 steps it would be about 960 a step.
#
# The totals also decide how to read the bonus. Read as the elapsed time, $25\,t/T_f$, an episode of $N$ steps would
# pay $12.5\,(N + 1)$. SAC's 90% of 2,000 episodes are 1,800 successes, each lasting to $T_f$. Their bonus alone
# would exceed SAC's whole total for any episode of 17 steps or more, whatever the paper's $T_f$. So the bonus is a
# constant. (At our 400 steps the elapsed reading would pay 5,012 an episode, 9 million in all.)

# %%
elapsed_reading = sum(25 * (k * Ts) / Tf for k in range(1, steps_per_episode + 1))  # 25 t/Tf, t the time so far
assert math.isclose(elapsed_reading, 12.5 * (steps_per_episode + 1))
for label, paper in PAPER_BIPED.items():
    per_episode = paper["total_reward"] / PAPER_BIPED_EPISODES
    per_step_if_one_episode = paper["total_reward"] / steps_per_episode
    speed = (per_episode - bonus_per_episode) * Ts / Tf  # (per_episode - 25) / 400 m/s in a full episode
    successful = paper["success_rate"] / 100 * PAPER_BIPED_EPISODES  # SE, from eq. (success-rate)
    elapsed_bonus = successful * elapsed_reading  # their bonus alone if it were 25 t/Tf and each lasted Tf
    shortest = next(n for n in range(1, 10_000) if successful * 12.5 * (n + 1) > paper["total_reward"])
    print(f"{label:>4}: {paper['total_reward']:>12,.2f} over {PAPER_BIPED_EPISODES:,} episodes = {per_episode:6.1f} an "
          f"episode ({per_step_if_one_episode:,.0f} a step were it one episode); ours pay that at {speed:.2f} m/s "
          f"before penalties; {successful:,.0f} successes x {elapsed_reading:,.0f} = {elapsed_bonus:,.0f}, "
          f"{elapsed_bonus / paper['total_reward']:.0f} times the total; above the total from {shortest} steps an episode")
    assert per_step_if_one_episode > 400 and elapsed_bonus > 10 * paper["total_reward"]
    if label == "SAC":  # the sentences above
        assert round(per_episode) == 192 and round(speed, 2) == 0.42 and shortest == 17
        assert round(elapsed_reading) == 5012 and 8.5e6 < elapsed_bonus < 9.5e6

# %% [markdown]
# ### The observation
#
# The first observation after `reset(seed=0)`, cut into the slices of eq. (biped-observation) as
# `biped.OBSERVATION_LAYOUT` cuts it. Positions are in m, angles in rad and velocities per second, in the world
# frame; $\varphi$ are z-y-x Euler angles, with pitch > 0 leaning forward. The feet's contact forces have not
# settled at the first step. Below the table are the same forces after the robot has been held still for a second:
# the two feet then carry its weight between them.

# %%
MEANING = {"p": "p_y, p_z: the torso's COM off the line; its height - 0.625 m",
           "p_dot": "v_x, v_y, v_z: the torso's COM velocity (instantaneous)",
           "phi": "roll, pitch, yaw of the torso",
           "omega": "w_x, w_y, w_z: the torso's angular velocity",
           "theta_L": "left hip, knee, ankle angles", "theta_L_dot": "left hip, knee, ankle speeds",
           "theta_R": "right hip, knee, ankle angles", "theta_R_dot": "right hip, knee, ankle speeds",
           "a_prev": "a_{t-1}: the last action (zeros after a reset)",
           "F": "F_L, F_R: each foot's normal force / the robot's weight"}
assert list(MEANING) == list(OBSERVATION_LAYOUT)  # one line per slice, in eq. (8)'s order
first, _ = env.reset(seed=0)
print(f"{'name':<12} {'indices':>8} {'size':>4}  {'meaning':<60} first values")
for name, where in OBSERVATION_LAYOUT.items():
    print(f"{name:<12} {f'{where.start}:{where.stop}':>8} {where.stop - where.start:>4}  {MEANING[name]:<60} "
          f"{np.array2string(first[where], precision=3, suppress_small=True)}")
print(f"{'':<12} {'':>8} {sum(s.stop - s.start for s in OBSERVATION_LAYOUT.values()):>4}  in all")
obs = first
for _ in range(40):  # held still by the PD controller for a second, the two feet carry the robot's weight
    obs, *_ = env.step(standing_pd(obs))
held = obs[OBSERVATION_LAYOUT["F"]]
print(f"after 1 s held still by the PD controller: F = {np.round(held, 3)}, F_L + F_R = {held.sum():.4f}")
assert abs(held.sum() - 1.0) < 0.01

# %% [markdown]
# ### The terminations
#
# In this robot the height bound of eq. (biped-termination) can never be the first to fire. Let $R$ be the torso's rotation
# matrix. Its lowest corner lies $0.1\,|R_{zx}| + 0.12\,|R_{zy}| + 0.175\,|R_{zz}|$ below its centre: half its depth,
# width and height, each weighted by how far that axis points up. The bottom row of $R$ is a unit vector, so its
# absolute values sum to at least 1, and the corner is at least 0.1 m below the centre. The corner stays above the
# floor (up to the contacts' slight softness), so $h_t \ge 0.1$ m, with equality only with the torso flat on its
# front or back, at a pitch near ±90°. The pitch bound of 45° ends the episode long before. The tilt bounds do the
# work, as the random-action episodes show.

# %%
THRESHOLDS = {"torso_low": f"torso COM height <= {biped.MIN_TORSO_HEIGHT} m",
              "off_line": f"|p_y| > {biped.MAX_LATERAL_DISTANCE} m",
              "roll": f"|roll| > {biped.MAX_TILT} rad", "pitch": f"|pitch| > {biped.MAX_TILT} rad",
              "yaw": f"|yaw| > {biped.MAX_TILT} rad"}
assert tuple(THRESHOLDS) == biped.TERMINATIONS
assert base.model.geom("torso").size.min() >= biped.MIN_TORSO_HEIGHT  # the torso's half-depth: the bound needs it flat
ended = Counter(reason for r in episodes["uniformly random actions"] for reason in r["ended_by"])
for name, rule in THRESHOLDS.items():
    print(f"{name:<10} {rule:<34} ended {ended.get(name, 0)} of {len(episodes['uniformly random actions'])} "
          "random-action episodes")
print(f"and the time limit Tf = {Tf:g} s ({steps_per_episode} steps): a truncation, so a learner bootstraps there")

# %% [markdown]
# ### The neutral pose is unstable
#
# An episode starts from the neutral pose with a little noise on the joints and velocities. Under zero torque the
# robot stands for a moment, then tips over (Figure 8.3).

# %%
class ConstantAction:
    """A policy for the frame loops: the same action in every state."""

    def __init__(self, action):
        self.action = np.asarray(action, dtype=np.float64)

    def act(self, obs, deterministic: bool = True):
        return self.action


fall = episodes["zero torque"][0]  # seed 0
n_frames = 3 if QUICK else 6
every = (fall["length"] - 1) // (n_frames - 1)  # frames evenly spaced up to the last state before the end
frames = episode_frames(make_env(BIPED_ID, render_mode="rgb_array", width=240, height=240), ConstantAction(np.zeros(6)),
                        n_frames, every, seed=0)
print(f"zero torque, seed 0: ended after {fall['length']} steps ({fall['length'] * Ts:.2f} s) by {fall['ended_by']}; "
      f"frames {every} steps ({every * Ts:.3f} s) apart")
assert len(frames) == n_frames and fall["ended_by"] != ("truncation",)
fig, axes = plt.subplots(1, n_frames, figsize=(2.4 * n_frames, 2.6), squeeze=False)
for i, ax in enumerate(axes[0]):
    ax.set(xticks=[], yticks=[])
    if i < len(frames):
        ax.imshow(frames[i])
        ax.set_title(f"t = {every * i * Ts:.2f} s", fontsize=8)
plt.tight_layout()
plt.show()
assert all(frame.std() > 0 for frame in frames)

# %% [markdown]
# **Figure 8.3.** Zero torque from the noisy neutral pose (the first zero-torque episode above), from the start to the
# last state before the episode ends: the neutral pose is an equilibrium that the start's noise upsets.
#
# ## Training on the biped
#
# `softac.train.Trainer` trains every off-policy learner of chapter 6 on any registered environment, this one
# included. On the biped it also logs each training episode (`Trainer.episodes`): the step it ended at, its return,
# its length, whether it terminated, and whether it succeeded. The paper's tables are computed from this log. In
# quick mode the cell runs 300 steps of a tiny SAC, to show the log; in full mode it prints the first episodes of the
# study's first SAC run.

# %%
if QUICK:
    tiny = SACConfig(hidden=(32, 32), batch_size=32, buffer_size=1000, random_steps=150)
    trainer = Trainer(BIPED_ID, seed=0, config=tiny)
    for _ in range(300):
        trainer.step()
    log = trainer.episodes
    ends = np.cumsum([e["length"] for e in log])
    print(f"300 steps, {len(log)} training episodes ended, the last at step {log[-1]['step']}; learning: "
          f"{trainer.learning}")
    for e in log[:5]:
        print(f"  ended at step {e['step']:>3}: return {e['return']:8.2f}, length {e['length']:>3}, "
              f"terminated {e['terminated']}, success {e['success']}")
    assert trainer.learning and all(set(e) == {"step", "return", "length", "terminated", "success"} for e in log)
    assert [e["step"] for e in log] == ends.tolist()  # the episodes tile the steps
else:
    first_runs = training_episodes(plan, "ch08-biped-sac", BIPED_ID)
    if 0 in first_runs:
        log = first_runs[0]
        print(f"ch08-biped-sac, seed 0, as committed ({log['steps_done']:,} steps): its first training episodes")
        for i in range(min(5, len(log["step"]))):
            print(f"  ended at step {log['step'][i]:>5}: return {log['return'][i]:8.2f}, length {log['length'][i]:>3}, "
                  f"terminated {log['terminated'][i]}, success {log['success'][i]}")
    else:
        print("ch08-biped-sac seed 0: not run yet (nothing is trained here; `softac runs work` trains it)")

# %% [markdown]
# ## The experiment
#
# ### The design
#
# **The question.** Do our learners come in the paper's order, SAC > DDPG > TD3, on its two tables? The tables below
# show which order the means take. Three runs a side cannot decide an order (chapter 5's box); for the one pair it
# matters most, a ten-run test is declared below.
#
# Each learner trains three runs of 200,000 steps (Algorithm 8.3) with its own defaults from chapter 6, except the
# warm-up: all three start with 5,000 uniformly random steps.
#
# Their defaults are not equally strong. DDPG runs with its 2016 paper's settings (batch 64, $\rho = 0.001$, critic
# weight decay $10^{-2}$, Ornstein-Uhlenbeck noise). That makes it a weak baseline: chapter 6 shows a re-tuned DDPG
# doing far better in the TD3 paper's own table. TD3 runs with its authors' current settings, not its paper's. Every
# table below names the settings, and the paper's Table 1 for SAC matches our defaults (the Reproducibility notes
# give the details).
#
# **Table 8.1.** The learners as the run plan (`book/runs.toml`) trains them.

# %%
LEARNERS = {"SAC": "ch08-biped-sac", "DDPG": "ch08-biped-ddpg", "TD3": "ch08-biped-td3"}
CONFIGS = {"SAC": SACConfig, "DDPG": DDPGConfig, "TD3": TD3Config}
budgets, planned_configs, setting_rows = set(), {}, []
for label, name in LEARNERS.items():
    items = plan.items_of(name)
    run = items[0].run
    config = ALGORITHMS[run.algo].config_class().from_dict(run.overrides)
    assert type(config) is CONFIGS[label] and {item.run.env_id for item in items} == {BIPED_ID}
    assert sorted(item.run.seed for item in items) == [0, 1, 2]
    assert all(item.run.log_episodes and item.run.export_actor for item in items)
    assert config.random_steps == 5000 and (run.eval_every, run.eval_episodes) == (5000, 10)
    budgets |= {item.steps for item in items}
    planned_configs[label] = config
    lr = f"{config.lr:g}" if hasattr(config, "lr") else f"actor {config.actor_lr:g}, critic {config.critic_lr:g}"
    if label == "SAC":
        noise = "its own sampling (learned alpha)"
    elif label == "DDPG":
        noise = f"OU (theta {config.ou_theta:g}, sigma {config.ou_sigma:g})"
    else:
        noise = f"Gaussian (sigma {config.exploration_noise:g})"
    setting_rows.append({"learner": SETTINGS[label], "experiment": f"`{name}`", "seeds": "0, 1, 2",
                         "steps": f"{items[0].steps:,}", "batch": config.batch_size,
                         "Polyak rate rho (`tau`)": f"{config.tau:g}", "learning rate": lr,
                         "networks": "-".join(map(str, config.hidden)), "exploration": noise,
                         "random warm-up": f"{config.random_steps:,}"})
assert len(budgets) == 1  # the same budget for every learner
BUDGET = budgets.pop()
WARM_UP = config.random_steps  # the same for every learner (asserted above)
PLANNED_SEEDS = {label: len(plan.items_of(name)) for label, name in LEARNERS.items()}
ddpg = planned_configs["DDPG"]  # the 2016 settings the prose names
assert (ddpg.batch_size, ddpg.tau, ddpg.critic_weight_decay, ddpg.noise) == (64, 0.001, 1e-2, "ou")
td3 = planned_configs["TD3"]  # the authors' current code's, not the paper's 1e-3, 400-300, batch 100
assert (td3.lr, td3.hidden, td3.batch_size) == (3e-4, (256, 256), 256)
# the paper's Table 1 (SAC's hyperparameters) are SACConfig()'s
assert (SACConfig().batch_size, SACConfig().gamma, SACConfig().buffer_size, SACConfig().tau) == (256, 0.99, 10**6, 5e-3)
display(Table(markdown_table(setting_rows)))

# %% [markdown]
# ### Which SAC
#
# The paper's SAC is the first version (Haarnoja et al. 2018a); ours is the second (Haarnoja et al. 2018b, chapter
# 4). Algorithm 8.2 sets them side by side. Three differences matter:
#
# * **The value network.** The first version learns a soft value $V$ and bootstraps its critics from a slow copy of
#   it. The second estimates the soft value at $s'$ directly, from its slow critics at one fresh action: what $V$ was
#   trained to match, without a network that lags.
# * **The temperature.** The first version fixes $\alpha$, so the entropy's weight stays put while the returns grow.
#   The second learns $\alpha$ to hold the entropy near a target (eq. log-temperature-loss).
# * **The standard deviation.** The paper's actor outputs $\sigma$ through a ReLU, which can output exactly 0. As
#   $\sigma \to 0$, $\log\pi$ of the sampled action grows without bound, and so does the entropy term of every loss.
#   Ours outputs $\log\sigma$, clipped to a range, and squashes the sample with tanh (chapter 4).
#
# softac has the first version (`SACv1`), yet this study runs only the second. The compute goes to the ten-run test
# of SAC against TD3 below, and on Hopper chapter 6 found the two versions' means closer together than the runs of
# either (Table 8.2; its first version also fixes $\alpha = 0.2$).
#
# **Table 8.2.** SAC v1 against SAC v2 on Hopper-v5 at 100k steps (chapter 6's runs).

# %%
VERSIONS = {"SAC v1 (V network, alpha 0.2)": "ch06-sac-v1-100k", "SAC v2": "ch06-twin-q"}
version_stats = method_statistics({label: (plan.results(name), 100_000) for label, name in VERSIONS.items()},
                                  "Hopper-v5")
v1_stats, v2_stats = version_stats.values()
if v1_stats is None or v2_stats is None:
    print("chapter 6's runs of SAC v1 and v2 on Hopper are not both committed yet: not compared")
    check_stated(False, "chapter 6's runs of SAC v1 and SAC v2 overlapped", BOOK)
else:
    display(Table(markdown_table([
        {"learner": label, "runs": stats.n_seeds, "final return: mean (min to max)": spread_cell(stats.returns),
         "median": figure(stats.median)} for label, stats in version_stats.items()])))
    versions_p = rank_test_p(v1_stats.returns, v2_stats.returns)
    print(f"where the runs lie: {placing(v1_stats, v2_stats)}; exact two-sided rank test p = {versions_p:.2f}")
    check_stated(placing(v1_stats, v2_stats) == "overlap" and v1_stats.n_seeds == v2_stats.n_seeds == 3
                 and abs(v1_stats.iqm - v2_stats.iqm) < min(s.best - s.worst for s in (v1_stats, v2_stats)),
                 "chapter 6's runs of SAC v1 and SAC v2 overlapped, their means closer together than the runs of "
                 "either", BOOK)
assert (SACv1.value_loss, SACv1.soft_value_target) and not hasattr(SAC, "value_loss")  # v1 has a V, v2 none

# %% [markdown]
# That does not show the two versions equal on this biped. It does mean we have no measurement that leads us to
# expect the first version to change the order of the learners.

# %%
states = {label: experiment_state(plan, name) for label, name in LEARNERS.items()}
results = {label: plan.results(name) for label, name in LEARNERS.items()}
rows = {label: plan.rows(name) for label, name in LEARNERS.items()}
# the tables are sums over the training-episode logs, so the logs are checked before any table is built (what is
# checked, and each run's episode count: the Reproducibility notes)
episode_logs = {label: training_episodes(plan, name, BIPED_ID) for label, name in LEARNERS.items()}
warm_up_episodes = 0
for label, logs in episode_logs.items():
    for seed, log in logs.items():
        assert np.all(log["length"] <= steps_per_episode), (label, seed)
        assert np.all(log["length"][log["success"]] == steps_per_episode) and not np.any(
            log["terminated"][log["success"]]), (label, seed)
        if log["meta"].get("resume", "exact") == "exact":
            assert np.array_equal(log["step"], np.cumsum(log["length"])), (label, seed)
        assert np.all(log["step"] <= log["steps_done"]), (label, seed)
        if log["steps_done"] >= BUDGET and len(log["step"]):
            assert 0 <= BUDGET - log["step"][-1] < steps_per_episode, (label, seed)
        in_warm_up = log["step"] <= WARM_UP  # the episodes that ended while the actions were uniformly random
        assert not np.any(log["success"][in_warm_up]), (label, seed)
        warm_up_episodes += int(in_warm_up.sum())
n_logs = sum(len(logs) for logs in episode_logs.values())
print(f"episode logs checked: {n_logs} runs" if n_logs else "no episode log committed yet: nothing to check")

# %% [markdown]
# ### Learning curves
#
# Figure 8.4 shows the deterministic evaluation against environment steps.

# %%
def runs_legend(label: str, seeds) -> str:
    """A legend entry: the learner with its settings, its runs, and which of them have not reached the budget."""
    unfinished = sorted(set(seeds) - set(states[label].reached(BIPED_ID)))
    return f"{SETTINGS[label]}, seeds {sorted(seeds)}" + (f" ({unfinished} partly run)" if unfinished else "")


def first_full_success(table) -> dict[int, float]:
    """Each run's first evaluation step at which all ten episodes succeeded (inf if none)."""
    return {int(seed): next((int(step) for step, v in zip(table["steps"], values) if v >= 100), math.inf)
            for seed, values in zip(table["seeds"], table["values"])}


fig, axes = plt.subplots(1, 2, figsize=(11, 3.8))
drawn, full_success = [], {}
for label in LEARNERS:
    if BIPED_ID in results[label]:
        run = results[label][BIPED_ID]
        plot_learning_curves(axes[0], run["steps"], run["returns"], label=runs_legend(label, run["seeds"]))
        drawn.append(label)
axes[0].set(xlabel="environment step", ylabel="deterministic return (10 episodes)", title="evaluation return")
drawn_success = []
for label in LEARNERS:
    table = column_by_seed(rows[label], "success_rate", BIPED_ID)
    if table is not None:
        plot_learning_curves(axes[1], table["steps"], table["values"], label=runs_legend(label, table["seeds"]))
        drawn_success.append(label)
        full_success[label] = first_full_success(table)
axes[1].set(xlabel="environment step", ylabel="success rate (%)", title="evaluation success rate", ylim=(-5, 105))
for ax, labels in ((axes[0], drawn), (axes[1], drawn_success)):
    ax.set_xlim(0, BUDGET)
    ax.xaxis.set_major_formatter(THOUSANDS)
    legend_or_pending(ax, bool(labels))
plt.tight_layout()
plt.show()
print("plotted:", drawn or "none", "| not run yet:", [label for label in LEARNERS if label not in drawn] or "none",
      "| partly run:", [label for label in drawn if not states[label].complete] or "none")
print("first evaluation with all ten episodes successful, by run: " + "; ".join(
    f"{label} " + ", ".join(f"seed {seed} at {step:,}" if step < math.inf else f"seed {seed} never"
                            for seed, step in by_seed.items()) for label, by_seed in full_success.items()))
check_stated({"SAC", "TD3"} <= set(full_success)
             and max(full_success["SAC"].values()) < min(full_success["TD3"].values()),
             "every SAC run succeeds in all ten evaluation episodes before any TD3 run does", BOOK)

# %% [markdown]
# **Figure 8.4.** The deterministic policy evaluated every 5,000 steps on 10 episodes: the mean return (left) and the
# share of episodes that succeed (right), a learner's mean over its runs with a band from its worst run to its best.
# SAC climbs first: every SAC run succeeds in all ten episodes before any TD3 run does. DDPG stays low and erratic.
#
# Figure 8.5 shows the training episodes. Its left panel has the form of the paper's Figs. 7 and 8, the return
# against the episode's number, averaged over 50 episodes. Its right panel, the running total against steps, is
# ours.

# %%
fig, axes = plt.subplots(1, 2, figsize=(11, 3.8))
colours = dict(zip(LEARNERS, ("C0", "C1", "C2")))
late_share, best_smoothed = {}, {}
for label, logs in episode_logs.items():
    for n, (seed, log) in enumerate(sorted(logs.items())):
        if len(log["return"]) == 0:
            continue
        window = min(50, len(log["return"]))
        smoothed = np.convolve(log["return"], np.ones(window) / window, mode="valid")
        name = runs_legend(label, logs) if n == 0 else "_nolegend_"  # one legend entry a learner
        axes[0].plot(np.arange(window, len(log["return"]) + 1), smoothed, color=colours[label], lw=1, label=name)
        axes[1].plot(log["step"], np.cumsum(log["return"]), color=colours[label], lw=1, label=name)
        if log["steps_done"] >= BUDGET and log["return"].sum() > 0:
            late_share[(label, seed)] = log["return"][log["step"] > BUDGET / 2].sum() / log["return"].sum()
            best_smoothed.setdefault(label, []).append(smoothed.max())
axes[0].set(xlabel="training episode (a learner that falls often has more)", ylabel="return, mean of 50 episodes",
            title="training episodes")
axes[1].set(xlabel="environment step", ylabel="total training reward so far", title="the total reward's build-up")
axes[1].xaxis.set_major_formatter(THOUSANDS)
for ax in axes:
    if ax.get_legend_handles_labels()[0]:
        ax.legend(fontsize=6)
    else:
        ax.text(0.5, 0.5, "no episode log committed yet", ha="center", transform=ax.transAxes)
plt.tight_layout()
plt.show()
check_stated(len(late_share) == 9 and min(late_share.values()) > 0.5
             and max(best_smoothed["DDPG"]) < 70 < 250 < min(best_smoothed["SAC"] + best_smoothed["TD3"]),
             "every run earns more than half its total in the second half of the budget; DDPG's smoothed return "
             "never passes about 60, SAC's and TD3's pass 250", BOOK)

# %% [markdown]
# **Figure 8.5.** Left: each run's training return, averaged over 50 episodes, against the episode's number. Beware
# the axis: in the same 200,000 steps DDPG, which falls most, has about four times SAC's episodes, so one episode
# number falls at very different steps. SAC's and TD3's returns climb into the hundreds; DDPG's never pass about 60.
# Right: the running total of the training reward; at 200,000 steps it is eq. (total-reward), Table 8.3's first
# column. Every run earns more than half its total in the second half of the budget.
#
# ### Tables 2 and 3, rebuilt
#
# Each row is one learner, shown as mean (min to max) over its three runs: with so few, an interval is not worth
# printing (chapter 5's box, "What n seeds can tell you"). The paper's single figure is in the last column.
#
# **Table 8.3 (the paper's Table 2). SAC's mean total is the highest, as in the paper. TD3's is about a tenth lower,
# and DDPG earns about half as much: the paper had DDPG a close second and TD3 far behind.**

# %%
outcomes = {label: training_outcomes(plan, name, BIPED_ID) for label, name in LEARNERS.items()}
statistics = {field: {label: outcome_statistics(outcomes[label], field) for label in LEARNERS}
              for field in OUTCOME_FIELDS}
for label, by_seed in outcomes.items():  # eq. (success-rate) from the logs' flags, by the environment's own function
    for seed, outcome in by_seed.items():
        flags = episode_logs[label][seed]["success"].tolist()
        if flags:
            assert math.isclose(outcome.success_rate, success_rate(flags))
PAPER_ORDER = {field: sorted(PAPER_BIPED, key=lambda label: -PAPER_BIPED[label][field])
               for field in ("total_reward", "success_rate")}
assert PAPER_ORDER["total_reward"] == PAPER_ORDER["success_rate"] == ["SAC", "DDPG", "TD3"]


def means(field: str) -> dict[str, float]:
    """Each learner's mean over its complete runs (with fewer than four runs, the IQM is this mean)."""
    return {label: s.iqm for label, s in statistics[field].items() if s is not None}


display(study_table(outcomes, PLANNED_SEEDS, ["total_reward", "episodes"], paper_field="total_reward"))
print("total training reward, " + order_line(means("total_reward"), PAPER_ORDER["total_reward"]))
total = means("total_reward")
assert PAPER_BIPED["DDPG"]["total_reward"] > 0.95 * PAPER_BIPED["SAC"]["total_reward"] > 2 * PAPER_BIPED["TD3"][
    "total_reward"]  # the paper: DDPG a close second, TD3 far behind
check_stated(len(total) == 3 and total["SAC"] > total["TD3"] and 0.85 < total["TD3"] / total["SAC"] < 0.95
             and total["TD3"] > total["DDPG"] and all(0.4 < total["DDPG"] / total[other] < 0.6 for other in ("SAC", "TD3")),
             "SAC's mean total is the highest, TD3's about a tenth lower, and DDPG earns about half as much", BOOK)

# %% [markdown]
# DDPG also has the most training episodes, nearly four times SAC's. In a budget of steps more episodes are shorter
# ones, and an episode shorter than $T_f$ ended in a termination.
#
# **Table 8.4 (the paper's Table 3). Every learner's training success rate is less than half the paper's, and the
# order is again SAC, TD3, DDPG.**

# %%
display(study_table(outcomes, PLANNED_SEEDS, ["success_rate"], paper_field="success_rate"))
print("training SR (%), " + order_line(means("success_rate"), PAPER_ORDER["success_rate"]))
rate = means("success_rate")
check_stated(len(rate) == 3 and rate["SAC"] > rate["TD3"] > rate["DDPG"]
             and all(rate[label] < 0.5 * PAPER_BIPED[label]["success_rate"] for label in rate),
             "every training success rate is less than half the paper's, in the order SAC, TD3, DDPG", BOOK)
episodes_mean = means("episodes")
check_stated(len(episodes_mean) == 3 and max(episodes_mean, key=episodes_mean.get) == "DDPG"
             and 3.5 < episodes_mean["DDPG"] / episodes_mean["SAC"] < 4,
             "DDPG has the most training episodes, nearly four times SAC's", BOOK)

# %% [markdown]
# Why so low? The rate counts every training episode, the warm-up's and every early fall's included, and in a budget
# of steps falls are short and many. A learner that falls as random actions do for half the budget, then succeeds in
# every episode, still ends in single figures. (Our success criterion, which the paper does not give, matters too.)

# %%
random_length = np.mean([r["length"] for r in episodes["uniformly random actions"]])
falls_, walks = BUDGET / 2 / random_length, BUDGET / 2 / steps_per_episode
late_walker = success_rate([False] * round(falls_) + [True] * round(walks))
print(f"for scale: {round(falls_):,} falls of {random_length:.0f} steps in the first half of the budget, then "
      f"{round(walks):,} successes of {steps_per_episode} steps: a training SR of {late_walker:.1f}%")
assert late_walker < 10  # single figures, however well it walks by the end

# %% [markdown]
# A training success rate mixes how well a learner ends up walking with how early it gets there. The final
# policies show the first alone.
#
# **Table 8.5. At the end of training every SAC and TD3 policy succeeds in all ten evaluation episodes, and SAC's
# return is the higher. DDPG's policies succeed in at most half of theirs.**

# %%
display(study_table(outcomes, PLANNED_SEEDS, ["final_return", "final_success_rate"]))
final = {field: means(field) for field in ("final_return", "final_success_rate")}
sr_at_end = statistics["final_success_rate"]
check_stated(all(sr_at_end[label] is not None and sr_at_end[label].worst == 100.0 for label in ("SAC", "TD3"))
             and final["final_return"].get("SAC", 0) > final["final_return"].get("TD3", math.inf)
             and sr_at_end["DDPG"] is not None and sr_at_end["DDPG"].best <= 50,
             "every SAC and TD3 policy succeeds in all ten evaluation episodes, SAC's return is the higher, and "
             "DDPG's succeed in at most half", BOOK)

# %% [markdown]
# ### Does the budget's unit explain the order?
#
# The paper counts episodes; we count steps. Could that alone turn DDPG's second place into our third? An episode
# budget can be cut from our logs: Table 8.6 sums each run's first $N$ episodes, $N$ the fewest any run has.
#
# **Table 8.6. Cut at an equal number of episodes, the order stays SAC, TD3, DDPG, every run of each learner above
# every run of the next. SAC has used most of its steps by then, TD3 and DDPG a small share.**

# %%
equal_episodes, n_equal, equal_stats = equal_episodes_table(episode_logs, outcomes, BUDGET)
display(equal_episodes)
check_stated(set(equal_stats) == set(LEARNERS) and placing(equal_stats["SAC"], equal_stats["TD3"]) == "above"
             and placing(equal_stats["TD3"], equal_stats["DDPG"]) == "above",
             "cut at an equal number of episodes, every SAC run above every TD3 run, and every TD3 run above every "
             "DDPG run", BOOK)
steps_at_paper_budget = {}
for label in LEARNERS:
    episodes_stats = statistics["episodes"][label]
    if episodes_stats is not None:
        per_episode = BUDGET / episodes_stats.iqm
        steps_at_paper_budget[label] = PAPER_BIPED_EPISODES * per_episode
        print(f"{SETTINGS[label]}: {per_episode:.0f} steps a training episode on average over the budget; "
              f"{PAPER_BIPED_EPISODES:,} episodes at that length would be {steps_at_paper_budget[label]:,.0f} steps")
check_stated(len(steps_at_paper_budget) == 3 and min(steps_at_paper_budget, key=steps_at_paper_budget.get) == "DDPG"
             and 0.2 < steps_at_paper_budget["DDPG"] / steps_at_paper_budget["SAC"] < 0.3,
             "2,000 episodes at our DDPG's mean length would be about a quarter of SAC's steps", BOOK)

# %% [markdown]
# A budget of episodes favours a learner that stands, since each of its episodes brings more steps. Had the paper's
# DDPG fallen as often as ours, its 2,000 episodes would have held about a quarter of SAC's steps: its second place
# would be more surprising, not less. The budget's unit alone does not explain the difference. The robots, the
# baselines' settings and the success criterion remain.
#
# ### The declared test: SAC against TD3
#
# On the final evaluation return every SAC run ended above every TD3 run. Three runs a side can show an order, not
# decide it (chapter 5's box). Since these runs suggested the claim "SAC ends above TD3 on the biped at 200k steps",
# it is tested on ten fresh runs a side (seeds 3 to 12): the plan's hypothesis `biped-sac-above-td3`, a one-sided
# rank test fixed before its runs. Until all twenty are in, Table 8.7 says "pending".
#
# **Table 8.7.** The declared comparison `biped-sac-above-td3` (final evaluation return at 200k steps).

# %%
STATED = {"biped-sac-above-td3": "pending"}  # what the text says of each of this chapter's declared comparisons
assert set(STATED) == {name for name, h in plan.hypotheses.items() if h.chapter == 8}
readings = {name: read_hypothesis(plan, name) for name in STATED}
display(Table(markdown_table(verdict_rows(list(readings.values())))))
for name, reading in readings.items():
    assert STATED[name] in ("pending", "decided", "not decided"), name
    if STATED[name] != "pending":  # the text claims a result: the reading must have made it
        assert reading.complete and reading.decided == (STATED[name] == "decided"), name
    elif reading.complete:  # finished after the text was written: a note, not a failure
        print(f"note: {name} is now complete ({'decided' if reading.decided else 'not decided'}, p = "
              f"{reading.comparison.p:.3g}); the text still calls it pending and should be updated")
    else:
        print(f"{name}: pending, {reading.seeds_in[0]} of {reading.seeds_declared} SAC runs and "
              f"{reading.seeds_in[1]} of {reading.seeds_declared} TD3 runs in")

# %% [markdown]
# ### Why might SAC lead here?
#
# SAC led TD3 on the training success rate and the final return (their totals overlap, and their final success
# rates tie: Table 8.9). Three of SAC's parts could explain the lead:
#
# * **How it explores.** SAC samples its own Gaussian, whose spread it learns state by state, and the entropy term
#   pays it to stay wide where that is cheap. TD3 adds noise of a fixed $\sigma = 0.1$ everywhere alike. No run in
#   this book isolates this part.
# * **The learned temperature.** SAC tunes $\alpha$ to hold an entropy target. Chapter 6's ablations fix $\alpha$ (at
#   0.2 and 0.05) or halve and double the target.
# * **The actor's critics and pace.** SAC's actor climbs the minimum of two critics at every step; TD3's climbs $Q_1$
#   alone, every second step. Chapter 4 measures what the minimum does to the bias; chapter 6's one-critic ablation
#   asks what it is worth.
#
# This study cannot separate them, since each learner comes whole. The ablations that can ran on Hopper, three runs
# each, and none of them separated from SAC:

# %%
ABLATIONS = {"alpha fixed at 0.2": "ch06-fixed-alpha-0.2", "alpha fixed at 0.05": "ch06-fixed-alpha-0.05",
             "target entropy halved": "ch06-target-entropy-half", "target entropy doubled": "ch06-target-entropy-double",
             "one critic": "ch06-single-q", "SAC as it is": "ch06-twin-q"}
ablation_stats = method_statistics({label: (plan.results(name), 100_000) for label, name in ABLATIONS.items()},
                                   "Hopper-v5")
reference = ablation_stats["SAC as it is"]
ablation_places = {}
for label, stats in ablation_stats.items():
    if label != "SAC as it is" and stats is not None and reference is not None:
        ablation_places[label] = placing(stats, reference)
        print(f"Hopper-v5 at 100k, {label} against SAC as it is: {stats.n_seeds} v {reference.n_seeds} runs, "
              f"{spread_cell(stats.returns)} against {spread_cell(reference.returns)}: "
              f"{'the runs overlap' if ablation_places[label] == 'overlap' else ablation_places[label]}")
check_stated(len(ablation_places) == 5 and set(ablation_places.values()) == {"overlap"}
             and all(s.n_seeds == 3 for s in ablation_stats.values()),
             "none of chapter 6's temperature, target-entropy and one-critic ablations separated from SAC on Hopper",
             BOOK)

# %% [markdown]
# Nor can the study rule out that TD3 with other settings would close the gap.
#
# ### DDPG against TD3 on other robots
#
# Our biped puts TD3 above DDPG, where the paper's put DDPG above TD3. Does DDPG's place come with these learners as
# set up here, or with the task? Chapter 6 ran the same DDPG and TD3, with the same settings and warm-up, on
# HalfCheetah and Hopper at 100k steps.
#
# **Table 8.8. With these settings TD3 comes out ahead of DDPG on the biped and on HalfCheetah. On Hopper their runs
# overlap, and DDPG's mean is the higher.**

# %%
CHAPTER6_LEARNERS = {"SAC": "ch05-robots-100k", "TD3": "ch06-td3-100k", "DDPG": "ch06-ddpg-100k"}
robot_rows, ddpg_places, ddpg_mean_higher = [], {}, {}
by_task = {"the biped, final evaluation at 200k": {label: statistics["final_return"][label] for label in ("TD3", "DDPG")}}
for robot in ("HalfCheetah-v5", "Hopper-v5"):
    by_task[f"{robot} at 100k"] = method_statistics(
        {label: (plan.results(name), 100_000) for label, name in CHAPTER6_LEARNERS.items()}, robot)
for task, stats in by_task.items():
    td3_stats, ddpg_stats = stats["TD3"], stats["DDPG"]
    if td3_stats is None or ddpg_stats is None or min(td3_stats.n_seeds, ddpg_stats.n_seeds) < 3:
        robot_rows.append({"task": task, "runs": "not three complete runs a side yet", SETTINGS["TD3"]: "",
                           SETTINGS["DDPG"]: "", "where the runs lie": "", "p (two-sided)": ""})
        continue
    ddpg_places[task] = placing(td3_stats, ddpg_stats)
    ddpg_mean_higher[task] = ddpg_stats.iqm > td3_stats.iqm
    robot_rows.append({"task": task, "runs": f"{td3_stats.n_seeds} v {ddpg_stats.n_seeds}",
                       SETTINGS["TD3"]: spread_cell(td3_stats.returns), SETTINGS["DDPG"]: spread_cell(ddpg_stats.returns),
                       "where the runs lie": {"above": "every TD3 run above every DDPG run",
                                              "below": "every DDPG run above every TD3 run",
                                              "overlap": "the runs overlap", "tie": "all equal"}[ddpg_places[task]],
                       "p (two-sided)": f"{rank_test_p(td3_stats.returns, ddpg_stats.returns):.2f}"})
display(Table(markdown_table(robot_rows)))
check_stated(list(ddpg_places.values()) == ["above", "above", "overlap"]
             and list(ddpg_mean_higher.values()) == [False, False, True],
             "TD3 ahead of DDPG on the biped and on HalfCheetah; on Hopper their runs overlap and DDPG's mean is the "
             "higher", BOOK)
for label, name in (("TD3", "ch06-td3-100k"), ("DDPG", "ch06-ddpg-100k")):  # "the same settings and warm-up"
    run = plan.items_of(name)[0].run
    assert ALGORITHMS[run.algo].config_class().from_dict(run.overrides) == planned_configs[label], name

# %% [markdown]
# So the task matters: even with its 2016 settings, DDPG's mean beats TD3's on Hopper, though three runs decide
# neither pair. The paper's DDPG, whose settings it does not give, may also be a stronger one than ours.
#
# ### Reading our results beside the paper's
#
# **What carries over** is the task as written, every gap filled and named. Two readings are ours, and both follow
# MathWorks' example: the bonus as a constant and $\tau$ in normalised units.
#
# **The levels do not carry over.** A total sums however many episodes fit in the budget, each fall charged, and a
# success rate depends on a criterion the paper does not give. Only the order can be set beside the paper's.
#
# **The gait is not asked for.** The paper wants a walk "like a human gait", but eq. (biped-reward) pays speed,
# staying on the line and staying upright, and nothing about how the feet meet the floor.
#
# ### The best learned gait
#
# We evaluate the exported policy with the best final return again, from five new starts (two in quick mode), and
# count how its feet meet the floor (a foot is down when its force $F$ is not zero). A walk always has a foot down. A
# run has flights, with neither foot down, and its feet land one at a time. A hop has flights too, but lands on both
# feet together.

# %%
candidates = []
for label, name in LEARNERS.items():
    for item in plan.items_of(name):
        outcome = outcomes[label].get(item.run.seed)
        actor = plan.results_root / f"{item.run.key}_actor.pt"
        if outcome is not None and outcome.complete and actor.exists():
            candidates.append((outcome.final_return, label, item.run.seed, actor))
FRESH_STARTS = 10**6  # above every training evaluation's seed (run seed + 10,000 + step + episode: at most 210,021)
flight_share = landing_together = speeds = None
if candidates:
    final_return, label, seed, actor = max(candidates, key=lambda c: c[0])
    policy = load_policy(actor)
    again = [run_episode(lambda obs: policy.act(obs, deterministic=True), FRESH_STARTS + k)
             for k in range(2 if QUICK else 5)]
    print(f"best final evaluation: {label} seed {seed}, return {final_return:,.1f} at {BUDGET:,} steps (of the "
          f"{len(candidates)} complete seeds with an exported actor, of {sorted({c[1] for c in candidates})}); "
          f"again from {len(again)} new starts: returns {[round(r['return'], 1) for r in again]}, final x "
          f"{[round(r['x'], 2) for r in again]} m, successes {sum(r['success'] for r in again)} of {len(again)}")
    upright = [r for r in again if r["length"] == steps_per_episode]  # a fall's last steps are no gait
    if upright:
        feet = np.concatenate([r["feet_down"] for r in upright])  # (steps, 2): left, right on the floor
        both, flight_share = np.mean(feet.all(axis=1)), np.mean(~feet.any(axis=1))
        landings = [r["feet_down"][t] for r in upright for t in range(1, steps_per_episode)
                    if not r["feet_down"][t - 1].any() and r["feet_down"][t].any()]  # the first contact after a flight
        landing_together = np.mean([f.all() for f in landings]) if landings else 0.0
        speeds = [r["x"] / Tf for r in upright]
        print(f"its feet over the {len(upright)} of those episodes that lasted Tf: both on the floor {both:.0%} of the "
              f"steps, one {1 - both - flight_share:.0%}, neither {flight_share:.0%}; {len(landings)} landings after a "
              f"flight, {landing_together:.0%} of them on both feet at once; speed {min(speeds):.2f} to "
              f"{max(speeds):.2f} m/s, {np.mean(speeds) * Tf / base.success_distance:.1f} times the success distance")
        fig, ax = plt.subplots(figsize=(9, 1.7))
        shown = upright[0]["feet_down"][:80]  # the first 2 s
        for row, colour in ((0, "C0"), (1, "C1")):
            ax.broken_barh([(t * Ts, Ts) for t in np.flatnonzero(shown[:, row])], (row - 0.35, 0.7), color=colour)
        ax.set(yticks=[0, 1], yticklabels=["left foot", "right foot"], xlabel="time (s)", xlim=(0, len(shown) * Ts),
               title=f"{SETTINGS[label]}, seed {seed}: a bar where the foot is on the floor")
        plt.tight_layout()
        plt.show()
    else:
        print("none of those episodes lasted Tf: no gait to read from its feet")
else:
    print("no learner has an exported actor of a complete seed yet: no learned gait to show")
check_stated(bool(candidates) and max(candidates, key=lambda c: c[0])[1] == "SAC" and flight_share is not None
             and 0.25 < flight_share < 0.4 and landing_together < 0.25 and all(1.1 < v < 1.3 for v in speeds)
             and 5.5 < np.mean(speeds) * Tf / base.success_distance < 6.5,
             "the best policy is SAC's; it covers about 12 m in 10 s (about 1.2 m/s, six times the success distance), "
             "neither foot down on about a third of its steps, its feet landing one at a time: it runs", BOOK)

# %% [markdown]
# **Figure 8.6.** The best policy's feet over the first two seconds of an episode: a bar where a foot is down. The
# gaps common to both rows are flights, and after each one foot lands before the other.
#
# The best policy is SAC's. It covers about 12 m in 10 s, some 1.2 m/s, six times the success distance. Neither foot
# is down on about a third of its steps, and after a flight its feet almost always land one at a time: it runs, it
# does not hop. Figures 8.7 and 8.8 show it.

# %%
if candidates:
    n_frames, every = (3, 4) if QUICK else (6, 40)
    frames = filmstrip(policy, BIPED_ID, n_frames=n_frames, every=every, seed=0, size=(240, 240))
    fig, axes = plt.subplots(1, n_frames, figsize=(2.4 * n_frames, 2.6), squeeze=False)
    for i, ax in enumerate(axes[0]):
        ax.set(xticks=[], yticks=[])
        if i < len(frames):
            ax.imshow(frames[i])
            ax.set_title(f"t = {every * i * Ts:.1f} s", fontsize=8)
    fig.suptitle(f"{SETTINGS[label]}, seed {seed}, after {BUDGET:,} steps: deterministic policy", fontsize=9)
    plt.tight_layout()
    plt.show()
    assert all(frame.std() > 0 for frame in frames)
else:
    print("no learned gait to film")

# %% [markdown]
# **Figure 8.7.** The best learned policy acting deterministically, frames 1 s apart (quick mode: a few frames, close
# together). The camera follows the robot; its progress shows in the floor's squares.

# %%
if candidates:  # the camera following the robot (the model's own camera)
    animations = Path(tempfile.mkdtemp(prefix="softac_ch08_")) if QUICK else Path("runs/animations")  # quick: a tmp
    gif = policy_animation(policy, BIPED_ID, animations / f"biped_{label}_seed{seed}.gif",
                           seconds=1.0 if QUICK else 10.0, fps=20)
    display(show_animations({f"{label}, seed {seed}: the first {1 if QUICK else 10} s of a deterministic episode": gif}))
else:
    print("no learned gait to animate")

# %% [markdown]
# **Figure 8.8.** The same policy's first 10 s as an animation at the simulator's speed (quick mode: 1 s).
#
# ## What we learned
#
# * **A fall ends the return; the time limit does not.** The target drops $\gamma V(s')$ only after a termination
#   ($d = 1$) and keeps it at $T_f$. After a fall every reward is 0, so the survival bonus is what makes staying up
#   pay: without it, standing still would earn less than nothing.
# * **Eq. (biped-reward) pays for distance, not for a gait.** Every metre is worth 40, and standing for a whole
#   episode about 25 (about 6 discounted). The best policy here covers some 12 m in 10 s, with neither foot down on
#   about a third of its steps: it runs.
# * **Only the order carries over, and it differs in one place.** By the mean of three runs ours rank SAC > TD3 >
#   DDPG on both of the paper's tables, the paper SAC > DDPG > TD3. Cut at an equal number of episodes, our runs keep
#   our order. Our DDPG, with its 2016 settings, is a weak baseline.
# * **SAC ended above TD3 in every run; the ten-run test is pending.** Every SAC run (390 to 449) ended above every
#   TD3 run (259 to 333), as strong as three runs can be (chapter 5's box); `biped-sac-above-td3` is declared and
#   pending. Our SAC is the second version (no $V$, a learned $\alpha$), the paper's the first, and the study cannot
#   say which part of SAC leads.
# * **A training success rate mixes how well with how soon.** SAC's final policies succeed in every evaluation
#   episode, yet only about a quarter of its training episodes do.

# %%
sac_final, td3_final = statistics["final_return"]["SAC"], statistics["final_return"]["TD3"]
check_stated(sac_final is not None and td3_final is not None
             and (round(sac_final.worst), round(sac_final.best), round(td3_final.worst), round(td3_final.best))
             == (390, 449, 259, 333) and sac_final.worst > td3_final.best,
             "every SAC run (390 to 449) ended above every TD3 run (259 to 333)", BOOK)
check_stated(statistics["success_rate"]["SAC"] is not None and 20 <= statistics["success_rate"]["SAC"].iqm <= 30,
             "only about a quarter of SAC's training episodes succeed", BOOK)
assert STATED["biped-sac-above-td3"] == "pending"  # the fourth bullet calls it pending; a finished test prints a note above
# the first two bullets' numbers are asserted where they are measured: the hand checks (standing earns less than 0
# without the bonus, about 25 with it, about 6 discounted) and the best-gait cell

# %% [markdown]
# ## Exercises
#
# `exercises/ch08_biped_walker.py` has three functions to write; grade them with
#
# ```
# softac grade ch08
# ```
#
# 1. `biped_reward(v_x, p_y, p_z, Ts_over_Tf, tau)`: eq. (biped-reward) for one step, with `tau` already normalised
#    (the action, in $[-1, 1]$). The grader compares with `softac/Biped-v0`'s reward on replayed episodes, then tries
#    other values of $T_s/T_f$. Mind which terms are squared; the survival bonus is `25 * Ts_over_Tf` a step.
# 2. `success_rate(successes)`: eq. (success-rate) over a list of episodes' outcomes, a percentage. No episodes at
#    all is an error (a `ValueError`), not a rate.
# 3. `terminated(torso_height, p_y, roll, pitch, yaw)`: eq. (biped-termination) as `softac/Biped-v0` implements it,
#    five conditions, any one of which ends the episode. (The paper writes three, the tilt as one bound on $\varphi$;
#    the absolute values and $h_t$ are ours.) `torso_height` is $h_t = p_z + 0.625$ m; the angles are in radians. The
#    grader replays episodes and probes each bound on and next to it: which are inclusive, which strict.
#
# ## Reproducibility notes
#
# **The runs.** The study is three experiments of the run plan `book/runs.toml`, `ch08-biped-sac`, `ch08-biped-ddpg`
# and `ch08-biped-td3`, seeds 0-2 each, 200,000 steps, trained by `softac runs work`; their CSVs, metadata, episode
# logs and exported actors are committed under `book/results/ch08_biped_*`. The declared comparison reads the
# findings' experiments `h-biped-sac` and `h-biped-td3` (seeds 3-12, the same settings), which publish into the same
# folders. Where each of the study's experiments stands:

# %%
for state in states.values():
    print(state.note())
    assert ("not run yet" in state.note()) == (not state.started)

# %% [markdown]
# **Each committed run against the plan.** A committed run whose configuration drifted from the plan's fails here.
# SAC's `fused_update` is left out of the comparison: it chooses how SAC computes its step (chapter 4's hand-derived
# gradients, the same step as `SAC.update` up to float rounding), not what it computes. The study's SAC runs used the
# fused step. The machine, CPU time and update of each run, from its metadata:

# %%
checked_runs, machine_rows = 0, []
for label, name in LEARNERS.items():
    planned = planned_configs[label]
    for meta in results[label].get(BIPED_ID, {"meta": []})["meta"]:
        used = type(planned).from_dict(meta["sac_config"] if "sac_config" in meta else meta["config"])
        if isinstance(used, SACConfig):  # fused_update chooses how SAC computes its step, not what (chapter 4)
            used = replace(used, fused_update=planned.fused_update)
        assert used == planned, (name, meta["seed"])
        checked_runs += 1
        machine_rows.append({"run": meta.get("run", f"{name} seed {meta['seed']}"), "machine": meta.get("cpu", "?"),
                             "threads": meta.get("threads", 1), "update": meta.get("update", "reference"),
                             "core-hours": f"{core_hours(meta):.2f}", "resume": meta.get("resume", "exact"),
                             "softac": meta.get("softac_version", "?"), "torch": meta.get("torch", "?")})
print(f"committed runs checked against the plan: {checked_runs}")
if machine_rows:
    display(Table(markdown_table(machine_rows)))

# %% [markdown]
# **The episode logs.** Before any table is built, every committed log is checked: each episode lasts at most
# $T_f$; a success is an episode that reached $T_f$ without termination; no episode ends after the steps the run has
# done; a run resumed exactly has episodes that tile its steps; a run that reached the budget has at most one
# unfinished episode at its end, shorter than $T_f$ and not counted; and no episode that ended within the random
# warm-up succeeded. Each run's count:

# %%
for label, logs in episode_logs.items():
    for seed, log in logs.items():
        done = min(log["steps_done"], BUDGET)
        print(f"{label:>4} seed {seed}: {len(log['step']):,} training episodes in its first {done:,} steps"
              + ("" if done == BUDGET else f" (partly run: {done:,} of {BUDGET:,})") + ", checked")
if any(episode_logs.values()):
    print(f"the {warm_up_episodes:,} episodes that ended within the {WARM_UP:,} random warm-up steps: none succeeded")

# %% [markdown]
# **Runs still going.** Every run of the study is complete. Had one not been, the figures would show a learner
# without results as absent, and a run still going as far as it has come: the mean is dashed beyond the steps every
# run has reached, and the legend names the run as partly run. A run still going enters no statistic of the tables,
# since its total is smaller by construction.
#
# **Every run on its own row.** Tables 8.3 to 8.5 summarise this table. The paper's Table 3 has a column "Training
# Complete", 100% for each learner, which it does not define. We read it as the share of the training budget done,
# and our "done (%)" column is that share. The paper reports single figures with no seeds or spread, apparently one
# run each, on its own biped in a simulator it does not name, with $T_f$ not stated.

# %%
display(per_seed_table(outcomes))

# %% [markdown]
# **Every pair on every measure.** Table 8.9 compares each pair of learners on each of the four measures, with the
# exact two-sided rank test over the complete runs.
#
# **Table 8.9. Wherever the runs separate, the order is SAC, TD3, DDPG, each pair fully apart. SAC's and TD3's total
# rewards overlap, and their final success rates tie.**

# %%
MEASURES = ["total_reward", "success_rate", "final_return", "final_success_rate"]
PAIRS = [("SAC", "TD3"), ("SAC", "DDPG"), ("TD3", "DDPG")]
display(pairs_table(statistics, PAIRS, MEASURES))
placings = {(field, a, b): placing(statistics[field][a], statistics[field][b])
            for field in MEASURES for a, b in PAIRS
            if statistics[field][a] is not None and statistics[field][b] is not None}
expected = {key: "above" for key in ((f, a, b) for f in MEASURES for a, b in PAIRS)}
expected |= {("total_reward", "SAC", "TD3"): "overlap", ("final_success_rate", "SAC", "TD3"): "tie"}
check_stated(placings == expected, "wherever the runs separate the order is SAC, TD3, DDPG; SAC's and TD3's totals "
             "overlap and their final success rates tie", BOOK)

# %% [markdown]
# **The statistics.** With fewer than four runs the interquartile mean is the plain mean, which the tables print
# with the range. The rank test is `softac.lab.stats.rank_test_p`: the exact Mann-Whitney test by permutation over
# every split of the pooled runs, still exact with ties. Three runs against three, completely separated, give
# $p = 2 / \binom{6}{3} = 0.10$ two-sided: the strongest evidence so few runs can give, and not significant at 5%. A
# one-sided test whose direction was fixed before the runs would give $1/20 = 0.05$ at best (chapter 5's box); no
# direction was fixed for these runs. Said once here, this holds for every "p = 0.10" in this chapter. The pair
# tables order the learners by their runs; the paper's order is set beside ours by the means.

# %%
separated = mannwhitneyu([0, 1, 2], [3, 4, 5], alternative="two-sided", method="exact").pvalue
assert math.isclose(separated, 2 / math.comb(6, 3))  # 2 of the C(6, 3) = 20 splits are as extreme
assert math.isclose(rank_test_p([0, 1, 2], [3, 4, 5]), separated)  # the tables' test agrees with SciPy's exact one
one_sided = mannwhitneyu([3, 4, 5], [0, 1, 2], alternative="greater", method="exact").pvalue
assert math.isclose(one_sided, 1 / math.comb(6, 3))
print(f"three runs against three, every run of one above every run of the other: p = {separated:.2f} two-sided, the "
      f"smallest these runs can give ({one_sided:.2f} one-sided)")

# %% [markdown]
# **The baselines' settings.** TD3 runs with its authors' current code's settings (learning rate $3 \times 10^{-4}$,
# 256-256 networks, batch 256), not its paper's ($10^{-3}$, 400-300, batch 100). The biped paper gives no settings
# for its DDPG and TD3, only that their networks follow their own papers: ours do for DDPG, not for TD3. Its Table 1
# for SAC (Adam, batch 256, $\gamma = 0.99$, a buffer of $10^6$, $\rho = 0.005$) matches `SACConfig()`.
# `DDPGConfig()` is Lillicrap et al. 2016's section 7 with two departures, both for sharing softac's networks: no
# batch normalisation, and the critic takes the action at its input layer (the paper feeds it to the second hidden
# layer). `TD3Config()` is its authors' current code (github.com/sfujim/TD3), whose README says the paper's results
# are no longer exactly representative of it; its own warm-up of 25,000 random steps is replaced here by SAC's
# 5,000, as for DDPG (whose paper has none). Chapter 6 gives each default with its source.
#
# **Sources.** The biped paper: "A Trajectory Control for Bipedal Walking Robot Using Stochastic-Based Continuous
# Deep Reinforcement Learning"; the copy this book works from gives no authors, venue, year or DOI, so we cite it by
# its title. It credits its robot to "S. Castro's model" and cites it without a link. MathWorks' example "Train Biped
# Robot to Walk Using Reinforcement Learning Agents"
# (mathworks.com/help/reinforcement-learning/ug/train-biped-robot-to-walk-using-ddpg-agent.html), which trains DDPG
# and TD3 on a walking robot, has the same observation, reward and terminations; its parameter file
# (github.com/mathworks/msra-walking-robot, `ReinforcementLearning/robotParametersRL.m`) sets $T_s$, $T_f$ and the
# torque scale. The learners: SAC v1, Haarnoja et al. 2018a, "Soft Actor-Critic: Off-Policy Maximum Entropy Deep
# Reinforcement Learning with a Stochastic Actor"; SAC v2, Haarnoja et al. 2018b, "Soft Actor-Critic Algorithms and
# Applications"; DDPG, Lillicrap et al. 2016, "Continuous control with deep reinforcement learning"; TD3, Fujimoto et
# al. 2018, "Addressing Function Approximation Error in Actor-Critic Methods".
#
# **The best gait.** The policy filmed is the one with the best final evaluation return among the runs that completed
# the budget and exported an actor, of whichever learners have some. A training evaluation at step $k$ seeds its
# episode $e$ with the run's seed $+ 10{,}000 + k + e$, at most 210,021 in this study. The best gait is evaluated
# again from starts seeded $10^6$ onwards, which no training evaluation used. In full mode its animation is written
# to `runs/animations/` (not committed); in quick mode to a fresh temporary folder.
