"""Chapter 7: what a robot does to the actions and observations of a simulated task, as Gymnasium wrappers.

* ``ActionDelay``: the command reaches the motors d control periods late (latency);
* ``HistoryStack``: the state is the last k observations and the last k actions, the fix for that latency;
* ``LowPassAction``: the actuators follow the command through a first-order low-pass filter.

Each keeps Python-side state that the next steps depend on (the queue, the history, the filter's output), and
says so to ``softac.checkpoint`` through ``resume_state() -> dict`` / ``load_resume_state(dict)``, so that a
checkpoint taken mid-episode resumes exactly.

The run queue names environments by Gymnasium id only, so ``register_variant`` registers such a chain under an
id, e.g. ``register_variant("softac/Hopper-delay1-v0", "Hopper-v5", delay=1)``; importing this module registers
chapter 7's variants (``CHAPTER7_VARIANTS``), and ``softac.envs`` imports it, so ``softac.envs.make_env`` (the
Trainer's and the queue's) knows them.
"""
from __future__ import annotations

import math
from collections import deque

import gymnasium as gym
import numpy as np
from gymnasium import spaces


def _box(space, what: str) -> spaces.Box:
    if not isinstance(space, spaces.Box) or len(space.shape) != 1:
        raise ValueError(f"{what} needs a flat Box space, got {space}")
    return space


def _action_centre(action_space: spaces.Box) -> np.ndarray:
    """(low + high) / 2: for a symmetric torque box (every MuJoCo robot's), zero torque."""
    low, high = np.asarray(action_space.low, np.float64), np.asarray(action_space.high, np.float64)
    if not (np.all(np.isfinite(low)) and np.all(np.isfinite(high))):
        raise ValueError(f"the action box needs finite bounds for a default action, got {action_space}")
    return ((low + high) / 2).astype(action_space.dtype)


class ActionDelay(gym.Wrapper, gym.utils.RecordConstructorArgs):
    """The action applied at step t is the one the agent chose at step t - delay (eq. delayed-dynamics).

    Models the latency between a robot's controller and its motors (computing the action, sending it over a bus,
    the motor driver's own cycle): the state the agent sees was measured before the last ``delay`` commands took
    effect. For the first ``delay`` steps of an episode the motors get the action box's centre, (low + high) / 2
    (zero torque on every MuJoCo robot): nothing has arrived yet. delay = 0 is the environment itself.

    Without the pending commands in its state, the agent faces a non-Markovian problem; ``HistoryStack`` with
    k >= delay puts them back."""

    def __init__(self, env: gym.Env, delay: int):
        if isinstance(delay, bool) or int(delay) != delay or delay < 0:
            raise ValueError(f"ActionDelay: delay must be an integer >= 0 (control periods), got {delay!r}")
        gym.utils.RecordConstructorArgs.__init__(self, delay=int(delay))
        gym.Wrapper.__init__(self, env)
        self.delay = int(delay)
        self.default_action = _action_centre(_box(env.action_space, "ActionDelay"))
        self._pending = self._empty_queue()

    def _empty_queue(self) -> deque:
        return deque(self.default_action.copy() for _ in range(self.delay))

    def reset(self, **kwargs):
        self._pending = self._empty_queue()
        return self.env.reset(**kwargs)

    def step(self, action):
        action = np.array(action, dtype=self.action_space.dtype)  # a copy: the caller may reuse its array
        if self.delay:
            self._pending.append(action)
            action = self._pending.popleft()  # chosen delay steps ago
        return self.env.step(action)

    def resume_state(self) -> dict:
        import torch  # the checkpoint's format; the wrappers themselves need numpy only

        return {"pending": torch.from_numpy(np.array(self._pending).reshape(self.delay, self.default_action.size))}

    def load_resume_state(self, state: dict):
        pending = state["pending"].numpy().astype(self.action_space.dtype)
        if pending.shape != (self.delay, self.default_action.size):
            raise ValueError(f"ActionDelay: saved queue has shape {pending.shape}, this wrapper's is "
                             f"{(self.delay, self.default_action.size)}")
        self._pending = deque(row.copy() for row in pending)


