"""Chapter 3 exercises, completed. Grade with: softac grade ch03 --target solutions"""
import numpy as np


def temperature_loss(log_alpha, log_pi, target_entropy):
    """SAC's temperature loss in the log-alpha form: batch mean of -log_alpha (log pi + H-bar). Torch tensors."""
    return -(log_alpha * (log_pi.detach() + target_entropy)).mean()


def dual_step(alpha, entropy, target, lr):
    """One projected dual-gradient step on alpha: alpha <- max(0, alpha - lr (H - H-bar))."""
    return max(0.0, alpha - lr * (entropy - target))


def _expected_entropy(Q, weights, alpha):
    if alpha == 0.0:
        return 0.0
    logits = (Q - Q.max(axis=1, keepdims=True)) / alpha
    p = np.exp(logits)
    p /= p.sum(axis=1, keepdims=True)
    return float(weights @ -(p * np.log(np.where(p > 0, p, 1.0))).sum(axis=1))


def alpha_by_bisection(Q, weights, target, tol=1e-10):
    """The alpha >= 0 at which sum_s w(s) H(softmax(Q(s,.)/alpha)) = target (0 if target <= 0)."""
    if target <= 0:
        return 0.0
    lo, hi = 0.0, 1.0
    while _expected_entropy(Q, weights, hi) < target:
        lo, hi = hi, 2 * hi
    while hi - lo > tol:
        mid = 0.5 * (lo + hi)
        lo, hi = (mid, hi) if _expected_entropy(Q, weights, mid) < target else (lo, mid)
    return hi
