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
# # Chapter 8. Case study: a MuJoCo biped learns to walk a straight line, SAC against DDPG and TD3
#
# This chapter rebuilds, in the open, a published comparison: a 3-D biped trained to walk along a straight line by
# SAC, DDPG and TD3, compared by the total reward of their training episodes and by how many of those episodes
# succeed. It sets out the task and every choice the paper leaves open, checks the reward term by term against the
# simulator, and then reads the run plan's three-seed study and sets it beside the paper's Tables 2 and 3, claiming
# only what the committed runs show.
#
# ## The task
#
# The paper is "A Trajectory Control for Bipedal Walking Robot Using Stochastic-Based Continuous Deep Reinforcement
# Learning" (one of the sources this book builds on). Its section 3.1 describes a 3-D biped standing upright in the
# neutral pose (every joint at 0 rad): a torso 0.35 high, 0.2 long and 0.24 wide, and two legs with a hip, a knee and
# an ankle joint each, six joints driven by torques of -3 to 3 N m, which the agent sets through actions normalised
# to $[-1, 1]$. The goal is to walk "like a human gait" along a straight line. The agent observes the 29 numbers of
# its eq. (8) and is paid the reward of its eq. (9) (below); an episode ends when the torso's centre of mass falls to
# 0.1 m, when the robot strays more than 1 m from the line, or when the torso's roll, pitch or yaw passes
# 0.7854 rad. Section 3.3 scores each learner by its success rate over its 2,000 training episodes,
#
# $$ \mathrm{SR} = \frac{\mathrm{SE}}{\mathrm{TE}} \times 100, \tag{success-rate} $$
#
# with SE the number of successful episodes and TE the number of episodes (the paper's eq. (10)); section 4 reports
# the "total reward" (its Table 2) and SR (its Table 3) of SAC, DDPG and TD3. It does not say what the total is a
# total of; we read it as the sum of the returns of all the training episodes (the table below says why).
#
# `softac/Biped-v0` (`softac.envs.biped`) is that task on MuJoCo, as close to section 3.1 as the text allows. The
# paper builds on "Castro's model", whose observations, reward and terminations are those of MathWorks' example
# "Train Biped Robot to Walk Using Reinforcement Learning Agents"; where the paper is silent we took that example's
# values, and where it is silent too, our own. Each choice, once (the module's docstring gives the reasons in full):
#
# | | the paper | softac/Biped-v0 |
# |---|---|---|
# | observation | eq. (8), "29 data" | eq. (8) as written: **31** values; the paper's 29 is eq. (8) without the two foot contact forces $F$ (and MathWorks' list of 29), so dropping the last two gives the paper's count |
# | contact forces $F$ | no unit | each foot's normal force over the robot's weight (about 0.5 each when standing) |
# | control period $T_s$ | "the environment of time during training" | $T_s = 0.025$ s, five 5 ms physics steps per action (MathWorks' sample time) |
# | episode length $T_f$ | "the final time of the training" | $T_f = 10$ s, i.e. 400 actions (MathWorks' end time); reaching it is a truncation, not a termination |
# | $25\,T_s/T_f$ | as printed | the constant $0.025/10$: 0.0625 a step, 25 over a full episode (MathWorks' example defines $T_s$ as its sample time; read as the elapsed time, $25\,t/T_f$, it would pay about 5,000 over a full episode, more than the paper's totals allow: computed below) |
# | $\tau$ | "the torque of joint $i$", no unit | the normalised action ($\tau / 3$ N m, in $[-1, 1]$), as MathWorks' formula charges its action signal $u$; in N m the control cost of random actions would be almost six times the survival bonus (computed below) |
# | $p_z$ | "normalized with respect to the robot center of mass" | the torso's centre-of-mass height minus its standing height, 0.625 m, in metres |
# | $v_x$ | the velocity along x | the torso's forward displacement over one control period, divided by $T_s$ |
# | terminations | $p_z \le 0.1$ ("the COM of the torso ... less than 0.1 m at Z-axis"), $p_y > 1$, $\varphi > 0.7854$ | the torso's centre-of-mass height (not $p_z$, which is 0 when standing, so that $p_z \le 0.1$ would end every episode at once) at or below 0.1 m, as the paper's $\le$ has it; $\lvert p_y \rvert > 1$ m and $\lvert\varphi\rvert > 0.7854$ rad, with absolute values (both sides fail alike) |
# | success | not defined | reach $T_f$ without termination having moved the torso's centre of mass $x \ge 2$ m along the line (a mean 0.2 m/s) |
# | total reward (Table 2) | not defined (the conclusion calls the same figure the "episode reward"; the abstract prints 384,752.8) | the sum of the returns of all training episodes: one episode of 400 steps could pay 384,752.98 only at about 960 a step, while the sum over 2,000 episodes is 192 an episode, the scale of eq. (9) (computed below) |
# | joints | "roll joints" | all six turn about the lateral axis (they swing the legs in the walking direction), so roll and yaw are not actuated: the robot cannot shift its weight sideways, and on one foot (0.10 m wide, its inner edge 0.03 m off the line) it cannot stand still; every gait on one foot at a time is a dynamic one |
# | the rest | not given | masses (2.5 kg in all), leg lengths, joint ranges, damping, foot boxes, the start noise: ours, in the docstring |
#
# The constants, read from the environment itself:

# %%
import inspect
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
from matplotlib.ticker import FuncFormatter
from scipy.stats import mannwhitneyu

from softac import quick_mode
from softac.baselines import DDPGConfig, TD3Config, load_policy
from softac.envs import BIPED_ID, biped, make_env
from softac.envs.biped import OBSERVATION_LAYOUT, BipedEnv, success_rate
from softac.plotting import plot_learning_curves
from softac.results import (OUTCOME_FIELDS, PAPER_BIPED, PAPER_BIPED_EPISODES, biped_study_table, column_by_seed,
                            episode_frames, experiment_state, filmstrip, method_statistics, outcome_statistics,
                            rank_comparison, training_episodes, training_outcomes)
from softac.runs import ALGORITHMS, load_plan
from softac.sac import SACConfig
from softac.train import Trainer

