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
# # Chapter 11. The claw: turning a valve, from its angle and from pixels
#
# A three-finger hand with nine position-controlled joints turns a valve until its red spoke points one way. This
# chapter builds that task, trains SAC on it with the valve's angle given, and then takes the angle away: the policy
# must read it from small camera frames, as the real hand did.
#
# ## The real task
#
# The sources' second robot was a D'Claw (chapter 7's blog post; the first was the Minitaur). It has three fingers of
# three Dynamixel servos each, every servo taking a target angle for its own controller. It learned to turn a valve so
# that a coloured peg faced one way. The valve started at a random angle each episode. A motor under the valve
# measured the angle for the reward, but the policy never saw it: it saw raw RGB images. SAC learned the task in
# **20 hours** from images, and in **3 hours** when the valve's angle was an observation (the BAIR blog, 2018, and
# the paper behind it, Haarnoja et al. 2018b). Earlier work with PPO had needed 7.4 hours without images (Zhu et al.
# 2019).
#
# We do not reproduce those hours. We have no hand, and the post gives neither its reward nor its network. What we
# keep is the shape of the question: the same task and the same learner, once with the angle and once from pixels, at
# equal robot time. Only the input and the encoder that reads it differ.

# %%
import math
import time

import matplotlib.pyplot as plt
import mujoco
import numpy as np
import torch
from IPython.display import Markdown, display
from matplotlib.ticker import FuncFormatter

from softac import quick_mode
from softac.buffer import Batch
from softac.envs import CLAW_ID, CLAW_PIXELS_ID, CLAW_REPEAT2_ID, PENDULUM_PIXELS_ID, claw, make_env
from softac.lab.results import column_by_seed, experiment_state
from softac.lab.runs import ROOT, load_plan
from softac.lab.show import source
from softac.lab.stats import read_hypothesis
from softac.pixels import PixelReplayBuffer, PixelSAC, PixelSACConfig, PixelTrainer, shift_images

from softac.plotting import legend_or_pending, plot_learning_curves

QUICK = quick_mode()
THOUSANDS = FuncFormatter(lambda x, _: f"{x / 1000:g}k")
env = make_env(CLAW_ID)
base = env.unwrapped
period = base.dt
print(f"{CLAW_ID}: {period * 1000:g} ms a step ({1 / period:g} Hz), {env.spec.max_episode_steps} steps an episode "
      f"({env.spec.max_episode_steps * period:g} s); observation {env.observation_space.shape}, action "
      f"{env.action_space.shape} in [-1, 1]")
pixel_env = make_env(CLAW_PIXELS_ID)
pixel_base = pixel_env.unwrapped
print(f"{CLAW_PIXELS_ID}: {pixel_env.spec.max_episode_steps} actions an episode, each held "
      f"{pixel_base.action_repeat} steps; observation {dict((k, v.shape) for k, v in pixel_env.observation_space.items())}")
repeat_env = make_env(CLAW_REPEAT2_ID)  # the state arm: the angle observed, each action held as the pixel task holds it
print(f"{CLAW_REPEAT2_ID}: {repeat_env.spec.max_episode_steps} actions an episode, each held "
      f"{repeat_env.unwrapped.action_repeat} steps; observation {repeat_env.observation_space.shape}")
assert math.isclose(period, 0.1) and env.spec.max_episode_steps * period == 4.0
assert pixel_env.spec.max_episode_steps * pixel_base.action_repeat == env.spec.max_episode_steps
assert repeat_env.unwrapped.action_repeat == pixel_base.action_repeat
assert repeat_env.spec.max_episode_steps == pixel_env.spec.max_episode_steps

# %% [markdown]
# ## The claw
#
# Our hand is built from boxes and capsules, sized from the published D'Claw (ROBEL, Ahn et al. 2019). Each finger
# has a sideways joint at its base and two joints that bend it in and out. Each joint is a position servo: the action
# sets its target angle, and a stiffness of 2 N m/rad pulls it there. Under the fingers sits a valve with three
# spokes; the red one marks angle 0. The valve turns freely on its post, damped a little.
#
# The control period is 0.1 s (10 Hz), forty physics steps of 2.5 ms, and an episode lasts 4 s. Those are ROBEL's
# numbers for its turning tasks. There is no terminal state: a valve does not fall over. Every episode ends on time,
# and SAC bootstraps through that end (chapter 4).

# %%
fig, axes = plt.subplots(1, 3, figsize=(10, 3.4))
pixel_obs, _ = pixel_env.reset(seed=5)  # the valve starts 1.9 rad from the goal
axes[0].imshow(claw.snapshot(pixel_base, "side", 240))
axes[0].set_title("the hand and the valve (side camera)")
axes[1].imshow(pixel_obs["pixels"][-3:].transpose(1, 2, 0), interpolation="nearest")  # the newest frame
axes[1].set_title(f"what the policy sees ({pixel_base.image_size} x {pixel_base.image_size})")
valve = pixel_base.model.joint("valve").qposadr[0]
start_angle = float(pixel_base.data.qpos[valve])
pixel_base.data.qpos[valve] = claw.TARGET_ANGLE  # the goal, for the picture only
mujoco.mj_forward(pixel_base.model, pixel_base.data)
axes[2].imshow(claw.snapshot(pixel_base, "valve", 240))
axes[2].set_title("the goal: the valve at angle 0 (240 x 240)")
pixel_base.data.qpos[valve] = start_angle
mujoco.mj_forward(pixel_base.model, pixel_base.data)
for ax in axes:
    ax.axis("off")
plt.tight_layout()
plt.show()

