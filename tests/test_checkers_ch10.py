"""Every chapter 10 checker rejects a named wrong answer: grade an edited copy of the solution, expect FAILED.

Each case is (exercise, what the wrong answer does, the edit that introduces it into the solution)."""
import pytest

from chapter_helpers import (ROOT, assert_fails_its_checker_and_only_its_own, assert_the_solution_passes_every_checker,
                             assert_the_untouched_exercises_are_not_attempted, case_ids, grade_edited)

SOLUTION = ROOT / "solutions" / "ch10_beyond_sac.py"

WRONG_ANSWERS = [
    ("batch_renorm_eval", "the batch's statistics instead of the running ones (training mode's)",
     "x_hat = (x - running_mean) / torch.sqrt(running_var + eps)",
     "x_hat = (x - x.mean(0)) / torch.sqrt(x.var(0, unbiased=False) + eps)"),
    ("batch_renorm_eval", "no eps", "torch.sqrt(running_var + eps)\n    return scale", "torch.sqrt(running_var)\n    return scale"),
    ("batch_renorm_eval", "eps outside the square root", "torch.sqrt(running_var + eps)\n    return scale",
     "(torch.sqrt(running_var) + eps)\n    return scale"),
    ("batch_renorm_eval", "divides by the variance, not the standard deviation",
     "torch.sqrt(running_var + eps)\n    return scale", "(running_var + eps)\n    return scale"),
    ("batch_renorm_eval", "scale and shift swapped", "eps)\n    return scale * x_hat + shift",
     "eps)\n    return shift * x_hat + scale"),
    ("batch_renorm_eval", "no learned scale and shift", "eps)\n    return scale * x_hat + shift", "eps)\n    return x_hat"),
    ("batch_renorm_train", "the running statistics in training mode (evaluation's)",
     "x_hat = (x - batch_mean) / batch_std", "x_hat = (x - running_mean) / torch.sqrt(running_var + eps)"),
    ("batch_renorm_train", "the unbiased batch variance (B - 1)", "batch_var = x.var(dim=0, unbiased=False)\n    batch_std",
     "batch_var = x.var(dim=0)\n    batch_std"),
    ("batch_renorm_train", "r and d applied during the warm-up too", "    if warmed_up:\n        running_std",
     "    if True:\n        running_std"),
    ("batch_renorm_train", "r never applied (d alone)", "x_hat = x_hat * r + d", "x_hat = x_hat + d"),
    ("batch_renorm_train", "d never applied (r alone)", "x_hat = x_hat * r + d", "x_hat = x_hat * r"),
    ("batch_renorm_train", "r upside down: sigma / sigma_B", "r = (batch_std / running_std)",
     "r = (running_std / batch_std)"),
    ("batch_renorm_train", "d with its sign flipped", "d = ((batch_mean - running_mean) / running_std)",
     "d = ((running_mean - batch_mean) / running_std)"),
    ("batch_renorm_train", "r not clipped", ".clamp(1.0 / r_max, r_max).detach()", ".detach()"),
    ("batch_renorm_train", "d not clipped", ".clamp(-d_max, d_max).detach()", ".detach()"),
    ("batch_renorm_train", "d clipped only above (no lower clip at -d_max)", ".clamp(-d_max, d_max).detach()",
     ".clamp(max=d_max).detach()"),
    ("batch_renorm_train", "r clipped to [0, r_max] instead of [1 / r_max, r_max]", ".clamp(1.0 / r_max, r_max)",
     ".clamp(0.0, r_max)"),
    ("batch_renorm_train", "r carries gradient (not detached)", ".clamp(1.0 / r_max, r_max).detach()",
     ".clamp(1.0 / r_max, r_max)"),
    ("batch_renorm_train", "d carries gradient (not detached)", ".clamp(-d_max, d_max).detach()",
     ".clamp(-d_max, d_max)"),
    ("batch_renorm_train", "the batch's statistics detached too (no gradient through mu_B and sigma_B)",
     "x_hat = (x - batch_mean) / batch_std", "x_hat = (x - batch_mean.detach()) / batch_std.detach()"),
    ("batch_renorm_train", "the shift d added after the scale r, outside: (x_hat + d) * r",
     "x_hat = x_hat * r + d", "x_hat = (x_hat + d) * r"),
    ("running_statistics", "the momentum the other way round (flax's 0.99 read as torch's)",
     "running_mean + momentum * (batch_mean - running_mean)",
     "running_mean + (1 - momentum) * (batch_mean - running_mean)"),
    ("running_statistics", "the unbiased batch variance (B - 1)", "batch_var = x.var(dim=0, unbiased=False)\n    return",
     "batch_var = x.var(dim=0)\n    return"),
    ("running_statistics", "the variance's update moves the mean instead",
     "running_var + momentum * (batch_var - running_var)", "running_var + momentum * (batch_var - running_mean)"),
    ("running_statistics", "updates its arguments in place",
     "    return (running_mean + momentum * (batch_mean - running_mean),\n            running_var + momentum * (batch_var - running_var))",
     "    running_mean += momentum * (batch_mean - running_mean)\n    running_var += momentum * (batch_var - running_var)\n    return running_mean, running_var"),
    ("crossq_target", "the maximum of the critics, not the minimum", "next_q.detach().min(dim=0)", "next_q.detach().max(dim=0)"),
    ("crossq_target", "the mean of the critics (REDQ's and DroQ's actor rule), not the minimum",
     "next_q.detach().min(dim=0).values", "next_q.detach().mean(dim=0)"),
    ("crossq_target", "the first critic only", "next_q.detach().min(dim=0).values", "next_q.detach()[0]"),
    ("crossq_target", "gradient flows through the target (no stop-gradient)", "next_q.detach().min", "next_q.min"),
    ("crossq_target", "the entropy term outside the termination mask",
     "    next_v = next_q.detach().min(dim=0).values - alpha * next_log_pi\n    return rew + gamma * (1.0 - terminated) * next_v",
     "    next_v = next_q.detach().min(dim=0).values\n    return rew + gamma * (1.0 - terminated) * next_v - gamma * alpha * next_log_pi"),
    ("crossq_target", "the entropy bonus with the wrong sign", "- alpha * next_log_pi", "+ alpha * next_log_pi"),
    ("crossq_target", "termination ignored", "gamma * (1.0 - terminated) * next_v", "gamma * next_v"),
]


def test_the_solution_passes_every_ch10_checker():
    assert_the_solution_passes_every_checker("ch10", WRONG_ANSWERS)


def test_the_untouched_exercises_are_not_attempted():
    assert_the_untouched_exercises_are_not_attempted("ch10", WRONG_ANSWERS)


@pytest.mark.parametrize("name,wrong,old,new", WRONG_ANSWERS, ids=case_ids(WRONG_ANSWERS))
def test_a_named_wrong_answer_fails_its_checker_and_only_its_own(tmp_path, name, wrong, old, new):
    assert_fails_its_checker_and_only_its_own(grade_edited(tmp_path, "ch10", SOLUTION, old, new), name, wrong)
