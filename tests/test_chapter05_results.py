"""Chapter 5 read against made-up results: with nothing committed it claims nothing and does not crash; with some
robots and one SB3 seed its runs, tables, headlines and rerun cost say what those seeds support; an exported actor
that does not replay its run's committed evaluation is not shown as that run's trained policy; a declared comparison
that completes after the text was written prints a note and its verdict, not a failure; and a "what we learned"
bullet that the results contradict stops the chapter.

The chapter's code cells run (quick mode) with softac.lab.runs.DEFAULT_RESULTS pointed at a temporary folder of runs
published by the run queue's own writer (chapter_helpers.publish_made_up_run), in a temporary working folder (a
reader's full-mode run writes its animations to runs/animations/; quick mode to a temporary folder), with book/ on
the import path for the chapter's own helpers (bookhelpers.ch05), as a notebook run from book/ has it."""
import json
import re
import tempfile

import pytest

from softac.envs import make_env
from softac.lab.results import PUBLISHED
from softac.sac import SAC
from softac.train import evaluate

from chapter_helpers import ROOT, exported_actor, publish_made_up_run, run_chapter

CHAPTER = ROOT / "book" / "05_sac_on_mujoco_robots.py"
ROBOTS = ["HalfCheetah-v5", "Hopper-v5", "Walker2d-v5", "Ant-v5", "Humanoid-v5"]
LATER_MARKS = sum(step >= 1_000_000 for (_, _, step) in PUBLISHED)  # Table 5.8's rows


@pytest.fixture(autouse=True)
def _egl_a_scratch_folder_and_the_helpers(monkeypatch, tmp_path):
    monkeypatch.setenv("MUJOCO_GL", "egl")
    monkeypatch.chdir(tmp_path)
    monkeypatch.syspath_prepend(str(ROOT / "book"))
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


def table_row(text: str, *cells: str) -> str:
    """The one Markdown table row whose first cells are ``cells``."""
    start = "| " + " | ".join(cells) + " |"
    return line_starting(text, start)


def row_with(text: str, robot: str, fragment: str) -> str:
    """The one Markdown table row of ``robot`` that contains ``fragment`` (a robot has a row in several tables)."""
    rows = [line for line in text.splitlines() if line.startswith(f"| {robot} |") and fragment in line]
    assert len(rows) == 1, (robot, fragment, rows)
    return rows[0]


def record_rows(text: str) -> list[str]:
    """Table 5.7's rows: a robot, then a step count in thousands."""
    return [line for line in text.splitlines() if re.match(r"\| [A-Za-z0-9]+ \| [0-9]+k \|", line)]


# ---------------------------------------------------------------------------------------------- nothing committed
def test_with_nothing_committed_the_chapter_claims_nothing_and_prices_nothing(monkeypatch, plan, tmp_path):
    """An empty results folder: the chapter runs through, and every table cell, headline, price and filmstrip row
    says "not run yet", "nothing is compared", "pending", "unknown" or "untrained"; no bullet is checked on seeds
    that are not there (each says so), and none claims a number (a price of 0.0, a total, a trained policy)."""
    plan.results_root.mkdir(parents=True)
    text = chapter_output(monkeypatch, plan)
    for env_id in ROBOTS:
        assert f"softac {env_id:>15}: not run with SACConfig() yet" in text
    assert "SB3: no run committed yet" in text and "no results under book/results yet" in text
    assert "no run of chapter 5's experiments is published yet" in text
    assert "the widest range" not in text and "seeds at 100k score no more" not in text
    # Table 5.7: every planned robot and step, and every Spinning Up mark, with neither learner run
    assert "No softac run has reached a step that Spinning Up publishes: nothing is compared yet." in text
    rows = record_rows(text)
    assert len(rows) == 7 and all(row.count("not run yet") == 2 and row.endswith("| - |") for row in rows)
    assert table_row(text, "HalfCheetah", "100k").endswith("| ~6,080 | - |")
    assert table_row(text, "Humanoid", "100k").endswith("| - | - |")  # planned, no mark at 100k
    assert sum(bool(re.match(r"\| [A-Za-z0-9]+ \| [0-9]M \|", line)) for line in text.splitlines()) == LATER_MARKS
    # the declared comparison: nothing in, pending
    assert "No robot has seeds of both learners yet." in text
    assert table_row(text, "HalfCheetah", "not run yet", "not run yet") and table_row(text, "Hopper", "not run yet")
    assert "0 v 0 of 10" in text and "The ten-seed test is pending." in text
    assert "note: softac-below-sb3 is pending on these results; the text calls it not decided" in text
    assert "chapter 5's three seeds of each learner are not all in on both robots: Table 5.4 is not shown" in text
    # the bullets: each says it was not checked
    assert "not every Ant seed is in at 100k: 'no seed did' is not checked" in text
    assert text.count("the record bullet is not checked there") == 6
    # what a rerun costs: unknown everywhere (not 0.0), and said so, with no total
    costs = [line for line in text.splitlines() if " seed(s) to " in line]
    assert len(costs) == 7 and all(line.endswith(": unknown") for line in costs)
    assert "no run of the plan has finished yet: what a rerun costs is unknown until one has" in text
    assert "all of chapter 5" not in text
    for env_id in ROBOTS:  # the filmstrip's rows, untrained and labelled so
        assert f"{env_id:>15}: untrained (no checked exported actor)" in text
    assert "no published run records its temperature yet" in text and "no checked trained policy to follow" in text
    for env_id in ROBOTS:  # every chapter 5 experiment exports its actor (Humanoid's included)
        assert f"{env_id}: no exported actor that replays its run's evaluation yet" in text
    assert "trained, seed" not in text and animations_written(tmp_path) == []


