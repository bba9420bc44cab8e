"""Chapter 2: soft policy iteration on finite MDPs, where every claim can be checked exactly.

Conventions. States s in {0..S-1}, actions a in {0..A-1}. ``P[s, a, s']`` are transition
probabilities and ``R[s, a]`` expected rewards. A policy is an array ``pi[s, a]`` whose rows sum to 1.
Terminal states end the episode: their value is 0 and they earn no entropy bonus (their rows of P
and R are ignored). alpha = 0 is the ordinary (hard-max) case throughout, not a division by zero.

The equations, as numbered in the book:

    (soft-bellman)      (T^pi Q)(s,a) = r(s,a) + gamma * E_{s'~P}[ V(s') ]
    (soft-state-value)  V(s) = E_{a~pi}[ Q(s,a) - alpha * log pi(a|s) ]
    (soft-improvement)  pi_new(a|s) = exp(Q(s,a)/alpha) / sum_b exp(Q(s,b)/alpha)
    (soft-optimal-value) V*(s) = alpha * log sum_a exp(Q*(s,a)/alpha)
"""
from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from softac.maxent import check_alpha

__all__ = [
    "FiniteMDP",
    "GridMDP",
    "policy_entropy",
    "soft_state_value",
    "soft_bellman_backup",
    "soft_policy_evaluation",
    "soft_policy_improvement",
    "soft_policy_iteration",
    "soft_value_iteration",
    "uniform_policy",
    "state_visitation",
    "reach_probabilities",
    "random_mdp",
    "grid_mdp",
    "deterministic_gridworld",
    "slippery_gridworld",
    "two_goal_gridworld",
]

_PROB_TOL = 1e-8


class FiniteMDP:
    """A finite MDP (P, R, gamma) with optional terminal states.

    P: (S, A, S) transition probabilities; R: (S, A) expected rewards; gamma in (0, 1];
    terminal: (S,) bool mask of states that end the episode. gamma = 1 is accepted only if every
    policy reaches a terminal state with probability 1 (otherwise values can be infinite).
    """

    def __init__(self, P, R, gamma: float, terminal=None):
        P = np.asarray(P, dtype=np.float64)
        R = np.asarray(R, dtype=np.float64)
        if P.ndim != 3 or P.shape[0] != P.shape[2]:
            raise ValueError(f"P must have shape (S, A, S), got {P.shape}")
        S, A, _ = P.shape
        if R.shape != (S, A):
            raise ValueError(f"R must have shape (S, A) = {(S, A)} to match P, got {R.shape}")
        if not (np.all(np.isfinite(P)) and np.all(np.isfinite(R))):
            raise ValueError("P and R must be finite (no nan or inf)")
        if np.any(P < 0):
            s, a, t = np.argwhere(P < 0)[0]
            raise ValueError(f"transition probabilities must be >= 0; P[{s}, {a}, {t}] = {P[s, a, t]}")
        row_sums = P.sum(axis=2)
        if not np.allclose(row_sums, 1.0, atol=_PROB_TOL):
            s, a = np.argwhere(~np.isclose(row_sums, 1.0, atol=_PROB_TOL))[0]
            raise ValueError(f"transition probabilities must sum to 1; P[{s}, {a}, :] sums to {row_sums[s, a]}")
        gamma = float(gamma)
        if not (0.0 < gamma <= 1.0):
            raise ValueError(f"gamma must lie in (0, 1], got {gamma}")
        terminal = np.zeros(S, dtype=bool) if terminal is None else np.asarray(terminal, dtype=bool)
        if terminal.shape != (S,):
            raise ValueError(f"terminal must be a boolean mask of shape ({S},), got {terminal.shape}")
        self.P, self.R, self.gamma, self.terminal = P, R, gamma, terminal
        if gamma == 1.0 and not self._every_policy_terminates():
            raise ValueError("gamma = 1 needs every policy to reach a terminal state with probability 1; "
                             "some policy can stay among non-terminal states forever")

    @property
    def n_states(self) -> int:
        return self.P.shape[0]

    @property
    def n_actions(self) -> int:
        return self.P.shape[1]

    def _every_policy_terminates(self) -> bool:
        # A policy can avoid termination forever iff some non-empty set C of non-terminal states is
        # closed: every s in C has an action whose successors all lie in C. Find the largest such C.
        closed = ~self.terminal
        while True:
            mass_inside = self.P[:, :, closed].sum(axis=2)  # (S, A)
            can_stay = (mass_inside >= 1.0 - _PROB_TOL).any(axis=1)
            shrunk = closed & can_stay
            if np.array_equal(shrunk, closed):
                return not closed.any()
            closed = shrunk

    def check_policy(self, pi) -> np.ndarray:
        pi = np.asarray(pi, dtype=np.float64)
        if pi.shape != (self.n_states, self.n_actions):
            raise ValueError(f"pi must have shape (S, A) = {(self.n_states, self.n_actions)}, got {pi.shape}")
        if np.any(pi < 0) or not np.allclose(pi.sum(axis=1), 1.0, atol=1e-8):
            raise ValueError("each row of pi must be a probability distribution over actions")
        return pi


