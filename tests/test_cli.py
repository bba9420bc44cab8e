"""The softac command: a user's mistake is one line, `softac: error: ...`, and exit 2; a bug keeps its traceback;
`softac evaluate CHECKPOINT` evaluates on the environment the checkpoint was trained on."""
import json
import subprocess
import sys
from pathlib import Path

import gymnasium as gym
import numpy as np
import pytest
from cli_helpers import one_error_line

from softac import cli
from softac.cli import main
from softac.sac import SAC, SACConfig

ROOT = Path(__file__).resolve().parents[1]
TINY = SACConfig(hidden=(8, 8), batch_size=4, buffer_size=10)


def _checkpoint(folder: Path, env_id: str | None, obs_dim=3, low=(-2.0,), high=(2.0,)) -> Path:
    """An untrained agent saved as softac train saves one; config.json beside it names env_id (None: no file)."""
    folder.mkdir(parents=True, exist_ok=True)
    SAC(obs_dim, np.array(low), np.array(high), TINY).save(folder / "checkpoint.pt")
    if env_id is not None:
        (folder / "config.json").write_text(json.dumps({"env_id": env_id, "steps": 1, "seed": 0}))
    return folder / "checkpoint.pt"


def test_evaluate_without_an_env_id_uses_the_one_in_config_json(tmp_path, capsys):
    checkpoint = _checkpoint(tmp_path / "run", "MountainCarContinuous-v0", obs_dim=2, low=(-1.0,), high=(1.0,))
    assert main(["evaluate", str(checkpoint), "--episodes", "1"]) == 0
    captured = capsys.readouterr()
    assert captured.out.startswith("MountainCarContinuous-v0: mean return") and captured.err == ""
    assert main(["evaluate", str(tmp_path / "run"), "--episodes", "1"]) == 0  # the run's folder works too
    assert capsys.readouterr().out.startswith("MountainCarContinuous-v0:")


def test_another_env_id_with_the_same_spaces_warns_then_evaluates(tmp_path, capsys):
    gym.register("SoftacTest/PendulumCopy-v0", entry_point="gymnasium.envs.classic_control.pendulum:PendulumEnv",
                 max_episode_steps=200)
    checkpoint = _checkpoint(tmp_path, "Pendulum-v1")
    assert main(["evaluate", str(checkpoint), "SoftacTest/PendulumCopy-v0", "--episodes", "1"]) == 0
    captured = capsys.readouterr()
    assert "warning" in captured.err and "trained on Pendulum-v1" in captured.err
    assert captured.out.startswith("SoftacTest/PendulumCopy-v0: mean return")


def test_evaluating_on_an_environment_with_other_shapes_isone_error_line(tmp_path, capsys):
    checkpoint = _checkpoint(tmp_path, "Pendulum-v1")
    assert main(["evaluate", str(checkpoint), "HalfCheetah-v5"]) == 2
    line = one_error_line(capsys)
    assert "(3,)" in line and "(17,)" in line and "HalfCheetah-v5" in line


def test_evaluating_on_an_environment_with_other_action_bounds_isone_error_line(tmp_path, capsys):
    checkpoint = _checkpoint(tmp_path, None, obs_dim=2, low=(-2.0,), high=(2.0,))  # MountainCar acts in [-1, 1]
    assert main(["evaluate", str(checkpoint), "MountainCarContinuous-v0"]) == 2
    assert "actions lie in" in one_error_line(capsys)


@pytest.mark.parametrize("argv, says", [
    (["evaluate", "missing.pt"], "no checkpoint file 'missing.pt'"),
    (["evaluate", "missing.pt", "Pendulum-v1"], "no checkpoint file"),
    (["train", "Pendulum-v9"], "It provides versioned environments: [ `v1` ]"),
    (["train", "Hopper-v3"], "gymnasium-robotics"),
    (["train", "--steps", "0"], "--steps: must be at least 1, got 0"),
    (["train", "--steps", "ten"], "--steps: expected a whole number, got 'ten'"),
    (["train", "--eval-episodes", "-1"], "--eval-episodes: must be at least 1"),
    (["train", "--random-steps", "-5"], "invalid SACConfig: random_steps must be >= 0, got -5"),
    (["train", "--device", "tpu"], "--device 'tpu'"),
    (["train", "--steps", "5000"], "--steps 5000 lies within sac's random phase of 5,000 steps"),
    (["train", "Hopper-v5", "--algo", "td3", "--steps", "15000"], "td3's random phase of 25,000 steps"),
    (["grade", "ch99"], "unknown chapter 'ch99'"),
    (["grade", "--target", "no/such/folder"], "no folder 'no/such/folder'"),
    (["evaluate"], "the following arguments are required: checkpoint"),
    (["frobnicate"], "invalid choice: 'frobnicate'"),
])
def test_a_user_mistake_is_one_line_and_exit_2(argv, says, capsys):
    assert main(argv) == 2
    assert says in one_error_line(capsys)


