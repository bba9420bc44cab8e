"""The run queue: a run stopped anywhere and resumed in a new process is bit-identical to one that never
stopped; kills at random moments lose nothing that was checkpointed; bad plans and bad files are clear errors."""
import csv
import io
import json
import os
import random
import signal
import subprocess
import sys
import textwrap
import time
from pathlib import Path

import pytest
import torch

from softac.lab import runs
from softac.checkpoint import CorruptCheckpointError, atomic_save, latest_good, load_verified

TINY = '{ hidden = [32, 32], random_steps = 150, batch_size = 64, buffer_size = 5000 }'


def write_plan(folder: Path, envs=("Pendulum-v1",), steps=600, eval_every=100, checkpoint_every=100, seeds=(0,),
               extra="") -> Path:
    plan = folder / "plan.toml"
    plan.write_text(textwrap.dedent(f"""\
        [defaults]
        eval_every = {eval_every}
        eval_episodes = 2
        checkpoint_every = {checkpoint_every}

        [[experiment]]
        name = "tiny"
        chapter = 4
        results = "tiny"
        envs = {json.dumps(list(envs))}
        seeds = {list(seeds)}
        steps = {steps}
        config = {TINY}
        """) + extra)
    return plan


def cpu_seconds_of_group(pgid: int) -> float:
    """The CPU seconds (user + system) the processes of process group ``pgid`` have used so far (Linux /proc)."""
    total, tick = 0.0, os.sysconf("SC_CLK_TCK")
    for stat in Path("/proc").glob("[0-9]*/stat"):
        try:
            fields = stat.read_text().rsplit(")", 1)[1].split()
        except OSError:  # the process ended meanwhile
            continue
        if int(fields[2]) == pgid:  # fields after the command: state, ppid, pgrp, ..., utime (12), stime (13)
            total += (int(fields[11]) + int(fields[12])) / tick
    return total


def wait_for_work(pgid: int, cpu_seconds: float, timeout: float = 120.0):
    """Wait until the worker's process group has used ``cpu_seconds`` more CPU: well into a run by work done, not
    by the clock, so that a busy machine (the worker given a fraction of a core) cannot stop it before its first
    step, nor a fast one carry it past a checkpoint. Tiny Pendulum runs take a few ms a step on any CPU, so 3 s of
    CPU is hundreds of steps and never 50,000."""
    start, started = cpu_seconds_of_group(pgid), time.time()
    while cpu_seconds_of_group(pgid) - start < cpu_seconds and time.time() - started < timeout:
        time.sleep(0.1)


def rows_without_time(path: Path) -> list[dict]:
    return [{k: v for k, v in row.items() if k != "wall_time_s"} for row in csv.DictReader(path.open())]


def final_weights(root: Path, key: str) -> dict:
    newest = sorted((root / key).glob("ckpt-*.pt"))[-1]
    return load_verified(newest)["trainer"]["agent"]


def same_weights(a: dict, b: dict) -> bool:
    return all(torch.equal(a[part][name], b[part][name]) for part in ("actor", "critic", "critic_target")
               for name in a[part]) and torch.equal(a["log_alpha"], b["log_alpha"])


def run_in_new_process(plan: Path, results: Path, root: Path, key: str, target: int):
    code = textwrap.dedent(f"""
        import torch; torch.set_num_threads(1)
        from pathlib import Path
        from softac.lab import runs
        plan = runs.load_plan({str(plan)!r}, {str(results)!r})
        runs.work_on(plan.runs[{key!r}], {target}, runs.Stop(), plan.results_root, Path({str(root)!r}))
    """)
    env = {**os.environ, "OMP_NUM_THREADS": "1"}
    subprocess.run([sys.executable, "-c", code], check=True, env=env, capture_output=True)


@pytest.mark.parametrize("env_id", ["Pendulum-v1", "Hopper-v5"])
def test_stopped_twice_and_resumed_in_new_processes_is_bit_identical(tmp_path, env_id):
    plan_path = write_plan(tmp_path, envs=[env_id], steps=600, eval_every=100, checkpoint_every=1000)
    key = f"tiny/{env_id}_seed0"
    plan = runs.load_plan(plan_path, tmp_path / "straight")
    torch.set_num_threads(1)
    runs.work_on(plan.runs[key], 600, runs.Stop(), plan.results_root, tmp_path / "runs_straight")
    # stopped at step 90 (inside the random phase, mid-episode) and at 437 (learning, mid-episode: Pendulum's
    # episodes are 200 steps), each leg in a fresh process that knows only the checkpoint folder
    for target in (90, 437, 600):
        run_in_new_process(plan_path, tmp_path / "stopped", tmp_path / "runs_stopped", key, target)
    resumed_meta = json.loads((tmp_path / "stopped" / f"{key}.json").read_text())
    assert resumed_meta["resumes"] == ["exact", "exact"] and resumed_meta["resume"] == "exact"
    straight = rows_without_time(tmp_path / "straight" / f"{key}.csv")
    assert len(straight) == 6 and straight == rows_without_time(tmp_path / "stopped" / f"{key}.csv")
    assert same_weights(final_weights(tmp_path / "runs_straight", key), final_weights(tmp_path / "runs_stopped", key))


def test_a_resume_without_the_environment_state_differs_so_the_identity_test_can_fail(tmp_path, monkeypatch):
    plan_path = write_plan(tmp_path, envs=["Pendulum-v1"], steps=400, eval_every=100, checkpoint_every=1000)
    key = "tiny/Pendulum-v1_seed0"
    plan = runs.load_plan(plan_path, tmp_path / "a")
    runs.work_on(plan.runs[key], 400, runs.Stop(), tmp_path / "a", tmp_path / "ra")
    monkeypatch.setattr("softac.train.capture_env", lambda env: None)  # as for an env whose state is unknown
    runs.work_on(plan.runs[key], 250, runs.Stop(), tmp_path / "b", tmp_path / "rb")
    runs.work_on(plan.runs[key], 400, runs.Stop(), tmp_path / "b", tmp_path / "rb")
    meta = json.loads((tmp_path / "b" / f"{key}.json").read_text())
    assert meta["resume"].startswith("approximate")
    assert not same_weights(final_weights(tmp_path / "ra", key), final_weights(tmp_path / "rb", key))


