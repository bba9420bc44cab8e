"""Chapter 11: SAC from pixels. SAC's losses (softac.sac) on features that a small convolutional encoder computes from
stacked camera frames, with DrQ's random-shift augmentation (Kostrikov et al. 2020; Yarats et al. 2021, DrQ-v2).

What changes against SAC on states, and nothing else:

* **The encoder** maps a stack of k RGB frames (uint8, (3k, H, W)) to a feature vector: three 3x3 convolutions with
  ReLU, a linear layer, LayerNorm and tanh (SAC-AE's output head, Yarats et al. 2019). The robot's own joint angles,
  where the observation has them, are appended to the features.
* **The gradient path.** The encoder belongs to the critics: the critic loss trains it, through the critic optimiser.
  The actor reads the same features *detached*, so the policy loss cannot move it (an encoder trained by the actor's
  loss, which maximises Q, learns to please the critic rather than to see). Here the whole encoder, its linear /
  LayerNorm / tanh head included, is the critics' and the actor reads its output: SAC-AE and DrQ detach only the
  convolutions' output and give the actor its own head, trained by the actor loss; DrQ-v2 gives the actor and the
  critic a head each. The soft target's next features come from the same encoder without gradient (DrQ-v2: no
  target encoder; the target critics are Polyak-averaged as in SAC).
* **Random shifts** (eq. random-shift): each image of a batch is padded by ``image_pad`` pixels (edge pixels
  repeated) and cropped back to its size at a random offset, independently for the observation and the next
  observation: the critic must give the same value to an image moved by a few pixels, which regularises it.
* **The replay buffer** keeps frames as uint8 and each frame once (``PixelReplayBuffer``): a stacked observation is
  a list of frame indices, and consecutive observations share k - 1 of their frames.

Frame stacking and action repeat are the environment's (softac/ClawPixels-v0, softac/PendulumPixels-v0 hold each
action for ``action_repeat`` control periods and return the last ``frame_stack`` frames).
"""
from __future__ import annotations

import copy
import json
import math
from dataclasses import asdict, dataclass
from typing import NamedTuple

import numpy as np
import torch
from torch import nn

from softac.buffer import Batch
from softac.networks import Actor, EnsembleCritic
from softac.sac import SAC, FromDict, action_bounds, off_policy_problems, polyak_update


@dataclass(frozen=True)
class PixelSACConfig(FromDict):
    """SAC's hyperparameters (softac.sac.SACConfig) where they carry over; the rest from DrQ and SAC-AE, scaled down to
    what two CPU cores can run (the comments say whose)."""

    lr: float = 3e-4  # SAC's; DrQ-v2 uses 1e-4 with batch 256, SAC-AE 1e-3
    batch_size: int = 128  # SAC-AE's; DrQ 512, DrQ-v2 256: the encoder's cost on the CPU grows with it
    buffer_size: int = 100_000  # DrQ's
    gamma: float = 0.99
    tau: float = 0.01  # DrQ's critic Polyak factor
    hidden: tuple[int, ...] = (256, 256)  # SAC's; DrQ 1024
    updates_per_step: int = 1
    random_steps: int = 1000  # DrQ's
    init_alpha: float = 0.1  # DrQ's and SAC-AE's
    target_entropy: float | None = None  # -dim(A)
    n_critics: int = 2
    feature_dim: int = 50  # SAC-AE's and DrQ's
    conv_channels: int = 32  # SAC-AE's and DrQ's
    conv_strides: tuple[int, ...] = (2, 2, 1)  # ours: DrQ's (2, 1, 1, 1) costs ~4x more on the CPU at 48 px
    image_pad: int = 4  # DrQ's random-shift pad (for 84 px images)
    augment: bool = True

    algorithm = "sac-pixels"  # a class attribute, not a field: the name softac.train.train() logs it under

    def make_trainer(self, env_id: str, seed: int = 0, device: str = "cpu", env_kwargs: dict | None = None,
                     capacity: int | None = None) -> "PixelTrainer":
        """The pixel loop (``PixelTrainer``), which ``softac.train.train`` drives as it drives SAC's."""
        if torch.device(device).type != "cpu":
            raise ValueError(f"SAC from pixels trains on the CPU only (its replay buffer and batches live there), "
                             f"got device {device!r}")
        return PixelTrainer(env_id, seed, self, env_kwargs, capacity)

    def __post_init__(self):
        object.__setattr__(self, "conv_strides", tuple(int(s) for s in self.conv_strides))
        problems = off_policy_problems(self)
        if not (self.init_alpha > 0 and math.isfinite(self.init_alpha)):
            problems.append(f"init_alpha must be a finite positive number, got {self.init_alpha}")
        if self.n_critics < 1:
            problems.append(f"n_critics must be >= 1, got {self.n_critics}")
        if self.feature_dim < 1 or self.conv_channels < 1:
            problems.append(f"feature_dim and conv_channels must be >= 1, got {self.feature_dim}, {self.conv_channels}")
        if not self.conv_strides or min(self.conv_strides) < 1:
            problems.append(f"conv_strides must be a non-empty tuple of positive strides, got {self.conv_strides}")
        if self.image_pad < 0:
            problems.append(f"image_pad must be >= 0, got {self.image_pad}")
        if not isinstance(self.augment, bool):
            problems.append(f"augment must be true or false, got {self.augment!r}")
        if problems:
            raise ValueError("invalid PixelSACConfig: " + "; ".join(problems))


