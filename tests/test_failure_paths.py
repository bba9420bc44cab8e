"""Failure paths of the run queue and the CLI (issue 31, item 5): every checkpoint bad, a checkpoint torch refuses to
unpickle, bad command-line values, a damaged progress.json, a stop while a trainer is built or an evaluation runs,
and nan from the environment. Each ends in a clear line and a state the next run can carry on from."""
import csv
import json
import os
import signal
import subprocess
import sys
import textwrap
import time
from pathlib import Path

import gymnasium as gym
import numpy as np
import pytest
import torch

from softac.lab import runs
from softac.checkpoint import atomic_save, load_verified
from softac.cli import main

from cli_helpers import one_error_line

TINY = '{ hidden = [32, 32], random_steps = 150, batch_size = 64, buffer_size = 5000 }'
KEY = "tiny/Pendulum-v1_seed0"


def write_plan(folder: Path, env_id="Pendulum-v1", steps=300, eval_every=100, eval_episodes=2, checkpoint_every=100,
               seeds=(0,)) -> Path:
    plan = folder / "plan.toml"
    plan.write_text(textwrap.dedent(f"""\
        [defaults]
        eval_every = {eval_every}
        eval_episodes = {eval_episodes}
        checkpoint_every = {checkpoint_every}

        [[experiment]]
        name = "tiny"
        chapter = 4
        results = "tiny"
        envs = [{json.dumps(env_id)}]
        seeds = {list(seeds)}
        steps = {steps}
        config = {TINY}
        """))
    return plan


def rows_without_time(path: Path) -> list[dict]:
    return [{k: v for k, v in row.items() if k != "wall_time_s"} for row in csv.DictReader(path.open())]


def newest_agent(folder: Path) -> dict:
    return load_verified(sorted(folder.glob("ckpt-*.pt"))[-1])["trainer"]["agent"]


def same_agent(a: dict, b: dict) -> bool:
    return all(torch.equal(a[part][name], b[part][name]) for part in ("actor", "critic", "critic_target")
               for name in a[part]) and torch.equal(a["log_alpha"], b["log_alpha"])


