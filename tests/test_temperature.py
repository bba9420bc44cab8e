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
    # KKT: every active constraint is tight; the zero gap g(alpha*) - E[sum r] then follows by algebra (the gap is
    # sum_t alpha_t (E H_t - H-bar)), and with feasibility it certifies optimality by weak duality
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
    # a mean: doubling the batch with copies leaves the gradient unchanged, up to the rounding of its two float32
    # sums: of 32 and of 64 terms, each within n u of the terms' sizes (the 1/n are powers of two, exact)
    log_pi = torch.randn(32, generator=torch.Generator().manual_seed(0))
    grads = []
    for batch in (log_pi, torch.cat([log_pi, log_pi])):
        p = torch.tensor(0.3, requires_grad=True)
        loss_fn(p, batch, target).backward()
        grads.append(p.grad.item())
    terms = log_pi.double() + target
    rounding = (32 + 64) * 2.0**-24 * float(terms.abs().sum() / terms.sum().abs())
    assert grads[0] == pytest.approx(grads[1], rel=rounding) and rounding < 1e-4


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


# ------------------------------------------------------------------------------- the dual and its gradient
def bandit_alpha_star(r, target):
    return K.alpha_for_entropy(np.asarray(r, dtype=np.float64)[None], np.ones(1), target)


@pytest.mark.parametrize("seed", range(4))
def test_one_state_dual_slope_is_the_entropy_gap(seed):
    rng = np.random.default_rng(seed)
    r, target, h = rng.normal(size=4) * 2, 0.6, 1e-6
    for alpha in (0.1, 0.5, 2.0):
        slope = (K.one_state_dual(r, alpha + h, target) - K.one_state_dual(r, alpha - h, target)) / (2 * h)
        gap = K.entropy_at_temperature(r[None], np.ones(1), alpha) - target
        assert slope == pytest.approx(gap, abs=1e-6)


@pytest.mark.parametrize("S,A,seed", MDPS[::3])
def test_finite_horizon_dual_gradient_is_the_entropy_gap_and_the_gap_identity_holds(S, A, seed):
    mdp, target, h = mdp_of(S, A, seed), 0.5 * math.log(A), 1e-6
    mu0 = np.full(S, 1 / S)
    alphas = np.random.default_rng(seed).uniform(0.1, 2.0, size=5)
    _, pi, _ = K.finite_horizon_soft_dp(mdp, alphas)
    rho = K.state_distributions(mdp, pi, mu0)
    entropy_gap = K.expected_entropies(rho, pi) - target
    grad = [(K.dual_function(mdp, alphas + h * e, target, mu0) - K.dual_function(mdp, alphas - h * e, target, mu0)) / (2 * h)
            for e in np.eye(len(alphas))]
    np.testing.assert_allclose(grad, entropy_gap, atol=1e-5)  # Danskin
    # the duality gap at any alpha is sum_t alpha_t (E H_t - H-bar): zero at the solution by complementary slackness
    gap = K.dual_function(mdp, alphas, target, mu0) - K.expected_return(mdp, pi, rho)
    assert gap == pytest.approx(alphas @ entropy_gap, abs=1e-10)


@pytest.mark.parametrize("S,A,seed,horizon,target", [(3, 2, 0, 3, 0.35), (4, 2, 1, 3, 0.3), (6, 3, 2, 4, 0.5)])
def test_the_occupancy_measure_program_attains_g_at_the_exact_multipliers(S, A, seed, horizon, target):
    # strong duality, checked by a solver that uses neither soft DP nor multipliers
    mdp = mdp_of(S, A, seed)
    mu0 = np.full(S, 1 / S)
    optimum, d = K.solve_occupancy_program(mdp, horizon, target, mu0)
    exact = K.solve_finite_horizon(mdp, horizon, target, mu0)
    assert optimum == pytest.approx(exact.dual_value, abs=1e-9)
    np.testing.assert_allclose(d, exact.rho[:, :, None] * exact.pi, atol=1e-6)  # the same optimal occupancy
    # and the solver's point is feasible: it starts in mu0, obeys the flow and meets every entropy constraint
    np.testing.assert_allclose(d[0].sum(axis=1), mu0, atol=1e-10)
    np.testing.assert_allclose(d[1:].sum(axis=2), np.einsum("tsa,sap->tp", d[:-1], mdp.P), atol=1e-10)
    pi = d / d.sum(axis=2, keepdims=True)
    assert np.all(K.expected_entropies(d.sum(axis=2), pi) >= target - 1e-9)


