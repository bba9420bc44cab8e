"""Chapter 6 read against simulated results: its comparison and ablation cells work with none, some or all of an
experiment's runs committed, and its check of the committed configurations can fail.

The chapter's code cells run (quick mode) with softac.runs.DEFAULT_RESULTS pointed at a temporary folder holding
chapter 5's committed SAC results and made-up chapter 6 runs."""
import csv
import json
import math
import shutil

import pytest

from softac.baselines import TD3Config
from softac.beta import SACBetaConfig
from softac.lab import runs
from softac.lab.results import RESULT_COLUMNS, column_by_seed, column_statistics, setting_spread
from softac.lab.stats import seed_statistics
from softac.ppo import PPOConfig
from softac.sac import SACConfig

from chapter_helpers import ROOT, config_entry, publish_made_up_run, run_chapter

CHAPTER = ROOT / "book" / "06_baselines_and_ablations.py"


@pytest.fixture(autouse=True)
def book_helpers_importable(monkeypatch):
    """The chapter imports its tables from book/bookhelpers, as a notebook run from book/ does."""
    monkeypatch.syspath_prepend(str(ROOT / "book"))


def _publish(root, folder, env_id, seed, algo, config, returns, every, extra=None):
    """A made-up run: evaluations every ``every`` steps with these returns (and ``extra`` columns: name -> one value
    per row, as the run queue's diagnostics add them), and its metadata."""
    (root / folder).mkdir(parents=True, exist_ok=True)
    steps = [every * (i + 1) for i in range(len(returns))]
    extra = extra or {}
    with (root / folder / f"{env_id}_seed{seed}.csv").open("w", newline="") as f:
        writer = csv.DictWriter(f, fieldnames=[*RESULT_COLUMNS, *extra])
        writer.writeheader()
        for i, (step, value) in enumerate(zip(steps, returns)):
            writer.writerow({"step": step, "return_mean": value, "return_std": 1.0, "return_min": value,
                             "return_max": value, "wall_time_s": step / 50, **{k: v[i] for k, v in extra.items()}})
    meta = {"env_id": env_id, "seed": seed, "algo": algo, "steps_target": steps[-1], "steps_done": steps[-1],
            "finished": True, **config_entry(config), "softac_version": "0", "torch": "0",
            "cpu": "simulated", "env_steps_per_s": 50.0, "wall_time_s": steps[-1] / 50, "cpu_time_s": steps[-1] / 100,
            "command": "made up for a test"}
    (root / folder / f"{env_id}_seed{seed}.json").write_text(json.dumps(meta))


