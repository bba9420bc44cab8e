"""Checks for exercises/ch10_beyond_sac.py: against softac.crossq's own batch renormalisation (the function CrossQ's
critics run) in float64, on cases built to tell the usual slips apart: r clipped at each end and not at all, d
clipped at each end, a warm-up whose running statistics lie far from the batch's, a batch of 8 rows (where B - 1
and B differ by 14%), a running variance small enough that eps matters, and the gradients of the training forward
(r and d must carry none). The target is checked against eq. (crossq-target) written out, terminal rows and three critics
included, and for carrying no gradient."""
import numpy as np
import torch

from softac.lab.grading import Mismatch, exercise, expect_close


def _case(seed: int, rows: int = 8, features: int = 5, spread: float = 1.0, shift: float = 0.0,
          running_scale: float = 1.0):
    g = torch.Generator().manual_seed(seed)
    x = torch.randn(rows, features, generator=g, dtype=torch.float64) * spread + shift
    running_mean = torch.randn(features, generator=g, dtype=torch.float64)
    running_var = (torch.rand(features, generator=g, dtype=torch.float64) + 0.5) * running_scale
    gamma = 1.0 + 0.5 * torch.randn(features, generator=g, dtype=torch.float64)
    beta = torch.randn(features, generator=g, dtype=torch.float64)
    return x, running_mean, running_var, gamma, beta


def _reference(x, running_mean, running_var, gamma, beta, eps, training, warmed_up, r_max=3.0, d_max=5.0):
    from softac.crossq import batch_renorm

    return batch_renorm(x, running_mean, running_var, gamma, beta, training, warmed_up, r_max, d_max, eps)[0]


def _tensor(what: str, got, shape):
    if not isinstance(got, torch.Tensor):
        raise Mismatch(f"{what}: a torch tensor", f"a tensor of shape {tuple(shape)}", type(got).__name__)
    if tuple(got.shape) != tuple(shape):
        raise Mismatch(f"{what} (shape)", tuple(shape), tuple(got.shape))
    return got


@exercise("ch10", "batch_renorm_eval")
def check_batch_renorm_eval(mod):
    cases = [("an ordinary batch", _case(0), 1e-3), ("a running variance of ~1e-3, where eps matters",
                                                     _case(1, running_scale=1e-3), 1e-3),
             ("16 rows, eps 1e-5", _case(2, rows=16), 1e-5)]
    for what, (x, mean, var, gamma, beta), eps in cases:
        got = _tensor(f"batch_renorm_eval on {what}", mod.batch_renorm_eval(x, mean, var, gamma, beta, eps), x.shape)
        expected = _reference(x, mean, var, gamma, beta, eps, training=False, warmed_up=True)
        expect_close(f"eq. (brn-eval) on {what}", got, expected, atol=1e-10, rtol=1e-10)
        alone = mod.batch_renorm_eval(x[:1], mean, var, gamma, beta, eps)
        expect_close(f"eq. (brn-eval) on the first row of {what} alone (evaluation has no batch statistics)",
                     alone, got[:1], atol=1e-10, rtol=1e-10)


