"""Chapter 3: the temperature as a dual variable.

Instead of fixing alpha, constrain the policy's expected entropy to at least a target H-bar and treat
alpha as the Lagrange multiplier of that constraint:

    (constrained)       max_pi E[sum_t r_t]   s.t.  E_{rho_t}[-log pi_t(a_t|s_t)] >= H-bar  for every t
    (dual-function)     g(alpha) = max_pi E[sum_t r_t - alpha_t log pi_t(a_t|s_t)] - H-bar sum_t alpha_t
    (alpha-star)        alpha* = argmin_{alpha >= 0} g(alpha);  dg/dalpha_t = E_{rho_t}[H(pi_t)] - H-bar (Danskin)
    (temperature-loss)  J(alpha) = E_{s~D, a~pi}[ -alpha (log pi(a|s) + H-bar) ]      (a batch mean)
    (dual-gradient)     dJ/dalpha = H(pi) - H-bar:  alpha falls when entropy is above target, rises below

SAC's update uses the log-alpha surrogate ``log_temperature_loss`` (eq. log-temperature-loss): its gradient
with respect to log_alpha is the same H - H-bar, so the fixed point is the same, but a step moves alpha
multiplicatively (eq. log-temperature-step, for plain gradient descent; SAC runs Adam on it, see
``stationary_minibatch_descent``). The tabular solvers below find the exact finite-horizon multipliers;
``solve_occupancy_program`` solves (constrained) directly, as a convex program in occupancy measures, to check
that g(alpha*) is the constrained maximum (strong duality) without soft DP.
"""
from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from softac.tabular import (FiniteMDP, policy_entropy, soft_policy_evaluation, soft_policy_improvement,
                            soft_policy_iteration, state_visitation, uniform_policy)

__all__ = [
    "target_entropy",
    "temperature_loss",
    "log_temperature_loss",
    "dual_step",
    "entropy_at_temperature",
    "alpha_for_entropy",
    "finite_horizon_soft_dp",
    "state_distributions",
    "expected_entropies",
    "expected_return",
    "dual_function",
    "one_state_dual",
    "paper_temperature_objective",
    "squashed_gaussian_entropy",
    "solve_finite_horizon",
    "solve_occupancy_program",
    "dual_gradient_descent",
    "stationary_alpha_star",
    "stationary_dual_descent",
    "stationary_minibatch_descent",
]


# ------------------------------------------------------------------------------- target entropy
def target_entropy(space, fraction: float = 0.5) -> float:
    """The entropy target H-bar for a Gymnasium action space.

    Box(d): -d, the SAC paper's heuristic (-dim(A)), in nats of differential entropy of the action measured
    in normalised [-1, 1]^d units, where a tanh-squashed policy's entropy is at most d log 2 (see chapter 3).
    Discrete(n): fraction * log(n), 0 < fraction < 1. Beware fractions near 1: the largest average
    entropy a soft-optimal policy can reach may lie below log(n) (see chapter 3), and then alpha grows
    without bound chasing an unreachable target.
    """
    from gymnasium import spaces

    if isinstance(space, spaces.Box):
        if not np.issubdtype(space.dtype, np.floating):
            raise TypeError(f"a Box action space must have a floating dtype for SAC, got {space.dtype}")
        dim = int(np.prod(space.shape))
        if dim == 0:
            raise ValueError(f"the action space has no dimensions: {space}")
        return -float(dim)
    if isinstance(space, spaces.Discrete):
        if space.n < 2:
            raise ValueError(f"a Discrete space needs at least 2 actions to have entropy, got n = {space.n}")
        if not 0.0 < fraction < 1.0:
            raise ValueError(f"fraction must lie in (0, 1) (log n is the maximum entropy), got {fraction}")
        return fraction * math.log(space.n)
    raise TypeError(f"no entropy target for {type(space).__name__} action spaces; use Box or Discrete")


# ------------------------------------------------------------------------------- the losses
def temperature_loss(alpha, log_pi, target_entropy: float):
    """J(alpha) = mean over the batch of -alpha (log pi(a|s) + H-bar).  (eq. temperature-loss)

    alpha: a scalar tensor (or exp(log_alpha)); log_pi: (B,) log-probabilities of fresh policy samples.
    log_pi is detached: this loss moves alpha only, never the policy. A mean, not a sum: under plain
    gradient descent a sum would scale the step by the batch size (under Adam it changes nothing but eps).
    """
    return -(alpha * (log_pi.detach() + target_entropy)).mean()


