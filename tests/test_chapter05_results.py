"""Chapter 5 read against made-up results: with nothing committed it claims nothing and does not crash; with some
robots and one SB3 seed its runs, curves, table, sentences and rerun cost say what those seeds support; and an
exported actor that does not replay its run's committed evaluation is not shown as that run's trained policy.

The chapter's code cells run (quick mode) with softac.runs.DEFAULT_RESULTS pointed at a temporary folder of runs
published by the run queue's own writer (chapter_helpers.publish_made_up_run), and in a temporary working folder
(a reader's full-mode run writes its animations to runs/animations/; quick mode to a temporary folder)."""
import json
import re
import tempfile

import pytest

from softac.envs import make_env
from softac.results import PUBLISHED
from softac.sac import SAC
from softac.train import evaluate

from chapter_helpers import ROOT, exported_actor, publish_made_up_run, run_chapter

CHAPTER = ROOT / "book" / "05_sac_on_mujoco_robots.py"
ROBOTS = ["HalfCheetah-v5", "Hopper-v5", "Walker2d-v5", "Ant-v5", "Humanoid-v5"]


@pytest.fixture(autouse=True)
def _egl_and_a_scratch_folder(monkeypatch, tmp_path):
    monkeypatch.setenv("MUJOCO_GL", "egl")
    monkeypatch.chdir(tmp_path)
    (tmp_path / "tmp").mkdir()
    monkeypatch.setattr(tempfile, "tempdir", str(tmp_path / "tmp"))  # where quick mode's animations go


def animations_written(tmp_path) -> list[str]:
    return sorted(path.name for path in (tmp_path / "tmp").rglob("*.gif"))


def publish(plan, experiment: str, env_id: str, seed: int, returns: dict[int, float], actor: dict | None = None):
    """A made-up run of ``experiment`` on ``env_id``: an evaluation row at each step of ``returns`` (step -> return),
    finished at the last of them, and optionally an exported actor."""
    rows = [{"step": step, "return_mean": value, "return_std": 1.0, "return_min": value, "return_max": value,
             "wall_time_s": step / 100} for step, value in sorted(returns.items())]
    publish_made_up_run(plan, experiment, seed, max(returns), rows, actor, env_id=env_id)


def chapter_output(monkeypatch, plan) -> str:
    return run_chapter(CHAPTER, monkeypatch, plan.results_root)


def line_starting(text: str, start: str) -> str:
    lines = [line for line in text.splitlines() if line.startswith(start)]
    assert len(lines) == 1, (start, lines)
    return lines[0]


def table_lines(text: str) -> list[str]:
    """The comparison table's lines: a robot, then a step count."""
    return [line for line in text.splitlines() if re.match(r"[A-Za-z0-9]+-v5 +[0-9,]+  ", line)]


# ---------------------------------------------------------------------------------------------- nothing committed
def test_with_nothing_committed_the_chapter_claims_nothing_and_prices_nothing(monkeypatch, plan, tmp_path):
    """An empty results folder: the chapter runs through, and every table row, sentence, price and filmstrip row says
    "not run yet", "nothing is claimed", "unknown" or "untrained"; none claims a number (a price of 0.0, a total, a
    trained policy), and no animation is made."""
    plan.results_root.mkdir(parents=True)
    text = chapter_output(monkeypatch, plan)
    for env_id in ROBOTS:
        assert f"softac {env_id:>15}: not run with SACConfig() yet" in text
    assert "SB3: no run committed yet" in text and "no results under book/results yet" in text
    # every planned robot and step count, and every Spinning Up mark, gets its "nothing is claimed" sentence
    for env_id, step in [("HalfCheetah-v5", 100_000), ("HalfCheetah-v5", 300_000), ("Hopper-v5", 100_000),
                         ("Hopper-v5", 300_000), ("Walker2d-v5", 100_000), ("Ant-v5", 100_000),
                         ("Humanoid-v5", 100_000)]:
        assert (f"{env_id} at {step:,} steps: no softac run has reached this step yet, so nothing is claimed about "
                f"softac.") in text
    assert text.count("so nothing is claimed about softac") == 7  # nor a sentence where nothing is planned or quoted
    table = table_lines(text)
    assert len(table) == len(PUBLISHED)  # one line per published figure
    assert all(line.count("not run yet") == 2 for line in table)  # softac's and SB3's columns
    assert "widest interval" not in text and "seeds at 100k" not in text
    # what a rerun costs: unknown everywhere (not 0.0), and said so, with no total
    costs = [line for line in text.splitlines() if " seed(s) to " in line]
    assert len(costs) == 7 and all(line.endswith(": unknown") for line in costs)
    assert "no run of the plan has finished yet: what a rerun costs is unknown until one has" in text
    assert "all of chapter 5" not in text
    for env_id in ROBOTS[:4]:  # the filmstrip's rows, untrained and labelled so
        assert f"{env_id:>15}: untrained (no checked exported actor)" in text
    for env_id in ROBOTS:  # every chapter 5 experiment exports its actor (Humanoid's included)
        assert f"{env_id}: no exported actor that replays its run's evaluation yet" in text
    assert "trained, seed" not in text and animations_written(tmp_path) == []