@exercise("ch10", "batch_renorm_train")
def check_batch_renorm_train(mod):
    cases = [
        ("the warm-up (r = 1, d = 0), the running statistics far from the batch's",
         _case(10, spread=4.0, shift=3.0), False),
        ("after the warm-up, r and d inside their clips", _case(11, spread=1.1, shift=0.3), True),
        ("after the warm-up, a batch 10x wider than the running statistics (r clipped at r_max)",
         _case(12, spread=10.0), True),
        ("after the warm-up, a batch 10x narrower (r clipped at 1 / r_max)", _case(13, spread=0.1), True),
        ("after the warm-up, a batch mean 20 running deviations away (d clipped at d_max)",
         _case(14, shift=20.0), True),
        ("after the warm-up, a batch mean 20 running deviations below (d clipped at -d_max)",
         _case(16, shift=-20.0), True),
        ("after the warm-up, 32 rows", _case(15, rows=32, spread=1.5, shift=-0.5), True),
    ]
    for what, (x, mean, var, gamma, beta), warmed_up in cases:
        x_in, gamma_in = x.clone().requires_grad_(), gamma.clone().requires_grad_()
        got = _tensor(f"batch_renorm_train on {what}",
                      mod.batch_renorm_train(x_in, mean, var, gamma_in, beta, 1e-3, 3.0, 5.0, warmed_up), x.shape)
        x_ref, gamma_ref = x.clone().requires_grad_(), gamma.clone().requires_grad_()
        expected = _reference(x_ref, mean, var, gamma_ref, beta, 1e-3, training=True, warmed_up=warmed_up)
        expect_close(f"eq. (brn-train) on {what}", got, expected, atol=1e-10, rtol=1e-10)
        if not got.requires_grad:
            raise Mismatch(f"the gradient of eq. (brn-train) on {what}", "an output that carries gradient to x",
                           "a tensor that requires no gradient")
        upstream = torch.linspace(-1.0, 2.0, x.numel(), dtype=torch.float64).reshape(x.shape)
        (got * upstream).sum().backward()
        (expected * upstream).sum().backward()
        expect_close(f"d/dx of sum(w * y), w fixed weights, on {what} (r and d are constants under the gradient; mu_B and sigma_B "
                     "are not)", x_in.grad, x_ref.grad, atol=1e-9, rtol=1e-9)
        expect_close(f"d/dscale of sum(w * y) on {what}", gamma_in.grad, gamma_ref.grad, atol=1e-9, rtol=1e-9)


@exercise("ch10", "running_statistics")
def check_running_statistics(mod):
    for seed, momentum in [(20, 0.01), (21, 0.25), (22, 1.0)]:
        x, mean, var, _, _ = _case(seed, spread=2.0, shift=1.0)
        mean_before, var_before = mean.clone(), var.clone()
        got = mod.running_statistics(mean, var, x, momentum)
        if not (isinstance(got, tuple) and len(got) == 2):
            raise Mismatch(f"running_statistics at momentum {momentum}", "a pair (mean, var)", got)
        batch_mean = x.mean(0)
        batch_var = ((x - batch_mean) ** 2).mean(0)  # over B rows: the biased variance
        expect_close(f"eq. (brn-running): the new mean at momentum {momentum}", got[0],
                     mean_before + momentum * (batch_mean - mean_before), atol=1e-12, rtol=1e-12)
        expect_close(f"eq. (brn-running): the new variance at momentum {momentum} (the batch's, over B rows)",
                     got[1], var_before + momentum * (batch_var - var_before), atol=1e-12, rtol=1e-12)
        if not (torch.equal(mean, mean_before) and torch.equal(var, var_before)):
            raise Mismatch("running_statistics leaves its arguments unchanged", "the old statistics, untouched",
                           "arguments changed in place")


@exercise("ch10", "crossq_target")
def check_crossq_target(mod):
    g = torch.Generator().manual_seed(30)
    for critics in (2, 3):
        rows = 12
        rew = torch.randn(rows, generator=g, dtype=torch.float64)
        terminated = (torch.arange(rows) % 4 == 0).double()  # every fourth row ends in a terminal state
        next_q = (torch.randn(critics, rows, generator=g, dtype=torch.float64) * 5).requires_grad_()
        next_log_pi = torch.randn(rows, generator=g, dtype=torch.float64) * 2
        alpha, gamma = 0.3, 0.97
        got = _tensor(f"crossq_target with {critics} critics",
                      mod.crossq_target(rew, terminated, next_q, next_log_pi, alpha, gamma), (rows,))
        values = next_q.detach().numpy()
        expected = [float(rew[i]) + gamma * (1 - float(terminated[i])) * (values[:, i].min() - alpha * float(next_log_pi[i]))
                    for i in range(rows)]
        expect_close(f"eq. (crossq-target) with {critics} critics (rows 0, 4, 8 terminal)", got.detach(),
                     np.array(expected), atol=1e-10, rtol=1e-10)
        if got.requires_grad:
            raise Mismatch("the target is held constant (no target network: sg[Q(s', a')])",
                           "a tensor that requires no gradient", "a target that carries gradient to the critics")
