"""Every chapter 9 checker rejects a named wrong answer: grade an edited copy of the solution, expect FAILED.

Each case is (exercise, what the wrong answer does, the edit that introduces it into the solution)."""
import types

import pytest

from softac.lab import grading, runs
from softac.lab.bugs import BUGS
from softac.lab.grading.ch09 import MYSTERY, NOT_THE_MYSTERY, check_mystery

from chapter_helpers import (ROOT, assert_fails_its_checker_and_only_its_own, assert_the_solution_passes_every_checker,
                             assert_the_untouched_exercises_are_not_attempted, case_ids, grade_edited)

SOLUTION = ROOT / "solutions" / "ch09_debugging.py"
ANSWER = f'return "{MYSTERY}"'

WRONG_ANSWERS = [
    *[("mystery_run", f"names {other!r}", ANSWER, f'return "{other}"') for other in NOT_THE_MYSTERY],
    ("mystery_run", "a name that is not a bug of the gallery", ANSWER, 'return "stale_next_action"'),
    ("fix_the_update", "only the Polyak step fixed: alpha is still log alpha itself",
     "alpha = agent.log_alpha.exp().detach()", "alpha = agent.log_alpha.detach()"),
    ("fix_the_update", "only alpha fixed: the Polyak step still pulls the online critic to the target",
     "polyak_update(agent.critic_target, agent.critic, agent.config.tau)",
     "polyak_update(agent.critic, agent.critic_target, agent.config.tau)"),
    ("fix_the_update", "the Polyak step removed instead of turned round (the target never moves)",
     "polyak_update(agent.critic_target, agent.critic, agent.config.tau)", "pass"),
    ("fix_the_update", "the Polyak step with 1 - tau (the target jumps to the online critic)",
     "polyak_update(agent.critic_target, agent.critic, agent.config.tau)",
     "polyak_update(agent.critic_target, agent.critic, 1 - agent.config.tau)"),
    ("fix_the_update", "the temperature step left out", "        agent.alpha_optimizer.step()\n", "\n"),
    ("fix_the_update", "the guard dropped: a fixed temperature (learn_temperature=False) takes a step anyway",
     "    if agent.config.learn_temperature:\n", "    if True:\n"),
    ("saturated_share", "the threshold on u instead of tanh(u)",
     "y = torch.tanh(mean + log_std.exp() * noise)", "y = mean + log_std.exp() * noise"),
    ("saturated_share", "the mean's action instead of the sample", "y = torch.tanh(mean + log_std.exp() * noise)",
     "y = torch.tanh(mean)"),
    ("saturated_share", "log_std used as the standard deviation", "mean + log_std.exp() * noise",
     "mean + log_std * noise"),
    ("saturated_share", "the share of states with a saturated coordinate, not of coordinates",
     "float((y.abs() > threshold).float().mean())", "float((y.abs() > threshold).any(dim=-1).float().mean())"),
    ("saturated_share", "the count instead of the share", "float((y.abs() > threshold).float().mean())",
     "float((y.abs() > threshold).float().sum())"),
    ("saturated_share", "the threshold fixed at 0.99", "(y.abs() > threshold)", "(y.abs() > 0.99)"),
]


def test_every_bug_of_the_gallery_but_the_mystery_is_a_named_wrong_answer():
    assert set(NOT_THE_MYSTERY) == (set(BUGS) - {MYSTERY}) | {"healthy"} and MYSTERY in BUGS


def test_the_graders_answer_is_the_bug_the_plan_plants_in_the_mystery_run():
    planted = {item.run.bug for item in runs.load_plan().items_of("ch09-mystery")}
    assert planted == {MYSTERY} == {"log-pi-in-env-units"}


def _answering(name):
    return types.SimpleNamespace(mystery_run=lambda: name)


def test_the_mystery_checker_accepts_the_right_name_and_rejects_a_wrong_one():
    check_mystery(_answering(MYSTERY))  # passes: returns without raising
    with pytest.raises(grading.Mismatch, match="stale-next-action"):
        check_mystery(_answering("stale-next-action"))  # the old mystery, still a bug of the gallery
    with pytest.raises(grading.Mismatch, match="one of"):
        check_mystery(_answering("log_pi_in_env_units"))  # not a name of the gallery


def test_the_solution_passes_every_ch09_checker():
    assert_the_solution_passes_every_checker("ch09", WRONG_ANSWERS)


def test_the_untouched_exercises_are_not_attempted():
    assert_the_untouched_exercises_are_not_attempted("ch09", WRONG_ANSWERS)


@pytest.mark.parametrize("name,wrong,old,new", WRONG_ANSWERS, ids=case_ids(WRONG_ANSWERS))
def test_a_named_wrong_answer_fails_its_checker_and_only_its_own(tmp_path, name, wrong, old, new):
    assert_fails_its_checker_and_only_its_own(grade_edited(tmp_path, "ch09", SOLUTION, old, new), name, wrong)


def test_the_colleagues_update_as_given_fails_once_marked_fixed(tmp_path):
    """The exercise's own code, marked FIXED without fixing it, is rejected: both planted lines matter."""
    exercise = ROOT / "exercises" / "ch09_debugging.py"
    results = grade_edited(tmp_path, "ch09", exercise, "FIXED = False", "FIXED = True")
    assert results["fix_the_update"].status == grading.FAILED
