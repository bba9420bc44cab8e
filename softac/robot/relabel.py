"""Chapter 7: reusing collected data after the reward is changed.

On a robot, every transition costs wall-clock time and wear; when the engineers reshape the reward (a target
speed instead of "as fast as possible", a larger penalty on torque), the transitions already collected are still
valid experience of the same dynamics: only their rewards are stale. An off-policy learner can keep them if it can
recompute each stored reward under the new function,

    r'_i = R'(s_i, a_i, s'_i, info_i)   for every stored transition i   (eq. relabel)

which needs what R' reads. For MuJoCo's locomotion robots that is in the environment's ``info`` (Hopper-v5's
``x_velocity``, ``reward_survive``, ...), so the replay buffer keeps the named info values per transition
(``ReplayBuffer(info_keys=...)``, ``Trainer(info_keys=...)``).

* a reward function is a callable ``reward_fn(obs, act, next_obs, info) -> (B,)`` on batches, float64 in and
  out, with an ``info_keys`` attribute naming the info values it reads: ``LocomotionReward`` (Hopper, Walker2d),
  ``PendulumReward``;
* ``relabel(buffer, reward_fn)`` applies (eq. relabel) to every stored row at once;
* ``RewardFunction(env, reward_fn)`` is the environment under the new reward: the same function of the same
  values as the buffer stores them (float32 observations and actions, float64 info), so new transitions and
  relabelled old ones agree exactly; ``register_reward_variant`` names such an environment for the run queue
  (``softac/Hopper-speed1-v0``: Hopper-v5 asked to run at 1 m/s);
* ``continue_with_reward(checkpoint, env_id)``: a Trainer on the new environment with the old run's agent,
  optimisers and relabelled buffer (``trainer_from_checkpoint``: the same without relabelling).

Relabelling changes rewards only: a new reward that should also end episodes differently (another healthy
range) would need the stored ``terminated`` flags recomputed too, which this module does not do.
"""
from __future__ import annotations

import json
import math
from dataclasses import asdict, dataclass

import gymnasium as gym
import numpy as np


def _weight(name: str, value) -> float:
    if isinstance(value, bool) or not isinstance(value, (int, float)) or not math.isfinite(value):
        raise ValueError(f"{name} must be a finite number, got {value!r}")
    return float(value)


@dataclass(frozen=True)
class LocomotionReward:
    """Gymnasium's reward for the planar walkers (Hopper-v5, Walker2d-v5), with weights of our choosing:

        r = w_f v_x + w_h healthy - w_c |a|^2                         (target_speed None: as fast as possible)
        r = -w_f |v_x - v*| + w_h healthy - w_c |a|^2                 (target_speed v*: run at v*)

    v_x is ``info["x_velocity"]``, the torso's forward speed over the step; healthy (0 or 1) is
    ``info["reward_survive"]`` of the environment that collected the data, which must have had Gymnasium's default
    healthy_reward = 1 (so that reward_survive is the healthy flag itself: anything but 0 or 1 is an error); a is
    the action as stored. The defaults are Hopper-v5's and Walker2d-v5's own reward."""

    forward_weight: float = 1.0
    ctrl_cost_weight: float = 1e-3
    healthy_reward: float = 1.0
    target_speed: float | None = None

    def __post_init__(self):
        for name in ("forward_weight", "ctrl_cost_weight", "healthy_reward"):
            _weight(name, getattr(self, name))
        if self.target_speed is not None:
            _weight("target_speed", self.target_speed)

    info_keys = ("x_velocity", "reward_survive")

    def __call__(self, obs, act, next_obs, info) -> np.ndarray:
        """obs, next_obs: (B, obs_dim), act: (B, act_dim), info: {key: (B,)} -> r: (B,)"""
        velocity, healthy = info["x_velocity"], info["reward_survive"]
        if not np.all((healthy == 0.0) | (healthy == 1.0)):
            raise ValueError("info['reward_survive'] is not 0 or 1: the data was collected with healthy_reward != 1")
        if self.target_speed is None:
            forward = self.forward_weight * velocity
        else:
            forward = -self.forward_weight * np.abs(velocity - self.target_speed)
        return forward + self.healthy_reward * healthy - self.ctrl_cost_weight * np.sum(np.square(act), axis=-1)


@dataclass(frozen=True)
class PendulumReward:
    """Pendulum-v1's reward with weights of our choosing and an upright angle of our choosing:

        r = -(wrap(theta - theta*)^2 + w_v thetadot^2 + w_c u^2)

    theta and thetadot are the state *before* the step, as Pendulum-v1 computes it: theta = atan2(sin, cos) of
    ``obs``, thetadot = obs[2]; u is the action clipped to the torque limit of 2. Nothing from info. The defaults
    are Pendulum-v1's own reward (to float32 rounding of the observation)."""

    velocity_weight: float = 0.1
    ctrl_cost_weight: float = 0.001
    target_angle: float = 0.0
    max_torque: float = 2.0

    def __post_init__(self):
        for name in ("velocity_weight", "ctrl_cost_weight", "target_angle", "max_torque"):
            _weight(name, getattr(self, name))

    info_keys = ()

    def __call__(self, obs, act, next_obs, info) -> np.ndarray:
        theta, theta_dot = np.arctan2(obs[:, 1], obs[:, 0]), obs[:, 2]
        error = (theta - self.target_angle + np.pi) % (2 * np.pi) - np.pi  # wrapped into [-pi, pi)
        torque = np.clip(act[:, 0], -self.max_torque, self.max_torque)
        return -(error ** 2 + self.velocity_weight * theta_dot ** 2 + self.ctrl_cost_weight * torque ** 2)


