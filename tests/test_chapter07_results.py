"""Chapter 7's results read against made-up results: its tables (book/bookhelpers/ch07.py) for each outcome and for
none, the declared comparisons pending and complete, and the chapter's code cells run (quick mode) with
softac.lab.runs.DEFAULT_RESULTS pointed at a temporary folder that holds chapter 5's committed Hopper, HalfCheetah and
Ant results and made-up chapter 7 runs."""
import json
import shutil
import sys
from pathlib import Path

import numpy as np
import pytest

from softac.lab.results import exported_actors, statistics_at
from softac.lab.stats import iqm_difference_interval, rank_test_p, read_hypothesis, seed_statistics
from softac.sac import SAC

from chapter_helpers import ROOT, exported_actor, publish_made_up_run, run_chapter

sys.path.insert(0, str(ROOT / "book"))  # the chapter imports its helpers as notebooks do, from book/
from bookhelpers.ch07 import Arm, kept_share_table, pairs_table, spread_cell  # noqa: E402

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


def row_of(text: str, start: str) -> str:
    """The first line of ``text`` that starts with ``start`` (a table row)."""
    return next(line for line in text.splitlines() if line.startswith(start))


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


def test_an_arm_says_whether_it_is_not_run_or_not_at_this_step_yet(plan):
    for seed, value in enumerate([1000.0, 1200.0, 1100.0]):
        publish(plan, "ch07-delay1", seed, BUDGET, value)
    publish(plan, "ch07-delay1-history4", 0, 50_000, 400.0)  # halfway: nothing at 100k yet
    plain = Arm.of(plan.results("ch07-delay1"), "softac/Hopper-delay1-v0", BUDGET)
    assert plain.stats.returns == (1000.0, 1200.0, 1100.0) and plain.state == ""
    assert Arm.of(plan.results("ch07-delay1-history4"), "softac/Hopper-delay1-history4-v0", BUDGET).state == \
        "not at this step yet"
    assert Arm.of(plan.results("ch07-pink-noise"), "Hopper-v5", BUDGET).state == "not run yet"
    assert statistics_at(plan.results("ch07-delay1")["softac/Hopper-delay1-v0"], BUDGET).iqm == pytest.approx(1100.0)


def test_a_cell_shows_few_runs_as_mean_and_range_and_many_with_an_interval():
    assert spread_cell([700.0, 1200.0, 1600.0]) == "1,167 (700 to 1,600)"
    assert spread_cell([0.0123, 0.02, 0.03]) == "0.0208 (0.0123 to 0.03)"  # three significant digits, not '0.02'
    assert "[" not in spread_cell(list(range(7))) and "(" in spread_cell(list(range(7)))  # below 8 runs: no interval
    assert "[" in spread_cell(list(range(8)))  # from 8 on: IQM and its bootstrap interval (softac.lab.stats)


def test_the_pairs_table_counts_pairs_with_ties_as_half_and_gives_the_exact_p():
    arms = {"a": Arm(stats(900.0, 1000.0, 1300.0)), "b": Arm(stats(700.0, 1000.0, 1600.0)),
            "c": Arm(stats(100.0, 200.0, 300.0)), "one": Arm(stats(5.0)), "none": Arm(None, "not run yet")}
    text = str(pairs_table(arms, [("a", "b"), ("b", "c"), ("c", "b"), ("one", "c"), ("none", "b")]))
    lines = text.splitlines()
    assert lines[0] == ("| A | B | runs | A: mean (min to max) | B: mean (min to max) | medians, A / B | "
                        "pairs with A above B | p (two-sided) |")
    assert lines[2] == (f"| a | b | 3 v 3 | 1,067 (900 to 1,300) | 1,100 (700 to 1,600) | 1,000 / 1,000 | 4.5 of 9 | "
                        f"{rank_test_p([900, 1000, 1300], [700, 1000, 1600]):.2f} |")  # 1,000 = 1,000: a half
    assert "| 9 of 9 | 0.10 |" in lines[3] and "| 0 of 9 | 0.10 |" in lines[4]  # complete separation, either way
    assert "| 1 v 3 |" in lines[5] and "needs 2 runs a side" in lines[5]
    assert lines[6].startswith("| none | b | none: not run yet |")
    one_sided = str(pairs_table(arms, [("b", "c")], one_sided=True))
    assert "p (one-sided, A above B)" in one_sided and "| 9 of 9 | 0.05 |" in one_sided
    assert "95%" not in text and "IQM" not in text  # three runs a side: no interval, no IQM