# ------------------------------------------------------------------------------------------------ augmentation
def shift_images(images: torch.Tensor, pad: int, shifts: torch.Tensor) -> torch.Tensor:
    """Eq. (random-shift) for given offsets: each image padded by ``pad`` pixels on every side with its edge pixels
    repeated, then cropped back to (H, W) with its top-left corner at (dy, dx) of the padded image.
    images: (B, C, H, W); shifts: (B, 2) integers (dy, dx) in [0, 2 pad] -> (B, C, H, W); (pad, pad) is no shift.

    Output pixel (y, x) is input pixel (y + dy - pad, x + dx - pad), and repeating the edge means clamping that index
    to the image: so no padded copy is built, and the bytes are gathered as they are (uint8 stays uint8)."""
    if images.ndim != 4:
        raise ValueError(f"images must have shape (B, C, H, W), got {tuple(images.shape)}")
    if shifts.shape != (images.shape[0], 2):
        raise ValueError(f"shifts must have shape ({images.shape[0]}, 2), got {tuple(shifts.shape)}")
    if pad == 0:
        return images
    batch, channels, height, width = images.shape
    rows = (shifts[:, :1] - pad + torch.arange(height, device=images.device)).clamp(0, height - 1)  # (B, H)
    cols = (shifts[:, 1:] - pad + torch.arange(width, device=images.device)).clamp(0, width - 1)  # (B, W)
    source = (rows[:, :, None] * width + cols[:, None, :]).reshape(batch, 1, height * width)  # flat (y, x) per pixel
    flat = images.reshape(batch, channels, height * width)
    return flat.gather(2, source.expand(batch, channels, height * width)).reshape(batch, channels, height, width)


def random_shift(images: torch.Tensor, pad: int, generator: torch.Generator | None = None) -> torch.Tensor:
    """DrQ's augmentation: ``shift_images`` at offsets uniform on {0, ..., 2 pad}^2, drawn for each image."""
    shifts = torch.randint(0, 2 * pad + 1, (images.shape[0], 2), generator=generator, device=images.device)
    return shift_images(images, pad, shifts)