def test_the_occupancy_program_restarts_slsqp_where_it_stalls_until_two_runs_agree(monkeypatch):
    """SLSQP's line search stalls on some float roundings (on one CPU, at one BLAS thread, the chapter's 6-state
    case did and at two threads did not): the solver restarts halfway between the stalled point and the uniform
    policy's occupancy, and returns once two successful runs agree."""
    import scipy.optimize

    real, runs = scipy.optimize.minimize, []

    def first_run_stalls(fun, x0, **kwargs):
        result = real(fun, x0, **kwargs)
        runs.append((np.array(x0), result.x.copy()))
        if len(runs) == 1:
            result.success, result.status, result.message = False, 8, "Positive directional derivative for linesearch"
        return result

    monkeypatch.setattr(scipy.optimize, "minimize", first_run_stalls)
    mdp, mu0 = mdp_of(3, 2, 0), np.full(3, 1 / 3)
    optimum, _ = K.solve_occupancy_program(mdp, 3, 0.35, mu0)
    (uniform, stalled), (restart, _) = runs[0], runs[1]
    np.testing.assert_allclose(restart, 0.5 * (stalled + uniform))
    assert len(runs) >= 3  # the stalled run, then two successful runs that agree
    assert optimum == pytest.approx(K.solve_finite_horizon(mdp, 3, 0.35, mu0).dual_value, abs=1e-9)

    def always_stalls(fun, x0, **kwargs):
        result = real(fun, x0, **kwargs)
        result.success, result.message = False, "Positive directional derivative for linesearch"
        return result

    monkeypatch.setattr(scipy.optimize, "minimize", always_stalls)
    with pytest.raises(RuntimeError, match=f"did not solve the occupancy program in {K.SLSQP_RUNS} runs"):
        K.solve_occupancy_program(mdp, 3, 0.35, mu0)


def test_the_occupancy_program_refuses_a_target_without_a_strictly_feasible_policy():
    with pytest.raises(ValueError, match="log"):
        K.solve_occupancy_program(mdp_of(3, 2, 0), 2, math.log(2))


def test_dual_minimiser_is_the_brute_force_constrained_optimum_on_the_bandit():
    r, target = np.array([1.0, 0.0, -0.5]), 0.5
    alpha_star = bandit_alpha_star(r, target)
    grid = np.linspace(0.02, 1.5, 3000)
    dual = np.array([K.one_state_dual(r, a, target) for a in grid])
    assert grid[dual.argmin()] == pytest.approx(alpha_star, abs=1e-3)
    x = np.linspace(0, 1, 1501)
    p1, p2 = np.meshgrid(x, x, indexing="ij")
    p = np.stack([p1, p2, 1 - p1 - p2], axis=-1)[p1 + p2 <= 1 + 1e-12].clip(0, 1)
    entropy = -np.where(p > 0, p * np.log(np.where(p > 0, p, 1)), 0).sum(axis=1)
    constrained_max = (p[entropy >= target] @ r).max()
    assert dual.min() >= constrained_max - 1e-12  # weak duality
    assert K.one_state_dual(r, alpha_star, target) == pytest.approx(constrained_max, abs=1e-3)  # strong duality


@pytest.mark.parametrize("seed", range(5))
def test_paper_expression_is_minimised_below_alpha_star(seed):
    # its slope at alpha* is alpha* H'(alpha*) > 0, so its minimiser has entropy below the target
    rng = np.random.default_rng(seed)
    r, target = rng.normal(size=3) * 2 if seed else np.array([1.0, 0.0, -0.5]), 0.5
    alpha_star = bandit_alpha_star(r, target)
    grid = np.linspace(1e-3, 3 * alpha_star, 3000)
    paper_argmin = grid[np.argmin([K.paper_temperature_objective(r, a, target) for a in grid])]
    assert paper_argmin < 0.9 * alpha_star
    assert K.entropy_at_temperature(r[None], np.ones(1), paper_argmin) < target - 0.05
    if seed == 0:  # the bandit of chapter 3
        assert paper_argmin == pytest.approx(0.2554, abs=2e-3) and alpha_star == pytest.approx(0.4832, abs=1e-4)


# ------------------------------------------------------------------------------- what a tanh-Gaussian can reach
@pytest.mark.parametrize("mean,std", [(0.0, 0.2), (0.0, 0.9), (1.5, 0.5), (-0.5, 3.0)])
def test_squashed_gaussian_entropy_matches_monte_carlo(mean, std):
    from softac.distributions import squashed_sample

    torch.manual_seed(0)
    n = 200_000
    _, log_pi = squashed_sample(torch.full((n, 1), mean), torch.full((n, 1), math.log(std)), torch.ones(1), torch.zeros(1))
    assert -log_pi.double().mean().item() == pytest.approx(K.squashed_gaussian_entropy(mean, std), abs=0.01)


