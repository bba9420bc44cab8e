"""softac.lab.dashboard: chapter 9's readings leave the training bit for bit as it was, read the book's equations
rather than the learner's own code, count what they say they count, and come out of the run queue (``dashboard =
true``, ``bug = "..."``) and ``softac train --diagnostics``."""
import csv
import json
import math
import textwrap

import numpy as np
import pytest
import torch
from scipy.stats import norm

from softac.lab import runs
from softac.checkpoint import load_verified
from softac.distributions import LOG_STD_MAX
from softac.envs import make_env
from softac.lab import bugs, dashboard
from softac.lab.dashboard import COLUMNS, Dashboard
from softac.sac import SACConfig
from softac.train import Trainer

SMALL = dict(hidden=(32, 32), batch_size=32, buffer_size=2_000, random_steps=100)


def trained(config: SACConfig, steps: int, read_every: int | None, bug: str | None = None, seed: int = 0):
    """A trainer stepped ``steps`` times, the dashboard read every ``read_every`` steps (None: never attached)."""
    torch.set_num_threads(1)
    trainer = Trainer("Pendulum-v1", seed=seed, config=config)
    if bug is not None:
        bugs.plant(trainer, bug)
    board, env, rows = (Dashboard(trainer, episodes=2) if read_every else None), make_env("Pendulum-v1"), []
    for _ in range(steps):
        trainer.step()
        if board is not None and trainer.step_count % read_every == 0:
            rows.append(board(trainer.step_count, env))
    return trainer, rows


def state_of(trainer) -> dict:
    """Every tensor of the training's state: weights, optimisers, buffer, generators."""
    state = trainer.state_dict()
    flat = {}

    def walk(prefix, value):
        if isinstance(value, dict):
            for key, inner in value.items():
                walk(f"{prefix}/{key}", inner)
        elif isinstance(value, torch.Tensor):
            flat[prefix] = value
        else:
            flat[prefix] = value
    walk("", state)
    return flat


@pytest.mark.parametrize("fused", [False, True])
def test_the_dashboard_leaves_the_training_bit_for_bit_as_it_was(fused):
    config = SACConfig(**SMALL, fused_update=fused)
    plain, _ = trained(config, 300, None)
    read, rows = trained(config, 300, 50)
    assert len(rows) == 6
    a, b = state_of(plain), state_of(read)
    assert a.keys() == b.keys()
    different = [k for k in a if not (torch.equal(a[k], b[k]) if isinstance(a[k], torch.Tensor) else a[k] == b[k])]
    assert different == []


def test_every_column_is_read_once_the_learner_learns_and_the_replay_ratio_counts_its_updates():
    _, rows = trained(SACConfig(**SMALL, fused_update=False, updates_per_step=2), 300, 100)
    first, later = rows[0], rows[1:]
    assert list(first) == list(COLUMNS)
    assert first["replay_ratio"] == 0.0 and math.isnan(first["alpha_used"])  # the random phase: no update yet
    for row in later:
        assert row["replay_ratio"] == 2.0  # two gradient steps per environment step, counted
        assert all(math.isfinite(row[c]) for c in COLUMNS), row
    # the soft return's episodes run past Pendulum's 200-step limit by H = 459: the first 201 states of each count
    assert all(row["mc_states"] == 2 * 201 for row in rows)
    assert rows[-1]["bias"] == pytest.approx(rows[-1]["q_estimate"] - rows[-1]["soft_mc_return"], abs=2e-3)


