"""Chapters 5 and 6: statistics over seeds (softac.lab.results): IQM, its bootstrap interval, the tables and the sentences,
and where an experiment of the plan stands."""
import csv
import json

import numpy as np
import pytest
from scipy.stats import trim_mean
from softac.lab.results import (
    META_KEYS,
    RESULT_COLUMNS,
    interquartile_mean,
    iqm_confidence_interval,
    load_runs,
    prob_resampled_iqm_is_the_worst,
    rerun_cost,
    seed_statistics,
    statistics_at,
)


@pytest.mark.parametrize("n", [1, 2, 3, 4, 5, 8, 13])
def test_iqm_is_scipys_quarter_trimmed_mean(n):
    rng = np.random.default_rng(n)
    for _ in range(20):
        x = rng.normal(1000, 500, size=n) * rng.choice([1, 10])
        assert interquartile_mean(x) == pytest.approx(trim_mean(x, 0.25), rel=1e-12)
    assert interquartile_mean(np.arange(8.0)) == pytest.approx(np.mean([2, 3, 4, 5]))  # two dropped at each end


@pytest.mark.parametrize("n", [2, 3, 5, 10])
def test_the_interval_contains_the_iqm(n):
    rng = np.random.default_rng(n)
    for _ in range(10):
        x = rng.gamma(2.0, 800.0, size=n)  # skewed, like returns with a failed seed
        low, high = iqm_confidence_interval(x, n_resamples=2000)
        tol = 1e-9 * x.max()  # a resample of equal values averages them with rounding
        assert low - tol <= interquartile_mean(x) <= high + tol
        assert x.min() - tol <= low and high <= x.max() + tol


def test_the_interval_widens_with_the_spread_of_the_seeds():
    x = np.array([700.0, 1500.0, 1100.0, 2600.0, 900.0, 1800.0])
    center = x.mean()
    widths = []
    for factor in (0.5, 1.0, 2.0):
        low, high = iqm_confidence_interval(center + factor * (x - center), n_resamples=5000, seed=3)
        widths.append(high - low)
    assert widths[0] < widths[1] < widths[2]
    assert widths[2] == pytest.approx(2 * widths[1]) and widths[0] == pytest.approx(widths[1] / 2)  # same resamples


def test_the_interval_is_reproducible_with_a_seed_and_varies_without_one():
    x = np.random.default_rng(0).normal(3000, 900, size=10)
    assert iqm_confidence_interval(x, seed=7) == iqm_confidence_interval(x, seed=7)
    assert iqm_confidence_interval(x, n_resamples=500, seed=7) != iqm_confidence_interval(x, n_resamples=500, seed=8)


def test_with_three_seeds_the_95_percent_interval_is_the_whole_range():
    # P(a resample is three copies of the worst seed) = 1/27 > 2.5%, so the lower end is the worst seed
    stats = seed_statistics([719.0, 1569.0, 2500.0])
    assert stats.iqm_interval == (719.0, 2500.0) and stats.interval_is_the_range
    assert not seed_statistics(np.arange(10.0) ** 2).interval_is_the_range  # 10**-10: far inside the range


@pytest.mark.parametrize("n", [2, 3, 4, 5, 6])
def test_the_chance_that_a_resampled_iqm_is_the_worst_seed_matches_enumerating_every_resample(n):
    seeds = np.arange(n, dtype=np.float64)  # distinct; the worst is 0
    resamples = seeds[np.stack(np.meshgrid(*[np.arange(n)] * n, indexing="ij"), -1).reshape(-1, n)]  # all n**n
    brute_force = np.mean(trim_mean(resamples, 0.25, axis=1) == 0.0)
    assert prob_resampled_iqm_is_the_worst(n) == pytest.approx(brute_force, rel=1e-12)


