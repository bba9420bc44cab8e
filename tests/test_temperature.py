"""The temperature as a dual variable: exact multipliers, dual descent, signs and targets."""
import math

import numpy as np
import pytest
import torch
from gymnasium import spaces

from softac import tabular as T
from softac import temperature as K

MDPS = [(S, A, seed) for S, A in ((4, 2), (8, 3), (12, 4)) for seed in range(3)]


def mdp_of(S, A, seed):
    return T.random_mdp(S, A, gamma=0.9, seed=seed, branching=3)


@pytest.mark.parametrize("S,A,seed", MDPS)
def test_dual_descent_reaches_the_exact_finite_horizon_multipliers(S, A, seed):
    mdp, target = mdp_of(S, A, seed), 0.5 * math.log(A)
    exact = K.solve_finite_horizon(mdp, horizon=6, target=target)
    # KKT: every active constraint is tight, and there is no duality gap (so pi is optimal)
    assert np.all(exact.alphas > 0)
    np.testing.assert_allclose(exact.entropies, target, atol=1e-8)
    assert exact.expected_return == pytest.approx(exact.dual_value, abs=1e-8)
    alphas, _ = K.dual_gradient_descent(mdp, horizon=6, target=target, lr=1.0, steps=600)
    np.testing.assert_allclose(alphas[-1], exact.alphas, atol=1e-6)


@pytest.mark.parametrize("S,A,seed", MDPS[::3])
def test_exact_multipliers_minimise_the_dual(S, A, seed):
    mdp, target = mdp_of(S, A, seed), 0.4 * math.log(A)
    exact = K.solve_finite_horizon(mdp, horizon=4, target=target)
    mu0 = np.full(S, 1 / S)
    rng = np.random.default_rng(seed)
    for _ in range(20):
        other = np.maximum(0, exact.alphas + rng.normal(scale=0.2, size=exact.alphas.shape))
        assert K.dual_function(mdp, other, target, mu0) >= exact.dual_value - 1e-10


@pytest.mark.parametrize("seed", range(5))
def test_entropy_is_monotone_in_alpha(seed):
    rng = np.random.default_rng(seed)
    Q, w = rng.normal(size=(6, 4)) * 3, rng.dirichlet(np.ones(6))
    H = [K.entropy_at_temperature(Q, w, a) for a in np.logspace(-3, 2, 50)]
    assert np.all(np.diff(H) >= -1e-12)


@pytest.mark.parametrize("target", [0.0, -1.0])
def test_inactive_constraint_gives_zero_alpha(target):
    mdp = mdp_of(6, 3, 0)
    exact = K.solve_finite_horizon(mdp, horizon=5, target=target)
    np.testing.assert_array_equal(exact.alphas, 0.0)
    if target < 0:  # entropy >= 0 > target everywhere: projected descent reaches alpha = 0 and stays there
        alphas, _ = K.dual_gradient_descent(mdp, horizon=5, target=target, lr=0.5, steps=50)
        np.testing.assert_array_equal(alphas[-1], 0.0)


def test_unreachable_target_is_a_clear_error():
    with pytest.raises(ValueError, match="log"):
        K.alpha_for_entropy(np.zeros((3, 2)) + [[0, 1]], np.full(3, 1 / 3), target=math.log(2))


@pytest.mark.parametrize("parameterisation", ["alpha", "log_alpha"])
def test_dual_step_sign(parameterisation):
    # entropy below target -> alpha rises; above -> alpha falls
    assert K.dual_step(0.5, entropy=0.1, target=0.3, lr=0.1, parameterisation=parameterisation) > 0.5
    assert K.dual_step(0.5, entropy=0.6, target=0.3, lr=0.1, parameterisation=parameterisation) < 0.5


@pytest.mark.parametrize("loss_fn,param", [(K.temperature_loss, "alpha"), (K.log_temperature_loss, "log_alpha")])
def test_temperature_losses_move_alpha_the_right_way_and_are_batch_means(loss_fn, param):
    target = -1.0
    for entropy_sign in (+1, -1):  # log_pi = -H: H above target (falls) or below (rises)
        log_pi = torch.full((64,), -(target + entropy_sign * 0.5))
        p = torch.tensor(0.0 if param == "log_alpha" else 1.0, requires_grad=True)
        loss_fn(p, log_pi, target).backward()
        assert torch.sign(p.grad) == entropy_sign  # descent moves against the gradient
    # a mean: doubling the batch with copies leaves the gradient unchanged
    log_pi = torch.randn(32)
    grads = []
    for batch in (log_pi, torch.cat([log_pi, log_pi])):
        p = torch.tensor(0.3, requires_grad=True)
        loss_fn(p, batch, target).backward()
        grads.append(p.grad.item())
    assert grads[0] == pytest.approx(grads[1], rel=1e-6)


def test_temperature_loss_does_not_move_the_policy():
    log_pi = torch.randn(8, requires_grad=True)
    K.log_temperature_loss(torch.tensor(0.1, requires_grad=True), log_pi, -2.0).backward()
    assert log_pi.grad is None


def test_alpha_and_log_alpha_share_the_stationary_fixed_point():
    mdp = mdp_of(10, 3, 0)
    exact = K.stationary_alpha_star(mdp, target=0.5)
    for param in ("alpha", "log_alpha"):
        log = K.stationary_dual_descent(mdp, 0.5, iterations=300, lr=0.3, parameterisation=param)
        assert log["alpha"][-1] == pytest.approx(exact, abs=1e-6)
        assert log["entropy"][-1] == pytest.approx(0.5, abs=1e-6)


def test_target_close_to_log_A_with_two_actions_drives_alpha_up_without_bound():
    mdp = T.random_mdp(10, 2, gamma=0.9, seed=1, branching=3, n_terminal=1)
    log = K.stationary_dual_descent(mdp, 0.98 * math.log(2), iterations=300, lr=0.5)
    assert log["alpha"][-1] > 1e3 and np.all(np.diff(log["alpha"][10:]) > 0)
    assert log["entropy"][-1] < 0.98 * math.log(2)


def test_target_entropy_helpers():
    assert K.target_entropy(spaces.Box(-1, 1, (6,))) == -6.0
    assert K.target_entropy(spaces.Box(-1, 1, (2, 3))) == -6.0
    assert K.target_entropy(spaces.Discrete(4), fraction=0.5) == pytest.approx(0.5 * math.log(4))
    with pytest.raises(TypeError, match="MultiDiscrete"):
        K.target_entropy(spaces.MultiDiscrete([2, 3]))
    with pytest.raises(ValueError, match="fraction"):
        K.target_entropy(spaces.Discrete(3), fraction=1.0)
    with pytest.raises(ValueError, match="2 actions"):
        K.target_entropy(spaces.Discrete(1))
    with pytest.raises(TypeError, match="floating"):
        K.target_entropy(spaces.Box(0, 5, (2,), dtype=np.int64))