def test_the_difference_interval_resamples_each_side_and_needs_two_seeds():
    a, b = stats(10.0, 10.0, 10.0), stats(1.0, 2.0, 3.0)
    low, high = iqm_difference_interval(a, b)
    assert 7.0 <= low < 8.0 < high <= 9.0  # only b varies: 10 minus the bootstrap of b's mean
    with pytest.raises(ValueError, match="2 seeds a side"):
        iqm_difference_interval(stats(1.0), b)


def _kept_share_sweep(plan, sac_shares, td3_shares):
    """A made-up robustness sweep in benchmarks/robustness.py's columns on HalfCheetah: each actor's nominal return
    1,000 and, at each perturbation's largest size, its share of it (one episode each, none ended early)."""
    lines = ["actor,algo,perturbation,size,return_mean,return_std,x_final_mean,length_mean,terminated,"
             "terminated_high,episodes,returns"]
    for algo, folder, shares in (("sac", "mujoco", sac_shares), ("td3", "ch07_td3_halfcheetah", td3_shares)):
        for seed, share in enumerate(shares):
            actor = f"book/results/{folder}/HalfCheetah-v5_seed{seed}_actor.pt"
            for kind in ("push", "friction", "mass"):
                for size, value in ((0.0, 1000.0), (9.0, 1000.0 * share)):
                    lines.append(f"{actor},{algo},{kind},{size},{value},0,{value / 20},1000,0,0,1,{value:.2f}")
    path = plan.results_root / "robustness" / "halfcheetah.csv"
    path.parent.mkdir(parents=True, exist_ok=True)
    path.write_text("\n".join(lines) + "\n")


def test_the_kept_share_table_is_pending_until_the_sweep_is_in_and_never_shows_an_interval(plan):
    pending = str(kept_share_table(read_hypothesis(plan, "sac-keeps-more-under-perturbation")))
    assert pending.count("| 0 v 0 of 3 | - | - | pending |") == 3 and "**sac-keeps-more-under-perturbation**: pending" \
        in pending
    _kept_share_sweep(plan, [0.8, 0.85, 0.9], [0.4, 0.5, 0.6])
    done = str(kept_share_table(read_hypothesis(plan, "sac-keeps-more-under-perturbation")))
    assert "| push | 3 v 3 | 0.85 (0.8 to 0.9) | 0.5 (0.4 to 0.6) | 0.05 |" in done  # one perturbation: at best 1/20
    # every one separated, the same six actors relabelled jointly across the three: still 1/20, not 1/20^3
    assert "decided: p = 0.05 across the 3 perturbations" in done
    assert "[" not in done  # three actors a side: the range, never a bootstrap interval


# ---------------------------------------------------------------------------------------------- the chapter
def _results_with_chapter5(plan) -> Path:
    """The temporary results folder with chapter 5's committed Hopper, HalfCheetah and Ant runs copied in (the
    chapter reads its actors and its white-noise reference from there)."""
    target = plan.results_root / "mujoco"
    target.mkdir(parents=True)
    for path in COMMITTED.iterdir():
        if path.name.startswith(("Hopper-v5_seed", "HalfCheetah-v5_seed", "Ant-v5_seed")):
            shutil.copy(path, target / path.name)
    return plan.results_root


@pytest.fixture
def chapter(monkeypatch):
    """Run the chapter's code cells on a results folder (chapter_helpers.run_chapter), its helpers importable."""
    monkeypatch.syspath_prepend(str(ROOT / "book"))
    return lambda root: run_chapter(CHAPTER, monkeypatch, root)


