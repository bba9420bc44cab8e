"""Chapter 7's results read against made-up results: the exported actors a plan's runs published, the variant table,
the within-seed-noise sentence and the history verdict generated from the numbers (each outcome, and none), and the
chapter's code cells run (quick mode) with softac.runs.DEFAULT_RESULTS pointed at a temporary folder that holds
chapter 5's committed Hopper and Ant results and made-up chapter 7 runs."""
import json
import shutil
from pathlib import Path

import numpy as np
import pytest

from softac.baselines import TD3
from softac.results import (against_reference, exported_actors, history_verdict, iqm_difference_interval,
                            seed_statistics, statistics_at, variant_table)
from softac.sac import SAC

from chapter_helpers import ROOT, exported_actor, publish_made_up_run, run_chapter

CHAPTER = ROOT / "book" / "07_real_robot_engineering.py"
COMMITTED = ROOT / "book" / "results" / "mujoco"
BUDGET = 100_000


def publish(plan, experiment: str, seed: int, steps_done: int, final_return: float, actor: dict | None = None):
    """A made-up run of ``experiment`` published by the run queue's own writer: evaluation rows every 5,000 steps up
    to ``steps_done``, rising to ``final_return``, its metadata and optionally an exported actor."""
    steps = list(range(5000, steps_done + 1, 5000))
    rows = [{"step": step, "return_mean": final_return * step / BUDGET, "return_std": 1.0, "return_min": 0.0,
             "return_max": final_return, "wall_time_s": step / 100, "alpha": 0.1} for step in steps]
    publish_made_up_run(plan, experiment, seed, steps_done, rows, actor)


def stats(*returns):
    return seed_statistics(list(returns))


# ---------------------------------------------------------------------------------------------- the helpers
def test_exported_actors_lists_the_published_actors_of_an_experiment_only(plan):
    assert exported_actors(plan, "ch07-pink-noise") == {}
    actor = exported_actor(SAC, "Hopper-v5", exploration_noise="pink")
    publish(plan, "ch07-pink-noise", 2, BUDGET, 900.0, actor)
    publish(plan, "ch07-pink-noise", 0, BUDGET, 800.0)  # no actor exported
    publish(plan, "ch07-lowpass", 1, BUDGET, 700.0, exported_actor(SAC, "softac/Hopper-lowpass10hz-v0"))
    found = exported_actors(plan, "ch07-pink-noise")
    assert list(found) == [("Hopper-v5", 2)]
    assert SAC.load_actor(found[("Hopper-v5", 2)]).config.exploration_noise == "pink"
    lowpass = exported_actors(plan, "ch07-lowpass")  # a namespaced id publishes into a subfolder
    assert list(lowpass) == [("softac/Hopper-lowpass10hz-v0", 1)]
    assert lowpass[("softac/Hopper-lowpass10hz-v0", 1)].exists()
    (plan.results_root / "ch07_pink_noise" / "Hopper-v5_seed2.json").unlink()  # the JSON marks a publish complete
    assert exported_actors(plan, "ch07-pink-noise") == {}


def test_the_variant_table_gives_each_variant_on_its_own_environment_or_says_how_far_it_is(plan):
    for seed, value in enumerate([1000.0, 1200.0, 1100.0]):
        publish(plan, "ch07-delay1", seed, BUDGET, value)
    publish(plan, "ch07-delay1-history4", 0, 50_000, 400.0)  # halfway: nothing at 100k yet
    variants = {"plain": (plan.results("ch07-delay1"), "softac/Hopper-delay1-v0", BUDGET),
                "history": (plan.results("ch07-delay1-history4"), "softac/Hopper-delay1-history4-v0", BUDGET),
                "pink": (plan.results("ch07-pink-noise"), "Hopper-v5", BUDGET)}
    lines = variant_table(variants).splitlines()
    plain = next(line for line in lines if line.startswith("plain"))
    assert "softac/Hopper-delay1-v0" in plain and "1,100" in plain and "1,000 to 1,200" in plain and " 3 " in plain
    assert "not at this step yet" in next(line for line in lines if line.startswith("history"))  # partly run
    assert "not run yet" in next(line for line in lines if line.startswith("pink"))
    assert statistics_at(plan.results("ch07-delay1")["softac/Hopper-delay1-v0"], BUDGET).iqm == pytest.approx(1100.0)