# ---------------------------------------------------------------------------------------------- some committed
def test_with_some_robots_and_one_sb3_seed_the_chapter_says_what_those_seeds_support(monkeypatch, plan):
    """HalfCheetah and Ant with three seeds at 100k (one HalfCheetah seed by SAC.update), SB3 with one HalfCheetah seed.
    Their means lie 26% below Spinning Up's figures, as the record bullet says ("a fifth to over a quarter below"), so
    that bullet is checked on them and holds. Wrong answers it catches: a robot without runs given numbers, Ant's seeds
    below standing still left unsaid, a range shown as an interval, the record misread against Spinning Up's figure
    (by the best seed instead of the mean), the update a run took misread, a price not marked as estimated where its
    robot has no finished run, or counted from other runs than its own robot's."""
    for seed, final in enumerate([4200.0, 4600.0, 4700.0]):  # HalfCheetah: mean 4,500, 26% below Spinning Up's ~6,080
        publish(plan, "ch05-robots-100k", "HalfCheetah-v5", seed, {50_000: final / 2, 100_000: final})
    for seed, final in enumerate([460.0, 480.0, 770.0]):  # Ant: all below standing still (about 1,000); mean 570, 26%
        publish(plan, "ch05-robots-100k", "Ant-v5", seed, {50_000: final / 2, 100_000: final})  # below ~770
    publish(plan, "ch05-sb3-100k", "HalfCheetah-v5", 0, {50_000: 1400.0, 100_000: 2800.0})  # one SB3 seed
    path = plan.results_root / "mujoco" / "HalfCheetah-v5_seed2.json"  # a run from before the fused update
    meta = json.loads(path.read_text())
    meta["sac_config"].pop("fused_update")
    path.write_text(json.dumps(meta))
    text = chapter_output(monkeypatch, plan)
    # the runs: each seed with the update it took, as its metadata records it
    assert "7 published runs of chapter 5's experiments, every one with SACConfig()" in text
    assert ("softac  HalfCheetah-v5: seed 0: 100,000 steps (fused), seed 1: 100,000 steps (fused), seed 2: 100,000 "
            "steps (SAC.update)") in text
    assert "softac       Hopper-v5: not run with SACConfig() yet" in text
    assert "   SB3  HalfCheetah-v5: seed 0: 100,000 steps" in text and "SB3: no run committed yet" not in text
    assert "SB3       Hopper-v5" not in text  # an SB3 robot without a run gets no line
    # Table 5.3: Ant's three seeds below the best zero-torque episode, HalfCheetah's above it
    assert "softac on Ant-v5: 3 of 3 seeds at 100k score no more than standing still with zero torque" in text
    assert "on HalfCheetah-v5:" not in text
    cheetah = row_with(text, "HalfCheetah", "of 3")
    assert cheetah.endswith("| 4,500 (4,200 to 4,700), 3 seeds | 3 of 3 | 2,800, 1 seed | 1 of 1 |")
    assert row_with(text, "Ant", "of 3").endswith("| 570 (460 to 770), 3 seeds | 0 of 3 | not run yet | - |")
    # Table 5.7 and its headline: the means 26% below Spinning Up's figures, (6,080 - 4,500) / 6,080 and
    # (770 - 570) / 770; Ant's best seed, 770, is level with its figure, which a best-seed reading would call "around"
    assert table_row(text, "HalfCheetah", "100k") == ("| HalfCheetah | 100k | 4,500 (4,200 to 4,700), 3 seeds | "
                                                      "2,800, 1 seed | ~6,080 | 26% below |")
    assert table_row(text, "Ant", "100k").endswith("| 570 (460 to 770), 3 seeds | not run yet | ~770 | 26% below |")
    assert table_row(text, "HalfCheetah", "300k").count("not run yet") == 2
    assert "At 100k steps the mean of softac's seeds lies below Spinning Up's figure on HalfCheetah and Ant." in text
    assert "[" not in cheetah  # three seeds: a range, never an interval
    # the bullets that these seeds complete are checked (and hold); the others say they are not
    assert "not every Ant seed is in at 100k" not in text
    assert text.count("the record bullet is not checked there") == 4  # Hopper 100k and 300k, Walker2d, HalfCheetah 300k
    # the declared comparison: SB3's seed 0 is one of its runs, softac's side has none
    assert table_row(text, "HalfCheetah", "not run yet", "2,800, 1 seed") and "0 v 1 of 10" in text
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
    assert text.count("untrained (no checked exported actor)") == 5  # no actor was exported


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