def test_kill_9_at_random_moments_loses_at_most_one_interval_and_the_run_still_matches(tmp_path):
    steps, interval = 1500, 50
    plan_path = write_plan(tmp_path, steps=steps, eval_every=100, checkpoint_every=interval)
    key = "tiny/Pendulum-v1_seed0"
    plan = runs.load_plan(plan_path, tmp_path / "straight")
    torch.set_num_threads(1)
    runs.work_on(plan.runs[key], steps, runs.Stop(), plan.results_root, tmp_path / "runs_straight")

    env = {**os.environ, "SOFTAC_RUNS": str(tmp_path / "runs_killed"), "OMP_NUM_THREADS": "1"}
    command = [sys.executable, "-m", "softac", "runs", "work", "--plan", str(plan_path), "--results",
               str(tmp_path / "killed")]
    folder = tmp_path / "runs_killed" / key
    rng, last_done = random.Random(0), 0
    for _ in range(3):
        worker = subprocess.Popen(command, env=env, stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL,
                                  start_new_session=True)
        progress, started = folder / "progress.json", time.time()

        def steps_done() -> int:
            try:
                return json.loads(progress.read_text())["steps_done"]
            except (FileNotFoundError, json.JSONDecodeError):
                return 0

        # Kill by progress, not by the clock, so a fast machine cannot finish the run between kills: wait for
        # this worker's own checkpoints 2-4 intervals on, then a random fraction of one interval's time more.
        first_seen, target = None, max(steps_done(), last_done) + interval * rng.randint(2, 4)
        while steps_done() < target and time.time() - started < 120:
            if first_seen is None and steps_done() > last_done:
                first_seen = time.time()
            time.sleep(0.01)
        per_interval = (time.time() - (first_seen or started)) / 2
        time.sleep(rng.uniform(0.0, per_interval))
        os.killpg(worker.pid, signal.SIGKILL)  # the queue's main process and its worker, mid-step or mid-write
        worker.wait()
        found = latest_good(sorted(folder.glob("ckpt-*.pt"), reverse=True))
        if found is None:
            continue
        done = json.loads(found[1]["meta"])["steps_done"]
        assert done % interval == 0 and done >= last_done  # never behind the previous kill's checkpoint
        last_done = done
    assert 0 < last_done < steps, "the kills should have landed in the middle of the run"
    subprocess.run(command, env=env, check=True, capture_output=True)
    assert rows_without_time(tmp_path / "straight" / f"{key}.csv") == rows_without_time(tmp_path / "killed" / f"{key}.csv")
    assert same_weights(final_weights(tmp_path / "runs_straight", key), final_weights(tmp_path / "runs_killed", key))