def test_against_reference_reads_the_seeds_ordering_and_gives_the_difference_interval():
    white = stats(700.0, 1200.0, 1600.0)
    overlapping = against_reference("pink", stats(900.0, 1000.0, 1300.0), "white", white)
    assert "pink minus white: IQM -100; seed against seed from -700 to +600" in overlapping  # 1066.7 - 1166.7
    low, high = iqm_difference_interval(stats(900.0, 1000.0, 1300.0), white)
    assert -700.0 < low < -100.0 < high < 600.0  # inside the seeds' own extremes
    assert f"a percentile bootstrap gives [{low:+,.0f}, {high:+,.0f}]" in overlapping
    assert "overlap" in overlapping and "Verdict: within the seed noise of white; no cost is shown" in overlapping
    assert "do not exclude one as large as 700 (the worst pink seed against the best white seed)" in overlapping
    below = against_reference("filter", stats(100.0, 200.0, 300.0), "white", white)
    assert "Every white seed ended above every filter seed" in below and "p = 0.10" in below
    assert "Verdict: a cost, indicated, not established" in below
    above = against_reference("pink", stats(2000.0, 2100.0, 2200.0), "white", white)
    assert "Verdict: no cost; a gain, indicated, not established" in above
    # an IQM outside the reference's range is no verdict by itself: here the seeds overlap
    outside = against_reference("pink", stats(474.0, 2667.0, 3140.0), "white", stats(410.0, 782.0, 838.0))
    assert "Verdict: within the seed noise" in outside and "p = 0.40" in outside and "as large as 364" in outside
    assert against_reference("pink", None, "white", white) == ("pink: no seed at this step yet, so pink is not "
                                                                "compared with white.")
    one_seed = against_reference("filter", stats(100.0), "white", white)
    assert "not compared with white yet" in one_seed and "Verdict" not in one_seed


def test_against_reference_with_more_seeds_an_interval_above_zero_and_ties():
    four = against_reference("filter", stats(1.0, 2.0, 3.0, 4.0), "white", stats(5.0, 6.0, 7.0, 8.0))
    assert "p = 0.029" in four and "Verdict: a cost, a difference at 5%" in four  # the verdict follows p
    # the bootstrap interval above 0 while the seeds overlap: no cost shown, the worst seed's shortfall named
    lifted = against_reference("a", stats(10.0, 11.0, 100.0), "b", stats(0.0, 1.0, 10.5))
    assert iqm_difference_interval(stats(10.0, 11.0, 100.0), stats(0.0, 1.0, 10.5))[0] > 0
    assert "as large as 0.5 (the worst a seed against the best b seed)" in lifted
    tied = against_reference("a", stats(5.0, 5.0, 5.0), "b", stats(5.0, 5.0, 5.0))
    assert "IQM 0.0;" in tied and "a tie" in tied and "Verdict: within the seed noise of b; no seed shows a cost" in tied
    assert "-0" not in tied


def test_the_difference_interval_resamples_each_side_and_needs_two_seeds():
    a, b = stats(10.0, 10.0, 10.0), stats(1.0, 2.0, 3.0)
    low, high = iqm_difference_interval(a, b)
    assert 7.0 <= low < 8.0 < high <= 9.0  # only b varies: 10 minus the bootstrap of b's mean
    with pytest.raises(ValueError, match="2 seeds a side"):
        iqm_difference_interval(stats(1.0), b)