class HistoryStack(gym.Wrapper, gym.utils.RecordConstructorArgs):
    """The state is the last k observations and the last k actions:

        s_t = (o_{t-k+1}, ..., o_t, a_{t-k}, ..., a_{t-1})   (eq. history-state)

    oldest first, observations then actions, zeros for the steps before the episode's start. The actions are the
    ones the agent chose (the wrapper sits outside any ``ActionDelay``), clipped to the action box as the motors
    receive them, so with k >= d the state holds every command that is still on its way to the motors: the delayed
    problem is Markovian again in s_t. The action passed on to the environment is the one given, unclipped.

    Models what a robot's controller can always add to its input: its own recent commands and measurements. The
    observation space is the concatenation of k copies of each box (widened to contain the zero padding)."""

    def __init__(self, env: gym.Env, k: int):
        if isinstance(k, bool) or int(k) != k or k < 1:
            raise ValueError(f"HistoryStack: k must be an integer >= 1 (steps of history), got {k!r}")
        gym.utils.RecordConstructorArgs.__init__(self, k=int(k))
        gym.Wrapper.__init__(self, env)
        self.k = int(k)
        obs_space = _box(env.observation_space, "HistoryStack's observation")
        act_space = _box(env.action_space, "HistoryStack's action")
        self.obs_dim, self.act_dim = obs_space.shape[0], act_space.shape[0]
        self._action_low, self._action_high = act_space.low, act_space.high
        dtype = np.result_type(obs_space.dtype, act_space.dtype)
        low = np.concatenate([np.tile(obs_space.low, self.k), np.tile(act_space.low, self.k)]).astype(dtype)
        high = np.concatenate([np.tile(obs_space.high, self.k), np.tile(act_space.high, self.k)]).astype(dtype)
        self.observation_space = spaces.Box(np.minimum(low, 0), np.maximum(high, 0), dtype=dtype)  # 0: padding
        self._observations = np.zeros((self.k, self.obs_dim), dtype)
        self._actions = np.zeros((self.k, self.act_dim), dtype)

    def _state(self) -> np.ndarray:
        return np.concatenate([self._observations.ravel(), self._actions.ravel()])  # (eq. history-state)

    def reset(self, **kwargs):
        obs, info = self.env.reset(**kwargs)
        self._observations[:] = 0.0
        self._actions[:] = 0.0
        self._observations[-1] = obs
        return self._state(), info

    def step(self, action):
        obs, reward, terminated, truncated, info = self.env.step(action)
        self._observations = np.roll(self._observations, -1, axis=0)  # drop the oldest, newest last
        self._observations[-1] = obs
        self._actions = np.roll(self._actions, -1, axis=0)
        # what the motors can receive: the command clipped to the box (MuJoCo clamps ctrl to its range), so the
        # state stays inside observation_space whatever the agent sends
        self._actions[-1] = np.clip(action, self._action_low, self._action_high)
        return self._state(), reward, terminated, truncated, info

    def resume_state(self) -> dict:
        import torch

        return {"observations": torch.from_numpy(self._observations.copy()),
                "actions": torch.from_numpy(self._actions.copy())}

    def load_resume_state(self, state: dict):
        observations, actions = state["observations"].numpy(), state["actions"].numpy()
        if observations.shape != self._observations.shape or actions.shape != self._actions.shape:
            raise ValueError(f"HistoryStack: saved history has shapes {observations.shape}, {actions.shape}; "
                             f"this wrapper's are {self._observations.shape}, {self._actions.shape}")
        self._observations[:], self._actions[:] = observations, actions


def lowpass_coefficient(cutoff_hz: float, control_period_s: float) -> float:
    """beta = exp(-2 pi f_c T)  (eq. lowpass-beta): the first-order filter tau dy/dt = a - y with time constant
    tau = 1 / (2 pi f_c), its input held constant over each control period T, sampled exactly at the periods."""
    if not (math.isfinite(cutoff_hz) and cutoff_hz > 0):
        raise ValueError(f"cutoff_hz must be a finite positive frequency, got {cutoff_hz}")
    if not (math.isfinite(control_period_s) and control_period_s > 0):
        raise ValueError(f"control_period_s must be a finite positive time, got {control_period_s}")
    return math.exp(-2 * math.pi * cutoff_hz * control_period_s)