# %% [markdown]
# **Figure 11.1.** The claw from the side (left), and the frame the pixel policy gets from the camera in front of the
# valve (middle, 48 x 48, enlarged). Right: the same camera at 240 x 240, with the valve turned to the goal, angle 0,
# where the red spoke, the "peg", points at the camera. Little of the fingers enters the frame; the valve fills it.
#
# ## The reward
#
# We follow ROBEL's DClawTurn reward, term by term. Let $e$ be the angle error, the target minus the valve's angle,
# wrapped into $[-\pi, \pi)$. Let $q$ be the nine joint angles and $q_{\text{reset}}$ ROBEL's reset pose, 0, $-\pi/3$
# and $\pi/3$ on each finger. Let $v_i = \dot q_i\,[\,|\dot q_i| \ge 0.5\,]$ keep only the fast joint speeds, where
# $[\cdot]$ is 1 when its condition holds and 0 otherwise. Then each control period pays
#
# $$ \begin{aligned} r &= -5\,|e| \;-\; \lVert q - q_{\text{reset}} \rVert \;-\; \lVert v \rVert \\
#   &\quad {}+ 10\,[\,|e| < 0.25\,] \\
#   &\quad {}+ 50\,[\,|e| < 0.1\,]. \end{aligned} \tag{claw-reward} $$
#
# The first term pulls the valve round. The second keeps the hand near its pose, and the third penalises only the
# joint speeds above 0.5 rad/s. The two bonuses pay for being close and for being there. An episode **succeeds** if
# $|e| < 0.1$ rad at its end, ROBEL's threshold.
#
# Where we depart from ROBEL: the target is fixed at angle 0 and the start is uniform on the whole circle, as in the
# blog's task. ROBEL's fixed task turns from 0 to $\pi$, and its random one starts within 60 degrees.

# %%
source(claw.claw_reward_terms)

# %% [markdown]
# A hand check. Put the valve 0.05 rad from the target, move two joints by 0.3 and 0.4 rad from the reset pose, and
# let two joints move at 0.6 and $-0.8$ rad/s (the others below 0.5). By hand: $-5 \times 0.05 = -0.25$; the pose
# term is $-\sqrt{0.3^2 + 0.4^2} = -0.5$; the speed term is $-\sqrt{0.6^2 + 0.8^2} = -1$; both bonuses pay, 60.
# The sum is 58.25.

# %%
q = claw.RESET_POSE + np.array([0.3, 0, 0, 0, 0.4, 0, 0, 0, 0])
speeds = np.array([0.2, -0.49, 0.6, 0, 0, -0.8, 0, 0, 0])
terms = claw.claw_reward_terms(0.05, q, speeds)
print({k: round(v, 6) for k, v in terms.items()}, "sum", round(sum(terms.values()), 6))
assert math.isclose(sum(terms.values()), 58.25, abs_tol=1e-9)

# %% [markdown]
# What does doing nothing earn? With the hand held at its reset pose, the valve stays where it started. The error is
# then uniform on the circle, and success needs it within 0.1 rad: a chance of $0.2 / 2\pi \approx 3.2\%$. It
# earns a median return of about $-310$. No episode can earn more than $40 \times 60 = 2{,}400$.

# %%
hold = base.action_for(claw.RESET_POSE)  # the reset pose as an action
idle_returns, idle_successes, valve_moved = [], [], 0.0
for seed in range(20 if QUICK else 300):
    _, info = env.reset(seed=seed)
    start, total = info["valve_angle"], 0.0
    for _ in range(claw.EPISODE_STEPS):
        _, reward, _, truncated, info = env.step(hold)
        total += reward
        valve_moved = max(valve_moved, abs(claw.wrap_angle(info["valve_angle"] - start)))
    idle_returns.append(total)
    idle_successes.append(info["success"])
print(f"holding still over {len(idle_returns)} starts: return median {np.median(idle_returns):.0f} (from "
      f"{min(idle_returns):.0f} to {max(idle_returns):.0f}), success {100 * np.mean(idle_successes):.1f}%; "
      f"the valve moved at most {valve_moved:.2g} rad")
assert valve_moved < 1e-3 and max(idle_returns) < 40 * 60
if not QUICK:  # 300 starts: the binomial's sd at 3.2% is 1.0 point, so a right environment lands within 3 sd
    assert abs(np.mean(idle_successes) - 0.2 / (2 * math.pi)) < 3 * 0.010
    assert -340 < np.median(idle_returns) < -280

# %% [markdown]
# ## What the policy sees
#
# **From state** the observation has 21 numbers, ROBEL's default: the nine joint angles, the valve's cosine and
# sine, the last action, and the error $e$.
#
# **From pixels** the valve's angle is gone. The policy gets the last three camera frames, stacked on the channel
# axis, and its own nine joint angles, as the real hand did. One frame cannot show which way the valve is turning;
# three can. Each action is held for two control periods, their rewards summed: an episode is 20 decisions at 5 Hz,
# and its return keeps its scale. DrQ-v2 (below) uses this repeat of 2 on every task. The state learner gets it too
# (`softac/ClawRepeat2-v0`).

# %%
obs, _ = pixel_env.reset(seed=4)
strip = [obs["pixels"]]
turning = np.full(9, -1.0)
turning[[1, 4, 7]] = 1.0  # bend every finger in: the tips reach the spokes and push
for _ in range(3):
    obs, *_ = pixel_env.step(turning)
    strip.append(obs["pixels"])
fig, axes = plt.subplots(4, 3, figsize=(5.4, 7.4))
for t, stack in enumerate(strip):
    for i in range(3):
        axes[t, i].imshow(stack[3 * i:3 * i + 3].transpose(1, 2, 0), interpolation="nearest")
        axes[t, i].set_title(f"observation {t}: " + ("frame t-2", "frame t-1", "frame t")[i], fontsize=8)
        axes[t, i].axis("off")
plt.tight_layout()
plt.show()
print("pixels", obs["pixels"].shape, obs["pixels"].dtype, "joints", obs["joints"].shape)
assert np.array_equal(strip[1][3:6], strip[0][6:9]) and np.array_equal(strip[2][:3], strip[1][3:6])

