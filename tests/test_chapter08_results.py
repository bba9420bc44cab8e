"""Chapter 8's study read against made-up results: the episode log as the run queue writes it, the per-seed sums of
the paper's Tables 2 and 3 (within the budget, complete seeds only in the statistics), the table, and the chapter's
code cells run (quick mode) with softac.runs.DEFAULT_RESULTS pointed at a temporary folder, with none, some or all
of the study's runs committed, and its checks of the episode logs failing on a log that breaks them."""
import numpy as np
import pytest

from softac import runs
from softac.envs import BIPED_ID
from softac.envs.biped import MAX_EPISODE_STEPS, success_rate
from softac.results import (PAPER_BIPED, biped_study_table, interquartile_mean, outcome_statistics, read_episodes,
                            training_episodes, training_outcomes)
from softac.sac import SAC

from chapter_helpers import ROOT, exported_actor, publish_made_up_run, run_chapter

CHAPTER = ROOT / "book" / "08_case_study_bipedal_walker.py"
BUDGET = 200_000


def made_up_episodes(short: int, full_returns: list[float], successes: list[bool], short_length: int = 20,
                     short_return: float = -20.0) -> list[dict]:
    """``short`` terminated episodes of ``short_length`` steps (a learner that falls), then one full episode (Tf)
    per entry of ``full_returns``, truncated, each a success or not; the steps tile."""
    episodes, step = [], 0
    for _ in range(short):
        step += short_length
        episodes.append({"step": step, "return": short_return, "length": short_length, "terminated": True,
                         "success": False})
    for value, success in zip(full_returns, successes):
        step += MAX_EPISODE_STEPS
        episodes.append({"step": step, "return": value, "length": MAX_EPISODE_STEPS, "terminated": False,
                         "success": success})
    return episodes


def publish(plan, experiment: str, seed: int, steps_done: int, episodes: list[dict], final_return: float,
            final_success: float, actor: dict | None = None):
    """A made-up run of ``experiment``, published by the run queue's own writer: evaluation rows every 5,000 steps up
    to ``steps_done`` (the last with these values), its metadata, its episode log and optionally an actor."""
    rows = [{"step": step, "return_mean": -50.0, "return_std": 1.0, "return_min": -51.0, "return_max": -49.0,
             "wall_time_s": step / 100, "alpha": 0.1, "success_rate": 0.0}
            for step in range(5000, steps_done + 1, 5000)]
    rows[-1].update(return_mean=final_return, success_rate=final_success)
    publish_made_up_run(plan, experiment, seed, steps_done, rows, actor, episodes)


def full_run(short: int, full_return: float, every_nth_success: int) -> list[dict]:
    """Tiles the budget: short x 20 steps, then as many full episodes as fit, with an unfinished one at the end."""
    n_full = (BUDGET - 20 * short) // MAX_EPISODE_STEPS
    successes = [i % every_nth_success == 0 for i in range(n_full)] if every_nth_success else [False] * n_full
    return made_up_episodes(short, [full_return] * n_full, successes)


# ---------------------------------------------------------------------------------------------- the episode log
def test_read_episodes_reads_the_log_as_the_run_queue_writes_it(tmp_path):
    episodes = made_up_episodes(2, [30.5, 99.25], [False, True])
    path = tmp_path / "log.csv"
    path.write_text(runs._plain_csv(runs._episode_rows(episodes)))
    log = read_episodes(path)
    assert log["step"].tolist() == [20, 40, 440, 840] and log["length"].tolist() == [20, 20, 400, 400]
    assert log["return"].tolist() == [-20.0, -20.0, 30.5, 99.25]
    assert log["terminated"].tolist() == [True, True, False, False] and log["success"].tolist() == [False] * 3 + [True]
    assert log["success"].dtype == bool and log["step"].dtype == np.int64


def test_a_malformed_episode_log_is_an_error_naming_the_file_and_line(tmp_path):
    path = tmp_path / "log.csv"
    path.write_text("step,return,length,terminated,success\n20,-1.0,20,True,False\n40,-1.0,20,yes,False\n")
    with pytest.raises(ValueError, match=r"log\.csv, line 3: terminated must be True or False, got 'yes'"):
        read_episodes(path)
    path.write_text("step,return,length,terminated,success\n20,-1.0,twenty,True,False\n")
    with pytest.raises(ValueError, match="line 2: length must be a number"):
        read_episodes(path)
    path.write_text("step,return,length,terminated\n200,-1.0,200,False\n")  # Pendulum's log: no success column
    with pytest.raises(ValueError, match=r"missing columns \['success'\]"):
        read_episodes(path)
    with pytest.raises(ValueError, match="no such episode log"):
        read_episodes(tmp_path / "absent.csv")


