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
# # Chapter 12. The arm: pressing a peg home, and what feeling the force adds
#
# A seven-joint arm, driven by joint torques, pushes a square peg into a square hole with 1.5 mm to spare on each
# side. This chapter builds that task, shows what a wrist force sensor measures and why a policy might need it, and
# then asks whether SAC learns more when it can feel the contact.
#
# ## The real task
#
# The sources' third robot (chapter 7) was a 7-DoF Sawyer arm that learned to stack Lego blocks. Its policy saw the joint
# positions and velocities and the force at the end effector, and it sent a torque to each of the seven joints. The
# hard part, in the authors' words, was to align the studs before pressing down against the friction between them.
# SAC learned it in about 2 hours on the real robot (Haarnoja et al., "Soft Actor Critic: Deep Reinforcement Learning
# with Real-World Robots", BAIR blog, 2018).
#
# We do not reproduce that experiment. We have no Sawyer and no Lego, and the post gives neither the reward nor the
# control rate. What we build instead keeps the three things the post names: seven joints under torque control, a
# force reading at the wrist, and a fit tight enough that alignment decides success. An episode is 100 steps of
# 0.05 s (5 s). Our budget is about two-thirds of theirs in robot time: 100k steps at 20 Hz are 83 minutes of
# interaction, against their 2 hours.

# %%
import math
import os

os.environ.setdefault("MUJOCO_GL", "egl")  # MuJoCo renders offscreen through EGL: no display needed

import matplotlib.pyplot as plt
import mujoco
import numpy as np
from IPython.display import Markdown, display
from matplotlib.ticker import FuncFormatter
from scipy.stats import binomtest

from softac import quick_mode
from softac.baselines import load_policy
from softac.envs import ARM_EXACT_ID, ARM_ID, ARM_NO_FORCE_ID, arm, make_env
from softac.envs.arm import ArmPegEnv
from softac.lab.results import column_by_seed, experiment_state, exported_actors
from softac.lab.runs import load_plan
from softac.lab.show import source
from softac.lab.stats import markdown_table, read_hypothesis, verdict_rows
from softac.plotting import legend_or_pending, plot_learning_curves
from softac.robot.impedance import Insertion, impedance_action, support_point

QUICK = quick_mode()
THOUSANDS = FuncFormatter(lambda x, _: f"{x / 1000:g}k")
env = make_env(ARM_ID)
base = env.unwrapped
model = base.model
period = model.opt.timestep * base.frame_skip
print(f"{ARM_ID}: {period * 1000:g} ms a step ({1 / period:g} Hz), {env.spec.max_episode_steps} steps an episode "
      f"({env.spec.max_episode_steps * period:g} s); observation {env.observation_space.shape}, action "
      f"{env.action_space.shape} in [{env.action_space.low.min():g}, {env.action_space.high.max():g}]")
print(f"{ARM_NO_FORCE_ID}: observation {make_env(ARM_NO_FORCE_ID).observation_space.shape}")
assert math.isclose(period, arm.CONTROL_PERIOD) and env.spec.max_episode_steps == arm.MAX_EPISODE_STEPS
assert env.spec.max_episode_steps == 100 and math.isclose(period, 0.05)  # "100 steps of 0.05 s (5 s)"
assert math.isclose(100_000 * period / 60, 83.3, abs_tol=0.1)  # "100k steps at 20 Hz are 83 minutes"
assert 0.6 < 100_000 * period / 7200 < 0.73  # "about two-thirds of their 2 hours"

# %% [markdown]
# ## The arm
#
# The arm is a Franka Emika Panda, rebuilt from primitive shapes: its numbers are public, where Sawyer's are not. The
# link shapes are capsules of our own, so the inertias are approximate (the notes give the sources).
#
# A square peg, 20 mm wide, is bolted under a force/torque sensor at the flange. The hole is 23 mm wide and 30 mm
# deep, in a block that moves by up to 2 cm along each of x and y and turns by up to 0.3 rad on every reset. The arm
# starts at rest, the peg pointing down 6 cm above where the mouth would be if the block had not moved (0.45 m in
# front of the base). Each joint is jittered by up to 0.03 rad, so the tip starts 3.7 to 8.6 cm above the mouth and
# up to 4.5 cm off the hole's axis.

# %%
names = [model.joint(i).name for i in range(model.njnt)]
rows = [{"joint": name, "range (rad)": f"{model.jnt_range[i, 0]:.4f} to {model.jnt_range[i, 1]:.4f}",
         "torque per unit action (N m)": f"{model.actuator_gear[i, 0]:g}",
         "damping (N m s/rad)": f"{model.dof_damping[i]:g}"} for i, name in enumerate(names)]
display(Markdown(markdown_table(rows)))
assert list(model.actuator_gear[:, 0]) == [5.0] * 4 + [1.5] * 3  # Table 12.1: the large gear and the wrist's
viewer = ArmPegEnv(render_mode="rgb_array", width=480, height=360, camera_name="overview")
viewer.reset(seed=0)
frame = viewer.render()
close_up = ArmPegEnv(render_mode="rgb_array", width=480, height=360, camera_name="side")
close_up.reset(seed=0)
fig, axes = plt.subplots(1, 2, figsize=(10, 3.8))
for ax, image in zip(axes, (frame, close_up.render())):
    ax.imshow(image)
    ax.set(xticks=[], yticks=[])
plt.tight_layout()
plt.show()
assert frame.std() > 0
print(f"payload on the sensor: {base._payload_mass:.2f} kg; arm and payload: {model.body_subtreemass[1]:.2f} kg")
start_tips = []
for seed in range(200):  # where the tip starts, in the true hole's frame (mm)
    viewer.reset(seed=seed)
    start_tips.append(1000 * viewer.peg_pose_in(*viewer.hole_frame())[0])
start_tips = np.array(start_tips)
off_axis, height = np.hypot(start_tips[:, 0], start_tips[:, 1]), start_tips[:, 2]
print(f"start over 200 resets: tip {height.min():.0f} to {height.max():.0f} mm above the mouth, up to "
      f"{off_axis.max():.0f} mm off its axis")
assert 36.5 < height.min() < 37.5 and 85.5 < height.max() < 86.5 and 44.5 < off_axis.max() < 45.5  # the text's