@pytest.mark.parametrize("plain,stacked,words", [
    ((500.0, 600.0, 550.0), (900.0, 1000.0, 950.0), "these seeds point to the history (an ordering, not established)"),
    ((900.0, 1000.0, 950.0), (500.0, 600.0, 550.0), "these seeds point to the plain observation"),
    ((500.0, 900.0, 700.0), (600.0, 1000.0, 800.0), "these seeds do not separate what the missing action costs"),
])
def test_the_history_verdict_reads_each_outcome_from_the_numbers(plain, stacked, words):
    text = history_verdict(stats(*plain), stats(*stacked), stats(1200.0, 1300.0, 1250.0), k=4, obs_dim=11, act_dim=3,
                           control_period_ms=8)
    assert words in text and "56 numbers in place of 11" in text
    assert sum(phrase in text for phrase in ("point to the history", "point to the plain",
                                             "these seeds do not separate")) == 1  # one reading, not two
    assert (f"IQM gaps {1250 - np.mean(plain):+,.0f} for the plain learner, the delay's cost, and "
            f"{1250 - np.mean(stacked):+,.0f} for the history's") in text  # three seeds: the IQM is the mean
    # the delay's cost is read by the rank test against the undelayed seeds, not from the IQM gap alone
    assert "Every undelayed seed ended above every plain seed" in text
    assert "is not what the delay predicts" not in text and "ended above SAC without" not in text  # none above


def test_the_history_verdict_flags_a_delayed_learner_above_every_undelayed_seed():
    text = history_verdict(stats(300.0, 220.0, 350.0), stats(1500.0, 1700.0, 1300.0), stats(780.0, 410.0, 840.0),
                           k=4, obs_dim=11, act_dim=3, control_period_ms=8)
    assert "Every history seed ended above every undelayed seed" in text
    assert ("That the history learner on the delayed robot ended above SAC without any delay is not what the delay "
            "predicts") in text and "rank test p = 0.10" in text and "wider input" in text
    assert "the plain learner on the delayed" not in text  # the plain learner stayed below
    plain_ahead = history_verdict(stats(900.0, 950.0, 1000.0), stats(300.0, 350.0, 400.0), stats(500.0, 600.0, 700.0),
                                  k=4, obs_dim=11, act_dim=3, control_period_ms=8)
    assert "That the plain learner on the delayed robot ended above SAC without any delay, with the same" in plain_ahead
    assert "the history learner on the delayed" not in plain_ahead and "the past actions" not in plain_ahead
    both = history_verdict(stats(900.0, 950.0, 1000.0), stats(1300.0, 1350.0, 1400.0), stats(500.0, 600.0, 700.0),
                           k=4, obs_dim=11, act_dim=3, control_period_ms=8)
    assert "Both delayed learners ended above SAC without any delay" in both and "seed noise is the first" in both
    assert "That the history learner" not in both and "That the plain learner" not in both  # one reading, not two
    one_undelayed = history_verdict(stats(300.0, 350.0, 400.0), stats(1300.0, 1350.0, 1400.0), stats(500.0),
                                    k=4, obs_dim=11, act_dim=3, control_period_ms=8)
    assert "ended above SAC without" not in one_undelayed  # one undelayed seed: no ordering read


def test_the_history_verdict_without_two_seeds_a_side_reads_nothing():
    text = history_verdict(None, stats(1.0, 2.0), k=4, obs_dim=11, act_dim=3, control_period_ms=8)
    assert text == ("The delayed runs are not compared yet (plain: no seed at this step), and nothing is read "
                    "from them.")
    assert "Read:" not in history_verdict(None, None, k=4, obs_dim=11, act_dim=3, control_period_ms=8)
    one_each = history_verdict(stats(500.0), stats(900.0), stats(1200.0, 1300.0), k=4, obs_dim=11, act_dim=3,
                               control_period_ms=8)
    assert "Read:" not in one_each and "1 plain and 1 history seed(s)" in one_each


# ---------------------------------------------------------------------------------------------- the chapter
def _results_with_chapter5(plan) -> Path:
    """The temporary results folder with chapter 5's committed Hopper and Ant runs copied in (the chapter reads
    its actors and its white-noise reference from there)."""
    target = plan.results_root / "mujoco"
    target.mkdir(parents=True)
    for path in COMMITTED.iterdir():
        if path.name.startswith(("Hopper-v5_seed", "Ant-v5_seed")):
            shutil.copy(path, target / path.name)
    return plan.results_root


