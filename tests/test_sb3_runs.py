"""Stable-Baselines3's SAC through the run queue (softac.lab.sb3): it learns as SB3's own learn() does, produces the
queue's rows, and, since it cannot resume, restarts from step 0 after a stop."""
import csv
import importlib.util
import json
import textwrap
import time

import pytest
import torch

from softac.lab import runs
from softac.sac import SACConfig

from chapter_helpers import StopAfter

TINY = "{ hidden = [16, 16], random_steps = 100, batch_size = 32, buffer_size = 1000 }"
needs_sb3 = pytest.mark.skipif(
    importlib.util.find_spec("stable_baselines3") is None,
    reason="Stable-Baselines3 is not installed: pip install -e '.[bench]' (CI installs it with the bench extra)")


def write_plan(folder, steps=400, seeds=(0,)):
    plan = folder / "plan.toml"
    plan.write_text(textwrap.dedent(f"""\
        [[experiment]]
        name = "tiny-sb3"
        chapter = 5
        algo = "sb3-sac"
        results = "tiny_sb3"
        envs = ["Pendulum-v1"]
        seeds = {list(seeds)}
        steps = {steps}
        eval_every = 100
        eval_episodes = 2
        checkpoint_every = 100
        config = {TINY}
        """))
    return plan


def rows_without_time(path):
    return [{k: v for k, v in row.items() if k != "wall_time_s"} for row in csv.DictReader(path.open())]


@needs_sb3
def test_the_adapter_learns_exactly_as_sb3s_own_learn():
    from softac.lab.sb3 import SB3Trainer, sb3_model

    torch.set_num_threads(1)
    config = SACConfig(hidden=(16, 16), random_steps=100, batch_size=32, buffer_size=1000)
    stepped = SB3Trainer("Pendulum-v1", seed=3, config=config, capacity=300)
    for _ in range(300):
        stepped.step()
    learned = sb3_model("Pendulum-v1", seed=3, config=config, capacity=300).learn(300)
    assert stepped.step_count == learned.num_timesteps == 300 and learned._n_updates == stepped.model._n_updates == 200
    a, b = stepped.model.policy.state_dict(), learned.policy.state_dict()
    assert all(torch.equal(a[name], b[name]) for name in a)
    assert torch.equal(stepped.model.log_ent_coef, learned.log_ent_coef)


@needs_sb3
def test_sb3_models_make_no_logger_folder_in_the_temp_dir(tmp_path, monkeypatch):
    """SB3's default logger makes an empty SB3-<date> folder in the temp dir on every learn() (hundreds of them
    after a day of runs and tests); softac's models log to nowhere instead."""
    import tempfile

    from softac.lab.sb3 import SB3Trainer, sb3_model
    from stable_baselines3 import SAC as SB3SAC

    import torch._dynamo  # noqa: F401  torch's own cache folder is made on this first import (an optimizer's first
    # step makes it): imported here, before the temp dir moves, so the test sees only what the logger makes
    monkeypatch.setattr(tempfile, "tempdir", str(tmp_path))
    monkeypatch.delenv("SB3_LOGDIR", raising=False)
    config = SACConfig(hidden=(16, 16), random_steps=10, batch_size=8, buffer_size=100)
    SB3Trainer("Pendulum-v1", seed=0, config=config, capacity=50).step()
    sb3_model("Pendulum-v1", seed=0, config=config, capacity=50).learn(20)
    assert list(tmp_path.iterdir()) == []
    SB3SAC("MlpPolicy", "Pendulum-v1", buffer_size=100, learning_starts=10, device="cpu").learn(20)  # the default
    assert [p.name[:4] for p in tmp_path.iterdir()] == ["SB3-"]  # the test can see such a folder


@needs_sb3
def test_a_tiny_sb3_run_through_the_queue_produces_rows(tmp_path):
    plan = runs.load_plan(write_plan(tmp_path), tmp_path / "results")
    run = plan.runs["tiny_sb3/Pendulum-v1_seed0"]
    meta = runs.work_on(run, 400, runs.Stop(), plan.results_root, tmp_path / "runs")
    rows = list(csv.DictReader((tmp_path / "results" / "tiny_sb3" / "Pendulum-v1_seed0.csv").open()))
    assert [int(r["step"]) for r in rows] == [100, 200, 300, 400]
    assert all(-2000 < float(r["return_mean"]) <= 0 for r in rows)  # Pendulum's returns are negative
    assert float(rows[0]["alpha"]) == 1.0 and 0 < float(rows[-1]["alpha"]) < 1.0  # learning starts after step 100
    published = json.loads((tmp_path / "results" / "tiny_sb3" / "Pendulum-v1_seed0.json").read_text())
    assert published["finished"] and published["algo"] == "sb3-sac" and published["resume"] == "none (restarts)"
    assert meta["steps_done"] == 400 and not list((tmp_path / "runs").rglob("ckpt-*.pt"))  # nothing to resume from


