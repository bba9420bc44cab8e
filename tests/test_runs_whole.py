"""`softac runs work --whole-runs`: near the deadline the queue starts only what finishes before it (a stopped run's
checkpoint stays on its machine, and the next session may get another), shrinking a pack that would not, and takes
the next run that fits; a run measured at another pack size is priced at equal throughput per process."""
import json
import time
from pathlib import Path

import pytest

from softac.cli import main
from softac.lab import runs
from tests.test_runs_pack import write_plan

TINY = "{ hidden = [32, 32], random_steps = 100, batch_size = 32 }"


def experiment(name: str, seeds, steps: int) -> str:
    return f"""
    [[experiment]]
    name = "{name}"
    chapter = 4
    results = "{name}"
    envs = ["Pendulum-v1"]
    seeds = {list(seeds)}
    steps = {steps}
    config = {TINY}
    """


def measured(results: Path, folder: str, seed: int, steps_per_s: float, packed: int = 1):
    """A finished run of the folder (not in the plan) that measured ``steps_per_s``, in a pack of ``packed``."""
    meta = {"algo": "sac", "env_id": "Pendulum-v1", "seed": seed, "finished": True, "steps_done": 1000,
            "env_steps_per_s": steps_per_s}
    if packed > 1:
        meta["packed_with"] = [f"{folder}/Pendulum-v1_seed{100 + i}" for i in range(packed - 1)]
    (results / folder).mkdir(parents=True, exist_ok=True)
    (results / folder / f"Pendulum-v1_seed{seed}.json").write_text(json.dumps(meta))


def test_a_run_the_deadline_would_cut_is_not_started_and_a_resumed_one_counts_only_its_remaining_steps(tmp_path):
    plan = runs.load_plan(write_plan(tmp_path, experiment("long", [0], 100_000)), tmp_path / "results")
    run = plan.runs["long/Pendulum-v1_seed0"]
    measured(plan.results_root, "long", 9, 50.0)  # 100k steps at 50 steps/s: 2,000 s, 2,300 with the margin
    check = runs._check_time_to_finish
    check(run, 100_000, runs.Stop(time.time() + 2_400), plan.results_root)  # fits
    with pytest.raises(runs.RunSkipped, match=r"--whole-runs, and the 100,000 steps at the measured 50 steps/s "
                                              r"take about 0.56 h"):
        check(run, 100_000, runs.Stop(time.time() + 2_200), plan.results_root)  # the margin cuts it
    check(run, 100_000, runs.Stop(time.time() + 1_000), plan.results_root, steps_done=60_000)
    check(run, 100_000, runs.Stop(None), plan.results_root)  # no deadline: anything may start
    # a pack of three, priced from a run alone at equal throughput per process: 50 / 3 steps/s each
    with pytest.raises(runs.RunSkipped, match=r"a pack of 3: the 100,000 steps at the measured 17 steps/s"):
        check(run, 100_000, runs.Stop(time.time() + 4_000), plan.results_root, packed=3)
    # once a pack of three is measured, its own rate prices a pack of three, and converts for a run alone
    measured(plan.results_root, "long", 8, 30.0, packed=3)
    check(run, 100_000, runs.Stop(time.time() + 4_000), plan.results_root, packed=3)
    with pytest.raises(runs.RunSkipped, match=r"the 100,000 steps at the measured 50 steps/s"):  # alone: the alone run
        check(run, 100_000, runs.Stop(time.time() + 2_200), plan.results_root)


def test_the_worker_skips_what_would_be_cut_and_takes_the_next_run_that_fits(tmp_path, capsys):
    plan_path = write_plan(tmp_path, experiment("long", [0], 100_000) + experiment("short", [0], 300))
    plan = runs.load_plan(plan_path, tmp_path / "results")
    root = tmp_path / "runs"
    # unmeasured: the queue's assumed 20 steps/s, so 100k steps need 1.4 h against a 10-minute deadline
    runs.worker(str(plan_path), 0, time.time() + 600, None, str(plan.results_root), str(root), False,
                whole_runs=True)
    out = capsys.readouterr().out
    assert "long/Pendulum-v1_seed0: skipped: not started: --whole-runs" in out
    assert "short/Pendulum-v1_seed0: finished at 300 steps" in out
    assert not (plan.results_root / "long" / "Pendulum-v1_seed0.csv").exists()  # not begun, so nothing to lose
    assert runs.run_progress(plan.runs["long/Pendulum-v1_seed0"], plan.results_root, root)["steps_done"] == 0


def test_a_pack_that_would_be_cut_shrinks_until_it_fits(tmp_path, capsys):
    plan_path = write_plan(tmp_path, experiment("p", [0, 1, 2], 300))
    plan = runs.load_plan(plan_path, tmp_path / "results")
    # measured in a pack of three at 0.5 steps/s a run: three together need 600 s (690 with the margin), two
    # 400 s (460), against a 600-second deadline; the third then goes alone
    measured(plan.results_root, "p", 9, 0.5, packed=3)
    assert runs.work(plan_path, jobs=1, deadline=time.time() + 600, results_root=plan.results_root,
                     root=tmp_path / "runs", pack=3, whole_runs=True) == 0
    packed_with = {key: json.loads((plan.results_root / f"{key}.json").read_text()).get("packed_with")
                   for key in plan.runs}
    assert packed_with == {"p/Pendulum-v1_seed0": ["p/Pendulum-v1_seed1"], "p/Pendulum-v1_seed1": ["p/Pendulum-v1_seed0"],
                           "p/Pendulum-v1_seed2": None}


@pytest.mark.parametrize("argv, says", [
    (["runs", "work", "--whole-runs"], "--whole-runs needs a deadline: --hours H or --until HH:MM"),
    (["runs", "work", "--whole-runs", "--hours", "1", "--ray", "auto"], "--whole-runs is for local workers"),
])
def test_bad_whole_runs_options_are_one_line(argv, says, capsys):
    assert main(argv) == 2
    assert says in capsys.readouterr().err