@pytest.fixture
def results_root(tmp_path):
    root = tmp_path / "results"
    (root / "mujoco").mkdir(parents=True)
    for path in (ROOT / "book" / "results" / "mujoco").glob("*_seed*.*"):
        if path.suffix in (".csv", ".json"):
            shutil.copy(path, root / "mujoco" / path.name)
    td3 = TD3Config(random_steps=5000)
    for seed, final in enumerate([3000.0, 3400.0, 2600.0]):  # HalfCheetah complete, every seed below SAC's worst
        _publish(root, "ch06_td3", "HalfCheetah-v5", seed, "td3", td3, [-100.0] * 19 + [final], 5000)
    _publish(root, "ch06_td3", "Hopper-v5", 0, "td3", td3, [200.0] * 10, 5000)  # one seed, halfway
    _publish(root, "ch06_ppo", "Hopper-v5", 1, "ppo", PPOConfig(), [300.0] * 30, 10_000)  # 300k of 1M
    fixed = SACConfig(learn_temperature=False, init_alpha=0.2)
    for seed, final in enumerate([900.0, 1500.0, 1300.0]):  # overlapping SAC's Hopper seeds
        _publish(root, "ch06_fixed_alpha_0p2", "Hopper-v5", seed, "sac", fixed, [100.0] * 19 + [final], 5000)
    # the overestimation: every single critic's bias at 100k above every twin's; the stochastic evaluation below the
    # deterministic one on every twin seed
    for seed, (bias_twin, bias_single, final, sampled) in enumerate(zip([5.0, 10.0, 8.0], [40.0, 60.0, 55.0],
                                                                        [1500.0, 1200.0, 1000.0], [1300.0, 1100.0, 900.0])):
        twin = {"q_estimate": [200.0 + bias_twin] * 20, "soft_mc_return": [200.0] * 20, "mc_return": [190.0] * 20,
                "bias": [1.0] * 19 + [bias_twin], "return_stochastic_mean": [90.0] * 19 + [sampled]}
        _publish(root, "ch06_twin_q", "Hopper-v5", seed, "sac", SACConfig(), [100.0] * 19 + [final], 5000, twin)
        single = {"q_estimate": [200.0 + bias_single] * 20, "soft_mc_return": [200.0] * 20, "mc_return": [190.0] * 20,
                  "bias": [2.0] * 19 + [bias_single]}
        _publish(root, "ch06_single_q", "Hopper-v5", seed, "sac", SACConfig(n_critics=1), [100.0] * 20, 5000, single)
    _publish(root, "ch06_sac_beta", "Hopper-v5", 0, "sac-beta", SACBetaConfig(), [150.0] * 10, 5000,
             {"return_stochastic_mean": [140.0] * 10})  # one seed, halfway
    for lr, finals in (("1e-4", [-500.0, -400.0, -600.0]), ("3e-4", [-150.0, -160.0, -170.0]),
                       ("1e-3", [-140.0, -150.0, -145.0])):
        for seed, final in enumerate(finals):
            _publish(root, f"ch06_sweep_sac_lr{lr}", "Pendulum-v1", seed, "sac", SACConfig(lr=float(lr)),
                     [-1200.0] * 14 + [final], 1000)
    for seed in range(3):  # TD3: only its own learning rate
        _publish(root, "ch06_sweep_td3_lr3e-4", "Pendulum-v1", seed, "td3", TD3Config(lr=3e-4, random_steps=5000),
                 [-1200.0] * 14 + [-200.0 - seed], 1000)
    return root


def test_the_chapter_tabulates_compares_and_plots_what_has_been_committed(monkeypatch, results_root):
    text = run_chapter(CHAPTER, monkeypatch, results_root)
    assert "ch06-td3-100k: partly run, 100,000 steps planned (HalfCheetah-v5 seed 0 at 100,000, seed 1 at 100,000, " \
           "seed 2 at 100,000; Hopper-v5 seed 0 at 50,000, seed 1 not started, seed 2 not started)" in text
    assert "ch06-fixed-alpha-0.2: complete, Hopper-v5 seeds [0, 1, 2] at 100,000 steps" in text
    assert "ch06-ppo-1m: partly run" in text and "ch06-ddpg-100k: not run yet" in text
    # three seeds: the mean and the worst to the best, not an interval
    assert "| HalfCheetah-v5 | TD3, current authors' settings | 100,000 | 3 | 3,000 | 3,000 (2,600 to 3,400) |" in text
    assert "| Hopper-v5 | TD3, current authors' settings | 100,000 | - | - | not run yet |" in text  # 50k is not 100k
    # the pair table: HalfCheetah separated (p = 0.10, at the end and on the late means), Hopper not yet compared
    assert ("| SAC vs TD3, current authors' settings | HalfCheetah-v5 | 3 v 3 | 4,449 v 3,000 | 0.10 | every SAC run "
            "above | every SAC run above |") in text
    assert "|  | Hopper-v5 | - | no runs at this step yet |" in text
    assert "[95%" not in text.split("| comparison |")[0]  # no interval on three seeds before the declared tests
    assert "| fixed alpha 0.2 | alpha fixed at 0.2 | 3 | 1,300 | 1,233 (900 to 1,500) | 1.00 |" in text  # overlapping
    assert "'HalfCheetah-v5': ['DDPG, 2016 settings', 'PPO, 2017 MuJoCo settings']" in text  # TD3 was plotted there
    # the declared comparisons read these results: pending, with the seeds in so far
    assert "| SAC, twin critics vs SAC, one critic | Hopper-v5 | 3 v 3 of 10 | 1,200 | 100 | pending |  | pending |" in text
    assert "these seeds do not order the two" not in text and "strongest evidence so few seeds" not in text
    assert "PPO to 1M steps: not run yet" not in text  # one PPO seed has rows: its curve is drawn
    sac = runs.load_plan(results_root=results_root).results("ch05-robots-100k")
    # chapter 5's committed SAC runs and the 8 made up above; the sections that follow add 19 more
    checked = sum(len(run["meta"]) for run in sac.values()) + 8 + 19
    assert f"committed runs checked against the plan: {checked}" in text