@needs_sb3
def test_a_stopped_sb3_run_restarts_from_step_0(tmp_path):
    plan = runs.load_plan(write_plan(tmp_path), tmp_path / "straight")
    run = plan.runs["tiny_sb3/Pendulum-v1_seed0"]
    torch.set_num_threads(1)
    runs.work_on(run, 400, runs.Stop(), tmp_path / "straight", tmp_path / "runs_straight")

    stopped = runs.work_on(run, 400, StopAfter(250), tmp_path / "stopped", tmp_path / "runs_stopped")
    assert stopped["steps_done"] == 250 and not stopped["finished"]
    partial = tmp_path / "stopped" / "tiny_sb3" / "Pendulum-v1_seed0.csv"
    assert [int(r["step"]) for r in csv.DictReader(partial.open())] == [100, 200]
    status = runs.status_table(runs.load_plan(plan.path, tmp_path / "stopped"), tmp_path / "runs_stopped")
    assert " restart " in [line for line in status.splitlines() if "tiny_sb3/Pendulum-v1_seed0" in line][0]

    seen = []
    again = runs.work_on(run, 400, runs.Stop(), tmp_path / "stopped", tmp_path / "runs_stopped",
                         report=lambda step, target, last: seen.append(step))
    assert seen[0] == 1 and seen[-1] == 400 and len(seen) == 400  # all 400 steps again, not the last 150
    assert again["resumes"] == [] and again["run_uid"] != stopped["run_uid"]
    # SB3 on the CPU is deterministic for a seed: the restarted run repeats the uninterrupted one
    assert rows_without_time(partial) == rows_without_time(tmp_path / "straight" / "tiny_sb3" / "Pendulum-v1_seed0.csv")


def test_a_restarting_run_is_skipped_when_the_deadline_would_cut_it_short(tmp_path, capsys):
    # runs without SB3: the queue decides before it builds the learner
    plan_path = write_plan(tmp_path, steps=100_000)
    plan = runs.load_plan(plan_path, tmp_path / "results")
    # nothing measured yet: an assumed 20 steps/s (slower than any measured), so 100k steps need ~1.4 h
    with pytest.raises(runs.RunSkipped, match=r"100,000 steps at an assumed 20 steps/s take about 1.39 h"):
        runs.work_on(plan.runs["tiny_sb3/Pendulum-v1_seed0"], 100_000, runs.Stop(time.time() + 3600),
                     plan.results_root, tmp_path / "runs")
    # measured only on another robot of the folder: that rate less 25% (a softac run's rate there does not count)
    (tmp_path / "results" / "tiny_sb3").mkdir(parents=True)
    other = {"algo": "sb3-sac", "env_id": "HalfCheetah-v5", "seed": 0, "finished": True, "env_steps_per_s": 60.0}
    (tmp_path / "results" / "tiny_sb3" / "HalfCheetah-v5_seed0.json").write_text(json.dumps(other))
    (tmp_path / "results" / "tiny_sb3" / "Hopper-v5_seed0.json").write_text(json.dumps(other | {"algo": "sac",
                                                                                               "env_steps_per_s": 9.0}))
    with pytest.raises(runs.RunSkipped, match=r"100,000 steps at another robot's measured 60 less 25%, 45 steps/s "
                                              r"take about 0.62 h"):
        runs.work_on(plan.runs["tiny_sb3/Pendulum-v1_seed0"], 100_000, runs.Stop(time.time() + 600),
                     plan.results_root, tmp_path / "runs")
    # a stopped run's whole-run rate (fast random phase included) is not used; its learning-phase rate is
    stopped = {"algo": "sb3-sac", "env_id": "Pendulum-v1", "seed": 1, "steps_done": 8000, "finished": False,
               "env_steps_per_s": 400.0, "learning_steps_per_s": 40.0}
    (tmp_path / "results" / "tiny_sb3" / "Pendulum-v1_seed1.json").write_text(json.dumps(stopped))
    with pytest.raises(runs.RunSkipped, match=r"100,000 steps at the measured 40 steps/s take about 0.69 h"):
        runs.work_on(plan.runs["tiny_sb3/Pendulum-v1_seed0"], 100_000, runs.Stop(time.time() + 600),
                     plan.results_root, tmp_path / "runs")
    finished = stopped | {"seed": 2, "steps_done": 100_000, "finished": True, "env_steps_per_s": 50.0}
    (tmp_path / "results" / "tiny_sb3" / "Pendulum-v1_seed2.json").write_text(json.dumps(finished))
    with pytest.raises(runs.RunSkipped, match=r"at the measured 50 steps/s take about 0.56 h"):  # finished runs first
        runs.work_on(plan.runs["tiny_sb3/Pendulum-v1_seed0"], 100_000, runs.Stop(time.time() + 600),
                     plan.results_root, tmp_path / "runs")
    runs.worker(str(plan_path), 0, time.time() + 600, None, str(plan.results_root), str(tmp_path / "runs"), False)
    assert "tiny_sb3/Pendulum-v1_seed0: skipped: not started" in capsys.readouterr().out
    assert not (tmp_path / "results" / "tiny_sb3" / "Pendulum-v1_seed0.csv").exists()


def test_without_sb3_the_plan_still_loads_and_names_the_extra(monkeypatch):
    import builtins

    real_import = builtins.__import__

    def no_sb3(name, *args, **kwargs):
        if name.startswith("stable_baselines3"):
            raise ImportError("No module named 'stable_baselines3'")
        return real_import(name, *args, **kwargs)

    monkeypatch.setattr(builtins, "__import__", no_sb3)
    plan = runs.load_plan()  # book/runs.toml names sb3-sac runs
    sb3_runs = [run for run in plan.runs.values() if run.algo == "sb3-sac"]
    assert len(sb3_runs) >= 6  # chapter 5 and the findings (issue 33) name them
    with pytest.raises(ImportError, match=r"pip install -e '.\[bench\]'"):
        runs.ALGORITHMS["sb3-sac"](sb3_runs[0], SACConfig())