def test_the_chapter_compares_and_measures_what_has_been_committed(monkeypatch, plan):
    root = _results_with_chapter5(plan)
    for seed, value in enumerate([1000.0, 1300.0, 1500.0]):  # white-noise SAC by today's code (ch06-twin-q)
        publish(plan, "ch06-twin-q", seed, BUDGET, value)
    pink = exported_actor(SAC, "Hopper-v5", exploration_noise="pink")
    for seed, value in enumerate([1200.0, 1000.0, 1100.0]):  # inside the white range (1,000 to 1,500)
        publish(plan, "ch07-pink-noise", seed, BUDGET, value, pink)
    publish(plan, "ch07-lowpass", 0, 40_000, 300.0)  # partly run
    for seed, value in enumerate([500.0, 600.0, 550.0]):
        publish(plan, "ch07-delay1", seed, BUDGET, value)
    for seed, value in enumerate([900.0, 1000.0, 950.0]):  # every history seed above every plain one
        publish(plan, "ch07-delay1-history4", seed, BUDGET, value)
    td3 = exported_actor(TD3, "Ant-v5")
    for seed in range(3):
        publish(plan, "ch07-td3-ant", seed, BUDGET, 800.0, td3)
    text = run_chapter(CHAPTER, monkeypatch, root)
    assert "ch07-pink-noise: complete, Hopper-v5 seeds [0, 1, 2] at 100,000 steps" in text
    assert "ch07-lowpass: partly run" in text and "seed 0 at 40,000" in text
    assert "pink noise minus white noise: IQM -167;" in text and "Verdict: within the seed noise of white noise" in text
    assert "Against SAC without the delay (IQM 1,267" in text  # the same reference, undelayed
    assert "Every undelayed seed ended above every plain seed" in text
    assert "10 Hz filter: no seed at this step yet" in text
    assert "Every history seed ended above every plain seed" in text and "these seeds point to the history" in text
    assert "plotted: ['white noise (ch06-twin-q)', 'pink noise', '10 Hz filter']" in text  # partly run: drawn so far
    assert text.count("ch07-pink-noise seed ") == 3 and "(pink sampling)" in text  # the trained pink actors measured
    assert "ch07-lowpass: no exported actor yet" in text
    for kind in ("push", "friction", "mass", "terrain"):
        assert f"{kind:<9} SAC: nominal" in text and f"{kind:<9} TD3: nominal" in text
    assert "kept" in text and "has no exported actor yet" not in text


def test_the_chapter_reads_the_history_follow_up_by_the_rule_fixed_before_its_runs(monkeypatch, plan):
    root = _results_with_chapter5(plan)
    for seed, value in enumerate([500.0, 600.0, 700.0]):  # undelayed, the seeds that prompted the follow-up
        publish(plan, "ch06-twin-q", seed, BUDGET, value)
        publish(plan, "ch07-delay1-history4", seed, BUDGET, value + 1000.0)
    for seed, value in zip((6, 7, 8), [600.0, 700.0, 800.0]):  # the history without the delay
        publish(plan, "ch07-history4", seed, BUDGET, value)  # overlaps the fresh plain seeds: 2 fails
    for seed, value in zip((3, 4, 5), [550.0, 650.0, 750.0]):
        publish(plan, "ch07-undelayed-fresh", seed, BUDGET, value)
        publish(plan, "ch07-delay1-history4-fresh", seed, BUDGET, value + 900.0)  # the lead again: 1 holds
    text = run_chapter(CHAPTER, monkeypatch, root)
    assert ("1. fresh delayed-history 1,450, 1,550, 1,650 (IQM 1,550) against fresh plain undelayed 550, 650, 750 "
            "(IQM 650): every fresh delayed-history seed ended above every fresh plain seed, as the question asks: it "
            "holds (one-sided exact rank test p = 0.05)") in text
    assert "not every undelayed-history seed ended above every fresh plain seed: the question fails" in text
    questions = [line for line in text.splitlines() if line.startswith(("1. ", "2. "))]
    assert len(questions) == 2 and not any("two-sided" in line or "interim" in line for line in questions)
    assert ("The reading by the rule fixed before the follow-up's runs: the lead comes back with fresh seeds "
            "(one-sided p = 0.05), but the history without the delay does not show it") in text