def test_the_chapters_new_sections_read_the_diagnostic_columns_and_the_sweep(monkeypatch, results_root):
    text = run_chapter(CHAPTER, monkeypatch, results_root)
    # three seeds: the mean (40 + 60 + 55) / 3 = 51.7 and the range; the critic's estimate 200 + 51.7
    assert "| one critic | 3 | 251.7 | 200.0 | 190.0 | 51.7 (40.0 to 60.0) |" in text
    assert "one critic against two, bias at 100k: every one-critic run above every twin run (p = 0.10, two-sided)" in text
    # the last five evaluations: 2, 2, 2, 2 and the final bias, e.g. (8 + 40) / 5 = 9.6
    assert ("one critic: mean bias over the five evaluations from 80k to 100k, per run: +9.6, +13.6, +12.6 (3 of 3 "
            "above zero)") in text
    # the two arms' returns in the ablation table: the twins end at 1,000 to 1,500, the single critic at 100
    assert "| one critic | one critic, no minimum | 3 | 100 | 100 (100 to 100) | 0.10 |" in text
    assert "| SAC, Beta policy | a Beta policy instead of the tanh-Gaussian | - | - | not run yet | - |" in text
    assert "waits for the Beta's three runs (0 committed at 100k)" in text
    assert "SAC (tanh-Gaussian): all of one sign over 3 runs (sign test p = 0.25)" in text
    assert "| SAC (tanh-Gaussian) | 0 | 1,500 | 1,300 | +200 |" in text and "|  | 2 | 1,000 | 900 | +100 |" in text
    assert "ch06-sac-beta-100k: partly run" in text
    assert "SAC: mean (IQM) per learning rate 1e-4: -500, 3e-4: -160, 1e-3: -145; spread 355 (lr 1e-3 highest, lr " \
           "1e-4 lowest); the extreme settings' runs apart (p = 0.10, two-sided)" in text
    assert "TD3: fewer than two learning rates have committed results at 15k" in text
    assert "SAC's and TD3's spreads are not compared until all six settings have committed results at 15k" in text


def test_the_sweeps_verdict_needs_more_than_a_smaller_spread(monkeypatch, results_root):
    """SAC's spread (355) is smaller than TD3's, but SAC's own extreme settings are completely apart: the evidence
    the chapter names does not hold. With SAC's settings overlapping, it does."""
    for lr, finals in (("1e-4", [-1400.0, -1300.0, -1350.0]), ("1e-3", [-150.0, -140.0, -160.0])):
        for seed, final in enumerate(finals):
            _publish(results_root, f"ch06_sweep_td3_lr{lr}", "Pendulum-v1", seed, "td3", TD3Config(lr=float(lr),
                     random_steps=5000), [-1200.0] * 14 + [final], 1000)
    text = run_chapter(CHAPTER, monkeypatch, results_root)
    assert "SAC's spread 355 against TD3's 1,200; TD3's extreme settings separated, SAC's separated: the evidence " \
           "for SAC's robustness is not there on Pendulum-v1" in text
    for seed, final in enumerate([-150.0, -400.0, -140.0]):  # SAC at 1e-4 now overlaps its other settings
        _publish(results_root, "ch06_sweep_sac_lr1e-4", "Pendulum-v1", seed, "sac", SACConfig(lr=1e-4),
                 [-1200.0] * 14 + [final], 1000)
    text = run_chapter(CHAPTER, monkeypatch, results_root)
    assert "not separated: the evidence for SAC's robustness holds on Pendulum-v1" in text


def test_a_sweep_whose_settings_tie_compares_no_setting_with_itself(monkeypatch, results_root):
    """Equal IQMs at every learning rate: no highest and lowest (the lowest would be the highest), a spread of 0."""
    for lr in ("1e-4", "3e-4", "1e-3"):
        for seed, final in enumerate([-150.0, -160.0, -170.0]):
            _publish(results_root, f"ch06_sweep_sac_lr{lr}", "Pendulum-v1", seed, "sac", SACConfig(lr=float(lr)),
                     [-1200.0] * 14 + [final], 1000)
    text = run_chapter(CHAPTER, monkeypatch, results_root)
    assert "SAC: every learning rate's mean (IQM) is -160.0: a spread of 0, no setting apart" in text
    assert "SAC: mean (IQM) per learning rate" not in text  # no highest and lowest, so no test of one against itself