def test_up_to_four_seeds_the_95_percent_interval_is_the_whole_range_and_from_five_it_is_narrower():
    # four seeds: the IQM is the mean of the middle two, the worst seed whenever 3 of 4 draws are it (13/256 > 2.5%)
    rng = np.random.default_rng(4)
    for n in (2, 3, 4, 5, 6):
        for _ in range(3):
            stats = seed_statistics(rng.normal(1500, 600, size=n))
            assert stats.interval_is_the_range == (n <= 4), (n, stats)
            assert stats.interval_is_the_range == (prob_resampled_iqm_is_the_worst(n) > 0.025)


@pytest.mark.parametrize("values, message", [([1500.0], "at least 2 seeds"), ([], "non-empty"),
                                             ([1.0, np.nan, 3.0], "must be finite"), ([1.0, np.inf], "must be finite"),
                                             ([[1.0, 2.0]], "1-D")])
def test_too_few_seeds_or_non_finite_returns_are_a_clear_error(values, message):
    with pytest.raises(ValueError, match=message):
        iqm_confidence_interval(values)


def test_one_seed_has_statistics_but_no_interval():
    stats = seed_statistics([1234.0])
    assert (stats.median, stats.iqm, stats.worst, stats.best, stats.iqm_interval) == (1234.0, 1234.0, 1234.0, 1234.0, None)


def _write_run(folder, env_id, seed, steps, values):
    folder.mkdir(parents=True, exist_ok=True)
    with (folder / f"{env_id}_seed{seed}.csv").open("w", newline="") as f:
        writer = csv.DictWriter(f, fieldnames=list(RESULT_COLUMNS))
        writer.writeheader()
        for s, v in zip(steps, values):
            writer.writerow({"step": s, "return_mean": v, "return_std": 1, "return_min": v, "return_max": v,
                             "wall_time_s": s / 10})
    (folder / f"{env_id}_seed{seed}.json").write_text(json.dumps({k: 0 for k in META_KEYS} | {"seed": seed}))


def test_statistics_use_only_the_seeds_that_reached_the_step(tmp_path):
    _write_run(tmp_path, "Hopper-v5", 0, [50_000, 100_000], [500, 1500])
    _write_run(tmp_path, "Hopper-v5", 1, [50_000, 100_000], [400, 900])
    _write_run(tmp_path, "Hopper-v5", 2, [50_000], [300])
    run = load_runs(tmp_path)["Hopper-v5"]
    assert statistics_at(run, 50_000).returns == (500.0, 400.0, 300.0)
    assert statistics_at(run, 100_000).returns == (1500.0, 900.0) and statistics_at(run, 7) is None


def test_rerun_cost_takes_each_robots_measured_rate_else_an_estimate(tmp_path):
    from softac.lab import runs

    plan_path = tmp_path / "plan.toml"
    plan_path.write_text('[[experiment]]\nname = "x"\nchapter = 5\nresults = "r"\nenvs = ["Pendulum-v1", '
                         '"MountainCarContinuous-v0"]\nseeds = [0, 1]\nsteps = 2000\n')
    plan = runs.load_plan(plan_path, tmp_path / "results")
    (tmp_path / "results" / "r").mkdir(parents=True)
    finished = {"finished": True, "steps_done": 1000, "algo": "sac", "wall_time_s": 7200.0, "threads": 1}
    (tmp_path / "results" / "r" / "Pendulum-v1_seed0.json").write_text(json.dumps(finished))  # 2 h per 1000 steps
    (tmp_path / "results" / "r" / "Pendulum-v1_seed1.json").write_text(json.dumps(finished | {"cpu_time_s": 3600.0}))
    cost = {row["run"]: row for row in rerun_cost(plan, chapter=5)}
    # CPU time where recorded (1 h), else wall time x threads (2 h): median 1.5 h per 1000 steps, 2000 steps needed
    assert cost["r/Pendulum-v1_seed0"]["core_hours"] == pytest.approx(3.0) and cost["r/Pendulum-v1_seed0"]["measured"]
    assert cost["r/MountainCarContinuous-v0_seed1"]["core_hours"] == pytest.approx(3.0)
    assert not cost["r/MountainCarContinuous-v0_seed1"]["measured"]
    assert rerun_cost(plan, chapter=4) == []


