"""What chapter 11's pixel learning step costs, and what the encoder's memory layout saves: softac.pixels as it is
("after") against the straightforward version it replaced ("before"), measured in one run, interleaved, as CPU time
at one thread.

"before": the convolutions on PyTorch's default (B, C, H, W) layout, the bytes turned to floats before anything else,
and the random shift built as the equation reads (pad with the edge repeated, then crop at the offset, on floats).
"after": softac.pixels.Encoder (channels-last convolutions, the layout changed on the bytes) and shift_images (the
crop gathered with a clamped index on the bytes). Both compute the same features up to float rounding (checked
here). Measured: one update at the plan's batch (128) on the claw's shapes (three 48 x 48 RGB frames, nine joint
angles, nine actions), and one whole learning step of softac/ClawPixels-v0 (act, two control periods of physics and
one frame, store, sample, update); and, beside them, a learning step of the quick task (softac/PendulumPixels-v0)
and of the state arm on the same claw (softac/ClawRepeat2-v0 with ch11-claw-state's config, the fused update).

    OMP_NUM_THREADS=1 python benchmarks/pixel_update.py [--rounds 20] [--updates 5] [--json book/results/ch11_pixel_update.json]
"""
from __future__ import annotations

import argparse
import json
import os
import statistics
import time
import types

import numpy as np
import torch
from torch import nn

import softac  # noqa: F401
from softac.envs import CLAW_PIXELS_ID, CLAW_REPEAT2_ID, PENDULUM_PIXELS_ID
from softac.lab.runs import _cpu_name
from softac.pixels import PixelBatch, PixelSAC, PixelSACConfig, PixelTrainer
from softac.sac import SACConfig
from softac.train import Trainer


def shift_by_padding(images: torch.Tensor, pad: int, shifts: torch.Tensor) -> torch.Tensor:
    """Eq. (random-shift) as it reads: replicate-pad the float images, crop each at its offset."""
    if pad == 0:
        return images
    batch, _, height, width = images.shape
    padded = nn.functional.pad(images.float(), (pad, pad, pad, pad), mode="replicate")
    rows = shifts[:, :1] + torch.arange(height)
    cols = shifts[:, 1:] + torch.arange(width)
    cropped = padded.permute(0, 2, 3, 1)[torch.arange(batch)[:, None, None], rows[:, :, None], cols[:, None, :]]
    return cropped.permute(0, 3, 1, 2).to(images.dtype)


def plain_forward(encoder, pixels: torch.Tensor) -> torch.Tensor:
    return encoder.head(encoder.convs(pixels.float() / 255.0 - 0.5))


def make_plain(agent: PixelSAC) -> PixelSAC:
    """Turn an agent into the "before" version, in place: default layout, no in-place ReLU, the padding shift."""
    agent.encoder.convs.to(memory_format=torch.contiguous_format)
    for module in agent.encoder.convs:
        if isinstance(module, nn.ReLU):
            module.inplace = False
    agent.encoder.forward = types.MethodType(plain_forward, agent.encoder)
    pad, generator = agent.config.image_pad, agent.augment_generator

    def augment(pixels):
        shifts = torch.randint(0, 2 * pad + 1, (pixels.shape[0], 2), generator=generator)
        return shift_by_padding(pixels, pad, shifts)

    agent.augment = augment
    return agent


def claw_batch(batch_size: int, generator: torch.Generator) -> PixelBatch:
    frames = lambda: torch.randint(0, 256, (batch_size, 9, 48, 48), dtype=torch.uint8, generator=generator)
    return PixelBatch(frames(), torch.randn(batch_size, 9, generator=generator),
                      torch.rand(batch_size, 9, generator=generator) * 2 - 1, torch.randn(batch_size, generator=generator),
                      frames(), torch.randn(batch_size, 9, generator=generator), torch.zeros(batch_size),
                      torch.zeros(batch_size))


def cpu_ms(fn, repeats: int) -> float:
    start = time.process_time()
    for _ in range(repeats):
        fn()
    return 1e3 * (time.process_time() - start) / repeats