# %% [markdown]
# **Table 12.1.** The seven joints: a large gear for the arm's four, a small one for the wrist's three, whose motors
# are smaller on Franka's arm too.
#
# **Figure 12.1.** The arm at the start of an episode (left) and the peg over its hole (right). The blue block has
# four walls around a 23 mm square hole; the peg is the orange bar under the dark sensor. At this scale the 1.5 mm
# clearance cannot be seen; Figure 12.2 draws it to scale.
#
# ### Torque control, beside position control
#
# Chapter 11's claw is position-controlled: its policy names a target angle $q^*$ for each joint, and a servo of
# stiffness $K_p = 2$ N m/rad closes the gap, slowed by its joints' damping $K_d = 0.1$ N m s/rad,
#
# $$ \tau = K_p\,(q^* - q) - K_d\,\dot q. \tag{position-control} $$
#
# This arm is torque-controlled. Its policy names the torques themselves. To them the robot's own controller adds
# $g(q)$, the torque that holds the links' and the payload's weight at the angles $q$, computed from the model
# (MuJoCo's `gravcomp`):
#
# $$ \tau = g(q) + G\,a, \qquad a \in [-1, 1]^7. \tag{torque-control} $$
#
# Here $G$ is a diagonal of gears: 5 N m per unit action on the four large joints, 1.5 N m on the wrist's three.
#
# The difference shows at contact. A stiff position servo that meets the table pushes in proportion to its error, so
# a millimetre of error can become a large force. Under torque control the gears bound the joint torques. The arm's
# Jacobian $J_p(q)$ turns joint speeds into the tip's velocity, $\dot x = J_p\dot q$, and through it bounded torques
# give a bounded steady push at the tip (eq. (impedance) below). That is why torque control suits contact: the policy
# chooses how hard to push. An impact is not bounded this way: its peak comes from the arm's momentum and the
# contact's stiffness, which is why an episode stops at 200 N (below).
# The price is that holding a pose is the policy's job. Gravity compensation takes care of the weight, and joint
# damping slows every motion, but nothing pulls the arm back to a target.
#
# **Check:** with zero torque the arm stays where it is for a whole second, to the last digit of its joint angles.

# %%
obs, _ = env.reset(seed=1)
still = base.data.qpos.copy()
for _ in range(20):
    env.step(np.zeros(7))
moved = np.abs(base.data.qpos - still).max()
print(f"largest joint motion in 1 s at zero torque: {moved:.1e} rad")
assert moved < 1e-9

# %% [markdown]
# ## What the wrist feels
#
# A *wrench* is a force and a torque stacked, six numbers, the torque taken about a stated point. The *flange* is the
# plate at the end of the arm where tools are bolted on. Ours carries the payload: a sensor and the peg under it,
# 0.4 kg. MuJoCo's `force` and `torque` sensors sit at the flange's centre. They report $w_{\text{sensor}}$, the
# wrench that the flange exerts on the payload, in the sensor's frame and about its centre.
#
# At rest, the wrenches of the flange, the contacts and the weight on the payload sum to zero:
# $w_{\text{sensor}} + w_{\text{contact}} + w_{\text{weight}} = 0$. In free air there is no contact, so the sensor
# reads the weight held up, $w_{\text{payload}} = -w_{\text{weight}}$: 3.92 N. That depends only on the orientation,
# so it is known at every step, and a real sensor is *tared* by subtracting it. The balance then gives the contact,
# its sign turned:
#
# $$ w_{\text{contact}} = -\big(w_{\text{sensor}} - w_{\text{payload}}\big). \tag{tare} $$
#
# The policy needs the wrench in the hole's frame, where "up the hole" and "across the hole" have fixed meanings.
# MuJoCo stores each frame's orientation as a rotation matrix $R$ whose columns are the frame's axes in world
# coordinates. A vector $v_s$ in the site's frame is $R_s v_s$ in the world, and $R_h^\top R_s v_s$ in the hole's
# frame. Force and torque turn alike:
#
# $$ f_h = R_h^\top R_s\, f_s, \qquad \tau_h = R_h^\top R_s\, \tau_s. \tag{wrench-in-hole} $$
#
# While the payload accelerates, the balance's force part is $m\,a$ instead of zero, so eq. (tare) returns the
# contact's force plus $-m\,a$. A policy that feels the wrench feels its own motion too.

# %%
source(ArmPegEnv, "def payload_wrench", "return -np.concatenate")

# %% [markdown]
# **Hand check.** In free air the raw force is the payload's weight, 0.4 × 9.81 = 3.924 N, and the tared wrench is zero.
# Pressed on the table and settled, the tared force equals the sum of MuJoCo's own contact forces on the peg, turned
# into the hole's frame. Under random torques, with no contact at all, the reading passes 1 N on some axis. Its
# upward push along the hole's axis reaches 0.86 N, more than the 0.5 N that Algorithm 12.1 below takes for the rim's.

# %%
raw = base.sensor_wrench()
print(f"free air: raw force {np.round(raw[:3], 4)} N (|f| = {np.linalg.norm(raw[:3]):.4f}), tared "
      f"{np.round(base.contact_wrench(), 12)}")
assert math.isclose(np.linalg.norm(raw[:3]), 0.4 * 9.81, rel_tol=1e-9) and np.allclose(base.contact_wrench(), 0, atol=1e-12)


def put_peg(env, tip_in_hole):
    """Put the arm at rest with the peg's tip at ``tip_in_hole`` (m, the true hole's frame), pointing down."""
    mouth, rotation = env.hole_frame()
    yaw = math.atan2(rotation[1, 0], rotation[0, 0])
    q = arm.peg_down_joint_angles(env.model, env.data, mouth + rotation @ np.asarray(tip_in_hole, float), yaw)
    env.set_state(q, np.zeros(env.model.nv))


def contacts_on_peg(env):
    """The sum of MuJoCo's contact forces on the peg's geoms (mj_contactForce), in the hole's frame."""
    peg, total, local = env.model.body("peg").id, np.zeros(3), np.zeros(6)
    for i in range(env.data.ncon):
        contact = env.data.contact[i]
        bodies = env.model.geom_bodyid[contact.geom]
        if peg in bodies:
            mujoco.mj_contactForce(env.model, env.data, i, local)  # contact frame, on geom[1] from geom[0]
            total += contact.frame.reshape(3, 3).T @ local[:3] * (1 if bodies[1] == peg else -1)
    return env.hole_frame()[1].T @ total


put_peg(base, [0.08, 0.0, -0.03 + 0.001])  # 1 mm above the table, beside the block
jac_pos = np.zeros((3, model.nv))
mujoco.mj_jacSite(model, base.data, jac_pos, None, model.site("peg_tip").id)
press = np.clip(jac_pos.T @ np.array([0.0, 0.0, -10.0]) / model.actuator_gear[:, 0], -1, 1)  # 10 N down
for _ in range(40):
    env.step(press)