# %% [markdown]
# **Figure 11.2.** Four consecutive pixel observations while the fingers bend in, one a row, 0.2 s (one action)
# apart. Each holds three frames, oldest on the left; each new observation drops its oldest frame and adds one. The
# first observation of an episode repeats its single frame three times.
#
# ## Why pixels are hard
#
# From state, the critic gets the angle error as one number. From pixels it gets $3 \times 3 \times 48 \times 48 =
# 20{,}736$ bytes, and the angle is a pattern spread over a few hundred of them. Three problems follow.
#
# **Representation.** Something must turn images into a few numbers that the critic and the actor can use. We use a
# small convolutional encoder $f_\xi$: three 3x3 convolutions, then a head of a linear layer to 50 features, LayerNorm
# and tanh, as in SAC-AE (Yarats et al. 2019). Here the critic loss alone trains it. SAC-AE adds a reconstruction
# loss, CURL (Laskin et al. 2020) a contrastive one, and DrQ only augmentation. We take DrQ's answer: the critic loss
# plus random shifts. With none of these, pixel SAC reaches 216 in CURL's table, where state SAC reaches 774
# (Table 11.3).
#
# **The encoder's gradient path.** Which losses may move $\xi$? The critic loss should: it asks the features to
# predict value. The actor loss should not. It maximises $Q$, and if it could move the encoder it would bend the
# features towards whatever the critic rates highly, not towards what the image shows. So the actor reads the
# features with their gradient stopped, written $\operatorname{sg}(\cdot)$. The target is a label, so it carries no
# gradient either. We stop it at the encoder's output, head included: the actor cannot change the 50 features it
# reads. SAC-AE and DrQ stop it after the convolutions and give the actor its own head; DrQ-v2 gives each a head.
#
# **Overfitting.** A critic with 20,736 inputs and a few thousand transitions can memorise them. DrQ's fix is an
# augmentation that does not change what the image means: shift it by a few pixels (Kostrikov et al. 2020). A valve
# moved sideways still has the same angle, so the value must not change. Pad the image by $p$ pixels, repeating its
# edge, and crop it back at a random offset $(d_y, d_x)$, row first:
#
# $$ \begin{aligned} &\operatorname{aug}(o)[c, y, x] = \\
#    &\quad o\big[c,\; \operatorname{clip}(y + d_y - p), \\
#    &\qquad \operatorname{clip}(x + d_x - p)\big], \\
#    &d_y, d_x \sim \mathcal U\{0, \dots, 2p\}. \end{aligned} \tag{random-shift} $$
#
# Clip keeps an index inside the image, and $(p, p)$ is no shift. The observation and the next one get independent
# shifts, so the target too sees a moved image. Write $z = f_\xi(\operatorname{aug}(o))$ and
# $z' = \operatorname{sg} f_\xi(\operatorname{aug}(o'))$ for the features, joint angles appended. With $\phi$ the
# actor's parameters, as in chapter 4, SAC's losses read:
#
# $$ \begin{aligned} &J_Q(\theta, \xi) = \\
#    &\quad \mathbb{E}_{(o,a,r,o',d) \sim \mathcal D}\Big[\sum_j \tfrac12 \big(Q_{\theta_j}(z, a) \\
#    &\qquad\quad - \operatorname{sg}(y)\big)^2\Big], \\
#    &y = r + \gamma (1 - d)\big(\min_j Q_{\bar\theta_j}(z', a') \\
#    &\qquad {}- \alpha \log \pi_\phi(\tilde a' \mid z')\big), \end{aligned}
#    \tag{pixel-critic} $$
#
# $$ \begin{aligned} &J_\pi(\phi) = \\
#    &\quad \mathbb{E}_{o \sim \mathcal D,\, \varepsilon \sim \mathcal N(0, I)}\Big[\alpha \log \pi_\phi(\tilde a \mid \operatorname{sg} z) \\
#    &\qquad\quad - \min_j Q_{\theta_j}(\operatorname{sg} z, a)\Big], \\
#    &\tilde a = \tilde a_\phi(\varepsilon; \operatorname{sg} z),\quad a = c + h \odot \tilde a. \end{aligned} \tag{pixel-actor} $$
#
# Here $d$ is `terminated`, always 0 on the claw (truncation bootstraps); $\tilde a' \sim \pi_\phi(\cdot \mid z')$
# and $a' = c + h \odot \tilde a'$; $\bar\theta_j$ are the target critics. As in chapter 4, $\tilde a_\phi$ is the
# reparameterised draw in $(-1, 1)$, and $c$ and $h$ are the action box's centre and half-width. There is no target
# encoder (a slow copy for $z'$): as in DrQ-v2 (Yarats et al. 2021), $z'$ comes from the same encoder.
#
# ```
# Algorithm 11.1  SAC from pixels (softac.pixels.PixelSAC.update)
#   for each action (held for k = 2 control periods, the rewards summed):
#       hold a ~ pi(. | f(o), joints), uniform for the first 1,000 actions; stack the newest frame
#       store (o, joints, a, r, o', joints', d): frames as uint8, the rest as floats
#       after the first 1,000 actions (99k updates in a run of 100k, in both arms):
#         sample a batch; shift every image at random, o and o' independently         (eq. random-shift)
#         z = (f(aug o), joints) with gradient; z' = (f(aug o'), joints') without     (eq. pixel-critic)
#         critic step on J_Q: moves the critics and the encoder
#         actor step on J_pi with sg(z): moves the actor only                          (eq. pixel-actor)
#         temperature step; Polyak-average the target critics                          (chapter 4)
# ```

# %%
source(PixelSAC.update)

# %% [markdown]
# The critic loss is where the encoder's gradient is routed. It is SAC's own `critic_loss`, fed features instead of
# states:

# %%
source(PixelSAC.pixel_critic_loss)

# %% [markdown]
# A check that the routing holds, on a small agent and a claw batch. The critic loss reaches every encoder tensor and
# no actor tensor, and detaching its target by hand changes nothing. The policy loss on `features.detach()`, as in
# `update`, reaches no encoder tensor; without the detach it reaches all of them.

# %%
tiny = PixelSACConfig(hidden=(32, 32), conv_channels=8, feature_dim=8, batch_size=16)
agent = PixelSAC.for_env(pixel_env, tiny, seed=0)
buffer = PixelReplayBuffer(3, pixel_base.image_size, 9, 9, capacity=64)
obs, _ = pixel_env.reset(seed=0)
for _ in range(40):
    action = pixel_env.action_space.sample()
    next_obs, reward, terminated, truncated, _ = pixel_env.step(action)
    buffer.add(obs, action, reward, next_obs, terminated, truncated)
    obs = next_obs if not truncated else pixel_env.reset()[0]
batch = buffer.sample(16, torch.Generator().manual_seed(0))
alpha = agent.log_alpha.exp().detach()
kept = {}


def keep_target(next_features, batch, alpha, soft_q_target=agent.pixel_soft_q_target):
    kept["next_features"] = next_features  # the same target as PixelSAC's, kept for a look
    kept["y"] = soft_q_target(next_features, batch, alpha)
    return kept["y"]


agent.pixel_soft_q_target = keep_target
critic_loss, q, features = agent.pixel_critic_loss(batch, alpha)
encoder, actor = list(agent.encoder.parameters()), list(agent.actor.parameters())
grad = lambda loss, tensors: torch.autograd.grad(loss, tensors, retain_graph=True, allow_unused=True)
from_critic = grad(critic_loss, encoder)
sg_target_loss = 0.5 * (q - kept["y"].detach()).pow(2).mean(dim=1).sum()  # eq. (pixel-critic), sg(y) by hand
policy_loss, _ = agent.policy_loss(features.detach(), alpha)  # as PixelSAC.update calls it
undetached, _ = agent.policy_loss(features, alpha)  # the counterfactual: no stop-gradient
from_actor, from_undetached = grad(policy_loss, encoder), grad(undetached, encoder)
print(f"critic loss -> encoder: {sum(int((g != 0).sum()) for g in from_critic):,} of "
      f"{sum(p.numel() for p in encoder):,} weights have a gradient; critic loss -> actor: "
      f"{sum(g is not None for g in grad(critic_loss, actor))} of {len(actor)} tensors reached")
print(f"policy loss -> encoder: {sum(g is not None for g in from_actor)} of {len(encoder)} tensors reached; "
      f"without the detach: {sum(g is not None and bool(g.abs().sum() > 0) for g in from_undetached)}")
assert all(g.abs().sum() > 0 for g in from_critic) and all(g is None for g in grad(critic_loss, actor))
assert all(torch.allclose(g, h) for g, h in zip(from_critic, grad(sg_target_loss, encoder)))
assert not (kept["y"].requires_grad or kept["next_features"].requires_grad)
assert all(g is None for g in from_actor) and all(g is not None and g.abs().sum() > 0 for g in from_undetached)

# %% [markdown]
# The shift itself, shown from `softac`, and a hand check on a 4 x 4 image with $p = 1$. The offset is (row,
# column), and $(1, 1)$ would be no shift. A shift of $(0, 2)$ crops the padded image one row up and one column right
# of centre: the top row repeats, and the right column repeats. The code builds no padded copy. Output pixel
# $(y, x)$ is input pixel $(y + d_y - p,\ x + d_x - p)$, and a padded pixel outside the image is a copy of the
# nearest edge pixel, so clamping that index to the image gives the same crop. The hand check below tests exactly
# this.

# %%
source(shift_images)

# %%
image = torch.arange(16, dtype=torch.uint8).reshape(1, 1, 4, 4)
shifted = shift_images(image, 1, torch.tensor([[0, 2]]))
by_hand = torch.tensor([[1, 2, 3, 3], [1, 2, 3, 3], [5, 6, 7, 7], [9, 10, 11, 11]], dtype=torch.uint8)
print(image[0, 0].numpy(), "\n->\n", shifted[0, 0].numpy())
assert torch.equal(shifted[0, 0], by_hand)
assert torch.equal(shift_images(image, 1, torch.tensor([[1, 1]])), image)  # (p, p): no shift

# %% [markdown]
# ## Making pixels affordable
#
# A pixel learning step costs more than ten times a state one, and on a CPU a frame's cost is set by the scene, not
# by its pixels. Dressed as MuJoCo scenes usually are, with a
# shadow-casting light, a shadow map and multisampling, one frame of the claw cost about 215 ms, at 64 x 64 and at
# 240 x 240 alike. With no meshes, one headlight, no shadow map and no multisampling, it cost 6.3 ms at 64 x 64.
# Table 11.1 gives the measured figures.

# %%
import json

render = json.loads((ROOT / "book" / "results" / "claw_render.json").read_text())
lines = ["| what | ms a frame (or a step) | per second |", "|---|---|---|"]
lines += [f"| {name} | {ms:.1f} | {1000 / ms:.0f} |" for name, ms in render["ms"].items()]
display(Markdown("\n".join(lines)))
print(f"measured with {render['frames']} frames, load average {render['load_average']:.1f}, MuJoCo {render['mujoco']}")
assert render["ms"]["before: dressed scene, 64 x 64"] > 10 * render["ms"]["after: cheap scene, 64 x 64"]

# %% [markdown]
# **Table 11.1.** What a frame of the claw costs, before and after making the scene cheap
# (`benchmarks/claw_render.py`; the machine is in the notes). This cell measures the chapter's 48 x 48 here:

# %%
pixel_env.reset(seed=0)
frames = 10 if QUICK else 100
start = time.perf_counter()
for _ in range(frames):
    pixel_base.camera_frame()
frame_ms = 1000 * (time.perf_counter() - start) / frames
print(f"{pixel_base.image_size} x {pixel_base.image_size}: {frame_ms:.1f} ms a frame ({1000 / frame_ms:.0f} frames/s) "
      f"over {frames} frames")

# %% [markdown]
# The renderer is no longer the bottleneck; the update is. Two changes to how its memory is laid out and copied cut
# the update by about 30% and a whole learning step by about a quarter, without changing what it computes. First,
# the convolutions run on channels-last tensors. PyTorch's default layout, (B, C, H, W), stores each channel as a
# whole plane; channels-last stores each pixel's nine channel values side by side, which suits the CPU's convolution
# kernels (oneDNN's) better here. The frames change layout while still uint8 bytes, before the float copy. Second,
# the random shift gathers its crop straight from the uint8 frames with the clamped index above, instead of padding
# a float copy. Two smaller savings come with them: the ReLUs and the scaling to $[-0.5, 0.5]$ work in place. Table
# 11.2 gives the costs, both versions measured in one run.

# %%
update = json.loads((ROOT / "book" / "results" / "ch11_pixel_update.json").read_text())
rows = [("one update at batch 128", update["ms_update"]), ("one learning step on the claw", update["ms_learning_step"])]
ratio = {"one update at batch 128": update["paired_ratio"]["update"],
         "one learning step on the claw": update["paired_ratio"]["learning step"]}
lines = ["| CPU time at one thread | before (ms) | after (ms) | after / before, per round |", "|---|---|---|---|"]
lines += [f"| {what} | {ms['before']:.0f} | {ms['after']:.0f} | {ratio[what]:.2f} |" for what, ms in rows]
lines.append(f"| a state learning step on the claw | | {update['ms_state_claw_learning_step']:.1f} | |")
display(Markdown("\n".join(lines)))
pixel_over_state = update["ms_learning_step"]["after"] / update["ms_state_claw_learning_step"]
run_hours = 100_000 * update["ms_learning_step"]["after"] / 3.6e6
print(f"a pixel learning step costs {pixel_over_state:.1f} state ones; 100k of them are {run_hours:.1f} core-hours; "
      f"the two layouts' features differ by at most {update['feature_gap']:.0e}")
assert all(ms["after"] < ms["before"] for _, ms in rows) and update["feature_gap"] < 1e-4
assert 0.65 <= ratio["one update at batch 128"] <= 0.75 and 0.7 <= ratio["one learning step on the claw"] <= 0.8
assert pixel_over_state > 10 and 9 < 3 * run_hours < 12  # "about 10 core-hours" for three runs
spreads = [max(v) / min(v) for key in ("ms_update_rounds", "ms_learning_step_rounds") for v in update[key].values()]
assert all(1.5 < spread < 2.5 for spread in spreads)  # the notes' drift

# %% [markdown]
# **Table 11.2.** What the pixel update costs, before and after the layout change (`benchmarks/pixel_update.py`; the
# machine is in the notes). The milliseconds are medians over rounds; the ratio is the median of each round's after
# over its before. A learning step is one action: act, two periods of physics and a frame, store, sample a batch,
# and one update. Small images and strides of (2, 2, 1), not DrQ's (2, 1, 1, 1), keep the learning steps of three
# pixel runs at about 10 core-hours.
#
# **The replay buffer.** Storing each observation and next observation as stacks would keep every frame six times.
# `PixelReplayBuffer` keeps each frame once as uint8, except an episode's first frame, and a transition holds frame
# numbers. Consecutive observations share two of their three frames, so a transition adds one 6.9 KB frame.

# %%
frame_bytes = 3 * 48 * 48
naive_bytes = 2 * 3 * frame_bytes  # observation and next observation, three frames each
episodes = buffer.added // pixel_env.spec.max_episode_steps
per_episode = buffer.frames_written / episodes
print(f"one 48 x 48 frame: {frame_bytes:,} B; a transition stored as two stacks: {naive_bytes:,} B")
print(f"the buffer above: {buffer.frames_written} frames written for {buffer.added} transitions in {episodes} "
      f"episodes, {per_episode:g} an episode")
print("its first transitions, frame numbers (observation -> next):",
      [(buffer.obs_frames[i].tolist(), buffer.next_frames[i].tolist()) for i in range(3)])
run_frames = 5_000 * per_episode  # a full pixel run: 100k actions, 5,000 episodes
print(f"a full run: {run_frames:,.0f} frames, {run_frames * frame_bytes / 1e9:.3f} GB as frames; "
      f"{100_000 * naive_bytes / 1e9:.1f} GB as stacks")
assert buffer.frames_written == buffer.added + pixel_base.frame_stack * episodes  # one a transition, 3 at each start
assert round(run_frames) == 115_000 and round(run_frames * frame_bytes / 1e9, 2) == 0.79
assert round(100_000 * naive_bytes / 1e9, 1) == 4.1
assert torch.equal(buffer.frames[0], buffer.frames[1]) and torch.equal(buffer.frames[1], buffer.frames[2])

# %% [markdown]
# Frames 0, 1 and 2 are one image, the episode's first frame written three times. A full run keeps 115k frames,
# 0.79 GB; stacks would take 4.1 GB.
#
# ## A quick pixel task
#
# Before the claw, a task where pixel SAC should work in minutes: Gymnasium's Pendulum-v1, seen only through 32 x 32
# frames that numpy draws (`softac/PendulumPixels-v0`). The dynamics and reward are Pendulum-v1's, and each action is
# held for two Pendulum steps, as on the claw. The observation is three stacked frames: no angle, no speed. Chapter
# 4's state SAC ended between $-131$ and $-166$ (median $-143$) at 15k Pendulum steps, 7.5k actions here.