def test_saturation_and_the_clamped_log_std_on_a_hand_case():
    """mean 5 and a raw log-std of 3 everywhere: the clamp holds log sigma at 2 (every coordinate), and
    |tanh(5 + e^2 eps)| > 0.99 with probability 1 - P(-7.647 < e^2 eps < -2.353), for 256 x 4 samples."""
    trainer = Trainer("Pendulum-v1", seed=0, config=SACConfig(**SMALL, fused_update=False))
    for _ in range(50):
        trainer.step()
    last = trainer.agent.actor.net[-1]
    with torch.no_grad():
        last.weight.zero_()
        last.bias.copy_(torch.tensor([5.0, 3.0]))  # [mean, raw log_std]
    columns = Dashboard(trainer).probe_columns(50, alpha=1.0)
    assert columns["log_std_at_bound"] == 1.0 and columns["log_std_mean"] == LOG_STD_MAX
    edge = math.atanh(dashboard.SATURATION)
    sigma = math.exp(LOG_STD_MAX)
    p = 1 - (norm.cdf((edge - 5) / sigma) - norm.cdf((-edge - 5) / sigma))
    n = dashboard.PROBE_BATCH * dashboard.SAMPLES_PER_STATE
    assert abs(columns["saturated"] - p) < 5 * math.sqrt(p * (1 - p) / n)


def test_the_entropy_is_the_books_and_the_learners_own_is_read_beside_it():
    """A planted log-probability bug changes the learner's own entropy, not the dashboard's measured one: the same
    weights and draws give the same measured entropy with the bug and without it."""
    config = SACConfig(**SMALL, fused_update=False)
    healthy, rows = trained(config, 300, 150)
    planted, planted_rows = trained(config, 300, 150, bug="no-tanh-correction")
    planted.agent.actor.load_state_dict(healthy.agent.actor.state_dict())
    planted.agent.critic.load_state_dict(healthy.agent.critic.state_dict())
    planted.buffer.load_state_dict(healthy.buffer.state_dict())
    book, own = Dashboard(healthy).probe_columns(300, 0.5), Dashboard(planted).probe_columns(300, 0.5)
    assert book["entropy"] == own["entropy"] and book["saturated"] == own["saturated"]
    assert book["grad_actor"] != own["grad_actor"]  # its own losses are read: the bug's gradient
    assert planted_rows[-1]["entropy_learner"] > planted_rows[-1]["entropy"] + 1.0  # sees more entropy than there is


def test_a_dashboard_attached_before_a_bug_that_replaces_the_update_still_counts_it():
    trainer = Trainer("Pendulum-v1", seed=0, config=SACConfig(**SMALL, fused_update=False))
    board = Dashboard(trainer, episodes=1)
    bugs.plant(trainer, "frozen-target")
    assert trainer.update is board.counted and board.counted.inner == trainer.agent.update
    for _ in range(150):
        trainer.step()
    assert board(150, make_env("Pendulum-v1"))["replay_ratio"] == pytest.approx(50 / 150, abs=1e-4)


def test_the_dashboard_refuses_what_it_cannot_read():
    from softac.baselines import TD3Config

    with pytest.raises(TypeError, match="Trainer of SAC"):
        Dashboard(Trainer("Pendulum-v1", config=TD3Config(hidden=(8, 8), buffer_size=100, batch_size=8)))
    with pytest.raises(ValueError, match="episodes"):
        Dashboard(Trainer("Pendulum-v1", config=SACConfig(**SMALL)), episodes=0)


# ---------------------------------------------------------------------------------------------- the run queue
def _plan(folder, options: str, config: str = "fused_update = false, ") -> runs.Plan:
    folder.mkdir(parents=True, exist_ok=True)
    (folder / "plan.toml").write_text(textwrap.dedent(f"""\
        [[experiment]]
        name = "tiny"
        chapter = 9
        results = "tiny"
        envs = ["Pendulum-v1"]
        seeds = [0]
        steps = 300
        eval_every = 100
        eval_episodes = 2
        checkpoint_every = 1000
        config = {{ {config}hidden = [32, 32], random_steps = 150, batch_size = 32, buffer_size = 2000 }}
        """) + options)
    return runs.load_plan(folder / "plan.toml", folder / "results")