# ---- chapter 6: experiments of the plan that may have no, some or all of their results committed
PLAN_CH06 = """
[[experiment]]
name = "sac"
chapter = 6
results = "sac"
envs = ["Pendulum-v1"]
seeds = [0, 1, 2]
steps = 2000

[[experiment]]
name = "td3"
chapter = 6
algo = "td3"
results = "td3"
envs = ["Pendulum-v1"]
seeds = [0, 1, 2]
steps = 2000

[[experiment]]
name = "td3-long"
chapter = 6
algo = "td3"
results = "td3"
envs = ["Pendulum-v1"]
seeds = [0, 1, 2]
steps = 4000
"""


def _ch06_plan(tmp_path):
    from softac.lab import runs

    (tmp_path / "plan.toml").write_text(PLAN_CH06)
    return runs.load_plan(tmp_path / "plan.toml", tmp_path / "results")


def _publish(plan, folder, seed, steps, values, **meta):
    _write_run(plan.results_root / folder, "Pendulum-v1", seed, steps, values)
    path = plan.results_root / folder / f"Pendulum-v1_seed{seed}.json"
    path.write_text(json.dumps(json.loads(path.read_text()) | {"steps_done": steps[-1]} | meta))


def test_an_experiment_with_nothing_committed_is_not_run_yet_and_priced_from_other_runs(tmp_path):
    from softac.lab.results import experiment_state

    plan = _ch06_plan(tmp_path)
    nothing = experiment_state(plan, "td3")
    assert not nothing.started and not nothing.complete and nothing.core_hours_left is None
    assert nothing.note() == "td3: not run yet: `softac runs work` trains it; its cost is unknown until some run has " \
                             "measured its steps per second"
    # one SAC run finished at 1 CPU-second per step: TD3's three 2000-step runs are guessed at that rate
    _publish(plan, "sac", 0, [1000, 2000], [-900, -300], learning_steps_per_cpu_s=1.0)
    guess = experiment_state(plan, "td3")
    assert guess.core_hours_left == pytest.approx(3 * 2000 / 3600) and guess.guessed
    assert "not run yet" in guess.note() and "about 1.7 core-hours (a guess" in guess.note()
    sac = experiment_state(plan, "sac")  # its own algorithm's rate: no guess
    assert sac.core_hours_left == pytest.approx(2 * 2000 / 3600) and not sac.guessed and "guess" not in sac.note()


def test_an_unmeasured_ppo_experiment_is_priced_at_ppos_assumed_rate_as_the_status_table_prices_it(tmp_path):
    """The chapters' cost lines and ``softac runs status`` price with one rule: PPO (2,000 steps per CPU-second
    assumed) is not priced at SAC's rate, which made chapter 6 say 20.5 core-hours for PPO's 1M-step runs."""
    from softac.lab.results import experiment_state

    from softac.lab import runs

    ppo = '\n[[experiment]]\nname = "ppo"\nchapter = 7\nalgo = "ppo"\nresults = "ppo"\nenvs = ["Pendulum-v1"]\n' \
          'seeds = [0, 1, 2]\nsteps = 200_000\n'
    (tmp_path / "plan.toml").write_text(PLAN_CH06 + ppo)
    plan = runs.load_plan(tmp_path / "plan.toml", tmp_path / "results")
    _publish(plan, "sac", 0, [1000, 2000], [-900, -300], learning_steps_per_cpu_s=1.0)  # SAC: 1 CPU-second a step
    state = experiment_state(plan, "ppo")
    hours = 3 * 200_000 / runs.ASSUMED_STEPS_PER_CPU_S["ppo"] / 3600
    assert state.core_hours_left == pytest.approx(hours) and state.guessed  # not 3 x 200,000 s at SAC's rate
    assert f"chapter 7: 0 of 3 runs finished, 0.0 core-hours spent, about {hours:.1f} core-hours left" in \
        runs.status_table(plan, tmp_path / "runs")