# %%
pend = make_env(PENDULUM_PIXELS_ID)
pend_obs, _ = pend.reset(seed=0)
for _ in range(3):
    pend_obs, *_ = pend.step(np.array([2.0], np.float32))
fig, axes = plt.subplots(1, 3, figsize=(6, 2.2))
for i, ax in enumerate(axes):
    ax.imshow(pend_obs["pixels"][3 * i:3 * i + 3].transpose(1, 2, 0))
    ax.set_title(f"frame t-{2 - i}" if i < 2 else "frame t", fontsize=8)
    ax.axis("off")
plt.tight_layout()
plt.show()
chapter4 = load_plan(results_root=ROOT / "book" / "results").results("ch04-pendulum-15k")["Pendulum-v1"]
state_band = np.asarray(chapter4["returns"])[:, list(chapter4["steps"]).index(15_000)]
print(f"chapter 4's state SAC at 15k Pendulum steps, {len(state_band)} seeds: {np.round(state_band, 1)}")
assert (round(state_band.max()), round(state_band.min()), round(np.median(state_band))) == (-131, -166, -143)

# %% [markdown]
# **Figure 11.3.** One pixel observation of the pendulum: three frames of the rod, oldest on the left.
#
# A few steps of the pixel learner itself, tiny, show that the loop runs end to end.

# %%
trainer = PixelTrainer(PENDULUM_PIXELS_ID, seed=0, config=PixelSACConfig(hidden=(32, 32), conv_channels=8,
                                                                         feature_dim=8, batch_size=16, random_steps=20),
                       capacity=200)
for _ in range(40):
    trainer.step()
print(f"{trainer.step_count} steps, critic loss {float(trainer.stats['critic_loss']):.2f}, alpha "
      f"{float(trainer.stats['alpha']):.3f}")

# %% [markdown]
# The same learner trains from the command line, with `PixelSACConfig()`'s settings. `softac train` writes what it
# writes for any learner: `eval.csv`, the learning curve, and `checkpoint.pt`, which `softac evaluate` reads.
#
# ```
# softac train softac/PendulumPixels-v0 --algo sac-pixels --steps 20000
# ```

# %% [markdown]
# ## State against pixels
#
# The run plan trains SAC on the claw three times each way, 100k actions of 0.2 s a run (5,000 episodes, 5.6 hours of
# robot time): `ch11-claw-state` from state, on `softac/ClawRepeat2-v0`, and `ch11-claw-pixels` from pixels. Both
# use `PixelSACConfig()`'s settings; only the input and the encoder differ. The pendulum runs are
# `ch11-pendulum-pixels`. Holding still earns a median return of about $-310$; no episode can earn more than 2,400.
# The real hand needed about seven times longer from images. Pixels near state here would say this valve is easier to
# see. Far below would say that 5.6 hours is too short for this pixel learner; its budget, encoder and settings are
# not separated here.

# %%
plan = load_plan()
EXPERIMENTS = {"from state": ("ch11-claw-state", CLAW_REPEAT2_ID, 0.2),
               "from pixels": ("ch11-claw-pixels", CLAW_PIXELS_ID, 0.2)}
states = {label: experiment_state(plan, name) for label, (name, _, _) in EXPERIMENTS.items()}
states["pendulum from pixels"] = experiment_state(plan, "ch11-pendulum-pixels")
for label, state in states.items():
    print(f"{label}: {state.note()}")

# %%
fig, axes = plt.subplots(1, 3, figsize=(13, 3.6))
drawn = []
for label, (name, env_id, seconds) in EXPERIMENTS.items():
    results = plan.results(name)
    if env_id in results:
        run = results[env_id]
        hours = np.asarray(run["steps"]) * seconds / 3600
        plot_learning_curves(axes[0], hours, run["returns"], label=f"{label}, {len(run['seeds'])} seeds")
        success = column_by_seed(plan.rows(name), "success_rate", env_id)
        if success is not None:
            plot_learning_curves(axes[1], np.asarray(success["steps"]) * seconds / 3600, success["values"], label=label)
        drawn.append(label)
pendulum = plan.results("ch11-pendulum-pixels")
if PENDULUM_PIXELS_ID in pendulum:
    run = pendulum[PENDULUM_PIXELS_ID]
    repeat = make_env(PENDULUM_PIXELS_ID).unwrapped.action_repeat  # Pendulum steps an action
    plot_learning_curves(axes[2], repeat * np.asarray(run["steps"]), run["returns"],
                         label=f"from pixels, {len(run['seeds'])} seeds")
    axes[2].axhspan(state_band.min(), state_band.max(), color="grey", alpha=0.2,
                    label="state SAC at 15k Pendulum steps (chapter 4)")
    drawn.append("pendulum")
axes[0].set(xlabel="robot time (hours)", ylabel="return (mean of 20 episodes)", title="the claw: evaluation return")
axes[1].set(xlabel="robot time (hours)", ylabel="success rate (%)", title="the claw: |e| < 0.1 at the end",
            ylim=(-5, 105))
axes[2].set(xlabel="Pendulum steps (2 an action)", ylabel="return (mean of 10 episodes)",
            title="the pendulum from pixels")
axes[2].xaxis.set_major_formatter(THOUSANDS)
for ax in axes:
    legend_or_pending(ax, bool(ax.lines))
plt.tight_layout()
plt.show()
print("plotted:", drawn or "none")

# %% [markdown]
# **Figure 11.4.** SAC on the claw from the run plan's published runs, against robot time: evaluation return (left)
# and the share of evaluation episodes that end within 0.1 rad (middle). Right: SAC from pixels on the pendulum,
# against Pendulum steps, beside the band of chapter 4's state runs. Until the runs are in, a panel says so.
#
# Table 11.3 sets each learner's final success rate beside the sources' hours and published pixel results. Only our
# two rows share their conditions; the others give the sources' scale, not a comparison with ours.

