"""Chapter 7: temporally correlated exploration noise for SAC's reparameterised action a = tanh(mu + sigma eps).

SAC explores by sampling eps ~ N(0, I) afresh at every step (white noise). On a robot that makes the commanded
torque jump from one control period to the next: the actuators jitter, and most of the exploration's power lies at
frequencies that the robot's mass filters out anyway. The noise sources here replace the white eps_t by a
sequence that is correlated in time but whose *marginal* is N(0, I) at every step t:

* ``OrnsteinUhlenbeckNoise``: the stationary AR(1) process eps_{t+1} = rho eps_t + sqrt(1 - rho^2) xi_t,
  xi_t ~ N(0, I), started at eps_0 ~ N(0, I)  (eq. standard-ou). Its lag-n autocorrelation is rho^n.
* ``ColoredNoise``: Gaussian noise with power spectrum S(f) ~ 1/f^nu  (eq. colored-spectrum; nu: ``exponent``), generated one
  sequence of ``horizon`` steps at a time by an inverse FFT and scaled by its exact standard deviation; nu = 1 is
  pink noise (Eberhard et al. 2023, "Pink Noise Is All You Need", who use it for SAC's action noise, one
  sequence per episode), nu = 0 white, nu = 2 red (Brownian-like).

Why log pi stays correct. ``softac.distributions.squashed_sample`` computes log pi(y|s) from eps by the change of
variables through the bijection eps -> u = mu + sigma eps -> y = tanh(u): one fixed function of (eps, mu, sigma),
whatever noise is fed in. What needs eps_t ~ N(0, I) is that the explored action's law at a given (mu, sigma) be
pi(.|s_t), the policy whose density that is and which SAC's losses use; it holds at every step t here, and only
the joint law of (eps_1, ..., eps_T) over time is correlated.

What this does *not* claim: given the state s_t, eps_t is no longer independent of the past (the state depends
on the earlier eps through the earlier actions, and so does eps_t), so the behaviour that collects the data is a
history-dependent policy, not pi(.|s_t) itself. SAC does not need it to be: it is off-policy, and its critic
target and actor loss draw fresh white eps for pi (``SAC.policy``); the sampled action's log pi is not used to
weight anything. The exploration has the policy's per-step spread (sigma, which the temperature tunes); only its
colour changes.

Every noise here draws from the agent's generator (``SAC.rng``, saved in its checkpoint) and keeps its own
state in ``state_dict`` (tensors and plain values), so a run with correlated noise resumes exactly.
"""
from __future__ import annotations

import math

import numpy as np

NOISE_KINDS = ("white", "ou", "pink")  # SACConfig.exploration_noise


class WhiteNoise:
    """eps_t ~ N(0, I) independently at every step: SAC's own exploration, as a noise source (for comparisons;
    the agent itself draws white noise without this object)."""

    def __init__(self, size: int, rng: np.random.Generator):
        self.size, self.rng = int(size), rng

    def reset(self):
        pass

    def sample(self) -> np.ndarray:
        return self.rng.standard_normal(self.size, dtype=np.float32)

    def state_dict(self) -> dict:
        return {}

    def load_state_dict(self, state: dict):
        pass


class OrnsteinUhlenbeckNoise:
    """eps_{t+1} = rho eps_t + sqrt(1 - rho^2) xi_t with eps_0 ~ N(0, I)  (eq. standard-ou): N(0, I) at every step.

    The Ornstein-Uhlenbeck process d eps = -theta eps dt + sqrt(2 theta) dW (stationary law N(0, 1)), sampled
    exactly once per control period dt, is this recursion with rho = exp(-theta dt); its correlation falls by 1/e
    in -1 / ln(rho) steps (rho = 0.9: 9.5 steps, 76 ms at Hopper's 8 ms control period). Unlike DDPG's OU noise
    (``softac.baselines.OrnsteinUhlenbeckNoise``), whose variance sigma^2 / (theta (2 - theta dt)) is a free
    exploration scale added to the action, this one is the standardised eps *inside* the Gaussian: sigma(s) stays
    the policy's. One process per environment, ``size``
    independent dimensions; ``reset`` (an episode's end) draws a fresh stationary start."""

    def __init__(self, size: int, correlation: float, rng: np.random.Generator):
        if not (0.0 <= correlation < 1.0):
            raise ValueError(f"Ornstein-Uhlenbeck correlation rho must lie in [0, 1), got {correlation}")
        self.size, self.rho, self.rng = int(size), float(correlation), rng
        self.innovation_std = math.sqrt(1.0 - self.rho ** 2)  # keeps Var eps_t = 1: rho^2 + (1 - rho^2) = 1
        self.eps: np.ndarray | None = None  # None: the next sample is a fresh stationary start

    def reset(self):
        self.eps = None

    def sample(self) -> np.ndarray:
        xi = self.rng.standard_normal(self.size)
        self.eps = xi if self.eps is None else self.rho * self.eps + self.innovation_std * xi  # (eq. standard-ou)
        return self.eps.astype(np.float32)

    def state_dict(self) -> dict:
        import torch  # the checkpoint's format; sampling itself needs numpy only

        return {"eps": None if self.eps is None else torch.from_numpy(self.eps.copy())}

    def load_state_dict(self, state: dict):
        self.eps = None if state["eps"] is None else state["eps"].numpy().copy()


