"""Chapter 1 exercises, completed. Grade with: softac grade ch01 --target solutions"""
import math

import numpy as np


def softmax_policy(rewards, alpha):
    """The Boltzmann policy pi(a) proportional to exp(r(a)/alpha), over the last axis. alpha > 0."""
    r = np.asarray(rewards, dtype=np.float64)
    shifted = (r - r.max(axis=-1, keepdims=True)) / alpha  # every exponent <= 0: no overflow
    weights = np.exp(shifted)
    return weights / weights.sum(axis=-1, keepdims=True)


def soft_value(rewards, alpha):
    """alpha * log sum_a exp(r(a)/alpha) over the last axis, without overflow. alpha > 0."""
    r = np.asarray(rewards, dtype=np.float64)
    r_max = r.max(axis=-1)
    return r_max + alpha * np.log(np.exp((r - r_max[..., None]) / alpha).sum(axis=-1))


def gaussian_entropy(log_std):
    """Differential entropy (nats) of a diagonal Gaussian with the given log standard deviations."""
    log_std = np.asarray(log_std, dtype=np.float64)
    return log_std.sum(axis=-1) + 0.5 * log_std.shape[-1] * math.log(2 * math.pi * math.e)