def log_temperature_loss(log_alpha, log_pi, target_entropy: float):
    """The log-alpha surrogate used by SAC: mean of -log_alpha (log pi + H-bar).  (eq. log-temperature-loss)

    Its gradient in log_alpha is H - H-bar, the same as dJ/dalpha, so the fixed point is unchanged and
    alpha = exp(log_alpha) stays positive without projection.
    """
    return -(log_alpha * (log_pi.detach() + target_entropy)).mean()


def dual_step(alpha: float, entropy: float, target: float, lr: float, parameterisation: str = "alpha") -> float:
    """One step of plain (not Adam) dual gradient descent on alpha.

    "alpha":     alpha <- max(0, alpha - lr (H - H-bar))      (projected onto alpha >= 0)  (eq. dual-gradient)
    "log_alpha": log alpha <- log alpha - lr (H - H-bar)      (multiplicative in alpha)  (eq. log-temperature-step)
    """
    gradient = entropy - target
    if parameterisation == "alpha":
        return max(0.0, alpha - lr * gradient)
    if parameterisation == "log_alpha":
        return float(alpha * np.exp(-lr * gradient))
    raise ValueError(f"parameterisation must be 'alpha' or 'log_alpha', got {parameterisation!r}")


# ------------------------------------------------------------------------------- exact tabular solver
def entropy_at_temperature(Q, weights, alpha: float) -> float:
    """sum_s w(s) H(softmax(Q(s,.)/alpha)): the expected entropy of the Boltzmann policy of Q.
    Non-decreasing in alpha for fixed Q.  Q: (S, A), weights: (S,)"""
    return float(weights @ policy_entropy(soft_policy_improvement(Q, alpha)))


def alpha_for_entropy(Q, weights, target: float, tol: float = 1e-12) -> float:
    """The smallest alpha >= 0 at which the Boltzmann policy of Q has expected entropy >= target.

    0 if the constraint is already met at alpha = 0 (inactive: complementary slackness); found by
    bisection otherwise, since the entropy is monotone in alpha.
    """
    Q, weights = np.asarray(Q, dtype=np.float64), np.asarray(weights, dtype=np.float64)
    if entropy_at_temperature(Q, weights, 0.0) >= target:
        return 0.0
    if target >= math.log(Q.shape[1]):
        raise ValueError(f"target entropy {target:.4f} is not below log|A| = {math.log(Q.shape[1]):.4f}: "
                         "no temperature reaches it")
    lo, hi = 0.0, 1.0
    while entropy_at_temperature(Q, weights, hi) < target:
        lo, hi = hi, 2 * hi
    while hi - lo > tol * max(1.0, hi):
        mid = 0.5 * (lo + hi)
        lo, hi = (mid, hi) if entropy_at_temperature(Q, weights, mid) < target else (lo, mid)
    return hi


def _check_finite_horizon(mdp: FiniteMDP):
    if mdp.terminal.any():
        raise ValueError("the finite-horizon problem runs a fixed number of steps; use an MDP without terminal states")


def finite_horizon_soft_dp(mdp: FiniteMDP, alphas):
    """Backward soft dynamic programming with one temperature per step t = 0..T.  (eq. soft-q-recursion)

    Q_T = r;  Q_t = r + P V_{t+1};  pi_t = softmax(Q_t / alpha_t);  V_t = E_{pi_t}[Q_t - alpha_t log pi_t].
    Returns Q: (T+1, S, A), pi: (T+1, S, A), V: (T+1, S). No discount inside the horizon.
    """
    _check_finite_horizon(mdp)
    alphas = np.asarray(alphas, dtype=np.float64)
    steps, (S, A) = len(alphas), mdp.R.shape
    Q, pi, V = np.zeros((steps, S, A)), np.zeros((steps, S, A)), np.zeros((steps, S))
    V_next = np.zeros(S)
    for t in reversed(range(steps)):
        Q[t] = mdp.R + mdp.P @ V_next
        pi[t] = soft_policy_improvement(Q[t], alphas[t])
        V[t] = (pi[t] * Q[t]).sum(axis=1) + alphas[t] * policy_entropy(pi[t])
        V_next = V[t]
    return Q, pi, V