def test_the_chapter_without_chapter_7_results_says_not_run_yet_everywhere(monkeypatch, plan):
    text = run_chapter(CHAPTER, monkeypatch, _results_with_chapter5(plan))
    for name in ("ch07-pink-noise", "ch07-lowpass", "ch07-delay1", "ch07-delay1-history4", "ch07-td3-ant"):
        assert f"{name}: not run yet" in text
    assert "The delayed runs are not compared yet" in text and "Read:" not in text
    assert "ch07-td3-ant has no exported actor yet" in text
    assert "pink noise and white noise: no seed at this step yet" in text  # nor the reference (ch06-twin-q)
    assert "ch06-twin-q: not run yet" in text


def _publish_flat(plan, experiment: str, seed: int, first: int, last: int, value: float,
                  first_value: float | None = None):
    """A made-up run whose evaluation rows, every 2,500 steps from ``first`` to ``last``, all read ``value`` (the first
    row ``first_value``, where given: a continuation's evaluation of its source's policy)."""
    rows = [{"step": step, "return_mean": value, "return_std": 1.0, "return_min": value, "return_max": value,
             "wall_time_s": step / 100, "alpha": 0.1} for step in range(first, last + 1, 2500)]
    if first_value is not None:
        rows[0].update(return_mean=first_value, return_min=first_value, return_max=first_value)
    publish_made_up_run(plan, experiment, seed, last, rows)


def test_the_chapter_reads_the_data_reuse_arms_at_equal_new_steps(monkeypatch, plan):
    for seed in range(3):
        _publish_flat(plan, "ch07-relabel-source", seed, 2500, 50_000, 1500.0)
        # the source's steps included; at 0 new steps both evaluate the source's policy: the same row
        _publish_flat(plan, "ch07-relabel", seed, 50_000, 80_000, 800.0 + 50 * seed, first_value=100.0 + seed)
        _publish_flat(plan, "ch07-relabel-stale", seed, 50_000, 80_000, 500.0 + 50 * seed, first_value=100.0 + seed)
    for seed in range(2):  # one seed of starting over still to run
        _publish_flat(plan, "ch07-relabel-restart", seed, 2500, 30_000, 200.0 + 50 * seed)
    text = run_chapter(CHAPTER, monkeypatch, _results_with_chapter5(plan))
    assert "ch07-relabel: complete" in text and "ch07-relabel-restart: partly run" in text
    assert "relabelled arm 100.0, 101.0, 102.0, stale arm 100.0, 101.0, 102.0: equal, as one checkpoint" in text
    for at in ("5,000", "30,000"):
        assert f"after {at} new environment steps on softac/Hopper-speed1-v0" in text
    assert text.count("Every relabelled continuation seed ended above every stale continuation seed") == 2
    assert text.count("Every relabelled continuation seed ended above every fresh start seed") == 2
    assert "plotted: ['relabelled continuation', 'stale continuation', 'fresh start']" in text
    table = text[text.index("after 30,000 new"):]
    line = next(line for line in table.splitlines() if line.startswith("relabelled continuation"))
    assert "80,000" in line and "850" in line and "800 to 900" in line  # read at the source's 50k + 30k new


def test_the_chapter_without_the_data_reuse_runs_compares_nothing(monkeypatch, plan):
    text = run_chapter(CHAPTER, monkeypatch, _results_with_chapter5(plan))
    for name in ("ch07-relabel-source", "ch07-relabel", "ch07-relabel-stale", "ch07-relabel-restart"):
        assert f"{name}: not run yet" in text
    assert text.count("relabelled continuation and fresh start have no seed at this step yet") == 2
    assert "Every relabelled continuation seed" not in text and "plotted: []" in text


