"""softac/Biped-v0: a 3-D biped that learns to walk along a straight line, after section 3.1 of the paper.

The paper is "A Trajectory Control for Bipedal Walking Robot Using Stochastic-Based Continuous Deep Reinforcement
Learning" (one of the sources this book builds on). It builds on "Castro's model"; its 29 observations, reward and
terminations are those of MathWorks' example "Train Biped Robot to Walk Using Reinforcement Learning Agents",
whose parameter file (github.com/mathworks/msra-walking-robot, ReinforcementLearning/robotParametersRL.m) sets the
agent sample time Ts = 0.025 s, the end time Tf = 10 s, a torque scale of 3 N m for actions in [-1, 1], and no
joint stiffness. Where the paper is silent we say so below and give our choice. Units: m, kg, s, rad, N. Frame: x
along the line, y to the robot's left, z up.

**The robot** (assets/biped.xml). From the paper: a torso 0.35 high, 0.2 long (x) and 0.24 wide (y); two legs, each
with a hip, a knee and an ankle joint; six torque actuators of -3..3 N m driven by actions normalised to [-1, 1]
(the motors' ``gear="3"`` maps an action a to the torque 3a N m, ``ctrlrange="-1 1"``); standing upright in the
neutral pose at 0 rad. Ours: all six joints turn about the lateral axis (they move the legs in the walking
direction; the paper calls them roll joints, in our frame they pitch). Signs: hip + = thigh forward (flexion),
knee + = flexion (0 is the straight leg, hyperextension is blocked), ankle + = toes up. Ranges: hip -0.5..1.6,
knee 0..2.3, ankle -0.8..0.6. Thigh and shin 0.2 m each, feet boxes 0.16 x 0.10 x 0.03 m with their fronts 0.1 m
ahead of the ankle, hips 0.16 m apart. Masses: torso 1.4 kg (a hollow shell with electronics), thigh 0.25, shin 0.2,
foot 0.1: 2.5 kg in all, a small servo-driven humanoid's weight for 3 N m joints. Joints: damping 0.1 N m s/rad
(gearbox friction), armature 0.005 kg m^2 (reflected rotor inertia), no stiffness. Only the feet, legs and torso
touching the floor plane make contacts (friction 0.9); the robot's parts never collide with each other. In the
neutral pose the soles are at z = 0 and the torso's centre of mass at ``STANDING_HEIGHT`` = 0.625 m.

**Control period** (our choice, MathWorks' value): Ts = 0.025 s, five 5 ms physics steps per action.
**Episode**: Tf = 10 s, i.e. ``MAX_EPISODE_STEPS`` = 400 actions; reaching Tf is a truncation (the robot has not
failed; a learner bootstraps), never a termination. The environment truncates itself at Tf, and the registered id
also has Gymnasium's TimeLimit at 400 steps.

**Observation**, eq. (8): o_t = [p, p_dot, phi, omega, theta_L, theta_L_dot, theta_R, theta_R_dot, a_{t-1}, F], in
that order (``OBSERVATION_LAYOUT`` names the slices):

* p = [p_y, p_z] (2): the torso's centre of mass, p_y its distance from the line y = 0, p_z its height minus
  the standing height (the paper: "normalized with respect to the robot center of mass"; we read it as measured
  from the standing height, in metres, unscaled; p_x is left out, as in the paper: the task looks the same
  everywhere along the line);
* p_dot = [v_x, v_y, v_z] (3): the torso's centre-of-mass velocity in the world frame;
* phi = [roll, pitch, yaw] (3): the torso's orientation as z-y-x Euler angles (R = Rz(yaw) Ry(pitch) Rx(roll));
  pitch > 0 leans forward, roll > 0 leans to the right;
* omega = [w_x, w_y, w_z] (3): the torso's angular velocity in the world frame ("at x-y-z axes", like p_dot);
* theta_L, theta_L_dot, theta_R, theta_R_dot (3 each): hip, knee, ankle angles and speeds, left then right;
* a_{t-1} (6): the action that produced this observation (the one passed to the ``step`` that returns it; zeros
  after a reset), in normalised units, in the actuator order left hip, knee, ankle, right hip, knee, ankle;
* F = [F_L, F_R] (2): the normal force between each foot and the floor, summed over its contacts, divided by the
  robot's weight (2.5 kg x 9.81 m/s^2), so standing on both feet gives about 0.5 each (the paper gives no unit).
  Everything is computed for the state after the step (``step`` calls ``mj_forward`` once more, so that F is not
  the force of the last 5 ms substep's start).

That is 2 + 3 + 3 + 3 + 4 x 3 + 6 + 2 = **31 values**. The paper says 29: that is eq. (8) without F, and
exactly MathWorks' list of 29 observations (which has no contact forces). We implement eq. (8) as written and keep
F: a reader who wants the paper's count can drop the last two values. The observation space is unbounded
(velocities have no physical bound), as in Gymnasium's own robots; its env checker warns about that, and only that.

**Reward**, eq. (9): r_t = v_x - 3 p_y^2 - 50 p_z^2 + 25 Ts/Tf - 0.02 sum_i (tau_{i,t-1})^2, with

* v_x = (x_t - x_{t-1}) / Ts, the torso's forward displacement over the control period (m/s); a sum of v_x Ts
  over an episode is then exactly the distance covered (an instantaneous velocity could be gamed by vibrating);
* p_y and p_z as in the observation, after the step (m);
* Ts/Tf = 0.025 / 10: the control period over the episode length, so 25 Ts/Tf = 0.0625 per step and 25 over a
  full episode, a survival bonus. The paper's nomenclature ("the environment of time during training") could also
  be read as the elapsed time, 25 t/Tf, but that would give about 5,000 per full episode, and the paper's totals
  rule it out if a successful episode lasts to Tf: SAC's 90% of 2,000 episodes would then bring 1,800 x 5,012, some
  9 million, against its total of 384,752.98 (about 192 per episode, the scale of the per-step constant); MathWorks
  defines Ts as the sample time and Tf as the final simulation time;
* tau_{i,t-1}: joint i's torque over the control period that ends at t, i.e. the action passed to this step, in
  **normalised units** (tau / 3 N m, in [-1, 1]), so the term is at most 0.02 x 6 = 0.12 per step. The paper says
  torque and gives no unit; in N m the term would reach 1.08 per step, and uniformly random actions would pay
  0.36 per step against a survival bonus of 0.0625, so that every step a policy acting at random survives would cost
  it more than the bonus pays (a gentle controller that only stands would still earn it). MathWorks' formula
  writes the term with u, its agent's action signal in [-1, 1] (scaled by 3 N m inside its model), as we do.

**Termination** (section 3.1), on the state after the step: the torso's centre of mass at or below 0.1 m
(``"torso_low"``), |p_y| > 1 m (``"off_line"``), |roll|, |pitch| or |yaw| > 0.7854 rad (``"roll"``, ``"pitch"``,
``"yaw"``). The paper writes p_y > 1 and phi > 0.7854 without absolute values; both sides fail the same way, so we
take them. For the height it writes p_z <= 0.1 and "the COM of the torso ... less than 0.1m": we take the height
itself (p_z as measured here is 0 when standing) and its <=. With a torso 0.2 m deep, the height bound fires only
with the torso flat on the floor, after the pitch bound. ``info["terminated_by"]`` lists the conditions that fired.

**Success** (the paper does not define it, only "the success rate of the robot to reach the goal", eq. (10)): an
episode succeeds when it reaches Tf without termination and the torso's centre of mass has covered at least
``success_distance`` = 2 m along x (a mean 0.2 m/s; standing for Tf covers about 0 m and does not succeed).
``info["success"]`` is on every step, True only on the last step of a successful episode; ``success_rate`` is
SR = SE / TE x 100 of eq. (10) over a list of episodes' outcomes.

**Initial state** (the paper: standing upright at 0 rad): the neutral pose with uniform noise of
``reset_noise_scale`` = 0.02 on the hip and ankle angles (rad), 0..0.02 on the knees (they cannot hyperextend),
and on every velocity (m/s, rad/s). At zero action the pose is an equilibrium that noise upsets: it stands for
62 steps (1.5 s) on average over 20 seeded episodes (seeds 0-19) before it tips over (one of them lasts Tf),
about 25 steps under uniformly random actions; a joint-space PD controller (8 N m/rad, 0.3 N m s/rad) holds it
up for Tf.

**Exact resume**: MuJoCo's state is captured by ``softac.checkpoint``; the rest, the step count (for Tf and the
success) and the previous action, by ``resume_state`` / ``load_resume_state``.
"""
from __future__ import annotations