def state_distributions(mdp: FiniteMDP, pi, mu0) -> np.ndarray:
    """rho_t(s) = Pr(s_t = s) under the time-varying policy pi, from start distribution mu0.  -> (T+1, S)"""
    rho = np.zeros((len(pi), mdp.n_states))
    rho[0] = mu0
    for t in range(len(pi) - 1):
        rho[t + 1] = rho[t] @ np.einsum("sa,sat->st", pi[t], mdp.P)
    return rho


def expected_entropies(rho, pi) -> np.ndarray:
    """E_{s_t ~ rho_t}[H(pi_t(.|s_t))] for each step t.  -> (T+1,)"""
    return np.array([rho[t] @ policy_entropy(pi[t]) for t in range(len(pi))])


def dual_function(mdp: FiniteMDP, alphas, target: float, mu0) -> float:
    """g(alpha) = max_pi Lagrangian = E_{mu0}[V_0] - H-bar sum_t alpha_t.  (eq. dual-function)

    Convex in alpha (a maximum of functions affine in alpha); soft DP finds the maximising policy for every
    start at once. By Danskin's theorem dg/dalpha_t = E_{rho_t}[H(pi_t)] - H-bar at that policy."""
    _, _, V = finite_horizon_soft_dp(mdp, alphas)
    return float(mu0 @ V[0] - target * np.sum(alphas))


def one_state_dual(r, alpha: float, target: float) -> float:
    """The dual g(alpha) = E_{pi*}[r - alpha log pi*] - alpha H-bar of a one-state problem (a bandit), where
    pi* = softmax(r / alpha) maximises the Lagrangian.  (eq. dual-function)   r: (A,)"""
    r = np.asarray(r, dtype=np.float64)[None]
    pi = soft_policy_improvement(r, alpha)
    return float((pi * r).sum() + alpha * (policy_entropy(pi)[0] - target))


def paper_temperature_objective(r, alpha: float, target: float) -> float:
    """E_{pi*}[-alpha log pi* - alpha H-bar] with pi* = softmax(r / alpha): the expression the SAC paper
    minimises over alpha. It omits E_{pi*}[r], which also depends on alpha, so it is NOT the dual: its
    minimiser lies below alpha* (chapter 3 shows a bandit).   r: (A,)"""
    pi = soft_policy_improvement(np.asarray(r, dtype=np.float64)[None], alpha)
    return float(alpha * (policy_entropy(pi)[0] - target))


def squashed_gaussian_entropy(mean: float, std: float, nodes: int = 200) -> float:
    """Differential entropy of a = tanh(u), u ~ N(mean, std^2): one action dimension in normalised (-1, 1)
    units. H(a) = H(u) + E[log(1 - tanh(u)^2)] (change of variables), the expectation by Gauss-Hermite
    quadrature. A diagonal d-dimensional tanh-Gaussian has the sum of its dimensions' entropies, and every
    density on (-1, 1)^d has entropy at most its log-volume d log 2."""
    x, w = np.polynomial.hermite_e.hermegauss(nodes)  # nodes and weights for the weight exp(-x^2 / 2)
    u = mean + std * x
    log_jacobian = 2.0 * (math.log(2.0) - u - np.logaddexp(0.0, -2.0 * u))  # log(1 - tanh(u)^2), stably
    return float(0.5 * math.log(2 * math.pi * math.e * std**2) + (w @ log_jacobian) / w.sum())


@dataclass
class FiniteHorizonSolution:
    alphas: np.ndarray  # (T+1,) the multipliers alpha_t*
    Q: np.ndarray  # (T+1, S, A)
    pi: np.ndarray  # (T+1, S, A)
    rho: np.ndarray  # (T+1, S)
    entropies: np.ndarray  # (T+1,) expected entropy at each step
    expected_return: float  # E[sum_t r_t] under pi (the primal objective)
    dual_value: float  # g(alpha*)
    sweeps: int


def expected_return(mdp: FiniteMDP, pi, rho) -> float:
    """E[sum_t r_t] under the time-varying policy pi (T+1, S, A) with state distributions rho (T+1, S)."""
    return float(sum(rho[t] @ (pi[t] * mdp.R).sum(axis=1) for t in range(len(pi))))


