"""The ``softac`` command (also ``python -m softac``).

A mistake in what the user asked for (a missing file, an unknown environment, a bad value) is one line on stderr,
``softac: error: ...``, and exit status 2, argparse's convention; anything else is a bug and keeps its traceback.
A subcommand reports such a mistake by raising ``CLIError``; ``main`` also turns the few library errors that can
only come from the user's input into one (see ``_as_usage_error``).
"""
from __future__ import annotations

import argparse
import json
import sys
from contextlib import contextmanager
from pathlib import Path

from softac.errors import CLIError  # defined below the lab, which raises it too


@contextmanager
def user_input(what: str):
    """Inside this block a ValueError comes from values the user typed (e.g. SACConfig's checks): a CLIError."""
    try:
        yield
    except ValueError as err:
        raise CLIError(f"{what}: {err}") from err


class _Parser(argparse.ArgumentParser):
    """argparse, but its errors (bad or missing arguments) are one line too, without the usage block."""

    def error(self, message):
        raise CLIError(f"{message} (see: {self.prog} --help)")


def _positive_int(text: str) -> int:
    try:
        value = int(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"expected a whole number, got {text!r}") from None
    if value < 1:
        raise argparse.ArgumentTypeError(f"must be at least 1, got {value}")
    return value


# A replay buffer is capped at its config's buffer_size, so a huge --steps costs no memory, only time: at the ~165
# learning steps/s of softac on HalfCheetah (2 cores, README's benchmarks) 10^9 steps take about 70 days, 1,000 times
# the papers' million. More is a typo, not an experiment, and would start a run that never ends.
MAX_STEPS = 10**9
# numpy's legacy seeding (np.random.seed, which Stable-Baselines3's set_random_seed calls) takes [0, 2**32); torch's
# manual_seed takes [0, 2**64), which leaves room for the seeds derived from it (seed + 10,000 + step for evaluation)
MAX_SEED = 2**32


def _step_count(text: str) -> int:
    value = _positive_int(text)
    if value > MAX_STEPS:
        raise argparse.ArgumentTypeError(f"at most {MAX_STEPS:,}, got {value:,}")
    return value


def _seed(text: str) -> int:
    try:
        value = int(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"expected a whole number, got {text!r}") from None
    if value < 0:
        raise argparse.ArgumentTypeError(f"must be at least 0, got {value}")
    if value >= MAX_SEED:
        raise argparse.ArgumentTypeError(f"must be below {MAX_SEED} (2**32, numpy's seeding range), got {value}")
    return value


def _threads(text: str) -> int | None:
    from softac.threads import parse_threads

    try:
        return parse_threads(text)
    except ValueError as err:
        raise argparse.ArgumentTypeError(str(err)) from None


def _grade(args) -> int:
    from softac.lab import grading

    chapters = args.chapters or list(grading.CHAPTERS)
    unknown = [c for c in chapters if c not in grading.CHAPTERS]
    if unknown:
        raise CLIError(f"unknown chapter {unknown[0]!r}; choose from {', '.join(grading.CHAPTERS)}")
    if not Path(args.target).is_dir():
        raise CLIError(f"no folder {args.target!r} to grade (--target names the folder holding chNN_*.py)")
    results = []
    for chapter in chapters:
        results += grading.grade(chapter, args.target)
    print(f"Grading {args.target}/ ...")
    print(grading.report(results))
    return 0 if all(r.status == grading.PASSED for r in results) else 1