def test_a_corrupted_checkpoint_is_detected_and_the_previous_one_is_used(tmp_path, capfd):
    first, second = tmp_path / "ckpt-0000000100.pt", tmp_path / "ckpt-0000000200.pt"
    atomic_save({"step": torch.tensor(100)}, first)
    atomic_save({"step": torch.tensor(200)}, second)
    data = second.read_bytes()
    second.write_bytes(data[: len(data) // 2])  # truncated, as by a full disk
    with pytest.raises(CorruptCheckpointError, match="checksum mismatch"):
        load_verified(second)
    path, state = latest_good([second, first])
    assert path == first and int(state["step"]) == 100
    warning = [line for line in capfd.readouterr().err.splitlines() if "bad checkpoint" in line]
    assert len(warning) == 1 and str(second) in warning[0]
    # a checkpoint whose checksum was never written (killed between the two renames) is not trusted either
    second.with_name(second.name + ".sha256").unlink()
    with pytest.raises(CorruptCheckpointError, match="no checksum"):
        load_verified(second)


@pytest.mark.parametrize("line, expected", [
    ('algo = "ppo3"', "unknown algorithm 'ppo3'"),
    ('envs = ["Pendulum-v9"]', "unknown environment 'Pendulum-v9'"),
    ('config = { learning_rate = 0.1 }', "unknown SACConfig fields: ['learning_rate']"),
    ('colour = "red"', "unknown key 'colour'"),
    ('steps = -5', "steps must be a positive integer"),
    # each of these loaded before, then failed in a worker (or escaped book/results): caught at load time
    ('algo = "sb3-sac"\nexport_actor = true', "a 'sb3-sac' actor cannot be exported"),
    ('seeds = 3', "seeds must be a non-empty list"),
    ('results = "../outside"', "results must be a folder name"),
    ('chapter = "five"', "chapter must be a non-negative integer"),
    ('steps = true', "steps must be a positive integer"),
])
def test_a_bad_plan_is_a_clear_error_naming_the_line(tmp_path, line, expected):
    key = line.split("=")[0].strip()
    second = ["[[experiment]]", 'name = "second"', "chapter = 5", 'results = "x"', 'envs = ["Pendulum-v1"]',
              "seeds = [0]", "steps = 100"]
    second = [entry for entry in second if not entry.startswith(f"{key} =")] + [line]
    text = write_plan(tmp_path).read_text() + "\n" + "\n".join(second) + "\n"
    (tmp_path / "bad.toml").write_text(text)
    with pytest.raises(runs.PlanError) as err:
        runs.load_plan(tmp_path / "bad.toml")
    assert expected in str(err.value) and f"line {len(text.splitlines())}:" in str(err.value)


def test_one_run_defined_two_ways_is_an_error(tmp_path):
    extra = ('\n[[experiment]]\nname = "again"\nchapter = 5\nresults = "tiny"\nenvs = ["Pendulum-v1"]\n'
             'seeds = [0]\nsteps = 900\nconfig = { hidden = [64, 64] }\n')
    with pytest.raises(runs.PlanError, match="defined differently"):
        runs.load_plan(write_plan(tmp_path, extra=extra))


def test_experiments_needing_one_run_at_two_lengths_share_it(tmp_path):
    extra = ('\n[[experiment]]\nname = "longer"\nchapter = 5\nresults = "tiny"\nenvs = ["Pendulum-v1"]\n'
             f'seeds = [0]\nsteps = 900\npriority = 3\nconfig = {TINY}\n')
    plan = runs.load_plan(write_plan(tmp_path, extra=extra))
    assert len(plan.runs) == 1 and plan.runs["tiny/Pendulum-v1_seed0"].steps == 900
    assert [(i.experiment, i.steps) for i in plan.items] == [("tiny", 600), ("longer", 900)]


def test_two_workers_never_hold_the_same_run(tmp_path):
    plan = runs.load_plan(write_plan(tmp_path))
    run = plan.runs["tiny/Pendulum-v1_seed0"]
    first = runs.RunFiles(run, tmp_path / "runs").lock()
    assert first is not None and runs.RunFiles(run, tmp_path / "runs").lock() is None
    first.close()
    holder = subprocess.Popen([sys.executable, "-c", textwrap.dedent(f"""
        import fcntl, time
        f = open({str(tmp_path / 'runs' / 'tiny' / 'Pendulum-v1_seed0' / 'lock')!r}, 'a+')
        fcntl.flock(f, fcntl.LOCK_EX); print('locked', flush=True); time.sleep(60)""")], stdout=subprocess.PIPE, text=True)
    assert holder.stdout.readline().strip() == "locked"
    assert runs.RunFiles(run, tmp_path / "runs").lock() is None
    holder.kill()  # a killed worker leaves no stale lock behind
    holder.wait()
    assert runs.RunFiles(run, tmp_path / "runs").lock() is not None


def test_two_jobs_share_the_queue_and_finish_every_run(tmp_path):
    plan_path = write_plan(tmp_path, steps=300, seeds=(0, 1, 2))
    assert runs.work(plan_path, jobs=2, results_root=tmp_path / "results", root=tmp_path / "runs") == 0
    metas = [json.loads((tmp_path / "results" / "tiny" / f"Pendulum-v1_seed{s}.json").read_text()) for s in range(3)]
    assert all(m["finished"] and m["steps_done"] == 300 and m["threads"] == 1 for m in metas)
    import mujoco  # the physics' version, without which a chaotic robot's evaluation cannot be replayed

    assert all(m["mujoco"] == mujoco.__version__ for m in metas)
    status = runs.status_table(runs.load_plan(plan_path, tmp_path / "results"), tmp_path / "runs")
    rows = [line for line in status.splitlines() if line.startswith("tiny ")]
    assert len(rows) == 3 and all(" finished " in row for row in rows)
    assert "chapter 4: 3 of 3 runs finished" in status


def test_a_deadline_stops_the_worker_with_a_checkpoint(tmp_path):
    plan_path = write_plan(tmp_path, steps=100_000, checkpoint_every=100_000)
    plan = runs.load_plan(plan_path, tmp_path / "results")
    meta = runs.work_on(plan.runs["tiny/Pendulum-v1_seed0"], 100_000, runs.Stop(time.time() + 10),
                        plan.results_root, tmp_path / "runs")
    assert 0 < meta["steps_done"] < 100_000 and not meta["finished"]
    progress = runs.run_progress(plan.runs["tiny/Pendulum-v1_seed0"], plan.results_root, tmp_path / "runs")
    assert progress["checkpoint"] and progress["steps_done"] == meta["steps_done"]


def test_a_result_measured_before_the_queue_is_kept_until_a_restarted_run_catches_up(tmp_path):
    plan = runs.load_plan(write_plan(tmp_path, steps=300), tmp_path / "results")
    run = plan.runs["tiny/Pendulum-v1_seed0"]
    legacy = {"steps_done": 200, "finished": True}
    (tmp_path / "results" / "tiny").mkdir(parents=True)
    (tmp_path / "results" / "tiny" / "Pendulum-v1_seed0.json").write_text(json.dumps(legacy))
    rows = [{"step": 100, "return_mean": 1, "return_std": 0, "return_min": 1, "return_max": 1, "wall_time_s": 1}]
    assert not runs.publish(run, rows, {"steps_done": 100, "run_uid": "new"}, plan.results_root)
    assert json.loads((tmp_path / "results" / "tiny" / "Pendulum-v1_seed0.json").read_text()) == legacy
    assert runs.publish(run, rows * 3, {"steps_done": 300, "run_uid": "new"}, plan.results_root)


def test_a_longer_target_continues_from_the_shorter_runs_buffer_exactly():
    from softac.buffer import ReplayBuffer

    small, large = ReplayBuffer(2, 1, 5), ReplayBuffer(2, 1, 8)
    for i in range(5):
        small.add([i, i], [0.5], 1.0, [i + 1, i + 1], False, False)
    large.load_state_dict(small.state_dict())
    assert len(large) == 5 and large.position == 5 and torch.equal(large.storage[:5], small.storage)
    small.add([9, 9], [0.5], 1.0, [9, 9], False, False)  # now it has overwritten a row: no longer continuable
    with pytest.raises(ValueError, match="does not fit"):
        ReplayBuffer(2, 1, 8).load_state_dict(small.state_dict())


@pytest.mark.parametrize("hours, until, expected", [(2.0, None, 7200.0), (None, "13:30", 3.5 * 3600),
                                                    (None, "09:00", 23 * 3600)])
def test_deadlines_from_hours_or_clock_time(hours, until, expected):
    now = time.mktime((2026, 12, 13, 10, 0, 0, 0, 0, -1))
    assert runs.parse_deadline(hours, until, now) - now == pytest.approx(expected)


def test_a_restarted_run_behind_its_published_results_counts_the_published_steps(tmp_path):
    plan = runs.load_plan(write_plan(tmp_path, steps=600), tmp_path / "results")
    run = plan.runs["tiny/Pendulum-v1_seed0"]
    (tmp_path / "results" / "tiny").mkdir(parents=True)
    (tmp_path / "results" / "tiny" / "Pendulum-v1_seed0.json").write_text(json.dumps(
        {"steps_done": 600, "finished": True, "wall_time_s": 6.0, "cpu_time_s": 6.0}))
    folder = tmp_path / "runs" / "tiny" / "Pendulum-v1_seed0"
    folder.mkdir(parents=True)
    (folder / "progress.json").write_text(json.dumps({"steps_done": 300, "wall_time_s": 3.0, "cpu_time_s": 3.0}))
    progress = runs.run_progress(run, plan.results_root, tmp_path / "runs")
    assert progress["steps_done"] == 600 and progress["checkpoint"]  # published 600, the restart's checkpoint at 300
    (folder / "progress.json").write_text(json.dumps({"steps_done": 900, "wall_time_s": 9.0, "cpu_time_s": 9.0}))
    assert runs.run_progress(run, plan.results_root, tmp_path / "runs")["steps_done"] == 900  # caught up: its own


def test_status_prices_a_run_whose_checkpoint_is_behind_its_published_results_from_the_checkpoint(tmp_path):
    # published at 600 steps by another machine; this machine's checkpoint (a restart) is at 300 of 1,000
    plan = runs.load_plan(write_plan(tmp_path, steps=1000), tmp_path / "results")
    (tmp_path / "results" / "tiny").mkdir(parents=True)
    (tmp_path / "results" / "tiny" / "Pendulum-v1_seed0.json").write_text(json.dumps(
        {"steps_done": 600, "finished": False, "wall_time_s": 60.0, "cpu_time_s": 60.0,
         "learning_steps_per_cpu_s": 10.0}))
    folder = tmp_path / "runs" / "tiny" / "Pendulum-v1_seed0"
    folder.mkdir(parents=True)
    (folder / "progress.json").write_text(json.dumps({"steps_done": 300, "wall_time_s": 30.0, "cpu_time_s": 30.0,
                                                      "learning_steps_per_cpu_s": 10.0}))
    line = runs.status_table(plan, tmp_path / "runs").splitlines()[2]
    assert "600 /" in line and " restart " in line and "partial" not in line
    assert line.split()[-1] == f"{700 / 10 / 3600:.2f}"  # 700 steps left from the checkpoint, not 400 from 600


def test_the_books_plan_lists_every_run_the_chapters_cite():
    plan = runs.load_plan()
    ch5 = {item.run.key for item in plan.items if item.chapter == 5}
    for env_id in ("HalfCheetah-v5", "Hopper-v5", "Walker2d-v5", "Ant-v5"):
        assert {f"mujoco/{env_id}_seed{s}" for s in range(3)} <= ch5
    # the runs measured before the queue existed appear as done or partial, not as to do
    progress = {key: runs.run_progress(run) for key, run in plan.runs.items()}
    for key in ("mujoco/HalfCheetah-v5_seed0", "mujoco/HalfCheetah-v5_seed1", "mujoco/Hopper-v5_seed0",
                "mujoco/Hopper-v5_seed1"):
        assert progress[key]["steps_done"] >= 100_000


def test_ray_backend_runs_the_same_queue(tmp_path):
    ray = pytest.importorskip("ray", reason="the Ray backend needs the [scale] extra (pip install -e '.[scale]')")
    plan_path = write_plan(tmp_path, steps=300, seeds=(0, 1))
    plan = runs.load_plan(plan_path, tmp_path / "local")
    for seed in (0, 1):
        runs.work_on(plan.runs[f"tiny/Pendulum-v1_seed{seed}"], 300, runs.Stop(), plan.results_root, tmp_path / "rl")
    ray.init(num_cpus=2, include_dashboard=False, log_to_driver=False)
    try:
        outcomes = runs.work_ray(None, plan_path, results_root=tmp_path / "ray", root=tmp_path / "rr")
    finally:
        ray.shutdown()
    assert sorted(m["run"] for m in outcomes) == ["tiny/Pendulum-v1_seed0", "tiny/Pendulum-v1_seed1"]
    for seed in (0, 1):
        name = f"tiny/Pendulum-v1_seed{seed}.csv"
        assert rows_without_time(tmp_path / "ray" / name) == rows_without_time(tmp_path / "local" / name)


def test_a_saved_buffer_holds_only_its_filled_rows(tmp_path):
    from softac.buffer import ReplayBuffer

    buffer = ReplayBuffer(17, 6, 100_000)
    for _ in range(10):
        buffer.add([0.0] * 17, [0.0] * 6, 0.0, [0.0] * 17, False, False)
    storage = buffer.state_dict()["storage"]
    assert storage.untyped_storage().nbytes() == 10 * (2 * 17 + 6 + 3) * 4  # not the 100k empty rows behind it
    atomic_save(buffer.state_dict(), tmp_path / "b.pt")
    assert (tmp_path / "b.pt").stat().st_size < 20_000


def test_ctrl_c_checkpoints_where_it_stopped_and_exits(tmp_path):
    plan_path = write_plan(tmp_path, steps=100_000, checkpoint_every=50_000)
    env = {**os.environ, "SOFTAC_RUNS": str(tmp_path / "runs"), "OMP_NUM_THREADS": "1"}
    worker = subprocess.Popen([sys.executable, "-m", "softac", "runs", "work", "--plan", str(plan_path), "--results",
                               str(tmp_path / "results")], env=env, stdout=subprocess.PIPE, stderr=subprocess.STDOUT,
                              text=True, start_new_session=True)
    folder = tmp_path / "runs" / "tiny" / "Pendulum-v1_seed0"
    started = time.time()
    while not (folder / "lock").exists() and time.time() - started < 60:
        time.sleep(0.1)
    wait_for_work(worker.pid, 3.0)  # well into the run, far from its first scheduled checkpoint (50k steps)
    os.killpg(worker.pid, signal.SIGINT)  # what Ctrl-C sends to the terminal's process group
    output, _ = worker.communicate(timeout=60)
    assert worker.returncode == 0, output
    meta = json.loads((tmp_path / "results" / "tiny" / "Pendulum-v1_seed0.json").read_text())
    assert 0 < meta["steps_done"] < 50_000 and not meta["finished"]  # saved at the stop, not at an interval
    assert "stopped at" in output and "Traceback" not in output


def test_a_finished_short_run_does_not_jump_the_queue_for_its_longer_experiment(tmp_path):
    extra = ('\n[[experiment]]\nname = "longer"\nchapter = 5\nresults = "tiny"\nenvs = ["Pendulum-v1"]\n'
             f'seeds = [0]\nsteps = 900\npriority = 3\nconfig = {TINY}\n'
             '\n[[experiment]]\nname = "other"\nchapter = 5\nresults = "tiny"\nenvs = ["Pendulum-v1"]\n'
             f'seeds = [7]\nsteps = 600\npriority = 2\nconfig = {TINY}\n')
    plan = runs.load_plan(write_plan(tmp_path, extra=extra), tmp_path / "results")
    at = lambda done: {key: {"steps_done": done if key.endswith("seed0") else 0, "checkpoint": key.endswith("seed0")}
                       for key in plan.runs}
    assert [i.experiment for i in runs._order(plan, at(600))] == ["other", "longer"]  # priority decides
    assert [i.experiment for i in runs._order(plan, at(700))] == ["longer", "other"]  # partly done goes first


def test_a_bad_plan_line_is_found_below_a_commented_experiment_header(tmp_path):
    text = write_plan(tmp_path).read_text() + '\n[[experiment]]  # the second\nname = "second"\nchapter = 5\n' \
        'results = "x"\nenvs = ["Pendulum-v1"]\nseeds = [0]\nsteps = 100\nalgo = "ppo3"\n'
    (tmp_path / "bad.toml").write_text(text)
    with pytest.raises(runs.PlanError, match=f"line {len(text.splitlines())}: unknown algorithm"):
        runs.load_plan(tmp_path / "bad.toml")


def test_published_results_never_step_back_to_an_older_checkpoint_of_the_same_run(tmp_path):
    plan = runs.load_plan(write_plan(tmp_path, steps=300), tmp_path / "results")
    run = plan.runs["tiny/Pendulum-v1_seed0"]
    row = lambda step: {"step": step, "return_mean": step, "return_std": 0, "return_min": 0, "return_max": 0,
                        "wall_time_s": 1, "alpha": 0.1}
    assert runs.publish(run, [row(100), row(200), row(300)], {"steps_done": 300, "run_uid": "a"}, plan.results_root)
    # e.g. a Ray driver publishing what its task returned, after a later worker carried the run further
    assert not runs.publish(run, [row(100)], {"steps_done": 100, "run_uid": "a"}, plan.results_root)
    assert [r["step"] for r in csv.DictReader((tmp_path / "results" / f"{run.key}.csv").open())] == ["100", "200", "300"]
    assert not list((tmp_path / "results" / "tiny").glob(".*tmp*"))  # written whole, through a renamed file


def test_a_run_killed_between_its_checkpoint_and_its_publish_is_published_by_the_next_work(tmp_path):
    plan_path = write_plan(tmp_path, steps=300, extra="export_actor = true\n")
    plan = runs.load_plan(plan_path, tmp_path / "results")
    key = "tiny/Pendulum-v1_seed0"
    runs.work_on(plan.runs[key], 300, runs.Stop(), plan.results_root, tmp_path / "runs")
    published = {name: (tmp_path / "results" / f"{key}{name}").read_bytes() for name in (".csv", ".json", "_actor.pt")}
    for name in published:  # as if the worker died after its final checkpoint, before publishing
        (tmp_path / "results" / f"{key}{name}").unlink()
    assert runs.work(plan_path, jobs=1, results_root=tmp_path / "results", root=tmp_path / "runs") == 0
    assert (tmp_path / "results" / f"{key}.csv").read_bytes() == published[".csv"]
    assert json.loads((tmp_path / "results" / f"{key}.json").read_text())["finished"]
    actor = torch.load(tmp_path / "results" / f"{key}_actor.pt", weights_only=True)
    expected = torch.load(io.BytesIO(published["_actor.pt"]), weights_only=True)
    assert all(torch.equal(actor["actor"][k], expected["actor"][k]) for k in expected["actor"])


def test_a_resume_that_takes_no_step_leaves_its_checkpoint_untouched(tmp_path):
    plan = runs.load_plan(write_plan(tmp_path, steps=250), tmp_path / "results")
    run = plan.runs["tiny/Pendulum-v1_seed0"]
    runs.work_on(run, 250, runs.Stop(), plan.results_root, tmp_path / "runs")
    newest = runs.RunFiles(run, tmp_path / "runs").checkpoints()[0]
    before = newest.stat().st_ino, newest.with_name(newest.name + ".sha256").stat().st_ino
    stopped = runs.Stop()
    stopped.signalled = True  # e.g. Ctrl-C as the worker starts: a rewrite in place could be cut between renames
    for target, stop in ((250, runs.Stop()), (600, stopped)):
        meta = runs.work_on(run, target, stop, plan.results_root, tmp_path / "runs")
        assert meta["steps_done"] == 250
        assert (newest.stat().st_ino, newest.with_name(newest.name + ".sha256").stat().st_ino) == before


def test_a_bad_newer_checkpoint_is_set_aside_so_pruning_keeps_two_good_ones(tmp_path, capfd):
    plan = runs.load_plan(write_plan(tmp_path), tmp_path / "results")
    files = runs.RunFiles(plan.runs["tiny/Pendulum-v1_seed0"], tmp_path / "runs")
    for step in (100, 200):
        files.save({"step": torch.tensor(step)}, [], {"steps_done": step})
    unfinished = files.folder / "ckpt-0000000300.pt"  # killed between its rename and its checksum's
    unfinished.write_bytes((files.folder / "ckpt-0000000200.pt").read_bytes())
    trainer_state, _, meta = files.load()
    assert meta["steps_done"] == 200 and (files.folder / "ckpt-0000000300.pt.bad").exists()
    files.save({"step": torch.tensor(250)}, [], {"steps_done": 250})
    assert [p.name for p in files.checkpoints()] == ["ckpt-0000000250.pt", "ckpt-0000000200.pt"]
    capfd.readouterr()
    files.load()
    assert "bad checkpoint" not in capfd.readouterr().err  # warned once, not at every later load


def test_status_shows_each_experiments_last_evaluation_within_its_own_steps(tmp_path):
    extra = ('\n[[experiment]]\nname = "longer"\nchapter = 5\nresults = "tiny"\nenvs = ["Pendulum-v1"]\n'
             f'seeds = [0]\nsteps = 900\nconfig = {TINY}\n')
    plan = runs.load_plan(write_plan(tmp_path, steps=600, extra=extra), tmp_path / "results")
    run = plan.runs["tiny/Pendulum-v1_seed0"]
    rows = [{"step": s, "return_mean": -s, "return_std": 0, "return_min": 0, "return_max": 0, "wall_time_s": 1,
             "alpha": 0.1} for s in range(100, 901, 100)]
    runs.publish(run, rows, {"steps_done": 900, "run_uid": "a", "finished": True, "cpu_time_s": 90.0},
                 plan.results_root)
    lines = runs.status_table(plan, tmp_path / "runs").splitlines()
    short, = [line for line in lines if line.startswith("tiny ")]
    longer, = [line for line in lines if line.startswith("longer ")]
    assert " -600 " in short and " -900 " not in short and " -900 " in longer


def test_work_reports_failure_when_a_run_fails(tmp_path):
    plan_path = write_plan(tmp_path, steps=300)
    plan = runs.load_plan(plan_path, tmp_path / "results")
    runs.work_on(plan.runs["tiny/Pendulum-v1_seed0"], 100, runs.Stop(), plan.results_root, tmp_path / "runs")
    changed = tmp_path / "changed"
    changed.mkdir()
    changed_plan = write_plan(changed, steps=300).read_text().replace("eval_episodes = 2", "eval_episodes = 3")
    (changed / "plan.toml").write_text(changed_plan)  # its checkpoint was made by another definition: the run fails
    assert runs.work(changed / "plan.toml", jobs=1, results_root=tmp_path / "results", root=tmp_path / "runs") == 1


def test_a_buffer_that_never_wrapped_fits_a_smaller_one_that_holds_its_rows():
    from softac.buffer import ReplayBuffer

    # a plan whose longest experiment shrank (300k -> 200k): a 150k-step checkpoint made with room for 300k
    saved, smaller = ReplayBuffer(2, 1, 8), ReplayBuffer(2, 1, 6)
    for i in range(5):
        saved.add([i, i], [0.5], 1.0, [i + 1, i + 1], False, False)
    smaller.load_state_dict(saved.state_dict())
    assert len(smaller) == 5 and smaller.position == 5 and torch.equal(smaller.storage[:5], saved.storage[:5])
    with pytest.raises(ValueError, match="does not fit"):
        ReplayBuffer(2, 1, 4).load_state_dict(saved.state_dict())  # five rows do not fit in four


def test_an_environment_with_a_state_array_outside_classic_control_is_not_claimed_exact():
    import gymnasium as gym
    import numpy as np

    from softac.checkpoint import capture_env

    class HiddenCounter(gym.Env):  # its future depends on `ticks`, which no `state` array shows
        observation_space = gym.spaces.Box(-1.0, 1.0, (1,))
        action_space = gym.spaces.Box(-1.0, 1.0, (1,))

        def reset(self, seed=None, options=None):
            super().reset(seed=seed)
            self.state, self.ticks = np.zeros(1), 0
            return self.state.astype(np.float32), {}

    env = HiddenCounter()
    env.reset(seed=0)
    assert capture_env(env) is None
    pendulum = gym.make("Pendulum-v1")
    pendulum.reset(seed=0)
    assert capture_env(pendulum) is not None and "state" in capture_env(pendulum)


def test_a_wrapper_with_python_side_state_is_captured_and_restored_by_its_resume_state():
    import gymnasium as gym
    import numpy as np
    import pytest

    from softac.checkpoint import capture_env, restore_env

    class LastAction(gym.Wrapper):  # its observation depends on the previous action, which MuJoCo's state lacks
        def reset(self, **kwargs):
            self.last = np.zeros(1)
            return self.env.reset(**kwargs)

        def step(self, action):
            obs, reward, terminated, truncated, info = self.env.step(action)
            self.last = np.array(action, dtype=float)
            return obs + self.last[0], reward, terminated, truncated, info

        def resume_state(self):
            return {"last": self.last.tolist()}

        def load_resume_state(self, state):
            self.last = np.array(state["last"])

    def rollout(env, actions):
        return [env.step(np.array([a], dtype=np.float32))[0] for a in actions]

    env = LastAction(gym.make("Pendulum-v1"))
    env.reset(seed=3)
    rollout(env, [0.5, -1.0])
    saved = capture_env(env)
    expected = rollout(env, [1.5, 0.0, -2.0])
    fresh = LastAction(gym.make("Pendulum-v1"))
    fresh.reset(seed=99)
    restore_env(fresh, saved)
    assert fresh.last.tolist() == [-1.0]
    np.testing.assert_array_equal(rollout(fresh, [1.5, 0.0, -2.0]), expected)
    bare = gym.make("Pendulum-v1")
    bare.reset(seed=0)
    with pytest.raises(ValueError, match="no state for LastAction"):
        restore_env(LastAction(bare), {"np_random": saved["np_random"]})  # saved without the wrapper


def test_status_says_when_a_chapters_time_left_is_unknown_and_counts_shared_runs_once(tmp_path):
    extra = ('\n[[experiment]]\nname = "longer"\nchapter = 4\nresults = "tiny"\nenvs = ["Pendulum-v1"]\n'
             f'seeds = [0]\nsteps = 900\nconfig = {TINY}\n')
    plan = runs.load_plan(write_plan(tmp_path, extra=extra), tmp_path / "results")
    status = runs.status_table(plan, tmp_path / "runs")  # nothing measured anywhere: no rate to estimate from
    assert "chapter 4: 0 of 2 runs finished (1 distinct), 0.0 core-hours spent, core-hours left unknown" in status


def test_ray_reports_a_failed_task_publishes_the_others_and_skips_a_restart_the_deadline_would_cut(
        tmp_path, monkeypatch):
    ray = pytest.importorskip("ray", reason="the Ray backend needs the [scale] extra (pip install -e '.[scale]')")
    extra = ('\n[[experiment]]\nname = "slow"\nchapter = 4\nresults = "slow"\nenvs = ["Pendulum-v1"]\n'
             f'seeds = [0]\nsteps = 300\nconfig = {TINY}\n')
    plan_path = write_plan(tmp_path, steps=300, seeds=(0, 1), extra=extra)
    (tmp_path / "other").mkdir()
    foreign = write_plan(tmp_path / "other", steps=300, seeds=(1,))  # seed 1's checkpoint from another definition
    foreign.write_text(foreign.read_text().replace("eval_episodes = 2", "eval_episodes = 3"))
    other = runs.load_plan(foreign, tmp_path / "other_results")
    runs.work_on(other.runs["tiny/Pendulum-v1_seed1"], 100, runs.Stop(), other.results_root, tmp_path / "rr")
    # a run that cannot resume, whose measured rate says it would not finish before the deadline
    monkeypatch.setattr(runs, "RESTARTS", {"sac"})
    (tmp_path / "ray" / "slow").mkdir(parents=True)
    (tmp_path / "ray" / "slow" / "Pendulum-v1_seed9.json").write_text(json.dumps(
        {"algo": "sac", "finished": True, "env_steps_per_s": 0.01}))
    ray.init(num_cpus=2, include_dashboard=False, log_to_driver=False)
    try:
        outcomes = runs.work_ray(None, plan_path, deadline=time.time() + 600, results_root=tmp_path / "ray",
                                 root=tmp_path / "rr")
    finally:
        ray.shutdown()
    by_run = {outcome["run"]: outcome for outcome in outcomes}
    assert set(by_run) == {"tiny/Pendulum-v1_seed0", "tiny/Pendulum-v1_seed1"}  # the slow one never started
    assert "different definition" in by_run["tiny/Pendulum-v1_seed1"]["failed"]
    assert by_run["tiny/Pendulum-v1_seed0"]["finished"] and (tmp_path / "ray" / "tiny" / "Pendulum-v1_seed0.csv").exists()
    assert not (tmp_path / "rr" / "slow").exists()


def test_a_closed_terminal_sighup_checkpoints_where_it_stopped_and_exits(tmp_path):
    plan_path = write_plan(tmp_path, steps=100_000, checkpoint_every=50_000)
    env = {**os.environ, "SOFTAC_RUNS": str(tmp_path / "runs"), "OMP_NUM_THREADS": "1"}
    worker = subprocess.Popen([sys.executable, "-m", "softac", "runs", "work", "--plan", str(plan_path), "--results",
                               str(tmp_path / "results")], env=env, stdout=subprocess.PIPE, stderr=subprocess.STDOUT,
                              text=True, start_new_session=True,  # as from a terminal, even if pytest runs under nohup
                              preexec_fn=lambda: signal.signal(signal.SIGHUP, signal.SIG_DFL))
    folder = tmp_path / "runs" / "tiny" / "Pendulum-v1_seed0"
    started = time.time()
    while not (folder / "lock").exists() and time.time() - started < 60:
        time.sleep(0.1)
    wait_for_work(worker.pid, 3.0)  # well into the run, far from its first scheduled checkpoint (50k steps)
    os.killpg(worker.pid, signal.SIGHUP)  # what a closing terminal sends to its processes
    output, _ = worker.communicate(timeout=60)
    assert worker.returncode == 0, output
    meta = json.loads((tmp_path / "results" / "tiny" / "Pendulum-v1_seed0.json").read_text())
    assert 0 < meta["steps_done"] < 50_000 and not meta["finished"]


def test_publishing_waits_for_another_publisher_of_the_same_results_folder(tmp_path):
    import threading

    plan = runs.load_plan(write_plan(tmp_path, steps=300), tmp_path / "results")
    run = plan.runs["tiny/Pendulum-v1_seed0"]
    folder = tmp_path / "results" / "tiny"
    folder.mkdir(parents=True)
    holder = subprocess.Popen([sys.executable, "-c", textwrap.dedent(f"""
        import fcntl, os, time
        fd = os.open({str(folder)!r}, os.O_RDONLY)
        fcntl.flock(fd, fcntl.LOCK_EX); print('locked', flush=True); time.sleep(60)""")], stdout=subprocess.PIPE,
                              text=True)
    assert holder.stdout.readline().strip() == "locked"
    rows = [{"step": 100, "return_mean": 1, "return_std": 0, "return_min": 1, "return_max": 1, "wall_time_s": 1}]
    publishing = threading.Thread(target=runs.publish, args=(run, rows, {"steps_done": 100, "run_uid": "a"},
                                                             plan.results_root))
    publishing.start()
    publishing.join(1.0)
    assert publishing.is_alive() and not (folder / "Pendulum-v1_seed0.json").exists()
    holder.kill()
    holder.wait()
    publishing.join(10.0)
    assert not publishing.is_alive() and (folder / "Pendulum-v1_seed0.json").exists()


def test_a_bad_only_pattern_is_a_clear_error_before_any_worker_starts(tmp_path, capsys, monkeypatch):
    from softac.cli import main

    monkeypatch.setenv("SOFTAC_RUNS", str(tmp_path / "runs"))  # should it start workers, never in the user's cache

    code = main(["runs", "work", "--plan", str(write_plan(tmp_path)), "--results", str(tmp_path / "results"),
                 "--only", "Hopper[", "--hours", "1"])
    assert code == 2 and "--only 'Hopper[' is not a regular expression" in capsys.readouterr().err
    assert not (tmp_path / "results").exists()


def test_a_namespaced_env_logs_its_episodes_and_success_and_loads_by_its_full_id(tmp_path):
    from softac.lab.results import load_runs

    extra = ('\n[[experiment]]\nname = "biped"\nchapter = 8\nresults = "walk"\nenvs = ["softac/Biped-v0"]\n'
             f'seeds = [0]\nsteps = 300\neval_every = 150\nlog_episodes = true\nconfig = {TINY}\n')
    plan = runs.load_plan(write_plan(tmp_path, extra=extra), tmp_path / "results")
    key = "walk/softac/Biped-v0_seed0"
    torch.set_num_threads(1)
    runs.work_on(plan.runs[key], 300, runs.Stop(), plan.results_root, tmp_path / "runs")
    rows = list(csv.DictReader((tmp_path / "results" / f"{key}.csv").open()))
    assert [row["step"] for row in rows] == ["150", "300"]
    assert all(row["success_rate"] == "0.0" for row in rows)  # a random policy cannot walk 2 m in 300 steps
    episodes = list(csv.DictReader((tmp_path / "results" / f"{key}_episodes.csv").open()))
    assert list(episodes[0]) == ["step", "return", "length", "terminated", "success"]
    # the episodes tile the steps: each ends where the previous one ended plus its length
    ends = [int(e["step"]) for e in episodes]
    assert ends == list(__import__("itertools").accumulate(int(e["length"]) for e in episodes)) and ends[-1] <= 300
    assert all(e["terminated"] == "True" and e["success"] == "False" for e in episodes)  # a random biped falls
    loaded = load_runs(tmp_path / "results" / "walk")  # the folder's episode log is not read as a run
    assert list(loaded) == ["softac/Biped-v0"] and loaded["softac/Biped-v0"]["seeds"] == [0]
    assert list(plan.results("biped")) == ["softac/Biped-v0"]
    assert not (tmp_path / "results" / "tiny").exists()  # Pendulum's experiment was not asked for


def test_the_episode_log_resumes_exactly(tmp_path):
    extra = '\nlog_episodes = true\n'
    plan_path = write_plan(tmp_path, steps=500, eval_every=250, extra="")
    plan_path.write_text(plan_path.read_text().replace('results = "tiny"', 'results = "tiny"' + extra))
    key = "tiny/Pendulum-v1_seed0"
    plan = runs.load_plan(plan_path, tmp_path / "straight")
    torch.set_num_threads(1)
    runs.work_on(plan.runs[key], 500, runs.Stop(), plan.results_root, tmp_path / "rs")
    for target in (330, 500):  # stopped mid-episode (Pendulum's episodes are 200 steps)
        run_in_new_process(plan_path, tmp_path / "stopped", tmp_path / "rk", key, target)
    straight = (tmp_path / "straight" / f"{key}_episodes.csv").read_text()
    assert straight == (tmp_path / "stopped" / f"{key}_episodes.csv").read_text()
    assert [line.split(",")[:4] for line in straight.splitlines()[1:]][0][2:] == ["200", "False"]  # truncated


def test_a_sac_beta_run_with_a_diagnostic_publishes_its_columns_and_an_actor_that_loads_by_its_algo(tmp_path):
    from softac.baselines import load_policy
    from softac.beta import SACBeta

    plan_path = tmp_path / "plan.toml"
    plan_path.write_text(textwrap.dedent("""\
        [[experiment]]
        name = "beta"
        chapter = 6
        algo = "sac-beta"
        results = "beta"
        envs = ["Pendulum-v1"]
        seeds = [0]
        steps = 300
        eval_every = 150
        eval_episodes = 1
        checkpoint_every = 300
        eval_stochastic = true
        export_actor = true
        config = { hidden = [16, 16], random_steps = 100, batch_size = 32, buffer_size = 1000 }
        """))
    plan = runs.load_plan(plan_path, tmp_path / "results")
    torch.set_num_threads(1)
    runs.work_on(plan.runs["beta/Pendulum-v1_seed0"], 300, runs.Stop(), plan.results_root, tmp_path / "runs")
    header = (tmp_path / "results" / "beta" / "Pendulum-v1_seed0.csv").read_text().splitlines()[0].split(",")
    assert header == [*runs.ROW_FIELDS, "return_stochastic_mean", "return_stochastic_std"]
    rows = plan.rows("beta")
    assert [row["step"] for row in rows] == [150, 300] and all(row["return_stochastic_mean"] < 0 for row in rows)
    actor = load_policy(tmp_path / "results" / "beta" / "Pendulum-v1_seed0_actor.pt")
    assert type(actor) is SACBeta


@pytest.mark.parametrize("algo", ["td3", "ddpg"])
def test_a_deterministic_policy_learners_exported_actor_acts_as_its_agent_did(tmp_path, algo):
    import numpy as np

    from softac.baselines import load_policy

    extra = (f'\n[[experiment]]\nname = "exp"\nchapter = 7\nalgo = "{algo}"\nresults = "exp"\nenvs = ["Pendulum-v1"]\n'
             'seeds = [0]\nsteps = 300\nexport_actor = true\n'
             'config = { hidden = [16, 16], random_steps = 100, batch_size = 32 }\n')
    plan = runs.load_plan(write_plan(tmp_path, extra=extra), tmp_path / "results")
    runs.work_on(plan.runs["exp/Pendulum-v1_seed0"], 300, runs.Stop(), plan.results_root, tmp_path / "runs")
    policy = load_policy(tmp_path / "results" / "exp" / "Pendulum-v1_seed0_actor.pt")
    agent_state = load_verified(sorted((tmp_path / "runs" / "exp" / "Pendulum-v1_seed0").glob("ckpt-*.pt"))[-1])
    assert type(policy).__name__ == algo.upper()
    obs = np.random.default_rng(0).normal(size=(5, 3)).astype(np.float32)
    for name, tensor in policy.actor.state_dict().items():  # the trained actor's weights, exactly
        assert torch.equal(tensor, agent_state["trainer"]["agent"]["actor"][name])
    assert policy.act(obs, deterministic=True).shape == (5, 1)


def test_status_prices_an_unmeasured_ppo_run_at_its_assumed_rate_marked_as_a_guess(tmp_path):
    extra = ('\n[[experiment]]\nname = "ppo"\nchapter = 6\nresults = "p"\nalgo = "ppo"\nenvs = ["Pendulum-v1"]\n'
             'seeds = [0]\nsteps = 2_000_000\n')
    plan = runs.load_plan(write_plan(tmp_path, extra=extra), tmp_path / "results")
    status = runs.status_table(plan, tmp_path / "runs")
    line = next(line for line in status.splitlines() if line.startswith("ppo "))
    hours = 2_000_000 / runs.ASSUMED_STEPS_PER_CPU_S["ppo"] / 3600  # 0.28, not SAC's ~5.6 at its ~100 steps/s
    assert line.split()[-1] == f"~{hours:.2f}"
    assert f"chapter 6: 0 of 1 runs finished, 0.0 core-hours spent, about {hours:.1f} core-hours left" in status
    assert "chapter 4: 0 of 1 runs finished, 0.0 core-hours spent, core-hours left unknown" in status  # SAC: no guess


def test_an_unmeasured_pixel_run_is_priced_at_its_own_assumed_rate_not_a_state_runs():
    measured = {("sac", "softac/ClawRepeat2-v0"): [0.009]}  # the state arm's 9 ms a step
    cost, guess = runs.price_per_step("sac-pixels", "softac/ClawPixels-v0", None, measured)
    assert guess and cost == 1.0 / runs.ASSUMED_STEPS_PER_CPU_S["sac-pixels"] and cost > 10 * 0.009
    assert runs.price_per_step("sac-pixels", "softac/ClawPixels-v0", 0.12, measured) == (0.12, False)  # its own
    pendulum, guess = runs.price_per_step("sac-pixels", "softac/PendulumPixels-v0", None, measured)
    assert guess and pendulum == 1.0 / runs.ASSUMED_STEPS_PER_CPU_S["sac-pixels", "softac/PendulumPixels-v0"] < cost