class LowPassAction(gym.Wrapper, gym.utils.RecordConstructorArgs):
    """The applied action follows the chosen one through a first-order low-pass filter:

        y_t = beta y_{t-1} + (1 - beta) a_t,   y_{-1} = (low + high) / 2   (eq. lowpass-action)

    Models an actuator with finite bandwidth (a motor's inductance and inertia, a series-elastic spring), or the
    smoothing filter a robot's engineers put between the policy and the motors to protect the gearbox. With control
    period T and cut-off frequency f_c, beta = exp(-2 pi f_c T) (``lowpass_coefficient``): a step in a is followed
    as y_n = a + beta^(n+1) (y_{-1} - a), reaching 1 - 1/e of the way after 1 / (2 pi f_c) seconds; a sine of
    frequency f >> f_c is damped by about f_c / f (in continuous time; the sampled filter's gain at the Nyquist
    frequency 1 / (2T) is (1 - beta) / (1 + beta)). beta = 0 is no filter. Give ``beta``, or ``cutoff_hz`` and the
    control period (by default the environment's ``dt``: Hopper-v5's is 8 ms). y_t is a convex combination of
    actions in the box (an out-of-box command is clipped to it first), so it stays in the box.

    The filter's output is part of the robot's state but not of its observation; ``filtered`` holds it."""

    def __init__(self, env: gym.Env, beta: float | None = None, cutoff_hz: float | None = None,
                 control_period_s: float | None = None):
        if (beta is None) == (cutoff_hz is None):
            raise ValueError("LowPassAction: give exactly one of beta and cutoff_hz")
        if cutoff_hz is not None:
            if control_period_s is None:
                control_period_s = getattr(env.unwrapped, "dt", None)
                if control_period_s is None:
                    raise ValueError("LowPassAction: the environment has no dt; give control_period_s")
            beta = lowpass_coefficient(cutoff_hz, control_period_s)
        if not (0.0 <= beta < 1.0):
            raise ValueError(f"LowPassAction: beta must lie in [0, 1) (1 would never move), got {beta}")
        gym.utils.RecordConstructorArgs.__init__(self, beta=float(beta))
        gym.Wrapper.__init__(self, env)
        self.beta = float(beta)
        self.initial_action = _action_centre(_box(env.action_space, "LowPassAction"))
        self.filtered = self.initial_action.astype(np.float64)

    def reset(self, **kwargs):
        self.filtered = self.initial_action.astype(np.float64)
        return self.env.reset(**kwargs)

    def step(self, action):
        # (eq. lowpass-action)
        # the command clipped to the box first (as the motors would take it), so the output stays in the box
        command = np.clip(np.asarray(action, np.float64), self.action_space.low, self.action_space.high)
        self.filtered = self.beta * self.filtered + (1.0 - self.beta) * command
        return self.env.step(self.filtered.astype(self.action_space.dtype))

    def resume_state(self) -> dict:
        import torch

        return {"filtered": torch.from_numpy(self.filtered.copy())}

    def load_resume_state(self, state: dict):
        filtered = state["filtered"].numpy()
        if filtered.shape != self.filtered.shape:
            raise ValueError(f"LowPassAction: saved output has shape {filtered.shape}, expected {self.filtered.shape}")
        self.filtered = filtered.astype(np.float64).copy()


# ------------------------------------------------------------------------------------------ registered variants
def make_variant(base_id: str, delay: int = 0, history: int = 0, beta: float | None = None,
                 cutoff_hz: float | None = None, **kwargs) -> gym.Env:
    """The chain HistoryStack(ActionDelay(LowPassAction(base))), each only where asked, around the bare base
    environment; ``gymnasium.make`` adds its usual outer wrappers (the base's time limit among them).

    The order follows the signal: the agent's command is recorded in the history, travels ``delay`` periods,
    then passes the actuator's filter."""
    env = gym.make(base_id, **kwargs).unwrapped
    if beta is not None or cutoff_hz is not None:
        env = LowPassAction(env, beta=beta, cutoff_hz=cutoff_hz)
    if delay:
        env = ActionDelay(env, delay)
    if history:
        env = HistoryStack(env, history)
    return env


def register_variant(env_id: str, base_id: str, *, delay: int = 0, history: int = 0, beta: float | None = None,
                     cutoff_hz: float | None = None):
    """Register ``env_id`` with Gymnasium as ``make_variant(base_id, ...)``, with the base's episode length.
    Registering the same id again with the same definition does nothing; with another, it is an error."""
    variant = {"base_id": base_id, "delay": delay, "history": history, "beta": beta, "cutoff_hz": cutoff_hz}
    base = gym.spec(base_id)  # an unknown base fails here, naming it
    if env_id in gym.registry:
        if gym.registry[env_id].kwargs != variant:
            raise ValueError(f"{env_id!r} is already registered as {gym.registry[env_id].kwargs}, not {variant}")
        return
    gym.register(id=env_id, entry_point="softac.robot.wrappers:make_variant", kwargs=variant,
                 max_episode_steps=base.max_episode_steps)


CHAPTER7_VARIANTS = {  # env id: the variant of Hopper-v5 (control period 8 ms) that chapter 7 trains on
    "softac/Hopper-delay1-v0": dict(delay=1),
    "softac/Hopper-delay1-history4-v0": dict(delay=1, history=4),
    "softac/Hopper-history4-v0": dict(history=4),  # no delay: the follow-up that isolates the wider input
    "softac/Hopper-lowpass10hz-v0": dict(cutoff_hz=10.0),  # beta = exp(-2 pi 10 Hz 8 ms) = 0.605
}


def register_chapter7_variants():
    for env_id, variant in CHAPTER7_VARIANTS.items():
        register_variant(env_id, "Hopper-v5", **variant)


register_chapter7_variants()