def test_squashed_gaussian_entropy_is_below_the_box_log_volume_and_reaches_minus_one():
    entropies = [K.squashed_gaussian_entropy(mean, std) for mean in (0.0, 0.5, 2.0) for std in np.logspace(-2, 1.5, 80)]
    assert max(entropies) < math.log(2)  # at most the log-volume of (-1, 1)
    assert max(entropies) > 0.68 and min(entropies) < -1.0  # so the per-dimension target -1 lies in the range


# ------------------------------------------------------------------------------- the step under Adam and under SGD
def displacement(optimizer, scale, steps=300):
    torch.manual_seed(0)
    log_alpha = torch.tensor(0.0, requires_grad=True)
    opt = optimizer([log_alpha], lr=3e-4)
    for _ in range(steps):
        loss = scale * K.log_temperature_loss(log_alpha, 0.5 * torch.randn(64) - 0.3, -1.0)
        opt.zero_grad()
        loss.backward()
        opt.step()
    return log_alpha.item()


def test_adam_ignores_the_loss_scale_while_sgd_multiplies_the_step_by_it():
    # 64 = 2^6 scales the gradients, Adam's moments and SGD's steps exactly; only Adam's eps (1e-8 against
    # sqrt(v_hat) ~ 1) can change a step, by ~1e-8 of it, and so let the two runs round log alpha differently:
    # at most u of its size a step, in each run, over the 300 steps
    adam = displacement(torch.optim.Adam, 1.0)
    assert displacement(torch.optim.Adam, 64.0) == pytest.approx(adam, abs=2 * 300 * 2.0**-24 * abs(adam))
    assert displacement(torch.optim.SGD, 64.0) == pytest.approx(64 * displacement(torch.optim.SGD, 1.0), rel=1e-4)


@pytest.mark.parametrize("gradient", [1e-3, 1.0, 1e3, -5.0])
def test_adam_moves_log_alpha_by_lr_per_step_for_a_steady_gradient_of_any_size(gradient):
    log_alpha = torch.tensor(0.0, requires_grad=True)
    opt = torch.optim.Adam([log_alpha], lr=3e-4)
    for _ in range(50):
        log_alpha.grad = torch.tensor(gradient)
        opt.step()
    assert log_alpha.item() == pytest.approx(-50 * 3e-4 * math.copysign(1, gradient), rel=1e-3)


@pytest.mark.parametrize("alpha0", [0.05, 5.0])
def test_minibatch_adam_descent_settles_around_alpha_star_from_either_side(alpha0):
    mdp = mdp_of(10, 3, 0)
    alpha_star = K.stationary_alpha_star(mdp, 0.5)
    log = K.stationary_minibatch_descent(mdp, 0.5, 2000, lr=3e-3, alpha0=alpha0, seed=1)
    error = np.log(log["alpha"]) - math.log(alpha_star)
    assert abs(error[50] - error[0]) == pytest.approx(50 * 3e-3, rel=0.05)  # far from the target: lr per update
    assert np.argmax(np.abs(error) < 0.05) >= abs(math.log(alpha0 / alpha_star)) / 3e-3 / 1.01  # not faster than that
    assert abs(error[-500:].mean()) < 0.02 and error[-500:].std() < 0.02
    assert log["entropy"][-500:].mean() == pytest.approx(0.5, abs=0.01)


@pytest.mark.parametrize("kappa,regime", [(0.5, "monotone"), (1.5, "overshoots"), (2.5, "unstable")])
def test_plain_dual_descent_overshoots_above_kappa_one_and_is_unstable_above_two(kappa, regime):
    mdp, target = mdp_of(10, 3, 0), 0.5
    alpha_star = K.stationary_alpha_star(mdp, target)
    entropy = lambda a: float(T.state_visitation(mdp, T.soft_policy_iteration(mdp, a).pi, np.full(10, 0.1))
                              @ T.policy_entropy(T.soft_policy_iteration(mdp, a).pi))
    slope = (entropy(alpha_star * 1.0001) - entropy(alpha_star * 0.9999)) / (2e-4 * alpha_star)
    for param, d_param in (("alpha", 1.0), ("log_alpha", alpha_star)):  # kappa = lr * dH / d(parameter)
        path = K.stationary_dual_descent(mdp, target, 400, lr=kappa / (slope * d_param), alpha0=1.0, parameterisation=param)["alpha"]
        error = path - alpha_star
        signs = np.sign(error[np.abs(error) > 1e-6])
        crossings, swing = (signs[1:] != signs[:-1]).sum(), np.ptp(path[-50:])
        assert {"monotone": crossings == 0 and swing < 1e-9, "overshoots": crossings > 0 and swing < 1e-9,
                "unstable": swing > 0.1}[regime], (param, crossings, swing)
