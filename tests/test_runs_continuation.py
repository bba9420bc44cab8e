"""The run queue's continuations (chapter 7's data reuse): a run that starts from another run's checkpoint on a
reward variant, its stored rewards relabelled (eq. relabel) or kept; its buffer keeps the plan's info values; it
waits for its source, resumes exactly, and bad plans are clear errors."""
import csv
import shutil
import textwrap
from pathlib import Path

import numpy as np
import pytest
import torch

from softac.lab import runs
from softac.checkpoint import load_verified
from softac.envs import make_env
from softac.robot.relabel import PendulumReward, continue_with_reward, reward_of, trainer_from_checkpoint
from softac.train import evaluate

TINY = '{ hidden = [32, 32], random_steps = 150, batch_size = 64, buffer_size = 5000 }'


def write_plan(folder: Path, source_env="Pendulum-v1", new_env="softac/Pendulum-torque0.1-v0", source_steps=300,
               steps=500, info_keys="[]", continuation="relabel = true", start_from='"old"', extra="",
               seeds="[0]") -> Path:
    plan = folder / "plan.toml"
    plan.write_text(textwrap.dedent(f"""\
        [defaults]
        eval_every = 100
        eval_episodes = 2
        checkpoint_every = 100

        [[experiment]]
        name = "old"
        chapter = 7
        results = "old"
        envs = ["{source_env}"]
        seeds = [0]
        steps = {source_steps}
        info_keys = {info_keys}
        config = {TINY}

        [[experiment]]
        name = "new"
        chapter = 7
        results = "new"
        envs = ["{new_env}"]
        seeds = {seeds}
        steps = {steps}
        start_from = {start_from}
        {continuation}
        """) + extra)
    return plan


def train(plan, key: str, target: int, root: Path):
    torch.set_num_threads(1)
    return runs.work_on(plan.runs[key], target, runs.Stop(), plan.results_root, root)


def newest_state(root: Path, key: str) -> dict:
    return load_verified(sorted((root / key).glob("ckpt-*.pt"))[-1])["trainer"]


@pytest.mark.parametrize("relabel", [True, False])
def test_a_continuation_starts_from_its_sources_checkpoint_with_rewards_relabelled_or_kept(tmp_path, relabel):
    plan = runs.load_plan(write_plan(tmp_path, continuation=f"relabel = {str(relabel).lower()}"),
                          tmp_path / "results")
    root = tmp_path / "runs"
    train(plan, "old/Pendulum-v1_seed0", 300, root)
    source = newest_state(root, "old/Pendulum-v1_seed0")
    meta = train(plan, "new/softac/Pendulum-torque0.1-v0_seed0", 500, root)
    assert meta["finished"] and meta["steps_done"] == 500
    assert meta["start_from"] == {"run": "old/Pendulum-v1_seed0", "steps": 300, "relabel": relabel}
    assert meta["resumes"][0].startswith("continued from old/Pendulum-v1_seed0 at 300 steps")
    # its rows begin where the source ended: the old policy under the new reward, then every 100 new steps
    path = tmp_path / "results" / "new" / "softac" / "Pendulum-torque0.1-v0_seed0.csv"
    published = list(csv.DictReader(path.open()))
    assert [row["step"] for row in published] == ["300", "400", "500"]
    # the first row, computed here independently: the source's agent on the new environment, with the evaluation
    # seeds of step 300 (seed + 10,000 + step). On the old environment (Pendulum-v1's smaller torque cost) it differs
    agent = trainer_from_checkpoint(source, "softac/Pendulum-torque0.1-v0", seed=0).agent
    on_new = evaluate(agent, make_env("softac/Pendulum-torque0.1-v0"), 2, seed=10_300)
    on_old = evaluate(agent, make_env("Pendulum-v1"), 2, seed=10_300)
    assert float(published[0]["return_mean"]) == round(float(on_new.mean()), 2) != round(float(on_old.mean()), 2)
    state = newest_state(root, "new/softac/Pendulum-torque0.1-v0_seed0")
    old_rows = source["buffer"]["storage"][:300]
    new_rows = state["buffer"]["storage"][:300]
    reward = 3 + 1  # Pendulum: obs 3, act 1, then the reward column
    assert torch.equal(new_rows[:, :reward], old_rows[:, :reward])  # the same transitions
    assert torch.equal(new_rows[:, reward + 1:], old_rows[:, reward + 1:])
    obs, act = old_rows[:, :3].double().numpy(), old_rows[:, 3:4].double().numpy()
    relabelled = PendulumReward(ctrl_cost_weight=0.1)(obs, act, None, {}).astype(np.float32)
    if relabel:  # eq. (relabel) on every stored row
        assert np.array_equal(new_rows[:, reward].numpy(), relabelled)
        assert not np.array_equal(relabelled, old_rows[:, reward].numpy())  # the new torque cost changed them
    else:
        assert torch.equal(new_rows[:, reward], old_rows[:, reward])
    # the step count goes on: no second random phase, 200 new transitions after the old 300
    assert int(state["buffer"]["added"]) == 500 and state["step_count"] == 500


