"""Returns of softac's SAC on Gymnasium's MuJoCo robots: environments x seeds x steps, resumable.

    python benchmarks/returns.py --envs HalfCheetah-v5 Hopper-v5 --seeds 0 1 2 --steps 100000 [--threads 1]

Every 5k steps the deterministic policy is evaluated for 10 episodes. Each run writes
book/results/mujoco/<env>_seed<k>.csv (step, return_mean, return_std, return_min, return_max, wall_time_s)
and <env>_seed<k>.json (config, softac and torch versions, CPU, steps/s, wall time, the command).
A checkpoint (agent, replay buffer, RNG) is kept under runs/returns/ every 10k steps: a stopped run resumes
from its last checkpoint (with a fresh episode), and a finished run is skipped.
"""
import argparse
import csv
import json
import platform
import sys
import time
from dataclasses import asdict
from pathlib import Path

import gymnasium as gym
import torch
from tqdm.auto import tqdm

import softac
from softac.sac import SACConfig
from softac.train import Trainer, evaluate

ROOT = Path(__file__).resolve().parents[1]
RESULTS = ROOT / "book" / "results" / "mujoco"
CHECKPOINTS = ROOT / "runs" / "returns"
FIELDS = ["step", "return_mean", "return_std", "return_min", "return_max", "wall_time_s"]


def read_rows(path: Path) -> list[dict]:
    return list(csv.DictReader(path.open())) if path.exists() else []


def run(env_id: str, seed: int, steps: int, eval_every: int, checkpoint_every: int, progress: bool):
    RESULTS.mkdir(parents=True, exist_ok=True)
    CHECKPOINTS.mkdir(parents=True, exist_ok=True)
    name = f"{env_id}_seed{seed}"
    csv_path, meta_path, ckpt = RESULTS / f"{name}.csv", RESULTS / f"{name}.json", CHECKPOINTS / f"{name}.pt"
    rows = read_rows(csv_path)
    if rows and int(rows[-1]["step"]) >= steps:
        print(f"{name}: already finished ({rows[-1]['return_mean']} at {rows[-1]['step']})")
        return
    config = SACConfig()
    trainer = Trainer(env_id, seed=seed, config=config, capacity=steps)
    wall_before = 0.0
    if ckpt.exists():
        trainer.load(ckpt)
        rows = [r for r in rows if int(r["step"]) <= trainer.step_count]
        wall_before = float(rows[-1]["wall_time_s"]) if rows else 0.0
        print(f"{name}: resuming from step {trainer.step_count}")
    else:
        rows = []
    eval_env = gym.make(env_id)
    start = time.perf_counter()
    bar = tqdm(total=steps, initial=trainer.step_count, desc=name, disable=not progress, mininterval=5)
    while trainer.step_count < steps:
        trainer.step()
        bar.update(1)
        step = trainer.step_count
        if step % eval_every == 0:
            returns = evaluate(trainer.agent, eval_env, 10, seed=seed + 10_000 + step)
            rows.append({"step": step, "return_mean": round(float(returns.mean()), 2),
                         "return_std": round(float(returns.std()), 2), "return_min": round(float(returns.min()), 2),
                         "return_max": round(float(returns.max()), 2),
                         "wall_time_s": round(wall_before + time.perf_counter() - start, 1)})
            bar.set_postfix(eval=rows[-1]["return_mean"])
        if step % checkpoint_every == 0 or step == steps:
            trainer.save(ckpt)
            with csv_path.open("w", newline="") as f:  # the CSV is written with the checkpoint: they agree
                writer = csv.DictWriter(f, fieldnames=FIELDS)
                writer.writeheader()
                writer.writerows(rows)
    bar.close()
    wall = wall_before + time.perf_counter() - start
    meta = {"env_id": env_id, "seed": seed, "steps": steps, "eval_every": eval_every, "eval_episodes": 10,
            "evaluation": "deterministic action (tanh of the mean), mean of 10 episodes",
            "sac_config": asdict(config), "softac_version": softac.__version__, "torch": torch.__version__,
            "gymnasium": gym.__version__, "threads": torch.get_num_threads(), "cpu": platform.processor() or platform.machine(),
            "wall_time_s": round(wall, 1), "env_steps_per_s": round(steps / wall, 1),
            "command": "python " + " ".join(sys.argv)}
    meta_path.write_text(json.dumps(meta, indent=2) + "\n")
    print(f"{name}: final return {rows[-1]['return_mean']} after {steps} steps, {wall / 60:.0f} min")


def main():
    parser = argparse.ArgumentParser()
    parser.add_argument("--envs", nargs="+", default=["HalfCheetah-v5", "Hopper-v5", "Walker2d-v5", "Ant-v5"])
    parser.add_argument("--seeds", nargs="+", type=int, default=[0, 1, 2])
    parser.add_argument("--steps", type=int, default=100_000)
    parser.add_argument("--eval-every", type=int, default=5_000)
    parser.add_argument("--checkpoint-every", type=int, default=10_000)
    parser.add_argument("--threads", type=int, default=1)
    parser.add_argument("--no-progress", action="store_true")
    args = parser.parse_args()
    torch.set_num_threads(args.threads)
    for env_id in args.envs:
        for seed in args.seeds:
            run(env_id, seed, args.steps, args.eval_every, args.checkpoint_every, not args.no_progress)


if __name__ == "__main__":
    main()