def _train(args) -> int:
    import torch

    from softac.envs import make_env
    from softac.lab.runs import ALGORITHMS
    from softac.train import train

    env = make_env(args.env_id)  # an unknown id is a clear error now, not after the imports and set-up
    try:
        _check_trainable_spaces(env, args.env_id, args.algo)
    finally:
        env.close()
    out = Path(args.out if args.out is not None else f"runs/{args.algo}")
    existing = next(folder for folder in (out, *out.parents) if folder.exists())  # "." exists
    if not existing.is_dir():
        raise CLIError(f"--out {str(out)!r}: {str(existing)!r} is a file, not a folder")
    try:
        device = torch.device(args.device)
    except RuntimeError as err:
        raise CLIError(f"--device {args.device!r}: {err}") from None
    if device.type == "cuda" and not torch.cuda.is_available():
        raise CLIError(f"--device {args.device}: this torch build or machine has no CUDA device")
    if args.threads is not None:  # else train() tunes the count as it goes (softac.threads)
        torch.set_num_threads(args.threads)
    overrides = {}
    if args.random_steps is not None:
        overrides["random_steps"] = args.random_steps
    with user_input("invalid training settings"):
        config = ALGORITHMS[args.algo].config_class().from_dict(overrides)  # its own defaults, e.g. TD3Config
    random_steps = getattr(config, "random_steps", 0)  # PPO has no random phase
    if args.steps <= random_steps:  # every step would be a uniform random action, with no update: say so
        raise CLIError(f"--steps {args.steps} lies within {args.algo}'s random phase of {random_steps:,} steps, so "
                       "nothing would be learned: give more --steps, or a shorter --random-steps")
    # ten episodes every 1,000 steps cost HalfCheetah 10,000 evaluation steps per 1,000 trained (~10% of the time)
    eval_every = args.eval_every or max(1_000, args.steps // 20 // 1_000 * 1_000)
    diagnostics = None
    if args.diagnostics:  # chapter 9's dashboard: its columns in every row of eval.csv, and dashboard.png
        from softac.lab.dashboard import Dashboard

        if args.algo != "sac":
            raise CLIError(f"--diagnostics reads SAC's pieces (chapter 9's dashboard), not {args.algo}'s")
        diagnostics = Dashboard
    result = train(args.env_id, steps=args.steps, seed=args.seed, out=out, config=config,
                   eval_every=eval_every, eval_episodes=args.eval_episodes, device=args.device,
                   threads=args.threads, diagnostics=diagnostics)
    if diagnostics is not None:
        _save_dashboard(out, args.env_id)
    last = result["eval"][-1]
    sps = result["learning_steps_per_s"]
    print(f"{args.env_id}: final mean return {last['return_mean']:.1f} over {args.eval_episodes} episodes "
          f"after {args.steps} steps ({result['wall_time_s']:.0f} s"
          + (f", {sps:.1f} steps/s while learning, evaluations excluded" if sps else "")
          + f", {result['threads']} torch thread{'s' if result['threads'] > 1 else ''} at the end)")
    print(f"logs, learning curve and checkpoint in {out}/")
    return 0


def _save_dashboard(out: Path, env_id: str):
    """dashboard.png beside eval.csv: every panel of chapter 9's dashboard for this run."""
    import csv

    from matplotlib.figure import (
        Figure,  # no pyplot: leaves the caller's backend alone, as train's own figure does
    )

    from softac.lab.dashboard import plot_dashboard

    rows = [{k: float(v) if v not in ("", None) else float("nan") for k, v in row.items()}
            for row in csv.DictReader((out / "eval.csv").open())]
    figure = plot_dashboard({env_id: rows}, figure=Figure())
    figure.savefig(out / "dashboard.png", dpi=100)


def _check_trainable_spaces(env, env_id: str, algo: str = "sac"):
    """The spaces every learner of ``softac train`` needs (a bounded Box of actions; a flat Box of observations, or
    for sac-pixels a Dict of uint8 "pixels" and optional "joints"), checked as the learners check them, so that a
    task they cannot train (e.g. CartPole's Discrete actions) is the user's choice reported in one line, not a
    traceback from inside the trainer."""
    import numpy as np
    from gymnasium import spaces

    from softac.sac import action_bounds

    try:
        action_bounds(env.action_space)
    except (TypeError, ValueError) as err:
        raise CLIError(f"{env_id}: {err}") from None
    space = env.observation_space
    pixels = isinstance(space, spaces.Dict) and "pixels" in space.spaces and space["pixels"].dtype == np.uint8
    if algo == "sac-pixels":
        if not pixels:
            raise CLIError(f"{env_id}: sac-pixels takes a Dict observation of uint8 'pixels' (and optional 'joints'), "
                           f"got {space}; e.g. softac/PendulumPixels-v0 or softac/ClawPixels-v0")
        return
    if not isinstance(space, spaces.Box) or len(space.shape) != 1:
        hint = "; camera frames: --algo sac-pixels" if pixels else ""
        raise CLIError(f"{env_id}: softac's learners take a flat Box of observations, got {space}{hint}")


def trained_env_id(checkpoint: Path) -> str | None:
    """The environment a checkpoint was trained on, from the config.json that ``softac train`` writes beside it."""
    config_file = checkpoint.parent / "config.json"
    if not config_file.is_file():
        return None
    try:
        return json.loads(config_file.read_text())["env_id"]
    except (json.JSONDecodeError, KeyError, TypeError) as err:
        raise CLIError(f"{config_file} does not say which environment it was trained on ({err})") from None


def _load_policy(checkpoint: Path):
    import torch

    from softac.baselines import load_policy

    try:
        state = torch.load(checkpoint, map_location="cpu", weights_only=True)
    except Exception as err:  # whatever torch's unpickler raises, the user's file is not a checkpoint
        raise CLIError(f"{checkpoint} is not a softac checkpoint: torch cannot read it ({type(err).__name__})") from None
    if isinstance(state, dict) and state.get("algo") == "ppo":  # its own layout: mean network, log-std, obs statistics
        from softac.ppo import PPOAgent

        return PPOAgent.load_actor(checkpoint)
    if isinstance(state, dict) and "encoder" in state:  # SAC from pixels (chapter 11): its encoder reads the frames
        from softac.pixels import PixelSAC

        try:
            return PixelSAC.load(checkpoint)
        except (KeyError, ValueError) as err:
            raise CLIError(f"{checkpoint} is not a whole pixel-SAC checkpoint ({type(err).__name__}: {err})") from None
    needed = ("config", "obs_dim", "action_low", "action_high", "actor")
    if not isinstance(state, dict) or any(key not in state for key in needed):
        raise CLIError(f"{checkpoint} is not a softac checkpoint: it lacks {', '.join(needed)}")
    try:  # the actor is all that evaluation needs: checkpoints and exported policies, of any registered agent
        return load_policy(checkpoint)
    except ValueError as err:  # an algorithm or config this softac does not know: the file, not a bug
        raise CLIError(f"{checkpoint}: {err}") from None


def _check_spaces(agent, env, env_id: str, checkpoint: Path):
    """A clear error unless the environment's spaces are the ones the checkpoint's policy was built for."""
    import numpy as np

    if hasattr(agent, "pixel_shape"):  # SAC from pixels: frames and joint angles, not a flat observation
        space = env.observation_space
        shapes = {key: tuple(space[key].shape) for key in ("pixels", "joints") if key in getattr(space, "spaces", {})}
        wanted = {"pixels": agent.pixel_shape, **({"joints": (agent.joint_dim,)} if agent.joint_dim else {})}
        if shapes != wanted or env.action_space.shape != (agent.act_dim,):
            raise CLIError(f"{checkpoint} reads {wanted} and gives actions of shape ({agent.act_dim},), but {env_id} "
                           f"has {shapes or env.observation_space} and {env.action_space.shape}")
    else:
        obs_shape, act_shape = env.observation_space.shape, env.action_space.shape
        if obs_shape != (agent.obs_dim,) or act_shape != (agent.act_dim,):
            raise CLIError(f"{checkpoint} takes observations of shape ({agent.obs_dim},) and gives actions of shape "
                           f"({agent.act_dim},), but {env_id} has {obs_shape} and {act_shape}")
    if not (np.allclose(env.action_space.low, agent.action_low) and np.allclose(env.action_space.high, agent.action_high)):
        raise CLIError(f"{checkpoint} acts in [{agent.action_low}, {agent.action_high}], but {env_id}'s actions lie in "
                       f"[{env.action_space.low}, {env.action_space.high}]")


def _evaluate(args) -> int:
    from softac.envs import make_env
    from softac.train import evaluate

    checkpoint = Path(args.checkpoint)
    if checkpoint.is_dir() and (checkpoint / "checkpoint.pt").is_file():  # a run's folder, as softac train wrote it
        checkpoint = checkpoint / "checkpoint.pt"
    if not checkpoint.is_file():
        raise CLIError(f"no checkpoint file {str(checkpoint)!r}")
    trained_on = trained_env_id(checkpoint)
    env_id = args.env_id or trained_on
    if env_id is None:
        raise CLIError(f"no config.json beside {checkpoint} says which environment it was trained on; "
                       f"name one: softac evaluate {checkpoint} ENV_ID")
    if trained_on is not None and env_id != trained_on:
        print(f"softac: warning: {checkpoint} was trained on {trained_on} (its config.json); evaluating it on "
              f"{env_id} as asked", file=sys.stderr)
    agent = _load_policy(checkpoint)
    env = make_env(env_id)
    _check_spaces(agent, env, env_id, checkpoint)
    returns = evaluate(agent, env, args.episodes, seed=args.seed)
    print(f"{env_id}: mean return {returns.mean():.1f} (min {returns.min():.1f}, max {returns.max():.1f}) "
          f"over {args.episodes} deterministic episodes")
    return 0


def _trainable_algorithms() -> list[str]:
    """The run plan's algorithms that softac's own training loop runs (sb3-sac is not one), without importing torch."""
    from softac.lab import runs

    return [name for name, algorithm in runs.ALGORITHMS.items()
            if algorithm.factory is runs.softac_trainer or name in ("ppo", "sac-pixels")]


def build_parser() -> argparse.ArgumentParser:
    parser = _Parser(prog="softac", description="Soft Actor-Critic: the book's reference implementation.")
    sub = parser.add_subparsers(dest="command", metavar="COMMAND", parser_class=_Parser)

    p = sub.add_parser("train", help="train SAC (or --algo) on a Gymnasium task (default: Pendulum-v1, a few minutes)")
    p.add_argument("env_id", nargs="?", default="Pendulum-v1")
    p.add_argument("--algo", choices=_trainable_algorithms(), default="sac",
                   help="the learner, with its own paper's defaults (default: sac)")
    p.add_argument("--steps", type=_step_count, default=15_000, help="environment steps (default 15000)")
    p.add_argument("--seed", type=_seed, default=0)
    p.add_argument("--out", default=None, help="output folder (default runs/ALGO)")
    p.add_argument("--eval-every", type=_positive_int, default=None,
                   help="steps between evaluations (default: 1,000, or a twentieth of --steps when that is more)")
    p.add_argument("--eval-episodes", type=_positive_int, default=10)
    p.add_argument("--random-steps", type=int, default=None,
                   help="override the random warm-up (default: the algorithm's own, SAC's 5000)")
    p.add_argument("--device", default="cpu", help="cpu or cuda")
    p.add_argument("--diagnostics", action="store_true",
                   help="SAC only: chapter 9's dashboard in every evaluation row of eval.csv (temperature, entropy "
                        "against its target, critic against the soft Monte-Carlo return, TD error, gradient norms, "
                        "saturated actions, log-std at its bounds, replay ratio), plotted in dashboard.png")
    p.add_argument("--threads", type=_threads, default=None, metavar="N|auto",
                   help="torch CPU threads (default auto: measured as it trains, one per core unless the machine "
                        "is busy, when one is faster; OMP_NUM_THREADS, if set, fixes it instead)")
    p.set_defaults(func=_train)

    p = sub.add_parser("evaluate", help="evaluate a saved checkpoint with the deterministic policy")
    p.add_argument("checkpoint", help="a checkpoint file (or the folder softac train wrote it to)")
    p.add_argument("env_id", nargs="?", default=None,
                   help="default: the environment it was trained on (the config.json beside the checkpoint)")
    p.add_argument("--episodes", type=_positive_int, default=10)
    p.add_argument("--seed", type=_seed, default=0)
    p.set_defaults(func=_evaluate)

    p = sub.add_parser("grade", help="grade your exercises (exercises/chNN_*.py) against the book's checks")
    p.add_argument("chapters", nargs="*", help="chapters to grade, e.g. ch01 (default: all)")
    p.add_argument("--target", default="exercises", help="folder holding chNN_*.py (default: exercises)")
    p.set_defaults(func=_grade)

    from softac.lab.findings import (
        add_cli as add_findings_cli,  # softac runs hypotheses: the declared comparisons
    )
    from softac.lab.runs import (
        add_cli as add_runs_cli,  # the run queue: softac runs status | work
    )

    add_findings_cli(add_runs_cli(sub))
    from softac.lab.site import (
        add_cli as add_book_cli,  # the book as a website: softac book build | check
    )

    add_book_cli(sub)
    return parser


def _as_usage_error(err: Exception, args) -> CLIError | None:
    """The library errors that can only be the user's mistake, as a CLIError; None for everything else (bugs)."""
    import gymnasium as gym

    from softac.envs import UnknownEnvironment

    if isinstance(err, CLIError):
        return err
    if isinstance(err, (UnknownEnvironment, gym.error.UnregisteredEnv)):
        return CLIError(str(err))
    if isinstance(err, (FileNotFoundError, NotADirectoryError, IsADirectoryError)) and err.filename is not None:
        given = {str(Path(v)) for v in vars(args).values() if isinstance(v, str)} if args is not None else set()
        if str(Path(err.filename)) in given:  # a path the user typed; a missing file of our own stays a bug
            return CLIError(f"{err.strerror}: {err.filename!r}")
    return None


def main(argv=None) -> int:
    parser = build_parser()
    args = None
    try:
        args = parser.parse_args(argv)
        if args.command is None:
            parser.print_help()
            return 0
        return args.func(args)
    except Exception as err:
        usage_error = _as_usage_error(err, args)
        if usage_error is None:
            raise
        print(f"softac: error: {' '.join(str(usage_error).split())}", file=sys.stderr)
        return 2


if __name__ == "__main__":
    sys.exit(main())