def test_two_continuations_of_one_source_start_alike_and_part_by_their_stored_rewards(tmp_path):
    """Chapter 7's relabelled and stale arms of a seed: the same first row (one policy, one evaluation), then
    different ones: the stored rewards are all that differs between them."""
    plan = runs.load_plan(write_plan(tmp_path, extra=textwrap.dedent("""
        [[experiment]]
        name = "stale"
        chapter = 7
        results = "stale"
        envs = ["softac/Pendulum-torque0.1-v0"]
        seeds = [0]
        steps = 500
        start_from = "old"
        relabel = false
        """)), tmp_path / "results")
    root = tmp_path / "runs"
    train(plan, "old/Pendulum-v1_seed0", 300, root)
    rows = {}
    for key in ("new/softac/Pendulum-torque0.1-v0_seed0", "stale/softac/Pendulum-torque0.1-v0_seed0"):
        train(plan, key, 500, root)
        rows[key] = [row["return_mean"] for row in csv.DictReader((plan.results_root / f"{key}.csv").open())]
    relabelled, stale = rows.values()
    assert relabelled[0] == stale[0] and relabelled[1:] != stale[1:]


def test_the_queues_continuation_is_continue_with_reward_bit_for_bit(tmp_path):
    plan = runs.load_plan(write_plan(tmp_path), tmp_path / "results")
    root = tmp_path / "runs"
    train(plan, "old/Pendulum-v1_seed0", 300, root)
    source = newest_state(root, "old/Pendulum-v1_seed0")
    train(plan, "new/softac/Pendulum-torque0.1-v0_seed0", 450, root)
    by_queue = newest_state(root, "new/softac/Pendulum-torque0.1-v0_seed0")["agent"]
    by_hand = continue_with_reward(source, "softac/Pendulum-torque0.1-v0", seed=0, capacity=450)
    for _ in range(150):
        by_hand.step()
    mine = by_hand.agent.state_dict()
    assert all(torch.equal(mine["actor"][k], by_queue["actor"][k]) for k in mine["actor"])
    assert all(torch.equal(mine["critic"][k], by_queue["critic"][k]) for k in mine["critic"])


def test_a_continuation_on_a_robot_keeps_the_info_values_and_resumes_exactly(tmp_path):
    """Hopper's reward variant reads x_velocity and reward_survive: the source keeps them, the continuation
    relabels from them, and a continuation stopped twice and resumed ends where the straight one does."""
    keys = reward_of("softac/Hopper-speed1-v0").info_keys
    plan_path = write_plan(tmp_path, "Hopper-v5", "softac/Hopper-speed1-v0", 300, 600, f"{list(keys)}".replace("'", '"'))
    new_key = "new/softac/Hopper-speed1-v0_seed0"
    straight = runs.load_plan(plan_path, tmp_path / "straight")
    root = tmp_path / "runs"
    train(straight, "old/Hopper-v5_seed0", 300, root)
    source = newest_state(root, "old/Hopper-v5_seed0")
    assert source["buffer"]["info"].shape == (300, 2) and torch.isfinite(source["buffer"]["info"]).all()
    (tmp_path / "runs2").mkdir()
    shutil.copytree(root / "old", tmp_path / "runs2" / "old")  # the same source for the stopped continuation
    train(straight, new_key, 600, root)
    stopped = runs.load_plan(plan_path, tmp_path / "stopped")
    for target in (370, 480, 600):  # stopped mid-episode, resumed by a fresh trainer each time
        meta = train(stopped, new_key, target, tmp_path / "runs2")
        # the resumes go on from the continuation's own checkpoint: with its source gone, a queue that started over
        # from the source (which gives the same end state: the continuation is deterministic) fails here
        shutil.rmtree(tmp_path / "runs2" / "old", ignore_errors=True)
    assert meta["resumes"] == [f"continued from old/Hopper-v5_seed0 at 300 steps, rewards relabelled", "exact", "exact"]
    assert meta["resume"] == "exact"
    # its rate counts its own 300 steps, not the 600 of its step count: both figures are rounded to 0.1, so their
    # product is 300 within 0.05 (rate + wall), on a machine of any speed (600 would be outside, below 3,000 steps/s)
    rate, wall = meta["env_steps_per_s"], meta["wall_time_s"]
    assert abs(rate * wall - 300) <= 0.05 * (rate + wall) + 0.0025
    a, b = newest_state(root, new_key), newest_state(tmp_path / "runs2", new_key)
    assert all(torch.equal(a["agent"]["actor"][k], b["agent"]["actor"][k]) for k in a["agent"]["actor"])
    assert torch.equal(a["buffer"]["storage"], b["buffer"]["storage"])
    assert torch.equal(a["buffer"]["info"], b["buffer"]["info"])
    assert (tmp_path / "straight" / f"{new_key}.csv").read_text().replace("\r", "").count("\n") == 1 + 4
    rows = lambda folder: [{k: v for k, v in r.items() if k != "wall_time_s"}  # noqa: E731
                           for r in csv.DictReader((tmp_path / folder / f"{new_key}.csv").open())]
    assert rows("straight") == rows("stopped")