def test_a_partly_run_experiment_says_where_each_seed_stands_and_prices_what_is_left(tmp_path):
    from softac.lab.results import experiment_state

    plan = _ch06_plan(tmp_path)
    _publish(plan, "td3", 0, [1000, 2000, 3000], [-900, -300, -200], learning_steps_per_cpu_s=2.0)  # 0.5 s a step
    _publish(plan, "td3", 1, [1000], [-1000], cpu_time_s=0.0)  # too early to have a rate of its own
    state = experiment_state(plan, "td3")
    assert state.committed == {"Pendulum-v1": {0: 2000, 1: 1000, 2: 0}}  # rows beyond 2000 belong to td3-long
    assert state.started and not state.complete and state.reached("Pendulum-v1") == [0] and not state.guessed
    assert state.core_hours_left == pytest.approx((1000 + 2000) * 0.5 / 3600)
    assert state.note().startswith("td3: partly run, 2,000 steps planned (Pendulum-v1 seed 0 at 2,000, seed 1 at "
                                   "1,000, seed 2 not started); about 0.4 core-hours left")
    longer = experiment_state(plan, "td3-long")  # the same runs, needed to 4000 steps
    assert longer.committed == {"Pendulum-v1": {0: 3000, 1: 1000, 2: 0}} and longer.reached("Pendulum-v1") == []


def test_a_complete_experiment_says_so_and_costs_nothing_more(tmp_path):
    from softac.lab.results import experiment_state

    plan = _ch06_plan(tmp_path)
    for seed in range(3):
        _publish(plan, "sac", seed, [1000, 2000], [-900, -300 - seed])
    state = experiment_state(plan, "sac")
    assert state.complete and state.core_hours_left == 0.0
    assert state.note() == "sac: complete, Pendulum-v1 seeds [0, 1, 2] at 2,000 steps"


def test_plotting_the_learners_leaves_out_those_without_results(tmp_path):
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    from softac.lab.results import plot_method_curves

    plan = _ch06_plan(tmp_path)
    _publish(plan, "sac", 0, [1000, 2000], [-900, -300])
    fig, ax = plt.subplots()
    plotted = plot_method_curves(ax, {"SAC": (plan.results("sac"), 2000), "TD3": (plan.results("td3"), 2000)},
                                 "Pendulum-v1")
    assert plotted == ["SAC"] and [line.get_label() for line in ax.get_lines()] == ["SAC, seeds [0]"]
    assert list(ax.get_lines()[0].get_ydata()) == [-900, -300]
    plt.close(fig)


def test_a_seed_still_running_does_not_bend_the_solid_mean_it_is_dashed_where_a_seed_is_missing():
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    from softac.plotting import plot_learning_curves

    fig, ax = plt.subplots()
    returns = np.array([[100.0, 200.0, 300.0, 400.0, 500.0], [300.0, 400.0, 500.0, np.nan, np.nan]])
    plot_learning_curves(ax, [1, 2, 3, 4, 5], returns, label="SAC")
    solid, dashed = ax.get_lines()
    # the wrong answer, nanmean throughout, would draw 400 at step 4: seed 0 alone, dropping the mean by 100
    np.testing.assert_array_equal(solid.get_ydata(), [200.0, 300.0, 400.0, np.nan, np.nan])
    assert solid.get_label() == "SAC" and solid.get_linestyle() == "-"
    np.testing.assert_array_equal(dashed.get_ydata(), [np.nan, np.nan, 400.0, 400.0, 500.0])  # joined at step 3
    assert dashed.get_linestyle() == "--" and dashed.get_label().startswith("_")  # not in the legend
    band = ax.collections[0].get_paths()[0].vertices[:, 1]
    assert band.min() == 100.0 and band.max() == 500.0  # worst to best over the seeds there
    fig2, ax2 = plt.subplots()
    plot_learning_curves(ax2, [1, 2], np.array([[1.0, 2.0], [3.0, 4.0]]))
    assert len(ax2.get_lines()) == 1  # complete seeds: one solid line
    plt.close(fig)
    plt.close(fig2)