def uniform_policy(mdp: FiniteMDP) -> np.ndarray:
    return np.full((mdp.n_states, mdp.n_actions), 1.0 / mdp.n_actions)


def policy_entropy(pi) -> np.ndarray:
    """H(pi(.|s)) for each state, in nats, with 0 log 0 = 0.  pi: (S, A) -> (S,)"""
    pi = np.asarray(pi, dtype=np.float64)
    return -np.where(pi > 0, pi * np.log(np.where(pi > 0, pi, 1.0)), 0.0).sum(axis=1)


def soft_state_value(mdp: FiniteMDP, Q, pi, alpha: float) -> np.ndarray:
    """V(s) = E_{a~pi}[Q(s,a) - alpha log pi(a|s)], and 0 at terminal states.  (eq. soft-state-value)"""
    alpha = check_alpha(alpha)
    V = (pi * Q).sum(axis=1) + alpha * policy_entropy(pi)
    return np.where(mdp.terminal, 0.0, V)


def soft_bellman_backup(mdp: FiniteMDP, Q, pi, alpha: float) -> np.ndarray:
    """One application of the soft Bellman operator T^pi.  (eq. soft-bellman)   Q: (S, A) -> (S, A)"""
    return mdp.R + mdp.gamma * mdp.P @ soft_state_value(mdp, Q, pi, alpha)


def soft_policy_evaluation(mdp: FiniteMDP, pi, alpha: float, method: str = "exact",
                           tol: float = 1e-12, max_iter: int = 100_000, return_errors: bool = False):
    """Q^pi, the fixed point of T^pi.  pi: (S, A) -> Q: (S, A)

    method="exact" solves the linear system (I - gamma P Pi) Q = R + gamma alpha P H_pi;
    method="iterative" applies soft Bellman backups from Q = 0 until successive iterates differ by < tol
    (with return_errors=True it also returns the sup-norm change at each backup).
    """
    pi = mdp.check_policy(pi)
    alpha = check_alpha(alpha)
    S, A = mdp.n_states, mdp.n_actions
    if method == "exact":
        live = (~mdp.terminal).astype(np.float64)
        # Pi maps Q (flattened, SA) to E_pi[Q(s, .)] for live states: Pi[s, s*A + a] = pi(a|s) live(s)
        Pi = np.zeros((S, S * A))
        Pi[np.repeat(np.arange(S), A), np.arange(S * A)] = (pi * live[:, None]).ravel()
        P_flat = mdp.P.reshape(S * A, S)
        lhs = np.eye(S * A) - mdp.gamma * P_flat @ Pi
        rhs = mdp.R.ravel() + mdp.gamma * alpha * P_flat @ (live * policy_entropy(pi))
        return np.linalg.solve(lhs, rhs).reshape(S, A)
    if method == "iterative":
        Q, errors = np.zeros((S, A)), []
        for _ in range(max_iter):
            Q_next = soft_bellman_backup(mdp, Q, pi, alpha)
            errors.append(float(np.abs(Q_next - Q).max()))
            Q = Q_next
            if errors[-1] < tol:
                break
        else:
            raise RuntimeError(f"soft policy evaluation did not converge in {max_iter} backups")
        return (Q, errors) if return_errors else Q
    raise ValueError(f"method must be 'exact' or 'iterative', got {method!r}")


def soft_policy_improvement(Q, alpha: float) -> np.ndarray:
    """pi_new(.|s) proportional to exp(Q(s,.)/alpha), computed stably.  (eq. soft-improvement)

    alpha = 0 gives the greedy policy (all mass on the first maximiser).  Q: (S, A) -> pi: (S, A)
    """
    alpha = check_alpha(alpha)
    Q = np.asarray(Q, dtype=np.float64)
    if alpha == 0.0:
        return np.eye(Q.shape[1])[Q.argmax(axis=1)]
    logits = (Q - Q.max(axis=1, keepdims=True)) / alpha  # every exponent <= 0: no overflow
    weights = np.exp(logits)
    return weights / weights.sum(axis=1, keepdims=True)