def test_the_chapter_compares_and_measures_what_has_been_committed(chapter, plan):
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
    text = chapter(root)
    assert "ch07-pink-noise: complete, Hopper-v5 seeds [0, 1, 2] at 100,000 steps" in text
    assert "ch07-lowpass: partly run" in text and "seed 0 at 40,000" in text
    white = "1,267 (1,000 to 1,500)"  # the same reference for the noise and for the delay
    p_pink = rank_test_p([1200, 1000, 1100], [1000, 1300, 1500])
    assert (f"| pink noise | white noise (ch06-twin-q) | 3 v 3 | 1,100 (1,000 to 1,200) | {white} | 1,100 / 1,300 | "
            f"2.5 of 9 | {p_pink:.2f} |") in text
    assert row_of(text, "| 10 Hz filter | white noise (ch06-twin-q) |").startswith(
        "| 10 Hz filter | white noise (ch06-twin-q) | 10 Hz filter: not at this step yet |")
    assert f"| delay 1, plain | no delay (ch06-twin-q) | 3 v 3 | 550 (500 to 600) | {white} | 550 / 1,300 | 0 of 9 | 0.10 |" \
        in text  # the delay's cost, against the undelayed runs
    assert "| delay 1, history 4 | delay 1, plain | 3 v 3 | 950 (900 to 1,000) | 550 (500 to 600) | 950 / 550 | 9 of 9 " \
           "| 0.10 |" in text
    assert "plotted: ['white noise (ch06-twin-q)', 'pink noise', '10 Hz filter']" in text  # partly run: drawn so far
    assert "ch07-pink-noise: measured seeds [0, 1, 2] (pink sampling, and deterministic)" in text  # the trained actors
    assert "| pink-trained, exploring: jitter | white-trained, exploring: jitter | 3 v 3 |" not in text  # no white actor
    assert "ch06-twin-q: no exported actor yet" in text and "ch07-lowpass: no exported actor yet" in text
    assert "| seed 0 | push | 200 |" in text and "| seed 0 | mass | 3 |" in text  # Experiment 8, chapter 5's HalfCheetah
    assert ("note: history-above-plain is pending on these results (scores in: 0 of 10 for A, 0 of 10 for B); the "
            "bullets call it decided") in text  # made-up results: a note, not a failure
    assert "no sweep of both learners yet" in text  # the Ant sweep is not in this results folder


def test_the_chapter_reads_the_history_follow_up_by_the_rule_fixed_before_its_runs(chapter, plan):
    root = _results_with_chapter5(plan)
    for seed, value in enumerate([500.0, 600.0, 700.0]):  # undelayed, the seeds that prompted the follow-up
        publish(plan, "ch06-twin-q", seed, BUDGET, value)
        publish(plan, "ch07-delay1-history4", seed, BUDGET, value + 1000.0)
    for seed, value in zip((6, 7, 8), [600.0, 700.0, 800.0]):  # the history without the delay
        publish(plan, "ch07-history4", seed, BUDGET, value)  # overlaps the fresh plain seeds: 2 fails
    for seed, value in zip((3, 4, 5), [550.0, 650.0, 750.0]):
        publish(plan, "ch07-undelayed-fresh", seed, BUDGET, value)
        publish(plan, "ch07-delay1-history4-fresh", seed, BUDGET, value + 900.0)  # the lead again: 1 holds
    text = chapter(root)
    assert ("| delay 1, history 4, fresh seeds | no delay, plain, fresh seeds | 3 v 3 | 1,550 (1,450 to 1,650) | "
            "650 (550 to 750) | 1,550 / 650 | 9 of 9 | 0.05 |") in text  # one-sided: complete separation is 1/20
    assert "| no delay, history 4 | no delay, plain, fresh seeds | 3 v 3 | 700 (600 to 800) | 650 (550 to 750) |" in text
    assert ("by the rule fixed before these runs (every history run above every fresh plain run): Q1 (delay 1, "
            "history 4, fresh seeds) holds; Q2 (no delay, history 4) fails") in text
    pooled = [1450, 1550, 1650, 600, 700, 800]
    p = rank_test_p(pooled, [550, 650, 750], alternative="greater")
    assert f"16 of 18 pairs" not in text and f"15 of 18 pairs the history's way, one-sided p = {p:.3f}" in text


