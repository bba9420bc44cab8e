"""Soft policy iteration, checked as properties over many random finite MDPs."""
import itertools

import numpy as np
import pytest

from softac import tabular as T

# (n_states, n_actions, branching, n_terminal): dense and sparse, with and without terminal states
SHAPES = [(3, 2, None, 0), (6, 3, 2, 0), (10, 4, 3, 2), (25, 2, None, 3)]
ALPHAS = [0.05, 0.5, 2.0]
CASES = [(shape, alpha, seed) for shape in SHAPES for alpha in ALPHAS for seed in range(3)]


def make(shape, seed, gamma=0.9):
    S, A, branching, n_terminal = shape
    return T.random_mdp(S, A, gamma=gamma, seed=seed, branching=branching, n_terminal=n_terminal)


def random_policy(mdp, seed):
    return np.random.default_rng(seed).dirichlet(np.ones(mdp.n_actions), size=mdp.n_states)


@pytest.mark.parametrize("shape,alpha,seed", CASES)
def test_exact_and_iterative_evaluation_agree(shape, alpha, seed):
    mdp = make(shape, seed)
    pi = random_policy(mdp, seed + 100)
    exact = T.soft_policy_evaluation(mdp, pi, alpha)
    iterative = T.soft_policy_evaluation(mdp, pi, alpha, method="iterative", tol=1e-12)
    np.testing.assert_allclose(iterative, exact, atol=1e-9)
    # and the exact answer is a fixed point of the soft Bellman operator
    np.testing.assert_allclose(T.soft_bellman_backup(mdp, exact, pi, alpha), exact, atol=1e-10)


@pytest.mark.parametrize("shape,alpha,seed", CASES[::3])
def test_evaluation_contracts_at_rate_gamma(shape, alpha, seed):
    mdp = make(shape, seed, gamma=0.8)
    pi = random_policy(mdp, seed)
    Q_pi = T.soft_policy_evaluation(mdp, pi, alpha)
    Q = np.random.default_rng(seed).normal(size=Q_pi.shape) * 10
    error0 = np.abs(Q - Q_pi).max()
    for k in range(1, 30):
        Q = T.soft_bellman_backup(mdp, Q, pi, alpha)
        assert np.abs(Q - Q_pi).max() <= mdp.gamma ** k * error0 + 1e-9


@pytest.mark.parametrize("shape,alpha,seed", CASES)
def test_soft_policy_improvement_is_monotone(shape, alpha, seed):
    mdp = make(shape, seed)
    solution = T.soft_policy_iteration(mdp, alpha, pi0=random_policy(mdp, seed))
    for (_, Q_old), (_, Q_new) in zip(solution.history, solution.history[1:]):
        assert np.all(Q_new >= Q_old - 1e-9)


@pytest.mark.parametrize("shape,alpha,seed", CASES)
def test_policy_and_value_iteration_reach_the_same_fixed_point(shape, alpha, seed):
    mdp = make(shape, seed)
    pi_sol = T.soft_policy_iteration(mdp, alpha)
    vi_sol = T.soft_value_iteration(mdp, alpha, tol=1e-12)
    np.testing.assert_allclose(pi_sol.Q, vi_sol.Q, atol=1e-8)
    np.testing.assert_allclose(pi_sol.pi, vi_sol.pi, atol=1e-8)
    # the optimal policy is the softmax of its own soft Q
    np.testing.assert_allclose(T.soft_policy_improvement(pi_sol.Q, alpha), pi_sol.pi, atol=1e-9)


@pytest.mark.parametrize("shape,alpha,seed", CASES[::2])
def test_soft_optimal_policy_beats_random_policies(shape, alpha, seed):
    mdp = make(shape, seed)
    best = T.soft_policy_iteration(mdp, alpha)
    for k in range(10):
        Q = T.soft_policy_evaluation(mdp, random_policy(mdp, 1000 + k), alpha)
        assert np.all(Q <= best.Q + 1e-9)


@pytest.mark.parametrize("seed", range(6))
def test_alpha_zero_value_equals_best_enumerated_deterministic_policy(seed):
    mdp = T.random_mdp(4, 3, gamma=0.9, seed=seed)
    best = np.full(mdp.n_states, -np.inf)
    for actions in itertools.product(range(mdp.n_actions), repeat=mdp.n_states):
        pi = np.eye(mdp.n_actions)[list(actions)]
        V = T.soft_state_value(mdp, T.soft_policy_evaluation(mdp, pi, 0.0), pi, 0.0)
        best = np.maximum(best, V)
    np.testing.assert_allclose(T.soft_policy_iteration(mdp, 0.0).V, best, atol=1e-10)
    np.testing.assert_allclose(T.soft_value_iteration(mdp, 0.0, tol=1e-13).V, best, atol=1e-9)