def _soft_max_value(Q, alpha: float) -> np.ndarray:
    """alpha * logsumexp(Q(s,.)/alpha), or max_a Q(s,a) at alpha = 0.  (eq. soft-optimal-value)"""
    q_max = Q.max(axis=1)
    if alpha == 0.0:
        return q_max
    return q_max + alpha * np.log(np.exp((Q - q_max[:, None]) / alpha).sum(axis=1))


@dataclass
class SoftSolution:
    """The soft-optimal Q, V and pi of an MDP, with the iterates that led there."""

    Q: np.ndarray
    V: np.ndarray
    pi: np.ndarray
    history: list = field(default_factory=list)


def soft_policy_iteration(mdp: FiniteMDP, alpha: float, pi0=None, tol: float = 1e-10,
                          max_iter: int = 1000) -> SoftSolution:
    """Alternate exact soft policy evaluation and soft policy improvement until the policy is stable.

    history[k] = (pi_k, Q^{pi_k}); the last entry is the converged pair.
    """
    alpha = check_alpha(alpha)
    pi = uniform_policy(mdp) if pi0 is None else mdp.check_policy(pi0)
    history = []
    for _ in range(max_iter):
        Q = soft_policy_evaluation(mdp, pi, alpha)
        history.append((pi, Q))
        pi_new = soft_policy_improvement(Q, alpha)
        if np.abs(pi_new - pi).max() < tol:
            break
        pi = pi_new
    else:
        raise RuntimeError(f"soft policy iteration did not converge in {max_iter} iterations")
    return SoftSolution(Q, soft_state_value(mdp, Q, pi, alpha), pi, history)


def soft_value_iteration(mdp: FiniteMDP, alpha: float, tol: float = 1e-10,
                         max_iter: int = 1_000_000) -> SoftSolution:
    """Iterate Q <- R + gamma P V(Q) with V = alpha logsumexp(Q/alpha): an independent route to the
    soft-optimal fixed point.  history holds the sup-norm change at each sweep."""
    alpha = check_alpha(alpha)
    Q, history = np.zeros((mdp.n_states, mdp.n_actions)), []
    for _ in range(max_iter):
        V = np.where(mdp.terminal, 0.0, _soft_max_value(Q, alpha))
        Q_next = mdp.R + mdp.gamma * mdp.P @ V
        history.append(float(np.abs(Q_next - Q).max()))
        Q = Q_next
        if history[-1] < tol:
            break
    else:
        raise RuntimeError(f"soft value iteration did not converge in {max_iter} sweeps")
    V = np.where(mdp.terminal, 0.0, _soft_max_value(Q, alpha))
    return SoftSolution(Q, V, soft_policy_improvement(Q, alpha), history)


def _policy_transitions(mdp: FiniteMDP, pi) -> np.ndarray:
    """P_pi[s, s'] = sum_a pi(a|s) P(s'|s,a), with terminal rows zeroed (the episode stops there)."""
    P_pi = np.einsum("sa,sat->st", pi, mdp.P)
    P_pi[mdp.terminal] = 0.0
    return P_pi


def state_visitation(mdp: FiniteMDP, pi, start) -> np.ndarray:
    """Normalised discounted state visitation d(s) proportional to sum_t gamma^t Pr(s_t = s) from ``start``
    (a state index or a distribution over states)."""
    mu0 = np.eye(mdp.n_states)[start] if np.isscalar(start) else np.asarray(start, dtype=np.float64)
    visits = np.linalg.solve((np.eye(mdp.n_states) - mdp.gamma * _policy_transitions(mdp, pi)).T, mu0)
    return visits / visits.sum()


def reach_probabilities(mdp: FiniteMDP, pi) -> np.ndarray:
    """B[s, t] = probability that the episode started in s ends in terminal state t (undiscounted)."""
    P_pi = _policy_transitions(mdp, pi)
    live = ~mdp.terminal
    B = np.eye(mdp.n_states)[:, mdp.terminal] * 1.0  # a terminal state has already ended in itself
    # for live states: B_live = P_live,live B_live + P_live,term  =>  (I - P_ll) B_live = P_lt
    P_ll = P_pi[np.ix_(live, live)]
    P_lt = P_pi[np.ix_(live, mdp.terminal)]
    B[live] = np.linalg.solve(np.eye(live.sum()) - P_ll, P_lt)
    out = np.zeros((mdp.n_states, mdp.n_states))
    out[:, mdp.terminal] = B
    return out