by_contacts, by_sensor = contacts_on_peg(base), base.contact_wrench()[:3]
print(f"pressed and settled: contact forces {np.round(by_contacts, 3)} N, tared sensor {np.round(by_sensor, 3)} N")
assert by_contacts[2] > 5 and np.allclose(by_sensor, by_contacts, atol=0.01 * np.linalg.norm(by_contacts))
shake, free_air = np.random.default_rng(1), []
for seed in range(3):  # random torques; the steps with no contact anywhere
    env.reset(seed=seed)
    for _ in range(arm.MAX_EPISODE_STEPS):
        _, _, terminated, truncated, _ = env.step(shake.uniform(-1, 1, 7))
        if base.data.ncon == 0:
            free_air.append(base.contact_wrench()[:3])
        if terminated or truncated:
            break
free_air = np.array(free_air)
print(f"random torques, no contact: tared force up to {np.abs(free_air).max():.2f} N on an axis, upward push along "
      f"the hole's axis up to {free_air[:, 2].max():.2f} N ({len(free_air)} steps)")
assert np.abs(free_air).max() > 1.0  # "with no contact at all, the reading passes 1 N on some axis"
assert math.isclose(free_air[:, 2].max(), 0.86, abs_tol=0.01)  # "reaches 0.86 N, more than the 0.5 N"

# %% [markdown]
# ## Why a policy would need it
#
# The policy is told where the hole is, but not exactly. Its observation gives the peg's pose relative to a
# *perceived* hole, shifted from the true one by an error drawn on each reset. The error is uniform up to 4 mm along
# each of the hole's axes, the kind a camera's pose estimate leaves. That is more than the 1.5 mm of clearance, so a
# peg aimed at the perceived hole usually lands on the rim.
#
# On the rim, the joints and the tip's height say one thing: the peg has stopped. The wrench says more. The rim
# supports the part of the peg's end that lies over solid block, so the contact pushes off the peg's axis, on the side
# away from the hole. Where it pushes shows in the torque about the sensor. Work in the hole's frame, with the peg
# pointing straight down and its tip $L = 85$ mm below the sensor. A force $F$ at $r = (x, y, -L)$ from the sensor
# has the torque $\tau = r \times F$. Its first two components each hold one unknown,
#
# $$ \tau_x = y\,F_z + L\,F_y, \qquad \tau_y = -L\,F_x - x\,F_z, $$
#
# and solving each for it gives the point:
#
# $$ x = -\frac{\tau_y + L F_x}{F_z}, \qquad y = \frac{\tau_x - L F_y}{F_z}. \tag{support-point} $$
#
# This assumes the contact lies in the tip's plane, as on the rim. Many contact points act as one: summed over them,
# the same equations hold with $(x, y)$ their centre of pressure, each point weighted by its $F_z$. Hence the end
# face of 25 spheres of 1 mm radius: MuJoCo's box-on-box contact gave one or two points per wall, and no centre of
# pressure.
#
# **Hand check.** Rest the peg on the rim 4 mm off the hole's axis along $x$; pressed, it settles 3.5 mm off. Of the
# spheres, on a 4.5 mm grid from −9 to 9 mm, only the row 9 mm out lies past the wall's edge at 11.5 mm. So the
# support should be near $(9, 0)$ mm, and eq. (support-point) on the sensor's reading agrees with the centre of
# pressure of MuJoCo's contacts.

# %%
put_peg(base, [0.004, 0.0, 0.0005])  # 4 mm off the axis along x, 0.5 mm above the rim
for _ in range(30):  # press with the controller below: a goal 4 mm under the tip, the peg held pointing down
    mouth, hole = base.hole_frame()
    tip_now = base.peg_pose_in(mouth, hole)[0]
    base.step(impedance_action(base, mouth + hole @ np.array([0.004, 0.0, tip_now[2] - 0.004]),
                                **Insertion(use_force=True).gains))
mouth, hole = base.hole_frame()
tip_now = base.peg_pose_in(mouth, hole)[0]
lever = float(model.site("peg_tip").pos[2] - model.site("ft_sensor").pos[2])
by_torque = support_point(base.contact_wrench(), lever)
peg, local, points, pushes = model.body("peg").id, np.zeros(6), [], []
for i in range(base.data.ncon):  # MuJoCo's contact points on the peg and their push along the hole's axis
    contact = base.data.contact[i]
    bodies = model.geom_bodyid[contact.geom]
    if peg in bodies:
        mujoco.mj_contactForce(model, base.data, i, local)
        force = hole.T @ contact.frame.reshape(3, 3).T @ local[:3] * (1 if bodies[1] == peg else -1)
        points.append(hole.T @ (contact.pos - mouth) - tip_now)
        pushes.append(force[2])
points, pushes = np.array(points), np.array(pushes)
by_contacts = (points[:, :2] * pushes[:, None]).sum(0) / pushes.sum()
print(f"tip {np.round(1000 * tip_now[:2], 2)} mm off the axis; support point from the torque "
      f"{np.round(1000 * by_torque, 2)} mm, centre of pressure of {len(points)} contacts "
      f"{np.round(1000 * by_contacts, 2)} mm (both from the peg's axis)")
assert math.isclose(lever, 0.085) and abs(1000 * tip_now[0] - 3.5) < 0.1  # "L = 85 mm"; "settles 3.5 mm off"
assert abs(1000 * by_contacts[0] - 9) < 0.2 and abs(1000 * by_contacts[1]) < 0.5  # "near (9, 0) mm"
assert np.allclose(by_torque, by_contacts, atol=3e-4)  # the sensor agrees with MuJoCo's contacts, to 0.3 mm
spheres = [g for g in range(model.ngeom)
           if model.geom_bodyid[g] == peg and model.geom_type[g] == mujoco.mjtGeom.mjGEOM_SPHERE]  # the end face
face = np.array([hole.T @ (base.data.geom_xpos[g] - mouth) for g in spheres]) * 1000
fig, (side, below) = plt.subplots(1, 2, figsize=(10, 3.6))
for edge in (-1, 1):  # the block beside the hole: its walls 30 mm deep (side), all round the hole (below)
    side.add_patch(plt.Rectangle((11.5 * edge, -30), 18.5 * edge, 30, color="C0", alpha=0.35, lw=0))
    below.axvspan(11.5 * edge, 30 * edge, color="C0", alpha=0.35, lw=0)
    below.axhspan(11.5 * edge, 30 * edge, color="C0", alpha=0.35, lw=0)
for ax, (lo, hi) in ((side, (-32, 52)), (below, (-16, 16))):
    ax.axvline(0, color="grey", lw=0.6, ls="--")
    ax.set(xlim=(-20, 25), ylim=(lo, hi), aspect="equal")