def test_the_queue_plants_the_bug_and_writes_the_dashboard_into_every_row(tmp_path):
    torch.set_num_threads(1)
    plan = _plan(tmp_path, 'bug = "frozen-target"\ndashboard = true\n')
    run = plan.runs["tiny/Pendulum-v1_seed0"]
    assert run.fingerprint()["bug"] == "frozen-target" and run.fingerprint()["dashboard"] is True
    assert runs.training_fingerprint(run)["bug"] == "frozen-target"  # no hypothesis pools it with a healthy run
    assert runs.pack_key(run) is None
    runs.work_on(run, 300, runs.Stop(), plan.results_root, tmp_path / "runs")
    rows = list(csv.DictReader((plan.results_root / "tiny" / "Pendulum-v1_seed0.csv").open()))
    assert len(rows) == 3 and all(c in rows[0] for c in COLUMNS)
    assert [float(r["replay_ratio"]) for r in rows] == [0.0, 0.5, 1.0]
    state = load_verified(sorted((tmp_path / "runs" / "tiny" / "Pendulum-v1_seed0").glob("ckpt-*.pt"))[-1])
    agent = state["trainer"]["agent"]
    assert all(torch.equal(agent["critic_target"][k], _initial_target()[k]) for k in agent["critic_target"])
    meta = (plan.results_root / "tiny" / "Pendulum-v1_seed0.json").read_text()
    assert "probe batch" in meta
    assert json.loads(meta)["bug"] == "frozen-target"  # the published metadata names the bug (no fingerprint there)


def _initial_target() -> dict:
    from softac.sac import SAC

    env = make_env("Pendulum-v1")
    config = SACConfig(fused_update=False, hidden=(32, 32), random_steps=150, batch_size=32, buffer_size=2000)
    return SAC.for_env(env, config, seed=0).critic_target.state_dict()


@pytest.mark.parametrize("options, config, says", [
    ('bug = "no-such-bug"\n', "fused_update = false, ", "unknown bug 'no-such-bug'"),
    ('bug = "mean-of-twins"\n', "", "set config = { fused_update = false }"),
    ('algo = "td3"\nbug = "mean-of-twins"\n', "", "bugs are planted into SAC"),
    ('algo = "td3"\ndashboard = true\n', "", "dashboard = true, but it does not apply to 'td3'"),
])
def test_a_bug_or_dashboard_the_queue_cannot_plant_is_refused_naming_the_line(tmp_path, options, config, says):
    with pytest.raises(runs.PlanError) as err:
        _plan(tmp_path, options, config)
    assert says in str(err.value) and "line" in str(err.value)


def test_softac_train_writes_the_dashboard_with_diagnostics(tmp_path):
    from softac.cli import main

    out = tmp_path / "run"
    assert main(["train", "Pendulum-v1", "--steps", "600", "--random-steps", "300", "--eval-every", "300",
                 "--eval-episodes", "1", "--threads", "1", "--diagnostics", "--out", str(out)]) == 0
    rows = list(csv.DictReader((out / "eval.csv").open()))
    assert len(rows) == 2 and all(c in rows[0] for c in COLUMNS) and float(rows[1]["replay_ratio"]) == 1.0
    assert (out / "dashboard.png").stat().st_size > 0


def test_a_step_that_no_seed_read_is_a_gap_in_the_plot_not_a_warning():
    """During the random warm-up no seed has a TD error or gradient: the median over seeds there is a gap, and the
    figure is drawn without numpy's all-NaN warning (it used to print under every gallery figure)."""
    import warnings

    import matplotlib
    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    rows = [{"seed": seed, "step": step, "return_mean": -1000.0 + step / 10,
             **{column: (float("nan") if step == 1000 else 1.0) for column in COLUMNS}}
            for seed in (0, 1, 2) for step in (1000, 2000, 3000)]
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        fig = dashboard.plot_dashboard({"healthy": rows, "bug": rows}, reference="healthy")
    median = fig.axes[list(dashboard.PANELS).index("td_error")].get_lines()[0].get_ydata()
    assert np.isnan(median[0]) and list(median[1:]) == [1.0, 1.0]
    plt.close(fig)
