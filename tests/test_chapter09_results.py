"""Chapter 9's gallery read against made-up results: each signature's check (book/bookhelpers/ch09.py) holds on runs
that show it and fails on runs that do not, the lag-free entropy gap and the rank p compute what they say, and the
chapter's code cells run (quick mode) with softac.lab.runs.DEFAULT_RESULTS pointed at a temporary folder, with no
gallery run committed and with every arm committed. On made-up results a signature that does not hold prints a note;
on the book's own a mechanical one is an assert, an observation a note with its p."""
import math
import sys

import pytest

from softac.lab import dashboard

from chapter_helpers import ROOT, publish_made_up_run, run_chapter

sys.path.insert(0, str(ROOT / "book"))  # the chapter imports its helpers as the notebooks do, from book/
from bookhelpers import ch09 as gallery  # noqa: E402

CHAPTER = ROOT / "book" / "09_debugging_sac.py"
HEALTHY = {"alpha_used": 0.05, "target_entropy": -1.0, "entropy": -1.0, "entropy_learner": -1.0, "q_estimate": -150.0,
           "soft_mc_return": -160.0, "mc_return": -150.0, "bias": 10.0, "mc_states": 1005.0, "td_error": 2.0,
           "grad_critic": 30.0, "grad_actor": 1.0, "grad_temperature": 0.5, "saturated": 0.05, "log_std_mean": -2.0,
           "log_std_at_bound": 0.0, "replay_ratio": 1.0}
# what each bug's signature sentences say, as a change to the healthy readings (a callable: of the step)
SHOWS = {"Pendulum-v1": {
    "log-pi-in-env-units": {"entropy": -1.0 - math.log(2)},
    "no-tanh-correction": {"saturated": 0.9, "entropy": -6.0},
    "alpha-without-exp": {"alpha_used": 0.17, "alpha": 1.18},  # log alpha used; the agent reports e^(log alpha)
    "frozen-target": {"q_estimate": -2.0, "bias": 158.0, "td_error": 0.3},
    "mean-of-twins": {"bias": 40.0},
    "stale-next-action": {"q_estimate": -700.0, "bias": -540.0, "td_error": 4.0},
    "reward-scale-100": {"td_error": 200.0},
    "target-entropy-sign": {"alpha_used": lambda step: 0.5 * math.exp(step / 3000), "target_entropy": 1.0},
    "truncation-as-termination": {"td_error": 4.0}},
    "Hopper-v5": {
    "no-termination-mask": {"bias": 300.0, "return_mean": -500.0},
    "no-tanh-correction": {"saturated": 0.9, "entropy": -6.0},
    "mean-of-twins": {"bias": 40.0}}}
STEPS = {"Pendulum-v1": range(1000, 15_001, 1000), "Hopper-v5": range(2500, 50_001, 2500)}


def rows(readings: dict, seed: int, steps=STEPS["Pendulum-v1"]) -> list[dict]:
    out = []
    for step in steps:
        values = {k: (v(step) if callable(v) else v) for k, v in readings.items()}
        row = {"step": step, "return_mean": -150.0, "return_std": 5.0, "return_min": -160.0, "return_max": -140.0,
               "wall_time_s": step / 100, "alpha": 0.05, **values}
        out.append({"seed": seed, **row} if seed is not None else row)
    assert set(dashboard.COLUMNS) <= set(out[0])
    return out


CASES = [(env_id, bug) for env_id, shows in SHOWS.items() for bug in shows]


@pytest.mark.parametrize("env_id, bug", CASES)
def test_each_signature_holds_on_runs_that_show_it_and_not_on_healthy_ones(env_id, bug):
    final = STEPS[env_id][-1]
    healthy = [r for seed in (0, 1, 2) for r in rows(HEALTHY, seed, STEPS[env_id])]
    shown = [r for seed in (0, 1, 2) for r in rows({**HEALTHY, **SHOWS[env_id][bug]}, seed, STEPS[env_id])]
    count = sum(s.bug == bug for s in gallery.SIGNATURES[env_id])
    holds = [r["holds"] for r in gallery.signature_rows({"healthy": healthy, bug: shown}, env_id, final)]
    assert holds == [True] * count
    not_shown = [r["holds"] for r in gallery.signature_rows({"healthy": healthy, bug: healthy}, env_id, final)]
    assert not_shown == [False] * count