tx, tz = 1000 * tip_now[0], 1000 * tip_now[2]
side.add_patch(plt.Rectangle((tx - 10, tz), 20, 60, color="C1", alpha=0.8))
side.annotate("", xy=(tx + 1000 * by_torque[0], tz), xytext=(tx + 1000 * by_torque[0], tz - 12),
              arrowprops=dict(arrowstyle="->", color="k", lw=1.5))
side.text(tx + 1000 * by_torque[0] + 1, tz - 14, "F at p", fontsize=8)
side.plot([tx, tx], [tz, tz + 40], ":", color="k", lw=0.8)  # the peg's axis
side.plot([tx - 1.5, tx - 1.5], [tz, tz + 40], color="C3", lw=0.8)  # where the controller will aim next
side.text(tx - 19, tz + 43, "the peg's axis (dotted), and a\n1.5 mm step away from p", fontsize=7, color="C3")
side.set(xlabel="x in the hole's frame (mm)", ylabel="height above the mouth (mm)",
         title="side view (sensor 85 mm above the tip)")
touching = np.array([np.min(np.linalg.norm(points + tip_now - f / 1000, axis=1)) < 0.0015 for f in face])
below.add_patch(plt.Rectangle((tx - 10, 1000 * tip_now[1] - 10), 20, 20, fill=False, color="C1"))
below.plot(face[~touching, 0], face[~touching, 1], "o", mfc="none", color="C1", ms=5, label="over the hole")
below.plot(face[touching, 0], face[touching, 1], "o", color="k", ms=5, label="on the rim")
below.plot(tx + 1000 * by_torque[0], 1000 * tip_now[1] + 1000 * by_torque[1], "x", color="C3", ms=9, label="p")
below.set(xlabel="x in the hole's frame (mm)", ylabel="y (mm)", title="the end face, seen from above")
below.legend(fontsize=7, loc="lower left")
plt.tight_layout()
plt.show()
assert touching.sum() == 5 and np.allclose(face[touching, 0] - tx, 9, atol=0.3)  # "only the row 9 mm out"

# %% [markdown]
# **Figure 12.2.** The hand check to scale, in the hole's frame: a side view (left; blue, the block's walls; dashed,
# the hole's axis) and the end face seen from above (right). Black dots are the spheres on the rim; $p$ is eq.
# (support-point) read from the sensor. The controller below steps its goal 1.5 mm the other way (the red line).
#
# A hand-written controller can use this. It moves the tip by Cartesian impedance control, a spring and damper in
# task space turned into joint torques by the Jacobian's transpose:
#
# $$ \begin{aligned} \tau &= J_p^\top\big(K\,(x^* - x) - D\,\dot x\big) \\
# &\quad {}+ J_r^\top\big(K_r\, e_R - D_r\, \omega\big). \end{aligned} \tag{impedance} $$
#
# Here $x$ is the tip's position and $x^*$ its goal. $J_p$ and $J_r$ are the tip's position and rotation Jacobians:
# $\dot x = J_p\,\dot q$, and the peg's angular velocity is $\omega = J_r\,\dot q$. $e_R$ is the rotation that would
# turn the peg to point down the hole, its side along the hole's $x$, written as its axis times the sine of its
# angle. The gains are $K = 300$ N/m, $D = 15$ N s/m, $K_r = 8$ N m/rad and $D_r = 0.2$ N m s/rad. The transposes
# come from virtual work: a tip force $F$ does work at the rate $F \cdot \dot x = (J_p^\top F) \cdot \dot q$, so the
# joint torques $J_p^\top F$ produce it. The action is $\tau$ divided by the gears, clipped to $[-1, 1]$.
#
# The peg *rests on the rim* when the contact pushes it up by more than 0.5 N while the tip is less than 2 mm below
# the mouth. One step's reading can be the payload's own $-m\,a$, so the controller waits for three in a row.
#
# ```
# Algorithm 12.1  Insertion by hand (softac.robot.impedance.Insertion)
#   goal <- the perceived hole's axis
#   repeat every step:
#       if the tip is within 0.5 mm of the goal's axis: start descending
#       if descending: aim the tip 4 mm below where it is, eq. (impedance)  (K * 4 mm = 1.2 N)
#       else: hold the tip 4 mm above the mouth, on the goal's axis
#       if feeling, and the peg has rested on the rim for 3 steps in a row:
#           p <- eq. (support-point)
#           if |p| > 0.1 mm:                         (supported off the axis)
#               goal <- goal - 1.5 mm * p / |p|      (step away from the support)
#               stop descending                      (lift, line up again, press again)
# ```

# %%
source(Insertion.act)
gains = Insertion(use_force=True).gains
assert gains == dict(stiffness=300.0, damping=15.0, rotation_stiffness=8.0, rotation_damping=0.2)  # the text's gains
assert math.isclose(gains["stiffness"] * 0.004, 1.2)  # "K * 4 mm = 1.2 N"

# %% [markdown]
# ### Experiment 1: what feeling the contact is worth to a hand-written controller
#
# **Claim:** with the hole seen exactly, the blind controller seats the peg in every episode. With the 4 mm error,
# the controller that feels the contact seats it in more episodes than the blind one, from the same starts. The test
# counts the starts where only one of the two succeeds: an exact sign test at 5%, in the claimed direction.

# %%
def run_episode(env, act, seed):
    """One episode from reset(seed), ``act(env, obs)`` choosing each action: the tip's depth below the true mouth
    (mm), the contact's force along the hole's axis (N) and whether anything touches, at every step, and whether it
    succeeded."""
    obs, _ = env.reset(seed=seed)
    depth, push, touching, info = [], [], [], {}
    for _ in range(arm.MAX_EPISODE_STEPS):
        obs, _, terminated, truncated, info = env.step(act(env, obs))
        depth.append(1000 * info["tip_depth"])
        push.append(env.contact_wrench()[2])
        touching.append(env.data.ncon > 0)  # only the peg makes contacts
        if terminated or truncated:
            break
    return {"depth": np.array(depth), "push": np.array(push), "touching": np.array(touching), "success": info["success"]}


def controller(use_force):
    c = Insertion(use_force=use_force)

    def act(env, obs):
        if env._steps == 0:  # a new episode
            c.reset()
        return c.act(env)
    return act


episodes = 6 if QUICK else 60
starts = range(5000, 5000 + episodes)
exact, noisy = ArmPegEnv(hole_noise=0.0), ArmPegEnv(hole_noise=arm.HOLE_NOISE)
outcomes = {"blind, hole seen exactly": [run_episode(exact, controller(False), s) for s in starts],
            "blind, 4 mm error": [run_episode(noisy, controller(False), s) for s in starts],
            "feeling, 4 mm error": [run_episode(noisy, controller(True), s) for s in starts]}
