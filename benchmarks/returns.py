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


def write_meta(env_id: str, seed: int, steps: int, eval_every: int, rows: list[dict]):
    """The run's metadata beside its CSV; rewritten at every checkpoint, so a stopped run has it too."""
    done = int(rows[-1]["step"]) if rows else 0
    wall = float(rows[-1]["wall_time_s"]) if rows else 0.0
    meta = {"env_id": env_id, "seed": seed, "steps_target": steps, "steps_done": done, "finished": done >= steps,
            "eval_every": eval_every, "eval_episodes": 10,
            "evaluation": "deterministic action (tanh of the mean), mean of 10 episodes",
            "sac_config": asdict(SACConfig()), "softac_version": softac.__version__, "torch": torch.__version__,
            "gymnasium": gym.__version__, "threads": torch.get_num_threads(), "cpu": _cpu_name(),
            "wall_time_s": wall, "env_steps_per_s": round(done / wall, 1) if wall else None,
            "command": f"python benchmarks/returns.py --envs {env_id} --seeds {seed} --steps {steps}"}
    (RESULTS / f"{env_id}_seed{seed}.json").write_text(json.dumps(meta, indent=2) + "\n")


def _cpu_name() -> str:
    for line in Path("/proc/cpuinfo").read_text().splitlines() if Path("/proc/cpuinfo").exists() else []:
        if line.startswith("model name"):
            return line.split(":", 1)[1].strip()
    return platform.processor() or platform.machine()


def export_policy(env_id: str, seed: int):
    """Save the actor of a run's checkpoint (a few hundred KB) beside its results, for the book's filmstrip."""
    from softac.sac import SAC

    state = torch.load(CHECKPOINTS / f"{env_id}_seed{seed}.pt", weights_only=True)["agent"]
    keep = {k: state[k] for k in ("config", "obs_dim", "action_low", "action_high", "actor")}
    path = RESULTS / f"{env_id}_seed{seed}_actor.pt"
    torch.save(keep, path)
    SAC.load_actor(path)  # check that it loads
    print(f"wrote {path}")


def run(env_id: str, seed: int, steps: int, eval_every: int, checkpoint_every: int, progress: bool):
    RESULTS.mkdir(parents=True, exist_ok=True)
    CHECKPOINTS.mkdir(parents=True, exist_ok=True)
    name = f"{env_id}_seed{seed}"
    csv_path, ckpt = RESULTS / f"{name}.csv", CHECKPOINTS / f"{name}.pt"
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
            write_meta(env_id, seed, steps, eval_every, rows)
    bar.close()
    print(f"{name}: final return {rows[-1]['return_mean']} after {steps} steps, {rows[-1]['wall_time_s'] / 60:.0f} min")


def run_sb3(env_id: str, seed: int, steps: int, eval_every: int):
    """The same protocol with Stable-Baselines3's SAC at the same hyperparameters (needs the [bench] extra).
    Results go to book/results/mujoco_sb3/; these runs are not resumable (SB3 would need its buffer saved too)."""
    from stable_baselines3 import SAC as SB3SAC
    from stable_baselines3.common.callbacks import BaseCallback

    folder = ROOT / "book" / "results" / "mujoco_sb3"
    folder.mkdir(parents=True, exist_ok=True)
    config, eval_env, rows, start = SACConfig(), gym.make(env_id), [], time.perf_counter()

    class Evaluate(BaseCallback):
        def _on_step(self) -> bool:
            if self.num_timesteps % eval_every == 0:
                returns = evaluate(SB3Policy(self.model), eval_env, 10, seed=seed + 10_000 + self.num_timesteps)
                rows.append({"step": self.num_timesteps, "return_mean": round(float(returns.mean()), 2),
                             "return_std": round(float(returns.std()), 2), "return_min": round(float(returns.min()), 2),
                             "return_max": round(float(returns.max()), 2),
                             "wall_time_s": round(time.perf_counter() - start, 1)})
            return True

    model = SB3SAC("MlpPolicy", gym.make(env_id), learning_rate=config.lr, buffer_size=config.buffer_size,
                   learning_starts=config.random_steps, batch_size=config.batch_size, tau=config.tau,
                   gamma=config.gamma, train_freq=1, gradient_steps=config.updates_per_step, ent_coef="auto",
                   target_entropy="auto", policy_kwargs=dict(net_arch=list(config.hidden)), seed=seed, device="cpu")
    model.learn(steps, callback=Evaluate(), progress_bar=False)
    with (folder / f"{env_id}_seed{seed}.csv").open("w", newline="") as f:
        writer = csv.DictWriter(f, fieldnames=FIELDS)
        writer.writeheader()
        writer.writerows(rows)
    print(f"SB3 {env_id} seed {seed}: final return {rows[-1]['return_mean']}")


class SB3Policy:
    """Adapts an SB3 model to softac's evaluate(): act(obs, deterministic) -> action."""

    def __init__(self, model):
        self.model = model

    def act(self, obs, deterministic=True):
        return self.model.predict(obs, deterministic=deterministic)[0]


def main():
    parser = argparse.ArgumentParser()
    parser.add_argument("--envs", nargs="+", default=["HalfCheetah-v5", "Hopper-v5", "Walker2d-v5", "Ant-v5"])
    parser.add_argument("--seeds", nargs="+", type=int, default=[0, 1, 2])
    parser.add_argument("--steps", type=int, default=100_000)
    parser.add_argument("--eval-every", type=int, default=5_000)
    parser.add_argument("--checkpoint-every", type=int, default=10_000)
    parser.add_argument("--threads", type=int, default=1)
    parser.add_argument("--no-progress", action="store_true")
    parser.add_argument("--meta-only", action="store_true", help="rewrite the metadata of existing results, no training")
    parser.add_argument("--export-policy", action="store_true", help="save each run's actor beside its results")
    parser.add_argument("--sb3", action="store_true", help="run Stable-Baselines3's SAC instead, same protocol")
    args = parser.parse_args()
    torch.set_num_threads(args.threads)
    for env_id in args.envs:
        for seed in args.seeds:
            if args.meta_only:
                write_meta(env_id, seed, args.steps, args.eval_every, read_rows(RESULTS / f"{env_id}_seed{seed}.csv"))
            elif args.export_policy:
                export_policy(env_id, seed)
            elif args.sb3:
                run_sb3(env_id, seed, args.steps, args.eval_every)
            else:
                run(env_id, seed, args.steps, args.eval_every, args.checkpoint_every, not args.no_progress)


if __name__ == "__main__":
    main()