# ---------------------------------------------------------------------------------------------- some committed
def test_with_some_robots_and_one_sb3_seed_the_chapter_says_what_those_seeds_support(monkeypatch, plan):
    """HalfCheetah and Ant with three seeds at 100k (one HalfCheetah seed by SAC.update), SB3 with one HalfCheetah seed.
    Wrong answers it catches: a rank test of three seeds against one, a robot without runs given numbers, Ant's seeds
    below standing still left unsaid, the update a run took misread, a price not marked as estimated where its robot
    has no finished run, or counted from other runs than its own robot's."""
    for seed, final in enumerate([3000.0, 3400.0, 2600.0]):  # HalfCheetah: 2,600 to 3,400, below Spinning Up's ~6,080
        publish(plan, "ch05-robots-100k", "HalfCheetah-v5", seed, {50_000: final / 2, 100_000: final})
    for seed, final in enumerate([500.0, 800.0, 1500.0]):  # Ant: two seeds below standing still (about 1,000)
        publish(plan, "ch05-robots-100k", "Ant-v5", seed, {50_000: final / 2, 100_000: final})
    publish(plan, "ch05-sb3-100k", "HalfCheetah-v5", 0, {50_000: 1400.0, 100_000: 2800.0})  # one SB3 seed
    path = plan.results_root / "mujoco" / "HalfCheetah-v5_seed2.json"  # a run from before the fused update
    meta = json.loads(path.read_text())
    meta["sac_config"].pop("fused_update")
    path.write_text(json.dumps(meta))
    text = chapter_output(monkeypatch, plan)
    # the table of runs: each seed with the update it took, as its metadata records it
    assert ("softac  HalfCheetah-v5: seed 0: 100,000 steps (fused), seed 1: 100,000 steps (fused), seed 2: 100,000 "
            "steps (SAC.update)") in text
    assert "softac       Hopper-v5: not run with SACConfig() yet" in text
    assert "   SB3  HalfCheetah-v5: seed 0: 100,000 steps" in text and "SB3: no run committed yet" not in text
    assert "SB3       Hopper-v5" not in text  # an SB3 robot without a run gets no line
    # the curves: Ant's two seeds below the best zero-torque episode are named; HalfCheetah's are not below it
    assert "softac on Ant-v5: 2 of 3 seeds at 100k score no more than standing still with zero torque" in text
    assert "on HalfCheetah-v5:" not in text
    # the table: softac's three seeds and SB3's one, side by side; "not run yet" where nothing reached the step
    cheetah = line_starting(text, "HalfCheetah-v5    100,000")
    assert "3,000 (2,600 to 3,400), 3" in cheetah and "3,000 [2,600, 3,400]" in cheetah
    assert "2,800 (2,800 to 2,800), 1" in cheetah and "2,800 [1 seed]" in cheetah and "~6,080" in cheetah
    ant = line_starting(text, "Ant-v5            100,000")
    assert "800 (500 to 1,500), 3" in ant and "933 [500, 1,500]" in ant and ant.count("not run yet") == 1
    assert line_starting(text, "HalfCheetah-v5    300,000").count("not run yet") == 2
    # the sentences: one SB3 seed is not compared with three softac seeds (no rank test of 3 against 1)
    cheetah = line_starting(text, "HalfCheetah-v5 at 100,000 steps:")
    assert "IQM 3,000 over 3 seeds, 95% interval [2,600, 3,400]" in cheetah
    assert "The whole interval lies below Spinning Up's ~6,080, by 2,680" in cheetah
    assert cheetah.endswith("With 3 softac and 1 SB3 seed(s), the two are not compared yet: a rank test needs two "
                            "seeds on each side.")
    assert "Mann-Whitney" not in cheetah and "zero-torque" not in cheetah
    ant = line_starting(text, "Ant-v5 at 100,000 steps:")
    assert "IQM 933 over 3 seeds" in ant and "Spinning Up's ~770 lies inside it" in ant
    assert ("2 of softac's 3 seeds here score no more than the best zero-torque episode" in ant
            and ant.endswith("those seeds have not yet beaten standing still."))
    assert "HalfCheetah-v5 at 300,000 steps: no softac run has reached this step yet" in text
    # (1,500 - 500) / 933 = 107% against (3,400 - 2,600) / 3,000 = 27%
    assert "widest interval at 100k relative to its IQM: Ant-v5, 107% of it (the others: HalfCheetah-v5 27%)" in text
    # the rerun cost: every made-up run took 1 CPU-second per 100 steps, 1/360,000 core-hours a step; a robot with
    # finished runs is measured by them (its SAC.update run counted), the others estimated from all 7 finished runs
    assert ("HalfCheetah-v5 x 3 seed(s) to 300,000 steps:   2.5 core-hours (from 3 finished run(s), 1 by "
            "SAC.update)") in text
    assert "Ant-v5 x 3 seed(s) to 100,000 steps:   0.8 core-hours (from 3 finished run(s))" in text
    assert ("Hopper-v5 x 3 seed(s) to 300,000 steps:   2.5 core-hours (estimated, from 7 finished run(s), 1 by "
            "SAC.update)") in text
    sb3 = line_starting(text, " sb3-sac  HalfCheetah-v5")
    assert sb3.endswith("0.8 core-hours (from 1 finished run(s))")  # SB3's own run, not softac's
    # (2 x 3 x 300k + 4 x 3 x 100k + 100k) / 360,000 = 8.6
    assert "all of chapter 5: about 9 core-hours" in text and "what a rerun costs is unknown" not in text
    assert text.count("untrained (no checked exported actor)") == 4  # no actor was exported