for label, runs in outcomes.items():
    print(f"{label:26s} seated in {sum(r['success'] for r in runs)} of {len(runs)} episodes")
assert all(r["success"] for r in outcomes["blind, hole seen exactly"])
blind = [r["success"] for r in outcomes["blind, 4 mm error"]]
feeling = [r["success"] for r in outcomes["feeling, 4 mm error"]]
only_feeling = sum(f and not b for f, b in zip(feeling, blind))
only_blind = sum(b and not f for f, b in zip(feeling, blind))
sign_p = binomtest(only_feeling, only_feeling + only_blind, 0.5, alternative="greater").pvalue if only_feeling else 1.0
print(f"same starts: only feeling seated it in {only_feeling}, only blind in {only_blind}; one-sided sign test "
      f"p = {sign_p:.2g}")
final = [run["depth"][-1] for run, seated in zip(outcomes["blind, 4 mm error"], blind) if not seated]
on_rim = sum(abs(depth) < 1 for depth in final)  # stopped within 1 mm of the mouth's height
print(f"blind failures: {on_rim} end on the rim, {len(final) - on_rim} partway in (deepest "
      f"{max(final, default=0):.1f} mm)")
if not QUICK:
    assert sign_p < 0.05
    assert (sum(blind), sum(feeling)) == (18, 44)  # "from 44 of 60 starts, against 18" (What we learned)
    assert sum(blind) < episodes / 2
    assert on_rim > episodes / 2  # "the blind controller rests on the rim in most episodes"

# %% [markdown]
# With the hole seen exactly, lining up and pressing is enough. With the error, the blind controller rests on the rim
# in most episodes. Reading the support point from the torque and stepping away from it finds the hole in many of
# those. Figure 12.3 shows one start where only the feeling controller seats the peg: the push the sensor feels
# along the hole's axis against the tip's depth.

# %%
pick = next(i for i, (b, f) in enumerate(zip(blind, feeling)) if f and not b) if only_feeling else 0
assert starts[pick] == 5000  # "Figure 12.3's start (5000, in both)" (Reproducibility notes)
shown = {label: outcomes[label][pick] for label in ("blind, 4 mm error", "feeling, 4 mm error")}
fig, axes = plt.subplots(1, 2, figsize=(11, 3.6))
styles = (dict(ms=7, mfc="none", zorder=3), dict(ms=3))  # the blind trace on top (left) and wider (right): visible
for (label, run), colour, style, width in zip(shown.items(), ("C1", "C2"), styles, (3, 1.2)):
    axes[0].plot(run["depth"], run["push"], "o-", color=colour, lw=0.8, **style,
                 label=f"{label}: {'seated' if run['success'] else 'not seated'}")
    axes[1].plot(np.arange(len(run["depth"])) * period, run["depth"], color=colour, lw=width, label=label)
axes[0].axvline(0, color="grey", lw=0.5)
axes[0].axvline(1000 * arm.SEAT_DEPTH, color="grey", lw=0.5, ls="--")
blind_run, feeling_run = shown.values()
notes = {"no contact: the payload's -m a": (blind_run["depth"][0], blind_run["push"][0]),
         "resting on the rim": (blind_run["depth"][-1], blind_run["push"][-1])}
if feeling_run["success"]:
    bottom = np.argmax(np.where(feeling_run["depth"] > 1000 * arm.SEAT_DEPTH, feeling_run["push"], -np.inf))
    notes["the hole's bottom"] = (feeling_run["depth"][bottom], feeling_run["push"][bottom])
for text, (x, y) in notes.items():
    right = x > 20  # labels near the hole's bottom go to the left of their point
    axes[0].annotate(text, (x, y), xytext=(x - 4 if right else x + 2, y + 0.6), fontsize=7,
                     ha="right" if right else "left", arrowprops=dict(arrowstyle="-", lw=0.5))
axes[0].set(xlabel="tip depth below the mouth (mm)", ylabel="contact push along the hole's axis (N)",
            title=f"force against depth, start {starts[pick]}")
axes[1].axhline(1000 * arm.SEAT_DEPTH, color="grey", lw=0.5, ls="--")
axes[1].set(xlabel="time (s)", ylabel="tip depth (mm, down)", title="depth over the episode")
axes[1].invert_yaxis()
for ax in axes:
    ax.legend(fontsize=7)
plt.tight_layout()
plt.show()
same = next((i for i, (x, y) in enumerate(zip(blind_run["depth"], feeling_run["depth"])) if x != y),
            len(blind_run["depth"]))  # the first step where the two controllers' episodes differ
print(f"start {starts[pick]}: the two alike for the first {same} steps; first step: depth "
      f"{blind_run['depth'][0]:.0f} mm, push {blind_run['push'][0]:.2f} N, touching: {blind_run['touching'][0]}; "
      f"blind's last push {blind_run['push'][-1]:.2f} N")
assert not blind_run["touching"][0] and 0.8 < blind_run["push"][0] < 1.3  # "about 1 N with nothing touching"
before = blind_run["push"][:np.argmax(blind_run["touching"])]
assert before.min() < 0  # "slightly negative as it slows"
if only_feeling:  # the figure's start: blind rests on the rim, feeling seats the peg
    assert blind_run["touching"][same - 1] and abs(blind_run["depth"][same - 1]) < 1  # "alike until ... reads the rim"
    assert abs(blind_run["depth"][-1]) < 1 and abs(blind_run["push"][-1] - 1.2) < 0.1  # "piled at zero depth and 1.2 N"
    peak = np.argmax(blind_run["push"])
    assert blind_run["touching"][peak] and abs(blind_run["depth"][peak]) < 1  # "the spike at zero depth ... the rim"
    assert feeling_run["depth"][bottom] > 29 and feeling_run["push"][bottom] > 2  # "strikes the hole's bottom at 30 mm"

