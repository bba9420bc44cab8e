"""Chapter 11's SAC from pixels (softac.pixels): the random shift against a brute-force crop, the encoder's gradient
path, the uint8 frame buffer, the pixel pendulum, and a queue run stopped and resumed against one that never stopped."""
from __future__ import annotations

import math
import textwrap
from pathlib import Path

import numpy as np
import pytest
import torch

import softac  # noqa: F401
from softac.checkpoint import load_verified
from softac.envs import CLAW_PIXELS_ID, PENDULUM_PIXELS_ID, make_env
from softac.envs import pendulum_pixels
from softac.pixels import (PixelReplayBuffer, PixelSAC, PixelSACConfig, PixelTrainer, random_shift, shift_images)

from cli_helpers import one_error_line

TINY = PixelSACConfig(hidden=(32, 32), batch_size=16, random_steps=40, conv_channels=8, feature_dim=8,
                      buffer_size=2000)


def brute_force_shift(image: np.ndarray, pad: int, dy: int, dx: int) -> np.ndarray:
    """One image (C, H, W): each output pixel is the input pixel at (y + dy - pad, x + dx - pad), clamped to the edge."""
    channels, height, width = image.shape
    out = np.empty_like(image)
    for y in range(height):
        for x in range(width):
            out[:, y, x] = image[:, min(max(y + dy - pad, 0), height - 1), min(max(x + dx - pad, 0), width - 1)]
    return out


def test_shift_images_matches_a_brute_force_crop_of_the_edge_padded_image():
    rng = np.random.default_rng(0)
    images = rng.integers(0, 256, (5, 6, 9, 9), dtype=np.uint8)
    shifts = torch.tensor([[0, 0], [8, 8], [4, 4], [1, 7], [6, 2]])
    shifted = shift_images(torch.from_numpy(images), 4, shifts).numpy()
    assert shifted.dtype == np.uint8
    for b, (dy, dx) in enumerate(shifts.tolist()):
        np.testing.assert_array_equal(shifted[b], brute_force_shift(images[b], 4, dy, dx))
    np.testing.assert_array_equal(shifted[2], images[2])  # (pad, pad) is no shift