QUICK = quick_mode()
THOUSANDS = FuncFormatter(lambda x, _: f"{x / 1000:g}k")  # environment steps on an axis
env = make_env(BIPED_ID)
base = env.unwrapped
Ts = base.model.opt.timestep * base.frame_skip  # the control period, from the model's own timestep
Tf = env.spec.max_episode_steps * Ts  # the episode's length, from the registered time limit
gears = base.model.actuator_gear[:, 0]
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
# ## The reward, term by term
#
# Eq. (9) of the paper, with the readings above:
#
# $$ r_t = v_x - 3\,p_y^2 - 50\,p_z^2 + 25\,\frac{T_s}{T_f} - 0.02 \sum_{i=1}^{6} \tau_{i,t-1}^2. \tag{biped-reward} $$
#
# * $v_x = (x_t - x_{t-1}) / T_s$ pays forward progress. Summed over an episode it telescopes: $\sum_t v_x =
#   (x_T - x_0)/T_s$, the distance covered divided by $T_s$, so every metre walked is worth $1/T_s = 40$, however
#   it is walked (an instantaneous velocity could instead be earned by vibrating in place).
# * $-3\,p_y^2$ keeps the robot on the line $y = 0$; $-50\,p_z^2$ keeps its torso at the standing height (a fall
#   of 0.3 m costs 4.5 a step).
# * $25\,T_s/T_f$ is paid on every step, the one on which the robot falls included: 25 over a full episode.
# * $-0.02 \sum_i \tau_{i,t-1}^2$ charges the torque that acted over the step that ends at $t$ (the action passed to
#   `step`), in normalised units: at most $0.02 \times 6 = 0.12$ a step.
#
# The environment computes the five terms separately, reports each in `info` (`reward_forward_velocity`, ...), and
# pays their sum:

# %%
print(inspect.getsource(BipedEnv.step))

# %% [markdown]
# ### Experiment 1: eq. (biped-reward) recomputed from MuJoCo's state
#
# **Claim:** on two episodes with fixed, repeatable actions, each of the five terms recomputed from MuJoCo's own
# quantities equals the term in `info`, and their sum equals the reward, at every step: an open-loop gait of
# alternating sine waves, which falls within a second (so the height term matters), and a joint-space PD controller
# towards the neutral pose (8 N m/rad, 0.3 N m s/rad, the test suite's) with a sine wave added, which stays up to
# $T_f$. The recomputation does not use the environment's code: the torso's centre of mass is MuJoCo's `xipos` of
# the torso body (the environment reads the free joint's position), the standing height comes from the neutral
# pose, $T_s$ and $T_f$ from the model and the time limit, and $\tau$ is the joint torque MuJoCo applied
# (`qfrc_actuator`, N m) divided by the motor's gear.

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
# ### The scale of each term over an episode
#
# What each term can be worth over one episode, computed: the survival bonus of a full episode; walking the success
# distance; the control cost of uniformly random actions (exactly $0.02 \times 6 \times \mathbb E[a^2] = 0.04$ a
# step, since $\mathbb E[a^2] = 1/3$ on $[-1, 1]$) in normalised units and in N m; and three kinds of whole
# episode: the PD controller alone, holding the neutral pose; zero torque; and uniformly random actions.

# %%
def run_episode(policy, seed: int) -> dict:
    """One episode of softac/Biped-v0 under policy(obs) -> action: its return, the sum of each term, its length,
    the torso's final x, how it ended, whether it succeeded, and at each step which feet touch the floor."""
    obs, info = env.reset(seed=seed)
    terms, total, steps, feet_down = Counter(), 0.0, 0, []
    while True:
        obs, reward, terminated, truncated, info = env.step(policy(obs))
        total, steps = total + reward, steps + 1
        terms.update({k[len("reward_"):]: v for k, v in info.items() if k.startswith("reward_")})
        feet_down.append(obs[OBSERVATION_LAYOUT["F"]] > 0)  # [left, right]: a normal force, so a contact
        if terminated or truncated:
            return {"return": total, "terms": dict(terms), "length": steps, "x": info["x_position"],
                    "ended_by": info["terminated_by"] or ("truncation",), "success": info["success"],
                    "feet_down": np.array(feet_down)}


steps_per_episode = env.spec.max_episode_steps
bonus_per_episode = 25 * Ts / Tf * steps_per_episode
walk_reward = base.success_distance / Ts  # the forward term's sum over 2 m, eq. (biped-reward) telescoped
random_actions = np.random.default_rng(0).uniform(-1, 1, (100_000, 6))
cost_normalised = 0.02 * np.mean(np.sum(random_actions**2, axis=1))
cost_newton_metres = 0.02 * np.mean(np.sum((biped.MAX_TORQUE * random_actions) ** 2, axis=1))
elapsed_reading = sum(25 * (k * Ts) / Tf for k in range(1, steps_per_episode + 1))  # 25 t/Tf, t the time so far
print(f"survival bonus over a full episode: {bonus_per_episode:.2f} ({25 * Ts / Tf:.4f} a step); read as the "
      f"elapsed time, 25 t/Tf, it would pay {elapsed_reading:,.0f}")
print(f"walking the success distance of {base.success_distance:g} m: {walk_reward:.0f} from the forward term")
print(f"random actions' control cost a step: {cost_normalised:.4f} normalised "
      f"({cost_normalised * steps_per_episode:.1f} over a full episode); in N m it would be {cost_newton_metres:.3f}, "
      f"{cost_newton_metres / (25 * Ts / Tf):.1f} times the survival bonus")
print(f"per step: a metre walked is worth 1/Ts = {1 / Ts:g}; full torque on every joint costs "
      f"{0.02 * len(biped.JOINTS):g}; a torso 0.3 m low costs {50 * 0.3**2:g}")
assert math.isclose(bonus_per_episode, 25.0) and math.isclose(walk_reward, 80.0) and math.isclose(1 / Ts, 40.0)
assert abs(cost_normalised - 0.04) < 0.001 and cost_newton_metres > 5 * 25 * Ts / Tf

rng = np.random.default_rng(1)
episodes = {"PD controller holding the pose": [run_episode(standing_pd, seed) for seed in range(2 if QUICK else 5)],
            "zero torque": [run_episode(lambda obs: np.zeros(6), seed) for seed in range(2 if QUICK else 5)],
            "uniformly random actions": [run_episode(lambda obs: rng.uniform(-1, 1, 6), seed)
                                         for seed in range(3 if QUICK else 20)]}