REWARDS = {"locomotion": LocomotionReward, "pendulum": PendulumReward}


def reward_to_dict(reward_fn) -> dict:
    """A JSON-able description, {"kind": ..., weights...}, of one of ``REWARDS``."""
    for kind, cls in REWARDS.items():
        if type(reward_fn) is cls:
            return {"kind": kind, **asdict(reward_fn)}
    raise ValueError(f"only the rewards of softac.robot.relabel.REWARDS can be described, got {reward_fn!r}")


def reward_from_dict(description: dict):
    values = dict(description)
    kind = values.pop("kind", None)
    if kind not in REWARDS:
        raise ValueError(f"reward kind must be one of {sorted(REWARDS)}, got {kind!r}")
    return REWARDS[kind](**values)


# ------------------------------------------------------------------------------------------ relabelling
def as_stored(obs, act, next_obs, info: dict, info_keys) -> tuple:
    """One transition as the replay buffer stores it, as a batch of one: float32-rounded observations and action
    in float64, the named info values in float64. A reward computed from these equals the relabelled one."""
    as_row = lambda x: np.asarray(x, np.float32).astype(np.float64).reshape(1, -1)  # noqa: E731
    return as_row(obs), as_row(act), as_row(next_obs), {key: np.array([float(info[key])]) for key in info_keys}


def relabel(buffer, reward_fn) -> np.ndarray:
    """Recompute every stored reward with ``reward_fn`` (eq. relabel), in place; returns the new rewards (size,).

    The buffer must keep the info values the function reads (``buffer.info_keys`` contains
    ``reward_fn.info_keys``), known for every row (not loaded from a checkpoint without them)."""
    keys = tuple(getattr(reward_fn, "info_keys", ()))
    missing = [key for key in keys if key not in buffer.info_keys]
    if missing:
        raise ValueError(f"the reward reads info keys {missing} that the buffer does not keep "
                         f"(it keeps {list(buffer.info_keys)}; give them as info_keys when the data is collected)")
    size = len(buffer)
    rows = buffer.storage[:size].cpu().numpy().astype(np.float64)
    obs, act, _, next_obs, _, _ = np.split(rows, np.cumsum(buffer.widths)[:-1], axis=1)
    info = {key: buffer.info[:size, buffer.info_keys.index(key)] for key in keys}
    unknown = sorted({key for key, values in info.items() if np.isnan(values).any()})
    if unknown:
        raise ValueError(f"info values {unknown} are unknown for some stored rows (loaded from a checkpoint that "
                         f"did not keep them): those rewards cannot be recomputed")
    rewards = np.asarray(reward_fn(obs, act, next_obs, info), np.float64)
    if rewards.shape != (size,) or not np.all(np.isfinite(rewards)):
        raise ValueError(f"the reward function must return {size} finite rewards, got shape {rewards.shape}")
    reward_column = buffer.obs_dim + buffer.act_dim
    buffer.storage[:size, reward_column] = buffer.storage.new_tensor(rewards.astype(np.float32))
    return rewards


class RewardFunction(gym.Wrapper, gym.utils.RecordConstructorArgs):
    """The environment with its reward replaced by ``reward_fn`` of the transition, computed from the values as
    the replay buffer stores them (``as_stored``): the reward a Trainer collects on this environment is the one
    ``relabel`` computes for the same transition. The environment's own reward goes into
    ``info["original_reward"]``. Keeps the last observation (the transition's s), so it has a resume state."""

    def __init__(self, env: gym.Env, reward_fn):
        if not callable(reward_fn):
            raise ValueError(f"reward_fn must be callable, got {reward_fn!r}")
        gym.utils.RecordConstructorArgs.__init__(self)
        gym.Wrapper.__init__(self, env)
        self.reward_fn, self.info_keys = reward_fn, tuple(getattr(reward_fn, "info_keys", ()))
        self._obs = None

    def reset(self, **kwargs):
        obs, info = self.env.reset(**kwargs)
        self._obs = np.array(obs)
        return obs, info

    def step(self, action):
        if self._obs is None:
            raise RuntimeError("RewardFunction: step() before reset()")
        next_obs, original_reward, terminated, truncated, info = self.env.step(action)
        missing = [key for key in self.info_keys if key not in info]
        if missing:
            raise ValueError(f"the reward reads info keys {missing}, which this environment does not report")
        reward = self.reward_fn(*as_stored(self._obs, action, next_obs, info, self.info_keys))
        self._obs = np.array(next_obs)
        return next_obs, float(reward[0]), terminated, truncated, {**info, "original_reward": original_reward}

    def resume_state(self) -> dict:
        import torch

        return {"obs": torch.from_numpy(self._obs.copy()) if self._obs is not None else torch.zeros(0)}

    def load_resume_state(self, state: dict):
        obs = state["obs"].numpy()
        self._obs = obs.copy() if obs.size else None