def solve_finite_horizon(mdp: FiniteMDP, horizon: int, target: float, mu0=None,
                         tol: float = 1e-10, max_sweeps: int = 500) -> FiniteHorizonSolution:
    """Exact alpha_t* for the constrained finite-horizon problem (eq. constrained), steps t = 0..horizon.

    Each backward sweep takes Q_t from the multipliers of later steps and sets alpha_t by bisection so that
    the expected entropy under rho_t meets H-bar (alpha_t = 0 where the constraint is inactive); rho_t
    depends on earlier steps' policies, so sweeps repeat until the multipliers stop changing. The fixed
    point satisfies the KKT conditions (pi maximises the Lagrangian; every constraint holds; alpha_t = 0
    wherever it is slack). Its duality gap g(alpha) - E[sum_t r_t] equals sum_t alpha_t (E H_t - H-bar) for
    any alpha, so a zero gap restates complementary slackness; with feasibility it certifies optimality
    by weak duality.
    """
    _check_finite_horizon(mdp)
    mu0 = np.full(mdp.n_states, 1.0 / mdp.n_states) if mu0 is None else np.asarray(mu0, dtype=np.float64)
    steps = horizon + 1
    alphas = np.ones(steps)
    _, pi, _ = finite_horizon_soft_dp(mdp, alphas)
    rho = state_distributions(mdp, pi, mu0)
    for sweep in range(1, max_sweeps + 1):
        new_alphas = alphas.copy()
        V_next = np.zeros(mdp.n_states)
        for t in reversed(range(steps)):
            Q_t = mdp.R + mdp.P @ V_next
            new_alphas[t] = alpha_for_entropy(Q_t, rho[t], target)
            pi_t = soft_policy_improvement(Q_t, new_alphas[t])
            V_next = (pi_t * Q_t).sum(axis=1) + new_alphas[t] * policy_entropy(pi_t)
        Q, pi, _ = finite_horizon_soft_dp(mdp, new_alphas)
        rho = state_distributions(mdp, pi, mu0)
        change = np.abs(new_alphas - alphas).max()
        alphas = new_alphas
        if change < tol:
            break
    else:
        raise RuntimeError(f"the finite-horizon multipliers did not settle in {max_sweeps} sweeps")
    return FiniteHorizonSolution(alphas, Q, pi, rho, expected_entropies(rho, pi), expected_return(mdp, pi, rho),
                                 dual_function(mdp, alphas, target, mu0), sweep)


SLSQP_RUNS, AGREE = 6, 1e-10  # solve_occupancy_program: at most 6 SLSQP runs, until two successes agree to 1e-10