# ------------------------------------------------------------------------------------------------ the encoder
class Encoder(nn.Module):
    """pixels: (B, C, H, W) uint8 -> features (B, feature_dim) in (-1, 1).

    The convolutions run on channels-last tensors (each pixel's channels adjacent in memory), the layout oneDNN's CPU
    kernels are fastest in here: the same numbers, about 30% less time an update (benchmarks/pixel_update.py)."""

    def __init__(self, channels: int, size: int, feature_dim: int, conv_channels: int, strides: tuple[int, ...]):
        super().__init__()
        layers, c_in = [], channels
        for stride in strides:
            layers += [nn.Conv2d(c_in, conv_channels, 3, stride=stride), nn.ReLU(inplace=True)]
            c_in = conv_channels
        self.convs = nn.Sequential(*layers, nn.Flatten())
        with torch.no_grad():
            flat = self.convs(torch.zeros(1, channels, size, size)).shape[1]
        self.head = nn.Sequential(nn.Linear(flat, feature_dim), nn.LayerNorm(feature_dim), nn.Tanh())
        self.convs.to(memory_format=torch.channels_last)

    def forward(self, pixels: torch.Tensor) -> torch.Tensor:
        # change the layout on the bytes (a quarter of the floats' memory), then a fresh float copy to scale in place
        x = pixels.contiguous(memory_format=torch.channels_last).to(torch.float32, copy=True)
        return self.head(self.convs(x.mul_(1 / 255).sub_(0.5)))  # bytes to [-0.5, 0.5]


# ------------------------------------------------------------------------------------------------ the buffer
class PixelBatch(NamedTuple):
    pixels: torch.Tensor  # (B, 3k, H, W) uint8
    joints: torch.Tensor  # (B, J) float32 (J = 0 without joint angles)
    act: torch.Tensor  # (B, act_dim)
    rew: torch.Tensor  # (B,)
    next_pixels: torch.Tensor
    next_joints: torch.Tensor
    terminated: torch.Tensor  # (B,)
    truncated: torch.Tensor  # (B,)