def test_a_plot_without_committed_results_says_so_instead_of_an_empty_legend():
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    from softac.plotting import legend_or_pending

    fig, (empty, drawn, reference_only) = plt.subplots(1, 3)
    empty.plot([0, 1], [0, 1])  # an unlabelled line is no result a legend can name
    legend_or_pending(empty)
    drawn.plot([0, 1], [0, 1], label="SAC")
    legend_or_pending(drawn)
    reference_only.axhline(1.0, label="published")  # a reference drawn, but no run of ours committed
    legend_or_pending(reference_only, has_results=False)
    pending = lambda ax: [t.get_text() for t in ax.texts] == ["no committed results yet"]
    assert pending(empty) and empty.get_legend() is None
    assert not pending(drawn) and [t.get_text() for t in drawn.get_legend().get_texts()] == ["SAC"]
    assert pending(reference_only) and reference_only.get_legend() is None
    plt.close(fig)


def test_the_rank_test_is_scipys_exact_mann_whitney_without_ties_and_stays_exact_with_them():
    from scipy.stats import mannwhitneyu
    from softac.lab.results import rank_test_p

    rng = np.random.default_rng(0)
    for n_a, n_b in ((3, 3), (3, 6), (4, 5)):
        a, b = rng.normal(size=n_a), rng.normal(size=n_b) + 0.5
        assert rank_test_p(a, b) == pytest.approx(mannwhitneyu(a, b, alternative="two-sided", method="exact").pvalue)
    assert rank_test_p([1.0, 2.0, 3.0], [4.0, 5.0, 6.0]) == pytest.approx(0.1)  # complete separation, 3 v 3
    # ties (two learners that both never succeed): every split of the pooled seeds is at least as extreme
    assert rank_test_p([0.0, 0.0, 3.0], [0.0, 0.0, 0.0]) == pytest.approx(1.0)
    assert mannwhitneyu([0.0, 0.0, 3.0], [0.0, 0.0, 0.0], method="exact").pvalue < 0.75  # what SciPy's exact gives


def test_the_one_sided_rank_test_counts_only_the_direction_named_in_advance():
    from scipy.stats import mannwhitneyu
    from softac.lab.results import rank_test_p

    above, below = [4.0, 5.0, 6.0], [1.0, 2.0, 3.0]
    assert rank_test_p(above, below, alternative="greater") == pytest.approx(0.05)  # 1 / C(6, 3)
    assert rank_test_p(below, above, alternative="greater") == pytest.approx(1.0)  # the wrong way: no evidence
    rng = np.random.default_rng(1)
    for n_a, n_b in ((3, 3), (3, 6), (4, 5)):
        a, b = rng.normal(size=n_a) + 0.5, rng.normal(size=n_b)
        assert rank_test_p(a, b, alternative="greater") == pytest.approx(
            mannwhitneyu(a, b, alternative="greater", method="exact").pvalue)
    with pytest.raises(ValueError, match="alternative"):
        rank_test_p(above, below, alternative="less")


def test_separation_on_every_task_has_the_exact_null_probability_of_its_permutations():
    from softac.lab.results import separation_everywhere

    above, below = ([4.0, 5.0, 6.0], [1.0, 2.0, 3.0]), ([1.0, 2.0, 3.0], [4.0, 5.0, 6.0])
    assert separation_everywhere([above]) == (1, pytest.approx(0.1))  # one task: the rank test's 0.10
    assert separation_everywhere([above, above]) == (1, pytest.approx(0.005))  # 2 (1/20)^2
    assert separation_everywhere([below, below]) == (-1, pytest.approx(0.005))
    assert separation_everywhere([above, below]) is None  # opposite directions order nothing
    assert separation_everywhere([above, ([1.0, 5.0, 6.0], [2.0, 3.0, 4.0])]) is None  # one task overlaps
    assert separation_everywhere([above, ([3.0, 5.0, 6.0], [1.0, 2.0, 3.0])]) is None  # a tie at the edge
    assert separation_everywhere([([4.0, 5.0], [1.0, 2.0, 3.0])]) == (1, pytest.approx(2 / 10))  # C(5, 2) = 10
    # the null, simulated: both learners' seeds from one distribution on each of two tasks (two-sided); a product
    # of the tasks' two-sided p-values (0.01) or one pooled test over six seeds a side (2 / C(12, 6) = 0.002) fail
    rng = np.random.default_rng(0)
    draws = rng.normal(size=(200_000, 2, 6))
    a, b = draws[..., :3], draws[..., 3:]
    direction = np.where(a.min(-1) > b.max(-1), 1, np.where(b.min(-1) > a.max(-1), -1, 0))
    frequency = np.mean((direction[:, 0] != 0) & (direction[:, 0] == direction[:, 1]))
    assert abs(frequency - 0.005) < 4 * np.sqrt(0.005 * 0.995 / len(draws))


