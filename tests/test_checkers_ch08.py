"""Every chapter 8 checker rejects a named wrong answer: grade an edited copy of the solution, expect FAILED.

Each case is (exercise, what the wrong answer does, the edit that introduces it into the solution)."""
import pytest

from chapter_helpers import (ROOT, assert_fails_its_checker_and_only_its_own, assert_the_solution_passes_every_checker,
                             assert_the_untouched_exercises_are_not_attempted, case_ids, grade_edited)

SOLUTION = ROOT / "solutions" / "ch08_biped_walker.py"

REWARD = "v_x - 3.0 * p_y**2 - 50.0 * p_z**2 + 25.0 * Ts_over_Tf - 0.02 * np.sum(tau**2)"
WRONG_ANSWERS = [
    ("biped_reward", "the torque in N m (3 N m per unit action) instead of normalised",
     "0.02 * np.sum(tau**2)", "0.02 * np.sum((3.0 * tau)**2)"),
    ("biped_reward", "a missing square on p_y", "3.0 * p_y**2", "3.0 * p_y"),
    ("biped_reward", "|p_y| instead of p_y^2", "3.0 * p_y**2", "3.0 * abs(p_y)"),
    ("biped_reward", "a missing square on p_z (rewards crouching: p_z < 0)", "50.0 * p_z**2", "50.0 * p_z"),
    ("biped_reward", "the alive bonus as 25 per step", "25.0 * Ts_over_Tf", "25.0"),
    ("biped_reward", "the alive bonus hard-coded at the env's 25 x 0.025 / 10", "25.0 * Ts_over_Tf", "0.0625"),
    ("biped_reward", "the mean of the squared torques instead of their sum", "np.sum(tau**2)", "np.mean(tau**2)"),
    ("biped_reward", "the squared sum of the torques instead of the sum of squares", "np.sum(tau**2)",
     "np.sum(tau)**2"),
    ("biped_reward", "no survival bonus", " + 25.0 * Ts_over_Tf", ""),
    ("success_rate", "a fraction instead of a percentage", "return 100.0 * sum(outcomes) / len(outcomes)",
     "return sum(outcomes) / len(outcomes)"),
    ("success_rate", "whole percentages (integer division)", "return 100.0 * sum(outcomes) / len(outcomes)",
     "return 100 * sum(outcomes) // len(outcomes)"),
    ("success_rate", "counts the failures", "return 100.0 * sum(outcomes) / len(outcomes)",
     "return 100.0 * (len(outcomes) - sum(outcomes)) / len(outcomes)"),
    ("success_rate", "no episodes gives 0% instead of an error",
     'raise ValueError("success_rate needs at least one episode (TE = 0)")', "return 0.0"),
    ("success_rate", "no check: an empty list divides by zero (ZeroDivisionError, not ValueError)",
     "    if not outcomes:\n        raise ValueError(\"success_rate needs at least one episode (TE = 0)\")\n", ""),
    ("terminated", "the tilt bound in degrees (45) instead of 0.7854 rad", "> 0.7854 or abs(pitch) > 0.7854 or "
     "abs(yaw) > 0.7854", "> 45 or abs(pitch) > 45 or abs(yaw) > 45"),
    ("terminated", ">= instead of > at the tilt bound", "abs(roll) > 0.7854 or abs(pitch) > 0.7854 or "
     "abs(yaw) > 0.7854", "abs(roll) >= 0.7854 or abs(pitch) >= 0.7854 or abs(yaw) >= 0.7854"),
    ("terminated", "< instead of <= at the height bound", "torso_height <= 0.1", "torso_height < 0.1"),
    ("terminated", ">= instead of > at the lateral bound", "abs(p_y) > 1.0", "abs(p_y) >= 1.0"),
    ("terminated", "forgets yaw", " or abs(yaw) > 0.7854", ""),
    ("terminated", "forgets roll", "abs(roll) > 0.7854 or ", ""),
    ("terminated", "the paper's literal p_y > 1: no absolute value", "abs(p_y) > 1.0", "p_y > 1.0"),
    ("terminated", "the paper's literal phi > 0.7854: no absolute values",
     "abs(roll) > 0.7854 or abs(pitch) > 0.7854 or abs(yaw) > 0.7854",
     "roll > 0.7854 or pitch > 0.7854 or yaw > 0.7854"),
    ("terminated", "pi / 4 instead of the paper's 0.7854 (ends at exactly 0.7854)",
     "abs(roll) > 0.7854 or abs(pitch) > 0.7854 or abs(yaw) > 0.7854",
     "max(abs(roll), abs(pitch), abs(yaw)) > np.pi / 4"),
    ("terminated", "the height bound on p_z (forgets the standing height 0.625 m)", "torso_height <= 0.1",
     "torso_height - 0.625 <= 0.1"),
    ("terminated", "the height bound a little off (0.105 m): passes the probes at 0.1, 0.11 and 0.05 m",
     "torso_height <= 0.1", "torso_height <= 0.105"),
    ("terminated", "the tilt bound rounded up to 0.786 rad", "abs(roll) > 0.7854 or abs(pitch) > 0.7854 or "
     "abs(yaw) > 0.7854", "abs(roll) > 0.786 or abs(pitch) > 0.786 or abs(yaw) > 0.786"),
    ("terminated", "roll and pitch bounded together, as one tilt angle", "abs(roll) > 0.7854 or abs(pitch) > 0.7854",
     "np.hypot(roll, pitch) > 0.7854"),
    ("biped_reward", "|v_x|: pays walking backwards too", "float(v_x -", "float(abs(v_x) -"),
    ("success_rate", "rounded to one decimal", "return 100.0 * sum(outcomes) / len(outcomes)",
     "return round(100.0 * sum(outcomes) / len(outcomes), 1)"),
]


def test_the_solution_passes_every_ch08_checker():
    assert REWARD in SOLUTION.read_text()  # the edits below are made on this line
    assert_the_solution_passes_every_checker("ch08", WRONG_ANSWERS)


def test_the_untouched_exercises_are_not_attempted():
    assert_the_untouched_exercises_are_not_attempted("ch08", WRONG_ANSWERS)


@pytest.mark.parametrize("name,wrong,old,new", WRONG_ANSWERS, ids=case_ids(WRONG_ANSWERS))
def test_a_named_wrong_answer_fails_its_checker_and_only_its_own(tmp_path, name, wrong, old, new):
    assert_fails_its_checker_and_only_its_own(grade_edited(tmp_path, "ch08", SOLUTION, old, new), name, wrong)


def test_the_empty_list_failure_says_a_value_error_was_expected(tmp_path):
    old = "    if not outcomes:\n        raise ValueError(\"success_rate needs at least one episode (TE = 0)\")\n"
    results = grade_edited(tmp_path, "ch08", SOLUTION, old, "")
    assert "a ValueError" in results["success_rate"].detail and "ZeroDivisionError" in results["success_rate"].detail
