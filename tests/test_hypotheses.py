"""The plan's [[hypothesis]] tables: a comparison declared before its runs, whose arms pool only runs that are the
same learner but for the seed; every mistake in a declaration is an error naming the file and line."""
import textwrap

import pytest

from softac.lab import runs

TINY = '{ hidden = [32, 32], random_steps = 150, batch_size = 64, buffer_size = 5000 }'


def plan_with(tmp_path, hypothesis: str, second_config: str = TINY):
    path = tmp_path / "plan.toml"
    path.write_text(textwrap.dedent(f"""\
        [[experiment]]
        name = "first"
        chapter = 4
        results = "one"
        envs = ["Pendulum-v1"]
        seeds = [0, 1]
        steps = 1000
        eval_every = 500
        config = {TINY}

        [[experiment]]
        name = "more"
        chapter = 4
        results = "two"
        envs = ["Pendulum-v1"]
        seeds = [2]
        steps = 1000
        eval_every = 500
        config = {second_config}

        [[experiment]]
        name = "other"
        chapter = 4
        algo = "td3"
        results = "three"
        envs = ["Pendulum-v1"]
        seeds = [0, 1, 2]
        steps = 1000
        eval_every = 500
        config = {{ random_steps = 150, batch_size = 64 }}
        """) + textwrap.dedent(hypothesis))
    return path


GOOD = """
    [[hypothesis]]
    name = "sac-above-td3"
    chapter = 4
    declared = "2026-12-23"
    claim = "SAC ends above TD3"
    envs = ["Pendulum-v1"]
    step = 1000
    a = { label = "SAC", experiments = ["first", "more"], seeds = [0, 1, 2] }
    b = { label = "TD3", experiments = ["other"], seeds = [0, 1, 2] }
    alternative = "greater"
    seeds_per_arm = 3
"""


def test_an_arm_pools_the_same_learner_across_experiments(tmp_path):
    plan = runs.load_plan(plan_with(tmp_path, GOOD))
    h = plan.hypotheses["sac-above-td3"]
    assert h.a.runs["Pendulum-v1"] == {0: "one/Pendulum-v1_seed0", 1: "one/Pendulum-v1_seed1", 2: "two/Pendulum-v1_seed2"}
    assert list(h.b.runs["Pendulum-v1"]) == [0, 1, 2] and h.alternative == "greater" and h.alpha == 0.05


def test_a_default_written_out_is_the_same_learner(tmp_path):
    same = '{ hidden = [32, 32], random_steps = 150, batch_size = 64, buffer_size = 5000, gamma = 0.99 }'
    assert runs.load_plan(plan_with(tmp_path, GOOD, second_config=same)).hypotheses


@pytest.mark.parametrize("change,message", [
    (("second_config", '{ hidden = [64, 64], random_steps = 150, batch_size = 64, buffer_size = 5000 }'),
     "different learners .*hidden"),
    (('seeds = [0, 1, 2] }\n    b', 'seeds = [0, 1, 3] }\n    b'), r"no run .* seeds \[3\]"),
    (("step = 1000", "step = 2000"), "short of the declared step"),
    (("step = 1000", "step = 700"), "not evaluated at step 700"),
    (('alternative = "greater"', 'alternative = "two-sided"'), "alternative must be"),
    (("seeds_per_arm = 3", "seeds_per_arm = 4"), "must be 4 distinct seeds"),
    (('"other"]', '"absent"]'), "no experiment 'absent'"),
    (('declared = "2026-12-23"', 'declared = "soon"'), "declared must be a date"),
    (("chapter = 4\n    declared", "chapter = 4\n    colour = 1\n    declared"), "unknown key 'colour'"),
])
def test_a_bad_declaration_is_an_error_naming_its_line(tmp_path, change, message):
    key, new = change
    if key == "second_config":
        path = plan_with(tmp_path, GOOD, second_config=new)
    else:
        assert key in GOOD
        path = plan_with(tmp_path, GOOD.replace(key, new))
    with pytest.raises(runs.PlanError, match=message) as err:
        runs.load_plan(path)
    assert "plan.toml" in str(err.value)


def test_the_arms_may_not_share_a_run(tmp_path):
    shared = GOOD.replace('experiments = ["other"], seeds = [0, 1, 2]', 'experiments = ["first", "more"], seeds = [0, 1, 2]')
    with pytest.raises(runs.PlanError, match="share runs"):
        runs.load_plan(plan_with(tmp_path, shared))


def test_the_books_plan_declares_its_headline_comparisons():
    plan = runs.load_plan()
    assert len(plan.hypotheses) >= 5
    for h in plan.hypotheses.values():
        assert all(len(h.a.runs[t]) == len(h.b.runs[t]) == h.seeds_per_arm for t in h.envs)


def _publish(results, key, step, value):
    path = results / f"{key}.csv"
    path.parent.mkdir(parents=True, exist_ok=True)
    path.write_text(f"step,return_mean\n{step},{value}\n")