# %% [markdown]
# **Figure 12.3.** Both hand-written controllers from the first start where only the feeling one seats the peg.
# Left: the push along the hole's axis against the tip's depth (negative above the mouth; dashed, the seat at 25 mm).
# Right: the depth over time, deeper lower. The two act alike until the feeling one first reads the rim, so until
# then the green points sit inside the orange rings. Before any contact the push is the payload's $-m\,a$: about 1 N
# as the arm sets off, slightly negative as it slows. The spike at zero depth is the peg striking the rim, where the
# blind controller then rests at 1.2 N. The feeling one lifts, steps and presses again until the peg drops in and
# strikes the hole's bottom at 30 mm.
#
# ## The reward
#
# The reward pays three things, each between 0 and 1, all measured from the true hole:
#
# $$ r = \text{alignment} + \text{depth} + \text{seated}. \tag{peg-reward} $$
#
# *Alignment* is high when the peg is lined up over the hole, at any height. With $d$ the tip's distance from the
# hole's axis, $\psi$ the square's yaw error modulo a quarter turn, and $\theta$ the tilt between the peg's axis and
# the hole's,
#
# $$ \begin{aligned} \text{alignment} &= 1 - \tanh\Big(\frac{d}{1\ \text{cm}} \\
# &\qquad {}+ \frac{|\psi|}{0.2\ \text{rad}} \\
# &\qquad {}+ \frac{\theta}{0.2\ \text{rad}}\Big). \end{aligned} \tag{alignment} $$
#
# *Depth* measures progress down the hole's axis, from 0 at the nominal start height $h_0 = 6$ cm to 1 when seated:
# $\text{clip}\big((h_0 - z)/(h_0 + 25\ \text{mm}), 0, 1\big)$, with $z$ the tip's height above the mouth. At the
# mouth it is 60/85 = 0.71, so the last 0.29 is paid only inside the hole. The jittered starts begin between 0 and
# 0.27. *Seated* is 1 while the tip is over the hole and at least 25 mm below the mouth. *Over the hole* means within
# 2 mm of its axis along both the hole's $x$ and $y$, a square. Away from the hole $z$ counts only down to the mouth.
# There is no torque penalty; the gears and the damping keep the motions gentle.
#
# Measure a reward where it means something. Beside the block the table lies 30 mm below the mouth, as deep as a
# seated tip. A first version did not ask for the tip to be over the hole, and paid a tip resting there 2 a step,
# counted as seated.
#
# An episode ends early if the tip leaves the workspace (15 cm from the hole's axis, 20 cm above it), or if the contact
# force passes 200 N at any of the 25 physics substeps of 2 ms that make up a step, a real arm's safety stop. Every
# reward is at least 0, so ending early forfeits what the remaining steps would pay. Success is being seated at the end
# of the episode.

# %%
source(ArmPegEnv.reward_terms)

# %%
source(arm.alignment)

# %% [markdown]
# **Hand check.** Lined up at the nominal start height pays $1 + 0 + 0 = 1$ a step; seated pays 3. Five millimetres
# off the axis, lined up otherwise, alignment is $1 - \tanh(0.5) = 0.538$. Uniformly random torques earn much less,
# under half of that 1 a step, and most of their episodes end early by leaving the workspace.

# %%
down, along_x = np.array([0.0, 0.0, -1.0]), np.array([1.0, 0.0, 0.0])
assert arm.alignment([0, 0, arm.START_HEIGHT], down, along_x) == 1.0 and arm.depth_progress(arm.START_HEIGHT) == 0.0
assert math.isclose(arm.alignment([0.003, 0.004, 0.0], down, along_x), 1 - math.tanh(0.5))
start_depths = [arm.depth_progress(t[2] / 1000, arm.over_the_hole(t / 1000)) for t in start_tips]
print(f"depth term at the 200 starts: {min(start_depths):.2f} to {max(start_depths):.2f}")
assert min(start_depths) == 0.0 and 0.2 < max(start_depths) < 0.3  # "the jittered starts begin between 0 and 0.27"
assert round(arm.depth_progress(0.0), 2) == 0.71 and arm.depth_progress(-0.01, False) == arm.depth_progress(0.0)
assert base.frame_skip == 25 and math.isclose(model.opt.timestep, 0.002)  # "25 physics substeps of 2 ms"
put_peg(exact, [0.0, 0.0, -0.028])
_, seated_reward, *_ = exact.step(np.zeros(7))
print(f"seated: reward {seated_reward:.4f} a step")
assert math.isclose(seated_reward, 3.0, abs_tol=1e-3)
rng = np.random.default_rng(0)
random_returns, random_lengths, endings = [], [], {}
for seed in range(5 if QUICK else 50):
    env.reset(seed=seed)
    total = 0.0
    for step in range(arm.MAX_EPISODE_STEPS):
        _, reward, terminated, truncated, info = env.step(rng.uniform(-1, 1, 7))
        total += reward
        if terminated or truncated:
            break
    random_returns.append(total)
    random_lengths.append(step + 1)
    for reason in info["terminated_by"] or ("time limit",):
        endings[reason] = endings.get(reason, 0) + 1
print(f"random torques: return {np.mean(random_returns):.1f} on average ({np.sum(random_returns) / np.sum(random_lengths):.2f} "
      f"a step), episode length median {np.median(random_lengths):.0f} steps; ended by {endings}")
assert np.sum(random_returns) / np.sum(random_lengths) < 0.5  # "under half of that 1 a step"
assert np.mean(random_returns) < 0.3 * arm.MAX_EPISODE_STEPS  # "much less": under a third of hovering lined up
assert endings.get("left_workspace", 0) > len(random_returns) / 2  # "most of their episodes end early by leaving"

# %% [markdown]
# ## SAC with and without the force
#
# The experiment gives SAC the task twice, with chapter 4's `SACConfig()` unchanged. In `softac/ArmPeg-v0` the
# observation is the joints' angles and speeds (14 numbers), the tip's position and the peg's axis and side in the
# perceived hole's frame (9), and the tared wrench in the hole's frame (6): 29 numbers. `softac/ArmPeg-noforce-v0` is
# the same task without the wrench: 23 numbers. The tip is given in cm, and the wrench in units of 10 N and 1 N m,
# clipped at ±10 (a sensor's range of 100 N and 10 N m). Both see the hole with the 4 mm error. A third arm,
# `softac/ArmPeg-exact-v0`, sees the hole exactly and feels the force; it tells whether SAC seats the peg at all in
# this budget.
#
# ### What a memoryless policy can do with the force
#
# Algorithm 12.1 remembers: its goal moves with each reading of the rim, and it counts the steps spent resting there.
# SAC's policy maps one observation to one action, with no memory. The perception error is hidden state, drawn once
# per episode, while the reward comes from the true hole. Two episodes with the same observation (the pose relative
# to the perceived hole) but different errors look alike and are paid differently: the task is *partially
# observable*. On the rim the pose says that the peg has stopped; the wrench also says which way the hole lies, but
# only while the peg touches. Once it lifts, the wrench carries no contact, only the payload's $-m\,a$, and the
# policy has forgotten. So SAC can use the force only reactively: while in contact, move the way the wrench points,
# say by sliding off the supported side. Whether that earns a higher return is what the experiment asks.
#
# The run plan declared the comparison before any run (`arm-force-above-noforce`): ten runs of 100k steps a side,
# the deterministic evaluation return at 100k, and chapter 5's exact rank test, one-sided for the force. A higher
# return would show that the whole reading helps, contact and inertia together, not how a policy uses it.

