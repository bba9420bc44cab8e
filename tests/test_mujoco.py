"""Chapter 5: every robot trains with the one config; committed results parse, carry metadata, and plot."""
import csv
import json
from pathlib import Path

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt
import numpy as np
import pytest

from softac.plotting import plot_learning_curves
from softac.results import META_KEYS, RESULT_COLUMNS, at_step, load_runs
from softac.sac import SACConfig
from softac.train import train

RESULTS = Path(__file__).resolve().parents[1] / "book" / "results" / "mujoco"
TINY = SACConfig(hidden=(32, 32), batch_size=32, buffer_size=1000, random_steps=100)


@pytest.mark.parametrize("env_id", ["HalfCheetah-v5", "Hopper-v5", "Walker2d-v5", "Ant-v5", "Humanoid-v5"])
def test_each_robot_trains_a_few_hundred_steps(env_id):
    result = train(env_id, steps=250, out=None, config=TINY, eval_every=250, eval_episodes=1, progress=False)
    assert result["agent"].alpha != 1.0  # 150 updates have moved the temperature
    assert np.isfinite(result["eval"][-1]["return_mean"])


def _write_run(folder, env_id, seed, steps, values, meta_extra=None):
    with (folder / f"{env_id}_seed{seed}.csv").open("w", newline="") as f:
        writer = csv.DictWriter(f, fieldnames=list(RESULT_COLUMNS))
        writer.writeheader()
        for s, v in zip(steps, values):
            writer.writerow({"step": s, "return_mean": v, "return_std": 1, "return_min": v - 1, "return_max": v + 1, "wall_time_s": s / 10})
    meta = {k: 0 for k in META_KEYS} | {"env_id": env_id, "seed": seed} | (meta_extra or {})
    (folder / f"{env_id}_seed{seed}.json").write_text(json.dumps(meta))


def test_load_runs_aligns_seeds_and_summarises_the_seeds_that_reached_a_step(tmp_path):
    _write_run(tmp_path, "Hopper-v5", 0, [5000, 10000, 15000], [10, 20, 30])
    _write_run(tmp_path, "Hopper-v5", 1, [5000, 10000], [12, 40])
    runs = load_runs(tmp_path)
    assert list(runs["Hopper-v5"]["steps"]) == [5000, 10000, 15000]
    np.testing.assert_array_equal(runs["Hopper-v5"]["returns"], [[10, 20, 30], [12, 40, np.nan]])
    assert at_step(runs["Hopper-v5"], 10000) == (30.0, 20.0, 40.0, 2)
    assert at_step(runs["Hopper-v5"], 15000) == (30.0, 30.0, 30.0, 1)
    assert at_step(runs["Hopper-v5"], 20000) is None


def test_results_without_metadata_are_a_clear_error(tmp_path):
    _write_run(tmp_path, "Hopper-v5", 0, [5000], [10])
    (tmp_path / "Hopper-v5_seed0.json").unlink()
    with pytest.raises(ValueError, match="metadata"):
        load_runs(tmp_path)


@pytest.mark.skipif(not any(RESULTS.glob("*.csv")) if RESULTS.exists() else True,
                    reason="no MuJoCo results committed yet (benchmarks/returns.py writes them)")
def test_committed_results_parse_carry_metadata_and_plot():
    runs = load_runs(RESULTS)
    fig, ax = plt.subplots()
    for env_id, run in runs.items():
        assert run["returns"].shape == (len(run["seeds"]), len(run["steps"]))
        assert np.all(np.diff(run["steps"]) > 0) and np.all(np.isfinite(run["returns"]).any(axis=0))
        for meta in run["meta"]:
            assert meta["env_id"] == env_id and meta["sac_config"] == json.loads(json.dumps(SACConfig().__dict__ | {"hidden": list(SACConfig().hidden)}))
        plot_learning_curves(ax, run["steps"], run["returns"], label=env_id)
    assert len(ax.lines) == len(runs)
    plt.close(fig)


def test_comparison_table_puts_our_median_beside_each_mark(tmp_path):
    from softac.results import PUBLISHED, comparison_table

    _write_run(tmp_path, "Hopper-v5", 0, [50_000, 100_000], [500, 1500])
    _write_run(tmp_path, "Hopper-v5", 1, [50_000, 100_000], [400, 900])
    text = comparison_table(load_runs(tmp_path))
    hopper_100k = [line for line in text.splitlines() if line.startswith("Hopper-v5") and "100,000" in line]
    assert len(hopper_100k) == 1 and "1,200 (900 to 1,500), 2" in hopper_100k[0] and "~1,160" in hopper_100k[0]
    assert text.count("not run yet") == len(PUBLISHED) - 1