# %%
def final_success(name, env_id, step):
    success = column_by_seed(plan.rows(name), "success_rate", env_id)
    if success is None or step not in success["steps"]:
        return "not in yet"
    values = success["values"][:, list(success["steps"]).index(step)]
    values = values[np.isfinite(values)]
    return f"{np.median(values):.0f}% (from {values.min():.0f}% to {values.max():.0f}%), {len(values)} runs"


rows = [("SAC from state, ours (simulation)", "valve angle observed", "5.6 h (100k actions)",
         final_success("ch11-claw-state", CLAW_REPEAT2_ID, 100_000)),
        ("SAC from pixels, ours (simulation)", "3 x 48 x 48 RGB, joints", "5.6 h (100k actions)",
         final_success("ch11-claw-pixels", CLAW_PIXELS_ID, 100_000)),
        ("SAC from state, real D'Claw (blog)", "valve angle observed", "learned in 3 h", "not given as a rate"),
        ("SAC from pixels, real D'Claw (blog)", "raw RGB images", "learned in 20 h", "not given as a rate"),
        ("PPO, real D'Claw (Zhu et al. 2019)", "no images", "7.4 h", "not given as a rate"),
        ("DrQ-v2, DeepMind Control finger_turn_hard", "84 x 84 pixels, 10 seeds", "1M frames (500k actions)",
         "return 214 (of 1,000)"),
        ("DrQ-v2, DeepMind Control cheetah_run", "84 x 84 pixels, 10 seeds", "100k / 500k frames",
         "return 273 / 603"),
        ("CURL's table, six DeepMind Control tasks averaged", "state SAC / CURL / SAC-AE / pixel SAC",
         "100k environment steps", "774 / 560 / ~393 / 216"),
        ("the same", "the same", "500k environment steps", "902 / 846 / ~740 / 216")]
display(Markdown("| learner | sees | budget | result |\n|---|---|---|---|\n"
                 + "\n".join(f"| {a} | {b} | {c} | {d} |" for a, b, c, d in rows)))
for label, (name, env_id, _) in EXPERIMENTS.items():
    print(f"{label}: success rate at 5.6 h {final_success(name, env_id, 100_000)}")
reading = read_hypothesis(plan, "claw-state-above-pixels")
print(f"claw-state-above-pixels: {reading.seeds_in[0]} and {reading.seeds_in[1]} of {reading.seeds_declared} seeds "
      "in" + (f"; p = {reading.comparison.p:.3f}, decided: {reading.decided}" if reading.complete else ""))
assert reading.hypothesis.seeds_per_arm == 3 and reading.hypothesis.alternative == "greater"
assert reading.hypothesis.alpha == 0.05 and reading.hypothesis.step == 100_000
assert reading.hypothesis.measure == "success_rate"  # Table 11.3's column, which the prose below tests

