"""The ``softac`` command (also ``python -m softac``)."""
from __future__ import annotations

import argparse
import sys


def _grade(args) -> int:
    from softac import grading

    chapters = args.chapters or list(grading.CHAPTERS)
    results = []
    for chapter in chapters:
        if chapter not in grading.CHAPTERS:
            print(f"unknown chapter {chapter!r}; choose from {', '.join(grading.CHAPTERS)}", file=sys.stderr)
            return 2
        results += grading.grade(chapter, args.target)
    print(f"Grading {args.target}/ ...")
    print(grading.report(results))
    return 0 if all(r.status == grading.PASSED for r in results) else 1


def _train(args) -> int:
    import torch

    from softac.sac import SACConfig
    from softac.train import train

    if args.threads:
        torch.set_num_threads(args.threads)
    overrides = {}
    if args.random_steps is not None:
        overrides["random_steps"] = args.random_steps
    config = SACConfig(**overrides)
    result = train(args.env_id, steps=args.steps, seed=args.seed, out=args.out, config=config,
                   eval_every=args.eval_every, eval_episodes=args.eval_episodes, device=args.device)
    last = result["eval"][-1]
    sps = result["learning_steps_per_s"]
    print(f"{args.env_id}: final mean return {last['return_mean']:.1f} over {args.eval_episodes} episodes "
          f"after {args.steps} steps ({result['wall_time_s']:.0f} s"
          + (f", {sps:.1f} steps/s while learning" if sps else "") + ")")
    print(f"logs, learning curve and checkpoint in {args.out}/")
    return 0


def _evaluate(args) -> int:
    import gymnasium as gym

    from softac.sac import SAC
    from softac.train import evaluate

    agent = SAC.load(args.checkpoint)
    returns = evaluate(agent, gym.make(args.env_id), args.episodes, seed=args.seed)
    print(f"{args.env_id}: mean return {returns.mean():.1f} (min {returns.min():.1f}, max {returns.max():.1f}) "
          f"over {args.episodes} deterministic episodes")
    return 0


def build_parser() -> argparse.ArgumentParser:
    parser = argparse.ArgumentParser(prog="softac", description="Soft Actor-Critic: the book's reference implementation.")
    sub = parser.add_subparsers(dest="command", metavar="COMMAND")

    p = sub.add_parser("train", help="train SAC on a Gymnasium task (default: Pendulum-v1, a few minutes)")
    p.add_argument("env_id", nargs="?", default="Pendulum-v1")
    p.add_argument("--steps", type=int, default=15_000, help="environment steps (default 15000)")
    p.add_argument("--seed", type=int, default=0)
    p.add_argument("--out", default="runs/sac", help="output folder (default runs/sac)")
    p.add_argument("--eval-every", type=int, default=1_000)
    p.add_argument("--eval-episodes", type=int, default=10)
    p.add_argument("--random-steps", type=int, default=None, help="override the random warm-up (default 5000)")
    p.add_argument("--device", default="cpu", help="cpu or cuda")
    p.add_argument("--threads", type=int, default=None, help="torch CPU threads")
    p.set_defaults(func=_train)

    p = sub.add_parser("evaluate", help="evaluate a saved checkpoint with the deterministic policy")
    p.add_argument("checkpoint")
    p.add_argument("env_id")
    p.add_argument("--episodes", type=int, default=10)
    p.add_argument("--seed", type=int, default=0)
    p.set_defaults(func=_evaluate)

    p = sub.add_parser("grade", help="grade your exercises (exercises/chNN_*.py) against the book's checks")
    p.add_argument("chapters", nargs="*", help="chapters to grade, e.g. ch01 (default: all)")
    p.add_argument("--target", default="exercises", help="folder holding chNN_*.py (default: exercises)")
    p.set_defaults(func=_grade)

    return parser


def main(argv=None) -> int:
    parser = build_parser()
    args = parser.parse_args(argv)
    if args.command is None:
        parser.print_help()
        return 0
    return args.func(args)


if __name__ == "__main__":
    sys.exit(main())