# ---------------------------------------------------------------------------------------------- Tables 2 and 3
def test_the_outcomes_sum_the_training_episodes_that_ended_within_the_budget(plan):
    complete = full_run(250, 60.0, 4)
    publish(plan, "ch08-biped-sac", 0, BUDGET, complete, 150.0, 80.0)
    halfway = made_up_episodes(100, [10.0] * 200, [False] * 200)  # 2,000 + 80,000 steps
    publish(plan, "ch08-biped-sac", 1, 85_000, halfway, 40.0, 10.0)
    # a run that went on past this experiment's budget (as a run shared with a longer experiment would): the
    # episodes that ended after 200,000 steps are not this experiment's
    longer = full_run(250, 60.0, 0) + [{"step": BUDGET + 200, "return": 1e6, "length": 400, "terminated": False,
                                        "success": True}]
    publish(plan, "ch08-biped-sac", 2, BUDGET + 400, longer, 120.0, 60.0)
    outcomes = training_outcomes(plan, "ch08-biped-sac", BIPED_ID)
    assert sorted(outcomes) == [0, 1, 2]
    zero = outcomes[0]
    n_full = (BUDGET - 250 * 20) // 400
    assert zero.episodes == 250 + n_full and zero.total_reward == pytest.approx(250 * -20.0 + n_full * 60.0)
    assert zero.successes == len(range(0, n_full, 4)) and zero.complete
    flags = [e["success"] for e in complete]
    assert zero.success_rate == pytest.approx(success_rate(flags))  # eq. (success-rate), the env's own function
    assert (zero.final_return, zero.final_success_rate) == (150.0, 80.0)  # the evaluation at the budget
    one = outcomes[1]
    assert not one.complete and one.final_return is None and one.episodes == 300 and one.steps_done == 85_000
    two = outcomes[2]
    assert two.complete and two.episodes == 250 + n_full and two.successes == 0  # the 1e6 episode is left out
    assert two.total_reward == pytest.approx(250 * -20.0 + n_full * 60.0)
    logs = training_episodes(plan, "ch08-biped-sac", BIPED_ID)
    assert logs[2]["step"].max() <= BUDGET and logs[2]["steps_done"] == BUDGET + 400
    # the statistics use the complete seeds only: a run halfway has a smaller total by construction
    totals = outcome_statistics(outcomes, "total_reward")
    assert totals.n_seeds == 2
    assert totals.iqm == pytest.approx(interquartile_mean([zero.total_reward, two.total_reward]))
    assert outcome_statistics(outcomes, "final_success_rate").returns == (80.0, 60.0)
    assert training_outcomes(plan, "ch08-biped-ddpg", BIPED_ID) == {}
    assert outcome_statistics({}, "success_rate") is None
    with pytest.raises(ValueError, match="unknown field 'returns'"):
        outcome_statistics(outcomes, "returns")


def test_a_run_that_has_not_published_its_metadata_is_not_read(plan):
    publish(plan, "ch08-biped-td3", 0, BUDGET, full_run(250, 5.0, 0), 10.0, 0.0)
    (plan.results_root / "ch08_biped_td3" / "softac" / "Biped-v0_seed0.json").unlink()  # the publish marks its end
    assert training_outcomes(plan, "ch08-biped-td3", BIPED_ID) == {}


def test_the_table_gives_each_seed_the_iqm_over_complete_seeds_and_the_papers_line(plan):
    for seed, value in enumerate([60.0, 70.0, 50.0]):
        publish(plan, "ch08-biped-sac", seed, BUDGET, full_run(250, value, 2), 100.0 + seed, 50.0)
    publish(plan, "ch08-biped-td3", 0, 100_000, made_up_episodes(100, [5.0] * 245, [False] * 245), 3.0, 0.0)
    learners = {"SAC": training_outcomes(plan, "ch08-biped-sac", BIPED_ID), "DDPG": {},
                "TD3": training_outcomes(plan, "ch08-biped-td3", BIPED_ID)}
    text = biped_study_table(learners)
    lines = text.splitlines()
    totals = [o.total_reward for o in learners["SAC"].values()]
    iqm_line = next(line for line in lines if line.startswith("SAC") and "IQM, 3 seed(s)" in line)
    assert f"{interquartile_mean(totals):,.0f}" in iqm_line and "101.0" in iqm_line  # the evaluations' IQM
    assert any(line.startswith("DDPG") and "not run yet" in line for line in lines)
    assert any(line.startswith("TD3") and "partly run" in line and "50.0" in line for line in lines)  # 100k of 200k
    assert not any(line.startswith("TD3") and "IQM" in line for line in lines)  # no complete TD3 seed
    for label, paper in PAPER_BIPED.items():
        line = next(line for line in lines if line.startswith(label) and " paper " in line)
        assert f"{paper['total_reward']:,.2f}" in line and f"{paper['success_rate']:.1f}" in line and "2,000" in line
    ci = next(line for line in lines if "95% CI" in line)
    assert f"total training reward [{min(totals):,.1f}, {max(totals):,.1f}]" in ci  # three seeds: the whole range