# %%
plan = load_plan()
ARMS = {"with force": ("ch12-arm-force", ARM_ID), "without force": ("ch12-arm-noforce", ARM_NO_FORCE_ID),
        "hole seen exactly": ("ch12-arm-exact", ARM_EXACT_ID)}
states = {label: experiment_state(plan, name) for label, (name, _) in ARMS.items()}
for label, state in states.items():
    print(f"{label}: {state.note()}")
assert (arm.FORCE_UNIT, arm.TORQUE_UNIT, arm.WRENCH_CLIP) == (10.0, 1.0, 10.0)  # "units of 10 N and 1 N m, ... ±10"
obs, _ = env.reset(seed=3)
assert np.allclose(obs[arm.OBSERVATION_LAYOUT["tip"]], 100 * base.peg_pose_in(*base.perceived_hole_frame())[0])  # cm

# %% [markdown]
# ### Learning curves
#
# The deterministic evaluation (10 episodes every 5k steps) against environment steps: the mean over runs, with a band
# from the worst run to the best.

# %%
fig, axes = plt.subplots(1, 2, figsize=(11, 3.8))
drawn = []
for label, (name, env_id) in ARMS.items():
    results = plan.results(name)
    if env_id in results:
        run = results[env_id]
        plot_learning_curves(axes[0], run["steps"], run["returns"], label=f"{label}, {len(run['seeds'])} seeds")
        success = column_by_seed(plan.rows(name), "success_rate", env_id)
        if success is not None:
            plot_learning_curves(axes[1], success["steps"], success["values"], label=label)
        drawn.append(label)
axes[0].set(xlabel="environment step", ylabel="return (mean of 10 episodes)", title="evaluation return")
axes[1].set(xlabel="environment step", ylabel="success rate (%)", title="seated at the end", ylim=(-5, 105))
for ax in axes:
    ax.set_xlim(0, 100_000)
    ax.xaxis.set_major_formatter(THOUSANDS)
    legend_or_pending(ax, bool(drawn))
plt.tight_layout()
plt.show()
print("plotted:", drawn or "none")

# %% [markdown]
# **Figure 12.4.** SAC on the arm, from the run plan's published runs: evaluation return (left; at most 300, every
# step seated) and the share of evaluation episodes that end seated (right).
#
# ### The verdict
#
# Table 12.2 reads the declared comparison on the published runs. It stays pending until all twenty are in.

# %%
reading = read_hypothesis(plan, "arm-force-above-noforce")
state = "decided" if reading.complete and reading.decided else "complete, not decided" if reading.complete else "pending"
display(Markdown(f"Does SAC given the wrench earn a higher return at 100k than SAC without it? The ten-seed rank "
                 f"test is **{state}**.\n\n"
                 + markdown_table(verdict_rows([reading]))))
for label, (name, env_id) in ARMS.items():  # the success rate beside it: a description, not part of the test
    success = column_by_seed(plan.rows(name), "success_rate", env_id)
    final = [] if success is None else [v[-1] for v in success["values"] if success["steps"][-1] == 100_000
                                           and np.isfinite(v[-1])]
    print(f"{label}: success rate at 100k " + (f"{np.mean(final):.0f}% on average over {len(final)} runs (worst "
                                               f"{min(final):.0f}%, best {max(final):.0f}%)" if final else "not in yet"))
STATED = "pending"  # what this chapter's text says of its declared comparison
if reading.complete:
    print(f"note: arm-force-above-noforce has all its seeds (decided: {reading.decided}); the text's '{STATED}' is "
          "out of date")

# %% [markdown]
# **Table 12.2.** The declared comparison `arm-force-above-noforce`: seeds a side, each arm's median return at 100k,
# and, once every seed is in, the one-sided p of the rank test. The column "difference A − B" is the IQM difference
# with its 95% interval. It and the success rates below it describe; only the p tests.
#
# ### What the learned policies do when contact starts
#
# For one run of each arm (the lowest-numbered with an exported actor), one evaluation episode from the same start:
# the push along the hole's axis against the tip's depth, as in Figure 12.3.

# %%
actors = {label: exported_actors(plan, name) for label, (name, _) in ARMS.items()}
fig, ax = plt.subplots(figsize=(6, 3.6))
shown = []
for label, (name, env_id) in ARMS.items():
    found = sorted((seed, path) for (eid, seed), path in actors[label].items() if eid == env_id)
    if not found:
        continue
    seed, path = found[0]
    policy = load_policy(path)
    run = run_episode(make_env(env_id).unwrapped, lambda e, obs: policy.act(obs, deterministic=True), 7000)
    ax.plot(run["depth"], run["push"], ".-", lw=0.8, ms=3,
            label=f"{label}, seed {seed}: {'seated' if run['success'] else 'not seated'}")
    shown.append(label)
    print(f"{label}, seed {seed}: {len(run['depth'])} steps, deepest {run['depth'].max():.1f} mm, largest push "
          f"{run['push'].max():.1f} N, {'seated' if run['success'] else 'not seated'} at the end")
ax.axvline(1000 * arm.SEAT_DEPTH, color="grey", lw=0.5, ls="--")
ax.set(xlabel="tip depth below the mouth (mm)", ylabel="contact push along the hole's axis (N)")
if shown:
    ax.legend(fontsize=7)
else:
    ax.text(0.5, 0.5, "no exported actors committed yet", ha="center", transform=ax.transAxes)
    print("no exported actors committed yet")
plt.tight_layout()
plt.show()


def probe_return(policy, zero_wrench, seed):
    """One deterministic episode's return on softac/ArmPeg-v0, the wrench inputs zeroed if asked."""
    probe_env, wrench = make_env(ARM_ID), arm.OBSERVATION_LAYOUT["wrench"]
    obs, _ = probe_env.reset(seed=seed)
    total, done = 0.0, False
    while not done:
        if zero_wrench:
            obs = obs.copy()
            obs[wrench] = 0.0
        obs, reward, terminated, truncated, _ = probe_env.step(policy.act(obs, deterministic=True))
        total, done = total + reward, terminated or truncated
    return total