# %% [markdown]
# **Table 11.3.** Our two learners at equal robot time, beside the sources' real-robot hours and published pixel
# results on the DeepMind Control Suite (DrQ-v2's repository curves, in frames, two a decision; CURL's Table 1,
# Laskin et al. 2020, in environment steps). Ours fill in as the queue publishes them.
#
# We declared one comparison before any run: state ends above pixels in success rate at 5.6 hours, three seeds a
# side, one-sided at 5%. Chapter 5's box ("What n seeds can tell you") calls it decided when $p \le 0.05$. Three a
# side get there only by complete separation, every state run above every pixel run: $p = 1/20$. A tie counts half,
# so a state run and a pixel run both at 100% cannot separate. The returns are descriptive.
#
# ## What we learned
#
# * **Pixels change the input, not the algorithm.** SAC from pixels is SAC's losses on features from an encoder, fed
#   three stacked frames (to show motion) with each action held two periods; the update is chapter 4's algorithm box
#   with one forward pass in front.
# * **The encoder belongs to the critic.** The critic loss trains it; the actor reads its features detached, and the
#   target carries no gradient (all three checked by autograd above).
# * **Random shifts are DrQ's cheap regulariser**: pad by repeating the edge, crop at a random offset, independently
#   for the observation and the next one, eq. (random-shift).
# * **State against pixels is declared before its runs**, with the learner matched: three seeds a side decide it only
#   if every state run ends above every pixel run.
# * **A pixel learning step costs more than ten times a state one**, once the scene is cheap; store each frame once (an
#   episode's first three times), as bytes.
#
# ## Exercises
#
# `exercises/ch11_claw_from_pixels.py` has two functions to write. Grade them with
#
# ```
# softac grade ch11
# ```
#
# 1. `shift_images(images, pad, shifts)`: eq. (random-shift) at given offsets. The grader compares it with a crop
#    computed pixel by pixel, for every offset and several pads, on uint8 and float images. Mind the border (repeat
#    the edge, do not wrap or fill with zeros) and which offset is the row.
# 2. `pixel_sac_losses(agent, batch, alpha)`: eqs. (pixel-critic) and (pixel-actor) with the gradients routed. The
#    grader checks both losses' values and where their gradients go: the critic loss into the critics and the encoder,
#    the policy loss into the actor only, and nothing through the target. Shift $o$ and $o'$ with `agent.augment`,
#    once each; truncated rows must bootstrap. The grader replays your offsets and fixes the policy's noise, so any
#    order passes.
#
# ## Reproducibility notes
#
# **The model.** `softac/envs/assets/claw_valve.xml` lists every dimension and its source in its header: ROBEL's
# Apache-2.0 D'Claw files (`dclaw/assets/chain3xh.xml`, `dependencies3xh.xml`, `dclaw_stations/assets/valve3.xml`),
# whose collision geoms give the link lengths, servo boxes, the valve's spokes and the servo stiffness. The geometry is
# ours, built from primitives; no ROBEL file is shipped. Fingers collide only with the valve. `softac/envs/claw.py`'s
# docstring gives the observation, eq. (claw-reward), success and the departures from ROBEL (a fixed target, a start
# on the whole circle, no observation noise). The camera `valve` looks down at the spokes from in front of the valve.
# The idle check's success rate at 300 starts must lie within 3 binomial sd (1.0 point each) of 3.2% on either side.
#
# **Rendering.** `benchmarks/claw_render.py` wrote `book/results/claw_render.json`: 50 frames per condition, MuJoCo's
# renderer through Mesa's software EGL, on this book's 2-core AMD EPYC at a load average of about 6 (the run queue and
# two other engineers at work). The "before" scene is our model with a spotlight that casts shadows, a 4096-texel
# shadow map and 4x multisampling; the "after" scene is the model as shipped. The environment renders in an EGL
# context of its own, so a process started without `MUJOCO_GL` still renders offscreen.
#
# **The update's cost.** `OMP_NUM_THREADS=1 python benchmarks/pixel_update.py --json
# book/results/ch11_pixel_update.json` (its defaults: 20 rounds of 5 updates and 5 learning steps per variant) ran on
# the same machine a minute after the run queue stopped, with nothing else running (load average 1.1 over the last
# minute). It measures CPU time at one thread. The variants are interleaved, in an order that alternates by round,
# after one untimed round each. "Before" is the straightforward version kept in the script: PyTorch's default layout,
# the bytes turned to floats first, the shift built by padding, nothing in place. The state step is
# `ch11-claw-state`'s settings with the fused update on `softac/ClawRepeat2-v0`. The learning steps run on a buffer
# of about 1,000 transitions, and an episode's reset falls inside some rounds. This machine's speed drifts from minute
# to minute: each variant's 20 rounds spread by a factor of 1.6 to 1.9, and single rounds' ratios run from 0.42 to
# 1.15 for the update and 0.59 to 0.96 for the learning step (the file keeps each round). So the table reports the median of the paired ratios, and the core-hours above
# count learning steps alone (evaluations and checkpoints add about 1% each).
#
# **The learners.** Pixels: `PixelSACConfig()`: batch 128, learning rate 3e-4, 256-wide actor and critics, 50
# features, 32 channels with strides (2, 2, 1), pad 4, initial temperature 0.1, critic Polyak factor 0.01, 1,000
# random actions, gamma 0.99 per 0.2 s decision, one update per decision, a 100k buffer. State: `SACConfig` with
# every one of those shared settings set to the same value (the plan's `config`), on `softac/ClawRepeat2-v0`, with
# the fused update (the same step up to rounding, chapter 4). The arms differ in the input and the encoder only. DrQ
# uses batch 512 and 1,024-wide networks; DrQ-v2 uses a learning rate of 1e-4. Ours are scaled to two CPU cores. The
# pixel step's cost (158 ms of CPU time at 48 x 48 with these strides, 142 ms with (2, 2, 2), at a load average of
# 9-15, before the layout change) was measured before the runs were declared. DrQ's action repeat varies by task;
# DrQ-v2 uses 2 on every task. Pad 4 is DrQ's for 84 px images, a shift of up to $\pm 5\%$ of the width. At 48 px it shifts by up to $\pm 8\%$;
# we kept it untuned.
#
# **The runs.** `book/runs.toml` declares `ch11-claw-state` (3 seeds x 100k actions on `softac/ClawRepeat2-v0`,
# ~0.8 core-hours at the measured 112 learning steps per CPU second), `ch11-claw-pixels` (3 x 100k actions, ~10
# core-hours at Table 11.2's cost) and `ch11-pendulum-pixels` (3 x 20k, ~1 core-hour at 50 ms a step). A first
# plan's state arm, `SACConfig()` on `softac/Claw-v0` for 200k steps, differed from the pixel arm in batch, tau,
# initial alpha, random actions, update count and the discount's horizon; it was replaced before any ch11 run
# trained. Evaluation: 20 deterministic episodes
# every 5k actions for both claw arms; 10 episodes every 2k actions for the pendulum. The hypothesis
# `claw-state-above-pixels` was declared before any ch11 run: one-sided, success rate at 100k actions (20
# episodes), seeds 0-2 a side, alpha 0.05. It was first declared on the return, since the plan had no success-rate
# measure; it moved to the success rate, the project lead's choice, when the plan gained one, still before any ch11
# run. A pixel run's checkpoint holds its frame buffer: a full 100k-transition buffer is 115k frames, 0.79 GB
# (23 frames an episode, measured above). Saving a 0.74 GB buffer took 7.7 s here, about 1% of the ~10 CPU minutes
# of training between two checkpoints; the process holds a 1.04 GB frame ring (`PixelReplayBuffer`'s 150,006 frame
# slots). At the time of writing none of these runs had finished; Figure 11.4 and Table 11.3 fill in as the queue
# publishes them.
#
# **Published numbers.** DrQ-v2's figures are from its repository's `curves/*.csv` (10 seeds; finger_turn_hard 214 at
# 1M frames; cheetah_run 273 at 100k and 603 at 500k), read from a copy we could not pin to a commit. CURL's are its
# Table 1 averaged over its six DMC tasks. The sources: Haarnoja et al., "Soft Actor Critic: Deep Reinforcement
# Learning with Real-World Robots", BAIR blog, 2018; Haarnoja et al. 2018b, "Soft Actor-Critic Algorithms and
# Applications", arXiv:1812.05905, whose abstract names the dexterous hand; Zhu et al. 2019, "Dexterous Manipulation
# with Deep Reinforcement Learning: Efficient, General, and Low-Cost", ICRA, the prior PPO work behind the blog's
# 7.4 hours.