# ---------------------------------------------------------------------------------------------- the declared comparison
def publish_the_comparison(plan, softac: dict, sb3: dict):
    """Every run of ``softac-below-sb3`` that ``softac`` and ``sb3`` ({robot: {seed: return at 100k}}) name."""
    reading = plan.hypotheses["softac-below-sb3"]
    for arm, values in ((reading.a, softac), (reading.b, sb3)):
        for env_id, by_seed in values.items():
            for seed, value in by_seed.items():
                key = arm.runs[env_id][seed]
                experiment = next(item.experiment for item in plan.items
                                  if item.run.key == key and item.experiment in arm.experiments)
                publish(plan, experiment, env_id, seed, {50_000: value / 2, 100_000: value})


def test_a_declared_comparison_read_as_the_text_says_prints_its_verdict(monkeypatch, plan):
    """Ten seeds a side on both robots, interleaved: not decided, as the text says, and Table 5.6 shows the verdict;
    Table 5.5 gives the IQM with its interval once both sides have eight."""
    interleaved = {env_id: {seed: 1000.0 + 10 * seed for seed in range(10)} for env_id in ("HalfCheetah-v5", "Hopper-v5")}
    shifted = {env_id: {seed: 1005.0 + 10 * seed for seed in range(10)} for env_id in interleaved}
    publish_the_comparison(plan, interleaved, shifted)
    text = chapter_output(monkeypatch, plan)
    assert "softac-below-sb3: not decided, as the text says, p = " in text and "note: softac-below-sb3" not in text
    assert "10 v 10 |" in text and "not decided: p = " in text and "complete: no loss is shown." in text
    assert "The declared test has read all its seeds." in text
    row = row_with(text, "Hopper", "10 seeds")  # Table 5.5: ten seeds a side, so the IQM and its bootstrap interval
    assert row.startswith("| Hopper | 1,045 [") and ", 10 seeds | 1,050 [" in row and row.endswith("| yes |")


def test_a_verdict_the_results_contradict_is_named_on_made_up_results(monkeypatch, plan):
    """Every SB3 seed far above every softac seed: the test decides a loss, which the text does not say. On made-up
    results the chapter names the disagreement (on the book's own it would fail instead)."""
    below = {env_id: {seed: 1000.0 + 10 * seed for seed in range(10)} for env_id in ("HalfCheetah-v5", "Hopper-v5")}
    above = {env_id: {seed: 5000.0 + 10 * seed for seed in range(10)} for env_id in below}
    publish_the_comparison(plan, below, above)
    text = chapter_output(monkeypatch, plan)
    assert "note: softac-below-sb3 is decided on these results; the text calls it not decided" in text
    assert "decided: softac ends below SB3 (a loss)." in text