@pytest.mark.parametrize("seed", range(5))
def test_soft_values_approach_ordinary_values_as_alpha_goes_to_zero(seed):
    mdp = make((10, 4, 3, 2), seed)
    V0 = T.soft_policy_iteration(mdp, 0.0).V
    gaps = []
    for alpha in (1.0, 0.1, 0.01, 0.001):
        V = T.soft_policy_iteration(mdp, alpha).V
        # V0 <= V_alpha <= V0 + alpha log|A| / (1 - gamma): entropy adds at most alpha log|A| a step
        assert np.all(V >= V0 - 1e-9)
        assert np.all(V <= V0 + alpha * np.log(mdp.n_actions) / (1 - mdp.gamma) + 1e-9)
        gaps.append(np.abs(V - V0).max())
    assert all(a >= b for a, b in zip(gaps, gaps[1:])) and gaps[-1] < 0.01


def test_two_goal_world_keeps_both_routes_at_moderate_alpha_and_one_as_alpha_vanishes():
    mdp = T.two_goal_gridworld()
    goals = np.flatnonzero(mdp.terminal)
    reach = lambda alpha: T.reach_probabilities(mdp, T.soft_policy_iteration(mdp, alpha).pi)[mdp.start, goals]
    moderate, greedy = reach(0.02), reach(0.0)
    assert moderate.min() > 0.2
    assert greedy.max() == pytest.approx(1.0)


def test_policy_entropy_goes_from_greedy_towards_uniform_as_alpha_grows():
    # Not monotone state by state in general (future entropy enters Q), but the limits are certain
    # where nothing ends the episode: greedy at alpha -> 0, uniform as alpha -> infinity.
    mdp = make((10, 4, 3, 0), seed=0)
    H = {a: T.policy_entropy(T.soft_policy_iteration(mdp, a).pi).mean() for a in (1e-4, 0.1, 1000.0)}
    assert H[1e-4] < 0.01 < H[0.1] < H[1000.0]
    assert H[1000.0] > 0.999 * np.log(mdp.n_actions)


def test_large_alpha_avoids_termination_because_ending_forfeits_future_entropy():
    mdp = T.slippery_gridworld()
    goal = int(np.flatnonzero(mdp.terminal)[0])
    into_goal = [(s, a) for s in range(mdp.n_states) for a in range(mdp.n_actions)
                 if not mdp.terminal[s] and mdp.P[s, a, goal] > 0.5]
    for alpha, compare in ((0.01, np.greater), (100.0, np.less)):
        pi = T.soft_policy_iteration(mdp, alpha).pi
        assert all(compare(pi[s, a], 1 / mdp.n_actions) for s, a in into_goal), alpha


def test_state_visitation_is_a_distribution_starting_at_start():
    mdp = T.deterministic_gridworld()
    d = T.state_visitation(mdp, T.uniform_policy(mdp), mdp.start)
    assert d.sum() == pytest.approx(1.0) and np.all(d >= 0) and d.argmax() == mdp.start


def test_gamma_one_is_accepted_when_every_policy_terminates_and_values_are_exact():
    # a corridor 0 -> 1 -> 2 -> 3 (terminal): both actions step right, paying r = (0, -1)
    S, alpha, r = 4, 0.5, np.array([0.0, -1.0])
    P = np.zeros((S, 2, S))
    for s in range(S):
        P[s, :, min(s + 1, S - 1)] = 1.0
    mdp = T.FiniteMDP(P, np.tile(r, (S, 1)), 1.0, terminal=[False, False, False, True])
    per_step = alpha * np.log(np.exp(r / alpha).sum())  # the soft value of one step, eq. (soft-value)
    expected = per_step * np.array([3, 2, 1, 0])
    np.testing.assert_allclose(T.soft_policy_iteration(mdp, alpha).V, expected, atol=1e-12)
    np.testing.assert_allclose(T.soft_value_iteration(mdp, alpha).V, expected, atol=1e-9)


def test_gamma_one_is_rejected_when_some_policy_never_terminates():
    with pytest.raises(ValueError, match="terminal"):
        T.two_goal_gridworld(gamma=1.0)  # a policy that keeps walking into a wall never ends


def test_invalid_mdps_are_clear_errors():
    P = np.full((2, 2, 2), 0.5)
    R = np.zeros((2, 2))
    with pytest.raises(ValueError, match="sum to 1"):
        T.FiniteMDP(np.full((2, 2, 2), 0.4), R, 0.9)
    with pytest.raises(ValueError, match=">= 0"):
        T.FiniteMDP(np.array([[[1.5, -0.5]] * 2] * 2), R, 0.9)
    with pytest.raises(ValueError, match="shape"):
        T.FiniteMDP(P, np.zeros((2, 3)), 0.9)
    with pytest.raises(ValueError, match="gamma"):
        T.FiniteMDP(P, R, 1.5)
    with pytest.raises(ValueError, match="gamma"):
        T.FiniteMDP(P, R, 0.0)
    with pytest.raises(ValueError, match="terminal"):
        T.FiniteMDP(P, R, 1.0)  # no terminal state: every policy loops forever
    with pytest.raises(ValueError, match="alpha"):
        T.soft_policy_iteration(T.FiniteMDP(P, R, 0.9), -1.0)