import math
from pathlib import Path

import mujoco
import numpy as np
from gymnasium import spaces, utils
from gymnasium.envs.mujoco import MujocoEnv

MODEL_PATH = Path(__file__).with_name("assets") / "biped.xml"
FRAME_SKIP = 5  # physics steps (5 ms each, set in the model) per action
CONTROL_PERIOD = 0.025  # Ts, s
EPISODE_SECONDS = 10.0  # Tf, s
MAX_EPISODE_STEPS = 400  # Tf / Ts
MAX_TORQUE = 3.0  # N m, the motors' gear
STANDING_HEIGHT = 0.625  # the torso's centre of mass in the neutral pose, m
MIN_TORSO_HEIGHT = 0.1  # m
MAX_LATERAL_DISTANCE = 1.0  # m
MAX_TILT = 0.7854  # rad, the paper's number (pi/4 = 0.785398...)
SUCCESS_DISTANCE = 2.0  # m along x, within Tf

JOINTS = ("left_hip", "left_knee", "left_ankle", "right_hip", "right_knee", "right_ankle")
# eq. (8), in order: name -> slice of the observation vector
OBSERVATION_LAYOUT = {
    "p": slice(0, 2),  # p_y, p_z
    "p_dot": slice(2, 5),  # v_x, v_y, v_z
    "phi": slice(5, 8),  # roll, pitch, yaw
    "omega": slice(8, 11),  # w_x, w_y, w_z
    "theta_L": slice(11, 14),  # left hip, knee, ankle
    "theta_L_dot": slice(14, 17),
    "theta_R": slice(17, 20),  # right hip, knee, ankle
    "theta_R_dot": slice(20, 23),
    "a_prev": slice(23, 29),  # a_{t-1}, actuator order
    "F": slice(29, 31),  # F_L, F_R, in units of the robot's weight
}
OBSERVATION_SIZE = 31
TERMINATIONS = ("torso_low", "off_line", "roll", "pitch", "yaw")