found = sorted((seed, path) for (eid, seed), path in actors["with force"].items() if eid == ARM_ID)
if found:  # a description of one run, not a test: does the with-force policy lean on the wrench?
    policy, probes = load_policy(found[0][1]), range(7000, 7003 if QUICK else 7010)
    given, zeroed = ([probe_return(policy, zero, s) for s in probes] for zero in (False, True))
    print(f"probe, with force, seed {found[0][0]}, {len(probes)} starts: return {np.mean(given):.1f} as trained, "
          f"{np.mean(zeroed):.1f} with the wrench inputs zeroed")

# %% [markdown]
# **Figure 12.5.** Force against depth for one episode of a learned policy of each arm, all from one start (reset
# 7000). Below it, a probe of one with-force run: its mean return over a few starts as trained and with its wrench
# inputs set to zero. A drop says that policy leans on the wrench; it is one run, a description.
#
# ## What we learned
#
# * **Torque control lets the policy choose how hard to push.** With gravity compensated, zero torque holds the arm
#   still (checked to $10^{-9}$ rad). The gears bound the steady push, through the Jacobian; an impact's peak is not
#   bounded, hence the 200 N stop.
# * **A wrist sensor reads the flange's push on the tool, not the contact.** Tare it for the payload's weight and turn
#   its sign, and at rest it matches MuJoCo's contact forces. While the peg accelerates it also holds the payload's
#   $-m\,a$, over 1 N with no contact at all. Rotate it into the hole's frame, eq. (wrench-in-hole).
# * **The torque says where the peg is supported, if the contact model lets it.** On the rim the support lies away
#   from the hole, eq. (support-point), a centre of pressure that box-on-box contact could not give. A hand-written
#   controller that steps away from it seated the peg from 44 of 60 starts, against 18 aiming blind at a hole seen
#   4 mm off (Experiment 1).
# * **A perception error makes the task partially observable.** A memoryless policy can use the contact's force only
#   while the peg touches. Whether the wrench raises SAC's return is the declared rank test's to say (Table 12.2, ten
#   runs a side).
# * **Measure a reward where it means something.** Depth below the mouth and seating count only over the hole, or a
#   tip beside the block looks seated. Every reward is at least 0, so ending early forfeits pay: termination acts as
#   a penalty.
#
# ## Exercises
#
# `exercises/ch12_arm_with_force.py` has three functions to write. Grade them with
#
# ```
# softac grade ch12
# ```
#
# 1. `wrench_in_hole_frame(force_site, torque_site, site_xmat, hole_xmat)`: eq. (wrench-in-hole) from MuJoCo's
#    sensor data and its stored rotation matrices: a rotation only, with no tare and no sign turned. The grader
#    replays the arm's episodes with contacts and tries frames tilted every way. Mind which matrix is transposed and
#    how nine numbers become a matrix.
# 2. `alignment(tip, axis, side)`: eq. (alignment). The grader tries a peg lined up high above the hole, sides turned
#    by quarter turns, yaws near 45 degrees and tilts. Mind that $d$ ignores the tip's height, the square's symmetry
#    and the units.
# 3. `support_point(wrench, lever)`: eq. (support-point). Friction pushes sideways, so $F_x$ and $F_y$ are not zero:
#    keep the $L F$ terms. With $|F_z| < 10^{-6}$ N there is no point to find: raise a `ValueError`.
#
# ## Reproducibility notes
#
# **The model.** `softac/envs/assets/arm_peg.xml` and `softac/envs/arm.py`'s docstring give every number and its
# source. The kinematics are Franka's elementary transform sequence (frankaemika.github.io, control parameters), as
# Haviland and Corke write it; joint ranges are Franka's; link masses are Gaz et al.'s (2019) identified values,
# rounded; a test checks the joints against Franka's published chain at random angles (`tests/test_arm.py`). Capsule
# shapes, damping (4 and 1 N m s/rad), armature, gears (5 and 1.5 N m, about a seventeenth and an eighth of Franka's
# rated 87 and 12 N m), the sensor, the peg and the hole are ours, and so is the end face of 25 spheres (why: under
# eq. (support-point)). The contacts have a 10 ms time constant; striking the table at 0.3 m/s peaks
# above the 200 N limit (`tests/test_arm.py`).
#
# **The sensor.** Beside the hand checks, `tests/test_arm.py` checks the tared wrench while the peg moves, against
# MuJoCo's contact forces and Newton's law for the payload's own inertia.
#
# **Experiment 1** runs live in full mode on 60 seeded starts (reset seeds 5000-5059) per condition, 6 in quick mode,
# which checks only the exact-hole claim and Figure 12.3's start (5000, in both). The sign test counts only the starts
# where exactly one controller succeeded. The controller's gains (300 N/m, 15 N s/m, 8 N m/rad, 0.2 N m s/rad) were
# tuned by hand on other seeds for a 20 Hz loop; the 1.5 mm search step and the 3-step settle were chosen once and not
# tuned on these starts.
#
# **The figures of the runs.** An arm with no published runs is absent from Figure 12.4, and a run still going is drawn
# as far as it has come, dashed beyond the step that every run has reached. Until the runs and their actors are
# published, Figures 12.4 and 12.5 say so in their panels.
#
# **The runs.** `book/runs.toml` declares `ch12-arm-force` and `ch12-arm-noforce` (ten seeds each) and
# `ch12-arm-exact` (three), all `SACConfig()`, 100k steps, evaluation every 5k steps over 10 episodes, actors
# exported, and the hypothesis `arm-force-above-noforce`, committed before any of their runs (commit 6ed9804). The
# environment changed twice after that and before any run started: the peg's end face became the 25 spheres (commit
# 2a0fdf1), and the seat and the depth term had to be over the hole (commit 5e98d87: a review found a tip resting on
# the table beside the block, 30 mm below the mouth, paid 2 a step and counted as seated). The probe under Figure
# 12.5 (the wrench inputs zeroed) was added after the declaration, as a description; it tests nothing. The cost was
# measured first with `benchmarks/arm_speed.py` (one thread, CPU time, HalfCheetah-v5 interleaved in the same run, a
# 2-core AMD EPYC shared with other work): a learning step on the arm took 1.10 times HalfCheetah-v5's (15.8 against 14.3 ms), so
# a run costs about 0.3-0.4 core-hours at the queue's committed HalfCheetah rate, 7-9 core-hours for the 23 runs.
# The queue's own guesses, printed above, can be higher: they price the runs partly at other algorithms' rates. At
# the time of writing none had run; Figures 12.4 and 12.5 and Table 12.2 fill in as the queue publishes them. The
# rank test is one-sided because the sources gave their robot the force, which names a direction to test; it does
# not show that the force helped.
#
# **What the text claims of the pending test.** `STATED` above records "pending"; the verdict cell prints a note when
# the reading completes, so that the text is revised then rather than silently contradicted.