def solve_occupancy_program(mdp: FiniteMDP, horizon: int, target: float, mu0=None):
    """The primal (eq. constrained) solved directly, as a convex program over occupancy measures.

    Variables d_t(s, a) = Pr(s_t = s, a_t = a) >= 0 for t = 0..horizon; maximise sum_t <d_t, r> subject to
    the linear flow constraints sum_a d_0(s, a) = mu0(s), sum_a d_{t+1}(s', a) = sum_{s,a} P(s'|s,a) d_t(s, a),
    and the concave constraints -sum_{s,a} d_t(s,a) log(d_t(s,a) / sum_b d_t(s,b)) >= H-bar. Solved with
    scipy's SLSQP from the uniform policy's occupancy (strictly feasible when H-bar < log|A|), restarted where it
    stalls until two runs agree (below). It uses no
    soft DP and no multipliers, so its optimum is an independent check of g(alpha*) (strong duality).
    Small problems only (a few hundred variables): on larger ones SLSQP can stop short, and then this raises.
    Returns (optimal return, d: (T+1, S, A)).
    """
    from scipy.optimize import minimize

    _check_finite_horizon(mdp)
    mu0 = np.full(mdp.n_states, 1.0 / mdp.n_states) if mu0 is None else np.asarray(mu0, dtype=np.float64)
    (S, A), steps = mdp.R.shape, horizon + 1
    if not target < math.log(A):
        raise ValueError(f"target entropy {target:.4f} is not below log|A| = {math.log(A):.4f}: no strictly feasible policy")
    flow = np.zeros((steps, S, steps, S, A))  # row (t, s'), column (t, s, a)
    for t in range(steps):
        flow[t, np.arange(S), t, np.arange(S), :] = 1.0  # sum_a d_t(s', a)
        if t:
            flow[t, :, t - 1] = -mdp.P.transpose(2, 0, 1)  # - sum_{s,a} P(s'|s,a) d_{t-1}(s, a)
    flow = flow.reshape(steps * S, steps * S * A)
    flow_rhs = np.concatenate([mu0, np.zeros(horizon * S)])

    def log_conditional(x):  # log pi_t(a|s) = log(d_t(s,a) / sum_b d_t(s,b)); a floor keeps 0 log 0 at 0
        d = np.maximum(x.reshape(steps, S, A), 1e-300)
        return np.log(d) - np.log(d.sum(axis=2, keepdims=True))

    def entropy_gaps(x):  # (T+1,) expected entropy at each step minus H-bar: must be >= 0
        return -(x.reshape(steps, S, A) * log_conditional(x)).sum(axis=(1, 2)) - target

    def entropy_gaps_jacobian(x):  # d/d d_t(s,a) of the step-t conditional entropy is -log pi_t(a|s)
        jacobian = np.zeros((steps, steps, S, A))
        jacobian[np.arange(steps), np.arange(steps)] = -log_conditional(x)
        return jacobian.reshape(steps, -1)

    uniform = np.full((steps, S, A), 1.0 / A)
    start = uniform_occupancy = (state_distributions(mdp, uniform, mu0)[:, :, None] * uniform).ravel()
    reward = np.broadcast_to(mdp.R, (steps, S, A)).ravel()
    constraints = [dict(type="eq", fun=lambda x: flow @ x - flow_rhs, jac=lambda x: flow),
                   dict(type="ineq", fun=entropy_gaps, jac=entropy_gaps_jacobian)]
    # SLSQP can stall short of the optimum ("positive directional derivative for linesearch") or stop a little
    # below it, and where depends on float rounding (the BLAS's thread count changed it). So it restarts from
    # halfway between its last point and the uniform policy's occupancy (strictly feasible: the flow is linear and
    # each entropy concave; off the boundary, with a fresh quasi-Newton matrix) until two runs that succeed agree.
    best = None
    for _ in range(SLSQP_RUNS):
        result = minimize(lambda x: -reward @ x, start, jac=lambda x: -reward, method="SLSQP",
                          bounds=[(0.0, 1.0)] * start.size, constraints=constraints,
                          options=dict(ftol=1e-12, maxiter=2000))
        if result.success:
            agreed = best is not None and abs(result.fun - best.fun) <= AGREE
            best = result if best is None or result.fun < best.fun else best
            if agreed:
                break
        start = 0.5 * (result.x + uniform_occupancy)
    if best is None:
        raise RuntimeError(f"SLSQP did not solve the occupancy program in {SLSQP_RUNS} runs: {result.message}")
    result = best
    return float(reward @ result.x), result.x.reshape(steps, S, A)


def dual_gradient_descent(mdp: FiniteMDP, horizon: int, target: float, mu0=None, lr: float = 0.5,
                          steps: int = 2000, alpha0: float = 1.0, parameterisation: str = "alpha"):
    """Dual gradient descent: solve the inner (soft) problem exactly for the current alphas, then take one
    step of eq. (dual-gradient) on every alpha_t. Returns (alpha history (steps+1, T+1), entropy history)."""
    _check_finite_horizon(mdp)
    mu0 = np.full(mdp.n_states, 1.0 / mdp.n_states) if mu0 is None else np.asarray(mu0, dtype=np.float64)
    alphas = np.full(horizon + 1, float(alpha0))
    alpha_history, entropy_history = [alphas.copy()], []
    for _ in range(steps):
        _, pi, _ = finite_horizon_soft_dp(mdp, alphas)
        entropies = expected_entropies(state_distributions(mdp, pi, mu0), pi)
        alphas = np.array([dual_step(a, h, target, lr, parameterisation) for a, h in zip(alphas, entropies)])
        alpha_history.append(alphas.copy())
        entropy_history.append(entropies)
    return np.array(alpha_history), np.array(entropy_history)


# ------------------------------------------------------------------------------- the stationary version
def _stationary_entropy(mdp: FiniteMDP, pi, mu0) -> float:
    return float(state_visitation(mdp, pi, mu0) @ policy_entropy(pi))


def stationary_alpha_star(mdp: FiniteMDP, target: float, mu0=None, tol: float = 1e-9) -> float:
    """The single alpha* at which the soft-optimal policy's entropy, averaged over its own discounted state
    visitation from mu0, equals H-bar (0 if inactive). Bisection; raises if the entropy is not monotone
    enough for bisection to land on the target."""
    mu0 = np.full(mdp.n_states, 1.0 / mdp.n_states) if mu0 is None else np.asarray(mu0, dtype=np.float64)
    entropy = lambda alpha: _stationary_entropy(mdp, soft_policy_iteration(mdp, alpha).pi, mu0)
    if entropy(0.0) >= target:
        return 0.0
    lo, hi = 0.0, 1.0
    while entropy(hi) < target:
        lo, hi = hi, 2 * hi
        if hi > 1e6:
            raise ValueError(f"no alpha up to 1e6 reaches the entropy target {target}: it is unreachable here")
    while hi - lo > tol * max(1.0, hi):
        mid = 0.5 * (lo + hi)
        lo, hi = (mid, hi) if entropy(mid) < target else (lo, mid)
    if abs(entropy(hi) - target) > 1e-6:
        raise RuntimeError("bisection did not land on the target: entropy is not monotone in alpha here")
    return hi