# ---- what a rerun costs: priced by the finished runs of the same algorithm, robot and configuration
PLAN_COST = """
[[experiment]]
name = "default"
chapter = 5
results = "default"
envs = ["Pendulum-v1", "MountainCarContinuous-v0"]
seeds = [0, 1]
steps = 2000

[[experiment]]
name = "one-critic"
chapter = 5
results = "one_critic"
envs = ["Pendulum-v1"]
seeds = [0]
steps = 2000
config = { n_critics = 1 }

[[experiment]]
name = "td3"
chapter = 6
algo = "td3"
results = "td3"
envs = ["Pendulum-v1"]
seeds = [0]
steps = 1000
"""
CHAPTER_5_RUNS = {"default/Pendulum-v1_seed0", "default/Pendulum-v1_seed1", "default/MountainCarContinuous-v0_seed0",
                  "default/MountainCarContinuous-v0_seed1", "one_critic/Pendulum-v1_seed0"}


def _cost_plan(tmp_path):
    from softac.lab import runs

    (tmp_path / "plan.toml").write_text(PLAN_COST)
    return runs.load_plan(tmp_path / "plan.toml", tmp_path / "results")


def _publish_at_rate(plan, experiment, env_id, seed, steps_done, core_hours_per_step):
    """A made-up run published by the queue's own writer (chapter_helpers.publish_made_up_run), its CPU time then set
    to ``core_hours_per_step`` a step (the writer's made-up metadata gives every run the same rate, which could not
    tell the runs apart)."""
    from chapter_helpers import publish_made_up_run

    rows = [{"step": steps_done, "return_mean": -200.0, "return_std": 1.0, "return_min": -200.0, "return_max": -200.0,
             "wall_time_s": 1.0}]
    publish_made_up_run(plan, experiment, seed, steps_done, rows, env_id=env_id)
    key = next(i.run.key for i in plan.items_of(experiment) if (i.run.env_id, i.run.seed) == (env_id, seed))
    path = plan.results_root / f"{key}.json"
    path.write_text(json.dumps(json.loads(path.read_text()) | {"cpu_time_s": core_hours_per_step * steps_done * 3600}))