def colored_noise(exponent: float, horizon: int, size: int, rng: np.random.Generator) -> np.ndarray:
    """A stationary Gaussian sequence (horizon, size) with power spectrum ~ 1/f^exponent and N(0, 1) at every step.

    Each dimension is the inverse real FFT of independent complex Gaussian coefficients c_k = s_k (a_k + i b_k),
    s_k = f_k^(-exponent / 2)  (eq. colored-spectrum). The zero-frequency amplitude, which 1/f^nu makes infinite,
    takes that of the lowest frequency 1 / horizon. Then x_t = (1/T) [s_0 a_0 + 2 sum_k s_k (a_k cos - b_k sin)
    + s_{T/2} a_{T/2} (-1)^t] has the same variance at every t, (s_0^2 + 4 sum_k s_k^2 + s_{T/2}^2) / T^2 (the
    middle sum over 0 < k < T/2; the Nyquist term only for even T, with b_{T/2} = 0), and dividing by its square
    root makes each x_t exactly N(0, 1)."""
    if horizon < 2:
        raise ValueError(f"a colored noise sequence needs horizon >= 2 steps, got {horizon}")
    if not (math.isfinite(exponent) and exponent >= 0):
        raise ValueError(f"the spectral exponent must be finite and >= 0, got {exponent}")
    frequencies = np.fft.rfftfreq(horizon)  # cycles per step, 0 ... 1/2
    frequencies[0] = frequencies[1]  # the lowest resolvable frequency stands in for f = 0
    amplitude = frequencies ** (-exponent / 2.0)
    real = rng.standard_normal((size, len(frequencies)))
    imag = rng.standard_normal((size, len(frequencies)))
    imag[:, 0] = 0.0  # the zero-frequency coefficient of a real sequence is real
    weight = np.full(len(frequencies), 4.0)  # 0 < k < T/2 enters x_t as 2 Re(c_k e^(2 pi i k t / T)): variance 4 s_k^2
    weight[0] = 1.0
    if horizon % 2 == 0:
        imag[:, -1] = 0.0  # so is the Nyquist coefficient
        weight[-1] = 1.0
    sequence = np.fft.irfft(amplitude * (real + 1j * imag), n=horizon, axis=-1)
    std = math.sqrt((weight * amplitude ** 2).sum()) / horizon
    return (sequence / std).T  # (horizon, size)


class ColoredNoise:
    """eps_t from a 1/f^nu Gaussian sequence of ``horizon`` steps per dimension, N(0, 1) at every step
    (``colored_noise``). A new sequence starts when one is used up and at every ``reset`` (an episode's end), so
    with horizon = the episode length each episode gets one sequence, as in Eberhard et al. 2023."""

    def __init__(self, size: int, exponent: float, horizon: int, rng: np.random.Generator):
        colored_noise(exponent, horizon, 1, np.random.default_rng(0))  # checks the arguments
        self.size, self.exponent, self.horizon, self.rng = int(size), float(exponent), int(horizon), rng
        self.sequence = np.zeros((self.horizon, self.size))
        self.position = self.horizon  # used up: the first sample draws a sequence

    def reset(self):
        self.position = self.horizon

    def sample(self) -> np.ndarray:
        if self.position == self.horizon:
            self.sequence, self.position = colored_noise(self.exponent, self.horizon, self.size, self.rng), 0
        eps = self.sequence[self.position]
        self.position += 1
        return eps.astype(np.float32)

    def state_dict(self) -> dict:
        import torch

        return {"sequence": torch.from_numpy(self.sequence.copy()), "position": self.position}

    def load_state_dict(self, state: dict):
        self.sequence, self.position = state["sequence"].numpy().copy(), int(state["position"])


def exploration_noise(config, act_dim: int, rng: np.random.Generator):
    """The noise source SACConfig.exploration_noise names ("ou" or "pink"); None for "white", which SAC draws
    itself (its original code path, unchanged)."""
    kind = config.exploration_noise
    if kind == "white":
        return None
    if kind == "ou":
        return OrnsteinUhlenbeckNoise(act_dim, config.ou_correlation, rng)
    if kind == "pink":
        return ColoredNoise(act_dim, config.noise_exponent, config.noise_horizon, rng)
    raise ValueError(f"exploration_noise must be one of {NOISE_KINDS}, got {kind!r}")
