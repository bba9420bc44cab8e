"""Chapter 10 exercises, completed. Grade them with:  softac grade ch10 --target solutions

Every function takes and returns torch tensors. x is a batch (B, n): B rows, n features; the statistics and the
learned scale and shift (the chapter's g and b) are (n,) vectors, one value per feature."""
import torch


def batch_renorm_eval(x, running_mean, running_var, scale, shift, eps):
    """Eq. (brn-eval): batch renormalisation in evaluation mode,
    y = scale * (x - mu) / sqrt(var + eps) + shift, with the running mean mu and variance var.
    Returns y (B, n)."""
    x_hat = (x - running_mean) / torch.sqrt(running_var + eps)
    return scale * x_hat + shift


def batch_renorm_train(x, running_mean, running_var, scale, shift, eps, r_max, d_max, warmed_up):
    """Eq. (brn-train): batch renormalisation in training mode,
    y = scale * ((x - mu_B) / sigma_B * r + d) + shift,  sigma_B = sqrt(var_B + eps),  sigma = sqrt(var + eps),
    r = clip(sigma_B / sigma, 1 / r_max, r_max),  d = clip((mu_B - mu) / sigma, -d_max, d_max),
    with mu_B and var_B the batch's mean and variance over its B rows. During the warm-up (warmed_up False),
    r = 1 and d = 0: plain batch normalisation. Returns y (B, n)."""
    batch_mean = x.mean(dim=0)
    batch_var = x.var(dim=0, unbiased=False)
    batch_std = torch.sqrt(batch_var + eps)
    x_hat = (x - batch_mean) / batch_std
    if warmed_up:
        running_std = torch.sqrt(running_var + eps)
        r = (batch_std / running_std).clamp(1.0 / r_max, r_max).detach()
        d = ((batch_mean - running_mean) / running_std).clamp(-d_max, d_max).detach()
        x_hat = x_hat * r + d
    return scale * x_hat + shift


def running_statistics(running_mean, running_var, x, momentum):
    """Eq. (brn-running): the running statistics after one training forward on x (B, n),
    mu <- mu + m (mu_B - mu),  var <- var + m (var_B - var),  m = momentum (CrossQ: 0.01).
    Returns the new (mean, var), both (n,); the arguments are left unchanged."""
    batch_mean = x.mean(dim=0)
    batch_var = x.var(dim=0, unbiased=False)
    return (running_mean + momentum * (batch_mean - running_mean),
            running_var + momentum * (batch_var - running_var))


def crossq_target(rew, terminated, next_q, next_log_pi, alpha, gamma):
    """Eq. (crossq-target): y = r + gamma (1 - terminated) (min_j Q_j(s', a') - alpha log pi(a'|s')).
    rew, terminated, next_log_pi: (B,); next_q: (E, B), the online critics' values at (s', a') from the joint
    forward, which may carry gradient. Returns y (B,), held constant: no gradient may flow through it."""
    next_v = next_q.detach().min(dim=0).values - alpha * next_log_pi
    return rew + gamma * (1.0 - terminated) * next_v