@pytest.mark.parametrize("alternative", ["greater", "less"])
def test_a_reading_waits_for_every_seed_then_tests_in_the_declared_direction(tmp_path, alternative):
    from softac.lab.stats import read_hypothesis

    path = plan_with(tmp_path, GOOD.replace('alternative = "greater"', f'alternative = "{alternative}"'))
    results = tmp_path / "results"
    plan = runs.load_plan(path, results_root=results)
    sac = {0: "one/Pendulum-v1_seed0", 1: "one/Pendulum-v1_seed1", 2: "two/Pendulum-v1_seed2"}
    for seed, key in sac.items():
        _publish(results, key, 1000, -150 + seed)
    reading = read_hypothesis(plan, "sac-above-td3")
    assert not reading.complete and reading.seeds_in == (3, 0) and not reading.decided
    for seed in range(3):
        _publish(results, f"three/Pendulum-v1_seed{seed}", 1000, -400 + seed)
    reading = read_hypothesis(plan, "sac-above-td3")
    assert reading.complete
    c = reading.comparison
    assert c.probability == 1.0 and c.difference["Pendulum-v1"] == pytest.approx(250.0)
    # SAC lies above TD3 on every seed: the smallest p three a side allow in the declared direction "greater";
    # declared "less" (SAC below TD3), the same seeds are as far from the claim as they can be
    assert c.p == pytest.approx(0.05 if alternative == "greater" else 1.0)
    assert reading.decided == (alternative == "greater" and 0.05 <= plan.hypotheses["sac-above-td3"].alpha)


def test_kept_share_is_the_largest_sizes_return_over_the_nominal_one(tmp_path):
    from softac.lab.stats import kept_shares

    sweep = tmp_path / "sweep.csv"
    sweep.write_text("actor,perturbation,size,return_mean\n"
                     "x/a_actor.pt,push,0.0,1000\nx/a_actor.pt,push,8.0,900\nx/a_actor.pt,push,64.0,250\n"
                     "x/a_actor.pt,mass,-0.5,800\nx/a_actor.pt,mass,0.0,1000\nx/a_actor.pt,mass,7.0,100\n")
    assert kept_shares(sweep, "push") == {"x/a_actor.pt": 0.25}
    assert kept_shares(sweep, "mass") == {"x/a_actor.pt": 0.1}  # the largest size, not the last row or the smallest


def test_an_arm_is_read_at_its_own_step(tmp_path):
    from softac.lab.stats import read_hypothesis

    declared = GOOD.replace('b = { label = "TD3", experiments = ["other"],',
                            'b = { label = "TD3", experiments = ["other"], step = 500,')
    path = plan_with(tmp_path, declared)
    results = tmp_path / "results"
    plan = runs.load_plan(path, results_root=results)
    for seed, key in {0: "one/Pendulum-v1_seed0", 1: "one/Pendulum-v1_seed1", 2: "two/Pendulum-v1_seed2"}.items():
        _publish(results, key, 1000, -100)
    for seed in range(3):  # TD3's rows at 500 and 1000: its arm reads 500
        (results / "three").mkdir(parents=True, exist_ok=True)
        (results / f"three/Pendulum-v1_seed{seed}.csv").write_text("step,return_mean\n500,-900\n1000,50\n")
    reading = read_hypothesis(plan, "sac-above-td3")
    assert list(reading.scores["Pendulum-v1"][1].values()) == [-900.0] * 3 and reading.comparison.probability == 1.0


def _publish_full(results, key, step, value, **meta):
    """A run's CSV and metadata with every field the results loader reads."""
    import json

    path = results / f"{key}.csv"
    path.parent.mkdir(parents=True, exist_ok=True)
    path.write_text(f"step,return_mean,return_std,return_min,return_max,wall_time_s\n{step},{value},0,{value},{value},1\n")
    env_id, seed = path.stem.rsplit("_seed", 1)
    path.with_suffix(".json").write_text(json.dumps({
        "env_id": env_id, "seed": int(seed), "steps_target": step, "steps_done": step, "config": {},
        "softac_version": "0", "torch": "0", "cpu": "test", "env_steps_per_s": 1.0, "wall_time_s": 1.0,
        "command": "test", **meta}))


