"""Chapter 7 exercises. Fill in each TODO, then grade your work with:  softac grade ch07"""
import numpy as np


def ou_step(eps, xi, rho):
    """One step of the standardised Ornstein-Uhlenbeck noise, eq. (standard-ou):
    eps_next = rho eps + sqrt(1 - rho^2) xi.
    eps: the current noise (an array of any shape), xi: fresh N(0, 1) draws of the same shape, rho: the lag-1
    correlation, in [0, 1) (anything else is a ValueError). If eps ~ N(0, 1), eps_next ~ N(0, 1) too, so each step's
    action keeps pi's law at that (mu, sigma) and sigma(s) stays the only exploration scale. Returns an array of
    eps's shape."""
    # TODO: scale the innovation so that the variance stays 1 (rho^2 + ? = 1). DDPG's OU step,
    # x + theta (0 - x) dt + sigma sqrt(dt) xi, has another stationary variance: it is not this one.
    raise NotImplementedError


def history_state(observations, actions, t, k):
    """Eq. (history-state) at step t of an episode:
        s_t = (o_{t-k+1}, ..., o_t, a_{t-k}, ..., a_{t-1}),
    observations: o_0, o_1, ... as an array (at least t + 1 rows, obs_dim columns); actions: a_0, a_1, ... (act_dim
    columns), a_j taken after seeing o_j. Oldest first, all k observations before the k actions, zeros in place of
    o_j and a_j for j < 0 (before the episode's start); flattened into one vector of k * (obs_dim + act_dim) numbers.
    k >= 1."""
    # TODO: at step t the agent has not chosen a_t yet: the newest action in s_t is a_{t-1}. Before the start there
    # is nothing: zeros, not copies of o_0 (and beware: in numpy, index -1 is the episode's last row).
    raise NotImplementedError


def relabel_rewards(old_rewards, x_velocity, actions, target_speed):
    """Rewards under a changed reward function, for transitions stored under Hopper-v5's own:
        old:  r  = v_x + h - 0.001 |a|^2
        new:  r' = -|v_x - v*| + h - 0.001 |a|^2
    v_x: the forward velocity, which the buffer kept (info['x_velocity']); h: the healthy bonus, 1 on every step
    except the one on which the hopper falls, where it is 0 (the buffer did not keep it); a: the stored action;
    v*: target_speed (m/s). old_rewards, x_velocity: (B,), actions: (B, 3) -> r': (B,)."""
    # TODO: which terms carry over unchanged? The stored reward tells you h, if you solve it for h.
    raise NotImplementedError
