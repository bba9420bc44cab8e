"""Chapter 10 exercises. Fill in each TODO, then grade your work with:  softac grade ch10

Every function takes and returns torch tensors. x is a batch (B, n): B rows, n features; the statistics and the
learned scale and shift (the chapter's g and b) are (n,) vectors, one value per feature."""
import torch


def batch_renorm_eval(x, running_mean, running_var, scale, shift, eps):
    """Eq. (brn-eval): batch renormalisation in evaluation mode,
    y = scale * (x - mu) / sqrt(var + eps) + shift, with the running mean mu and variance var.
    Returns y (B, n)."""
    # TODO: which statistics does evaluation use? A row's output must not depend on the other rows of the batch.
    raise NotImplementedError


def batch_renorm_train(x, running_mean, running_var, scale, shift, eps, r_max, d_max, warmed_up):
    """Eq. (brn-train): batch renormalisation in training mode,
    y = scale * ((x - mu_B) / sigma_B * r + d) + shift,  sigma_B = sqrt(var_B + eps),  sigma = sqrt(var + eps),
    r = clip(sigma_B / sigma, 1 / r_max, r_max),  d = clip((mu_B - mu) / sigma, -d_max, d_max),
    with mu_B and var_B the batch's mean and variance over its B rows. During the warm-up (warmed_up False),
    r = 1 and d = 0: plain batch normalisation. Returns y (B, n)."""
    # TODO: the batch's variance divides by B, not B - 1 (as the CrossQ code's). r and d correct toward the running
    # statistics but carry no gradient: detach them (the gradient still flows through mu_B and sigma_B).
    raise NotImplementedError


def running_statistics(running_mean, running_var, x, momentum):
    """Eq. (brn-running): the running statistics after one training forward on x (B, n),
    mu <- mu + m (mu_B - mu),  var <- var + m (var_B - var),  m = momentum (CrossQ: 0.01).
    Returns the new (mean, var), both (n,); the arguments are left unchanged."""
    # TODO: the same biased batch variance as batch_renorm_train. Which way round does m weigh old and new?
    raise NotImplementedError


def crossq_target(rew, terminated, next_q, next_log_pi, alpha, gamma):
    """Eq. (crossq-target): y = r + gamma (1 - terminated) (min_j Q_j(s', a') - alpha log pi(a'|s')).
    rew, terminated, next_log_pi: (B,); next_q: (E, B), the online critics' values at (s', a') from the joint
    forward, which may carry gradient. Returns y (B,), held constant: no gradient may flow through it."""
    # TODO: there is no target network: hold the online critics' values constant. Where does the entropy term sit?
    raise NotImplementedError