# ---------------------------------------------------------------------------------------------- the chapter
def test_the_chapter_tabulates_compares_and_films_what_has_been_committed(monkeypatch, plan):
    actor = exported_actor(SAC, BIPED_ID)
    for seed, (value, every) in enumerate([(90.0, 1), (80.0, 2), (85.0, 1)]):  # SAC: most full episodes succeed
        publish(plan, "ch08-biped-sac", seed, BUDGET, full_run(250, value, every), 120.0 + 10 * seed, 90.0, actor)
    for seed, value in enumerate([20.0, 30.0, 25.0]):  # TD3: no success at all, every seed below SAC's
        publish(plan, "ch08-biped-td3", seed, BUDGET, full_run(600, value, 0), 40.0 + seed, 0.0)
    publish(plan, "ch08-biped-ddpg", 1, 50_000, made_up_episodes(100, [5.0] * 120, [False] * 120), -10.0, 0.0)
    text = run_chapter(CHAPTER, monkeypatch, plan.results_root)
    assert "ch08-biped-sac: complete, softac/Biped-v0 seeds [0, 1, 2] at 200,000 steps" in text
    assert "ch08-biped-ddpg: partly run, 200,000 steps planned (softac/Biped-v0 seed 0 not started, seed 1 at " \
           "50,000, seed 2 not started)" in text
    assert "committed runs checked against the plan: 7" in text
    assert text.count("training episodes in its first 200,000 steps, checked") == 6
    assert "DDPG seed 1: 220 training episodes in its first 50,000 steps (partly run: 50,000 of 200,000), checked" \
        in text  # a run halfway is not presented as one over the budget
    assert "the 1,607 episodes that ended within the 5,000 random warm-up steps: none succeeded" in text
    assert "plotted: ['SAC', 'DDPG', 'TD3'] | not run yet: none | partly run: ['DDPG']" in text
    lines = text.splitlines()
    assert any(line.startswith("SAC") and "IQM, 3 seed(s)" in line for line in lines)
    assert "training SR (%): by IQM ours order SAC" in text and "> TD3" in text
    sr = next(line for line in lines if line.startswith("training SR (%): by IQM"))
    assert "the paper orders SAC > TD3: the same order." in sr and "DDPG" not in sr  # DDPG has no complete seed
    assert "SAC against TD3: Every SAC seed ended above every TD3 seed" in text and "p = 0.10" in text
    assert "SAC against DDPG: DDPG has no seed at this step yet" in text
    assert "best final evaluation: SAC seed 2, return 140.0 at 200,000 steps (of the 3 complete seeds with an " \
           "exported actor, of ['SAC'])" in text  # SAC's best; TD3 has no actor, DDPG no complete seed
    assert "no learned gait to show" not in text
    # the exported actor is untrained: it falls, and no gait is read from the feet of a fall
    assert "none of those episodes lasted Tf: no gait to read from its feet" in text and "runs or hops" not in text


def test_the_chapter_without_results_says_not_run_yet_everywhere(monkeypatch, plan):
    text = run_chapter(CHAPTER, monkeypatch, plan.results_root)
    for name in ("ch08-biped-sac", "ch08-biped-ddpg", "ch08-biped-td3"):
        assert f"{name}: not run yet" in text
    assert "no episode log committed yet: nothing to check" in text and "plotted: none" in text
    assert text.count("not run yet") >= 6 and "no learned gait to show" in text
    assert "no order is read" in text and "by IQM ours order" not in text


def test_the_chapter_rejects_an_episode_log_whose_success_did_not_reach_tf(monkeypatch, plan):
    episodes = full_run(250, 60.0, 2)
    episodes[0]["success"] = True  # a 20-step terminated episode marked a success: not the env's definition
    publish(plan, "ch08-biped-sac", 0, BUDGET, episodes, 100.0, 50.0)
    with pytest.raises(AssertionError, match=r"\('SAC', 0\)"):  # the episode-log check names the learner and seed
        run_chapter(CHAPTER, monkeypatch, plan.results_root)