def test_a_declared_comparison_that_completes_after_the_text_prints_a_note_and_breaks_nothing(monkeypatch,
                                                                                           results_root):
    """The text calls twin-above-single-critic not decided; on results where it decides (here: every twin seed far
    above every single-critic seed), the chapter says the text is behind, and runs."""
    plan = runs.load_plan(results_root=results_root)

    def rows(final):
        return [{"step": step, "return_mean": final, "return_std": 1.0, "return_min": final, "return_max": final,
                 "wall_time_s": step / 100} for step in (50_000, 100_000)]

    for experiment, seeds, final in (("ch07-undelayed-fresh", range(3, 6), 1_000.0),
                                     ("h-sac-hopper-more", range(6, 10), 1_000.0),
                                     ("h-single-q-more", range(3, 10), 50.0)):
        for seed in seeds:
            publish_made_up_run(plan, experiment, seed, 100_000, rows(final + seed), env_id="Hopper-v5")
    text = run_chapter(CHAPTER, monkeypatch, results_root)
    assert "note: twin-above-single-critic is complete (decided, p = " in text
    assert "the text above still calls it not decided" in text
    # and the closing check lists it among the sentences it could not check (the book's own results would fail instead)
    not_checked = [line for line in text.splitlines() if line.startswith("NOT CHECKED: the sentences on these declared "
                                                                         "tests, whose state on these results is not")]
    assert len(not_checked) == 1 and "twin-above-single-critic" in not_checked[0]
    assert "| SAC, twin critics vs SAC, one critic | Hopper-v5 | 10 v 10 |" in text and "decided: p = " in text


def test_a_column_is_read_per_seed_with_nan_where_a_seed_has_no_value():
    rows = [{"env_id": "Hopper-v5", "seed": 0, "step": 5000, "bias": 1.0},
            {"env_id": "Hopper-v5", "seed": 0, "step": 10000, "bias": 3.0},
            {"env_id": "Hopper-v5", "seed": 2, "step": 10000, "bias": 7.0},
            {"env_id": "Hopper-v5", "seed": 1, "step": 10000, "bias": float("nan")},  # a row from before the option
            {"env_id": "Ant-v5", "seed": 0, "step": 10000, "bias": 100.0}]
    table = column_by_seed(rows, "bias", "Hopper-v5")
    assert table["steps"].tolist() == [5000, 10000] and table["seeds"] == [0, 2]
    assert table["values"][0].tolist() == [1.0, 3.0] and table["values"][1, 1] == 7.0 and math.isnan(table["values"][1, 0])
    at_10k = column_statistics(rows, "bias", "Hopper-v5", 10000)
    assert at_10k.returns == (3.0, 7.0) and at_10k.iqm == 5.0  # Ant's row and the nan are not seeds of it
    assert column_statistics(rows, "bias", "Hopper-v5", 15000) is None
    assert column_by_seed(rows, "q_estimate", "Hopper-v5") is None


def test_the_spread_of_a_sweep_is_the_gap_between_its_highest_and_lowest_iqm():
    spread = setting_spread({"a": seed_statistics([1.0, 2.0, 3.0]), "b": None, "c": seed_statistics([10.0, 12.0]),
                             "d": seed_statistics([-4.0, 0.0, 4.0, 100.0])})  # d's IQM: the mean of 0 and 4
    assert spread.iqm == {"a": 2.0, "c": 11.0, "d": 2.0} and spread.highest == "c" and spread.gap == 9.0
    assert spread.missing == ("b",)
    assert setting_spread({"a": seed_statistics([1.0]), "b": None}) is None  # one setting has no spread


def test_a_committed_run_with_another_configuration_than_the_plans_fails_the_chapter(monkeypatch, results_root):
    _publish(results_root, "ch06_td3", "Hopper-v5", 1, "td3", TD3Config(), [200.0] * 20, 5000)  # 25k warm-up
    with pytest.raises(AssertionError, match="ch06-td3-100k"):
        run_chapter(CHAPTER, monkeypatch, results_root)