def main():
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--rounds", type=int, default=20)
    parser.add_argument("--updates", type=int, default=5, help="updates (and learning steps) per round and variant")
    parser.add_argument("--json", default=None)
    args = parser.parse_args()
    torch.set_num_threads(1)
    load_at_start = list(os.getloadavg())
    config = PixelSACConfig()

    # the same features: one agent of each kind from one seed, the same batch and shifts
    after = PixelSAC((9, 48, 48), 9, -np.ones(9), np.ones(9), config, seed=0)
    before = make_plain(PixelSAC((9, 48, 48), 9, -np.ones(9), np.ones(9), config, seed=0))
    batch = claw_batch(config.batch_size, torch.Generator().manual_seed(0))
    with torch.no_grad():
        gap = (after.features(after.augment(batch.pixels), batch.joints)
               - before.features(before.augment(batch.pixels), batch.joints)).abs().max().item()
    assert gap < 1e-4, f"the two layouts disagree by {gap}"

    # whole learning steps: two trainers past their random phase
    trainers = {}
    for name in ("before", "after"):
        trainer = PixelTrainer(CLAW_PIXELS_ID, seed=0, config=config, capacity=5_000)
        if name == "before":
            make_plain(trainer.agent)
        while trainer.step_count < config.random_steps + 2:
            trainer.step()
        trainers[name] = trainer

    # the quick pixel task's learning step (softac as it is): 32 x 32 frames, one joint-free observation
    pendulum = PixelTrainer(PENDULUM_PIXELS_ID, seed=0, config=config, capacity=5_000)
    while pendulum.step_count < config.random_steps + 2:
        pendulum.step()

    # the state arm's learning step on the same claw (ch11-claw-state's config, the fused update), for the ratio
    state_config = SACConfig(lr=3e-4, batch_size=128, buffer_size=100_000, gamma=0.99, tau=0.01, hidden=(256, 256),
                             updates_per_step=1, random_steps=1000, init_alpha=0.1, n_critics=2)
    state = Trainer(CLAW_REPEAT2_ID, 0, state_config, capacity=5_000)
    while state.step_count < state_config.random_steps + 2:
        state.step()

    agents = {"before": before, "after": after}
    pendulum_ms, state_ms = [], []
    update_ms = {name: [] for name in agents}
    step_ms = {name: [] for name in agents}
    for name in agents:  # one untimed round: oneDNN sets up its kernels on a layout's first call
        cpu_ms(lambda: agents[name].update(batch), 1)
        cpu_ms(trainers[name].step, 1)
    for round_number in range(args.rounds):
        # interleaved, so that load drifts alike on both, and in alternating order, so that neither always goes first
        for name in (("before", "after") if round_number % 2 == 0 else ("after", "before")):
            update_ms[name].append(cpu_ms(lambda: agents[name].update(batch), args.updates))
            step_ms[name].append(cpu_ms(trainers[name].step, args.updates))
        pendulum_ms.append(cpu_ms(pendulum.step, args.updates))
        state_ms.append(cpu_ms(state.step, args.updates))
    median = {key: {name: statistics.median(v) for name, v in table.items()}
              for key, table in (("update", update_ms), ("learning step", step_ms))}
    # each round's after / before: the two variants measured side by side, so the machine's drift mostly cancels
    paired = {key: statistics.median(a / b for a, b in zip(table["after"], table["before"]))
              for key, table in (("update", update_ms), ("learning step", step_ms))}
    for key, table in median.items():
        print(f"{key:>13}: before {table['before']:.1f} ms, after {table['after']:.1f} ms of CPU time "
              f"(median of the rounds' after / before: {paired[key]:.2f})")
    pendulum_step, state_step = statistics.median(pendulum_ms), statistics.median(state_ms)
    print(f"PendulumPixels-v0 learning step (after): {pendulum_step:.1f} ms of CPU time; the state claw's "
          f"(ClawRepeat2-v0): {state_step:.1f} ms, pixels / state {median['learning step']['after'] / state_step:.1f}")
    claw_step = median["learning step"]["after"]
    print(f"learning steps alone: a 100k-action claw run ~{100_000 * claw_step / 3.6e6:.2f} core-hours, a 20k-action "
          f"pendulum run ~{20_000 * pendulum_step / 3.6e6:.2f} (evaluations extra); max feature gap between the "
          f"layouts {gap:.1e}")
    if args.json:
        record = {"benchmark": "pixel_update", "cpu": _cpu_name(),
                  "torch": torch.__version__, "threads": 1, "batch_size": config.batch_size,
                  "image": [9, 48, 48], "rounds": args.rounds, "per_round": args.updates,
                  "ms_update": {name: round(v, 2) for name, v in median["update"].items()},
                  "paired_ratio": {key: round(v, 3) for key, v in paired.items()},
                  "ms_learning_step": {name: round(v, 2) for name, v in median["learning step"].items()},
                  "ms_update_rounds": {name: [round(x, 2) for x in v] for name, v in update_ms.items()},
                  "ms_learning_step_rounds": {name: [round(x, 2) for x in v] for name, v in step_ms.items()},
                  "ms_pendulum_learning_step": round(pendulum_step, 2),
                  "ms_pendulum_learning_step_rounds": [round(x, 2) for x in pendulum_ms],
                  "ms_state_claw_learning_step": round(state_step, 2),
                  "ms_state_claw_learning_step_rounds": [round(x, 2) for x in state_ms],
                  "feature_gap": gap, "load_average_at_start": load_at_start,
                  "load_average_at_end": list(os.getloadavg())}
        with open(args.json, "w") as f:
            json.dump(record, f, indent=1)


if __name__ == "__main__":
    main()