def test_the_hypotheses_table_reads_each_declared_test_and_its_core_hours(tmp_path, capsys):
    from softac.cli import main
    from softac.lab.findings import hypotheses_rows

    path = plan_with(tmp_path, GOOD)
    results = tmp_path / "results"
    plan = runs.load_plan(path, results_root=results)
    sac = {0: "one/Pendulum-v1_seed0", 1: "one/Pendulum-v1_seed1", 2: "two/Pendulum-v1_seed2"}
    for seed, key in sac.items():
        _publish_full(results, key, 1000, -150 + seed, algo="sac", core_hours=0.25, learning_steps_per_cpu_s=100.0)
    (row,) = hypotheses_rows(plan)
    assert (row["hypothesis"], row["scores in"], row["state"], row["p"]) == ("sac-above-td3", "3 v 0 of 3", "pending", "")
    assert row["core-h spent"] == "0.8"  # three SAC runs at 0.25
    assert row["core-h left"].startswith("~")  # TD3 is priced at SAC's rate on the robot: a guess
    for seed in range(3):
        _publish_full(results, f"three/Pendulum-v1_seed{seed}", 1000, -400 + seed, algo="td3")
    (row,) = hypotheses_rows(plan)
    assert (row["scores in"], row["state"], row["p"], row["direction"]) == ("3 v 3 of 3", "decided", "0.05", "A above B")
    # three seeds a side: the difference without an interval (fewer than INTERVAL_SEEDS), and each task's P
    assert row["A - B [95%], P(A > B) per task"] == "Pendulum-v1 250, P 1.00" and row["core-h left"] == "0.0"
    assert row["mean P(A > B) [95%]"] == "1.00" and row["shares"] == ""  # nor the mean P: three a side
    assert main(["runs", "hypotheses", "--plan", str(path), "--results", str(results)]) == 0
    out = capsys.readouterr().out
    assert "| sac-above-td3 | 4 | 2026-12-23 | A above B | 3 v 3 of 3 | decided | 0.05 |" in out
    assert "0.8 core-hours spent, about 0.0 left" in out
    assert "sac-above-td3: SAC ends above TD3. A = SAC (read at 1,000 steps); B = TD3 (read at 1,000 steps)" in out


def test_a_success_rate_comparison_reads_the_success_column_and_names_a_missing_one(tmp_path):
    from softac.lab.stats import MEASURE_COLUMNS, read_hypothesis

    assert set(MEASURE_COLUMNS) | {"kept_share"} == set(runs.MEASURES)  # every plan measure has its column
    path = plan_with(tmp_path, GOOD.replace('step = 1000', 'step = 1000\n    measure = "success_rate"'))
    results = tmp_path / "results"
    plan = runs.load_plan(path, results_root=results)
    for seed, key in {0: "one/Pendulum-v1_seed0", 1: "one/Pendulum-v1_seed1", 2: "two/Pendulum-v1_seed2"}.items():
        (results / key).parent.mkdir(parents=True, exist_ok=True)  # SAC: the lower return, the higher success rate
        (results / f"{key}.csv").write_text(f"step,return_mean,success_rate\n1000,-500,{80 + seed}\n")
    for seed in range(3):
        (results / "three").mkdir(parents=True, exist_ok=True)
        (results / f"three/Pendulum-v1_seed{seed}.csv").write_text(f"step,return_mean,success_rate\n1000,50,{seed}\n")
    reading = read_hypothesis(plan, "sac-above-td3")
    assert sorted(reading.scores["Pendulum-v1"][0].values()) == [80.0, 81.0, 82.0]
    assert reading.comparison.probability == 1.0 and reading.decided  # on return it would be 0.0
    (results / "three/Pendulum-v1_seed0.csv").write_text("step,return_mean\n1000,50\n")  # an env with no success
    with pytest.raises(ValueError, match="no success_rate column"):
        read_hypothesis(plan, "sac-above-td3")


def test_the_readme_table_of_declared_comparisons_matches_the_committed_results():
    """README's 'What the runs found' table is written by hand; each row must say what the committed results say
    (state, p, each task's IQM difference and interval), and every declared comparison must have its row."""
    import re
    from pathlib import Path

    from softac.lab.findings import hypotheses_rows

    readme = (Path(__file__).resolve().parents[1] / "README.md").read_text()
    table = {}
    for line in readme.splitlines():
        found = re.match(r"\| `([a-z0-9-]+)`: [^|]+\| (\d+) \| ([^|]+) \| ([^|]*) \| ([^|]*) \|$", line)
        if found:
            name, chapter, verdict, p, difference = found.groups()
            table[name] = (int(chapter), verdict.strip(), p.strip(), difference.strip())
    rows = hypotheses_rows(runs.load_plan())
    assert set(table) == {row["hypothesis"] for row in rows}, "README's table and the plan name different comparisons"
    for row in rows:
        chapter, verdict, p, difference = table[row["hypothesis"]]
        shown = re.sub(r", P \d\.\d\d", "", row["A - B [95%], P(A > B) per task"])
        state = re.match(r"(pending|decided|not decided)\b", verdict)
        assert state and state.group(1) == row["state"], (row["hypothesis"], verdict, row["state"])
        assert (chapter, p, difference) == (row["chapter"], row["p"], shown), row["hypothesis"]
    # the paragraph above the table: how many were tested, how many decided, and that those pass Bonferroni's bound
    words = {3: "three", 4: "four", 5: "five", 15: "fifteen", 16: "sixteen", 17: "seventeen", 18: "eighteen"}
    decided = [float(row["p"]) for row in rows if row["state"] == "decided"]
    claim = f"no correction for testing {words[len(rows)]}; the {words[len(decided)]} decided ones would also pass"
    assert claim in " ".join(readme.split()), claim
    assert all(p <= 0.05 / len(rows) for p in decided)
