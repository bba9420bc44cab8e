"""Chapter 4: the tanh-squashed Gaussian policy distribution.

An unbounded Gaussian sample u = mu + sigma * eps is squashed by tanh into (-1, 1) and rescaled affinely to
the action bounds: a = center + scale * tanh(u). By the change of variables (eq. tanh-log-prob)

    log pi(a|s) = log N(u; mu, sigma) - sum_i log(1 - tanh(u_i)^2) - sum_i log(scale_i).

log(1 - tanh(u)^2) is computed as 2 (log 2 - u - softplus(-2u)), which is exact and finite for every u;
the naive form becomes log(0) = -inf once tanh(u) rounds to 1 (|u| > 9 or so in float32).
"""
from __future__ import annotations

import math

import torch
import torch.nn.functional as F

LOG_STD_MIN, LOG_STD_MAX = -20.0, 2.0  # sigma in [2e-9, 7.4]: wide, but keeps exp() and 1/sigma finite
_HALF_LOG_2PI = 0.5 * math.log(2 * math.pi)
_LOG_2 = math.log(2.0)


def log_one_minus_tanh_sq(u: torch.Tensor) -> torch.Tensor:
    """log(1 - tanh(u)^2), stably: 1 - tanh^2 = sech^2 = 4 / (e^u + e^-u)^2.  (eq. tanh-correction)"""
    return 2.0 * (_LOG_2 - u - F.softplus(-2.0 * u))


def gaussian_log_prob(noise: torch.Tensor, log_std: torch.Tensor) -> torch.Tensor:
    """log N(mu + sigma eps; mu, sigma) summed over action dims, from eps directly.  (B, A) -> (B,)"""
    return (-0.5 * noise.pow(2) - log_std - _HALF_LOG_2PI).sum(-1)


def squashed_sample(mean, log_std, scale, center, deterministic: bool = False):
    """Reparameterised sample from the tanh-Gaussian rescaled to [center - scale, center + scale].

    mean, log_std: (B, A); scale, center: (A,).  Returns action (B, A) and log pi(action|s) (B,).
    With deterministic=True the action is center + scale * tanh(mean), the evaluation action.
    """
    if deterministic:
        u = mean
        noise = torch.zeros_like(mean)
    else:
        noise = torch.randn_like(mean)
        u = mean + log_std.exp() * noise  # (eq. reparameterisation): gradients flow into mean and log_std
    action = center + scale * torch.tanh(u)
    log_prob = gaussian_log_prob(noise, log_std) - log_one_minus_tanh_sq(u).sum(-1) - torch.log(scale).sum()
    return action, log_prob


def squashed_log_prob(action, mean, log_std, scale, center, eps: float = 1e-6):
    """log pi(action|s) for a given action in the bounds (inverts the squash; for tests and analysis)."""
    y = ((action - center) / scale).clamp(-1 + eps, 1 - eps)
    u = torch.atanh(y)
    noise = (u - mean) / log_std.exp()
    return gaussian_log_prob(noise, log_std) - log_one_minus_tanh_sq(u).sum(-1) - torch.log(scale).sum()