for label, runs_ in episodes.items():
    ends = Counter(reason for r in runs_ for reason in r["ended_by"])
    mean_terms = {term: np.mean([r["terms"][term] for r in runs_]) for term in runs_[0]["terms"]}
    print(f"\n{label}, {len(runs_)} episodes: return {np.mean([r['return'] for r in runs_]):.2f} on average, "
          f"length {np.mean([r['length'] for r in runs_]):.0f} steps, "
          f"final x {np.mean([r['x'] for r in runs_]):.3f} m, ended by {dict(ends)}, "
          f"successes {sum(r['success'] for r in runs_)}")
    print("   per term: " + ", ".join(f"{term} {value:.2f}" for term, value in mean_terms.items()))
pd_runs = episodes["PD controller holding the pose"]
assert all(r["length"] == steps_per_episode and not r["success"] for r in pd_runs)  # stands for Tf, walks nowhere
assert all(r["return"] < bonus_per_episode + 1 for r in pd_runs)
assert all(r["ended_by"] != ("truncation",) for r in episodes["uniformly random actions"])
assert max(np.mean([r["return"] for r in episodes[k]]) for k in ("zero torque", "uniformly random actions")) < min(
    r["return"] for r in pd_runs)  # falling pays less than standing

# %% [markdown]
# Standing still for $T_f$ earns about the survival bonus, 25, and does not succeed; falling pays less than
# standing, because the height term of a falling torso, which grows with the square of the drop, costs more than the
# few steps of bonus it collects. Walking 2 m in an episode earns 80 from the forward term, more than three times
# the bonus: on this reward the way to a high return is to walk, not merely to stand.
#
# The paper's totals, read as sums over its 2,000 training episodes, give a sense of its scale: SAC's 384,752.98 is
# a mean of 192 an episode (read as the return of one episode of 400 steps, it would be about 960 a step, when
# walking at 1 m/s pays 1 a step). In our units a full episode at a steady $v$ m/s earns $400\,v + 25$ before its
# penalties, so 192 an episode would take about 0.42 m/s if every one of SAC's 2,000 episodes lasted $T_f$, from the
# first. The totals also rule out reading $25\,T_s/T_f$ as the elapsed time, if a successful episode is one that
# lasts to $T_f$ ("completing the trajectory"): SAC's 90% of 2,000 is 1,800 such episodes, whose survival bonus
# alone would then be about 1,800 × 5,012 = 9 million, more than 20 times its total (DDPG's and TD3's, more than
# 10 times theirs). Its model is not ours, so its totals are not in our units; the numbers:

# %%
for label, paper in PAPER_BIPED.items():
    per_episode = paper["total_reward"] / PAPER_BIPED_EPISODES
    per_step_if_one_episode = paper["total_reward"] / steps_per_episode
    speed = (per_episode - bonus_per_episode) * Ts / Tf  # (per_episode - 25) / 400 m/s in a full episode
    successful = paper["success_rate"] / 100 * PAPER_BIPED_EPISODES  # SE, from eq. (success-rate)
    elapsed_bonus = successful * elapsed_reading  # their bonus alone if it were 25 t/Tf and each lasted Tf
    print(f"{label:>4}: {paper['total_reward']:>12,.2f} over {PAPER_BIPED_EPISODES:,} episodes = {per_episode:6.1f} an "
          f"episode ({per_step_if_one_episode:,.0f} a step were it one episode); ours pay that at {speed:.2f} m/s "
          f"before penalties; {successful:,.0f} successes x {elapsed_reading:,.0f} = {elapsed_bonus:,.0f}, "
          f"{elapsed_bonus / paper['total_reward']:.0f} times the total")
    assert per_step_if_one_episode > 400 and elapsed_bonus > 10 * paper["total_reward"]

# %% [markdown]
# ## The model
#
# The robot in its neutral pose: from the side, through the environment's own camera (it follows the torso's
# centre of mass; the filmstrips below use it), and from the front left, where both legs and the line $y = 0$ it
# should follow (the yellow stripe) can be seen:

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
still.close()
fig, axes = plt.subplots(1, 2, figsize=(7, 3.6))
for ax, image, title in zip(axes, (side, three_quarter), ("from the side (the env's camera)", "from the front left")):
    ax.imshow(image)
    ax.set(xticks=[], yticks=[], title=title)
fig.suptitle("softac/Biped-v0 in the neutral pose", fontsize=9)
plt.tight_layout()
plt.show()
assert side.shape == three_quarter.shape == (320, 320, 3) and side.std() > 0 and three_quarter.std() > 0

# %% [markdown]
# The start is the neutral pose with a little noise on the joints and velocities, and the neutral pose is an
# equilibrium that the noise upsets: under zero torque the robot stands for a moment and tips over. A filmstrip of
# the first zero-torque episode above (seed 0), from the start to the step before its end:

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
fig.suptitle("zero torque from the noisy neutral pose", fontsize=9)
plt.tight_layout()
plt.show()
assert all(frame.std() > 0 for frame in frames)

# %% [markdown]
# ### The observation, eq. (8)
#
# $$ o_t = [\,p\ \ \dot p\ \ \varphi\ \ \omega\ \ \theta_L\ \ \dot\theta_L\ \ \theta_R\ \ \dot\theta_R\ \ a_{t-1}\ \ F\,], \tag{biped-observation} $$
#
# in that order, as `biped.OBSERVATION_LAYOUT` slices it (positions in m, angles in rad, velocities per second, in
# the world frame; $\varphi$ are z-y-x Euler angles, pitch > 0 leaning forward). The values are those of the first
# observation after `reset(seed=0)`, where the feet's contact forces have not settled yet; below the table, the
# same forces a second later, with the robot held still:

# %%
MEANING = {"p": "p_y, p_z: the torso's COM off the line; its height - 0.625 m",
           "p_dot": "v_x, v_y, v_z: the torso's COM velocity",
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
# Each condition of section 3.1, checked on the state after each step (`info["terminated_by"]` lists those that
# fired), and how often each ended the random-action episodes above. In this robot the height bound can never be
# the first to fire: the torso's lowest corner lies $0.1\,|R_{zx}| + 0.12\,|R_{zy}| + 0.175\,|R_{zz}| \ge 0.1$ m
# below its centre (half its depth, width and height, weighted by the rotation's bottom row, whose absolute values
# sum to at least 1), with equality only lying flat on its front or back. Its centre reaches 0.1 m only when the
# torso lies on the floor at a pitch near $\pm 90°$, long after the pitch bound of 45° has ended the episode; the
# tilt bounds do the work:

# %%
print(inspect.getsource(BipedEnv.termination_reasons))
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
# ## The training loop on the biped
#
# `softac.train.Trainer` trains every off-policy learner of chapter 6 on any registered environment, this one
# included; with the biped it also logs each training episode's end step, return, length, whether it terminated,
# and the environment's `info["success"]` at its end (`Trainer.episodes`), which is what the paper's tables are
# computed from. In quick mode the cell below runs 300 steps of SAC with a tiny configuration (hidden layers of 32,
# batch 32, 150 random steps): it shows that the loop runs on this environment and logs what the tables need, not
# that it learns. In full mode nothing is trained here: the study's runs come from the run queue (next section), and
# the cell prints the first training episodes of the committed SAC seed 0, if there is one.

# %%
plan = load_plan()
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
# ## The study: SAC, DDPG and TD3, three seeds each
#
# **The design.** The run plan (`book/runs.toml`) has one experiment per learner, `ch08-biped-sac`,
# `ch08-biped-ddpg` and `ch08-biped-td3`: each trains seeds 0, 1 and 2 for the same number of environment steps,
# evaluates the deterministic policy every 5,000 steps on 10 episodes (their mean return and `success_rate`, the
# share that succeed), logs every training episode, and exports its actor at the end. Each learner keeps its
# defaults of chapter 6 (SAC's and DDPG's from their papers, TD3's from its authors' current code) except for the
# warm-up: all three start with 5,000 uniformly random steps, so that they differ only by their learning rules and
# each rule's own defaults (batch size, $\tau$, networks, learning rates, noise), not by the warm-up. The
# paper trained each learner for 2,000 episodes; a budget of episodes would give a learner that falls early fewer
# steps of experience than one that stands, so the plan fixes the steps instead, and the number of episodes is a
# result. The checks below read the plan:

# %%
LEARNERS = {"SAC": "ch08-biped-sac", "DDPG": "ch08-biped-ddpg", "TD3": "ch08-biped-td3"}
CONFIGS = {"SAC": SACConfig, "DDPG": DDPGConfig, "TD3": TD3Config}
budgets = set()
for label, name in LEARNERS.items():
    items = plan.items_of(name)
    run = items[0].run
    config = ALGORITHMS[run.algo].config_class().from_dict(run.overrides)
    assert type(config) is CONFIGS[label] and {item.run.env_id for item in items} == {BIPED_ID}
    assert sorted(item.run.seed for item in items) == [0, 1, 2]
    assert all(item.run.log_episodes and item.run.export_actor for item in items)
    assert config.random_steps == 5000 and (run.eval_every, run.eval_episodes) == (5000, 10)
    budgets |= {item.steps for item in items}
    print(f"{name:<16} {run.algo:>5}: seeds {[item.run.seed for item in items]}, {items[0].steps:,} steps, "
          f"overrides {run.overrides}")
assert len(budgets) == 1  # the same budget for every learner
BUDGET = budgets.pop()
WARM_UP = config.random_steps  # the same for every learner (asserted above)
PLANNED_SEEDS = {label: len(plan.items_of(name)) for label, name in LEARNERS.items()}
# the paper's Table 1 (SAC's hyperparameters) are SACConfig()'s
assert (SACConfig().batch_size, SACConfig().gamma, SACConfig().buffer_size, SACConfig().tau) == (256, 0.99, 10**6, 5e-3)
print(f"at most {PAPER_BIPED_EPISODES * steps_per_episode:,} steps in the paper's 2,000 episodes of at most "
      f"{steps_per_episode} steps (if its Tf is ours); at least {BUDGET // steps_per_episode:,} episodes in our "
      f"{BUDGET:,} steps")

# %% [markdown]
# The paper's SAC is not quite ours. Its section 3.2 trains three networks, a soft state value $V$, twin soft $Q$
# functions and the policy: the structure of SAC's first version (chapter 6's `SACv1`), whose temperature is fixed;
# its actor outputs a mean through a scaling layer and a standard deviation through a ReLU, where ours squashes a
# Gaussian sample with tanh (chapter 4). We run `SACConfig()`, the second version, with its learned temperature:
# the SAC of the rest of this book. Its Table 1 (Adam, batch 256, $\gamma = 0.99$, a buffer of $10^6$,
# $\tau = 0.005$) matches our defaults (asserted above); it gives no learning rate or network sizes, and for DDPG
# and TD3 only that their networks follow their own papers (Lillicrap et al., Fujimoto et al.): our DDPG's do,
# our TD3's are its authors' later code's (chapter 6).
#
# Where each experiment stands, from the committed results:

# %%
states = {label: experiment_state(plan, name) for label, name in LEARNERS.items()}
for state in states.values():
    print(state.note())
    assert ("not run yet" in state.note()) == (not state.started)
results = {label: plan.results(name) for label, name in LEARNERS.items()}
checked_runs = 0
for label, name in LEARNERS.items():  # a committed run that drifted from the plan fails here
    planned = ALGORITHMS[plan.items_of(name)[0].run.algo].config_class().from_dict(plan.items_of(name)[0].run.overrides)
    for meta in results[label].get(BIPED_ID, {"meta": []})["meta"]:
        used = type(planned).from_dict(meta["sac_config"] if "sac_config" in meta else meta["config"])
        if isinstance(used, SACConfig):  # fused_update chooses how SAC computes its step, not what (chapter 4)
            used = replace(used, fused_update=planned.fused_update)
        assert used == planned, (name, meta["seed"])
        checked_runs += 1
print(f"committed runs checked against the plan: {checked_runs}")

# %% [markdown]
# **The episode logs, checked.** The tables are sums over the training-episode logs, so the logs are checked
# first, for every committed run: each episode lasts at most $T_f$; a success is an episode that reached $T_f$
# without termination; no episode ends after the steps the run has done; a run resumed exactly has episodes that
# tile its steps (each ends where the one before it ended, plus its length); a run that reached the budget has
# at most one unfinished episode, shorter than $T_f$, at its end (not counted in the tables); and no episode that
# ended within the uniformly random warm-up succeeded.

# %%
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
        done = min(log["steps_done"], BUDGET)
        print(f"{label:>4} seed {seed}: {len(log['step']):,} training episodes in its first {done:,} steps"
              + ("" if done == BUDGET else f" (partly run: {done:,} of {BUDGET:,})") + ", checked")
if any(episode_logs.values()):
    print(f"the {warm_up_episodes:,} episodes that ended within the {WARM_UP:,} random warm-up steps: none succeeded")
else:
    print("no episode log committed yet: nothing to check")

# %% [markdown]
# ### Learning curves
#
# The deterministic evaluation against environment steps, mean over the seeds with a band from the worst to the
# best seed: its return, and its success rate (the percentage of its 10 episodes that succeed). A learner without
# committed results is absent from the plots; a seed still running is drawn as far as it has come, the mean is
# dashed beyond the steps every seed has reached, and the legend names it (here and in the next figure).

# %%
def seeds_legend(label: str, seeds) -> str:
    """A legend entry: the learner, its seeds, and which of them have not reached the budget yet."""
    unfinished = sorted(set(seeds) - set(states[label].reached(BIPED_ID)))
    return f"{label}, seeds {sorted(seeds)}" + (f" ({unfinished} partly run)" if unfinished else "")


rows = {label: plan.rows(name) for label, name in LEARNERS.items()}
fig, axes = plt.subplots(1, 2, figsize=(11, 3.8))
drawn = []
for label in LEARNERS:
    if BIPED_ID in results[label]:
        run = results[label][BIPED_ID]
        plot_learning_curves(axes[0], run["steps"], run["returns"], label=seeds_legend(label, run["seeds"]))
        drawn.append(label)
axes[0].set(xlabel="environment step", ylabel="deterministic return (10 episodes)", title="evaluation return")
drawn_success = []
for label in LEARNERS:
    table = column_by_seed(rows[label], "success_rate", BIPED_ID)
    if table is not None:
        plot_learning_curves(axes[1], table["steps"], table["values"], label=seeds_legend(label, table["seeds"]))
        drawn_success.append(label)
axes[1].set(xlabel="environment step", ylabel="success rate (%)", title="evaluation success rate", ylim=(-5, 105))
for ax, labels in ((axes[0], drawn), (axes[1], drawn_success)):
    ax.set_xlim(0, BUDGET)
    ax.xaxis.set_major_formatter(THOUSANDS)
    if labels:
        ax.legend(fontsize=7)
    else:
        ax.text(0.5, 0.5, "no committed results yet", ha="center", transform=ax.transAxes)
plt.tight_layout()
plt.show()
print("plotted:", drawn or "none", "| not run yet:", [label for label in LEARNERS if label not in drawn] or "none",
      "| partly run:", [label for label in drawn if not states[label].complete] or "none")

# %% [markdown]
# The training episodes themselves. On the left, in the form of the paper's Figs. 7 and 8 (the episode reward and
# the average reward against the episode's number), each seed's return per training episode averaged over a sliding
# window of 50 episodes (the single returns of thousands of episodes would be a blur); on the right, the running
# total of the training reward against environment steps, whose value at the budget is the first column of the
# table below.

# %%
fig, axes = plt.subplots(1, 2, figsize=(11, 3.8))
colours = dict(zip(LEARNERS, ("C0", "C1", "C2")))
for label, logs in episode_logs.items():
    for n, (seed, log) in enumerate(sorted(logs.items())):
        if len(log["return"]) == 0:
            continue
        window = min(50, len(log["return"]))
        smoothed = np.convolve(log["return"], np.ones(window) / window, mode="valid")
        name = seeds_legend(label, logs) if n == 0 else "_nolegend_"  # one legend entry a learner
        axes[0].plot(np.arange(window, len(log["return"]) + 1), smoothed, color=colours[label], lw=1, label=name)
        axes[1].plot(log["step"], np.cumsum(log["return"]), color=colours[label], lw=1, label=name)
axes[0].set(xlabel="training episode", ylabel="return, mean of 50 episodes", title="training episodes")
axes[1].set(xlabel="environment step", ylabel="total training reward so far", title="the total reward's build-up")
axes[1].xaxis.set_major_formatter(THOUSANDS)
for ax in axes:
    if ax.get_legend_handles_labels()[0]:
        ax.legend(fontsize=6)
    else:
        ax.text(0.5, 0.5, "no episode log committed yet", ha="center", transform=ax.transAxes)
plt.tight_layout()
plt.show()

# %% [markdown]
# ### Tables 2 and 3, rebuilt
#
# For each learner and seed: the share of the budget done (our reading of the paper's Table 3 column "Training
# Complete", 100% for each learner, which it does not define), the total reward of its training episodes over the whole budget (Table 2),
# their number, the training success rate eq. (success-rate) over all of them, random warm-up included (the paper's
# Table 3), and the final evaluation's return and success rate; then the IQM over the seeds that completed the budget
# (with three seeds, their mean) with its bootstrap interval (chapter 5; with three seeds, the whole range), and the
# paper's figures on a line of their own. A seed still running is shown as far as it has come and left out of the
# statistics: its total is smaller by construction. Under the table, for scale, the training SR of a learner that
# falls as random actions do for half the budget and succeeds in every episode after that.

# %%
outcomes = {label: training_outcomes(plan, name, BIPED_ID) for label, name in LEARNERS.items()}
print(biped_study_table(outcomes))
statistics = {field: {label: outcome_statistics(outcomes[label], field) for label in LEARNERS}
              for field in OUTCOME_FIELDS}
for label, by_seed in outcomes.items():  # eq. (success-rate) from the logs' flags, by the environment's own function
    for seed, outcome in by_seed.items():
        flags = episode_logs[label][seed]["success"].tolist()
        if flags:
            assert math.isclose(outcome.success_rate, success_rate(flags))
random_length = np.mean([r["length"] for r in episodes["uniformly random actions"]])
falls, walks = BUDGET / 2 / random_length, BUDGET / 2 / steps_per_episode
late_walker = success_rate([False] * round(falls) + [True] * round(walks))
print(f"for scale: {round(falls):,} falls of {random_length:.0f} steps in the first half of the budget, then "
      f"{round(walks):,} successes of {steps_per_episode} steps: a training SR of {late_walker:.1f}%")
assert late_walker < 10  # single figures, however well it walks by the end

# %% [markdown]
# **What can be compared with the paper.** The absolute totals cannot: ours and the paper's come from different
# robots (its model's masses, sizes and contacts are not given), over a different number of episodes (2,000 there,
# however many fit in our step budget here), with episodes of a length the paper does not state, so a total of
# ours and one of the paper's are not in the same units; and the success rates are shares of episodes that pass a
# criterion the paper does not define, so their levels are not comparable either. What can be compared is the
# ranking: the paper orders the learners SAC > DDPG > TD3 on both tables (SAC's total above DDPG's by only 1.6%,
# close to a tie for single figures), and the question that carries over is
# whether our learners come in the same order, and whether three seeds separate them. The sentences below are
# generated from the committed numbers, over the seeds that completed the budget (a learner with fewer of them
# than planned says how many; until two learners have some, they say "no order is read" and compare nothing):

# %%
PAPER_ORDER = {field: sorted(PAPER_BIPED, key=lambda label: -PAPER_BIPED[label][field])
               for field in ("total_reward", "success_rate")}
assert PAPER_ORDER["total_reward"] == PAPER_ORDER["success_rate"] == ["SAC", "DDPG", "TD3"]


def order_sentence(field: str) -> str:
    """How the learners with complete seeds order by IQM on ``field``, beside the paper's order of the same ones; a
    learner with fewer complete seeds than planned says how many its IQM is over."""
    have = {label: s for label, s in statistics[field].items() if s is not None}
    what = OUTCOME_FIELDS[field]
    if len(have) < 2:
        return f"{what}: {len(have)} learner(s) with complete seeds; no order is read."
    shown = {label: f"{stats.iqm:,.1f}" for label, stats in have.items()}
    over = {label: "" if stats.n_seeds == PLANNED_SEEDS[label] else f", {stats.n_seeds} of {PLANNED_SEEDS[label]} seeds"
            for label, stats in have.items()}
    tiers: list[list[str]] = []  # learners whose IQMs print alike are tied (several learners at 0% success, say)
    for label in sorted(have, key=lambda label: -have[label].iqm):
        if tiers and shown[tiers[-1][0]] == shown[label]:
            tiers[-1].append(label)
        else:
            tiers.append([label])
    text = f"{what}: by IQM ours order " + " > ".join(" = ".join(f"{label} ({shown[label]}{over[label]})"
                                                                for label in tier) for tier in tiers)
    if field in PAPER_ORDER:
        papers = [label for label in PAPER_ORDER[field] if label in have]
        verdict = ("ours tie where the paper orders them: not the same order" if len(tiers) < len(have) else
                   "the same order" if [tier[0] for tier in tiers] == papers else "a different order")
        text += f"; the paper orders {' > '.join(papers)}: {verdict}"
    return text + ". (An order of IQMs is not a separation: the rank tests below say which pairs the seeds separate.)"


comparisons = {}
for field in ("total_reward", "success_rate", "final_return", "final_success_rate"):
    print(order_sentence(field))
    if sum(s is not None for s in statistics[field].values()) < 2:
        continue  # the order sentence says why nothing is compared
    for a, b in (("SAC", "DDPG"), ("SAC", "TD3"), ("DDPG", "TD3")):
        comparisons[field, a, b] = rank_comparison(a, statistics[field][a], b, statistics[field][b])
        print(f"  {a} against {b}: {comparisons[field, a, b]}")
separated = mannwhitneyu([0, 1, 2], [3, 4, 5], alternative="two-sided", method="exact").pvalue
assert math.isclose(separated, 2 / math.comb(6, 3))  # 2 of the C(6, 3) = 20 splits are as extreme
print(f"three seeds against three, every seed of one above every seed of the other: p = {separated:.2f}, the "
      "smallest these seeds can give")

# %% [markdown]
# With three seeds a learner, complete separation of the seeds gives $p = 0.10$ in the exact two-sided rank test
# (chapter 6), so no pair can be separated at 5%; where the sentences say the seeds overlap, these seeds do not order
# the two learners at all, whatever their IQMs. The paper reports single figures with no seeds or spread
# (apparently one run each), so its ranking is one draw from each learner's distribution of outcomes on its robot.
# Our runs cannot contradict it, being on another biped, with another success criterion and a budget of steps
# instead of episodes; what they test is whether the paper's order holds on this biped with these settings, and
# where our seeds separate a pair the other way (tentatively: $p = 0.10$), it does not.
#
# **DDPG against TD3, on other robots.** The paper puts DDPG second and TD3 third on its biped. The same DDPG and
# TD3, with the same settings and warm-up, met on two MuJoCo robots in chapter 6, beside the same SAC (chapter 5's
# runs); whether their order there is our biped's suggests whether DDPG's place here comes with these learners as
# set up or with the task. From chapter 6's committed runs at 100k steps, against our biped's final evaluation
# returns at 200k:

# %%
CHAPTER6_LEARNERS = {"SAC": "ch05-robots-100k", "TD3": "ch06-td3-100k", "DDPG": "ch06-ddpg-100k"}


def ddpg_against_td3(ddpg, td3) -> str:
    """Where DDPG's seeds lie against TD3's: every one below, every one above, or overlapping."""
    if ddpg.best < td3.worst:
        return "every DDPG seed below every TD3 seed"
    if ddpg.worst > td3.best:
        return "every DDPG seed above every TD3 seed"
    return "their seeds overlap"


placings = {}  # task -> where DDPG lies against TD3
if all(statistics["final_return"][label] is not None for label in ("DDPG", "TD3")):
    placings["the biped (final evaluation)"] = ddpg_against_td3(statistics["final_return"]["DDPG"],
                                                                 statistics["final_return"]["TD3"])
for robot in ("HalfCheetah-v5", "Hopper-v5"):
    by_learner = method_statistics({label: (plan.results(name), 100_000) for label, name in CHAPTER6_LEARNERS.items()},
                                   robot)
    if any(stats is None or stats.n_seeds < 3 for stats in by_learner.values()):
        print(f"{robot}: not every learner has three seeds at 100k in chapter 6's results; not compared")
        continue
    order = sorted(by_learner, key=lambda label: -by_learner[label].iqm)
    print(f"{robot} at 100k, by IQM: " + " > ".join(f"{label} ({by_learner[label].iqm:,.0f})" for label in order))
    print(f"  DDPG against TD3: {rank_comparison('DDPG', by_learner['DDPG'], 'TD3', by_learner['TD3'])}")
    placings[robot] = ddpg_against_td3(by_learner["DDPG"], by_learner["TD3"])
for task, placing in placings.items():
    print(f"{task}: {placing}")
if len(placings) == 3:
    sides = {placing for placing in placings.values() if placing != "their seeds overlap"}
    unordered = [task for task, placing in placings.items() if placing == "their seeds overlap"]
    if len(sides) == 2:
        print("the order flips between tasks: this suggests that DDPG's place against TD3 depends on the task")
    elif not sides:
        print("no task's seeds order DDPG and TD3")
    elif not unordered:
        print(f"the three tasks agree ({sides.pop()}): consistent with DDPG's place against TD3 on our biped coming "
              "with these learners as set up here, not only with the biped (three tasks, each at p = 0.10)")
    else:
        print(f"no task orders them the other way, but the seeds on {' and '.join(unordered)} do not order them: "
              f"chapter 6's robots do not contradict our biped's order and do not show it everywhere either")

ddpg_defaults = DDPGConfig()
assert (ddpg_defaults.batch_size, ddpg_defaults.tau, ddpg_defaults.noise) == (64, 0.001, "ou")
budget_steps = max(item.steps for item in plan.items_of(LEARNERS["DDPG"]))
for label in LEARNERS:
    episodes = statistics["episodes"][label]
    if episodes is not None:
        per_episode = budget_steps / episodes.iqm
        print(f"{label}: {per_episode:.0f} steps a training episode on average over the budget; "
              f"{PAPER_BIPED_EPISODES:,} episodes at that length would be {PAPER_BIPED_EPISODES * per_episode:,.0f} steps")

# %% [markdown]
# A difference in the order of DDPG and TD3 between the paper's biped and ours may come from any of what differs:
# the robots; the settings, which the paper does not give for its DDPG and TD3 (ours keep DDPG's own paper's: batch
# 64, $\tau = 0.001$, critic weight decay, OU noise, asserted above; TD3's authors' code's; SAC's warm-up, chapter
# 6); the budget's unit (2,000 episodes there, 200k steps here: printed above, what 2,000 episodes would be at
# each of our learners' mean episode length); and the success criterion.
#
# ### The best learned gait
#
# The exported actor of the learner and seed with the best final evaluation return (among the seeds that completed
# the budget, of whichever learners have some), evaluated again from five new starts (two in quick mode), with how
# its feet meet the floor over those episodes (the share of steps with both feet, one or neither on the floor,
# a foot being on it when its normal force $F$ is not zero: a walk always has a foot down, a run or a hop does not);
# then a filmstrip of one of its episodes, frames 1 s apart (quick mode: a few frames, close together), and the
# episode as an animation at the simulator's speed:

# %%
candidates = []
for label, name in LEARNERS.items():
    for item in plan.items_of(name):
        outcome = outcomes[label].get(item.run.seed)
        actor = plan.results_root / f"{item.run.key}_actor.pt"
        if outcome is not None and outcome.complete and actor.exists():
            candidates.append((outcome.final_return, label, item.run.seed, actor))
if candidates:
    final_return, label, seed, actor = max(candidates, key=lambda c: c[0])
    policy = load_policy(actor)
    again = [run_episode(lambda obs: policy.act(obs, deterministic=True), 50_000 + k) for k in range(2 if QUICK else 5)]
    print(f"best final evaluation: {label} seed {seed}, return {final_return:,.1f} at {BUDGET:,} steps (of the "
          f"{len(candidates)} complete seeds with an exported actor, of {sorted({c[1] for c in candidates})}); "
          f"again from {len(again)} new starts: returns {[round(r['return'], 1) for r in again]}, final x "
          f"{[round(r['x'], 2) for r in again]} m, successes {sum(r['success'] for r in again)} of {len(again)}")
    upright = [r for r in again if r["length"] == steps_per_episode]  # a fall's last steps are no gait
    if upright:
        feet = np.concatenate([r["feet_down"] for r in upright])  # (steps, 2): left, right on the floor
        both, neither = np.mean(feet.all(axis=1)), np.mean(~feet.any(axis=1))
        print(f"its feet over the {len(upright)} of those episodes that lasted Tf: both on the floor {both:.0%} of the "
              f"steps, one {1 - both - neither:.0%}, neither {neither:.0%}: "
              + ("a flight phase, so it runs or hops rather than walks" if neither > 0.05 else
                 "a foot is (nearly) always down: no flight phase"))
    else:
        print("none of those episodes lasted Tf: no gait to read from its feet")
    n_frames, every = (3, 4) if QUICK else (6, 40)
    frames = filmstrip(policy, BIPED_ID, n_frames=n_frames, every=every, seed=0, size=(240, 240))
    fig, axes = plt.subplots(1, n_frames, figsize=(2.4 * n_frames, 2.6), squeeze=False)
    for i, ax in enumerate(axes[0]):
        ax.set(xticks=[], yticks=[])
        if i < len(frames):
            ax.imshow(frames[i])
            ax.set_title(f"t = {every * i * Ts:.1f} s", fontsize=8)
    fig.suptitle(f"{label}, seed {seed}, after {BUDGET:,} steps: deterministic policy", fontsize=9)
    plt.tight_layout()
    plt.show()
    assert all(frame.std() > 0 for frame in frames)
    # and the walk as it plays, the camera following the robot (softac.book.policy_animation; the model's own camera)
    from softac.book import policy_animation, show_animations

    animations = Path(tempfile.mkdtemp(prefix="softac_ch08_")) if QUICK else Path("runs/animations")  # quick: a tmp
    gif = policy_animation(policy, BIPED_ID, animations / f"biped_{label}_seed{seed}.gif",
                           seconds=1.0 if QUICK else 10.0, fps=20)
    show_animations({f"{label}, seed {seed}: the first {1 if QUICK else 10} s of a deterministic episode": gif})
else:
    print("no learner has an exported actor of a complete seed yet: no learned gait to show")

# %% [markdown]
# ## What carries over, and what does not
#
# * **The task carries over as written**, with every gap filled and named in the table at the top: the observation
#   of eq. (8) (two values more than the paper's count, the contact forces its equation lists), the reward of
#   eq. (biped-reward), checked term by term against MuJoCo's own state, and the paper's terminations. Two readings
#   are ours, both MathWorks' definitions: $T_s/T_f$ as a constant (the paper's own totals and success rates rule out
#   the elapsed time, if a successful episode lasts to $T_f$: computed above), and $\tau$ in normalised units (in
#   N m, the control cost of acting at random alone would be almost six times the survival bonus). The robot is not
#   the paper's: only its torso's size, its six joints and its torque range come from the paper, and its joints all
#   swing the legs forward and back (none rolls), so it keeps its balance sideways only by where and when it puts
#   its feet down.
# * **The gait is not asked for.** The paper's goal is a walk "like a human gait", but eq. (biped-reward) pays
#   forward speed, staying on the line and upright, and nothing about how the feet meet the floor; our success
#   criterion does not look at the feet either (the paper's is not given). Whether the best policy walks, runs or
#   hops is a result (read above from its feet's contacts), not a property of the task, and a high total or SR says
#   nothing about it.
# * **The success rate is ours in its level.** Eq. (success-rate) is the paper's, but its success criterion is not
#   given; ours (reach $T_f$ without falling, 2 m along the line) is a choice, and a learner's SR depends on it as
#   much as on the learner. Counted over all training episodes, SR also counts the episodes of the 5,000 random
#   warm-up steps, which fail (none of the random-action episodes above lasted $T_f$, and none of the committed
#   runs' warm-up episodes succeeded: checked with the logs), and every early episode: it measures how soon a learner
#   learns as much as how well. In a budget of steps it weighs the falls heavily too: a failed episode is short, so
#   failures are many, and a learner that succeeds in every episode of the second half of its budget can still have
#   a training SR in single figures (computed under the table).
# * **The totals do not carry over.** A total training reward is a sum over however many episodes fit in the
#   budget: a learner that falls early has many short episodes, each paid a negative height term as it falls. The
#   paper's totals are in its model's units over 2,000 episodes; only the order of the learners can be set beside
#   ours, and the sentences above set it there, pair by pair, from the committed seeds.
# * **The learners are not the paper's in every detail**: our SAC is the second version (no value network, a learned
#   temperature, a tanh-squashed Gaussian), where the paper's has SAC v1's value network and a ReLU standard
#   deviation; DDPG keeps its paper's defaults and TD3 its authors' current code's (256-256 networks, where
#   Fujimoto et al.'s paper had 400-300), both with SAC's 5,000-step warm-up (chapter 6). The paper gives no
#   settings for DDPG and TD3, only that their networks follow Lillicrap et al.'s and Fujimoto et al.'s papers.
# * **Three seeds order little.** A seed still running enters no statistic, order or comparison (the notes above
#   say which experiments are complete); three seeds a learner order two learners only tentatively (complete
#   separation, $p = 0.10$), and not at all where their seeds overlap; the paper's single figures can do neither.
#
# **What the committed seeds say**, in short, generated from the same statistics as the sentences above (each pair
# on each of the four measures: every seed of one above every seed of the other, overlapping, or all equal):

# %%
MEASURES = ("total_reward", "success_rate", "final_return", "final_success_rate")


def placing(a, b) -> str:
    """'above', 'below', 'tie' or 'overlap': where learner a's seeds lie against b's."""
    if set(a.returns) == set(b.returns) and len(set(a.returns)) == 1:
        return "tie"
    return "above" if a.worst > b.best else "below" if a.best < b.worst else "overlap"


if any(statistics[field][label] is None for field in MEASURES for label in LEARNERS):
    print("not every learner has complete seeds yet: no summary is drawn")
else:
    for a, b in (("SAC", "TD3"), ("SAC", "DDPG"), ("TD3", "DDPG")):
        where = {field: placing(statistics[field][a], statistics[field][b]) for field in MEASURES}
        counts = {kind: [OUTCOME_FIELDS[f] for f, w in where.items() if w == kind]
                  for kind in ("above", "below", "overlap", "tie")}
        parts = [f"every {a} seed above every {b} seed on {len(counts['above'])} of 4 measures" if counts["above"] else "",
                 f"every {a} seed below every {b} seed on {', '.join(counts['below'])}" if counts["below"] else "",
                 f"seeds overlapping on {', '.join(counts['overlap'])}" if counts["overlap"] else "",
                 f"all seeds equal on {', '.join(counts['tie'])}" if counts["tie"] else ""]
        print(f"{a} against {b}: " + "; ".join(part for part in parts if part))
    episodes = statistics["episodes"]
    print("training episodes within the budget (IQM): " +
          ", ".join(f"{label} {episodes[label].iqm:,.0f}" for label in sorted(LEARNERS, key=lambda l: episodes[l].iqm)) +
          " (a budget of steps: more episodes are shorter ones, and one shorter than Tf ended in a fall)")

# %% [markdown]
# ## Exercises
#
# `exercises/ch08_biped_walker.py` has three functions to write; grade them with
#
# ```
# softac grade ch08
# ```
#
# 1. `biped_reward(v_x, p_y, p_z, Ts_over_Tf, tau)`: eq. (biped-reward) for one step. The grader replays
#    random-action episodes of `softac/Biped-v0` and compares with its reward, then tries values of $T_s/T_f$ other
#    than the environment's. Mind the units of $\tau$, which terms are squared, and what the survival bonus is
#    worth per step.
# 2. `success_rate(successes)`: eq. (success-rate) over a list of episodes' outcomes, a percentage; no episodes at all
#    is an error (a `ValueError`), not a rate.
# 3. `terminated(torso_height, p_y, roll, pitch, yaw)`: the paper's five termination conditions with their
#    thresholds, compared with the environment's own decisions on replayed episodes and probed on and next to each
#    bound (which are inclusive, which strict, and in which unit the angles are).