def flip_a_byte(path: Path):
    data = bytearray(path.read_bytes())
    data[len(data) // 2] ^= 0xFF
    path.write_bytes(bytes(data))


# ---------------------------------------------------------------------------------------------- 1. every checkpoint bad
def test_every_checkpoint_bad_restarts_knowingly_and_sets_the_bad_files_aside(tmp_path, capfd):
    plan = runs.load_plan(write_plan(tmp_path), tmp_path / "results")
    run, root = plan.runs[KEY], tmp_path / "runs"
    runs.work_on(run, 300, runs.Stop(), plan.results_root, root)
    files = runs.RunFiles(run, root)
    bad = files.checkpoints()
    assert [p.name for p in bad] == ["ckpt-0000000300.pt", "ckpt-0000000200.pt"]
    for path in bad:
        flip_a_byte(path)
    capfd.readouterr()
    meta = runs.work_on(run, 150, runs.Stop(), plan.results_root, root)  # stopped before it catches up
    err = capfd.readouterr().err
    assert meta["steps_done"] == 150
    assert "using the previous one" not in err
    restart = [line for line in err.splitlines() if "step 0" in line]
    assert len(restart) == 1 and "set aside" in restart[0] and KEY in restart[0], err
    # the bad files renamed, not deleted; the restarted run's own checkpoints kept
    assert all(path.with_name(path.name + ".bad").exists() for path in bad)
    assert [p.name for p in files.checkpoints()] == ["ckpt-0000000150.pt", "ckpt-0000000100.pt"]
    assert json.loads((plan.results_root / f"{KEY}.json").read_text())["steps_done"] == 300  # never backwards


# ---------------------------------------------------------------------------------------------- 2. unpicklable
class NotPlainTensors:
    """An object torch.load(..., weights_only=True) refuses to build (it would have to run this class's code)."""


def test_a_checkpoint_torch_refuses_to_unpickle_falls_back_without_suggesting_weights_only_false(tmp_path, capfd):
    plan = runs.load_plan(write_plan(tmp_path), tmp_path / "results")
    run, root = plan.runs[KEY], tmp_path / "runs"
    runs.work_on(run, 300, runs.Stop(), plan.results_root, root)
    folder = runs.RunFiles(run, root).folder
    straight = newest_agent(folder)
    rows = rows_without_time(plan.results_root / f"{KEY}.csv")
    atomic_save({"trainer": NotPlainTensors()}, folder / "ckpt-0000000300.pt")  # its checksum is valid
    with pytest.raises(Exception, match="Unsupported global|weights_only"):
        torch.load(folder / "ckpt-0000000300.pt", weights_only=True)  # what torch itself says of it
    capfd.readouterr()
    meta = runs.work_on(run, 300, runs.Stop(), plan.results_root, root)
    err = capfd.readouterr().err
    assert meta["steps_done"] == 300 and meta["resumes"] == ["exact"]  # from the previous checkpoint, at 200
    warning = [line for line in err.splitlines() if "ckpt-0000000300.pt" in line]
    assert len(warning) == 1 and warning[0].startswith("softac: warning:"), err
    assert "weights_only=False" not in err and "weights_only" not in err.replace("weights_only=True", "")
    assert same_agent(newest_agent(folder), straight)
    assert rows_without_time(plan.results_root / f"{KEY}.csv") == rows


# ---------------------------------------------------------------------------------------------- 3. the CLI
QUICK = ["--steps", "60", "--random-steps", "30", "--eval-every", "60", "--eval-episodes", "1"]


@pytest.mark.parametrize("argv, says", [
    (["train", "--seed", "-1"], "--seed: must be at least 0, got -1"),
    (["train", "--seed", "18446744073709551616"], "--seed: must be below 4294967296"),
    (["train", "--seed", "4294967296"], "--seed: must be below 4294967296"),
    (["evaluate", "missing.pt", "--seed", "-1"], "--seed: must be at least 0"),
    (["train", "CartPole-v1", "--steps", "300", "--random-steps", "256"], "Discrete"),
    # 10**15 steps inside the random phase: today refused for that reason, not for its size
    (["train", "--steps", str(10**15), "--random-steps", str(10**15)], "--steps: at most 1,000,000,000"),
])
def test_a_bad_seed_steps_or_action_space_is_one_line_and_exit_2(argv, says, tmp_path, capsys):
    extra = [] if "--steps" in argv or argv[0] == "evaluate" else QUICK
    assert main(argv + extra + (["--out", str(tmp_path / "out")] if argv[0] == "train" else [])) == 2
    assert says in one_error_line(capsys)


def test_train_into_an_existing_file_is_one_line_and_exit_2(tmp_path, capsys):
    (tmp_path / "notes.txt").write_text("mine")
    for out in (tmp_path / "notes.txt", tmp_path / "notes.txt" / "run"):
        assert main(["train", *QUICK, "--out", str(out)]) == 2
        assert "notes.txt" in one_error_line(capsys)
    assert (tmp_path / "notes.txt").read_text() == "mine"


def test_the_largest_seed_numpy_and_torch_take_trains(tmp_path, capsys):
    assert main(["train", *QUICK, "--seed", str(2**32 - 1), "--out", str(tmp_path / "out")]) == 0


@pytest.mark.parametrize("hours", ["nan", "inf", "-inf", "1e300", "0"])
def test_runs_work_with_hours_that_are_not_a_time_is_one_line_and_exit_2(hours, tmp_path, capsys, monkeypatch):
    monkeypatch.setenv("SOFTAC_RUNS", str(tmp_path / "runs"))
    plan = write_plan(tmp_path)
    assert main(["runs", "work", "--hours", hours, "--plan", str(plan), "--results", str(tmp_path / "results")]) == 2
    assert "--hours" in one_error_line(capsys)
    assert not (tmp_path / "runs").exists()  # no worker started


# ---------------------------------------------------------------------------------------------- 4. progress.json
def test_a_damaged_progress_file_is_one_status_line_and_the_other_runs_still_show(tmp_path, capsys, monkeypatch):
    plan = runs.load_plan(write_plan(tmp_path, steps=100, seeds=(0, 1)), tmp_path / "results")
    root = tmp_path / "runs"
    for run in plan.runs.values():
        runs.work_on(run, 100, runs.Stop(), plan.results_root, root)
    progress = runs.RunFiles(plan.runs[KEY], root).folder / "progress.json"
    progress.write_text(progress.read_text()[:40])  # cut short, as by a crash before the data reached the disk
    monkeypatch.setenv("SOFTAC_RUNS", str(root))
    assert main(["runs", "status", "--plan", str(plan.path), "--results", str(plan.results_root)]) == 0
    out = capsys.readouterr()
    damaged = [line for line in out.out.splitlines() + out.err.splitlines() if "progress.json" in line]
    assert len(damaged) == 1 and KEY in damaged[0] and "damaged" in damaged[0], out
    other, = [line for line in out.out.splitlines() if "tiny/Pendulum-v1_seed1" in line]
    assert " finished " in other


def test_a_damaged_progress_file_is_rewritten_from_the_newest_good_checkpoint(tmp_path):
    plan_path = write_plan(tmp_path, steps=100)
    plan = runs.load_plan(plan_path, tmp_path / "results")
    root = tmp_path / "runs"
    runs.work_on(plan.runs[KEY], 100, runs.Stop(), plan.results_root, root)
    progress = runs.RunFiles(plan.runs[KEY], root).folder / "progress.json"
    whole = json.loads(progress.read_text())
    progress.write_text("{")
    assert runs.work(plan_path, jobs=1, results_root=plan.results_root, root=root) == 0
    assert json.loads(progress.read_text()) == whole


def test_progress_json_is_fsynced_before_its_rename_and_its_folder_after(tmp_path, monkeypatch):
    plan = runs.load_plan(write_plan(tmp_path, steps=100), tmp_path / "results")
    files = runs.RunFiles(plan.runs[KEY], tmp_path / "runs")
    events, fsync, replace = [], os.fsync, os.replace

    def recording_fsync(fd):
        events.append(("fsync", os.readlink(f"/proc/self/fd/{fd}")))
        return fsync(fd)

    def recording_replace(src, dst):
        events.append(("replace", str(dst)))
        return replace(src, dst)

    monkeypatch.setattr(os, "fsync", recording_fsync)
    monkeypatch.setattr(os, "replace", recording_replace)
    files.save({"step": torch.tensor(100)}, [], {"steps_done": 100})
    target = str(files.folder / "progress.json")
    renamed = events.index(("replace", target))
    assert any(kind == "fsync" and "progress" in path and path != target for kind, path in events[:renamed]), events
    assert ("fsync", str(files.folder)) in events[renamed + 1:], events


# ---------------------------------------------------------------------------------------------- 5. stops and deadlines
def test_a_stop_while_the_trainer_is_built_takes_no_step_and_writes_no_checkpoint(tmp_path, monkeypatch):
    plan = runs.load_plan(write_plan(tmp_path), tmp_path / "results")
    stop = runs.Stop()
    build = runs.ALGORITHMS["sac"]

    def built_then_signalled(run, config):  # Ctrl-C or the deadline arrives while the trainer is made
        trainer = build(run, config)
        stop.signalled = True
        return trainer

    monkeypatch.setitem(runs.ALGORITHMS, "sac", runs.Algorithm(built_then_signalled, build.config))
    meta = runs.work_on(plan.runs[KEY], 300, stop, plan.results_root, tmp_path / "runs")
    assert meta["steps_done"] == 0 and not meta["finished"]
    folder = runs.RunFiles(plan.runs[KEY], tmp_path / "runs").folder
    assert not list(folder.glob("ckpt-*")) and not (folder / "progress.json").exists()
    assert not (plan.results_root / f"{KEY}.json").exists()  # nothing done, nothing published


def test_a_stop_during_an_evaluation_ends_it_between_episodes_and_the_resume_evaluates_that_step_first(
        tmp_path, monkeypatch):
    import softac.train

    plan = runs.load_plan(write_plan(tmp_path, eval_episodes=3), tmp_path / "straight")
    run = plan.runs[KEY]
    torch.set_num_threads(1)
    runs.work_on(run, 300, runs.Stop(), plan.results_root, tmp_path / "runs_straight")

    stop, evaluate, episodes_at_200 = runs.Stop(), softac.train.evaluate, []

    def evaluate_and_signal(agent, env, episodes=10, seed=None, successes=None):
        returns = evaluate(agent, env, episodes, seed, successes)
        if seed is not None and seed - (run.seed + 10_000) - 200 in range(run.eval_episodes):
            episodes_at_200.append(episodes)
            stop.signalled = True  # during step 200's evaluation
        return returns

    monkeypatch.setattr(softac.train, "evaluate", evaluate_and_signal)
    meta = runs.work_on(run, 300, stop, tmp_path / "stopped", tmp_path / "runs_stopped")
    assert sum(episodes_at_200) < run.eval_episodes  # it did not finish the evaluation first
    assert meta["steps_done"] == 200
    monkeypatch.setattr(softac.train, "evaluate", evaluate)
    runs.work_on(run, 300, runs.Stop(), tmp_path / "stopped", tmp_path / "runs_stopped")
    assert rows_without_time(tmp_path / "stopped" / f"{KEY}.csv") == rows_without_time(
        tmp_path / "straight" / f"{KEY}.csv")
    assert same_agent(newest_agent(tmp_path / "runs_stopped" / KEY), newest_agent(tmp_path / "runs_straight" / KEY))


def test_a_worker_stopped_in_a_long_evaluation_exits_within_seconds(tmp_path):
    # each evaluation (every 100 steps) has 4,000 Pendulum episodes of 200 steps, 50-90 s on a 2-core AMD EPYC beside
    # other work (before the fix, with 2,000, the worker exited 17 s after the stop); the steps between two
    # evaluations take a fraction of a second
    plan_path = write_plan(tmp_path, steps=100_000, eval_every=100, eval_episodes=4_000, checkpoint_every=50_000)
    env = {**os.environ, "SOFTAC_RUNS": str(tmp_path / "runs"), "OMP_NUM_THREADS": "1"}
    worker = subprocess.Popen([sys.executable, "-m", "softac", "runs", "work", "--plan", str(plan_path), "--results",
                               str(tmp_path / "results")], env=env, stdout=subprocess.PIPE, stderr=subprocess.STDOUT,
                              text=True, start_new_session=True)
    folder = tmp_path / "runs" / KEY
    started = time.time()
    while not (folder / "lock").exists() and time.time() - started < 60:
        time.sleep(0.1)
    time.sleep(8.0)  # the trainer built and 100 steps taken: inside an evaluation
    os.killpg(worker.pid, signal.SIGTERM)
    stopped = time.time()
    output, _ = worker.communicate(timeout=180)
    exited = time.time()
    assert worker.returncode == 0, output
    assert exited - stopped < 10, f"exited {exited - stopped:.0f} s after the stop"
    checkpoint, = folder.glob("ckpt-*.pt")
    step = int(checkpoint.stem.split("-")[1])
    assert step % 100 == 0 and exited - checkpoint.stat().st_mtime < 5
    assert f"stopped at {step:,} steps" in output and "Traceback" not in output


# ---------------------------------------------------------------------------------------------- 6. nan
class NanAt(gym.Wrapper):
    """The observation of the environment's ``at``-th step (counted over all its episodes) is nan."""

    def __init__(self, env, at):
        super().__init__(env)
        self.at, self.t = at, 0

    def step(self, action):
        obs, reward, terminated, truncated, info = self.env.step(action)
        self.t += 1
        return (obs * np.nan if self.t == self.at else obs), reward, terminated, truncated, info


def register_nan_pendulum(name: str, at: int, instances: int = 1):
    """Pendulum whose first ``instances`` copies made return nan at step ``at`` (later ones, e.g. the evaluation's, never)."""
    made = []

    def make():
        made.append(1)
        return NanAt(gym.make("Pendulum-v1"), at if len(made) <= instances else -1)

    gym.register(name, make)


@pytest.mark.parametrize("eval_every, evaluated", [(100, [100, 200]), (1000, [])])
def test_nan_from_the_environment_saves_the_whole_training_state_and_the_evaluations_so_far(
        tmp_path, eval_every, evaluated):
    from softac.sac import SACConfig
    from softac.train import NonFiniteError, Trainer, train

    env_id = f"SoftacTest/NanPendulum{eval_every}-v0"
    register_nan_pendulum(env_id, at=250)
    config = SACConfig(hidden=(16, 16), batch_size=32, random_steps=100)
    with pytest.raises(NonFiniteError, match="step 250") as err:
        train(env_id, steps=400, out=tmp_path, config=config, eval_every=eval_every, eval_episodes=1, progress=False)
    assert "trainer_before_error.pt" in str(err.value)
    assert [int(row["step"]) for row in csv.DictReader((tmp_path / "eval.csv").open())] == evaluated
    state = load_verified(tmp_path / "trainer_before_error.pt")
    assert {"agent", "buffer", "step_count", "episode_returns", "torch_rng"} <= set(state)
    assert {"actor_optimizer", "critic_optimizer"} <= set(state["agent"])
    resumed = Trainer("Pendulum-v1", config=config, capacity=400)
    resumed.load(tmp_path / "trainer_before_error.pt")
    assert resumed.step_count == 249 and len(resumed.buffer) == 249  # step 250's transition was never stored
    assert not resumed.exact_resume  # the environment's state gave nan: a fresh episode instead
    for _ in range(10):
        resumed.step()


def test_a_queue_run_whose_environment_returns_nan_keeps_its_state_at_the_last_good_step(tmp_path):
    from softac.train import NonFiniteError

    env_id = "SoftacTest/NanPendulumQueue-v0"
    register_nan_pendulum(env_id, at=250)
    plan = runs.load_plan(write_plan(tmp_path, env_id=env_id, steps=400), tmp_path / "results")
    key, root = f"tiny/{env_id}_seed0", tmp_path / "runs"
    with pytest.raises(NonFiniteError, match="step 250"):
        runs.work_on(plan.runs[key], 400, runs.Stop(), plan.results_root, root)
    files = runs.RunFiles(plan.runs[key], root)
    assert files.checkpoints()[0].name == "ckpt-0000000249.pt"
    published = json.loads((plan.results_root / f"{key}.json").read_text())
    assert published["steps_done"] == 249
    assert [int(row["step"]) for row in csv.DictReader((plan.results_root / f"{key}.csv").open())] == [100, 200]
    meta = runs.work_on(plan.runs[key], 400, runs.Stop(), plan.results_root, root)  # the environment is well again
    assert meta["finished"] and meta["resumes"] == ["approximate"]