def test_the_chapter_without_chapter_7_results_says_not_run_yet_everywhere(chapter, plan):
    text = chapter(_results_with_chapter5(plan))
    for name in ("ch07-pink-noise", "ch07-lowpass", "ch07-delay1", "ch07-delay1-history4", "ch07-td3-ant"):
        assert f"{name}: not run yet" in text
    assert ("| delay 1, plain | no delay (ch06-twin-q) | delay 1, plain: not run yet; no delay (ch06-twin-q): not run "
            "yet |") in text
    assert "| pink noise | white noise (ch06-twin-q) | pink noise: not run yet; white noise (ch06-twin-q): not run yet |" \
        in text  # nor the reference (ch06-twin-q)
    assert "ch06-twin-q: not run yet" in text and " v 3 |" not in text  # nothing compared
    assert "the rule fixed before the follow-up's runs waits for" in text
    for name in ("history-above-plain", "relabel-above-restart", "relabel-above-stale", "relabel-down-above-stale",
                 "relabel-down-above-restart"):  # the bullets give verdicts
        assert f"note: {name} is pending on these results (scores in: 0 of 10 for A, 0 of 10 for B)" in text
    assert "note: sac-keeps-more-under-perturbation is pending on these results (scores in: 0 of 9 for A, 0 of 9" in text
    assert "holds no sweep of both learners yet: Figure 7.13 is not drawn" in text
    assert "the settled angles are not measured on these results" in text
    assert "not the book's own results: the findings above are not checked" in text


def test_a_declared_comparison_read_against_what_the_bullets_say_of_it(chapter, plan):
    for seed in range(10, 20):  # ten fresh seeds a side, every history run above every plain one
        publish(plan, "h-history4-hopper", seed, BUDGET, 2000.0 + 10 * seed)
        publish(plan, "h-plain-hopper-fresh", seed, BUDGET, 500.0 + 10 * seed)
    root = _results_with_chapter5(plan)
    _kept_share_sweep(plan, [0.8, 0.85, 0.9], [0.4, 0.5, 0.6])  # decided here; the bullets say "not decided"
    text = chapter(root)
    assert "history-above-plain: decided, as the bullets say, p = " in text
    assert ("note: sac-keeps-more-under-perturbation is decided on these results (scores in: 9 of 9 for A, 9 of 9 for "
            "B); the bullets call it not decided") in text  # made-up results: a note, not a failure
    assert "Figure 7.13 is not drawn" not in text  # the sweep is in: the figure is drawn
    row = row_of(text, "| SAC, 4-step history vs SAC, plain observation |")
    assert "| 10 v 10 |" in row and "decided: p = " in row  # the verdict table shows the declared test's outcome


def test_a_declared_comparison_the_runs_contradict_prints_a_note_on_made_up_results(chapter, plan):
    for seed in range(10, 20):  # the plain runs above the history: the bullets' "decided" is not what these say
        publish(plan, "h-history4-hopper", seed, BUDGET, 500.0 + 10 * seed)
        publish(plan, "h-plain-hopper-fresh", seed, BUDGET, 2000.0 + 10 * seed)
    text = chapter(_results_with_chapter5(plan))
    assert ("note: history-above-plain is not decided on these results (scores in: 10 of 10 for A, 10 of 10 for B); "
            "the bullets call it decided") in text


def _publish_flat(plan, experiment: str, seed: int, first: int, last: int, value: float,
                  first_value: float | None = None):
    """A made-up run whose evaluation rows, every 2,500 steps from ``first`` to ``last``, all read ``value`` (the first
    row ``first_value``, where given: a continuation's evaluation of its source's policy)."""
    rows = [{"step": step, "return_mean": value, "return_std": 1.0, "return_min": value, "return_max": value,
             "wall_time_s": step / 100, "alpha": 0.1} for step in range(first, last + 1, 2500)]
    if first_value is not None:
        rows[0].update(return_mean=first_value, return_min=first_value, return_max=first_value)
    publish_made_up_run(plan, experiment, seed, last, rows)