def test_rerun_cost_prices_a_run_by_the_finished_runs_of_its_own_algorithm_robot_and_configuration(tmp_path):
    """Core-hours per step: the default configuration's Pendulum seeds 1e-3 and 3e-3 (median 2e-3: 4.0 core-hours at
    2,000 steps), the one-critic variant on the same robot 1e-4, TD3 there 2e-4 (chapter 6). Wrong answers it catches:
    the variant priced in with the default (grouped by algorithm and robot only: median 1e-3, 2.0 core-hours), TD3 as
    well (by robot only: median 6e-4, 1.2), the default's runs in the variant's price, an unfinished run measuring
    its robot, a run of another chapter listed, measured_by naming other runs than those of the median."""
    plan = _cost_plan(tmp_path)
    _publish_at_rate(plan, "default", "Pendulum-v1", 0, 2000, 1e-3)
    _publish_at_rate(plan, "default", "Pendulum-v1", 1, 2000, 3e-3)
    _publish_at_rate(plan, "one-critic", "Pendulum-v1", 0, 2000, 1e-4)
    _publish_at_rate(plan, "td3", "Pendulum-v1", 0, 1000, 2e-4)
    _publish_at_rate(plan, "default", "MountainCarContinuous-v0", 0, 500, 1.0)  # stopped at 500 of 2,000: unfinished
    cost = {row["run"]: row for row in rerun_cost(plan, chapter=5)}
    assert set(cost) == CHAPTER_5_RUNS  # chapter 6's TD3 run is not one to rerun for chapter 5
    for seed in (0, 1):  # each seed at its configuration's median, not at its own rate
        row = cost[f"default/Pendulum-v1_seed{seed}"]
        assert row["core_hours"] == pytest.approx(4.0) and row["measured"] and row["steps"] == 2000
        assert row["measured_by"] == ["default/Pendulum-v1_seed0", "default/Pendulum-v1_seed1"]
    variant = cost["one_critic/Pendulum-v1_seed0"]
    assert variant["core_hours"] == pytest.approx(0.2) and variant["measured"]
    assert variant["measured_by"] == ["one_critic/Pendulum-v1_seed0"]
    # MountainCar has no finished run (its seed 0 stopped early): estimated from every finished run, TD3's and the
    # variant's included, median of 1e-4, 2e-4, 1e-3, 3e-3 = 6e-4 a step (with the stopped run's rate: 2,000)
    for seed in (0, 1):
        row = cost[f"default/MountainCarContinuous-v0_seed{seed}"]
        assert row["core_hours"] == pytest.approx(1.2) and not row["measured"]
        assert row["measured_by"] == ["default/Pendulum-v1_seed0", "default/Pendulum-v1_seed1",
                                      "one_critic/Pendulum-v1_seed0", "td3/Pendulum-v1_seed0"]


def test_rerun_cost_without_a_finished_run_of_the_configuration_is_an_estimate_and_without_any_unknown(tmp_path):
    """Nothing finished: every price is None (unknown), not 0 and not a stopped run's rate. Then only the one-critic
    variant has finished on Pendulum: the default configuration there is an estimate from it (``measured`` False),
    not measured by it, which grouping by algorithm and robot alone would claim."""
    plan = _cost_plan(tmp_path)
    assert [row["core_hours"] for row in rerun_cost(plan, chapter=5)] == [None] * 5
    _publish_at_rate(plan, "default", "Pendulum-v1", 0, 500, 1e-3)  # stopped at 500 of 2,000 steps
    unknown = rerun_cost(plan, chapter=5)
    assert {row["run"] for row in unknown} == CHAPTER_5_RUNS
    assert all(row["core_hours"] is None and not row["measured"] and row["measured_by"] == [] for row in unknown)
    _publish_at_rate(plan, "one-critic", "Pendulum-v1", 0, 2000, 1e-4)
    cost = {row["run"]: row for row in rerun_cost(plan, chapter=5)}
    for seed in (0, 1):
        row = cost[f"default/Pendulum-v1_seed{seed}"]
        assert row["core_hours"] == pytest.approx(0.2) and not row["measured"]
        assert row["measured_by"] == ["one_critic/Pendulum-v1_seed0"]
    assert cost["one_critic/Pendulum-v1_seed0"]["measured"]


def test_the_iqm_difference_interval_covers_far_less_than_95_percent_at_three_seeds_a_side():
    """How often the IQM difference's bootstrap interval covers a true difference of 0 at three seeds a side: 400 simulated pairs of
    three N(0, 1) seeds each, true difference 0; the binomial standard error of the estimate is about 2%."""
    from softac.lab.results import SeedStatistics, iqm_difference_interval

    def seeds(values) -> SeedStatistics:  # only the returns matter here; skip seed_statistics' own bootstrap
        return SeedStatistics(tuple(values), float(np.median(values)), float(np.mean(values)), float(min(values)),
                              float(max(values)), None)

    rng = np.random.default_rng(3)
    covered = [low <= 0.0 <= high for low, high in (
        iqm_difference_interval(seeds(rng.standard_normal(3)), seeds(rng.standard_normal(3)), n_resamples=2000,
                                seed=trial) for trial in range(400))]
    assert 0.72 < np.mean(covered) < 0.88