def test_the_chapter_reads_tied_iqms_as_a_tie_not_as_the_papers_order(monkeypatch, plan):
    # SAC succeeds; DDPG and TD3 never do (0% each, a likely outcome under a strict criterion), and TD3's totals
    # are above DDPG's, the reverse of the paper's order
    for seed in range(3):
        publish(plan, "ch08-biped-sac", seed, BUDGET, full_run(250, 90.0 + seed, 2), 120.0, 50.0)
        publish(plan, "ch08-biped-ddpg", seed, BUDGET, full_run(600, 10.0 + seed, 0), 20.0, 0.0)
        publish(plan, "ch08-biped-td3", seed, BUDGET, full_run(600, 40.0 + seed, 0), 30.0, 0.0)
    text = run_chapter(CHAPTER, monkeypatch, plan.results_root)
    lines = text.splitlines()
    sr = next(line for line in lines if line.startswith("training SR (%): by IQM"))
    assert "> DDPG (0.0) = TD3 (0.0)" in sr and "ours tie where the paper orders them: not the same order" in sr
    total = next(line for line in lines if line.startswith("total training reward: by IQM"))
    assert total.index("TD3") < total.index("DDPG") and "a different order" in total
    assert ": the same order" not in sr + total


def test_the_chapter_reads_a_learner_with_seeds_still_running_over_its_complete_seeds_only(monkeypatch, plan):
    # DDPG ahead of SAC on both tables (the reverse of the paper), two of its seeds done and the third halfway
    for seed in range(3):
        publish(plan, "ch08-biped-sac", seed, BUDGET, full_run(250, 50.0 + seed, 4), 100.0, 40.0)
    for seed in range(2):
        publish(plan, "ch08-biped-ddpg", seed, BUDGET, full_run(250, 80.0 + seed, 1), 150.0, 90.0)
    publish(plan, "ch08-biped-ddpg", 2, 100_000, made_up_episodes(250, [1e4] * 237, [True] * 237), 500.0, 100.0)
    text = run_chapter(CHAPTER, monkeypatch, plan.results_root)
    lines = text.splitlines()
    sr = next(line for line in lines if line.startswith("training SR (%): by IQM"))
    n_full = (BUDGET - 250 * 20) // MAX_EPISODE_STEPS  # each complete seed's full episodes, after 250 falls
    ddpg_sr, sac_sr = 100 * n_full / (250 + n_full), 100 * len(range(0, n_full, 4)) / (250 + n_full)
    assert f"by IQM ours order DDPG ({ddpg_sr:.1f}, 2 of 3 seeds) > SAC ({sac_sr:.1f})" in sr
    assert "the paper orders SAC > DDPG: a different order" in sr
    total = next(line for line in lines if line.startswith("total training reward: by IQM"))
    assert "2 of 3 seeds" in total and "1e4" not in total and "a different order" in total
    # the seed halfway (its 237 episodes of 10,000 each would put DDPG's total far ahead) enters no statistic
    ddpg_iqm = next(line for line in lines if line.startswith("DDPG") and "IQM, 2 seed(s)" in line)
    complete_total = 250 * -20.0 + n_full * 80.5  # the mean of the two complete seeds' totals
    assert f"{complete_total:,.0f}" in ddpg_iqm and "150.0" in ddpg_iqm and "500.0" not in ddpg_iqm
    assert any(line.startswith("DDPG    2") and "partly run" in line for line in lines)
    # three seeds against two: even complete separation is p = 2 / C(5, 2) = 0.20
    assert "SAC against DDPG: Every DDPG seed ended above every SAC seed" in text and "p = 0.20" in text
    assert "partly run: ['DDPG']" in text and "TD3 has no seed at this step yet" in text


def test_the_chapter_reads_equal_learners_as_tied_on_every_field(monkeypatch, plan):
    for name in ("ch08-biped-sac", "ch08-biped-ddpg", "ch08-biped-td3"):
        for seed in range(3):
            publish(plan, name, seed, BUDGET, full_run(250, 60.0 + seed, 2), 100.0 + seed, 50.0)
    text = run_chapter(CHAPTER, monkeypatch, plan.results_root)
    for field in ("total training reward", "training SR (%)", "final evaluation return", "final evaluation SR (%)"):
        line = next(line for line in text.splitlines() if line.startswith(f"{field}: by IQM"))
        assert line.count(" = ") == 2 and " > " not in line.split(";")[0], line
    for a, b in (("SAC", "DDPG"), ("SAC", "TD3"), ("DDPG", "TD3")):
        assert f"{a} against {b}: {a}'s and {b}'s seeds overlap" in text and "p = 1.00" in text
    assert "ours tie where the paper orders them: not the same order" in text and ": the same order" not in text


def test_the_chapter_rejects_a_success_within_the_random_warm_up(monkeypatch, plan):
    episodes = made_up_episodes(0, [100.0] * 500, [True] + [False] * 499)  # a full-length success at step 400
    publish(plan, "ch08-biped-sac", 0, BUDGET, episodes, 100.0, 50.0)
    with pytest.raises(AssertionError, match=r"\('SAC', 0\)"):
        run_chapter(CHAPTER, monkeypatch, plan.results_root)
