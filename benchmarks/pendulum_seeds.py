"""Pendulum-v1, 5 seeds x 15k steps with the default SACConfig: prints each seed's final return.

    python benchmarks/pendulum_seeds.py [--seeds 5] [--steps 15000] [--threads 1]

Results go to book/results/pendulum_sac.csv (step, seed, return_mean, alpha); finished seeds are skipped
on a rerun, so an interrupted benchmark resumes where it stopped.
"""
import argparse
import csv
import statistics
import time
from pathlib import Path

import torch

from softac.sac import SACConfig
from softac.train import train

RESULTS = Path(__file__).resolve().parents[1] / "book" / "results" / "pendulum_sac.csv"


def main():
    parser = argparse.ArgumentParser()
    parser.add_argument("--seeds", type=int, default=5)
    parser.add_argument("--steps", type=int, default=15_000)
    parser.add_argument("--threads", type=int, default=1)
    args = parser.parse_args()
    torch.set_num_threads(args.threads)
    RESULTS.parent.mkdir(parents=True, exist_ok=True)
    done = set()
    if RESULTS.exists():
        done = {int(r["seed"]) for r in csv.DictReader(RESULTS.open()) if int(r["step"]) == args.steps}
    for seed in range(args.seeds):
        if seed in done:
            continue
        start = time.perf_counter()
        result = train("Pendulum-v1", steps=args.steps, seed=seed, out=None, config=SACConfig(),
                       eval_every=1000, eval_episodes=10, progress=False)
        new = not RESULTS.exists()
        with RESULTS.open("a", newline="") as f:
            writer = csv.DictWriter(f, fieldnames=["step", "seed", "return_mean", "alpha"])
            if new:
                writer.writeheader()
            for row in result["eval"]:
                writer.writerow({"step": row["step"], "seed": seed, "return_mean": round(float(row["return_mean"]), 2),
                                 "alpha": round(row["alpha"], 5)})
        print(f"seed {seed}: final return {result['eval'][-1]['return_mean']:.1f} ({time.perf_counter() - start:.0f} s)", flush=True)
    finals = {int(r["seed"]): float(r["return_mean"]) for r in csv.DictReader(RESULTS.open()) if int(r["step"]) == args.steps}
    print("final returns by seed:", {s: round(v, 1) for s, v in sorted(finals.items())})
    print(f"median {statistics.median(finals.values()):.1f}, worst {min(finals.values()):.1f}, best {max(finals.values()):.1f}")


if __name__ == "__main__":
    main()