def random_mdp(n_states: int, n_actions: int, gamma: float = 0.9, seed: int = 0,
               branching: int | None = None, n_terminal: int = 0) -> FiniteMDP:
    """A random MDP: each (s, a) moves to ``branching`` random successors (all states if None) with
    Dirichlet probabilities; rewards are standard normal; the last n_terminal states are terminal."""
    rng = np.random.default_rng(seed)
    k = n_states if branching is None else min(branching, n_states)
    P = np.zeros((n_states, n_actions, n_states))
    for s in range(n_states):
        for a in range(n_actions):
            successors = rng.choice(n_states, size=k, replace=False)
            P[s, a, successors] = rng.dirichlet(np.ones(k))
    R = rng.normal(size=(n_states, n_actions))
    terminal = np.zeros(n_states, dtype=bool)
    if n_terminal:
        terminal[-n_terminal:] = True
    return FiniteMDP(P, R, gamma, terminal)


# ----------------------------------------------------------------------------------------- gridworlds
MOVES = {"up": (-1, 0), "down": (1, 0), "left": (0, -1), "right": (0, 1)}


class GridMDP(FiniteMDP):
    """A FiniteMDP on the open cells of a grid, with a map back to (row, col) for plotting."""

    def __init__(self, P, R, gamma, terminal, cells, shape, start, layout):
        super().__init__(P, R, gamma, terminal)
        self.cells, self.shape, self.start, self.layout = cells, shape, start, layout

    def to_grid(self, values, fill=np.nan) -> np.ndarray:
        """Place per-state values on the grid (walls get ``fill``): (S,) -> (rows, cols)."""
        grid = np.full(self.shape, fill, dtype=np.float64)
        for s, (r, c) in enumerate(self.cells):
            grid[r, c] = values[s]
        return grid


def grid_mdp(layout: list[str], goals: dict[str, float], step_reward: float = -0.01,
             slip: float = 0.0, gamma: float = 0.95) -> GridMDP:
    """A gridworld from an ASCII map: '.' open, '#' wall, 'S' start, goal letters from ``goals``.

    Actions: up, down, left, right. With probability ``slip`` the move is replaced by a uniformly
    random one (which may be the intended one). Bumping into a wall or the edge leaves the agent in
    place. Entering a goal pays its reward and ends the episode; every move also pays ``step_reward``.
    """
    if not 0.0 <= slip <= 1.0:
        raise ValueError(f"slip must be a probability in [0, 1], got {slip}")
    rows, cols = len(layout), len(layout[0])
    if any(len(line) != cols for line in layout):
        raise ValueError("every row of the layout must have the same length")
    cells = [(r, c) for r in range(rows) for c in range(cols) if layout[r][c] != "#"]
    index = {cell: i for i, cell in enumerate(cells)}
    unknown = {ch for line in layout for ch in line} - set(".#S") - set(goals)
    if unknown:
        raise ValueError(f"unknown layout characters {sorted(unknown)}; goals are {sorted(goals)}")
    starts = [index[(r, c)] for r, c in cells if layout[r][c] == "S"]
    if len(starts) != 1:
        raise ValueError("the layout needs exactly one start cell 'S'")
    S, A = len(cells), len(MOVES)
    terminal = np.array([layout[r][c] in goals for r, c in cells])
    move_to = np.zeros((S, A), dtype=int)
    for s, (r, c) in enumerate(cells):
        for a, (dr, dc) in enumerate(MOVES.values()):
            target = (r + dr, c + dc)
            move_to[s, a] = index.get(target, s)  # walls and edges are not in index: stay put
    P = np.zeros((S, A, S))
    for s in range(S):
        for a in range(A):
            P[s, a, move_to[s, a]] += 1.0 - slip
            for b in range(A):
                P[s, a, move_to[s, b]] += slip / A
    goal_reward = np.array([goals.get(layout[r][c], 0.0) for r, c in cells])
    R = step_reward + P @ goal_reward
    return GridMDP(P, R, gamma, terminal, cells, (rows, cols), starts[0], layout)


def deterministic_gridworld(gamma: float = 0.95) -> GridMDP:
    return grid_mdp(["S...#",
                     ".##.#",
                     "....G"], goals={"G": 1.0}, gamma=gamma)


def slippery_gridworld(slip: float = 0.2, gamma: float = 0.95) -> GridMDP:
    return grid_mdp(["S....",
                     ".###.",
                     "....G"], goals={"G": 1.0}, slip=slip, gamma=gamma)


def two_goal_gridworld(gamma: float = 0.95, second_goal: float = 0.98) -> GridMDP:
    """Two exits at equal distance from the start; B pays slightly less than A."""
    return grid_mdp(["A.....B",
                     ".#####.",
                     "...S..."], goals={"A": 1.0, "B": second_goal}, gamma=gamma)
