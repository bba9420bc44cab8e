"""Where each arm of chapter 7's Pendulum reuse test holds the pole: did any arm learn the new task (hold 0.3 rad)?

    OMP_NUM_THREADS=1 python benchmarks/relabel_angles.py [--episodes 5] [--out book/results/ch07_relabel_pendulum_angles.csv]

Reads the final checkpoints of the run plan's ``h-relabel-pendulum*`` runs from this machine's run folder
(``softac.lab.runs.runs_dir()``; they are not committed, so run this where the queue trained them): the source
(Pendulum-v1 at 10k), the relabelled and the stale continuations (10k new steps) and the restart (10k steps). Each
final deterministic policy runs ``--episodes`` episodes on softac/Pendulum-tilt0.3-v0 from the same start states
(reset seeds 1000, 1001, ...). Per episode it writes the return under the new reward and the pole's mean signed angle
from upright over the last 100 of the 200 steps, after the swing-up: about 0 for a policy that holds the pole upright
(the old task), about 0.3 for one that holds the new target.
"""
from __future__ import annotations

import argparse
import csv
import math
from pathlib import Path

import numpy as np

from softac.checkpoint import load_verified
from softac.envs import make_env
from softac.lab import runs
from softac.robot.relabel import relabel, reward_of, trainer_from_checkpoint

TILT = "softac/Pendulum-tilt0.3-v0"
ARMS = {"source (old task, 10k)": ("h-relabel-pendulum-source", "Pendulum-v1"),
        "relabel and continue": ("h-relabel-pendulum", TILT),
        "continue, stale rewards": ("h-relabel-pendulum-stale", TILT),
        "start over": ("h-relabel-pendulum-restart", TILT)}
SETTLED = 100  # the last steps of an episode, after the swing-up


def final_checkpoint(item) -> Path:
    folder = runs.runs_dir() / item.run.key
    path = folder / f"ckpt-{item.steps:010d}.pt"
    if not path.exists():
        raise SystemExit(f"{item.run.key}: no final checkpoint {path.name} in {folder} (run this where the queue "
                         "trained the runs)")
    return path


def held_angle(agent, episodes: int) -> list[tuple[float, float, float]]:
    """(return, mean signed angle, largest |angle|) per episode on the new task, the angles over its last SETTLED
    steps: a pole still swinging or spinning can average near 0, so the largest |angle| says whether it settled."""
    env = make_env(TILT)
    out = []
    for episode in range(episodes):
        obs, _ = env.reset(seed=1000 + episode)
        total, angles, done = 0.0, [], False
        while not done:
            obs, reward, terminated, truncated, _ = env.step(agent.act(obs, deterministic=True))
            total += float(reward)
            angles.append(math.atan2(float(obs[1]), float(obs[0])))  # obs = (cos theta, sin theta, theta dot)
            done = terminated or truncated
        out.append((total, float(np.mean(angles[-SETTLED:])), float(np.max(np.abs(angles[-SETTLED:])))))
    return out


def main(argv=None):
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--episodes", type=int, default=5)
    parser.add_argument("--out", type=Path, default=Path("book/results/ch07_relabel_pendulum_angles.csv"))
    parser.add_argument("--changes", type=Path, default=Path("book/results/ch07_relabel_pendulum_reward_change.csv"))
    args = parser.parse_args(argv)
    plan = runs.load_plan()
    changes = []
    for item in plan.items_of("h-relabel-pendulum-source"):
        buffer = trainer_from_checkpoint(load_verified(final_checkpoint(item))["trainer"], TILT).buffer
        stored = buffer.storage[:len(buffer), sum(buffer.widths[:2])].numpy().astype(np.float64)  # the reward column
        new = relabel(buffer, reward_of(TILT))
        changes.append({"seed": item.run.seed, "transitions": len(buffer),
                        "mean_abs_change": round(float(np.abs(stored - new).mean()), 4)})
    print("relabelling changed the stored rewards by "
          + ", ".join(f"{c['mean_abs_change']:.2f}" for c in changes) + " on average (per source run)")
    rows = []
    for arm, (name, env_id) in ARMS.items():
        for item in plan.items_of(name):
            state = load_verified(final_checkpoint(item))["trainer"]
            agent = trainer_from_checkpoint(state, env_id, seed=item.run.seed).agent
            for episode, (total, angle, largest) in enumerate(held_angle(agent, args.episodes)):
                rows.append({"arm": arm, "experiment": name, "seed": item.run.seed, "episode": episode,
                             "return": round(total, 3), "settled_angle": round(angle, 4),
                             "settled_max_abs_angle": round(largest, 4)})
        angles = [r["settled_angle"] for r in rows if r["arm"] == arm]
        print(f"{arm}: settled angle median {np.median(angles):+.3f} rad ({min(angles):+.3f} to {max(angles):+.3f}), "
              f"return median {np.median([r['return'] for r in rows if r['arm'] == arm]):.0f}")
    args.out.parent.mkdir(parents=True, exist_ok=True)
    with args.out.open("w", newline="") as f:
        writer = csv.DictWriter(f, fieldnames=list(rows[0]))
        writer.writeheader()
        writer.writerows(rows)
    with args.changes.open("w", newline="") as f:
        writer = csv.DictWriter(f, fieldnames=list(changes[0]))
        writer.writeheader()
        writer.writerows(changes)
    print(f"wrote {len(rows)} episodes to {args.out} and {len(changes)} source runs to {args.changes}")


if __name__ == "__main__":
    main()