def test_the_chapter_reads_the_asynchronous_runs_against_the_synchronous_seeds_they_share(monkeypatch, plan):
    for seed, value in enumerate([-150.0, -140.0, -160.0, -300.0, -310.0]):  # seeds 3 and 4 are not compared
        _publish_flat(plan, "ch04-pendulum-15k", seed, 2500, 15_000, value)
        path = plan.results_root / "pendulum" / f"Pendulum-v1_seed{seed}.json"  # SAC.update, as the committed runs
        meta = json.loads(path.read_text())
        meta["sac_config"]["fused_update"] = False
        path.write_text(json.dumps(meta))
    def with_lag(experiment: str, env_file: str, seed: int, measured: dict):
        path = plan.results_root / experiment.replace("-", "_") / f"{env_file}_seed{seed}.json"
        meta = json.loads(path.read_text())
        meta["async"] = measured
        path.write_text(json.dumps(meta))

    for seed, value in enumerate([-145.0, -155.0, -150.0]):  # inside the synchronous seeds' range: overlap
        _publish_flat(plan, "ch07-async-pendulum-lead8", seed, 2500, 15_000, value)
        with_lag("ch07-async-pendulum-lead8", "Pendulum-v1", seed, {  # 15,000 steps less 5,000 random ones
            "policy_lag_mean": 8.0, "policy_lag_max": 8, "policy_lag_bound": 8, "updates": 10_000, "update_ratio": 1.0})
    for seed, value in enumerate([-400.0, -420.0, -410.0]):  # every seed below every synchronous one
        _publish_flat(plan, "ch07-async-pendulum-lead200", seed, 2500, 15_000, value)
        with_lag("ch07-async-pendulum-lead200", "Pendulum-v1", seed, {  # 25 below the cap's 224.5: not at its cap
            "policy_lag_mean": 199.5, "policy_lag_max": 249, "policy_lag_bound": 249, "updates": 10_000,
            "update_ratio": 1.0})
    for seed, value in enumerate([700.0, 800.0, 900.0]):  # the Hopper reference, complete
        publish(plan, "ch06-twin-q", seed, BUDGET, value)
    publish(plan, "ch07-async-hopper-lead200", 0, 10_000, 100.0)  # partly run: nothing learned from yet at 5,000
    with_lag("ch07-async-hopper-lead200", "Hopper-v5", 0, {
        "policy_lag_mean": None, "policy_lag_max": None, "policy_lag_bound": 249, "updates": 0, "update_ratio": None})
    text = run_chapter(CHAPTER, monkeypatch, _results_with_chapter5(plan))
    assert "updates 10,000, 10,000, 10,000 (the Trainer's: 10,000)" in text and "sat at its cap, as predicted" in text
    assert "(199.50, 199.50, 199.50)" in text and "NOT within it: the sampler did not always sit at its cap" in text
    assert "no finished run's metadata carries a lag measurement yet" in text  # the partly run Hopper
    assert "the second look (mean return over all evaluations) waits until" in text
    lines = text.splitlines()
    synchronous = [line for line in lines if line.startswith("synchronous (ch04-pendulum-15k, seeds [0, 1, 2])")]
    assert len(synchronous) == 2 and all(" 3 " in line and "-150" in line for line in synchronous)  # seeds 0-2 only
    lead8 = next(line for line in lines if line.startswith("Pendulum-v1, L = 8, K = 1:"))
    assert "The seeds overlap: they do not order the two loops, and the IQM gap of +0 is not resolved" in lead8
    lead200 = next(line for line in lines if line.startswith("Pendulum-v1, L = 200, K = 50:"))
    assert "Every asynchronous seed ended below every synchronous one" in lead200 and "p = 0.10" in lead200
    second_look = [line for line in lines if line.startswith("a second look, chosen after the Pendulum runs")]
    assert len(second_look) == 2 and "mean return over all evaluations IQM -410" in second_look[1]  # flat rows
    assert "Every asynchronous seed ended below every synchronous one" in second_look[1]
    hopper = next(line for line in lines if line.startswith("Hopper-v5, L = 200, K = 50:"))
    assert "not run yet" in hopper and "Every asynchronous seed" not in hopper