def make_reward_variant(base_id: str, reward: dict, **kwargs) -> gym.Env:
    """``RewardFunction`` around the bare base environment (``gymnasium.make`` adds its outer wrappers)."""
    return RewardFunction(gym.make(base_id, **kwargs).unwrapped, reward_from_dict(reward))


def register_reward_variant(env_id: str, base_id: str, reward_fn):
    """Register ``env_id`` as ``base_id`` under ``reward_fn`` (one of ``REWARDS``), with the base's episode length.
    Registering the same id again with the same definition does nothing; with another, it is an error."""
    variant = {"base_id": base_id, "reward": reward_to_dict(reward_fn)}
    base = gym.spec(base_id)
    if env_id in gym.registry:
        if gym.registry[env_id].kwargs != variant:
            raise ValueError(f"{env_id!r} is already registered as {gym.registry[env_id].kwargs}, not {variant}")
        return
    gym.register(id=env_id, entry_point="softac.robot.relabel:make_reward_variant", kwargs=variant,
                 max_episode_steps=base.max_episode_steps)


def reward_of(env_id: str):
    """The reward function of an environment registered by ``register_reward_variant``."""
    kwargs = gym.spec(env_id).kwargs
    if "reward" not in kwargs:
        raise ValueError(f"{env_id!r} is not a reward variant (register_reward_variant)")
    return reward_from_dict(kwargs["reward"])


CHAPTER7_REWARD_VARIANTS = {  # env id: (base, the changed reward)
    "softac/Hopper-speed1-v0": ("Hopper-v5", LocomotionReward(target_speed=1.0)),  # run at 1 m/s, not flat out
    "softac/Pendulum-torque0.1-v0": ("Pendulum-v1", PendulumReward(ctrl_cost_weight=0.1)),  # torque 100x dearer
    # hold the pole 0.3 rad from upright: gravity's torque there, (m g l / 2) sin 0.3 = 1.48, is within the motor's 2
    "softac/Pendulum-tilt0.3-v0": ("Pendulum-v1", PendulumReward(target_angle=0.3)),
    # hang the pole still at the bottom: the old task's swing-up is now the worst thing to do; no torque holds it there
    "softac/Pendulum-down-v0": ("Pendulum-v1", PendulumReward(target_angle=math.pi)),
}
for _env_id, (_base, _reward) in CHAPTER7_REWARD_VARIANTS.items():
    register_reward_variant(_env_id, _base, _reward)


# ------------------------------------------------------------------------------------------ continuing a run
def checkpoint_config(state: dict):
    """The agent's config in a Trainer checkpoint's state (SACConfig, TD3Config, ...: its "algo" entry)."""
    from softac.baselines import AGENTS

    return AGENTS[state["agent"].get("algo", "sac")][0].from_dict(json.loads(state["agent"]["config"]))


def trainer_from_checkpoint(state: dict, env_id: str, seed: int = 0, device: str = "cpu",
                            capacity: int | None = None):
    """A ``Trainer`` on ``env_id`` holding the old run's agent (networks, optimisers, temperature), replay buffer
    (rewards as stored, info keys as kept), step count (so there is no second random phase) and random generator
    states; its environment starts a fresh episode (seeded seed + step count), as the old one ran elsewhere."""
    from softac.train import Trainer

    saved_buffer = state["buffer"]
    info_keys = tuple(json.loads(saved_buffer["info_keys"])) if "info_keys" in saved_buffer else ()
    trainer = Trainer(env_id, seed, checkpoint_config(state), device, info_keys=info_keys,
                      capacity=int(saved_buffer["capacity"]) if capacity is None else capacity)
    trainer.load_state_dict({**state, "env_exact": False})
    trainer.episode_returns, trainer.episodes = [], []  # the old episodes were under the old reward
    return trainer


def continue_with_reward(checkpoint, env_id: str, reward_fn=None, seed: int = 0, device: str = "cpu",
                         capacity: int | None = None):
    """The old run of ``checkpoint`` (a Trainer checkpoint's path or its state dict) continued on ``env_id``, the
    environment under the new reward: ``trainer_from_checkpoint`` with every stored reward relabelled by
    ``reward_fn`` (by default ``env_id``'s own, for a registered reward variant). The buffer keeps the old run's
    info keys, so the new transitions can be relabelled again.

    Its ``step_count`` goes on from the old run's; new environment steps are ``step_count - old_steps``."""
    from softac.checkpoint import load_verified

    state = checkpoint if isinstance(checkpoint, dict) else load_verified(checkpoint)
    reward_fn = reward_of(env_id) if reward_fn is None else reward_fn
    trainer = trainer_from_checkpoint(state, env_id, seed, device, capacity)
    relabel(trainer.buffer, reward_fn)
    return trainer