def test_the_two_log_probability_bugs_do_not_show_each_others_entropy_gap():
    # log pi in the environment's units moves the gap by log 2; the missing tanh correction by several nats
    healthy = [r for seed in (0, 1, 2) for r in rows(HEALTHY, seed)]
    for shown_by, read_as in (("log-pi-in-env-units", "no-tanh-correction"), ("no-tanh-correction", "log-pi-in-env-units")):
        shown = [r for seed in (0, 1, 2) for r in rows({**HEALTHY, **SHOWS["Pendulum-v1"][shown_by]}, seed)]
        gap_rows = [r for r in gallery.signature_rows({"healthy": healthy, read_as: shown}, "Pendulum-v1", 15_000)
                    if "entropy" in r["measure"] and "measured" in r["measure"]]
        assert gap_rows and not any(r["holds"] for r in gap_rows), (shown_by, read_as)


def test_every_signature_has_a_made_up_run_that_shows_it():
    assert {(env_id, s.bug) for env_id, sigs in gallery.SIGNATURES.items() for s in sigs} == set(CASES)


def test_a_signature_is_read_on_finished_seeds_only():
    healthy = [r for seed in (0, 1, 2) for r in rows(HEALTHY, seed)]
    unfinished = rows({**HEALTHY, **SHOWS["Pendulum-v1"]["frozen-target"]}, 0, steps=range(1000, 9001, 1000))
    assert gallery.signature_rows({"healthy": healthy, "frozen-target": unfinished}, "Pendulum-v1", 15_000) == []


def test_the_lag_free_gap_is_zero_for_a_learner_that_averages_a_linear_fall():
    # the entropy falls by 0.3 a window; the learner's reading, its window's mean, sits 0.15 above the end value
    run = [{"step": 1000 * k, "entropy": 1.0 - 0.3 * k, "entropy_learner": 1.0 - 0.3 * k + 0.15} for k in range(1, 8)]
    assert all(abs(gap) < 1e-12 for gap in gallery.lag_free_gaps(run).values())
    assert sorted(gallery.lag_free_gaps(run)) == [1000 * k for k in range(2, 8)]


def test_the_rank_p_counts_the_splits_at_least_as_extreme():
    apart = gallery.rank_p({0: 3.0, 1: 4.0, 2: 5.0}, {3: 0.0, 4: 1.0, 5: 2.0}, "greater")
    assert apart == 1 / 20 and gallery.rank_p({0: 3.0, 1: 4.0, 2: 5.0}, {3: 0.0, 4: 1.0, 5: 2.0}, "less") == 1.0
    assert gallery.rank_p({0: 1.0}, {1: 0.0, 2: 2.0, 3: 3.0}, "less") == 0.5  # 2 of the 4 ways to pick one seed


def test_the_chapter_runs_with_no_gallery_run_and_with_every_arm(monkeypatch, tmp_path):
    empty = run_chapter(CHAPTER, monkeypatch, tmp_path / "none")
    assert "no finished run yet" in empty and "the mystery run is not committed yet" in empty
    plan = __import__("softac.lab.runs", fromlist=["load_plan"]).load_plan(results_root=tmp_path / "all")
    for env_id, task in (("Pendulum-v1", "pendulum"), ("Hopper-v5", "hopper")):
        for arm in ["healthy", *SHOWS[env_id]]:
            for seed in (0, 1, 2):
                readings = {**HEALTHY, **SHOWS[env_id].get(arm, {})}
                publish_made_up_run(plan, gallery.experiment(task, arm), seed, STEPS[env_id][-1],
                                    rows(readings, None, STEPS[env_id]), env_id=env_id)
    publish_made_up_run(plan, "ch09-mystery", 3, 15_000,
                        rows({**HEALTHY, **SHOWS["Pendulum-v1"]["log-pi-in-env-units"]}, None))
    everything = run_chapter(CHAPTER, monkeypatch, tmp_path / "all")
    assert "no finished run yet" not in everything
    assert "does not hold" not in everything  # every made-up arm shows its signatures, the mystery its bug's
    assert "healthy 3/3" in everything and "the mystery run shows its bug's signature: yes" in everything
    # the exercise's answer is not printed beside the mystery run
    assert not [line for line in everything.splitlines() if "mystery" in line and "log-pi-in-env-units" in line]