def test_random_shifts_are_drawn_per_image_over_the_whole_range():
    images = torch.arange(16 * 16, dtype=torch.float32).reshape(1, 1, 16, 16).expand(400, 1, 16, 16).contiguous()
    shifted = random_shift(images, 2, torch.Generator().manual_seed(0))
    # the centre pixel moves by the shift (dy - pad, dx - pad): read the shift back from it
    centre = shifted[:, 0, 8, 8]
    dy, dx = (centre // 16 - 8 + 2).long(), (centre % 16 - 8 + 2).long()
    pairs = set(zip(dy.tolist(), dx.tolist()))
    assert pairs == {(a, b) for a in range(5) for b in range(5)}  # all 25 offsets of pad 2 occur in 400 draws


def test_bad_shift_arguments_are_clear_errors():
    with pytest.raises(ValueError, match="shape"):
        shift_images(torch.zeros(2, 3, 8), 2, torch.zeros(2, 2, dtype=torch.long))
    with pytest.raises(ValueError, match="shifts"):
        shift_images(torch.zeros(2, 3, 8, 8), 2, torch.zeros(3, 2, dtype=torch.long))


def _agent_and_batch():
    env = make_env(PENDULUM_PIXELS_ID, image_size=16)
    agent = PixelSAC.for_env(env, TINY, seed=0)
    buffer = PixelReplayBuffer(3, 16, 0, 1, 100)
    obs, _ = env.reset(seed=0)
    for _ in range(30):
        action = env.action_space.sample()
        next_obs, reward, terminated, truncated, _ = env.step(action)
        buffer.add(obs, action, reward, next_obs, terminated, truncated)
        obs = next_obs
    return agent, buffer.sample(16, torch.Generator().manual_seed(0))


def test_the_critic_loss_moves_the_encoder_and_the_policy_loss_does_not():
    agent, batch = _agent_and_batch()
    alpha = agent.log_alpha.exp().detach()
    critic_loss, _, features = agent.pixel_critic_loss(batch, alpha)
    encoder = list(agent.encoder.parameters())
    critic_grads = torch.autograd.grad(critic_loss, encoder, retain_graph=True)
    assert all(torch.isfinite(g).all() for g in critic_grads) and sum(g.abs().sum() for g in critic_grads) > 0
    policy_loss, _ = agent.policy_loss(features.detach(), alpha)
    assert policy_loss.grad_fn is not None
    reaches_encoder = torch.autograd.grad(policy_loss, encoder, allow_unused=True)
    assert all(g is None for g in reaches_encoder)


def test_one_update_changes_the_encoder_only_through_the_critic_optimiser():
    agent, batch = _agent_and_batch()
    before = {name: p.detach().clone() for name, p in agent.encoder.named_parameters()}
    critic_params = {id(p) for group in agent.critic_optimizer.param_groups for p in group["params"]}
    actor_params = {id(p) for group in agent.actor_optimizer.param_groups for p in group["params"]}
    assert {id(p) for p in agent.encoder.parameters()} <= critic_params
    assert not {id(p) for p in agent.encoder.parameters()} & actor_params
    stats = agent.update(batch)
    assert all(torch.isfinite(v) for v in stats.values())
    assert any(not torch.equal(before[name], p) for name, p in agent.encoder.named_parameters())


def test_the_buffer_returns_the_stored_observations_and_keeps_each_frame_once():
    env = make_env(CLAW_PIXELS_ID, image_size=16)
    buffer = PixelReplayBuffer(3, 16, 9, 9, capacity=60)
    obs, _ = env.reset(seed=0)
    stored = []
    for _ in range(50):  # 2.5 episodes of 20 actions
        action = env.action_space.sample()
        next_obs, reward, terminated, truncated, _ = env.step(action)
        buffer.add(obs, action, reward, next_obs, terminated, truncated)
        stored.append((obs, next_obs))
        obs = next_obs if not (terminated or truncated) else env.reset()[0]
    # one new frame per transition, plus three at each of the three episodes' starts
    assert buffer.frames_written == 50 + 3 * 3
    for i, (o, n) in enumerate(stored):
        np.testing.assert_array_equal(buffer.stacked(buffer.obs_frames[i:i + 1])[0].numpy(), o["pixels"])
        np.testing.assert_array_equal(buffer.stacked(buffer.next_frames[i:i + 1])[0].numpy(), n["pixels"])
        np.testing.assert_allclose(buffer.joints[i].numpy(), o["joints"], rtol=1e-6)
    assert buffer.frames.dtype == torch.uint8
    env.close()


def test_the_buffer_wraps_around_without_losing_a_frame_it_still_needs():
    env = make_env(PENDULUM_PIXELS_ID, image_size=12)
    buffer = PixelReplayBuffer(3, 12, 0, 1, capacity=40)
    obs, _ = env.reset(seed=1)
    history = []
    for _ in range(400):  # ten times the capacity: the rings wrap many times
        action = env.action_space.sample()
        next_obs, reward, terminated, truncated, _ = env.step(action)
        buffer.add(obs, action, reward, next_obs, terminated, truncated)
        history.append((obs["pixels"], next_obs["pixels"]))
        obs = next_obs if not (terminated or truncated) else env.reset()[0]
    for age in range(1, 41):  # the 40 newest transitions, where the ring keeps them
        i = (buffer.position - age) % buffer.capacity
        np.testing.assert_array_equal(buffer.stacked(buffer.obs_frames[i:i + 1])[0].numpy(), history[-age][0])
        np.testing.assert_array_equal(buffer.stacked(buffer.next_frames[i:i + 1])[0].numpy(), history[-age][1])


def test_a_frame_ring_too_small_for_its_transitions_is_an_error_not_corruption():
    buffer = PixelReplayBuffer(3, 8, 0, 1, capacity=10, frame_capacity=12)
    rng = np.random.default_rng(0)
    with pytest.raises(RuntimeError, match="frame_capacity"):
        for _ in range(20):  # unrelated observations: every add stores six frames
            buffer.add({"pixels": rng.integers(0, 256, (9, 8, 8), dtype=np.uint8)}, [0.0], 0.0,
                       {"pixels": rng.integers(0, 256, (9, 8, 8), dtype=np.uint8)}, False, False)


def test_the_pixel_pendulum_is_pendulum_v1s_dynamics():
    import gymnasium as gym

    ours, theirs = make_env(PENDULUM_PIXELS_ID, action_repeat=1), gym.make("Pendulum-v1")
    ours.reset(seed=3)
    theirs.reset(seed=3)
    theirs.unwrapped.state = ours.unwrapped.state.copy()
    rng = np.random.default_rng(0)
    for _ in range(50):
        action = rng.uniform(-2, 2, 1).astype(np.float32)
        _, reward_ours, *_ = ours.step(action)
        _, reward_theirs, *_ = theirs.step(action)
        assert reward_ours == pytest.approx(reward_theirs, rel=1e-5, abs=1e-6)
        np.testing.assert_allclose(ours.unwrapped.state, theirs.unwrapped.state, rtol=1e-5, atol=1e-6)


def test_the_drawn_rod_points_where_the_pendulum_does():
    upright, hanging = pendulum_pixels.draw_rod(0.0, 32)[0], pendulum_pixels.draw_rod(math.pi, 32)[0]
    assert upright[:16].mean() > upright[16:].mean()  # bright in the top half
    assert hanging[16:].mean() > hanging[:16].mean()
    np.testing.assert_array_equal(upright[::-1], hanging)  # the same picture upside down


def test_the_pixel_envs_pass_gymnasiums_checker():
    import warnings

    from gymnasium.utils.env_checker import check_env

    for env in (make_env(PENDULUM_PIXELS_ID), make_env(CLAW_PIXELS_ID, image_size=16)):
        with warnings.catch_warnings(record=True) as caught:
            warnings.simplefilter("always")
            check_env(env.unwrapped, skip_render_check=True)
        # Pendulum-v1's own action box is [-2, 2], which the checker would rather see normalised
        expected = ("infinity", "symmetric and normalized")
        assert not [str(w.message) for w in caught if not any(text in str(w.message) for text in expected)]


def test_a_saved_agent_loads_and_acts_the_same(tmp_path):
    agent, batch = _agent_and_batch()
    agent.update(batch)
    agent.save(tmp_path / "agent.pt")
    loaded = PixelSAC.load(tmp_path / "agent.pt")
    observation = {"pixels": batch.pixels[0].numpy()}
    np.testing.assert_array_equal(agent.act(observation, deterministic=True), loaded.act(observation, deterministic=True))
    np.testing.assert_array_equal(agent.act(observation), loaded.act(observation))  # the same exploration noise next


def test_a_bad_config_is_one_line_naming_the_field():
    for field, value in (("image_pad", -1), ("conv_strides", ()), ("feature_dim", 0), ("tau", 2.0)):
        with pytest.raises(ValueError, match=field):
            PixelSACConfig(**{field: value})


def test_a_queue_run_stopped_and_resumed_is_bit_identical(tmp_path):
    from softac.lab import runs

    tiny = ("{ hidden = [16, 16], batch_size = 8, random_steps = 30, conv_channels = 4, feature_dim = 6, "
            "buffer_size = 500 }")
    plan_file = tmp_path / "plan.toml"
    plan_file.write_text(textwrap.dedent(f"""\
        [defaults]
        eval_every = 45
        eval_episodes = 1
        checkpoint_every = 45

        [[experiment]]
        name = "tiny-pixels"
        chapter = 11
        algo = "sac-pixels"
        results = "tiny_pixels"
        envs = ["softac/PendulumPixels-v0"]
        seeds = [0]
        steps = 90
        config = {tiny}
        """))
    plan = runs.load_plan(plan_file, results_root=tmp_path / "results")
    key = "tiny_pixels/softac/PendulumPixels-v0_seed0"
    runs.work_on(plan.runs[key], 90, runs.Stop(), plan.results_root, tmp_path / "straight")
    runs.work_on(plan.runs[key], 45, runs.Stop(), tmp_path / "results_b", tmp_path / "stopped")
    runs.work_on(plan.runs[key], 90, runs.Stop(), tmp_path / "results_b", tmp_path / "stopped")

    def newest(root: Path) -> dict:
        return load_verified(sorted((root / key).glob("ckpt-*.pt"))[-1])["trainer"]["agent"]

    a, b = newest(tmp_path / "straight"), newest(tmp_path / "stopped")
    for part in ("encoder", "actor", "critic", "critic_target"):
        for name in a[part]:
            assert torch.equal(a[part][name], b[part][name]), (part, name)
    assert torch.equal(a["log_alpha"], b["log_alpha"])


def test_softac_train_sac_pixels_trains_then_evaluates_from_its_folder(tmp_path, capsys):
    from softac.cli import main

    out = tmp_path / "pixels"
    assert main(["train", PENDULUM_PIXELS_ID, "--algo", "sac-pixels", "--steps", "140", "--random-steps", "128",
                 "--eval-every", "140", "--eval-episodes", "1", "--threads", "1", "--out", str(out)]) == 0
    assert "final mean return" in capsys.readouterr().out
    config = (out / "config.json").read_text()
    assert '"env_id": "softac/PendulumPixels-v0"' in config and '"sac-pixels"' in config
    agent = PixelSAC.load(out / "checkpoint.pt")
    assert agent.pixel_shape == (9, 32, 32) and not math.isclose(agent.alpha, 0.1)  # 12 updates moved alpha
    assert main(["evaluate", str(out), "--episodes", "1"]) == 0
    assert capsys.readouterr().out.startswith(f"{PENDULUM_PIXELS_ID}: mean return")
    # on a task with other frames: one line naming both shapes
    assert main(["evaluate", str(out), CLAW_PIXELS_ID, "--episodes", "1"]) == 2
    line = one_error_line(capsys)
    assert "(9, 32, 32)" in line and "(9, 48, 48)" in line


@pytest.mark.parametrize("argv, says", [
    (["train", "Pendulum-v1", "--algo", "sac-pixels"], "sac-pixels takes a Dict observation of uint8 'pixels'"),
    (["train", PENDULUM_PIXELS_ID, "--steps", "10"], "camera frames: --algo sac-pixels"),
    (["train", PENDULUM_PIXELS_ID, "--algo", "sac-pixels", "--steps", "500"], "sac-pixels's random phase of 1,000"),
])
def test_a_pixel_task_or_learner_chosen_wrongly_is_one_line(argv, says, capsys):
    from softac.cli import main

    assert main(argv) == 2
    assert says in one_error_line(capsys)


def test_the_pixel_learner_trains_on_the_cpu_only():
    with pytest.raises(ValueError, match="CPU only"):
        PixelSACConfig().make_trainer(PENDULUM_PIXELS_ID, device="cuda")


def test_the_thread_check_for_convolutions_compares_every_count():
    from softac.threads import same_encoder_bits_at_every_count

    agent = PixelSAC((9, 16, 16), 0, np.full(1, -2.0), np.full(1, 2.0), TINY, seed=0)
    assert same_encoder_bits_at_every_count(agent.encoder, agent.pixel_shape, 8, (1, 1))  # one count: its own bits
    before = [p.detach().clone() for p in agent.encoder.parameters()]
    same_encoder_bits_at_every_count(agent.encoder, agent.pixel_shape, 8, (1, 2))
    assert all(torch.equal(a, p) and p.grad is None for a, p in zip(before, agent.encoder.parameters()))  # a copy's