def torso_euler(quat) -> tuple[float, float, float]:
    """(roll, pitch, yaw) of a unit quaternion (w, x, y, z): the z-y-x Euler angles, R = Rz(yaw) Ry(pitch) Rx(roll)."""
    w, x, y, z = (float(q) for q in quat)  # math on floats: a few microseconds per step, numpy's scalars cost 10x
    roll = math.atan2(2 * (w * x + y * z), 1 - 2 * (x * x + y * y))
    pitch = math.asin(min(1.0, max(-1.0, 2 * (w * y - z * x))))  # rounding can leave |sin| just above 1
    yaw = math.atan2(2 * (w * z + x * y), 1 - 2 * (y * y + z * z))
    return roll, pitch, yaw


def success_rate(successes) -> float:
    """SR = SE / TE x 100, eq. (10): the percentage of episodes (one bool each) that succeeded."""
    outcomes = list(successes)
    if not outcomes:
        raise ValueError("success_rate needs at least one episode (TE = 0)")
    for outcome in outcomes:
        if not isinstance(outcome, (bool, np.bool_)):
            raise ValueError(f"success_rate takes one bool per episode, got {outcome!r}")
    return 100.0 * sum(bool(o) for o in outcomes) / len(outcomes)


class BipedEnv(MujocoEnv, utils.EzPickle):
    """The biped of section 3.1: observation eq. (8), reward eq. (9), the paper's terminations, truncation at Tf.

    Arguments: ``episode_seconds`` Tf (a whole number of control periods; pass ``max_episode_steps`` = Tf / Ts
    to ``gymnasium.make`` too when lengthening it: ``softac.envs.make_env`` refuses a TimeLimit shorter than Tf,
    which plain ``gymnasium.make`` cannot tell the environment), ``success_distance`` (m), ``reset_noise_scale``,
    and Gymnasium's rendering arguments."""

    metadata = {"render_modes": ["human", "rgb_array", "depth_array", "rgbd_tuple"], "render_fps": 40}

    def __init__(self, episode_seconds: float = EPISODE_SECONDS, success_distance: float = SUCCESS_DISTANCE,
                 reset_noise_scale: float = 0.02, render_mode: str | None = None, width: int = 480, height: int = 480,
                 camera_name: str | None = "track"):
        steps = round(episode_seconds / CONTROL_PERIOD)
        if not (steps >= 1 and abs(steps * CONTROL_PERIOD - episode_seconds) < 1e-9):
            raise ValueError(f"episode_seconds must be a positive multiple of Ts = {CONTROL_PERIOD} s, "
                             f"got {episode_seconds!r}")
        if not success_distance > 0:
            raise ValueError(f"success_distance must be > 0 m, got {success_distance!r}")
        if not reset_noise_scale >= 0:
            raise ValueError(f"reset_noise_scale must be >= 0, got {reset_noise_scale!r}")
        utils.EzPickle.__init__(self, episode_seconds, success_distance, reset_noise_scale, render_mode, width,
                                height, camera_name)
        self.episode_seconds, self.max_episode_steps = float(episode_seconds), steps
        self.success_distance, self.reset_noise_scale = float(success_distance), float(reset_noise_scale)
        observation_space = spaces.Box(-np.inf, np.inf, (OBSERVATION_SIZE,), np.float64)
        MujocoEnv.__init__(self, str(MODEL_PATH), FRAME_SKIP, observation_space, render_mode=render_mode,
                           width=width, height=height, camera_name=camera_name)
        self._dt = self.dt  # Ts; MujocoEnv.dt reads the model's timestep on every call
        if abs(self._dt - CONTROL_PERIOD) > 1e-12:
            raise ValueError(f"{MODEL_PATH.name}: timestep x {FRAME_SKIP} is {self.dt} s, not Ts = {CONTROL_PERIOD} s")
        model = self.model
        self._joint_qpos = np.array([model.joint(name).qposadr[0] for name in JOINTS])
        self._joint_qvel = np.array([model.joint(name).dofadr[0] for name in JOINTS])
        self._floor = model.geom("floor").id
        self._foot_side = {model.geom("left_foot").id: 0, model.geom("right_foot").id: 1}  # geom id -> F index
        self._weight = float(model.body("torso").subtreemass[0] * -model.opt.gravity[2])  # N
        self._steps, self._previous_action = 0, np.zeros(len(JOINTS))

    # ------------------------------------------------------------------ eq. (8)
    def foot_forces(self) -> np.ndarray:
        """[F_L, F_R]: each foot's normal contact force with the floor (N), from MuJoCo's current contacts."""
        forces, wrench = np.zeros(2), np.zeros(6)
        for i, (a, b) in enumerate(self.data.contact.geom.tolist()):  # (ncon, 2) geom ids
            side = self._foot_side.get(b if a == self._floor else a if b == self._floor else None)
            if side is not None:
                mujoco.mj_contactForce(self.model, self.data, i, wrench)
                forces[side] += wrench[0]  # the contact frame's first axis is the normal
        return forces

    def _get_obs(self) -> np.ndarray:
        qpos, qvel = self.data.qpos, self.data.qvel
        omega = np.zeros(3)
        mujoco.mju_rotVecQuat(omega, qvel[3:6], qpos[3:7])  # a free joint's angular velocity is in the body frame
        return np.concatenate([
            [qpos[1], qpos[2] - STANDING_HEIGHT],  # p
            qvel[0:3],  # p_dot: the free joint's linear velocity, world frame, at the torso's centre of mass
            torso_euler(qpos[3:7]),  # phi
            omega,
            qpos[self._joint_qpos[:3]], qvel[self._joint_qvel[:3]],  # theta_L, theta_L_dot
            qpos[self._joint_qpos[3:]], qvel[self._joint_qvel[3:]],  # theta_R, theta_R_dot
            self._previous_action,  # a_{t-1}
            self.foot_forces() / self._weight,  # F
        ])

    # ------------------------------------------------------------------ the paper's terminations
    def termination_reasons(self) -> tuple[str, ...]:
        """The termination conditions of section 3.1 that hold in the current state (empty: none)."""
        qpos = self.data.qpos
        roll, pitch, yaw = torso_euler(qpos[3:7])
        fired = {"torso_low": qpos[2] <= MIN_TORSO_HEIGHT, "off_line": abs(qpos[1]) > MAX_LATERAL_DISTANCE,
                 "roll": abs(roll) > MAX_TILT, "pitch": abs(pitch) > MAX_TILT, "yaw": abs(yaw) > MAX_TILT}
        return tuple(name for name in TERMINATIONS if fired[name])

    # ------------------------------------------------------------------ Gymnasium's interface
    def _checked_action(self, action) -> np.ndarray:
        try:
            a = np.asarray(action, dtype=np.float64)
        except (TypeError, ValueError) as err:
            raise ValueError(f"action must be 6 numbers in [-1, 1], got {action!r}") from err
        if a.shape != (len(JOINTS),):
            raise ValueError(f"action must have shape ({len(JOINTS)},), got shape {a.shape}")
        if not np.all(np.isfinite(a)):
            raise ValueError(f"action contains nan or inf: {a}")
        if np.any(np.abs(a) > 1.0):  # MuJoCo would clip it silently, and eq. (9) would charge the unclipped torque
            raise ValueError(f"action must lie in [-1, 1] (torques of -3..3 N m), got {a}")
        return a

    def step(self, action):
        action = self._checked_action(action)
        x_before = self.data.qpos[0]
        self.data.ctrl[:] = action
        mujoco.mj_step(self.model, self.data, nstep=self.frame_skip)
        # mj_step leaves contacts and forces as computed at the start of its last 5 ms substep; recompute them for
        # the state the observation describes, so that F belongs to the same instant as p, phi and theta
        mujoco.mj_forward(self.model, self.data)
        self._steps += 1
        self._previous_action = action.copy()  # not the caller's array, which they may reuse
        observation = self._get_obs()
        p_y, p_z = observation[OBSERVATION_LAYOUT["p"]]
        # eq. (9), term by term
        terms = {"forward_velocity": (self.data.qpos[0] - x_before) / self._dt,
                 "lateral_penalty": -3.0 * p_y ** 2,
                 "height_penalty": -50.0 * p_z ** 2,
                 "time_bonus": 25.0 * self._dt / self.episode_seconds,
                 "torque_penalty": -0.02 * float(np.sum(action ** 2))}
        reward = float(sum(terms.values()))
        terminated_by = self.termination_reasons()
        terminated = bool(terminated_by)
        truncated = self._steps >= self.max_episode_steps  # Tf: a time limit, not a failure
        x = float(self.data.qpos[0])
        info = {"x_position": x, "terminated_by": terminated_by,
                "success": bool(truncated and not terminated and x >= self.success_distance),
                **{f"reward_{name}": float(value) for name, value in terms.items()}}
        if self.render_mode == "human":
            self.render()
        return observation, reward, terminated, truncated, info

    def reset_model(self) -> np.ndarray:
        noise = self.reset_noise_scale
        qpos, qvel = self.init_qpos.copy(), self.init_qvel.copy()
        joint_noise = self.np_random.uniform(-noise, noise, len(JOINTS))
        knees = [JOINTS.index("left_knee"), JOINTS.index("right_knee")]
        joint_noise[knees] = np.abs(joint_noise[knees])  # a straight knee sits at its limit: bend it, never overextend
        qpos[self._joint_qpos] += joint_noise
        qvel += self.np_random.uniform(-noise, noise, self.model.nv)
        self.set_state(qpos, qvel)
        self._steps, self._previous_action = 0, np.zeros(len(JOINTS))
        return self._get_obs()

    def _get_reset_info(self) -> dict:
        return {"x_position": float(self.data.qpos[0]), "terminated_by": (), "success": False}

    # ------------------------------------------------------------------ exact resume (softac.checkpoint)
    def resume_state(self) -> dict:
        """The Python-side state the next steps depend on: the step count (Tf, success) and a_{t-1}."""
        return {"steps": int(self._steps), "previous_action": self._previous_action.tolist()}

    def load_resume_state(self, state: dict):
        missing = {"steps", "previous_action"} - set(state)
        if missing:
            raise ValueError(f"BipedEnv resume state lacks {sorted(missing)}")
        previous = np.asarray(state["previous_action"], dtype=np.float64)
        if previous.shape != (len(JOINTS),):
            raise ValueError(f"BipedEnv resume state: previous_action must have {len(JOINTS)} values, "
                             f"got shape {previous.shape}")
        steps = state["steps"]
        whole = isinstance(steps, (int, np.integer)) and not isinstance(steps, bool)
        if not whole or not 0 <= steps <= self.max_episode_steps:
            raise ValueError(f"BipedEnv resume state: steps must be a whole number in [0, {self.max_episode_steps}], "
                             f"got {steps!r}")
        self._steps, self._previous_action = int(steps), previous