# ---------------------------------------------------------------------------------------------- exported actors
def replayed(actor: dict, env_id: str, seed: int, step: int, folder) -> float:
    """The run's evaluation at ``step`` replayed with ``actor`` (10 episodes seeded seed + 10,000 + step), as the
    queue commits it: rounded to 0.01."""
    import torch

    path = folder / "actor.pt"
    torch.save(actor, path)
    return round(float(evaluate(SAC.load_actor(path), make_env(env_id), 10, seed=seed + 10_000 + step).mean()), 2)


def test_an_exported_actor_that_does_not_replay_its_runs_evaluation_is_not_shown_as_trained(monkeypatch, plan,
                                                                                           tmp_path):
    """Hopper seed 0's file replays 0.05 away from its committed return at 300k (and far from it at 100k): a stale
    file, rejected although close, where a loose tolerance would show it. Seed 1's file replays its 300k evaluation
    to the rounding: shown, at 300k (its largest step count), where an exact float comparison would reject it.
    Walker2d's only file does not replay: its row shows an untrained policy, labelled so, and no animation."""
    actor = exported_actor(SAC, "Hopper-v5")
    stale = replayed(actor, "Hopper-v5", 0, 300_000, tmp_path) + 0.05
    publish(plan, "ch05-robots-300k", "Hopper-v5", 0, {100_000: 1500.0, 300_000: stale}, actor)
    good = replayed(actor, "Hopper-v5", 1, 300_000, tmp_path)
    publish(plan, "ch05-robots-300k", "Hopper-v5", 1, {100_000: 1500.0, 300_000: good}, actor)
    publish(plan, "ch05-robots-100k", "Walker2d-v5", 0, {100_000: 2000.0}, exported_actor(SAC, "Walker2d-v5"))
    text = chapter_output(monkeypatch, plan)
    rejected = [line for line in text.splitlines() if line.startswith("Hopper-v5 seed 0: its exported actor gives")]
    assert len(rejected) == 2  # both of seed 0's step counts tried, the largest first, and both fail
    assert rejected[0] == (f"Hopper-v5 seed 0: its exported actor gives {stale - 0.05:,.2f} on the evaluation at "
                           f"300,000 steps, where the run committed {stale:,.2f}: the file is not that run's policy "
                           "there")
    assert "at 100,000 steps, where the run committed 1,500.00" in rejected[1]
    assert "Hopper-v5 seed 1: its exported actor" not in text  # it replays
    assert "      Hopper-v5: trained, seed 1, 300,000 steps" in text and "trained, seed 0" not in text
    assert "Walker2d-v5 seed 0: its exported actor gives" in text and "where the run committed 2,000.00" in text
    assert "    Walker2d-v5: untrained (no checked exported actor)" in text
    assert "Walker2d-v5: no exported actor that replays its run's evaluation yet" in text
    assert "Hopper-v5: no exported actor" not in text
    assert animations_written(tmp_path) == ["Hopper-v5_seed1.gif"]  # the checked policy only