def test_an_unknown_env_id_for_evaluate_is_one_line(tmp_path, capsys):
    assert main(["evaluate", str(_checkpoint(tmp_path, "Pendulum-v1")), "Pendulum-v9"]) == 2
    assert "unknown environment 'Pendulum-v9'" in one_error_line(capsys)


def test_a_file_that_is_not_a_checkpoint_is_one_line(tmp_path, capsys):
    (tmp_path / "notes.txt").write_text("not a checkpoint")
    assert main(["evaluate", str(tmp_path / "notes.txt"), "Pendulum-v1"]) == 2
    assert "is not a softac checkpoint" in one_error_line(capsys)


def test_a_checkpoint_without_config_json_asks_for_the_env_id(tmp_path, capsys):
    assert main(["evaluate", str(_checkpoint(tmp_path, None))]) == 2
    assert "name one: softac evaluate" in one_error_line(capsys)


def test_a_missing_file_the_user_named_is_one_line_but_a_missing_file_of_ours_is_a_traceback(tmp_path, monkeypatch, capsys):
    monkeypatch.setattr(cli, "_evaluate", lambda args: open(args.checkpoint))  # a subcommand that opens its argument
    assert main(["evaluate", str(tmp_path / "absent.pt")]) == 2
    assert "absent.pt" in one_error_line(capsys)
    monkeypatch.setattr(cli, "_evaluate", lambda args: open(tmp_path / "softac-internal-asset.xml"))
    with pytest.raises(FileNotFoundError):
        main(["evaluate", str(tmp_path / "absent.pt")])


def test_a_bug_inside_a_subcommand_keeps_its_traceback(tmp_path, monkeypatch):
    import softac.train

    def broken_evaluate(*args, **kwargs):
        raise ValueError("a bug, not the user's input")

    monkeypatch.setattr(softac.train, "evaluate", broken_evaluate)
    with pytest.raises(ValueError, match="a bug"):
        main(["evaluate", str(_checkpoint(tmp_path, "Pendulum-v1"))])


def test_cli_error_raised_in_any_subcommand_is_one_line(monkeypatch, capsys):
    def subcommand(args):
        raise cli.CLIError("the run queue has no run named 'x'")

    monkeypatch.setattr(cli, "_grade", subcommand)
    assert main(["grade"]) == 2
    assert one_error_line(capsys) == "softac: error: the run queue has no run named 'x'"


def test_train_then_evaluate_finds_the_environment_by_itself(tmp_path, capsys):
    out = tmp_path / "run"
    assert main(["train", "Pendulum-v1", "--steps", "60", "--random-steps", "30", "--eval-every", "60",
                 "--eval-episodes", "1", "--out", str(out)]) == 0
    assert json.loads((out / "config.json").read_text())["env_id"] == "Pendulum-v1"
    capsys.readouterr()
    assert main(["evaluate", str(out / "checkpoint.pt"), "--episodes", "1"]) == 0
    assert capsys.readouterr().out.startswith("Pendulum-v1: mean return")


def test_python_dash_m_softac_on_a_missing_checkpoint_exits_2_with_one_stderr_line(tmp_path):
    done = subprocess.run([sys.executable, "-m", "softac", "evaluate", "missing.pt"], cwd=tmp_path,
                          capture_output=True, text=True, timeout=120)
    assert done.returncode == 2
    assert done.stderr.splitlines() == ["softac: error: no checkpoint file 'missing.pt'"]
    assert done.stdout == ""