def test_a_continuation_waits_for_its_source_and_needs_its_checkpoint_on_this_machine(tmp_path):
    plan = runs.load_plan(write_plan(tmp_path), tmp_path / "results")
    root = tmp_path / "runs"
    progress = lambda: {k: runs.run_progress(r, plan.results_root, root) for k, r in plan.runs.items()}  # noqa: E731
    order = lambda: [i.run.key for i in runs._order(plan, progress())]  # noqa: E731
    assert order() == ["old/Pendulum-v1_seed0"]  # the continuation is not offered before its source is done
    assert "waiting" in runs.status_table(plan, root).splitlines()[3]
    train(plan, "old/Pendulum-v1_seed0", 200, root)  # stopped short of the 300 it starts from
    assert order() == ["old/Pendulum-v1_seed0"]
    train(plan, "old/Pendulum-v1_seed0", 300, root)
    assert order() == ["new/softac/Pendulum-torque0.1-v0_seed0"]
    other_machine = tmp_path / "elsewhere"  # the source's results are published, its checkpoint is not here
    with pytest.raises(runs.RunSkipped, match="no checkpoint"):
        train(plan, "new/softac/Pendulum-torque0.1-v0_seed0", 500, other_machine)


def test_a_continuation_reads_its_sources_checkpoints_without_touching_them(tmp_path):
    """The source's newest checkpoint damaged: the continuation does not start from the one before (200 steps, the
    wrong policy and buffer) and says so; and it leaves the source's folder as it was (it holds no lock on it)."""
    plan = runs.load_plan(write_plan(tmp_path), tmp_path / "results")
    root = tmp_path / "runs"
    train(plan, "old/Pendulum-v1_seed0", 300, root)
    newest = root / "old" / "Pendulum-v1_seed0" / "ckpt-0000000300.pt"
    newest.write_bytes(newest.read_bytes()[:-10])  # its checksum no longer matches
    before = sorted(path.name for path in newest.parent.iterdir())
    with pytest.raises(runs.RunSkipped, match="holds a checkpoint at 200 steps"):
        train(plan, "new/softac/Pendulum-torque0.1-v0_seed0", 500, root)
    assert sorted(path.name for path in newest.parent.iterdir()) == before
    assert not list((root / "new").rglob("ckpt-*.pt"))  # nothing started


def test_a_source_checkpoint_made_by_another_definition_is_a_clear_error(tmp_path):
    """The source trained without the info keys that the plan now gives it: a continuation from that checkpoint
    would keep no info values, and its resumes (which build the plan's buffer) would mark them unknown, silently."""
    keys = f"{list(reward_of('softac/Hopper-speed1-v0').info_keys)}".replace("'", '"')
    root = tmp_path / "runs"
    without = runs.load_plan(write_plan(tmp_path, "Hopper-v5", "softac/Hopper-speed1-v0", 200, 300, "[]",
                                        "relabel = false"), tmp_path / "results")
    train(without, "old/Hopper-v5_seed0", 200, root)
    now = runs.load_plan(write_plan(tmp_path, "Hopper-v5", "softac/Hopper-speed1-v0", 200, 300, keys,
                                    "relabel = false"), tmp_path / "results")
    with pytest.raises(runs.PlanError, match="made by a different definition"):
        train(now, "new/softac/Hopper-speed1-v0_seed0", 300, root)