def test_the_chapter_reads_the_data_reuse_arms_at_equal_new_steps(chapter, plan):
    for seed in range(3):
        _publish_flat(plan, "ch07-relabel-source", seed, 2500, 50_000, 1500.0)
        # the source's steps included; at 0 new steps both evaluate the source's policy: the same row
        _publish_flat(plan, "ch07-relabel", seed, 50_000, 80_000, 800.0 + 50 * seed, first_value=100.0 + seed)
        _publish_flat(plan, "ch07-relabel-stale", seed, 50_000, 80_000, 500.0 + 50 * seed, first_value=100.0 + seed)
    for seed in range(2):  # one seed of starting over still to run
        _publish_flat(plan, "ch07-relabel-restart", seed, 2500, 30_000, 200.0 + 50 * seed)
    text = chapter(_results_with_chapter5(plan))
    assert "ch07-relabel: complete" in text and "ch07-relabel-restart: partly run" in text
    assert "relabelled arm 100.0, 101.0, 102.0, stale arm 100.0, 101.0, 102.0: equal, as one checkpoint" in text
    for at in ("5,000", "30,000"):  # read at the source's 50k + the new steps, against starting over at the new steps
        ours = f"| relabelled continuation, {at} new steps | "
        assert (ours + f"stale continuation, {at} new steps | 3 v 3 | 850 (800 to 900) | 550 (500 to 600) | 850 / 550 | "
                "9 of 9 | 0.10 |") in text
        assert ours + f"fresh start, {at} new steps | 3 v 2 | 850 (800 to 900) | 225 (200 to 250) |" in text
    assert "plotted: ['relabelled continuation', 'stale continuation', 'fresh start']" in text


def test_the_chapter_without_the_data_reuse_runs_compares_nothing(chapter, plan):
    text = chapter(_results_with_chapter5(plan))
    for name in ("ch07-relabel-source", "ch07-relabel", "ch07-relabel-stale", "ch07-relabel-restart"):
        assert f"{name}: not run yet" in text
    for at in ("5,000", "30,000"):
        assert (f"| relabelled continuation, {at} new steps | fresh start, {at} new steps | relabelled continuation, "
                f"{at} new steps: not run yet; fresh start, {at} new steps: not run yet |") in text
    assert "plotted: []" in text


def test_the_chapter_reads_the_asynchronous_runs_against_the_synchronous_seeds_they_share(chapter, plan):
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
    text = chapter(_results_with_chapter5(plan))
    assert ("| Pendulum-v1, L = 8, K = 1 | 3 | 10,000, 10,000, 10,000 (10,000) | 8 within 1.01 | 8.00, 8.00, 8.00 | "
            "8 (8) | yes, every run |") in text
    assert row_of(text, "| Pendulum-v1, L = 200, K = 50 | 3 |").endswith("| 199.50, 199.50, 199.50 | 249 (249) | "
                                                                         "NOT every run |")
    assert "| Hopper-v5, L = 200, K = 50 | 0 |" in text  # the partly run Hopper: no finished run's lag yet
    assert "no finished run's metadata carries a lag measurement yet" in text
    synchronous = "synchronous, Pendulum-v1 | 3 v 3 |"  # seeds 0-2 only: -150 (-160 to -140), not seeds 3 and 4
    lead8 = row_of(text, "| asynchronous, Pendulum-v1, L = 8, K = 1 |")
    assert synchronous in lead8 and "| -150 (-155 to -145) | -150 (-160 to -140) |" in lead8
    assert "| 4.5 of 9 |" in lead8  # interleaved, a tie counting a half
    lead200 = row_of(text, "| asynchronous, Pendulum-v1, L = 200, K = 50 |")
    assert "| -410 (-420 to -400) | -150 (-160 to -140) |" in lead200 and lead200.endswith("| 0 of 9 | 0.10 |")
    second_look = [line for line in text.splitlines() if line.startswith("| asynchronous, Pendulum-v1, L = 200")]
    assert len(second_look) == 2 and second_look[1].endswith("| 0 of 9 | 0.10 |")  # flat rows: the same ordering
    hopper = row_of(text, "| asynchronous, Hopper-v5, L = 200, K = 50 |")
    assert "asynchronous, Hopper-v5, L = 200, K = 50: not at this step yet" in hopper and " v 3 |" not in hopper
    assert "the second look waits until the runs have evaluated at the same steps" in text