class PixelReplayBuffer:
    """Transitions whose observations are stacks of k frames, each frame stored once as uint8.

    ``frames`` is a ring of single frames (3, H, W); a transition keeps the indices of its observation's k frames and
    of its next observation's. When the next observation is the observation shifted by one frame (the environment's
    stack), only its newest frame is new; otherwise (an episode's first observation) all k are stored. A stacked
    48x48 observation of 3 frames is 20.7 KB; stored twice per transition (observation and next) 41.5 KB; here one
    6.9 KB frame a transition, plus k frames at each episode's start. Writing a frame that a stored transition still needs
    is an error, not silent corruption (``frame_capacity`` too small)."""

    def __init__(self, stack: int, size: int, joint_dim: int, act_dim: int, capacity: int,
                 frame_capacity: int | None = None):
        if capacity < 1 or stack < 1:
            raise ValueError(f"capacity and stack must be >= 1, got {capacity}, {stack}")
        self.stack, self.size_px, self.joint_dim, self.act_dim, self.capacity = stack, size, joint_dim, act_dim, capacity
        # each transition adds one frame, an episode's first k: half again as many slots covers episodes of >= 2k steps
        self.frame_capacity = int(frame_capacity or capacity + capacity // 2 + 2 * stack)
        self.frames = torch.zeros(self.frame_capacity, 3, size, size, dtype=torch.uint8)
        self.obs_frames = torch.zeros(capacity, stack, dtype=torch.int64)  # frame numbers (ever written), not slots
        self.next_frames = torch.zeros(capacity, stack, dtype=torch.int64)
        self.joints = torch.zeros(capacity, joint_dim)
        self.next_joints = torch.zeros(capacity, joint_dim)
        self.act = torch.zeros(capacity, act_dim)
        self.rew, self.terminated, self.truncated = (torch.zeros(capacity) for _ in range(3))
        self.size, self.position, self.added, self.frames_written = 0, 0, 0, 0
        self._last_next = None  # the previous transition's next observation's frame numbers, to reuse

    def _frames_of(self, pixels: np.ndarray) -> np.ndarray:
        frames = np.asarray(pixels, dtype=np.uint8)
        if frames.shape != (3 * self.stack, self.size_px, self.size_px):
            raise ValueError(f"pixels must have shape {(3 * self.stack, self.size_px, self.size_px)}, got {frames.shape}")
        return frames.reshape(self.stack, 3, self.size_px, self.size_px)

    def _write(self, frame: np.ndarray) -> int:
        """Store one frame in the ring; its number (frames ever written). The slot's previous frame must be one that no
        transition kept after this add needs."""
        number = self.frames_written
        if number >= self.frame_capacity and number - self.frame_capacity >= self._oldest_live():
            raise RuntimeError(f"PixelReplayBuffer: frame_capacity {self.frame_capacity} is too small for these "
                               f"episodes (a stored transition still needs frame {number - self.frame_capacity})")
        self.frames[number % self.frame_capacity] = torch.from_numpy(frame)
        self.frames_written += 1
        return number

    def _oldest_live(self) -> int:
        """The oldest frame number any transition kept after the next add needs."""
        if self.size < self.capacity:
            return int(self.obs_frames[: self.size].min()) if self.size else self.frames_written
        keep = torch.ones(self.capacity, dtype=torch.bool)
        keep[self.position] = False  # about to be overwritten
        return int(self.obs_frames[keep].min())

    def add(self, obs: dict, act, rew: float, next_obs: dict, terminated: bool, truncated: bool, info=None):
        obs_frames, next_frames = self._frames_of(obs["pixels"]), self._frames_of(next_obs["pixels"])
        if self._last_next is not None and np.array_equal(self._last_next[1], obs_frames):
            obs_numbers = self._last_next[0]  # the previous next observation: the same frames, already stored
        else:
            obs_numbers = [self._write(frame) for frame in obs_frames]
        if np.array_equal(obs_frames[1:], next_frames[:-1]):  # the stack moved by one frame: one new frame
            next_numbers = list(obs_numbers[1:]) + [self._write(next_frames[-1])]
        else:
            next_numbers = [self._write(frame) for frame in next_frames]
        i = self.position
        self.obs_frames[i], self.next_frames[i] = torch.tensor(obs_numbers), torch.tensor(next_numbers)
        self.joints[i] = torch.as_tensor(np.asarray(obs.get("joints", ()), np.float32))
        self.next_joints[i] = torch.as_tensor(np.asarray(next_obs.get("joints", ()), np.float32))
        self.act[i] = torch.as_tensor(np.asarray(act, np.float32))
        self.rew[i], self.terminated[i], self.truncated[i] = float(rew), float(terminated), float(truncated)
        self._last_next = (next_numbers, next_frames) if not (terminated or truncated) else None
        self.position = (self.position + 1) % self.capacity
        self.size = min(self.size + 1, self.capacity)
        self.added += 1

    def stacked(self, numbers: torch.Tensor) -> torch.Tensor:
        """Frame numbers (B, k) -> stacked pixels (B, 3k, H, W) uint8."""
        frames = self.frames[numbers % self.frame_capacity]  # (B, k, 3, H, W)
        return frames.reshape(numbers.shape[0], 3 * self.stack, self.size_px, self.size_px)

    def sample(self, batch_size: int, generator: torch.Generator | None = None) -> PixelBatch:
        if self.size == 0:
            raise RuntimeError("cannot sample from an empty replay buffer")
        index = torch.randint(0, self.size, (batch_size,), generator=generator)
        return PixelBatch(self.stacked(self.obs_frames[index]), self.joints[index], self.act[index], self.rew[index],
                          self.stacked(self.next_frames[index]), self.next_joints[index], self.terminated[index],
                          self.truncated[index])

    def __len__(self) -> int:
        return self.size

    def nbytes(self) -> int:
        """Bytes held (frames and per-transition arrays): what the buffer costs in memory and in a checkpoint."""
        arrays = (self.frames, self.obs_frames, self.next_frames, self.joints, self.next_joints, self.act, self.rew,
                  self.terminated, self.truncated)
        return sum(a.numel() * a.element_size() for a in arrays)

    def state_dict(self) -> dict:
        used = min(self.frames_written, self.frame_capacity)
        n = self.size
        return {"frames": self.frames[:used].clone(), "obs_frames": self.obs_frames[:n].clone(),
                "next_frames": self.next_frames[:n].clone(), "joints": self.joints[:n].clone(),
                "next_joints": self.next_joints[:n].clone(), "act": self.act[:n].clone(), "rew": self.rew[:n].clone(),
                "terminated": self.terminated[:n].clone(), "truncated": self.truncated[:n].clone(),
                "counters": torch.tensor([self.size, self.position, self.added, self.frames_written,
                                          self.capacity, self.frame_capacity]),
                "last_next": torch.tensor(self._last_next[0] if self._last_next is not None else [], dtype=torch.int64)}

    def load_state_dict(self, state: dict):
        size, position, added, written, capacity, frame_capacity = (int(v) for v in state["counters"])
        if (capacity, frame_capacity) != (self.capacity, self.frame_capacity):
            raise ValueError(f"a saved pixel buffer of capacity {capacity} (frames {frame_capacity}) does not load "
                             f"into one of {self.capacity} (frames {self.frame_capacity})")
        self.frames[: state["frames"].shape[0]] = state["frames"]
        for name in ("obs_frames", "next_frames", "joints", "next_joints", "act", "rew", "terminated", "truncated"):
            getattr(self, name)[:size] = state[name]
        self.size, self.position, self.added, self.frames_written = size, position, added, written
        last = state["last_next"]
        self._last_next = None
        if last.numel():
            numbers = last.tolist()
            self._last_next = (numbers, self.stacked(last[None]).reshape(self.stack, 3, self.size_px, self.size_px).numpy())


# ------------------------------------------------------------------------------------------------ the agent
class PixelSAC(SAC):
    """SAC whose actor and critics read ``Encoder`` features (and the joint angles). ``update`` is the algorithm box
    with the encoder's forward pass in front; the losses are SAC's own methods."""

    def __init__(self, pixel_shape, joint_dim: int, action_low, action_high, config: PixelSACConfig = PixelSACConfig(),
                 seed: int = 0, device: str | torch.device = "cpu"):
        self.config, self.device = config, torch.device(device)
        low, high = np.asarray(action_low, np.float32), np.asarray(action_high, np.float32)
        self.act_dim, self.joint_dim = int(low.shape[0]), int(joint_dim)
        self.pixel_shape = tuple(int(n) for n in pixel_shape)
        if len(self.pixel_shape) != 3 or self.pixel_shape[1] != self.pixel_shape[2] or self.pixel_shape[0] % 3:
            raise ValueError(f"pixels must be square stacks of RGB frames, (3k, H, H); got {self.pixel_shape}")
        self.obs_dim = config.feature_dim + self.joint_dim  # what the actor and the critics read
        self.action_low, self.action_high = low, high
        torch.manual_seed(seed)
        self.encoder = Encoder(self.pixel_shape[0], self.pixel_shape[1], config.feature_dim, config.conv_channels,
                               config.conv_strides).to(self.device)
        self.actor = Actor(self.obs_dim, self.act_dim, config.hidden).to(self.device)
        self.critic = EnsembleCritic(self.obs_dim, self.act_dim, config.hidden, config.n_critics).to(self.device)
        self.critic_target = copy.deepcopy(self.critic).requires_grad_(False)
        self.log_alpha = torch.tensor(math.log(config.init_alpha), device=self.device, requires_grad=True)
        self.target_entropy = -float(self.act_dim) if config.target_entropy is None else config.target_entropy
        self.scale = torch.as_tensor((high - low) / 2, device=self.device)
        self.center = torch.as_tensor((high + low) / 2, device=self.device)
        self.exploration_noise, self._numpy_layers = None, None
        self.rng = np.random.default_rng(seed)
        self.augment_generator = torch.Generator().manual_seed(seed)
        adam = dict(lr=config.lr)
        self.actor_optimizer = torch.optim.Adam(self.actor.parameters(), **adam)
        # the encoder is the critics': the critic loss, and only it, moves it
        self.critic_optimizer = torch.optim.Adam([*self.critic.parameters(), *self.encoder.parameters()], **adam)
        self.alpha_optimizer = torch.optim.Adam([self.log_alpha], **adam)

    @classmethod
    def for_env(cls, env, config: PixelSACConfig = PixelSACConfig(), seed: int = 0, device="cpu") -> "PixelSAC":
        from gymnasium import spaces

        low, high = action_bounds(env.action_space)
        space = env.observation_space
        if not (isinstance(space, spaces.Dict) and "pixels" in space.spaces and space["pixels"].dtype == np.uint8):
            raise TypeError(f"PixelSAC expects a Dict observation space with uint8 'pixels' (and optional 'joints'), "
                            f"got {space}")
        joint_dim = space["joints"].shape[0] if "joints" in space.spaces else 0
        return cls(space["pixels"].shape, joint_dim, low, high, config, seed, device)

    # ------------------------------------------------------------------------------------- seeing and acting
    def features(self, pixels: torch.Tensor, joints: torch.Tensor) -> torch.Tensor:
        """(B, 3k, H, W) uint8 and (B, J) -> (B, feature_dim + J): the encoder's features, then the joint angles."""
        return torch.cat([self.encoder(pixels), joints], dim=-1)

    def augment(self, pixels: torch.Tensor) -> torch.Tensor:
        return random_shift(pixels, self.config.image_pad, self.augment_generator) if self.config.augment else pixels

    def act(self, obs: dict, deterministic: bool = False) -> np.ndarray:
        """One observation {"pixels": (3k, H, W) uint8, "joints": (J,)} -> an action (act_dim,) in bounds."""
        pixels = np.asarray(obs["pixels"])
        if pixels.shape != self.pixel_shape:
            raise ValueError(f"expected pixels of shape {self.pixel_shape}, got {pixels.shape}")
        joints = np.asarray(obs.get("joints", ()), np.float32).reshape(1, self.joint_dim)
        with torch.inference_mode():
            features = self.features(torch.from_numpy(pixels).to(self.device)[None],
                                     torch.from_numpy(joints).to(self.device))
            noise = None  # the evaluation's deterministic action draws nothing: it must not move the exploration's noise
            if not deterministic:
                noise = torch.from_numpy(self.rng.standard_normal((1, self.act_dim), dtype=np.float32)).to(self.device)
            action, _ = self.policy(features, deterministic, noise)
        return action[0].cpu().numpy()

    # ------------------------------------------------------------------------------------- learning
    def pixel_soft_q_target(self, next_features: torch.Tensor, batch: PixelBatch, alpha: torch.Tensor) -> torch.Tensor:
        """SAC's soft target (eq. soft-q-target) on the next observation's features, computed without gradient."""
        with torch.no_grad():
            next_action, next_log_pi = self.policy(next_features)
            next_q = self.critic_target(next_features, next_action).min(dim=0).values
            return batch.rew + self.config.gamma * (1.0 - batch.terminated) * (next_q - alpha * next_log_pi)

    def pixel_critic_loss(self, batch: PixelBatch, alpha: torch.Tensor):
        """The critic loss with the encoder's gradient routed (module docstring): the observation's features with
        gradient, the next observation's and the target without. -> critic_loss, q (E, B), features (B, obs_dim)
        (with gradient: the actor step detaches them)."""
        features = self.features(self.augment(batch.pixels), batch.joints)  # (eq. random-shift)
        with torch.no_grad():
            next_features = self.features(self.augment(batch.next_pixels), batch.next_joints)
        target = self.pixel_soft_q_target(next_features, batch, alpha)
        as_states = Batch(features, batch.act, batch.rew, next_features, batch.terminated, batch.truncated)
        critic_loss, q = self.critic_loss(as_states, target)  # (eq. soft-q-loss)
        return critic_loss, q, features

    def update(self, batch: PixelBatch) -> dict[str, torch.Tensor]:
        """One gradient step of SAC from pixels: the algorithm box of softac.sac, behind the encoder."""
        alpha = self.log_alpha.exp().detach()

        # 1. features and critic targets (eq. random-shift, eq. soft-q-target)
        critic_loss, q, features = self.pixel_critic_loss(batch, alpha)

        # 2. critic step (eq. soft-q-loss): the critics and the encoder
        self.critic_optimizer.zero_grad(set_to_none=True)
        critic_loss.backward()
        self.critic_optimizer.step()

        # 3. actor step (eq. policy-loss) on the features detached: the policy loss cannot move the encoder
        policy_loss, log_pi = self.policy_loss(features.detach(), alpha)
        actor_params = list(self.actor.parameters())
        for p, g in zip(actor_params, torch.autograd.grad(policy_loss, actor_params)):
            p.grad = g
        self.actor_optimizer.step()

        # 4. temperature step (eq. log-temperature-loss)
        temperature_loss = self.temperature_loss(log_pi)
        self.alpha_optimizer.zero_grad(set_to_none=True)
        temperature_loss.backward()
        self.alpha_optimizer.step()

        # 5. Polyak averaging of the target critics (eq. polyak)
        polyak_update(self.critic_target, self.critic, self.config.tau)

        return {"critic_loss": critic_loss.detach(), "policy_loss": policy_loss.detach(),
                "temperature_loss": temperature_loss.detach(), "alpha": alpha,
                "entropy": -log_pi.detach().mean(), "q_mean": q.detach().mean()}

    # ------------------------------------------------------------------------------------- saving
    def state_dict(self) -> dict:
        return {"config": json.dumps(asdict(self.config)), "pixel_shape": torch.tensor(self.pixel_shape),
                "joint_dim": self.joint_dim, "action_low": torch.from_numpy(self.action_low),
                "action_high": torch.from_numpy(self.action_high), "encoder": self.encoder.state_dict(),
                "actor": self.actor.state_dict(), "critic": self.critic.state_dict(),
                "critic_target": self.critic_target.state_dict(), "log_alpha": self.log_alpha.detach().clone(),
                "actor_optimizer": self.actor_optimizer.state_dict(),
                "critic_optimizer": self.critic_optimizer.state_dict(),
                "alpha_optimizer": self.alpha_optimizer.state_dict(),
                "numpy_rng": json.dumps(self.rng.bit_generator.state),
                "augment_rng": self.augment_generator.get_state()}

    def load_state_dict(self, state: dict):
        super().load_state_dict(state)  # actor, critics, temperature, optimisers, the numpy generator
        self.encoder.load_state_dict(state["encoder"])
        self.augment_generator.set_state(state["augment_rng"])

    def save(self, path):
        torch.save(self.state_dict(), path)

    @classmethod
    def load(cls, path, device="cpu") -> "PixelSAC":
        state = torch.load(path, map_location=device, weights_only=True)
        config = PixelSACConfig.from_dict(json.loads(state["config"]))
        agent = cls(state["pixel_shape"].tolist(), int(state["joint_dim"]), state["action_low"].numpy(),
                    state["action_high"].numpy(), config, device=device)
        agent.load_state_dict(state)
        return agent


# ------------------------------------------------------------------------------------------------ the loop
class PixelTrainer:
    """softac.train.Trainer's loop for PixelSAC: act, step, store, update; the same interface (step(), step_count,
    agent, config, state_dict(), load_state_dict(), exact_resume, episodes), so the run queue drives it."""

    def __init__(self, env_id: str, seed: int = 0, config: PixelSACConfig = PixelSACConfig(),
                 env_kwargs: dict | None = None, capacity: int | None = None):
        from softac.envs import make_env

        self.env_id, self.seed, self.config = env_id, seed, config
        self.env = make_env(env_id, **(env_kwargs or {}))
        self.agent = PixelSAC.for_env(self.env, config, seed=seed)
        space = self.env.observation_space
        capacity = config.buffer_size if capacity is None else min(config.buffer_size, capacity)
        stack = space["pixels"].shape[0] // 3
        self.buffer = PixelReplayBuffer(stack, space["pixels"].shape[1], self.agent.joint_dim, self.agent.act_dim, capacity)
        self.sample_generator = torch.Generator().manual_seed(seed + 1)
        self.env.action_space.seed(seed)
        self.obs, _ = self.env.reset(seed=seed)
        self.step_count, self.episode_return, self.episode_length = 0, 0.0, 0
        self.episodes, self.stats, self.exact_resume, self.update_name = [], None, True, "pixels"

    @property
    def episode_returns(self) -> list[float]:
        return [e["return"] for e in self.episodes]

    def step(self):
        config, self.step_count = self.config, self.step_count + 1
        step = self.step_count
        # 1. act: uniform random actions first, then the stochastic policy
        action = self.env.action_space.sample() if step <= config.random_steps else self.agent.act(self.obs)
        # 2. step the environment (it holds the action for its action repeat and stacks the frames)
        next_obs, reward, terminated, truncated, info = self.env.step(action)
        if not math.isfinite(reward) or not np.all(np.isfinite(next_obs.get("joints", 0.0))):
            raise ValueError(f"environment step {step}: reward or joint angles contain nan or inf")
        # 3. store: frames as uint8, each once
        self.buffer.add(self.obs, action, reward, next_obs, terminated, truncated)
        self.episode_return += float(reward)
        self.episode_length += 1
        self.obs = next_obs
        if terminated or truncated:
            self.episodes.append({"step": step, "return": self.episode_return, "length": self.episode_length,
                                  "terminated": bool(terminated),
                                  **({"success": bool(info["success"])} if "success" in info else {})})
            self.episode_return, self.episode_length = 0.0, 0
            self.obs, _ = self.env.reset()
        # 4. learn
        if step > config.random_steps and len(self.buffer) >= config.batch_size:
            for _ in range(config.updates_per_step):
                self.stats = self.agent.update(self.buffer.sample(config.batch_size, self.sample_generator))

    @property
    def learning(self) -> bool:
        return self.stats is not None

    def state_dict(self) -> dict:
        from softac.checkpoint import capture_env

        env_state = capture_env(self.env)
        return {"agent": self.agent.state_dict(), "buffer": self.buffer.state_dict(), "step_count": self.step_count,
                "episode_return": self.episode_return, "episode_length": self.episode_length,
                "episodes": json.dumps(self.episodes),
                "obs": {key: torch.from_numpy(np.array(value)) for key, value in self.obs.items()},
                "torch_rng": torch.get_rng_state(), "sample_rng": self.sample_generator.get_state(),
                "action_space_rng": json.dumps(self.env.action_space.np_random.bit_generator.state),
                "env_exact": env_state is not None, **({"env": env_state} if env_state is not None else {})}

    def load_state_dict(self, state: dict):
        from softac.checkpoint import restore_env

        self.agent.load_state_dict(state["agent"])
        self.buffer.load_state_dict(state["buffer"])
        self.step_count = int(state["step_count"])
        self.episodes = json.loads(state["episodes"])
        torch.set_rng_state(state["torch_rng"])
        self.sample_generator.set_state(state["sample_rng"])
        self.stats = {} if self.step_count > self.config.random_steps else None
        self.exact_resume = bool(state.get("env_exact", False))
        if self.exact_resume:
            self.env.action_space.np_random.bit_generator.state = json.loads(state["action_space_rng"])
            restore_env(self.env, state["env"])
            self.obs = {key: value.numpy().copy() for key, value in state["obs"].items()}
            self.episode_return, self.episode_length = float(state["episode_return"]), int(state["episode_length"])
        else:
            self.env.action_space.seed(self.seed + self.step_count)
            self.obs, _ = self.env.reset(seed=self.seed + self.step_count)
            self.episode_return, self.episode_length = 0.0, 0


def pixel_trainer(run, config: PixelSACConfig) -> PixelTrainer:
    """The run queue's factory (softac.lab.runs.ALGORITHMS["sac-pixels"])."""
    return PixelTrainer(run.env_id, seed=run.seed, config=config, capacity=run.steps)