@pytest.mark.parametrize("change, expected", [
    (dict(start_from='"nothing"'), "start_from names 'nothing'"),
    (dict(continuation='relabel = true\nconfig = { hidden = [16, 16] }'), "its source's config"),
    (dict(continuation="relabel = true\ninfo_keys = []"), "keeps its source's info_keys"),
    (dict(steps=300), "must exceed the source's 300"),
    (dict(new_env="Pendulum-v1"), "is not a reward variant"),
    (dict(source_env="Hopper-v5", new_env="softac/Hopper-speed1-v0"), "does not keep"),
    (dict(continuation='relabel = "yes"'), "relabel must be true or false"),
    (dict(info_keys='"x_velocity"'), "info_keys must be a list"),
    (dict(extra='\n[[experiment]]\nname = "longer"\nchapter = 7\nresults = "old"\nenvs = ["Pendulum-v1"]\n'
                f'seeds = [0]\nsteps = 900\nconfig = {TINY}\n'), "past the checkpoint it needs"),
    (dict(extra='\n[[experiment]]\nname = "p"\nchapter = 6\nresults = "p"\nalgo = "ppo"\nenvs = ["Pendulum-v1"]\n'
                'seeds = [0]\nsteps = 900\ninfo_keys = ["a"]\n'), "cannot keep info values"),
    (dict(start_from='["old"]'), "start_from names \\['old'\\]"),
    (dict(new_env="softac/Hopper-speed1-v0", continuation="relabel = false"), "its stored transitions are another"),
    (dict(continuation='relabel = true\nalgo = "td3"'), "the source's 'sac'"),
    (dict(seeds="[0, 1]"), "has no seeds \\[1\\]"),
    (dict(extra='\n[[experiment]]\nname = "third"\nchapter = 7\nresults = "third"\n'
                'envs = ["softac/Pendulum-torque0.1-v0"]\nseeds = [0]\nsteps = 700\nstart_from = "new"\n'),
     "is itself a continuation"),
])
def test_a_bad_continuation_is_a_clear_plan_error(tmp_path, change, expected):
    with pytest.raises(runs.PlanError, match=expected):
        runs.load_plan(write_plan(tmp_path, **change), tmp_path / "results")


def test_relabel_without_a_source_is_an_error(tmp_path):
    path = write_plan(tmp_path)
    path.write_text(path.read_text().replace('start_from = "old"\n', ""))
    with pytest.raises(runs.PlanError, match="relabel = true needs start_from"):
        runs.load_plan(path, tmp_path / "results")


def test_eval_step_offset_moves_the_evaluation_start_states_and_nothing_else(tmp_path):
    """A fresh run scored against a continuation of an N-step source sets eval_step_offset = N: at its step k it meets
    the start states the continuation meets at N + k. Its training is the plain run's, bit for bit."""
    plan = runs.load_plan(write_plan(tmp_path, extra=textwrap.dedent(f"""
        [[experiment]]
        name = "fresh"
        chapter = 7
        results = "fresh"
        envs = ["Pendulum-v1"]
        seeds = [0]
        steps = 200
        config = {TINY}

        [[experiment]]
        name = "fresh-offset"
        chapter = 7
        results = "fresh_offset"
        envs = ["Pendulum-v1"]
        seeds = [0]
        steps = 200
        config = {TINY}
        eval_step_offset = 300
        """)), tmp_path / "results")
    offset = plan.runs["fresh_offset/Pendulum-v1_seed0"]
    assert offset.fingerprint()["eval_step_offset"] == 300
    assert "eval_step_offset" not in plan.runs["fresh/Pendulum-v1_seed0"].fingerprint()  # older runs' fingerprints
    root = tmp_path / "runs"
    for key in ("fresh/Pendulum-v1_seed0", "fresh_offset/Pendulum-v1_seed0"):
        train(plan, key, 200, root)
    plain, shifted = (newest_state(root, key) for key in ("fresh/Pendulum-v1_seed0", "fresh_offset/Pendulum-v1_seed0"))
    assert all(torch.equal(plain["agent"]["actor"][k], shifted["agent"]["actor"][k]) for k in plain["agent"]["actor"])
    rows = lambda key: list(csv.DictReader((plan.results_root / f"{key}.csv").open()))  # noqa: E731
    agent = trainer_from_checkpoint(plain, "Pendulum-v1", seed=0).agent  # the agent of step 200, either run
    at_500 = evaluate(agent, make_env("Pendulum-v1"), 2, seed=10_000 + 200 + 300)
    at_200 = evaluate(agent, make_env("Pendulum-v1"), 2, seed=10_000 + 200)
    assert float(rows("fresh_offset/Pendulum-v1_seed0")[-1]["return_mean"]) == round(float(at_500.mean()), 2)
    assert float(rows("fresh/Pendulum-v1_seed0")[-1]["return_mean"]) == round(float(at_200.mean()), 2)
    assert round(float(at_500.mean()), 2) != round(float(at_200.mean()), 2)


def test_a_bad_eval_step_offset_is_a_plan_error(tmp_path):
    plan = write_plan(tmp_path, extra='\n[[experiment]]\nname = "bad"\nchapter = 7\nresults = "bad"\n'
                                      'envs = ["Pendulum-v1"]\nseeds = [0]\nsteps = 100\neval_step_offset = -5\n')
    with pytest.raises(runs.PlanError, match="eval_step_offset must be a non-negative integer, got -5"):
        runs.load_plan(plan, tmp_path / "results")