def stationary_dual_descent(mdp: FiniteMDP, target: float | None, iterations: int, lr: float = 0.5,
                            alpha0: float = 1.0, parameterisation: str = "log_alpha", mu0=None):
    """Truncated dual descent, the tabular analogue of SAC: each iteration does one soft policy evaluation
    and improvement at the current alpha, then ONE step on alpha (eq. dual-gradient). With target=None alpha
    stays fixed at alpha0. Returns a dict of per-iteration arrays: alpha, entropy, expected return."""
    mu0 = np.full(mdp.n_states, 1.0 / mdp.n_states) if mu0 is None else np.asarray(mu0, dtype=np.float64)
    alpha, pi = float(alpha0), uniform_policy(mdp)
    log = {"alpha": [], "entropy": [], "return": []}
    for _ in range(iterations):
        pi = soft_policy_improvement(soft_policy_evaluation(mdp, pi, alpha), alpha)
        entropy = float(state_visitation(mdp, pi, mu0) @ policy_entropy(pi))
        plain_value = (pi * soft_policy_evaluation(mdp, pi, 0.0)).sum(axis=1)  # reward only, no bonus
        log["alpha"].append(alpha)
        log["entropy"].append(entropy)
        log["return"].append(float(mu0 @ plain_value))
        if target is not None:
            alpha = dual_step(alpha, entropy, target, lr, parameterisation)
    return {k: np.array(v) for k, v in log.items()}


def stationary_minibatch_descent(mdp: FiniteMDP, target: float, iterations: int, lr: float = 3e-4,
                                 alpha0: float = 1.0, optimizer: str = "adam", batch_size: int = 256,
                                 seed: int = 0, mu0=None):
    """The temperature step as SAC takes it, on a finite MDP: each iteration does one soft policy evaluation
    and improvement at the current alpha, samples batch_size states from the policy's discounted visitation
    and one action in each, and takes one optimizer step (Adam, SAC's choice, or plain "sgd") on
    log_temperature_loss (eq. log-temperature-loss) of those log-probabilities. Only the entropy estimate
    is noisy here: the critic and the policy are exact.
    Returns per-iteration arrays: alpha, entropy (exact, visitation-weighted) and entropy_estimate (batch)."""
    import torch

    mu0 = np.full(mdp.n_states, 1.0 / mdp.n_states) if mu0 is None else np.asarray(mu0, dtype=np.float64)
    rng = np.random.default_rng(seed)
    log_alpha = torch.tensor(math.log(alpha0), dtype=torch.float64, requires_grad=True)
    optimizers = {"adam": torch.optim.Adam, "sgd": torch.optim.SGD}
    if optimizer not in optimizers:
        raise ValueError(f"optimizer must be 'adam' or 'sgd', got {optimizer!r}")
    step = optimizers[optimizer]([log_alpha], lr=lr)
    pi = uniform_policy(mdp)
    log = {"alpha": np.zeros(iterations), "entropy": np.zeros(iterations), "entropy_estimate": np.zeros(iterations)}
    for i in range(iterations):
        alpha = float(log_alpha.detach().exp())
        pi = soft_policy_improvement(soft_policy_evaluation(mdp, pi, alpha), alpha)
        visitation = state_visitation(mdp, pi, mu0)
        states = rng.choice(mdp.n_states, size=batch_size, p=visitation)
        cumulative = np.cumsum(pi[states], axis=1)
        actions = np.minimum((rng.random((batch_size, 1)) > cumulative).sum(axis=1), mdp.n_actions - 1)
        log_pi = torch.from_numpy(np.log(pi[states, actions]))
        loss = log_temperature_loss(log_alpha, log_pi, target)
        step.zero_grad()
        loss.backward()
        step.step()
        log["alpha"][i], log["entropy"][i] = alpha, visitation @ policy_entropy(pi)
        log["entropy_estimate"][i] = -float(log_pi.mean())
    return log
